"""``hoist-twin validate`` (twin/studies/validate.py): the MJCF-vs-ODE cases pass at their stated
tolerances, in CONTRACT's format."""

import json

import numpy as np
import pytest

from twin.plant.params import PRESETS
from twin.studies import validate


@pytest.fixture(scope="module")
def lab_validation():
    lines: list[str] = []
    # case f (drivetrain friction, the slow solve_ivp path) is left out here; see
    # tests/test_ode.py::test_drivetrain_friction_is_coulomb for the friction model itself
    res = validate.run_validation("lab", print_fn=lines.append, friction_case=False)
    return res, lines


def test_cases_pass_at_stated_tolerances(lab_validation):
    res, _ = lab_validation
    cases = res["cases"]
    letters = sorted({c["name"][0] for c in cases})
    assert letters == ["a", "b", "c", "d", "e", "g", "h", "i", "j"]
    for c in cases:
        assert set(c) >= {"name", "quantity", "nrmse", "tolerance", "passed"}
        assert 0 < c["tolerance"] <= 0.05 and c["reason"]
        assert c["passed"] and c["nrmse"] <= c["tolerance"], c
    json.dumps(res)                                   # CONTRACT: plain JSON


def test_closed_loop_case_names_its_controller(lab_validation):
    res, _ = lab_validation
    (d,) = [c for c in res["cases"] if c["name"].startswith("d.")]
    assert d["controller"] == "afodst" and "afodst" in d["name"]
    assert d["ode_rms_n"] > 0 and d["mujoco_rms_n"] == pytest.approx(d["ode_rms_n"], rel=0.05)


def test_static_case_reports_both_tensions(lab_validation):
    res, lines = lab_validation
    (a,) = [c for c in res["cases"] if c["name"].startswith("a.")]
    weight = PRESETS["lab"].skip_mass_kg * PRESETS["lab"].gravity_m_s2
    assert sum(a["ode_n"]) == pytest.approx(weight, rel=1e-12)
    assert a["nrmse"] < 1e-9
    assert any("all cases pass" in line for line in lines)
    assert sum(line.strip().startswith(("a.", "b.", "c.", "d.", "e.", "g.", "h.", "i.", "j."))
               for line in lines) == 10


def test_nrmse_normalises_by_the_reference_range():
    ref = np.array([0.0, 1.0, 2.0, 3.0])
    assert validate.nrmse(ref, ref) == 0.0
    assert validate.nrmse(ref + 0.3, ref) == pytest.approx(0.1)
    assert validate.nrmse(ref, np.ones(4)) == float("inf")


def test_current_step_controller_holds_then_steps():
    from controllers.base import Measurements

    c = validate.CurrentStep(0.01, at_s=0.1)
    y = Measurements.zeros()
    y.current_a[:] = [0.002, 0.003]
    np.testing.assert_allclose(c.step(0.0, y), [0.002, 0.003])
    y.current_a[:] = [5.0, 5.0]                       # later readings do not move the hold
    np.testing.assert_allclose(c.step(0.099, y), [0.002, 0.003])
    np.testing.assert_allclose(c.step(0.1, y), [0.012, 0.003])


@pytest.mark.parametrize("preset", ["lab", "deep-shaft"])
def test_stick_slip_case_compares_the_friction_models_at_breakaway(preset):
    """Case f (drivetrain friction on, open loop): the rotor sticks, slips just above
    breakaway and sticks again, on both plants alike. With the ODE's former friction
    regularization the rotor crept on after each slip: NRMSE 4.4 % (lab), 28 % (deep shaft,
    where v_eps tied to the cruise speed was 0.28 rad/s at the rotor)."""
    p = PRESETS[preset].replace(rope_segments=1)
    c = validate.case_stick_slip(p)
    assert c["name"].startswith("f.") and c["tolerance"] == 0.02
    assert c["passed"] and c["nrmse"] <= c["tolerance"], c
    assert c["mujoco_rms_n"] == pytest.approx(c["ode_rms_n"], rel=0.03)
    assert c["ode_range_n"] > 0.1          # it slipped: stuck throughout, the range is ~0.01 N


def test_sine_current_controller_holds_then_swings():
    from controllers.base import Measurements

    c = validate.SineCurrent(0.05, 1.0, at_s=0.1)
    y = Measurements.zeros()
    y.current_a[:] = [0.002, 0.003]
    np.testing.assert_allclose(c.step(0.0, y), [0.002, 0.003])
    y.current_a[:] = [5.0, 5.0]
    np.testing.assert_allclose(c.step(0.35, y), [0.052, 0.003])
    np.testing.assert_allclose(c.step(0.85, y), [-0.048, 0.003])


def test_slack_snatch_case_exercises_slack(lab_validation):
    res, _ = lab_validation
    (g,) = [c for c in res["cases"] if c["name"].startswith("g.")]
    assert g["ode_slack_s"] > 0 and g["mujoco_slack_s"] > 0          # the load cells slacken
    assert g["ode_peak_n"] > 2 * PRESETS["lab"].conveyance_weight_n / 2  # and snatch
    assert abs(g["snatch_peak_error"]) <= g["nrmse"] <= g["tolerance"]
