"""Gains files: the stored defaults (``tuned_gains.json``, package data, found by the fair
tuning procedure of ``twin.gains.tuning`` with the command that reproduces each entry) and
files of the same format that ``hoist-twin tune --output`` writes and ``--gains`` reads.

Format::

    {"method": "...", "tuning_seed": 1,
     "controllers": {"afodst": {"gains": {...}, "command": "hoist-twin tune ...", ...}, ...},
     "presets": {"deep-shaft": {"afodst": {"scale": 0.003, "command": ...}, ...}}}

``controllers`` holds lab-tuned gains (``dataclasses.asdict`` of the controller's gains);
``presets`` the tension-loop scale factors that map them to another preset and, for AFODST,
its fault indicator calibrated on that preset; and, under ``design``, the per-preset design
found from that mapping by ``hoist-twin tune --preset NAME`` (the gains a run on that preset
uses by default).

The stored defaults change only by an explicit maintainer step (``hoist-twin tune --output
twin/gains/tuned_gains.json`` in a source checkout, reviewed and committed); ``tune`` never
writes them as a side effect.
"""

from __future__ import annotations

import json
import os
from functools import lru_cache
from importlib import resources
from pathlib import Path
from typing import Any

from controllers import registry
from twin import files
from twin.errors import BadInput

STORED_NAME = "tuned_gains.json"


def stored_path() -> Path:
    """Where the stored defaults are (inside the installed package)."""
    return Path(str(resources.files("twin.gains").joinpath(STORED_NAME)))


@lru_cache(maxsize=1)
def _stored() -> dict[str, Any]:
    # An installed package always carries the file (package data); a missing file is a
    # broken installation, not "no tuned gains".
    with resources.files("twin.gains").joinpath(STORED_NAME).open() as f:
        return json.load(f)


def stored_controllers() -> list[str]:
    """The controllers with stored tuned gains."""
    return sorted(_stored().get("controllers", {}))


def stored_entry(name: str) -> dict[str, Any] | None:
    return _stored().get("controllers", {}).get(name)


def stored_gains(name: str) -> Any | None:
    """The stored tuned gains of registered controller ``name``, or None (none stored)."""
    entry = stored_entry(name)
    return registry.get(name).gains_from_dict(entry["gains"]) if entry else None


def stored_preset_entry(name: str, preset: str) -> dict[str, Any] | None:
    """The stored entry of ``name`` on ``preset`` (its scale, AFODST's indicator), or None."""
    return _stored().get("presets", {}).get(preset, {}).get(name)


def stored_scale(name: str, preset: str) -> float | None:
    """The stored tension-loop scale of ``name`` on ``preset``, or None."""
    entry = stored_preset_entry(name, preset)
    return float(entry["scale"]) if entry and "scale" in entry else None


def stored_design(name: str, preset: str) -> Any | None:
    """The stored per-preset design of ``name`` on ``preset`` (``hoist-twin tune --preset
    NAME``, twin.gains.tuning.tune_preset: gains used as given), or None."""
    entry = stored_preset_entry(name, preset)
    design = entry.get("design") if entry else None
    return registry.get(name).gains_from_dict(design["gains"]) if design else None


def stored_indicator(preset: str) -> tuple[float, float] | None:
    """AFODST's fault indicator calibrated on ``preset`` (dead band rad/s^2, allocation
    'medium' level rad/s), or None: ``hoist-twin tune --preset NAME --controller afodst
    --indicator-only`` (twin.gains.tuning.calibrate_preset_indicator)."""
    entry = stored_preset_entry("afodst", preset)
    if not entry or "indicator_deadband" not in entry:
        return None
    return float(entry["indicator_deadband"]), float(entry["indicator_ref"])


def read_json_file(path: str | os.PathLike, field: str = "--gains") -> Any:
    """A JSON file's content; BadInput naming ``field`` if it is unreadable or not JSON."""
    try:
        text = Path(path).read_text(encoding="utf-8")
    except OSError as e:
        raise BadInput(field, f"cannot read {str(path)!r}: {e.strerror or e}") from None
    except UnicodeDecodeError:
        raise BadInput(field, f"{path} is not a text (JSON) file") from None
    try:
        data = json.loads(text)
    except json.JSONDecodeError as e:
        raise BadInput(field, f"{path} is not valid JSON: {e}") from None
    return data


def read_gains_file(path: str | os.PathLike, field: str = "--gains") -> dict[str, Any]:
    """A gains file's content; BadInput naming ``field`` if it is unreadable or malformed."""
    data = read_json_file(path, field)
    if not isinstance(data, dict) or not isinstance(data.get("controllers", {}), dict):
        raise BadInput(field, f"{path} is not a gains file (expected an object with "
                              "'controllers')")
    return data


def gains_from_file(name: str, path: str | os.PathLike, field: str = "--gains") -> Any:
    """Gains for registered controller ``name`` from a gains file; BadInput naming ``field``
    if the file has none for it or they do not fit its gain set."""
    data = read_gains_file(path, field)
    entry = data.get("controllers", {}).get(name)
    if entry is None:
        raise BadInput(field, f"{path} has no gains for {name!r}")
    if not isinstance(entry, dict) or "gains" not in entry:
        raise BadInput(field, f"{path}: the entry for {name!r} has no 'gains'")
    try:
        return registry.get(name).gains_from_dict(entry["gains"])
    except registry.ControllerError as e:
        raise BadInput(field, f"{path}: {e}") from None


def write_gains_file(path: str | os.PathLike, entries: dict[str, dict],
                     presets: dict[str, dict[str, dict]] | None = None,
                     header: dict[str, Any] | None = None) -> None:
    """Merge ``entries`` (controller -> entry) and ``presets`` (preset -> controller ->
    entry) into the gains file at ``path`` (created if missing; other controllers' entries
    kept), written atomically."""
    path = Path(path)
    data: dict[str, Any] = read_gains_file(path, "--output") if path.exists() else {}
    data.update(header or {})
    data["controllers"] = {**data.get("controllers", {}), **entries}
    for preset, table in (presets or {}).items():
        stored = data.setdefault("presets", {}).setdefault(preset, {})
        for name, entry in table.items():        # merged: a scale keeps its calibration
            stored[name] = {**stored.get(name, {}), **entry}
    tmp = files.temp_beside(path, "")
    try:
        tmp.write_text(json.dumps(data, indent=2) + "\n", encoding="utf-8")
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
    if path.resolve() == stored_path().resolve():
        _stored.cache_clear()
