"""The public Python API: simulate, the step-wise Simulation, validation like the CLI, user
controllers by object and by import path, the docstring examples."""

import doctest
import importlib
import textwrap

import numpy as np
import pytest

import twin
from controllers import registry
from twin import BadInput, Fault, SimulationDiverged


def _same(a: twin.Rollout, b: twin.Rollout) -> None:
    n = a.samples_done
    assert n == b.samples_done
    for name in ("tension_n", "current_cmd_a", "current_a", "carriage_m", "motor_speed_rad_s",
                 "ema_force_n", "skip_roll_rad", "skip_position_m", "drum_angle_rad",
                 "motor_torque_n_m"):
        np.testing.assert_array_equal(getattr(a, name)[:n], getattr(b, name)[:n], err_msg=name)
    np.testing.assert_array_equal(a.frame_qpos, b.frame_qpos)


@pytest.mark.parametrize("module", ["twin.api", "twin.plant.params", "twin.plant.faults",
                                    "twin.io.scenario", "twin.gains.factory",
                                    "twin.io.recording", "twin.plant.profile"])
def test_docstring_examples_run(module):
    result = doctest.testmod(importlib.import_module(module), optionflags=doctest.ELLIPSIS)
    assert result.attempted > 0 and result.failed == 0


@pytest.mark.parametrize("plant", ["mujoco", "ode"])
def test_stepping_with_a_controller_gives_the_numbers_of_simulate(lab, plant):
    p = lab.replace(tension_noise_n=0.01)          # noise: the same seeded draws, in order
    duration = 0.2 if plant == "mujoco" else 0.06
    faults = [Fault("right", "efficiency", 0.6, 0.02, 0.05)]
    ref = twin.simulate(p, "afodst", faults=faults, duration_s=duration, seed=3, plant=plant)
    sim = twin.Simulation(p, "afodst", faults=faults, duration_s=duration, seed=3, plant=plant)
    y = sim.reset()
    np.testing.assert_array_equal(y.tension_n, ref.tension_n[0])
    k = 0
    while not sim.done:
        y, info = sim.step()
        np.testing.assert_array_equal(info["currents_a"], ref.current_cmd_a[k])
        k += 1
    assert np.any(ref.current_cmd_a != 0)
    _same(sim.rollout(), ref)
    assert info["sample"] == ref.samples_done and "allocation_mu" in info["telemetry"]
    with pytest.raises(RuntimeError, match="reset"):
        sim.step()


def test_external_currents_replay_the_controllers_run(lab):
    """Currents given to step() act exactly as the controller's own did."""
    ref = twin.simulate(lab, "pid", faults=twin.condition_faults(2, 0.3), duration_s=0.3)
    sim = twin.Simulation(lab, faults=twin.condition_faults(2, 0.3), duration_s=0.3)
    y = sim.reset()
    for k in range(ref.samples_done):
        np.testing.assert_array_equal(y.tension_n, ref.tension_n[k])
        y, info = sim.step(ref.current_cmd_a[k])
        np.testing.assert_array_equal(info["currents_a"], ref.current_cmd_a[k])
    _same(sim.rollout(), ref)
    assert info["time_s"] == pytest.approx(0.3)


def test_reset_reseeds_and_restarts(lab):
    p = lab.replace(tension_noise_n=0.05)
    sim = twin.Simulation(p, "pid", duration_s=0.05)
    a = sim.reset(seed=1).tension_n.copy()
    for _ in range(10):
        sim.step()
    b = sim.reset(seed=1).tension_n.copy()
    c = sim.reset(seed=2).tension_n.copy()
    assert sim.sample == 0 and np.array_equal(a, b) and not np.array_equal(a, c)


def test_a_partial_rollout_and_external_currents_required(lab):
    sim = twin.Simulation(lab, "pid", duration_s=0.1)
    sim.reset()
    for _ in range(20):
        sim.step()
    r = sim.rollout()
    assert r.samples_done == 20 and sim.time_s == pytest.approx(0.02)
    open_loop = twin.Simulation(lab, duration_s=0.1)
    open_loop.reset()
    with pytest.raises(BadInput) as e:
        open_loop.step()
    assert e.value.field == "currents"
    with pytest.raises(BadInput):
        open_loop.step([1.0, float("nan")])


def test_a_diverging_step_raises_with_the_record(lab, monkeypatch):
    from twin.plant.mjcf import FREE
    from twin.sim import runner
    # a step past the stability limit of the EMA screw spring (omega dt ~ 5), bypassing the
    # time-step guard (a rope alone no longer blows up: the tension-only clamp bounds it)
    monkeypatch.setattr(runner.MujocoPlant, "from_params",
                        classmethod(lambda cls, p, opts=FREE, **kw: cls(p, 1e-3, opts)))
    undamped = lab.replace(rope_damping_time_s=0.0, link_damping_n_s_m=0.0,
                           ema_damping_n_s_m=0.0, ema_stiffness_n_m=5e7)
    sim = twin.Simulation(undamped, "pid", duration_s=5.0)
    sim.reset()
    with pytest.raises(SimulationDiverged) as e:
        while not sim.done:
            sim.step()
    assert 0 < e.value.rollout.samples_done < 5000


def _stepped(p, currents):
    sim = twin.Simulation(p, duration_s=0.01)
    sim.reset()
    return sim.step(currents)


@pytest.mark.parametrize("call, field", [
    (lambda p: Fault("right", "stuk", 0.0, 1.0, 2.0), "fault.kind"),
    (lambda p: Fault("middle", "stuck", 0.0, 1.0, 2.0), "fault.actuator"),
    (lambda p: Fault("right", "efficiency", 1.6, 1.0, 2.0), "fault.magnitude"),
    (lambda p: Fault("right", "efficiency", 0.5, 2.0, 1.0), "fault.stop"),
    (lambda p: twin.simulate(p, "pid", faults=[Fault("right", "stuck", 0.0, 1.0, 20.0)],
                             duration_s=2.0), "faults[0].stop"),
    (lambda p: twin.simulate(p, "pidd"), "controller"),
    (lambda p: twin.simulate(p, "pid", duration_s=-1.0), "duration_s"),
    (lambda p: twin.simulate(p, "pid", duration_s=1e-5), "duration_s"),
    (lambda p: twin.simulate(p, "pid", seed=-2), "seed"),
    (lambda p: twin.simulate(p, "pid", plant="spice"), "plant"),
    (lambda p: twin.simulate({"preset": "lab"}, "pid"), "params"),
    (lambda p: twin.simulate(p, object()), "controller"),
    (lambda p: twin.preset("moon"), "preset"),
    (lambda p: twin.preset("lab", skip_mass_kg=-1.0), "skip_mass_kg"),
    (lambda p: twin.make_controller("pid", p, gains={"kp": 1.0}), "gains"),
    (lambda p: twin.make_controller("none", p, gains={"kp": 1.0}), "gains"),
    (lambda p: twin.Simulation(p, "pid").step(), None),
    (lambda p: _stepped(p, "ab"), "currents"),
    (lambda p: _stepped(p, {"left": 1.0}), "currents"),
    (lambda p: _stepped(p, [1.0, [2.0]]), "currents"),
    (lambda p: _stepped(p, [1.0, "x"]), "currents"),
    (lambda p: _stepped(p, ["1", "2"]), "currents"),         # not parsed as numbers
    (lambda p: _stepped(p, [1e-3j, 0.0]), "currents"),       # nor the real part kept
    # a Scenario made directly, not parsed: its tables are checked as a file's are
    (lambda p: twin.Scenario(plant_overrides=[1]).validate(), "plant_overrides"),
    (lambda p: twin.Scenario(profile="fast").validate(), "profile"),
    (lambda p: twin.Scenario(profile={"bogus": 1.0}).validate(), "profile.bogus"),
    (lambda p: twin.Scenario(faults=5).validate(), "faults"),
    (lambda p: twin.Scenario(plant_overrides=[1]).simulate(), "plant_overrides"),
    (lambda p: twin.Scenario(duration=-1.0).simulate(), "duration"),
    (lambda p: twin.Scenario.from_toml(b"duration = 1.0"), "scenario"),
    (lambda p: twin.Scenario.load(5), "path"),
    (lambda p: twin.simulate(p, "pid", duration_s=0.01, meta=5), "meta"),
    (lambda p: twin.Simulation(p, "pid", duration_s=0.01, meta=[1]), "meta"),
    (lambda p: twin.design_model(None), "params"),
    (lambda p: twin.condition_faults(4, "x"), "duration"),
    (lambda p: twin.condition_faults(4, -1.0), "duration"),
    (lambda p: twin.record(5, "run.rrd"), "rollout"),
    (lambda p: twin.record(twin.simulate(p, "none", duration_s=0.01), "run.txt"), "path"),
    (lambda p: twin.simulate(p, "pid", duration_s=0.01, events=5), "events"),   # TypeError
    # resistance faults on one EMA add up: their sum is held to the drive's peak torque too
    (lambda p: twin.simulate(p, "pid", faults=[Fault("left", "resistance", 5.0, 0.6, 0.9),
                                               Fault("left", "resistance", 5.0, 0.6, 0.9)],
                             duration_s=1.0), "faults[1].magnitude"),
    (lambda p: twin.simulate(p, "pid", faults=[*twin.condition_faults(4, 6.0),
                                               Fault("right", "resistance", 5.7, 2.5, 3.5)],
                             duration_s=6.0), "faults[2].magnitude"),
    (lambda p: twin.simulate(p, "pid", faults=[Fault("right", "stuck", 0.0, 0.0105, 0.0106)],
                             duration_s=0.02), "faults[0].stop"),      # acts on no sample
    (lambda p: twin.Simulation(p, "pid", duration_s=0.01, events=None), "events"),
    # events are checked on construction, as faults are (were: only at simulate)
    (lambda p: twin.Estop(time=1.0, decel_m_s2=-1.0), "estop.decel_m_s2"),
    (lambda p: twin.Estop(time=-1.0, decel_m_s2=1.0), "estop.time"),
    (lambda p: twin.LoadChange(start=2.0, stop=1.0, mass_kg=1.0), "load.stop"),
    (lambda p: twin.Scenario.from_toml('[[events]]\nkind = "estop"\ntime = 1.0\n'
                                       'decel_m_s2 = -1.0\n'), "events[0].decel_m_s2"),
])
def test_the_api_refuses_what_the_cli_refuses(lab, call, field):
    if field is None:
        with pytest.raises(RuntimeError, match="reset"):
            call(lab)
        return
    with pytest.raises(BadInput) as e:
        call(lab)
    assert e.value.field == field


USER_MODULE = textwrap.dedent('''
    import numpy as np

    class Hold:
        """Holds each carriage with the screw load feedforward only."""
        def __init__(self, model, gains=None):
            self.m, self.scale = model, (gains or {}).get("scale", 1.0)
        def reset(self):
            pass
        def step(self, t, y):
            m = self.m
            return self.scale * m.transmission_m_rad * y.ema_force_n / m.torque_constant_n_m_a

    class NotAController:
        def __init__(self, model):
            pass
''')


@pytest.fixture
def user_module(tmp_path, monkeypatch):
    (tmp_path / "my_controllers.py").write_text(USER_MODULE)
    monkeypatch.syspath_prepend(str(tmp_path))
    yield "my_controllers"


def test_a_user_controller_by_import_path_runs_everywhere(lab, user_module, capsys):
    r = twin.simulate(lab, f"{user_module}:Hold", faults=twin.condition_faults(4, 0.5),
                      duration_s=0.5)
    assert r.samples_done == 500 and r.meta["controller"] == "Hold"
    c = twin.make_controller(f"{user_module}:Hold", lab, gains={"scale": 0.5})
    assert c.scale == 0.5
    from twin.io.cli import main
    assert main(["run", "--controller", f"{user_module}:Hold", "--duration", "0.2"]) == 0
    for bad in (f"{user_module}:NotAController", f"{user_module}:Missing", "no_such_mod:X"):
        assert main(["run", "--controller", bad, "--duration", "0.2"]) == 2
        err = capsys.readouterr().err.strip()
        assert err.startswith("hoist-twin run: --controller:") and len(err.splitlines()) == 1


def test_a_user_controller_gets_its_gains_file_as_json(lab, user_module, tmp_path, capsys):
    """``--gains FILE`` (or a path as ``gains``) for your own class: the file's JSON, read
    before the run (the path string itself used to reach the constructor, unchecked)."""
    f = tmp_path / "mine.json"
    f.write_text('{"scale": 0.25}')
    assert twin.make_controller(f"{user_module}:Hold", lab, gains=str(f)).scale == 0.25
    assert twin.make_controller(f"{user_module}:Hold", lab, gains=f).scale == 0.25
    from twin.io.cli import main
    assert main(["run", "--controller", f"{user_module}:Hold", "--gains", str(f),
                 "--duration", "0.05"]) == 0
    capsys.readouterr()
    (tmp_path / "bad.json").write_text("{scale: 1")
    for bad in (tmp_path / "missing.json", tmp_path / "bad.json"):
        assert main(["run", "--controller", f"{user_module}:Hold", "--gains", str(bad),
                     "--duration", "0.05"]) == 2
        err = capsys.readouterr().err.strip()
        assert err.startswith("hoist-twin run: --gains:") and len(err.splitlines()) == 1


def test_the_registry_is_the_one_list_of_controllers():
    from twin.io.cli import build_parser
    from twin.studies import campaign, table2
    assert registry.names() == ("none", "pid", "afsmc", "afodst")
    assert table2.CONTROLLERS == campaign.DEFAULT_CONTROLLERS == registry.tuned_names()
    help_text = build_parser().format_help()
    assert "hoist-twin" in help_text


@pytest.mark.parametrize("text", ["my.mod:C\nx", 'a\\b"c:\td\x01e\x7f', "ünï:cödé"])
def test_scenario_strings_round_trip_through_toml(text):
    """Control characters are escaped in to_toml (a raw newline is no valid TOML string)."""
    sc = twin.Scenario.from_dict({"controller": text})
    assert twin.Scenario.from_toml(sc.to_toml()) == sc


def test_a_scenario_of_numpy_values_writes_and_loads_back():
    """validate() accepts numpy scalars; to_toml raised TypeError on them."""
    sc = twin.Scenario(faults=[Fault("left", "efficiency", np.float32(0.5), np.float64(1.0),
                                     np.int64(2))], seed=np.int64(3), duration=np.float64(3.0),
                       plant_overrides={"skip_mass_kg": np.float32(3.0)})
    sc.validate()
    back = twin.Scenario.from_toml(sc.to_toml())
    assert back.seed == 3 and back.duration == 3.0 and back.plant_overrides == {
        "skip_mass_kg": 3.0}
    assert back.faults == (Fault("left", "efficiency", 0.5, 1.0, 2.0),)


def test_condition_windows_are_cut_to_the_runs_samples():
    """A duration off the sample grid: 2.5004 s runs 2500 samples, the last at 2.499 s, so
    condition 4's window from 2.5 s acts on none; it was refused ("holds no control sample")
    although conditions are cut to the run."""
    sc = twin.Scenario(condition=4, duration=2.5004)
    sc.validate()
    assert sc.fault_list() == []
    assert [f.start for f in twin.Scenario(condition=4, duration=2.5011).fault_list()] == \
        [2.5, 2.5]


def test_scenario_round_trip_and_run(lab):
    sc = twin.Scenario.from_dict({"preset": "lab", "controller": "pid", "duration": 0.3,
                                  "plant_overrides": {"load_offset_m": 0.001},
                                  "faults": [{"actuator": "left", "kind": "resistance",
                                              "magnitude": 0.05, "start": 0.1, "stop": 0.2}]})
    assert twin.Scenario.from_toml(sc.to_toml()) == sc
    r = sc.simulate()
    assert r.samples_done == 300 and r.params.load_offset_m == 0.001
    with pytest.raises(BadInput, match=r"faults\[0\]\.kind"):
        twin.Scenario.from_dict({"faults": [{"actuator": "left", "kind": "x", "start": 0.0,
                                             "stop": 1.0, "magnitude": 0.1}]})


def test_the_sample_gate_of_a_fault_window_agrees_with_the_schedule():
    """runner.covers_a_sample (the check that refuses a window holding no sample) and the
    schedule the loop builds (times k * period) agree on every window, also at the edges."""
    from twin.plant.faults import FaultSchedule
    from twin.sim.runner import covers_a_sample
    rng = np.random.default_rng(3)
    period, n = 1e-3, 50
    times = np.arange(n) * period
    edges = times[rng.integers(0, n, 300)]
    starts = np.concatenate([rng.uniform(0, n * period, 700), edges,
                             np.nextafter(edges[edges > 0], -1.0), np.nextafter(edges, 1.0)])
    for start in starts:
        for width in (1e-5, 4e-4, 1e-3, 2.5e-3):
            f = twin.Fault("left", "stuck", 0.0, float(start), float(start + width))
            active = FaultSchedule.build([f], times).stuck[:, 0].any()
            assert covers_a_sample(f, period, n * period) == active, (start, width)


def test_an_early_stop_from_on_chunk_carries_the_record(lab):
    class Enough(Exception):
        pass

    def stop_at_half_a_second(rollout, k0, k1):
        if k1 >= 500:
            raise Enough

    with pytest.raises(Enough) as e:
        twin.simulate(lab, "pid", duration_s=2.0, on_chunk=stop_at_half_a_second, chunk_s=0.1)
    r = e.value.rollout
    assert r.samples_done == 500
    np.testing.assert_array_equal(r.tension_n[:500], twin.simulate(lab, "pid", duration_s=0.5)
                                  .tension_n)


def test_a_controller_failure_says_where_it_raised(lab):
    class Boom:
        def reset(self):
            pass

        def step(self, t, y):
            if t >= 0.01:
                raise ValueError("boom")
            return (0.0, 0.0)

    with pytest.raises(twin.ControllerFailed) as e:
        twin.simulate(lab, Boom(), duration_s=0.05)
    line = Boom.step.__code__.co_firstlineno + 2
    assert str(e.value).endswith(f"step() raised ValueError: boom (at test_api.py:{line} in "
                                 "step)"), str(e.value)
