"""The MuJoCo plant's per-sample work around the controller, compiled with numba: the
measurement, the divergence test, the smallest element force, the record rows and the current
writes, each sample in two calls (:func:`open_sample` before the controller, :func:`close_sample`
after it) instead of ~20 numpy calls.

Why compiled code: MuJoCo's steps between samples evict the interpreter's and numpy's code and
data from the caches, so a numpy call on a 2-vector costs ~3 us inside the loop against ~1 us
warm, and the sample's plant-side Python work made a lab sample ~1.5x a bare ``mj_step`` with
no controller at all (docs/speed.md). No library does this fusion for us; numba compiles these
plain loops to machine code on first use (cached on disk, ``cache=True``).

The arithmetic is the scalar form, the same on every CPU: each product and each sum is one
IEEE double rounding, in the order written (numba fuses no multiply-add without ``fastmath``;
``tests/test_measurement.py`` checks the compiled functions against their Python source
bit for bit). Without numba the same functions run as Python, with the same numbers.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from controllers.kernels import jit_all

# numba is imported, and these functions compiled, only when a sampled run first needs them
# (``twin.plant.fused.warm_up``): importing numba costs ~0.8 s, which a command that only checks
# its input, or a process that never runs the MuJoCo plant, need not pay. Until then the
# module's functions are their Python source, with the same numbers.
NAMES = ("apply_rows", "measure", "open_sample", "close_sample")   # callees first


class MovingRows(NamedTuple):
    """The moving drum's per-sample model values (``MujocoPlant.moving_tables``): entries
    ``bias_entries`` (m, 2: actuator, column) of ``actuator_biasprm`` take ``bias_table[k]``
    (n, m), tendons ``armature_entries`` (a,) take ``armature_table[k]`` (n, a)."""

    bias_entries: np.ndarray
    bias_table: np.ndarray
    armature_entries: np.ndarray
    armature_table: np.ndarray


def apply_rows(k, ctrl, servo, drum, moving, bias, armature, bias_entries, bias_table,
               armature_entries, armature_table):
    """Sample ``k``'s drum servo reference ``drum[k]`` into ``ctrl[servo]`` and, where the
    ropes move (``moving[k]``), their rows of :class:`MovingRows` into the model."""
    ctrl[servo] = drum[k]
    if moving[k]:
        for j in range(bias_entries.shape[0]):
            bias[bias_entries[j, 0], bias_entries[j, 1]] = bias_table[k, j]
        for j in range(armature_entries.shape[0]):
            armature[armature_entries[j]] = armature_table[k, j]


def measure(sd, kc, ema_offset, springlength, act, buf):
    """Fill ``buf`` (7, 2), ``Measurements`` field order, from the sensor rows ``sd`` (2, 8)
    of each side (link stretch, link rate, EMA stretch, EMA rate, rotor angle, rotor speed,
    carriage position, carriage velocity) and the motor currents ``act``:
    F_cn = max(0, k_cn s0 + c_cn s1), F_ema = k_ema s2 + c_ema s3 (- k_ema l_offset while the
    transmission's nut offset ``springlength`` is set, ``ema_offset``). ``kc`` = (k_cn, c_cn,
    k_ema, c_ema)."""
    k, c, ke, ce = kc[0], kc[1], kc[2], kc[3]
    for s in range(2):
        t = k * sd[s, 0] + c * sd[s, 1]
        buf[0, s] = t if t > 0.0 else 0.0
        buf[1, s] = sd[s, 4]
        buf[2, s] = sd[s, 5]
        buf[3, s] = sd[s, 6]
        buf[4, s] = sd[s, 7]
        f = ke * sd[s, 2] + ce * sd[s, 3]
        if ema_offset:
            f = f - ke * springlength[s]
        buf[5, s] = f
        buf[6, s] = act[s]


def open_sample(k, sd, kc, ema_offset, springlength, act, buf, rope_force, limit, raw,
                min_force, ctrl, servo, drum, moving, bias, armature, bias_entries,
                bias_table, armature_entries, armature_table):
    """The sample's start: :func:`measure`, the measurement row into ``raw[k]``, the
    smallest tension-only element force (``rope_force``, as MuJoCo applied it over the last
    step) into ``min_force[k]``, and :func:`apply_rows`. Returns (both tensions below
    ``limit``, that force)."""
    measure(sd, kc, ema_offset, springlength, act, buf)
    apply_rows(k, ctrl, servo, drum, moving, bias, armature, bias_entries, bias_table,
               armature_entries, armature_table)
    for i in range(7):
        raw[k, i, 0] = buf[i, 0]
        raw[k, i, 1] = buf[i, 1]
    f = rope_force[0]
    for i in range(1, rope_force.shape[0]):
        if rope_force[i] < f:
            f = rope_force[i]
    min_force[k] = f
    ok = abs(buf[0, 0]) < limit and abs(buf[0, 1]) < limit
    return ok, f


def close_sample(k, a, b, ca, cb, ctrl, motor, qpos, q_ids, u, q, frames, frame_every,
                 telemetry, telemetry_block):
    """The sample's end: the currents ``ca``, ``cb`` (A, within the limit) into the motors'
    controls, the commands as returned (``a``, ``b``) into ``u[k]``, (skip position, roll,
    drum angle; 0 without a drum: ``q_ids[2]`` < 0) into ``q[k]``, every ``frame_every``
    samples all coordinates into ``frames``, and the ``telemetry`` row into
    ``telemetry_block[k]`` (a block of width 0: none)."""
    for i in range(telemetry_block.shape[1]):
        telemetry_block[k, i] = telemetry[i]
    ctrl[motor[0]] = ca
    ctrl[motor[1]] = cb
    u[k, 0] = a
    u[k, 1] = b
    q[k, 0] = qpos[q_ids[0]]
    q[k, 1] = qpos[q_ids[1]]
    q[k, 2] = qpos[q_ids[2]] if q_ids[2] >= 0 else 0.0
    if k % frame_every == 0:
        row = k // frame_every
        for i in range(qpos.shape[0]):
            frames[row, i] = qpos[i]


_PYTHON: dict = {}


def compile_all(numba) -> None:
    """Swap in the compiled forms (once; see ``twin.plant.fused.warm_up``)."""
    jit_all(numba, globals(), NAMES, _PYTHON)


def python_forms() -> dict:
    """The functions as Python (their source, uncompiled), for tests."""
    g = globals()
    return {name: _PYTHON.get(name, g[name]) for name in NAMES}
