"""Wave accuracy of the deep-shaft rope at speed: an emergency stop at full speed against a
converged fine-mesh reference. `python docs/operations/wave_accuracy.py [OUT_DIR]` (default
docs/operations; ~15 min of wall time, most of it the N = 256 reference). Writes
wave_accuracy.json and wave_accuracy.png and prints the table of docs/operations.md.

The run: the deep-shaft preset hoisting (1 m/s^2 to 18 m/s), brakes on (controller none),
winding disturbance off, an emergency stop at 20 s (1330 m of hanging rope) at 5 m/s^2 with
no brake delay. Measured on the left load cell, dT(t) = T(t) - T(t_stop):

* the front: the first time |dT| reaches half of its first extreme (the tension drops as the
  rope's top slows: the first trough); its delay after the stop is compared;
* the first trough dT_1 (the conveyance's first unloading) and the rebound dT_2: the snatch
  (the largest tension in the second after the load cell re-tightens) if it goes slack,
  else the first peak after the trough; compared as changes from T(t_stop), not as absolute
  tensions (which would hide the error in the static part).

Element counts N (per vertical span) and element masses (consistent, lambda = 0; mixed,
lambda = 1/2) are compared with the reference N = 256, mixed mass (5.2 m elements), itself
checked against N = 128.
"""

import json
import sys
import time
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import twin  # noqa: E402

STOP_S = 20.0
DECEL = 5.0
AFTER_S = 2.5
CASES = [(16, 0.0), (16, 0.5), (32, 0.0), (32, 0.5), (64, 0.5), (128, 0.5), (256, 0.5)]
REFERENCE = (256, 0.5)


def run(n: int, lam: float):
    p = twin.preset("deep-shaft", rope_segments=n, rope_mass_lumping=lam,
                    winding_noise_m=0.0, crossover_bump_m=0.0)
    t0 = time.perf_counter()
    r = twin.simulate(p, "none", duration_s=STOP_S + AFTER_S,
                      events=[twin.Estop(time=STOP_S, decel_m_s2=DECEL)])
    return r, time.perf_counter() - t0


def features(r) -> dict:
    k0 = int(round(STOP_S / 1e-3))
    t = r.time_s[k0:] - STOP_S
    dt = r.tension_n[k0:, 0] - r.tension_n[k0, 0]
    k1 = int(np.argmax((np.diff(dt[:-1]) < 0) & (np.diff(dt[1:]) >= 0) & (dt[1:-1] < 0)
                       & (dt[1:-1] < 0.5 * dt.min()))) + 1          # the first deep trough
    front = int(np.argmax(np.abs(dt) >= 0.5 * abs(dt[k1])))
    tn = r.tension_n[k0:, 0]
    slack = np.nonzero(tn[k1:] <= 0.0)[0]
    if len(slack):                      # the snatch: the largest tension after the slack
        s0 = k1 + int(slack[0])
        back = s0 + int(np.argmax(tn[s0:] > 0.0))
        k2 = back + int(np.argmax(tn[back:back + 1000]))
    else:                               # the first maximum after the trough
        k2 = k1 + int(np.argmax(np.diff(dt[k1:]) < 0))
    return {"front_delay_s": float(t[front]), "trough_n": float(dt[k1]),
            "trough_s": float(t[k1]), "rebound_n": float(dt[k2]), "rebound_s": float(t[k2]),
            "min_rope_tension_n": r.metrics()["min_rope_tension_n"],
            "slack_s": r.metrics()["slack_s"]}


def main(out_dir: str = "docs/operations") -> None:
    out = Path(out_dir)
    rows, traces = {}, {}
    for n, lam in CASES:
        r, wall = run(n, lam)
        f = features(r)
        f.update(wall_s=wall, stepping_wall_s=r.wall_s,
                 realtime_factor=(STOP_S + AFTER_S) / r.wall_s,
                 timestep_s=r.meta["timestep_s"], timestep_max_s=r.meta.get("timestep_max_s"))
        rows[f"N={n}, lambda={lam:g}"] = f
        traces[(n, lam)] = (r.time_s, r.tension_n[:, 0])
        print(f"N={n:4d} lambda={lam:3g}: {f}", flush=True)
    ref = rows[f"N={REFERENCE[0]}, lambda={REFERENCE[1]:g}"]
    for f in rows.values():
        f["front_error"] = f["front_delay_s"] / ref["front_delay_s"] - 1
        f["trough_error"] = f["trough_n"] / ref["trough_n"] - 1
        f["rebound_error"] = f["rebound_n"] / ref["rebound_n"] - 1
    (out / "wave_accuracy.json").write_text(json.dumps(rows, indent=1) + "\n")
    print("| elements | front delay (s) | error | first trough (kN) | error | rebound (kN) | "
          "error | slack (s) | speed (x real time) |")
    print("|---|---|---|---|---|---|---|---|---|")
    for name, f in rows.items():
        print(f"| {name} | {f['front_delay_s']:.3f} | {f['front_error']:+.1%} | "
              f"{f['trough_n'] / 1e3:.1f} | {f['trough_error']:+.1%} | "
              f"{f['rebound_n'] / 1e3:.1f} | {f['rebound_error']:+.1%} | "
              f"{f['slack_s']:.3f} | {f['realtime_factor']:.2f} |")
    fig, ax = plt.subplots(figsize=(10, 5))
    for (n, lam), (t, tn) in traces.items():
        ax.plot(t - STOP_S, tn / 1e3, lw=0.8 if (n, lam) != REFERENCE else 1.6,
                label=f"N = {n}, lambda = {lam:g}")
    ax.set(xlim=(-0.2, AFTER_S), xlabel="time after the stop (s)",
           ylabel="left load cell (kN)",
           title=f"deep shaft, emergency stop at {DECEL:g} m/s^2 from 18 m/s, brakes on")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "wave_accuracy.png", dpi=110)


if __name__ == "__main__":
    main(*sys.argv[1:])
