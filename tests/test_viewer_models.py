"""Exported models behave in MuJoCo's own viewer (issue 15): ``simulate`` shows the default
state (``mj_makeData``: qpos0, zero controls), so every exported model must be at rest there
with zero user input; the ropes are drawn without changing the physics; the inputs only the
twin's schedules drive are in an actuator group the viewers hide by default."""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
import pytest

from twin.io.cli import main
from twin.plant import export
from twin.plant.mujoco_plant import MujocoPlant
from twin.plant.params import PRESETS

MODELS = Path(__file__).resolve().parent.parent / "models"


def _exported(tmp_path: Path) -> list[Path]:
    """models/ (checked equal to the code by test_models_dir) and fresh exports through the
    command line: other rope segments, and a scenario with a load offset (the skip rolls)."""
    deep = tmp_path / "deep_shaft_4_segments.xml"
    offset = tmp_path / "lab_load_offset.xml"
    assert main(["export-mjcf", "--preset", "deep-shaft", "--segments", "4", "-o", str(deep),
                 "-q"]) == 0
    assert main(["export-mjcf", "--scenario", str(MODELS.parent / "scenarios" /
                                                  "lab_condition4_stuck.toml"),
                 "-o", str(offset), "-q"]) == 0
    return [*sorted(MODELS.glob("*.xml")), deep, offset]


def test_every_exported_model_is_at_rest_in_its_default_state(tmp_path):
    for path in _exported(tmp_path):
        m = mujoco.MjModel.from_xml_path(str(path))
        d = mujoco.MjData(m)                       # what simulate shows on load and on Reset
        assert not d.ctrl.any() and not d.act.any()
        mujoco.mj_forward(m, d)
        assert np.abs(d.qacc).max() < 1e-8, path.name
        steps = int(round(10.0 / m.opt.timestep))
        mujoco.mj_step(m, d, nstep=steps)          # 10 s, zero user input
        assert all(w.number == 0 for w in d.warning), path.name
        assert np.abs(d.qvel).max() < 1e-9, path.name
        assert np.abs(d.qpos - m.qpos0).max() < 1e-9, path.name
        # keyframe 'static' is the same state, for code that loads keyframe 0
        assert m.nkey == 1 and np.array_equal(m.key_qpos[0], m.qpos0)
        assert not m.key_ctrl.any() and not m.key_act.any()


@pytest.mark.parametrize("name", sorted(PRESETS))
def test_export_has_the_twins_physics(name):
    """From the same kicked state, the exported model and the twin's own run-time model
    (rotors held by their current as a control, not a bias; no display ropes) move alike."""
    p = PRESETS[name]
    plant = MujocoPlant.from_params(p)
    eq = plant.solve_equilibrium()
    m_exp = mujoco.MjModel.from_xml_string(plant.standalone_xml(eq))
    d_exp = mujoco.MjData(m_exp)
    plant.reset(eq, hold_current=True)
    m, d = plant.model, plant.data
    kick = np.zeros(m.nv)
    kick[plant.rotor_dof] = (30.0, -20.0)           # rad/s: both EMAs slip
    kick[m.jnt_dofadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, "skip_slide")]] = 0.01
    d.qvel[:] = kick
    d_exp.qvel[:] = kick
    np.testing.assert_array_equal(d.qpos, d_exp.qpos)
    steps = int(round(0.3 / plant.dt))
    mujoco.mj_step(m, d, nstep=steps)
    mujoco.mj_step(m_exp, d_exp, nstep=steps)
    scale = np.abs(d.qvel).max()
    assert scale > 1e-3                             # it did move
    np.testing.assert_allclose(d_exp.qvel, d.qvel, rtol=0, atol=1e-9 * scale)
    np.testing.assert_allclose(d_exp.qpos, d.qpos, rtol=0, atol=1e-12)


def test_schedule_inputs_are_grouped_out_of_sight_and_ropes_are_drawn():
    m = mujoco.MjModel.from_xml_path(str(MODELS / "blair_hoist_lab.xml"))
    shown = mujoco.MjvOption().actuatorgroup            # the viewers' default
    names = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_ACTUATOR, i) for i in range(m.nu)]
    visible = {n for n, g in zip(names, m.actuator_group, strict=True) if shown[g]}
    assert visible == {"left_ema_motor", "right_ema_motor"}
    assert set(names) - visible == set(export.schedule_actuators(m))
    # the EMA control is the current about the holding current, within +/- i_max in all
    i_max = PRESETS["lab"].current_limit_a
    for side in ("left", "right"):
        a = names.index(f"{side}_ema_motor")
        hold = m.actuator_biasprm[a, 0]
        assert hold != 0
        np.testing.assert_allclose(m.actuator_ctrlrange[a] + hold, [-i_max, i_max])
        t = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_TENDON, f"{side}_rope_display")
        assert m.tendon_group[t] in (0, 1, 2)           # drawn by default
        assert m.tendon_stiffness[t] == m.tendon_damping[t] == m.tendon_armature[t] == 0
        assert not m.tendon_limited[t] and m.tendon_frictionloss[t] == 0
        d = mujoco.MjData(m)
        mujoco.mj_forward(m, d)
        # over the sheave and down to the skip: longer than the vertical rope
        assert d.ten_length[t] > PRESETS["lab"].vertical_rope_length_m
