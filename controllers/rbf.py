"""Gaussian radial-basis layers (the paper's Fig. 5), evaluated for both EMAs at once."""

from __future__ import annotations

import itertools
import math

import numpy as np


class GaussianRBF:
    """Hidden layer R(x) = exp(-|(x - c_j)/s|^2 / 2) over a grid of centres.

    ``scale`` normalizes each input (units of the input); centres lie on ``per_dim`` points in
    [-1, 1] per normalized dimension, with widths equal to the grid spacing."""

    def __init__(self, scale: tuple[float, ...], per_dim: int = 3):
        self.scale = np.asarray(scale, dtype=float)
        grid = np.linspace(-1.0, 1.0, per_dim)
        self.centres = np.array(list(itertools.product(grid, repeat=len(scale))))
        self.width = (grid[1] - grid[0]) if per_dim > 1 else 1.0
        self.size = len(self.centres)

        self._inv = 1.0 / self.scale
        self._c = [self.centres[:, k] for k in range(len(scale))]
        self._k = -0.5 / self.width**2

    def __call__(self, x: np.ndarray) -> np.ndarray:
        """x: (batch, dims) in input units -> (batch, size)."""
        d2 = 0.0
        for k, c in enumerate(self._c):
            u = x[:, k:k + 1] * self._inv[k] - c
            d2 = d2 + u * u
        return np.exp(self._k * d2)

    def scalar(self, x: float) -> list[float]:
        """One 1-D input (a plain float) -> unit outputs, without numpy overhead."""
        xn, k = x * self._inv[0], self._k
        return [math.exp(k * (xn - c) ** 2) for c in self._c[0].tolist()]
