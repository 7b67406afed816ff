"""Carriage end stops (``carriage_stroke_m`` > 0): a dead-band buffer at d_s = +-stroke in both
plants. Free stops change nothing (bitwise); an engaged stop pushes back with
``end_stop_stiffness_n_m`` times the excess in both plants; the MJCF and the ODE agree on a
carriage driven onto its stops; a stroke the carriages already exceed at rest is refused."""

import mujoco
import numpy as np
import pytest

import twin
from twin.errors import BadInput
from twin.io.cli import main
from twin.plant.mjcf import BuildOptions, build_xml
from twin.plant.mujoco_plant import MujocoPlant, highest_frequency_rad_s
from twin.plant.ode_plant import OdeModel, OdePlant
from twin.studies.validate import nrmse

STROKE = 2e-4        # m: twice the lab carriages' largest travel under every controller
PUSH_A = 0.2         # A: ~2.4 kN at the screw, past the 0.1 N m drivetrain friction


def test_the_stop_law_in_both_plants(lab):
    """-k (d_s - stroke) beyond the upper stop, -k (d_s + stroke) beyond the lower, zero
    between: the MJCF's spring forces with and without stops differ by exactly this at the
    carriage, and the ODE's stop elements give the same generalized force."""
    p = lab.replace(carriage_stroke_m=STROKE)
    k = p.end_stop_stiffness_n_m
    models = [mujoco.MjModel.from_xml_string(build_xml(q, 1e-4)) for q in (p, lab)]
    data = [mujoco.MjData(m) for m in models]
    ode = OdeModel(p)
    for side in ("left", "right"):
        j = models[0].joint(f"{side}_carriage_slide")
        dof = j.dofadr[0]
        for ds, expected in ((STROKE + 1e-3, -k * 1e-3), (-STROKE - 2e-3, k * 2e-3),
                             (0.9 * STROKE, 0.0), (-0.9 * STROKE, 0.0)):
            spring = []
            for m, d in zip(models, data, strict=True):
                d.qpos[:] = 0.0
                d.qpos[j.qposadr[0]] = ds
                mujoco.mj_forward(m, d)
                spring.append(d.qfrc_spring.copy())
            diff = spring[0] - spring[1]
            assert diff[dof] == pytest.approx(expected, rel=1e-12, abs=1e-9)
            assert np.count_nonzero(np.delete(diff, dof)) == 0
            x = np.zeros(2 * ode.n)
            x[ode.index[f"{side}_carriage_slide"]] = ds
            f = ode.element_forces(x, [p.vertical_rope_length_m] * 2)[ode.rope_elements:]
            generalized = -ode.elements[ode.rope_elements:].T @ np.maximum(f, 0.0)
            assert generalized[ode.index[f"{side}_carriage_slide"]] == pytest.approx(
                expected, rel=1e-12, abs=1e-9)


def test_free_stops_change_nothing(lab):
    """A stroke the run never reaches leaves every array bitwise as without stops."""
    far = lab.replace(carriage_stroke_m=0.05)
    for plant, seconds in (("mujoco", 3.0), ("ode", 0.5)):
        a = twin.simulate(lab, "afodst", duration_s=seconds, plant=plant)
        b = twin.simulate(far, "afodst", duration_s=seconds, plant=plant)
        for name in ("tension_n", "carriage_m", "current_a", "motor_speed_rad_s"):
            assert np.array_equal(getattr(a, name), getattr(b, name)), (plant, name)
        assert a.metrics() == b.metrics()


def _pushed(p, plant: str, seconds: float = 0.2):
    sim = twin.Simulation(p, None, duration_s=seconds, plant=plant)
    sim.reset()
    while not sim.done:
        sim.step(np.array([PUSH_A, -PUSH_A]))
    return sim.rollout()


def test_a_carriage_driven_onto_its_stops_mjcf_matches_ode(lab):
    p = lab.replace(carriage_stroke_m=STROKE)
    mj, od = _pushed(p, "mujoco"), _pushed(p, "ode")
    free = _pushed(lab, "mujoco")
    # both carriages are on their stops (left up, right down) and held well short of where
    # they go without them
    assert mj.carriage_m[-1, 0] > STROKE and mj.carriage_m[-1, 1] < -STROKE
    assert np.all(np.abs(mj.carriage_m[-1]) < 0.5 * np.abs(free.carriage_m[-1]))
    # 5 %, the validation's bound for one-sided laws (case g): the ODE locates each switch
    # inside its interval, MuJoCo acts on it at its step
    for i in range(2):
        assert nrmse(mj.carriage_m[:, i], od.carriage_m[:, i]) < 0.05
    assert nrmse(mj.tension_n[:, 0], od.tension_n[:, 0]) < 0.05


def test_omega_max_counts_the_engaged_stops(lab):
    stiff = lab.replace(carriage_stroke_m=STROKE, end_stop_stiffness_n_m=1e9)
    w0, w = highest_frequency_rad_s(lab), highest_frequency_rad_s(stiff)
    # the carriage on a 1e9 N/m stop is the stiffest mode: sqrt(k / m) at least
    assert w > w0 and w >= 0.99 * np.sqrt(1e9 / lab.carriage_mass_kg)
    m = mujoco.MjModel.from_xml_string(build_xml(stiff, 1e-4, BuildOptions(stops_engaged=True)))
    assert list(m.tendon_lengthspring[-1]) == [0.0, 0.0]


def test_a_stroke_inside_the_static_displacement_is_refused(lab, tmp_path, capsys):
    tight = lab.replace(carriage_stroke_m=1e-6)        # the lab carriages rest at -29 um
    with pytest.raises(BadInput, match="carriage_stroke_m"):
        MujocoPlant.from_params(tight).solve_equilibrium()
    with pytest.raises(BadInput, match="carriage_stroke_m"):
        OdePlant(tight).solve_equilibrium()
    # the displacement the message names is the one with the stops free, also when stiff
    # stops would have pushed the MJCF's polishing pass elsewhere (it named 0.014 m)
    for plant in (MujocoPlant.from_params, OdePlant):
        with pytest.raises(BadInput, match=r"static displacement 2\.92\d*e-05 m"):
            plant(tight.replace(end_stop_stiffness_n_m=1e9)).solve_equilibrium()
    scenario = tmp_path / "tight.toml"
    scenario.write_text('preset = "lab"\ncontroller = "pid"\nduration = 0.1\n'
                        '[plant_overrides]\ncarriage_stroke_m = 1e-6\n')
    record = tmp_path / "run.rrd"
    assert main(["run", "--scenario", str(scenario), "--record", str(record)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "plant_overrides.carriage_stroke_m" in err[0]
    assert not record.exists()
