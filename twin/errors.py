"""Errors the CLI turns into exit codes: BadInput -> 2 (one line naming the field), others -> 1."""

from __future__ import annotations


class BadInput(ValueError):
    """Invalid user input; ``field`` names the offending scenario key or CLI flag."""

    def __init__(self, field: str, message: str):
        super().__init__(f"{field}: {message}")
        self.field = field


class SimulationDiverged(RuntimeError):
    """The simulation blew up; the message gives the simulated time and the quantity."""

    def __init__(self, time_s: float, quantity: str, value: float):
        super().__init__(f"simulation diverged at t = {time_s:.4f} s: {quantity} = {value!r}")
        self.time_s = time_s
        self.quantity = quantity
        self.value = value
        self.rollout = None      # set by the rollout: the samples recorded before the failure
