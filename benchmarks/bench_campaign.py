"""Campaign throughput on 1 and 2 local worker processes:
`python benchmarks/bench_campaign.py [cases]`. Target (issue #6): 2 workers >= 1.8x one worker.

Both runs use the same grid (AFODST, efficiency faults on both sides, short runs) on a fresh
process pool each; pool start-up and the per-process imports are part of the cost a user pays,
so they are timed too. Needs a quiet machine: with other jobs on the cores the ratio says
nothing about the code."""

import sys
import time

from twin.studies.campaign import CampaignSpec, run_campaign
from twin.studies.executors import make_executor


def timed(spec: CampaignSpec, workers: int) -> tuple[float, list]:
    t0 = time.perf_counter()
    with make_executor(None, workers) as ex:
        rows = run_campaign(spec, ex)
    return time.perf_counter() - t0, rows


def main(n_cases: int = 16) -> None:
    k = n_cases // 2
    onsets = tuple(1.0 + 2.0 * j / k for j in range(k))     # inside [1, 3) s
    spec = CampaignSpec(duration_s=4.0, window_s=1.0, controllers=("afodst",),
                        kinds=("efficiency",), magnitudes={"efficiency": (0.6,)},
                        onsets_s=onsets, loads=(1.0,))
    n = len(spec.cases())
    t1, rows1 = timed(spec, 1)
    t2, rows2 = timed(spec, 2)
    same = [r["rms_n"] for r in rows1] == [r["rms_n"] for r in rows2]
    print(f"{n} cases of {spec.duration_s:.0f} s (afodst, lab)")
    print(f"  1 worker   {t1:6.2f} s   {n / t1:5.2f} cases/s")
    print(f"  2 workers  {t2:6.2f} s   {n / t2:5.2f} cases/s")
    print(f"  speed-up 2 workers / 1 = {t1 / t2:.2f}   (target >= 1.8)   identical rows: {same}")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 16)
