"""Live view (issue 15): runs streamed to a real rerun server while they simulate, the
command line's rerun flags, and the chunked loop that feeds them (bitwise the plain run)."""

from __future__ import annotations

import contextlib
import json
import os
import signal
import socket
import subprocess
import sys
import threading
import time
import warnings
from pathlib import Path

import numpy as np
import pytest
import rerun as rr

import twin
from twin.io import live, viewer
from twin.io.cli import main
from twin.io.recording import TIMELINE

ROOT = Path(__file__).resolve().parent.parent
LAB = twin.preset("lab")


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _recordings(path: Path) -> dict[str, list]:
    """The chunks of each recording in an .rrd, by recording id."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")          # a server's file has no footer until it ends
        reader = rr.chunk.RrdReader(path)
        return {s.recording_id: list(reader.stream(store=s)) for s in reader.recordings()}


def _rows(path: Path) -> list:
    """Every chunk of every recording in an .rrd."""
    return [c for chunks in _recordings(path).values() for c in chunks]


def _scalars(chunks, entity: str) -> tuple[np.ndarray, np.ndarray, int]:
    """(sim_time s, values, number of chunks) of a Scalars entity over all its chunks."""
    times, values, count = [], [], 0
    for c in chunks:
        if c.entity_path != entity or c.is_static:
            continue
        rb = c.to_record_batch()
        if "Scalars:scalars" not in rb.schema.names:
            continue
        count += 1
        times.append(rb.column(TIMELINE).cast("int64").to_numpy() * 1e-9)
        values += rb.column("Scalars:scalars").to_pylist()
    if not times:
        return np.zeros(0), np.zeros(0), 0
    t = np.concatenate(times)
    order = np.argsort(t, kind="stable")
    return t[order], np.array(values, dtype=float).reshape(len(t))[order], count


def _texts(chunks, entity: str) -> list[str]:
    out = []
    for c in chunks:
        if c.entity_path == entity:
            rb = c.to_record_batch()
            for name in ("TextLog:text", "TextDocument:text"):
                if name in rb.schema.names:
                    out += [x[0] if isinstance(x, list) else x for x in rb.column(name).to_pylist()]
    return out


class RerunServer:
    """``rerun --serve-grpc --bind 127.0.0.1 --port P --save FILE``, headless, on loopback."""

    def __init__(self, tmp_path: Path):
        self.port = _free_port()
        self.path = tmp_path / "server.rrd"
        self.url = f"rerun+http://127.0.0.1:{self.port}/proxy"
        env = {**os.environ, "XDG_CONFIG_HOME": str(tmp_path), "XDG_DATA_HOME": str(tmp_path),
               "RERUN_APP_ONLY": "true"}
        self.proc = subprocess.Popen(
            [*viewer.rerun_executable(), "--serve-grpc", "--bind", "127.0.0.1", "--port",
             str(self.port), "--save", str(self.path)], stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL, env=env)
        deadline = time.monotonic() + 20
        while not viewer.listening("127.0.0.1", self.port, 0.2):
            assert self.proc.poll() is None and time.monotonic() < deadline, "server down"
            time.sleep(0.1)

    def chunks(self, entity: str = "/tension/left", rows: int | None = None,
               timeout_s: float = 20.0) -> list:
        """The saved chunks, once ``entity`` has ``rows`` rows (the server writes as data
        arrive)."""
        deadline = time.monotonic() + timeout_s
        while True:
            with contextlib.suppress(RuntimeError, OSError):
                chunks = _rows(self.path) if self.path.exists() else []
                if rows is None or len(_scalars(chunks, entity)[0]) >= rows:
                    return chunks
            assert time.monotonic() < deadline, f"{entity}: fewer than {rows} rows arrived"
            time.sleep(0.2)

    def stop(self) -> None:
        # SIGTERM, not SIGINT: in the full suite SIGINT did not stop the server (every
        # teardown took the whole 10 s wait, then the kill; measured with --durations), SIGTERM
        # stops it at once. The tests have read the saved file before this.
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
            try:
                self.proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()


@pytest.fixture
def server(tmp_path):
    s = RerunServer(tmp_path)
    yield s
    s.stop()


@pytest.mark.parametrize("plant", ["mujoco", "ode"])
def test_chunked_run_is_bitwise_the_plain_run(plant):
    faults = [twin.Fault("right", "efficiency", 1.0, 0.2, 0.5)]
    kw = dict(faults=faults, duration_s=0.6, plant=plant)
    a = twin.simulate(LAB, "afodst", **kw)
    calls = []
    b = twin.simulate(LAB, "afodst", on_chunk=lambda r, k0, k1: calls.append(
        (k0, k1, r.samples_done, float(r.tension_n[k1 - 1, 0]))), chunk_s=0.037, **kw)
    assert [c[:2] for c in calls] == [(k, min(k + 37, 600)) for k in range(0, 600, 37)]
    assert all(done == k1 for _, k1, done, _ in calls)          # the record is filled to k1
    assert [c[3] for c in calls] == [a.tension_n[k1 - 1, 0] for _, k1, _, _ in calls]
    for name in ("tension_n", "current_cmd_a", "current_a", "carriage_m", "motor_speed_rad_s",
                 "ema_force_n", "skip_roll_rad", "motor_torque_n_m", "frame_qpos"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    for key, arr in a.telemetry.items():
        np.testing.assert_array_equal(arr, b.telemetry[key], err_msg=key)


def test_chunk_hook_is_checked():
    with pytest.raises(twin.BadInput, match="chunk_s"):
        twin.simulate(LAB, "pid", duration_s=0.1, on_chunk=lambda *a: None, chunk_s=0)
    with pytest.raises(twin.BadInput, match="on_chunk"):
        twin.simulate(LAB, "pid", duration_s=0.1, on_chunk=3)


def test_stream_reaches_the_server_while_the_run_goes_on(server):
    """The server's saved file has the first chunks while the run is still stepping, and,
    at the end, every tension sample, bitwise, with the events and the summary."""
    target = viewer.Target("connect", server.url)
    view = live.LiveView(live.open_stream(target), LAB, min_interval_s=0.0)
    seen_mid_run = []

    def hook(r, k0, k1):
        view(r, k0, k1)
        if k1 == 750:                       # half way: it must be on the server already
            view.rec.flush(timeout_sec=10)
            seen_mid_run.append(len(_scalars(server.chunks(rows=750), "/tension/left")[0]))

    faults = [twin.Fault("right", "efficiency", 1.0, 0.5, 1.0)]
    r = twin.simulate(LAB, "pid", faults=faults, duration_s=1.5, on_chunk=hook, chunk_s=0.25,
                      meta={"condition": None})
    assert seen_mid_run and seen_mid_run[0] >= 750
    chunks = server.chunks(rows=1500)
    for entity, col in (("/tension/left", 0), ("/tension/right", 1)):
        t, v, count = _scalars(chunks, entity)
        np.testing.assert_array_equal(v, r.tension_n[:, col])
        np.testing.assert_allclose(t, r.time_s, atol=1e-9)
        assert count == 6                   # sent in the 0.25 s chunks, not at the end
    _, v, _ = _scalars(chunks, "/ema/right/current_cmd")
    np.testing.assert_array_equal(v, r.current_cmd_a[:, 1])
    events = _texts(chunks, "/events")
    assert any("right EMA fault injected" in e for e in events)
    assert any("run complete, 1500 samples" in e for e in events)
    about = _texts(chunks, "/about")
    assert any("rms dF" in a for a in about)
    assert any(c.entity_path == "/hoist/ropes" and not c.is_static for c in chunks)


def test_cli_run_connect_streams_every_sample_and_still_writes_the_file(server, tmp_path,
                                                                        capsys):
    out = tmp_path / "run.rrd"
    assert main(["run", "--controller", "pid", "--duration", "0.8", "--connect", server.url,
                 "--record", str(out), "--json", "-", "--quiet"]) == 0
    captured = capsys.readouterr()
    assert captured.out.lstrip().startswith("{")
    t, v, _ = _scalars(server.chunks(rows=800), "/tension/left")
    t_file, v_file, _ = _scalars(_rows(out), "/tension/left")
    assert len(t) == 800
    np.testing.assert_array_equal(v, v_file)


def test_table2_streams_each_condition_with_the_controllers_overlaid(server, capsys):
    assert main(["table2", "--duration", "0.6", "--connect", server.url, "--quiet"]) == 0
    server.chunks("/afodst/tension/left", rows=4 * 600)
    recordings = _recordings(server.path)
    assert len(recordings) == 4                           # one per condition
    for chunks in recordings.values():
        for c in ("pid", "afsmc", "afodst"):              # the three controllers in each
            t, _, _ = _scalars(chunks, f"/{c}/tension/left")
            assert len(t) == 600, c


def test_stdout_stream_is_a_recording(tmp_path):
    """``run --stdout`` writes an .rrd stream on stdout and its human text on stderr."""
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    p = subprocess.run([sys.executable, "-m", "twin", "run", "--controller", "pid",
                        "--duration", "0.4", "--stdout"], capture_output=True, env=env,
                       timeout=120, check=True)
    path = tmp_path / "out.rrd"
    path.write_bytes(p.stdout)
    t, _, _ = _scalars(_rows(path), "/tension/left")
    assert len(t) == 400
    assert b"lab / pid" in p.stderr


def _listening_addresses(port: int) -> set[str]:
    """Local addresses of the TCP sockets listening on ``port`` (Linux /proc/net)."""
    out = set()
    for name in ("tcp", "tcp6"):
        path = Path("/proc/net") / name
        if not path.exists():
            continue
        for line in path.read_text().splitlines()[1:]:
            local, state = line.split()[1], line.split()[3]
            addr, p = local.rsplit(":", 1)
            if state == "0A" and int(p, 16) == port:              # 0A: LISTEN
                if len(addr) == 8:
                    out.add(socket.inet_ntop(socket.AF_INET, bytes.fromhex(addr)[::-1]))
                else:
                    out.add(addr)
    return out


def _sigint_default() -> None:
    """In the child before exec: Ctrl-C as a terminal delivers it. Ignored signals are
    inherited, and Python installs its KeyboardInterrupt handler only for a SIGINT that is
    not ignored at startup. A shell without job control starts a background job (``cmd &``,
    as the full suite was run) with SIGINT ignored, the pytest process inherits that, and the
    served run then waited forever for a Ctrl-C it never saw (faulthandler: the main thread in
    the server's wait). No library in the suite sets it, as far as checked: after every test
    of the files that start processes, servers or clusters (campaign, robust, cli, api,
    threads, tuning, live, examples, recording, gym), run in the foreground, SIGINT stayed
    Python's default handler."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


@pytest.mark.skipif(not Path("/proc/net/tcp").exists(), reason="reads /proc/net/tcp")
def test_serve_web_binds_loopback_and_stops_on_ctrl_c(tmp_path):
    port, web = _free_port(), _free_port()
    env = {**os.environ, "PYTHONPATH": str(ROOT), "XDG_CONFIG_HOME": str(tmp_path),
           "XDG_DATA_HOME": str(tmp_path), "PYTHONFAULTHANDLER": "1"}
    proc = subprocess.Popen([sys.executable, "-m", "twin", "run", "--controller", "none",
                             "--duration", "0.3", "--serve-web", "--port", str(port),
                             "--web-port", str(web)], stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, env=env, preexec_fn=_sigint_default)
    lines: list[bytes] = []
    reader = threading.Thread(target=lambda: lines.extend(proc.stderr), daemon=True)
    reader.start()
    try:
        deadline = time.monotonic() + 60
        while not (viewer.listening("127.0.0.1", port) and viewer.listening("127.0.0.1", web)):
            assert proc.poll() is None and time.monotonic() < deadline, b"".join(lines)
            time.sleep(0.2)
        assert _listening_addresses(port) == {"127.0.0.1"}
        assert _listening_addresses(web) == {"127.0.0.1"}
        # Ctrl-C once the run is over and the server is kept for the user (a Ctrl-C during
        # the run is the run's own interruption, exit 130)
        while not any(b"press Ctrl-C to stop" in line for line in list(lines)):
            assert proc.poll() is None and time.monotonic() < deadline, b"".join(lines)
            time.sleep(0.2)
    finally:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout=30)
        except subprocess.TimeoutExpired:
            # SIGABRT makes faulthandler print every thread's stack: the failure says where
            proc.send_signal(signal.SIGABRT)
            proc.wait(timeout=30)
            reader.join(timeout=10)
            pytest.fail("no exit within 30 s of Ctrl-C; its threads:\n" +
                        b"".join(lines).decode()[-6000:])
    reader.join(timeout=10)
    err = b"".join(lines).decode()
    assert proc.returncode == 0, err
    assert f"http://127.0.0.1:{web}?url=rerun%2Bhttp" in err
    assert not viewer.listening("127.0.0.1", port)         # the server went with it


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="Linux parent-death signal")
def test_serve_web_server_goes_with_a_killed_run(tmp_path):
    """SIGTERM (timeout, systemd, docker stop) runs no cleanup in the twin (nor does
    SIGKILL: the same parent-death signal covers it): the kernel ends its web server (a
    child) with it instead of leaving it on its ports."""
    port, web = _free_port(), _free_port()
    env = {**os.environ, "PYTHONPATH": str(ROOT), "XDG_CONFIG_HOME": str(tmp_path),
           "XDG_DATA_HOME": str(tmp_path)}
    proc = subprocess.Popen([sys.executable, "-m", "twin", "run", "--controller", "none",
                             "--duration", "0.3", "--serve-web", "--port", str(port),
                             "--web-port", str(web)], stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, env=env)
    deadline = time.monotonic() + 60
    while not viewer.listening("127.0.0.1", port):
        assert proc.poll() is None and time.monotonic() < deadline, proc.stderr.read()
        time.sleep(0.2)
    proc.send_signal(signal.SIGTERM)
    proc.wait(timeout=30)
    assert proc.returncode == -signal.SIGTERM
    deadline = time.monotonic() + 10
    while viewer.listening("127.0.0.1", port) or viewer.listening("127.0.0.1", web):
        assert time.monotonic() < deadline, "the rerun server outlived the killed run"
        time.sleep(0.2)


def test_spawn_streams_to_a_viewer_already_listening(server, capsys):
    assert main(["run", "--controller", "none", "--duration", "0.3", "--spawn", "--port",
                 str(server.port)]) == 0
    assert "already listening" in capsys.readouterr().err
    assert len(_scalars(server.chunks(rows=300), "/tension/left")[0]) == 300


def test_spawn_that_cannot_start_is_one_line_exit_1(capsys, monkeypatch):
    monkeypatch.setenv("RERUN_CLI_PATH", "false")
    assert main(["run", "--controller", "none", "--duration", "0.1", "--spawn", "--port",
                 str(_free_port())]) == 1
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "--spawn" in err
    assert "LiveViewError" not in err                  # a message, not a type name


def test_a_viewer_gone_at_the_end_loses_no_output(tmp_path, capsys, monkeypatch):
    """The stream's final flush fails (a viewer that died, e.g. spawned without a display):
    the run's other outputs are written, one line says what the view missed, exit 1. The
    'viewer' accepts connections and drops them at once."""
    monkeypatch.setattr(live, "FLUSH_TIMEOUT_S", 0.5)
    sink = socket.socket()
    sink.bind(("127.0.0.1", 0))
    sink.listen()
    port = sink.getsockname()[1]

    def drop() -> None:
        with contextlib.suppress(OSError):
            while True:
                sink.accept()[0].close()
    threading.Thread(target=drop, daemon=True).start()
    out = tmp_path / "run.json"
    try:
        code = main(["run", "--controller", "none", "--duration", "0.1", "--connect",
                     f"rerun+http://127.0.0.1:{port}/proxy", "--json", str(out)])
    finally:
        sink.close()
    err = capsys.readouterr().err
    assert code == 1, err
    assert "the viewer did not receive the end of the run" in err
    assert json.loads(out.read_text())["samples"] == 100


@pytest.mark.parametrize("argv, flag", [
    (["--connect", "http://127.0.0.1:9876"], "--connect"),
    (["--connect", "99999"], "--connect"),
    (["--connect", "rerun+http://127.0.0.1:99999/proxy"], "--connect"),   # ValueError
    (["--connect", "rerun+http://127.0.0.1:port/proxy"], "--connect"),
    (["--connect", "rerun+http://[::1/proxy"], "--connect"),
    (["--connect", "rerun+http://127.0.0.1:0/proxy"], "--connect"),
    (["--serve-web", "--port", "0"], "--port"),
    (["--serve-web", "--bind", "localhost-ish"], "--bind"),
    (["--serve-web", "--port", "9000", "--web-port", "9000"], "--web-port"),
    (["--stdout", "--json", "-"], "--json"),
    (["--stdout", "--trace", "-"], "--trace"),
])
def test_bad_rerun_flags_exit_2_naming_the_flag(argv, flag, capsys):
    assert main(["run", "--duration", "0.1", *argv]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and flag in err


def test_connect_to_nothing_is_refused_before_the_run(capsys):
    url = f"rerun+http://127.0.0.1:{_free_port()}/proxy"
    t0 = time.perf_counter()
    assert main(["run", "--duration", "12", "--connect", url]) == 2
    assert time.perf_counter() - t0 < 5                  # refused, not run for 12 s
    assert "nothing listens" in capsys.readouterr().err


def test_live_only_one_target(capsys):
    with pytest.raises(SystemExit) as e:
        main(["run", "--spawn", "--stdout"])
    assert e.value.code == 2


def test_table2_marks_a_run_whose_view_missed_its_end():
    """A live view whose final flush failed (the viewer gone) marks its run, so that table2
    exits 1 after writing its outputs, as run does; the others stay unmarked."""
    from twin.studies import table2

    class Hook:
        delivery_error = None

        def __init__(self, lost: bool) -> None:
            self.lost = lost

        def __call__(self, r, k0, k1) -> None:
            if k1 >= r.samples and self.lost:
                self.delivery_error = "transport closed"

    class Live:
        def hook(self, name, condition):
            return Hook(lost=(name, condition) == ("pid", 3))

    _, runs = table2.run_table2(duration_s=0.01, workers=0, live=Live())
    assert table2.delivery_errors(runs) == ["transport closed"]
    assert [key for key, r in runs.items() if "live_delivery_error" in r.meta] == [(3, "pid")]
    _, runs = table2.run_table2(duration_s=0.01, workers=0)
    assert table2.delivery_errors(runs) == []
