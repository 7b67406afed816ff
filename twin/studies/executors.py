"""Where sweeps run: one ``concurrent.futures.Executor`` interface for a local process pool
(the default) and a Dask cluster (``dask.distributed``, the optional ``dask`` extra).

Sweep code submits module-level functions of picklable arguments and never asks which
executor it has, so a case gives the same result wherever it runs. Randomness is never shared
between cases: each case's seed comes from :func:`case_seed`.

Rollouts may run in threads of one process (MuJoCo's control callback is routed by ``MjData``,
``twin.plant.dispatch``), but each holds the GIL for its Python controller, so a Dask worker is
best started with one thread per process (``dask worker ADDRESS --nthreads 1 --nworkers N``).

Local workers die with their parent (``twin.pool``): a campaign killed with SIGKILL leaves no
process behind. A Dask ``LocalCluster``'s workers already exit with their parent
(``distributed.process``). The local cluster and its workers listen on 127.0.0.1 only, with no
dashboard (the scheduler's HTTP endpoint for health and metrics binds 127.0.0.1 too).

A ``--scheduler`` address is probed before a client is made: a Dask scheduler must answer
distributed's handshake and an ``identity`` request within ``SCHEDULER_TIMEOUT_S`` and have a
worker within as long (anything else listening there, or nothing, or no worker, is refused as
bad input); ``tls://`` addresses use Dask's own security configuration
(``distributed.comm.tls.*``, e.g. ``DASK_DISTRIBUTED__COMM__TLS__CA_FILE``). While a sweep
waits, :meth:`DaskExecutor.health` ends it once the cluster has had no workers for
``NO_WORKERS_S`` (its tasks would wait forever).
"""

from __future__ import annotations

import asyncio
import hashlib
import socket
import threading
import time
from concurrent.futures import Executor, Future
from typing import Any

import numpy as np

from twin.errors import BadInput, JobInterrupted
from twin.pool import process_pool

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
        self._idle_since: float | None = None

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
        info = self.client.scheduler_info(n_workers=0)
        return int(info.get("n_workers", len(info.get("workers", {}))))

    def health(self) -> None:
        """JobInterrupted if the cluster has had no workers for ``NO_WORKERS_S`` (the tasks
        would wait for one forever); called by a sweep while nothing finishes."""
        if self.workers > 0:
            self._idle_since = None
            return
        now = time.monotonic()
        if self._idle_since is None:
            self._idle_since = now
        elif now - self._idle_since > NO_WORKERS_S:
            raise JobInterrupted(f"the Dask cluster has had no workers for {NO_WORKERS_S:g} s")


SCHEDULER_TIMEOUT_S = 8.0           # the probe of a --scheduler address, in total
NO_WORKERS_S = 60.0                 # a cluster without workers this long ends the sweep
MAX_WORKERS = 256                   # local worker processes (a typo such as 20000 forks a lot)

__all__ = ["LOCAL_CLUSTER", "DaskExecutor", "case_seed", "make_executor", "process_pool"]


def _scheduler_address(scheduler: str) -> str:
    if scheduler == LOCAL_CLUSTER:
        return scheduler
    scheme, sep, rest = scheduler.partition("://")
    host, colon, port = rest.rpartition(":")
    if not sep or scheme not in ("tcp", "tls") or not colon or not host or \
            not port.isdigit() or not 0 < int(port) < 65536:
        raise BadInput("--scheduler", f"must be tcp://HOST:PORT, tls://HOST:PORT or "
                                      f"{LOCAL_CLUSTER} (got {scheduler!r})")
    return scheduler


def _probe(address: str, connection_args: dict[str, Any], timeout: float,
           hint: str = "") -> Any:
    """The reply of the server at ``address`` to distributed's handshake and ``identity``
    request, within ``timeout`` s in total; BadInput naming ``--scheduler`` if there is none."""
    from distributed.comm import connect
    from distributed.comm.addressing import get_address_host_port

    # a plain TCP connection first: nothing listening, or no such host, is said at once
    # (distributed's connect retries those until its timeout)
    host, port = get_address_host_port(address)
    try:
        with socket.create_connection((host, port), timeout=timeout):
            pass
    except OSError as e:
        raise BadInput("--scheduler", f"nothing reachable at {address}: "
                                      f"{e.strerror or e}") from None

    async def ask() -> Any:
        comm = await connect(address, timeout=timeout, **connection_args)
        try:
            await comm.write({"op": "identity", "reply": True})
            return await comm.read()
        finally:
            comm.abort()

    async def bounded() -> Any:
        return await asyncio.wait_for(ask(), timeout)

    out: dict[str, Any] = {}

    def target() -> None:
        try:
            out["reply"] = asyncio.run(bounded())
        except BaseException as e:       # noqa: BLE001  (reported below)
            out["error"] = e
    # in a thread of its own: the caller may already run an event loop (a notebook)
    t = threading.Thread(target=target, name="hoist-twin scheduler probe", daemon=True)
    t.start()
    t.join(timeout + 2.0)
    error = out.get("error")
    if t.is_alive() or isinstance(error, TimeoutError):
        raise BadInput("--scheduler", f"{address} did not answer as a Dask scheduler within "
                                      f"{timeout:g} s{hint}")
    if error is not None:
        # e.g. an HTTP server's reply read as frame lengths (MemoryError), a closed stream
        why = str(error).splitlines()[0][:120] if str(error) else ""
        raise BadInput("--scheduler", f"{address} does not speak Dask's protocol "
                                      f"({type(error).__name__}{': ' + why if why else ''})"
                                      f"{hint}")
    reply = out["reply"]
    if not isinstance(reply, dict) or reply.get("type") != "Scheduler":
        kind = reply.get("type") if isinstance(reply, dict) else type(reply).__name__
        raise BadInput("--scheduler", f"{address} is not a Dask scheduler (it answered as "
                                      f"{kind!r})")
    return reply


def _dask_client(address: str, timeout: float = SCHEDULER_TIMEOUT_S) -> Any:
    """A ``distributed.Client`` of the scheduler at ``address``, after :func:`_probe` found a
    Dask scheduler there; BadInput naming ``--scheduler`` otherwise."""
    from distributed import Client
    from distributed.security import Security

    security = Security()           # Dask's configuration: distributed.comm.tls.*
    hint = (" (tls:// uses Dask's TLS configuration: distributed.comm.tls.ca-file, "
            "client.cert, client.key)" if address.startswith("tls://") else "")
    try:
        args = security.get_connection_args("client")
    except Exception as e:      # noqa: BLE001  (a bad certificate path or file)
        raise BadInput("--scheduler", f"Dask's TLS configuration does not load: {e}") from None
    if address.startswith("tls://") and args.get("ssl_context") is None:
        raise BadInput("--scheduler", "tls:// needs Dask's TLS configuration, and none is set "
                                      "(distributed.comm.tls.ca-file, client.cert, client.key; "
                                      "e.g. DASK_DISTRIBUTED__COMM__TLS__CA_FILE)")
    _probe(address, args, timeout, hint)
    try:
        client = Client(address, timeout=f"{timeout}s", security=security)
    except (OSError, TimeoutError) as e:
        raise BadInput("--scheduler", f"cannot reach {address}: {e}{hint}") from None
    try:
        client.wait_for_workers(1, timeout=timeout)
    except TimeoutError:
        client.close()
        raise BadInput("--scheduler", f"the Dask scheduler at {address} has no workers (none "
                                      f"came within {timeout:g} s): start some with `dask "
                                      f"worker {address} --nthreads 1`") from None
    return client


def make_executor(scheduler: str | None = None, workers: int = 2,
                  timeout: float = SCHEDULER_TIMEOUT_S) -> Executor:
    """A process pool of ``workers`` processes (:func:`process_pool`), or with ``scheduler``
    an executor on the Dask cluster at ``tcp://HOST:PORT`` or ``tls://HOST:PORT`` (whose own
    workers count; ``workers`` is ignored) or on a new in-process ``LocalCluster`` of
    ``workers`` single-threaded worker processes on 127.0.0.1 without dashboards
    (``scheduler="local-cluster"``). ``timeout``: how long a scheduler may take to answer the
    probe, and to have a worker. Use it as a context manager."""
    if isinstance(workers, bool) or not isinstance(workers, int) or \
            not 1 <= workers <= MAX_WORKERS:
        raise BadInput("--workers", f"must be an integer in [1, {MAX_WORKERS}] (got "
                                    f"{workers!r})")
    if scheduler is None:
        return process_pool(workers)
    address = _scheduler_address(scheduler)
    try:
        from distributed import Client, LocalCluster
    except ImportError:
        raise BadInput("--scheduler", "needs dask.distributed: pip install "
                                      "'hoist-twin[dask]'") from None
    if address == LOCAL_CLUSTER:
        cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                               host="127.0.0.1", dashboard_address=None,
                               worker_dashboard_address=None)
        return DaskExecutor(Client(cluster), cluster)
    return DaskExecutor(_dask_client(address, timeout))
