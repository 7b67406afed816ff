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


def _two_body_link(c, same_tree, h=1e-4):
    """A 3.6 kg mass hanging from a 1e6 N/m, c N s/m tendon link under a stiff servo-driven
    100 kg body that accelerates upwards at 0.1 m/s^2 (MuJoCo's implicitfast): the link's
    spring force minus m (g + a) once the start-up transient has died out."""
    k, mass, a = 1e6, 3.6, 0.1
    geom = 'type="sphere" size=".01" contype="0" conaffinity="0"'
    drive = f'<joint name="drv" type="slide" axis="0 0 1"/><geom {geom} mass="100"/>'
    hang = f'<joint name="skip" type="slide" axis="0 0 1"/><geom {geom} mass="{mass}"/>'
    if same_tree:        # the hanging body a child of the driven one: one kinematic tree
        bodies = f'<body>{drive}<body>{hang}</body></body>'
        link = '<joint joint="skip" coef="-1"/>'
    else:
        bodies = f'<body>{drive}</body><body>{hang}</body>'
        link = '<joint joint="drv" coef="1"/><joint joint="skip" coef="-1"/>'
    m = mujoco.MjModel.from_xml_string(
        f'<mujoco><option timestep="{h}" integrator="implicitfast"/><worldbody>{bodies}'
        f'</worldbody><tendon><fixed name="link" stiffness="{k}" damping="{c}" '
        f'springlength="0">{link}</fixed></tendon><actuator><general joint="drv" '
        'gainprm="1e7" biastype="affine" biasprm="0 -1e7 -1e5"/></actuator></mujoco>')
    d = mujoco.MjData(m)
    g = -m.opt.gravity[2]
    d.qpos[:] = [0.0, -mass * g / k]
    for _ in range(20000):                  # 2 s; the link's transient decays in ~10 ms
        d.ctrl[0] = 0.5 * a * d.time ** 2 + 1e-2 * a * d.time     # angle + (kv/kp) speed
        mujoco.mj_step(m, d)
    mujoco.mj_forward(m, d)
    return k * d.ten_length[0] - mass * (g + a), c * a * h


@pytest.mark.parametrize("c", [1e3, 1e4])
def test_mujoco_drops_the_damping_between_kinematic_trees(c):
    """What twin.plant.mujoco_plant.ACCURACY_CROSS_DAMPING bounds: MuJoCo's implicit step keeps
    the damping matrix only where the mass matrix has entries (its documentation, Computation >
    Integrators), so a damped element between two trees is implicit on each end alone: in
    steady acceleration a its spring carries c a h more than the hanging body needs. In one
    tree it carries exactly what it needs. (If MuJoCo changes this, the step rule can go.)"""
    excess, cah = _two_body_link(c, same_tree=False)
    assert excess == pytest.approx(cah, rel=1e-3)
    excess, _ = _two_body_link(c, same_tree=True)
    assert abs(excess) < 1e-6 * cah


def test_timestep_bounds_the_damping_between_trees(lab):
    """The default step keeps h max|v^T E v| / v^T M v <= ACCURACY_CROSS_DAMPING, E the damping
    couplings between trees that MuJoCo's step drops; no preset is affected, a raised
    load-cell damping shortens the step to the largest T_s/n that meets it."""
    import scipy.linalg

    from twin.plant.mujoco_plant import (
        ACCURACY_CROSS_DAMPING,
        ACCURACY_OMEGA_DT,
        step_limits,
        steps_for,
    )

    for p in PRESETS.values():
        w, rate = step_limits(p)
        assert rate * choose_timestep(p) < ACCURACY_CROSS_DAMPING
        assert choose_timestep(p) == p.control_period_s / steps_for(w, p.control_period_s)
    raised = lab.replace(link_damping_n_s_m=1000.0)
    w, rate = step_limits(raised)
    # independent: the two load-cell links alone, between the rope ends (the attachment and
    # the consistent mass rho l / 3 of the one vertical segment's end, at the shortest rope)
    # and the skip's slide and roll; their cross-tree couplings -c J_end J_skip
    assert lab.rope_segments == 1
    l_min = lab.vertical_rope_length_m - lab.hoist_distance_m
    m_end = lab.attachment_mass_kg + lab.rope_linear_density_kg_m * l_min / 3
    mass = np.diag([m_end, m_end, lab.skip_mass_kg, lab.skip_inertia_kg_m2])
    dropped = np.zeros((4, 4))
    for end, arm in ((0, lab.rope_spacing_m / 2), (1, -lab.rope_spacing_m / 2)):
        skip = np.array([0.0, 0.0, -1.0, arm])
        dropped[end, :] += raised.link_damping_n_s_m * skip
        dropped[:, end] += raised.link_damping_n_s_m * skip
    expected = np.abs(scipy.linalg.eigh(dropped, mass, eigvals_only=True)).max()
    assert rate == pytest.approx(expected, rel=1e-6)
    dt = choose_timestep(raised)
    n = round(lab.control_period_s / dt)
    assert rate * dt <= ACCURACY_CROSS_DAMPING + 1e-12 < rate * lab.control_period_s / (n - 1)
    assert w * dt < ACCURACY_OMEGA_DT
    assert choose_timestep(raised.replace(timestep_s=1e-4)) == 1e-4     # a user's step stands


def test_damping_between_trees_beyond_the_step_budget_is_refused(lab, tmp_path, capsys):
    """A damping between trees that would need more than MAX_STEPS_PER_SAMPLE physics steps a
    sample is bad input naming the field, from the API and the CLI (exit 2, one line); the ODE
    plant runs it, and so does the MuJoCo twin at a step the user sets."""
    import twin
    from twin.errors import BadInput
    from twin.io.cli import main

    heavy = lab.replace(link_damping_n_s_m=1e5)
    with pytest.raises(BadInput, match="link_damping_n_s_m.*kinematic trees"):
        twin.simulate(heavy, "none", duration_s=0.01)
    assert twin.simulate(heavy, "none", duration_s=0.01, plant="ode").samples_done == 10
    assert twin.simulate(heavy.replace(timestep_s=1e-5), "none", duration_s=0.01).samples_done == 10
    scenario = tmp_path / "heavy.toml"
    scenario.write_text('preset = "lab"\ncontroller = "none"\nduration = 0.01\n'
                        '[plant_overrides]\nlink_damping_n_s_m = 1e5\n')
    capsys.readouterr()
    assert main(["run", "--scenario", str(scenario), "-q"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "plant_overrides.link_damping_n_s_m" in err[0], err
