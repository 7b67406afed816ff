"""Equilibrium, energy, kinematics and faults of the MuJoCo twin against independent numbers."""

import dataclasses

import mujoco
import numpy as np
import pytest
from conftest import quiet

from controllers import NoControl, PidControl
from twin import ControllerFailed, design_model, simulate
from twin.plant.faults import Fault, condition_faults
from twin.plant.mjcf import FREE, BuildOptions
from twin.plant.mujoco_plant import MujocoPlant, stiffness_and_mass
from twin.plant.params import PRESETS


@pytest.mark.parametrize("name", sorted(PRESETS))
def test_static_equilibrium_carries_the_conveyance(name):
    p = PRESETS[name]
    plant = MujocoPlant.from_params(p)
    eq = plant.solve_equilibrium()
    assert eq.tension_n.sum() == pytest.approx(p.skip_mass_kg * p.gravity_m_s2, rel=1e-3)
    plant.reset(eq, hold_current=True)
    # every coordinate is at rest: no generalized force left anywhere
    f = plant.data.qfrc_smooth
    scale = p.skip_mass_kg * p.gravity_m_s2
    assert np.abs(f).max() < 1e-6 * scale
    # The EMA holds the carriage: the rope tension at the sheave (link tension + attachment +
    # vertical rope weight) pulls down on the vertical side and, times sin, on the catenary
    # side (frictionless sheave), plus the vertical share of the catenary's transverse
    # weight and the carriage weight.
    y = plant.measure()
    rho_g = p.rope_linear_density_kg_m * p.gravity_m_s2
    top = eq.tension_n[0] + p.attachment_mass_kg * p.gravity_m_s2 + rho_g * \
        p.vertical_rope_length_m
    expected = top * (1 + p.sin_qx) + p.carriage_mass_kg * p.gravity_m_s2 + \
        rho_g * p.catenary_length_m * (1 - p.sin_qx**2) / 2
    assert y.ema_force_n[0] == pytest.approx(expected, rel=1e-9)


def test_load_offset_roll_moment_balances(lab):
    p = lab.replace(load_offset_m=0.004)
    plant = MujocoPlant.from_params(p)
    eq = plant.solve_equilibrium()
    plant.reset(eq, hold_current=True)
    f1, f2 = eq.tension_n
    phi = plant.skip_roll()
    moment = (p.rope_spacing_m / 2) * (f2 - f1) - p.skip_mass_kg * p.gravity_m_s2 * \
        p.load_offset_m - p.guide_stiffness_n_m_rad * phi
    assert f2 > f1                                         # the right rope carries more
    assert abs(moment) < 1e-6 * p.skip_mass_kg * p.gravity_m_s2 * p.load_offset_m
    assert f1 + f2 == pytest.approx(p.skip_mass_kg * p.gravity_m_s2, rel=1e-3)


@pytest.mark.parametrize("name", sorted(PRESETS))
def test_energy_conserved_without_damping(name):
    """Drum held, brakes on (both removed), damping off: kinetic + elastic + gravity potential
    of a perturbed state stays constant. Semi-implicit Euler keeps a shadow energy within
    ~omega_max dt/2 of the true one, so a step with omega_max dt = 2e-3 bounds the error at
    ~0.1 % of the perturbation energy; 0.5 % is asserted."""
    p = dataclasses.replace(
        PRESETS[name], rope_damping_time_s=0.0, ema_damping_n_s_m=0.0, link_damping_n_s_m=0.0,
        guide_damping_n_m_s_rad=0.0, guide_viscous_n_s_m=0.0, motor_damping_n_m_s_rad=0.0)
    from twin.plant.mujoco_plant import highest_frequency_rad_s
    dt = 2e-3 / highest_frequency_rad_s(dataclasses.replace(p, hoist_distance_m=0.0))
    plant = MujocoPlant(p, dt, BuildOptions(drum_held=True, rotors_held=True))
    eq = plant.solve_equilibrium()
    m, d = plant.model, plant.data
    k, _ = stiffness_and_mass(m)
    q0 = eq.qpos.copy()

    def energy():
        mass = np.zeros((m.nv, m.nv))
        mujoco.mj_fullM(m, d, mass)
        dq = d.qpos - q0
        # about the equilibrium, gravity and weights cancel the linear term: U = dq'K dq/2
        return 0.5 * d.qvel @ mass @ d.qvel + 0.5 * dq @ k @ dq

    plant.reset(eq, hold_current=False)
    rng = np.random.default_rng(0)
    d.qvel[:] = rng.normal(size=m.nv) * 1e-3 / np.sqrt(np.diag(k) + 1.0) * 100
    mujoco.mj_forward(m, d)
    e0 = energy()
    worst = 0.0
    steps = int(round(min(1.0, 0.2 if name == "deep-shaft" else 1.0) / dt))
    for _ in range(20):
        mujoco.mj_step(m, d, nstep=steps // 20)
        worst = max(worst, abs(energy() - e0))
    assert e0 > 0
    assert worst < 5e-3 * e0


def test_energy_check_would_catch_damping(lab):
    """The energy test above is able to fail: with the rope damping on, energy drops."""
    plant = MujocoPlant(lab, 1e-5, BuildOptions(drum_held=True, rotors_held=True))
    eq = plant.solve_equilibrium()
    plant.reset(eq, hold_current=False)
    m, d = plant.model, plant.data
    d.qvel[:] = 1e-4
    k, mass0 = stiffness_and_mass(m)
    e0 = 0.5 * d.qvel @ mass0 @ d.qvel
    mujoco.mj_step(m, d, nstep=20000)
    dq = d.qpos - eq.qpos
    mass = np.zeros((m.nv, m.nv))
    mujoco.mj_fullM(m, d, mass)
    assert 0.5 * d.qvel @ mass @ d.qvel + 0.5 * dq @ k @ dq < 0.9 * e0


def test_skip_travels_drum_radius_times_angle(lab):
    p = quiet(lab, drum_radius_mismatch=0.0)
    r = simulate(p, NoControl(), faults=[], duration_s=12.0)
    theta = r.drum_angle_rad[-1]
    travel = r.skip_position_m[-1] - r.skip_position_m[0]
    assert theta * p.drum_radius_m == pytest.approx(p.hoist_distance_m, rel=2e-3)
    # skip rise = wound rope + the elastic stretch released as the vertical rope shortens
    # (T dl/EA, ~9 um here); the drum servo's small lag remains
    released = r.static_tension_n.mean() * p.hoist_distance_m / p.rope_ea_n
    assert travel == pytest.approx(p.drum_radius_m * theta + released, abs=2e-5)
    # the carriages are braked, so each side's rope path is fixed: no tension drift
    assert np.abs(r.tension_n[-1] - r.static_tension_n).max() < 0.05 * r.static_tension_n[0]


def _pid_run(p, faults, duration=1.0):
    return simulate(p, PidControl(design_model(p)), faults=faults, duration_s=duration)


def test_efficiency_fault_removes_torque_only_in_window(lab):
    win = (0.3, 0.6)
    r = _pid_run(lab, [Fault("right", "efficiency", 1.0, *win)])
    t = r.time_s
    inside = (t >= win[0]) & (t < win[1])
    kt = lab.torque_constant_n_m_a
    assert np.all(r.motor_torque_n_m[inside, 1] == 0.0)
    np.testing.assert_allclose(r.motor_torque_n_m[~inside, 1], kt * r.current_a[~inside, 1],
                               rtol=1e-12)
    np.testing.assert_allclose(r.motor_torque_n_m[:, 0], kt * r.current_a[:, 0], rtol=1e-12)
    assert np.all(np.abs(r.current_a[inside, 1]) > 0)     # the current still flows


def test_stuck_fault_holds_the_rotor(lab):
    win = (0.3, 0.8)
    r = _pid_run(lab, condition_faults(1) + [Fault("right", "stuck", 0.0, *win)])
    t = r.time_s
    held = (t >= win[0] + 0.01) & (t < win[1])
    assert np.abs(r.motor_speed_rad_s[held, 1]).max() < 1e-4
    assert np.abs(r.motor_speed_rad_s[~held & (t > 0.05), 1]).max() > 1e-3
    assert np.abs(r.current_cmd_a[held, 1]).max() > 0     # the controller still pushes


def test_transmission_fault_keeps_ema_force_continuous(lab):
    """At the switch the nut is re-based so F_ema does not jump; a re-base applied to the
    reading one sample early would show a jump of k_ema (1 - f_af3) z theta_hs."""
    win = (2.0, 2.6)
    r = _pid_run(lab, [Fault("left", "transmission", 0.5, *win)], duration=3.0)
    k_on, k_off = (int(round(t / lab.control_period_s)) for t in win)
    theta = np.cumsum(r.motor_speed_rad_s[:, 0]) * lab.control_period_s
    bug = lab.ema_stiffness_n_m * 0.5 * lab.transmission_m_rad * abs(theta[k_on])
    assert bug > 0.05                                   # the rotor has turned: the check bites
    jumps = np.abs(np.diff(r.ema_force_n[:, 0]))
    typical = np.median(jumps[k_on - 100:k_on - 1]) + np.median(jumps[k_on + 5:k_off - 5])
    assert jumps[k_on - 1] < max(0.2 * bug, 5 * typical)
    assert jumps[k_off - 1] < max(0.2 * bug, 5 * typical)


def test_same_seed_same_trace_other_seed_differs(lab):
    a = simulate(lab, NoControl(), faults=[], duration_s=3.0, seed=7)
    b = simulate(lab, NoControl(), faults=[], duration_s=3.0, seed=7)
    c = simulate(lab, NoControl(), faults=[], duration_s=3.0, seed=8)
    np.testing.assert_array_equal(a.tension_n, b.tension_n)
    assert not np.array_equal(a.tension_n, c.tension_n)


def test_pid_keeps_condition_1_well_within_band(lab):
    r = simulate(lab, PidControl(design_model(lab)), faults=[], duration_s=12.0)
    assert r.samples_done == 12000
    assert r.metrics()["max_ratio"] < 0.05
    # and control matters: the braked rig leaves the band
    assert simulate(lab, NoControl(), faults=[], duration_s=12.0).metrics()["max_ratio"] > 0.10


def test_divergence_stops_with_time_and_quantity(lab, monkeypatch):
    from twin.errors import SimulationDiverged
    from twin.sim import runner

    # bypass the time-step guard with a step past the stability limit of the (two-sided)
    # EMA screw spring, omega dt ~ 5 (a rope alone no longer blows up: once it goes slack
    # the tension-only clamp bounds it)
    monkeypatch.setattr(runner.MujocoPlant, "from_params",
                        classmethod(lambda cls, p, opts=FREE, **kw: cls(p, 1e-3, opts)))
    undamped = lab.replace(rope_damping_time_s=0.0, link_damping_n_s_m=0.0,
                           ema_damping_n_s_m=0.0, ema_stiffness_n_m=5e7)
    with pytest.raises(SimulationDiverged, match=r"t = \d+\.\d+ s: .*= ") as err:
        simulate(undamped, PidControl(design_model(undamped)), faults=[], duration_s=5.0)
    assert 0 < err.value.time_s < 5.0
    import gc
    assert gc.isenabled()                  # the rollout paused the collector; it is back on


class _ShapeShifter:
    """A controller whose telemetry value changes shape after 5 samples and which may fail."""

    name, brakes_on = "shape-shifter", False
    telemetry_keys = {"x": 2}

    def __init__(self, fail_at=None):
        self.fail_at, self.k, self.telemetry = fail_at, 0, {}

    def reset(self):
        self.k = 0

    def step(self, t, y):
        if self.k == self.fail_at:
            raise RuntimeError("controller failed")
        self.telemetry["x"] = (1.0, 2.0) if self.k < 5 else 3.0
        self.k += 1
        return np.zeros(2)


def test_a_failed_run_raises_its_own_error_not_a_telemetry_one(lab):
    with pytest.raises(RuntimeError, match="step\\(\\) raised RuntimeError: controller failed"):
        simulate(lab, _ShapeShifter(fail_at=20), faults=[], duration_s=0.1)
    # a run that completes fails at the first sample whose telemetry does not fit (was a
    # ValueError after the run, without its record), with the record up to it
    with pytest.raises(ControllerFailed, match="telemetry 'x'") as e:
        simulate(lab, _ShapeShifter(), faults=[], duration_s=0.1)
    assert e.value.time_s == pytest.approx(0.005) and e.value.rollout.samples_done == 5
