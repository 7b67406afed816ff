"""What a native control-callback gate would save (issue 11, item 9): `python
benchmarks/native_gate_probe.py` (needs numba, which the twin does not depend on).

The twin's dispatcher (twin/plant/dispatch.py) is a ctypes thunk: MuJoCo calls into Python on
every physics step, though the controller runs only at the sample instants (1 in 10 steps on
the lab). This probe times 20 000 steps of the lab model three ways in one run, thread CPU
time: bare ``mj_step`` (empty slot); a Python thunk doing the dispatcher's work (look the data
up, compare its time with the next sample instant, fire); and a numba ``cfunc`` doing the same
lookup and comparison natively, calling the same Python ``fire`` only at sample instants. The
``fire`` here does almost nothing, so the difference between the last two is the thunk's cost.

The numba gate reads ``mjData.time`` at a byte offset found at run time (two sentinels written
to ``d.time``) and the registration table through raw addresses: it is a measurement, not
code for the twin. Measured 2026-12-16 (2 cores, other jobs running): bare 14.7 us per step,
Python thunk 18.7, native gate 15.1 (that includes the Python fire at 1 step in 10): the thunk
costs ~36 us per 1 kHz sample, a quarter of bare stepping, the native gate ~4. But importing
numba and compiling the cfunc cost ~1.2 s per process (0.6-0.7 s import, ~0.5 s compile,
also with cache=True), which a 12 s lab run (~2.5 s) would not earn back; a C extension would
avoid that but needs a compiler at install time. Neither is in the twin (docs/speed.md).
"""

import ctypes
import time
from pathlib import Path

import llvmlite.ir as ir
import mujoco
import numpy as np
from numba import carray, cfunc, types
from numba.extending import intrinsic

MODEL = Path(__file__).resolve().parents[1] / "models" / "blair_hoist_lab.xml"
STEPS_PER_SAMPLE = 10
STEPS = 20_000
SLOTS = 64


def time_offset(d: mujoco.MjData) -> int:
    """Byte offset of ``time`` in ``mjData``: the first double that follows two sentinels
    written to ``d.time`` (it sits after the solver statistics, ~160 kB in; reading stops
    there, inside the struct)."""
    i = 0
    while True:
        d.time = 1234.5678125
        if ctypes.c_double.from_address(d._address + 8 * i).value == d.time:
            d.time = 8765.4321875
            if ctypes.c_double.from_address(d._address + 8 * i).value == d.time:
                d.time = 0.0
                return 8 * i
        i += 1


@intrinsic
def _i64(typingctx, addr):
    sig = types.CPointer(types.int64)(types.int64)
    return sig, lambda ctx, b, s, a: b.inttoptr(a[0], ctx.get_value_type(s.return_type))


@intrinsic
def _f64(typingctx, addr):
    sig = types.CPointer(types.float64)(types.int64)
    return sig, lambda ctx, b, s, a: b.inttoptr(a[0], ctx.get_value_type(s.return_type))


@intrinsic
def _call(typingctx, fn, arg):
    def codegen(ctx, b, s, a):
        fnty = ir.FunctionType(ir.VoidType(), [ir.IntType(64)])
        b.call(b.inttoptr(a[0], fnty.as_pointer()), [a[1]])
        return ctx.get_dummy_value()
    return types.void(types.int64, types.int64), codegen


def main() -> None:
    m = mujoco.MjModel.from_xml_path(str(MODEL))
    d = mujoco.MjData(m)
    period = STEPS_PER_SAMPLE * m.opt.timestep
    half_dt = 0.5 * m.opt.timestep         # fire at the first step of each period
    toff = time_offset(d)
    table = np.zeros(SLOTS, dtype=np.int64)
    next_t = np.full(SLOTS, np.inf)
    table[0] = d._address
    fired = [0]

    def fire(addr: int) -> None:
        fired[0] += 1
        next_t[0] += period

    fire_c = ctypes.CFUNCTYPE(None, ctypes.c_void_p)(fire)
    taddr, naddr = table.ctypes.data, next_t.ctypes.data
    faddr = ctypes.cast(fire_c, ctypes.c_void_p).value

    @cfunc(types.void(types.int64, types.int64), nopython=True)
    def gate(model_ptr, data_ptr):
        tab, nt = carray(_i64(taddr), (SLOTS,)), carray(_f64(naddr), (SLOTS,))
        for i in range(SLOTS):
            if tab[i] == data_ptr:
                if _f64(data_ptr + toff)[0] >= nt[i] - half_dt:
                    _call(faddr, data_ptr)
                return

    def thunk(model_ptr, data_ptr):
        if data_ptr == d._address and d.time >= next_t[0] - half_dt:
            fire(data_ptr)

    cb = ctypes.CFUNCTYPE(None, ctypes.c_void_p, ctypes.c_void_p)
    ways = {"bare mj_step": None, "python thunk": cb(thunk), "native gate": cb(gate.address)}
    for _ in range(2):
        for label, slot in ways.items():
            mujoco.mj_resetData(m, d)
            next_t[0], fired[0] = 0.0, 0
            mujoco.set_mjcb_control(slot)
            t0 = time.thread_time()
            mujoco.mj_step(m, d, nstep=STEPS)
            us = (time.thread_time() - t0) / STEPS * 1e6
            mujoco.set_mjcb_control(None)
            print(f"{label:13s} {us:6.2f} us per step, {us * STEPS_PER_SAMPLE:6.1f} us per "
                  f"sample, fired {fired[0]}")


if __name__ == "__main__":
    main()
