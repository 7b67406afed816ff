"""What the drum does and what happens to the conveyance, per controller sample: the hoisting
profile, operating events (emergency stop, loading) and the winding (SPEC Sec. 2).

Profiles (:class:`Profile`, scenario table ``[profile]``):

* ``trapezoid``: accelerate at ``accel_m_s2``, cruise at ``speed_m_s``, decelerate (a
  triangle if the trip is too short to reach the speed);
* ``s-curve``: the same with the acceleration ramped at ``jerk_m_s3`` (seven phases);
* ``table``: a measured drum log replayed (``time_s`` and ``position_m``, or a CSV file with
  those two columns), interpolated by a monotone cubic (PCHIP, so the replay does not
  overshoot between log points); travel is ``position_m - position_m[0]``.

``distance_m`` is the skip's travel (rope wound onto the left compartment), positive hoisting
and negative lowering; a list of distances is a sequence of trips separated by ``dwell_s`` at
rest (e.g. ``[-1400, 1400]``: down and back up). The first trip starts at ``start_s``.

Events (:class:`Estop`, :class:`LoadChange`, scenario array ``[[events]]``):

* ``estop`` at ``time``: the winder trips; the drum runs on at its speed for the brake's
  ``delay_s`` (a coasting winder's inertia dominates over that time), then the drum brake
  brings it to rest at ``decel_m_s2`` of rope travel (a deceleration-controlled emergency
  brake) and holds it. Later trips are cancelled.
* ``load`` from ``start`` to ``stop``: ``mass_kg`` of payload is added to the conveyance
  (negative removes it), ramped linearly over the window (ore flowing from a loading
  pocket, or discharging at the tip), on its centre line: weight and inertia change, the
  load offset moment does not.

Winding: the profile prescribes the rope wound onto the left compartment. Multi-layer drums
(``drum_turns_per_layer`` > 0) wind at radius R_i + k ``layer_rise_m`` on layer k; the run
starts half-way through a layer of the left compartment, so a crossover comes after half a
layer either way, and the right compartment's layer boundaries lie ``layer_phase_turns`` later
(in the hoisting direction). The drum angle follows from the left compartment's winding law,
and the right compartment's wound length from its own, so the two ropes are paid in at
different speeds between the two compartments' crossovers. The groove-radius mismatch lives in
the tendon coefficients (r_wd(2) = r_wd(1)(1 + eps_r)); everything a compartment winds beyond
R_i theta (layers, the per-revolution crossover bump and a seeded, band-limited random part)
is extra wound length delta_i, applied as a natural-length offset of the drum-end catenary
segment. The winding noise band is given in Hz at the profile's cruise speed.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import scipy.interpolate
import scipy.optimize

from twin.errors import BadInput
from twin.plant import rope
from twin.plant.params import FIELDS, PlantParams

NOISE_COMPONENTS = 48
PROFILE_KINDS = ("trapezoid", "s-curve", "table")
EVENT_KINDS = ("estop", "load")
# the plausible ranges of the parameter set's trapezoid (hoist_*), for every profile: no winder
# is faster than ~20 m/s nor a shaft deeper than ~4 km (twin.plant.params)
SPEED_RANGE_M_S = (FIELDS["hoist_speed_m_s"].metadata["low"],
                   FIELDS["hoist_speed_m_s"].metadata["high"])
ACCEL_RANGE_M_S2 = (FIELDS["hoist_accel_m_s2"].metadata["low"],
                    FIELDS["hoist_accel_m_s2"].metadata["high"])
MAX_TRIP_M = FIELDS["hoist_distance_m"].metadata["high"]
MAX_ROPE_M = FIELDS["vertical_rope_length_m"].metadata["high"]
MIN_JERK_M_S3 = 1e-4       # an acceleration ramp of at most 10^5 s (default: accel / 2 s)


# ------------------------------------------------------------------------------ one trip
def _accel_phase(v: float, a: float, j: float) -> tuple[float, float, float]:
    """(duration, jerk time, peak acceleration) of a rest-to-``v`` ramp limited by ``a`` and
    ``j`` (``j`` = inf: a trapezoid's constant acceleration)."""
    if math.isinf(j):
        return v / a, 0.0, a
    if v * j >= a * a:                     # the acceleration limit is reached
        return v / a + a / j, a / j, a
    tj = math.sqrt(v / j)
    return 2 * tj, tj, j * tj


def _ramp(tau: np.ndarray, v: float, a: float, j: float):
    """(s, v, a) of the rest-to-``v`` ramp at ``0 <= tau <= Ta``."""
    ta, tj, ap = _accel_phase(v, a, j)
    if tj == 0.0:
        return 0.5 * ap * tau ** 2, ap * tau, np.full_like(tau, ap)
    tc = ta - 2 * tj
    s1, v1 = j * tj ** 3 / 6, j * tj ** 2 / 2
    u = tau - tj
    w = ta - tau
    s_end = v * ta / 2
    s = np.where(tau < tj, j * tau ** 3 / 6,
                 np.where(tau < tj + tc, s1 + v1 * u + ap * u ** 2 / 2,
                          s_end - v * w + j * w ** 3 / 6))
    vel = np.where(tau < tj, j * tau ** 2 / 2,
                   np.where(tau < tj + tc, v1 + ap * u, v - j * w ** 2 / 2))
    acc = np.where(tau < tj, j * tau, np.where(tau < tj + tc, ap, j * w))
    return s, vel, acc


def trip_speed(d: float, v: float, a: float, j: float) -> float:
    """The cruise speed a trip of length ``d`` > 0 reaches (``v`` unless it is too short)."""
    if math.isinf(j):
        return v if v * v / a <= d else math.sqrt(d * a)
    ta, _, _ = _accel_phase(v, a, j)
    if v * ta <= d:
        return v
    return scipy.optimize.brentq(lambda x: x * _accel_phase(x, a, j)[0] - d, 1e-12 * v, v,
                                 xtol=1e-15 * v, rtol=4 * np.finfo(float).eps)


def trip_duration(d: float, v: float, a: float, j: float = math.inf) -> float:
    """Duration of one trip of |d| metres, s."""
    d = abs(d)
    if d == 0:
        return 0.0
    vc = trip_speed(d, v, a, j)
    ta = _accel_phase(vc, a, j)[0]
    return 2 * ta + (d - vc * ta) / vc


def trip(tau: np.ndarray, d: float, v: float, a: float, j: float = math.inf):
    """(s, v, a) of one trip of ``d`` metres (negative: lowering) at times ``tau`` from its
    start (at rest before and after)."""
    sign, d = (1.0 if d >= 0 else -1.0), abs(d)
    tau = np.asarray(tau, dtype=float)
    z = np.zeros_like(tau)
    if d == 0:
        return z, z.copy(), z.copy()
    if math.isinf(j):
        s, vel, acc = _trapezoid(np.clip(tau, 0.0, None), d, v, a)
        return sign * s, sign * vel, sign * acc
    vc = trip_speed(d, v, a, j)
    ta = _accel_phase(vc, a, j)[0]
    tc = (d - vc * ta) / vc
    total = 2 * ta + tc
    up = np.clip(tau, 0.0, ta)
    down = np.clip(total - tau, 0.0, ta)
    s_up, v_up, a_up = _ramp(up, vc, a, j)
    s_dn, v_dn, a_dn = _ramp(down, vc, a, j)
    s_acc = vc * ta / 2
    s = np.where(tau < ta, s_up, np.where(tau < ta + tc, s_acc + vc * (tau - ta), d - s_dn))
    vel = np.where(tau < ta, v_up, np.where(tau < ta + tc, vc, v_dn))
    acc = np.where(tau < ta, a_up, np.where(tau < ta + tc, 0.0, -a_dn))
    before, after = tau <= 0.0, tau >= total
    s = np.where(before, 0.0, np.where(after, d, s))
    vel = np.where(before | after, 0.0, vel)
    acc = np.where(before | after, 0.0, acc)
    return sign * s, sign * vel, sign * acc


def _trapezoid(tau: np.ndarray, d: float, v: float, a: float):
    """(s, v, a) of a trapezoidal trip of ``d`` > 0 at ``tau`` >= 0 from its start."""
    ta = v / a
    if a * ta * ta > d:                       # triangular profile
        ta = math.sqrt(d / a)
        v = a * ta
    tc = (d - a * ta * ta) / v
    t1, t2, t3 = ta, ta + tc, 2 * ta + tc
    s = np.where(tau < t1, 0.5 * a * tau**2,
         np.where(tau < t2, 0.5 * a * ta**2 + v * (tau - t1),
          np.where(tau < t3, d - 0.5 * a * np.clip(t3 - tau, 0, None)**2, d)))
    vel = np.where(tau < t1, a * tau, np.where(tau < t2, v,
                   np.where(tau < t3, a * (t3 - tau), 0.0)))
    acc = np.where(tau < t1, a, np.where(tau < t2, 0.0, np.where(tau < t3, -a, 0.0)))
    return s, vel, acc


def hoist_distance(p: PlantParams, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Skip travel s(t), speed and acceleration of the parameter set's trapezoid (the default
    profile, :meth:`Profile.from_params`)."""
    return Profile.from_params(p).motion(np.asarray(t, dtype=float))


# ------------------------------------------------------------------------------ profiles
def _number(v: Any, key: str) -> float:
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
        raise BadInput(key, f"must be a finite number (got {v!r})")
    return float(v)


@dataclass(frozen=True)
class Profile:
    """The drum's schedule: see the module docstring. Lengths m, times s; ``jerk_m_s3`` is
    used by ``s-curve`` only, ``time_s``/``position_m``/``csv`` by ``table`` only (``csv`` is
    the file the arrays were read from, kept for the scenario's round trip).

    A full-speed deep-shaft trip down, jerk-limited (negative distances lower):

    >>> down = Profile(kind="s-curve", distance_m=(-1400.0,), speed_m_s=18.0,
    ...                accel_m_s2=1.0, jerk_m_s3=0.5)
    >>> down.travel_range_m()
    (-1400.0, 0.0)

    Pass it as ``twin.simulate(p, controller, profile=down)``, or as ``[profile]`` in a
    scenario file.
    """

    kind: str = "trapezoid"
    distance_m: tuple[float, ...] = (1.0,)
    speed_m_s: float = 0.1
    accel_m_s2: float = 0.1
    jerk_m_s3: float = 0.1
    start_s: float = 0.5
    dwell_s: float = 10.0
    time_s: tuple[float, ...] = ()
    position_m: tuple[float, ...] = ()
    csv: str | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.distance_m, tuple):
            d = self.distance_m
            object.__setattr__(self, "distance_m", tuple(d) if isinstance(d, list | tuple)
                               else (d,))
        self.check()

    @classmethod
    def from_params(cls, p: PlantParams) -> Profile:
        """The trapezoid of the parameter set's ``hoist_*`` fields (one trip)."""
        return cls("trapezoid", (p.hoist_distance_m,), p.hoist_speed_m_s, p.hoist_accel_m_s2,
                   math.inf, p.hoist_start_s, 0.0)

    @classmethod
    def from_csv(cls, path: str | Path, key: str = "profile.csv") -> Profile:
        """A ``table`` profile from a CSV file with columns ``time_s`` and ``position_m``
        (a header row naming them, then one row per log point)."""
        try:
            with open(path, newline="", encoding="utf-8") as f:
                rows = list(csv.DictReader(f))
        except OSError as e:
            raise BadInput(key, f"cannot read {str(path)!r}: {e.strerror or e}") from None
        except UnicodeDecodeError:
            raise BadInput(key, f"{path} is not a UTF-8 text file") from None
        if not rows or not {"time_s", "position_m"} <= set(rows[0]):
            raise BadInput(key, f"{path} needs a header row with columns time_s and "
                                "position_m and at least two rows")
        try:
            t = tuple(float(r["time_s"]) for r in rows)
            s = tuple(float(r["position_m"]) for r in rows)
        except (TypeError, ValueError) as e:
            raise BadInput(key, f"{path}: a value is not a number ({e})") from None
        return cls("table", time_s=t, position_m=s, csv=str(path))

    def check(self, key: str = "profile") -> None:
        """The profile on its own (BadInput naming the field)."""
        if self.kind not in PROFILE_KINDS:
            raise BadInput(f"{key}.kind", f"must be one of {', '.join(PROFILE_KINDS)} "
                                          f"(got {self.kind!r})")
        for name, (low, high) in (("speed_m_s", SPEED_RANGE_M_S),
                                  ("accel_m_s2", ACCEL_RANGE_M_S2)):
            if not low <= _number(getattr(self, name), f"{key}.{name}") <= high:
                raise BadInput(f"{key}.{name}", f"must be in [{low:g}, {high:g}] (got "
                                                f"{getattr(self, name)!r})")
        if self.kind == "s-curve" and \
                not _number(self.jerk_m_s3, f"{key}.jerk_m_s3") >= MIN_JERK_M_S3:
            raise BadInput(f"{key}.jerk_m_s3", f"must be >= {MIN_JERK_M_S3:g} (got "
                                               f"{self.jerk_m_s3!r})")
        for name in ("start_s", "dwell_s"):
            if not _number(getattr(self, name), f"{key}.{name}") >= 0:
                raise BadInput(f"{key}.{name}", f"must be >= 0 (got {getattr(self, name)!r})")
        if not self.distance_m:
            raise BadInput(f"{key}.distance_m", "needs at least one trip")
        for i, d in enumerate(self.distance_m):
            where = f"{key}.distance_m" + (f"[{i}]" if len(self.distance_m) > 1 else "")
            if not abs(_number(d, where)) <= MAX_TRIP_M:
                raise BadInput(where, f"a trip must be within +/-{MAX_TRIP_M:g} m (got {d!r})")
        if self.csv is not None and not isinstance(self.csv, str):
            raise BadInput(f"{key}.csv", f"must be a file name (got {self.csv!r})")
        if self.kind == "table":
            t, s = self.time_s, self.position_m
            for name, v in (("time_s", t), ("position_m", s)):
                if not isinstance(v, tuple | list | np.ndarray):
                    raise BadInput(f"{key}.{name}", f"must be an array of numbers (got {v!r})")
            if len(t) < 2 or len(t) != len(s):
                raise BadInput(f"{key}.time_s", f"time_s and position_m need the same length, "
                                                f">= 2 (got {len(t)} and {len(s)})")
            for i, (ti, si) in enumerate(zip(t, s, strict=True)):
                _number(ti, f"{key}.time_s[{i}]")
                _number(si, f"{key}.position_m[{i}]")
            if t[0] < 0:
                raise BadInput(f"{key}.time_s[0]", f"must be >= 0 (got {t[0]!r})")
            bad = [i for i in range(1, len(t)) if not t[i] > t[i - 1]]
            if bad:
                raise BadInput(f"{key}.time_s[{bad[0]}]", "times must increase strictly")
            speed = np.abs(np.diff(np.asarray(s, dtype=float)) /
                           np.diff(np.asarray(t, dtype=float)))
            fast = np.flatnonzero(speed > SPEED_RANGE_M_S[1])
            if fast.size:
                i = int(fast[0]) + 1
                raise BadInput(f"{key}.position_m[{i}]", f"the drum would move at "
                                                         f"{speed[i - 1]:.4g} m/s from the "
                                                         f"point before (at most "
                                                         f"{SPEED_RANGE_M_S[1]:g} m/s)")

    @property
    def jerk(self) -> float:
        return self.jerk_m_s3 if self.kind == "s-curve" else math.inf

    def trip_starts(self) -> list[float]:
        """Start time of each trip, s."""
        out, t = [], self.start_s
        for d in self.distance_m:
            out.append(t)
            t += trip_duration(d, self.speed_m_s, self.accel_m_s2, self.jerk) + self.dwell_s
        return out

    def end_s(self) -> float:
        """When the drum comes to rest for the last time (before any event), s."""
        if self.kind == "table":
            return float(self.time_s[-1])
        return self.trip_starts()[-1] + trip_duration(self.distance_m[-1], self.speed_m_s,
                                                      self.accel_m_s2, self.jerk)

    def cruise_speed_m_s(self) -> float:
        """The speed the winding-noise band refers to, m/s."""
        if self.kind == "table":
            v = np.abs(np.diff(self.position_m) / np.diff(self.time_s))
            return float(v.max()) if v.max() > 0 else 1.0
        return self.speed_m_s

    def motion(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Skip travel s (m, up positive), speed and acceleration at times ``t``."""
        t = np.asarray(t, dtype=float)
        if self.kind == "table":
            tt, ss = np.array(self.time_s), np.array(self.position_m) - self.position_m[0]
            f = scipy.interpolate.PchipInterpolator(tt, ss, extrapolate=False)
            inside = (t >= tt[0]) & (t <= tt[-1])
            s = np.where(t < tt[0], 0.0, ss[-1])
            s = np.where(inside, f(np.clip(t, tt[0], tt[-1])), s)
            vel = np.where(inside, f.derivative(1)(np.clip(t, tt[0], tt[-1])), 0.0)
            acc = np.where(inside, f.derivative(2)(np.clip(t, tt[0], tt[-1])), 0.0)
            return s, vel, acc
        s, vel, acc = np.zeros_like(t), np.zeros_like(t), np.zeros_like(t)
        for start, d in zip(self.trip_starts(), self.distance_m, strict=True):
            si, vi, ai = trip(t - start, d, self.speed_m_s, self.accel_m_s2, self.jerk)
            s += si
            vel += vi
            acc += ai
        return s, vel, acc

    def travel_range_m(self) -> tuple[float, float]:
        """(lowest, highest) skip travel of the profile, m."""
        if self.kind == "table":
            s = np.array(self.position_m) - self.position_m[0]
            return float(min(s.min(), 0.0)), float(max(s.max(), 0.0))
        c = np.concatenate([[0.0], np.cumsum(self.distance_m)])
        return float(c.min()), float(c.max())

    def to_dict(self) -> dict[str, Any]:
        """The scenario table ``[profile]``."""
        if self.kind == "table":
            if self.csv is not None:
                return {"kind": "table", "csv": self.csv}
            return {"kind": "table", "time_s": list(self.time_s),
                    "position_m": list(self.position_m)}
        out: dict[str, Any] = {"kind": self.kind,
                               "distance_m": self.distance_m[0] if len(self.distance_m) == 1
                               else list(self.distance_m),
                               "speed_m_s": self.speed_m_s, "accel_m_s2": self.accel_m_s2,
                               "start_s": self.start_s}
        if self.kind == "s-curve":
            out["jerk_m_s3"] = self.jerk_m_s3
        if len(self.distance_m) > 1:
            out["dwell_s"] = self.dwell_s
        return out


# ------------------------------------------------------------------------------ events
@dataclass(frozen=True)
class Estop:
    """Emergency stop at ``time`` s: the drum runs on for ``delay_s``, then brakes at
    ``decel_m_s2`` (rope travel) to rest and is held.

    >>> Estop(time=20.0, decel_m_s2=5.0, delay_s=0.2)
    Estop(time=20.0, decel_m_s2=5.0, delay_s=0.2, kind='estop')

    Pass it in ``events=`` to ``twin.simulate`` (scenario files: ``[[events]]``).
    """

    time: float
    decel_m_s2: float
    delay_s: float = 0.0
    kind: str = field(default="estop", init=False)

    def __post_init__(self) -> None:
        self.check("estop")              # on its own; the run's duration at simulate()

    def check(self, key: str, duration: float | None = None) -> None:
        if not _number(self.time, f"{key}.time") >= 0:
            raise BadInput(f"{key}.time", f"must be >= 0 s (got {self.time!r})")
        if duration is not None and self.time >= duration:
            raise BadInput(f"{key}.time", f"{self.time:g} s lies outside the run "
                                          f"[0, {duration:g}) s")
        if not _number(self.decel_m_s2, f"{key}.decel_m_s2") > 0:
            raise BadInput(f"{key}.decel_m_s2", f"must be > 0 (got {self.decel_m_s2!r})")
        if not 0 <= _number(self.delay_s, f"{key}.delay_s") <= 10:
            raise BadInput(f"{key}.delay_s", f"must be in [0, 10] s (got {self.delay_s!r})")

    def to_dict(self) -> dict[str, Any]:
        return {"kind": "estop", "time": self.time, "decel_m_s2": self.decel_m_s2,
                "delay_s": self.delay_s}


@dataclass(frozen=True)
class LoadChange:
    """``mass_kg`` of payload added (negative: removed) over ``start`` .. ``stop`` s, ramped
    linearly over the window.

    >>> LoadChange(start=1.0, stop=6.0, mass_kg=20000.0)       # loading 20 t at the bottom
    LoadChange(start=1.0, stop=6.0, mass_kg=20000.0, kind='load')
    """

    start: float
    stop: float
    mass_kg: float
    kind: str = field(default="load", init=False)

    def __post_init__(self) -> None:
        self.check("load")               # on its own; the run's duration at simulate()

    def check(self, key: str, duration: float | None = None) -> None:
        if not _number(self.start, f"{key}.start") >= 0:
            raise BadInput(f"{key}.start", f"must be >= 0 s (got {self.start!r})")
        if not _number(self.stop, f"{key}.stop") > self.start:
            raise BadInput(f"{key}.stop", f"must be > start (got start {self.start!r}, stop "
                                          f"{self.stop!r})")
        if duration is not None and self.stop > duration:
            raise BadInput(f"{key}.stop", f"window [{self.start:g}, {self.stop:g}] s lies "
                                          f"outside the run [0, {duration:g}] s")
        _number(self.mass_kg, f"{key}.mass_kg")

    def to_dict(self) -> dict[str, Any]:
        return {"kind": "load", "start": self.start, "stop": self.stop,
                "mass_kg": self.mass_kg}


Event = Estop | LoadChange


def check_operations(p: PlantParams, profile: Profile | None, events: tuple[Event, ...],
                     duration: float | None = None, prefix: str = "plant_overrides.") -> None:
    """The profile (None: the parameter set's trapezoid) and events against the parameter set
    and the run (BadInput naming the field): the skip stays below the sheave, the payload
    never drops below zero skip mass."""
    own = profile is None
    profile = Profile.from_params(p) if own else profile
    profile.check()
    for i, e in enumerate(events):
        if not isinstance(e, Estop | LoadChange):
            raise BadInput(f"events[{i}]", f"must be a twin.Estop or twin.LoadChange (got "
                                           f"{type(e).__name__})")
        e.check(f"events[{i}]", duration)
    low, high = profile.travel_range_m()
    shortest = min(rope.vertical_length(p, 0), rope.vertical_length(p, 1)) - \
        high * max(1.0, 1.0 + p.drum_radius_mismatch)
    if shortest <= 0:
        key = "profile.distance_m" if profile.kind != "table" else "profile.position_m"
        if own:
            key = f"{prefix}hoist_distance_m"
        raise BadInput(key, f"the trip winds {high:g} m: the skip would pass the sheave "
                            f"(vertical rope {p.vertical_rope_length_m:g} m)")
    longest = p.vertical_rope_length_m - low      # the range of vertical_rope_length_m
    if longest > MAX_ROPE_M:
        key = "profile.distance_m" if profile.kind != "table" else "profile.position_m"
        if own:
            key = f"{prefix}hoist_distance_m"
        raise BadInput(key, f"the trip pays out {-low:g} m: the skip would hang on "
                            f"{longest:.4g} m of rope (at most {MAX_ROPE_M:g} m)")
    # the payload is piecewise linear in time: its extremes lie at the windows' ends, where
    # it is checked (in time order; the event named is the last one to end by then)
    loads = [e for e in events if isinstance(e, LoadChange)]
    heaviest = FIELDS["skip_mass_kg"].metadata["high"]
    for t in sorted({x for e in loads for x in (e.start, e.stop)}):
        mass = p.skip_mass_kg + float(payload(tuple(loads), np.array([t]))[0])
        if mass > 0 and mass <= heaviest:
            continue
        ended = [e for e in loads if e.stop <= t] or loads
        e = max(ended, key=lambda e: (e.stop, -events.index(e)))
        i = events.index(e)
        if mass <= 0:
            raise BadInput(f"events[{i}].mass_kg", f"removes more than the conveyance's "
                                                   f"{p.skip_mass_kg:g} kg (at {t:g} s)")
        raise BadInput(f"events[{i}].mass_kg", f"loads the conveyance to {mass:.4g} kg at "
                                               f"{t:g} s (at most {heaviest:g} kg, the range "
                                               "of skip_mass_kg)")


def apply_estop(s: np.ndarray, v: np.ndarray, a: np.ndarray, t: np.ndarray,
                profile: Profile, stop: Estop) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The motion with the emergency stop ``stop`` applied from its time on."""
    s_e, v_e, _ = (x[0] for x in profile.motion(np.array([stop.time])))
    tb = stop.time + stop.delay_s
    sign = 1.0 if v_e >= 0 else -1.0
    t_rest = tb + abs(v_e) / stop.decel_m_s2
    u = np.clip(t - tb, 0.0, t_rest - tb)
    s_stop = s_e + v_e * (np.minimum(t, tb) - stop.time) + v_e * u - \
        sign * 0.5 * stop.decel_m_s2 * u * u
    v_stop = np.where(t < tb, v_e, np.where(t < t_rest, v_e - sign * stop.decel_m_s2 * u, 0.0))
    a_stop = np.where(t < tb, 0.0, np.where(t < t_rest, -sign * stop.decel_m_s2, 0.0))
    after = t >= stop.time
    return (np.where(after, s_stop, s), np.where(after, v_stop, v), np.where(after, a_stop, a))


def payload(events: tuple[Event, ...], t: np.ndarray) -> np.ndarray:
    """Payload added by the load events at times ``t``, kg."""
    out = np.zeros_like(t)
    for e in events:
        if isinstance(e, LoadChange):
            out += e.mass_kg * np.clip((t - e.start) / (e.stop - e.start), 0.0, 1.0)
    return out


# ------------------------------------------------------------------------------ guides
GUIDE_ROLLING_SPEED_M_S = 0.01   # tanh(v / this): rolling resistance fully developed at 1 cm/s


def guide_law(p: PlantParams) -> Callable[[float], float] | None:
    """The guide force on the conveyance as a function of its speed (N, up positive):
    -(F_roll tanh(v / v0) + 1/2 rho_air C_d A v |v|), or None when both terms are off. It is
    evaluated at each sample instant and held over the period, in both plants: its time
    constant, m_k / (rho_air C_d A |v|) ~ 3000 s on the deep shaft, dwarfs the 1 ms period.

    v0 is GUIDE_ROLLING_SPEED_M_S, or F_roll T_s / m_k where that is wider: held over a period,
    the law feeds the skip's speed back with the gain F_roll T_s / (v0 m_k) per sample, and
    above 1 it overshoots (above 2 it chatters: lab rig, 300 N, gain 8, the skip shook at
    rest and the two plants parted by 36 % of the tension range). F_roll T_s / m_k is the
    speed one period of full rolling resistance takes off the skip, the finest the sampled
    law resolves (deep shaft: 6e-5 m/s, so v0 stays 1 cm/s there)."""
    roll, aero = p.guide_rolling_n, 0.5 * p.air_density_kg_m3 * p.skip_drag_area_m2
    if roll == 0 and aero == 0:
        return None
    v0 = max(GUIDE_ROLLING_SPEED_M_S, roll * p.control_period_s / p.skip_mass_kg)

    def force(v: float) -> float:
        return -(roll * math.tanh(v / v0) + aero * v * abs(v))
    return force



# ------------------------------------------------------------------------------ winding
def _floor_integral(u: np.ndarray) -> np.ndarray:
    """integral_0^u floor(x) dx."""
    n = np.floor(u)
    return n * (n - 1) / 2 + n * (u - n)


def _layer_u(p: PlantParams, theta: np.ndarray, side: int) -> np.ndarray:
    phase = p.layer_phase_turns if side == 1 else 0.0
    return (theta / (2 * math.pi) - phase) / p.drum_turns_per_layer + 0.5


def layer_extra(p: PlantParams, theta: np.ndarray, side: int) -> np.ndarray:
    """Rope wound on compartment ``side`` beyond R_i theta by the layer rise, m."""
    if p.drum_turns_per_layer <= 0 or p.layer_rise_m == 0:
        return np.zeros_like(theta)
    zero = _floor_integral(_layer_u(p, np.zeros(1), side))
    return p.layer_rise_m * 2 * math.pi * p.drum_turns_per_layer * (
        _floor_integral(_layer_u(p, theta, side)) - zero)


def layer_radius(p: PlantParams, theta: np.ndarray, side: int) -> np.ndarray:
    """Winding radius of compartment ``side`` at drum angle ``theta``, m."""
    r = p.drum_radii_m[side]
    if p.drum_turns_per_layer <= 0 or p.layer_rise_m == 0:
        return np.full_like(theta, r)
    u = _layer_u(p, theta, side)
    return r + p.layer_rise_m * (np.floor(u) - np.floor(_layer_u(p, np.zeros(1), side)))


def drum_angle(p: PlantParams, s: np.ndarray) -> np.ndarray:
    """The drum angle that winds ``s`` metres onto the left compartment, rad (the inverse of
    its piecewise-linear winding law, exact)."""
    r1 = p.drum_radii_m[0]
    if p.drum_turns_per_layer <= 0 or p.layer_rise_m == 0:
        return s / r1
    lo, hi = float(np.min(s)), float(np.max(s))
    span = 2 * math.pi * p.drum_turns_per_layer
    th_lo, th_hi = lo / r1 - 2 * span, hi / r1 + 2 * span
    # rise < 0 (a shrinking radius) is refused by the parameter bounds, so L is increasing
    k = np.arange(math.floor(th_lo / span) - 1, math.ceil(th_hi / span) + 2)
    grid = np.unique(np.concatenate([(k - 0.5) * span, [th_lo, th_hi, 0.0]]))
    wound = r1 * grid + layer_extra(p, grid, 0)
    return np.interp(s, wound, grid)


@dataclass
class DrumSchedule:
    """Per-sample drum reference and its consequences, arrays over the samples."""

    theta_ref: np.ndarray       # drum angle, rad
    omega_ref: np.ndarray       # drum speed, rad/s
    vertical_length: np.ndarray  # (n, 2) unstretched vertical rope l_v(i), m
    winding_offset: np.ndarray  # (n, 2) delta_i, m
    payload_kg: np.ndarray = field(default_factory=lambda: np.zeros(0))   # (n,) kg added
    travel_m: np.ndarray = field(default_factory=lambda: np.zeros(0))     # (n,) skip travel

    @classmethod
    def build(cls, p: PlantParams, times: np.ndarray, rng: np.random.Generator,
              profile: Profile | None = None, events: tuple[Event, ...] = ()) -> DrumSchedule:
        profile = Profile.from_params(p) if profile is None else profile
        s, v, a = profile.motion(times)
        stops = sorted((e for e in events if isinstance(e, Estop)), key=lambda e: e.time)
        if stops:
            s, v, a = apply_estop(s, v, a, times, profile, stops[0])
        r1, r2 = p.drum_radii_m
        if p.drum_turns_per_layer > 0 and p.layer_rise_m != 0:
            theta = drum_angle(p, s)
            omega = v / layer_radius(p, theta, 0)
            layers = np.stack([layer_extra(p, theta, 0), layer_extra(p, theta, 1)], axis=1)
        else:
            theta, omega = s / r1, v / r1
            layers = 0.0
        wound = np.stack([r1 * theta, r2 * theta], axis=1) + layers   # rope paid in per groove
        l_v = np.array([rope.vertical_length(p, 0), rope.vertical_length(p, 1)]) - wound
        # crossover bump: once per revolution, grooves a quarter turn apart
        phase = np.array([0.0, math.pi / 2])
        bump = 0.5 * p.crossover_bump_m * (1 - np.cos(theta[:, None] + phase))
        bump -= 0.5 * p.crossover_bump_m * (1 - np.cos(phase))
        # band-limited random part: random-phase sines over spatial frequencies (cycles/m)
        speed = profile.cruise_speed_m_s()
        lo = p.winding_noise_low_hz / speed
        hi = p.winding_noise_high_hz / speed
        nu = rng.uniform(lo, hi, size=(2, NOISE_COMPONENTS))
        ph = rng.uniform(0, 2 * math.pi, size=(2, NOISE_COMPONENTS))
        amp = p.winding_noise_m * math.sqrt(2.0 / NOISE_COMPONENTS)
        noise = np.empty_like(wound)
        for i in range(2):
            arg = 2 * math.pi * wound[:, i:i + 1] * nu[i] + ph[i]
            noise[:, i] = amp * (np.sin(arg) - np.sin(ph[i])).sum(axis=1)
        return cls(theta, omega, l_v, bump + noise + layers, payload(events, times), s)
