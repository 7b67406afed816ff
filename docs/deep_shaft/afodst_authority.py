"""How much say AFODST's tension loop has over its speed references (CHANGELOG.md, "Deep
shaft"; docs/deep_shaft.md): `python docs/deep_shaft/afodst_authority.py lab 12` or
`... deep-shaft 30`.

Runs the no-fault rollout (seed 0, stored gains, scaled on the deep shaft) and compares, per
EMA and sample, the speed command of the step-1 tension term |mu 2 alpha_1 sigma_1 E1| /
(z_bc z_gb) (mu = 0.5) with the speed loop's tracking error |E2|, after the first 2 s."""

import sys

import numpy as np

from twin import make_controller, simulate
from twin.plant.params import PRESETS


def main(preset: str, duration_s: float) -> None:
    p = PRESETS[preset]
    c = make_controller("afodst", p)
    r = simulate(p, c, faults=[], duration_s=duration_s, seed=0)
    d = c.dsc
    d_f = r.tension_n[:, 0] - r.tension_n[:, 1]
    command = 0.5 * 2 * d.alpha1 * d.g.sigma1 * np.abs(d_f) / d.z
    e2 = np.abs(r.telemetry["speed_tracking_error"]).max(axis=1)
    k = slice(2000, None)
    print(f"{preset}: sigma_1 {d.g.sigma1:.4g} 1/s, rms dF {np.sqrt(np.mean(d_f[k] ** 2)):.4g} N, "
          f"max ratio {r.metrics()['max_ratio']:.2%}")
    print(f"  tension term's speed command, median {np.median(command[k]):.3g} rad/s")
    print(f"  speed tracking error |E2|, median    {np.median(e2[k]):.3g} rad/s")
    print(f"  ratio {np.median(e2[k]) / np.median(command[k]):.3g}")


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "lab", float(sys.argv[2]) if len(sys.argv) > 2
         else 12.0)
