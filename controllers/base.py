"""The controller interface: plain numpy in, q-axis current commands out (no mujoco here).

A controller is an object with ``reset()`` and ``step(t, measurements) -> currents`` (A, shape
(2,), index 0 = left EMA, 1 = right). It sees only what SPEC Sec. 5 lists as measured.
Internals worth recording go into ``telemetry`` (name -> float or array), refreshed each step
with new objects: the loop keeps a reference to each value, so a value must not be updated in
place afterwards (store a copy or a tuple of a buffer the controller reuses).
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Protocol

import numpy as np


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

    @classmethod
    def zeros(cls) -> Measurements:
        return cls.view(np.zeros((len(fields(cls)), 2)))

    @classmethod
    def view(cls, rows: np.ndarray) -> Measurements:
        """Fields as views of the rows of one (7, 2) array, in field order (fast refills)."""
        return cls(*rows)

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
    name: str
    brakes_on: bool                  # True: the rotors are held by their brakes (``none``)
    telemetry: dict[str, float | np.ndarray]

    def reset(self) -> None: ...

    def step(self, t: float, y: Measurements) -> np.ndarray: ...
