"""How far the operations table's numbers (docs/operations.md, seed 0) move with the run's seed:
each scenario of docs/operations/operations.py, for each controller, with seeds 1-3 (the seed
draws the deep shaft's 1 mm rms winding-length noise). `python docs/operations/seeds.py
[OUT_DIR] [WORKERS]` (default docs/operations, 2 workers; ~12 min of wall time on 2 cores;
WORKERS = table: only print the table of OUT_DIR/seeds.json).
Writes seeds.json and prints the table of docs/operations.md#seed-spread: seed 0 (from
operations.json, written by operations.py), then the smallest and largest over seeds 0-3, of
max dF/F_avg, peak load-cell tension and slack time."""

import json
import math
import sys
from pathlib import Path

from twin import SimulationDiverged
from twin.io.scenario import Scenario
from twin.studies.executors import make_executor

sys.path.insert(0, str(Path(__file__).parent))
from operations import CONTROLLERS, SCENARIOS  # noqa: E402

SEEDS = (1, 2, 3)
SEED0 = Path(__file__).parent / "operations.json"
CONTROLLED = tuple(c for c in CONTROLLERS if c != "none")   # none: brakes on, as in the table
KEYS = ("max_ratio", "peak_tension_n", "slack_s", "snatch_factor", "min_rope_tension_n")


def one(name: str, controller: str, seed: int) -> dict:
    sc = Scenario.load(f"scenarios/{name}.toml").with_flags(controller=controller, seed=seed)
    try:
        r, diverged = sc.simulate(), None
    except SimulationDiverged as e:
        r, diverged = e.rollout, str(e)
    m = r.metrics()
    return {"scenario": name, "controller": controller, "seed": seed,
            **{k: m.get(k) for k in KEYS}, "diverged": diverged,
            "realtime_factor": r.samples_done * r.params.control_period_s / r.wall_s}


def main(out_dir: str = "docs/operations", workers: str = "2") -> None:
    """Run the cases (``workers`` = "table": only print the table of OUT_DIR/seeds.json)."""
    path = Path(out_dir, "seeds.json")
    if workers == "table":
        print_table(json.loads(path.read_text()))
        return
    cases = [(n, c, s) for n in SCENARIOS for c in CONTROLLED for s in SEEDS]
    rows = []
    with make_executor(workers=int(workers)) as ex:
        for row in ex.map(one, *zip(*cases, strict=True)):
            rows.append(row)         # written as the cases finish: nothing is lost on a stop
            path.write_text(json.dumps(rows, indent=1) + "\n")
    print_table(rows)


def _percent(v: float) -> str:
    return f"{v:.1%}" if math.isfinite(v) else "inf"


def print_table(rows: list[dict]) -> None:
    """Seed 0 (operations.json), then the smallest and largest over seeds 0-3."""
    seed0 = json.loads(SEED0.read_text())
    print("| scenario | controller | max dF/F_avg | peak load-cell tension (kN) | slack (s) |")
    print("|---|---|---|---|---|")
    for n in SCENARIOS:
        for c in CONTROLLED:
            first = {"seed": 0, **{k: seed0[n][c][k] for k in KEYS},
                     "diverged": seed0[n][c]["diverged"]}
            rs = [first] + [r for r in rows if r["scenario"] == n and r["controller"] == c]

            def cell(key: str, fmt, rs: list = rs) -> str:
                v = [r[key] for r in rs]
                return f"{fmt(v[0])} ({fmt(min(v))} - {fmt(max(v))})"
            print(f"| {n.removeprefix('deep_shaft_').replace('_', ' ')} | {c} | "
                  f"{cell('max_ratio', _percent)} | "
                  f"{cell('peak_tension_n', lambda v: f'{v / 1e3:.1f}')} | "
                  f"{cell('slack_s', lambda v: f'{v:.3f}')} |"
                  + "".join(f" diverged (seed {r['seed']}): {r['diverged']}" for r in rs
                            if r["diverged"]), flush=True)


if __name__ == "__main__":
    main(*sys.argv[1:])
