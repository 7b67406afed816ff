"""A parameter sweep on a process pool: the lateral load offset of the skip against AFODST's
worst tension ratio on condition 4. Each case is an independent, seeded run, so the table is the
same on any number of workers (or on a Dask cluster: make_executor("tcp://HOST:8786")).

    python examples/parameter_sweep.py [--duration 12] [--workers 2]
"""

import argparse

import twin
from twin.studies.executors import make_executor


def worst_ratio(offset_m: float, duration_s: float) -> float:
    p = twin.preset("lab", load_offset_m=offset_m)
    r = twin.simulate(p, "afodst", faults=twin.condition_faults(4, duration_s),
                      duration_s=duration_s)
    return r.metrics()["max_ratio"]


if __name__ == "__main__":
    ap = argparse.ArgumentParser()
    ap.add_argument("--duration", type=float, default=12.0)
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args()
    offsets = [0.0, 0.005, 0.01, 0.02]
    with make_executor(workers=args.workers) as ex:
        ratios = list(ex.map(worst_ratio, offsets, [args.duration] * len(offsets)))
    print("load offset (mm)   max |dF|/F_avg")
    for e, ratio in zip(offsets, ratios, strict=True):
        print(f"{1000 * e:16.1f}   {100 * ratio:6.2f} %")
