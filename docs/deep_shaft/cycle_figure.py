"""The deep-shaft hoisting cycle of `scenarios/deep_shaft_cycle.toml` (right EMA at 40 % torque
from 40 s to 55 s) for each controller, as one figure: `python docs/deep_shaft/cycle_figure.py
[OUT.png]` (default docs/deep_shaft/cycle.png; ~30 s of wall time per controller). Prints the
table rows of docs/deep_shaft.md: the gains (the per-preset design of `tune --preset`, or the
lab gains at their stored tension-loop scale), max abs dF, rms, max dF/F_avg, in band,
wall time of the stepping."""

import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from twin import make_controller, simulate  # noqa: E402
from twin.gains.store import stored_design, stored_scale  # noqa: E402
from twin.io.scenario import load  # noqa: E402


def main(out: str = "docs/deep_shaft/cycle.png") -> None:
    sc = load("scenarios/deep_shaft_cycle.toml")
    p, faults = sc.params(), sc.fault_list()
    fig, ax = plt.subplots(3, 1, figsize=(10, 9), sharex=True)
    for name in ("none", "pid", "afsmc", "afodst"):
        r = simulate(p, make_controller(name, p), faults=faults, duration_s=sc.duration,
                     seed=sc.seed)
        m = r.metrics()
        t, tn = r.time_s, r.tension_n
        d_f = tn[:, 0] - tn[:, 1]
        label = f"{name}: max {m['max_ratio']:.2%}"
        scale = "-" if name == "none" else "design" if stored_design(name, sc.preset) \
            is not None else f"scale {stored_scale(name, sc.preset):.4f}"
        print(f"| {name} | {scale} | {m['max_abs_n']:,.0f} | {m['rms_n']:,.0f} | "
              f"{m['max_ratio']:.2%} | {'yes' if m['within_regulation'] else 'no'} | "
              f"{r.wall_s:.1f} s |".replace(",", " "))
        ax[1].plot(t, d_f / 1e3, lw=0.7, label=label)
        ax[2].plot(t, 100 * d_f / tn.mean(axis=1), lw=0.7, label=label)
        if name == "afodst":
            ax[0].plot(t, tn[:, 0] / 1e3, lw=0.7, label="left rope (afodst)")
            ax[0].plot(t, tn[:, 1] / 1e3, lw=0.7, label="right rope (afodst)")
    for a in ax:
        for f in faults:
            a.axvspan(f.start, f.stop, color="0.85", zorder=0)
        a.legend(fontsize=8, loc="best")
        a.grid(alpha=0.3)
    ax[0].set(ylabel="kN", title="deep shaft, 1400 m cycle, right EMA at 40 % torque "
                                 "(shaded)")
    ax[1].set(ylabel="dF (kN)", ylim=(-8, 8))      # a diverging controller would hide the rest
    ax[2].set(ylabel="dF / F_avg (%)", xlabel="time (s)", ylim=(-15, 15))
    ax[2].axhline(10, color="r", lw=0.6)
    ax[2].axhline(-10, color="r", lw=0.6)
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    print(f"wrote {out}")


if __name__ == "__main__":
    main(*sys.argv[1:2])
