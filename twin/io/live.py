"""Live view: a run streamed to a rerun viewer while it simulates.

:class:`LiveView` is an ``on_chunk`` hook (``twin.simulate(..., on_chunk=view)``): after
each chunk of simulated time (``chunk_s``, 0.25 s by default) it sends the new samples with
``send_columns``: the same entities, legend names, 3D scene and blueprint as a recording file
(``twin.io.recording``), so the viewer fills in as the run goes; at the last sample it sends
the events and the run summary. A file written at the end (``--record``) is unchanged.
Where the stream goes: :class:`twin.io.viewer.Target` (spawned viewer, a URL, a web server,
stdout).

>>> import twin
>>> from twin.io import live, viewer
>>> target = viewer.Target("connect", "rerun+http://127.0.0.1:9876/proxy")  # doctest: +SKIP
>>> view = live.LiveView(live.open_stream(target), twin.preset("lab"))       # doctest: +SKIP
>>> r = twin.simulate(twin.preset("lab"), "afodst", on_chunk=view)           # doctest: +SKIP
"""

from __future__ import annotations

import os
import sys
import time
import uuid
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import rerun as rr
import rerun.blueprint as rrb
from rerun.error_utils import catch_and_log_exceptions

from twin.errors import BadInput
from twin.io import recording
from twin.io.recording import (
    APPLICATION_ID,
    COMPARISON_APPLICATION_ID,
    FRAME_EVERY,
    PALETTE,
    _Run,
    default_blueprint,
    default_exaggeration,
    signal_series,
)
from twin.io.viewer import Target
from twin.plant.params import PlantParams
from twin.sim.rollout import Rollout

DEFAULT_CHUNK_S = 0.25       # simulated seconds between looks at the run
# Each send costs ~25 ms of wall time here (46 send_columns calls and the 3D frames, lab run,
# 2-core machine): sending at most every 0.2 s of wall time keeps a live view within ~15 %
# of the run's own wall time; the viewer still updates five times a second.
DEFAULT_MIN_INTERVAL_S = 0.2
FLUSH_TIMEOUT_S = 10.0       # at the end of a run, for the last chunk to reach the viewer


def open_stream(target: Target, app_id: str = APPLICATION_ID,
                recording_id: str | uuid.UUID | None = None) -> rr.RecordingStream:
    """A recording stream sending to ``target`` (its server must be up: :class:`Server`).
    Streams of one ``recording_id`` from several processes make one recording."""
    if os.environ.get("RERUN", "").strip().lower() in ("0", "false", "off", "no"):
        raise BadInput(f"--{target.kind}", "rerun logging is switched off (RERUN=off in the "
                                           "environment)")
    rec = rr.RecordingStream(app_id, recording_id=recording_id or uuid.uuid4())
    if target.kind == "stdout":
        rec.stdout()
    else:
        rec.connect_grpc(target.grpc_url)
    return rec


# ------------------------------------------------------------------------------- the stream
@dataclass(frozen=True)
class Slot:
    """One run's place in a live recording: entity ``prefix`` (``""``, or ``"pid/"`` in a
    comparison), ``color`` (None: per series, as a single run's recording), and ``index``
    (the comparison's hoists stand side by side)."""

    name: str
    prefix: str = ""
    color: tuple[int, int, int] | None = None
    index: int = 0


def comparison_slots(names: Sequence[str]) -> list[Slot]:
    """Slots of a comparison recording, as ``recording.write_comparison`` lays it out."""
    return [Slot(n, f"{n}/", PALETTE[i % len(PALETTE)], i) for i, n in enumerate(names)]


def _series(r: Rollout, slot: Slot, n: int, start: int) -> list[recording.Series]:
    series = signal_series(r, n, start)
    if slot.color is None:
        return series
    return recording.comparison_series(series, slot.name, slot.color)


def structure_blueprint(slots: Sequence[Slot], telemetry_keys: Mapping[str, Mapping[str, int]],
                        k: float, has_scene: bool) -> rrb.Blueprint:
    """The blueprint of a recording of ``slots`` whose controllers report
    ``telemetry_keys[name]``, before any sample exists (panels follow the series' paths)."""
    runs = []
    for slot in slots:
        empty = Rollout.empty(0, 1, np.zeros(2), dict(telemetry_keys[slot.name]), 1e-3)
        runs.append(_Run(slot.name, slot.prefix, empty, None, _series(empty, slot, 0, 0),
                         slot.color))
    return default_blueprint(runs, k, has_scene)


class LiveView:
    """Streams one run to ``stream`` as it goes: use it as ``on_chunk`` (see the module
    docstring). ``blueprint``: the layout to send (default: this run's own); comparisons
    pass the layout of all their runs (:func:`structure_blueprint`). After a failure call
    :meth:`fail` with the record and the error; the stream is flushed at the end either way,
    and closed if ``close`` (the view made or owns the stream). New samples are sent at
    each call, but at most every ``min_interval_s`` of wall time (0: every call); what
    arrives is the same either way, only in fewer, longer chunks."""

    def __init__(self, stream: rr.RecordingStream, params: PlantParams, *,
                 slot: Slot | None = None, title: str | None = None,
                 exaggeration: float | None = None, blueprint: rrb.Blueprint | None = None,
                 close: bool = True, min_interval_s: float = DEFAULT_MIN_INTERVAL_S):
        self.rec, self.params = stream, params
        self.slot, self.title = slot, title
        self.exaggeration, self.blueprint, self.close_stream = exaggeration, blueprint, close
        self.min_interval_s = min_interval_s
        self.k = 0                       # samples sent
        self.last_send = -float("inf")   # wall clock (monotonic) of the last send
        self.started = self.finished = False
        self.delivery_error: str | None = None   # the final flush failed (see _finish)

    def __call__(self, r: Rollout, k0: int, k1: int) -> None:
        if not self.started:
            self._start(r)
        last = k1 >= r.samples
        if last or time.monotonic() - self.last_send >= self.min_interval_s:
            self._send(r, self.k, k1)
            self.last_send = time.monotonic()
        if last:
            self._finish(r, None)

    def fail(self, r: Rollout | None, error: str) -> None:
        """Send what ran since the last chunk and the error at the failure time."""
        if r is None or self.finished:
            return
        if not self.started:
            self._start(r)
        self._send(r, self.k, r.samples_done)
        self._finish(r, error)

    # ------------------------------------------------------------------------
    def _run(self, r: Rollout, series: list[recording.Series],
             error: str | None = None) -> _Run:
        s = self.slot
        return _Run(s.name, s.prefix, r, error, series, s.color)

    def _start(self, r: Rollout) -> None:
        self.started = True
        if self.slot is None:
            self.slot = Slot(recording._run_title(r.meta))
        k = default_exaggeration(r) if self.exaggeration is None else float(self.exaggeration)
        self.k_factor = k
        self.geometry, self.note = recording.scene_geometry(r, self.params)
        # the fault windows are scheduled before the run: their events go out as reached
        self.faults = recording.fault_events(r, r.samples)
        run = self._run(r, _series(r, self.slot, 0, 0))
        with self._strict():
            if self.blueprint is None:
                self.blueprint = default_blueprint([run], k, self.geometry is not None)
            self.rec.send_blueprint(self.blueprint, make_active=True, make_default=True)
            if self.title or self.slot.prefix == "":
                self.rec.send_recording_name(self.title or self.slot.name)
            self.rec.log("/", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
            recording._send_events(self.rec, run, [(0.0, "INFO", f"{run.name}: run started")])
            recording._log_about(self.rec, run, k, self.note)
            if self.geometry is not None:
                offset = np.array([3.0 * self.params.rope_spacing_m * self.slot.index, 0, 0])
                recording._log_scene_static(self.rec, run, self.geometry, k, offset)

    def _send(self, r: Rollout, k0: int, k1: int) -> None:
        if k1 <= k0:
            return
        run = self._run(r, _series(r, self.slot, k1, k0))
        with self._strict():
            recording._log_signals(self.rec, run, start=k0, stop=k1, static=k0 == 0)
            t0, t1 = r.time_s[k0], r.time_s[k1 - 1]
            recording._send_events(self.rec, run, [e for e in self.faults if t0 <= e[0] <= t1])
            if self.geometry is not None:
                f = np.arange(recording._first(k0, FRAME_EVERY), k1, FRAME_EVERY)
                frames = self.geometry.frames(r.frame_qpos[f // FRAME_EVERY], r.tension_n[f],
                                              self.k_factor, q0=r.frame_qpos[0])
                recording._log_frames(self.rec, run, self.geometry, frames, r.time_s[f])
        self.k = k1

    def _finish(self, r: Rollout, error: str | None) -> None:
        self.finished = True
        run = self._run(r, [], error)
        with self._strict():
            recording._send_events(self.rec, run, [recording.end_event(run)])
            recording._log_about(self.rec, run, self.k_factor, self.note)
        try:
            self.rec.flush(timeout_sec=FLUSH_TIMEOUT_S)
        except RuntimeError as e:       # the viewer is gone (e.g. --spawn without a display):
            # the run and its other outputs are not lost for it; the caller decides the exit
            self.delivery_error = str(e)
            print(f"hoist-twin: live view: the viewer did not receive the end of the run "
                  f"({e})", file=sys.stderr)
        if self.close_stream:
            self.rec.disconnect()

    @staticmethod
    def _strict():
        return catch_and_log_exceptions(context="hoist-twin live view", strict=True)


@dataclass(frozen=True)
class ComparisonLive:
    """Picklable factory of the live views of a comparison (``table2``): ``hook(name, key)``
    opens a stream to ``target`` under the recording id of ``key`` (e.g. the condition), in
    whichever process runs that job, and returns the :class:`LiveView` for it."""

    target: Target
    params: PlantParams
    names: tuple[str, ...]
    telemetry_keys: Mapping[str, Mapping[str, int]]
    recording_ids: Mapping[int, str]
    titles: Mapping[int, str]
    exaggeration: float
    has_scene: bool = True

    def hook(self, name: str, key: int) -> LiveView:
        slots = {s.name: s for s in comparison_slots(self.names)}
        blueprint = structure_blueprint(list(slots.values()), self.telemetry_keys,
                                        self.exaggeration, self.has_scene)
        stream = open_stream(self.target, COMPARISON_APPLICATION_ID, self.recording_ids[key])
        stream.send_recording_name(self.titles[key])
        return LiveView(stream, self.params, slot=slots[name], exaggeration=self.exaggeration,
                        blueprint=blueprint)
