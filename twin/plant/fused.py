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

import threading
import warnings
from collections.abc import Callable

import numpy as np

from controllers import kernels as ck
from twin.plant import kernels as pk

COMPILED = ck.COMPILED     # numba is installed (False after a failed compile: _fall_back)
KINDS = {"pid": 0, "afodst": 1}

# address slots of the table (P) and its sizes (D)
(SD, KC, FLAGS, SPRING, ACT, BUF, ROPE, RAW, MINF, CTRL, DRUM, MOVING, BIAS, ARM, BE, BT, AE,
 AT, MOTOR, QPOS, QIDS, U, Q, FRAMES, TEL, BLOCK, STATE, CONST, OUT, N_SLOTS) = range(30)
(D_N, D_NROPE, D_NU, D_NBCOL, D_NTEN, D_M, D_A, D_NQ, D_NF, D_W, D_EVERY, D_SERVO, D_NS, D_NC,
 D_KIND, N_SIZES) = range(16)
FLAG_EMA_OFFSET, FLAG_LIMIT, FLAG_CURRENT_LIMIT, FLAG_APPLIED = range(4)

# Set by warm_up (numba's carray and the two pointer casts), and the compiled sample.
carray = _f64 = _i64 = None
sample = None


def _sample(k, P, D):
    """One sample: returns (status, smallest element force); status 0 done, 1 a tension
    beyond the limit (nothing after the measurement was run), 2 currents that are not two
    numbers within the limit (the caller records the sample). Compiled by warm_up."""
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


def _pointer_casts(types, intrinsic):
    """numba intrinsics: the float64 and int64 pointers at an int64 address."""
    def cast(to):
        @intrinsic
        def as_pointer(typingctx, addr):
            sig = types.CPointer(to)(types.int64)

            def codegen(context, builder, signature, args):
                return builder.inttoptr(args[0], context.get_value_type(signature.return_type))
            return sig, codegen
        return as_pointer
    return cast(types.float64), cast(types.int64)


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
        warm_up()
        fn = sample
        try:
            fn = sample.overloads[sample.signatures[0]].entry_point
        except (AttributeError, KeyError, IndexError):   # pragma: no cover (another numba)
            pass
        return fn, self.P, self.D


# Called (from a timer thread) when warm_up takes longer than WARM_NOTICE_S: the command line
# sets it to a one-line note on stderr, since a fresh install's first run compiles for ~20 s.
NOTICE: Callable[[], None] | None = None
WARM_NOTICE_S = 2.0
_warm = [False]
_warm_lock = threading.Lock()


def warm_up() -> None:
    """Import numba, swap in the compiled kernels (``twin.plant.kernels``,
    ``controllers.kernels``) and compile them for the types the plant and the controllers pass
    (or load them from numba's disk cache: ~0.6 s, plus ~0.8 s to import numba), once per
    process, without running them; :data:`NOTICE` is called if it takes longer than
    WARM_NOTICE_S (a first compile: ~16-23 s). Without numba, nothing: the Python forms run."""
    global carray, _f64, _i64, sample
    if not COMPILED or _warm[0]:
        return
    with _warm_lock:
        if _warm[0]:
            return
        timer = threading.Timer(WARM_NOTICE_S, NOTICE) if NOTICE is not None else None
        if timer is not None:
            timer.daemon = True
            timer.start()
        try:
            import numba
            from numba import types
            from numba.extending import intrinsic

            pk.compile_all(numba)
            ck.compile_all(numba)
            carray = numba.carray
            _f64, _i64 = _pointer_casts(types, intrinsic)
            sample = ck.njit(numba, _sample)
            f1, f2, f3 = types.float64[::1], types.float64[:, ::1], types.float64[:, :, ::1]
            i1, i2 = types.int64[::1], types.int64[:, ::1]
            i, f, b = types.int64, types.float64, types.boolean
            pk.measure.compile((f2, f1, b, f1, f1, f2))
            pk.apply_rows.compile((i, f1, i, f1, f1, f2, f1, i2, f2, i1, f2))
            pk.open_sample.compile((i, f2, f1, b, f1, f1, f2, f1, f, f3, f1, f1, i, f1, f1,
                                    f2, f1, i2, f2, i1, f2))
            pk.close_sample.compile((i, f, f, f, f, f1, i1, f1, i1, f2, f2, f2, i, f1, f2))
            ck.pid_step.compile((f1, f1, f2, f1))
            ck.afodst_step.compile((f1, f1, f2, f1, f1))
            sample.compile((i, i1, i1))
        except Exception as e:          # noqa: BLE001  (a numba that cannot compile here)
            _fall_back(e)
        finally:
            if timer is not None:
                timer.cancel()
        _warm[0] = True


def _fall_back(error: Exception) -> None:
    """numba imported but did not compile: the Python forms again (the same numbers,
    slower), and one warning."""
    global COMPILED
    for module in (pk, ck):
        for name, fn in module.python_forms().items():
            setattr(module, name, fn)
    COMPILED = False
    warnings.warn(f"hoist-twin: numba could not compile the per-sample code ({error}); "
                  "running it as Python (the same results, slower)", RuntimeWarning,
                  stacklevel=3)
