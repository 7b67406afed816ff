"""Closed-loop speed of the lab twin against bare mj_step: `python benchmarks/bench_rollout.py`."""

from twin.studies.bench import run_benchmarks

if __name__ == "__main__":
    run_benchmarks()
