"""Scenario files (TOML, CONTRACT.md) and their validation. Bad input raises BadInput naming
the key; the CLI turns it into exit code 2."""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from twin.errors import BadInput
from twin.faults import KINDS, Fault, condition_faults
from twin.params import PRESETS, PlantParams, preset, resolve_overrides

CONTROLLER_NAMES = ("none", "pid", "afsmc", "afodst")
PLANT_NAMES = ("mujoco", "ode")
TOP_KEYS = {"preset", "controller", "plant", "duration", "seed", "condition",
            "plant_overrides", "faults"}
FAULT_KEYS = {"actuator", "kind", "magnitude", "start", "stop"}


@dataclass(frozen=True)
class Scenario:
    preset: str = "lab"
    controller: str = "afodst"
    plant: str = "mujoco"
    duration: float = 12.0
    seed: int = 0
    condition: int | None = None            # the paper's condition, when faults come from it
    plant_overrides: dict[str, Any] = field(default_factory=dict)
    faults: tuple[Fault, ...] = ()

    def params(self) -> PlantParams:
        return resolve_overrides(preset(self.preset), self.plant_overrides)

    def fault_list(self) -> list[Fault]:
        faults = list(self.faults)
        if self.condition is not None:
            faults += condition_faults(self.condition, self.duration)
        return faults

    def with_flags(self, **flags: Any) -> Scenario:
        """Command-line flags override the file; None means 'not given'."""
        given = {k: v for k, v in flags.items() if v is not None}
        out = replace(self, **given)
        out.validate()
        return out

    def validate(self) -> None:
        if self.preset not in PRESETS:
            raise BadInput("preset", f"unknown preset {self.preset!r} (choose from "
                                     f"{', '.join(PRESETS)})")
        if self.controller not in CONTROLLER_NAMES:
            raise BadInput("controller", f"unknown controller {self.controller!r} (choose "
                                         f"from {', '.join(CONTROLLER_NAMES)})")
        if self.plant not in PLANT_NAMES:
            raise BadInput("plant", f"unknown plant {self.plant!r} (choose from "
                                    f"{', '.join(PLANT_NAMES)})")
        if not (math.isfinite(self.duration) and self.duration > 0):
            raise BadInput("duration", f"must be a positive number of seconds "
                                       f"(got {self.duration!r})")
        if self.seed < 0:
            raise BadInput("seed", f"must be >= 0 (got {self.seed!r})")
        if self.condition is not None:
            condition_faults(self.condition)
        for i, f in enumerate(self.fault_list()):
            f.validate(self.duration, f"faults[{i}]" if i < len(self.faults) else "--condition")
        self.params()


def _typed(table: dict, key: str, kind: type | tuple, where: str) -> Any:
    value = table[key]
    ok = isinstance(value, kind) and not (isinstance(value, bool) and bool not in
                                          (kind if isinstance(kind, tuple) else (kind,)))
    if not ok:
        names = " or ".join(k.__name__ for k in (kind if isinstance(kind, tuple) else (kind,)))
        raise BadInput(f"{where}{key}", f"must be {names} (got {value!r})")
    return value


def parse(data: dict[str, Any]) -> Scenario:
    unknown = sorted(set(data) - TOP_KEYS)
    if unknown:
        raise BadInput(unknown[0], f"unknown scenario key (allowed: {', '.join(sorted(TOP_KEYS))})")
    kw: dict[str, Any] = {}
    for key, kind in (("preset", str), ("controller", str), ("plant", str),
                      ("duration", (int, float)), ("seed", int), ("condition", int)):
        if key in data:
            kw[key] = _typed(data, key, kind, "")
    if "duration" in kw:
        kw["duration"] = float(kw["duration"])
    if "plant_overrides" in data:
        kw["plant_overrides"] = dict(_typed(data, "plant_overrides", dict, ""))
    faults = []
    raw = data.get("faults", [])
    if not isinstance(raw, list):
        raise BadInput("faults", "must be an array of tables ([[faults]])")
    for i, entry in enumerate(raw):
        where = f"faults[{i}]."
        if not isinstance(entry, dict):
            raise BadInput(f"faults[{i}]", "must be a table")
        extra = sorted(set(entry) - FAULT_KEYS)
        if extra:
            raise BadInput(f"{where}{extra[0]}", f"unknown fault key (allowed: "
                                                 f"{', '.join(sorted(FAULT_KEYS))})")
        missing = sorted(FAULT_KEYS - set(entry) - {"magnitude"})
        if missing:
            raise BadInput(f"{where}{missing[0]}", "is required")
        kind = _typed(entry, "kind", str, where)
        if kind not in KINDS:
            raise BadInput(f"{where}kind", f"must be one of {', '.join(KINDS)} (got {kind!r})")
        if "magnitude" not in entry and kind != "stuck":
            raise BadInput(f"{where}magnitude", "is required")
        faults.append(Fault(
            actuator=_typed(entry, "actuator", str, where),
            kind=_typed(entry, "kind", str, where),
            magnitude=float(_typed(entry, "magnitude", (int, float), where))
            if "magnitude" in entry else 0.0,
            start=float(_typed(entry, "start", (int, float), where)),
            stop=float(_typed(entry, "stop", (int, float), where))))
    kw["faults"] = tuple(faults)
    return Scenario(**kw)


def load(path: str | Path | None) -> Scenario:
    """Read and parse a scenario file (validated later, once CLI flags are merged)."""
    if path is None:
        return Scenario()
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as e:
        raise BadInput("--scenario", f"cannot read {str(path)!r}: {e.strerror}") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise BadInput("--scenario", f"{path} is not valid TOML: {e}") from None
    return parse(data)
