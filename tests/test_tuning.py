"""The fair tuning procedure and the gains files it writes."""

import dataclasses
import json
import math
from concurrent.futures import ProcessPoolExecutor, ThreadPoolExecutor

import pytest

from controllers import registry
from twin import make_controller, simulate
from twin.gains import store, tuning
from twin.gains.scaling import get_path, scaled, with_point
from twin.io.cli import main


def test_candidates_are_reproducible_and_inside_the_box():
    a, b = tuning.candidates("afsmc", 8), tuning.candidates("afsmc", 8)
    assert a == b
    for point in a:
        for path, (lo, hi) in tuning.space("afsmc").items():
            assert lo <= point[path] <= hi
    assert len({tuple(p.values()) for p in a}) == 8


def test_same_budget_and_number_of_gains_for_every_controller():
    assert {len(tuning.space(c)) for c in registry.tuned_names()} == {4}


def test_nested_gain_paths():
    g = with_point(tuning.base_gains("afodst"), {"dsc.sigma1": 12.5})
    assert g.dsc.sigma1 == 12.5 and g.observer == tuning.base_gains("afodst").observer


def test_tiny_budget_improves_on_the_starting_point(tmp_path):
    # AFODST: most of its box keeps the band under the gain margin (52 of 64 points with the
    # stored tuning), so four points are enough to beat the hand design on this seed; on 3 s
    # runs (the hoisting start) rather than the default objective's 12 s, for CI time
    spec = tuning.Objective("lab", (), "rms", duration_s=3.0)
    with ProcessPoolExecutor(max_workers=2) as ex:
        res = tuning.tune("afodst", budget=4, executor=ex, spec=spec)
    assert math.isfinite(res["objective_rms_n"])
    assert res["objective_rms_n"] < res["start_objective_rms_n"]
    # the stored gains reproduce the scored objective
    out = tmp_path / "gains.json"
    tuning.save({"afodst": res}, "test", out)
    g = store.gains_from_file("afodst", out)
    assert spec("afodst", g) == pytest.approx(res["objective_rms_n"], rel=1e-12)


def test_threads_do_not_share_the_control_callback():
    p = tuning.PRESETS["lab"]

    def tensions(c):
        return simulate(p, make_controller(c, p), duration_s=1.0).tension_n
    serial = [tensions(c) for c in ("pid", "afsmc")]
    with ThreadPoolExecutor(max_workers=2) as ex:
        threaded = list(ex.map(tensions, ("pid", "afsmc")))
    for a, b in zip(serial, threaded, strict=True):
        assert (a == b).all()


def test_run_accepts_a_gains_file(tmp_path, capsys):
    out = tmp_path / "g.json"
    gains = with_point(tuning.base_gains("pid"), {"kp_tension": 1.25})
    import dataclasses
    out.write_text(json.dumps({"controllers": {"pid": {"gains": dataclasses.asdict(gains)}}}))
    c = make_controller("pid", tuning.PRESETS["lab"], str(out))
    assert c.g.kp_tension == 1.25
    assert main(["run", "--controller", "afsmc", "--duration", "0.2", "--gains", str(out)]) == 2
    assert "--gains" in capsys.readouterr().err
    assert main(["run", "--controller", "pid", "--duration", "0.2", "--gains",
                 str(tmp_path / "missing.json")]) == 2


def test_preset_scale_search_on_the_lab_itself():
    with ThreadPoolExecutor(max_workers=1) as ex:
        res = tuning.tune_preset_scale("pid", "lab", budget=2, executor=ex)
    assert res["frequency_ratio_scale"] == pytest.approx(1.0)      # the lab against itself
    assert math.isfinite(res["objective_rms_n"])
    assert res["objective_rms_n"] <= res["start_objective_rms_n"]
    g = scaled("pid", tuning.base_gains("pid"), 0.5)
    assert g.kp_tension == 0.5 * tuning.base_gains("pid").kp_tension
    assert g.ki_tension == 0.25 * tuning.base_gains("pid").ki_tension
    assert g.kd_tension == tuning.base_gains("pid").kd_tension
    assert g.derivative_filter_s == 2 * tuning.base_gains("pid").derivative_filter_s


def test_differential_evolution_spends_the_budget_and_never_returns_worse(tmp_path):
    # the search's bookkeeping does not depend on the run length: 3 s runs, not the 12 s of
    # the default objective, which made this the suite's second-longest test
    spec = tuning.Objective("lab", (), "rms", duration_s=3.0)
    with ProcessPoolExecutor(max_workers=2) as ex:
        res = tuning.tune("afodst", budget=16, executor=ex, method="de", spec=spec)
    assert res["method"] == "de" and res["evaluations"] == 16     # 8 x (1 + 1 generation)
    assert res["objective_rms_n"] <= res["start_objective_rms_n"]
    g = with_point(tuning.base_gains("afodst"), res["tuned"])
    g = dataclasses.replace(g, indicator_ref=res["indicator_ref"], observer=dataclasses.replace(
        g.observer, indicator_deadband=res["indicator_deadband"]))
    assert spec("afodst", g) == pytest.approx(res["objective_rms_n"], rel=1e-12)


SHORT_FAULT = tuning.FaultScenario(
    "right resistance 0.15 N m, 1-2 s", (tuning.Fault("right", "resistance", 0.15, 1.0, 2.0),),
    3.0)


def test_robust_objective_is_the_worst_over_the_fault_scenarios_too():
    p, g = tuning.PRESETS["lab"], tuning.base_gains("pid")
    nominal = tuning.objective("pid", g, p, duration_s=3.0)
    robust = tuning.objective("pid", g, p, duration_s=3.0, scenarios=(SHORT_FAULT,))
    assert math.isfinite(nominal) and robust >= nominal
    ratio = tuning.objective("pid", g, p, duration_s=3.0, scenarios=(SHORT_FAULT,),
                             metric="max-ratio")
    assert 0 < ratio <= 0.10                  # in band, and a ratio, not newtons
    # a fault the loop cannot hold leaves the band: the candidate is rejected
    heavy = tuning.FaultScenario("1 N m", (tuning.Fault("right", "resistance", 1.0, 1.0, 2.0),),
                                 3.0)
    assert tuning.objective("pid", g, p, duration_s=3.0, scenarios=(heavy,)) == math.inf


def test_robust_tuning_with_a_tiny_budget_improves_on_the_starting_point():
    # AFODST, as in the nominal test above: most of its box keeps the band
    spec = tuning.Objective("lab", (SHORT_FAULT,), "rms", duration_s=3.0)
    with ProcessPoolExecutor(max_workers=2) as ex:
        res = tuning.tune("afodst", budget=4, executor=ex, spec=spec)
    assert res["objective_rms_n"] < res["start_objective_rms_n"]
    assert SHORT_FAULT.label in res["objective"]
    g = tuning.AfodstGains.from_dict(res["gains"])
    assert spec("afodst", g) == res["objective_rms_n"]         # the stored gains were scored


def test_tune_writes_only_its_output_never_the_stored_defaults(tmp_path, monkeypatch,
                                                               capsys):
    before = store.stored_path().read_bytes()
    monkeypatch.chdir(tmp_path)
    assert main(["tune", "--controller", "pid", "--budget", "1", "--json", "-"]) == 0
    out = json.loads(capsys.readouterr().out)              # --json -: only JSON on stdout
    assert out["results"]["pid"]["budget"] == 1
    written = json.loads((tmp_path / "tuned_gains.json").read_text())     # the default --output
    assert "pid" in written["controllers"] and "--budget 1" in written["controllers"]["pid"][
        "command"]
    assert store.stored_path().read_bytes() == before
    assert main(["tune", "--controller", "pid", "--output", str(tmp_path / "no" / "g.json"),
                 "--budget", "1"]) == 2


def test_robust_tuning_cli_refusals(tmp_path, capsys):
    assert main(["tune", "--preset", "deep-shaft", "--robust", "--dry-run"]) == 2
    assert "--robust" in capsys.readouterr().err
    bad = tmp_path / "bad.toml"
    bad.write_text('duration = 3.0\n[[faults]]\nactuator = "right"\nkind = "stuck"\n'
                   'start = 1.0\nstop = 9.0\n')
    assert main(["tune", "--controller", "pid", "--scenarios", str(bad), "--dry-run"]) == 2
    err = capsys.readouterr().err.strip()
    assert "bad.toml: faults[0].stop" in err and len(err.splitlines()) == 1


@pytest.mark.parametrize("text, key", [
    ('duration = 1e7\n', "duration"),                              # memory
    ('duration = 1.0\n[plant_overrides]\nrope_segments = 16\n',     # 3258 steps per sample
     "plant_overrides.rope_segments"),
])
def test_tune_scenarios_that_could_not_run_are_refused_before_tuning(tmp_path, capsys, text,
                                                                      key):
    bad = tmp_path / "bad.toml"
    bad.write_text(text)
    assert main(["tune", "--controller", "pid", "--budget", "1", "--dry-run", "--scenarios",
                 str(bad)]) == 2                  # was: every run scored inf, exit 0
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and f"bad.toml: {key}:" in err


@pytest.mark.parametrize("flags, field", [
    (["--workers", "-3"], "--workers"), (["--workers", "0"], "--workers"),
    (["--workers", "100000"], "--workers"),
    (["--scheduler", "tcp://127.0.0.1:1"], "--scheduler"),       # lab tuning has no cluster
])
def test_tune_executor_flags_are_checked_on_the_lab_too(capsys, flags, field):
    assert main(["tune", "--controller", "pid", "--budget", "1", "--dry-run", *flags]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.startswith(f"hoist-twin tune: {field}:")


def test_indicator_only_calibration_cli_refusals(capsys):
    assert main(["tune", "--indicator-only", "--dry-run"]) == 2          # lab: with its gains
    assert "--indicator-only" in capsys.readouterr().err
    assert main(["tune", "--preset", "deep-shaft", "--controller", "pid", "--indicator-only",
                 "--dry-run"]) == 2
    assert "--indicator-only" in capsys.readouterr().err


def test_preset_entries_merge_so_a_scale_keeps_its_indicator_calibration(tmp_path):
    path = tmp_path / "g.json"
    tuning.save_preset_scale("deep-shaft", {"afodst": {"scale": 0.003}}, "scale cmd", path)
    tuning.save_preset_scale("deep-shaft", {"afodst": {"indicator_deadband": 44.0,
                                                       "indicator_ref": 2.2}}, "ind cmd", path,
                             "indicator_command")
    entry = json.loads(path.read_text())["presets"]["deep-shaft"]["afodst"]
    assert entry == {"scale": 0.003, "command": "scale cmd", "indicator_deadband": 44.0,
                     "indicator_ref": 2.2, "indicator_command": "ind cmd"}


def test_force_gains_map_with_the_conveyance_weight_and_time_gains_with_the_scale():
    """A boundary layer in newtons must grow with the tensions it divides: the lab's 0.5 N on
    the deep shaft (dF of kilonewtons) made AFSMC's switching term a relay that excited the
    rope modes (docs/deep_shaft.md)."""
    from twin.gains.scaling import force_scale
    from twin.plant.params import PRESETS

    deep, lab = PRESETS["deep-shaft"], PRESETS["lab"]
    assert force_scale(lab) == 1.0
    assert force_scale(deep) == pytest.approx(25000.0 / 3.62)
    stored = store.stored_gains("afsmc")
    g = make_controller("afsmc", deep).g
    factor = store.stored_scale("afsmc", "deep-shaft")
    assert g.boundary_n == pytest.approx(stored.boundary_n * force_scale(deep))
    assert g.k_af == pytest.approx(stored.k_af * factor)
    assert g.gamma == pytest.approx(stored.gamma * factor**2)
    assert g.speed_bandwidth_hz == stored.speed_bandwidth_hz       # speed loops stay
    assert make_controller("afsmc", lab).g == stored
    for name in registry.tuned_names():              # every listed path is a force, doubled
        base = store.stored_gains(name)
        doubled = scaled(name, base, 1.0, 2.0)
        for path in registry.get(name).force_gains:
            assert get_path(doubled, path) == 2.0 * get_path(base, path)
