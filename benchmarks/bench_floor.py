"""What the closed loop costs above bare `mj_step`, layer by layer (lab, 1 kHz samples of ten
0.1 ms steps): the floor any sample pays before it does work, and the work.

    python benchmarks/bench_floor.py [--seconds 3] [--repeats 5]

Per sample, best of the repeats (every layer once per repeat, in turn, so drifts of a noisy
machine hit them alike), with the ratio to bare `mj_step` of the exported model measured in
the same run:

* `bare`: one `mj_step(m, d, nstep)` call for the whole run, the control slot empty;
* `python loop`: one `mj_step(m, d, nstep=10)` call from Python per sample;
* `ctypes callback`: as the twin's fast path does, a ctypes callback written into MuJoCo's
  control slot before each sample's steps, which empties the slot at its first step;
* `dispatcher, empty sample`: the twin's own stepping (`MujocoPlant.run`: `dispatch`'s routing,
  the sample gate, the state check every 10 ms) with a sample that does nothing;
* `pid`, `afodst`: the twin's closed loop (`SampledLoop.sample`: measure, schedules,
  controller, currents, records) on the same stepping, without the records' unpacking at the
  end (which `hoist-twin bench` counts).

A sample's work can cost no less than the empty sample's layer; what is above it is the
sample's Python and numpy work (docs/speed.md).
"""

import argparse
import ctypes
import time

import mujoco

from twin.gains.factory import make_controller
from twin.plant import dispatch
from twin.plant.mujoco_plant import MujocoPlant
from twin.plant.params import PRESETS
from twin.sim.loop import SampledLoop, collector_paused


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seconds", type=float, default=3.0)
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    p = PRESETS["lab"]
    plant = MujocoPlant.from_params(p)
    spp = plant.steps_per_sample
    n = int(round(args.seconds / p.control_period_s))
    xml = plant.standalone_xml(plant.solve_equilibrium(), display_ropes=False)
    m = mujoco.MjModel.from_xml_string(xml)
    d = mujoco.MjData(m)
    slot = dispatch._SLOT      # noqa: SLF001  (the C slot the fast path writes; None: no fast path)

    def bare() -> None:
        mujoco.mj_step(m, d, nstep=spp * n)

    def python_loop() -> None:
        for _ in range(n):
            mujoco.mj_step(m, d, nstep=spp)

    def empties(model_ptr: int | None, data_ptr: int | None) -> None:
        slot.value = None
    callback = dispatch._CALLBACK(empties)   # noqa: SLF001  (kept alive by this name)
    address = ctypes.cast(callback, ctypes.c_void_p).value

    def ctypes_callback() -> None:
        for _ in range(n):
            slot.value = address
            mujoco.mj_step(m, d, nstep=spp)

    eq = plant.solve_equilibrium()

    def twin_loop(controller: str | None):
        def setup():                          # outside the timed part: equilibrium, tables
            if controller is None:
                plant.reset(eq, hold_current=True)
                return lambda k: None
            return SampledLoop(plant, make_controller(controller, p), [], args.seconds,
                               0).sample

        def run(sample) -> None:
            plant.run(sample, 0, n)
        return setup, run

    def plain(step):
        def setup() -> None:
            mujoco.mj_resetDataKeyframe(m, d, 0)
        return setup, lambda _: step()

    layers = {"bare": plain(bare), "python loop": plain(python_loop)}
    if slot is not None:
        layers["ctypes callback"] = plain(ctypes_callback)
    layers.update({"dispatcher, empty sample": twin_loop(None), "pid": twin_loop("pid"),
                   "afodst": twin_loop("afodst")})
    best = dict.fromkeys(layers, float("inf"))
    for _ in range(args.repeats):
        for name, (setup, run) in layers.items():
            state = setup()
            with dispatch.suspended() if name in ("bare", "python loop", "ctypes callback") \
                    else collector_paused():
                t0 = time.perf_counter()
                run(state)
                best[name] = min(best[name], (time.perf_counter() - t0) / n)
    ref = best["bare"]
    print(f"lab, {n} samples of {spp} steps, best of {args.repeats}; per sample:")
    for name, s in best.items():
        print(f"  {name:26s} {s * 1e6:7.1f} us  {s / ref:5.3f}x bare mj_step")


if __name__ == "__main__":
    main()
