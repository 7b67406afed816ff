"""hoist-twin: the plant (parameters, MJCF build, faults, scenarios, rollout, metrics, CLI)."""

from twin.errors import BadInput, SimulationDiverged
from twin.params import PRESETS, PlantParams, preset

__all__ = ["BadInput", "SimulationDiverged", "PRESETS", "PlantParams", "preset"]
