"""The Python API: one-call rollouts (:func:`simulate`) and a step-wise loop
(:class:`Simulation`) for custom outer loops and reinforcement learning.

Both validate like the command line (``BadInput`` naming the field), run on either plant with
one controller object, are deterministic for a given seed, and may be used from any number
of threads at once (each run owns its model and data; MuJoCo's control callback is routed by
``MjData``). A ``Simulation`` object itself belongs to one thread.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

import numpy as np

from controllers.base import Controller, Measurements
from twin.errors import BadInput, SimulationFailed
from twin.gains.factory import make_controller
from twin.plant.faults import Fault
from twin.plant.params import PlantParams
from twin.plant.profile import Event, Profile
from twin.sim.loop import ChunkHook, SampledLoop, real_numbers
from twin.sim.rollout import Rollout
from twin.sim.runner import check_meta, check_run, event_tuple, make_plant, run


def _controller(controller: Controller | str | None, params: PlantParams, gains: Any,
                optional: bool = False) -> Controller | None:
    if isinstance(controller, str):
        return make_controller(controller, params, gains)
    if gains is not None:
        raise BadInput("gains", "gains apply to a controller given by name; a controller "
                                "object carries its own")
    if controller is None and not optional:
        raise BadInput("controller", "is required (a name such as 'afodst', "
                                     "package.module:ClassName, or a controller object)")
    return controller


def simulate(params: PlantParams, controller: Controller | str, *,
             faults: Iterable[Fault] = (), duration_s: float = 12.0, seed: int = 0,
             plant: str = "mujoco", gains: Any = None,
             meta: dict[str, Any] | None = None, profile: Profile | None = None,
             events: Iterable[Event] = (), on_chunk: ChunkHook | None = None,
             chunk_s: float = 0.25) -> Rollout:
    """Run ``controller`` on the twin for ``duration_s`` seconds from the static equilibrium,
    sampled at 1 kHz, and return the :class:`~twin.sim.rollout.Rollout`.

    ``controller``: an object satisfying ``controllers.Controller``, or a name (registered,
    or ``package.module:ClassName``) built by :func:`make_controller` with ``gains``.
    ``plant``: ``"mujoco"`` (the twin) or ``"ode"`` (the analytic reference model).
    ``profile``: the drum's schedule, a :class:`twin.Profile` (trapezoid, s-curve or a
    replayed drum log; negative distances lower); default the parameter set's trapezoid
    (``hoist_*`` fields). ``events``: :class:`twin.Estop` and :class:`twin.LoadChange`
    events. ``on_chunk(rollout, k0, k1)``, if given, is called every ``chunk_s`` simulated
    seconds with the record filled up to sample ``k1`` (e.g. a ``twin.io.live.LiveView``,
    which streams the run to a rerun viewer as it goes); the results are the same without it.
    An exception raised by ``on_chunk`` (an early stop) propagates unchanged, carrying the
    record so far as ``.rollout``.
    Raises ``BadInput`` for invalid input (checked before anything runs: types, ranges, the
    physics step, step count and memory the run needs) and ``SimulationFailed`` if the run
    fails while running (``SimulationDiverged``: it blew up; ``ControllerFailed``: the
    controller raised or returned non-finite currents), carrying the record of what ran as
    ``.rollout``. Finite currents beyond +/- ``current_limit_a`` are clipped by the drive.

    >>> import twin
    >>> r = twin.simulate(twin.preset("lab"), "pid", duration_s=0.5)
    >>> r.samples_done, r.metrics()["within_regulation"]
    (500, True)
    >>> down = twin.Profile("s-curve", -0.2, speed_m_s=0.1, accel_m_s2=0.1, jerk_m_s3=0.5,
    ...                     start_s=0.1)
    >>> r = twin.simulate(twin.preset("lab"), "none", duration_s=1.0, profile=down,
    ...                   events=[twin.Estop(time=0.8, decel_m_s2=0.5, delay_s=0.05)])
    >>> round(float(r.skip_position_m[-1]), 2), r.metrics()["slack_s"]
    (-0.02, 0.0)
    """
    c = _controller(controller, params, gains)
    return run(params, c, faults, duration_s, seed, plant, meta, profile=profile,
               events=events, on_chunk=on_chunk, chunk_s=chunk_s)


class Simulation:
    """A run advanced one 1 kHz sample at a time.

    ``reset(seed=None)`` starts (again) from the static equilibrium and returns the first
    measurement; ``step(currents=None)`` holds ``currents`` (A, left and right; with a
    controller given, ``None`` lets the controller act) over one control period (zero-order
    hold) and returns the next measurement and an ``info`` dict; ``rollout()`` is the record
    so far. Stepping with a controller gives exactly the numbers of :func:`simulate`;
    ``profile`` and ``events`` as there.

    >>> import twin
    >>> sim = twin.Simulation(twin.preset("lab"), "pid", duration_s=0.01)
    >>> y = sim.reset()
    >>> while not sim.done:
    ...     y, info = sim.step()
    >>> sim.rollout().samples_done, round(info["time_s"], 6)
    (10, 0.01)
    """

    def __init__(self, params: PlantParams, controller: Controller | str | None = None, *,
                 faults: Iterable[Fault] = (), duration_s: float = 12.0, seed: int = 0,
                 plant: str = "mujoco", gains: Any = None,
                 meta: dict[str, Any] | None = None, profile: Profile | None = None,
                 events: Iterable[Event] = ()):
        self.controller = _controller(controller, params, gains, optional=True)
        self.events = event_tuple(events)
        self.faults = check_run(params, self.controller, faults, duration_s, seed, plant,
                                profile, self.events)
        check_meta(meta)
        self.profile = profile
        self.params, self.duration_s, self.seed, self.plant = params, duration_s, int(seed), plant
        self.meta = meta
        self._loop: SampledLoop | None = None

    @property
    def samples(self) -> int:
        """Samples in the run (``duration_s`` at the control period)."""
        return int(round(self.duration_s / self.params.control_period_s))

    @property
    def sample(self) -> int:
        """Samples done so far (the index of the next one)."""
        return self._loop.k if self._loop is not None else 0

    @property
    def time_s(self) -> float:
        return self.sample * self.params.control_period_s

    @property
    def done(self) -> bool:
        return self._loop is not None and self._loop.k >= self._loop.n

    def reset(self, seed: int | None = None) -> Measurements:
        """Start from the static equilibrium (with ``seed``, a new one for the winding
        disturbance and sensor noise) and return the measurement at t = 0."""
        if seed is not None:
            if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
                raise BadInput("seed", f"must be an integer >= 0 (got {seed!r})")
            self.seed = int(seed)
        loop = SampledLoop(make_plant(self.params, self.plant, self.profile), self.controller,
                           self.faults, self.duration_s, self.seed, self.meta,
                           profile=self.profile, events=self.events)
        self._loop = loop
        return loop.sense().copy()

    def step(self, currents: Any = None) -> tuple[Measurements, dict[str, Any]]:
        """Advance one sample; see the class docstring. Raises ``SimulationFailed`` (with
        the record so far as ``.rollout``) if the run blows up or the controller fails."""
        loop = self._loop
        if loop is None:
            raise RuntimeError("call reset() before step()")
        if loop.k >= loop.n:
            raise RuntimeError(f"the run has reached its duration ({self.duration_s:g} s); "
                               "call reset()")
        if currents is None:
            if self.controller is None:
                raise BadInput("currents", "are required: this Simulation has no controller")
            loop.currents = None
        else:
            u = real_numbers(currents)            # None: strings, complex, dicts, ragged
            if u is None or u.shape != (2,) or not np.all(np.isfinite(u)):
                raise BadInput("currents", f"must be two finite numbers, A (got {currents!r})")
            loop.currents = u
        k = loop.k
        try:
            loop.run_to(k + 1)
            y = loop.sense()
        except SimulationFailed as e:
            e.rollout = loop.finish(strict=False)
            raise
        info = {"sample": k + 1, "time_s": (k + 1) * loop.period,
                "currents_a": loop.u[k].copy(),
                "fault_injected": loop.rec.fault_injected[k].copy()}
        if loop.currents is None and self.controller is not None:
            info["telemetry"] = dict(getattr(self.controller, "telemetry", {}) or {})
        return y.copy(), info

    def rollout(self) -> Rollout:
        """The record of the samples run so far."""
        if self._loop is None:
            raise RuntimeError("call reset() first")
        return self._loop.finish(strict=False)
