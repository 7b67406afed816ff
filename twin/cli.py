"""``hoist-twin``: the command line (CONTRACT.md). Exit codes: 0 success, 2 bad input (one line
on stderr naming the field or flag), 1 anything else (a diverged simulation included)."""

from __future__ import annotations

import argparse
import sys
from typing import Any, NoReturn

from twin.errors import BadInput, SimulationDiverged


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:   # one line, exit 2 (CONTRACT)
        self.exit(2, f"{self.prog}: {message}\n")


def _scenario_flags(p: argparse.ArgumentParser, *, run: bool = False) -> None:
    p.add_argument("--scenario", metavar="FILE.toml", help="scenario file (TOML)")
    p.add_argument("--preset", choices=("lab", "deep-shaft"), help="parameter preset")
    if run:
        p.add_argument("--controller", choices=("none", "pid", "afsmc", "afodst"))
        p.add_argument("--condition", type=int, choices=(1, 2, 3, 4),
                       help="inject the paper's condition-k faults")
        p.add_argument("--plant", choices=("mujoco", "ode"))
        p.add_argument("--duration", type=float, metavar="S", help="run length, s")
        p.add_argument("--seed", type=int, metavar="N")


def build_parser() -> argparse.ArgumentParser:
    ap = _Parser(prog="hoist-twin", description="Blair hoist rope-tension digital twin")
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
    tu.add_argument("--controller", choices=("pid", "afsmc", "afodst", "all"), default="all")
    tu.add_argument("--budget", type=int, default=None, metavar="N",
                    help="rollouts per controller (default 64)")
    tu.add_argument("--dry-run", action="store_true", help="print, do not store the gains")
    tu.add_argument("--output", metavar="FILE.json",
                    help="write the gains here (for run --gains) instead of the defaults")
    tu.add_argument("--preset", choices=("lab", "deep-shaft"), default="lab",
                    help="lab: tune the gains; other: tune the scale of the lab gains")
    tu.add_argument("--method", choices=("sobol", "de"), default="sobol",
                    help="sobol search (the stored defaults) or differential evolution")
    tu.add_argument("--robust", action="store_true",
                    help="add the built-in fault scenarios (twin.tuning.ROBUST_SCENARIOS)")
    tu.add_argument("--scenarios", nargs="+", metavar="FILE.toml",
                    help="add these scenario files' faults to the objective")
    tu.add_argument("--objective", choices=("rms", "max-ratio"), default="rms",
                    help="the metric whose worst value over all runs is minimized")
    from twin.campaign import add_parser as add_campaign_parser
    add_campaign_parser(sub)
    be = sub.add_parser("bench", help="closed-loop speed against bare mj_step")
    be.add_argument("--json", metavar="OUT.json")
    return ap


def _scenario(args: argparse.Namespace):
    from twin import scenario

    flags: dict[str, Any] = {"preset": args.preset}
    for name in ("controller", "plant", "duration", "seed", "condition"):
        if hasattr(args, name):
            flags[name] = getattr(args, name)
    return scenario.load(args.scenario).with_flags(**flags)


def _params(args: argparse.Namespace):
    sc = _scenario(args)
    p = sc.params()
    segments = getattr(args, "segments", None)
    if segments is not None:
        if not 1 <= segments <= 256:
            raise BadInput("--segments", f"must be between 1 and 256 (got {segments})")
        p = p.replace(rope_segments=segments)
    return sc, p


def cmd_run(args: argparse.Namespace) -> int:
    from twin import outputs
    from twin.rollout import make_controller, simulate

    sc = _scenario(args)
    from twin.plant import choose_timestep

    p = sc.params()
    dt = choose_timestep(p)
    controller = make_controller(sc.controller, p, args.gains, preset=sc.preset)
    condition = sc.condition if sc.condition is not None else (None if sc.faults else 1)
    meta = {"preset": sc.preset, "controller": sc.controller, "plant": sc.plant,
            "condition": condition, "seed": sc.seed, "duration_s": sc.duration,
            "control_period_s": p.control_period_s, "timestep_s": dt}
    if sc.plant == "ode":
        from twin.ode import simulate_ode as run_plant
    else:
        run_plant = simulate
    try:
        r = run_plant(p, controller, sc.fault_list(), sc.duration, sc.seed, meta)
    except SimulationDiverged as e:
        if args.record and e.rollout is not None:
            from twin.recording import write_recording
            write_recording(e.rollout, args.record, p, error=str(e))
        raise
    if args.record:
        from twin.recording import write_recording
        write_recording(r, args.record, p)
    summary = outputs.run_summary(r)
    if args.trace:
        outputs.write_trace(r, args.trace)
    if args.json:
        outputs.write_json(summary, args.json)
    human = sys.stderr if args.json == "-" else sys.stdout
    m = summary["metrics"]
    print(f"{sc.preset} / {sc.controller} / condition {condition}: "
          f"{summary['samples']} samples, dt {meta['timestep_s']:.3g} s", file=human)
    print(f"  static tensions  {summary['static_tension_n'][0]:.4f} N, "
          f"{summary['static_tension_n'][1]:.4f} N", file=human)
    print(f"  tension diff     rms {m['rms_n']:.4f} N   rss {m['rss_n']:.3f} N   "
          f"max {m['max_abs_n']:.4f} N", file=human)
    print(f"  max |dF|/F_avg   {100 * m['max_ratio']:.2f} %  "
          f"({'within' if m['within_regulation'] else 'OUTSIDE'} the 10 % band)", file=human)
    print(f"  wall {summary['wall_s']:.2f} s  ({summary['realtime_factor']:.1f}x real time)",
          file=human)
    return 0


def cmd_params(args: argparse.Namespace) -> int:
    from twin import outputs
    from twin.params import sources

    _, p = _params(args)
    values = p.as_dict()
    if args.json:
        outputs.write_json(values, args.json)
        return 0
    src = sources()
    width = max(map(len, values))
    for name, value in values.items():
        print(f"{name:<{width}}  {value!s:<22}  {src[name]}")
    return 0


def cmd_export(args: argparse.Namespace) -> int:
    from twin import outputs
    from twin.plant import MujocoPlant

    _, p = _params(args)
    plant = MujocoPlant.from_params(p)
    outputs._write_text(args.output, plant.standalone_xml(plant.solve_equilibrium()))
    return 0


def cmd_modes(args: argparse.Namespace) -> int:
    from twin import outputs
    from twin.modes import natural_frequencies_hz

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


def cmd_validate(args: argparse.Namespace) -> int:
    from twin import outputs
    from twin.validate import run_validation

    res = run_validation(args.preset or "lab", print_fn=print)
    if args.json:
        outputs.write_json(res, args.json)
    return 0 if all(c["passed"] for c in res["cases"]) else 1


def cmd_table2(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from twin import outputs, table2

    with tqdm(total=len(table2.CONDITIONS) * len(table2.CONTROLLERS), desc="table2",
              file=sys.stderr) as bar:
        if not args.duration > 0:
            raise BadInput("--duration", f"must be positive (got {args.duration})")
        rows, runs = table2.run_table2(seed=args.seed, duration_s=args.duration,
                                       progress=lambda: bar.update(1))
    md = table2.markdown(rows)
    if args.json:
        outputs.write_json({"rows": rows, "shape": table2.shape_summary(rows)}, args.json)
    if args.markdown:
        outputs._write_text(args.markdown, md)
    if args.figures:
        for path in table2.figures(runs, args.figures):
            print(f"wrote {path}", file=sys.stderr)
    if args.record:
        from pathlib import Path

        from twin.params import PRESETS
        from twin.recording import write_comparison
        Path(args.record).mkdir(parents=True, exist_ok=True)
        for k in table2.CONDITIONS:
            path = str(Path(args.record) / f"condition{k}.rrd")
            write_comparison({c: runs[k, c] for c in table2.CONTROLLERS}, path,
                             PRESETS["lab"])
            print(f"wrote {path}", file=sys.stderr)
    if args.json != "-":
        print(md)
    return 0


def cmd_tune(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from twin import tuning

    names = ("pid", "afsmc", "afodst") if args.controller == "all" else (args.controller,)
    default = tuning.DEFAULT_BUDGET if args.preset == "lab" else tuning.PRESET_BUDGET
    budget = default if args.budget is None else args.budget
    if budget < 1:
        raise BadInput("--budget", f"must be >= 1 (got {budget})")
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
                                     f"--budget {budget}")
        return 0
    scenarios = (tuning.ROBUST_SCENARIOS if args.robust else ()) + (
        tuning.scenarios_from_files(args.scenarios, args.preset) if args.scenarios else ())
    spec = tuning.Objective(args.preset, scenarios, args.objective)
    from pathlib import Path

    from controllers.tuned import GAINS_FILE
    defaults = not args.output or Path(args.output).resolve() == GAINS_FILE.resolve()
    if spec != tuning.Objective(args.preset) and defaults and not args.dry_run:
        raise BadInput("--output", "fault scenarios or another objective: give --output FILE "
                                   "other than the stored defaults (tuned on condition 1 "
                                   "only, the fair comparison of table2)")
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
        if args.output:
            tuning.save(results, command + f" --output {args.output}", Path(args.output))
        else:
            tuning.save(results, command)
    return 0


def cmd_bench(args: argparse.Namespace) -> int:
    from twin import outputs
    from twin.bench import run_benchmarks

    res = run_benchmarks(print_fn=print)
    if args.json:
        outputs.write_json(res, args.json)
    return 0


def cmd_campaign(args: argparse.Namespace) -> int:
    from twin.campaign import cmd_campaign as run
    return run(args)


COMMANDS = {"run": cmd_run, "params": cmd_params, "export-mjcf": cmd_export,
            "modes": cmd_modes, "bench": cmd_bench, "validate": cmd_validate,
            "tune": cmd_tune, "table2": cmd_table2, "campaign": cmd_campaign}


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return COMMANDS[args.command](args)
    except BadInput as e:
        print(f"hoist-twin {args.command}: {e}", file=sys.stderr)
        return 2
    except SimulationDiverged as e:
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
