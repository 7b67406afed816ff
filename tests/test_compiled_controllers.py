"""The built-in controllers' compiled forms (controllers/kernels.py) and the one-call compiled
sample (twin/plant/fused.py) give bit for bit the numbers of the Python forms they replace:
on random measurements for every variant of the laws, and on whole runs."""

import dataclasses as dc
import subprocess
import sys

import numpy as np
import pytest

import twin
from controllers import AfodstControl, PidControl
from controllers import kernels as ck
from controllers.base import Measurements
from twin.errors import ControllerFailed
from twin.plant import fused

SCALE = np.array([[5.0], [1.0], [30.0], [1e-4], [1e-3], [50.0], [2.0]])


@pytest.fixture(autouse=True)
def compiled():
    fused.warm_up()          # what a sampled run does first (numba, once per process)


def test_numba_compiles_them():
    assert ck.COMPILED and fused.COMPILED
    assert make("afodst").compiled and make("pid").compiled
    assert hasattr(ck.afodst_step, "py_func") and hasattr(fused.sample, "py_func")


def test_numba_is_imported_only_when_a_run_needs_it(tmp_path):
    """Importing twin, or a command that refuses its input, does not import numba (~0.8 s)."""
    code = ("import sys, twin\n"
            "from twin.io import cli\n"
            "try:\n"
            "    cli.main(['run', '--condition', '9'])\n"
            "except SystemExit as e:\n"
            "    assert e.code == 2\n"
            "assert cli.main(['run', '--duration', '-1']) == 2\n"
            "print('numba' in sys.modules)")
    assert _fresh_python(code, tmp_path).stdout.strip() == "False"


def _fresh_python(code: str, cwd) -> subprocess.CompletedProcess:
    """``code`` run by a new interpreter (nothing compiled or imported yet) in ``cwd``."""
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          cwd=cwd, check=True)


def make(name, params=None, **kw):
    c = twin.make_controller(name, params or twin.preset("lab"))
    if kw:
        c = type(c)(c.m, c.g, **kw)
    return c


def _afodst_variants():
    g = twin.make_controller("afodst", twin.preset("lab")).g
    return {"stored": g,
            "share": dc.replace(g, compensation="share"),
            "full": dc.replace(g, compensation="full"),
            "follow": dc.replace(g, dsc=dc.replace(g.dsc, step1_split="follow",
                                                   common_mode_rate=2.0)),
            "tanh": dc.replace(g, dsc=dc.replace(g.dsc, boundary=0.3, chi_b=0.5, chi_c=0.01)),
            "integral": dc.replace(g, observer=dc.replace(g.observer, indicator_time_s=0.0)),
            "no band": dc.replace(g, observer=dc.replace(g.observer, indicator_deadband=0.0))}


def _same(a, b):
    return np.array_equal(np.asarray(a, dtype=float), np.asarray(b, dtype=float))


@pytest.mark.parametrize("variant", sorted(_afodst_variants()))
def test_afodst_compiled_step_equals_the_python_step(variant):
    """2000 random measurements (the rotor speeds and currents wide enough to saturate the
    drive and cross the dead band): the same currents and telemetry, and the same state."""
    g = _afodst_variants()[variant]
    model = twin.design_model(twin.preset("lab"))
    fast, slow = AfodstControl(model, g, compiled=True), AfodstControl(model, g, compiled=False)
    rng = np.random.default_rng(hash(variant) % 2**32)
    moved = 0
    for k in range(2000):
        y = Measurements.view(rng.normal(size=(7, 2)) * SCALE)
        u_fast, u_slow = fast.step(k * 1e-3, y).copy(), slow.step(k * 1e-3, y).copy()
        assert _same(u_fast, u_slow), (k, u_fast, u_slow)
        tf, ts = fast.telemetry, slow.telemetry
        assert tf.keys() == ts.keys()
        for key in ts:
            assert _same(tf[key], ts[key]), (k, key, tf[key], ts[key])
        moved += tf["allocation_mu"] != 0.5
    assert moved > 100 or variant in ("no band",)        # the allocation was exercised


def test_pid_compiled_step_equals_the_python_step():
    model = twin.design_model(twin.preset("lab"))
    g = dc.replace(twin.make_controller("pid", twin.preset("lab")).g, kd_tension=0.05)
    fast, slow = PidControl(model, g, compiled=True), PidControl(model, g, compiled=False)
    rng = np.random.default_rng(5)
    saturated = 0
    for k in range(5000):
        y = Measurements.view(rng.normal(size=(7, 2)) * SCALE)
        u_fast, u_slow = fast.step(0.0, y).copy(), slow.step(0.0, y).copy()
        assert _same(u_fast, u_slow), (k, u_fast, u_slow)
        saturated += np.any(np.abs(u_slow) >= model.current_limit_a)
    assert saturated > 100


def test_measurements_rows_is_the_backing_array_or_a_copy():
    rows = np.arange(14.0).reshape(7, 2)
    y = Measurements.view(rows)
    assert y.rows() is rows
    y.ema_force_n = np.array([-1.0, -2.0])       # a field replaced: its values, in a copy
    r = y.rows()
    assert r is not rows and r[5].tolist() == [-1.0, -2.0] and r[0].tolist() == [0.0, 1.0]
    assert np.array_equal(y.copy().rows(), r)


def _records(r):
    out = {f: getattr(r, f) for f in ("tension_n", "current_cmd_a", "skip_position_m",
                                      "drum_angle_rad", "min_segment_tension_n", "frame_qpos",
                                      "carriage_m", "ema_force_n", "current_a")}
    out.update({f"tel/{k}": v for k, v in r.telemetry.items()})
    return out


def _assert_same_run(a, b):
    ra, rb = _records(a), _records(b)
    assert ra.keys() == rb.keys()
    for key in ra:
        assert np.array_equal(ra[key], rb[key], equal_nan=True), key


@pytest.mark.parametrize("name", ["pid", "afodst"])
@pytest.mark.parametrize("case", ["lab faults", "lab noise", "deep shaft"])
def test_a_run_is_the_same_with_the_python_controller(name, case):
    """The compiled sample (the default, one call a sample), the compiled step inside the
    Python sample (sensor noise) and the Python step give the same record, telemetry
    included: lab with faults of every kind inside the run, and the deep shaft's adaptive
    step."""
    if case == "deep shaft":
        p, duration, faults = twin.preset("deep-shaft"), 0.6, \
            [twin.Fault("left", "efficiency", 0.6, 0.1, 0.4)]
    else:
        p, duration = twin.preset("lab"), 1.2
        if case == "lab noise":
            p = dc.replace(p, tension_noise_n=0.02, encoder_counts_per_rev=4096)
        faults = [twin.Fault("right", "efficiency", 0.6, 0.1, 0.5),
                  twin.Fault("left", "resistance", 0.05, 0.3, 0.7),
                  twin.Fault("right", "transmission", 0.5, 0.6, 0.9),
                  twin.Fault("left", "stuck", 1.0, 0.95, 1.1)]
    fast = make(name, p)
    assert fast.fused_kind() == name
    want = twin.simulate(p, make(name, p, compiled=False), faults=faults, duration_s=duration)
    got = twin.simulate(p, fast, faults=faults, duration_s=duration)
    _assert_same_run(got, want)
    assert got.metrics() == want.metrics()


def test_a_subclass_with_its_own_step_is_not_fused(lab):
    """A subclass that overrides step() (or an instance given another step) runs its own
    step: the compiled sample would skip it."""
    calls = []

    class Logged(PidControl):
        def step(self, t, y):
            calls.append(t)
            return super().step(t, y)

    base = twin.make_controller("pid", lab)
    c = Logged(base.m, base.g)
    assert c.fused_kind() is None
    r = twin.simulate(lab, c, duration_s=0.05)
    assert len(calls) == 50
    _assert_same_run(r, twin.simulate(lab, "pid", duration_s=0.05))
    d = twin.make_controller("pid", lab)
    d.step = lambda t, y: np.zeros(2)
    assert d.fused_kind() is None


def test_non_finite_currents_from_the_compiled_sample_fail_as_from_python(lab):
    """NaN currents from a compiled step stop the run with the Python sample's failure."""
    msgs = []
    for compiled in (True, False):
        c = make("pid", lab, compiled=compiled)
        c.constants[3] = np.nan            # kp_tension of the compiled form
        if not compiled:
            k = list(c._k)
            k[3] = np.nan
            c._k = tuple(k)
        with pytest.raises(ControllerFailed) as e:
            twin.simulate(lab, c, duration_s=0.05)
        msgs.append((e.value.time_s, str(e.value)))
    assert msgs[0] == msgs[1] and "non-finite left current" in msgs[0][1]


def test_a_numba_that_cannot_compile_falls_back_to_python(tmp_path):
    """If numba imports but cannot compile, one warning and the Python forms: the same run."""
    code = ("import warnings, numba, numpy as np, twin\n"
            "def broken(*a, **k):\n"
            "    raise RuntimeError('no LLVM here')\n"
            "numba.njit = broken\n"
            "with warnings.catch_warnings(record=True) as w:\n"
            "    warnings.simplefilter('always')\n"
            "    r = twin.simulate(twin.preset('lab'), 'afodst', duration_s=0.1)\n"
            "from twin.plant import fused\n"
            "print(fused.COMPILED, sum('could not compile' in str(x.message) for x in w))\n"
            "np.save('rms.npy', r.tension_n)\n")
    out = _fresh_python(code, tmp_path)
    assert out.stdout.split() == ["False", "1"], out.stderr
    want = twin.simulate(twin.preset("lab"), "afodst", duration_s=0.1)
    assert np.array_equal(np.load(tmp_path / "rms.npy"), want.tension_n)
