"""Controllers designed for a parameter set, with the gains they should run with."""

from __future__ import annotations

import dataclasses
import os
from pathlib import Path
from typing import Any

from controllers import registry
from twin.errors import BadInput
from twin.gains.scaling import force_scale, plant_scale, scaled
from twin.gains.store import (
    gains_from_file,
    read_json_file,
    stored_design,
    stored_gains,
    stored_indicator,
    stored_scale,
)
from twin.plant.params import PlantParams, design_model, require_params


def default_gains(name: str, p: PlantParams) -> Any | None:
    """The gains registered controller ``name`` runs with on ``p`` by default: the stored
    per-preset design for ``p.preset_name`` where one is stored (used as given, whatever the
    scenario's overrides: a hoist keeps its gains when the skip is loaded), else the stored
    tuned gains (their tension loop scaled to ``p.preset_name`` off the lab rig: the stored
    factor, else the frequency-ratio rule, and their force gains by the weight ratio; AFODST
    with its fault indicator calibrated on that preset where one is stored), else its hand
    design (None)."""
    spec = registry.get(name)
    gains = stored_gains(name) if spec.tuned else None
    if gains is not None and p.preset_name != "lab":
        design = stored_design(name, p.preset_name)
        if design is not None:
            return design
        gains = preset_mapped(name, gains, p)
        indicator = stored_indicator(p.preset_name) if name == "afodst" else None
        if indicator is not None:
            gains = with_indicator(gains, *indicator)
    return gains


def preset_mapped(name: str, gains: Any, p: PlantParams) -> Any:
    """Lab ``gains`` of ``name`` mapped onto ``p``'s preset (:mod:`twin.gains.scaling`): the
    tension loop time-scaled by the stored factor (else the frequency-ratio rule), the gains
    in newtons by the ratio of the conveyance weights."""
    factor = stored_scale(name, p.preset_name)
    return scaled(name, gains, factor if factor is not None else plant_scale(p),
                  force_scale(p))


def with_indicator(gains: Any, deadband: float, ref: float) -> Any:
    """AFODST ``gains`` with the fault indicator's dead band (rad/s^2) and the allocation's
    'medium' level (rad/s) replaced."""
    observer = dataclasses.replace(gains.observer, indicator_deadband=deadband)
    return dataclasses.replace(gains, observer=observer, indicator_ref=ref)


def resolve_gains(name: str, p: PlantParams, gains: Any = None,
                  field: str = "gains") -> Any | None:
    """Gains for ``name`` on ``p``: ``None`` -> :func:`default_gains`; a path -> that gains
    file's entry (used as given, not scaled); a dict -> the gain set built from it; a gains
    object -> itself. For a controller given by import path, ``gains`` is passed through,
    except a path: that file's JSON (BadInput naming ``field`` if it is unreadable)."""
    if registry.is_import_path(name):
        if isinstance(gains, str | os.PathLike):
            return read_json_file(gains, field)
        return gains
    spec = registry.get(name)
    if gains is None:
        return default_gains(name, p)
    if not spec.tuned:
        raise BadInput(field, f"{name!r} takes no gains")
    if isinstance(gains, str | os.PathLike):
        return gains_from_file(name, Path(gains), field)
    if isinstance(gains, dict):
        try:
            return spec.gains_from_dict(gains)
        except registry.ControllerError as e:
            raise BadInput(field, str(e)) from None
    if not isinstance(gains, spec.gains_type):
        raise BadInput(field, f"expected {spec.gains_type.__name__} for {name!r} (got "
                              f"{type(gains).__name__})")
    return gains


def make_controller(name: str, params: PlantParams, gains: Any = None, *,
                    field: str = "controller", gains_field: str = "gains") -> Any:
    """The controller ``name`` (registered, or ``package.module:ClassName``) designed for
    ``params`` (its :class:`~controllers.base.DesignModel`), with ``gains`` resolved by
    :func:`resolve_gains`. BadInput naming ``field`` if the controller cannot be found,
    imported or built, or does not satisfy the protocol.

    >>> import twin
    >>> c = make_controller("afodst", twin.preset("lab"))
    >>> c.name, c.g.observer.indicator_deadband > 0
    ('afodst', True)
    """
    require_params(params)
    if not isinstance(name, str) or not name:
        raise BadInput(field, f"must be a controller name or package.module:ClassName "
                              f"(got {name!r})")
    try:
        if not registry.is_import_path(name):
            registry.get(name)
        g = resolve_gains(name, params, gains, gains_field)
        return registry.build(name, design_model(params), g)
    except registry.ControllerError as e:
        raise BadInput(field, str(e)) from None
