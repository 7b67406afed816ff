"""Fault campaigns (issue 6): the same numbers on a process pool and on a Dask cluster, resume
without rerunning finished cases, per-case seeds, bad flags, and the in-band summary."""

import csv
import dataclasses
import json
import math
import sys
from concurrent.futures import Executor, Future, ThreadPoolExecutor

import pytest

from controllers import PidGains
from twin.errors import BadInput, SimulationDiverged
from twin.io import cli
from twin.io.cli import main
from twin.studies import campaign
from twin.studies.campaign import CampaignSpec, run_campaign, summarize
from twin.studies.executors import case_seed, make_executor

# 3 s lab runs with the fault window inside the run; four cases of two controllers
SMALL = CampaignSpec(duration_s=3.0, window_s=1.0, controllers=("pid", "afsmc"),
                     kinds=("efficiency", "resistance"), sides=("right",),
                     magnitudes={"efficiency": (1.0,), "resistance": (0.2,)},
                     onsets_s=(1.0,))
# six cases for the bookkeeping tests (their runner is a stand-in)
GRID = CampaignSpec(duration_s=3.0, window_s=1.0, controllers=("pid", "afodst"),
                    kinds=("efficiency", "stuck"), sides=("left",),
                    magnitudes={"efficiency": (0.5, 1.0), "stuck": (0.0,)}, onsets_s=(1.0,))


class Inline(Executor):
    """Runs each submission at once in this process (patched runners are visible)."""

    def submit(self, fn, /, *args, **kwargs):
        f = Future()
        try:
            f.set_result(fn(*args, **kwargs))
        except BaseException as e:   # noqa: B036 - handed to the future like a real executor
            f.set_exception(e)
        return f


class FakeRunner:
    """A case runner that records its calls and makes up a deterministic row."""

    def __init__(self, fail_after=None):
        self.calls = []
        self.fail_after = fail_after

    def __call__(self, task):
        spec, case, gains = task
        if self.fail_after is not None and len(self.calls) == self.fail_after:
            raise KeyboardInterrupt
        self.calls.append(case)
        seed = spec.seed_of(case)
        ratio = 0.05 + 0.04 * case.magnitude + (0.02 if case.controller == "pid" else 0.0)
        row = campaign._row_head(spec, case, seed, 3.62, campaign.gains_id(gains))
        row.update(rms_n=0.1 * ratio, rss_n=ratio, max_abs_n=2 * ratio, max_ratio=ratio,
                   within_regulation=ratio <= 0.1, wall_s=0.0)
        return row


def _metrics(rows):
    keep = ("controller", "kind", "side", "magnitude", "onset_s", "load_factor", "seed",
            "rms_n", "rss_n", "max_abs_n", "max_ratio", "within_regulation", "error")
    return [{k: r[k] for k in keep} for r in rows]


def test_dask_local_cluster_equals_process_pool():
    pytest.importorskip("distributed")
    with make_executor(None, 2) as ex:
        local = run_campaign(SMALL, ex)
    with make_executor("local-cluster", 2) as ex:
        assert ex.workers == 2
        dask = run_campaign(SMALL, ex)
    assert len(local) == 4
    assert not any(r["error"] for r in local)
    assert _metrics(dask) == _metrics(local)          # exactly, case by case
    # the faults matter: no two cases give the same numbers
    assert len({r["rss_n"] for r in local}) == 4


def test_threads_of_one_worker_do_not_share_the_control_callback():
    # MuJoCo's control callback is one global slot; a Dask worker with several threads runs
    # cases side by side in one process, which must still give each case its own numbers
    alone = run_campaign(SMALL, Inline())
    with ThreadPoolExecutor(max_workers=2) as ex:
        threaded = run_campaign(SMALL, ex)
    assert _metrics(threaded) == _metrics(alone)


def test_resume_runs_only_the_missing_cases(tmp_path):
    path = tmp_path / "c.csv"
    first = FakeRunner()
    rows = run_campaign(GRID, Inline(), path, runner=first)
    assert len(first.calls) == len(GRID.cases()) == 6
    lines = path.read_text().splitlines()
    header, body = lines[0], lines[1:]
    # lose two finished cases and leave a half-written last line, as an interruption would
    path.write_text("\n".join([header, *body[:2], *body[4:], body[2][:25]]))
    again = FakeRunner()
    resumed = run_campaign(GRID, Inline(), path, runner=again)
    assert [c.identity for c in again.calls] == [c.identity for c in GRID.cases()[2:4]]
    assert resumed == rows
    assert campaign.read_table(path) == rows           # the file is whole and in grid order
    none = FakeRunner()
    run_campaign(GRID, Inline(), path, runner=none)
    assert none.calls == []
    fresh = FakeRunner()
    run_campaign(GRID, Inline(), path, resume=False, runner=fresh)
    assert len(fresh.calls) == 6


def test_rows_of_other_gains_are_run_again(tmp_path):
    path = tmp_path / "c.csv"
    gains = campaign.resolve_gains(GRID)
    run_campaign(GRID, Inline(), path, runner=FakeRunner(), gains=gains)
    retuned = {**gains, "pid": dataclasses.replace(gains["pid"],
                                                   kp_tension=2 * gains["pid"].kp_tension)}
    again = FakeRunner()
    notes = []
    rows = run_campaign(GRID, Inline(), path, runner=again, gains=retuned, note=notes.append)
    assert {c.controller for c in again.calls} == {"pid"} and len(again.calls) == 3
    assert {r["gains_id"] for r in rows if r["controller"] == "pid"} == \
        {campaign.gains_id(retuned["pid"])} != {campaign.gains_id(gains["pid"])}
    assert len(campaign.read_table(path)) == 9 and "3 row(s)" in notes[0]   # old ones kept


def test_an_interrupted_campaign_keeps_its_finished_rows(tmp_path):
    path = tmp_path / "c.csv"
    with pytest.raises(KeyboardInterrupt):
        run_campaign(GRID, Inline(), path, runner=FakeRunner(fail_after=3))
    kept = campaign.read_table(path)
    # the three that finished, in whatever order they completed
    assert sorted(r["seed"] for r in kept) == sorted(GRID.seed_of(c) for c in GRID.cases()[:3])
    rest = FakeRunner()
    run_campaign(GRID, Inline(), path, runner=rest)
    assert len(rest.calls) == 3


def _cli_inline(monkeypatch, keep):
    """Make the CLI run cases in-process with FakeRunner; returns the list of keep(task)."""
    seen = []

    def runner(task):
        seen.append(keep(task))
        return FakeRunner()(task)

    monkeypatch.setattr(campaign, "run_case", runner)
    monkeypatch.setattr(cli, "make_executor", lambda scheduler, workers: Inline())
    return seen


def test_cli_resume_reuses_the_csv(tmp_path, monkeypatch, capsys):
    calls = _cli_inline(monkeypatch, lambda task: task[1])
    csv_path = tmp_path / "c.csv"
    argv = ["campaign", "--controllers", "pid", "--kinds", "efficiency", "--sides", "left",
            "--magnitudes", "0.2,0.4,0.6", "--onsets", "0.5", "--duration", "2", "--window",
            "1", "--csv", str(csv_path)]
    assert main(argv) == 0
    assert len(calls) == 3
    rows = list(csv.DictReader(csv_path.open()))
    csv_path.write_text(csv_path.read_text().rsplit("\n", 2)[0] + "\n")   # drop the last row
    assert main(argv) == 0
    assert len(calls) == 4 and calls[-1].magnitude == float(rows[-1]["magnitude"])
    assert "1 run" in capsys.readouterr().out
    assert main([*argv, "--no-resume"]) == 0
    assert len(calls) == 7


def test_seeds_differ_per_case_and_reproduce():
    full = CampaignSpec()
    cases = full.cases()
    assert len(cases) >= 200
    seeds = [full.seed_of(c) for c in cases]
    assert len(set(seeds)) == len(seeds)
    assert seeds == [CampaignSpec().seed_of(c) for c in CampaignSpec().cases()]
    # a case's seed depends on the case and the campaign seed, not on the grid around it
    small = CampaignSpec(kinds=("stuck",), controllers=("afodst",))
    by_identity = dict(zip([c.identity for c in cases], seeds, strict=True))
    assert all(small.seed_of(c) == by_identity[c.identity] for c in small.cases())
    other = CampaignSpec(seed=1)
    assert all(other.seed_of(c) != s for c, s in zip(cases, seeds, strict=True))
    assert case_seed(0, "x") == case_seed(0, "x") != case_seed(0, "y")
    assert CampaignSpec(loads=(1,)).cases() == CampaignSpec(loads=(1.0,)).cases()


def test_the_runner_uses_the_case_seed(monkeypatch):
    seen = []

    def fake_run(p, controller, faults, duration_s, seed, meta=None):
        seen.append((seed, faults, duration_s, p.skip_mass_kg, controller.g))
        raise SimulationDiverged(0.5, "right rope tension (N)", 1e9)

    monkeypatch.setattr(campaign, "run", fake_run)
    spec = CampaignSpec(duration_s=3.0, window_s=1.0, controllers=("pid",),
                        kinds=("transmission",), sides=("left",),
                        magnitudes={"transmission": (0.3,)}, onsets_s=(1.5,), loads=(2.0,))
    (case,) = spec.cases()
    gains = PidGains(kp_tension=7.0)
    row = campaign.run_case((spec, case, gains))
    seed, faults, duration, mass, used = seen[0]
    assert seed == row["seed"] == spec.seed_of(case)
    assert used is gains and row["gains_id"] == campaign.gains_id(gains)
    assert [(f.actuator, f.kind, f.magnitude, f.start, f.stop) for f in faults] == \
        [("left", "transmission", 0.3, 1.5, 2.5)]
    assert duration == 3.0 and mass == pytest.approx(2 * 3.62)
    # a diverged run is a row outside the band with the error, not a crash
    assert row["within_regulation"] is False
    assert "diverged at t = 0.5000 s" in row["error"]
    assert math.isnan(row["max_ratio"])


@pytest.mark.parametrize("flags, flag", [
    (["--workers", "0"], "--workers"),
    (["--magnitudes", "efficiency=1.5"], "--magnitudes"),
    (["--magnitudes", "transmission=1.0"], "--magnitudes"),
    (["--magnitudes", "stuck=1"], "--magnitudes"),
    (["--kinds", "efficiency", "--magnitudes", "resistance=0.1"], "--magnitudes"),
    (["--magnitudes", "efficiency=a,b"], "--magnitudes"),
    (["--onsets", "11"], "--onsets"),
    (["--onsets", "-1"], "--onsets"),
    (["--duration", "3"], "--onsets"),          # the default onsets do not fit a 3 s run
    (["--kinds", "efficiency,bogus"], "--kinds"),
    (["--controllers", "pid,lqr"], "--controllers"),
    (["--controllers", ""], "--controllers"),
    (["--sides", "middle"], "--sides"),
    (["--loads", "0"], "--loads"),
    (["--window", "0"], "--window"),
    (["--window", "0.0004", "--onsets", "0.0101", "--duration", "0.02"], "--window"),
    (["--seed", "-3"], "--seed"),
    (["--scheduler", "http://localhost:8786"], "--scheduler"),
    (["--preset", "moon"], "--preset"),
    (["--workers", "two"], "--workers"),
])
def test_bad_flags_exit_2_with_one_line(flags, flag, tmp_path, capsys):
    try:
        code = main(["campaign", "--csv", str(tmp_path / "c.csv"), *flags])
    except SystemExit as e:        # argparse's own checks (choices, types)
        code = e.code
    assert code == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and flag in err
    assert not (tmp_path / "c.csv").exists()


def test_a_csv_that_is_no_campaign_table_is_refused_before_the_pool(tmp_path, monkeypatch,
                                                                      capsys):
    other = tmp_path / "other.csv"
    other.write_text("a,b\n1,2\n")
    def no_pool(scheduler, workers):
        raise AssertionError("the executor was made before the CSV was checked")
    monkeypatch.setattr(cli, "make_executor", no_pool)
    assert main(["campaign", "-q", "--csv", str(other)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--csv" in err and "not a campaign table" in err
    assert other.read_text() == "a,b\n1,2\n"


def test_missing_dask_is_one_line_naming_the_flag(monkeypatch):
    monkeypatch.setitem(sys.modules, "distributed", None)
    with pytest.raises(BadInput) as e:
        make_executor("local-cluster", 1)
    assert e.value.field == "--scheduler" and "pip install" in str(e.value)


def test_summary_matches_the_rows(tmp_path, capsys):
    out = tmp_path / "c.json"
    figs = tmp_path / "figs"
    code = main(["campaign", "--controllers", "pid,afsmc", "--kinds", "efficiency",
                 "--sides", "right", "--magnitudes", "1.0", "--onsets", "0.5,1.5",
                 "--duration", "3", "--window", "1", "--workers", "1",
                 "--csv", str(tmp_path / "c.csv"), "--json", str(out), "--figures", str(figs)])
    assert code == 0
    data = json.loads(out.read_text())
    rows = data["rows"]
    assert len(rows) == data["campaign"]["cases"] == 4
    assert [r["seed"] for r in rows] == [r["seed"] for r in
                                         campaign.read_table(tmp_path / "c.csv")]
    for name in ("pid", "afsmc"):
        mine = [r for r in rows if r["controller"] == name]
        s = data["summary"][name]
        assert s["cases"] == len(mine) == 2
        assert s["within_band"] == sum(r["within_regulation"] for r in mine)
        assert s["fraction_within_band"] == s["within_band"] / 2
        assert s["worst_max_ratio"] == max(r["max_ratio"] for r in mine)
        assert all(r["within_regulation"] == (r["max_ratio"] <= 0.1) for r in mine)
    printed = capsys.readouterr().out
    for name, s in data["summary"].items():
        assert f"{s['within_band']}/{s['cases']}" in printed and name in printed
    assert (figs / "campaign_right_load1.png").stat().st_size > 10_000


def test_summary_counts_diverged_and_out_of_band_cases():
    rows = [{"controller": "pid", "max_ratio": 0.05, "within_regulation": True, "error": ""},
            {"controller": "pid", "max_ratio": 0.15, "within_regulation": False, "error": ""},
            {"controller": "pid", "max_ratio": math.nan, "within_regulation": False,
             "error": "simulation diverged"},
            {"controller": "afodst", "max_ratio": 0.02, "within_regulation": True,
             "error": ""}]
    s = summarize(rows)
    assert s["pid"] == {"cases": 3, "within_band": 1, "diverged": 1,
                        "worst_max_ratio": 0.15, "fraction_within_band": 1 / 3}
    assert s["afodst"]["fraction_within_band"] == 1.0


def test_cli_gains_file_reaches_every_case(tmp_path, monkeypatch):
    seen = _cli_inline(monkeypatch, lambda task: task[2])
    gains = dataclasses.replace(PidGains(), kp_tension=1.25)
    path = tmp_path / "g.json"
    path.write_text(json.dumps({"controllers": {"pid": {"gains": dataclasses.asdict(gains)}}}))
    argv = ["campaign", "--controllers", "pid", "--kinds", "efficiency", "--sides", "left",
            "--magnitudes", "0.2,0.4", "--onsets", "0.5", "--duration", "2", "--window", "1",
            "--csv", str(tmp_path / "c.csv"), "--gains", str(path)]
    assert main(argv) == 0
    assert seen == [gains, gains]
    assert main([*argv[:-1], str(tmp_path / "missing.json")]) == 2
