"""Gaussian radial-basis layer (the paper's Fig. 5), for one scalar input."""

from __future__ import annotations

import math


class GaussianRBF:
    """Hidden layer R_j(x) = exp(-((x/s - c_j)/w)^2 / 2): ``n`` centres c_j evenly spread over
    [-1, 1] of the input normalized by ``scale`` (input units), width w = their spacing.

    Plain floats: the controllers evaluate it for one input at a time at 1 kHz, where numpy's
    per-call overhead would dominate."""

    def __init__(self, scale: float, n: int = 5):
        self.scale = float(scale)
        self.size = n
        self.centres = [-1.0 + 2.0 * j / (n - 1) for j in range(n)] if n > 1 else [0.0]
        self.width = 2.0 / (n - 1) if n > 1 else 1.0
        self._k = -0.5 / self.width**2

    def __call__(self, x: float) -> list[float]:
        xn, k = x / self.scale, self._k
        return [math.exp(k * (xn - c) ** 2) for c in self.centres]
