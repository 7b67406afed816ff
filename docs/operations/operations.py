"""The hoist-operations scenarios (scenarios/deep_shaft_*.toml: a full cycle with loading,
emergency stops hoisting and lowering, a 5 % EA mismatch, a layer crossover) for each
controller: `python docs/operations/operations.py [OUT_DIR]` (default docs/operations; ~15 min
of wall time on one core). Writes operations.json, one figure per scenario
(<scenario>.png) and prints the table of docs/operations.md: min rope tension (any segment or
load cell, any sample), peak load-cell tension, snatch factor (peak over the larger static
load-cell tension), slack time, max dF/F_avg and compute speed (simulated over stepping wall
time; 2 shared cores, noisy)."""

import json
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from twin import SimulationDiverged  # noqa: E402
from twin.io.scenario import Scenario  # noqa: E402

SCENARIOS = ("deep_shaft_full_cycle", "deep_shaft_estop_hoisting",
             "deep_shaft_estop_lowering", "deep_shaft_ea_mismatch",
             "deep_shaft_layer_crossover")
CONTROLLERS = ("none", "pid", "afsmc", "afodst")


def main(out_dir: str = "docs/operations") -> None:
    out = Path(out_dir)
    table: dict[str, dict] = {}
    for name in SCENARIOS:
        base = Scenario.load(f"scenarios/{name}.toml")
        fig, ax = plt.subplots(3, 1, figsize=(10, 9), sharex=True)
        table[name] = {}
        for ctrl in CONTROLLERS:
            sc = base.with_flags(controller=ctrl)
            try:
                r = sc.simulate()
                diverged = None
            except SimulationDiverged as e:
                r, diverged = e.rollout, str(e)
            n = r.samples_done
            m = r.metrics()
            row = {k: m.get(k) for k in ("min_rope_tension_n", "peak_tension_n",
                                         "snatch_factor", "slack_s", "max_ratio")}
            row.update(realtime_factor=n * 1e-3 / r.wall_s if r.wall_s else None,
                       static_tension_n=float(r.static_tension_n.max()), diverged=diverged)
            table[name][ctrl] = row
            print(f"| {name} | {ctrl} | {row['min_rope_tension_n'] / 1e3:.1f} | "
                  f"{row['peak_tension_n'] / 1e3:.1f} | {row['snatch_factor']:.2f} | "
                  f"{row['slack_s']:.3f} | {row['max_ratio']:.1%} | "
                  f"{row['realtime_factor']:.1f} |" + (f" diverged: {diverged}" if diverged
                                                        else ""), flush=True)
            t = r.time_s[:n]
            ax[1].plot(t, (r.tension_n[:n, 0] - r.tension_n[:n, 1]) / 1e3, lw=0.6, label=ctrl)
            if ctrl == "afodst":
                ax[0].plot(t, r.tension_n[:n, 0] / 1e3, lw=0.7, label="left load cell")
                ax[0].plot(t, r.tension_n[:n, 1] / 1e3, lw=0.7, label="right load cell")
                ax[0].plot(t, r.min_segment_tension_n[:n] / 1e3, lw=0.7,
                           label="smallest rope element")
                ax[2].plot(t, r.skip_position_m[:n], lw=0.8, color="k", label="skip travel")
                if any(e.kind == "load" for e in base.events):
                    a2 = ax[2].twinx()
                    a2.plot(t, r.payload_kg[:n] / 1e3, lw=0.8, color="tab:brown",
                            label="payload")
                    a2.set_ylabel("payload (t)")
        for e in base.events:
            for a in ax:
                if e.kind == "estop":
                    a.axvline(e.time, color="r", lw=0.6)
                else:
                    a.axvspan(e.start, e.stop, color="0.88", zorder=0)
        ax[0].set(ylabel="kN", title=f"{name} (afodst; red: emergency stop, shaded: loading)")
        ax[1].set(ylabel="F_left - F_right (kN)")
        ax[2].set(ylabel="skip travel (m)", xlabel="time (s)")
        for a in ax:
            a.grid(alpha=0.3)
            a.legend(fontsize=8, loc="best")
        fig.tight_layout()
        fig.savefig(out / f"{name}.png", dpi=100)
        plt.close(fig)
    (out / "operations.json").write_text(json.dumps(table, indent=1) + "\n")


if __name__ == "__main__":
    main(*sys.argv[1:])
