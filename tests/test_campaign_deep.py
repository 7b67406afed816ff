"""The deep-shaft campaign (issue 13, item 4): operations as a campaign dimension (identity,
seed, CSV columns), resume, the lab campaign's table and seeds unchanged, bad flags, and one
real short deep-shaft case through the CLI."""

import csv
import dataclasses
import json
import math
import shutil
from pathlib import Path

import pytest
from test_campaign import FakeRunner, Inline

from twin.io.cli import build_parser, main, spec_from_args
from twin.plant.params import PRESETS
from twin.plant.profile import LoadChange, Profile
from twin.studies import campaign
from twin.studies.campaign import CampaignSpec, Case, Operation, run_campaign
from twin.studies.executors import case_seed

ROOT = Path(__file__).resolve().parents[1]
LAB_CSV = ROOT / "docs" / "campaign" / "campaign.csv"

# two stand-in operations on the lab preset (cheap to validate; their runner is FakeRunner)
REST = Operation("rest", PRESETS["lab"], 3.0, (0.5,),
                 Profile("table", time_s=(0.0, 3.0), position_m=(0.0, 0.0)),
                 (LoadChange(1.0, 2.0, 1.0),))
TRIP = Operation("trip", PRESETS["lab"], 4.0, (0.5, 2.0))
OPS = CampaignSpec(window_s=1.0, controllers=("pid", "afodst"), kinds=("efficiency", "stuck"),
                   sides=("left",), magnitudes={"efficiency": (1.0,), "stuck": (0.0,)},
                   operations=(REST, TRIP))


def test_operation_is_part_of_the_case_identity_and_seed():
    lab = Case("pid", "efficiency", "left", 0.3, 1.0, 1.0)
    # a lab case's identity (so its seed) is what it was before operations existed
    assert lab.identity == "pid|efficiency|left|0.3|1.0|1.0"
    hoist = Case("pid", "efficiency", "left", 0.3, 1.0, 1.0, "deep_shaft_hoist")
    lower = Case("pid", "efficiency", "left", 0.3, 1.0, 1.0, "deep_shaft_lower")
    seeds = {case_seed(0, c.identity) for c in (lab, hoist, lower)}
    assert len(seeds) == 3
    cases = OPS.cases()
    # each operation with its own onsets: 2 controllers x (1 + 2 onsets) x 2 faults
    assert len(cases) == 12
    assert [(c.operation, c.onset_s) for c in cases[:6]] == \
        [("rest", 0.5), ("rest", 0.5), ("trip", 0.5), ("trip", 2.0), ("trip", 0.5),
         ("trip", 2.0)]
    assert len({OPS.seed_of(c) for c in cases}) == 12
    assert OPS.duration_of(cases[0]) == 3.0 and OPS.duration_of(cases[2]) == 4.0
    row = campaign._row_head(OPS, cases[0], OPS.seed_of(cases[0]), 3.62, "-")
    assert (row["operation"], row["operation_id"], row["duration_s"]) == \
        ("rest", REST.fingerprint, 3.0)
    # the fingerprint is what the run is: another duration or load event is another operation
    assert Operation("rest", PRESETS["lab"], 3.5, (0.5,), REST.profile, REST.events) \
        .fingerprint != REST.fingerprint
    assert REST.with_onsets((0.2,)).fingerprint == REST.fingerprint


def test_the_lab_table_resumes_bitwise_and_keeps_its_columns(tmp_path, monkeypatch):
    """The committed lab campaign (written before operations existed) is complete for the
    default lab grid: a rerun on it runs nothing and leaves the file byte for byte."""
    path = tmp_path / "lab.csv"
    shutil.copy(LAB_CSV, path)
    with LAB_CSV.open() as f:
        rows = list(csv.DictReader(f))
    assert tuple(rows[0]) == campaign.LAB_COLUMNS
    # gains ids as the file has them (the stored gains may be re-tuned after it was run)
    ids = {r["controller"]: r["gains_id"] for r in rows}
    monkeypatch.setattr(campaign, "gains_id", lambda g: ids[g])
    spec = CampaignSpec()
    never = FakeRunner(fail_after=0)
    out = run_campaign(spec, Inline(), path, runner=never, gains={c: c for c in ids})
    assert never.calls == [] and len(out) == len(rows) == 240
    assert path.read_bytes() == LAB_CSV.read_bytes()
    assert [r["seed"] for r in out] == [spec.seed_of(c) for c in spec.cases()]


def test_resume_with_operations_runs_only_the_missing_cases(tmp_path):
    path = tmp_path / "c.csv"
    first = FakeRunner()
    rows = run_campaign(OPS, Inline(), path, runner=first)
    assert len(first.calls) == 12
    lines = path.read_text().splitlines()
    assert lines[0] == ",".join(campaign.COLUMNS)
    path.write_text("\n".join([lines[0], *lines[1:4], *lines[6:], lines[4][:30]]))
    again = FakeRunner()
    assert run_campaign(OPS, Inline(), path, runner=again) == rows
    assert [c.identity for c in again.calls] == [c.identity for c in OPS.cases()[3:5]]
    assert campaign.read_table(path) == rows
    # a changed operation (another duration under the same name) is run again
    longer = dataclasses.replace(OPS, operations=(
        Operation("rest", PRESETS["lab"], 3.5, (0.5,), REST.profile, REST.events), TRIP))
    changed = FakeRunner()
    run_campaign(longer, Inline(), path, runner=changed)
    assert {c.operation for c in changed.calls} == {"rest"} and len(changed.calls) == 4


def test_an_old_lab_table_and_operations_share_a_file(tmp_path):
    path = tmp_path / "c.csv"
    lab = CampaignSpec(duration_s=3.0, window_s=1.0, controllers=("pid",),
                       kinds=("efficiency",), sides=("left",),
                       magnitudes={"efficiency": (1.0,)}, onsets_s=(1.0,))
    lab_rows = run_campaign(lab, Inline(), path, runner=FakeRunner())
    assert path.read_text().splitlines()[0] == ",".join(campaign.LAB_COLUMNS)
    assert lab_rows[0]["operation"] == ""
    ops = FakeRunner()
    run_campaign(OPS, Inline(), path, runner=ops)
    assert len(ops.calls) == 12                     # no lab row passes for an operation case
    table = campaign.read_table(path)
    assert path.read_text().splitlines()[0] == ",".join(campaign.COLUMNS)
    assert lab_rows[0] in table                     # kept, with empty operation columns
    none = FakeRunner()
    assert run_campaign(lab, Inline(), path, runner=none) == lab_rows
    assert none.calls == []
    assert len(campaign.read_table(path)) == 13


def test_controller_table_names_the_worst_case():
    rows = [{**campaign._row_head(OPS, c, OPS.seed_of(c), 3.62, "-"), "max_ratio": r,
             "within_regulation": r <= 0.1, "error": e}
            for c, r, e in zip(OPS.cases()[:4], (0.02, 0.3, math.nan, 0.05),
                               ("", "", "simulation diverged at t = 1 s", ""), strict=True)]
    (t,) = campaign.controller_table(rows)
    assert (t["cases"], t["within_band"], t["unbounded"]) == (4, 2, 1)
    assert t["mean_max_ratio"] == pytest.approx((0.02 + 0.3 + 0.05) / 3)
    assert t["worst_max_ratio"] == math.inf
    assert t["worst_case"] == "efficiency 1 on the left EMA at 0.5 s of trip " \
                              "(simulation diverged at t = 1 s)"
    md = campaign.markdown_table(rows)
    assert "| pid | 2 / 4 | inf | efficiency 1 on the left EMA at 0.5 s of trip" in md


@pytest.mark.parametrize("flags, flag", [
    (["--operations", "no_such_operation"], "--operations"),
    (["--operations", "deep_shaft_cycle"], "--operations"),          # it has a fault
    (["--preset", "lab", "--operations", "deep_shaft_hoist"], "--operations"),
    (["--operations", "deep_shaft_hoist,deep_shaft_hoist"], "--operations"),
    (["--operations", "deep_shaft_hoist,"], "--operations"),
    (["--preset", "deep-shaft", "--phases", "boarding"], "--phases"),
    (["--operations", "deep_shaft_load", "--phases", "cruise"], "--phases"),
    (["--preset", "deep-shaft", "--duration", "50"], "--duration"),
    (["--preset", "deep-shaft", "--onsets", "95"], "--onsets"),       # 95 + 10 > 25 s
    (["--operations", "deep_shaft_estop_hoisting"], "--onsets"),      # no built-in phases
    (["--operations", "none", "--phases", "loading"], "--phases"),
    (["--preset", "deep-shaft", "--magnitudes", "resistance=600"], "--magnitudes"),
])
def test_bad_operation_flags_exit_2_naming_the_flag(flags, flag, tmp_path, capsys):
    code = main(["campaign", "--csv", str(tmp_path / "c.csv"), *flags])
    assert code == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and flag in err, err
    assert not (tmp_path / "c.csv").exists()


def test_an_operations_error_names_the_flag_and_what_is_wrong_inside(tmp_path, capsys):
    """A missing operation is --operations' error only (not a --scenario one); a bad key
    inside an operation file keeps the key's name after the flag's."""
    assert main(["campaign", "--csv", str(tmp_path / "c.csv"), "--operations", "nope"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("hoist-twin campaign: --operations: nope: no file") and \
        "--scenario" not in err, err
    bad = tmp_path / "bad.toml"
    bad.write_text('preset = "deep-shaft"\n[plant_overrides]\nbogus = 1.0\n')
    assert main(["campaign", "--csv", str(tmp_path / "c.csv"), "--operations", str(bad)]) == 2
    err = capsys.readouterr().err
    assert f"--operations: {bad}: plant_overrides.bogus: unknown parameter" in err, err


def test_deep_shaft_defaults():
    args = build_parser().parse_args(["campaign", "--preset", "deep-shaft"])
    spec = spec_from_args(args)
    assert [(op.name, op.onsets_s, op.duration_s) for op in spec.operations] == \
        [("deep_shaft_hoist", (8.0,), 100.0), ("deep_shaft_load", (5.0,), 25.0)]
    assert spec.window_s == 10.0 and spec.magnitudes == campaign.DEEP_MAGNITUDES
    assert len(spec.cases()) == 84
    hoist = spec.operations[0]
    assert hoist.params == PRESETS["deep-shaft"] and hoist.profile is None
    load = spec.operations[1]
    assert load.params.skip_mass_kg == 13000.0 and load.events == (LoadChange(5.0, 15.0,
                                                                              12000.0),)
    args = build_parser().parse_args(
        ["campaign", "--preset", "deep-shaft", "--phases", "all"])
    big = spec_from_args(args)
    assert [len(op.onsets_s) for op in big.operations] == [3, 1]
    # every phase onset leaves the window inside its operation's run
    for name, phases in campaign.DEEP_PHASES.items():
        duration = {"deep_shaft_hoist": 100.0, "deep_shaft_lower": 115.0,
                    "deep_shaft_load": 25.0}[name]
        assert all(t + campaign.DEEP_WINDOW_S <= duration for t in phases.values())


def test_one_real_deep_shaft_case(tmp_path, capsys):
    """A 3 s deep-shaft operation (the skip at rest, loading) with a dead right EMA, through
    the CLI: the row carries the operation, the seed derives from it, the numbers are real."""
    op = tmp_path / "short_load.toml"
    op.write_text('preset = "deep-shaft"\nduration = 3.0\n[plant_overrides]\n'
                  'skip_mass_kg = 13000.0\n[profile]\nkind = "table"\ntime_s = [0.0, 3.0]\n'
                  'position_m = [0.0, 0.0]\n[[events]]\nkind = "load"\nstart = 0.5\n'
                  'stop = 2.5\nmass_kg = 12000.0\n')
    out = tmp_path / "c.json"
    argv = ["campaign", "--operations", str(op), "--onsets", "0.5", "--window", "2",
            "--controllers", "afodst", "--kinds", "efficiency,stuck", "--sides", "right",
            "--magnitudes", "efficiency=1.0", "--workers", "1", "--csv",
            str(tmp_path / "c.csv"), "--json", str(out)]
    assert main(argv) == 0
    data = json.loads(out.read_text())
    rows = data["rows"]
    assert [(r["operation"], r["kind"], r["skip_mass_kg"]) for r in rows] == \
        [("short_load", "efficiency", 13000.0), ("short_load", "stuck", 13000.0)]
    for r in rows:
        case = Case("afodst", r["kind"], "right", r["magnitude"], 0.5, 1.0, "short_load")
        assert r["seed"] == case_seed(0, case.identity)
        assert not r["error"] and 0 < r["max_ratio"] < math.inf
    # at rest the drum winds nothing: the stuck (braked) EMA holds, the dead one lets its
    # carriage be pulled in by the load, which the other EMA cannot make up
    dead, stuck = rows
    assert dead["max_ratio"] > 5 * stuck["max_ratio"]
    assert data["controllers"][0]["worst_case"].startswith("efficiency 1 on the right EMA")
    assert "short_load" in capsys.readouterr().out
    assert main(argv) == 0                                  # resumed: nothing run again
    assert "0 run" in capsys.readouterr().out


def test_an_operation_on_the_lab_takes_the_lab_defaults(tmp_path):
    op = tmp_path / "lab_trip.toml"
    op.write_text('preset = "lab"\nduration = 6.0\n')
    spec = spec_from_args(build_parser().parse_args(
        ["campaign", "--operations", str(op), "--onsets", "1,4"]))
    assert spec.preset == "lab" and spec.window_s == campaign.DEFAULT_WINDOW_S
    assert spec.magnitudes == campaign.DEFAULT_MAGNITUDES
    assert [(o.name, o.onsets_s) for o in spec.operations] == [("lab_trip", (1.0, 4.0))]


def test_the_committed_deep_table_keeps_its_operation_fingerprints():
    """Parameters of a feature that is off (end stops at carriage_stroke_m = 0) do not enter
    the fingerprint: the committed deep-shaft table's rows stay resumable when such a
    parameter is added; turning the feature on makes another operation."""
    from twin.io.cli import _operation
    rows = list(csv.DictReader((ROOT / "docs" / "campaign" / "deep_shaft.csv").open()))
    stored = {r["operation"]: r["operation_id"] for r in rows}
    assert stored
    for name, fingerprint in stored.items():
        op, _ = _operation(name, "deep-shaft")
        assert op.fingerprint == fingerprint
        stops = dataclasses.replace(op, params=op.params.replace(carriage_stroke_m=0.5))
        assert stops.fingerprint != fingerprint
