"""Per-sample cost of each controller's step (us; pid and afodst compiled and as Python, their
`step_python`) and the lab closed-loop real-time factor with AFODST:
`python benchmarks/bench_controllers.py`. Targets (issue #3): AFODST step < 20 us, closed loop
>= 30x real time."""

import timeit

from twin import make_controller, simulate
from twin.plant import fused
from twin.plant.mujoco_plant import MujocoPlant
from twin.plant.params import PRESETS


def main() -> None:
    p = PRESETS["lab"]
    plant = MujocoPlant.from_params(p)
    plant.reset(plant.solve_equilibrium(), hold_current=True)
    y = plant.measure()
    fused.warm_up()                  # the compiled forms (what a run does first)
    for name in ("none", "pid", "afsmc", "afodst"):
        c = make_controller(name, p)
        steps = {"step": c.step}
        if hasattr(c, "step_python"):
            steps["step_python"] = c.step_python
        for label, step in steps.items():
            step(0.0, y)
            n = 20000
            best = min(timeit.repeat(lambda s=step: s(0.0, y), number=n, repeat=3)) / n
            print(f"{name:7s} {label:11s} {best * 1e6:6.1f} us")
    walls = [simulate(p, "afodst", duration_s=12.0).wall_s for _ in range(3)]
    print(f"afodst closed loop, 12 s lab: {min(walls):.3f} s wall, "
          f"{12.0 / min(walls):.1f}x real time")


if __name__ == "__main__":
    main()
