"""One process-wide MuJoCo control callback that routes each call by its ``mjData``.

``mjcb_control`` is a single slot per process, and ``mj_step``, ``mj_forward``,
``mjd_transitionFD``, ``mujoco.rollout`` and even model compilation call whatever sits in it,
with whatever model and data they were given, from whatever thread runs them. Swapping the
slot per run lets one thread's controller be called with another thread's data; and a Python
callable in the slot makes every compile in the process fail (the bindings find no Python
object for the compiler's scratch data: "engine error: Python exception raised").

So the slot holds a C function pointer (a ``ctypes`` thunk) while any twin run is in progress:
it receives raw ``mjModel*``/``mjData*`` pointers, looks the data pointer up among the
registered runs and returns at once for any other (a compile, a linearization, another
thread's or a user's own MuJoCo loop). The slot is emptied again (or given back what it held)
when the last registration ends. While the twin runs, a foreign control callback is not
called; code of your own can take part through :func:`owning`.

Calling into Python at every physics step costs ~2.5 us a step (a quarter of a bare lab
step), and a sample needs it only at its first step. So where the C slot itself can be
reached (``mjcb_control`` of the bindings' own ``libmujoco``, checked at import), the slot is
kept empty during runs and the dispatcher is written into it only from the start of a
sample's stepping until its callback has run (:func:`step_firing`), counted so that threads
compose: while any loop of the process is waiting for its sample's callback, the slot holds
the dispatcher, which does nothing for the others' data. Where it cannot (:data:`FAST`
False), the dispatcher sits in the slot throughout, as before; the results are the same
either way.

A registration's ``fire()`` runs when the data's time reaches its ``next_t`` (a sampled
registration on the fast path: at the first step of each :func:`step_firing` call); exceptions
cannot cross the C boundary, so one raised by ``fire`` is kept as ``error``, the registration
goes quiet, and the owner re-raises it after ``mj_step`` returns.
"""

from __future__ import annotations

import contextlib
import ctypes
import math
import os
import threading
from collections.abc import Callable, Iterator

import mujoco

_CALLBACK = ctypes.CFUNCTYPE(None, ctypes.c_void_p, ctypes.c_void_p)


class Registration:
    """One ``mjData`` routed to ``fire`` (see the module docstring)."""

    __slots__ = ("data", "fire", "next_t", "error", "armed", "sampled")

    def __init__(self, data: mujoco.MjData, fire: Callable[[], None] | None, next_t: float):
        self.data, self.fire, self.next_t = data, fire, next_t
        self.error: BaseException | None = None
        self.armed = False               # inside step_firing, not yet fired
        self.sampled = False             # fires only from step_firing (FAST and sampled)

    def raise_error(self) -> None:
        if self.error is not None:
            error, self.error = self.error, None
            raise error


_entries: dict[int, Registration] = {}   # mjData address -> registration
_lock = threading.Lock()
_previous: list = [None]                 # what the slot held before the dispatcher
_holds = [0]                             # blocks inside held(): registrations and compiles


def _dispatch(model_ptr: int | None, data_ptr: int | None) -> None:
    e = _entries.get(data_ptr)
    if e is None:
        return
    if e.armed:              # a sample's first step (step_firing): no need to read the time
        _disarm(e)
    elif e.sampled or e.data.time < e.next_t:
        return
    try:
        e.fire()
    except BaseException as exc:         # noqa: BLE001  (re-raised by the owner)
        e.error = exc
        e.fire, e.next_t = _nothing, math.inf      # quiet from now on


_C_DISPATCH = _CALLBACK(_dispatch)       # kept alive for the process's lifetime


def _c_slot() -> ctypes.c_void_p | None:
    """MuJoCo's ``mjcb_control`` global itself, in the ``libmujoco`` the bindings use, or None
    if it cannot be found or is not the one ``mujoco.set_mjcb_control`` writes (checked).
    ctypes because the bindings offer only the setter: a set and a clear through it cost
    3.3 us, two writes of the C slot 0.27 us (``set_mjcb_control`` with a ctypes pointer
    stores that very pointer in the slot)."""
    folder = os.path.dirname(mujoco.__file__)
    names = sorted(n for n in os.listdir(folder) if n.startswith(("libmujoco", "mujoco.dll")))
    previous = mujoco.get_mjcb_control()
    for name in names:
        try:
            slot = ctypes.c_void_p.in_dll(ctypes.CDLL(os.path.join(folder, name)),
                                          "mjcb_control")
        except (OSError, ValueError):
            continue
        try:
            mujoco.set_mjcb_control(_C_DISPATCH)
            ours = slot.value == _ADDRESS
            mujoco.set_mjcb_control(None)
            ours = ours and slot.value is None
        finally:
            mujoco.set_mjcb_control(previous)
        if ours:
            return slot
    return None


_ADDRESS = ctypes.cast(_C_DISPATCH, ctypes.c_void_p).value
_SLOT = _c_slot()
FAST = _SLOT is not None                 # the dispatcher is in the slot only around samples
_firing = [0]         # loops waiting for their sample's callback, and steady registrations
_TARGET = None if FAST else _C_DISPATCH  # what the slot holds while runs are in progress


def step_firing(model: mujoco.MjModel, data: mujoco.MjData, reg: Registration,
                nstep: int = 1) -> None:
    """``mj_step(model, data, nstep=nstep)`` with the dispatcher in the control slot until
    ``reg`` (the data's registration, from :func:`owning`) has fired, i.e. in the first step
    of a sample: the registration takes it out again from its callback (unless another loop
    is firing meanwhile), so the other steps of the call reach no Python. Without
    :data:`FAST` the dispatcher is in the slot anyway and this is a plain ``mj_step``."""
    if _SLOT is None:
        mujoco.mj_step(model, data, nstep=nstep)
        return
    with _lock:
        reg.armed = True
        _fill_slot()
    try:
        mujoco.mj_step(model, data, nstep=nstep)
    finally:
        if reg.armed:                    # it did not fire (armed is only set and cleared
            _disarm(reg)                 # on this thread: here and in its callback)


def _disarm(reg: Registration) -> None:
    with _lock:
        reg.armed = False
        _empty_slot()


def _fill_slot() -> None:
    """One more reason for the dispatcher in the C slot (call with the lock held)."""
    _firing[0] += 1
    _SLOT.value = _ADDRESS


def _empty_slot() -> None:
    """One reason fewer (call with the lock held); the last empties the C slot."""
    _firing[0] -= 1
    if not _firing[0]:
        _SLOT.value = None


def _acquire() -> None:
    """One more user of the dispatcher (call with the lock held); the first installs it (with
    :data:`FAST`: empties the slot, which :func:`step_firing` fills around samples)."""
    _holds[0] += 1
    if _holds[0] == 1:
        current = mujoco.get_mjcb_control()
        _previous[0] = current if current is not _C_DISPATCH else None
        mujoco.set_mjcb_control(_TARGET)


def _release() -> None:
    """One user fewer (call with the lock held); the last gives the slot back, or, if
    someone set another callback meanwhile, installs that one again (with :data:`FAST` the
    slot writes around samples have taken it out of the C slot)."""
    _holds[0] -= 1
    if _holds[0] == 0:
        current = mujoco.get_mjcb_control()
        mujoco.set_mjcb_control(_previous[0] if current is _TARGET else current)
        _previous[0] = None


@contextlib.contextmanager
def held() -> Iterator[None]:
    """Keep the slot as during runs inside the block (the dispatcher, or empty with
    :data:`FAST`), e.g. around a model compile, which runs the control callback on scratch
    data (a Python callable there would make it fail)."""
    with _lock:
        _acquire()
    try:
        yield
    finally:
        with _lock:
            _release()


def installed() -> bool:
    """The dispatcher is in MuJoCo's control slot (through the bindings, or written into
    the C slot around a sample)."""
    return mujoco.get_mjcb_control() is _C_DISPATCH or \
        (_SLOT is not None and _SLOT.value == _ADDRESS)


@contextlib.contextmanager
def owning(data: mujoco.MjData, fire: Callable[[], None] | None = None,
           next_t: float = -math.inf, *, sampled: bool = False) -> Iterator[Registration]:
    """Route MuJoCo's control callback for ``data`` to ``fire()`` inside the block (from
    ``next_t`` on; the registration's ``next_t`` may be moved by ``fire``), for your own
    ``mj_step`` calls: the dispatcher stays in the slot throughout the block. With
    ``sampled`` the caller steps with :func:`step_firing` instead, and the slot holds the
    dispatcher only until each of those calls has fired (the twin's sampled loops). With
    ``fire`` None the data is only shielded: no callback reaches it."""
    key = data._address
    reg = Registration(data, fire if fire is not None else _nothing,
                       next_t if fire is not None else math.inf)
    steady = FAST and fire is not None and not sampled
    reg.sampled = FAST and sampled
    with _lock:
        if key in _entries:
            raise RuntimeError("this MjData is already driven by another sampled loop")
        _entries[key] = reg
        _acquire()
        if steady:
            _fill_slot()
    try:
        yield reg
    finally:
        with _lock:
            _entries.pop(key, None)
            if steady:
                _empty_slot()
            _release()


def _nothing() -> None:
    pass


def inert(data: mujoco.MjData) -> contextlib.AbstractContextManager[Registration]:
    """Shield ``data`` inside the block: the twin's own forward passes, linearizations and
    equilibrium solves reach no control callback, whoever's sits in the slot."""
    return owning(data)


@contextlib.contextmanager
def suspended() -> Iterator[None]:
    """Empty the control slot for the block (bare-``mj_step`` benchmarks); refused while a
    run is in progress."""
    with _lock:
        if _holds[0]:
            raise RuntimeError("cannot suspend the control callback while runs are in progress")
        previous = mujoco.get_mjcb_control()
        mujoco.set_mjcb_control(None)
    try:
        yield
    finally:
        with _lock:
            mujoco.set_mjcb_control(previous)


def compile_xml(xml: str) -> mujoco.MjModel:
    """``MjModel.from_xml_string`` with the dispatcher held (see :func:`held`)."""
    with held():
        return mujoco.MjModel.from_xml_string(xml)
