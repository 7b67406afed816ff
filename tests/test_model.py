"""The compiled MJCF against the parameter set and against the paper's eqs (4)-(6)."""

import math

import mujoco
import numpy as np
import pytest

from twin.plant.mjcf import BuildOptions, build_xml
from twin.plant.mujoco_plant import MujocoPlant, choose_timestep, stiffness_and_mass
from twin.plant.params import PRESETS


def _ids(m, kind, *names):
    return [mujoco.mj_name2id(m, kind, n) for n in names]


@pytest.mark.parametrize("name", sorted(PRESETS))
def test_compiles_and_steps_one_second_without_warning(name):
    p = PRESETS[name]
    plant = MujocoPlant.from_params(p)
    plant.reset(plant.solve_equilibrium(), hold_current=True)
    m, d = plant.model, plant.data
    rng = np.random.default_rng(1)
    steps = int(round(p.control_period_s / plant.dt))
    for _ in range(1000):                      # 1 s of bounded random currents, ZOH 1 kHz
        plant.set_currents(rng.uniform(-1, 1, 2) * 0.05 * p.current_limit_a)
        mujoco.mj_step(m, d, nstep=steps)
    assert all(w.number == 0 for w in d.warning), [w.number for w in d.warning]
    assert np.all(np.isfinite(d.qpos))


@pytest.mark.parametrize("name", sorted(PRESETS))
def test_compiled_model_agrees_with_parameters(name):
    p = PRESETS[name]
    plant = MujocoPlant.from_params(p)
    m = plant.model
    B, J, T, A = (mujoco.mjtObj.mjOBJ_BODY, mujoco.mjtObj.mjOBJ_JOINT,
                  mujoco.mjtObj.mjOBJ_TENDON, mujoco.mjtObj.mjOBJ_ACTUATOR)
    skip, carr, shv, rot = _ids(m, B, "skip", "left_carriage", "left_sheave", "left_rotor")
    assert m.body_mass[skip] == pytest.approx(p.skip_mass_kg, rel=1e-12)
    assert m.body_inertia[skip][1] == pytest.approx(p.skip_inertia_kg_m2, rel=1e-12)
    assert m.body_mass[carr] + m.body_mass[shv] == pytest.approx(p.carriage_mass_kg, rel=1e-12)
    assert m.body_inertia[shv][0] == pytest.approx(p.sheave_inertia_kg_m2, rel=1e-12)
    assert m.body_inertia[rot][2] == pytest.approx(p.motor_inertia_kg_m2, rel=1e-12)
    end, roll = _ids(m, J, "left_rope_end_slide", "skip_roll")
    assert m.dof_armature[m.jnt_dofadr[end]] == pytest.approx(p.attachment_mass_kg)
    assert m.jnt_stiffness[roll] == pytest.approx(p.guide_stiffness_n_m_rad)
    (ema,) = _ids(m, T, "right_ema_link")
    assert m.tendon_stiffness[ema] == pytest.approx(p.ema_stiffness_n_m)
    # rope segments and links: tension-only elements, bias [-k o, -k, -c], clamped at 0
    link, vseg = _ids(m, A, "left_tension_link_force", "left_vertical_segment0_force")
    assert m.actuator_biasprm[link, :3] == pytest.approx(
        [0.0, -p.link_stiffness_n_m, -p.link_damping_n_s_m])
    l_seg = p.vertical_rope_length_m / p.rope_segments
    assert m.actuator_biasprm[vseg, 1] == pytest.approx(-p.rope_ea_n / l_seg)
    assert m.actuator_biasprm[vseg, 2] == pytest.approx(-p.rope_damping_time_s * p.rope_ea_n /
                                                        l_seg)
    assert m.actuator_forcelimited[vseg] and m.actuator_forcerange[vseg, 0] == 0.0
    assert m.actuator_gear[vseg, 0] == -1.0
    (motor,) = _ids(m, A, "left_ema_motor")
    assert m.actuator_gear[motor, 0] == pytest.approx(1.5 * p.motor_pole_pairs * p.motor_flux_wb)
    assert m.actuator_ctrlrange[motor, 1] == pytest.approx(p.current_limit_a)
    assert m.actuator_dynprm[motor, 0] == pytest.approx(p.current_loop_time_s)
    assert m.opt.timestep == pytest.approx(choose_timestep(p))
    assert m.opt.gravity[2] == pytest.approx(-p.gravity_m_s2)
    # total rope mass of one side's vertical span: rigid translation of all its nodes
    k, mass = stiffness_and_mass(m)
    assert np.all(np.linalg.eigvalsh(mass) > 0)


def test_n1_mass_and_stiffness_reproduce_paper_eqs_4_to_6(lab):
    """With one segment the MJCF is SPEC Sec. 2: the inertia and stiffness coefficients of the
    sheave, carriage and rope-end equations are those printed in the paper's eqs (4)-(6)."""
    p = lab
    m = mujoco.MjModel.from_xml_string(build_xml(p, 1e-4))
    k, mass = stiffness_and_mass(m)
    idx = {mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, m.dof_jntid[i]): i
           for i in range(m.nv)}
    th, ds, dcn, wd = (idx["left_sheave_hinge"], idx["left_carriage_slide"],
                       idx["left_rope_end_slide"], idx["drum_hinge"])
    rho, rs, lc, lv, s = (p.rope_linear_density_kg_m, p.sheave_radius_m, p.catenary_length_m,
                          p.vertical_rope_length_m, p.sin_qx)
    rwd = p.drum_radius_m
    kc, kv = p.rope_ea_n / lc, p.rope_ea_n / lv
    # eq (4): sheave
    assert mass[th, th] == pytest.approx(p.sheave_inertia_kg_m2 + rho * rs**2 * (lc + lv) / 3)
    assert mass[th, dcn] == pytest.approx(rho * lv * rs / 6)
    assert mass[th, ds] == pytest.approx(rho * lv * rs / 3 - rho * lc * rs * s / 3)
    assert k[th, th] == pytest.approx((kc + kv) * rs**2)
    assert k[th, ds] == pytest.approx((kv - kc * s) * rs)
    assert k[th, dcn] == pytest.approx(-kv * rs)
    assert k[th, wd] == pytest.approx(-kc * rs * rwd)
    # eq (5): carriage (k_ema adds the EMA link with the rotor at rest)
    assert mass[ds, ds] == pytest.approx(p.carriage_mass_kg + rho * lv / 3 + rho * lc * s * s / 3)
    assert mass[ds, dcn] == pytest.approx(rho * lv / 6)
    assert k[ds, ds] == pytest.approx(kv + kc * s * s + p.ema_stiffness_n_m)
    assert k[ds, dcn] == pytest.approx(-kv)
    assert k[ds, wd] == pytest.approx(kc * rwd * s)
    # eq (6): rope end (k_cn adds the tension link)
    assert mass[dcn, dcn] == pytest.approx(p.attachment_mass_kg + rho * lv / 3)
    assert k[dcn, dcn] == pytest.approx(kv + p.link_stiffness_n_m)
    # the drum-sheave cross inertia is the one term the tree layout drops (module doc)
    assert mass[wd, th] == 0.0


def test_tendon_armature_needs_one_tree():
    """Why each side is one kinematic chain: MuJoCo adds tendon armature only between DOFs
    of one tree. If this ever changes, the chain layout may be relaxed."""
    xml = """<mujoco><option gravity="0 0 0"/><worldbody>
      <body><joint name="a" type="slide"/><inertial pos="0 0 0" mass="1" diaginertia="1 1 1"/>
        <body><joint name="b" type="slide"/><inertial pos="0 0 0" mass="1" diaginertia="1 1 1"/>
      </body></body>
      <body><joint name="c" type="slide"/><inertial pos="0 0 0" mass="1" diaginertia="1 1 1"/>
      </body></worldbody>
      <tendon><fixed armature="1"><joint joint="a" coef="1"/><joint joint="b" coef="1"/>
      <joint joint="c" coef="1"/></fixed></tendon></mujoco>"""
    m = mujoco.MjModel.from_xml_string(xml)
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    mass = np.zeros((3, 3))
    mujoco.mj_fullM(m, d, mass)
    assert mass[0, 1] == pytest.approx(2.0)      # same tree: body b (1 kg) + armature
    assert mass[0, 2] == 0.0 and mass[1, 2] == 0.0   # across trees: dropped


def test_timestep_choice_and_refusal(lab):
    from twin.errors import BadInput
    from twin.plant.mujoco_plant import (
        ACCURACY_OMEGA_DT,
        STABILITY_OMEGA_DT,
        highest_frequency_rad_s,
    )

    w = highest_frequency_rad_s(lab)
    dt = choose_timestep(lab)
    assert w * dt <= ACCURACY_OMEGA_DT + 1e-12
    n = round(lab.control_period_s / dt)
    assert n == 1 or w * lab.control_period_s / (n - 1) > ACCURACY_OMEGA_DT  # largest T_s/n
    assert lab.control_period_s / dt == pytest.approx(round(lab.control_period_s / dt))
    # independent estimate of the stiffest mode: the attachment mass between rope and link
    l_min = lab.vertical_rope_length_m - lab.hoist_distance_m
    w_attach = math.sqrt((lab.rope_ea_n / l_min + lab.link_stiffness_n_m) /
                         lab.attachment_mass_kg)
    assert w == pytest.approx(w_attach, rel=0.1)
    bad = lab.replace(timestep_s=1e-3)
    assert w * 1e-3 >= STABILITY_OMEGA_DT
    with pytest.raises(BadInput, match="timestep_s.*unstable"):
        choose_timestep(bad)
    assert choose_timestep(lab.replace(timestep_s=2.5e-4)) == 2.5e-4


def test_modes_match_generalized_eigenproblem(lab):
    """transitionFD linearization (drum held, brakes on) against eigh(K, M) of the same model."""
    import scipy.linalg

    from twin.plant.modes import natural_frequencies_hz

    f = natural_frequencies_hz(lab)
    m = mujoco.MjModel.from_xml_string(build_xml(lab, 1e-4, BuildOptions(True, True)))
    k, mass = stiffness_and_mass(m)
    f_ref = np.sqrt(scipy.linalg.eigh(k, mass, eigvals_only=True)) / (2 * np.pi)
    assert len(f) == len(f_ref)
    np.testing.assert_allclose(f[:6], f_ref[:6], rtol=1e-2)
