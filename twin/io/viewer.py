"""Where a live rerun stream goes (:class:`Target`), the command line's rerun flags, and the
viewer or server process a target needs (:class:`Server`). The stream itself is
``twin.io.live``; this module does not import rerun, so the command line starts fast.

The flags follow rerun's own ``rr.script_add_args`` and the ``rerun`` CLI where they fit:

* ``spawn``: a native viewer on this machine, started as ``rerun --bind 127.0.0.1 --port P``
  (rerun's ``rr.spawn`` would listen on every interface), or the viewer already listening
  there; it stays open after the run;
* ``connect``: a running viewer or server at a ``rerun+http://HOST:PORT/proxy`` URL
  (default ``rerun+http://127.0.0.1:9876/proxy``, what a plain ``rerun`` listens on);
* ``serve-web``: a web viewer and gRPC server started as ``rerun --serve-web --bind 127.0.0.1``
  (rerun's ``rr.serve_web_viewer`` binds every interface), kept serving after the run until
  Ctrl-C, and ended with this process however it ends (on Linux: also SIGTERM or SIGKILL);
* ``stdout``: the .rrd stream on standard output, for ``hoist-twin run --stdout | rerun -``.

Servers listen on 127.0.0.1 unless ``bind`` says otherwise. Unlike rerun's scripts, nothing
is spawned by default (``--headless`` is the default here: a rollout is a batch job).
"""

from __future__ import annotations

import argparse
import contextlib
import importlib.util
import ipaddress
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from urllib.parse import quote, urlsplit

from twin.errors import BadInput
from twin.pool import PR_SET_PDEATHSIG, PRCTL

DEFAULT_PORT = 9876          # rerun's default gRPC port (viewer and server)
DEFAULT_WEB_PORT = 9090      # rerun's default web viewer port
DEFAULT_BIND = "127.0.0.1"
START_TIMEOUT_S = 20.0       # a viewer or server process has this long to start listening
KINDS = ("spawn", "connect", "serve-web", "stdout")


class LiveViewError(RuntimeError):
    """A viewer or server could not be started (exit 1: the environment, not the input)."""


@dataclass(frozen=True)
class Target:
    """Where a live stream goes: ``kind`` in KINDS; ``url`` for ``connect``; ``bind``,
    ``port`` (gRPC) and ``web_port`` (HTTP) for the servers of ``spawn``/``serve-web``."""

    kind: str
    url: str | None = None
    bind: str = DEFAULT_BIND
    port: int = DEFAULT_PORT
    web_port: int = DEFAULT_WEB_PORT

    @property
    def grpc_url(self) -> str:
        """The URL streams connect to (``connect``'s own, or the local server's)."""
        if self.kind == "connect" and self.url:
            return self.url
        host = _local_host(self.bind)
        return f"rerun+http://{_url_host(host)}:{self.port}/proxy"


def _local_host(bind: str) -> str:
    """The address to reach a server bound to ``bind`` from this machine."""
    ip = ipaddress.ip_address(bind)
    if ip.is_unspecified:
        return "127.0.0.1" if ip.version == 4 else "::1"
    return bind


def _url_host(host: str) -> str:
    return f"[{host}]" if ":" in host else host


# ------------------------------------------------------------------------------- command line
def add_flags(p: argparse.ArgumentParser, *, save_help: str, save_metavar: str) -> None:
    """The rerun flags of ``run`` and ``table2``: one live target, the servers' address and
    ports, and ``--record``/``--save`` (a file or folder written when the run is done)."""
    g = p.add_argument_group("rerun (live view while the simulation runs; "
                             "recordings written at the end)")
    g.add_argument("--record", "--save", dest="record", metavar=save_metavar, help=save_help)
    live = g.add_mutually_exclusive_group()
    live.add_argument("--spawn", action="store_true",
                      help="start a rerun viewer on this machine (listening on --bind:--port) "
                           "or use the one already there, and stream to it")
    live.add_argument("--connect", nargs="?", const=f"rerun+http://127.0.0.1:{DEFAULT_PORT}"
                      "/proxy", metavar="URL",
                      help="stream to a running viewer or server (a plain `rerun` listens on "
                           "the default, rerun+http://127.0.0.1:9876/proxy; a port number "
                           "means rerun+http://127.0.0.1:PORT/proxy)")
    live.add_argument("--serve-web", action="store_true",
                      help="host a web viewer at http://BIND:WEB_PORT and a gRPC server at "
                           "BIND:PORT, stream to them, and keep serving after the run until "
                           "Ctrl-C")
    live.add_argument("--stdout", action="store_true",
                      help="write the rerun stream to standard output (pipe it into "
                           "`rerun -`); human text goes to stderr")
    g.add_argument("--bind", default=DEFAULT_BIND, metavar="ADDR",
                   help="address the servers of --spawn and --serve-web listen on "
                        "(default %(default)s, this machine only; 0.0.0.0 for every interface)")
    g.add_argument("--port", type=int, default=DEFAULT_PORT, metavar="N",
                   help="gRPC port of --spawn and --serve-web (default %(default)s)")
    g.add_argument("--web-port", type=int, default=DEFAULT_WEB_PORT, metavar="N",
                   help="HTTP port of --serve-web's web viewer (default %(default)s)")


def target_from_args(args: argparse.Namespace) -> Target | None:
    """The live target the flags ask for (None: no live view); BadInput naming the flag."""
    kind = ("spawn" if args.spawn else "connect" if args.connect is not None else
            "serve-web" if args.serve_web else "stdout" if args.stdout else None)
    for flag, port in (("--port", args.port), ("--web-port", args.web_port)):
        if not 1 <= port <= 65535:
            raise BadInput(flag, f"must be a port number 1-65535 (got {port})")
    try:
        ipaddress.ip_address(args.bind)
    except ValueError:
        raise BadInput("--bind", f"must be an IP address such as 127.0.0.1 (got "
                                 f"{args.bind!r})") from None
    if kind is None:
        return None
    if kind == "serve-web" and args.port == args.web_port:
        raise BadInput("--web-port", f"must differ from --port ({args.port})")
    url = connect_url(args.connect) if kind == "connect" else None
    return Target(kind, url, args.bind, args.port, args.web_port)


def connect_url(text: str) -> str:
    """A ``--connect`` value as a URL: a port number means rerun+http://127.0.0.1:PORT/proxy;
    otherwise a rerun://, rerun+http:// or rerun+https:// URL with path /proxy."""
    if text.isdigit():
        port = int(text)
        if not 1 <= port <= 65535:
            raise BadInput("--connect", f"port must be 1-65535 (got {port})")
        return f"rerun+http://127.0.0.1:{port}/proxy"
    try:
        parts = urlsplit(text)
        port = parts.port                    # a port out of range or not a number raises
    except ValueError as e:                  # ... as does a malformed [IPv6] host
        raise BadInput("--connect", f"{e} in {text!r}") from None
    if parts.scheme not in ("rerun", "rerun+http", "rerun+https") or not parts.hostname or \
            parts.path != "/proxy" or port == 0:
        raise BadInput("--connect", f"expected rerun+http://HOST:PORT/proxy or a port number "
                                    f"(got {text!r})")
    return text


def _host_port(url: str) -> tuple[str, int]:
    parts = urlsplit(url)
    default = 443 if parts.scheme == "rerun+https" else DEFAULT_PORT
    return parts.hostname or "127.0.0.1", parts.port or default


def listening(host: str, port: int, timeout_s: float = 0.5) -> bool:
    """Whether something accepts TCP connections at host:port."""
    try:
        with socket.create_connection((host, port), timeout=timeout_s):
            return True
    except OSError:
        return False


def rerun_executable() -> list[str]:
    """The ``rerun`` command-line program of the installed rerun-sdk (the binary its
    ``rerun_cli`` package ships, so no Python wrapper stands between us and the process we
    start and stop), else ``rerun`` on PATH."""
    override = os.environ.get("RERUN_CLI_PATH")
    if override:
        return [override]
    spec = importlib.util.find_spec("rerun_cli")
    for folder in (spec.submodule_search_locations or []) if spec else []:
        exe = Path(folder) / ("rerun.exe" if os.name == "nt" else "rerun")
        if exe.exists():
            return [str(exe)]
    found = shutil.which("rerun")
    if found:
        return [found]
    raise LiveViewError("the rerun program was not found (pip install rerun-sdk)")


def _can_tie_to_parent() -> bool:
    """Linux's parent-death signal is tied to the thread that forks: asked for only from the
    main thread (a worker thread may end before the server should)."""
    return sys.platform.startswith("linux") and \
        threading.current_thread() is threading.main_thread()


def _dies_with_parent(parent: int):
    """``preexec_fn`` of the web server: the kernel sends it SIGTERM when this process dies
    (also by SIGTERM or SIGKILL, which run no ``finally``), as ``twin.pool`` does for workers.
    ``prctl`` was looked up at import (``twin.pool.PRCTL``): the child makes one foreign call
    and loads nothing (a dlopen between fork and exec can deadlock on a lock another thread
    held). Linux only (the caller checks)."""
    prctl = PRCTL

    def tie() -> None:
        prctl(PR_SET_PDEATHSIG, signal.SIGTERM, 0, 0, 0)
        if os.getppid() != parent:          # it died before the prctl
            os._exit(1)
    return tie


class Server:
    """The viewer (``spawn``) or web viewer and gRPC server (``serve-web``) process a live
    target needs, started by :meth:`start`; ``connect`` and ``stdout`` need none.

    A spawned viewer is its own session and outlives this process (close its window to end
    it). A web server is this process's child: :meth:`wait_and_stop` keeps it serving until
    Ctrl-C, then stops it. ``note(text)`` tells the user where to look (default: stderr)."""

    def __init__(self, target: Target, note=None):
        self.target = target
        self.note = note or (lambda text: print(text, file=sys.stderr))
        self.process: subprocess.Popen | None = None
        self._log: tempfile._TemporaryFileWrapper | None = None

    def start(self) -> Server:
        t = self.target
        if t.kind == "connect":
            host, port = _host_port(t.grpc_url)
            if not listening(host, port):
                raise BadInput("--connect", f"nothing listens at {t.grpc_url} (start a viewer "
                                            "with `rerun`, or use --spawn)")
            return self
        if t.kind not in ("spawn", "serve-web"):
            return self
        host = _local_host(t.bind)
        if t.kind == "spawn" and listening(host, t.port):
            self.note(f"streaming to the viewer already listening at {t.grpc_url}")
            return self
        if listening(host, t.port):
            raise BadInput("--port", f"{t.port} is in use on {host}")
        if t.kind == "serve-web" and listening(host, t.web_port):
            raise BadInput("--web-port", f"{t.web_port} is in use on {host}")
        cmd = [*rerun_executable(), "--bind", t.bind, "--port", str(t.port)]
        if t.kind == "serve-web":
            cmd += ["--serve-web", "--web-viewer-port", str(t.web_port)]
        else:
            cmd += ["--expect-data-soon"]
        self._log = tempfile.NamedTemporaryFile("w+b", prefix="hoist-twin-rerun-",
                                                suffix=".log")
        env = {**os.environ, "RERUN_APP_ONLY": "true"}   # as rr.spawn: no analytics prompt
        child = t.kind == "serve-web"       # ours: it goes when we do, even on SIGTERM/SIGKILL
        self.process = subprocess.Popen(cmd, stdin=subprocess.DEVNULL, stdout=self._log,
                                        stderr=subprocess.STDOUT, env=env,
                                        start_new_session=t.kind == "spawn",
                                        preexec_fn=_dies_with_parent(os.getpid())
                                        if child and _can_tie_to_parent() else None)
        deadline = time.monotonic() + START_TIMEOUT_S
        while not listening(host, t.port, 0.2):
            if self.process.poll() is not None or time.monotonic() > deadline:
                reason = self._last_log_line()
                self._terminate()
                what = "viewer (is there a display?)" if t.kind == "spawn" else "web server"
                raise LiveViewError(f"--{t.kind}: the rerun {what} did not start listening "
                                    f"on {host}:{t.port}" + (f": {reason}" if reason else ""))
            time.sleep(0.1)
        if t.kind == "serve-web":
            web = f"http://{_url_host(host)}:{t.web_port}?url={quote(t.grpc_url, safe='')}"
            self.note(f"web viewer at {web} (gRPC {t.grpc_url})")
        else:
            self.note(f"rerun viewer started, listening at {t.grpc_url}")
        return self

    def _last_log_line(self) -> str:
        if self._log is None:
            return ""
        self._log.seek(0)
        lines = [line.strip() for line in self._log.read().decode(errors="replace")
                 .splitlines() if line.strip()]
        return lines[-1][-300:] if lines else ""

    def _terminate(self) -> None:
        proc = self.process
        if proc is not None and proc.poll() is None:
            proc.send_signal(signal.SIGINT if os.name != "nt" else signal.SIGTERM)
            try:
                proc.wait(timeout=5)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
        if self._log is not None:
            self._log.close()
            self._log = None

    def wait_and_stop(self) -> None:
        """``serve-web``: keep the server up until Ctrl-C (or until it exits), then stop it.
        Other kinds return at once (a spawned viewer stays open by itself)."""
        try:
            if self.target.kind == "serve-web" and self.process is not None:
                self.note("serving the run; press Ctrl-C to stop")
                with contextlib.suppress(KeyboardInterrupt):
                    self.process.wait()
        finally:                 # a Ctrl-C outside the wait (e.g. in the note) stops it too
            self.stop()

    def stop(self) -> None:
        """Stop a web server started here (a spawned viewer is left open)."""
        if self.target.kind == "serve-web":
            self._terminate()
        elif self._log is not None:
            self._log.close()
            self._log = None


