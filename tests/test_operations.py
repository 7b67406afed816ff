"""Hoist operations physics: tension-only ropes, profiles, events, asymmetry, multi-layer
winding, the guide law, the adaptive step and the rope-safety metrics, each against an
independent number or the other plant."""

import math
from pathlib import Path

import mujoco
import numpy as np
import pytest
from conftest import quiet

import twin
from controllers import NoControl
from twin.errors import BadInput
from twin.io.scenario import Scenario
from twin.plant import dispatch, kernels, rope
from twin.plant.mujoco_plant import (
    ACCURACY_OMEGA_DT,
    MujocoPlant,
    adaptive_steps,
    highest_frequency_rad_s,
)
from twin.plant.ode_plant import OdePlant
from twin.plant.profile import (
    DrumSchedule,
    Estop,
    LoadChange,
    Profile,
    drum_angle,
    guide_law,
    layer_extra,
    layer_radius,
    trip_duration,
)
from twin.sim.loop import SampledLoop, run_loop
from twin.sim.runner import run


# ---------------------------------------------------------------- tension-only ropes
def _forward(plant):
    with dispatch.inert(plant.data):
        mujoco.mj_forward(plant.model, plant.data)


def test_rope_elements_pull_and_never_push(lab):
    """Each element's force is max(0, k e + c e') of its tendon: checked in tension and in
    compression against the stretch and rate MuJoCo reports, and the load cell's force
    sensor reads the measured tension in newtons."""
    plant = MujocoPlant.from_params(lab)
    eq = plant.solve_equilibrium()
    plant.reset(eq, hold_current=True)
    m, d = plant.model, plant.data
    tendon = [int(m.actuator_trnid[a, 0]) for a in range(m.nu)][plant.rope_forces]
    for push in (0.0, 1e-3):          # skip pushed up by 1 mm: every vertical element slack
        d.qpos[:] = eq.qpos
        d.qpos[plant.skip_qpos] += push
        d.qvel[:] = 0.0
        d.qvel[plant.skip_dof] = 0.01
        _forward(plant)
        e, rate = d.ten_length[tendon], d.ten_velocity[tendon]
        bias = m.actuator_biasprm[plant.rope_forces]
        expected = np.maximum(bias[:, 0] - bias[:, 1] * e - bias[:, 2] * rate, 0.0)
        np.testing.assert_allclose(d.actuator_force[plant.rope_forces], expected, rtol=1e-12,
                                   atol=1e-12)
        y = plant.measure()
        sensor = [d.sensor(f"{s}_load_cell").data[0] for s in ("left", "right")]
        np.testing.assert_allclose(y.tension_n, sensor, rtol=1e-12, atol=1e-12)
    assert np.all(y.tension_n == 0.0)                 # the links are slack, and read zero
    links = d.actuator_force[plant.link_force]
    assert np.all(links == 0.0) and e[-2:].max() < 0  # in compression: no force at all


def test_slack_and_snatch_stay_stable_at_the_default_step(lab):
    """A 3 g emergency stop throws the lab skip up: ropes go slack and snatch. The run stays
    bounded, is reported as slack, and the plants agree on how long (validate case g)."""
    stop = Estop(time=1.0, decel_m_s2=30.0)
    prof = Profile("trapezoid", (0.1,), 0.1, 1.0, start_s=0.5)
    p = quiet(lab, drivetrain_friction_n_m=0.0, rope_segments=1)
    mj = run(p, NoControl(), [], 1.5, profile=prof, events=[stop])
    od = run(p, NoControl(), [], 1.5, plant="ode", profile=prof, events=[stop])
    for r in (mj, od):
        m = r.metrics()
        assert m["min_rope_tension_n"] == 0.0 and m["slack_s"] > 0.05
        assert m["peak_tension_n"] < 20 * r.static_tension_n.max()      # bounded snatch
        assert m["snatch_factor"] > 2.0
    assert np.all(np.isfinite(mj.tension_n)) and mj.tension_n.min() >= 0.0
    # the slack time converges to the ODE's (which locates each switch) as the step shrinks:
    # measured 0.195 / 0.182 / 0.175 s at 1, 1/4, 1/16 of the default step, ODE 0.174 s
    slack = od.metrics()["slack_s"]
    assert mj.metrics()["slack_s"] == pytest.approx(slack, rel=0.15)
    fine = MujocoPlant(p, mj.meta["timestep_s"] / 16)
    loop = SampledLoop(fine, NoControl(), [], 1.5, 0, profile=prof, events=[stop])
    assert run_loop(loop).metrics()["slack_s"] == pytest.approx(slack, rel=0.02)


def test_metrics_keep_old_keys_and_add_rope_safety(lab):
    r = twin.simulate(lab, "pid", duration_s=0.3)
    m = r.metrics()
    assert {"rms_n", "rss_n", "max_abs_n", "max_ratio", "within_regulation"} <= set(m)
    assert m["slack_s"] == 0.0
    # the smallest element force is the catenary top or the load cell, below the static
    # load-cell tension (the rope above the skip weighs more) but well above zero
    assert 0.5 * r.static_tension_n.min() < m["min_rope_tension_n"] <= m["peak_tension_n"]
    assert m["peak_tension_n"] == pytest.approx(r.tension_n.max())


# ---------------------------------------------------------------- profiles
def test_s_curve_respects_its_limits_and_integrates(deep):
    pr = Profile("s-curve", (1400.0,), 18.0, 1.0, 0.5, 0.5)
    t = np.arange(0, 100.0, 1e-3)
    s, v, a = pr.motion(t)
    assert s[-1] == pytest.approx(1400.0) and v.max() == pytest.approx(18.0)
    assert a.max() == pytest.approx(1.0) and np.abs(np.diff(a) / 1e-3).max() <= 0.5 + 1e-9
    # velocity and acceleration are the derivatives of the travel (central differences)
    np.testing.assert_allclose(np.gradient(s, t)[1:-1], v[1:-1], atol=1e-6)
    # the closed-form duration: 2 (v/a + a/j) + (d - v (v/a + a/j)) / v
    assert pr.end_s() - 0.5 == pytest.approx(2 * 20.0 + (1400 - 18 * 20) / 18)
    assert trip_duration(1400.0, 18.0, 1.0) == pytest.approx(1400 / 18 + 18)


def test_short_s_curve_and_lowering_and_trip_sequence():
    short = Profile("s-curve", (-3.0,), 18.0, 1.0, 0.5, 0.0)
    t = np.arange(0, 30.0, 1e-3)
    s, v, _ = short.motion(t)
    assert s[-1] == pytest.approx(-3.0) and v.max() == 0.0 and v.min() > -18.0
    cycle = Profile("trapezoid", (-100.0, 100.0), 10.0, 1.0, start_s=1.0, dwell_s=5.0)
    s, v, _ = cycle.motion(np.arange(0, 50.0, 1e-3))
    assert s.min() == pytest.approx(-100.0) and s[-1] == pytest.approx(0.0, abs=1e-9)
    starts = cycle.trip_starts()
    assert starts[1] == pytest.approx(1.0 + 100 / 10 + 10 + 5.0)
    assert cycle.travel_range_m() == (-100.0, 0.0)


def test_table_profile_from_arrays_and_csv(tmp_path):
    t, pos = (0.0, 1.0, 2.0, 3.0), (5.0, 5.0, 5.5, 6.0)
    f = tmp_path / "log.csv"
    f.write_text("time_s,position_m\n" + "".join(f"{a},{b}\n" for a, b in zip(t, pos, strict=True)))
    a, b = Profile("table", time_s=t, position_m=pos), Profile.from_csv(f)
    times = np.linspace(0, 4, 401)
    for x, y in zip(a.motion(times), b.motion(times), strict=True):
        np.testing.assert_array_equal(x, y)
    s, v, _ = a.motion(times)
    assert s[0] == 0.0 and s[-1] == pytest.approx(1.0) and s.max() <= 1.0 + 1e-12  # monotone
    with pytest.raises(BadInput, match="profile.time_s"):
        Profile("table", time_s=(0.0, 0.0), position_m=(1.0, 2.0))


def test_lowering_pays_rope_out_in_both_plants(lab):
    p = quiet(lab, drivetrain_friction_n_m=0.0, rope_segments=1)
    down = Profile("trapezoid", (-0.3,), 0.1, 0.1, start_s=0.1)
    r = {pl: run(p, NoControl(), [], 4.5, plant=pl, profile=down) for pl in ("mujoco", "ode")}
    for rec in r.values():
        assert rec.vertical_length_m[-1, 0] == pytest.approx(p.vertical_rope_length_m + 0.3)
        # down by the trip, up to the bounce still ringing 0.4 s after the stop
        assert rec.skip_position_m[-1] == pytest.approx(-0.3, abs=5e-4)
    np.testing.assert_allclose(r["mujoco"].tension_n, r["ode"].tension_n, rtol=2e-3)


# ---------------------------------------------------------------- events
def test_estop_holds_speed_for_the_delay_then_brakes_at_the_deceleration(deep):
    p = deep
    prof = Profile.from_params(p)
    t = np.arange(0, 40.0, 1e-3)
    stop = Estop(time=25.0, decel_m_s2=2.5, delay_s=0.2)
    rng = np.random.default_rng(0)
    sched = DrumSchedule.build(p, t, rng, prof, (stop,))
    v = sched.omega_ref * p.drum_radius_m
    k = np.searchsorted(t, [25.0, 25.199, 25.201, 32.4])
    assert v[k[0]] == pytest.approx(18.0) and v[k[1]] == pytest.approx(18.0)
    assert (v[k[2]] - v[k[3]]) / (t[k[3]] - t[k[2]]) == pytest.approx(2.5)
    assert np.all(v[t > 25.2 + 18 / 2.5 + 1e-3] == 0.0)
    s_rest = 25.0 * 0 + sched.travel_m[-1]
    s_stop = prof.motion(np.array([25.0]))[0][0] + 18.0 * 0.2 + 18.0 ** 2 / (2 * 2.5)
    assert s_rest == pytest.approx(s_stop, rel=1e-6)


def test_loading_settles_at_the_heavier_equilibrium(lab):
    """After a ramped load the plants settle where a plant built with the heavier skip
    starts (its own static equilibrium), on both plants."""
    p = quiet(lab, drivetrain_friction_n_m=0.0, rope_segments=1, hoist_distance_m=0.0)
    load = LoadChange(start=0.1, stop=0.3, mass_kg=1.0)
    heavy = MujocoPlant.from_params(p.replace(skip_mass_kg=p.skip_mass_kg + 1.0))
    expected = heavy.solve_equilibrium().tension_n
    for plant in ("mujoco", "ode"):
        r = run(p, NoControl(), [], 1.5, plant=plant, events=[load])
        assert r.payload_kg[-1] == 1.0
        np.testing.assert_allclose(r.tension_n[-200:].mean(axis=0), expected, rtol=2e-4)
        # the snatch factor refers to the heaviest conveyance: a slow ramp barely overshoots
        assert r.metrics()["snatch_factor"] == pytest.approx(1.0, abs=0.01)


def test_events_are_validated(lab):
    with pytest.raises(BadInput, match=r"estop.decel_m_s2"):      # on construction
        Estop(0.5, -1.0)
    with pytest.raises(BadInput, match=r"events\[1\].mass_kg"):
        run(lab, NoControl(), [], 2.0, events=[LoadChange(0.1, 0.2, -1.0),
                                                LoadChange(0.3, 0.4, -3.0)])
    with pytest.raises(BadInput, match=r"events\[0\].stop"):
        run(lab, NoControl(), [], 1.0, events=[LoadChange(0.5, 2.0, 1.0)])
    # the mass is checked over time, not window by window in order of their ends: here it
    # reaches -0.009 kg at 1 s (events 1 and 2 end together at 3 s with a net +4 kg)
    unloads = [LoadChange(0.0, 1.0, -3.619), LoadChange(2.0, 3.0, 5.0), LoadChange(0.0, 3.0, -1.0)]
    with pytest.raises(BadInput, match=r"more than the conveyance's 3.62 kg \(at 1 s\)") as e:
        run(lab, NoControl(), [], 3.0, events=unloads)           # was: diverged at 0.1 ms
    assert e.value.field == "events[0].mass_kg"
    with pytest.raises(BadInput, match="profile.distance_m"):
        run(lab, NoControl(), [], 1.0, profile=Profile("trapezoid", (3.0,), 0.1, 0.1))


# ---------------------------------------------------------------- asymmetry
@pytest.mark.parametrize("change", [{"rope_ea_mismatch": 0.05},
                                    {"rope_density_mismatch": 0.1},
                                    {"rope_length_mismatch_m": 2e-6},
                                    {"rope_length_mismatch_m": -2e-6}])
def test_asymmetric_equilibrium_in_both_plants(lab, change):
    p = lab.replace(**change)
    mj = MujocoPlant.from_params(p).solve_equilibrium().tension_n
    od = OdePlant(p).solve_equilibrium().tension_n
    np.testing.assert_allclose(mj, od, rtol=1e-9)
    assert mj.sum() == pytest.approx(p.conveyance_weight_n, rel=1e-3)
    if "rope_length_mismatch_m" in change:
        # independent model: each side a spring k from its compliance chain (link, vertical
        # span, catenary, and the carriage on its EMA moving the rope end (1 + sin)^2 as
        # much), the two at +-b on a skip free to translate and to roll against k_g:
        # F1 - F2 = k x k_g / (k_g + 2 k b^2) (a longer right rope carries less)
        x, s = change["rope_length_mismatch_m"], p.sin_qx
        k = 1 / (1 / p.link_stiffness_n_m + p.vertical_rope_length_m / p.rope_ea_n +
                 p.catenary_length_m / p.rope_ea_n + (1 + s) ** 2 / p.ema_stiffness_n_m)
        b, k_g = p.rope_spacing_m / 2, p.guide_stiffness_n_m_rad
        assert mj[0] - mj[1] == pytest.approx(k * x * k_g / (k_g + 2 * k * b * b), rel=0.01)


def test_slack_rope_at_rest_is_refused(lab):
    with pytest.raises(BadInput, match="rope_length_mismatch_m"):
        MujocoPlant.from_params(lab.replace(rope_length_mismatch_m=5e-3)).solve_equilibrium()
    with pytest.raises(BadInput, match="rope_length_mismatch_m"):
        OdePlant(lab.replace(rope_length_mismatch_m=5e-3)).solve_equilibrium()


def test_multilayer_winding_law(deep):
    p = deep.replace(drum_turns_per_layer=20.0, layer_rise_m=0.04, layer_phase_turns=0.5)
    theta = np.linspace(-300.0, 400.0, 700001)
    for side in (0, 1):
        # the closed form against the integral of the layer radius
        r = layer_radius(p, theta, side)
        num = np.concatenate([[0.0], np.cumsum(0.5 * (r[1:] + r[:-1]) * np.diff(theta))])
        num -= num[np.searchsorted(theta, 0.0)]
        extra = layer_extra(p, theta, side) + p.drum_radii_m[side] * theta
        np.testing.assert_allclose(extra, num, atol=2e-3)
    # the first left crossover half a layer in; the right one half a turn later
    k = np.searchsorted(theta, 2 * math.pi * 10.0)
    assert layer_radius(p, theta[k - 2:k + 2], 0).tolist() == [3.55] * 2 + [3.59] * 2
    # the drum angle inverts the left winding law exactly
    s = np.linspace(-500, 1400, 1001)
    th = drum_angle(p, s)
    np.testing.assert_allclose(p.drum_radius_m * th + layer_extra(p, th, 0), s, atol=1e-9)


# ---------------------------------------------------------------- guides and time step
def test_guide_law_values(deep):
    f = guide_law(deep)
    drag = 0.5 * deep.air_density_kg_m3 * deep.skip_drag_area_m2 * 18.0 ** 2
    assert f(18.0) == pytest.approx(-(deep.guide_rolling_n + drag), rel=1e-9)
    assert f(-18.0) == pytest.approx(deep.guide_rolling_n + drag, rel=1e-9)
    assert f(0.0) == 0.0
    assert guide_law(twin.preset("lab")) is None


def test_adaptive_step_follows_the_rope_length(deep):
    l_v = np.linspace(1500.0, 100.0, 50)[:, None] * np.ones(2)
    steps = adaptive_steps(deep, l_v)
    assert steps == sorted(steps) and steps[0] < steps[-1]
    for length, n in zip(l_v[::7, 0], steps[::7], strict=True):
        w = highest_frequency_rad_s(deep.replace(vertical_rope_length_m=float(length),
                                                 hoist_distance_m=0.0))
        assert w * deep.control_period_s / n <= ACCURACY_OMEGA_DT + 1e-12


def test_adaptive_step_also_bounds_the_damping_between_trees(deep):
    """Load-cell damping 30 times the deep shaft's: the adaptive step meets the cross-tree
    damping bound at every length (a rope end gets lighter as it shortens) and so takes more
    steps than the omega rule alone would."""
    from twin.plant.mujoco_plant import ACCURACY_CROSS_DAMPING, cross_damping_rates_s, steps_for

    damped = deep.replace(link_damping_n_s_m=30 * deep.link_damping_n_s_m)
    l_v = np.linspace(1500.0, 100.0, 50)[:, None] * np.ones(2)
    steps = adaptive_steps(damped, l_v)
    rates = cross_damping_rates_s(damped, tuple(float(x) for x in l_v[:, 0]))
    assert all(r * damped.control_period_s / n <= ACCURACY_CROSS_DAMPING + 1e-12
               for r, n in zip(rates, steps, strict=True))
    assert rates[-1] > rates[0]                                   # lighter rope ends
    omega_only = [steps_for(highest_frequency_rad_s(damped.replace(
        vertical_rope_length_m=float(x), hoist_distance_m=0.0)), damped.control_period_s)
        for x in l_v[::7, 0]]
    assert all(n > m for n, m in zip(steps[::7], omega_only, strict=True))


# ---------------------------------------------------------------- scenario and API
BAD_OPS = [
    ('[profile]\nkind = "zigzag"\n', "profile.kind"),
    ('[profile]\nspeed = 1.0\n', "profile.speed"),
    ('[profile]\nkind = "trapezoid"\njerk_m_s3 = 1.0\n', "profile.jerk_m_s3"),
    ('[profile]\ndistance_m = [0.5, "x"]\n', "profile.distance_m[1]"),
    ('[profile]\nkind = "table"\ntime_s = [0.0, 1.0]\n', "profile.position_m"),
    ('[profile]\nkind = "table"\ncsv = "nope.csv"\n', "profile.csv"),
    ('[profile]\naccel_m_s2 = -1.0\n', "profile.accel_m_s2"),
    ('[[events]]\nkind = "estop"\ntime = 1.0\n', "events[0].decel_m_s2"),
    ('[[events]]\nkind = "estop"\ntime = 1.0\ndecel_m_s2 = "fast"\n', "events[0].decel_m_s2"),
    ('[[events]]\nkind = "load"\nstart = 1.0\nstop = 2.0\nmass_kg = 1.0\nramp = 1\n',
     "events[0].ramp"),
    ('[[events]]\nkind = "quake"\n', "events[0].kind"),
    ('[[events]]\nkind = "estop"\ntime = 99.0\ndecel_m_s2 = 2.0\n', "events[0].time"),
    # beyond the ranges of the hoist_* parameters: no nonsense trip runs silently
    ('[profile]\nspeed_m_s = 1e6\naccel_m_s2 = 1.0\n', "profile.speed_m_s"),
    ('[profile]\naccel_m_s2 = 1e6\n', "profile.accel_m_s2"),
    ('[profile]\nkind = "s-curve"\njerk_m_s3 = 1e-300\n', "profile.jerk_m_s3"),  # ValueError
    ('[profile]\ndistance_m = -1e9\n', "profile.distance_m"),
    ('[profile]\ndistance_m = [-3000.0, -3000.0]\n', "profile.distance_m"),       # 6 km deep
    ('[profile]\nkind = "table"\ntime_s = [0.0, 0.01]\nposition_m = [0.0, -1000.0]\n',
     "profile.position_m[1]"),                                                  # 100 km/s
    ('[[events]]\nkind = "load"\nstart = 0.0\nstop = 1.0\nmass_kg = 1e300\n',
     "events[0].mass_kg"),                                                      # diverged
]


@pytest.mark.parametrize("text,field", BAD_OPS)
def test_bad_operations_name_the_key(tmp_path, text, field):
    f = tmp_path / "s.toml"
    f.write_text("duration = 2.0\n" + text)
    with pytest.raises(BadInput) as e:
        Scenario.load(f)
    assert e.value.field == field


def test_scenario_operations_round_trip_and_run(tmp_path):
    (tmp_path / "log.csv").write_text("time_s,position_m\n0.1,0\n0.6,0.02\n1.1,0.05\n")
    text = ('preset = "lab"\ncontroller = "pid"\nduration = 1.5\n'
            '[profile]\nkind = "table"\ncsv = "log.csv"\n'
            '[[events]]\nkind = "load"\nstart = 0.2\nstop = 0.4\nmass_kg = 0.3\n'
            '[[events]]\nkind = "estop"\ntime = 0.9\ndecel_m_s2 = 0.5\ndelay_s = 0.05\n')
    (tmp_path / "s.toml").write_text(text)
    sc = Scenario.load(tmp_path / "s.toml")
    assert Scenario.from_toml(sc.to_toml()) == sc
    r = sc.simulate()
    direct = twin.simulate(sc.params(), "pid", duration_s=1.5, profile=sc.profile_obj(),
                           events=sc.events)
    np.testing.assert_array_equal(r.tension_n, direct.tension_n)
    assert r.payload_kg[-1] == pytest.approx(0.3)
    # the profile's travel reached the skip: a stop at 0.9 s leaves it short of 0.05 m
    assert 0.02 < r.skip_position_m[-1] < 0.05


def test_a_saved_scenario_with_a_csv_profile_loads_from_elsewhere(tmp_path, monkeypatch):
    """A scenario loaded by a relative path and saved in another folder still finds its
    csv (it was written relative to the working directory: 'sc/sc/log.csv')."""
    (tmp_path / "sc").mkdir()
    (tmp_path / "other").mkdir()
    (tmp_path / "sc" / "log.csv").write_text("time_s,position_m\n0.1,0\n0.6,0.02\n")
    (tmp_path / "sc" / "s.toml").write_text('preset = "lab"\nduration = 1.0\n'
                                            '[profile]\nkind = "table"\ncsv = "log.csv"\n')
    monkeypatch.chdir(tmp_path)
    sc = Scenario.load("sc/s.toml")
    for copy in ("sc/copy.toml", "other/copy.toml"):
        (tmp_path / copy).write_text(sc.to_toml())
        assert Scenario.load(copy).profile_obj() == sc.profile_obj()


@pytest.mark.parametrize("kw, field", [
    ({"time_s": 5, "position_m": 5}, "profile.time_s"),              # TypeError: no len()
    ({"time_s": None, "position_m": None}, "profile.time_s"),
    ({"time_s": (0.0, 1.0), "position_m": 0.5}, "profile.position_m"),
    ({"time_s": (0.0, 1.0), "position_m": (0.0, 0.1), "csv": 5}, "profile.csv"),
])
def test_a_table_profile_of_the_wrong_types_is_bad_input(kw, field):
    with pytest.raises(BadInput) as e:
        Profile("table", **kw)
    assert e.value.field == field


def test_simulation_stepwise_carries_profile_and_events(lab):
    prof = Profile("s-curve", (-0.05,), 0.1, 0.5, 2.0, 0.05)
    ev = [Estop(0.3, 1.0, 0.02), LoadChange(0.1, 0.2, 0.5)]
    ref = twin.simulate(lab, "pid", duration_s=0.4, profile=prof, events=ev)
    sim = twin.Simulation(lab, "pid", duration_s=0.4, profile=prof, events=ev)
    sim.reset()
    while not sim.done:
        sim.step()
    np.testing.assert_array_equal(sim.rollout().tension_n, ref.tension_n)
    np.testing.assert_array_equal(sim.rollout().min_segment_tension_n,
                                  ref.min_segment_tension_n)


def test_rope_law_helpers_agree():
    p = twin.preset("deep-shaft").replace(rope_ea_mismatch=0.05, rope_density_mismatch=-0.1)
    assert rope.ea(p, 1) == pytest.approx(1.05 * p.rope_ea_n)
    assert rope.density(p, 1) == pytest.approx(0.9 * p.rope_linear_density_kg_m)
    np.testing.assert_allclose(rope.ea(p, np.array([0, 1])), [rope.ea(p, 0), rope.ea(p, 1)])
    assert rope.stretch_mass(p, 12.0) == pytest.approx(7.5 * 12.0 / 6)   # mixed: rho l / 6
    assert rope.tension(10.0, 1.0, np.array([-1.0, 1.0]), 0.0).tolist() == [0.0, 10.0]


@pytest.mark.parametrize("path", sorted((Path(__file__).resolve().parents[1] / "scenarios")
                                        .glob("*.toml")), ids=lambda p: p.stem)
def test_every_shipped_scenario_passes_the_run_gate(path):
    """Each scenario in scenarios/ is accepted as it ships, resource bounds included (the
    gate every run passes), e.g. a full cycle whose [profile] lowers from a short rope while
    the preset's trapezoid would not fit it."""
    sc = twin.Scenario.load(path)
    sc.validate(resources=True)


@pytest.mark.parametrize("rope_m", [None, 100.0])
def test_moving_tables_write_what_the_row_setters_write(lab, rope_m):
    """The per-sample writes of the moving drum (MujocoPlant.moving_tables, copied by
    kernels.apply_rows) leave the model bitwise as set_vertical_row + set_winding_row do: on
    the lab rig (one segment per catenary: the drum-end elements next to the vertical ones)
    and on the deep shaft with a 100 m hanging rope (catenaries of several segments)."""
    if rope_m is None:
        p = lab
    else:
        p = twin.preset("deep-shaft", rope_segments=4, vertical_rope_length_m=rope_m)
    plant = MujocoPlant(p, 1e-4)
    m, d = plant.model, plant.data
    side_by_side = plant.cat_drum_force[1] == plant.cat_drum_force[0] + 1
    assert side_by_side == (rope_m is None)         # both layouts are exercised
    rng = np.random.default_rng(1)
    base = p.vertical_rope_length_m
    l_v = base * (1.0 - 0.5 * rng.random((5, 2)))
    delta = 0.01 * rng.standard_normal((5, 2))
    tables = plant.moving_tables(l_v, delta)
    rows = plant.vertical_length_table(l_v)
    winding = plant.winding_table(delta)
    drum, moving = rng.standard_normal(5), np.ones(5, dtype=bool)
    for k in range(5):
        plant.set_vertical_row(rows[k])
        plant.set_winding_row(winding[k])
        expect = (m.actuator_biasprm.copy(), m.tendon_armature.copy())
        plant.set_vertical_row(rows[(k + 1) % 5])    # other values, then the tables' row k
        plant.set_winding_row(winding[(k + 1) % 5])
        kernels.apply_rows(k, d.ctrl, int(plant.drum_servo), drum, moving,
                           m.actuator_biasprm, m.tendon_armature, *tables)
        np.testing.assert_array_equal(m.actuator_biasprm, expect[0])
        np.testing.assert_array_equal(m.tendon_armature, expect[1])
        assert d.ctrl[plant.drum_servo] == drum[k]
        moving[k] = False                            # not moving: nothing but the drum
        plant.set_vertical_row(rows[(k + 1) % 5])
        before = (m.actuator_biasprm.copy(), m.tendon_armature.copy())
        kernels.apply_rows(k, d.ctrl, int(plant.drum_servo), drum, moving,
                           m.actuator_biasprm, m.tendon_armature, *tables)
        np.testing.assert_array_equal(m.actuator_biasprm, before[0])
        np.testing.assert_array_equal(m.tendon_armature, before[1])


@pytest.mark.parametrize("path", sorted((Path(__file__).resolve().parents[1] / "scenarios")
                                        .glob("*.toml")), ids=lambda p: p.stem)
def test_every_shipped_scenario_runs_its_first_samples(path):
    """Each scenario in scenarios/ builds its plant and runs (its first 20 samples, without
    its later events and faults): the gate above does not build the MJCF model, and a plant
    layout of a shipped scenario (a 100 m hanging rope: catenaries of several segments)
    once failed only at construction."""
    d = Scenario.load(path).to_dict()
    d.update(duration=0.02, events=[], faults=[])
    d.pop("condition", None)
    r = Scenario.from_dict(d).simulate()
    assert r.samples_done == 20 and np.all(np.isfinite(r.tension_n))


def test_a_strong_rolling_resistance_does_not_chatter(lab):
    """The guide law is held over each period; its tanh width is at least F T_s / m_k so that
    it cannot overshoot (GUIDE_ROLLING_SPEED_M_S alone gave the lab's skip a loop gain of 8 at
    300 N: it shook at rest and the plants parted by 36 % of the tension range). At rest
    before the hoist starts the skip stays still, and the two plants agree through the start."""
    p = lab.replace(tension_noise_n=0.0, guide_rolling_n=300.0)
    start = round(p.hoist_start_s / p.control_period_s)
    mj = twin.simulate(p, "none", duration_s=1.0)
    od = twin.simulate(p, "none", duration_s=1.0, plant="ode")
    for r in (mj, od):
        assert np.ptp(r.skip_position_m[:start]) < 1e-9
    assert np.abs(mj.tension_n - od.tension_n).max() < 0.01 * np.ptp(od.tension_n, axis=0).max()
