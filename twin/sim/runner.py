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
from twin.sim.loop import ChunkHook, SampledLoop, run_loop
from twin.sim.rollout import Rollout

PLANTS = ("mujoco", "ode")


def make_plant(p: PlantParams, plant: str = "mujoco", **options: Any) -> Plant:
    """The MuJoCo twin (``"mujoco"``, time step from ``p``) or the analytic ODE (``"ode"``;
    ``method=`` as :class:`~twin.plant.ode_plant.OdePlant`)."""
    if plant == "mujoco":
        return MujocoPlant.from_params(p)
    if plant == "ode":
        return OdePlant(p, **options)
    raise BadInput("plant", f"must be one of {', '.join(PLANTS)} (got {plant!r})")


def check_run(p: PlantParams, controller: Controller | None, faults: Iterable[Fault],
              duration_s: float, seed: int, plant: str) -> list[Fault]:
    """Refuse what cannot run, naming the field, before anything is built."""
    require_params(p)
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
        on_chunk: ChunkHook | None = None, chunk_s: float = 0.25,
        **plant_options: Any) -> Rollout:
    """Run ``controller`` on a new plant for ``duration_s`` from the static equilibrium and
    return the record. The same inputs and seed give identical results, in any thread.
    ``on_chunk(record, k0, k1)`` is called every ``chunk_s`` simulated seconds
    (:func:`~twin.sim.loop.run_loop`; live streams and progress bars)."""
    faults = check_run(p, controller, faults, duration_s, seed, plant)
    chunk = 1
    if on_chunk is not None:
        if not callable(on_chunk):
            raise BadInput("on_chunk", f"must be callable (got {type(on_chunk).__name__})")
        if isinstance(chunk_s, bool) or not isinstance(chunk_s, int | float) or \
                not math.isfinite(chunk_s) or chunk_s <= 0:
            raise BadInput("chunk_s", f"must be a positive number of seconds (got "
                                      f"{chunk_s!r})")
        chunk = max(1, int(round(chunk_s / p.control_period_s)))
    loop = SampledLoop(make_plant(p, plant, **plant_options), controller, faults, duration_s,
                       seed, meta, telemetry_keys)
    return run_loop(loop, on_chunk, chunk)
