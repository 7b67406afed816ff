"""The sampled closed loop: the one place where "controller, then ctrl, then physics steps"
happens. The controller runs inside MuJoCo's control callback at the 1 kHz sample instants and
its currents are held (ZOH) over the physics steps in between."""

from __future__ import annotations

import contextlib
import dataclasses
import gc
import math
import operator
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field

import mujoco
import numpy as np

from controllers import CONTROLLERS
from controllers.base import Controller, DesignModel, Measurements
from twin.errors import BadInput, SimulationDiverged
from twin.faults import Fault, FaultSchedule
from twin.metrics import tension_metrics
from twin.mjcf import SIDES
from twin.params import PlantParams
from twin.plant import MujocoPlant
from twin.profile import DrumSchedule

CHECK_EVERY_S = 0.1          # divergence check of the full state, simulated seconds
FRAME_EVERY = 20             # store the full qpos every 20 samples (50 Hz) for 3D review
BLOWUP_FACTOR = 1e3          # |tension| beyond this many static tensions counts as diverged


def design_model(p: PlantParams) -> DesignModel:
    """The nominal numbers a controller is designed with, from the plant parameter set."""
    return DesignModel(
        torque_constant_n_m_a=p.torque_constant_n_m_a,
        motor_inertia_kg_m2=p.motor_inertia_kg_m2,
        motor_damping_n_m_s_rad=p.motor_damping_n_m_s_rad,
        transmission_m_rad=p.transmission_m_rad,
        ema_stiffness_n_m=p.ema_stiffness_n_m,
        sin_qx=p.sin_qx,
        current_limit_a=p.current_limit_a,
        sample_period_s=p.control_period_s)


def make_controller(name: str, p: PlantParams, gains_file: str | None = None,
                    preset: str = "lab") -> Controller:
    """The controller ``name`` designed for ``p`` with the stored tuned gains, or those in
    ``gains_file`` (the format ``hoist-twin tune --output`` writes). On a preset other than
    the lab rig the stored gains' tension loop is scaled (twin.tuning.scaled)."""
    if name not in CONTROLLERS:
        raise BadInput("controller", f"{name!r} is not available in this version "
                                     f"(available: {', '.join(CONTROLLERS)})")
    from controllers.tuned import gains_from_file, load_gains

    model = design_model(p)
    if gains_file is not None and name != "none":
        try:
            gains = gains_from_file(name, gains_file)
        except OSError as e:
            raise BadInput("--gains", f"cannot read {gains_file!r}: {e.strerror}") from None
        except KeyError:
            raise BadInput("--gains", f"{gains_file} has no gains for {name!r}") from None
        except ValueError as e:
            raise BadInput("--gains", f"{gains_file}: {e}") from None
    else:
        gains = load_gains(name) if name != "none" else None
        if gains is not None and preset != "lab":
            from twin.tuning import preset_scale, scaled
            gains = scaled(name, gains, preset_scale(name, preset, p))
    return CONTROLLERS[name](model, gains) if gains is not None else CONTROLLERS[name](model)


# MuJoCo has one control-callback slot per process: two threads stepping rollouts at once
# would call each other's controllers (or find the slot emptied: "py_mjcb_control is null").
# Reentrant, so a caller may hold it around several rollouts.
CALLBACK_LOCK = threading.RLock()


@contextlib.contextmanager
def control_callback(fn: Callable[[mujoco.MjModel, mujoco.MjData], None]) -> Iterator[None]:
    """Install ``fn`` in MuJoCo's one global control slot and always remove it; other threads
    wait while it is installed."""
    with CALLBACK_LOCK:
        previous = mujoco.get_mjcb_control()
        mujoco.set_mjcb_control(fn)
        try:
            yield
        finally:
            mujoco.set_mjcb_control(previous)


@dataclass
class Rollout:
    """One run: per-sample records (index 0 = left, 1 = right) and its metadata."""

    time_s: np.ndarray
    tension_n: np.ndarray
    current_cmd_a: np.ndarray
    current_a: np.ndarray
    carriage_m: np.ndarray
    motor_speed_rad_s: np.ndarray
    ema_force_n: np.ndarray
    fault_injected: np.ndarray
    skip_roll_rad: np.ndarray
    skip_position_m: np.ndarray
    drum_angle_rad: np.ndarray
    motor_torque_n_m: np.ndarray      # electromagnetic torque actually produced
    vertical_length_m: np.ndarray     # (n, 2) l_v(i) used at each sample
    frame_qpos: np.ndarray            # (n // FRAME_EVERY + 1, nq) MuJoCo qpos at frame samples
    telemetry: dict[str, np.ndarray]
    static_tension_n: np.ndarray
    meta: dict = field(default_factory=dict)
    wall_s: float = 0.0
    samples_done: int = 0

    @property
    def samples(self) -> int:
        return len(self.time_s)

    def metrics(self) -> dict[str, float | bool]:
        return tension_metrics(self.tension_n[: self.samples_done])


    @property
    def frame_samples(self) -> np.ndarray:
        """Sample indices of the stored ``frame_qpos`` rows that were reached."""
        k = np.arange(len(self.frame_qpos)) * FRAME_EVERY
        return k[k < self.samples_done]


def empty_rollout(n: int, nq: int, static: np.ndarray,
                  telemetry_keys: dict[str, int]) -> Rollout:
    """A record for ``n`` samples (NaN telemetry until written)."""
    z2 = lambda: np.zeros((n, 2))  # noqa: E731
    tel = {k: np.full((n, w) if w > 1 else n, np.nan) for k, w in telemetry_keys.items()}
    return Rollout(np.zeros(n), z2(), z2(), z2(), z2(), z2(), z2(), z2(), np.zeros(n),
                   np.zeros(n), np.zeros(n), z2(), z2(),
                   np.zeros((n // FRAME_EVERY + 1, nq)), tel, static)


class SampledLoop:
    """The mjcb_control callback: at each sample instant, update the drum reference, rope
    lengths, winding disturbance and faults, read the sensors, run the controller, and hold
    its currents until the next sample. Per-sample plant values are tabulated up front and
    samples are buffered raw, so the callback does little more than copy rows."""

    def __init__(self, plant: MujocoPlant, controller: Controller, drum: DrumSchedule,
                 faults: FaultSchedule, rec: Rollout, rng: np.random.Generator):
        p = plant.p
        self.plant, self.controller, self.faults, self.rec = plant, controller, faults, rec
        self.period = p.control_period_s
        self.n = n = len(rec.time_s)
        self.k = 0
        self.next_t = -0.5 * plant.dt
        self.rng = rng
        self.noise = p.tension_noise_n
        self.quantum = 2 * math.pi / p.encoder_counts_per_rev if p.encoder_counts_per_rev else 0
        self.drum_ctrl = plant.drum_control(drum.theta_ref, drum.omega_ref)
        self.vertical = plant.vertical_length_table(drum.vertical_length)
        self.winding = plant.winding_table(drum.winding_offset)
        moving = np.ones(n, dtype=bool)
        moving[1:] = np.any(np.diff(drum.vertical_length, axis=0) != 0, axis=1) | \
            np.any(np.diff(drum.winding_offset, axis=0) != 0, axis=1)
        self.moving = moving.tolist()            # Python bools: cheaper per-sample reads
        changed = np.ones(n, dtype=bool)
        changed[1:] = (np.any(np.diff(faults.efficiency, axis=0) != 0, axis=1) |
                       np.any(np.diff(faults.stuck, axis=0), axis=1))
        self.fault_changed = changed.tolist()
        resistance_on = np.any(faults.resistance != 0, axis=1)
        resistance_on[1:] |= resistance_on[:-1]                 # write the zero after a window
        self.resistance_on = resistance_on.tolist()
        self.transmission_on = faults.any_transmission
        self.brakes = controller.brakes_on
        self.limit = BLOWUP_FACTOR * max(float(np.abs(rec.static_tension_n).max()), 1.0)
        self.servo = plant.drum_servo
        self.raw = np.zeros((n, 7, 2))           # Measurements rows, as the controller saw them
        self.u = rec.current_cmd_a
        q = [plant.skip_qpos, plant.roll_qpos, plant.drum_qpos]
        self.q_ids = tuple(int(i) for i in q)
        self.q = np.zeros((n, 3))
        # Telemetry rows are kept as the controller's own values (a tuple per sample) and
        # unpacked once in finish(): a numpy row write per key and sample cost ~0.35 us each.
        keys = list(rec.telemetry)
        self.telemetry_rows: list[tuple] = []
        self.telemetry_of = (operator.itemgetter(*keys) if len(keys) > 1 else
                             (lambda tel, key=keys[0]: (tel[key],)) if keys else None)
        self.ctrl, self.qpos = plant.data.ctrl, plant.data.qpos     # views, looked up once

    def __call__(self, m: mujoco.MjModel, d: mujoco.MjData) -> None:
        if d.time < self.next_t or self.k >= self.n:
            return
        k = self.k
        plant, faults = self.plant, self.faults
        # Measure first: the sensors were computed before this callback with the model as it
        # was, so schedule changes (e.g. a transmission re-base) act from this sample on.
        y = plant.measure()
        t0, t1 = y.tension_n.tolist()
        if not (abs(t0) < self.limit and abs(t1) < self.limit):
            bad = 0 if not abs(t0) < self.limit else 1
            raise SimulationDiverged(k * self.period, f"{SIDES[bad]} rope tension (N)",
                                     float(y.tension_n[bad]))
        self.ctrl[self.servo] = self.drum_ctrl[k]
        if self.moving[k]:
            plant.set_vertical_row(self.vertical[k])
            plant.set_winding_row(self.winding[k])
        if self.fault_changed[k]:
            plant.set_efficiency(faults.efficiency[k])
            plant.set_brakes(faults.stuck[k] | self.brakes)
        if self.resistance_on[k]:
            plant.set_resistance(faults.resistance[k])
        if self.transmission_on:
            plant.set_transmission(faults.transmission[k])
        if self.noise or self.quantum:
            y = self._corrupt(y)
        u = self.controller.step(k * self.period, y)
        plant.set_currents(u)
        self.raw[k] = plant._buf if y is plant.meas else np.stack(
            [getattr(y, f.name) for f in dataclasses.fields(y)])
        self.u[k] = u
        qpos, (i0, i1, i2) = self.qpos, self.q_ids
        self.q[k] = (qpos[i0], qpos[i1], qpos[i2])
        if self.telemetry_of is not None:
            self.telemetry_rows.append(self.telemetry_of(self.controller.telemetry))
        if k % FRAME_EVERY == 0:
            self.rec.frame_qpos[k // FRAME_EVERY] = self.qpos
        self.k = k + 1
        self.next_t = self.k * self.period - 0.5 * plant.dt

    def finish(self, strict: bool = True) -> None:
        """Unpack the raw buffers into the record (also after a failure: what ran; then
        ``strict=False`` leaves telemetry that cannot be unpacked as NaN instead of raising)."""
        rec, n, raw = self.rec, self.k, self.raw
        rec.samples_done = n
        rec.time_s[:] = np.arange(self.n) * self.period
        rec.tension_n[:n] = raw[:n, 0]
        rec.motor_speed_rad_s[:n] = raw[:n, 2]
        rec.carriage_m[:n] = raw[:n, 3]
        rec.ema_force_n[:n] = raw[:n, 5]
        rec.current_a[:n] = raw[:n, 6]
        rec.skip_position_m[:n] = self.q[:n, 0]
        rec.skip_roll_rad[:n] = self.q[:n, 1]
        rec.drum_angle_rad[:n] = self.q[:n, 2]
        rec.motor_torque_n_m[:n] = (self.plant.p.torque_constant_n_m_a *
                                    self.faults.efficiency[:n] * raw[:n, 6])
        rows = self.telemetry_rows
        for j, (key, arr) in enumerate(rec.telemetry.items()):
            if not rows:
                break
            try:
                arr[:len(rows)] = np.array([row[j] for row in rows], dtype=float)
            except ValueError as e:
                # a value whose shape changed between steps; when the run failed anyway the
                # telemetry is dropped (NaN) so the original error is the one raised
                if strict:
                    raise ValueError(f"telemetry {key!r}: the controller's values do not "
                                     f"fit a {arr.shape[1:] or 'scalar'} record: {e}") from None

    def _corrupt(self, y: Measurements) -> Measurements:
        y = y.copy()
        if self.noise:
            y.tension_n += self.noise * self.rng.standard_normal(2)
        if self.quantum:
            y.motor_angle_rad[:] = np.round(y.motor_angle_rad / self.quantum) * self.quantum
        return y


def _check_state(plant: MujocoPlant) -> None:
    m, d = plant.model, plant.data
    if d.warning[mujoco.mjtWarning.mjWARN_BADQACC].number > 0 or not np.all(np.isfinite(d.qacc)):
        bad = int(np.argmax(~np.isfinite(d.qacc))) if not np.all(np.isfinite(d.qacc)) else 0
        name = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, m.dof_jntid[bad])
        raise SimulationDiverged(d.time, f"acceleration of {name}", float(d.qacc[bad]))
    if not np.all(np.isfinite(d.qpos)):
        bad = int(np.argmax(~np.isfinite(d.qpos)))
        name = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, int(np.searchsorted(
            m.jnt_qposadr, bad, side="right") - 1))
        raise SimulationDiverged(d.time, f"position of {name}", float(d.qpos[bad]))


def simulate(p: PlantParams, controller: Controller, faults: list[Fault], duration_s: float,
             seed: int = 0, meta: dict | None = None,
             telemetry_keys: dict[str, int] | None = None) -> Rollout:
    """Run the MuJoCo twin for ``duration_s`` with ``controller`` sampled at 1 kHz.

    Starts at the solved static equilibrium. The same inputs and seed give identical results."""
    plant = MujocoPlant.from_params(p)
    eq = plant.solve_equilibrium()
    plant.reset(eq, hold_current=not controller.brakes_on)
    n = int(round(duration_s / p.control_period_s))
    times = np.arange(n) * p.control_period_s
    winding_rng, sensor_rng = (np.random.default_rng(s)
                               for s in np.random.SeedSequence(seed).spawn(2))
    drum = DrumSchedule.build(p, times, winding_rng)
    schedule = FaultSchedule.build(faults, times)
    controller.reset()
    rec = empty_rollout(n, plant.model.nq, eq.tension_n,
                        telemetry_keys or getattr(controller, "telemetry_keys", {}))
    rec.fault_injected[:] = schedule.injected()
    rec.vertical_length_m[:] = drum.vertical_length
    rec.meta = dict(meta or {})
    loop = SampledLoop(plant, controller, drum, schedule, rec, sensor_rng)
    sps = int(round(p.control_period_s / plant.dt))
    total = n * sps
    chunk = max(sps, int(round(CHECK_EVERY_S / plant.dt)))
    t0 = time.perf_counter()
    # The cyclic garbage collector is paused for the stepping: the controllers' short-lived
    # per-sample lists triggered ~100 collections per 12 s lab run (~3 % of its wall time,
    # measured with gc.callbacks) and the loop creates no reference cycles to collect.
    collect = gc.isenabled()
    gc.disable()
    try:
        with control_callback(loop):
            done = 0
            while done < total:
                steps = min(chunk, total - done)
                mujoco.mj_step(plant.model, plant.data, nstep=steps)
                done += steps
                _check_state(plant)
    except BaseException as e:
        rec.wall_s = time.perf_counter() - t0
        if isinstance(e, SimulationDiverged):
            e.rollout = rec      # what ran, for a partial recording
        loop.finish(strict=False)
        raise
    else:
        rec.wall_s = time.perf_counter() - t0     # the stepping; not the unpacking below
        loop.finish()
    finally:
        if collect:
            gc.enable()
    return rec
