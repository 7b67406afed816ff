"""The record of one run: what every simulation returns (``twin.simulate``,
``Simulation.rollout()``), whichever plant ran it."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from twin.sim.metrics import tension_metrics

FRAME_EVERY = 20             # the full coordinate vector is stored every 20 samples (50 Hz)
FAULT_GAP_S = 0.05           # injected-fault gaps shorter than this (sine zeros) are one window


@dataclass
class Rollout:
    """One run, sample by sample (1 kHz, index 0 = left, 1 = right; SI units).

    Arrays have one row per sample of the planned run; the first ``samples_done`` rows hold
    data (fewer than planned when the run diverged or is still stepping).

    Fields: ``time_s`` (n,) sample times; ``tension_n`` (n, 2) load-cell tensions as the
    controller saw them (noise included); ``current_cmd_a`` the controller's q-axis current
    commands; ``current_a`` measured q-axis currents; ``carriage_m`` carriage displacements
    (up positive); ``motor_speed_rad_s``; ``ema_force_n`` (pushing the carriage up);
    ``fault_injected`` ground-truth fault signal per side (lost torque fraction + |f_af1| +
    transmission loss + stuck); ``skip_roll_rad``, ``skip_position_m`` (up positive),
    ``drum_angle_rad``; ``motor_torque_n_m`` electromagnetic torque actually produced (after
    efficiency faults); ``vertical_length_m`` (n, 2) the vertical rope lengths used;
    ``frame_qpos`` the plant's coordinates (MuJoCo ``qpos`` order) every ``FRAME_EVERY``
    samples; ``telemetry`` the controller's internals by name (NaN where not written);
    ``static_tension_n`` the tensions at the initial static equilibrium; ``meta`` what ran
    (preset, controller, plant, seed, duration_s, control_period_s, timestep_s, ...);
    ``wall_s`` the wall time of the stepping and of unpacking its records; ``params`` the
    parameter set;
    ``min_segment_tension_n`` (n,) the smallest force of any tension-only rope element
    (segments and load-cell links) at each sample (0 where something is slack; on the MuJoCo
    plant as applied over the last physics step before the sample instant);
    ``payload_kg`` (n,) the
    payload added by load events.
    """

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
    motor_torque_n_m: np.ndarray
    vertical_length_m: np.ndarray
    frame_qpos: np.ndarray
    telemetry: dict[str, np.ndarray]
    static_tension_n: np.ndarray
    meta: dict[str, Any] = field(default_factory=dict)
    wall_s: float = 0.0
    samples_done: int = 0
    params: Any = None               # the PlantParams the run was made with
    min_segment_tension_n: np.ndarray | None = None   # (n,) smallest rope-element force, N
    payload_kg: np.ndarray | None = None              # (n,) payload added by load events

    @property
    def samples(self) -> int:
        """Samples of the planned run (``samples_done`` of them ran)."""
        return len(self.time_s)

    def metrics(self) -> dict[str, float | bool]:
        """Tension-coordination metrics over the samples that ran (``run --json``'s
        ``metrics``)."""
        n = self.samples_done
        period = float(self.time_s[1] - self.time_s[0]) if len(self.time_s) > 1 else \
            self.meta.get("control_period_s", 1e-3)
        seg = self.min_segment_tension_n[:n] if self.min_segment_tension_n is not None \
            else None
        static = self.static_tension_n
        if self.payload_kg is not None and self.params is not None and n:
            # the load cells carry the conveyance: their static tension scales with its mass
            heaviest = max(float(self.payload_kg[:n].max()), 0.0)
            static = static * (1.0 + heaviest / self.params.skip_mass_kg)
        return tension_metrics(self.tension_n[:n], seg, static, period)

    @property
    def frame_samples(self) -> np.ndarray:
        """Sample indices of the stored ``frame_qpos`` rows that were reached."""
        k = np.arange(len(self.frame_qpos)) * FRAME_EVERY
        return k[k < self.samples_done]

    @classmethod
    def empty(cls, n: int, ncoord: int, static_tension_n: np.ndarray,
              telemetry_keys: dict[str, int], period_s: float) -> Rollout:
        """A record for ``n`` samples at ``period_s`` (NaN telemetry until written)."""
        def z2() -> np.ndarray:
            return np.zeros((n, 2))
        tel = {k: np.full((n, w) if w > 1 else n, np.nan) for k, w in telemetry_keys.items()}
        return cls(time_s=np.arange(n) * period_s, tension_n=z2(), current_cmd_a=z2(),
                   current_a=z2(), carriage_m=z2(), motor_speed_rad_s=z2(), ema_force_n=z2(),
                   fault_injected=z2(), skip_roll_rad=np.zeros(n), skip_position_m=np.zeros(n),
                   drum_angle_rad=np.zeros(n), motor_torque_n_m=z2(), vertical_length_m=z2(),
                   frame_qpos=np.zeros((n // FRAME_EVERY + 1, ncoord)), telemetry=tel,
                   static_tension_n=static_tension_n, min_segment_tension_n=np.zeros(n),
                   payload_kg=np.zeros(n))


def fault_windows(t: np.ndarray, injected: np.ndarray) -> list[tuple[float, float]]:
    """(start, stop) of the runs of a non-zero injected-fault record; gaps shorter than
    FAULT_GAP_S (the zeros of a sine resistance) do not split a window."""
    on = np.flatnonzero(injected != 0)
    if len(on) == 0:
        return []
    dt = np.diff(t).min() if len(t) > 1 else 1.0
    breaks = np.flatnonzero(np.diff(t[on]) > max(FAULT_GAP_S, 1.5 * dt))
    starts = np.concatenate([[on[0]], on[breaks + 1]])
    stops = np.concatenate([on[breaks], [on[-1]]])
    return [(float(t[a]), float(t[b])) for a, b in zip(starts, stops, strict=True)]
