"""Gaussian radial-basis layer (the paper's Fig. 5), for one scalar input."""

from __future__ import annotations

import math

# Gaussians per layer in every controller; the hot loops of observer.py and dsc.py are written
# out for this size.
RBF_UNITS = 5

# Squares in the controllers' Gaussians are d ** 2.0, not d * d: Python's float power calls the
# C library's pow, which differs from the correctly rounded d * d in the last bit for ~0.1 % of
# inputs (glibc 2.36), and the recorded results were computed with pow. The float exponent 2.0
# takes the same path as the int 2 (float_pow converts it to 2.0) minus that conversion.


class GaussianRBF:
    """Hidden layer R_j(x) = exp(-((x/s - c_j)/w)^2 / 2): ``n`` centres c_j evenly spread over
    [-1, 1] of the input normalized by ``scale`` (input units), width w = their spacing.

    Plain floats: the controllers evaluate it for one input at a time at 1 kHz, where numpy's
    per-call overhead would dominate."""

    def __init__(self, scale: float, n: int = RBF_UNITS):
        self.scale = float(scale)
        self.size = n
        self.centres = [-1.0 + 2.0 * j / (n - 1) for j in range(n)] if n > 1 else [0.0]
        self.width = 2.0 / (n - 1) if n > 1 else 1.0
        self._k = -0.5 / self.width**2

    def __call__(self, x: float) -> list[float]:
        xn, k = x / self.scale, self._k
        return [math.exp(k * (xn - c) ** 2.0) for c in self.centres]

    def constants(self) -> tuple[float, float, tuple[float, ...]]:
        """(scale, exponent factor, centres): for callers that write the layer out in a hot
        loop as exp(k (x/scale - c)^2), the same expression as :meth:`__call__`."""
        return self.scale, self._k, tuple(self.centres)
