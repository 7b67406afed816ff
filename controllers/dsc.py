"""Dynamic surface control with a barrier Lyapunov function (paper eqs. 28-44).

States: z1 = dF = F_cn(1) - F_cn(2), z2(i) = F_ema(i), z3(i) = theta_hs'(i).

Step 1 (eqs. 28-35), E1 = z1 - F_ref:
    X = d_s'(1) - d_s'(2) + 2 alpha_1 (F_ref' - sigma_1 E1 - psihat_1^T R_1 - eta_1 sgn(E1)),
    alpha_1 = (1 + sin theta_qx) / (2 k_ema),
    z3d(1) = mu X / (z_bc z_gb),  z3d(2) = (mu - 1) X / (z_bc z_gb)     (so z(z3d1 - z3d2) = X)
    psihat_1' = varpi_1 (E1 R_1 - rho_1 psihat_1)
Opt-in step-1 variant (``DscGains.step1_split``; default "paper", eq. 35 as above). With the
paper's split a dead, back-driven EMA makes the healthy carriage run the opposite way,
(1 - mu)/mu times as fast (docs/deep_shaft.md). "follow" adds, equally to both rotors, the
carriage velocity of the EMA ``weak`` (AFODST: the one with the lower eta_hat) while it cannot
track (the gate h = 0, passed by the caller), and a common-mode carriage-position loop while
both can (h = 1), with s_m = (d_s(1) + d_s(2)) / 2 - s_m(0) (s_m(0): the mean carriage position
at the first sample after reset) and k_cm = ``common_mode_rate`` (1/s):
    z3d(1) = (mu X + (1 - h) d_s'(weak) - h k_cm s_m) / z,
    z3d(2) = ((mu - 1) X + (1 - h) d_s'(weak) - h k_cm s_m) / z.
At h = 0 with the left EMA dead the healthy one's EMA force rate is
k_ema (mu (d_s'(1) - d_s'(2)) + (mu - 1) Y), Y = X - (d_s'(1) - d_s'(2)): it is damped towards
the dead carriage's velocity (the paper's damping -mu d_s'(2) kept, its cross term
(mu - 1) d_s'(1) cancelled). Two other variants were measured and left out (docs/deep_shaft.md).
It keeps z (z3d(1) - z3d(2)) = X, so step 1's Lyapunov argument is unchanged.
Filter (eq. 36): theta_f zbar' + zbar = z3d, zbar(0) = z3d(0).
Step 2 (eqs. 37-44), per EMA, E2 = z3 - zbar, |E2| < w (barrier), gamma = 1/(w^2 - E2^2):
    u = (1/b1) [b2 z3 + b3 z2 - eta_2 sgn((gamma+1) E2) - psihat_2^T R_2 - sigma_2 E2
         + (alpha_2 e_2 + delta_2 chi_2 + betahat_2)
         - (chi_a + gamma chi_b + gamma^2 chi_c) E2/(gamma + 1) + zbar']
    psihat_2' = varpi_2 (E2 R_2 (gamma + 1) - rho_2 psihat_2)
    b1 = K_t/J_hs, b2 = B_hs/J_hs, b3 = z_bc z_gb/J_hs.

sgn() is the paper's; ``boundary`` > 0 replaces sgn(x) by tanh(x/boundary). If |E2| reaches
the barrier (a real drive can be pushed there by saturation), gamma is evaluated at 0.999 w.
The current is saturated at the drive limit and psihat_2 stops learning (its leak stays) while
the current is saturated in the direction it would push further (anti-windup). Per-sample code
is plain floats over the two EMAs (numpy's per-call overhead would dominate at this size).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from controllers.base import DesignModel, require_positive
from controllers.rbf import RBF_UNITS, GaussianRBF


@dataclass(frozen=True)
class DscGains:
    sigma1: float = 30.0            # 1/s, tension-loop rate
    eta1: float = 0.5               # N/s, robust term
    varpi1: float = 20.0
    rho1: float = 0.1
    e1_scale_n: float = 1.0         # RBF input normalization
    filter_time_s: float = 2e-3     # theta_f
    sigma2: float = 400.0           # 1/s, speed-loop rate
    eta2: float = 5.0               # rad/s^2
    varpi2: float = 0.5
    rho2: float = 0.1
    barrier_rad_s: float = 50.0     # w_bd
    chi_a: float = 20.0             # 1/s
    chi_b: float = 0.0              # (rad/s)^2/s
    chi_c: float = 0.0              # (rad/s)^4/s
    e2_scale_rad_s: float = 10.0
    boundary: float = 0.0           # 0: sgn as in the paper
    f_ref_n: float = 0.0
    # opt-in step-1 variant (module docstring); "paper" is eq. 35. Opt-in fields are left out
    # of a gain set's fingerprint while at their default (controllers.registry.identity_dict)
    step1_split: str = field(default="paper", metadata={"opt_in": True})
    common_mode_rate: float = field(default=0.0, metadata={"opt_in": True})   # 1/s, k_cm

    def __post_init__(self) -> None:
        if self.step1_split not in STEP1_SPLITS:
            raise ValueError(f"step1_split must be one of {', '.join(STEP1_SPLITS)} "
                             f"(got {self.step1_split!r})")
        if not self.common_mode_rate >= 0:
            raise ValueError(f"common_mode_rate must be >= 0 (got {self.common_mode_rate!r})")
        require_positive(self, ("e1_scale_n", "filter_time_s", "e2_scale_rad_s",
                                "barrier_rad_s"), "dsc.")


STEP1_SPLITS = ("paper", "follow")


class DynamicSurface:
    def __init__(self, model: DesignModel, gains: DscGains | None = None):
        self.m = model
        self.g = g = gains or DscGains()
        self.z = model.transmission_m_rad
        self.alpha1 = (1.0 + model.sin_qx) / (2.0 * model.ema_stiffness_n_m)
        self.b1 = model.torque_constant_n_m_a / model.motor_inertia_kg_m2
        self.b2 = model.motor_damping_n_m_s_rad / model.motor_inertia_kg_m2
        self.b3 = model.transmission_m_rad / model.motor_inertia_kg_m2
        self.rbf1 = GaussianRBF(g.e1_scale_n, RBF_UNITS)
        self.rbf2 = GaussianRBF(g.e2_scale_rad_s, RBF_UNITS)
        self._rbf1 = self.rbf1.constants()
        self._rbf2 = self.rbf2.constants()
        ts = model.sample_period_s
        self.filter_a = 1.0 - math.exp(-ts / g.filter_time_s)
        # per-sample constants, unpacked once (see virtual_speeds and currents)
        self.follow = g.step1_split == "follow"     # the opt-in step-1 split, decided once
        self._k1 = (g.f_ref_n, self.alpha1, g.sigma1, g.eta1, g.boundary, ts * g.varpi1,
                    g.rho1, self.z)
        w = g.barrier_rad_s
        self._k2 = (w, model.current_limit_a, 0.999 * w, ts * g.varpi2, g.rho2, self.b1,
                    self.b2, self.b3, g.filter_time_s, self.filter_a, g.boundary, g.sigma2,
                    g.eta2, g.chi_a, g.chi_b, g.chi_c)
        self.reset()

    def constants(self) -> tuple[float, ...]:
        """The per-sample constants in the compiled form's order (``controllers.kernels``,
        the DSC parts of AFODST_CONSTANTS; the boundary once): the values
        :meth:`virtual_speeds` and :meth:`currents_of` unpack."""
        r1s, r1k, r1c = self._rbf1
        r2s, r2k, r2c = self._rbf2
        k2 = self._k2
        return (*self._k1, r1s, r1k, *r1c, 1.0 if self.follow else 0.0,
                self.g.common_mode_rate, *k2[:10], *k2[11:], r2s, r2k, *r2c)

    def reset(self) -> None:
        self.psi1 = [0.0] * self.rbf1.size
        self.psi2 = [[0.0] * self.rbf2.size for _ in range(2)]
        self.zbar: list[float] | None = None
        self.e1 = 0.0
        self.x = 0.0
        self.e2 = [0.0, 0.0]
        self.z3d = [0.0, 0.0]
        self.mean_position0: float | None = None   # s_m(0) of the "follow" split
        self._out = np.zeros(2)

    def virtual_speeds(self, d_f: float, carriage_velocity: np.ndarray, mu: float,
                       carriage_position: np.ndarray | None = None,
                       health: float = 1.0, weak: int = 0) -> list[float]:
        """Step 1: the rotor speed references z3d(1), z3d(2) (rad/s) for allocation mu.
        ``carriage_position``, ``health`` (the gate h in [0, 1]) and ``weak`` are used only by
        the opt-in "follow" split."""
        f_ref, alpha1, sigma1, eta1, boundary, k, rho, z = self._k1
        e1 = d_f - f_ref
        # the RBF layer and sum(psi * R) written out (hot loop; same expressions as the
        # GaussianRBF call and the sum, so bit-identical: sum starts from the int 0, and
        # 0 + x is 0.0 + x)
        rscale, rk, (c1, c2, c3, c4, c5) = self._rbf1
        exp, xn = math.exp, e1 / rscale
        r1, r2, r3, r4, r5 = (exp(rk * (xn - c1) ** 2.0), exp(rk * (xn - c2) ** 2.0),
                              exp(rk * (xn - c3) ** 2.0), exp(rk * (xn - c4) ** 2.0),
                              exp(rk * (xn - c5) ** 2.0))
        p1, p2, p3, p4, p5 = self.psi1
        adapt = 0.0 + p1 * r1 + p2 * r2 + p3 * r3 + p4 * r4 + p5 * r5
        v0, v1 = carriage_velocity.tolist()
        if boundary > 0:                   # sgn, or tanh(x / boundary) (module docstring)
            sg = math.tanh(e1 / boundary)
        else:
            sg = 1.0 if e1 > 0 else (-1.0 if e1 < 0 else 0.0)
        x = (v0 - v1) + 2.0 * alpha1 * (-sigma1 * e1 - adapt - eta1 * sg)
        self.psi1 = [p1 + k * (e1 * r1 - rho * p1), p2 + k * (e1 * r2 - rho * p2),
                     p3 + k * (e1 * r3 - rho * p3), p4 + k * (e1 * r4 - rho * p4),
                     p5 + k * (e1 * r5 - rho * p5)]
        self.e1, self.x = e1, x
        if not self.follow:                                 # the paper's eq. 35
            self.z3d = [mu * x / z, (mu - 1.0) * x / z]
        else:
            h = 0.0 if health < 0.0 else health
            h = 1.0 if 1.0 < h else h
            cm = 0.0
            k_cm = self.g.common_mode_rate
            if k_cm > 0 and carriage_position is not None:
                p0, p1 = carriage_position.tolist()
                s_m = 0.5 * (p0 + p1)
                if self.mean_position0 is None:
                    self.mean_position0 = s_m
                cm = h * k_cm * (s_m - self.mean_position0)
            common = (1.0 - h) * (v0 if weak == 0 else v1) - cm
            self.z3d = [(mu * x + common) / z, ((mu - 1.0) * x + common) / z]
        return self.z3d

    def currents(self, speed: np.ndarray, ema_force: np.ndarray,
                 fault_compensation: list[float]) -> np.ndarray:
        """Filter + step 2: the q-axis currents (A). ``fault_compensation`` is the observer's
        alpha_2 e_2 + delta_2 chi_2 + betahat_2 (= -f_hat_2) per EMA, rad/s^2."""
        return self.currents_of(speed.tolist(), ema_force.tolist(), fault_compensation)

    def currents_of(self, speeds: list[float], forces: list[float],
                    fault_compensation: list[float]) -> np.ndarray:
        """:meth:`currents` with the measurements as lists of floats."""
        if self.zbar is None:
            self.zbar = list(self.z3d)
        (w, lim, lim_e, k2, rho2, b1, b2, b3, theta_f, filter_a, boundary, sigma2, eta2,
         chi_a, chi_b, chi_c) = self._k2
        rscale, rk, (c1, c2, c3, c4, c5) = self._rbf2
        exp = math.exp
        zbars, z3ds, out, psi2, e2s = self.zbar, self.z3d, self._out, self.psi2, self.e2
        for i in range(2):
            z3, zbar, z3d = speeds[i], zbars[i], z3ds[i]
            zbar_dot = (z3d - zbar) / theta_f
            e2 = z3 - zbar
            # e2c = min(max(e2, -lim_e), lim_e) as comparisons (the builtins cost ~0.3 us a
            # call; these return the same float in every case, -0.0 and NaN included)
            e2c = -lim_e if -lim_e > e2 else e2
            e2c = lim_e if lim_e < e2c else e2c
            gam = 1.0 / (w * w - e2c * e2c)
            gp1 = gam + 1.0
            xn = e2 / rscale                 # written out as in virtual_speeds
            r1, r2, r3, r4, r5 = (exp(rk * (xn - c1) ** 2.0), exp(rk * (xn - c2) ** 2.0),
                                  exp(rk * (xn - c3) ** 2.0), exp(rk * (xn - c4) ** 2.0),
                                  exp(rk * (xn - c5) ** 2.0))
            p1, p2, p3, p4, p5 = psi2[i]
            adapt = 0.0 + p1 * r1 + p2 * r2 + p3 * r3 + p4 * r4 + p5 * r5
            s = gp1 * e2
            if boundary > 0:
                sg = math.tanh(s / boundary)
            else:
                sg = 1.0 if s > 0 else (-1.0 if s < 0 else 0.0)
            v = (b2 * z3 + b3 * forces[i] - eta2 * sg
                 - adapt - sigma2 * e2 + fault_compensation[i]
                 - (chi_a + gam * chi_b + gam * gam * chi_c) * e2 / gp1 + zbar_dot)
            u = v / b1
            # anti-windup: no learning while saturated in the direction it would push further
            le = 0.0 if (abs(u) >= lim and u * e2 < 0) else e2 * gp1
            psi2[i] = [p1 + k2 * (le * r1 - rho2 * p1), p2 + k2 * (le * r2 - rho2 * p2),
                       p3 + k2 * (le * r3 - rho2 * p3), p4 + k2 * (le * r4 - rho2 * p4),
                       p5 + k2 * (le * r5 - rho2 * p5)]
            zbars[i] = zbar + filter_a * (z3d - zbar)
            e2s[i] = e2
            u = -lim if -lim > u else u                # min(max(u, -lim), lim)
            out[i] = lim if lim < u else u
        return out
