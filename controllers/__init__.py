"""Plant-agnostic tension controllers: plain numpy measurements in, q-axis currents out.

``controllers.registry`` lists them (name -> class, gains, tuning space); the interface a
controller of your own must satisfy is in ``controllers.base``.
"""

from controllers.afodst import AfodstControl, AfodstGains
from controllers.afsmc import AfsmcControl, AfsmcGains
from controllers.base import Controller, DesignModel, Measurements, check_controller
from controllers.none import NoControl
from controllers.pid import PidControl, PidGains
from controllers.registry import REGISTRY, ControllerError, ControllerSpec, register

__all__ = ["AfodstControl", "AfodstGains", "AfsmcControl", "AfsmcGains", "Controller",
           "ControllerError", "ControllerSpec", "DesignModel", "Measurements", "NoControl",
           "PidControl", "PidGains", "REGISTRY", "check_controller", "register"]
