"""Fuzzy control allocation (paper eqs. 31-33): the left EMA's share mu in [0, 1].

Inputs: each fault indicator's excess over the healthier EMA's, normalized by
``indicator_ref`` (the indicator level that counts as a 'medium' fault; calibrated with the
observer's friction dead band on a no-fault run, twin/gains/tuning.py). Model error that both EMAs
share (the unmodelled carriage, friction beyond the dead band) raises both indicators alike;
only a difference says which EMA to trust less. Three Gaussian fuzzy sets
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
    return [math.exp(-0.5 * ((x - c) / SET_WIDTH) ** 2.0) for c in _CENTRES]


_AT_ZERO = memberships(0.0)     # the healthier EMA's input is 0 by construction


def allocation(indicators: np.ndarray, indicator_ref: float) -> float:
    """mu = sat(sum_j lambda_j R_j): product inference, centre-average defuzzification.
    Plain floats: nine rules do not pay numpy's per-call overhead. The clamps are written as
    comparisons: builtin min/max cost ~0.3 us a call here (argument parsing), and
    ``0.0 if x < 0.0 else x`` is what max(x, 0.0) returns for every float, -0.0 and NaN
    included (max keeps its first argument unless a later one is greater)."""
    i1, i2 = indicators[0], indicators[1]
    base = i2 if i2 < i1 else i1                                      # min(i1, i2)
    x1, x2 = (i1 - base) / indicator_ref, (i2 - base) / indicator_ref
    if x1 == 0.0 and x2 == 0.0:
        return _MU_EQUAL                 # equal indicators: the same nine rules, computed once
    g1 = _AT_ZERO if x1 == 0.0 else _memberships(x1)
    g2 = _AT_ZERO if x2 == 0.0 else _memberships(x2)
    return _infer(g1, g2)


def _memberships(x: float) -> tuple[float, float, float]:
    """:func:`memberships` written out (the same expressions, hot loop)."""
    x = 0.0 if x < 0.0 else x                                         # max(x, 0.0)
    x = _C3 if _C3 < x else x                                         # min(x, centre 'large')
    exp = math.exp
    return (exp(-0.5 * ((x - _C1) / SET_WIDTH) ** 2.0), exp(-0.5 * ((x - _C2) / SET_WIDTH) ** 2.0),
            exp(-0.5 * ((x - _C3) / SET_WIDTH) ** 2.0))


def _infer(g1, g2) -> float:
    # the nine rules written out, row by row (1 kHz hot loop; the same sums as a double loop)
    (a1, a2, a3), (b1, b2, b3) = g1, g2
    (l11, l12, l13), (l21, l22, l23), (l31, l32, l33) = _RULES
    w11, w12, w13 = a1 * b1, a1 * b2, a1 * b3            # product inference
    w21, w22, w23 = a2 * b1, a2 * b2, a2 * b3
    w31, w32, w33 = a3 * b1, a3 * b2, a3 * b3
    num = (0.0 + l11 * w11 + l12 * w12 + l13 * w13 + l21 * w21 + l22 * w22 + l23 * w23
           + l31 * w31 + l32 * w32 + l33 * w33)
    den = 0.0 + w11 + w12 + w13 + w21 + w22 + w23 + w31 + w32 + w33
    mu = num / den
    mu = 0.0 if mu < 0.0 else mu                                      # max(mu, 0.0)
    return 1.0 if 1.0 < mu else mu                                    # min(mu, 1.0)


_C1, _C2, _C3 = _CENTRES
_MU_EQUAL = _infer(_AT_ZERO, _AT_ZERO)


def constants() -> tuple[float, ...]:
    """The rule centres (row by row), the set centres and width, the memberships at 0 and mu
    for equal indicators: the compiled form's tables (controllers/kernels.py)."""
    return (*(v for row in _RULES for v in row), *_CENTRES, SET_WIDTH, *_AT_ZERO, _MU_EQUAL)
