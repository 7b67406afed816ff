"""The measurement and the MuJoCo plant's other per-sample work (``twin.plant.kernels``) are
pinned to the last bit: compiled they give what their Python source gives, on every input, and
the measurement is the documented law in scalar form (one rounding per product and sum, the
same on every CPU; the np.matmul form it replaced depended on the BLAS kernel: docs/speed.md)."""

import dataclasses

import numpy as np
import pytest

import twin
from controllers import kernels as ck
from twin.plant import fused, kernels
from twin.plant.mujoco_plant import MujocoPlant
from twin.plant.params import PRESETS


@pytest.fixture(autouse=True)
def compiled():
    fused.warm_up()          # what a sampled run does first (numba, once per process)


def test_the_kernels_are_compiled():
    """numba is a dependency: without it the same numbers come ~10-40 % slower."""
    assert ck.COMPILED and fused.COMPILED
    assert all(hasattr(getattr(kernels, name), "py_func") for name in kernels.python_forms())
    assert all(hasattr(getattr(ck, name), "py_func") for name in ck.python_forms())


def _wild(rng, shape):
    """Random values over 16 decades, both signs."""
    return rng.standard_normal(shape) * 10.0 ** rng.uniform(-12, 4, shape)


@pytest.mark.parametrize("preset", sorted(PRESETS))
def test_measure_is_the_documented_law_bitwise(preset):
    """``measure`` equals F_cn = max(0, k s0 + c s1), F_ema = k_ema s2 + c_ema s3 (minus
    k_ema times the nut offset, when set) and the copied positions and speeds, computed here
    with numpy's elementwise products and sums, on random sensor values; the compiled form
    equals its Python source."""
    p = PRESETS[preset]
    plant = MujocoPlant.from_params(p)
    sd = plant._sd
    rng = np.random.default_rng(3)
    py = kernels.python_forms()["measure"]
    buf = np.zeros((7, 2))
    k, c, ke, ce = (p.link_stiffness_n_m, p.link_damping_n_s_m, p.ema_stiffness_n_m,
                    p.ema_damping_n_s_m)
    for i in range(5000):
        sd[:] = _wild(rng, sd.shape)
        offset = i % 2 == 1
        plant._ema_offset = offset
        plant.ema_springlength[:] = _wild(rng, 2)
        plant.data.act[plant.motor_act] = _wild(rng, 2)
        y = plant.measure()
        want = np.empty((7, 2))
        want[0] = np.maximum(k * sd[:, 0] + c * sd[:, 1], 0.0)
        want[1:5] = sd[:, 4:8].T
        want[5] = ke * sd[:, 2] + ce * sd[:, 3]
        if offset:
            want[5] = want[5] - ke * plant.ema_springlength
        want[6] = plant.data.act[plant.motor_act]
        assert np.array_equal(plant.measurement_rows, want)
        assert y.current_a is plant.measurement_rows[6] or \
            np.array_equal(y.current_a, want[6])
        py(sd, plant._kc, offset, plant.ema_springlength, plant._act, buf)
        assert np.array_equal(buf, want)


def test_the_sample_kernels_equal_their_python_source():
    """open_sample (with apply_rows) and close_sample, compiled and as Python, write the same
    bits into copies of the same arrays, and return the same values, on random inputs."""
    rng = np.random.default_rng(7)
    py = kernels.python_forms()
    n, nq, nu, nbias, narm = 6, 9, 8, 5, 4
    for trial in range(300):
        sd, kc = _wild(rng, (2, 8)), np.abs(_wild(rng, 4))
        spring, act = _wild(rng, 2), _wild(rng, 2)
        rope = _wild(rng, 1 + trial % 7)
        limit = float(np.abs(_wild(rng, 1))[0])
        drum, moving = _wild(rng, n), (rng.random(n) < 0.5).astype(float)
        entries = np.stack([rng.integers(0, nu, nbias), rng.integers(0, 3, nbias)], axis=1)
        arm_entries = rng.permutation(narm)
        tables = kernels.MovingRows(entries, _wild(rng, (n, nbias)), arm_entries,
                                    _wild(rng, (n, narm)))
        k = int(rng.integers(0, n))
        outs = []
        for fn in (kernels.open_sample, py["open_sample"]):
            arrays = [np.zeros((7, 2)), np.zeros((n, 7, 2)), np.zeros(n), np.zeros(nu),
                      np.zeros((nu, 10)), np.zeros(narm)]
            buf, raw, mf, ctrl, bias, arm = arrays
            ret = fn(k, sd, kc, bool(trial % 2), spring, act, buf, rope, limit, raw, mf, ctrl,
                     2, drum, moving, bias, arm, *tables)
            outs.append((ret, arrays))
        (r1, a1), (r2, a2) = outs
        assert r1 == r2 and isinstance(r1[0], bool)
        for x, y in zip(a1, a2, strict=True):
            assert np.array_equal(x, y)
        qpos, motor = _wild(rng, nq), np.array([3, 5])
        ids = np.array([0, 4, -1 if trial % 3 == 0 else 7])
        a, b, ca, cb = _wild(rng, 4).tolist()
        tel = _wild(rng, trial % 4)
        outs = []
        for fn in (kernels.close_sample, py["close_sample"]):
            arrays = [np.zeros(nu), np.zeros((n, 2)), np.zeros((n, 3)), np.zeros((n, nq)),
                      np.zeros((n, len(tel)))]
            fn(k, a, b, ca, cb, arrays[0], motor, qpos, ids, *arrays[1:4], 2, tel, arrays[4])
            outs.append(arrays)
        for x, y in zip(*outs, strict=True):
            assert np.array_equal(x, y)
        assert outs[0][2][k, 2] == (0.0 if ids[2] < 0 else qpos[7])
        assert np.array_equal(outs[0][4][k], tel)


def test_a_run_is_the_same_with_the_kernels_as_python(monkeypatch, lab):
    """A whole lab run (the moving drum, a fault, AFODST) gives bitwise the same record with
    every kernel, the plant's and the controller's, replaced by its Python source and no
    one-call sample: what a platform without numba computes."""
    faults = [dataclasses.replace(f, start=0.1 + 0.05 * i, stop=0.3)
              for i, f in enumerate(twin.condition_faults(4))]
    want = twin.simulate(lab, "afodst", faults=faults, duration_s=0.4)
    for module in (kernels, ck):
        for name, fn in module.python_forms().items():
            monkeypatch.setattr(module, name, fn)
    monkeypatch.setattr(fused, "COMPILED", False)
    got = twin.simulate(lab, "afodst", faults=faults, duration_s=0.4)
    for field in ("tension_n", "current_cmd_a", "skip_position_m", "drum_angle_rad",
                  "min_segment_tension_n", "frame_qpos", "carriage_m"):
        assert np.array_equal(getattr(got, field), getattr(want, field)), field


def test_set_currents_writes_both_commands():
    plant = MujocoPlant.from_params(PRESETS["lab"])
    plant.set_currents((1.25, -0.5))
    assert plant.data.ctrl[plant.motor].tolist() == [1.25, -0.5]
    plant.set_currents(np.array([-2.0, 3.0], dtype=np.float32))
    assert plant.data.ctrl[plant.motor].tolist() == [-2.0, 3.0]
    others = np.delete(np.arange(plant.model.nu), plant.motor)
    assert not plant.data.ctrl[others].any()
