"""hoist-twin: a physics digital twin of a two-rope Blair mine hoist with EMA tension actuators.

The public Python API (each has a docstring with an example)::

    import twin
    p = twin.preset("lab")                                   # parameters (PlantParams)
    r = twin.simulate(p, "afodst", faults=twin.condition_faults(4))
    print(r.metrics())                                       # what `run --json` prints
    twin.record(r, "run.rrd")                                # a rerun recording

``twin.Simulation`` steps one 1 kHz sample at a time; ``twin.make_controller`` builds a
registered controller (or ``package.module:ClassName``) for a parameter set; any object with
``reset()`` and ``step(t, measurements) -> currents`` is a controller (``controllers.base``).

Layers, imports only downward: ``twin.plant`` (parameters, MJCF, the MuJoCo and ODE plants,
schedules, faults, modes) < ``twin.sim`` (the sampled loop, records, metrics) < ``twin.gains``
(stored gains, scaling, tuning) < ``twin.api`` < ``twin.studies`` (validation, Table 2,
campaigns, benchmarks) < ``twin.io`` (command line, scenario files, outputs, recordings).
"""

from typing import Any

from twin.api import Simulation, simulate
from twin.errors import BadInput, ControllerFailed, SimulationDiverged, SimulationFailed
from twin.gains.factory import make_controller
from twin.io.scenario import Scenario
from twin.plant.faults import Fault, condition_faults
from twin.plant.params import PRESETS, PlantParams, design_model, preset
from twin.plant.profile import Estop, LoadChange, Profile
from twin.sim.rollout import Rollout

__all__ = ["BadInput", "ControllerFailed", "Estop", "Fault", "LoadChange", "PRESETS",
           "PlantParams", "Profile", "Rollout", "Scenario", "Simulation", "SimulationDiverged",
           "SimulationFailed", "condition_faults",
           "design_model", "make_controller", "preset", "record", "simulate"]


def __getattr__(name: str) -> Any:
    # twin.record imports rerun (~0.3 s) only when first used
    if name == "record":
        from twin.io.recording import record
        return record
    raise AttributeError(f"module 'twin' has no attribute {name!r}")
