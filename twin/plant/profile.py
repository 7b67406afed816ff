"""Hoisting speed profile and the drum winding disturbance (SPEC Sec. 2), per controller sample.

The drum follows a trapezoidal profile (accelerate, cruise, decelerate; triangular if the
distance is too short to reach the cruise speed). The winding disturbance is a function of the
rope paid onto each groove (so it is still while the drum rests, and the run starts at the
static equilibrium): the groove-radius mismatch lives in the tendon coefficients
(r_wd(2) = r_wd(1)(1 + eps_r)); the per-revolution crossover bump and a seeded, band-limited
random part add extra wound length delta_i. The band is given in Hz at cruise speed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from twin.plant.params import PlantParams

NOISE_COMPONENTS = 48


def hoist_distance(p: PlantParams, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Skip travel s(t), speed and acceleration of the nominal (left-groove) profile."""
    d, v, a = p.hoist_distance_m, p.hoist_speed_m_s, p.hoist_accel_m_s2
    ta = v / a
    if a * ta * ta > d:                       # triangular profile
        ta = math.sqrt(d / a)
        v = a * ta
    tc = (d - a * ta * ta) / v if d > 0 else 0.0
    tau = np.clip(t - p.hoist_start_s, 0.0, None)
    t1, t2, t3 = ta, ta + tc, 2 * ta + tc
    s = np.where(tau < t1, 0.5 * a * tau**2,
         np.where(tau < t2, 0.5 * a * ta**2 + v * (tau - t1),
          np.where(tau < t3, d - 0.5 * a * np.clip(t3 - tau, 0, None)**2, d)))
    vel = np.where(tau < t1, a * tau, np.where(tau < t2, v,
                   np.where(tau < t3, a * (t3 - tau), 0.0)))
    acc = np.where(tau < t1, a, np.where(tau < t2, 0.0, np.where(tau < t3, -a, 0.0)))
    if d <= 0:
        s, vel, acc = np.zeros_like(t), np.zeros_like(t), np.zeros_like(t)
    return s, vel, acc


@dataclass
class DrumSchedule:
    """Per-sample drum reference and its consequences, arrays over the samples."""

    theta_ref: np.ndarray       # drum angle, rad
    omega_ref: np.ndarray       # drum speed, rad/s
    vertical_length: np.ndarray  # (n, 2) l_v(i), m
    winding_offset: np.ndarray  # (n, 2) delta_i, m

    @classmethod
    def build(cls, p: PlantParams, times: np.ndarray, rng: np.random.Generator) -> DrumSchedule:
        s, v, _ = hoist_distance(p, times)
        r1, r2 = p.drum_radii_m
        theta, omega = s / r1, v / r1
        wound = np.stack([r1 * theta, r2 * theta], axis=1)        # rope paid in per groove
        l_v = p.vertical_rope_length_m - wound
        # crossover bump: once per revolution, grooves a quarter turn apart
        phase = np.array([0.0, math.pi / 2])
        bump = 0.5 * p.crossover_bump_m * (1 - np.cos(theta[:, None] + phase))
        bump -= 0.5 * p.crossover_bump_m * (1 - np.cos(phase))
        # band-limited random part: random-phase sines over spatial frequencies (cycles/m)
        lo = p.winding_noise_low_hz / p.hoist_speed_m_s
        hi = p.winding_noise_high_hz / p.hoist_speed_m_s
        nu = rng.uniform(lo, hi, size=(2, NOISE_COMPONENTS))
        ph = rng.uniform(0, 2 * math.pi, size=(2, NOISE_COMPONENTS))
        amp = p.winding_noise_m * math.sqrt(2.0 / NOISE_COMPONENTS)
        noise = np.empty_like(wound)
        for i in range(2):
            arg = 2 * math.pi * wound[:, i:i + 1] * nu[i] + ph[i]
            noise[:, i] = amp * (np.sin(arg) - np.sin(ph[i])).sum(axis=1)
        return cls(theta, omega, l_v, bump + noise)
