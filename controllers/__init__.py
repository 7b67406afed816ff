"""Plant-agnostic tension controllers: plain numpy measurements in, q-axis currents out."""

from controllers.afodst import AfodstControl, AfodstGains
from controllers.afsmc import AfsmcControl, AfsmcGains
from controllers.base import Controller, DesignModel, Measurements
from controllers.none import NoControl
from controllers.pid import PidControl, PidGains

CONTROLLERS = {"none": NoControl, "pid": PidControl, "afsmc": AfsmcControl,
               "afodst": AfodstControl}


def make(name: str, model: DesignModel) -> Controller:
    return CONTROLLERS[name](model)


__all__ = ["AfodstControl", "AfodstGains", "AfsmcControl", "AfsmcGains", "CONTROLLERS",
           "Controller", "DesignModel", "Measurements", "NoControl",
           "PidControl", "PidGains", "make"]
