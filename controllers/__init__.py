"""Plant-agnostic tension controllers: plain numpy measurements in, q-axis currents out."""

from controllers.base import Controller, DesignModel, Measurements
from controllers.none import NoControl
from controllers.pid import PidControl, PidGains

CONTROLLERS = {"none": NoControl, "pid": PidControl}


def make(name: str, model: DesignModel) -> Controller:
    return CONTROLLERS[name](model)


__all__ = ["CONTROLLERS", "Controller", "DesignModel", "Measurements", "NoControl",
           "PidControl", "PidGains", "make"]
