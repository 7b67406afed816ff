"""What the sampled loop needs from a plant: the interface both the MuJoCo twin
(:class:`~twin.plant.mujoco_plant.MujocoPlant`) and the analytic ODE
(:class:`~twin.plant.ode_plant.OdePlant`) implement, so one loop (``twin.sim.loop``) and one
controller object run on either."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from controllers.base import Measurements
from twin.plant.faults import FaultSchedule
from twin.plant.params import PlantParams
from twin.plant.profile import DrumSchedule


@dataclass
class Equilibrium:
    """The static equilibrium at t = 0 (drum and rotors held at zero)."""

    qpos: np.ndarray               # coordinates, MuJoCo qpos order
    current_a: np.ndarray          # q-axis current holding each rotor, A
    drum_torque_n_m: float         # drum servo holding torque, N m
    tension_n: np.ndarray          # load-cell tensions, N


class Plant(Protocol):
    """A plant the sampled loop can drive, one control period at a time.

    Order at each sample k (the loop's): ``measure()`` (the state at t_k, with the model as it
    was over the previous period), ``apply(k)`` (the sample's drum reference, rope lengths,
    winding disturbance and fault values), the controller, ``set_currents(u)``; the inputs
    are then held over the period."""

    p: PlantParams
    period: float                  # control period T_s, s
    dt: float | None               # physics step, s (None: the ODE's adaptive or exact steps)
    steps_per_sample: int

    @property
    def ncoord(self) -> int: ...

    @property
    def measurement_rows(self) -> np.ndarray:
        """The (7, 2) buffer :meth:`measure` fills (``Measurements`` field order)."""

    def solve_equilibrium(self) -> Equilibrium: ...

    def reset(self, eq: Equilibrium, hold_current: bool) -> None: ...

    def prepare(self, drum: DrumSchedule, faults: FaultSchedule, brakes: bool) -> None:
        """Tabulate the run's per-sample schedules (called once per run, before sample 0)."""

    def apply(self, k: int) -> None:
        """Apply sample ``k``'s schedules."""

    def measure(self) -> Measurements:
        """The sensors now, into a reused record."""

    def sense(self) -> Measurements:
        """Like :meth:`measure`, between periods (outside the sampled loop)."""

    def set_currents(self, i_cmd: np.ndarray) -> None: ...

    def positions(self) -> tuple[float, float, float]:
        """(skip position m, skip roll rad, drum angle rad) now."""

    def coordinates(self) -> np.ndarray:
        """All generalized coordinates now (a view; copy to keep)."""

    def describe(self) -> dict:
        """What to add to a run's ``meta`` (the plant's name, its integration settings)."""

    def run(self, on_sample: Callable[[int], None], k0: int, k1: int) -> None:
        """Advance from sample ``k0`` to ``k1``, calling ``on_sample(k)`` at each sample
        instant; raises ``SimulationDiverged`` if the state blows up."""
