"""Speed benchmarks (CONTRACT ``hoist-twin bench``): the lab closed loop's real-time factor and
its cost relative to bare ``mj_step`` of the exported model at the same time step."""

from __future__ import annotations

import contextlib
import time
from collections.abc import Callable

import mujoco

from twin.params import PRESETS
from twin.plant import MujocoPlant
from twin.rollout import make_controller, simulate


def bare_step_seconds(xml: str, nsteps: int, repeats: int = 3,
                      callback: Callable[[], Callable] | None = None) -> float:
    """Best wall time of ``nsteps`` plain mj_step calls from the keyframe, s; with
    ``callback`` (a factory, called once per repeat) that control callback installed."""
    from twin.rollout import control_callback

    m = mujoco.MjModel.from_xml_string(xml)
    d = mujoco.MjData(m)
    best = float("inf")
    for _ in range(repeats):
        mujoco.mj_resetDataKeyframe(m, d, 0)
        with contextlib.nullcontext() if callback is None else control_callback(callback()):
            t0 = time.perf_counter()
            mujoco.mj_step(m, d, nstep=nsteps)
            best = min(best, time.perf_counter() - t0)
    return best


def closed_loop(controller: str = "pid", preset: str = "lab", duration_s: float = 12.0,
                repeats: int = 3) -> dict[str, float]:
    p = PRESETS[preset]
    walls = []
    for _ in range(repeats):
        r = simulate(p, make_controller(controller, p), [], duration_s)
        walls.append(r.wall_s)
    plant = MujocoPlant.from_params(p)
    xml = plant.standalone_xml(plant.solve_equilibrium())
    nsteps = int(round(duration_s / plant.dt))
    bare = bare_step_seconds(xml, nsteps, repeats)
    wall = min(walls)
    return {"preset": preset, "controller": controller, "sim_s": duration_s,
            "timestep_s": plant.dt, "closed_loop_wall_s": wall, "bare_step_wall_s": bare,
            "realtime_factor": duration_s / wall, "bare_realtime_factor": duration_s / bare,
            "overhead_ratio": wall / bare}


def run_benchmarks(print_fn: Callable[[str], None] = print) -> dict:
    res = closed_loop("pid")
    print_fn(f"lab, pid, {res['sim_s']:.0f} s at dt {res['timestep_s']:.3g} s")
    print_fn(f"  closed loop   {res['closed_loop_wall_s']:.3f} s wall  "
             f"{res['realtime_factor']:6.1f}x real time   (target >= 30x)")
    print_fn(f"  bare mj_step  {res['bare_step_wall_s']:.3f} s wall  "
             f"{res['bare_realtime_factor']:6.1f}x real time")
    print_fn(f"  ratio closed loop / bare = {res['overhead_ratio']:.2f}   (target <= 1.5)")
    return {"closed_loop": [res]}
