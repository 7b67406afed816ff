"""Where a lab closed-loop rollout spends its time: `python benchmarks/profile_closed_loop.py
[controller] [seconds]` (needs the `bench` extra: pip install -e '.[bench]').

Prints a pyinstrument call tree of one rollout and a per-sample budget measured without the
profiler: bare mj_step of the exported model, the twin's stepping with a sample that does
nothing (the first step of each sample with the dispatcher in MuJoCo's control slot and the
call into Python, then the other nine steps of the lab's dt = 0.1 ms), the controller's step
alone (warm: inside the loop it costs more, after mj_step has evicted caches), and the rest
(the sampled loop's bookkeeping)."""

import sys
import time
import timeit

from twin import make_controller, simulate
from twin.plant.mujoco_plant import MujocoPlant
from twin.plant.params import PRESETS
from twin.studies.bench import bare_step_seconds


def stepping_floor_seconds(p, duration_s: float, repeats: int = 3) -> float:
    """Best wall time of the twin's own stepping over ``duration_s`` with a no-op sample."""
    plant = MujocoPlant.from_params(p)
    eq = plant.solve_equilibrium()
    n = int(round(duration_s / p.control_period_s))
    best = float("inf")
    for _ in range(repeats):
        plant.reset(eq, hold_current=True)
        t0 = time.perf_counter()
        plant.run(lambda k: None, 0, n)
        best = min(best, time.perf_counter() - t0)
    return best


def main(name: str = "afodst", duration_s: float = 12.0) -> None:
    from pyinstrument import Profiler

    p = PRESETS["lab"]
    simulate(p, make_controller(name, p), faults=[], duration_s=1.0)           # imports, caches
    prof = Profiler(interval=0.0005)
    prof.start()
    simulate(p, make_controller(name, p), faults=[], duration_s=duration_s)
    prof.stop()
    print(prof.output_text(unicode=False, color=False))

    plant = MujocoPlant.from_params(p)
    eq = plant.solve_equilibrium()
    xml = plant.standalone_xml(eq, display_ropes=False)       # as twin.studies.bench
    nsteps = int(round(duration_s / plant.dt))
    n = int(round(duration_s / p.control_period_s))
    bare = bare_step_seconds(xml, nsteps)
    floor = stepping_floor_seconds(p, duration_s)
    wall = min(simulate(p, name, duration_s=duration_s).wall_s for _ in range(3))
    plant.reset(eq, hold_current=True)
    y, c = plant.measure(), make_controller(name, p)
    c.step(0.0, y)
    step = min(timeit.repeat(lambda: c.step(0.0, y), number=5000, repeat=5)) / 5000 * n
    us = 1e6 / n
    print(f"per 1 kHz sample, {name}, lab, dt {plant.dt * 1e3:.2g} ms (best of 3):")
    print(f"  mj_step x{int(round(p.control_period_s / plant.dt))}           {bare * us:6.1f} us")
    print(f"  stepping, no-op sample {(floor - bare) * us:6.1f} us")
    print(f"  controller step        {step * us:6.1f} us")
    print(f"  loop bookkeeping       {(wall - floor - step) * us:6.1f} us")
    print(f"  total                  {wall * us:6.1f} us  = {duration_s / wall:.1f}x real time, "
          f"{wall / bare:.2f}x bare mj_step")


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "afodst",
         float(sys.argv[2]) if len(sys.argv) > 2 else 12.0)
