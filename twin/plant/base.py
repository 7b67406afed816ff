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

    meas: Measurements             # the record :meth:`measure` fills (reused)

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

    def bind_records(self, raw: np.ndarray, min_force: np.ndarray, u: np.ndarray,
                     q: np.ndarray, frames: np.ndarray, frame_every: int, limit: float,
                     telemetry: np.ndarray) -> None:
        """The run's record arrays (measurement rows (n, 7, 2), smallest element force (n,),
        current commands (n, 2), positions (n, 3), coordinate frames, the telemetry block
        (n, width), width 0 for none) and the tension beyond which it has diverged, for
        :meth:`open_sample` and :meth:`close_sample`."""

    def open_sample(self, k: int) -> bool:
        """Sample ``k``'s start: :meth:`measure` into :attr:`meas`, its rows into
        ``raw[k]``, the smallest element force into ``min_force[k]``; False if a tension's
        magnitude is not below the limit."""

    def close_sample(self, k: int, a: float, b: float, ca: float, cb: float,
                     telemetry: np.ndarray) -> None:
        """Sample ``k``'s end: currents ``ca``, ``cb`` (A, within the limit) to the drives;
        ``(a, b)`` (the commands as returned) into ``u[k]``, :meth:`positions` into ``q[k]``,
        every ``frame_every`` samples :meth:`coordinates` into ``frames``, the controller's
        ``telemetry`` row into the telemetry block."""

    def positions(self) -> tuple[float, float, float]:
        """(skip position m, skip roll rad, drum angle rad) now."""

    def coordinates(self) -> np.ndarray:
        """All generalized coordinates now (a view; copy to keep)."""

    def describe(self) -> dict:
        """What to add to a run's ``meta`` (the plant's name, its integration settings)."""

    def run(self, on_sample: Callable[[int], None], k0: int, k1: int) -> None:
        """Advance from sample ``k0`` to ``k1``, calling ``on_sample(k)`` at each sample
        instant; raises ``SimulationDiverged`` if the state blows up."""


class RecordsInPython:
    """:meth:`Plant.bind_records`, :meth:`Plant.open_sample` and :meth:`Plant.close_sample`
    from the plant's :meth:`Plant.measure`, ``min_segment_force``, :meth:`Plant.set_currents`,
    :meth:`Plant.positions` and :meth:`Plant.coordinates` (the ODE plant; the MuJoCo plant
    has them compiled, ``twin.plant.kernels``)."""

    def bind_records(self, raw: np.ndarray, min_force: np.ndarray, u: np.ndarray,
                     q: np.ndarray, frames: np.ndarray, frame_every: int, limit: float,
                     telemetry: np.ndarray) -> None:
        self._records = (raw, min_force, u, q, frames, frame_every, limit, telemetry)

    def open_sample(self, k: int) -> bool:
        raw, min_force, _, _, _, _, limit, _ = self._records
        y = self.measure()
        raw[k] = self.measurement_rows
        min_force[k] = self.min_segment_force()
        t0, t1 = y.tension_n.tolist()
        return abs(t0) < limit and abs(t1) < limit

    def close_sample(self, k: int, a: float, b: float, ca: float, cb: float,
                     telemetry: np.ndarray) -> None:
        _, _, u, q, frames, every, _, block = self._records
        self.set_currents(np.array([ca, cb]))
        u[k] = a, b
        q[k] = self.positions()
        if k % every == 0:
            frames[k // every] = self.coordinates()
        if block.shape[1]:
            block[k] = telemetry
