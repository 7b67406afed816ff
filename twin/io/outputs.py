"""Writers for CONTRACT's outputs: ``run --json`` and ``run --trace`` CSV, each written
atomically (``twin.files``); a run that failed writes them too, up to the failure."""

from __future__ import annotations

import csv
import io
import json
import math
from typing import Any

import numpy as np

from twin import files
from twin.errors import SimulationFailed
from twin.sim.metrics import json_value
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
    """``run --json``'s document (CONTRACT)."""
    meta = r.meta
    sim_s = r.samples_done * meta.get("control_period_s", 1e-3)
    return {
        "preset": meta.get("preset"), "controller": meta.get("controller"),
        "plant": meta.get("plant"), "condition": meta.get("condition"),
        "seed": meta.get("seed"), "duration_s": meta.get("duration_s"),
        "samples": r.samples_done,
        "metrics": r.metrics() if r.samples_done else None,
        "static_tension_n": [float(x) for x in r.static_tension_n],
        "wall_s": r.wall_s,
        "realtime_factor": sim_s / r.wall_s if r.wall_s > 0 else None,
        "timestep_s": meta.get("timestep_s"),
    }


def failed_summary(r: Rollout, error: SimulationFailed) -> dict[str, Any]:
    """:func:`run_summary` of the samples done before ``error``, with the error, its kind
    (``SimulationDiverged`` or ``ControllerFailed``) and the simulated time it happened at.
    The metrics are over the samples done (none: null), except ``within_regulation``, which
    is false for a run that failed (as in a campaign's rows)."""
    out = run_summary(r)
    if out["metrics"] is not None:
        out["metrics"] = {k: json_value(v) for k, v in out["metrics"].items()}
        out["metrics"]["within_regulation"] = False
    out.update(error=str(error), error_kind=type(error).__name__, failed_at_s=error.time_s,
               planned_samples=r.samples)
    return out


def trace_table(r: Rollout) -> np.ndarray:
    n = r.samples_done
    t = r.tension_n[:n]
    d_f = t[:, 0] - t[:, 1]
    nan = np.full(n, np.nan)
    ind = r.telemetry.get("fault_indicator")
    ind = ind[:n] if ind is not None else np.stack([nan, nan], axis=1)
    mu = r.telemetry.get("allocation_mu")
    mu = mu[:n] if mu is not None else nan
    with np.errstate(divide="ignore", invalid="ignore"):     # both load cells slack
        ratio = d_f / t.mean(axis=1)
    ratio = np.where(np.isnan(ratio), math.inf, ratio)          # as max_ratio counts it
    cols = [r.time_s[:n], t[:, 0], t[:, 1], d_f, ratio,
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
    files.write_text(path, buf.getvalue())


def plain(v: Any) -> Any:
    """``v`` as plain JSON values: numpy numbers and arrays as Python ones, non-finite
    floats as null (:func:`json_value`, all the way down)."""
    if isinstance(v, dict):
        return {str(k): plain(x) for k, x in v.items()}
    if isinstance(v, list | tuple):
        return [plain(x) for x in v]
    if hasattr(v, "tolist"):                 # numpy scalars and arrays
        return plain(v.tolist())
    return json_value(v)


def write_json(obj: Any, path: str) -> None:
    """``obj`` as standard JSON to ``path`` (atomically; ``"-"`` = standard output):
    non-finite numbers are null, never the non-standard ``Infinity``/``NaN``."""
    files.write_text(path, json.dumps(plain(obj), indent=2, allow_nan=False) + "\n")


def write_text(path: str, text: str) -> None:
    files.write_text(path, text)
