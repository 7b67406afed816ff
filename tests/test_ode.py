"""The analytic ODE plant (twin/plant/ode_plant.py): its derivation against the paper's eqs
(4)-(6), its static equilibrium and modes against the MJCF, its two propagators against each
other, and closed-loop runs against the MuJoCo twin."""

import dataclasses
import json
import math
from concurrent.futures import ProcessPoolExecutor

import mujoco
import numpy as np
import pytest

from controllers.none import NoControl
from controllers.pid import PidControl, PidGains
from twin import design_model, make_controller, simulate
from twin.io.cli import main
from twin.plant import ode_plant as ode
from twin.plant.faults import Fault, condition_faults
from twin.plant.mjcf import build_xml
from twin.plant.modes import natural_frequencies_hz
from twin.plant.mujoco_plant import MujocoPlant, stiffness_and_mass
from twin.plant.params import PRESETS
from twin.sim.runner import run
from twin.studies.validate import CurrentStep, nrmse

HAS_DRIVETRAIN_FRICTION = "drivetrain_friction_n_m" in {
    f.name for f in dataclasses.fields(PRESETS["lab"])}

# The baseline PID's hand design (controllers/pid.py), pinned here so that these plant
# comparisons do not follow whatever gains the tuning stores.
PINNED_PID = PidGains(kp_tension=4.0, ki_tension=40.0, kd_tension=0.0, derivative_filter_s=2e-3,
                      speed_bandwidth_hz=60.0, speed_integral_ratio=0.2)


def frictionless(p):
    """SPEC's EMA (eqs 7-9): no Coulomb drag in the drivetrain."""
    return dataclasses.replace(p, drivetrain_friction_n_m=0.0) if HAS_DRIVETRAIN_FRICTION else p


def pid(p):
    return PidControl(design_model(p), PINNED_PID)


def tension_diff(r):
    t = r.tension_n[:r.samples_done]
    return t[:, 0] - t[:, 1]


@pytest.mark.parametrize("side", [0, 1])
def test_n1_matrices_reproduce_paper_eqs_4_to_6(lab, side):
    """M, C, K and the gravity forces of the sheave, carriage and rope-end equations (paper
    eqs 4-6, SPEC signs), including the drum terms the MJCF drops (its tree layout)."""
    p = lab
    mo = ode.OdeModel(p)
    m, c, k = mo.matrices((p.vertical_rope_length_m,) * 2)
    f = mo.gravity((p.vertical_rope_length_m,) * 2)
    s_ = ("left", "right")[side]
    ix = mo.index
    th, ds, dcn, wd = (ix[f"{s_}_sheave_hinge"], ix[f"{s_}_carriage_slide"],
                       ix[f"{s_}_rope_end_slide"], ix["drum_hinge"])
    rho, rs, lc, lv, s, g = (p.rope_linear_density_kg_m, p.sheave_radius_m, p.catenary_length_m,
                             p.vertical_rope_length_m, p.sin_qx, p.gravity_m_s2)
    rwd = p.drum_radii_m[side]
    kc, kv = p.rope_ea_n / lc, p.rope_ea_n / lv
    cc, cv = p.rope_damping_time_s * kc, p.rope_damping_time_s * kv
    approx = lambda x: pytest.approx(x, rel=1e-12, abs=1e-15)  # noqa: E731
    # eq (4): sheave
    assert m[th, wd] == approx(rho * lc * rs * rwd / 6)
    assert m[th, th] == approx(p.sheave_inertia_kg_m2 + rho * rs**2 * (lc + lv) / 3)
    assert m[th, dcn] == approx(rho * lv * rs / 6)
    assert m[th, ds] == approx(rho * lv * rs / 3 - rho * lc * rs * s / 3)
    assert c[th, wd] == approx(-cc * rs * rwd)
    assert c[th, th] == approx((cc + cv) * rs**2)
    assert c[th, ds] == approx((cv - cc * s) * rs)
    assert c[th, dcn] == approx(-cv * rs)
    assert k[th, wd] == approx(-kc * rs * rwd)
    assert k[th, th] == approx((kc + kv) * rs**2)
    assert k[th, ds] == approx((kv - kc * s) * rs)
    assert k[th, dcn] == approx(-kv * rs)
    assert f[th] == approx(rho * g * lc * rs * s / 2 - rho * g * lv * rs / 2)
    # eq (5): carriage (k_ema and c_ema add the EMA link, the rotor at rest)
    assert m[ds, wd] == approx(-rho * lc * rwd * s / 6)
    assert m[ds, ds] == approx(p.carriage_mass_kg + rho * lv / 3 + rho * lc * s * s / 3)
    assert m[ds, dcn] == approx(rho * lv / 6)
    assert c[ds, wd] == approx(cc * rwd * s)
    assert c[ds, ds] == approx(cv + cc * s * s + p.ema_damping_n_s_m)
    assert c[ds, dcn] == approx(-cv)
    assert k[ds, wd] == approx(kc * rwd * s)
    assert k[ds, ds] == approx(kv + kc * s * s + p.ema_stiffness_n_m)
    assert k[ds, dcn] == approx(-kv)
    # -rho g l_v/2 - m_s g and the catenary's rho g l_c/2 (axial s^2/2 + transverse cos^2/2)
    assert f[ds] == approx(-rho * g * lv / 2 - p.carriage_mass_kg * g - rho * g * lc / 2)
    # eq (6): rope end (k_cn and c_cn add the tension link)
    assert m[dcn, dcn] == approx(p.attachment_mass_kg + rho * lv / 3)
    assert m[dcn, wd] == 0.0
    assert c[dcn, dcn] == approx(cv + p.link_damping_n_s_m)
    assert k[dcn, dcn] == approx(kv + p.link_stiffness_n_m)
    assert f[dcn] == approx(-p.attachment_mass_kg * g - rho * g * lv / 2)
    # drum row: inertia and weight of both catenaries (Appendix A, F_hs1 without tau_drum)
    r1, r2 = p.drum_radii_m
    assert m[wd, wd] == approx(p.drum_inertia_kg_m2 + rho * lc * (r1**2 + r2**2) / 3)
    assert f[wd] == approx(rho * g * lc * s * (r1 + r2) / 2)
    assert np.allclose(m, m.T, rtol=0, atol=0) and np.allclose(k, k.T, rtol=0, atol=0)


@pytest.mark.parametrize("name", sorted(PRESETS))
def test_matrices_equal_compiled_mjcf_but_the_dropped_cross_inertia(name):
    """Any N: the ODE's K equals the compiled MJCF's (servo included), its M differs only by
    the drum-to-first-catenary-node inertia rho l_seg r_wd (1 - lambda) / 6 (models/README.md;
    lambda = rope_mass_lumping: the cross term of the element mass)."""
    p = PRESETS[name]
    mj = mujoco.MjModel.from_xml_string(build_xml(p, 1e-4))
    k_mj, m_mj = stiffness_and_mass(mj)
    mo = ode.OdeModel(p)
    joints = [mujoco.mj_id2name(mj, mujoco.mjtObj.mjOBJ_JOINT, j) for j in range(mj.njnt)]
    assert mo.names == joints                        # same coordinates, in qpos order
    m, _, k = mo.matrices((p.vertical_rope_length_m,) * 2, servo=True)
    np.testing.assert_allclose(k, k_mj, rtol=0, atol=1e-9 * np.abs(k_mj).max())
    dropped = m - m_mj
    l_seg = p.catenary_length_m / ode.catenary_segments(p)
    for seg in mo.segments:
        if seg.span == "catenary" and seg.index == 0:
            r_wd = p.drum_radii_m[seg.side]
            for coord, coef in seg.b.items():
                j = mo.index[coord]
                expect = p.rope_linear_density_kg_m * l_seg * r_wd * coef / 6 * \
                    (1 - p.rope_mass_lumping)
                assert dropped[0, j] == pytest.approx(expect, rel=1e-9)
                dropped[0, j] = dropped[j, 0] = 0.0
    # what is left: the MJCF's 1e-9 kg placeholder bodies
    assert np.abs(dropped).max() < 1e-7 * max(1.0, np.abs(m_mj).max() * 1e-9)


@pytest.mark.parametrize("name", sorted(PRESETS))
def test_static_equilibrium(name):
    p = PRESETS[name]
    eq = ode.OdePlant(p).solve_equilibrium()
    assert eq.tension_n.sum() == pytest.approx(p.skip_mass_kg * p.gravity_m_s2, rel=1e-12)
    assert eq.tension_n[0] == pytest.approx(eq.tension_n[1], rel=1e-9)
    mj = MujocoPlant.from_params(p).solve_equilibrium()
    np.testing.assert_allclose(eq.tension_n, mj.tension_n, rtol=1e-9)
    np.testing.assert_allclose(eq.current_a, mj.current_a, rtol=1e-9)
    assert eq.drum_torque_n_m == pytest.approx(mj.drum_torque_n_m, rel=1e-6)


def test_static_equilibrium_with_load_offset(lab):
    """e_k > 0 loads the right rope: (b/2)(F2 - F1) = m_k g e_k + k_g phi, sum = m_k g."""
    p = lab.replace(load_offset_m=0.01)
    plant = ode.OdePlant(p)
    eq = plant.solve_equilibrium()
    weight = p.skip_mass_kg * p.gravity_m_s2
    assert eq.tension_n.sum() == pytest.approx(weight, rel=1e-12)
    assert eq.tension_n[1] > eq.tension_n[0]
    phi = eq.qpos[plant.model.roll]
    moment = p.rope_spacing_m / 2 * (eq.tension_n[1] - eq.tension_n[0])
    assert moment == pytest.approx(weight * p.load_offset_m + p.guide_stiffness_n_m_rad * phi,
                                   rel=1e-9)
    mj = MujocoPlant.from_params(p).solve_equilibrium()
    np.testing.assert_allclose(eq.tension_n, mj.tension_n, rtol=1e-9)


def test_eigenfrequencies_equal_mjcf_modes(lab):
    f_ode = ode.natural_frequencies_hz(lab)
    f_mj = natural_frequencies_hz(lab)
    assert len(f_ode) == len(f_mj) == 8
    np.testing.assert_allclose(f_mj, f_ode, rtol=1e-2)
    assert np.all(np.diff(f_ode) >= 0)


def test_expm_matches_solve_ivp_reference(lab):
    """The exact LTI propagator against Radau (rtol 1e-8) through a hoisting start, a braked
    and a free rotor, and every fault kind switching on and off."""
    p = frictionless(lab).replace(hoist_start_s=0.02, hoist_accel_m_s2=1.0)
    faults = [Fault("right", "efficiency", 0.3, 0.05, 0.2), Fault("right", "resistance", 0.01,
              0.05, 0.2), Fault("left", "transmission", 0.4, 0.08, 0.16),
              Fault("left", "stuck", 0.0, 0.1, 0.14)]
    for make in (lambda: pid(p), NoControl):
        fast = run(p, make(), faults, 0.25, 0, plant="ode", method="expm")
        ref = run(p, make(), faults, 0.25, 0, plant="ode", method="Radau")
        assert fast.meta["ode_method"] == "expm" and ref.meta["ode_method"] == "Radau"
        moved = np.ptp(ref.tension_n[:, 0])
        assert moved > 1e-3                              # the case is not trivially at rest
        np.testing.assert_allclose(fast.tension_n, ref.tension_n, rtol=0, atol=2e-5)
        np.testing.assert_allclose(fast.ema_force_n, ref.ema_force_n, rtol=0, atol=1e-4)
        np.testing.assert_allclose(fast.motor_speed_rad_s, ref.motor_speed_rad_s, rtol=1e-6,
                                   atol=1e-6)


def test_transmission_fault_keeps_ema_force_continuous(lab):
    """The nut is re-based at the switch: the EMA's spring force does not jump (its damping
    force follows the new nut speed), and from then on the screw moves the nut by
    f_af3 z_bc z_gb per motor radian."""
    p = frictionless(lab)
    plant = ode.OdePlant(p)
    plant.reset(plant.solve_equilibrium(), hold_current=True)
    plant.set_currents(np.array([2e-3, 3e-3]))
    for _ in range(50):
        plant.advance()
    rotor = plant.model.rotor[1]
    assert abs(plant.x[rotor]) > 1e-3                  # the rotor has turned
    before = plant.measure().ema_force_n.copy()
    plant.set_transmission(np.array([1.0, 0.6]))
    after = plant.measure().ema_force_n.copy()
    speed = plant.x[plant.n + rotor]
    assert abs(speed) > 1e-3
    nut_rate_change = np.array([0.0, p.ema_damping_n_s_m * (0.6 - 1) * p.transmission_m_rad])
    np.testing.assert_allclose(after - before, nut_rate_change * speed, rtol=1e-6, atol=1e-11)
    plant.x[rotor] += 1e-3
    moved = plant.measure().ema_force_n[1] - after[1]
    assert moved == pytest.approx(p.ema_stiffness_n_m * 0.6 * p.transmission_m_rad * 1e-3,
                                  rel=1e-9)


@pytest.mark.skipif(not HAS_DRIVETRAIN_FRICTION, reason="no drivetrain friction parameter")
def test_drivetrain_friction_is_coulomb(lab):
    """Below breakaway the rotor stays put (within the tanh regularization); above it slips.
    LSODA, the fast nonlinear path, agrees with the Radau reference."""
    p = lab.replace(hoist_distance_m=0.0, drivetrain_friction_n_m=0.05)
    kt = p.torque_constant_n_m_a
    eps = ode.FRICTION_SMOOTHING * p.hoist_speed_m_s / p.transmission_m_rad
    below = simulate(p, CurrentStep(0.5 * 0.05 / kt), faults=[], duration_s=0.3, plant="ode")
    assert below.meta["ode_method"] == "LSODA"
    assert np.abs(below.motor_speed_rad_s[:, 0]).max() < eps * math.atanh(0.6)
    above = simulate(p, CurrentStep(2.0 * 0.05 / kt), faults=[], duration_s=0.3, plant="ode")
    assert np.abs(above.motor_speed_rad_s[:, 0]).max() > 100 * eps
    fast = run(p, pid(p), [], 0.3, plant="ode", method="LSODA")
    ref = run(p, pid(p), [], 0.3, plant="ode", method="Radau")
    np.testing.assert_allclose(fast.tension_n, ref.tension_n, rtol=0, atol=1e-4)
    with pytest.raises(Exception, match="expm needs a linear plant"):
        ode.OdePlant(p, method="expm")


@pytest.mark.skipif(not HAS_DRIVETRAIN_FRICTION, reason="no drivetrain friction parameter")
def test_friction_regularization_holds_at_breakaway(lab):
    """Where a friction closed loop sits, torque hovering at breakaway, the tanh law creeps at
    v_eps atanh(torque/F). Against the MJCF at dt/40 (a time-stepping Coulomb law, converged)
    the ODE's stick-slip trace of validate case f must agree: ~0.5 % with the rotor's v_eps =
    F / (ROTOR_FRICTION_RATE J_hs) and its speed atol below v_eps/10, 5 % with the former
    v_eps (1e-5 of the cruise speed at the nut: the rotor crept on after each slip)."""
    from twin.studies.validate import STICK_SLIP_HZ, STICK_SLIP_OVERDRIVE, STICK_SLIP_S, SineCurrent

    p = lab.replace(rope_segments=1, hoist_distance_m=0.0)
    amp = STICK_SLIP_OVERDRIVE * p.drivetrain_friction_n_m / p.torque_constant_n_m_a
    od = simulate(p, SineCurrent(amp, STICK_SLIP_HZ), duration_s=STICK_SLIP_S, plant="ode")
    fine = simulate(p.replace(timestep_s=p.control_period_s / 40),
                    SineCurrent(amp, STICK_SLIP_HZ), duration_s=STICK_SLIP_S)
    assert np.ptp(tension_diff(fine)) > 0.1                       # it stuck and slipped
    assert nrmse(tension_diff(od), tension_diff(fine)) < 0.015


@pytest.mark.parametrize("controller", ["none", "pid"])
def test_ode_run_agrees_with_mujoco_twin(lab, controller):
    """12 s lab runs from the same seed on both plants (frictionless drivetrain, pinned
    gains): closed-loop rms within 10 % and the traces within 1 % of their range."""
    p = frictionless(lab)
    make = NoControl if controller == "none" else (lambda: pid(p))
    mj = simulate(p, make(), faults=[], duration_s=12.0, seed=3)
    od = simulate(p, make(), faults=[], duration_s=12.0, seed=3, plant="ode")
    assert od.samples_done == mj.samples_done == 12000
    assert od.frame_qpos.shape[1] == ode.OdeModel(p).n == mj.frame_qpos.shape[1]
    rms_mj, rms_od = mj.metrics()["rms_n"], od.metrics()["rms_n"]
    assert rms_od == pytest.approx(rms_mj, rel=0.10)
    assert nrmse(tension_diff(mj), tension_diff(od)) < 0.01
    np.testing.assert_allclose(od.drum_angle_rad, mj.drum_angle_rad, rtol=0,
                               atol=1e-3 * np.ptp(mj.drum_angle_rad))
    np.testing.assert_allclose(od.static_tension_n, mj.static_tension_n, rtol=1e-9)


@pytest.mark.parametrize("override", [{"link_damping_n_s_m": 1000.0},
                                      {"rope_damping_time_s": 1e-2}])
def test_raised_damping_between_trees_agrees_with_ode(lab, override):
    """Damping raised where an element joins two of MuJoCo's kinematic trees (the load-cell
    links; the drum-end catenary segments), 1 s with brakes on while the hoist starts: the
    automatic step (ACCURACY_CROSS_DAMPING) keeps the load cells within 1.5 % of the ODE's
    tension range and the carriages within 1.5 % of theirs, as at the preset (0.8 %, 0.7 %).
    At the preset's 0.1 ms step the link case read 10.5 % and 8.6 %."""
    p = lab.replace(tension_noise_n=0.0, **override)
    mj = simulate(p, NoControl(), duration_s=1.0)
    od = simulate(p, NoControl(), duration_s=1.0, plant="ode")
    assert mj.meta["timestep_s"] < lab.control_period_s / 10       # the rule shortened it
    for field in ("tension_n", "carriage_m"):
        x, y = getattr(mj, field), getattr(od, field)
        assert np.abs(x - y).max() < 0.015 * np.ptp(y, axis=0).max(), field


@pytest.mark.slow
@pytest.mark.skipif(not HAS_DRIVETRAIN_FRICTION, reason="no drivetrain friction parameter")
@pytest.mark.parametrize("controller", ["pid", "afsmc"])
def test_tuned_controllers_agree_with_ode_with_friction(lab, controller):
    """The stored gains on the lab preset as it is (drivetrain friction on), condition 1, one
    seed: rms within 5 % and the tension-difference traces within 10 % of their range on the
    two plants (measured: PID 0.8 % and 3.0 %, AFSMC 1.2 % and 5.1 %; AFODST is compared over
    seeds below). These loops stay close to the ODE run by run with friction; the residual is
    MuJoCo's step error at the stick-slip transitions."""
    mj = simulate(lab, make_controller(controller, lab), faults=[], duration_s=12.0, seed=3)
    od = simulate(lab, make_controller(controller, lab), duration_s=12.0, seed=3, plant="ode")
    assert od.metrics()["rms_n"] == pytest.approx(mj.metrics()["rms_n"], rel=0.05)
    assert nrmse(tension_diff(mj), tension_diff(od)) < 0.10


def _afodst_condition_2_rms(job: tuple[str, int]) -> float:
    plant, seed = job
    p = PRESETS["lab"]
    r = simulate(p, "afodst", faults=condition_faults(2, 12.0), seed=seed, plant=plant)
    return r.metrics()["rms_n"]


@pytest.mark.slow
@pytest.mark.skipif(not HAS_DRIVETRAIN_FRICTION, reason="no drivetrain friction parameter")
def test_afodst_closed_loop_with_friction_agrees_with_ode():
    """Issue 4's criterion: AFODST with its stored gains on condition 2, lab preset as it is
    (drivetrain friction on), the MuJoCo twin at its default step against the ODE plant: the
    mean rms over seeds 0-7 within 3 % (issue 4 asked for 10 %). Measured with the
    tension-only rope elements: ODE / MJCF over these seeds 1.003 at the default 0.1 ms
    (with the share-weighted compensation before issue 13: 1.004, and 1.008 at 0.2 ms, 1.000
    at 0.05 ms; before the tension-only ropes 1.064, 1.112, 1.035: docs/validation.md).
    ~12 s per ODE run: the 16 runs go to two worker processes."""
    jobs = [(plant, s) for plant in ("mujoco", "ode") for s in range(8)]
    with ProcessPoolExecutor(2) as ex:
        rms = np.array(list(ex.map(_afodst_condition_2_rms, jobs)))
    mj, od = rms[:8], rms[8:]
    assert od.mean() == pytest.approx(mj.mean(), rel=0.03)


def test_same_seed_same_run_other_seed_other_winding(lab):
    p = frictionless(lab).replace(hoist_start_s=0.05, hoist_accel_m_s2=2.0,
                                  winding_noise_m=5e-5)
    a = simulate(p, NoControl(), faults=[], duration_s=0.6, seed=7, plant="ode")
    b = simulate(p, NoControl(), faults=[], duration_s=0.6, seed=7, plant="ode")
    c = simulate(p, NoControl(), faults=[], duration_s=0.6, seed=8, plant="ode")
    np.testing.assert_array_equal(a.tension_n, b.tension_n)
    assert np.abs(a.tension_n - c.tension_n).max() > 1e-4


def test_cli_run_plant_ode(tmp_path, capsys):
    out = tmp_path / "run.json"
    assert main(["run", "--plant", "ode", "--controller", "none", "--duration", "0.5",
                 "--json", str(out)]) == 0
    summary = json.loads(out.read_text())
    assert summary["plant"] == "ode" and summary["samples"] == 500
    weight = PRESETS["lab"].skip_mass_kg * PRESETS["lab"].gravity_m_s2
    assert sum(summary["static_tension_n"]) == pytest.approx(weight, rel=1e-12)


@pytest.mark.parametrize("friction_n", [2.0, 35.0])
def test_guide_coulomb_friction_at_breakaway_agrees_with_ode(lab, friction_n):
    """Coulomb friction on the skip's guides (below and near its weight share of what the
    hoist start adds), brakes on, 1.5 s from rest through the hoisting start: the load cells
    within 1 % of the ODE's tension range (measured 0.54 % and 0.16 %). With MuJoCo's default
    soft friction constraint the skip crept at breakaway: 7.0 % and 56 %."""
    p = lab.replace(tension_noise_n=0.0, guide_friction_n=friction_n)
    mj = simulate(p, NoControl(), duration_s=1.5)
    od = simulate(p, NoControl(), duration_s=1.5, plant="ode")
    assert np.abs(mj.tension_n - od.tension_n).max() < 0.01 * np.ptp(od.tension_n, axis=0).max()


@pytest.mark.parametrize("brake", [1.0, 10.0])
def test_a_weak_brake_keeps_the_drivetrain_friction_in_both_plants(lab, brake):
    """Brake damping at the low end of its range: the brake no longer holds the rotors within
    the friction law's resolution, so the ODE keeps the braked rotors' Coulomb friction, as
    the MJCF does (brakes on, no control, 1 s): the carriages within 2 % of their range
    (measured 1.06 % and 0.95 %; 40 % and 3.9 % with the friction left out)."""
    p = lab.replace(tension_noise_n=0.0, brake_damping_n_m_s_rad=brake)
    assert not ode.OdePlant(p).brake_holds and ode.OdePlant(lab).brake_holds
    mj = simulate(p, NoControl(), duration_s=1.0)
    od = simulate(p, NoControl(), duration_s=1.0, plant="ode")
    assert np.abs(mj.carriage_m - od.carriage_m).max() < 0.02 * np.ptp(od.carriage_m, axis=0).max()
