"""Speed benchmarks (``hoist-twin bench``): closed loops' real-time factor and their cost
relative to bare ``mj_step`` of the exported model at the same time step, measured in the
same run."""

from __future__ import annotations

import time
from collections.abc import Callable

import mujoco

from twin.gains.factory import make_controller
from twin.plant import dispatch
from twin.plant.mujoco_plant import MujocoPlant
from twin.plant.params import PRESETS
from twin.sim.runner import run

TARGETS = {"pid": 1.3, "afodst": 1.5}      # closed loop / bare mj_step (issue targets)


def bare_step_seconds(xml: str, nsteps: int, repeats: int = 3,
                      callback: Callable[[], Callable] | None = None) -> float:
    """Best wall time of ``nsteps`` plain mj_step calls from the keyframe, s, with MuJoCo's
    control slot empty, or holding ``callback()`` (a factory, called once per repeat)."""
    m = mujoco.MjModel.from_xml_string(xml)
    d = mujoco.MjData(m)
    best = float("inf")
    with dispatch.suspended():
        for _ in range(repeats):
            mujoco.mj_resetDataKeyframe(m, d, 0)
            mujoco.set_mjcb_control(callback() if callback is not None else None)
            try:
                t0 = time.perf_counter()
                mujoco.mj_step(m, d, nstep=nsteps)
                best = min(best, time.perf_counter() - t0)
            finally:
                mujoco.set_mjcb_control(None)
    return best


def closed_loop(controller: str = "pid", preset: str = "lab", duration_s: float = 12.0,
                repeats: int = 3) -> dict[str, float]:
    """Best of ``repeats`` closed-loop runs against the best of ``repeats`` bare stepping
    runs of the exported model (same dt, same number of steps)."""
    p = PRESETS[preset]
    walls = []
    for _ in range(repeats):
        r = run(p, make_controller(controller, p), [], duration_s)
        walls.append(r.wall_s)
    plant = MujocoPlant.from_params(p)
    # without the display-only rope tendons (~12 % of a bare lab step), which the twin's
    # run-time model does not have either
    xml = plant.standalone_xml(plant.solve_equilibrium(), display_ropes=False)
    nsteps = int(round(duration_s / plant.dt))
    bare = bare_step_seconds(xml, nsteps, repeats)
    wall = min(walls)
    return {"preset": preset, "controller": controller, "sim_s": duration_s,
            "timestep_s": plant.dt, "closed_loop_wall_s": wall, "bare_step_wall_s": bare,
            "realtime_factor": duration_s / wall, "bare_realtime_factor": duration_s / bare,
            "overhead_ratio": wall / bare, "target_ratio": TARGETS.get(controller)}


CONTROLLERS = ("pid", "afodst")


def run_benchmarks(print_fn: Callable[[str], None] = print,
                   controllers: tuple[str, ...] = CONTROLLERS, duration_s: float = 12.0,
                   progress: Callable[[], None] | None = None) -> dict:
    """:func:`closed_loop` of each controller over ``duration_s`` simulated seconds, printed
    as it goes; ``progress()`` after each."""
    out = []
    for name in controllers:
        res = closed_loop(name, duration_s=duration_s)
        out.append(res)
        target = f"   (target <= {res['target_ratio']:g})" if res["target_ratio"] else ""
        print_fn(f"lab, {name}, {res['sim_s']:g} s at dt {res['timestep_s']:.3g} s")
        print_fn(f"  closed loop   {res['closed_loop_wall_s']:.3f} s wall  "
                 f"{res['realtime_factor']:6.1f}x real time")
        print_fn(f"  bare mj_step  {res['bare_step_wall_s']:.3f} s wall  "
                 f"{res['bare_realtime_factor']:6.1f}x real time")
        print_fn(f"  ratio closed loop / bare = {res['overhead_ratio']:.2f}{target}")
        if progress is not None:
            progress()
    return {"closed_loop": out}
