"""Many rollouts in threads of one process: MuJoCo's one control-callback slot is routed by
MjData (twin.plant.dispatch), so runs neither fail nor disturb each other or foreign MuJoCo
code, and every result equals the same run made alone."""

import threading
from concurrent.futures import ThreadPoolExecutor

import mujoco
import numpy as np

import twin
from twin.plant import dispatch
from twin.plant.modes import natural_frequencies_hz

CONTROLLERS = ("none", "pid", "afsmc", "afodst")
THREADS, RUNS = 4, 50


def _case(i: int) -> tuple[str, str, float, int, list]:
    plant = "ode" if i % 5 == 4 else "mujoco"
    duration = 0.03 if plant == "ode" else 0.15
    faults = [twin.Fault("right", "efficiency", 0.5, 0.01, 0.02)] if i % 3 == 0 else []
    return CONTROLLERS[i % 4], plant, duration, i % 7, faults


def _run(i: int) -> np.ndarray:
    name, plant, duration, seed, faults = _case(i)
    p = twin.preset("lab", tension_noise_n=0.01)
    r = twin.simulate(p, name, faults=faults, duration_s=duration, seed=seed, plant=plant)
    return np.concatenate([r.tension_n.ravel(), r.current_cmd_a.ravel(), r.frame_qpos.ravel()])


def test_four_threads_of_fifty_runs_equal_the_sequential_runs():
    cases = range(THREADS * RUNS // 4)   # each case is run by every thread (200 runs in all)
    alone = {i: _run(i) for i in cases}
    foreign_errors: list[BaseException] = []
    stop = threading.Event()

    def foreign() -> None:
        """A user's own MuJoCo code meanwhile: compile, step, linearize."""
        xml = ("<mujoco><worldbody><body><joint name='j' type='slide'/><geom size='.1'/>"
               "</body></worldbody><actuator><motor joint='j'/></actuator></mujoco>")
        first = None
        try:
            while not stop.is_set():
                m = mujoco.MjModel.from_xml_string(xml)
                d = mujoco.MjData(m)
                d.ctrl[:] = 1.0
                mujoco.mj_step(m, d, nstep=200)
                first = d.qvel[0] if first is None else first
                assert d.qvel[0] == first and d.ctrl[0] == 1.0          # nothing touched it
                natural_frequencies_hz(twin.preset("lab"))
        except BaseException as e:   # reported below, in the main thread
            foreign_errors.append(e)

    bystander = threading.Thread(target=foreign)
    bystander.start()
    try:
        with ThreadPoolExecutor(max_workers=THREADS) as ex:
            jobs = [(t, i) for t in range(THREADS) for i in cases]
            results = list(ex.map(lambda job: (job[1], _run(job[1])), jobs))
    finally:
        stop.set()
        bystander.join()
    assert not foreign_errors, foreign_errors
    assert len(results) == THREADS * len(cases) == 4 * 50
    for i, got in results:
        np.testing.assert_array_equal(got, alone[i])
    assert not dispatch.installed()          # the slot is given back when the runs end


def test_the_slot_is_given_back_to_a_callback_of_the_users():
    seen = []

    def mine(m, d):
        seen.append(d.time)

    mujoco.set_mjcb_control(mine)
    try:
        twin.simulate(twin.preset("lab"), "pid", duration_s=0.05)
        assert mujoco.get_mjcb_control() is mine
    finally:
        mujoco.set_mjcb_control(None)
    assert seen == []                 # the twin's own data never reached it


class _Probe:
    """A controller that notes whether the dispatcher sat in MuJoCo's C slot when it ran."""

    name = "probe"

    def __init__(self):
        self.seen: list[bool] = []

    def reset(self) -> None:
        pass

    def step(self, t, y):
        self.seen.append(dispatch.installed())
        return (0.0, 0.0)


def test_the_slot_holds_the_dispatcher_only_until_the_sample_has_fired():
    """With the fast path (the C slot reachable) a sampled loop's physics steps reach Python
    once per sample: the dispatcher is written into the slot for the sample's stepping and
    taken out by its callback, so the other steps (and other threads' MuJoCo code) call no
    Python. Your own mj_step calls inside owning() get every step, as documented."""
    assert dispatch.FAST, "libmujoco's mjcb_control should be reachable on this platform"
    m = mujoco.MjModel.from_xml_string("<mujoco><worldbody><body><joint type='slide'/>"
                                       "<geom size='.1'/></body></worldbody></mujoco>")
    d = mujoco.MjData(m)
    calls = []
    with dispatch.owning(d, lambda: calls.append(d.time), sampled=True) as reg:
        for _ in range(3):
            dispatch.step_firing(m, d, reg, 10)
            assert not dispatch.installed()
    assert len(calls) == 3                     # the first step of each call, not all 30
    calls.clear()
    with dispatch.owning(d, lambda: calls.append(d.time)):
        mujoco.mj_step(m, d, nstep=10)
    assert len(calls) == 10 and not dispatch.installed()
    probe, between = _Probe(), []
    twin.simulate(twin.preset("lab"), probe, duration_s=0.05, chunk_s=0.01,
                  on_chunk=lambda rec, k0, k1: between.append(dispatch.installed()))
    assert len(probe.seen) == 50 and not any(probe.seen)   # out again before the sample runs
    assert between and not any(between)
    assert not dispatch.installed() and mujoco.get_mjcb_control() is None


def test_the_fast_path_gives_the_same_numbers_as_the_dispatcher_in_the_slot(monkeypatch):
    """The former mode (the dispatcher in the slot at every physics step; what runs where the
    C slot cannot be reached) gives bitwise the same run, fixed and adaptive step."""
    lab = twin.preset("lab", tension_noise_n=0.01)
    deep = twin.preset("deep-shaft", rope_segments=4)
    cases = [(lab, "afodst", twin.condition_faults(2)[:1], 0.3),
             (deep, "pid", [], 0.3)]
    fast = [_run_arrays(*c) for c in cases]
    monkeypatch.setattr(dispatch, "_SLOT", None)
    monkeypatch.setattr(dispatch, "FAST", False)
    monkeypatch.setattr(dispatch, "_TARGET", dispatch._C_DISPATCH)
    probe = _Probe()
    twin.simulate(lab, probe, duration_s=0.01)
    assert probe.seen == [True] * 10          # the dispatcher sits in the slot throughout
    for c, got in zip(cases, fast, strict=True):
        np.testing.assert_array_equal(_run_arrays(*c), got)


def _run_arrays(p, name, faults, duration):
    faults = [f for f in faults if f.stop <= duration] or \
        [twin.Fault("left", "efficiency", 0.5, 0.1, 0.2)]
    r = twin.simulate(p, name, faults=faults, duration_s=duration, seed=3)
    return np.concatenate([r.tension_n.ravel(), r.current_cmd_a.ravel(), r.frame_qpos.ravel(),
                           r.min_segment_tension_n])


def test_a_callback_set_during_a_run_is_in_the_slot_after_it():
    """A callback a user sets while runs are in progress (here after a run's first chunk, with
    the slot held throughout) is not called for the twin's data, and is MuJoCo's again
    afterwards: in the C slot, not only in the bindings' record (the fast path's slot writes
    had taken it out)."""
    seen = []

    def mine(m, d):
        seen.append(d.time)

    # compiled first: MuJoCo's compiler fails with a Python callable in the slot
    m = mujoco.MjModel.from_xml_string("<mujoco><worldbody><body><joint type='slide'/>"
                                       "<geom size='.1'/></body></worldbody></mujoco>")
    try:
        with dispatch.held():            # as if another thread's run were in progress
            twin.simulate(twin.preset("lab"), "pid", duration_s=0.03, chunk_s=0.01,
                          on_chunk=lambda rec, k0, k1: k0 or mujoco.set_mjcb_control(mine))
        assert seen == [] and mujoco.get_mjcb_control() is mine
        mujoco.mj_step(m, mujoco.MjData(m), nstep=3)
        assert len(seen) == 3
    finally:
        mujoco.set_mjcb_control(None)
