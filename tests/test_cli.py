"""CONTRACT's command line: outputs, and bad input -> exit 2 with one line naming the field."""

import csv
import json

import mujoco
import numpy as np
import pytest

from twin.io.cli import main
from twin.io.outputs import TRACE_COLUMNS

CONTRACT_PARAMS = {
    "gravity_m_s2", "rope_segments", "rope_linear_density_kg_m", "rope_ea_n",
    "vertical_rope_length_m", "catenary_length_m", "catenary_angle_deg", "drum_radius_m",
    "drum_radius_mismatch", "sheave_radius_m", "sheave_inertia_kg_m2", "carriage_mass_kg",
    "ema_stiffness_n_m", "attachment_mass_kg", "link_stiffness_n_m", "skip_mass_kg",
    "skip_inertia_kg_m2", "rope_spacing_m", "guide_stiffness_n_m_rad", "load_offset_m",
    "motor_inertia_kg_m2", "motor_damping_n_m_s_rad", "motor_pole_pairs", "motor_flux_wb",
    "gearbox_ratio", "screw_lead_m_rad", "current_limit_a", "timestep_s"}


def _scenario(tmp_path, text):
    f = tmp_path / "s.toml"
    f.write_text(text)
    return str(f)


BAD = [
    ('preset = "lab"\nbogus = 1\n', "bogus"),
    ('[plant_overrides]\nskip_mass_kg = -1.0\n', "plant_overrides.skip_mass_kg"),
    ('[plant_overrides]\nno_such_param = 1.0\n', "plant_overrides.no_such_param"),
    ('[plant_overrides]\nrope_segments = 1.5\n', "plant_overrides.rope_segments"),
    ('[plant_overrides]\ntimestep_s = 0.001\n', "plant_overrides.timestep_s"),
    ('duration = 12.0\n[[faults]]\nactuator = "right"\nkind = "efficiency"\nmagnitude = 0.5\n'
     'start = 11.0\nstop = 13.0\n', "faults[0].stop"),
    ('[[faults]]\nactuator = "right"\nkind = "efficiency"\nmagnitude = 0.5\n'
     'start = 4.0\nstop = 3.0\n', "faults[0].stop"),
    ('[[faults]]\nactuator = "right"\nkind = "efficiency"\nmagnitude = 1.5\n'
     'start = 1.0\nstop = 3.0\n', "faults[0].magnitude"),
    ('[[faults]]\nactuator = "middle"\nkind = "stuck"\nstart = 1.0\nstop = 3.0\n',
     "faults[0].actuator"),
    ('[[faults]]\nactuator = "left"\nkind = "melted"\nstart = 1.0\nstop = 3.0\n',
     "faults[0].kind"),
    ('[[faults]]\nactuator = "left"\nkind = "stuck"\nstart = 1.0\nstop = 3.0\ncolour = 1\n',
     "faults[0].colour"),
    ('duration = "long"\n', "duration"),
    ('controller = "magic"\n', "controller"),
    ('duration = -1.0\n', "duration"),
    ('this is not toml', "--scenario"),
]


@pytest.mark.parametrize("text,field", BAD)
def test_bad_scenario_exits_2_naming_the_field(tmp_path, capsys, text, field):
    code = main(["run", "--scenario", _scenario(tmp_path, text), "--duration", "12"]
                if "duration" not in text else ["run", "--scenario", _scenario(tmp_path, text)])
    err = capsys.readouterr().err
    assert code == 2
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert field in err


def test_missing_scenario_file_exits_2(tmp_path, capsys):
    assert main(["run", "--scenario", str(tmp_path / "nope.toml")]) == 2
    assert "--scenario" in capsys.readouterr().err


@pytest.mark.parametrize("name", ["{d}/" + "s" * 300 + ".toml", "s" * 300])
def test_a_scenario_name_too_long_for_the_system_exits_2(tmp_path, capsys, name):
    assert main(["run", "--scenario", name.format(d=tmp_path)]) == 2    # was an OSError, 1
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.startswith("hoist-twin run: --scenario: ")


@pytest.mark.parametrize("flag, name", [("--json", "nodir/x.json"), ("--trace", "."),
                                        ("--record", "nodir/x.rrd")])
def test_an_unwritable_output_is_named_once(tmp_path, capsys, monkeypatch, flag, name):
    monkeypatch.chdir(tmp_path)
    assert main(["run", "--duration", "0.01", flag, name]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.count(flag) == 1, err   # was said twice


def test_bad_flag_exits_2_in_one_line(capsys):
    with pytest.raises(SystemExit) as e:
        main(["run", "--duration", "soon"])
    assert e.value.code == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "--duration" in err


def test_run_json_and_trace(tmp_path, capsys):
    out, trace = tmp_path / "r.json", tmp_path / "r.csv"
    code = main(["run", "--controller", "pid", "--condition", "2", "--duration", "1.5",
                 "--json", str(out), "--trace", str(trace)])
    assert code == 0
    s = json.loads(out.read_text())
    for key in ("preset", "controller", "plant", "condition", "seed", "duration_s", "samples",
                "metrics", "static_tension_n", "wall_s", "realtime_factor"):
        assert key in s
    assert (s["preset"], s["controller"], s["plant"], s["condition"]) == ("lab", "pid",
                                                                          "mujoco", 2)
    assert s["samples"] == 1500
    assert set(s["metrics"]) == {"rms_n", "rss_n", "max_abs_n", "max_ratio", "slack_s",
                                 "min_rope_tension_n", "peak_tension_n", "snatch_factor",
                                 "within_regulation"}
    rows = list(csv.DictReader(trace.open()))
    assert len(rows) == 1500
    assert tuple(rows[0]) == TRACE_COLUMNS
    d_f = np.array([float(r["tension_diff_n"]) for r in rows])
    assert s["metrics"]["rms_n"] == pytest.approx(np.sqrt(np.mean(d_f**2)), rel=1e-6)
    assert s["metrics"]["rss_n"] == pytest.approx(np.sqrt(np.sum(d_f**2)), rel=1e-6)
    assert rows[0]["allocation_mu"] == ""                 # pid has no allocation
    assert sum(s["static_tension_n"]) == pytest.approx(3.62 * 9.81, rel=1e-3)


def test_run_json_to_stdout(capsys):
    assert main(["run", "--controller", "none", "--duration", "0.5", "--json", "-"]) == 0
    s = json.loads(capsys.readouterr().out)
    assert s["samples"] == 500


def test_params_json_has_contract_names(tmp_path):
    out = tmp_path / "p.json"
    assert main(["params", "--preset", "deep-shaft", "--json", str(out)]) == 0
    p = json.loads(out.read_text())
    assert CONTRACT_PARAMS <= set(p)
    assert p["skip_mass_kg"] == 25000.0


def test_scenario_overrides_and_flags(tmp_path):
    out = tmp_path / "p.json"
    f = _scenario(tmp_path, 'preset = "deep-shaft"\n[plant_overrides]\nload_offset_m = 0.01\n')
    assert main(["params", "--scenario", f, "--json", str(out)]) == 0
    assert json.loads(out.read_text())["load_offset_m"] == 0.01
    assert main(["params", "--scenario", f, "--preset", "lab", "--json", str(out)]) == 0
    values = json.loads(out.read_text())            # --preset wins, the overrides still apply
    assert values["rope_linear_density_kg_m"] == 0.004 and values["load_offset_m"] == 0.01


def test_exported_mjcf_steps_in_plain_mujoco_from_rest(tmp_path):
    out = tmp_path / "hoist.xml"
    assert main(["export-mjcf", "--preset", "lab", "-o", str(out)]) == 0
    m = mujoco.MjModel.from_xml_path(str(out))
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, 0)
    mujoco.mj_forward(m, d)
    assert np.abs(d.qacc).max() < 1e-6      # the keyframe is the static equilibrium
    mujoco.mj_step(m, d, nstep=5000)
    assert all(w.number == 0 for w in d.warning)
    assert np.abs(d.qvel).max() < 1e-6


def test_modes_json(tmp_path):
    out = tmp_path / "m.json"
    assert main(["modes", "--preset", "deep-shaft", "--segments", "4", "--json", str(out)]) == 0
    m = json.loads(out.read_text())
    f = m["frequencies_hz"]
    assert m["segments"] == 4 and f == sorted(f) and f[0] > 0


def test_validate_help_names_every_case(capsys):
    from twin.studies.validate import CASES
    with pytest.raises(SystemExit):
        main(["validate", "--help"])
    assert f"{CASES[0]}-{CASES[-1]}" in " ".join(capsys.readouterr().out.split())


def test_run_says_what_it_injects(tmp_path, capsys):
    """A scenario's own faults are named, not 'condition None' (or a flag's condition
    alone while the scenario's faults still act)."""
    f = _scenario(tmp_path, 'controller = "pid"\nduration = 0.05\n[[faults]]\n'
                            'actuator = "right"\nkind = "stuck"\nstart = 0.01\nstop = 0.03\n')
    assert main(["run", "--scenario", f, "-q"]) == 0
    assert capsys.readouterr().out.splitlines()[0].startswith("lab / pid / 1 fault:")
    assert main(["run", "--scenario", f, "--condition", "2", "-q"]) == 0
    assert capsys.readouterr().out.splitlines()[0].startswith("lab / pid / condition 2 + 1 "
                                                               "fault:")


def test_a_built_in_scenario_named_as_a_file_gets_its_name(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)          # outside the source tree, as from a wheel
    assert main(["run", "--scenario", "scenarios/deep_shaft_cycle.toml"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "'deep_shaft_cycle'" in err
    import twin
    with pytest.raises(twin.BadInput) as e:
        twin.Scenario.load("nope/lab_condition4_stuck.toml")
    assert e.value.field == "path" and "'lab_condition4_stuck'" in str(e.value)
