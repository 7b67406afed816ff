"""Issue 14: every failure is a clear exit 2 or a clean exit 1. Bad input of any kind is refused
before anything runs, in one line naming the field; a run that fails while running writes what
it has and exits 1; nothing hangs; nothing is left behind (no partial file, no orphan process).
docs/robustness/probe.py tries the same classes as a user would, in processes of their own."""

import contextlib
import csv
import json
import math
import os
import shutil
import signal
import socket
import subprocess
import sys
import threading
import time
import tracemalloc
import uuid
import warnings
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

import twin
from twin import files
from twin.io.cli import main
from twin.plant.params import FIELDS, PRESETS, params_markdown
from twin.sim import runner
from twin.studies.campaign import CampaignSpec, read_table, run_campaign
from twin.studies.executors import make_executor

ROOT = Path(__file__).resolve().parent.parent
LAB = PRESETS["lab"]
HYPOTHESIS = settings(max_examples=150, deadline=None, derandomize=True, database=None,
                      suppress_health_check=[HealthCheck.too_slow,
                                             HealthCheck.function_scoped_fixture])
TIME_BOUND_S = 30          # an accepted generated run is at most 30 samples: seconds at most


@contextlib.contextmanager
def time_bound(seconds: float):
    """Fail (instead of hanging) if the block runs longer than ``seconds``."""
    def expired(*_):
        raise TimeoutError(f"no result within {seconds} s: a hang")
    previous = signal.signal(signal.SIGALRM, expired)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)


def one_line(err: str) -> str:
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1, lines
    assert "Traceback" not in err
    return lines[0]


# ---------------------------------------------------------------------------- generated input

# values of every kind a careless user types: numbers at and beyond the ranges, non-finite,
# text, booleans, tables
ODD = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.integers(-10**20, 10**20),
                st.sampled_from([0, 0.0, -1, 1e-300, 1e300, "", "12", True, False]),
                st.text(max_size=6), st.lists(st.integers(), max_size=2))


def mostly(valid: st.SearchStrategy, odd: st.SearchStrategy = ODD) -> st.SearchStrategy:
    """``valid`` 85 % of the time, else an odd value: several inputs drawn together are then
    all valid often enough that accepted runs are exercised too."""
    return st.integers(0, 99).flatmap(lambda i: odd if i < 15 else valid)


def plausible(name: str) -> st.SearchStrategy:
    """A value inside the field's range (small rope_segments: accepted runs stay short)."""
    meta = FIELDS[name].metadata
    low = meta["low"] if meta["low"] is not None else -meta["high"]
    if meta.get("int"):
        return st.integers(low, min(meta["high"], 4))
    return st.floats(low, meta["high"], exclude_min=meta["strict"])


FIELD_NAMES = sorted(FIELDS)
OVERRIDES = st.dictionaries(
    mostly(st.sampled_from(FIELD_NAMES), st.sampled_from(["warp", "mass"])),
    st.one_of(st.sampled_from(FIELD_NAMES).flatmap(plausible), ODD), max_size=3)


@st.composite
def overrides(draw):
    out = {}
    for name, value in draw(OVERRIDES).items():
        out[name] = draw(mostly(plausible(name), st.just(value))) if name in FIELDS else value
    return out


FAULT = st.fixed_dictionaries(
    {"actuator": mostly(st.sampled_from(["left", "right"]), st.just("up")),
     "kind": mostly(st.sampled_from(["efficiency", "resistance", "transmission", "stuck"]),
                    st.just("melt")),
     "start": mostly(st.floats(0, 0.01)), "stop": mostly(st.floats(0.01, 0.02))},
    optional={"magnitude": mostly(st.floats(0, 0.99)), "colour": st.just(1)})

SCENARIO = st.fixed_dictionaries(
    {"duration": mostly(st.floats(1e-3, 0.02))}, optional={
        "preset": mostly(st.sampled_from(["lab", "deep-shaft"])),
        "controller": mostly(st.sampled_from(["none", "pid", "afsmc", "afodst"]),
                             st.one_of(ODD, st.just("x:Y"))),
        "plant": mostly(st.sampled_from(["mujoco", "ode"])),
        "seed": mostly(st.integers(0, 2**63 - 1)),
        "condition": mostly(st.integers(1, 4), st.one_of(ODD, st.just(5))),
        "plant_overrides": overrides(),
        "faults": st.lists(FAULT, max_size=2),
        "bogus": ODD})


def toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return "nan" if math.isnan(v) else ("inf" if v > 0 else "-inf") if math.isinf(v) \
            else repr(v)
    if isinstance(v, int):
        return str(v) if -2**63 <= v < 2**63 else f'"{v}"'
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    raise TypeError(v)


def toml(data: dict) -> str:
    """TOML text of a generated scenario (tables and arrays of tables where they are dicts)."""
    lines = [f"{k} = {toml_value(v)}" for k, v in data.items() if not isinstance(v, dict)
             and not (isinstance(v, list) and v and isinstance(v[0], dict))]
    for k, v in data.items():
        if isinstance(v, dict):
            lines += [f"[{k}]"] + [f"{kk} = {toml_value(vv)}" for kk, vv in v.items()]
        elif isinstance(v, list) and v and isinstance(v[0], dict):
            for entry in v:
                lines += [f"[[{k}]]"] + [f"{kk} = {toml_value(vv)}" for kk, vv in entry.items()]
    return "\n".join(lines) + "\n"


FIELD_OF_SCENARIO = ("--scenario", "preset", "controller", "plant", "duration", "seed",
                     "condition", "plant_overrides", "faults", "bogus")


@HYPOTHESIS
@given(data=SCENARIO, binary=st.one_of(st.none(), st.binary(min_size=1, max_size=40)))
def test_generated_scenario_files_run_or_are_refused_in_one_line(tmp_path, capfd, data,
                                                                 binary):
    path = tmp_path / "s.toml"
    if binary is not None:
        path.write_bytes(binary)
    else:
        path.write_text(toml(data), encoding="utf-8")
    with time_bound(TIME_BOUND_S):
        code = main(["run", "--scenario", str(path)])
    out, err = capfd.readouterr()
    assert "Nan, Inf or huge value" not in out + err
    event(f"exit {code}")
    if code == 2:
        line = one_line(err)
        assert line.startswith("hoist-twin run: ")
        field = line.removeprefix("hoist-twin run: ").split(":")[0]
        assert field.startswith(FIELD_OF_SCENARIO), line
    else:
        assert code in (0, 1), err          # 1: accepted, then diverged (one line)
        if code == 1:
            assert "diverged" in one_line(err) or "controller failed" in err


API_PRESET = mostly(st.sampled_from(["lab", "deep-shaft"]))
API_FAULT = FAULT.map(lambda f: (f["actuator"], f["kind"], f.get("magnitude", 0.0), f["start"],
                                 f["stop"]))


@HYPOTHESIS
@given(name=API_PRESET, over=overrides(), fault=st.one_of(st.none(), API_FAULT),
       controller=mostly(st.sampled_from(["pid", "none", "afodst"])),
       duration=mostly(st.floats(1e-3, 0.02)), seed=mostly(st.integers(0, 9)),
       plant=mostly(st.sampled_from(["mujoco", "ode"])))
def test_generated_api_calls_run_or_raise_bad_input(capfd, name, over, fault, controller,
                                                    duration, seed, plant):
    with time_bound(TIME_BOUND_S):
        try:
            p = twin.preset(name, **{k: v for k, v in over.items() if isinstance(k, str)})
            faults = [twin.Fault(*fault)] if fault is not None else []
            r = twin.simulate(p, controller, faults=faults, duration_s=duration, seed=seed,
                              plant=plant)
        except twin.BadInput as e:
            assert e.field and str(e).startswith(e.field)
            event("refused")
            return
        except twin.SimulationFailed as e:
            assert e.rollout is not None and math.isfinite(e.time_s)
            event("failed while running")
            return
    assert r.samples_done == r.samples >= 1
    event("ran")
    assert "Nan, Inf or huge value" not in "".join(capfd.readouterr())


# ---------------------------------------------------------------------------- ranges and bounds

def test_every_parameter_has_a_documented_range_that_holds_both_presets():
    for name, f in FIELDS.items():
        assert f.metadata.get("high") is not None and f.metadata.get("low") is not None, name
    table = params_markdown()
    assert "| range |" in table and "| `timestep_s` | 0 | 0 | 0 or [1e-07, 0.1] |" in table
    for p in PRESETS.values():
        twin.plant.params.validate(p)


@pytest.mark.parametrize("call,field", [
    (lambda: twin.simulate(LAB, "pid", duration_s=1e9), "duration_s"),          # memory
    (lambda: twin.simulate(LAB, "pid", duration_s=1e-9), "duration_s"),         # no sample
    (lambda: twin.preset("lab", timestep_s=1e-9), "timestep_s"),                # steps/sample
    (lambda: twin.simulate(twin.preset("lab", rope_segments=16), "pid", duration_s=0.1),
     "params.rope_segments"),                                                   # auto step
    (lambda: twin.simulate(PRESETS["deep-shaft"].replace(rope_segments=64), "pid",
                           duration_s=18000.0), "duration_s"),                  # total steps
    (lambda: twin.simulate(LAB, "pid", faults=[twin.Fault("left", "resistance", 1e300, 0.1,
                                                          0.2)], duration_s=0.5),
     "faults[0].magnitude"),                                                    # the drive
    (lambda: twin.preset("lab", guide_friction_n=100.0), "guide_friction_n"),   # > m g
    (lambda: twin.preset("lab", load_offset_m=0.1), "load_offset_m"),           # > b / 2
    (lambda: twin.preset("deep-shaft", rope_ea_n=1e6), "rope_ea_n"),            # 24 % strain
    (lambda: twin.make_controller("afodst", twin.preset("lab", control_period_s=0.02)),
     "controller"),                                                             # no design
])
def test_resource_and_physical_bounds_are_refused_before_anything_runs(call, field):
    t0 = time.perf_counter()
    with pytest.raises(twin.BadInput) as e:
        call()
    assert e.value.field == field
    assert time.perf_counter() - t0 < 5.0


def test_the_memory_estimate_covers_the_measured_peak():
    """runner.run_bytes must not underestimate a run (it bounds what is accepted)."""
    def peak_per_sample(p, controller, plant, short, long):
        twin.simulate(p, controller, duration_s=short, plant=plant)
        peaks = []
        for d in (short, long):
            tracemalloc.start()
            twin.simulate(p, controller, duration_s=d, plant=plant)
            peaks.append(tracemalloc.get_traced_memory()[1])
            tracemalloc.stop()
        n = round((long - short) / p.control_period_s)
        return (peaks[1] - peaks[0]) / n
    for p, controller, plant, short, long in [(LAB, "afodst", "mujoco", 0.5, 1.5),
                                              (PRESETS["deep-shaft"], "afodst", "mujoco", 0.3, 0.9),
                                              (LAB, "pid", "ode", 0.1, 0.3)]:
        measured = peak_per_sample(p, controller, plant, short, long)
        assert runner.run_bytes(p, 1, plant) >= measured, (p.preset_name, plant, measured)


# ---------------------------------------------------------------------------- run-time guards

class _Commands:
    """Holds the measured currents, then commands ``value`` from ``at_s`` on."""

    def __init__(self, value, at_s=0.0, raises=False):
        self.value, self.at_s, self.raises = value, at_s, raises

    def reset(self):
        pass

    def step(self, t, y):
        if t >= self.at_s:
            if self.raises:
                raise ZeroDivisionError("boom")
            return self.value
        return y.current_a.copy()


@pytest.mark.parametrize("plant", ["mujoco", "ode"])
def test_a_failing_controller_ends_the_run_with_its_record(plant):
    for ctrl, words in [(_Commands(np.array([math.nan, 0.0]), 0.05), "non-finite left"),
                        (_Commands(None, 0.05, raises=True), "ZeroDivisionError: boom"),
                        (_Commands(np.zeros(3), 0.05), "two currents"),
                        # not converted: numpy would drop the imaginary part with a warning
                        # and parse the strings as numbers
                        (_Commands(np.array([1e-3j, 0.0]), 0.05), "two currents"),
                        (_Commands(["1", "2"], 0.05), "two currents"),
                        (_Commands(np.zeros((2, 1)), 0.05), "two currents")]:
        with warnings.catch_warnings():
            warnings.simplefilter("error")          # no ComplexWarning on the user's stderr
            with pytest.raises(twin.ControllerFailed, match=words) as e:
                twin.simulate(LAB, ctrl, duration_s=0.1, plant=plant)
        assert e.value.time_s == pytest.approx(0.05)
        assert e.value.rollout.samples_done == 50
        assert "\n" not in str(e.value)           # one line, also for an array's repr


class _Telemetry:
    """Declares a scalar telemetry key "x"; from ``at_s`` on its telemetry is ``bad``."""

    telemetry_keys = {"x": 1}

    def __init__(self, bad, at_s):
        self.bad, self.at_s = bad, at_s
        self.telemetry = {"x": 0.0}

    def reset(self):
        pass

    def step(self, t, y):
        self.telemetry = self.bad if t >= self.at_s else {"x": t}
        return y.current_a.copy()


@pytest.mark.parametrize("plant", ["mujoco", "ode"])
@pytest.mark.parametrize("bad, words", [({}, "lacks the key 'x'"),
                                        ({"x": np.zeros(3)}, "do not fit a scalar"),
                                        ({"x": "abc"}, "do not fit a scalar"),
                                        ({"x": {"y": 1}}, "do not fit a scalar"),
                                        (None, "cannot be read")])
def test_telemetry_unlike_its_keys_fails_the_run_at_that_sample_with_its_record(plant, bad,
                                                                               words):
    """Was a bare KeyError or ValueError once the run had ended, with no record."""
    with pytest.raises(twin.ControllerFailed, match=words) as e:
        twin.simulate(LAB, _Telemetry(bad, 0.05), duration_s=0.1, plant=plant)
    assert e.value.time_s == pytest.approx(0.05)
    r = e.value.rollout
    assert r.samples_done == 50
    np.testing.assert_array_equal(r.telemetry["x"][:50], np.arange(50) * 1e-3)


class _EditsItsMeasurement:
    """Holds the rotors, and halves the load-cell readings it was given, in place."""

    def __init__(self, edits):
        self.edits = edits

    def reset(self):
        pass

    def step(self, t, y):
        if self.edits:
            y.tension_n *= 0.5
        return y.current_a.copy()


@pytest.mark.parametrize("plant", ["mujoco", "ode"])
def test_a_controller_editing_its_measurement_changes_neither_record_nor_metrics(plant):
    runs = [twin.simulate(LAB, _EditsItsMeasurement(edits), duration_s=0.2, plant=plant)
            for edits in (False, True)]
    np.testing.assert_array_equal(runs[0].tension_n, runs[1].tension_n)
    assert runs[0].metrics() == runs[1].metrics()


EXITING_MODULE = """
import sys

class ExitInit:
    def __init__(self, model):
        sys.exit(4)

class ExitStep:
    def __init__(self, model):
        pass
    def reset(self):
        pass
    def step(self, t, y):
        sys.exit(5)

class RaiseReset:
    def __init__(self, model):
        pass
    def reset(self):
        raise RuntimeError("no reset")
    def step(self, t, y):
        return [0.0, 0.0]
"""


def test_a_user_controller_that_exits_or_fails_in_reset_is_no_exit_code_of_its_own(
        tmp_path, monkeypatch, capsys):
    """sys.exit() in user code is the user's failure (exit 2 before the run, exit 1 in it),
    not the process's exit code; a reset() that raises fails the run like step()."""
    (tmp_path / "exiting_ctrl.py").write_text(EXITING_MODULE)
    (tmp_path / "exiting_import.py").write_text("import sys\nsys.exit(3)\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    for name, code, words in [("exiting_import:X", 2, "--controller: cannot import"),
                              ("exiting_ctrl:ExitInit", 2, "--controller: exiting_ctrl"),
                              ("exiting_ctrl:ExitStep", 1, "step() raised SystemExit: 5"),
                              ("exiting_ctrl:RaiseReset", 1,
                               "reset() raised RuntimeError: no reset")]:
        assert main(["run", "-q", "--controller", name, "--duration", "0.01"]) == code, name
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and words in err, err
    with pytest.raises(twin.ControllerFailed, match="reset"):
        twin.simulate(LAB, "exiting_ctrl:RaiseReset", duration_s=0.01)


ROUND_TRIP = """
import pickle
from twin.errors import BadInput, ControllerFailed, SimulationDiverged, SimulationFailed
for e in (BadInput("faults[0].stop", "no sample"), SimulationDiverged(1.5, "x", 2.0),
          ControllerFailed(0.25, "step() raised"), SimulationFailed(1.0, "stopped")):
    back = pickle.loads(pickle.dumps(e))
    assert type(back) is type(e) and str(back) == str(e) and back.__dict__ == e.__dict__, e
print("ok")
"""


def test_the_errors_cross_process_boundaries_intact():
    """The errors pickle on their own, so a BadInput raised in a campaign's worker process
    reaches the caller as BadInput: it could not be unpickled, and the pool reported "a local
    worker process died". In a fresh interpreter: distributed, once imported (as in this
    test module), makes every exception picklable its own way (tblib)."""
    out = subprocess.run([sys.executable, "-c", ROUND_TRIP], capture_output=True, text=True,
                         env={**os.environ, "PYTHONPATH": str(Path(twin.__file__).parents[1])},
                         timeout=60)
    assert out.returncode == 0 and out.stdout.strip() == "ok", out.stderr[-500:]


@pytest.mark.parametrize("plant", ["mujoco", "ode"])
def test_a_huge_command_is_clipped_by_the_drive_and_never_reaches_mujoco(plant, capfd):
    lim = LAB.current_limit_a
    huge = twin.simulate(LAB, _Commands(np.array([1e300, -1e300])), duration_s=0.1,
                         plant=plant)
    at_limit = twin.simulate(LAB, _Commands(np.array([lim, -lim])), duration_s=0.1,
                             plant=plant)
    np.testing.assert_array_equal(huge.tension_n, at_limit.tension_n)
    assert "Nan, Inf or huge value" not in "".join(capfd.readouterr())


def test_an_ode_run_that_would_crawl_is_stopped(monkeypatch):
    """The adaptive solver's work per control period is bounded (a parameter set found by
    random search took > 20 s per period): past the bound the run fails with its record."""
    from twin.plant import ode_plant
    monkeypatch.setattr(ode_plant, "MAX_EVALUATIONS_PER_PERIOD", 10)
    with pytest.raises(twin.SimulationDiverged, match="work in one control period") as e:
        twin.simulate(LAB, "pid", duration_s=0.05, plant="ode")
    assert e.value.time_s < 0.05
    assert e.value.rollout.samples_done == round(e.value.time_s / LAB.control_period_s) + 1


def test_gains_of_the_wrong_types_are_refused(tmp_path):
    for gains in ({"kp_tension": "fast"}, {"kp_tension": math.nan}, {"ki_tension": True}):
        with pytest.raises(twin.BadInput, match="gains") as e:
            twin.make_controller("pid", LAB, gains)
        assert e.value.field == "gains"
    path = tmp_path / "g.json"
    path.write_text('{"controllers": {"afodst": {"gains": {"observer": {"alpha": [1, 2, 3]}}}}}')
    with pytest.raises(twin.BadInput, match="alpha must be a list of 2") as e:
        twin.make_controller("afodst", LAB, str(path), gains_field="--gains")
    assert e.value.field == "--gains"


@pytest.mark.parametrize("name, gains, words", [
    ("afodst", {"dsc": {"barrier_rad_s": 0.0}}, "dsc.barrier_rad_s must be > 0"),
    ("afodst", {"dsc": {"filter_time_s": 0.0}}, "dsc.filter_time_s must be > 0"),
    ("afodst", {"dsc": {"e2_scale_rad_s": -1.0}}, "dsc.e2_scale_rad_s must be > 0"),
    ("afodst", {"observer": {"p_x": 0.0}}, "observer.p_x must be > 0"),
    ("afodst", {"observer": {"indicator_time_s": -1.0}}, "indicator_time_s must be >= 0"),
    ("afodst", {"observer": "x"}, "observer must be a table"),
    ("afsmc", {"boundary_n": 0.0}, "boundary_n must be > 0"),
    ("afsmc", {"k_af": 0.0, "switch_gain_ratio": 1.0}, "k_af must be > 0"),
    ("pid", {"derivative_filter_s": -1e-3}, "derivative_filter_s must be >= 0")])
def test_gains_a_law_divides_by_are_refused_naming_the_gain(tmp_path, name, gains, words):
    """Were a ZeroDivisionError inside the run (barrier_rad_s), or a refusal naming
    --controller with "float division by zero" (p_x, filter_time_s)."""
    path = tmp_path / "g.json"
    path.write_text(json.dumps({"controllers": {name: {"gains": gains}}}))
    with pytest.raises(twin.BadInput, match=words) as e:
        twin.make_controller(name, LAB, str(path), gains_field="--gains")
    assert e.value.field == "--gains"


# ---------------------------------------------------------------------------- outputs

@pytest.mark.parametrize("flags,field", [
    (["--json", "{d}/missing/r.json"], "--json"), (["--json", "{d}"], "--json"),
    (["--trace", "{d}/missing/r.csv"], "--trace"), (["--record", "{d}"], "--record"),
    (["--json", "{d}/x", "--trace", "{d}/x"], "--trace"),
    (["--json", "{d}/x", "--record", "{d}/./x"], "--record"),
    (["--json", "-", "--trace", "-"], "--trace"), (["--json", "/sys/r.json"], "--json"),
    (["--json", "{d}/" + "n" * 300 + ".json"], "--json"),      # ENAMETOOLONG: an OSError
    (["--record", "{d}/" + "n" * 300 + "/r.rrd"], "--record"),
    (["--record", "{d}/r.txt"], "--record"), (["--record", "{d}/r"], "--record")])  # not .rrd
def test_output_paths_are_checked_before_the_run(tmp_path, capsys, monkeypatch, flags, field):
    def no_run(*args, **kwargs):
        raise AssertionError("the run started")
    monkeypatch.setattr(twin.api, "simulate", no_run)
    code = main(["run", "--duration", "0.1", *[f.format(d=tmp_path) for f in flags]])
    line = one_line(capsys.readouterr().err)
    assert code == 2 and line.startswith(f"hoist-twin run: {field}: ")
    assert list(tmp_path.iterdir()) == []


def test_a_failed_run_writes_its_outputs_up_to_the_failure(tmp_path, capsys, monkeypatch):
    monkeypatch.syspath_prepend(str(tmp_path))
    (tmp_path / "nanctl.py").write_text(
        "import numpy as np\n"
        "class C:\n"
        "    def __init__(self, model): pass\n"
        "    def reset(self): pass\n"
        "    def step(self, t, y):\n"
        "        return np.array([np.nan, 0.0]) if t >= 0.05 else y.current_a.copy()\n")
    out = tmp_path / "out"
    out.mkdir()
    code = main(["run", "--controller", "nanctl:C", "--duration", "0.2", "--json",
                 str(out / "r.json"), "--trace", str(out / "r.csv")])
    assert code == 1
    assert "--trace, --json hold the 50 samples" in one_line(capsys.readouterr().err)
    doc = json.loads((out / "r.json").read_text())
    assert doc["error_kind"] == "ControllerFailed" and doc["failed_at_s"] == pytest.approx(0.05)
    assert doc["samples"] == 50 and doc["planned_samples"] == 200
    assert doc["metrics"]["within_regulation"] is False
    assert len(list(csv.reader((out / "r.csv").open()))) == 51
    assert sorted(p.name for p in out.iterdir()) == ["r.csv", "r.json"]   # no temporary left


def test_an_output_with_the_longest_valid_name_is_written(tmp_path, capsys):
    """A 250-character file name is valid; its temporary (hidden, pid, tag) must fit in
    NAME_MAX too, or the outputs fail after the run, lost."""
    stem = str(tmp_path / ("n" * 245))
    outs = {"--json": stem + ".json", "--trace": stem + ".csv", "--record": stem + ".rrd"}
    assert main(["run", "-q", "--controller", "pid", "--duration", "0.01",
                 *[x for kv in outs.items() for x in kv]]) == 0, capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(Path(p).name
                                                                 for p in outs.values())
    assert json.loads(Path(outs["--json"]).read_text())["samples"] == 10
    with pytest.raises(twin.BadInput, match="NUL") as e:
        files.check_output_file("r\x00.json", "path")
    assert e.value.field == "path"


def test_an_output_is_replaced_whole_or_not_at_all(tmp_path):
    path = tmp_path / "keep.json"
    path.write_text("previous")
    with pytest.raises(RuntimeError), files.atomic_path(path) as tmp:
        tmp.write_text("half")
        raise RuntimeError("disk full")
    assert path.read_text() == "previous" and list(tmp_path.iterdir()) == [path]
    files.write_text(path, "new")
    assert path.read_text() == "new" and list(tmp_path.iterdir()) == [path]


# ---------------------------------------------------------------------------- processes

def _env(tag: str) -> dict[str, str]:
    return {**os.environ, "PYTHONPATH": str(ROOT), "HOIST_TEST_TAG": tag}


def _tagged(tag: str) -> list[int]:
    """Live processes whose environment carries ``tag`` (children inherit it)."""
    pids = []
    for d in Path("/proc").iterdir():
        with contextlib.suppress(OSError):
            if d.name.isdigit() and f"HOIST_TEST_TAG={tag}".encode() in \
                    (d / "environ").read_bytes().split(b"\0") and \
                    (d / "stat").read_text().split(") ")[-1].split()[0] != "Z":
                pids.append(int(d.name))
    return pids


def _kill_tagged(tag: str) -> None:
    for pid in _tagged(tag):
        with contextlib.suppress(OSError):
            os.kill(pid, signal.SIGKILL)


def _wait(predicate, timeout: float, step: float = 0.1) -> bool:
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        if predicate():
            return True
        time.sleep(step)
    return False


def _rows(path: Path) -> int:
    return max(0, len(path.read_text().splitlines()) - 1) if path.exists() else 0


KILL_GRID = ["--controllers", "pid", "--kinds", "stuck,efficiency", "--sides", "left,right",
             "--magnitudes", "efficiency=0.5", "--onsets", "0.1,0.2,0.3", "--window", "0.2",
             "--duration", "0.6"]                                          # 12 cases
KILL_SPEC = CampaignSpec(duration_s=0.6, window_s=0.2, controllers=("pid",),
                         kinds=("stuck", "efficiency"), sides=("left", "right"),
                         magnitudes={"efficiency": (0.5,), "stuck": (0.0,)},
                         onsets_s=(0.1, 0.2, 0.3))
METRICS = ("controller", "kind", "side", "magnitude", "onset_s", "seed", "rms_n", "max_ratio",
           "error")


def _table(path):
    return sorted(tuple(r[c] for c in METRICS) for r in read_table(path))


@pytest.fixture(scope="module")
def reference_rows():
    """The kill grid run uninterrupted, in threads of this process."""
    with ThreadPoolExecutor(2) as ex:
        rows = run_campaign(KILL_SPEC, ex)
    return sorted(tuple(r[c] for c in METRICS) for r in rows)


@pytest.mark.skipif(not Path("/proc/self/environ").exists(), reason="reads /proc")
def test_a_killed_campaign_leaves_no_orphan_and_resumes_to_the_same_table(tmp_path,
                                                                          reference_rows):
    tag = uuid.uuid4().hex
    path = tmp_path / "c.csv"
    p = subprocess.Popen([sys.executable, "-m", "twin", "campaign", *KILL_GRID, "--csv",
                          str(path)], env=_env(tag), stdout=subprocess.DEVNULL,
                         stderr=subprocess.DEVNULL)
    try:
        assert _wait(lambda: _rows(path) >= 2, 120), "the campaign did not start"
        assert len(_tagged(tag)) >= 3                          # the campaign and its workers
    finally:
        p.kill()
        p.wait()
    try:
        assert _wait(lambda: not _tagged(tag), 5.0), f"orphans: {_tagged(tag)}"
    finally:
        _kill_tagged(tag)
    done = _rows(path)
    assert 2 <= done < 12
    assert main(["campaign", *KILL_GRID, "--csv", str(path)]) == 0
    assert _table(path) == reference_rows                      # nothing lost, nothing twice


# -- Dask: real scheduler and worker processes on 127.0.0.1

distributed = pytest.importorskip("distributed")


def _port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@contextlib.contextmanager
def dask_cluster(tag: str, workers: int = 2, tls: dict | None = None):
    """``dask scheduler`` and ``dask worker`` processes (yields address and processes)."""
    dask = str(Path(sys.executable).with_name("dask"))
    port, proto = _port(), "tls" if tls else "tcp"
    address = f"{proto}://127.0.0.1:{port}"
    tls_args = [] if not tls else ["--tls-ca-file", tls["ca"], "--tls-cert", tls["cert"],
                                   "--tls-key", tls["key"]]
    quiet = {"stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL, "env": _env(tag)}
    procs = [subprocess.Popen([dask, "scheduler", "--host", "127.0.0.1", "--port", str(port),
                               "--no-dashboard", "--protocol", proto, *tls_args], **quiet)]
    try:
        assert _wait(lambda: socket.socket().connect_ex(("127.0.0.1", port)) == 0, 30)
        if workers:
            procs.append(subprocess.Popen([dask, "worker", address, "--nthreads", "1",
                                           "--nworkers", str(workers), "--host", "127.0.0.1",
                                           "--no-dashboard", *tls_args], **quiet))
        yield address, procs
    finally:
        for p in procs:
            p.kill()
            p.wait()
        _kill_tagged(tag)


def _children(tag: str, parent: int) -> list[int]:
    def ppid(pid):
        with contextlib.suppress(OSError, ValueError):
            return int(Path(f"/proc/{pid}/stat").read_text().split(") ")[-1].split()[1])
    return [pid for pid in _tagged(tag) if ppid(pid) == parent and
            b"resource_tracker" not in Path(f"/proc/{pid}/cmdline").read_bytes()]


def test_a_killed_dask_worker_is_replaced_and_the_campaign_completes(reference_rows):
    tag = uuid.uuid4().hex
    with dask_cluster(tag) as (address, procs):
        with make_executor(address, timeout=30) as ex:
            ex.client.wait_for_workers(2, timeout=60)
            done, killed = [0], []

            def progress(k, total):
                done[0] += k
                if not killed and done[0] >= 2:
                    victim = _children(tag, procs[1].pid)[0]      # a worker process
                    os.kill(victim, signal.SIGKILL)
                    killed.append(victim)
            rows = run_campaign(KILL_SPEC, ex, progress=progress)
    assert killed, "no worker was killed mid-campaign"
    assert sorted(tuple(r[c] for c in METRICS) for r in rows) == reference_rows


def test_a_lost_scheduler_ends_the_campaign_in_one_line_and_it_resumes(tmp_path,
                                                                       reference_rows):
    tag = uuid.uuid4().hex
    path = tmp_path / "c.csv"
    with dask_cluster(tag) as (address, procs):
        p = subprocess.Popen([sys.executable, "-m", "twin", "campaign", *KILL_GRID, "--csv",
                              str(path), "--scheduler", address], env=_env(tag),
                             stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        assert _wait(lambda: _rows(path) >= 2, 120), "the campaign did not start"
        procs[0].kill()
        t0 = time.monotonic()
        _, err = p.communicate(timeout=90)
        after = time.monotonic() - t0
    lines = [ln for ln in err.replace("\r", "\n").splitlines()
             if ln.strip() and "case/s" not in ln and "%|" not in ln]
    assert p.returncode == 1 and after < 60
    assert len(lines) == 1 and "Traceback" not in err, lines
    assert "lost the Dask scheduler" in lines[0] and "rerun the same command" in lines[0]
    assert main(["campaign", *KILL_GRID, "--csv", str(path)]) == 0
    assert _table(path) == reference_rows


def test_a_cluster_left_without_workers_ends_the_campaign(monkeypatch):
    from twin.studies import campaign, executors
    monkeypatch.setattr(executors, "NO_WORKERS_S", 1.0)
    monkeypatch.setattr(campaign, "HEALTH_CHECK_S", 0.5)
    tag = uuid.uuid4().hex
    with dask_cluster(tag, workers=1) as (address, procs):
        with make_executor(address, timeout=30) as ex:
            done = [0]

            def progress(k, total):
                done[0] += k
                if done[0] == 2:                  # every worker goes, none comes back
                    procs[1].kill()
                    _kill_tagged_children(tag, procs[0].pid)
            t0 = time.monotonic()
            with pytest.raises(twin.errors.JobInterrupted, match="no workers for 1 s"):
                run_campaign(KILL_SPEC, ex, progress=progress)
    assert time.monotonic() - t0 < 60


def _kill_tagged_children(tag: str, keep: int) -> None:
    """Every tagged process but ``keep`` (the scheduler) and this test's own."""
    for pid in _tagged(tag):
        if pid not in (keep, os.getpid()):
            with contextlib.suppress(OSError):
                os.kill(pid, signal.SIGKILL)


class _Server:
    """A TCP server on 127.0.0.1 that is not a Dask scheduler: it never answers
    (``silent``), or answers as an HTTP server would and hangs up (``http``)."""

    def __init__(self, kind: str):
        self.sock = socket.socket()
        self.sock.bind(("127.0.0.1", 0))
        self.sock.listen(4)
        self.sock.settimeout(0.1)
        self.kind, self.held, self.stop = kind, [], threading.Event()
        self.thread = threading.Thread(target=self.serve, daemon=True)
        self.thread.start()

    @property
    def address(self) -> str:
        return f"tcp://127.0.0.1:{self.sock.getsockname()[1]}"

    def serve(self):
        while not self.stop.is_set():
            try:
                c, _ = self.sock.accept()
            except OSError:
                continue
            if self.kind == "http":
                c.sendall(b"HTTP/1.1 400 Bad Request\r\nContent-Length: 0\r\n\r\n")
                c.close()
            else:
                self.held.append(c)

    def close(self):
        self.stop.set()
        self.thread.join()
        for c in self.held:
            c.close()
        self.sock.close()


@pytest.mark.parametrize("kind", ["silent", "http", "closed"])
def test_a_scheduler_address_without_a_dask_scheduler_is_bad_input(kind):
    server = _Server(kind) if kind != "closed" else None
    address = server.address if server else f"tcp://127.0.0.1:{_port()}"
    t0 = time.monotonic()
    try:
        with pytest.raises(twin.BadInput) as e:
            make_executor(address, timeout=2.0)
    finally:
        if server:
            server.close()
    assert e.value.field == "--scheduler" and time.monotonic() - t0 < 6.0


def test_a_scheduler_without_workers_is_bad_input():
    tag = uuid.uuid4().hex
    with dask_cluster(tag, workers=0) as (address, _):
        with pytest.raises(twin.BadInput, match="has no workers") as e:
            make_executor(address, timeout=2.0)
    assert e.value.field == "--scheduler"


@pytest.mark.skipif(shutil.which("openssl") is None, reason="needs openssl for a certificate")
def test_tls_addresses_use_dasks_security_configuration(tmp_path):
    import dask

    key, cert = tmp_path / "key.pem", tmp_path / "cert.pem"
    subprocess.run(["openssl", "req", "-x509", "-newkey", "rsa:2048", "-nodes", "-keyout",
                    str(key), "-out", str(cert), "-days", "1", "-subj", "/CN=127.0.0.1",
                    "-addext", "subjectAltName=IP:127.0.0.1"], check=True, capture_output=True)
    tls = {"ca": str(cert), "cert": str(cert), "key": str(key)}
    tag = uuid.uuid4().hex
    with dask_cluster(tag, workers=1, tls=tls) as (address, _):
        with pytest.raises(twin.BadInput, match="tls:// needs Dask's TLS configuration"):
            make_executor(address, timeout=5.0)
        with dask.config.set({"distributed.comm.tls.ca-file": tls["ca"],
                              "distributed.comm.tls.client.cert": tls["cert"],
                              "distributed.comm.tls.client.key": tls["key"]}):
            with make_executor(address, timeout=30.0) as ex:
                assert ex.submit(math.sqrt, 4.0).result(timeout=60) == 2.0


def test_the_local_cluster_listens_on_loopback_only():
    import psutil

    with make_executor("local-cluster", 1) as ex:
        assert ex.submit(math.sqrt, 9.0).result(timeout=60) == 3.0
        me = psutil.Process()
        listening = [c.laddr for proc in [me, *me.children(recursive=True)]
                     for c in proc.net_connections(kind="inet") if c.status == "LISTEN"]
    assert listening and all(addr.ip == "127.0.0.1" for addr in listening), listening


def test_a_trace_with_both_load_cells_slack_writes_inf_without_a_warning(tmp_path):
    """Positive feedback on the tension-only ropes: bounded (the current limit and the
    carriage travel), both load cells slack at times; the trace's dF/F_avg there is inf, as
    max_ratio counts it, and numpy prints no division warning on stderr."""
    gains = tmp_path / "g.json"
    gains.write_text('{"controllers": {"pid": {"gains": {"kp_tension": -50.0}}}}')
    trace = tmp_path / "r.csv"
    p = subprocess.run([sys.executable, "-m", "twin", "run", "--controller", "pid", "--gains",
                        str(gains), "--duration", "3", "--trace", str(trace), "--json",
                        str(tmp_path / "r.json"), "-q"], cwd=tmp_path, capture_output=True,
                       text=True, timeout=300, env={**os.environ, "PYTHONPATH": str(ROOT)})
    assert p.returncode == 0 and p.stderr == "", p.stderr
    rows = list(csv.DictReader(trace.open()))
    ratio = [r["tension_ratio"] for r in rows
             if float(r["tension_left_n"]) == 0.0 == float(r["tension_right_n"])]
    assert ratio and set(ratio) == {"inf"}
    m = json.loads((tmp_path / "r.json").read_text())["metrics"]
    assert m["max_ratio"] is None and not m["within_regulation"]     # inf: JSON null
