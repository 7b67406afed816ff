"""The sampled closed loop, for every plant: the one place where "measure, schedules,
controller, currents, record" happens, at each 1 kHz sample instant, with the currents held
(zero-order hold) over the period that follows.

On the MuJoCo plant the sample runs inside MuJoCo's control callback (routed to this loop by
``twin.plant.dispatch``); on the ODE plant between integration intervals. The loop owns the
run's seeds (winding disturbance and sensor noise are spawned from one ``SeedSequence``), its
schedules, the sensor corruption, the divergence check and the records.
"""

from __future__ import annotations

import contextlib
import gc
import math
import operator
import os
import threading
import time
import traceback
from collections.abc import Callable, Iterator
from typing import Any

import numpy as np

from controllers.base import Controller, Measurements
from twin.errors import ControllerFailed, SimulationDiverged, SimulationFailed
from twin.plant import fused
from twin.plant.base import Plant
from twin.plant.faults import Fault, FaultSchedule
from twin.plant.mjcf import SIDES
from twin.plant.profile import DrumSchedule, Event, Profile
from twin.sim.rollout import FRAME_EVERY, Rollout

BLOWUP_FACTOR = 1e3          # |tension| beyond this many static tensions counts as diverged


def seeded_generators(seed: int) -> tuple[np.random.Generator, np.random.Generator]:
    """(winding disturbance, sensor noise) generators of a run's seed."""
    winding, sensor = np.random.SeedSequence(seed).spawn(2)
    return np.random.default_rng(winding), np.random.default_rng(sensor)


_gc_lock = threading.Lock()
_gc_paused = [0, False]      # loops running with the collector paused; was it enabled


@contextlib.contextmanager
def collector_paused() -> Iterator[None]:
    """Pause the cyclic garbage collector while any loop of the process is stepping (the
    controllers' short-lived per-sample objects triggered ~100 collections per 12 s lab run,
    ~3 % of its wall time; the loop creates no cycles). Counted, so threads compose."""
    with _gc_lock:
        if _gc_paused[0] == 0:
            _gc_paused[1] = gc.isenabled()
            gc.disable()
        _gc_paused[0] += 1
    try:
        yield
    finally:
        with _gc_lock:
            _gc_paused[0] -= 1
            if _gc_paused[0] == 0 and _gc_paused[1]:
                gc.enable()


class SampledLoop:
    """One run of ``controller`` (or of externally given currents) on ``plant``.

    ``sample(k)`` is the per-sample work. :meth:`run_to` drives the plant to a sample; the
    step-wise API (``twin.Simulation``) instead senses the plant between periods and hands
    that measurement to the next sample (``presensed``), which gives the same numbers.
    """

    def __init__(self, plant: Plant, controller: Controller | None, faults: list[Fault],
                 duration_s: float, seed: int, meta: dict[str, Any] | None = None,
                 telemetry_keys: dict[str, int] | None = None, profile: Profile | None = None,
                 events: tuple[Event, ...] = ()):
        p = plant.p
        self.plant, self.controller = plant, controller
        self.period = p.control_period_s
        self.n = n = int(round(duration_s / self.period))
        times = np.arange(n) * self.period
        winding_rng, self.rng = seeded_generators(seed)
        self.drum = DrumSchedule.build(p, times, winding_rng, profile, tuple(events))
        self.faults = FaultSchedule.build(faults, times)
        self.brakes = bool(getattr(controller, "brakes_on", False))
        eq = plant.solve_equilibrium()
        plant.reset(eq, hold_current=not self.brakes)
        if controller is not None:
            try:
                controller.reset()
            except SimulationFailed:
                raise
            except (Exception, SystemExit) as e:     # the user's code, as in step()
                raise ControllerFailed(0.0, f"reset() raised {type(e).__name__}: {e}") from e
        if telemetry_keys is None:
            telemetry_keys = dict(getattr(controller, "telemetry_keys", {}) or {})
        self.rec = rec = Rollout.empty(n, plant.ncoord, eq.tension_n, telemetry_keys,
                                       self.period)
        rec.params = p
        rec.fault_injected[:] = self.faults.injected()
        rec.vertical_length_m[:] = self.drum.vertical_length
        rec.payload_kg[:] = self.drum.payload_kg
        self.min_force = rec.min_segment_tension_n
        rec.meta = {"preset": p.preset_name,
                    "controller": getattr(controller, "name", type(controller).__name__)
                    if controller is not None else None,
                    "seed": seed, "duration_s": duration_s, "control_period_s": self.period,
                    "timestep_s": plant.dt, **(meta or {})}
        plant.prepare(self.drum, self.faults, self.brakes)
        self.k = 0
        self.limit = BLOWUP_FACTOR * max(float(np.abs(eq.tension_n).max()), 1.0)
        self.current_limit = p.current_limit_a
        self.noise = p.tension_noise_n
        self.quantum = 2 * math.pi / p.encoder_counts_per_rev if p.encoder_counts_per_rev \
            else 0.0
        self.raw = np.zeros((n, 7, 2))        # Measurements rows, as the controller saw them
        self.q = np.zeros((n, 3))
        self.u = rec.current_cmd_a
        # A controller's telemetry_buffer (its telemetry_keys' values in one float array,
        # refreshed in place by each step) is copied into one block per run by the plant's
        # close_sample and split into the keys by finish(); otherwise each step's telemetry
        # values are kept as a tuple (below).
        width = sum(a.shape[1] if a.ndim > 1 else 1 for a in rec.telemetry.values())
        buffer = getattr(controller, "telemetry_buffer", None)
        if not (width and isinstance(buffer, np.ndarray) and buffer.dtype == np.float64
                and buffer.shape == (width,)):
            width = 0
        self.telemetry_block = np.full((n, width), math.nan)
        self.no_telemetry_row = np.full(width, math.nan)
        self.telemetry_src = buffer if width else self.no_telemetry_row
        # the plant fills the measurement rows, smallest element forces, current commands,
        # positions, frames and the telemetry block (MuJoCo: compiled, twin.plant.kernels);
        # the kernels and the controllers' compiled steps are compiled first (once a process)
        fused.warm_up()
        plant.bind_records(self.raw, self.min_force, self.u, self.q, rec.frame_qpos,
                           FRAME_EVERY, self.limit, self.telemetry_block)
        # A built-in controller's compiled form runs inside the plant's compiled sample (one
        # call a sample: twin.plant.fused) where the sample needs nothing in Python: no sensor
        # noise or quantization, no presensed measurement, no external currents.
        self.fused = None
        if controller is not None and not (self.noise or self.quantum):
            fuse = getattr(plant, "fuse", None)
            self.fused = fuse(controller, self.current_limit, self.telemetry_src) \
                if fuse is not None else None
        # Telemetry rows are kept as the controller's own values (a tuple per sample) and
        # unpacked once in finish(): a numpy row write per key and sample cost ~0.35 us each.
        keys = list(rec.telemetry) if not width else []
        self.telemetry_rows: list[tuple] = []
        self.telemetry_of = (operator.itemgetter(*keys) if len(keys) > 1 else
                             (lambda tel, key=keys[0]: (tel[key],)) if keys else None)
        # a sample the controller skipped (externally given currents): NaN of each key's width
        self.no_telemetry = tuple((math.nan,) * a.shape[1] if a.ndim > 1 else math.nan
                                  for a in rec.telemetry.values())
        self.presensed: Measurements | None = None   # the step-wise API's measurement
        self.currents: np.ndarray | None = None      # externally given currents (no controller)
        self.wall_s = 0.0
        self.unpacked = 0            # samples already unpacked into the record by finish()
        self.valid_k: int | None = None   # telemetry that did not fit from this sample on
        self.telemetry_unpacked = 0

    # ---------------------------------------------------------------- per sample
    def sample(self, k: int) -> None:
        plant = self.plant
        y = self.presensed
        fused = self.fused
        if fused is not None and y is None and self.currents is None:
            fn, P, D = fused
            try:
                status, plant.last_min_force = fn(k, P, D)
            except Exception as e:              # noqa: BLE001  (raised in the controller)
                raise ControllerFailed(k * self.period, f"step() raised "
                                                        f"{type(e).__name__}: {e}") from e
            if status:
                self.fused_status(k, status)
            plant.apply(k)                 # the schedules' rest (the rows are written)
            self.k = k + 1
            return
        if y is None:
            # the sensors as computed before the callback, with the model as it was: schedule
            # changes (e.g. a transmission re-base) act from this sample on. The plant records
            # the measurement row and the smallest element force.
            if not plant.open_sample(k):
                self.check(k, plant.meas)
            y = plant.meas
            if self.noise or self.quantum:
                y = self.corrupt(y)
                self.raw[k] = Measurements.rows(y)
        else:
            # the measurement row as the controller is given it, recorded before it runs: a
            # controller that edits its measurement in place changes neither the record nor
            # the metrics
            self.raw[k] = Measurements.rows(y)
            self.min_force[k] = plant.min_segment_force()
        plant.apply(k)
        controller = self.controller
        external = self.currents is not None
        if external:
            u = self.currents
        else:
            try:
                u = controller.step(k * self.period, y)
            except SimulationFailed:         # the controller reports a failure itself
                raise
            except (Exception, SystemExit) as e:   # the user's code: a failure of the run
                raise ControllerFailed(k * self.period, f"step() raised "
                                                        f"{type(e).__name__}: {e}"
                                                        f"{_where(e)}") from e
        # The drive takes two finite currents and clips them to +/- i_max. Checked here, so
        # that NaN or a value beyond MuJoCo's 1e10 "bad control" limit never reaches the
        # plant (MuJoCo would zero every control of the step and print a warning).
        lim = self.current_limit
        try:
            a, b = u.tolist() if u.__class__ is np.ndarray else u
            ok = -lim <= a <= lim and -lim <= b <= lim
            if ok:
                a, b = float(a), float(b)
        except (TypeError, ValueError):
            ok = False
        tel = self.no_telemetry_row if external else self.telemetry_src
        if ok:
            plant.close_sample(k, a, b, a, b, tel)
        else:
            self.close_limited(k, u, tel)
        if self.telemetry_of is not None:
            if external:
                self.telemetry_rows.append(self.no_telemetry)
            else:
                try:
                    self.telemetry_rows.append(self.telemetry_of(controller.telemetry))
                except Exception as e:         # noqa: BLE001  (the user's telemetry object)
                    raise ControllerFailed(k * self.period, self.telemetry_error(e)) from e
        self.k = k + 1

    def fused_status(self, k: int, status: int) -> None:
        """A compiled sample that stopped short: 1, a tension beyond the limit (raised as
        divergence); 2, currents that are not two numbers within the limit (clipped and
        recorded as the Python sample does, or ControllerFailed)."""
        if status == 1:
            self.check(k, self.plant.meas)
        self.close_limited(k, self.controller.output, self.telemetry_src)

    def close_limited(self, k: int, u: Any, telemetry: np.ndarray) -> None:
        """Sample ``k``'s end for currents ``u`` that are not two numbers within the limit:
        clipped (or ControllerFailed, :meth:`limited`), recorded as returned."""
        ca, cb = self.limited(k, u).tolist()     # refuses all but two finite numbers
        a, b = np.asarray(u, dtype=float).tolist()
        self.plant.close_sample(k, a, b, ca, cb, telemetry)  # commands recorded before the clip

    @staticmethod
    def _first_misfit(j: int, shape: tuple, rows: list, b: int, nrows: int) -> int:
        """Offset (from ``b``) of the first telemetry row whose ``j``-th value is not a
        number of ``shape`` (the error path only)."""
        return next((i for i in range(nrows - b) if _misfits(rows[b + i][j], shape)), 0)

    def telemetry_error(self, e: Exception) -> str:
        """The message for a ``telemetry`` that does not hold its declared keys."""
        what = f"lacks the key {e}" if isinstance(e, KeyError) else \
            f"cannot be read ({type(e).__name__}: {e})"
        return (f"telemetry {what}: it must hold every key of telemetry_keys "
                f"({', '.join(map(repr, self.rec.telemetry))}) after each step()")

    def limited(self, k: int, u: Any) -> np.ndarray:
        """Currents ``u`` of sample ``k`` that are not two numbers within the limit: clipped
        to +/- i_max if finite, else ControllerFailed."""
        v = real_numbers(u)
        if v is None or v.shape != (2,):
            raise ControllerFailed(k * self.period, f"step() must return two currents (A), "
                                                    f"left and right (got {_short(u)})")
        if not np.all(np.isfinite(v)):
            side = SIDES[int(np.argmin(np.isfinite(v)))]
            raise ControllerFailed(k * self.period, f"step() returned a non-finite {side} "
                                                    f"current command ({_short(u)})")
        return np.clip(v, -self.current_limit, self.current_limit)

    def check(self, k: int, y: Measurements) -> None:
        """The run has diverged if a rope tension exceeds BLOWUP_FACTOR static tensions."""
        t0, t1 = y.tension_n.tolist()
        if not (abs(t0) < self.limit and abs(t1) < self.limit):
            bad = 0 if not abs(t0) < self.limit else 1
            raise SimulationDiverged(k * self.period, f"{SIDES[bad]} rope tension (N)",
                                     float(y.tension_n[bad]))

    def corrupt(self, y: Measurements) -> Measurements:
        """Sensor noise (seeded) and encoder quantization, on a copy."""
        y = y.copy()
        if self.noise:
            y.tension_n += self.noise * self.rng.standard_normal(2)
        if self.quantum:
            y.motor_angle_rad[:] = np.round(y.motor_angle_rad / self.quantum) * self.quantum
        return y

    # ---------------------------------------------------------------- driving
    def run_to(self, k1: int) -> None:
        """Run samples ``self.k`` .. ``k1 - 1`` (the plant ends at t_k1)."""
        t0 = time.perf_counter()
        try:
            self.plant.run(self.sample, self.k, k1)
        finally:
            self.wall_s += time.perf_counter() - t0

    def sense(self) -> Measurements:
        """The measurement of the next sample, taken now (between periods), corrupted as the
        sample would corrupt it; the next sample uses it instead of measuring again."""
        y = self.plant.sense()
        self.check(self.k, y)
        y = self.corrupt(y) if (self.noise or self.quantum) else y.copy()
        self.presensed = y
        return y

    def finish(self, strict: bool = True) -> Rollout:
        """Unpack the raw buffers into the record, for the samples run so far (after a
        failure too: ``strict=False`` leaves telemetry that cannot be unpacked as NaN instead
        of raising). May be called again as the run goes on: each call unpacks only the
        samples that ran since the last one (a live stream calls it every chunk). Its time
        counts in the run's ``wall_s``: the unpacking is the deferred part of the per-sample
        records (AFODST's telemetry: ~8 us a lab sample)."""
        t0 = time.perf_counter()
        rec, n, raw = self.rec, self.k, self.raw
        a = self.unpacked
        rec.samples_done = n if self.valid_k is None else min(n, self.valid_k)
        rec.meta.update(self.plant.describe())
        rec.tension_n[a:n] = raw[a:n, 0]
        rec.motor_speed_rad_s[a:n] = raw[a:n, 2]
        rec.carriage_m[a:n] = raw[a:n, 3]
        rec.ema_force_n[a:n] = raw[a:n, 5]
        rec.current_a[a:n] = raw[a:n, 6]
        rec.skip_position_m[a:n] = self.q[a:n, 0]
        rec.skip_roll_rad[a:n] = self.q[a:n, 1]
        rec.drum_angle_rad[a:n] = self.q[a:n, 2]
        rec.motor_torque_n_m[a:n] = (self.plant.p.torque_constant_n_m_a *
                                     self.faults.efficiency[a:n] * raw[a:n, 6])
        block = self.telemetry_block
        if block.shape[1]:
            col = 0
            for arr in rec.telemetry.values():
                w = arr.shape[1] if arr.ndim > 1 else 1
                arr[a:n] = block[a:n, col:col + w] if arr.ndim > 1 else block[a:n, col]
                col += w
        self.unpacked = n
        rows = self.telemetry_rows
        b, nrows = self.telemetry_unpacked, len(rows)
        complete = True
        for j, (key, arr) in enumerate(rec.telemetry.items()):
            if nrows == b:
                break
            try:
                values = np.array([row[j] for row in rows[b:nrows]], dtype=float)
                if values.shape != arr[b:nrows].shape:
                    raise ValueError(f"shape {values.shape[1:] or 'scalar'}")
                arr[b:nrows] = values
            except (ValueError, TypeError) as e:
                # a value of another width or not a number: the rows from the first misfit on
                # stay NaN; raised as the run's failure (strict), or left so when the run
                # failed anyway and its own error is the one raised
                complete = False
                good = self._first_misfit(j, arr.shape[1:], rows, b, nrows)
                if good:                         # the rows before the first misfit are kept
                    arr[b:b + good] = np.array([row[j] for row in rows[b:b + good]],
                                               dtype=float)
                if strict:
                    k = b + good
                    self.valid_k = k             # the record ends where the misfit begins
                    raise ControllerFailed(k * self.period, (
                        f"telemetry {key!r}: the controller's values do not fit a "
                        f"{arr.shape[1:] or 'scalar'} record of numbers: "
                        f"{' '.join(str(e).split())}")) from None
        if complete:
            self.telemetry_unpacked = nrows
        self.wall_s += time.perf_counter() - t0
        rec.wall_s = self.wall_s
        return rec


def _misfits(value: Any, shape: tuple) -> bool:
    try:
        return np.shape(np.asarray(value, dtype=float)) != shape
    except (ValueError, TypeError):
        return True


def real_numbers(u: Any) -> np.ndarray | None:
    """``u`` as a float array if it holds real numbers only, else None: strings, bytes and
    complex values are refused rather than converted (numpy would parse "1" as 1.0 and drop
    an imaginary part with a warning)."""
    if isinstance(u, np.ndarray):
        return u.astype(float) if u.dtype.kind in "biuf" else None
    try:
        items = list(u)
    except TypeError:
        return None
    if any(isinstance(x, str | bytes | complex | np.complexfloating | np.ndarray) and
           not (isinstance(x, np.ndarray) and x.dtype.kind in "biuf") for x in items):
        return None
    try:
        return np.asarray(items, dtype=float)
    except (TypeError, ValueError):
        return None


def _short(value: Any, width: int = 80) -> str:
    """A one-line repr of ``value`` for a one-line message (an array's repr spans lines)."""
    text = " ".join(repr(value).split())
    return text if len(text) <= width else text[:width - 3] + "..."


def _where(e: BaseException) -> str:
    """' (at file.py:LINE in function)': where a controller's exception was raised, for the
    one-line failure message (the traceback is the exception's __cause__)."""
    frames = traceback.extract_tb(e.__traceback__)
    if len(frames) < 2:                  # raised by the call itself (no frame of the step)
        return ""
    f = frames[-1]
    return f" (at {os.path.basename(f.filename)}:{f.lineno} in {f.name})"


ChunkHook = Callable[[Rollout, int, int], None]


def run_loop(loop: SampledLoop, on_chunk: ChunkHook | None = None,
             chunk_samples: int = 250) -> Rollout:
    """Run ``loop`` to the end of its duration and return its record (for a failed run, the
    ``SimulationFailed`` carries the record of what ran as ``rollout``).

    With ``on_chunk``, the loop runs ``chunk_samples`` samples at a time and calls
    ``on_chunk(record, k0, k1)`` after each chunk, with the record unpacked up to ``k1`` (a
    live stream sends samples ``k0 .. k1 - 1``; the last call has ``k1`` = the run's
    samples). The numbers are the same as without it: the plant runs the same steps."""
    try:
        if on_chunk is None:
            with collector_paused():
                loop.run_to(loop.n)
        else:
            if chunk_samples < 1:
                raise ValueError(f"chunk_samples must be >= 1 (got {chunk_samples})")
            while loop.k < loop.n:
                k0 = loop.k
                with collector_paused():
                    loop.run_to(min(loop.n, k0 + chunk_samples))
                on_chunk(loop.finish(), k0, loop.k)
        return loop.finish()     # in the try: telemetry that does not fit fails here
    except BaseException as e:
        rec = loop.finish(strict=False)
        try:                 # also a user's own exception from on_chunk (an early stop), Ctrl-C
            e.rollout = rec
        except AttributeError:               # an exception type without attributes
            pass
        raise
