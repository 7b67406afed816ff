"""Table 2 over seeds 0-4 (the second table of docs/table2.md): `python docs/table2/seeds.py [N]`.

Per condition and controller: mean rms of dF (sd), mean / worst max ratio, runs in the 10 %
band, and AFODST's allocation mu range over the runs (min-max of the telemetry)."""

import sys

import numpy as np

from twin.studies.table2 import CONDITIONS, CONTROLLERS, run_table2


def main(n: int = 5) -> None:
    runs = {}
    for seed in range(n):
        for key, r in run_table2(seed)[1].items():
            runs.setdefault(key, []).append(r)
    print(f"| controller | {' | '.join(f'cond {k}' for k in CONDITIONS)} |")
    print("|---|" + "---|" * len(CONDITIONS))
    for c in CONTROLLERS:
        cells = []
        for k in CONDITIONS:
            ms = [r.metrics() for r in runs[k, c]]
            rms = np.array([m["rms_n"] for m in ms])
            ratio = np.array([m["max_ratio"] for m in ms])
            cell = (f"{rms.mean():.3f} ({rms.std(ddof=1):.3f}) N, {100 * ratio.mean():.1f}/"
                    f"{100 * ratio.max():.1f} %, {sum(m['within_regulation'] for m in ms)}/{n}")
            if c == "afodst":
                mu = np.concatenate([r.telemetry["allocation_mu"] for r in runs[k, c]])
                cell += f", mu {np.nanmin(mu):.3f}-{np.nanmax(mu):.3f}"
            cells.append(cell)
        print(f"| {c} | {' | '.join(cells)} |")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 5)
