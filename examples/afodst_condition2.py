"""AFODST on the paper's condition 2 (right EMA: 30 % efficiency loss and a 0.1 N m resistance
sine in two windows): plot the tension difference and its ratio to the mean to a PNG.

    python examples/afodst_condition2.py [--duration 12] [--out afodst_condition2.png]
"""

import argparse

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

import twin  # noqa: E402

ap = argparse.ArgumentParser()
ap.add_argument("--duration", type=float, default=12.0)
ap.add_argument("--out", default="afodst_condition2.png")
args = ap.parse_args()

p = twin.preset("lab")
r = twin.simulate(p, "afodst", faults=twin.condition_faults(2, args.duration),
                  duration_s=args.duration)
d_f = r.tension_n[:, 0] - r.tension_n[:, 1]
fig, (ax1, ax2) = plt.subplots(2, 1, sharex=True, figsize=(8, 5))
ax1.plot(r.time_s, d_f, lw=0.7)
ax1.set(ylabel="dF = F1 - F2 (N)", title="AFODST, condition 2")
ax2.plot(r.time_s, 100 * d_f / r.tension_n.mean(axis=1), lw=0.7)
ax2.axhline(10, color="k", ls="--")
ax2.axhline(-10, color="k", ls="--")
ax2.set(xlabel="t (s)", ylabel="dF / F_avg (%)")
fig.savefig(args.out, dpi=100)
print(r.metrics())
