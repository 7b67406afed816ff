"""The controllers on the deep shaft's cycles and AFSMC's oscillation there (the tables of
docs/deep_shaft.md, section "The controllers on the deep shaft's operations"):
`python docs/deep_shaft/controller_cycles.py` (~15 min on two workers; seed 0, stored gains).

Prints, for none, pid, afsmc and afodst, max dF/F_avg on the no-fault hoisting cycle
(scenarios/deep_shaft_cycle.toml without its fault) and on the full cycle
(scenarios/deep_shaft_full_cycle.toml: lowering, 12 t loading, hoisting); then AFSMC variants
(the lab's unscaled 0.5 N boundary, a 5 kN boundary, no switching term) on the hoisting cycle
with the band-passed envelopes of dF (1.8-3 Hz and 12-16 Hz, mean over 5 s bins) that
locate the self-excited oscillation, and the full cycle without the switching term."""

from __future__ import annotations

import dataclasses
from concurrent.futures import ProcessPoolExecutor

import numpy as np
from scipy.signal import butter, hilbert, sosfiltfilt

from twin.gains.factory import default_gains
from twin.io.scenario import load

HOIST, FULL = "scenarios/deep_shaft_cycle.toml", "scenarios/deep_shaft_full_cycle.toml"
BANDS_HZ = ((1.8, 3.0), (12.0, 16.0))
BINS_S = tuple(range(50, 100, 5))


def envelopes(t: np.ndarray, d_f: np.ndarray) -> list[list[float]]:
    """Per band, the mean Hilbert envelope of band-passed dF (zero-phase 4th-order
    Butterworth, 1 kHz) in each 5 s bin of BINS_S, N."""
    out = []
    for lo, hi in BANDS_HZ:
        sos = butter(4, [lo, hi], btype="band", fs=1000.0, output="sos")
        env = np.abs(hilbert(sosfiltfilt(sos, d_f)))
        out.append([float(env[(t >= a) & (t < a + 5)].mean()) for a in BINS_S])
    return out


def _run(args: tuple[str, str, dict]) -> tuple:
    path, name, change = args
    sc = load(path)
    sc = dataclasses.replace(sc, controller=name, faults=())
    gains = None
    if change:
        gains = dataclasses.replace(default_gains(name, sc.params()), **change)
    r = sc.simulate(gains=gains)
    n = r.samples_done
    t, tn = r.time_s[:n], r.tension_n[:n]
    m = r.metrics()
    env = envelopes(t, tn[:, 0] - tn[:, 1]) if path == HOIST else None
    return args, m["max_ratio"], m["slack_s"], env


def main() -> None:
    jobs = [(path, name, {}) for path in (HOIST, FULL) for name in ("none", "pid", "afsmc",
                                                                     "afodst")]
    jobs += [(HOIST, "afsmc", {"boundary_n": 0.5}), (HOIST, "afsmc", {"boundary_n": 5000.0}),
             (HOIST, "afsmc", {"gamma": 0.0}), (FULL, "afsmc", {"gamma": 0.0})]
    with ProcessPoolExecutor(2) as ex:
        for (path, name, change), ratio, slack, env in ex.map(_run, jobs):
            where = "hoisting" if path == HOIST else "full cycle"
            print(f"{where:10s} {name:7s} {change or 'stored'}: max ratio {100 * ratio:.2f} %, "
                  f"slack {slack:.3f} s")
            for (lo, hi), row in zip(BANDS_HZ, env or [], strict=False):
                print(f"    {lo:g}-{hi:g} Hz envelope, bins from {BINS_S[0]} s: "
                      + " ".join(f"{v:.0f}" for v in row))


if __name__ == "__main__":
    main()
