"""Fuzzy control allocation (paper eqs. 31-33): the left EMA's share mu in [0, 1].

Inputs: each fault indicator's excess over the healthier EMA's, normalized by
``indicator_ref`` (the healthy indicator level measured on condition 1). Model error that both
EMAs share (drivetrain friction, the unmodelled carriage) raises both indicators alike; only a
difference says which EMA to trust less. Three Gaussian fuzzy sets
per input (small, medium, large, centred at 0, 1, 2), product inference, centre-average
defuzzification, mu = sat(psi^T R(Delta)). The paper gives no rule table; this one is
symmetric: equal health -> 0.5; the healthier EMA takes more, the more so the larger the
difference.

    rule centres lambda(n1, n2)   Delta_2: small  medium  large
    Delta_1 small                          0.50   0.75    0.95
            medium                         0.25   0.50    0.75
            large                          0.05   0.25    0.50
"""

from __future__ import annotations

import math

import numpy as np

RULES = np.array([[0.50, 0.75, 0.95],
                  [0.25, 0.50, 0.75],
                  [0.05, 0.25, 0.50]])
SET_CENTRES = np.array([0.0, 1.0, 2.0])
SET_WIDTH = 0.5


_RULES = RULES.tolist()
_CENTRES = SET_CENTRES.tolist()


def memberships(x: float) -> list[float]:
    """Gaussian memberships of a normalized indicator in small/medium/large; beyond the
    'large' centre the input is held there (saturated)."""
    x = min(max(x, 0.0), _CENTRES[-1])
    return [math.exp(-0.5 * ((x - c) / SET_WIDTH) ** 2) for c in _CENTRES]


def allocation(indicators: np.ndarray, indicator_ref: float) -> float:
    """mu = sat(sum_j lambda_j R_j): product inference, centre-average defuzzification.
    Plain floats: nine rules do not pay numpy's per-call overhead."""
    base = min(indicators[0], indicators[1])
    g1 = memberships((indicators[0] - base) / indicator_ref)
    g2 = memberships((indicators[1] - base) / indicator_ref)
    num = den = 0.0
    for a, row in zip(g1, _RULES, strict=True):
        for b, lam in zip(g2, row, strict=True):
            w = a * b                        # product inference
            num += lam * w
            den += w
    return min(max(num / den, 0.0), 1.0)
