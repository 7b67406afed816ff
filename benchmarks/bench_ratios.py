"""Per-sample cost of the lab closed loops against bare mj_step, in one process:
``python benchmarks/bench_ratios.py [SECONDS] [CONTROLLER ...]`` (default 3 s; none, pid,
afsmc, afodst; "none" is a Python controller of your own that returns zeros). Best of 3 runs
each, wall time inside the run (``Rollout.wall_s``), bare ``mj_step`` of the exported model
(without its display-only rope tendons) at the same step."""

import sys

from twin.gains.factory import make_controller
from twin.plant.mujoco_plant import MujocoPlant
from twin.plant.params import PRESETS
from twin.sim.runner import run
from twin.studies.bench import bare_step_seconds

REPEATS = 3


class Zero:
    """A controller of your own, as Python: zero currents."""

    name = "zero"

    def reset(self) -> None:
        pass

    def step(self, t, y):
        return (0.0, 0.0)


def main(argv: list[str]) -> None:
    duration = float(argv[0]) if argv else 3.0
    names = argv[1:] or ["none", "pid", "afsmc", "afodst"]
    p = PRESETS["lab"]
    plant = MujocoPlant.from_params(p)
    xml = plant.standalone_xml(plant.solve_equilibrium(), display_ropes=False)
    n = int(round(duration / p.control_period_s))
    bare = bare_step_seconds(xml, int(round(duration / plant.dt)), REPEATS) / n * 1e6
    print(f"bare mj_step {bare:6.1f} us a sample")
    for name in names:
        best = min(run(p, Zero() if name == "none" else make_controller(name, p), [],
                       duration).wall_s for _ in range(REPEATS)) / n * 1e6
        print(f"{name:7s} {best:6.1f} us a sample  {best / bare:.2f}x bare")


if __name__ == "__main__":
    main(sys.argv[1:])
