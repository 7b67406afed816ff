"""``hoist-twin``: the command line (docs/cli.md). Exit codes: 0 success, 2 bad input (one line
on stderr naming the field or flag), 1 anything else (a diverged simulation included)."""

from __future__ import annotations

import argparse
import logging
import sys
import time
from concurrent.futures import CancelledError
from concurrent.futures.process import BrokenProcessPool
from importlib import metadata
from pathlib import Path
from typing import Any, NoReturn

from controllers import registry
from twin import files
from twin.errors import BadInput, JobInterrupted, SimulationFailed
from twin.gains import tuning
from twin.gains.factory import make_controller
from twin.io import outputs
from twin.io.scenario import Scenario
from twin.io.scenario import load as load_scenario
from twin.plant.faults import ACTUATORS, KINDS
from twin.plant.params import PRESETS, range_text, sources
from twin.sim.runner import RunFields, check_run
from twin.studies import table2
from twin.studies.campaign import (
    DEFAULT_CONTROLLERS,
    DEFAULT_CSV,
    DEFAULT_DURATION_S,
    DEFAULT_LOADS,
    DEFAULT_MAGNITUDES,
    DEFAULT_ONSETS,
    DEFAULT_WINDOW_S,
    CampaignSpec,
    figures,
    resolve_gains,
    run_campaign,
    summarize,
    summary_text,
    to_json,
)
from twin.studies.executors import make_executor


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:   # one line, exit 2 (CONTRACT)
        self.exit(2, f"{self.prog}: {message}\n")


def _scenario_flags(p: argparse.ArgumentParser, *, run: bool = False) -> None:
    p.add_argument("--scenario", metavar="FILE.toml", help="scenario file (TOML)")
    p.add_argument("--preset", choices=("lab", "deep-shaft"), help="parameter preset")
    if run:
        p.add_argument("--controller", metavar="NAME",
                       help=f"{', '.join(registry.names())}, or package.module:ClassName "
                            "(default afodst)")
        p.add_argument("--condition", type=int, choices=(1, 2, 3, 4),
                       help="inject the paper's condition-k faults")
        p.add_argument("--plant", choices=("mujoco", "ode"))
        p.add_argument("--duration", type=float, metavar="S", help="run length, s")
        p.add_argument("--seed", type=int, metavar="N")


def version() -> str:
    try:
        return metadata.version("hoist-twin")
    except metadata.PackageNotFoundError:      # run from a source tree without installing
        return "unknown"


def build_parser() -> argparse.ArgumentParser:
    ap = _Parser(prog="hoist-twin", description="Blair hoist rope-tension digital twin")
    ap.add_argument("--version", action="version", version=f"%(prog)s {version()}")
    sub = ap.add_subparsers(dest="command", required=True, parser_class=_Parser)
    run = sub.add_parser("run", help="headless closed-loop rollout")
    _scenario_flags(run, run=True)
    run.add_argument("--json", metavar="OUT.json", help="summary JSON ('-' = stdout)")
    run.add_argument("--trace", metavar="OUT.csv", help="per-sample CSV trace")
    run.add_argument("--record", metavar="OUT.rrd", help="rerun recording")
    run.add_argument("--gains", metavar="FILE.json", help="controller gains (tune --output)")
    t2 = sub.add_parser("table2", help="the paper's Table 2 on the twin")
    t2.add_argument("--json", metavar="OUT.json")
    t2.add_argument("--markdown", metavar="OUT.md")
    t2.add_argument("--figures", metavar="DIR")
    t2.add_argument("--record", metavar="DIR", help="one rerun recording per condition")
    t2.add_argument("--seed", type=int, default=0)
    t2.add_argument("--duration", type=float, default=12.0, metavar="S",
                    help="run length (default 12 s, the paper's)")
    va = sub.add_parser("validate", help="MJCF vs ODE validation")
    va.add_argument("--preset", choices=("lab", "deep-shaft"))
    va.add_argument("--json")
    mo = sub.add_parser("modes", help="natural frequencies (drum held, brakes on)")
    _scenario_flags(mo)
    mo.add_argument("--segments", type=int, metavar="N")
    mo.add_argument("--json", metavar="OUT.json")
    pa = sub.add_parser("params", help="resolved parameter set")
    _scenario_flags(pa)
    pa.add_argument("--json", metavar="OUT.json")
    ex = sub.add_parser("export-mjcf", help="standalone MJCF of the compiled plant")
    _scenario_flags(ex)
    ex.add_argument("--segments", type=int, metavar="N")
    ex.add_argument("-o", "--output", metavar="OUT.xml", default="-")
    tu = sub.add_parser("tune", help="fair gain tuning on condition 1 (same budget each), "
                                     "or robust tuning over fault scenarios")
    tu.add_argument("--controller", choices=(*registry.tuned_names(), "all"), default="all",
                    help="which controller to tune (default: all, each with the same budget)")
    tu.add_argument("--budget", type=int, default=None, metavar="N",
                    help="rollouts per controller (default 64)")
    tu.add_argument("--dry-run", action="store_true", help="print, do not write the gains")
    tu.add_argument("--output", metavar="FILE.json", default="tuned_gains.json",
                    help="gains file to write or update (for run --gains; default "
                         "%(default)s in the working directory)")
    tu.add_argument("--preset", choices=("lab", "deep-shaft"), default="lab",
                    help="lab: tune the gains; other: tune the scale of the lab gains")
    tu.add_argument("--method", choices=("sobol", "de"), default="sobol",
                    help="sobol search (the stored defaults) or differential evolution")
    tu.add_argument("--robust", action="store_true",
                    help="add the built-in fault scenarios (twin.gains.tuning.ROBUST_SCENARIOS)")
    tu.add_argument("--scenarios", nargs="+", metavar="FILE.toml",
                    help="add these scenario files' faults to the objective")
    tu.add_argument("--objective", choices=("rms", "max-ratio"), default="rms",
                    help="the metric whose worst value over all runs is minimized")
    add_campaign_parser(sub)
    be = sub.add_parser("bench", help="closed-loop speed against bare mj_step")
    be.add_argument("--json", metavar="OUT.json")
    return ap


def _scenario(args: argparse.Namespace) -> Scenario:
    flags: dict[str, Any] = {"preset": args.preset}
    for name in ("controller", "plant", "duration", "seed", "condition"):
        if hasattr(args, name):
            flags[name] = getattr(args, name)
    try:
        return load_scenario(args.scenario).with_flags(**flags)
    except BadInput as e:       # a value given on the command line is named by its flag
        if flags.get(e.field) is not None:
            raise BadInput(f"--{e.field}", str(e).split(": ", 1)[1]) from None
        raise


def _params(args: argparse.Namespace):
    sc = _scenario(args)
    p = sc.params()
    segments = getattr(args, "segments", None)
    if segments is not None:
        try:
            p = p.replace(rope_segments=segments)
        except BadInput as e:
            raise BadInput("--segments", str(e).split(": ", 1)[1]) from None
    return sc, p


def _run_fields(args: argparse.Namespace) -> RunFields:
    """The names of a run's inputs in messages: the flag when it was given, else the scenario
    key."""
    def name(flag: str, key: str) -> str:
        return f"--{flag}" if getattr(args, flag, None) is not None else key
    return RunFields(params="plant_overrides.", duration=name("duration", "duration"),
                     seed=name("seed", "seed"), plant=name("plant", "plant"),
                     controller=name("controller", "controller"), faults="faults")


def cmd_run(args: argparse.Namespace) -> int:
    from twin.api import simulate

    sc = _scenario(args)
    p = sc.params()
    field = "--controller" if args.controller else "controller"
    controller = make_controller(sc.controller, p, args.gains, field=field,
                                 gains_field="--gains")
    faults = check_run(p, controller, sc.fault_list(), sc.duration, sc.seed, sc.plant,
                       fields=_run_fields(args),
                       fault_keys=sc.fault_keys("--condition" if args.condition else "condition"))
    condition = sc.condition if sc.condition is not None else (None if sc.faults else 1)
    meta = {"controller": sc.controller, "condition": condition}
    try:
        r = simulate(p, controller, faults=faults, duration_s=sc.duration, seed=sc.seed,
                     plant=sc.plant, meta=meta)
    except SimulationFailed as e:
        return _run_failed(args, p, e)
    if args.record:
        from twin.io.recording import write_recording
        write_recording(r, args.record, p)
    summary = outputs.run_summary(r)
    if args.trace:
        outputs.write_trace(r, args.trace)
    if args.json:
        outputs.write_json(summary, args.json)
    human = sys.stderr if args.json == "-" else sys.stdout
    m = summary["metrics"]
    print(f"{sc.preset} / {sc.controller} / condition {condition}: "
          f"{summary['samples']} samples, dt {_dt(r.meta.get('timestep_s'))}", file=human)
    print(f"  static tensions  {summary['static_tension_n'][0]:.4f} N, "
          f"{summary['static_tension_n'][1]:.4f} N", file=human)
    print(f"  tension diff     rms {m['rms_n']:.4f} N   rss {m['rss_n']:.3f} N   "
          f"max {m['max_abs_n']:.4f} N", file=human)
    print(f"  max |dF|/F_avg   {100 * m['max_ratio']:.2f} %  "
          f"({'within' if m['within_regulation'] else 'OUTSIDE'} the 10 % band)", file=human)
    print(f"  wall {summary['wall_s']:.2f} s  ({summary['realtime_factor']:.1f}x real time)",
          file=human)
    return 0


def _run_failed(args: argparse.Namespace, p: Any, e: SimulationFailed) -> int:
    """A run that failed while running: every requested output is written with what ran
    before the failure (``--json`` with the error and its time), then one line, exit 1."""
    r = e.rollout
    written = []
    if r is not None:
        if args.record:
            from twin.io.recording import write_recording
            write_recording(r, args.record, p, error=str(e))
            written.append("--record")
        if args.trace:
            outputs.write_trace(r, args.trace)
            written.append("--trace")
        if args.json:
            outputs.write_json(outputs.failed_summary(r, e), args.json)
            written.append("--json")
    kept = (f" ({', '.join(written)} hold the {r.samples_done} samples before it)"
            if written else "")
    print(f"hoist-twin {args.command}: {e}{kept}", file=sys.stderr)
    return 1


def _dt(dt: float | None) -> str:
    return "adaptive (ODE)" if dt is None else f"{dt:.3g} s"


def cmd_params(args: argparse.Namespace) -> int:
    _, p = _params(args)
    values = p.as_dict()
    if args.json:
        outputs.write_json(values, args.json)
        return 0
    src = sources()
    width = max(map(len, values))
    print(f"{'name':<{width}}  {'value':<22}  {'accepted range':<22}  source / reason")
    for name, value in values.items():
        print(f"{name:<{width}}  {value!s:<22}  {range_text(name):<22}  {src[name]}")
    return 0


def cmd_export(args: argparse.Namespace) -> int:
    from twin.plant.mujoco_plant import MujocoPlant

    _, p = _params(args)
    plant = MujocoPlant.from_params(p)
    outputs.write_text(args.output, plant.standalone_xml(plant.solve_equilibrium()))
    return 0


def cmd_modes(args: argparse.Namespace) -> int:
    from twin.plant.modes import natural_frequencies_hz

    sc, p = _params(args)
    f = natural_frequencies_hz(p)
    out = {"preset": sc.preset, "segments": p.rope_segments,
           "frequencies_hz": [float(x) for x in f]}
    if args.json:
        outputs.write_json(out, args.json)
    if args.json != "-":
        print(f"{sc.preset}, {p.rope_segments} segment(s), drum held, brakes on:")
        for i, x in enumerate(f[:12], 1):
            print(f"  mode {i:2d}  {x:10.4f} Hz")
    return 0


def _human(args: argparse.Namespace):
    """Where human-readable text goes: stderr when ``--json -`` takes stdout."""
    out = sys.stderr if getattr(args, "json", None) == "-" else sys.stdout
    return lambda text: print(text, file=out)


def cmd_validate(args: argparse.Namespace) -> int:
    from twin.studies.validate import run_validation

    res = run_validation(args.preset or "lab", print_fn=_human(args))
    if args.json:
        outputs.write_json(res, args.json)
    return 0 if all(c["passed"] for c in res["cases"]) else 1


def cmd_table2(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    check_run(PRESETS["lab"], None, [], args.duration, args.seed, "mujoco",
              fields=RunFields(duration="--duration", seed="--seed"))
    with tqdm(total=len(table2.CONDITIONS) * len(table2.CONTROLLERS), desc="table2",
              file=sys.stderr) as bar:
        rows, runs = table2.run_table2(seed=args.seed, duration_s=args.duration,
                                       progress=lambda: bar.update(1))
    md = table2.markdown(rows)
    if args.json:
        outputs.write_json({"rows": rows, "shape": table2.shape_summary(rows)}, args.json)
    if args.markdown:
        outputs.write_text(args.markdown, md)
    if args.figures:
        for path in table2.figures(runs, args.figures):
            print(f"wrote {path}", file=sys.stderr)
    if args.record:
        from twin.io.recording import write_comparison
        Path(args.record).mkdir(parents=True, exist_ok=True)
        for k in table2.CONDITIONS:
            path = str(Path(args.record) / f"condition{k}.rrd")
            write_comparison({c: runs[k, c] for c in table2.CONTROLLERS}, path,
                             PRESETS["lab"])
            print(f"wrote {path}", file=sys.stderr)
    if args.json != "-":
        print(md)
    return 0


def tuning_scenarios(paths: list[str], preset: str) -> tuple[tuning.FaultScenario, ...]:
    """Fault scenarios from scenario TOML files (their faults, paper condition, duration and
    plant overrides; controller, plant and seed are the tuner's)."""
    out = []
    for path in paths:
        try:
            sc = load_scenario(path)
            sc.validate()
        except BadInput as e:                  # name the flag and file as well as the key
            field = "--scenarios" if e.field == "--scenario" else f"{path}: {e.field}"
            raise BadInput(field, str(e).split(": ", 1)[1]) from None
        if sc.preset != preset:
            raise BadInput(f"{path}: preset", f"is {sc.preset!r}, but tuning runs on "
                                              f"{preset!r}")
        out.append(tuning.FaultScenario(str(path), tuple(sc.fault_list()), sc.duration,
                                 sc.params() if sc.plant_overrides else None))
    return tuple(out)


MAX_TUNING_BUDGET = 100_000     # rollouts per controller (the stored gains used 64)


def cmd_tune(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    names = registry.tuned_names() if args.controller == "all" else (args.controller,)
    output = Path(args.output)
    default = tuning.DEFAULT_BUDGET if args.preset == "lab" else tuning.PRESET_BUDGET
    budget = default if args.budget is None else args.budget
    if not 1 <= budget <= MAX_TUNING_BUDGET:
        raise BadInput("--budget", f"must be in [1, {MAX_TUNING_BUDGET}] rollouts (got "
                                   f"{budget})")
    if args.preset != "lab":
        for flag, given in (("--robust", args.robust), ("--scenarios", args.scenarios),
                            ("--objective", args.objective != "rms")):
            if given:
                raise BadInput(flag, f"applies to lab tuning; --preset {args.preset} tunes the "
                                     "scale of the lab gains on the no-fault cycle")
        scales = {}
        for name in names:
            with tqdm(total=budget + 1, desc=f"scale {name}", file=sys.stderr) as bar:
                res = tuning.tune_preset_scale(name, args.preset, budget,
                                               progress=lambda i, n, b=bar: b.update(i - b.n))
            scales[name] = res
            print(f"{name}: scale {res['scale']:.4g} (frequency rule "
                  f"{res['frequency_ratio_scale']:.4g}), rms {res['objective_rms_n']:.4g} N "
                  f"over a {res['duration_s']:.0f} s cycle")
        if not args.dry_run:
            tuning.save_preset_scale(args.preset, scales, f"hoist-twin tune --preset "
                                     f"{args.preset} --controller {args.controller} "
                                     f"--budget {budget}", output)
            print(f"wrote {output}", file=sys.stderr)
        return 0
    scenarios = (tuning.ROBUST_SCENARIOS if args.robust else ()) + (
        tuning_scenarios(args.scenarios, args.preset) if args.scenarios else ())
    spec = tuning.Objective(args.preset, scenarios, args.objective)
    unit = " N" if args.objective == "rms" else ""
    results = {}
    for name in names:
        with tqdm(total=budget, desc=f"tune {name}", file=sys.stderr) as bar:
            res = tuning.tune(name, budget, method=args.method, spec=spec,
                              progress=lambda i, n, b=bar: b.update(i - b.n))
        results[name] = res
        kept = (f", {res['finite']}/{res['evaluations']} runs stayed in the band"
                if res["finite"] is not None else "")
        print(f"{name}: {args.objective} {res['objective_rms_n']:.4f}{unit} (start "
              f"{res['start_objective_rms_n']:.4f}) with {res['tuned']} "
              f"({res['evaluations']} evaluations{kept})")
    if not args.dry_run:
        command = (f"hoist-twin tune --controller {args.controller} --budget {budget}"
                   + (f" --method {args.method}" if args.method != "sobol" else "")
                   + (" --robust" if args.robust else "")
                   + (f" --scenarios {' '.join(args.scenarios)}" if args.scenarios else "")
                   + (f" --objective {args.objective}" if args.objective != "rms" else ""))
        tuning.save(results, command, output)
        print(f"wrote {output}", file=sys.stderr)
    return 0


def cmd_bench(args: argparse.Namespace) -> int:
    from twin.studies.bench import run_benchmarks

    res = run_benchmarks(print_fn=_human(args))
    if args.json:
        outputs.write_json(res, args.json)
    return 0


# --- campaign ---------------------------------------------------------------------------------

def add_campaign_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Register ``hoist-twin campaign`` on the CLI's subparsers."""
    ca = subparsers.add_parser(
        "campaign", help="fault campaign: kind x side x magnitude x onset x load per controller",
        description="One single-fault rollout per case of fault kind x side x magnitude x "
                    "onset x load, for each controller: a table (CSV as cases finish, JSON), "
                    "heat maps and the fraction of cases each controller keeps within the "
                    "10 % band. Rerunning on the same CSV runs only the missing cases.")
    ca.add_argument("--preset", choices=tuple(PRESETS), default="lab",
                    help="parameter preset (default %(default)s)")
    ca.add_argument("--controllers", default=",".join(DEFAULT_CONTROLLERS), metavar="LIST",
                    help=f"comma-separated, of {', '.join(registry.names())} or "
                         "package.module:ClassName (default %(default)s)")
    ca.add_argument("--kinds", default=",".join(KINDS), metavar="LIST",
                    help="fault kinds (default %(default)s)")
    ca.add_argument("--sides", default=",".join(ACTUATORS), metavar="LIST",
                    help="faulty EMA (default %(default)s)")
    ca.add_argument("--magnitudes", action="append", metavar="[KIND=]LIST",
                    help="magnitudes of one kind (KIND=v1,v2; repeatable) or, without KIND, "
                         "of every kind but stuck; default " + "; ".join(
                             f"{k}={','.join(f'{m:g}' for m in v)}"
                             for k, v in DEFAULT_MAGNITUDES.items() if k != "stuck"))
    ca.add_argument("--onsets", default=",".join(f"{t:g}" for t in DEFAULT_ONSETS),
                    metavar="LIST", help="fault start times, s (default %(default)s)")
    ca.add_argument("--loads", default=",".join(f"{w:g}" for w in DEFAULT_LOADS),
                    metavar="LIST", help="conveyance load as factors of the preset's "
                                         "skip_mass_kg (default %(default)s)")
    ca.add_argument("--window", type=float, default=DEFAULT_WINDOW_S, metavar="S",
                    help="fault window length, s (default %(default)s)")
    ca.add_argument("--duration", type=float, default=DEFAULT_DURATION_S, metavar="S",
                    help="run length, s (default %(default)s)")
    ca.add_argument("--seed", type=int, default=0, metavar="N",
                    help="campaign seed; each case's seed derives from it and the case")
    ca.add_argument("--gains", metavar="FILE.json",
                    help="controller gains (tune --output), for every listed controller; "
                         "used as given (not scaled to a preset other than lab)")
    ca.add_argument("--workers", type=int, default=2, metavar="N",
                    help="local worker processes, or LocalCluster workers (default 2)")
    ca.add_argument("--scheduler", metavar="tcp://HOST:PORT",
                    help="run on this Dask scheduler (pip install 'hoist-twin[dask]'); "
                         "'local-cluster' starts one in-process")
    ca.add_argument("--csv", default=DEFAULT_CSV, metavar="OUT.csv",
                    help="the table, written as cases finish (default %(default)s)")
    ca.add_argument("--json", metavar="OUT.json", help="table and summary ('-' = stdout)")
    ca.add_argument("--figures", metavar="DIR", help="heat-map PNGs of the max ratio")
    ca.add_argument("--resume", action=argparse.BooleanOptionalAction, default=True,
                    help="reuse the finished cases found in --csv (default: yes)")
    return ca


def _names(flag: str, text: str) -> tuple[str, ...]:
    items = tuple(s.strip() for s in text.split(","))
    if any(not s for s in items):
        raise BadInput(flag, f"expected a comma-separated list (got {text!r})")
    return items


def _numbers(flag: str, text: str) -> tuple[float, ...]:
    try:
        return tuple(float(s) for s in _names(flag, text))
    except ValueError:
        raise BadInput(flag, f"expected comma-separated numbers (got {text!r})") from None


def _magnitudes(given: list[str] | None, kinds: tuple[str, ...]) -> dict[str, tuple[float, ...]]:
    mags = dict(DEFAULT_MAGNITUDES)
    for item in given or ():
        kind, sep, values = item.rpartition("=")
        if not sep:
            for k in kinds:
                if k != "stuck":
                    mags[k] = _numbers("--magnitudes", values)
            continue
        kind = kind.strip()
        if kind not in KINDS:
            raise BadInput("--magnitudes", f"{kind!r} is not one of {', '.join(KINDS)}")
        if kind not in kinds:
            raise BadInput("--magnitudes", f"kind {kind} is not in --kinds")
        if kind == "stuck":
            raise BadInput("--magnitudes", "stuck has no magnitude")
        mags[kind] = _numbers("--magnitudes", values)
    return mags


def spec_from_args(args: argparse.Namespace) -> CampaignSpec:
    kinds = _names("--kinds", args.kinds)
    spec = CampaignSpec(
        preset=args.preset, duration_s=args.duration, window_s=args.window, seed=args.seed,
        controllers=_names("--controllers", args.controllers), kinds=kinds,
        sides=_names("--sides", args.sides), magnitudes=_magnitudes(args.magnitudes, kinds),
        onsets_s=_numbers("--onsets", args.onsets), loads=_numbers("--loads", args.loads))
    spec.validate()
    return spec


def cmd_campaign(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    spec = spec_from_args(args)
    n = len(spec.cases())
    t0 = time.perf_counter()
    gains = resolve_gains(spec, args.gains)
    ex = make_executor(args.scheduler, args.workers)
    if args.scheduler is not None:
        # distributed logs a lost scheduler or worker as tracebacks on stderr; the campaign
        # says what happened in one line instead
        _quiet("distributed")
    reused: list[int] = []

    def progress(k: int, total: int) -> None:
        if not reused:
            reused.append(k)          # the first call counts the cases found in the CSV
        bar.update(k)

    try:
        with tqdm(total=n, desc="campaign", unit="case", file=sys.stderr) as bar:
            rows = run_campaign(spec, ex, args.csv, resume=args.resume, progress=progress,
                                note=lambda s: tqdm.write(s, file=sys.stderr), gains=gains)
    except BaseException as e:
        ex.shutdown(wait=False, cancel_futures=True)     # finished rows are in the CSV
        lost = _lost(e, args)
        if lost is None:
            raise
        raise JobInterrupted(f"{lost} after {bar.n} of {n} cases; the finished cases are in "
                             f"{args.csv}: rerun the same command to run the rest") from None
    ex.shutdown()
    wall = time.perf_counter() - t0
    summary = summarize(rows)
    if args.json:
        outputs.write_json(to_json(spec, gains, rows, summary, wall), args.json)
    human = sys.stderr if args.json == "-" else sys.stdout
    print(f"{n} cases ({spec.preset}, {spec.duration_s:g} s runs, {spec.window_s:g} s fault "
          f"windows): {n - reused[0]} run in {wall:.1f} s, {reused[0]} found in {args.csv}",
          file=human)
    print(summary_text(summary), file=human)
    if args.figures:
        for path in figures(rows, spec, args.figures):
            print(f"wrote {path}", file=sys.stderr)
    return 0


def _quiet(package: str) -> None:
    """Only critical log records of ``package`` (its loggers set their own levels)."""
    for name in [package, *logging.root.manager.loggerDict]:
        if name == package or name.startswith(package + "."):
            logger = logging.getLogger(name)
            logger.setLevel(logging.CRITICAL)
            for handler in logger.handlers:
                handler.setLevel(logging.CRITICAL)


def _lost(e: BaseException, args: argparse.Namespace) -> str | None:
    """What a campaign's failure says about its executor (a lost scheduler, a dead worker),
    or None for a failure of its own."""
    if isinstance(e, JobInterrupted):
        return str(e)
    if isinstance(e, BrokenProcessPool):
        return "a local worker process died (killed, or out of memory)"
    if args.scheduler is None:
        return None
    if type(e).__name__ == "KilledWorker":
        return f"a case killed its Dask workers repeatedly ({e})"
    if isinstance(e, CancelledError | OSError | TimeoutError):
        where = "the local Dask cluster" if args.scheduler == "local-cluster" else \
            f"the Dask scheduler at {args.scheduler}"
        return f"lost {where}"
    return None


# Every output flag of every command, checked before the command does anything (a missing
# directory, a directory given for a file, a path that cannot be written, two flags on one
# path: exit 2 naming the flag). A new output flag must be listed here.
OUTPUT_FILES = {"run": ("--json", "--trace", "--record", "--plot"),
                "table2": ("--json", "--markdown"), "validate": ("--json",),
                "modes": ("--json",), "params": ("--json",), "export-mjcf": ("--output",),
                "tune": ("--output", "--json"), "bench": ("--json",),
                "campaign": ("--csv", "--json")}
OUTPUT_DIRS = {"table2": ("--figures", "--record"), "campaign": ("--figures",)}


def check_outputs(args: argparse.Namespace) -> None:
    """Refuse output paths that cannot be written (OUTPUT_FILES, OUTPUT_DIRS)."""
    def value(flag: str) -> str | None:
        return getattr(args, flag.lstrip("-").replace("-", "_"), None)
    given = []
    for flag in OUTPUT_FILES.get(args.command, ()):
        if flag == "--output" and getattr(args, "dry_run", False):
            continue                                   # tune --dry-run writes no gains
        if value(flag) is not None:
            files.check_output_file(value(flag), flag)
            given.append((flag, value(flag)))
    for flag in OUTPUT_DIRS.get(args.command, ()):
        if value(flag) is not None:
            files.check_output_dir(value(flag), flag)
            given.append((flag, value(flag)))
    files.check_distinct(given)


COMMANDS = {"run": cmd_run, "params": cmd_params, "export-mjcf": cmd_export,
            "modes": cmd_modes, "bench": cmd_bench, "validate": cmd_validate,
            "tune": cmd_tune, "table2": cmd_table2, "campaign": cmd_campaign}


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        check_outputs(args)
        return COMMANDS[args.command](args)
    except BadInput as e:
        print(f"hoist-twin {args.command}: {e}", file=sys.stderr)
        return 2
    except (SimulationFailed, JobInterrupted) as e:
        print(f"hoist-twin {args.command}: {e}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        return 130
    except BrokenPipeError:      # e.g. piped into `head`
        return 0
    except Exception as e:       # exit 1 with one line; HOIST_TWIN_DEBUG=1 shows the traceback
        import os
        if os.environ.get("HOIST_TWIN_DEBUG"):
            raise
        print(f"hoist-twin {args.command}: {type(e).__name__}: {e}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
