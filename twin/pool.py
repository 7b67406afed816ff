"""A process pool whose workers die with their parent, for every sweep (campaigns, Table 2,
tuning): a job killed with SIGKILL leaves no worker behind.

Each worker asks the kernel to SIGKILL it when its parent dies (Linux
``prctl(PR_SET_PDEATHSIG)``: immediate, and it acts while the worker is busy in C code such as
``mj_step``), and runs a watchdog thread that exits the worker once its parent process is gone
(every platform, within ``WATCHDOG_PERIOD_S``). The kernel's signal is tied to the parent
*thread* that forked the worker, so the pool starts all its workers at once, from the thread
that makes it; the signal is asked for only when that is the main thread (a worker thread of
the caller may end before the pool), the watchdog always.
"""

from __future__ import annotations

import ctypes
import multiprocessing
import os
import signal
import sys
import threading
import time
from concurrent.futures import ProcessPoolExecutor
from typing import Any

WATCHDOG_PERIOD_S = 0.5
PR_SET_PDEATHSIG = 1                 # linux/prctl.h
# libc's prctl, looked up once at import, in the parent: a forked child (a pool worker, or the
# viewer's server before its exec) then loads nothing, since a dlopen after a fork can block
# on a loader lock that another thread of the parent held at the fork. A spawned worker
# imports this module afresh, in a process without other threads.
PRCTL = ctypes.CDLL(None, use_errno=True).prctl if sys.platform.startswith("linux") else None


def _die_with_parent(parent: int | None, pdeathsig: bool) -> None:
    """Pool initializer (module docstring): the worker goes when its parent does."""
    if pdeathsig and PRCTL is not None:
        PRCTL(PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
    parent = os.getppid() if parent is None else parent
    if os.getppid() != parent:                                 # it died before the prctl
        os._exit(1)

    def watch() -> None:
        while True:
            time.sleep(WATCHDOG_PERIOD_S)
            if os.getppid() != parent:
                os._exit(1)
    threading.Thread(target=watch, name="hoist-twin parent watchdog", daemon=True).start()


def _pid() -> int:
    return os.getpid()


def process_pool(workers: int, mp_context: Any = None) -> ProcessPoolExecutor:
    """A ``ProcessPoolExecutor`` of ``workers`` processes (``mp_context``: a multiprocessing
    context, default the platform's) that die with this process (module docstring), all
    started now by the calling thread."""
    ctx = mp_context or multiprocessing.get_context()
    forked = ctx.get_start_method() in ("fork", "spawn")       # parent: this process
    pool = ProcessPoolExecutor(max_workers=workers, mp_context=ctx,
                               initializer=_die_with_parent,
                               initargs=(os.getpid() if forked else None,
                                         threading.current_thread() is threading.main_thread()))
    for f in [pool.submit(_pid) for _ in range(workers)]:
        f.result()
    return pool
