"""Where sweeps run: one ``concurrent.futures.Executor`` interface for a local process pool
(the default) and a Dask cluster (``dask.distributed``, the optional ``dask`` extra).

Sweep code submits module-level functions of picklable arguments and never asks which
executor it has, so a case gives the same result wherever it runs. Randomness is never shared
between cases: each case's seed comes from :func:`case_seed`.

Rollouts may run in threads of one process (MuJoCo's control callback is routed by ``MjData``,
``twin.plant.dispatch``), but each holds the GIL for its Python controller, so a Dask worker is
best started with one thread per process (``dask worker ADDRESS --nthreads 1 --nworkers N``).
"""

from __future__ import annotations

import hashlib
from concurrent.futures import Executor, Future, ProcessPoolExecutor
from typing import Any

import numpy as np

from twin.errors import BadInput

LOCAL_CLUSTER = "local-cluster"     # start a dask LocalCluster in-process (tests, one machine)


def case_seed(campaign_seed: int, identity: str) -> int:
    """A 32-bit seed for one case, from the campaign seed and the case's identity string.

    Depends on nothing else (not on the grid, its order or where the case runs), so a case
    keeps its seed when the grid grows, and distinct cases get independent streams."""
    words = np.frombuffer(hashlib.sha256(identity.encode()).digest(), dtype=np.uint32)
    return int(np.random.SeedSequence([int(campaign_seed), *map(int, words)])
               .generate_state(1, dtype=np.uint32)[0])


class DaskExecutor(Executor):
    """``Client.get_executor()`` that also closes the client (and a cluster it started)."""

    def __init__(self, client: Any, cluster: Any = None):
        self.client, self.cluster = client, cluster
        self._inner = client.get_executor(pure=False)

    def submit(self, fn, /, *args, **kwargs) -> Future:
        return self._inner.submit(fn, *args, **kwargs)

    def map(self, fn, *iterables, timeout=None, chunksize=1):
        return self._inner.map(fn, *iterables, timeout=timeout)

    def shutdown(self, wait: bool = True, *, cancel_futures: bool = False) -> None:
        self._inner.shutdown(wait=wait and not cancel_futures)
        self.client.close()
        if self.cluster is not None:
            self.cluster.close()

    @property
    def workers(self) -> int:
        return len(self.client.scheduler_info().get("workers", {}))


def _scheduler_address(scheduler: str) -> str:
    if scheduler == LOCAL_CLUSTER:
        return scheduler
    rest = scheduler.removeprefix("tcp://")
    host, sep, port = rest.rpartition(":")
    if not scheduler.startswith("tcp://") or not sep or not host or not port.isdigit():
        raise BadInput("--scheduler", f"must be tcp://HOST:PORT or {LOCAL_CLUSTER} "
                                      f"(got {scheduler!r})")
    return scheduler


def make_executor(scheduler: str | None = None, workers: int = 2) -> Executor:
    """A process pool of ``workers`` processes, or with ``scheduler`` an executor on the Dask
    cluster at ``tcp://HOST:PORT`` (whose own workers count; ``workers`` is ignored) or on a
    new in-process ``LocalCluster`` of ``workers`` single-threaded worker processes
    (``scheduler="local-cluster"``). Use it as a context manager."""
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise BadInput("--workers", f"must be an integer >= 1 (got {workers!r})")
    if scheduler is None:
        return ProcessPoolExecutor(max_workers=workers)
    address = _scheduler_address(scheduler)
    try:
        from distributed import Client, LocalCluster
    except ImportError:
        raise BadInput("--scheduler", "needs dask.distributed: pip install "
                                      "'hoist-twin[dask]'") from None
    if address == LOCAL_CLUSTER:
        cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                               dashboard_address=None)
        return DaskExecutor(Client(cluster), cluster)
    try:
        client = Client(address, timeout="10s")
    except (OSError, TimeoutError) as e:
        raise BadInput("--scheduler", f"cannot reach {address}: {e}") from None
    return DaskExecutor(client)
