"""Adaptive fault observer with RBF compensation, one per EMA (paper eqs. 10-14, 27).

Model of EMA i, z = [theta_hs, theta_hs'] (measured by the encoder):

    z' = A z + h u + G + beta(z),  A = [[0, 1], [0, -B_hs/J_hs]],  h = [0, K_t/J_hs],
    G = [0, -z_bc z_gb F_ema / J_hs],  beta = faults + model error

Observer (eq. 12), e = zhat - z:

    zhat' = A zhat + h u + G - alpha e - delta chi(e) - psihat^T R(z)
    chi_k(e) = (|e_k|^(p_s/p_x) + theta_k) sign(e_k)                      (eq. 13)
    psihat' = R(z) (e^T W) Gamma                                          (eq. 14)

R(z) here is a constant unit plus Gaussians over the rotor speed only: the rotor angle grows
without bound as the EMA compensates (tens of radians per run), so Gaussians over it would
forget a learned fault as the rotor turns; the constant unit represents a constant fault
anywhere. W satisfies the LMI of Theorem 1 (controllers/lmi.py). The fault estimate is
f_hat = -(alpha e + delta chi + psihat^T R) (rad/s^2 in channel 2). The paper's fault
indicator (eq. 27) integrates alpha_2 e_2 + delta_2 chi_2 + betahat_2 = -f_hat_2 for ever; here
its magnitude is integrated with a forgetting time (``indicator_time_s``): a pure signed
integral never forgets a cleared fault and cancels over the sinusoidal f_af1.
``indicator_time_s = 0`` gives the paper's pure integral.

Friction dead band (``indicator_deadband``, rad/s^2; 0 = off): only the part of |f_hat_2| above
it is integrated. A healthy EMA's residual is bounded by its Coulomb drag: slipping it is
F_c/J_hs, stuck it is the net applied torque, which stays below F_c/J_hs or the rotor breaks
away. On the lab twin |f_hat_2| of a healthy EMA piles up at that bound (0.1 N m / 4e-5 kg m^2
= 2500 rad/s^2; 99.9 % quantile 2502 with the hand design), and a dead EMA looks exactly like a
healthy one in stick until its command exceeds the bound, after which only the dead one's
residual grows. So a residual inside the bound is no evidence of a fault, and without the band
stick-slip set both indicators (~560-820 healthy, the dead EMA adding ~50-140) and moved mu
either way. The band is calibrated on a no-fault run (twin/gains/tuning.py) and needs no friction
model. It applies to the leaky |f_hat| indicator only (``indicator_time_s > 0``), not to the
paper's signed integral.

Discretization at the 1 kHz sample: the motor model z' = A z + h u + G is propagated exactly
for inputs held over the sample (closed-form ZOH of A), so a healthy, exactly modelled EMA shows
no fault (forward Euler would report a spurious fault of the order of ts/2 times the jerk).
The correction terms (alpha e, delta chi, psihat^T R) are held over the sample too, which is
stable for alpha ts < 2 (checked). The RBF weights by explicit Euler. The per-sample code
loops over the two EMAs in plain floats: with 2-vectors, numpy's ~1 us per call would cost
~30 us a step.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from controllers.base import DesignModel, require_positive
from controllers.lmi import observer_matrix, satisfies
from controllers.rbf import RBF_UNITS, GaussianRBF


@dataclass(frozen=True)
class ObserverGains:
    alpha: tuple[float, float] = (200.0, 300.0)       # 1/s, per channel
    delta: tuple[float, float] = (0.003, 0.015)       # paper's delta_fo
    p_s: float = 3.0                                   # paper
    p_x: float = 5.0                                   # paper
    theta: tuple[float, float] = (1e-6, 2e-4)          # paper's theta_fo
    # The paper's gamma_fo = diag(0.06, 1.28) (exponent signs lost) times 1e6: the rate is
    # Gamma W, and the minimum-trace W of eq. (15) is ~1e-3 here, so the printed values
    # would adapt on a 1e5 s scale and leave f_hat biased by (B_hs/J_hs) e_2 (see
    # tests/test_controllers.py); this gives the RBF term a ~0.2 s time constant.
    gamma: tuple[float, float] = (6e4, 1.28e6)         # per output channel
    sigma: float = 0.1                                 # H-infinity level of eq. (15)
    speed_scale_rad_s: float = 50.0                    # RBF input normalization
    indicator_time_s: float = 0.5
    indicator_deadband: float = 0.0                    # rad/s^2, see the module docstring

    def __post_init__(self) -> None:
        require_positive(self, ("p_x", "speed_scale_rad_s"), "observer.")
        # 0: the paper's pure integral
        require_positive(self, ("indicator_time_s",), "observer.", zero_ok=True)


class FaultObserver:
    """Both EMAs' observers (index 0 = left, 1 = right)."""

    def __init__(self, model: DesignModel, gains: ObserverGains | None = None,
                 w: np.ndarray | None = None):
        self.g = g = gains or ObserverGains()
        self.m = model
        self.a = observer_matrix(model.motor_inertia_kg_m2, model.motor_damping_n_m_s_rad)
        self.alpha = np.array(g.alpha)
        if w is None or not satisfies(self.a, self.alpha, w, g.sigma):
            # no stored W, or one solved for another motor: solve eq. (15) for this one
            from controllers.lmi import solve_observer_lmi
            w = solve_observer_lmi(self.a, self.alpha, g.sigma)
        self.w = w
        self.rbf = GaussianRBF(g.speed_scale_rad_s, RBF_UNITS)
        self.n_units = self.rbf.size + 1                       # + the constant unit
        self.power = g.p_s / g.p_x
        self.kt_j = model.torque_constant_n_m_a / model.motor_inertia_kg_m2
        self.load_j = model.transmission_m_rad / model.motor_inertia_kg_m2
        self.b_j = model.motor_damping_n_m_s_rad / model.motor_inertia_kg_m2
        ts = model.sample_period_s
        if np.any(self.alpha * ts >= 2.0):
            raise ValueError("observer gain alpha too large for the sample period (alpha ts < 2)")
        # exact ZOH of A = [[0, 1], [0, -b]]: Phi = expm(A ts), Gam = int_0^ts expm(A s) ds
        b = self.b_j
        q = -math.expm1(-b * ts) / b if b > 0 else ts            # (1 - e^{-b ts}) / b
        self._phi01, self._phi11 = q, math.exp(-b * ts)
        self._gam00, self._gam01, self._gam11 = ts, ((ts - q) / b if b > 0 else ts * ts / 2), q
        # per-sample constants, unpacked once (see update)
        self._k = (*g.alpha, *g.delta, *g.theta, self.power, self.kt_j, self.load_j)
        (w00, w01), (w10, w11) = self.w.tolist()
        self._kw = (w00, w01, w10, w11, *g.gamma)
        self._zoh = (self._phi01, self._phi11, self._gam00, self._gam01, self._gam11)
        self._rbf = self.rbf.constants()
        self.reset()

    def constants(self) -> tuple[float, ...]:
        """The per-sample constants in the compiled form's order (``controllers.kernels``,
        observer part of AFODST_CONSTANTS): the values :meth:`update_of` unpacks."""
        rscale, rk, centres = self._rbf
        return (self.m.sample_period_s, *self._k, *self._kw, *self._zoh, rscale, rk, *centres,
                self.g.indicator_time_s, self.g.indicator_deadband)

    def reset(self) -> None:
        n = self.n_units
        self.zhat: list[list[float]] | None = None            # per EMA [angle, speed]
        self.psi = [[[0.0] * n, [0.0] * n] for _ in range(2)]  # per EMA, per channel
        self.e = [[0.0, 0.0], [0.0, 0.0]]
        self.fault = [[0.0, 0.0], [0.0, 0.0]]
        self.indicator = [0.0, 0.0]

    def update(self, angle: np.ndarray, speed: np.ndarray, current: np.ndarray,
               ema_force: np.ndarray) -> None:
        """One 1 kHz step with the measured state, current and EMA force of both EMAs."""
        self.update_of(angle.tolist(), speed.tolist(), current.tolist(), ema_force.tolist())

    def update_of(self, angles: list[float], speeds: list[float], currents: list[float],
                  forces: list[float]) -> None:
        """:meth:`update` with the measurements as lists of floats."""
        # Written out for the fixed layer of RBF_UNITS Gaussians + the constant unit: this runs
        # 1000 times per simulated second and Python's loop, call and attribute overhead was
        # more than half its cost (issue #6 profile). The expressions and their order are
        # those of GaussianRBF and of sum(psi * R), so the result is bit-identical to the loop
        # (sum starts from the int 0, and 0 + x is 0.0 + x; psi_0 * 1.0 is psi_0 exactly).
        ts = self.m.sample_period_s
        a1, a2, d1, d2, t1, t2, pw, kt_j, load_j = self._k
        w00, w01, w10, w11, g1, g2 = self._kw
        phi01, phi11, gam00, gam01, gam11 = self._zoh
        rscale, rk, (c1, c2, c3, c4, c5) = self._rbf
        tau, band = self.g.indicator_time_s, self.g.indicator_deadband
        if self.zhat is None:
            self.zhat = [[angles[i], speeds[i]] for i in range(2)]
        exp, copysign = math.exp, math.copysign
        zhat, psi, fault, indicator = self.zhat, self.psi, self.fault, self.indicator
        for i in range(2):
            z1, z2 = angles[i], speeds[i]
            zh1, zh2 = zhat[i]
            e1, e2 = zh1 - z1, zh2 - z2
            chi1 = copysign(abs(e1) ** pw + t1, e1) if e1 else 0.0
            chi2 = copysign(abs(e2) ** pw + t2, e2) if e2 else 0.0
            xn = z2 / rscale                     # R = [1, Gaussians over the speed]
            r1, r2, r3, r4, r5 = (exp(rk * (xn - c1) ** 2.0), exp(rk * (xn - c2) ** 2.0),
                                  exp(rk * (xn - c3) ** 2.0), exp(rk * (xn - c4) ** 2.0),
                                  exp(rk * (xn - c5) ** 2.0))
            (p0, p1, p2, p3, p4, p5), (q0, q1, q2, q3, q4, q5) = psi[i]
            comp1 = 0.0 + p0 + p1 * r1 + p2 * r2 + p3 * r3 + p4 * r4 + p5 * r5
            comp2 = 0.0 + q0 + q1 * r1 + q2 * r2 + q3 * r3 + q4 * r4 + q5 * r5
            corr1, corr2 = d1 * chi1 + comp1, d2 * chi2 + comp2
            f2 = -(a2 * e2 + corr2)
            fault[i] = [-(a1 * e1 + corr1), f2]
            # zhat' = A zhat + h u + G - alpha e - correction, inputs held over the sample
            v1 = -a1 * e1 - corr1
            v2 = kt_j * currents[i] - load_j * forces[i] - a2 * e2 - corr2
            zhat[i] = [zh1 + phi01 * zh2 + gam00 * v1 + gam01 * v2, phi11 * zh2 + gam11 * v2]
            ew1 = (e1 * w00 + e2 * w10) * ts * g1                # (e^T W Gamma) ts
            ew2 = (e1 * w01 + e2 * w11) * ts * g2
            psi[i] = [[p0 + ew1, p1 + r1 * ew1, p2 + r2 * ew1, p3 + r3 * ew1,
                       p4 + r4 * ew1, p5 + r5 * ew1],
                      [q0 + ew2, q1 + r1 * ew2, q2 + r2 * ew2, q3 + r3 * ew2,
                       q4 + r4 * ew2, q5 + r5 * ew2]]
            self.e[i] = [e1, e2]
            if tau > 0:
                excess = abs(f2) - band if band else abs(f2)
                indicator[i] += ts * ((excess if excess > 0 else 0.0) - indicator[i] / tau)
            else:
                indicator[i] -= ts * f2

    @property
    def fault_estimate(self) -> list[float]:
        """f_hat_2 per EMA, rad/s^2."""
        return [self.fault[0][1], self.fault[1][1]]


    @property
    def speed_estimate(self) -> list[float]:
        return [self.zhat[0][1], self.zhat[1][1]] if self.zhat else [0.0, 0.0]
