"""Mapping lab-tuned gains to another plant by time-scaling the tension loop.

A deep-shaft rollout costs ~100x a lab one, so the lab gains are scaled rather than re-tuned:
the tension loop's transfer function maps as s C_lab(j omega / s) (its output is a speed
command, a rate), with s the lowest natural frequency (drum held, brakes on) relative to the
lab rig's, or a stored factor found by ``hoist-twin tune --preset NAME``. The exponent of s
per gain is the registry's ``tension_loop_powers``; gains in newtons (``force_gains``) map
with the ratio of the conveyance weights.
"""

from __future__ import annotations

import dataclasses
from functools import lru_cache
from typing import Any

from controllers import registry
from twin.plant.modes import natural_frequencies_hz
from twin.plant.params import PRESETS, PlantParams


def get_path(gains: Any, path: str) -> Any:
    """The value at a dotted gain path (``dsc.sigma1``)."""
    for part in path.split("."):
        gains = getattr(gains, part)
    return gains


def set_path(gains: Any, path: str, value: Any) -> Any:
    """A copy of frozen ``gains`` with the dotted ``path`` replaced."""
    head, _, rest = path.partition(".")
    if rest:
        return dataclasses.replace(gains, **{head: set_path(getattr(gains, head), rest, value)})
    return dataclasses.replace(gains, **{head: value})


def with_point(gains: Any, point: dict[str, float]) -> Any:
    for path, value in point.items():
        gains = set_path(gains, path, value)
    return gains


def scaled(name: str, gains: Any, factor: float, force: float = 1.0) -> Any:
    """``gains`` with the tension-loop rates scaled for a plant ``factor`` times faster and
    the registry's ``force_gains`` (newtons) by ``force`` (:func:`force_scale`)."""
    spec = registry.get(name)
    for path, power in spec.tension_loop_powers.items():
        gains = set_path(gains, path, get_path(gains, path) * factor**power)
    for path in spec.force_gains:
        gains = set_path(gains, path, get_path(gains, path) * force)
    return gains


def force_scale(p: PlantParams) -> float:
    """The conveyance weight of ``p`` over the lab rig's (the load cells carry half of it
    each at rest, so this is also the ratio of the static tensions): 25 000 / 3.62 = 6906
    for the deep shaft."""
    return p.skip_mass_kg / PRESETS["lab"].skip_mass_kg


@lru_cache(maxsize=16)
def _lowest_hz(p: PlantParams) -> float:
    return float(natural_frequencies_hz(p)[0])


def plant_scale(p: PlantParams) -> float:
    """Lowest natural frequency of ``p`` over that of the lab rig."""
    return _lowest_hz(p) / _lowest_hz(PRESETS["lab"])
