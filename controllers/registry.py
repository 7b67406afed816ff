"""The one registry of controllers: name -> class, gains type, tuning search space and the
rule that maps its tension loop to a slower or faster plant. The command line, scenario
files, campaigns, ``table2`` and the tuning read it; nothing else lists controller names.

A controller that is not registered is named by its import path, ``package.module:ClassName``
(the class is constructed with the :class:`~controllers.base.DesignModel`, and with the gains
as a second argument when gains are given).
"""

from __future__ import annotations

import copy
import dataclasses
import importlib
import math
import numbers
import types
import typing
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from controllers.afodst import AfodstControl, AfodstGains
from controllers.afsmc import AfsmcControl, AfsmcGains
from controllers.base import DesignModel, check_controller
from controllers.none import NoControl
from controllers.pid import PidControl, PidGains


class ControllerError(ValueError):
    """A controller name or import path that cannot be resolved, or an object that is not a
    controller. The twin reports it as bad input naming the field."""


@dataclass(frozen=True)
class ControllerSpec:
    """A registered controller.

    ``search_space``: gain path -> (low, high), log-uniform, the box the fair tuning samples
    (the same number of gains for every tuned controller). ``tension_loop_powers``: gain
    path -> exponent of the time scale s when the tension loop is mapped to another plant as
    s C(j omega / s) (proportional gains and rates x s, integral gains x s^2, the loop's own
    time constants x 1/s); the speed loops are designed from J_hs and K_t and stay.
    ``force_gains``: gain paths in newtons (boundary layers, references) that map with the
    plant's force scale, the ratio of the conveyance weights that the load cells carry: the
    10 % band is relative to that weight, so a boundary layer of 0.5 N on the lab would be a
    relay on a plant whose tension differences are kilonewtons.
    ``preset_design``: gain path -> value set in the mapped lab design that a per-preset
    design starts from (``twin.gains.tuning.mapped_design``): a design rule the lab gains do
    not use, with its reason at the registration.
    ``tuned``: whether stored tuned gains exist for it (``none`` has no gains)."""

    name: str
    cls: type
    gains_type: type | None = None
    search_space: Mapping[str, tuple[float, float]] = field(default_factory=dict)
    tension_loop_powers: Mapping[str, int] = field(default_factory=dict)
    force_gains: tuple[str, ...] = ()
    preset_design: Mapping[str, Any] = field(default_factory=dict)
    summary: str = ""

    @property
    def tuned(self) -> bool:
        return self.gains_type is not None

    def build(self, model: DesignModel, gains: Any = None) -> Any:
        if gains is not None:
            if self.gains_type is None:
                raise ControllerError(f"{self.name} takes no gains")
            if not isinstance(gains, self.gains_type):
                raise ControllerError(f"gains for {self.name!r} must be a "
                                      f"{self.gains_type.__name__} (got {type(gains).__name__})")
            check_values(gains, f"gains for {self.name!r}")
        return self.cls(model) if gains is None else self.cls(model, gains)

    def gains_from_dict(self, d: Mapping[str, Any]) -> Any:
        """The gains dataclass from its ``dataclasses.asdict`` form (a gains file's entry)."""
        if self.gains_type is None:
            raise ControllerError(f"{self.name} has no gains")
        if not isinstance(d, Mapping):
            raise ControllerError(f"gains for {self.name!r} must be a table of values")
        from_dict = getattr(self.gains_type, "from_dict", None)
        try:
            gains = from_dict(d) if from_dict else self.gains_type(**d)
        except (TypeError, ValueError, AttributeError, KeyError) as e:
            raise ControllerError(f"gains for {self.name!r} do not match its gain set: "
                                  f"{e}") from None
        check_values(gains, f"gains for {self.name!r}")
        return gains


def check_values(obj: Any, what: str) -> None:
    """ControllerError unless every field of the dataclass ``obj`` (nested ones too) has a
    value of its annotated type: finite numbers for ``float``, integers, booleans, tuples of
    the annotated length. Gains come from files and dicts; a string or NaN in one would fail
    only inside the run."""
    hints = typing.get_type_hints(type(obj))
    for f in dataclasses.fields(obj):
        _check_value(getattr(obj, f.name), hints.get(f.name, Any), f"{what}: {f.name}")


def _check_value(v: Any, t: Any, where: str) -> None:
    origin, args = typing.get_origin(t), typing.get_args(t)
    if t is float:
        if isinstance(v, bool) or not isinstance(v, numbers.Real) or not math.isfinite(v):
            raise ControllerError(f"{where} must be a finite number (got {v!r})")
    elif t is int:
        if isinstance(v, bool) or not isinstance(v, numbers.Integral):
            raise ControllerError(f"{where} must be an integer (got {v!r})")
    elif t is bool:
        if not isinstance(v, bool):
            raise ControllerError(f"{where} must be true or false (got {v!r})")
    elif isinstance(t, type) and dataclasses.is_dataclass(t):
        if not isinstance(v, t):
            raise ControllerError(f"{where} must be a table of {t.__name__} (got {v!r})")
        check_values(v, where)
    elif origin is tuple:
        if not isinstance(v, tuple) or (Ellipsis not in args and len(v) != len(args)):
            raise ControllerError(f"{where} must be a list of {len(args)} values (got {v!r})")
        for i, x in enumerate(v):
            _check_value(x, args[0] if Ellipsis in args else args[i], f"{where}[{i}]")
    elif origin in (typing.Union, types.UnionType):
        if v is None and type(None) in args:
            return
        problems = []
        for option in (a for a in args if a is not type(None)):
            try:
                _check_value(v, option, where)
                return
            except ControllerError as e:
                problems.append(str(e))
        raise ControllerError(problems[0] if problems else f"{where} is not valid ({v!r})")


REGISTRY: dict[str, ControllerSpec] = {}


def register(spec: ControllerSpec) -> ControllerSpec:
    if spec.name in REGISTRY:
        raise ValueError(f"controller {spec.name!r} is already registered")
    REGISTRY[spec.name] = spec
    return spec


register(ControllerSpec(
    "none", NoControl, summary="open loop: rotors held by their brakes, no current"))
register(ControllerSpec(
    "pid", PidControl, PidGains,
    search_space={"kp_tension": (0.5, 50.0), "ki_tension": (2.0, 500.0),
                  "kd_tension": (1e-4, 0.2), "speed_bandwidth_hz": (10.0, 150.0)},
    tension_loop_powers={"kp_tension": 1, "ki_tension": 2, "derivative_filter_s": -1},
    force_gains=("f_ref_n",),
    summary="PI(D) on dF, equal and opposite speed commands, PI speed loops"))
register(ControllerSpec(
    "afsmc", AfsmcControl, AfsmcGains,
    search_space={"k_af": (0.5, 50.0), "surface_lambda": (1.0, 100.0),
                  "gamma": (0.1, 100.0), "speed_bandwidth_hz": (10.0, 150.0)},
    tension_loop_powers={"k_af": 1, "surface_lambda": 1, "gamma": 2, "eta": 1},
    force_gains=("boundary_n", "f_ref_n"),
    # the leak bounds the switching gain Khat (controllers/afsmc.py): the time-scaled lab leak
    # (1540 s on the deep shaft) does not within a cycle, and the full cycle's loading
    # ratchets Khat up until a long-rope mode goes unstable (docs/deep_shaft.md)
    preset_design={"switch_gain_ratio": 1.0},
    summary="the paper's baseline: adaptive fuzzy sliding mode, PID speed loops"))
register(ControllerSpec(
    "afodst", AfodstControl, AfodstGains,
    search_space={"dsc.sigma1": (5.0, 500.0), "dsc.sigma2": (50.0, 2000.0),
                  "dsc.filter_time_s": (5e-4, 2e-2), "dsc.chi_a": (1.0, 500.0)},
    tension_loop_powers={"dsc.sigma1": 1, "dsc.eta1": 1, "dsc.varpi1": 1, "dsc.rho1": 1},
    # e1_scale_n (N, the RBF input normalisation) and eta1 (N/s, the robust term on dF')
    force_gains=("dsc.e1_scale_n", "dsc.eta1", "dsc.f_ref_n"),
    summary="the paper's scheme: fault observer, fuzzy allocation, dynamic surface control"))


def names(tuned_only: bool = False) -> tuple[str, ...]:
    """Registered names, in registration order."""
    return tuple(n for n, s in REGISTRY.items() if s.tuned or not tuned_only)


def tuned_names() -> tuple[str, ...]:
    return names(tuned_only=True)


def is_import_path(name: str) -> bool:
    return ":" in name


def get(name: str) -> ControllerSpec:
    """The registered controller ``name``."""
    try:
        return REGISTRY[name]
    except (KeyError, TypeError):
        raise ControllerError(f"unknown controller {name!r} (registered: "
                              f"{', '.join(REGISTRY)}; or give package.module:ClassName)"
                              ) from None


def import_class(path: str) -> type:
    """The class at ``package.module:ClassName``; ControllerError if it cannot be imported
    or is not a class."""
    module_name, _, attr = path.partition(":")
    if not module_name or not attr:
        raise ControllerError(f"{path!r} is not package.module:ClassName")
    try:
        module = importlib.import_module(module_name)
    except (Exception, SystemExit) as e:  # an import path runs user code: the user's input
        raise ControllerError(f"cannot import {module_name!r}: {type(e).__name__}: {e}") \
            from None
    obj: Any = module
    for part in attr.split("."):
        obj = getattr(obj, part, None)
        if obj is None:
            raise ControllerError(f"{module_name!r} has no {attr!r}")
    if not isinstance(obj, type):
        raise ControllerError(f"{path!r} is not a class")
    return obj


def build(name_or_path: str, model: DesignModel, gains: Any = None) -> Any:
    """A controller by registered name or import path, checked against the protocol."""
    if isinstance(name_or_path, str) and is_import_path(name_or_path):
        cls = import_class(name_or_path)
        try:
            obj = cls(model) if gains is None else cls(model, gains)
        except (Exception, SystemExit) as e:    # user code: report, do not exit the caller
            raise ControllerError(f"{name_or_path} could not be constructed with the design "
                                  f"model: {type(e).__name__}: {e}") from None
    else:
        spec = get(name_or_path)
        try:
            obj = spec.build(model, gains)
        except ControllerError:
            raise
        except (ValueError, ArithmeticError, np.linalg.LinAlgError) as e:
            # a design that does not exist for this model (e.g. an observer gain too fast
            # for the sample period)
            raise ControllerError(f"{name_or_path} cannot be designed for these parameters: "
                                  f"{e}") from None
    try:
        check_controller(obj)
    except TypeError as e:
        raise ControllerError(f"{name_or_path}: {e}") from None
    return obj


def identity_dict(gains: Any) -> Any:
    """A gains dataclass as the plain dict that is stored and fingerprinted: its
    ``dataclasses.asdict`` without the opt-in fields (``metadata={"opt_in": True}``, nested
    ones too) that are at their default. A gain set written before such a field was added
    keeps its file entry and its fingerprint (campaign rows are reused); loading it gives the
    default. Anything but a dataclass is returned as it is."""
    if not dataclasses.is_dataclass(gains) or isinstance(gains, type):
        return gains
    out = {}
    for f in dataclasses.fields(gains):
        v = getattr(gains, f.name)
        if f.metadata.get("opt_in") and f.default is not dataclasses.MISSING \
                and v == f.default and type(v) is type(f.default):
            continue
        # a plain value as dataclasses.asdict gives it (a deep copy)
        out[f.name] = identity_dict(v) if dataclasses.is_dataclass(v) else copy.deepcopy(v)
    return out
