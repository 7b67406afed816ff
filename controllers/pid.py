"""``pid``: the reference baseline (SPEC 5.3). A PI(D) loop on the tension difference gives
equal and opposite rotor-speed commands; a PI speed loop per EMA, with feedforward of the
measured screw load torque z_bc z_gb F_ema / K_t, gives the q-axis currents.

A positive dF = F_cn(1) - F_cn(2) means the left rope carries more, so the left carriage is
lowered (negative rotor speed) and the right one raised. The speed-loop integrators are clamped
while the current saturates (anti-windup).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from controllers.base import DesignModel, Measurements


@dataclass(frozen=True)
class PidGains:
    kp_tension: float = 4.0          # rad/s per N
    ki_tension: float = 40.0         # rad/s per N s
    kd_tension: float = 0.0          # rad/s per N/s
    derivative_filter_s: float = 2e-3
    speed_bandwidth_hz: float = 60.0  # PI speed loop crossover, sets kp = J w / K_t
    speed_integral_ratio: float = 0.2  # speed-loop ki = ratio * w * kp
    f_ref_n: float = 0.0


class PidControl:
    name = "pid"
    brakes_on = False
    telemetry_keys: dict[str, int] = {}

    def __init__(self, model: DesignModel, gains: PidGains | None = None):
        self.m = model
        self.g = gains or PidGains()
        w = 2 * np.pi * self.g.speed_bandwidth_hz
        self.kp_speed = model.motor_inertia_kg_m2 * w / model.torque_constant_n_m_a
        self.ki_speed = self.g.speed_integral_ratio * w * self.kp_speed
        self.telemetry: dict[str, float | np.ndarray] = {}
        self.reset()

    def reset(self) -> None:
        self.int_tension = 0.0
        self.prev_error: float | None = None
        self.d_filt = 0.0
        self.int_speed = [0.0, 0.0]
        self._out = np.zeros(2)

    def step(self, t: float, y: Measurements) -> np.ndarray:
        # Scalar floats: at two channels, numpy's per-call overhead would dominate.
        g, m, ts = self.g, self.m, self.m.sample_period_s
        e = float(y.tension_n[0] - y.tension_n[1]) - g.f_ref_n
        de = 0.0 if self.prev_error is None else (e - self.prev_error) / ts
        self.prev_error = e
        self.d_filt += ts / (g.derivative_filter_s + ts) * (de - self.d_filt)
        self.int_tension += e * ts
        v = g.kp_tension * e + g.ki_tension * self.int_tension + g.kd_tension * self.d_filt
        lim, ff = m.current_limit_a, m.transmission_m_rad / m.torque_constant_n_m_a
        speed, force = y.motor_speed_rad_s.tolist(), y.ema_force_n.tolist()
        out = self._out
        for i, omega_ref in enumerate((-v, v)):
            err = omega_ref - speed[i]
            i_cmd = ff * force[i] + self.kp_speed * err + self.ki_speed * self.int_speed[i]
            if abs(i_cmd) >= lim:          # clamp: integrate only toward the unsaturated side
                i_cmd = lim if i_cmd > 0 else -lim
                if err * i_cmd < 0:
                    self.int_speed[i] += err * ts
            else:
                self.int_speed[i] += err * ts
            out[i] = i_cmd
        return out
