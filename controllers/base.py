"""The controller interface: plain numpy in, q-axis current commands out (no mujoco here).

A controller is any object with

* ``reset()``: back to its initial state (called once before every run);
* ``step(t, y) -> currents``: ``t`` the sample time (s), ``y`` the :class:`Measurements` of
  this 1 kHz sample; returns the q-axis current commands (A), an array of shape (2,), index
  0 = left EMA, 1 = right. The drive clips them to +/- ``DesignModel.current_limit_a`` and
  they are held until the next sample (zero-order hold);
* optionally ``name`` (str), ``brakes_on`` (True: the rotors are held by their brakes and the
  currents are ignored, as ``none`` does; default False), ``telemetry`` (name -> float or
  array, refreshed each step) with ``telemetry_keys`` (name -> width) to have it recorded.

Signs and units (SI): tensions F_cn(i) > 0 pull; dF = F_cn(1) - F_cn(2); a positive current
turns the rotor positively, which drives the nut and carriage up (d_s > 0) and so tightens
that rope; ``ema_force_n`` > 0 pushes the carriage up. A rotor holding its carriage must
supply the screw load torque z_bc z_gb F_ema (N m), i.e. a current of
``transmission_m_rad * ema_force_n / torque_constant_n_m_a`` per EMA: at rest the drives
carry the whole rope pull on the carriages, so a controller without this feedforward lets
the carriages sink. The twin starts each run at the static equilibrium with the rotors held
by exactly that current.

Telemetry values are kept by reference and unpacked after the run, so a value must not be
updated in place afterwards (store a copy or a tuple of a buffer the controller reuses).
Alternatively a controller may hold ``telemetry_buffer``: one float64 array with the
``telemetry_keys``' values side by side, in their order, refreshed in place by each step; the
loop copies it into the record at every sample (cheaper than a dict of new values; the compiled
AFODST does this).

The built-in ``pid`` and ``afodst`` step in compiled form (``controllers/kernels.py``, numba;
``compiled=False`` gives their Python form, the same numbers bit for bit), and on the MuJoCo
plant the sampled loop runs that step inside its own compiled sample (``twin/plant/fused.py``)
unless a subclass or the instance overrides ``step``.
"""

from __future__ import annotations

import numbers
from dataclasses import dataclass, fields
from typing import Any, ClassVar, Protocol

import numpy as np


def is_number(value: Any) -> bool:
    """A real number, not a bool: gain checks compare only these (other types are refused
    by the registry's type check, with its own message)."""
    return isinstance(value, numbers.Real) and not isinstance(value, bool)


def require_positive(gains: Any, names: tuple[str, ...], prefix: str = "",
                     zero_ok: bool = False) -> None:
    """ValueError unless each numeric gain ``names`` of ``gains`` is > 0 (>= 0 with
    ``zero_ok``): the divisors of a law, which would fail only at the design or inside the
    run. Non-numbers are left to the registry's type check."""
    for name in names:
        v = getattr(gains, name)
        if is_number(v) and not (v >= 0 if zero_ok else v > 0):
            raise ValueError(f"{prefix}{name} must be {'>=' if zero_ok else '>'} 0 (got {v!r})")


@dataclass
class Measurements:
    """One 1 kHz sample of the sensors, SI units, index 0 = left, 1 = right.

    Arrays are reused between samples: copy what you keep."""

    tension_n: np.ndarray            # rope tension at the load cell F_cn(i)
    motor_angle_rad: np.ndarray      # theta_hs(i), encoder
    motor_speed_rad_s: np.ndarray    # theta_hs'(i)
    carriage_position_m: np.ndarray  # d_s(i), up positive
    carriage_velocity_m_s: np.ndarray
    ema_force_n: np.ndarray          # F_ema(i), pushing the carriage up
    current_a: np.ndarray            # measured q-axis current i_q(i)

    FIELDS: ClassVar[tuple[str, ...]] = (
        "tension_n", "motor_angle_rad", "motor_speed_rad_s", "carriage_position_m",
        "carriage_velocity_m_s", "ema_force_n", "current_a")

    @classmethod
    def zeros(cls) -> Measurements:
        return cls.view(np.zeros((len(fields(cls)), 2)))

    @classmethod
    def view(cls, rows: np.ndarray) -> Measurements:
        """Fields as views of the rows of one (7, 2) array, in field order (fast refills)."""
        m = cls(*rows)
        if isinstance(rows, np.ndarray) and rows.shape == (7, 2) and \
                rows.dtype == np.float64 and rows.flags.c_contiguous:
            m._backing = (rows, tuple(getattr(m, name) for name in cls.FIELDS))
        return m

    def rows(self) -> np.ndarray:
        """The measurement as one (7, 2) array, field order: the array a :meth:`view` was
        made of while its fields are still those rows, else a stacked float copy (also of
        any object with these seven fields: ``Measurements.rows(y)``)."""
        backing = getattr(self, "_backing", None)
        if backing is not None:
            rows, (a, b, c, d, e, f, g) = backing
            if (self.tension_n is a and self.motor_angle_rad is b and
                    self.motor_speed_rad_s is c and self.carriage_position_m is d and
                    self.carriage_velocity_m_s is e and self.ema_force_n is f and
                    self.current_a is g):
                return rows
        return np.stack([np.asarray(getattr(self, name), dtype=float).reshape(2)
                         for name in self.FIELDS])

    def copy(self) -> Measurements:
        return Measurements(*(getattr(self, f.name).copy() for f in fields(self)))


@dataclass(frozen=True)
class DesignModel:
    """Nominal actuator and geometry numbers a controller may be designed with (the designer's
    model, not the plant's truth). Built by the twin from its parameter set."""

    torque_constant_n_m_a: float     # 1.5 p psi_f
    motor_inertia_kg_m2: float       # J_hs
    motor_damping_n_m_s_rad: float   # B_hs
    transmission_m_rad: float        # z_bc z_gb
    ema_stiffness_n_m: float         # k_ema
    sin_qx: float                    # sin(theta_qx)
    current_limit_a: float
    sample_period_s: float


class Controller(Protocol):
    """See the module docstring; ``name``, ``brakes_on`` and ``telemetry`` are optional."""

    name: str
    brakes_on: bool                  # True: the rotors are held by their brakes (``none``)
    telemetry: dict[str, float | np.ndarray]

    def reset(self) -> None: ...

    def step(self, t: float, y: Measurements) -> np.ndarray: ...


def check_controller(obj: object) -> None:
    """TypeError unless ``obj`` has callable ``reset()`` and ``step(t, y)`` and well-formed
    optional attributes."""
    for method in ("reset", "step"):
        if not callable(getattr(obj, method, None)):
            raise TypeError(f"{type(obj).__name__} has no {method}() method (a controller "
                            "needs reset() and step(t, measurements) -> currents)")
    if not isinstance(getattr(obj, "brakes_on", False), bool):
        raise TypeError("brakes_on must be True or False")
    keys = getattr(obj, "telemetry_keys", {}) or {}
    if not isinstance(keys, dict) or not all(
            isinstance(k, str) and isinstance(w, int) and w >= 1 for k, w in keys.items()):
        raise TypeError("telemetry_keys must map names to widths >= 1")
    if keys and not isinstance(getattr(obj, "telemetry", None), dict):
        raise TypeError("a controller with telemetry_keys needs a telemetry dict")
