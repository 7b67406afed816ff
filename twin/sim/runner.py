"""Running a controller on a plant: build the plant, check the run, drive the sampled loop.

:func:`check_run` is the one gate every run passes (``twin.simulate``, ``twin.Simulation``,
``hoist-twin run``, ``table2``, campaigns): types and ranges, then what the run would cost,
before anything is built. Resource bounds (refused as bad input naming the field):

* the physics step: at most ``MAX_STEPS_PER_SAMPLE`` MuJoCo steps per control period (the
  step follows the stiffest rope segment, so absurd stiffness or mass, or too many segments,
  would otherwise need millions of steps per sample); the same bound for the ODE plant when
  Coulomb friction makes it integrate adaptively;
* at most ``MAX_PHYSICS_STEPS`` MuJoCo steps per run (1.5-3.5 h of compute for the lab model);
* the run's records must fit in half of this machine's physical memory (``memory_budget``),
  estimated per sample by :func:`run_bytes`.
"""

from __future__ import annotations

import math
import numbers
import os
from collections.abc import Iterable, Sequence
from typing import Any, NamedTuple

import numpy as np

from controllers.base import Controller, check_controller
from twin.errors import BadInput
from twin.plant.base import Plant
from twin.plant.faults import ACTUATORS, Fault, FaultSchedule
from twin.plant.mujoco_plant import (
    MujocoPlant,
    choose_timestep,
    highest_frequency_rad_s,
    steps_for,
)
from twin.plant.ode_plant import OdePlant
from twin.plant.params import (
    FIELDS,
    MAX_STEPS_PER_SAMPLE,
    PRESETS,
    PlantParams,
    require_params,
)
from twin.plant.profile import Estop, Event, LoadChange, Profile, check_operations
from twin.sim.loop import ChunkHook, SampledLoop, run_loop
from twin.sim.rollout import Rollout

PLANTS = ("mujoco", "ode")
MAX_PHYSICS_STEPS = 10**9
# Peak memory of a run per control sample (records, per-sample model tables, the winding
# noise's temporaries), from tracemalloc over 1 s and 3 s AFODST runs (the registered
# controller with the most telemetry): MuJoCo lab 1.57 kB, deep shaft (16 segments) 3.59 kB,
# of which the per-sample rope table is 16 (8 N + 2) B; ODE lab 14.2 kB (scipy's LSODA work
# arrays, kept until the run ends because the loop pauses the cyclic collector). Measured
# with the operations records (issue 12) and AFODST's efficiency telemetry (issue 13); before
# them lab 1.31 kB and deep shaft 2.77 kB. Rounded up; tests/test_robust.py checks that the
# estimate covers the measured peak.
BYTES_PER_SAMPLE = {"mujoco": 2000, "ode": 24000}
BYTES_PER_TABLE_FLOAT = 16          # the per-sample rope table and its temporary


class RunFields(NamedTuple):
    """What the user calls each input of a run, for the messages: the API's names by
    default; the scenario keys or command-line flags when the run comes from those."""

    params: str = "params."
    duration: str = "duration_s"
    seed: str = "seed"
    plant: str = "plant"
    controller: str = "controller"
    faults: str = "faults"


API_FIELDS = RunFields()


def wound_m(profile: Profile | None) -> float | None:
    """The most rope ``profile`` winds onto the drum (None: the parameter set's trapezoid)."""
    return None if profile is None else max(profile.travel_range_m()[1], 0.0)


def make_plant(p: PlantParams, plant: str = "mujoco", profile: Profile | None = None,
               **options: Any) -> Plant:
    """The MuJoCo twin (``"mujoco"``, time step from ``p`` for the shortest rope of
    ``profile``, default the parameter set's trapezoid) or the analytic ODE (``"ode"``;
    ``method=`` as :class:`~twin.plant.ode_plant.OdePlant`)."""
    if plant == "mujoco":
        return MujocoPlant.from_params(p, wound_m=wound_m(profile))
    if plant == "ode":
        return OdePlant(p, **options)
    raise BadInput("plant", f"must be one of {', '.join(PLANTS)} (got {plant!r})")


def memory_budget() -> int:
    """Bytes a run's records may take: half of the physical memory (8 GiB if unknown)."""
    try:
        total = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (AttributeError, ValueError, OSError):
        total = 16 * 2**30
    return total // 2


def run_bytes(p: PlantParams, samples: int, plant: str) -> int:
    """Estimated peak memory of a run of ``samples`` control samples, bytes."""
    per = BYTES_PER_SAMPLE[plant]
    if plant == "mujoco":
        per += BYTES_PER_TABLE_FLOAT * (8 * p.rope_segments + 2)
    return samples * per


def _changed(p: PlantParams) -> list[str]:
    """The fields in which ``p`` differs from its preset (what the user set)."""
    base = PRESETS.get(p.preset_name)
    if base is None:
        return []
    return [n for n in FIELDS if getattr(p, n) != getattr(base, n)]


def _model_field(p: PlantParams, prefix: str) -> str:
    changed = _changed(p)
    if len(changed) == 1:
        return f"{prefix}{changed[0]}"
    if changed:
        return f"{prefix}({', '.join(changed)})"
    return prefix.rstrip(".") or "params"


def check_model(p: PlantParams, plant: str, prefix: str = "params.",
                wound: float | None = None) -> int:
    """Refuse a parameter set whose model cannot be built or would need more than
    ``MAX_STEPS_PER_SAMPLE`` physics steps per control period; return the steps per period
    (1 for the ODE, which has no fixed step). The stiffest mode comes from the compiled
    MJCF for both plants: they are built from the same parameters; ``wound``: the most
    rope the run winds (:func:`wound_m`), where the shortest rope is stiffest."""
    field = _model_field(p, prefix)
    try:
        w = highest_frequency_rad_s(p, wound)
        dt = choose_timestep(p, f"{prefix}timestep_s", wound)
    except BadInput:
        raise
    except (ValueError, np.linalg.LinAlgError) as e:
        # the XML compiler or the eigensolver gave up on these values (nesting depth, a
        # mass matrix that is not positive definite, ...)
        raise BadInput(field, f"the model cannot be built from these values: "
                              f"{str(e).splitlines()[0] if str(e) else type(e).__name__}"
                       ) from None
    if not (math.isfinite(w) and math.isfinite(dt) and dt > 0):
        raise BadInput(field, "the model's stiffest mode is not finite: check the stiffness "
                              "and mass values")
    steps = int(round(p.control_period_s / dt))
    # The ODE integrates exactly (expm) while no Coulomb friction acts, whatever the stiffness;
    # with friction its adaptive solver must resolve the stiffest mode much like MuJoCo's step
    # (a deep-shaft set at 6000 MuJoCo steps per period ran ~1 s of wall time per sample).
    # The cross-tree damping bound is MuJoCo's alone.
    adaptive = p.guide_friction_n > 0 or p.drivetrain_friction_n_m > 0
    stiff = steps if p.timestep_s > 0 else steps_for(w, p.control_period_s)
    if plant == "mujoco" and steps > MAX_STEPS_PER_SAMPLE and steps > stiff:
        raise BadInput(field, f"the damping of the elements joining MuJoCo's kinematic trees "
                              f"(load-cell links, drum-end catenary segments, EMA links) "
                              f"needs a physics step of {dt:.3g} s, {steps} steps per "
                              f"{p.control_period_s:g} s control period (at most "
                              f"{MAX_STEPS_PER_SAMPLE}; docs/validation.md): lower "
                              "link_damping_n_s_m, rope_damping_time_s or ema_damping_n_s_m, "
                              "set timestep_s, or run the ODE plant")
    if plant != "mujoco":
        steps = stiff
    if steps > MAX_STEPS_PER_SAMPLE and (plant == "mujoco" or adaptive):
        what = (f"needs a physics step of {dt:.3g} s, {steps} steps per" if plant == "mujoco"
                else f"would need ~{steps} steps of the ODE's adaptive solver (Coulomb "
                     f"friction) per")
        raise BadInput(field, f"the stiffest mode ({w / (2 * math.pi):.3g} Hz) {what} "
                              f"{p.control_period_s:g} s control period (at most "
                              f"{MAX_STEPS_PER_SAMPLE}); fewer rope_segments, a longer "
                              "shortest rope, or softer/heavier elements lower it")
    return steps if plant == "mujoco" else 1


def check_budget(p: PlantParams, duration_s: float, plant: str,
                 fields: RunFields = API_FIELDS, wound: float | None = None) -> int:
    """Refuse a run too short for one sample, or whose records or physics steps exceed the
    bounds (module docstring); return its number of samples."""
    n = round(duration_s / p.control_period_s)
    if n < 1:
        raise BadInput(fields.duration, f"{duration_s!r} s is shorter than one control period "
                                        f"({p.control_period_s:g} s)")
    need, budget = run_bytes(p, n, plant), memory_budget()
    if need > budget:
        longest = budget / run_bytes(p, 1, plant) * p.control_period_s
        raise BadInput(fields.duration, f"a {duration_s:g} s run is {n:.3g} samples, whose "
                                        f"records need ~{need / 2**30:.3g} GiB, more than "
                                        f"{budget / 2**30:.3g} GiB (half this machine's "
                                        f"memory): at most {longest:.4g} s on the {plant} "
                                        "plant")
    steps = check_model(p, plant, fields.params, wound)
    if n * steps > MAX_PHYSICS_STEPS:
        longest = MAX_PHYSICS_STEPS / steps * p.control_period_s
        raise BadInput(fields.duration, f"a {duration_s:g} s run needs {n * steps:.3g} physics "
                                        f"steps (at most {MAX_PHYSICS_STEPS:.0e}): at most "
                                        f"{longest:.4g} s at {steps} steps per sample")
    return n


def check_summed_resistance(p: PlantParams, faults: list[Fault], duration_s: float,
                            keys: list[str]) -> None:
    """Resistance faults on one EMA add up (``FaultSchedule.build``); their sum, as the run
    would apply it at its samples, must stay within the drive's peak torque K_t i_max, as a
    single fault's amplitude must (BadInput naming the last of the overlapping faults)."""
    mine = [i for i, f in enumerate(faults) if f.kind == "resistance"]
    if len(mine) < 2:
        return
    times = np.arange(round(duration_s / p.control_period_s)) * p.control_period_s
    total = FaultSchedule.build([faults[i] for i in mine], times).resistance
    peak = p.peak_torque_n_m
    for side, name in enumerate(ACTUATORS):
        k = int(np.argmax(np.abs(total[:, side])))
        if abs(total[k, side]) > peak:
            t = times[k]
            last = max((i for i in mine if faults[i].actuator == name and
                        faults[i].start <= t < faults[i].stop), key=lambda i: (faults[i].start, i))
            raise BadInput(f"{keys[last]}.magnitude",
                           f"the resistance faults on the {name} EMA add up to "
                           f"{abs(total[k, side]):.4g} N m at t = {t:g} s, beyond the drive's "
                           f"peak torque K_t i_max = {peak:.4g} N m")


def check_run(p: PlantParams, controller: Controller | None, faults: Iterable[Fault],
              duration_s: float, seed: int, plant: str, profile: Profile | None = None,
              events: Iterable[Event] = (), fields: RunFields = API_FIELDS,
              fault_keys: Sequence[str] | None = None, resources: bool = True) -> list[Fault]:
    """Refuse what cannot run, naming the field (``fields``; ``fault_keys`` names each fault),
    before anything is built: types, ranges, the profile and events against the parameter
    set, the faults against the run and the drive, and (with ``resources``) the run's physics
    step, step count and memory (module docstring). Returns the faults as a list."""
    require_params(p, fields.params.rstrip(".") or "params")
    if profile is not None and not isinstance(profile, Profile):
        raise BadInput("profile", f"must be a twin.Profile (got {type(profile).__name__})")
    if isinstance(events, Estop | LoadChange):
        events = [events]
    if isinstance(events, str | bytes) or not isinstance(events, Iterable):
        raise BadInput("events", f"must be a list of twin.Estop or twin.LoadChange (got "
                                 f"{type(events).__name__})")
    ok_duration = isinstance(duration_s, numbers.Real) and not isinstance(duration_s, bool)
    check_operations(p, profile, tuple(events), duration_s if ok_duration else None,
                     fields.params)
    if not isinstance(plant, str) or plant not in PLANTS:
        raise BadInput(fields.plant, f"must be one of {', '.join(PLANTS)} (got {plant!r})")
    if isinstance(duration_s, bool | np.bool_) or not isinstance(duration_s, numbers.Real) \
            or not math.isfinite(duration_s) or duration_s <= 0:
        raise BadInput(fields.duration, f"must be a positive number of seconds (got "
                                        f"{duration_s!r})")
    if isinstance(seed, bool | np.bool_) or not isinstance(seed, numbers.Integral) or seed < 0:
        raise BadInput(fields.seed, f"must be an integer >= 0 (got {seed!r})")
    if controller is not None:
        try:
            check_controller(controller)
        except TypeError as e:
            raise BadInput(fields.controller, str(e)) from None
    if isinstance(faults, Fault):
        faults = [faults]
    if isinstance(faults, str | bytes) or not isinstance(faults, Iterable):
        raise BadInput(fields.faults, f"must be a list of twin.Fault (got "
                                      f"{type(faults).__name__})")
    out = list(faults)
    keys = [fault_keys[i] if fault_keys is not None else f"{fields.faults}[{i}]"
            for i in range(len(out))]
    for f, key in zip(out, keys, strict=True):
        if not isinstance(f, Fault):
            raise BadInput(key, f"must be a twin.Fault (got {type(f).__name__})")
        f.validate(duration_s, key, p)
        if not covers_a_sample(f, p.control_period_s, duration_s):
            raise BadInput(f"{key}.stop", f"window [{f.start:g}, {f.stop:g}) s holds no control "
                                          f"sample (one every {p.control_period_s:g} s): the "
                                          "fault would never act")
    check_summed_resistance(p, out, float(duration_s), keys)
    if resources:
        check_budget(p, float(duration_s), plant, fields, wound_m(profile))
    elif round(duration_s / p.control_period_s) < 1:
        raise BadInput(fields.duration, f"{duration_s!r} s is shorter than one control period "
                                        f"({p.control_period_s:g} s)")
    return out


def covers_a_sample(f: Fault, period: float, duration_s: float) -> bool:
    """Whether a sample time k period (k < the run's samples) lies in ``f``'s window
    ``[start, stop)``, with the arithmetic of ``FaultSchedule.build``."""
    k = max(0, math.ceil(f.start / period))
    while k > 0 and (k - 1) * period >= f.start:
        k -= 1
    while k * period < f.start:
        k += 1
    return k < round(duration_s / period) and k * period < f.stop


def event_tuple(events: Any) -> Any:
    """``events`` (one event or an iterable of them) as a tuple; anything else unchanged, for
    :func:`check_run` to refuse naming ``events``."""
    if isinstance(events, Estop | LoadChange):
        return (events,)
    if isinstance(events, Iterable) and not isinstance(events, str | bytes):
        return tuple(events)
    return events


def check_meta(meta: Any) -> None:
    """``meta`` (extra entries for the record's ``meta``) is None or a dict with string keys."""
    if meta is not None and (not isinstance(meta, dict) or
                             not all(isinstance(k, str) for k in meta)):
        raise BadInput("meta", f"must be a dict with string keys, or None (got {meta!r:.60})")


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
    events = event_tuple(events)
    faults = check_run(p, controller, faults, duration_s, seed, plant, profile, events)
    check_meta(meta)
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
                       duration_s, int(seed), meta, telemetry_keys, profile, events)
    return run_loop(loop, on_chunk, chunk)
