"""EMA faults (SPEC Sec. 4) and their per-sample schedule.

Kinds, on either actuator, active for ``start <= t < stop``:

* ``efficiency``  f_af2 = -z_mulf i_q: torque per unit current becomes (1 - z_mulf); the
  measured current is unchanged (the deviation is inside the drive). magnitude in [0, 1].
* ``resistance``  f_af1 = z_addf sin(5 pi (t - start)), N m, opposing positive rotation;
  z_addf in [0, K_t i_max], at most the peak torque the drive can produce (a larger opposing
  torque overpowers the motor whatever the controller does: that is a ``stuck`` rotor).
* ``transmission`` f_af3 = 1 - magnitude, magnitude in [0, 1); the nut is re-based when the
  fault switches so the EMA force is continuous.
* ``stuck``       the holding brake engages on that rotor (magnitude ignored).
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass
from typing import Any

import numpy as np

from twin.errors import BadInput

KINDS = ("efficiency", "resistance", "transmission", "stuck")
FAULT_KEYS = {"actuator", "kind", "magnitude", "start", "stop"}
ACTUATORS = ("left", "right")
PAPER_WINDOWS = ((2.5, 4.0), (8.2, 10.1))          # SPEC Sec. 4, paper Sec. 4
CONDITIONS = {1: None, 2: (0.1, 0.3), 3: (0.1, 0.6), 4: (0.1, 1.0)}   # (z_addf, z_mulf)


@dataclass(frozen=True)
class Fault:
    """One EMA fault: ``kind`` on ``actuator`` (left | right) for ``start <= t < stop`` (s).

    ``magnitude``: efficiency: z_mulf in [0, 1] (1 = no torque); resistance: z_addf >= 0,
    N m (the amplitude of the 5 pi rad/s sine); transmission: the loss in [0, 1), f_af3 =
    1 - magnitude; stuck: ignored. Checked on construction (BadInput naming the field);
    the window against the run and the resistance against the drive's peak torque by
    :meth:`validate`.

    >>> Fault("right", "efficiency", 0.6, 2.5, 4.0).kind
    'efficiency'
    """

    actuator: str
    kind: str
    magnitude: float
    start: float
    stop: float

    def __post_init__(self) -> None:
        self.check("fault")

    def check(self, key: str) -> None:
        """The fault on its own (not its window against a run)."""
        if not isinstance(self.actuator, str) or self.actuator not in ACTUATORS:
            raise BadInput(f"{key}.actuator", f"must be one of {', '.join(ACTUATORS)} "
                                              f"(got {self.actuator!r})")
        if not isinstance(self.kind, str) or self.kind not in KINDS:
            raise BadInput(f"{key}.kind", f"must be one of {', '.join(KINDS)} "
                                          f"(got {self.kind!r})")
        for name in ("magnitude", "start", "stop"):
            v = getattr(self, name)
            if isinstance(v, bool | np.bool_) or not isinstance(v, numbers.Real):
                raise BadInput(f"{key}.{name}", f"must be a number (got {v!r})")
            if not math.isfinite(v):
                raise BadInput(f"{key}.{name}", f"must be finite (got {v!r})")
        m = self.magnitude
        if self.kind == "efficiency" and not 0.0 <= m <= 1.0:
            raise BadInput(f"{key}.magnitude", f"efficiency loss z_mulf must be in [0, 1] "
                                               f"(got {m!r})")
        if self.kind == "transmission" and not 0.0 <= m < 1.0:
            raise BadInput(f"{key}.magnitude", f"transmission loss must be in [0, 1) "
                                               f"(got {m!r})")
        if self.kind == "resistance" and not m >= 0.0:
            raise BadInput(f"{key}.magnitude", f"resistance amplitude z_addf must be >= 0 N m "
                                               f"(got {m!r})")
        if self.start < 0.0:
            raise BadInput(f"{key}.start", f"must be >= 0 s (got {self.start!r})")
        if self.stop <= self.start:
            raise BadInput(f"{key}.stop", f"must be > start (got start {self.start!r}, "
                                          f"stop {self.stop!r})")

    def validate(self, duration: float, key: str = "faults", params: Any = None) -> None:
        """The fault and its window inside a run of ``duration`` s; with ``params`` (a
        ``PlantParams``), a resistance amplitude within the drive's peak torque K_t i_max."""
        self.check(key)
        if self.stop > duration:
            raise BadInput(f"{key}.stop", f"window [{self.start:g}, {self.stop:g}] s lies "
                                          f"outside the run [0, {duration:g}] s")
        if params is not None and self.kind == "resistance":
            peak = params.peak_torque_n_m
            if self.magnitude > peak:
                raise BadInput(f"{key}.magnitude", f"resistance amplitude z_addf must be in "
                                                   f"[0, {peak:.4g}] N m, the drive's peak "
                                                   f"torque K_t i_max (got {self.magnitude!r}; "
                                                   "a jammed rotor is kind = \"stuck\")")


def condition_faults(condition: int, duration: float | None = None,
                     field: str = "condition") -> list[Fault]:
    """The paper's condition k (1 = no faults) on the right EMA, in both fault windows; with
    ``duration``, windows are cut to the run (a shorter run sees the faults that fit).
    BadInput naming ``field`` for another k.

    >>> [(f.kind, f.magnitude, f.start, f.stop) for f in condition_faults(4)][:2]
    [('efficiency', 1.0, 2.5, 4.0), ('resistance', 0.1, 2.5, 4.0)]
    >>> len(condition_faults(4, duration=6.0)), condition_faults(1)
    (2, [])
    """
    if isinstance(condition, bool) or condition not in CONDITIONS:
        raise BadInput(field, f"must be 1, 2, 3 or 4 (got {condition!r})")
    if duration is not None and (isinstance(duration, bool | np.bool_) or
                                 not isinstance(duration, numbers.Real) or
                                 not duration > 0 or not math.isfinite(duration)):
        raise BadInput("duration", f"must be a positive number of seconds (got {duration!r})")
    spec = CONDITIONS[condition]
    if spec is None:
        return []
    z_addf, z_mulf = spec
    out = []
    for start, stop in PAPER_WINDOWS:
        if duration is not None:
            if start >= duration:
                continue
            stop = min(stop, duration)
        out.append(Fault("right", "efficiency", z_mulf, start, stop))
        out.append(Fault("right", "resistance", z_addf, start, stop))
    return out


@dataclass
class FaultSchedule:
    """Per-sample fault state, arrays (n_samples, 2): left, right."""

    efficiency: np.ndarray      # torque factor 1 - z_mulf
    resistance: np.ndarray      # f_af1, N m
    transmission: np.ndarray    # f_af3
    stuck: np.ndarray           # bool

    @classmethod
    def build(cls, faults: list[Fault], times: np.ndarray) -> FaultSchedule:
        n = len(times)
        eff, res = np.ones((n, 2)), np.zeros((n, 2))
        trans, stuck = np.ones((n, 2)), np.zeros((n, 2), dtype=bool)
        for f in faults:
            i = ACTUATORS.index(f.actuator)
            on = (times >= f.start) & (times < f.stop)
            if f.kind == "efficiency":
                eff[on, i] *= 1.0 - f.magnitude
            elif f.kind == "resistance":
                res[on, i] += f.magnitude * np.sin(5 * np.pi * (times[on] - f.start))
            elif f.kind == "transmission":
                trans[on, i] *= 1.0 - f.magnitude
            else:
                stuck[on, i] = True
        return cls(eff, res, trans, stuck)

    @property
    def any_transmission(self) -> bool:
        return bool((self.transmission != 1.0).any())

    def injected(self) -> np.ndarray:
        """A scalar per side for plots: the lost torque fraction plus |f_af1| (ground truth)."""
        return (1.0 - self.efficiency) + np.abs(self.resistance) + \
            (1.0 - self.transmission) + self.stuck
