"""The paper's Table 2 on the twin: conditions 1-4 x controllers pid, afsmc, afodst on the lab
preset (seed 0, 12 s, tuned gains unchanged across conditions), with the paper's values side
by side and figures in the spirit of its Figs 7-10."""

from __future__ import annotations

import contextlib
import math
import multiprocessing
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from controllers import registry
from twin.files import atomic_path
from twin.gains.factory import make_controller
from twin.plant.faults import PAPER_WINDOWS, condition_faults
from twin.plant.params import PRESETS
from twin.pool import process_pool
from twin.sim.rollout import Rollout
from twin.sim.runner import run

CONTROLLERS = registry.tuned_names()
CONDITIONS = (1, 2, 3, 4)
# paper Table 2 (N): condition -> controller -> ("RMSE" [a root-sum-square], MAE [maximum])
PAPER = {1: {"afsmc": (20.062, 0.927), "afodst": (18.171, 0.833)},
         2: {"afsmc": (22.858, 0.997), "afodst": (18.239, 0.803)},
         3: {"afsmc": (27.374, 1.180), "afodst": (17.938, 0.847)},
         4: {"afsmc": (66.527, 2.802), "afodst": (21.399, 1.015)}}
PAPER_MAX_RATIO_NO_FAULT = {"afsmc": 0.0522, "afodst": 0.0474}


def _one(args: tuple[str, int, int, float, Any]) -> Rollout:
    name, condition, seed, duration, live = args
    p = PRESETS["lab"]
    hook = live.hook(name, condition) if live is not None else None
    r = run(p, make_controller(name, p), condition_faults(condition, duration), duration,
            seed, meta={"condition": condition}, on_chunk=hook)
    error = getattr(hook, "delivery_error", None)
    if error:         # the view missed the run's end (said on stderr, in the worker)
        r.meta["live_delivery_error"] = error
    return r


def delivery_errors(runs: dict[tuple[int, str], Rollout]) -> list[str]:
    """The live view's final flush failures of :func:`run_table2`'s runs (with ``live``):
    ``table2`` then exits 1 after writing its other outputs, as ``run`` does."""
    return [r.meta["live_delivery_error"] for r in runs.values()
            if r.meta.get("live_delivery_error")]


def run_table2(seed: int = 0, duration_s: float = 12.0, workers: int = 2,
               progress: Callable[[], None] | None = None, live: Any = None
               ) -> tuple[list[dict[str, Any]], dict[tuple[int, str], Rollout]]:
    """Every (condition, controller) run on ``workers`` processes (0: in this one, in
    order). ``live``: an object whose ``hook(controller, condition)`` gives each run's
    ``on_chunk`` hook, called in the process that runs it (``twin.io.live.ComparisonLive``);
    with it, workers start fresh (``spawn``) rather than as forks of a process that may run
    rerun's threads."""
    jobs = [(c, k, seed, duration_s, live) for k in CONDITIONS for c in CONTROLLERS]
    runs: dict[tuple[int, str], Rollout] = {}
    context = multiprocessing.get_context("spawn") if live is not None else None
    with contextlib.ExitStack() as stack:
        if workers > 0:
            ex = stack.enter_context(process_pool(workers, context))
            results = ex.map(_one, jobs)
        else:
            results = map(_one, jobs)
        for (name, k, _, _, _), r in zip(jobs, results, strict=True):
            runs[k, name] = r
            if progress:
                progress()
    rows = [{"condition": k, "controller": c, **runs[k, c].metrics()}
            for k in CONDITIONS for c in CONTROLLERS]
    return rows, runs


def shape_summary(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """What must reproduce (SPEC Sec. 6), checked on the rows."""
    by = {(r["condition"], r["controller"]): r for r in rows}
    out: dict[str, Any] = {}
    def growth(c: str, key: str) -> float:
        # NaN when condition 1 has no tension difference (a run shorter than the hoist's start)
        before = by[1, c][key]
        return by[4, c][key] / before if before > 0 else math.nan

    for c in ("afsmc", "afodst", "pid"):
        out[f"{c}_rss_growth_1_to_4"] = growth(c, "rss_n")
        out[f"{c}_max_growth_1_to_4"] = growth(c, "max_abs_n")
    out["paper_afsmc_growth"] = (66.527 / 20.062, 2.802 / 0.927)
    out["paper_afodst_growth"] = (21.399 / 18.171, 1.015 / 0.833)
    out["afodst_no_worse_than_afsmc"] = {
        k: bool(by[k, "afodst"]["rms_n"] <= by[k, "afsmc"]["rms_n"] and
                by[k, "afodst"]["max_abs_n"] <= by[k, "afsmc"]["max_abs_n"])
        for k in CONDITIONS}
    out["afodst_within_band"] = {k: by[k, "afodst"]["within_regulation"] for k in CONDITIONS}
    return out


def markdown(rows: list[dict[str, Any]]) -> str:
    lines = ["| condition | controller | rms (N) | rss (N) | max abs (N) | max ratio | in band "
             "| paper RMSE* (N) | paper MAE (N) |", "|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        paper = PAPER[r["condition"]].get(r["controller"])
        pr = f"{paper[0]:.3f} | {paper[1]:.3f}" if paper else "- | -"
        lines.append(f"| {r['condition']} | {r['controller']} | {r['rms_n']:.4f} | "
                     f"{r['rss_n']:.3f} | {r['max_abs_n']:.4f} | {100 * r['max_ratio']:.2f} % | "
                     f"{'yes' if r['within_regulation'] else 'NO'} | {pr} |")
    s = shape_summary(rows)
    lines += ["", "*The paper's \"RMSE\" column fits a root-sum-square over ~12 000 samples "
              "(SPEC Sec. 6): compare it with rss.", "",
              f"Growth from condition 1 to 4 (rss, max): AFSMC x{s['afsmc_rss_growth_1_to_4']:.2f}"
              f", x{s['afsmc_max_growth_1_to_4']:.2f} (paper x3.32, x3.02); AFODST "
              f"x{s['afodst_rss_growth_1_to_4']:.2f}, x{s['afodst_max_growth_1_to_4']:.2f} "
              f"(paper x1.18, x1.22); PID x{s['pid_rss_growth_1_to_4']:.2f}, "
              f"x{s['pid_max_growth_1_to_4']:.2f}.",
              "AFODST no worse than AFSMC (rms and max): " +
              ", ".join(f"condition {k}: {'yes' if v else 'no'}"
                        for k, v in s["afodst_no_worse_than_afsmc"].items()) + "."]
    return "\n".join(lines) + "\n"


def _shade(ax) -> None:
    for a, b in PAPER_WINDOWS:
        ax.axvspan(a, b, color="0.85", zorder=0)


def figures(runs: dict[tuple[int, str], Rollout], out_dir: str) -> list[str]:
    """PNG figures in the spirit of the paper's Figs 7-10; returns the paths written."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    colours = {"pid": "tab:gray", "afsmc": "tab:blue", "afodst": "tab:red"}

    def d_f(r: Rollout) -> np.ndarray:
        return r.tension_n[:, 0] - r.tension_n[:, 1]

    def save(fig, title: str, name: str) -> str:
        fig.suptitle(title)
        fig.tight_layout()
        with atomic_path(out / name) as tmp:
            fig.savefig(tmp, dpi=110)
        plt.close(fig)
        return str(out / name)

    # Fig. 7: no faults
    fig, ax = plt.subplots(2, 2, figsize=(12, 7), sharex=True)
    for j, c in enumerate(("afsmc", "afodst")):
        r = runs[1, c]
        ax[0, j].plot(r.time_s, r.tension_n[:, 0], label="left")
        ax[0, j].plot(r.time_s, r.tension_n[:, 1], label="right")
        ax[0, j].set(title=f"rope tension, {c.upper()}", ylabel="N")
        ax[0, j].legend()
    for c in CONTROLLERS:
        r = runs[1, c]
        ax[1, 0].plot(r.time_s, d_f(r), color=colours[c], label=c, lw=0.8)
        ax[1, 1].plot(r.time_s, 100 * d_f(r) / r.tension_n.mean(axis=1), color=colours[c],
                      label=c, lw=0.8)
    ax[1, 1].axhline(10, color="k", ls="--")
    ax[1, 1].axhline(-10, color="k", ls="--")
    ax[1, 0].set(title="tension difference", ylabel="N", xlabel="t (s)")
    ax[1, 1].set(title="difference / mean tension (+-10 % band)", ylabel="%", xlabel="t (s)")
    ax[1, 0].legend()
    paths.append(save(fig, "Condition 1: no faults (cf. paper Fig. 7)", "fig7_no_faults.png"))

    # Figs. 8 and 10: fault conditions per controller
    for c, num in (("afsmc", 8), ("afodst", 10), ("pid", "8b")):
        fig, ax = plt.subplots(2, 2, figsize=(12, 7), sharex=True)
        for j, k in enumerate((2, 3, 4)):
            a = ax.flat[j]
            r = runs[k, c]
            _shade(a)
            a.plot(r.time_s, r.tension_n[:, 0], label="left")
            a.plot(r.time_s, r.tension_n[:, 1], label="right")
            a.set(title=f"condition {k}", ylabel="N")
            a.legend()
            ax[1, 1].plot(r.time_s, d_f(r), lw=0.8, label=f"condition {k}")
        _shade(ax[1, 1])
        ax[1, 1].set(title="tension difference", ylabel="N", xlabel="t (s)")
        ax[1, 1].legend()
        paths.append(save(fig, f"{c.upper()} under right-EMA faults (shaded), cf. paper "
                          f"Fig. {num}", f"fig{num}_{c}_faults.png"))

    # Fig. 9: observer and allocation of AFODST
    fig, ax = plt.subplots(3, 2, figsize=(12, 9), sharex=True)
    for k in (2, 3, 4):
        r = runs[k, "afodst"]
        tel = r.telemetry
        for i, side in enumerate(("left", "right")):
            if k == 4:
                ax[0, i].plot(r.time_s, r.motor_speed_rad_s[:, i], label="measured", lw=0.8)
                ax[0, i].plot(r.time_s, tel["speed_estimate"][:, i], "--", label="estimated",
                              lw=0.8)
                ax[0, i].set(title=f"{side} EMA speed, condition 4", ylabel="rad/s")
                ax[0, i].legend()
            ax[1, i].plot(r.time_s, tel["fault_estimate"][:, i], lw=0.6,
                          label=f"condition {k}")
            ax[1, i].set(title=f"{side} fault estimate f_hat_2", ylabel="rad/s^2")
        ax[2, 0].plot(r.time_s, tel["fault_indicator"][:, 1] - tel["fault_indicator"][:, 0],
                      label=f"condition {k}")
        ax[2, 1].plot(r.time_s, tel["allocation_mu"], label=f"condition {k}")
    for a in ax.flat:
        _shade(a)
    ax[1, 1].legend()
    ax[2, 0].set(title="fault indicator, right minus left", xlabel="t (s)")
    ax[2, 1].set(title="allocation mu (left EMA's share)", xlabel="t (s)", ylim=(0, 1))
    ax[2, 1].legend()
    paths.append(save(fig, "AFODST fault observer and fuzzy allocation (cf. paper Fig. 9)",
                      "fig9_observer_allocation.png"))
    return paths
