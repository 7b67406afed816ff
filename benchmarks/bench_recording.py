"""Cost of ``--record`` against the rollout it records: `python benchmarks/bench_recording.py`.

Runs the 12 s lab rollout (pid by default, condition 4), then writes its recording several times and
prints the best and median write time as a fraction of the rollout's wall time (target <= 10 %).
The one-off ``import rerun`` of a fresh process is measured separately (a subprocess), because
it is paid once per process, not per recording.
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from controllers import registry
from twin import make_controller, simulate
from twin.io.recording import write_recording
from twin.plant.faults import condition_faults
from twin.plant.mujoco_plant import choose_timestep
from twin.plant.params import PRESETS

TARGET = 0.10


def import_seconds() -> float:
    """Wall time of ``import rerun`` in a fresh interpreter that already has numpy, mujoco
    and scipy loaded (as the CLI has when it records)."""
    code = ("import time, numpy, mujoco, scipy.linalg; t = time.perf_counter(); import rerun; "
            "print(time.perf_counter() - t)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True)
    return float(out.stdout.strip())


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--preset", default="lab", choices=sorted(PRESETS))
    ap.add_argument("--controller", default="pid", choices=registry.names())
    ap.add_argument("--duration", type=float, default=12.0)
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args(argv)
    p = PRESETS[args.preset]
    dt = choose_timestep(p)
    meta = {"preset": args.preset, "controller": args.controller, "plant": "mujoco",
            "condition": 4,
            "control_period_s": p.control_period_s, "timestep_s": dt}
    r = simulate(p, make_controller(args.controller, p),
                 faults=condition_faults(4, args.duration), duration_s=args.duration, meta=meta)
    walls = []
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "bench.rrd"
        for _ in range(args.repeats):
            out.unlink(missing_ok=True)     # a fresh target, as in a CLI run
            t0 = time.perf_counter()
            write_recording(r, out, p)
            walls.append(time.perf_counter() - t0)
        size = out.stat().st_size
    best, median = min(walls), statistics.median(walls)
    imp = import_seconds()
    print(f"{args.preset}, {args.controller}, condition 4, {args.duration:g} s: "
          f"{r.samples_done} samples, {len(r.frame_samples)} 3D frames, "
          f"recording {size / 1e6:.1f} MB")
    print(f"  rollout wall        {r.wall_s:.3f} s")
    print(f"  write_recording     best {best:.3f} s  median {median:.3f} s")
    print(f"  ratio write/rollout best {best / r.wall_s:.3f}  median {median / r.wall_s:.3f}  "
          f"(target <= {TARGET:.2f})")
    print(f"  one-off import rerun {imp:.3f} s per process "
          f"({imp / r.wall_s:.2f} of this rollout; not per recording)")
    return 0 if median / r.wall_s <= TARGET else 1


if __name__ == "__main__":
    sys.exit(main())
