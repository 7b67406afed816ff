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

from controllers import kernels
from controllers.base import DesignModel, Measurements, require_positive


@dataclass(frozen=True)
class PidGains:
    kp_tension: float = 4.0          # rad/s per N
    ki_tension: float = 40.0         # rad/s per N s
    kd_tension: float = 0.0          # rad/s per N/s
    derivative_filter_s: float = 2e-3
    speed_bandwidth_hz: float = 60.0  # PI speed loop crossover, sets kp = J w / K_t
    speed_integral_ratio: float = 0.2  # speed-loop ki = ratio * w * kp
    f_ref_n: float = 0.0

    def __post_init__(self) -> None:
        # the filter's divisor T_f + T_s (a negative T_f is no filter)
        require_positive(self, ("derivative_filter_s",), zero_ok=True)


class PidControl:
    name = "pid"
    brakes_on = False
    telemetry_keys: dict[str, int] = {}

    def __init__(self, model: DesignModel, gains: PidGains | None = None,
                 compiled: bool | None = None):
        """``compiled``: step with the compiled form (``controllers.kernels``, the same
        numbers; default: where numba is installed) or as Python (:meth:`step_python`). The
        compiled form keeps its state in :attr:`state`."""
        self.m = model
        self.g = gains or PidGains()
        w = 2 * np.pi * self.g.speed_bandwidth_hz
        self.kp_speed = model.motor_inertia_kg_m2 * w / model.torque_constant_n_m_a
        self.ki_speed = self.g.speed_integral_ratio * w * self.kp_speed
        g, m, ts = self.g, model, model.sample_period_s
        # per-sample constants, unpacked once (see step)
        self._k = (g.f_ref_n, ts, ts / (g.derivative_filter_s + ts), g.kp_tension,
                   g.ki_tension, g.kd_tension, m.current_limit_a,
                   m.transmission_m_rad / m.torque_constant_n_m_a, self.kp_speed, self.ki_speed)
        self.telemetry: dict[str, float | np.ndarray] = {}
        self.compiled = kernels.COMPILED if compiled is None else bool(compiled)
        self.constants = np.array(self._k, dtype=float)
        self.state = np.zeros(kernels.PID_STATE)
        self.output = np.zeros(2)                # the compiled form's currents (reused)
        self.reset()

    def fused_kind(self) -> str | None:
        """"pid" where the sampled loop may run this step compiled inside its own compiled
        sample (twin.plant.fused): the compiled form, with this class's step."""
        return "pid" if (self.compiled and type(self).step is PidControl.step and
                         "step" not in vars(self)) else None

    def reset(self) -> None:
        self.state[:] = 0.0
        self.int_tension = 0.0
        self.prev_error: float | None = None
        self.d_filt = 0.0
        self.int_speed = [0.0, 0.0]
        self._out = np.zeros(2)

    def step(self, t: float, y: Measurements) -> np.ndarray:
        if not self.compiled:
            return self.step_python(t, y)
        out = self.output
        kernels.pid_step(self.state, self.constants, Measurements.rows(y), out)
        return out

    def step_python(self, t: float, y: Measurements) -> np.ndarray:
        """The step as Python: the readable reference of the compiled form."""
        # Scalar floats: at two channels, numpy's per-call overhead would dominate (a numpy
        # call on a 2-vector or its elements costs ~1 us in the loop, so the tensions are
        # converted once).
        f_ref, ts, d_gain, kp_t, ki_t, kd_t, lim, ff, kp, ki = self._k
        t0, t1 = y.tension_n.tolist()
        e = (t0 - t1) - f_ref
        de = 0.0 if self.prev_error is None else (e - self.prev_error) / ts
        self.prev_error = e
        self.d_filt += d_gain * (de - self.d_filt)
        self.int_tension += e * ts
        v = kp_t * e + ki_t * self.int_tension + kd_t * self.d_filt
        speed, force = y.motor_speed_rad_s.tolist(), y.ema_force_n.tolist()
        out, int_speed = self._out, self.int_speed
        for i in range(2):
            err = (v if i else -v) - speed[i]          # omega_ref = (-v, v)
            i_cmd = ff * force[i] + kp * err + ki * int_speed[i]
            if abs(i_cmd) >= lim:          # clamp: integrate only toward the unsaturated side
                i_cmd = lim if i_cmd > 0 else -lim
                if err * i_cmd < 0:
                    int_speed[i] += err * ts
            else:
                int_speed[i] += err * ts
            out[i] = i_cmd
        return out
