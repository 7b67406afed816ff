"""Scenario files (TOML; the format is documented in ``docs/scenarios.md``) and their
validation. Bad input raises ``BadInput`` naming the key; the CLI turns it into exit code 2.
"""

from __future__ import annotations

import os
import tomllib
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from controllers import registry
from twin import shipped
from twin.api import simulate
from twin.errors import BadInput
from twin.plant.faults import FAULT_KEYS, KINDS, Fault, condition_faults
from twin.plant.params import PRESETS, PlantParams, preset, resolve_overrides
from twin.plant.profile import (
    EVENT_KINDS,
    PROFILE_KINDS,
    Estop,
    Event,
    LoadChange,
    Profile,
)
from twin.sim.runner import RunFields, check_run, covers_a_sample

TOP_KEYS = {"preset", "controller", "plant", "duration", "seed", "condition",
            "plant_overrides", "faults", "profile", "events"}
PROFILE_KEYS = {"kind", "distance_m", "speed_m_s", "accel_m_s2", "jerk_m_s3", "start_s",
                "dwell_s", "time_s", "position_m", "csv"}
EVENT_KEYS = {"estop": {"kind", "time", "decel_m_s2", "delay_s"},
              "load": {"kind", "start", "stop", "mass_kg"}}


@dataclass(frozen=True)
class Scenario:
    """A run described by data: preset, controller (a registered name or
    ``package.module:ClassName``), plant, duration (s), seed, the paper's condition (its
    faults added), parameter overrides and faults.

    >>> sc = Scenario.from_dict({"controller": "pid", "faults": [
    ...     {"actuator": "right", "kind": "stuck", "start": 1.0, "stop": 2.0}]})
    >>> sc.controller, sc.faults[0].kind
    ('pid', 'stuck')
    >>> Scenario.from_toml(sc.to_toml()) == sc
    True
    """

    preset: str = "lab"
    controller: str = "afodst"
    plant: str = "mujoco"
    duration: float = 12.0
    seed: int = 0
    condition: int | None = None            # the paper's condition, when faults come from it
    plant_overrides: dict[str, Any] = field(default_factory=dict)
    faults: tuple[Fault, ...] = ()
    profile: dict[str, Any] | None = None   # the [profile] table (defaults from the preset)
    events: tuple[Event, ...] = ()

    # ---------------------------------------------------------------- construction
    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Scenario:
        """Parse and validate a scenario from its TOML table form."""
        sc = parse(data)
        sc.validate()
        return sc

    @classmethod
    def from_toml(cls, text: str) -> Scenario:
        if not isinstance(text, str):
            raise BadInput("scenario", f"must be the text of a TOML file (got "
                                       f"{type(text).__name__})")
        try:
            data = tomllib.loads(text)
        except tomllib.TOMLDecodeError as e:
            raise BadInput("scenario", f"not valid TOML: {e}") from None
        return cls.from_dict(data)

    @classmethod
    def load(cls, path: str | Path) -> Scenario:
        """Read, parse and validate a scenario file (or a built-in scenario by name)."""
        sc = load(path, field="path")
        sc.validate()
        return sc

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {"preset": self.preset, "controller": self.controller,
                               "plant": self.plant, "duration": self.duration,
                               "seed": self.seed}
        if self.condition is not None:
            out["condition"] = self.condition
        if self.plant_overrides:
            out["plant_overrides"] = dict(self.plant_overrides)
        if self.faults:
            out["faults"] = [{"actuator": f.actuator, "kind": f.kind,
                              "magnitude": f.magnitude, "start": f.start, "stop": f.stop}
                             for f in self.faults]
        if self.profile is not None:
            out["profile"] = dict(self.profile)
        if self.events:
            out["events"] = [e.to_dict() for e in self.events]
        return out

    def to_toml(self) -> str:
        """The scenario as a TOML file's text (round-trips through :meth:`from_toml`)."""
        d = self.to_dict()
        lines = [f"{k} = {_toml_value(v)}" for k, v in d.items()
                 if k not in ("plant_overrides", "faults", "profile", "events")]
        if "plant_overrides" in d:
            lines += ["", "[plant_overrides]"]
            lines += [f"{k} = {_toml_value(v)}" for k, v in d["plant_overrides"].items()]
        if "profile" in d:
            lines += ["", "[profile]"]
            lines += [f"{k} = {_toml_value(v)}" for k, v in d["profile"].items()]
        for f in d.get("faults", []):
            lines += ["", "[[faults]]"] + [f"{k} = {_toml_value(v)}" for k, v in f.items()]
        for e in d.get("events", []):
            lines += ["", "[[events]]"] + [f"{k} = {_toml_value(v)}" for k, v in e.items()]
        return "\n".join(lines) + "\n"

    # ---------------------------------------------------------------- use
    def params(self) -> PlantParams:
        return resolve_overrides(preset(self.preset), self.plant_overrides)

    def profile_obj(self, p: PlantParams | None = None) -> Profile | None:
        """The drum profile (None: the parameter set's trapezoid), keys missing from the
        ``[profile]`` table taken from the parameter set's ``hoist_*`` fields."""
        if self.profile is None:
            return None
        return build_profile(self.profile, self.params() if p is None else p)

    def fault_list(self) -> list[Fault]:
        faults = list(self.faults)
        if self.condition is not None:
            # cut to the run as its samples see it: a window that starts after the last
            # sample (a duration off the sample grid, e.g. 2.5004 s of 1 ms samples) is left
            # out, as one that starts after the duration is
            period = self.params().control_period_s
            faults += [f for f in condition_faults(self.condition, self.duration)
                       if covers_a_sample(f, period, self.duration)]
        return faults

    def with_flags(self, **flags: Any) -> Scenario:
        """Command-line flags override the file; None means 'not given'."""
        given = {k: v for k, v in flags.items() if v is not None}
        out = replace(self, **given)
        out.validate()
        return out

    def fault_keys(self, condition_key: str = "condition") -> list[str]:
        """The key naming each fault of :meth:`fault_list` in messages."""
        return [f"faults[{i}]" for i in range(len(self.faults))] + \
            [condition_key] * (len(self.fault_list()) - len(self.faults))

    def validate(self, resources: bool = False) -> None:
        """Types, ranges and faults (BadInput naming the key); with ``resources``, also what
        the run would cost (``twin.sim.runner.check_run``: physics step, steps, memory)."""
        if not isinstance(self.preset, str) or self.preset not in PRESETS:
            raise BadInput("preset", f"unknown preset {self.preset!r} (choose from "
                                     f"{', '.join(PRESETS)})")
        if not isinstance(self.controller, str) or not (
                self.controller in registry.REGISTRY or registry.is_import_path(self.controller)):
            raise BadInput("controller", f"unknown controller {self.controller!r} (choose "
                                         f"from {', '.join(registry.names())}, or "
                                         "package.module:ClassName)")
        if self.condition is not None:
            condition_faults(self.condition)
        # a Scenario made directly (not parsed from a file) has had no type checks yet
        if not isinstance(self.plant_overrides, dict):
            raise BadInput("plant_overrides", f"must be a table of parameter values (got "
                                              f"{type(self.plant_overrides).__name__})")
        if not isinstance(self.faults, tuple | list):
            raise BadInput("faults", f"must be a list of twin.Fault (got "
                                     f"{type(self.faults).__name__})")
        if self.profile is not None:
            _parse_profile(self.profile, None)
        p = self.params()
        check_run(p, None, self.fault_list(), self.duration, self.seed, self.plant,
                  self.profile_obj(p), self.events,
                  fields=RunFields(params="plant_overrides.", duration="duration"),
                  fault_keys=self.fault_keys(), resources=resources)

    def simulate(self, gains: Any = None):
        """Run the scenario (``twin.simulate``) and return the Rollout."""
        self.validate()
        meta = {"condition": self.condition}
        p = self.params()
        return simulate(p, self.controller, faults=self.fault_list(),
                        duration_s=self.duration, seed=self.seed, plant=self.plant,
                        gains=gains, meta=meta, profile=self.profile_obj(p),
                        events=self.events)


def build_profile(table: dict[str, Any], p: PlantParams) -> Profile:
    """A Profile from a ``[profile]`` table (checked; missing keys from ``p``'s ``hoist_*``
    fields; ``csv`` read here). An s-curve without ``jerk_m_s3`` ramps its acceleration up in
    2 s (jerk = accel / 2 s), a typical winder's jerk limit; trips in a sequence rest
    ``dwell_s`` = 10 s between them unless given."""
    kind = table.get("kind", "trapezoid")
    if kind == "table":
        extra = sorted(set(table) - {"kind", "time_s", "position_m", "csv"})
        if extra:
            raise BadInput(f"profile.{extra[0]}", "does not apply to kind = \"table\" (it "
                                                  "takes time_s and position_m, or csv)")
        if "csv" in table:
            if "time_s" in table or "position_m" in table:
                raise BadInput("profile.csv", "give csv or time_s and position_m, not both")
            return Profile.from_csv(table["csv"])
        for key in ("time_s", "position_m"):
            if key not in table:
                raise BadInput(f"profile.{key}", "is required for kind = \"table\"")
        return Profile("table", time_s=tuple(table["time_s"]),
                       position_m=tuple(table["position_m"]))
    for key in ("time_s", "position_m", "csv"):
        if key in table:
            raise BadInput(f"profile.{key}", f"applies to kind = \"table\" only (kind is "
                                             f"{kind!r})")
    if kind == "trapezoid" and "jerk_m_s3" in table:
        raise BadInput("profile.jerk_m_s3", "applies to kind = \"s-curve\" only")
    dist = table.get("distance_m", p.hoist_distance_m)
    return Profile(kind, tuple(dist) if isinstance(dist, list) else (dist,),
                   table.get("speed_m_s", p.hoist_speed_m_s),
                   table.get("accel_m_s2", p.hoist_accel_m_s2),
                   table.get("jerk_m_s3", 0.5 * p.hoist_accel_m_s2),
                   table.get("start_s", p.hoist_start_s), table.get("dwell_s", 10.0))


def _parse_profile(raw: Any, base: Path | None) -> dict[str, Any]:
    if not isinstance(raw, dict):
        raise BadInput("profile", "must be a table ([profile])")
    extra = sorted(set(raw) - PROFILE_KEYS)
    if extra:
        raise BadInput(f"profile.{extra[0]}", f"unknown profile key (allowed: "
                                              f"{', '.join(sorted(PROFILE_KEYS))})")
    out = dict(raw)
    if "kind" in out:
        _typed(out, "kind", str, "profile.")
        if out["kind"] not in PROFILE_KINDS:
            raise BadInput("profile.kind", f"must be one of {', '.join(PROFILE_KINDS)} "
                                           f"(got {out['kind']!r})")
    for key in ("speed_m_s", "accel_m_s2", "jerk_m_s3", "start_s", "dwell_s"):
        if key in out:
            out[key] = float(_typed(out, key, (int, float), "profile."))
    if "distance_m" in out:
        d = out["distance_m"]
        if isinstance(d, list):
            if not d:
                raise BadInput("profile.distance_m", "needs at least one trip")
            out["distance_m"] = [_item(v, f"profile.distance_m[{i}]") for i, v in enumerate(d)]
        else:
            out["distance_m"] = float(_typed(out, "distance_m", (int, float), "profile."))
    for key in ("time_s", "position_m"):
        if key in out:
            if not isinstance(out[key], list):
                raise BadInput(f"profile.{key}", "must be an array of numbers")
            out[key] = [_item(v, f"profile.{key}[{i}]") for i, v in enumerate(out[key])]
    if "csv" in out:
        path = Path(_typed(out, "csv", str, "profile."))
        if not path.is_absolute() and base is not None:
            path = (base / path).absolute()   # what to_toml writes loads from anywhere
        out["csv"] = str(path)
    return out


def _item(v: Any, key: str) -> float:
    if isinstance(v, bool) or not isinstance(v, int | float):
        raise BadInput(key, f"must be a number (got {v!r})")
    return float(v)


def _parse_events(raw: Any) -> tuple[Event, ...]:
    if not isinstance(raw, list):
        raise BadInput("events", "must be an array of tables ([[events]])")
    out: list[Event] = []
    for i, entry in enumerate(raw):
        where = f"events[{i}]."
        if not isinstance(entry, dict):
            raise BadInput(f"events[{i}]", "must be a table")
        if "kind" not in entry:
            raise BadInput(f"{where}kind", f"is required ({' or '.join(EVENT_KINDS)})")
        kind = _typed(entry, "kind", str, where)
        if kind not in EVENT_KINDS:
            raise BadInput(f"{where}kind", f"must be one of {', '.join(EVENT_KINDS)} "
                                           f"(got {kind!r})")
        allowed = EVENT_KEYS[kind]
        extra = sorted(set(entry) - allowed)
        if extra:
            raise BadInput(f"{where}{extra[0]}", f"unknown {kind} event key (allowed: "
                                                 f"{', '.join(sorted(allowed))})")
        required = allowed - {"kind", "delay_s"}
        missing = sorted(required - set(entry))
        if missing:
            raise BadInput(f"{where}{missing[0]}", "is required")
        v = {k: float(_typed(entry, k, (int, float), where)) for k in allowed - {"kind"}
             if k in entry}
        try:
            e: Event = Estop(**v) if kind == "estop" else LoadChange(**v)
        except BadInput as err:        # name the entry, not a generic event
            raise err.renamed(f"events[{i}]" + err.field.removeprefix(kind)) from None
        out.append(e)
    return tuple(out)


def _toml_value(v: Any) -> str:
    if isinstance(v, np.generic):          # numpy scalars, which validate() accepts
        v = v.item()
    if isinstance(v, tuple | np.ndarray):
        v = list(v)
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return repr(v)
    if isinstance(v, str):
        return '"' + "".join(_toml_char(c) for c in v) + '"'
    raise TypeError(f"cannot write {v!r} to TOML")


_TOML_ESCAPES = {"\\": "\\\\", '"': '\\"', "\b": "\\b", "\t": "\\t", "\n": "\\n",
                 "\f": "\\f", "\r": "\\r"}


def _toml_char(c: str) -> str:
    """``c`` inside a TOML basic string: escaped if it must be (a control character cannot
    stand in one, so a value holding one would not read back)."""
    if c in _TOML_ESCAPES:
        return _TOML_ESCAPES[c]
    if ord(c) < 0x20 or ord(c) == 0x7F:
        return f"\\u{ord(c):04X}"
    return c


_TYPE_NAMES = {str: "a string", int: "an integer", float: "a number", bool: "true or false",
               dict: "a table", list: "an array"}


def _typed(table: dict, key: str, kind: type | tuple, where: str) -> Any:
    value = table[key]
    kinds = kind if isinstance(kind, tuple) else (kind,)
    if not isinstance(value, kinds) or (isinstance(value, bool) and bool not in kinds):
        names = " or ".join(_TYPE_NAMES.get(k, k.__name__) for k in kinds if
                            not (k is int and float in kinds))
        raise BadInput(f"{where}{key}", f"must be {names} (got {value!r})")
    return value


def parse(data: dict[str, Any], base: Path | None = None) -> Scenario:
    """A Scenario from its TOML table form (types and keys checked; ranges by validate);
    a relative ``profile.csv`` is resolved against ``base`` (the scenario file's folder)."""
    if not isinstance(data, dict):
        raise BadInput("scenario", f"must be a table (got {type(data).__name__})")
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
        values = {"actuator": _typed(entry, "actuator", str, where), "kind": kind,
                  "magnitude": float(_typed(entry, "magnitude", (int, float), where))
                  if "magnitude" in entry else 0.0,
                  "start": float(_typed(entry, "start", (int, float), where)),
                  "stop": float(_typed(entry, "stop", (int, float), where))}
        try:
            faults.append(Fault(**values))
        except BadInput as e:          # name the entry, not a generic fault
            raise e.renamed(f"faults[{i}]" + e.field.removeprefix("fault")) from None
    kw["faults"] = tuple(faults)
    if "profile" in data:
        kw["profile"] = _parse_profile(data["profile"], base)
    if "events" in data:
        kw["events"] = _parse_events(data["events"])
    return Scenario(**kw)


def builtin_scenarios() -> dict[str, Path]:
    """The scenarios shipped with the package (``scenarios/``), by name (file stem)."""
    folder = shipped.folder("scenarios")
    return {Path(str(f)).stem: Path(str(f)) for f in folder.iterdir()
            if str(f).endswith(".toml")}


def resolve_path(path: str | Path, field: str = "--scenario") -> Path:
    """A scenario file, or the name of a built-in one (``deep_shaft_cycle``). A file that
    does not exist but is named like a built-in one (``scenarios/deep_shaft_cycle.toml``
    outside the source tree) is refused with the built-in's name, not taken in its place."""
    p = Path(path)
    try:
        exists = p.exists()
    except (OSError, ValueError):         # a name too long, a NUL byte: load() says so
        exists = False
    if exists:
        return p
    builtin = builtin_scenarios()
    if p.suffix == "" and p.name == str(path):
        if str(path) in builtin:
            return builtin[str(path)]
        raise BadInput(field, f"no file {str(path)!r} and no built-in scenario of that "
                              f"name (built-in: {', '.join(sorted(builtin))})")
    if p.suffix == ".toml" and p.stem in builtin:
        raise BadInput(field, f"no file {str(path)!r}; the built-in scenario of that name is "
                              f"{p.stem!r} (give the name without folder and .toml)")
    return p


def load(path: str | Path | None, field: str = "--scenario") -> Scenario:
    """Read and parse a scenario file, or a built-in scenario by name (validated later, once
    CLI flags are merged); BadInput names ``field``."""
    if path is None:
        return Scenario()
    if not isinstance(path, str | os.PathLike):
        raise BadInput(field, f"must be a file name or a built-in scenario's name (got "
                              f"{type(path).__name__})")
    path = resolve_path(path, field)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as e:
        raise BadInput(field, f"cannot read {str(path)!r}: {e.strerror or e}") from None
    except UnicodeDecodeError:
        raise BadInput(field, f"{path} is not a UTF-8 text (TOML) file") from None
    except ValueError as e:                # embedded null byte
        raise BadInput(field, f"cannot read {str(path)!r}: {e}") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise BadInput(field, f"{path} is not valid TOML: {e}") from None
    return parse(data, path.parent)
