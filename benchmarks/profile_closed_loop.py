"""Where a lab closed-loop rollout spends its time: `python benchmarks/profile_closed_loop.py
[controller] [seconds]` (needs the `bench` extra: pip install -e '.[bench]').

Prints a pyinstrument call tree of one rollout and a per-sample budget measured without the
profiler: bare mj_step of the exported model, the same with a no-op control callback (MuJoCo's
dispatch into Python, ten per 1 kHz sample at the lab's dt = 0.1 ms), the controller's step
alone, and the rest (the sampled loop's bookkeeping)."""

import sys
import timeit

from twin import make_controller, simulate
from twin.plant.mujoco_plant import MujocoPlant
from twin.plant.params import PRESETS
from twin.studies.bench import bare_step_seconds


def callback_floor_seconds(xml: str, nsteps: int, period_s: float) -> float:
    """Best wall time of ``nsteps`` mj_step calls with a callback that only checks the time."""

    class Tick:
        next_t = 0.0

        def __call__(self, m, d):
            if d.time < self.next_t:
                return
            self.next_t += period_s

    return bare_step_seconds(xml, nsteps, callback=Tick)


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
    floor = callback_floor_seconds(xml, nsteps, p.control_period_s)
    wall = min(simulate(p, name, duration_s=duration_s).wall_s for _ in range(3))
    plant.reset(eq, hold_current=True)
    y, c = plant.measure(), make_controller(name, p)
    c.step(0.0, y)
    step = min(timeit.repeat(lambda: c.step(0.0, y), number=5000, repeat=5)) / 5000 * n
    us = 1e6 / n
    print(f"per 1 kHz sample, {name}, lab, dt {plant.dt * 1e3:.2g} ms (best of 3):")
    print(f"  mj_step x{int(round(p.control_period_s / plant.dt))}           {bare * us:6.1f} us")
    print(f"  callback dispatch      {(floor - bare) * us:6.1f} us")
    print(f"  controller step        {step * us:6.1f} us")
    print(f"  loop bookkeeping       {(wall - floor - step) * us:6.1f} us")
    print(f"  total                  {wall * us:6.1f} us  = {duration_s / wall:.1f}x real time, "
          f"{wall / bare:.2f}x bare mj_step")


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "afodst",
         float(sys.argv[2]) if len(sys.argv) > 2 else 12.0)
