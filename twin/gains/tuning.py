"""Fair gain tuning: the same method and rollout budget for every controller, on condition 1
(no faults) only. Conditions 2-4 then run with the gains unchanged.

Method: a scrambled Sobol sample (scipy.stats.qmc) of ``budget`` points in a box of log-scaled
gains around each controller's hand design (which is scored too, as the starting point), each
point scored by 12 s lab rollouts on condition 1 with a tuning seed (1) that differs from the
evaluation seed (0) of ``table2``; the best point wins. Objective: the worst rms of the
tension difference (N) over the EMA torque constant at 0.5, 1 and 2 times nominal (the
controller keeps its nominal design model): a symmetric 6 dB gain margin. A run that diverges
or leaves the 10 % band scores infinity. Without the margin, nominal-only tuning picked gains
at the edge of stability, which went unstable late in the hoist (short, stiff rope) once a
fault changed the loop (measured on an earlier twin whose drivetrain friction was too soft:
PID and AFSMC oscillating to > 100 N in conditions 2-4).
Every controller gets the same budget and the same number of tuned gains (four). For AFODST
the fault indicator (its friction dead band and the allocation's scale) is calibrated before
the search on the hand design's condition-1 run (no fault information is used,
:func:`calibrated_indicator`) and kept for every candidate, so the stored gains are the ones
scored.

Reproduce the stored defaults with ``hoist-twin tune --output FILE`` (compare with
``twin/gains/tuned_gains.json``; replacing that file is a maintainer step, twin.gains.store).

Robust tuning (``tune --robust`` and/or ``--scenarios FILE.toml ...``, written only to
``--output``: the stored defaults stay the fair condition-1 ones) adds fault scenarios to the
same objective: each candidate also runs every fault scenario once (nominal torque constant),
and its score is the worst over all runs of the chosen metric (``--objective rms``, N, or
``max-ratio``, max |dF|/F_avg); a run that diverges or leaves the band still scores infinity.
The built-in set (:data:`ROBUST_SCENARIOS`) is one fault of each kind on both sides with
windows and magnitudes unlike the paper's conditions 2-4, so ``table2`` stays a test on unseen
faults.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from concurrent.futures import Executor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from scipy.stats import qmc

from controllers import AfodstGains, registry
from controllers.lmi import observer_matrix, solve_observer_lmi
from twin.errors import SimulationDiverged
from twin.gains.factory import preset_mapped, with_indicator
from twin.gains.scaling import force_scale, get_path, plant_scale, scaled, with_point
from twin.gains.store import stored_gains, write_gains_file
from twin.plant.faults import Fault
from twin.plant.params import PRESETS, PlantParams, design_model
from twin.plant.profile import hoist_distance
from twin.pool import process_pool
from twin.sim.metrics import json_value, tension_metrics
from twin.sim.runner import run

TUNING_SEED = 1
DEFAULT_BUDGET = 64   # a power of two keeps the Sobol sample balanced


def space(name: str) -> dict[str, tuple[float, float]]:
    """The log-uniform search box of ``name`` (the registry's)."""
    return dict(registry.get(name).search_space)


_LMI_W: dict[str, Any] = {}


def base_gains(name: str) -> Any:
    """The hand design: the starting point of the search box. For AFODST the observer's W of
    the Theorem-1 LMI is solved once here (the observer gains are not tuned)."""
    spec = registry.get(name)
    if not isinstance(spec.gains_type, type) or spec.gains_type is not AfodstGains:
        return spec.gains_type()
    g = AfodstGains()
    if "w" not in _LMI_W:
        p = PRESETS["lab"]
        a = observer_matrix(p.motor_inertia_kg_m2, p.motor_damping_n_m_s_rad)
        _LMI_W["w"] = solve_observer_lmi(a, np.array(g.observer.alpha), g.observer.sigma)
    return dataclasses.replace(g, lmi_w=tuple(map(tuple, _LMI_W["w"].tolist())))


def build(name: str, p: PlantParams, gains: Any):
    return registry.get(name).build(design_model(p), gains)


GAIN_MARGIN_FACTORS = (1.0, 0.5, 2.0)
METRICS = {"rms": "rms_n", "max-ratio": "max_ratio"}


@dataclass(frozen=True)
class FaultScenario:
    """One fault run of a robust-tuning objective: ``faults`` over ``duration_s`` on
    ``params`` (None: the tuning preset's)."""

    label: str
    faults: tuple[Fault, ...]
    duration_s: float = 12.0
    params: PlantParams | None = None


# One fault of each kind, both sides, away from the paper's windows (2.5-4 s, 8.2-10.1 s) and
# magnitudes (z_mulf 0.3/0.6/1 with 0.1 N m resistance on the right): table2 stays unseen.
ROBUST_SCENARIOS = (
    FaultScenario("left efficiency 0.5, 4-7 s", (Fault("left", "efficiency", 0.5, 4.0, 7.0),)),
    FaultScenario("right resistance 0.15 N m, 5-6.5 s",
                  (Fault("right", "resistance", 0.15, 5.0, 6.5),)),
    FaultScenario("right stuck, 6-7 s", (Fault("right", "stuck", 0.0, 6.0, 7.0),)),
    FaultScenario("left transmission 0.8, 3-5 s", (Fault("left", "transmission", 0.8, 3.0, 5.0),)),
)


def objective(name: str, gains: Any, p: PlantParams, seed: int = TUNING_SEED,
              duration_s: float = 12.0, scenarios: tuple[FaultScenario, ...] = (),
              metric: str = "rms") -> float:
    """Worst ``metric`` of dF on condition 1 over the torque-constant factors and over the
    fault ``scenarios`` (nominal torque constant); inf if any run diverges or leaves the
    10 % band. The controller is always designed for ``p``."""
    key = METRICS[metric]
    runs = [(p.replace(motor_flux_wb=p.motor_flux_wb * f), [], duration_s)
            for f in GAIN_MARGIN_FACTORS]
    runs += [(sc.params or p, list(sc.faults), sc.duration_s) for sc in scenarios]
    worst = 0.0
    for plant, faults, duration in runs:
        try:
            r = run(plant, build(name, p, gains), faults, duration, seed)
        except (SimulationDiverged, ValueError, FloatingPointError):
            return math.inf
        m = r.metrics()
        if not (math.isfinite(m[key]) and m["within_regulation"]):
            return math.inf
        worst = max(worst, m[key])
    return worst


@dataclass(frozen=True)
class Objective:
    """What a candidate is scored on (picklable, for process pools)."""

    preset: str = "lab"
    scenarios: tuple[FaultScenario, ...] = ()
    metric: str = "rms"
    duration_s: float = 12.0

    def __call__(self, name: str, gains: Any) -> float:
        return objective(name, gains, PRESETS[self.preset], duration_s=self.duration_s,
                         scenarios=self.scenarios, metric=self.metric)

    def describe(self) -> str:
        head = (f"worst {self.metric} over condition 1 ({self.duration_s:g} s) at K_t x "
                f"{', '.join(f'{f:g}' for f in GAIN_MARGIN_FACTORS)}")
        if self.scenarios:
            head += " and the fault scenarios: " + "; ".join(sc.label for sc in self.scenarios)
        return head


INDICATOR_QUANTILE = 0.999       # of a healthy EMA's |f_hat_2|: the friction dead band
MEDIUM_FAULT_FRACTION = 0.1      # a 'medium' fault: an excess of 10 % of the band, held for tau
# rad/s^2: a dead band no residual reaches, which holds the allocation at 0.5 (gains are
# finite numbers, so not inf; the run is bitwise the one with an infinite band)
HELD_DEADBAND = 1e30


def calibrated_indicator(gains: AfodstGains, p: PlantParams, duration_s: float = 12.0,
                         profile: Any = None, events: tuple = ()) -> AfodstGains:
    """``gains`` with the fault indicator calibrated on a condition-1 run of ``duration_s``
    (tuning seed, after the first 2 s; no fault information; the drum ``profile`` and
    ``events`` of a scenario, default the parameter set's trapezoid): the dead band is the
    INDICATOR_QUANTILE of both EMAs' |f_hat_2| (the drivetrain friction bound, see
    controllers/observer.py) and the
    allocation's 'medium' level is MEDIUM_FAULT_FRACTION of the band integrated over the
    indicator time. Both were fixed before tuning and are not tuned (condition 1 has no fault
    to tune them on)."""
    tau = gains.observer.indicator_time_s
    if not tau > 0:
        raise ValueError("the calibrated indicator needs indicator_time_s > 0")
    r = run(p, build("afodst", p, gains), [], duration_s, TUNING_SEED, profile=profile,
            events=events)
    band = float(np.quantile(np.abs(r.telemetry["fault_estimate"][2000:]), INDICATOR_QUANTILE))
    return with_indicator(gains, band, MEDIUM_FAULT_FRACTION * tau * band)


def _evaluate(args: tuple[str, Any, dict, Objective]) -> float:
    name, base, point, spec = args
    return spec(name, with_point(base, point))


def _score_all(fn: Callable[[Any], float], jobs: list, executor: Executor | None,
               progress: Callable[[int, int], None] | None) -> list[float]:
    """Score ``jobs`` with ``fn`` on ``executor`` (a 2-process pool if None), in order."""
    own = executor is None
    ex = executor or process_pool(2)
    try:
        scores = []
        for i, score in enumerate(ex.map(fn, jobs)):
            scores.append(score)
            if progress:
                progress(i + 1, len(jobs))
        return scores
    finally:
        if own:
            ex.shutdown()


def candidates(name: str, budget: int, seed: int = 0) -> list[dict[str, float]]:
    box = space(name)
    sobol = qmc.Sobol(d=len(box), scramble=True, seed=seed)
    u = sobol.random(budget)
    out = []
    for row in u:
        point = {}
        for x, (path, (lo, hi)) in zip(row, box.items(), strict=True):
            point[path] = float(math.exp(math.log(lo) + x * (math.log(hi) - math.log(lo))))
        out.append(point)
    return out


class _LogObjective:
    """Picklable objective over log-gains for scipy's differential evolution."""

    def __init__(self, name: str, base: Any, spec: Objective):
        self.name, self.base, self.spec = name, base, spec

    def __call__(self, x: np.ndarray) -> float:
        point = {path: float(math.exp(v)) for path, v in zip(space(self.name), x, strict=True)}
        score = _evaluate((self.name, self.base, point, self.spec))
        return score if math.isfinite(score) else 1e6     # DE needs finite values


def tune_de(name: str, base: Any, budget: int, spec: Objective, executor: Executor | None,
            progress: Callable[[int, int], None] | None) -> tuple[dict[str, float], float, int]:
    """scipy.optimize.differential_evolution over the same log box, with the executor's map
    as ``workers``; population 2 x dims, as many generations as the budget allows (the
    initial population counts), no polishing: ``budget`` evaluations at most."""
    from scipy.optimize import differential_evolution

    box = space(name)
    bounds = [(math.log(lo), math.log(hi)) for lo, hi in box.values()]
    pop = 2 * len(box)
    generations = max(0, budget // pop - 1)
    own = executor is None
    ex = executor or process_pool(2)
    done = [0]

    def mapper(fn, xs):
        out = list(ex.map(fn, xs))
        done[0] += len(out)
        if progress:
            progress(min(done[0], budget), budget)
        return out
    try:
        res = differential_evolution(_LogObjective(name, base, spec), bounds, popsize=2,
                                     maxiter=generations, seed=0, polish=False, init="sobol",
                                     updating="deferred", workers=mapper, tol=0.0)
    finally:
        if own:
            ex.shutdown()
    point = {path: float(math.exp(v)) for path, v in zip(box, res.x, strict=True)}
    score = float(res.fun) if res.fun < 1e6 else math.inf
    return point, score, int(res.nfev)


def tune(name: str, budget: int = DEFAULT_BUDGET, preset: str = "lab",
         executor: Executor | None = None,
         progress: Callable[[int, int], None] | None = None,
         method: str = "sobol", spec: Objective | None = None) -> dict[str, Any]:
    """Tune one controller; returns {'gains', 'objective_rms_n', 'budget', ...}.
    ``method``: "sobol" (the stored defaults' method) or "de" (differential evolution).
    ``spec``: the objective (default: the fair condition-1 one on ``preset``); with fault
    scenarios or another metric, 'objective_rms_n' holds that objective's value."""
    spec = spec or Objective(preset)
    base = base_gains(name)
    result: dict[str, Any] = {}
    if name == "afodst":
        base = calibrated_indicator(base, PRESETS[spec.preset])
        result["indicator_deadband"] = base.observer.indicator_deadband
        result["indicator_ref"] = base.indicator_ref
    start = _evaluate((name, base, {}, spec))
    if method == "de":
        point, score, evaluations = tune_de(name, base, budget, spec, executor, progress)
        finite = None                       # DE sees out-of-band runs only as a penalty
    else:
        points = candidates(name, budget)
        scores = _score_all(_evaluate, [(name, base, pt, spec) for pt in points], executor,
                            progress)
        best = int(np.argmin(scores))
        point, score = points[best], scores[best]
        evaluations, finite = len(points), int(np.isfinite(scores).sum())
    if not score < start:                   # never return worse than the starting point
        point, score = {}, start
    gains = with_point(base, point)
    if spec != Objective(spec.preset):
        result["objective"] = spec.describe()
    result.update({"method": method, "objective_rms_n": score, "start_objective_rms_n": start,
                   "budget": budget, "evaluations": evaluations, "finite": finite,
                   "tuned": point, "gains": registry.identity_dict(gains)})
    return result


PRESET_BUDGET = 8


def hoist_cycle_s(p: PlantParams) -> float:
    """Length of the preset's hoisting profile plus 2 s of settling, s."""
    t = np.arange(0.0, 10_000.0, 0.1)
    _, v, _ = hoist_distance(p, t)
    moving = t[v > 0]
    return float(moving[-1] + 2.0) if len(moving) else 12.0


def _evaluate_scale(args: tuple[str, Any, float, str]) -> float:
    name, gains, factor, preset = args
    p = PRESETS[preset]
    try:
        r = run(p, build(name, p, scaled(name, gains, factor, force_scale(p))), [],
                hoist_cycle_s(p), TUNING_SEED)
    except (SimulationDiverged, ValueError, FloatingPointError):
        return math.inf
    m = r.metrics()
    return m["rms_n"] if m["within_regulation"] and math.isfinite(m["rms_n"]) else math.inf


def tune_preset_scale(name: str, preset: str, budget: int = PRESET_BUDGET,
                      executor: Executor | None = None,
                      progress: Callable[[int, int], None] | None = None) -> dict[str, Any]:
    """The tension-loop scale factor that maps the stored lab gains onto ``preset``: the
    frequency-ratio rule (:func:`plant_scale`) and a 1-D Sobol sample of ``budget`` factors
    from 1/3 to 300 times it, each scored by the rms of dF over one no-fault hoisting cycle
    (condition 1 only; a run leaving the band scores infinity). A full re-tune of every gain
    on a 100 s deep-shaft cycle would cost ~45 min per controller."""
    p = PRESETS[preset]
    gains = stored_gains(name) or base_gains(name)
    s0 = plant_scale(p)
    u = qmc.Sobol(d=1, scramble=True, seed=0).random(budget)[:, 0]
    factors = [s0] + [float(s0 * 10 ** (math.log10(1 / 3) + x * math.log10(900))) for x in u]
    scores = _score_all(_evaluate_scale, [(name, gains, f, preset) for f in factors],
                        executor, progress)
    best = int(np.argmin(scores))
    return {"scale": factors[best], "frequency_ratio_scale": s0, "force_scale": force_scale(p),
            "objective_rms_n": scores[best], "start_objective_rms_n": scores[0],
            "budget": budget, "finite": int(np.isfinite(scores[1:]).sum()),
            "duration_s": hoist_cycle_s(p)}


def friction_bound(p: PlantParams) -> float:
    """The largest observer residual a healthy EMA produces from its drivetrain friction,
    F_c / J_hs (rad/s^2; controllers/observer.py): an independent check of the calibrated
    dead band."""
    return p.drivetrain_friction_n_m / p.motor_inertia_kg_m2


def calibrate_preset_indicator(preset: str, scale: float | None = None,
                               duration_s: float | None = None) -> dict[str, Any]:
    """AFODST's fault indicator calibrated on ``preset`` the way the lab's is
    (:func:`calibrated_indicator`: the INDICATOR_QUANTILE of the healthy |f_hat_2| after the
    first 2 s, and MEDIUM_FAULT_FRACTION of it held for the indicator time), on the preset's
    own no-fault hoisting cycle (:func:`hoist_cycle_s`, tuning seed) with the stored lab gains
    mapped at tension-loop ``scale`` (default: the stored scale; not the per-preset design,
    which carries its own calibration). The calibration run holds the
    allocation at 0.5 (dead band disabled), so it uses no fault information and does not
    depend on an earlier calibration; with mu = 0.5 and eta_hat = 1 every compensation rule
    weights -f_hat fully."""
    p = PRESETS[preset]
    g = (mapped_design("afodst", preset) if scale is None else
         scaled("afodst", stored_gains("afodst") or base_gains("afodst"), scale,
                force_scale(p)))
    held = with_indicator(g, HELD_DEADBAND, g.indicator_ref)
    duration = hoist_cycle_s(p) if duration_s is None else duration_s
    cal = calibrated_indicator(held, p, duration)
    return {"indicator_deadband": cal.observer.indicator_deadband,
            "indicator_ref": cal.indicator_ref, "friction_bound": friction_bound(p),
            "indicator_duration_s": duration, "indicator_quantile": INDICATOR_QUANTILE}


def _entries(results: dict[str, dict], command: str,
             command_key: str = "command") -> dict[str, dict]:
    """Per controller: its result, JSON-safe (a failed objective is null), and the command."""
    return {name: {**{k: json_value(v) for k, v in res.items()}, command_key: command}
            for name, res in results.items()}


def save_preset_scale(preset: str, results: dict[str, dict], command: str,
                      path: str | Path, command_key: str = "command") -> None:
    """Store tension-loop scale factors (and AFODST's calibrated indicator) for ``preset`` in
    the gains file ``path``, merged into the entries there, with the ``command`` under
    ``command_key`` (``indicator_command`` for an indicator-only calibration)."""
    write_gains_file(path, {}, presets={preset: _entries(results, command, command_key)})


def save(results: dict[str, dict], command: str, path: str | Path) -> None:
    """Store tuned gains in the gains file ``path`` (merged with other controllers' entries
    already there), each with the command that produced it. ``run --gains FILE`` reads it."""
    write_gains_file(path, _entries(results, command),
                     header={"method": __doc__.split("\n\n")[1].replace("\n", " "),
                             "tuning_seed": TUNING_SEED})


# ------------------------------------------------------------------ per-preset design
# The deep shaft's own scenarios the per-preset tuning scores every candidate on (built-in
# scenario names; the command line loads them, twin.io.scenario, and drops their faults):
# the hoisting cycle of the loaded skip and the full cycle (lowering the empty skip, 12 t
# loading, hoisting). An emergency stop and the EA mismatch would cost another ~60 % per
# candidate; they are measured on the result instead (docs/deep_shaft.md).
PRESET_SCENARIOS = {"deep-shaft": ("deep_shaft_cycle.toml", "deep_shaft_full_cycle.toml")}
PRESET_DESIGN_BUDGET = 8      # Sobol points per controller (a power of two), plus the start
SCORING_SEGMENTS = 4          # rope segments per span while scoring (verified at the preset's)


@dataclass(frozen=True)
class PresetCase:
    """One no-fault run of the per-preset objective: ``params`` (the preset with the
    scenario's plant overrides) over ``duration_s`` with the scenario's drum ``profile``
    (None: the parameter set's trapezoid) and ``events``."""

    label: str
    params: PlantParams
    duration_s: float
    profile: Any = None
    events: tuple = ()

    def at_segments(self, segments: int | None) -> PresetCase:
        if segments is None:
            return self
        return dataclasses.replace(self, params=self.params.replace(rope_segments=segments))


class _OutOfBand(Exception):
    """Raised from a run's chunk hook once |dF|/F_avg exceeds the band: the run would score
    infinity whatever follows, so it is stopped there (the same score, less compute)."""


def _stop_out_of_band(record: Any, k0: int, k1: int) -> None:
    # the run's own band test (both ropes slack counts as out), on the chunk just run
    if not tension_metrics(record.tension_n[k0:k1])["within_regulation"]:
        raise _OutOfBand


def case_max_ratio(name: str, gains: Any, case: PresetCase, seed: int = TUNING_SEED,
                   early_stop: bool = True) -> float:
    """max |dF|/F_avg of ``name`` with ``gains`` (used as given: the preset's design) on
    ``case``; inf if the run diverges or leaves the 10 % band (with ``early_stop`` the run is
    stopped at the first second that leaves it)."""
    p = case.params
    try:
        r = run(p, build(name, p, gains), [], case.duration_s, seed, profile=case.profile,
                events=case.events, on_chunk=_stop_out_of_band if early_stop else None,
                chunk_s=1.0)
    except (_OutOfBand, SimulationDiverged, ValueError, FloatingPointError):
        return math.inf
    m = r.metrics()
    return m["max_ratio"] if m["within_regulation"] else math.inf


@dataclass(frozen=True)
class PresetObjective:
    """The per-preset objective (picklable): the worst max |dF|/F_avg over ``cases`` at
    ``segments`` rope segments per span (None: the preset's); inf out of band or diverged."""

    cases: tuple[PresetCase, ...]
    segments: int | None = SCORING_SEGMENTS

    def per_case(self, name: str, gains: Any, stop_at_inf: bool = True) -> list[float]:
        out = []
        for case in self.cases:
            out.append(case_max_ratio(name, gains, case.at_segments(self.segments)))
            if stop_at_inf and not math.isfinite(out[-1]):
                break                      # the worst is already infinity
        return out

    def __call__(self, name: str, gains: Any) -> float:
        return max(self.per_case(name, gains))


def mapped_design(name: str, preset: str) -> Any:
    """The lab design mapped onto ``preset``: the stored lab gains with their tension loop
    time-scaled by the stored factor (else the frequency-ratio rule) and every gain in newtons
    scaled by the force ratio of the preset's nominal conveyance (:mod:`twin.gains.scaling`),
    with the registry's ``preset_design`` rules applied (AFSMC's designed leak). The centre
    of the per-preset search box and its starting point."""
    gains = preset_mapped(name, stored_gains(name) or base_gains(name), PRESETS[preset])
    return with_point(gains, dict(registry.get(name).preset_design))


def centred_candidates(name: str, centre: Any, budget: int,
                       seed: int = 0) -> list[dict[str, float]]:
    """``budget`` points of the lab's scrambled Sobol sample (:func:`candidates`, the same
    unit-cube points for every controller with four tuned gains), mapped into the registry's
    log box moved to be centred (geometrically) on ``centre``'s values: each gain spans the
    registry's ratio hi/lo, from centre / sqrt(hi/lo) to centre * sqrt(hi/lo)."""
    box = space(name)
    u = qmc.Sobol(d=len(box), scramble=True, seed=seed).random(budget)
    out = []
    for row in u:
        point = {}
        for x, (path, (lo, hi)) in zip(row, box.items(), strict=True):
            c = float(get_path(centre, path))
            if not c > 0:
                raise ValueError(f"{name}: {path} = {c} cannot centre a log box")
            half = 0.5 * math.log(hi / lo)
            point[path] = float(math.exp(math.log(c) + (2.0 * x - 1.0) * half))
        out.append(point)
    return out


def _evaluate_preset(args: tuple[str, Any, dict, PresetObjective]) -> float:
    name, centre, point, spec = args
    return spec(name, with_point(centre, point))


def preset_indicator(gains: AfodstGains, case: PresetCase) -> AfodstGains:
    """AFODST ``gains`` with the fault indicator calibrated the lab's way
    (:func:`calibrated_indicator`) on the no-fault ``case`` (its params, profile and
    duration), allocation held at 0.5 during the calibration run."""
    held = with_indicator(gains, HELD_DEADBAND, gains.indicator_ref)
    return calibrated_indicator(held, case.params, case.duration_s, case.profile, case.events)


def tune_preset(names: tuple[str, ...], preset: str, cases: tuple[PresetCase, ...],
                budget: int = PRESET_DESIGN_BUDGET, executor: Executor | None = None,
                progress: Callable[[int, int], None] | None = None,
                segments: int | None = SCORING_SEGMENTS,
                verify: bool = True) -> dict[str, dict[str, Any]]:
    """Per-preset designs by one procedure for every controller in ``names``: the mapped lab
    design (:func:`mapped_design`; AFODST's fault indicator calibrated on the first case at
    the preset's fidelity) is the start and the centre of a ``budget``-point Sobol sample
    (:func:`centred_candidates`, seed 0 for every controller); each point is scored by
    :class:`PresetObjective` on ``cases`` at ``segments`` rope segments; the best point wins
    unless the start scores better (AFODST's winner then gets its indicator calibrated again,
    on itself; the score is the search's, with the start's band). All controllers'
    candidates run in one map on
    ``executor`` (a 2-process pool if None). With ``verify``, the stored gains are re-scored on
    every case at the preset's own fidelity (``verified_max_ratio``, per case)."""
    spec = PresetObjective(cases, segments)
    centres: dict[str, Any] = {}
    info: dict[str, dict[str, Any]] = {}
    for name in names:
        centre = mapped_design(name, preset)
        info[name] = {}
        if name == "afodst":
            centre = preset_indicator(centre, cases[0])
            info[name] = {"indicator_deadband": centre.observer.indicator_deadband,
                          "indicator_ref": centre.indicator_ref,
                          "friction_bound": friction_bound(PRESETS[preset])}
        centres[name] = centre
    points = {name: [{}] + centred_candidates(name, centres[name], budget) for name in names}
    jobs = [(name, centres[name], pt, spec) for name in names for pt in points[name]]
    scores = _score_all(_evaluate_preset, jobs, executor, progress)
    out, finals = {}, {}
    for i, name in enumerate(names):
        mine = scores[i * (budget + 1):(i + 1) * (budget + 1)]
        best = int(np.argmin(mine))           # index 0, the start, wins ties
        point = points[name][best]
        gains = with_point(centres[name], point)
        if name == "afodst" and point:
            # the band is a quantile of the healthy residual of the controller that runs: the
            # winner's (the start's band grazed it without a fault, docs/deep_shaft.md)
            info[name]["start_indicator_deadband"] = info[name]["indicator_deadband"]
            gains = preset_indicator(gains, cases[0])
            info[name]["indicator_deadband"] = gains.observer.indicator_deadband
            info[name]["indicator_ref"] = gains.indicator_ref
        finals[name] = gains
        out[name] = {**info[name], "method": "sobol, centred on the mapped lab design",
                     "objective_max_ratio": mine[best], "start_objective_max_ratio": mine[0],
                     "budget": budget, "evaluations": budget + 1,
                     "finite": int(np.isfinite(mine).sum()), "segments": segments,
                     "cases": [c.label for c in cases], "tuned": point,
                     "gains": registry.identity_dict(gains)}
    if verify:
        full = PresetObjective(cases, None)
        vjobs = [(name, finals[name], {}, full) for name in names]     # the stored gains
        ex = executor or process_pool(2)
        try:
            verified = list(ex.map(_verify_preset, vjobs))
        finally:
            if executor is None:
                ex.shutdown()
        for name, per in zip(names, verified, strict=True):
            out[name]["verified_max_ratio"] = per
            out[name]["verified_segments"] = PRESETS[preset].rope_segments
    return out


def _verify_preset(args: tuple[str, Any, dict, PresetObjective]) -> list[float]:
    name, centre, point, spec = args
    return spec.per_case(name, with_point(centre, point), stop_at_inf=False)


def save_preset_designs(preset: str, results: dict[str, dict], command: str,
                        path: str | Path) -> None:
    """Store per-preset designs under ``presets.<preset>.<name>.design`` in the gains file
    ``path`` (merged: the scale entries there, the design's centre, are kept), each with the
    ``command`` that reproduces it. ``default_gains`` uses a stored design as given."""
    write_gains_file(path, {}, presets={preset: {
        name: {"design": {**{k: _json_tree(v) for k, v in res.items()}, "command": command}}
        for name, res in results.items()}})


def _json_tree(v: Any) -> Any:
    if isinstance(v, list):
        return [_json_tree(x) for x in v]
    return json_value(v)
