"""The observer LMI of Theorem 1 (paper eq. 15), solved with cvxpy.

For the observer error dynamics e' = (A - alpha) e + lambda, the paper requires W > 0 with

    [[(A - alpha)^T W + W (A - alpha) + I,  W      ],
     [ W,                                  -sigma^2 I]]  < 0

(an H-infinity bound sigma on the map from the approximation error lambda to e). This module
finds the W of smallest trace for given alpha and sigma, and checks a given W with numpy."""

from __future__ import annotations

import numpy as np


def observer_matrix(motor_inertia: float, motor_damping: float) -> np.ndarray:
    """A of the EMA motor model z = [theta_hs, theta_hs'] (paper eq. 10)."""
    return np.array([[0.0, 1.0], [0.0, -motor_damping / motor_inertia]])


def lmi_matrix(a: np.ndarray, alpha: np.ndarray, w: np.ndarray, sigma: float) -> np.ndarray:
    acl = a - np.diag(alpha)
    n = len(a)
    top = np.hstack([acl.T @ w + w @ acl + np.eye(n), w])
    bottom = np.hstack([w, -sigma**2 * np.eye(n)])
    return np.vstack([top, bottom])


def satisfies(a: np.ndarray, alpha: np.ndarray, w: np.ndarray, sigma: float,
              margin: float = 0.0) -> bool:
    """True if W > 0 and the eq. (15) matrix is negative definite (largest eigenvalue
    below -margin)."""
    w = 0.5 * (w + w.T)
    return bool(np.linalg.eigvalsh(w).min() > 0 and
                np.linalg.eigvalsh(lmi_matrix(a, alpha, w, sigma)).max() < -margin)


def solve_observer_lmi(a: np.ndarray, alpha: np.ndarray, sigma: float,
                       margin: float = 1e-6) -> np.ndarray:
    """W of minimum trace satisfying eq. (15) with ``margin``; raises ValueError if infeasible.

    Uses cvxpy with its bundled Clarabel solver (interior point, SDP cones)."""
    import cvxpy as cp

    n = len(a)
    acl = a - np.diag(alpha)
    w = cp.Variable((n, n), symmetric=True)
    block = cp.bmat([[acl.T @ w + w @ acl + np.eye(n), w], [w, -sigma**2 * np.eye(n)]])
    sym = 0.5 * (block + block.T)
    cons = [w >> margin * np.eye(n), sym << -margin * np.eye(2 * n)]
    prob = cp.Problem(cp.Minimize(cp.trace(w)), cons)
    prob.solve(solver=cp.CLARABEL)
    if prob.status not in ("optimal", "optimal_inaccurate") or w.value is None:
        raise ValueError(f"observer LMI infeasible for alpha={alpha}, sigma={sigma} "
                         f"({prob.status})")
    return 0.5 * (w.value + w.value.T)
