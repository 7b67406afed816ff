"""Running a controller on a plant: build the plant, check the run, drive the sampled loop."""

from __future__ import annotations

import math
from collections.abc import Iterable
from typing import Any

from controllers.base import Controller, check_controller
from twin.errors import BadInput
from twin.plant.base import Plant
from twin.plant.faults import Fault
from twin.plant.mujoco_plant import MujocoPlant
from twin.plant.ode_plant import OdePlant
from twin.plant.params import PlantParams, require_params
from twin.plant.profile import Estop, Event, LoadChange, Profile, check_operations
from twin.sim.loop import ChunkHook, SampledLoop, run_loop
from twin.sim.rollout import Rollout

PLANTS = ("mujoco", "ode")


def make_plant(p: PlantParams, plant: str = "mujoco", profile: Profile | None = None,
               **options: Any) -> Plant:
    """The MuJoCo twin (``"mujoco"``, time step from ``p`` for the shortest rope of
    ``profile``, default the parameter set's trapezoid) or the analytic ODE (``"ode"``;
    ``method=`` as :class:`~twin.plant.ode_plant.OdePlant`)."""
    if plant == "mujoco":
        if profile is None:
            return MujocoPlant.from_params(p)
        return MujocoPlant.from_params(p, wound_m=max(profile.travel_range_m()[1], 0.0))
    if plant == "ode":
        return OdePlant(p, **options)
    raise BadInput("plant", f"must be one of {', '.join(PLANTS)} (got {plant!r})")


def check_run(p: PlantParams, controller: Controller | None, faults: Iterable[Fault],
              duration_s: float, seed: int, plant: str, profile: Profile | None = None,
              events: Iterable[Event] = ()) -> list[Fault]:
    """Refuse what cannot run, naming the field, before anything is built."""
    require_params(p)
    if profile is not None and not isinstance(profile, Profile):
        raise BadInput("profile", f"must be a twin.Profile (got {type(profile).__name__})")
    if isinstance(events, Estop | LoadChange):
        events = [events]
    check_operations(p, profile,
                     tuple(events), duration_s if isinstance(duration_s, int | float) and
                     not isinstance(duration_s, bool) else None)
    if plant not in PLANTS:
        raise BadInput("plant", f"must be one of {', '.join(PLANTS)} (got {plant!r})")
    if isinstance(duration_s, bool) or not isinstance(duration_s, int | float) or \
            not math.isfinite(duration_s) or duration_s <= 0:
        raise BadInput("duration_s", f"must be a positive number of seconds (got "
                                     f"{duration_s!r})")
    if round(duration_s / p.control_period_s) < 1:
        raise BadInput("duration_s", f"{duration_s!r} s is shorter than one control period "
                                     f"({p.control_period_s:g} s)")
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise BadInput("seed", f"must be an integer >= 0 (got {seed!r})")
    if controller is not None:
        try:
            check_controller(controller)
        except TypeError as e:
            raise BadInput("controller", str(e)) from None
    if isinstance(faults, Fault):
        faults = [faults]
    out = list(faults)
    for i, f in enumerate(out):
        if not isinstance(f, Fault):
            raise BadInput(f"faults[{i}]", f"must be a twin.Fault (got {type(f).__name__})")
        f.validate(duration_s, f"faults[{i}]")
    return out


def run(p: PlantParams, controller: Controller, faults: Iterable[Fault] = (),
        duration_s: float = 12.0, seed: int = 0, plant: str = "mujoco",
        meta: dict[str, Any] | None = None, telemetry_keys: dict[str, int] | None = None,
        profile: Profile | None = None, events: Iterable[Event] = (),
        on_chunk: ChunkHook | None = None, chunk_s: float = 0.25,
        **plant_options: Any) -> Rollout:
    """Run ``controller`` on a new plant for ``duration_s`` from the static equilibrium and
    return the record; ``profile`` (default: the parameter set's trapezoid) and ``events``
    as ``twin.plant.profile``. The same inputs and seed give identical results, in any
    thread. ``on_chunk(record, k0, k1)`` is called every ``chunk_s`` simulated seconds
    (:func:`~twin.sim.loop.run_loop`; live streams and progress bars)."""
    events = tuple([events] if isinstance(events, Estop | LoadChange) else events)
    faults = check_run(p, controller, faults, duration_s, seed, plant, profile, events)
    chunk = 1
    if on_chunk is not None:
        if not callable(on_chunk):
            raise BadInput("on_chunk", f"must be callable (got {type(on_chunk).__name__})")
        if isinstance(chunk_s, bool) or not isinstance(chunk_s, int | float) or \
                not math.isfinite(chunk_s) or chunk_s <= 0:
            raise BadInput("chunk_s", f"must be a positive number of seconds (got "
                                      f"{chunk_s!r})")
        chunk = max(1, int(round(chunk_s / p.control_period_s)))
    loop = SampledLoop(make_plant(p, plant, profile, **plant_options), controller, faults,
                       duration_s, seed, meta, telemetry_keys, profile, events)
    return run_loop(loop, on_chunk, chunk)
