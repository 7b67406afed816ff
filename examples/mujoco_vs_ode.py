"""The same scenario on the MuJoCo twin and on the analytic ODE plant, compared: the metrics
side by side and the NRMSE of the tension-difference traces (the ODE is the reference).

    python examples/mujoco_vs_ode.py [--duration 4] [--controller pid]
"""

import argparse

import numpy as np

import twin

ap = argparse.ArgumentParser()
ap.add_argument("--duration", type=float, default=4.0)
ap.add_argument("--controller", default="pid")
args = ap.parse_args()

sc = twin.Scenario.from_dict({"controller": args.controller, "duration": args.duration,
                              "condition": 2})
runs = {plant: twin.simulate(sc.params(), sc.controller, faults=sc.fault_list(),
                             duration_s=sc.duration, plant=plant) for plant in ("mujoco", "ode")}
d_f = {k: r.tension_n[:, 0] - r.tension_n[:, 1] for k, r in runs.items()}
nrmse = np.sqrt(np.mean((d_f["mujoco"] - d_f["ode"]) ** 2)) / np.ptp(d_f["ode"])
for plant, r in runs.items():
    m = r.metrics()
    print(f"{plant:7s} rms {m['rms_n']:.4f} N  max ratio {100 * m['max_ratio']:.2f} %  "
          f"wall {r.wall_s:.1f} s")
print(f"tension difference, MuJoCo against the ODE: NRMSE {100 * nrmse:.2f} %")
