"""``hoist-twin``: the command line (docs/cli.md). Exit codes: 0 success, 2 bad input (one line
on stderr naming the field or flag), 1 anything else (a diverged simulation included)."""

from __future__ import annotations

import argparse
import logging
import math
import sys
import time
from concurrent.futures import CancelledError
from concurrent.futures.process import BrokenProcessPool
from importlib import metadata
from pathlib import Path
from typing import Any, NoReturn

import mujoco
from tqdm import tqdm

from controllers import registry
from twin import files
from twin.errors import BadInput, JobInterrupted, SimulationFailed
from twin.gains import tuning
from twin.gains.factory import make_controller
from twin.io import outputs, viewer
from twin.io.scenario import Scenario
from twin.io.scenario import load as load_scenario
from twin.io.scenario import resolve_path as scenario_path
from twin.plant import fused
from twin.plant.faults import ACTUATORS, KINDS
from twin.plant.params import PRESETS, range_text, sources
from twin.sim.runner import RunFields, check_run
from twin.studies import table2
from twin.studies.campaign import (
    DEEP_DEFAULT_PHASES,
    DEEP_MAGNITUDES,
    DEEP_PHASES,
    DEEP_WINDOW_S,
    DEFAULT_CONTROLLERS,
    DEFAULT_CSV,
    DEFAULT_DURATION_S,
    DEFAULT_LOADS,
    DEFAULT_MAGNITUDES,
    DEFAULT_ONSETS,
    DEFAULT_WINDOW_S,
    PHASES,
    CampaignSpec,
    Operation,
    figures,
    read_table,
    resolve_gains,
    run_campaign,
    summarize,
    summary_text,
    to_json,
)
from twin.studies.executors import MAX_WORKERS, make_executor


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:   # one line, exit 2 (CONTRACT)
        self.exit(2, f"{self.prog}: {message}\n")


def _scenario_flags(p: argparse.ArgumentParser, *, run: bool = False) -> None:
    p.add_argument("--scenario", metavar="FILE.toml",
                   help="scenario file (TOML, docs/scenarios.md); flags given here override it")
    p.add_argument("--preset", choices=("lab", "deep-shaft"),
                   help="parameter preset (default lab, or the scenario's)")
    if run:
        p.add_argument("--controller", metavar="NAME",
                       help=f"{', '.join(registry.names())}, or package.module:ClassName "
                            "(default afodst)")
        p.add_argument("--condition", type=int, choices=(1, 2, 3, 4),
                       help="inject the paper's condition-k faults (default: the scenario's "
                            "faults, or none)")
        p.add_argument("--plant", choices=("mujoco", "ode"),
                       help="mujoco: the twin (default); ode: the analytic reference model")
        p.add_argument("--duration", type=float, metavar="S", help="run length, s (default 12)")
        p.add_argument("--seed", type=int, metavar="N",
                       help="seed of the winding disturbance and sensor noise (default 0)")


def _json_flag(p: argparse.ArgumentParser, what: str) -> None:
    p.add_argument("--json", metavar="OUT.json",
                   help=f"{what} as JSON ('-' = stdout, and human text goes to stderr)")


def _quiet_flag(p: argparse.ArgumentParser) -> None:
    p.add_argument("-q", "--quiet", action="store_true",
                   help="no progress bar and no notes on stderr (results and errors stay)")


def version() -> str:
    try:
        return metadata.version("hoist-twin")
    except metadata.PackageNotFoundError:      # run from a source tree without installing
        return "unknown"


def build_parser() -> argparse.ArgumentParser:
    ap = _Parser(prog="hoist-twin", description="Blair hoist rope-tension digital twin "
                 "(README.md; `hoist-twin COMMAND --help` for each command)")
    ap.add_argument("--version", action="version", version=f"%(prog)s {version()}")
    sub = ap.add_subparsers(dest="command", required=True, parser_class=_Parser,
                            metavar="COMMAND")
    run = sub.add_parser("run", help="headless closed-loop rollout: metrics, trace, "
                                     "recording, plot, live view",
                         description="One closed-loop rollout from the static equilibrium; "
                                     "prints its metrics.")
    _scenario_flags(run, run=True)
    _json_flag(run, "summary (CONTRACT: preset, controller, metrics, ...)")
    run.add_argument("--trace", metavar="OUT.csv", help="per-sample CSV trace ('-' = stdout)")
    run.add_argument("--plot", metavar="OUT.png",
                     help="figure of the run: tensions, dF/F_avg with the +/-10 %% band, "
                          "currents, fault windows (.png, .pdf or .svg)")
    run.add_argument("--gains", metavar="FILE.json",
                     help="controller gains (tune --output); for your own --controller, any "
                          "JSON, passed to its constructor")
    viewer.add_flags(run, save_metavar="OUT.rrd",
                     save_help="rerun recording of the whole run, written when it is done "
                               "(open with `rerun OUT.rrd`)")
    _quiet_flag(run)
    t2 = sub.add_parser("table2", help="the paper's Table 2 on the twin",
                        description="Conditions 1-4 x pid, afsmc, afodst on the lab preset, "
                                    "with the paper's values side by side (docs/table2.md).")
    _json_flag(t2, "rows and shape summary")
    t2.add_argument("--markdown", metavar="OUT.md", help="the table as markdown")
    t2.add_argument("--figures", metavar="DIR", help="figures in the spirit of the paper's "
                                                     "Figs 7-10 (PNG)")
    t2.add_argument("--seed", type=int, default=0, metavar="N",
                    help="seed of every run (default %(default)s)")
    t2.add_argument("--duration", type=float, default=12.0, metavar="S",
                    help="run length (default 12 s, the paper's)")
    viewer.add_flags(t2, save_metavar="DIR",
                     save_help="one rerun recording per condition (DIR/conditionK.rrd, the "
                               "three controllers overlaid), written when the table is done")
    _quiet_flag(t2)
    va = sub.add_parser("validate", help="MJCF vs ODE validation",
                        description="The MuJoCo twin against the analytic ODE plant at one "
                                    "rope segment, case by case (docs/validation.md); exit 1 "
                                    "if a case fails.")
    va.add_argument("--preset", choices=("lab", "deep-shaft"),
                    help="parameter preset (default lab)")
    va.add_argument("--cases", metavar="LIST",
                    help="comma-separated case letters to run (default: all, a-j)")
    _json_flag(va, "cases (CONTRACT: name, quantity, nrmse, tolerance, passed)")
    _quiet_flag(va)
    mo = sub.add_parser("modes", help="natural frequencies (drum held, brakes on)",
                        description="Natural frequencies of the MJCF model linearized about "
                                    "its static equilibrium, drum held and brakes on.")
    _scenario_flags(mo)
    mo.add_argument("--segments", type=int, metavar="N",
                    help="rope segments per vertical span (default: the preset's)")
    _json_flag(mo, "frequencies")
    _quiet_flag(mo)
    pa = sub.add_parser("params", help="resolved parameter set (value, unit, source)",
                        description="Every parameter of the resolved set (preset, scenario "
                                    "overrides), SI units, with its source.")
    _scenario_flags(pa)
    _json_flag(pa, "parameters (SI units, names as in [plant_overrides])")
    _quiet_flag(pa)
    ex = sub.add_parser("export-mjcf", help="standalone MJCF of the compiled plant, at rest "
                                            "for MuJoCo's viewer (models/README.md)",
                        description="The compiled plant as a standalone MJCF file whose "
                                    "default state is the static equilibrium "
                                    "(models/README.md).")
    _scenario_flags(ex)
    ex.add_argument("--segments", type=int, metavar="N",
                    help="rope segments per vertical span (default: the preset's)")
    ex.add_argument("-o", "--output", metavar="OUT.xml", default="-",
                    help="file to write (default '-', stdout)")
    _quiet_flag(ex)
    tu = sub.add_parser("tune", help="fair gain tuning on condition 1 (same budget each), "
                                     "or robust tuning over fault scenarios",
                        description="Writes gains to --output only (docs/tuning.md); the "
                                    "stored defaults change only by an explicit maintainer "
                                    "step.")
    tu.add_argument("--controller", choices=(*registry.tuned_names(), "all"), default="all",
                    help="which controller to tune (default: all, each with the same budget)")
    tu.add_argument("--budget", type=int, default=None, metavar="N",
                    help="rollouts per controller (default 64)")
    tu.add_argument("--dry-run", action="store_true", help="print, do not write the gains")
    tu.add_argument("--output", metavar="FILE.json", default="tuned_gains.json",
                    help="gains file to write or update (for run --gains; default "
                         "%(default)s in the working directory)")
    tu.add_argument("--preset", choices=("lab", "deep-shaft"), default="lab",
                    help="lab: tune the gains; other: the per-preset design around the "
                         "mapped lab gains, scored on the preset's own cycles")
    tu.add_argument("--scale-only", action="store_true",
                    help="with --preset other than lab: only tune the time scale that maps "
                         "the lab gains (the design's centre) on the no-fault cycle")
    tu.add_argument("--no-verify", action="store_true",
                    help="with --preset other than lab: do not re-score the winners at the "
                         "preset's own rope fidelity")
    tu.add_argument("--workers", type=int, default=2, metavar="N",
                    help="with --preset other than lab: worker processes (default 2)")
    tu.add_argument("--scheduler", metavar="ADDRESS", default=None,
                    help="with --preset other than lab: run the candidates on this Dask "
                         "scheduler (tcp://HOST:PORT, or local-cluster)")
    tu.add_argument("--indicator-only", action="store_true",
                    help="with --preset other than lab: only calibrate AFODST's fault "
                         "indicator on the preset's no-fault cycle, at the stored scale")
    tu.add_argument("--method", choices=("sobol", "de"), default="sobol",
                    help="sobol search (the stored defaults) or differential evolution")
    tu.add_argument("--robust", action="store_true",
                    help="add the built-in fault scenarios (twin.gains.tuning.ROBUST_SCENARIOS)")
    tu.add_argument("--scenarios", nargs="+", metavar="FILE.toml",
                    help="add these scenario files' faults to the objective")
    tu.add_argument("--objective", choices=("rms", "max-ratio"), default="rms",
                    help="the metric whose worst value over all runs is minimized")
    _json_flag(tu, "tuning results per controller")
    _quiet_flag(tu)
    add_campaign_parser(sub)
    be = sub.add_parser("bench", help="closed-loop speed against bare mj_step",
                        description="PID and AFODST closed loops against bare mj_step of the "
                                    "exported model, best of 3 each (docs/speed.md).")
    be.add_argument("--duration", type=float, default=12.0, metavar="S",
                    help="simulated time per run (default %(default)s s)")
    _json_flag(be, "measurements")
    _quiet_flag(be)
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
            raise e.renamed(f"--{e.field}") from None
        raise


def _params(args: argparse.Namespace):
    sc = _scenario(args)
    p = sc.params()
    segments = getattr(args, "segments", None)
    if segments is not None:
        try:
            p = p.replace(rope_segments=segments)
        except BadInput as e:
            raise e.renamed("--segments") from None
    return sc, p


def _stderr(args: argparse.Namespace):
    """Notes for the user on stderr (silenced by --quiet)."""
    quiet = getattr(args, "quiet", False)
    return lambda text: None if quiet else print(text, file=sys.stderr)


def _bar(args: argparse.Namespace, **kw: Any) -> tqdm:
    """A progress bar on stderr (none with --quiet)."""
    return tqdm(file=sys.stderr, disable=getattr(args, "quiet", False), **kw)


def _live_target(args: argparse.Namespace) -> viewer.Target | None:
    """The rerun live target; with --stdout, no other output may claim stdout."""
    target = viewer.target_from_args(args)
    if target is not None and target.kind == "stdout":
        for flag in ("json", "trace", "markdown"):
            if getattr(args, flag, None) == "-":
                raise BadInput(f"--{flag}", "'-' (stdout) is taken by --stdout")
    return target


def _sim_bar(args: argparse.Namespace, duration_s: float, period_s: float, desc: str):
    """(bar, on_chunk) for a run: simulated seconds done, shown after 2 s of wall time."""
    bar = _bar(args, total=duration_s, desc=desc, delay=2.0,
               bar_format="{desc}: {percentage:3.0f}%|{bar}| {n:.1f}/{total:.1f} s simulated "
                          "[{elapsed}<{remaining}]")

    def on_chunk(r, k0: int, k1: int) -> None:
        bar.update((k1 - k0) * period_s)
    return bar, on_chunk
def _run_fields(args: argparse.Namespace) -> RunFields:
    """The names of a run's inputs in messages: the flag when it was given, else the scenario
    key."""
    def name(flag: str, key: str) -> str:
        return f"--{flag}" if getattr(args, flag, None) is not None else key
    return RunFields(params="plant_overrides.", duration=name("duration", "duration"),
                     seed=name("seed", "seed"), plant=name("plant", "plant"),
                     controller=name("controller", "controller"), faults="faults")


def _faults_label(condition: int | None, n_faults: int) -> str:
    """'condition 4', '2 faults', 'condition 2 + 1 fault': what the run injects."""
    faults = f"{n_faults} fault{'s' if n_faults != 1 else ''}"
    if condition is None:
        return faults
    return f"condition {condition}" + (f" + {faults}" if n_faults else "")


def cmd_run(args: argparse.Namespace) -> int:
    from twin.api import simulate

    sc = _scenario(args)
    p = sc.params()
    field = "--controller" if args.controller else "controller"
    controller = make_controller(sc.controller, p, args.gains, field=field,
                                 gains_field="--gains")
    if args.plot:
        from twin.io.plot import check_plot_path
        check_plot_path(args.plot)
    target = _live_target(args)
    faults = check_run(p, controller, sc.fault_list(), sc.duration, sc.seed, sc.plant,
                       sc.profile_obj(p), sc.events, fields=_run_fields(args),
                       fault_keys=sc.fault_keys("--condition" if args.condition else "condition"))
    condition = sc.condition if sc.condition is not None else (None if sc.faults else 1)
    meta = {"controller": sc.controller, "condition": condition}
    note = _stderr(args)
    server = view = None
    if target is not None:
        from twin.io.live import LiveView, open_stream
        server = viewer.Server(target).start()      # where to look: shown even with -q
        view = LiveView(open_stream(target), p)
    bar, progress = _sim_bar(args, sc.duration, p.control_period_s, "run")
    try:
        with bar:
            r = simulate(p, controller, faults=faults, duration_s=sc.duration,
                         seed=sc.seed, plant=sc.plant, meta=meta, profile=sc.profile_obj(p),
                         events=sc.events,
                         on_chunk=_chain(None if args.quiet else progress, view))
    except SimulationFailed as e:
        if view is not None:
            view.fail(e.rollout, str(e))
        if server is not None:
            server.stop()
        return _run_failed(args, p, e)
    except BaseException:
        if server is not None:
            server.stop()
        raise
    if args.record:
        from twin.io.recording import write_recording
        write_recording(r, args.record, p)
    if args.plot:
        from twin.io.plot import plot_run
        plot_run(r, args.plot)
        note(f"wrote {args.plot}")
    summary = outputs.run_summary(r)
    if args.trace:
        outputs.write_trace(r, args.trace)
    if args.json:
        outputs.write_json(summary, args.json)
    human = sys.stderr if "-" in (args.json, args.trace) or args.stdout else sys.stdout
    m = summary["metrics"]
    print(f"{sc.preset} / {sc.controller} / {_faults_label(condition, len(sc.faults))}: "
          f"{summary['samples']} samples, dt {_dt(r.meta.get('timestep_s'))}", file=human)
    print(f"  static tensions  {summary['static_tension_n'][0]:.4f} N, "
          f"{summary['static_tension_n'][1]:.4f} N", file=human)
    print(f"  tension diff     rms {m['rms_n']:.4f} N   rss {m['rss_n']:.3f} N   "
          f"max {m['max_abs_n']:.4f} N", file=human)
    print(f"  max |dF|/F_avg   {100 * m['max_ratio']:.2f} %  "
          f"({'within' if m['within_regulation'] else 'OUTSIDE'} the 10 % band)", file=human)
    if "min_rope_tension_n" in m:
        print(f"  ropes            min {m['min_rope_tension_n']:.4g} N   slack "
              f"{m['slack_s']:.3f} s   peak {m['peak_tension_n']:.4g} N   snatch factor "
              f"{m.get('snatch_factor', math.nan):.3f}", file=human)
    print(f"  wall {summary['wall_s']:.2f} s  ({summary['realtime_factor']:.1f}x real time)",
          file=human)
    if server is not None:
        server.wait_and_stop()
    return 1 if view is not None and view.delivery_error else 0   # said by the view


def _chain(*hooks: Any):
    """One on_chunk hook calling each of ``hooks`` (None entries skipped) in order; None if
    there are none (the loop then runs in one piece)."""
    live = [h for h in hooks if h is not None]
    if not live:
        return None

    def on_chunk(r, k0: int, k1: int) -> None:
        for h in live:
            h(r, k0, k1)
    return on_chunk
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
        if getattr(args, "plot", None):
            from twin.io.plot import plot_run
            plot_run(r, args.plot, error=str(e))
            written.append("--plot")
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
    if args.output != "-":
        _stderr(args)(f"wrote {args.output}")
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
    return lambda text: tqdm.write(text, file=out)


def cmd_validate(args: argparse.Namespace) -> int:
    from twin.studies.validate import CASES, run_validation

    letters = None
    if args.cases is not None:
        letters = tuple(s.strip() for s in args.cases.split(","))
        bad = [c for c in letters if c not in CASES]
        if bad or not letters:
            raise BadInput("--cases", f"expected letters of {', '.join(CASES)} "
                                      f"(got {args.cases!r})")
    preset = args.preset or "lab"

    def progress(done: int, total: int) -> None:
        bar.total = total
        bar.update(done - bar.n)

    with _bar(args, total=len(letters or CASES), desc=f"validate {preset}",
              unit="case") as bar:
        res = run_validation(preset, print_fn=_human(args), cases=letters, progress=progress)
    if args.json:
        outputs.write_json(res, args.json)
    return 0 if all(c["passed"] for c in res["cases"]) else 1


def cmd_table2(args: argparse.Namespace) -> int:
    check_run(PRESETS["lab"], None, [], args.duration, args.seed, "mujoco",
              fields=RunFields(duration="--duration", seed="--seed"))
    target = _live_target(args)
    note = _stderr(args)
    server = live = None
    workers = 2
    if target is not None:
        live = _table2_live(target, args.seed)
        server = viewer.Server(target).start()
        if target.kind == "stdout":
            workers = 0        # one process writes the stream, run after run
    try:
        with _bar(args, total=len(table2.CONDITIONS) * len(table2.CONTROLLERS),
                  desc="table2", unit="run") as bar:
            rows, runs = table2.run_table2(seed=args.seed, duration_s=args.duration,
                                           workers=workers, progress=lambda: bar.update(1),
                                           live=live)
    except BaseException:
        if server is not None:
            server.stop()
        raise
    md = table2.markdown(rows)
    if args.json:
        outputs.write_json({"rows": rows, "shape": table2.shape_summary(rows)},
                           args.json)
    if args.markdown:
        outputs.write_text(args.markdown, md)
    if args.figures:
        for path in table2.figures(runs, args.figures):
            note(f"wrote {path}")
    if args.record:
        from twin.io.recording import write_comparison
        Path(args.record).mkdir(parents=True, exist_ok=True)
        for k in table2.CONDITIONS:
            path = str(Path(args.record) / f"condition{k}.rrd")
            write_comparison({c: runs[k, c] for c in table2.CONTROLLERS}, path,
                             PRESETS["lab"])
            note(f"wrote {path}")
    if "-" not in (args.json, args.markdown):
        print(md, file=sys.stderr if args.stdout else sys.stdout)
    if server is not None:
        server.wait_and_stop()
    return 1 if table2.delivery_errors(runs) else 0      # each failure said by its view


def _table2_live(target: viewer.Target, seed: int):
    """The live views of table2: one recording per condition, the controllers overlaid."""
    import uuid

    from twin.io.live import ComparisonLive
    from twin.io.recording import DEFAULT_EXAGGERATION

    p = PRESETS["lab"]
    keys = {c: dict(getattr(make_controller(c, p), "telemetry_keys", {}) or {})
            for c in table2.CONTROLLERS}
    return ComparisonLive(
        target, p, tuple(table2.CONTROLLERS), keys,
        {k: str(uuid.uuid4()) for k in table2.CONDITIONS},
        {k: f"lab / condition {k}: {', '.join(table2.CONTROLLERS)} (seed {seed})"
         for k in table2.CONDITIONS}, DEFAULT_EXAGGERATION["lab"])


def tuning_scenarios(paths: list[str], preset: str) -> tuple[tuning.FaultScenario, ...]:
    """Fault scenarios from scenario TOML files (their faults, paper condition, duration and
    plant overrides; controller, plant and seed are the tuner's)."""
    out = []
    for path in paths:
        try:
            sc = load_scenario(path)
            # with what its runs would cost: the tuner's runs would fail one by one (each
            # a BadInput, scored as a diverged run) instead
            sc.validate(resources=True)
        except BadInput as e:                  # name the flag and file as well as the key
            field = "--scenarios" if e.field == "--scenario" else f"{path}: {e.field}"
            raise e.renamed(field) from None
        if sc.preset != preset:
            raise BadInput(f"{path}: preset", f"is {sc.preset!r}, but tuning runs on "
                                              f"{preset!r}")
        out.append(tuning.FaultScenario(str(path), tuple(sc.fault_list()), sc.duration,
                                 sc.params() if sc.plant_overrides else None))
    return tuple(out)


MAX_TUNING_BUDGET = 100_000     # rollouts per controller (the stored gains used 64)


def preset_cases(preset: str) -> tuple[tuning.PresetCase, ...]:
    """The per-preset objective's runs: the preset's built-in scenarios
    (tuning.PRESET_SCENARIOS) without their faults."""
    out = []
    for name in tuning.PRESET_SCENARIOS[preset]:
        sc = load_scenario(Path(name).stem)
        sc.validate()
        p = sc.params()
        out.append(tuning.PresetCase(Path(name).stem, p, sc.duration, sc.profile_obj(p),
                                     tuple(sc.events)))
    return tuple(out)


def _tune_preset_design(args: argparse.Namespace, names: tuple[str, ...], budget: int,
                        output: Path) -> int:
    """``tune --preset NAME``: tuning.tune_preset on the preset's own cycles."""
    human, note = _human(args), _stderr(args)
    cases = preset_cases(args.preset)
    with make_executor(args.scheduler, args.workers) as ex, \
            _bar(args, total=len(names) * (budget + 1), desc=f"design {args.preset}") as bar:
        results = tuning.tune_preset(names, args.preset, cases, budget, executor=ex,
                                     progress=lambda i, n, b=bar: b.update(i - b.n),
                                     verify=not args.no_verify)
    for name, res in results.items():
        verified = ("" if args.no_verify else f"; at {res['verified_segments']} segments: "
                    + ", ".join(f"{100 * v:.2f} %" for v in res["verified_max_ratio"]))
        human(f"{name}: worst max |dF|/F_avg {100 * res['objective_max_ratio']:.2f} % at "
              f"{res['segments']} segments (start {100 * res['start_objective_max_ratio']:.2f}"
              f" %), {res['finite']}/{res['evaluations']} in band{verified}; tuned "
              f"{res['tuned']}")
    if not args.dry_run:
        command = (f"hoist-twin tune --preset {args.preset} --controller {args.controller} "
                   f"--budget {budget}" + (" --no-verify" if args.no_verify else ""))
        tuning.save_preset_designs(args.preset, results, command, output)
        note(f"wrote {output}")
    if args.json:
        outputs.write_json({"preset": args.preset, "designs": results}, args.json)
    return 0


def cmd_tune(args: argparse.Namespace) -> int:
    names = registry.tuned_names() if args.controller == "all" else (args.controller,)
    output = Path(args.output)
    default = tuning.DEFAULT_BUDGET if args.preset == "lab" else tuning.PRESET_BUDGET
    budget = default if args.budget is None else args.budget
    if not 1 <= budget <= MAX_TUNING_BUDGET:
        raise BadInput("--budget", f"must be in [1, {MAX_TUNING_BUDGET}] rollouts (got "
                                   f"{budget})")
    if isinstance(args.workers, bool) or not 1 <= args.workers <= MAX_WORKERS:
        raise BadInput("--workers", f"must be an integer in [1, {MAX_WORKERS}] (got "
                                    f"{args.workers!r})")
    if args.scheduler is not None and args.preset == "lab":
        raise BadInput("--scheduler", "needs --preset other than lab (lab tuning runs in "
                                      "this process)")
    human, note = _human(args), _stderr(args)
    if args.scale_only and args.preset == "lab":
        raise BadInput("--scale-only", "needs --preset other than lab")
    if args.scale_only and args.indicator_only:
        raise BadInput("--scale-only", "and --indicator-only exclude each other")
    if args.indicator_only and args.preset == "lab":
        raise BadInput("--indicator-only", "needs --preset other than lab (the lab's "
                                           "indicator is calibrated with its gains)")
    if args.preset != "lab":
        for flag, given in (("--robust", args.robust), ("--scenarios", args.scenarios),
                            ("--objective", args.objective != "rms")):
            if given:
                raise BadInput(flag, f"applies to lab tuning; --preset {args.preset} scores "
                                     "on the preset's own no-fault cycles")
        if args.indicator_only and args.controller not in ("afodst", "all"):
            raise BadInput("--indicator-only", "calibrates AFODST's fault indicator: use "
                                               "--controller afodst")
        if not (args.indicator_only or args.scale_only):
            return _tune_preset_design(args, names, budget if args.budget is not None
                                       else tuning.PRESET_DESIGN_BUDGET, output)
        scales = {}
        for name in ("afodst",) if args.indicator_only else names:
            res = {}
            if not args.indicator_only:
                with _bar(args, total=budget + 1, desc=f"scale {name}") as bar:
                    res = tuning.tune_preset_scale(
                        name, args.preset, budget, progress=lambda i, n, b=bar: b.update(i - b.n))
                human(f"{name}: scale {res['scale']:.4g} (frequency rule "
                      f"{res['frequency_ratio_scale']:.4g}), rms {res['objective_rms_n']:.4g} "
                      f"N over a {res['duration_s']:.0f} s cycle")
            if name == "afodst":
                res.update(tuning.calibrate_preset_indicator(args.preset,
                                                             scale=res.get("scale")))
                human(f"afodst: fault indicator dead band {res['indicator_deadband']:.4g} "
                      f"rad/s^2 (friction bound F_c/J_hs {res['friction_bound']:.4g}), "
                      f"medium level {res['indicator_ref']:.4g} rad/s")
            scales[name] = res
        if not args.dry_run:
            command = (f"hoist-twin tune --preset {args.preset} --controller afodst "
                       "--indicator-only" if args.indicator_only else
                       f"hoist-twin tune --preset {args.preset} --scale-only --controller "
                       f"{args.controller} --budget {budget}")
            tuning.save_preset_scale(args.preset, scales, command, output,
                                     "indicator_command" if args.indicator_only else "command")
            note(f"wrote {output}")
        if args.json:
            outputs.write_json({"preset": args.preset, "scales": scales}, args.json)
        return 0
    scenarios = (tuning.ROBUST_SCENARIOS if args.robust else ()) + (
        tuning_scenarios(args.scenarios, args.preset) if args.scenarios else ())
    spec = tuning.Objective(args.preset, scenarios, args.objective)
    unit = " N" if args.objective == "rms" else ""
    results = {}
    for name in names:
        with _bar(args, total=budget, desc=f"tune {name}") as bar:
            res = tuning.tune(name, budget, method=args.method, spec=spec,
                              progress=lambda i, n, b=bar: b.update(i - b.n))
        results[name] = res
        kept = (f", {res['finite']}/{res['evaluations']} runs stayed in the band"
                if res["finite"] is not None else "")
        human(f"{name}: {args.objective} {res['objective_rms_n']:.4f}{unit} (start "
              f"{res['start_objective_rms_n']:.4f}) with {res['tuned']} "
              f"({res['evaluations']} evaluations{kept})")
    if not args.dry_run:
        command = (f"hoist-twin tune --controller {args.controller} --budget {budget}"
                   + (f" --method {args.method}" if args.method != "sobol" else "")
                   + (" --robust" if args.robust else "")
                   + (f" --scenarios {' '.join(args.scenarios)}" if args.scenarios else "")
                   + (f" --objective {args.objective}" if args.objective != "rms" else ""))
        tuning.save(results, command, output)
        note(f"wrote {output}")
    if args.json:
        outputs.write_json({"preset": args.preset, "objective": args.objective,
                            "budget": budget, "results": results}, args.json)
    return 0


def cmd_bench(args: argparse.Namespace) -> int:
    from twin.studies.bench import CONTROLLERS, run_benchmarks

    # the gate of every run, before the first one (a huge or infinite --duration included)
    check_run(PRESETS["lab"], None, [], args.duration, 0, "mujoco",
              fields=RunFields(duration="--duration"))
    with _bar(args, total=len(CONTROLLERS), desc="bench", unit="loop") as bar:
        res = run_benchmarks(print_fn=_human(args), duration_s=args.duration,
                             progress=lambda: bar.update(1))
    if args.json:
        outputs.write_json(res, args.json)
    return 0


# --- campaign ---------------------------------------------------------------------------------

def add_campaign_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Register ``hoist-twin campaign`` on the CLI's subparsers."""
    ca = subparsers.add_parser(
        "campaign", help="fault campaign: [operation x] kind x side x magnitude x onset x load "
                         "per controller",
        description="One single-fault rollout per case of [operation x] fault kind x side x "
                    "magnitude x onset x load, for each controller: a table (CSV as cases "
                    "finish, JSON), heat maps and the fraction of cases each controller keeps "
                    "within the 10 % band. Rerunning on the same CSV runs only the missing "
                    "cases. --preset deep-shaft runs the deep shaft's operations (docs/"
                    "campaign.md#deep-shaft-campaign).")
    ca.add_argument("--preset", choices=tuple(PRESETS), default=None,
                    help="parameter preset (default lab, or the operations'); deep-shaft "
                         "selects the deep-shaft campaign's defaults")
    ca.add_argument("--operations", metavar="LIST",
                    help="comma-separated fault-free scenarios (built-in names or .toml "
                         "files) to inject the faults into, or 'none' (the preset's "
                         "hoisting profile for --duration, the lab campaign); default none "
                         "on lab, " + ",".join(DEEP_DEFAULT_PHASES) + " on deep-shaft")
    ca.add_argument("--phases", metavar="LIST",
                    help=f"with built-in operations: the phases to put a fault onset in "
                         f"({', '.join(PHASES)}, or all; each operation takes those it has); "
                         "default " + "; ".join(f"{op} {','.join(ph)}" for op, ph in
                                                DEEP_DEFAULT_PHASES.items()))
    ca.add_argument("--controllers", default=",".join(DEFAULT_CONTROLLERS), metavar="LIST",
                    help=f"comma-separated, of {', '.join(registry.names())} or "
                         "package.module:ClassName (default %(default)s)")
    ca.add_argument("--kinds", default=",".join(KINDS), metavar="LIST",
                    help="fault kinds (default %(default)s)")
    ca.add_argument("--sides", default=",".join(ACTUATORS), metavar="LIST",
                    help="faulty EMA (default %(default)s)")
    def mags(table: dict[str, tuple[float, ...]]) -> str:
        return "; ".join(f"{k}={','.join(f'{m:g}' for m in v)}" for k, v in table.items()
                         if k != "stuck")
    ca.add_argument("--magnitudes", action="append", metavar="[KIND=]LIST",
                    help="magnitudes of one kind (KIND=v1,v2; repeatable) or, without KIND, "
                         f"of every kind but stuck; default {mags(DEFAULT_MAGNITUDES)} (lab), "
                         f"{mags(DEEP_MAGNITUDES)} (deep-shaft)")
    ca.add_argument("--onsets", metavar="LIST",
                    help="fault start times, s (default " +
                         ",".join(f"{t:g}" for t in DEFAULT_ONSETS) + "; with operations, "
                         "each operation's --phases); with operations, for every one")
    ca.add_argument("--loads", default=",".join(f"{w:g}" for w in DEFAULT_LOADS),
                    metavar="LIST", help="conveyance load as factors of the preset's "
                                         "skip_mass_kg (default %(default)s)")
    ca.add_argument("--window", type=float, metavar="S",
                    help=f"fault window length, s (default {DEFAULT_WINDOW_S:g}; "
                         f"{DEEP_WINDOW_S:g} with deep-shaft operations)")
    ca.add_argument("--duration", type=float, metavar="S",
                    help=f"run length, s (default {DEFAULT_DURATION_S:g}); operations run "
                         "for their own")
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
    _quiet_flag(ca)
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


def _magnitudes(given: list[str] | None, kinds: tuple[str, ...],
                defaults: dict[str, tuple[float, ...]] = DEFAULT_MAGNITUDES
                ) -> dict[str, tuple[float, ...]]:
    mags = dict(defaults)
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


def _operation(text: str, preset: str | None) -> tuple[Operation, Scenario]:
    """A fault-free scenario (a built-in name or a file) as a campaign operation named by its
    file's stem (its onsets are set by :func:`_operations`)."""
    try:
        path = scenario_path(text)
        sc = load_scenario(path)
        sc.validate()
    except BadInput as e:
        # a file that is not there is this flag's error; a bad key inside one keeps its name
        detail = str(e).removeprefix("--scenario: ") if e.field == "--scenario" else str(e)
        raise BadInput("--operations", f"{text}: {detail}") from None
    if sc.faults or sc.condition is not None:
        raise BadInput("--operations", f"{text} has faults (an operation is a scenario "
                                       "without faults or condition: the campaign adds them)")
    if preset is not None and sc.preset != preset:
        raise BadInput("--operations", f"{text} is on the {sc.preset} preset, not {preset}")
    p = sc.params()
    return Operation(path.stem, p, sc.duration, (), sc.profile_obj(p), sc.events,
                     sc.plant), sc


def _operations(args: argparse.Namespace) -> tuple[Operation, ...]:
    """The operations of ``--operations`` (default: the deep-shaft ones on that preset, none
    on the lab), each with its onsets: ``--onsets`` if given, else its ``--phases``."""
    text = args.operations
    if text is None:
        text = ",".join(DEEP_DEFAULT_PHASES) if args.preset == "deep-shaft" else "none"
    if text.strip() == "none":
        if args.phases is not None:
            raise BadInput("--phases", "applies to operations only (--operations is none)")
        return ()
    if args.duration is not None:
        raise BadInput("--duration", "operations run for their own duration (their scenario's "
                                     "'duration'); give --duration with --operations none")
    names = _names("--operations", text)
    if len(set(names)) != len(names):
        raise BadInput("--operations", f"lists an operation twice ({text})")
    phases = None if args.phases is None else _names("--phases", args.phases)
    if phases == ("all",):
        phases = PHASES
    for ph in phases or ():
        if ph not in PHASES:
            raise BadInput("--phases", f"{ph!r} is not one of {', '.join(PHASES)} or all")
    ops = []
    preset = args.preset
    for name in names:
        op, sc = _operation(name, preset)
        preset = sc.preset
        if args.onsets is not None:
            onsets = _numbers("--onsets", args.onsets)
        elif op.name in DEEP_PHASES:
            table = DEEP_PHASES[op.name]
            wanted = phases or DEEP_DEFAULT_PHASES.get(op.name, tuple(table))
            onsets = tuple(table[ph] for ph in wanted if ph in table)
            if not onsets:
                raise BadInput("--phases", f"{op.name} has none of {', '.join(wanted)} (it "
                                           f"has {', '.join(table)})")
        else:
            raise BadInput("--onsets", f"operation {op.name} has no built-in phases: give "
                                       "--onsets")
        ops.append(op.with_onsets(onsets))
    if ops and len({op.name for op in ops}) != len(ops):
        raise BadInput("--operations", "two operations have the same file name")
    return tuple(ops)


def spec_from_args(args: argparse.Namespace) -> CampaignSpec:
    kinds = _names("--kinds", args.kinds)
    operations = _operations(args)
    preset = args.preset or (operations[0].params.preset_name if operations else "lab")
    deep = bool(operations) and preset == "deep-shaft"     # the deep-shaft defaults
    window = args.window if args.window is not None else \
        DEEP_WINDOW_S if deep else DEFAULT_WINDOW_S
    spec = CampaignSpec(
        preset=preset,
        duration_s=DEFAULT_DURATION_S if args.duration is None else args.duration,
        window_s=window, seed=args.seed,
        controllers=_names("--controllers", args.controllers), kinds=kinds,
        sides=_names("--sides", args.sides),
        magnitudes=_magnitudes(args.magnitudes, kinds,
                               DEEP_MAGNITUDES if deep else DEFAULT_MAGNITUDES),
        onsets_s=DEFAULT_ONSETS if args.onsets is None or operations else
        _numbers("--onsets", args.onsets),
        loads=_numbers("--loads", args.loads), operations=operations)
    spec.validate()
    return spec


def cmd_campaign(args: argparse.Namespace) -> int:
    spec = spec_from_args(args)
    n = len(spec.cases())
    t0 = time.perf_counter()
    gains = resolve_gains(spec, args.gains)
    if args.resume and Path(args.csv).exists():
        read_table(args.csv)         # a file that is no campaign table: refused before the pool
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
        with _bar(args, total=n, desc="campaign", unit="case") as bar:
            rows = run_campaign(spec, ex, args.csv, resume=args.resume, progress=progress,
                                note=lambda s: None if args.quiet else tqdm.write(
                                    s, file=sys.stderr), gains=gains)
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
    runs = ", ".join(f"{op.name} {op.duration_s:g} s" for op in spec.operations) \
        if spec.operations else f"{spec.duration_s:g} s runs"
    print(f"{n} cases ({spec.preset}, {runs}, {spec.window_s:g} s fault "
          f"windows): {n - reused[0]} run in {wall:.1f} s, {reused[0]} found in {args.csv}",
          file=human)
    print(summary_text(summary, rows if spec.operations else None), file=human)
    if args.figures:
        for path in figures(rows, spec, args.figures):
            _stderr(args)(f"wrote {path}")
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
    if getattr(args, "record", None) is not None:
        from twin.io.recording import check_record_path, check_recording_enabled
        check_recording_enabled()
        if args.command == "run":                      # table2's --record is a folder
            check_record_path(args.record, "--record")


COMMANDS = {"run": cmd_run, "params": cmd_params, "export-mjcf": cmd_export,
            "modes": cmd_modes, "bench": cmd_bench, "validate": cmd_validate,
            "tune": cmd_tune, "table2": cmd_table2, "campaign": cmd_campaign}


def _mujoco_warning(message: str) -> None:
    """MuJoCo's warnings as one line on stderr. Its default handler also appends them to
    MUJOCO_LOG.TXT in the working directory, a file the user did not ask for; the twin's own
    checks (the divergence test, the bad-acceleration counter) still raise the run's error."""
    print(f"hoist-twin: MuJoCo: {message.strip()}", file=sys.stderr)


def _compiling_notice() -> None:
    print("hoist-twin: compiling the twin's per-sample code (once per install, ~20 s)",
          file=sys.stderr, flush=True)


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    # process-wide, so the command line's alone (a library user keeps MuJoCo's default);
    # forked workers inherit it
    mujoco.set_mju_user_warning(_mujoco_warning)
    fused.NOTICE = None if getattr(args, "quiet", False) else _compiling_notice
    try:
        check_outputs(args)
        return COMMANDS[args.command](args)
    except BadInput as e:
        print(f"hoist-twin {args.command}: {e}", file=sys.stderr)
        return 2
    except (SimulationFailed, JobInterrupted, viewer.LiveViewError) as e:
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
