"""``run --plot``: one figure of a run (matplotlib, drawn off-screen with the Agg canvas; the
global pyplot backend is left alone): rope tensions, dF/F_avg with the +/-10 % band, the EMA
q-axis currents, and the injected fault windows (ground truth) shaded on every panel.

>>> import twin, tempfile, os
>>> from twin.io.plot import plot_run
>>> r = twin.simulate(twin.preset("lab"), "pid", duration_s=0.2)
>>> path = os.path.join(tempfile.mkdtemp(), "run.png")
>>> plot_run(r, path); os.path.getsize(path) > 10_000
True
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from twin.errors import BadInput
from twin.plant.rope import SIDES
from twin.sim.metrics import REGULATION_LIMIT
from twin.sim.rollout import Rollout, fault_windows

FORMATS = (".png", ".pdf", ".svg")
SIDE_COLORS = ("tab:blue", "tab:orange")
FAULT_COLORS = ("tab:blue", "tab:red")


def check_plot_path(path: str | os.PathLike, flag: str = "--plot") -> None:
    """Refuse, before the run, a figure path matplotlib cannot write (BadInput naming
    ``flag``)."""
    p = Path(path)
    if p.suffix.lower() not in FORMATS:
        raise BadInput(flag, f"must end in {', '.join(FORMATS)} (got {str(path)!r})")
    if p.is_dir() or not p.parent.is_dir():
        raise BadInput(flag, f"{str(path)!r} is a directory or in a missing one")


def _title(r: Rollout) -> str:
    meta = r.meta
    parts = [str(meta[k]) for k in ("preset", "controller", "plant") if meta.get(k)]
    if meta.get("condition") is not None:
        parts.append(f"condition {meta['condition']}")
    return " / ".join(parts) or "hoist-twin run"


def plot_run(r: Rollout, path: str | os.PathLike, *, error: str | None = None,
             dpi: int = 110) -> None:
    """Write the figure of the samples of ``r`` that ran to ``path`` (.png, .pdf or .svg);
    ``error``: the run stopped with it (marked at the failure time)."""
    n = r.samples_done
    t = r.time_s[:n]
    tension = r.tension_n[:n]
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = (tension[:, 0] - tension[:, 1]) / tension.mean(axis=1)

    fig = Figure(figsize=(11, 8.5), layout="constrained")
    FigureCanvasAgg(fig)
    ax_t, ax_r, ax_i = fig.subplots(3, 1, sharex=True)
    for i, side in enumerate(SIDES):
        ax_t.plot(t, tension[:, i], color=SIDE_COLORS[i], lw=0.8, label=f"{side} rope")
        ax_i.plot(t, r.current_a[:n, i], color=SIDE_COLORS[i], lw=0.8,
                  label=f"{side} measured")
        ax_i.plot(t, r.current_cmd_a[:n, i], color=SIDE_COLORS[i], lw=0.6, ls="--",
                  alpha=0.8, label=f"{side} commanded")
    ax_t.set(ylabel="tension at the load cell (N)")
    limit = 100 * REGULATION_LIMIT
    ax_r.axhspan(-limit, limit, color="tab:green", alpha=0.08, lw=0,
                 label=f"+/-{limit:g} % band")
    for sign in (1, -1):
        ax_r.axhline(sign * limit, color="tab:green", lw=0.8, ls="--")
    ax_r.plot(t, 100 * ratio, color="tab:purple", lw=0.8, label="dF / F_avg")
    ax_r.set(ylabel="dF / F_avg (%)")
    ax_i.set(ylabel="EMA q-axis current (A)", xlabel="time (s)")

    shaded = set()
    for i, side in enumerate(SIDES):
        for a, b in fault_windows(t, r.fault_injected[:n, i]):
            for ax in (ax_t, ax_r, ax_i):
                label = f"{side} EMA fault" if (ax is ax_t and side not in shaded) else None
                ax.axvspan(a, b, color=FAULT_COLORS[i], alpha=0.12, lw=0, label=label)
            shaded.add(side)
    if error:
        t_fail = n * (r.meta.get("control_period_s") or 1e-3)
        for ax in (ax_t, ax_r, ax_i):
            ax.axvline(t_fail, color="k", lw=1.2)
        ax_t.annotate(f"stopped: {error}", (t_fail, 1.0), xycoords=("data", "axes fraction"),
                      ha="right", va="bottom", fontsize=8, color="k")
    for ax in (ax_t, ax_r, ax_i):
        ax.grid(alpha=0.3)
        ax.legend(loc="upper left", fontsize=8, ncols=2)
    if n:
        ax_i.set_xlim(t[0], t[-1] if n > 1 else t[0] + 1e-3)
        m = r.metrics()
        summary = (f"rms dF {m['rms_n']:.4g} N, max |dF| {m['max_abs_n']:.4g} N, "
                   f"max dF/F_avg {100 * m['max_ratio']:.2f} % "
                   f"({'within' if m['within_regulation'] else 'OUTSIDE'} the band)")
    else:
        summary = "no samples ran"
    fig.suptitle(f"{_title(r)}: {summary}", fontsize=10)
    fig.savefig(path, dpi=dpi)
