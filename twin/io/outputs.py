"""Writers for CONTRACT's outputs: ``run --json`` and ``run --trace`` CSV."""

from __future__ import annotations

import csv
import io
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np

from twin.sim.metrics import json_value  # noqa: F401  (re-exported for the writers)
from twin.sim.rollout import Rollout

TRACE_COLUMNS = ("time_s", "tension_left_n", "tension_right_n", "tension_diff_n",
                 "tension_ratio", "current_cmd_left_a", "current_cmd_right_a",
                 "carriage_left_m", "carriage_right_m", "fault_indicator_left",
                 "fault_indicator_right", "allocation_mu",
                 # extensions
                 "current_left_a", "current_right_a", "motor_speed_left_rad_s",
                 "motor_speed_right_rad_s", "ema_force_left_n", "ema_force_right_n",
                 "skip_roll_rad", "fault_injected_left", "fault_injected_right")


def run_summary(r: Rollout) -> dict[str, Any]:
    meta = r.meta
    sim_s = r.samples_done * meta.get("control_period_s", 1e-3)
    return {
        "preset": meta.get("preset"), "controller": meta.get("controller"),
        "plant": meta.get("plant"), "condition": meta.get("condition"),
        "seed": meta.get("seed"), "duration_s": meta.get("duration_s"),
        "samples": r.samples_done,
        "metrics": r.metrics(),
        "static_tension_n": [float(x) for x in r.static_tension_n],
        "wall_s": r.wall_s,
        "realtime_factor": sim_s / r.wall_s if r.wall_s > 0 else None,
        "timestep_s": meta.get("timestep_s"),
    }


def trace_table(r: Rollout) -> np.ndarray:
    n = r.samples_done
    t = r.tension_n[:n]
    d_f = t[:, 0] - t[:, 1]
    nan = np.full(n, np.nan)
    ind = r.telemetry.get("fault_indicator")
    ind = ind[:n] if ind is not None else np.stack([nan, nan], axis=1)
    mu = r.telemetry.get("allocation_mu")
    mu = mu[:n] if mu is not None else nan
    cols = [r.time_s[:n], t[:, 0], t[:, 1], d_f, d_f / t.mean(axis=1),
            r.current_cmd_a[:n, 0], r.current_cmd_a[:n, 1], r.carriage_m[:n, 0],
            r.carriage_m[:n, 1], ind[:, 0], ind[:, 1], mu,
            r.current_a[:n, 0], r.current_a[:n, 1], r.motor_speed_rad_s[:n, 0],
            r.motor_speed_rad_s[:n, 1], r.ema_force_n[:n, 0], r.ema_force_n[:n, 1],
            r.skip_roll_rad[:n], r.fault_injected[:n, 0], r.fault_injected[:n, 1]]
    return np.column_stack(cols)


def write_trace(r: Rollout, path: str) -> None:
    """One row per controller sample; cells a controller does not have are empty."""
    table = trace_table(r)
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(TRACE_COLUMNS)
    for row in table:
        w.writerow(["" if np.isnan(x) else f"{x:.10g}" for x in row])
    write_text(path, buf.getvalue())


def write_json(obj: Any, path: str) -> None:
    write_text(path, json.dumps(obj, indent=2) + "\n")


def write_text(path: str, text: str) -> None:
    if path == "-":
        sys.stdout.write(text)
    else:
        Path(path).write_text(text)
