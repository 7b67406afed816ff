"""Default gains: the ones the fair tuning procedure found (``hoist-twin tune``), stored in
controllers/tuned_gains.json with the command that reproduces them; the hand design when none
are stored."""

from __future__ import annotations

import json
from functools import lru_cache
from pathlib import Path
from typing import Any

from controllers.afodst import AfodstGains
from controllers.afsmc import AfsmcGains
from controllers.pid import PidGains

GAINS_FILE = Path(__file__).resolve().parent / "tuned_gains.json"
GAIN_TYPES = {"pid": PidGains, "afsmc": AfsmcGains, "afodst": AfodstGains}


@lru_cache(maxsize=1)
def _stored() -> dict[str, Any]:
    if not GAINS_FILE.exists():
        return {}
    return json.loads(GAINS_FILE.read_text()).get("controllers", {})


@lru_cache(maxsize=1)
def _stored_presets() -> dict[str, Any]:
    if not GAINS_FILE.exists():
        return {}
    return json.loads(GAINS_FILE.read_text()).get("presets", {})


def from_dict(name: str, g: dict) -> Any:
    if name == "afodst":
        return AfodstGains.from_dict(g)
    return GAIN_TYPES[name](**g)


def load_gains(name: str) -> Any | None:
    """Stored tuned gains for ``name``, or None (the controller's own defaults)."""
    entry = _stored().get(name)
    return from_dict(name, entry["gains"]) if entry else None


def gains_from_file(name: str, path: str | Path) -> Any:
    """Gains for ``name`` from a file in the tuned_gains.json format (``hoist-twin tune
    --output``). Raises KeyError if the file has none for ``name``, ValueError if malformed."""
    data = json.loads(Path(path).read_text())
    entry = data.get("controllers", {}).get(name)
    if entry is None:
        raise KeyError(name)
    try:
        return from_dict(name, entry["gains"])
    except (TypeError, KeyError) as e:
        raise ValueError(f"gains for {name!r} do not match its gain set: {e}") from None
