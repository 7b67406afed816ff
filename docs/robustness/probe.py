"""Robustness probe: bad inputs, run-time faults and kills, tried as a careless user would, each in
a process of its own; writes the outcome table of docs/robustness.md.

    python docs/robustness/probe.py [--jobs 2] [--only GROUP] [--markdown docs/robustness.md]
                                    [--json docs/robustness/probe.json] [--tree DIR]

(``--tree``: probe the source tree at DIR instead of this one, e.g. an export of an older
commit, to compare.)

Every case states what must happen and the probe records what did:

* ``exit 2``: a bad input refused before anything ran: exit code 2, one line on stderr that
  starts with ``hoist-twin`` (or, for the Python API, a ``BadInput``) and names the field, no
  traceback, no output file written;
* ``exit 1``: a failure while running (a diverging run, a failing controller, a lost scheduler
  or worker): exit code 1, one line, no traceback, and every output written and complete up to
  the failure (a ``--json`` with the error and its time, a ``--trace`` with one row per sample
  done, a campaign table that a rerun completes without duplicates);
* ``exit 0``: accepted (the controls: valid edge values, a huge but finite current command that
  the drive clips, a killed Dask worker the cluster replaces);
* ``hang``: no exit within the case's time bound (killed);
* ``orphan``: a process of the case still alive after its parent was killed;
* ``unclean``: anything else (wrong code, a traceback, more than one line, the field not named,
  an output missing or incomplete, MuJoCo's bad-control warning on the terminal).

The kills start real processes: a campaign on a local process pool and on a Dask LocalCluster,
and a Dask scheduler and worker processes on 127.0.0.1 (``dask scheduler``, ``dask worker``).
Timings are wall-clock on whatever machine runs the probe.
"""

from __future__ import annotations

import argparse
import contextlib
import csv
import dataclasses
import json
import os
import re
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import textwrap
import threading
import time
import uuid
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]        # the tree probed (--tree)
PYTHON = sys.executable
DASK = str(Path(PYTHON).with_name("dask"))
EXPECTED = ("exit 2", "exit 1", "exit 0")
OUTCOMES = ("exit 2", "exit 1", "exit 0", "hang", "orphan", "unclean")
BAD_CTRL = "Nan, Inf or huge value"


@dataclasses.dataclass
class Case:
    group: str
    name: str
    expect: str                                   # exit 2 | exit 1 | exit 0
    argv: list[str] | None = None                 # hoist-twin arguments
    code: str | None = None                       # Python API code (run under a wrapper)
    files: dict[str, str | bytes] = dataclasses.field(default_factory=dict)
    field: str | None = None                      # what an exit-2 line must name
    outputs: dict[str, str] = dataclasses.field(default_factory=dict)   # flag kind -> path
    timeout: float = 60.0
    custom: Callable[[Case, Path], Result] | None = None


@dataclasses.dataclass
class Result:
    outcome: str
    detail: str
    seconds: float


# ---------------------------------------------------------------------------- the cases

def scenario(text: str) -> dict[str, str]:
    return {"s.toml": textwrap.dedent(text)}


def run_sc(group: str, name: str, text: str, field: str, *extra: str, expect: str = "exit 2"
           ) -> Case:
    return Case(group, name, expect, ["run", "--scenario", "s.toml", *extra],
                files=scenario(text), field=field)


FAULT = """[[faults]]
actuator = "right"
kind = "{kind}"
magnitude = {magnitude}
start = {start}
stop = {stop}
"""


def fault_case(name: str, field: str, kind: str = "efficiency", magnitude: str = "0.5",
               start: str = "1.0", stop: str = "2.0", head: str = "duration = 3.0\n") -> Case:
    return run_sc("scenario faults", name, head + FAULT.format(kind=kind, magnitude=magnitude,
                                                             start=start, stop=stop), field)


def override(name: str, value: str, field: str | None = None, preset: str = "lab") -> Case:
    return run_sc("parameter values", f"{name} = {value}",
                  f'preset = "{preset}"\nduration = 0.05\n[plant_overrides]\n{name} = {value}\n',
                  field or f"plant_overrides.{name}")


def api(name: str, code: str, field: str | None, expect: str = "exit 2") -> Case:
    return Case("Python API", name, expect, code=textwrap.dedent(code), field=field)


USER_CONTROLLERS = '''
import numpy as np

class _Base:
    def __init__(self, model, gains=None):
        self.m = model
    def reset(self):
        pass

class NanAt(_Base):
    def step(self, t, y):
        return np.array([np.nan, 0.0]) if t >= 0.05 else y.current_a.copy()

class InfAt(_Base):
    def step(self, t, y):
        return np.array([0.0, -np.inf]) if t >= 0.05 else y.current_a.copy()

class Huge(_Base):
    def step(self, t, y):
        return np.array([1e300, -1e300])

class Raises(_Base):
    def step(self, t, y):
        if t >= 0.05:
            raise ZeroDivisionError("boom")
        return y.current_a.copy()

class Diverges(_Base):
    """Reports its own divergence (e.g. an observer state blowing up) at 0.05 s."""
    def step(self, t, y):
        if t >= 0.05:
            import twin
            raise twin.SimulationDiverged(t, "observer state", 1e12)
        return y.current_a.copy()

class WrongShape(_Base):
    def step(self, t, y):
        return np.zeros(3)

class Text(_Base):
    def step(self, t, y):
        return "fast"

class NoStep:
    def __init__(self, model):
        pass
    def reset(self):
        pass

class BadInit:
    def __init__(self, model):
        raise RuntimeError("cannot start")
'''


def cases() -> list[Case]:
    out: list[Case] = []
    add = out.append

    # -- scenario files: format -------------------------------------------------------------
    g = "scenario file"
    add(Case(g, "missing file", "exit 2", ["run", "--scenario", "nope.toml"], field="--scenario"))
    add(Case(g, "a directory", "exit 2", ["run", "--scenario", "."], field="--scenario"))
    add(Case(g, "binary (PNG bytes)", "exit 2", ["run", "--scenario", "s.toml"],
             files={"s.toml": b"\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR\xff\xfe"}, field="--scenario"))
    add(Case(g, "Latin-1 text", "exit 2", ["run", "--scenario", "s.toml"],
             files={"s.toml": 'preset = "lab"\n# \xfcber\n'.encode("latin-1")},
             field="--scenario"))
    add(Case(g, "UTF-16 text", "exit 2", ["run", "--scenario", "s.toml"],
             files={"s.toml": 'preset = "lab"\n'.encode("utf-16")}, field="--scenario"))
    add(Case(g, "not TOML", "exit 2", ["run", "--scenario", "s.toml"],
             files={"s.toml": "this is not toml\n"}, field="--scenario"))
    add(Case(g, "JSON instead of TOML", "exit 2", ["run", "--scenario", "s.toml"],
             files={"s.toml": '{"preset": "lab"}\n'}, field="--scenario"))
    add(Case(g, "UTF-8 BOM", "exit 2", ["run", "--scenario", "s.toml"],
             files={"s.toml": '\ufeffpreset = "lab"\n'}, field="--scenario"))
    add(Case(g, "empty file (control: the defaults, 0.05 s)", "exit 0",
             ["run", "--scenario", "s.toml", "--duration", "0.05"], files={"s.toml": ""}))

    # -- scenario files: keys and types -----------------------------------------------------
    g = "scenario keys and types"
    for name, text, field in [
        ("unknown top-level key", 'bogus = 1\n', "bogus"),
        ("preset unknown", 'preset = "moon"\n', "preset"),
        ("preset a number", 'preset = 3\n', "preset"),
        ("controller unknown", 'controller = "magic"\n', "controller"),
        ("controller a list", 'controller = ["pid"]\n', "controller"),
        ("plant unknown", 'plant = "lego"\n', "plant"),
        ("duration a string", 'duration = "long"\n', "duration"),
        ("duration a boolean", 'duration = true\n', "duration"),
        ("duration nan", 'duration = nan\n', "duration"),
        ("duration inf", 'duration = inf\n', "duration"),
        ("duration negative", 'duration = -1.0\n', "duration"),
        ("duration zero", 'duration = 0.0\n', "duration"),
        ("duration 1e-9 s", 'duration = 1e-9\n', "duration"),
        ("duration 0.0004 s (below one sample)", 'duration = 0.0004\n', "duration"),
        ("duration 1e9 s (memory)", 'duration = 1e9\n', "duration"),
        ("duration 1e5 s (memory)", 'duration = 1e5\n', "duration"),
        ("seed negative", 'seed = -1\n', "seed"),
        ("seed a float", 'seed = 1.5\n', "seed"),
        ("seed a string", 'seed = "0"\n', "seed"),
        ("condition 5", 'condition = 5\n', "condition"),
        ("condition a string", 'condition = "2"\n', "condition"),
        ("plant_overrides not a table", 'plant_overrides = 3\n', "plant_overrides"),
        ("faults not an array", 'faults = 3\n', "faults"),
        ("faults entry not a table", 'faults = [1]\n', "faults[0]"),
        ("a date value", 'duration = 1979-05-27\n', "duration"),
    ]:
        add(run_sc(g, name, text, field))
    add(run_sc(g, "seed 2^63-1 (control)", 'seed = 9223372036854775807\nduration = 0.05\n',
               "", expect="exit 0"))

    # -- operations: [profile] and [[events]] ------------------------------------------------
    g = "profiles and events"
    head = 'duration = 3.0\n'
    for name, text, field in [
        ("profile not a table", 'profile = 3\n', "profile"),
        ("profile kind unknown", '[profile]\nkind = "zigzag"\n', "profile.kind"),
        ("profile unknown key", '[profile]\nbogus = 1\n', "profile.bogus"),
        ("profile speed negative", '[profile]\nspeed_m_s = -0.1\n', "profile.speed_m_s"),
        ("profile accel zero", '[profile]\naccel_m_s2 = 0.0\n', "profile.accel_m_s2"),
        ("s-curve jerk nan", '[profile]\nkind = "s-curve"\njerk_m_s3 = nan\n',
         "profile.jerk_m_s3"),
        ("trip past the sheave (10 m on 2.5 m of rope)", '[profile]\ndistance_m = 10.0\n',
         "profile.distance_m"),
        ("distance a string", '[profile]\ndistance_m = "far"\n', "profile.distance_m"),
        ("table times not increasing",
         '[profile]\nkind = "table"\ntime_s = [0.0, 2.0, 1.0]\nposition_m = [0.0, 0.1, 0.2]\n',
         "profile.time_s"),
        ("table arrays of different lengths",
         '[profile]\nkind = "table"\ntime_s = [0.0, 1.0, 2.0]\nposition_m = [0.0, 0.1]\n',
         "profile.time_s"),
        ("table csv missing", '[profile]\nkind = "table"\ncsv = "nope.csv"\n', "profile.csv"),
        ("events not an array", 'events = 3\n', "events"),
        ("event kind unknown", '[[events]]\nkind = "earthquake"\ntime = 1.0\n',
         "events[0].kind"),
        ("estop after the run", '[[events]]\nkind = "estop"\ntime = 9.0\ndecel_m_s2 = 1.0\n',
         "events[0].time"),
        ("estop deceleration negative",
         '[[events]]\nkind = "estop"\ntime = 1.0\ndecel_m_s2 = -1.0\n',
         "events[0].decel_m_s2"),
        ("load stop before start",
         '[[events]]\nkind = "load"\nstart = 2.0\nstop = 1.0\nmass_kg = 1.0\n',
         "events[0].stop"),
        ("unloading more than the skip",
         '[[events]]\nkind = "load"\nstart = 1.0\nstop = 2.0\nmass_kg = -100.0\n',
         "events[0].mass_kg"),
    ]:
        add(run_sc(g, name, head + text, field))
    add(run_sc(g, "lowering with an estop and a load (control)",
               head + '[profile]\nkind = "s-curve"\ndistance_m = -1.0\njerk_m_s3 = 0.2\n'
               '[[events]]\nkind = "estop"\ntime = 2.0\ndecel_m_s2 = 0.2\n'
               '[[events]]\nkind = "load"\nstart = 0.1\nstop = 0.4\nmass_kg = 0.5\n', "",
               expect="exit 0"))

    # -- parameter values -------------------------------------------------------------------
    for name, value in [("skip_mass_kg", "-1.0"), ("skip_mass_kg", "0.0"),
                        ("skip_mass_kg", "1e30"), ("skip_mass_kg", "nan"),
                        ("skip_mass_kg", "inf"), ("skip_mass_kg", '"heavy"'),
                        ("skip_mass_kg", "true"), ("rope_ea_n", "1e30"), ("rope_ea_n", "1e-3"),
                        ("rope_linear_density_kg_m", "1e-30"), ("sheave_inertia_kg_m2", "1e-30"),
                        ("motor_inertia_kg_m2", "1e-30"), ("link_stiffness_n_m", "1e300"),
                        ("gravity_m_s2", "0.0"), ("catenary_angle_deg", "120.0"),
                        ("catenary_angle_deg", "0.0"), ("gearbox_ratio", "0.0"),
                        ("current_limit_a", "0.0"), ("drum_radius_mismatch", "0.5"),
                        ("rope_segments", "0"), ("rope_segments", "1000"), ("rope_segments", "1.5"),
                        ("motor_pole_pairs", "0"), ("encoder_counts_per_rev", "-1"),
                        ("timestep_s", "1e-9"), ("timestep_s", "-1e-4"), ("timestep_s", "0.001"),
                        ("timestep_s", "3e-4"), ("control_period_s", "1e-9"),
                        ("control_period_s", "10.0"), ("hoist_speed_m_s", "1000.0"),
                        ("vertical_rope_length_m", "1e6"), ("no_such_param", "1.0")]:
        add(override(name, value))
    g = "parameter combinations"
    add(run_sc(g, "hoist distance >= rope length",
               '[plant_overrides]\nhoist_distance_m = 3.0\n', "plant_overrides.hoist_distance_m",
               "--duration", "0.05"))
    add(run_sc(g, "load offset beyond half the rope spacing",
               '[plant_overrides]\nload_offset_m = 0.15\n', "plant_overrides.load_offset_m",
               "--duration", "0.05"))
    add(run_sc(g, "winding noise band inverted",
               '[plant_overrides]\nwinding_noise_low_hz = 8.0\nwinding_noise_high_hz = 5.0\n',
               "plant_overrides.winding_noise_high_hz", "--duration", "0.05"))
    add(run_sc(g, "winding noise above Nyquist",
               '[plant_overrides]\ncontrol_period_s = 0.01\nwinding_noise_high_hz = 80.0\n',
               "plant_overrides.winding_noise_high_hz", "--duration", "0.05"))
    add(run_sc(g, "16 rope segments on the 2.5 m lab rope (3258 steps per sample)",
               '[plant_overrides]\nrope_segments = 16\n', "plant_overrides.rope_segments"))
    add(run_sc(g, "stiff and light everywhere (steps per sample)",
               '[plant_overrides]\nrope_ea_n = 1e10\nrope_linear_density_kg_m = 1e-4\n'
               'attachment_mass_kg = 1e-3\nlink_stiffness_n_m = 1e11\n', "plant_overrides"))
    add(run_sc(g, "the whole rope wound in but 10 um (2929 steps per sample)",
               '[plant_overrides]\nhoist_distance_m = 2.49999\n',
               "plant_overrides.hoist_distance_m"))
    add(run_sc(g, "all but 1 mm wound in (control: 293 steps per sample, 0.05 s)",
               '[plant_overrides]\nhoist_distance_m = 2.499\n', "", "--duration", "0.05",
               expect="exit 0"))
    add(run_sc(g, "physics steps beyond 1e9 (deep shaft, 64 segments, 5 h)",
               'preset = "deep-shaft"\nduration = 18000.0\n[plant_overrides]\nrope_segments = 64\n',
               "duration"))
    add(run_sc(g, "observer too fast for a 20 ms sample (AFODST design)",
               '[plant_overrides]\ncontrol_period_s = 0.02\n', "controller",
               "--duration", "0.2"))
    add(run_sc(g, "4 segments on the lab rope (control: 672 steps per sample)",
               '[plant_overrides]\nrope_segments = 4\n', "", "--duration", "0.02",
               expect="exit 0"))

    # -- faults -------------------------------------------------------------------------------
    add(fault_case("resistance 1e300 N m", "faults[0].magnitude", "resistance", "1e300"))
    add(fault_case("resistance beyond the drive's peak torque", "faults[0].magnitude",
                   "resistance", "10.0"))
    add(fault_case("resistance negative", "faults[0].magnitude", "resistance", "-0.1"))
    add(fault_case("efficiency 1.5", "faults[0].magnitude", "efficiency", "1.5"))
    add(fault_case("efficiency nan", "faults[0].magnitude", "efficiency", "nan"))
    add(fault_case("transmission 1.0", "faults[0].magnitude", "transmission", "1.0"))
    add(fault_case("magnitude a string", "faults[0].magnitude", "efficiency", '"big"'))
    add(fault_case("start negative", "faults[0].start", start="-1.0"))
    add(fault_case("stop before start", "faults[0].stop", start="2.0", stop="1.0"))
    add(fault_case("window beyond the run", "faults[0].stop", stop="5.0"))
    add(fault_case("start inf", "faults[0].start", start="inf"))
    add(fault_case("kind unknown", "faults[0].kind", "melted"))
    add(run_sc("scenario faults", "actuator unknown",
               'duration = 3.0\n[[faults]]\nactuator = "middle"\nkind = "stuck"\nstart = 1.0\n'
               'stop = 2.0\n', "faults[0].actuator"))
    add(run_sc("scenario faults", "a key missing",
               'duration = 3.0\n[[faults]]\nactuator = "left"\nkind = "stuck"\nstart = 1.0\n',
               "faults[0].stop"))
    add(run_sc("scenario faults", "an unknown key",
               'duration = 3.0\n[[faults]]\nactuator = "left"\nkind = "stuck"\nstart = 1.0\n'
               'stop = 2.0\ncolour = "red"\n', "faults[0].colour"))

    # -- command-line flags -------------------------------------------------------------------
    g = "command-line flags"
    for argv, field in [
        (["run", "--duration", "nan"], "--duration"), (["run", "--duration", "inf"], "--duration"),
        (["run", "--duration", "-1"], "--duration"), (["run", "--duration", "0"], "--duration"),
        (["run", "--duration", "1e9"], "--duration"),
        (["run", "--duration", "0.0004"], "--duration"),
        (["run", "--duration", "soon"], "--duration"), (["run", "--seed", "-1"], "--seed"),
        (["run", "--seed", "x"], "--seed"), (["run", "--condition", "7"], "--condition"),
        (["run", "--plant", "lego"], "--plant"), (["run", "--preset", "moon"], "--preset"),
        (["run", "--controller", "magic"], "--controller"),
        (["run", "--controller", "os.path:join"], "--controller"),
        (["run", "--controller", "no_such_module:X"], "--controller"),
        (["run", "--controller", "math:pi"], "--controller"),
        (["run", "--controller", "json:JSONDecoder"], "--controller"),
        (["run", "--controller", "userctl:NoStep"], "--controller"),
        (["run", "--controller", "userctl:BadInit"], "--controller"),
        (["run", "--controller", ":"], "--controller"),
        (["run", "--bogus-flag"], "--bogus-flag"),
        (["modes", "--segments", "0"], "--segments"),
        (["modes", "--segments", "1000"], "--segments"),
        (["export-mjcf", "--segments", "300"], "--segments"),
        (["table2", "--duration", "0"], "--duration"),
        (["table2", "--duration", "1e9"], "--duration"),
        (["table2", "--duration", "nan"], "--duration"), (["table2", "--seed", "-3"], "--seed"),
        (["tune", "--budget", "0"], "--budget"), (["tune", "--budget", "1000000000"], "--budget"),
        (["validate", "--preset", "moon"], "--preset"),
    ]:
        add(Case(g, " ".join(argv), "exit 2", argv, files={"userctl.py": USER_CONTROLLERS},
                 field=field))

    # -- gains files ------------------------------------------------------------------------
    g = "gains files"
    for name, content, field in [
        ("missing file", None, "--gains"),
        ("binary", b"\x00\xff\xfe\x00", "--gains"),
        ("not JSON", "gains: fast\n", "--gains"),
        ("a JSON list", "[1, 2, 3]\n", "--gains"),
        ("controllers a list", '{"controllers": []}\n', "--gains"),
        ("no entry for the controller", '{"controllers": {}}\n', "--gains"),
        ("entry without gains", '{"controllers": {"afodst": {"x": 1}}}\n', "--gains"),
        ("gains a number", '{"controllers": {"afodst": {"gains": 5}}}\n', "--gains"),
        ("nested gains of the wrong shape", '{"controllers": {"afodst": {"gains": {"dsc": 5}}}}\n',
         "--gains"),
        ("an unknown gain", '{"controllers": {"afodst": {"gains": {"warp": 9}}}}\n', "--gains"),
        ("a gain as text", '{"controllers": {"afodst": {"gains": {"dsc": {"sigma1": "fast"}}}}}\n',
         "--gains"),
        ("a gain NaN", '{"controllers": {"afodst": {"gains": {"dsc": {"sigma1": NaN}}}}}\n',
         "--gains"),
        ("a tuple gain of 3 values",
         '{"controllers": {"afodst": {"gains": {"observer": {"alpha": [1, 2, 3]}}}}}\n', "--gains"),
        ("a boolean gain as 1",
         '{"controllers": {"afodst": {"gains": {"share_weighted_compensation": 1}}}}\n', "--gains"),
    ]:
        files = {} if content is None else {"g.json": content}
        add(Case(g, name, "exit 2", ["run", "--gains", "g.json", "--duration", "0.05"],
                 files=files, field=field))
    add(Case(g, "gains for a controller without gains", "exit 2",
             ["run", "--controller", "none", "--gains", "g.json"],
             files={"g.json": '{"controllers": {}}\n'}, field="--gains"))

    # -- output paths -------------------------------------------------------------------------
    g = "output paths"
    for argv, field in [
        (["run", "--json", "nodir/r.json"], "--json"), (["run", "--json", "."], "--json"),
        (["run", "--json", "/sys/r.json"], "--json"),
        (["run", "--trace", "nodir/r.csv"], "--trace"),
        (["run", "--trace", "."], "--trace"), (["run", "--record", "nodir/r.rrd"], "--record"),
        (["run", "--record", "."], "--record"),
        (["run", "--json", "x", "--trace", "x"], "--trace"),
        (["run", "--json", "x", "--record", "./x"], "--record"),
        (["run", "--json", "-", "--trace", "-"], "--trace"),
        (["params", "--json", "nodir/p.json"], "--json"),
        (["modes", "--json", "."], "--json"),
        (["export-mjcf", "-o", "nodir/m.xml"], "--output"),
        (["table2", "--markdown", "."], "--markdown"),
        (["table2", "--figures", "f.txt"], "--figures"),
        (["table2", "--json", "a", "--markdown", "a"], "--markdown"),
        (["tune", "--output", "."], "--output"),
        (["campaign", "--csv", "."], "--csv"), (["campaign", "--csv", "nodir/c.csv"], "--csv"),
        (["campaign", "--json", "c.csv", "--csv", "c.csv"], "--json"),
        (["campaign", "--figures", "f.txt"], "--figures"),
        (["validate", "--json", "nodir/v.json"], "--json"),
        (["bench", "--json", "."], "--json"),
    ]:
        add(Case(g, " ".join(argv), "exit 2", argv, files={"f.txt": "a file\n"}, field=field,
                 timeout=30))

    # -- Python API ---------------------------------------------------------------------------
    P = 'p = twin.preset("lab")\n'
    for name, code, field in [
        ("preset unknown", 'twin.preset("moon")', "preset"),
        ("preset a number", "twin.preset(3)", "preset"),
        ("preset override unknown", 'twin.preset("lab", warp=9)', "warp"),
        ("preset override negative mass", 'twin.preset("lab", skip_mass_kg=-1)', "skip_mass_kg"),
        ("preset override NaN", 'twin.preset("lab", rope_ea_n=float("nan"))', "rope_ea_n"),
        ("preset override a string", 'twin.preset("lab", rope_segments="4")', "rope_segments"),
        ("replace with 1e-9 s step", P + "p.replace(timestep_s=1e-9)", "timestep_s"),
        ("PlantParams built directly, bad mass",
         "twin.simulate(twin.PlantParams(skip_mass_kg=-3.0), 'pid', duration_s=0.05)",
         "params.skip_mass_kg"),
        ("params not a parameter set", "twin.simulate('lab', 'pid')", "params"),
        ("Fault kind unknown", 'twin.Fault("left", "melted", 0.1, 1, 2)', "fault.kind"),
        ("Fault actuator unknown", 'twin.Fault("up", "stuck", 0, 1, 2)', "fault.actuator"),
        ("Fault magnitude a string", 'twin.Fault("left", "efficiency", "x", 1, 2)',
         "fault.magnitude"),
        ("Fault resistance 1e300 in a run",
         P + 'twin.simulate(p, "pid", faults=[twin.Fault("left", "resistance", 1e300, 0.1, 0.2)],'
         ' duration_s=0.5)', "faults[0].magnitude"),
        ("Fault window outside the run",
         P + 'twin.simulate(p, "pid", faults=[twin.Fault("left", "stuck", 0, 1, 20)], '
         'duration_s=2)', "faults[0].stop"),
        ("faults not Faults", P + 'twin.simulate(p, "pid", faults=[1], duration_s=0.1)',
         "faults[0]"),
        ("faults a string", P + 'twin.simulate(p, "pid", faults="stuck", duration_s=0.1)',
         "faults"),
        ("duration 1e9 s", P + 'twin.simulate(p, "pid", duration_s=1e9)', "duration_s"),
        ("duration 1e-9 s", P + 'twin.simulate(p, "pid", duration_s=1e-9)', "duration_s"),
        ("duration NaN", P + 'twin.simulate(p, "pid", duration_s=float("nan"))', "duration_s"),
        ("duration a string", P + 'twin.simulate(p, "pid", duration_s="12")', "duration_s"),
        ("seed negative", P + 'twin.simulate(p, "pid", seed=-1, duration_s=0.1)', "seed"),
        ("seed a float", P + 'twin.simulate(p, "pid", seed=1.5, duration_s=0.1)', "seed"),
        ("plant unknown", P + 'twin.simulate(p, "pid", plant="lego", duration_s=0.1)', "plant"),
        ("controller an int", P + "twin.simulate(p, 5, duration_s=0.1)", "controller"),
        ("controller without step()", P + "twin.simulate(p, object(), duration_s=0.1)",
         "controller"),
        ("make_controller unknown", P + 'twin.make_controller("magic", p)', "controller"),
        ("make_controller gains text", P + 'twin.make_controller("pid", p, {"kp_tension": "x"})',
         "gains"),
        ("make_controller gains NaN",
         P + 'twin.make_controller("pid", p, {"kp_tension": float("nan")})', "gains"),
        ("make_controller gains of another controller",
         P + 'from controllers.pid import PidGains\n'
         'twin.make_controller("afodst", p, PidGains())', "gains"),
        ("Simulation step NaN current",
         P + 'sim = twin.Simulation(p, duration_s=0.1)\nsim.reset()\nsim.step([float("nan"), 0])',
         "currents"),
        ("Simulation step 3 currents",
         P + "sim = twin.Simulation(p, duration_s=0.1)\nsim.reset()\nsim.step([0, 0, 0])",
         "currents"),
        ("Simulation reset seed negative",
         P + "sim = twin.Simulation(p, 'pid', duration_s=0.1)\nsim.reset(seed=-2)", "seed"),
        ("Scenario from_dict bad", 'twin.Scenario.from_dict({"duration": -1})', "duration"),
        ("Scenario from_toml binary-ish", 'twin.Scenario.from_toml("\\x00\\x01")', "scenario"),
    ]:
        add(api(name, code, field))
    add(api("Simulation step 1e300 A (control: clipped by the drive)",
            P + "sim = twin.Simulation(p, duration_s=0.05)\nsim.reset()\n"
            "while not sim.done:\n    sim.step([1e300, -1e300])", None, expect="exit 0"))

    # -- run-time faults ----------------------------------------------------------------------
    g = "run-time faults"
    outs = ["--json", "r.json", "--trace", "r.csv", "--record", "r.rrd"]
    files = {"userctl.py": USER_CONTROLLERS}
    for name, ctrl in [("controller returns NaN at 0.05 s", "userctl:NanAt"),
                       ("controller returns -inf at 0.05 s", "userctl:InfAt"),
                       ("controller raises at 0.05 s", "userctl:Raises"),
                       ("controller reports a divergence at 0.05 s", "userctl:Diverges"),
                       ("controller returns 3 currents", "userctl:WrongShape"),
                       ("controller returns text", "userctl:Text")]:
        for plant in ("mujoco", "ode"):
            add(Case(g, f"{name} ({plant})", "exit 1",
                     ["run", "--controller", ctrl, "--plant", plant, "--duration", "0.2", *outs],
                     files=files, outputs={"json": "r.json", "trace": "r.csv", "record": "r.rrd"}))
    # Positive feedback no longer diverges since the ropes are tension-only (issue 12): the
    # drive's current limit and the carriage's travel bound it (lab, 3 s: one rope slack for
    # 2.2 s, the other at 613 N, 34.5 x static). A control, not a failure.
    for plant in ("mujoco", "ode"):
        add(Case(g, f"PID with a negative tension gain (control: bounded, ropes slack; {plant})",
                 "exit 0", ["run", "--controller", "pid", "--gains", "g.json", "--plant", plant,
                            "--duration", "3", *outs],
                 files={"g.json": '{"controllers": {"pid": {"gains": {"kp_tension": -50.0}}}}'},
                 timeout=120))
    add(Case(g, "controller commands 1e300 A (control: clipped, no MuJoCo warning)", "exit 0",
             ["run", "--controller", "userctl:Huge", "--duration", "0.2", "--json", "r.json"],
             files=files))
    add(Case(g, "campaign case with a failing controller (control: a row with its error)",
             "exit 0", ["campaign", "--controllers", "userctl:Raises", "--kinds", "stuck",
                        "--sides", "left", "--onsets", "0.1", "--window", "0.1", "--duration",
                        "0.2", "--workers", "1", "--csv", "c.csv"], files=files, timeout=120))

    # -- campaign specs -----------------------------------------------------------------------
    g = "campaign specs"
    base = ["campaign", "--csv", "c.csv"]
    for argv, field in [
        (["--workers", "0"], "--workers"), (["--workers", "100000"], "--workers"),
        (["--magnitudes", "resistance=1e300"], "--magnitudes"),
        (["--magnitudes", "efficiency=1.5"], "--magnitudes"),
        (["--magnitudes", "efficiency=nan"], "--magnitudes"),
        (["--duration", "1e9"], "--duration"), (["--duration", "0"], "--duration"),
        (["--window", "-1"], "--window"), (["--onsets", "nan"], "--onsets"),
        (["--onsets", "100"], "--onsets"), (["--loads", "0"], "--loads"),
        (["--loads", "1e9"], "--loads"), (["--kinds", "melted"], "--kinds"),
        (["--sides", "middle"], "--sides"), (["--controllers", "magic"], "--controllers"),
        (["--onsets", ",".join(str(0.001 * i) for i in range(4000)), "--window", "0.1"],
         "--onsets"),
        (["--seed", "-1"], "--seed"),
        (["--scheduler", "http://127.0.0.1:80"], "--scheduler"),
        (["--scheduler", "tcp://127.0.0.1:notaport"], "--scheduler"),
        (["--gains", "g.json"], "--gains"),
    ]:
        add(Case(g, " ".join(argv)[:60], "exit 2", base + argv, files={"g.json": "[]"},
                 field=field))
    add(Case(g, "--csv is a binary file", "exit 2", base,
             files={"c.csv": b"\x00\xff\xfe\x00\x89"}, field="--csv"))
    add(Case(g, "--csv is another table", "exit 2", base,
             files={"c.csv": "a,b\n1,2\n"}, field="--csv"))

    # -- Dask schedulers, kills ---------------------------------------------------------------
    g = "Dask schedulers"
    add(Case(g, "--scheduler: nothing listens", "exit 2", None, field="--scheduler",
             custom=scheduler_case("closed"), timeout=30))
    add(Case(g, "--scheduler: an HTTP server", "exit 2", None, field="--scheduler",
             custom=scheduler_case("http"), timeout=30))
    add(Case(g, "--scheduler: a server that never answers", "exit 2", None, field="--scheduler",
             custom=scheduler_case("silent"), timeout=30))
    add(Case(g, "--scheduler: a server that answers garbage", "exit 2", None, field="--scheduler",
             custom=scheduler_case("garbage"), timeout=30))
    add(Case(g, "--scheduler: no such host", "exit 2", None, field="--scheduler",
             custom=scheduler_case("nohost"), timeout=30))
    add(Case(g, "--scheduler tls:// without TLS configuration", "exit 2", None,
             field="--scheduler", custom=scheduler_case("tls-unconfigured"), timeout=60))
    add(Case(g, "--scheduler tls:// with Dask's TLS configuration (control)", "exit 0", None,
             custom=scheduler_case("tls"), timeout=180))
    add(Case(g, "--scheduler: a Dask scheduler without workers", "exit 2", None,
             field="--scheduler", custom=scheduler_case("no-workers"), timeout=60))
    g = "kills"
    add(Case(g, "SIGKILL of a campaign (process pool), then resume", "exit 1", None,
             custom=kill_campaign(None, signal.SIGKILL), timeout=240))
    add(Case(g, "SIGTERM of a campaign (process pool), then resume", "exit 1", None,
             custom=kill_campaign(None, signal.SIGTERM), timeout=240))
    add(Case(g, "SIGINT of a campaign (process pool), then resume", "exit 1", None,
             custom=kill_campaign(None, signal.SIGINT), timeout=240))
    add(Case(g, "SIGKILL of a campaign (Dask LocalCluster), then resume", "exit 1", None,
             custom=kill_campaign("local-cluster", signal.SIGKILL), timeout=300))
    add(Case(g, "SIGKILL of a process-pool worker mid-campaign, then resume", "exit 1", None,
             custom=kill_pool_worker, timeout=240))
    add(Case(g, "SIGKILL of a Dask worker mid-campaign (control: the cluster recovers)",
             "exit 0", None, custom=dask_kill("worker"), timeout=300))
    add(Case(g, "SIGKILL of the Dask scheduler mid-campaign, then resume", "exit 1", None,
             custom=dask_kill("scheduler"), timeout=300))
    add(Case(g, "SIGKILL of every Dask worker mid-campaign (none comes back), then resume",
             "exit 1", None, custom=dask_kill("all-workers"), timeout=400))
    add(Case(g, "SIGKILL of a run writing --json/--trace/--record", "exit 1", None,
             custom=kill_run, timeout=120))
    return out


# ---------------------------------------------------------------------------- running a case

def env(tag: str | None = None) -> dict[str, str]:
    e = dict(os.environ)
    e["PYTHONPATH"] = os.pathsep.join([str(ROOT), "."])
    e.pop("HOIST_TWIN_DEBUG", None)
    e["PYTHONWARNINGS"] = "ignore::DeprecationWarning"
    if tag:
        e["HOIST_PROBE_TAG"] = tag
    return e


def tagged(tag: str) -> list[int]:
    """Live processes started by a case (its tag is in their environment)."""
    pids = []
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            if f"HOIST_PROBE_TAG={tag}".encode() in (d / "environ").read_bytes().split(b"\0"):
                state = (d / "stat").read_text().split(") ")[-1].split()[0]
                if state != "Z":
                    pids.append(int(d.name))
        except OSError:
            continue
    return pids


def kill_tagged(tag: str) -> None:
    for pid in tagged(tag):
        with contextlib.suppress(OSError):
            os.kill(pid, signal.SIGKILL)


def run_process(argv: list[str], cwd: Path, timeout: float, tag: str | None = None,
                extra_env: dict[str, str] | None = None) -> tuple[int | None, str, str, float]:
    """(exit code or None on timeout, stdout, stderr, seconds)."""
    t0 = time.perf_counter()
    e = env(tag)
    e.update(extra_env or {})
    p = subprocess.Popen(argv, cwd=cwd, env=e, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                         start_new_session=True)
    try:
        out, err = p.communicate(timeout=timeout)
        code: int | None = p.returncode
    except subprocess.TimeoutExpired:
        with contextlib.suppress(OSError):
            os.killpg(p.pid, signal.SIGKILL)
        out, err = p.communicate()
        code = None
    return code, out.decode(errors="replace"), err.decode(errors="replace"), \
        time.perf_counter() - t0


PROGRESS = re.compile(r"^\S.*: *\d+%\|.*\|")      # tqdm lines on stderr


def message_lines(stderr: str) -> list[str]:
    lines = [ln.strip() for chunk in stderr.split("\n") for ln in chunk.split("\r")]
    return [ln for ln in lines if ln and not PROGRESS.match(ln)]


API_WRAPPER = """
import sys, warnings
warnings.simplefilter("ignore")
import twin
try:
    exec(compile(sys.argv[1], "<probe>", "exec"))
except twin.BadInput as e:
    print(f"BadInput {e}", file=sys.stderr); sys.exit(2)
except getattr(twin, "SimulationFailed", twin.SimulationDiverged) as e:
    print(f"SimulationFailed {e}", file=sys.stderr); sys.exit(1)
"""


def judge(case: Case, code: int | None, stderr: str, cwd: Path, seconds: float,
          before: set[str]) -> Result:
    if code is None:
        return Result("hang", f"no exit within {case.timeout:g} s", seconds)
    lines = message_lines(stderr)
    last = lines[-1] if lines else ""
    problems = []
    if "Traceback" in stderr:
        problems.append("traceback on stderr")
    if BAD_CTRL in stderr:
        problems.append("MuJoCo's bad-control warning reached the terminal")
    if case.expect == "exit 0":
        if code != 0:
            problems.append(f"exit {code}")
        return Result("unclean" if problems else "exit 0",
                      "; ".join(problems) or (last or "ok"), seconds)
    want = 2 if case.expect == "exit 2" else 1
    if code != want:
        problems.append(f"exit {code}")
    if len(lines) != 1:
        problems.append(f"{len(lines)} lines on stderr")
    prefix = "BadInput" if case.code is not None and want == 2 else \
        "SimulationFailed" if case.code is not None else "hoist-twin"
    if not last.startswith(prefix):
        problems.append(f"the line does not start with {prefix!r}")
    if want == 2:
        if case.field and case.field not in last:
            problems.append(f"{case.field!r} not named")
        new = {p.name for p in cwd.iterdir()} - before
        if new:
            problems.append(f"wrote {sorted(new)}")
    else:
        problems += check_outputs(case, cwd)
    if problems:
        return Result("unclean", "; ".join(problems) + f" | {last}", seconds)
    return Result(case.expect, last, seconds)


def check_outputs(case: Case, cwd: Path) -> list[str]:
    """A failed run's outputs: all there, complete, and consistent with one another."""
    problems = []
    samples = None
    if "json" in case.outputs:
        try:
            doc = json.loads((cwd / case.outputs["json"]).read_text())
            samples = doc["samples"]
            if not doc.get("error") or doc.get("failed_at_s") is None:
                problems.append("--json lacks the error or its time")
        except (OSError, ValueError, KeyError) as e:
            problems.append(f"--json unreadable ({type(e).__name__})")
    if "trace" in case.outputs:
        try:
            rows = list(csv.reader((cwd / case.outputs["trace"]).open()))
            if samples is not None and len(rows) != samples + 1:
                problems.append(f"--trace has {len(rows) - 1} rows for {samples} samples")
        except OSError:
            problems.append("--trace missing")
    if "record" in case.outputs:
        path = cwd / case.outputs["record"]
        if not path.exists() or path.stat().st_size == 0:
            problems.append("--record missing")
    left = [p.name for p in cwd.iterdir() if p.name.startswith(".") and ".tmp" in p.name]
    if left:
        problems.append(f"temporary files left: {left}")
    return problems


def run_case(case: Case) -> Result:
    with tempfile.TemporaryDirectory(prefix="hoist-probe-") as tmp:
        cwd = Path(tmp)
        for name, content in case.files.items():
            path = cwd / name
            if isinstance(content, bytes):
                path.write_bytes(content)
            else:
                path.write_text(content, encoding="utf-8")
        if case.custom is not None:
            try:
                return case.custom(case, cwd)
            except Exception as e:       # noqa: BLE001  (a broken probe is reported, not hidden)
                return Result("unclean", f"probe error: {type(e).__name__}: {e}", 0.0)
        before = {p.name for p in cwd.iterdir()}
        if case.code is not None:
            argv = [PYTHON, "-c", API_WRAPPER, case.code]
        else:
            argv = [PYTHON, "-m", "twin", *case.argv]
        code, _, err, seconds = run_process(argv, cwd, case.timeout)
        return judge(case, code, err, cwd, seconds, before)


# ---------------------------------------------------------------------------- custom cases

def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@contextlib.contextmanager
def tcp_server(kind: str):
    """A local TCP server that is not a Dask scheduler: ``http`` (Python's HTTP server),
    ``silent`` (accepts, never writes) or ``garbage`` (writes an HTTP error and closes)."""
    port = free_port()
    srv = socket.socket()
    srv.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    srv.bind(("127.0.0.1", port))
    srv.listen(8)
    stop = threading.Event()
    held: list[socket.socket] = []

    def serve() -> None:
        srv.settimeout(0.2)
        while not stop.is_set():
            try:
                c, _ = srv.accept()
            except OSError:
                continue
            if kind == "garbage":
                c.sendall(b"HTTP/1.1 400 Bad Request\r\nContent-Length: 0\r\n\r\n")
                c.close()
            elif kind == "http":
                # an HTTP server waits for a request line; dask's binary handshake never ends one
                held.append(c)
            else:
                held.append(c)
    if kind == "http":
        proc = subprocess.Popen([PYTHON, "-m", "http.server", str(port), "--bind", "127.0.0.1"],
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        srv.close()
        wait_port(port)
        try:
            yield port
        finally:
            proc.kill()
            proc.wait()
        return
    t = threading.Thread(target=serve, daemon=True)
    t.start()
    try:
        yield port
    finally:
        stop.set()
        t.join()
        for c in held:
            c.close()
        srv.close()


def wait_port(port: int, timeout: float = 30.0) -> None:
    t0 = time.time()
    while time.time() - t0 < timeout:
        with socket.socket() as s:
            if s.connect_ex(("127.0.0.1", port)) == 0:
                return
        time.sleep(0.1)
    raise RuntimeError(f"nothing came up on port {port}")


@contextlib.contextmanager
def dask_cluster(tag: str, workers: int = 2, tls: dict[str, str] | None = None):
    """``dask scheduler`` and ``dask worker`` processes on 127.0.0.1 (killed afterwards)."""
    port = free_port()
    proto = "tls" if tls else "tcp"
    address = f"{proto}://127.0.0.1:{port}"
    tls_args = [] if not tls else ["--tls-ca-file", tls["ca"], "--tls-cert", tls["cert"],
                                   "--tls-key", tls["key"]]
    procs = [subprocess.Popen([DASK, "scheduler", "--host", "127.0.0.1", "--port", str(port),
                               "--no-dashboard", "--protocol", proto, *tls_args],
                              env=env(tag), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)]
    try:
        wait_port(port)
        if workers:
            procs.append(subprocess.Popen(
                [DASK, "worker", address, "--nthreads", "1", "--nworkers", str(workers),
                 "--host", "127.0.0.1", "--no-dashboard", *tls_args],
                env=env(tag), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
            wait_workers(address, workers, tls)
        yield address, procs
    finally:
        for p in procs:
            with contextlib.suppress(OSError):
                p.kill()
        for p in procs:
            p.wait()
        kill_tagged(tag)


def wait_workers(address: str, n: int, tls: dict[str, str] | None, timeout: float = 60) -> None:
    code = (f"from distributed import Client\n"
            f"c = Client({address!r}, timeout=20)\nc.wait_for_workers({n}, timeout={timeout})\n"
            f"c.close()\n")
    extra = tls_env(tls) if tls else {}
    done = subprocess.run([PYTHON, "-c", code], env={**env(), **extra}, capture_output=True,
                          timeout=timeout + 30)
    if done.returncode:
        raise RuntimeError(f"the Dask workers did not come up: {done.stderr.decode()[-300:]}")


def tls_env(tls: dict[str, str]) -> dict[str, str]:
    return {"DASK_DISTRIBUTED__COMM__TLS__CA_FILE": tls["ca"],
            "DASK_DISTRIBUTED__COMM__TLS__CLIENT__CERT": tls["cert"],
            "DASK_DISTRIBUTED__COMM__TLS__CLIENT__KEY": tls["key"]}


def make_certificate(cwd: Path) -> dict[str, str]:
    """A self-signed certificate for 127.0.0.1 (openssl), serving as its own CA."""
    key, cert = cwd / "key.pem", cwd / "cert.pem"
    subprocess.run(["openssl", "req", "-x509", "-newkey", "rsa:2048", "-nodes", "-keyout",
                    str(key), "-out", str(cert), "-days", "1", "-subj", "/CN=127.0.0.1",
                    "-addext", "subjectAltName=IP:127.0.0.1"], check=True, capture_output=True)
    return {"ca": str(cert), "cert": str(cert), "key": str(key)}


SMALL = ["--kinds", "stuck,efficiency", "--sides", "left", "--magnitudes", "efficiency=0.5",
         "--onsets", "0.1,0.2,0.3,0.4", "--window", "0.2", "--duration", "1.0",
         "--controllers", "pid,afodst"]                  # 16 cases


def campaign_argv(csv_name: str, scheduler: str | None = None, grid: list[str] = SMALL
                  ) -> list[str]:
    argv = [PYTHON, "-m", "twin", "campaign", *grid, "--csv", csv_name]
    return argv + (["--scheduler", scheduler] if scheduler else [])


def scheduler_case(kind: str) -> Callable[[Case, Path], Result]:
    def probe(case: Case, cwd: Path) -> Result:
        before = {p.name for p in cwd.iterdir()}
        tag = uuid.uuid4().hex
        if kind in ("closed", "nohost"):
            address = f"tcp://127.0.0.1:{free_port()}" if kind == "closed" else \
                "tcp://no-such-host.invalid:8786"
            code, _, err, s = run_process(campaign_argv("c.csv", address), cwd, case.timeout)
            return judge(case, code, err, cwd, s, before)
        if kind in ("http", "silent", "garbage"):
            with tcp_server(kind) as port:
                code, _, err, s = run_process(campaign_argv("c.csv", f"tcp://127.0.0.1:{port}"),
                                              cwd, case.timeout)
            r = judge(case, code, err, cwd, s, before)
            if r.outcome == "exit 2" and s > 15:
                return Result("unclean", f"took {s:.1f} s (more than 15 s) | {r.detail}", s)
            return r
        if kind == "tls-unconfigured":
            with dask_cluster(tag, workers=0, tls=make_certificate(cwd)) as (address, _):
                before = {p.name for p in cwd.iterdir()}
                code, _, err, s = run_process(campaign_argv("c.csv", address), cwd, case.timeout)
            return judge(case, code, err, cwd, s, before)
        if kind == "tls":
            tls = make_certificate(cwd)
            with dask_cluster(tag, workers=2, tls=tls) as (address, _):
                code, _, err, s = run_process(campaign_argv("c.csv", address), cwd,
                                              case.timeout, extra_env=tls_env(tls))
            r = judge(case, code, err, cwd, s, before)
            rows = read_rows(cwd / "c.csv")
            if r.outcome == "exit 0" and len(rows) != 16:
                return Result("unclean", f"{len(rows)} rows of 16", s)
            return r
        if kind == "no-workers":
            with dask_cluster(tag, workers=0) as (address, _):
                code, _, err, s = run_process(campaign_argv("c.csv", address), cwd, case.timeout)
            return judge(case, code, err, cwd, s, before)
        raise ValueError(kind)
    return probe


def read_rows(path: Path) -> dict[tuple, dict[str, str]]:
    """Campaign rows by case (a duplicate key is reported by the caller through the count)."""
    if not path.exists():
        return {}
    with path.open() as f:
        rows = list(csv.DictReader(f))
    keys = [(r["controller"], r["kind"], r["side"], r["magnitude"], r["onset_s"]) for r in rows]
    out = {k: r for k, r in zip(keys, rows, strict=True)}
    if len(out) != len(rows):
        out[("duplicate",)] = {}
    return out


METRIC_COLUMNS = ("rms_n", "rss_n", "max_abs_n", "max_ratio", "within_regulation", "error")


_reference: dict[str, dict] = {}
_reference_lock = threading.Lock()


def reference_rows() -> dict[tuple, dict[str, str]]:
    """The SMALL grid run uninterrupted once (what every resumed campaign must equal)."""
    with _reference_lock:
        if "rows" not in _reference:
            with tempfile.TemporaryDirectory(prefix="hoist-probe-ref-") as tmp:
                code, _, err, _ = run_process(campaign_argv("ref.csv"), Path(tmp), 600)
                if code != 0:
                    raise RuntimeError(f"reference campaign failed: {err[-300:]}")
                _reference["rows"] = read_rows(Path(tmp) / "ref.csv")
        return _reference["rows"]


def resumed_equal(cwd: Path, csv_name: str) -> list[str]:
    """Rerun the campaign on a local pool (resume) and compare with the reference."""
    code, _, err, _ = run_process(campaign_argv(csv_name), cwd, 600)
    if code != 0:
        return [f"resume exited {code}: {message_lines(err)[-1:]}"]
    rows, ref = read_rows(cwd / csv_name), reference_rows()
    if ("duplicate",) in rows:
        return ["duplicated rows after resume"]
    if set(rows) != set(ref):
        return [f"{len(rows)} rows after resume, {len(ref)} expected"]
    differ = [k for k in ref if any(rows[k][c] != ref[k][c] for c in METRIC_COLUMNS)]
    return [f"{len(differ)} rows differ from an uninterrupted campaign"] if differ else []


def wait_rows(path: Path, n: int, timeout: float) -> int:
    t0 = time.time()
    while time.time() - t0 < timeout:
        if path.exists():
            k = max(0, len(path.read_text().splitlines()) - 1)
            if k >= n:
                return k
        time.sleep(0.1)
    return -1


def orphans_after(tag: str, seconds: float = 5.0) -> list[int]:
    t0 = time.time()
    left = tagged(tag)
    while left and time.time() - t0 < seconds:
        time.sleep(0.1)
        left = tagged(tag)
    return left


def spawn(argv: list[str], cwd: Path, tag: str) -> subprocess.Popen:
    """A process whose stderr goes to ``cwd/.stderr`` (a pipe would be held open by any orphan,
    and an orphan would then look like a hang)."""
    err = (cwd / ".stderr").open("wb")
    try:
        return subprocess.Popen(argv, cwd=cwd, env=env(tag), stdout=subprocess.DEVNULL,
                                stderr=err, start_new_session=True)
    finally:
        err.close()


def finish(p: subprocess.Popen, cwd: Path, timeout: float) -> str | None:
    """The stderr of ``p`` once it exits within ``timeout`` s (None: it did not)."""
    try:
        p.wait(timeout=timeout)
    except subprocess.TimeoutExpired:
        return None
    path = cwd / ".stderr"
    text = path.read_text(errors="replace")
    path.unlink()
    return text


def kill_campaign(scheduler: str | None, sig: int) -> Callable[[Case, Path], Result]:
    def probe(case: Case, cwd: Path) -> Result:
        tag = uuid.uuid4().hex
        t0 = time.perf_counter()
        p = spawn(campaign_argv("c.csv", scheduler), cwd, tag)
        got = wait_rows(cwd / "c.csv", 4, 180)
        if got < 0 or p.poll() is not None:
            p.kill()
            kill_tagged(tag)
            return Result("unclean", "the campaign did not get going", time.perf_counter() - t0)
        os.kill(p.pid, sig)
        err_text = finish(p, cwd, 60)
        left = orphans_after(tag)
        if left:
            kill_tagged(tag)
            return Result("orphan", f"{len(left)} process(es) alive 5 s after "
                                    f"{signal.Signals(sig).name}", time.perf_counter() - t0)
        if err_text is None:
            p.kill()
            return Result("hang", f"no exit within 60 s of {signal.Signals(sig).name}",
                          time.perf_counter() - t0)
        problems = []
        if "Traceback" in err_text:
            problems.append("traceback on stderr")
        problems += resumed_equal(cwd, "c.csv")
        s = time.perf_counter() - t0
        if problems:
            return Result("unclean", "; ".join(problems), s)
        return Result("exit 1", f"{signal.Signals(sig).name} at {got} rows: exit "
                                f"{p.returncode}, no orphan, resume completed and equals an "
                                f"uninterrupted run", s)
    return probe


def kill_pool_worker(case: Case, cwd: Path) -> Result:
    tag = uuid.uuid4().hex
    t0 = time.perf_counter()
    p = spawn(campaign_argv("c.csv"), cwd, tag)
    if wait_rows(cwd / "c.csv", 4, 180) < 0:
        p.kill()
        kill_tagged(tag)
        return Result("unclean", "the campaign did not get going", time.perf_counter() - t0)
    workers = workers_of(tag, {p.pid})
    if not workers:
        p.kill()
        return Result("unclean", "no worker process found", time.perf_counter() - t0)
    os.kill(workers[0], signal.SIGKILL)
    err = finish(p, cwd, 60)
    if err is None:
        p.kill()
        kill_tagged(tag)
        return Result("hang", "no exit within 60 s of the worker's death",
                      time.perf_counter() - t0)
    lines = message_lines(err)
    problems = []
    if p.returncode != 1:
        problems.append(f"exit {p.returncode}")
    if len(lines) != 1 or "rerun" not in lines[-1]:
        problems.append(f"{len(lines)} lines, last {lines[-1:]}")
    left = orphans_after(tag)
    if left:
        problems.append(f"{len(left)} orphan(s)")
        kill_tagged(tag)
    problems += resumed_equal(cwd, "c.csv")
    s = time.perf_counter() - t0
    return Result("unclean", "; ".join(problems), s) if problems else \
        Result("exit 1", lines[-1], s)


def cmdline(pid: int) -> str:
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode()
    except OSError:
        return ""


def workers_of(tag: str, parents: set[int]) -> list[int]:
    """Worker processes (not multiprocessing's resource tracker) whose parent is in
    ``parents``."""
    return [pid for pid in tagged(tag) if parent_of(pid) in parents and
            "resource_tracker" not in cmdline(pid)]


def parent_of(pid: int) -> int:
    try:
        return int(Path(f"/proc/{pid}/stat").read_text().split(") ")[-1].split()[1])
    except (OSError, ValueError):
        return -1


def dask_kill(what: str) -> Callable[[Case, Path], Result]:
    def probe(case: Case, cwd: Path) -> Result:
        tag = uuid.uuid4().hex
        t0 = time.perf_counter()
        with dask_cluster(tag, workers=2) as (address, procs):
            p = spawn(campaign_argv("c.csv", address), cwd, tag)
            if wait_rows(cwd / "c.csv", 4, 180) < 0:
                p.kill()
                return Result("unclean", "the campaign did not get going",
                              time.perf_counter() - t0)
            if what == "scheduler":
                procs[0].kill()
                killed = time.perf_counter()
            elif what == "all-workers":
                # the worker command and its worker processes: the cluster has none left
                victims = [procs[1].pid, *workers_of(tag, {procs[1].pid})]
                for pid in victims:
                    with contextlib.suppress(OSError):
                        os.kill(pid, signal.SIGKILL)
                killed = time.perf_counter()
            else:
                # a worker process (a child of the worker's nanny process)
                children = workers_of(tag, {procs[1].pid})
                victims = workers_of(tag, set(children)) or children
                if not victims:
                    p.kill()
                    return Result("unclean", "no Dask worker process found",
                                  time.perf_counter() - t0)
                os.kill(victims[0], signal.SIGKILL)
                killed = time.perf_counter()
            err = finish(p, cwd, 120)
            if err is None:
                p.kill()
                return Result("hang", "no exit within 120 s of the kill",
                              time.perf_counter() - t0)
            after = time.perf_counter() - killed
        lines = message_lines(err)
        problems = []
        if "Traceback" in err:
            problems.append("traceback on stderr")
        want = 0 if what == "worker" else 1
        if p.returncode != want:
            problems.append(f"exit {p.returncode}")
        if what != "worker":
            if len(lines) != 1 or "rerun" not in lines[-1]:
                problems.append(f"{len(lines)} lines on stderr, last {lines[-1:]}")
            problems += resumed_equal(cwd, "c.csv")
        else:
            rows, ref = read_rows(cwd / "c.csv"), reference_rows()
            if set(rows) != set(ref):
                problems.append(f"{len(rows)} rows, {len(ref)} expected")
            elif any(rows[k][c] != ref[k][c] for k in ref for c in METRIC_COLUMNS):
                problems.append("rows differ from the process-pool campaign")
        s = time.perf_counter() - t0
        if problems:
            return Result("unclean", "; ".join(problems), s)
        detail = (f"exit 1 {after:.1f} s after the kill: {lines[-1]}; resume equals an "
                  "uninterrupted run" if what != "worker" else
                  f"completed {after:.1f} s after the kill, rows equal a process-pool campaign")
        return Result("exit 0" if what == "worker" else "exit 1", detail, s)
    return probe


def kill_run(case: Case, cwd: Path) -> Result:
    """SIGKILL a run mid-simulation: no output file may be left partial."""
    tag = uuid.uuid4().hex
    t0 = time.perf_counter()
    p = subprocess.Popen([PYTHON, "-m", "twin", "run", "--duration", "60", "--json", "r.json",
                          "--trace", "r.csv", "--record", "r.rrd"], cwd=cwd, env=env(tag),
                         stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    time.sleep(6.0)
    p.kill()
    p.wait()
    left = sorted(x.name for x in cwd.iterdir())
    s = time.perf_counter() - t0
    if left:
        return Result("unclean", f"files left after SIGKILL: {left}", s)
    return Result("exit 1", "killed mid-run: no partial output (each is written whole, "
                            "atomically, or not at all)", s)


# ---------------------------------------------------------------------------- the report

def markdown(results: list[tuple[Case, Result]], wall: float) -> str:
    groups: dict[str, list[tuple[Case, Result]]] = {}
    for c, r in results:
        groups.setdefault(c.group, []).append((c, r))
    head = ["group", "cases", "expected", *OUTCOMES]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    total = dict.fromkeys(OUTCOMES, 0)
    for g, items in groups.items():
        counts = dict.fromkeys(OUTCOMES, 0)
        for _, r in items:
            counts[r.outcome] += 1
            total[r.outcome] += 1
        expected = ", ".join(f"{sum(c.expect == e for c, _ in items)} {e}"
                             for e in EXPECTED if any(c.expect == e for c, _ in items))
        lines.append(f"| {g} | {len(items)} | {expected} | " +
                     " | ".join(str(counts[o]) for o in OUTCOMES) + " |")
    lines.append(f"| **all** | **{len(results)}** | | " +
                 " | ".join(f"**{total[o]}**" for o in OUTCOMES) + " |")
    wrong = [(c, r) for c, r in results if r.outcome != c.expect]
    out = ["<!-- generated by docs/robustness/probe.py; do not edit -->", "",
           f"{len(results)} cases, {len(wrong)} not as expected; probe wall time {wall:.0f} s.",
           "", *lines, ""]
    if wrong:
        out += ["Not as expected:", ""] + [f"- {c.group} / {c.name}: expected {c.expect}, got "
                                           f"{r.outcome}: {r.detail}" for c, r in wrong] + [""]
    out += ["<details><summary>Every case and what it printed</summary>", "",
            "| group | case | expected | outcome | s | message |", "|---|---|---|---|---|---|"]
    for c, r in results:
        detail = r.detail.replace("|", "/").replace("\n", " ")
        if len(detail) > 220:
            detail = detail[:217] + "..."
        out.append(f"| {c.group} | {c.name.replace('|', '/')} | {c.expect} | {r.outcome} | "
                   f"{r.seconds:.1f} | {detail} |")
    out += ["", "</details>", ""]
    return "\n".join(out)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--jobs", type=int, default=2, help="cases run at once (default 2)")
    ap.add_argument("--only", metavar="GROUP", help="run only the groups containing this text")
    ap.add_argument("--markdown", metavar="OUT.md", help="write the table (docs/robustness.md "
                                                         "includes it between markers)")
    ap.add_argument("--json", metavar="OUT.json", help="every case and its outcome")
    ap.add_argument("--tree", metavar="DIR", help="the source tree to probe (default: this one)")
    args = ap.parse_args()
    if args.tree:
        global ROOT
        ROOT = Path(args.tree).resolve()
    todo = [c for c in cases() if not args.only or args.only in c.group]
    if shutil.which("openssl") is None:
        todo = [c for c in todo if "tls" not in c.name]
    t0 = time.perf_counter()
    results: list[tuple[Case, Result]] = []
    # the kills and the Dask cases load the machine: run them one at a time, after the rest
    heavy = [c for c in todo if c.custom is not None]
    light = [c for c in todo if c.custom is None]
    with ThreadPoolExecutor(max(1, args.jobs)) as ex:
        for c, r in zip(light, ex.map(run_case, light), strict=True):
            results.append((c, r))
            print(f"{r.outcome:8s} {c.group} / {c.name}: {r.detail[:120]}", flush=True)
    for c in heavy:
        r = run_case(c)
        results.append((c, r))
        print(f"{r.outcome:8s} {c.group} / {c.name}: {r.detail[:120]}", flush=True)
    order = {id(c): i for i, c in enumerate(todo)}
    results.sort(key=lambda cr: order[id(cr[0])])
    wall = time.perf_counter() - t0
    table = markdown(results, wall)
    if args.markdown:
        write_between_markers(Path(args.markdown), table)
    if args.json:
        Path(args.json).write_text(json.dumps(
            [{"group": c.group, "case": c.name, "expected": c.expect, "outcome": r.outcome,
              "seconds": round(r.seconds, 2), "detail": r.detail} for c, r in results],
            indent=1) + "\n")
    wrong = sum(r.outcome != c.expect for c, r in results)
    print(f"{len(results)} cases, {wrong} not as expected, {wall:.0f} s")
    return 1 if wrong else 0


BEGIN, END = "<!-- probe: begin -->", "<!-- probe: end -->"


def write_between_markers(path: Path, table: str) -> None:
    """Replace the text between the probe markers of ``path`` (the whole file if it has none)."""
    text = path.read_text() if path.exists() else ""
    if BEGIN in text and END in text:
        a, b = text.index(BEGIN) + len(BEGIN), text.index(END)
        text = text[:a] + "\n" + table + text[b:]
    else:
        text = f"{BEGIN}\n{table}{END}\n"
    path.write_text(text)


if __name__ == "__main__":
    sys.exit(main())
