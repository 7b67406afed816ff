"""``none``: open loop. The EMA rotors are held by their brakes and no current flows (SPEC 5.4)."""

from __future__ import annotations

import numpy as np

from controllers.base import DesignModel, Measurements


class NoControl:
    name = "none"
    brakes_on = True

    def __init__(self, model: DesignModel | None = None):
        self.telemetry: dict[str, float | np.ndarray] = {}
        self._zero = np.zeros(2)

    def reset(self) -> None:
        pass

    def step(self, t: float, y: Measurements) -> np.ndarray:
        return self._zero
