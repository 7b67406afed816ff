"""``afsmc``: the paper's baseline (ref. [48], SPEC 5.2): adaptive fuzzy sliding-mode tension
loop with PID speed loops and equal and opposite commands (no allocation).

Tension loop, E1 = dF - F_ref:
    s = E1 + lambda * integral(E1)                       (sliding surface)
    phi(s) = fuzzy smooth switch: three rules (negative, zero, positive) on s / s_b with
             Gaussian sets, centre-average defuzzification -> a smooth sgn in [-1, 1]
    Khat' = gamma |s| - eta Khat, Khat >= 0               (adaptive switching gain, leaky)
    with switch_gain_ratio r > 0: eta = phi'(0) gamma / (r K_af)   (the leak designed, below)
    v = K_af s + Khat phi(s)                              (rad/s)
    omega_ref(1) = -v, omega_ref(2) = +v
Speed loops (per EMA): i = ff + K_vf e + K_if integral(e) + K_df de/dt, e = omega_ref - omega,
ff = z_bc z_gb F_ema / K_t (the same load feedforward the other controllers get); the integral
is clamped while the current saturates.
The paper's gains (K_af, K_vf, K_df, sigma, gamma, eta) name the same roles; their printed
values lost their exponent signs, so the twin's are tuned (controllers/tuned_gains.json).

The leak (sigma-modification) is what bounds Khat: |s| has no sign, so a persistent tension
error (a load change, the rope-length drift of the groove mismatch) ratchets Khat up, at most
to gamma |s| / eta. Inside the boundary layer the switching term is a linear gain
Khat phi'(0) / s_b on s, so Khat's bound is a bound on the loop gain it adds: with
``switch_gain_ratio`` r > 0 the leak is set to eta = phi'(0) gamma / (r K_af), which holds
that added gain at or below r K_af for errors inside the layer (|s| <= s_b). 0 (the lab's)
keeps ``eta`` as given. Measured on the deep shaft (docs/deep_shaft.md): the time-scaled lab
leak (6.5e-4 1/s, 1540 s, longer than a cycle) let Khat grow to ~1200 rad/s over the full
cycle and the loop went unstable at a long-rope mode while lowering.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from controllers.base import DesignModel, Measurements, is_number, require_positive

_SET = (-1.0, 0.0, 1.0)


@dataclass(frozen=True)
class AfsmcGains:
    k_af: float = 5.0                 # rad/s per N
    surface_lambda: float = 10.0      # 1/s ("sigma" in the paper's list)
    gamma: float = 5.0                # adaptation rate, rad/s per N s
    eta: float = 0.1                  # 1/s leakage
    boundary_n: float = 0.5           # s_b, N
    speed_bandwidth_hz: float = 60.0  # sets K_vf = J w / K_t
    speed_integral_ratio: float = 0.2  # K_if = ratio * w * K_vf
    speed_derivative_s: float = 0.0   # K_df = this * K_vf
    f_ref_n: float = 0.0
    switch_gain_ratio: float = 0.0    # r: > 0 sets eta = phi'(0) gamma / (r K_af); 0: eta

    def __post_init__(self) -> None:
        require_positive(self, ("boundary_n",))
        if is_number(self.switch_gain_ratio) and is_number(self.k_af) and \
                self.switch_gain_ratio > 0 and not self.k_af > 0:
            raise ValueError(f"k_af must be > 0 with switch_gain_ratio > 0 (got {self.k_af!r})")


def fuzzy_switch(x: float) -> float:
    """Smooth sgn: rules N/Z/P on x with Gaussian sets (width 0.5) and consequents -1/0/+1.
    The clamp min(max(x, -1.0), 1.0) is written as the comparisons it performs (builtin
    min/max cost ~0.3 us a call; the same float for every x, -0.0 and NaN included)."""
    x = -1.0 if -1.0 > x else x
    x = 1.0 if 1.0 < x else x
    exp = math.exp
    w0, w1 = exp(-2.0 * (x - _S0) ** 2.0), exp(-2.0 * (x - _S1) ** 2.0)
    w2 = exp(-2.0 * (x - _S2) ** 2.0)
    return (w2 - w0) / (w0 + w1 + w2)


_S0, _S1, _S2 = _SET

# d fuzzy_switch / dx at 0: 8 e^-2 / (1 + 2 e^-2) (the Gaussians' slopes at the centre)
SWITCH_SLOPE = 8.0 * math.exp(-2.0) / (1.0 + 2.0 * math.exp(-2.0))


class AfsmcControl:
    name = "afsmc"
    brakes_on = False
    telemetry_keys = {"sliding_surface": 1, "switching_gain": 1}

    def __init__(self, model: DesignModel, gains: AfsmcGains | None = None):
        self.m = model
        self.g = g = gains or AfsmcGains()
        w = 2 * math.pi * g.speed_bandwidth_hz
        self.kp = model.motor_inertia_kg_m2 * w / model.torque_constant_n_m_a
        self.ki = g.speed_integral_ratio * w * self.kp
        self.kd = g.speed_derivative_s * self.kp
        if g.switch_gain_ratio < 0:
            raise ValueError(f"switch_gain_ratio must be >= 0 (got {g.switch_gain_ratio})")
        self.eta = (SWITCH_SLOPE * g.gamma / (g.switch_gain_ratio * g.k_af)
                    if g.switch_gain_ratio > 0 else g.eta)        # 1/s
        # per-sample constants, unpacked once (see step)
        self._k = (g.f_ref_n, model.sample_period_s, g.surface_lambda, g.boundary_n, g.gamma,
                   self.eta, g.k_af, model.current_limit_a,
                   model.transmission_m_rad / model.torque_constant_n_m_a, self.kp, self.ki,
                   self.kd)
        self.telemetry: dict[str, float | np.ndarray] = {}
        self.reset()

    def reset(self) -> None:
        self.int_e1 = 0.0
        self.k_hat = 0.0
        self.int_speed = [0.0, 0.0]
        self.prev_err: list[float] | None = None
        self._out = np.zeros(2)

    def step(self, t: float, y: Measurements) -> np.ndarray:
        # scalar floats; each 2-vector converted once (a numpy call costs ~1 us in the loop)
        f_ref, ts, lam, s_b, gamma, eta, k_af, lim, ff, kp, ki, kd = self._k
        t0, t1 = y.tension_n.tolist()
        e1 = (t0 - t1) - f_ref
        self.int_e1 += e1 * ts
        s = e1 + lam * self.int_e1
        phi = fuzzy_switch(s / s_b)
        k_hat = self.k_hat + ts * (gamma * abs(s) - eta * self.k_hat)
        self.k_hat = k_hat = k_hat if k_hat > 0.0 else 0.0          # max(0.0, k_hat)
        v = k_af * s + k_hat * phi
        speed, force = y.motor_speed_rad_s.tolist(), y.ema_force_n.tolist()
        errs = [-v - speed[0], v - speed[1]]
        prev = self.prev_err or errs
        out, int_speed = self._out, self.int_speed
        for i in range(2):
            err = errs[i]
            i_cmd = (ff * force[i] + kp * err + ki * int_speed[i]
                     + kd * (err - prev[i]) / ts)
            if abs(i_cmd) >= lim:
                i_cmd = lim if i_cmd > 0 else -lim        # copysign(lim, i_cmd): i_cmd != 0
                if err * i_cmd < 0:
                    int_speed[i] += err * ts
            else:
                int_speed[i] += err * ts
            out[i] = i_cmd
        self.prev_err = errs
        tel = self.telemetry
        tel["sliding_surface"] = s
        tel["switching_gain"] = k_hat
        return out
