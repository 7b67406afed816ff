"""A whole sample in one compiled call, for the built-in controllers' compiled forms on the
MuJoCo plant: ``kernels.open_sample``, the controller's step (``controllers.kernels``) and
``kernels.close_sample``, the same functions the sampled loop otherwise calls one by one (so
the numbers are the same; ``tests/test_compiled_controllers.py`` compares whole runs).

Why: each call from Python into compiled code costs ~1 us warm and ~5 us inside the loop, most
of it numba's unboxing of each array argument (~0.1 us each warm: ~30 arrays a sample), and a
PID sample made three such calls. Here the arrays reach the compiled code as one table of their
addresses (``Table``), which keeps references to them, so they live as long as the table; every
array is C-contiguous and float64 or int64 (checked when the table is built).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from controllers import kernels as ck
from twin.plant import kernels as pk

COMPILED = pk.COMPILED and ck.COMPILED
KINDS = {"pid": 0, "afodst": 1}

# address slots of the table (P) and its sizes (D)
(SD, KC, FLAGS, SPRING, ACT, BUF, ROPE, RAW, MINF, CTRL, DRUM, MOVING, BIAS, ARM, BE, BT, AE,
 AT, MOTOR, QPOS, QIDS, U, Q, FRAMES, TEL, BLOCK, STATE, CONST, OUT, N_SLOTS) = range(30)
(D_N, D_NROPE, D_NU, D_NBCOL, D_NTEN, D_M, D_A, D_NQ, D_NF, D_W, D_EVERY, D_SERVO, D_NS, D_NC,
 D_KIND, N_SIZES) = range(16)
FLAG_EMA_OFFSET, FLAG_LIMIT, FLAG_CURRENT_LIMIT, FLAG_APPLIED = range(4)

if COMPILED:
    from numba import carray, types
    from numba.extending import intrinsic

    @intrinsic
    def _f64(typingctx, addr):
        """The float64 pointer at address ``addr``."""
        sig = types.CPointer(types.float64)(types.int64)

        def codegen(context, builder, signature, args):
            return builder.inttoptr(args[0], context.get_value_type(signature.return_type))
        return sig, codegen

    @intrinsic
    def _i64(typingctx, addr):
        """The int64 pointer at address ``addr``."""
        sig = types.CPointer(types.int64)(types.int64)

        def codegen(context, builder, signature, args):
            return builder.inttoptr(args[0], context.get_value_type(signature.return_type))
        return sig, codegen

    @pk._jit
    def sample(k, P, D):
        """One sample: returns (status, smallest element force); status 0 done, 1 a tension
        beyond the limit (nothing after the measurement was run), 2 currents that are not two
        numbers within the limit (the caller records the sample)."""
        n = D[D_N]
        flags = carray(_f64(P[FLAGS]), 4)
        buf = carray(_f64(P[BUF]), (7, 2))
        ctrl = carray(_f64(P[CTRL]), D[D_NU])
        ok, f = pk.open_sample(
            k, carray(_f64(P[SD]), (2, 8)), carray(_f64(P[KC]), 4),
            flags[FLAG_EMA_OFFSET] != 0.0, carray(_f64(P[SPRING]), 2),
            carray(_f64(P[ACT]), 2), buf, carray(_f64(P[ROPE]), D[D_NROPE]), flags[FLAG_LIMIT],
            carray(_f64(P[RAW]), (n, 7, 2)), carray(_f64(P[MINF]), n), ctrl, D[D_SERVO],
            carray(_f64(P[DRUM]), n), carray(_f64(P[MOVING]), n),
            carray(_f64(P[BIAS]), (D[D_NU], D[D_NBCOL])), carray(_f64(P[ARM]), D[D_NTEN]),
            carray(_i64(P[BE]), (D[D_M], 2)), carray(_f64(P[BT]), (n, D[D_M])),
            carray(_i64(P[AE]), D[D_A]), carray(_f64(P[AT]), (n, D[D_A])))
        flags[FLAG_APPLIED] = k
        if not ok:
            return 1, f
        s, c = carray(_f64(P[STATE]), D[D_NS]), carray(_f64(P[CONST]), D[D_NC])
        out, tel = carray(_f64(P[OUT]), 2), carray(_f64(P[TEL]), D[D_W])
        if D[D_KIND] == 0:
            ck.pid_step(s, c, buf, out)
        else:
            ck.afodst_step(s, c, buf, out, tel)
        a, b = out[0], out[1]
        lim = flags[FLAG_CURRENT_LIMIT]
        if not (-lim <= a <= lim and -lim <= b <= lim):
            return 2, f
        nq = D[D_NQ]
        pk.close_sample(k, a, b, a, b, ctrl, carray(_i64(P[MOTOR]), 2),
                        carray(_f64(P[QPOS]), nq), carray(_i64(P[QIDS]), 3),
                        carray(_f64(P[U]), (n, 2)), carray(_f64(P[Q]), (n, 3)),
                        carray(_f64(P[FRAMES]), (D[D_NF], nq)), D[D_EVERY], tel,
                        carray(_f64(P[BLOCK]), (n, D[D_W])))
        return 0, f


class Table:
    """The addresses (``P``) and sizes (``D``) of one run's arrays for :func:`sample`; holds
    the arrays themselves, so the addresses stay valid while the table lives."""

    def __init__(self, arrays: dict[int, np.ndarray], sizes: dict[int, int]):
        self.arrays = arrays
        P = np.zeros(N_SLOTS, dtype=np.int64)
        for slot, a in arrays.items():
            if not (isinstance(a, np.ndarray) and a.flags.c_contiguous and
                    a.dtype in (np.float64, np.int64)):
                raise ValueError(f"slot {slot}: a C-contiguous float64 or int64 array "
                                 f"is needed (got {getattr(a, 'dtype', type(a))})")
            P[slot] = a.ctypes.data
        missing = set(range(N_SLOTS)) - set(arrays)
        if missing:
            raise ValueError(f"slots {sorted(missing)} are not given")
        D = np.zeros(N_SIZES, dtype=np.int64)
        for i, v in sizes.items():
            D[i] = v
        self.P, self.D = P, D

    def runner(self) -> tuple[Callable, np.ndarray, np.ndarray]:
        """``(fn, P, D)``: ``fn(k, P, D) -> (status, smallest element force)`` runs sample
        ``k`` (numba's entry point for the compiled signature where it can be found: it skips
        the dispatcher's type resolution, ~1 us a call)."""
        if not sample.signatures:
            sample.compile((types.int64, types.int64[::1], types.int64[::1]))
        fn = sample
        try:
            fn = sample.overloads[sample.signatures[0]].entry_point
        except (AttributeError, KeyError, IndexError):   # pragma: no cover (another numba)
            pass
        return fn, self.P, self.D
