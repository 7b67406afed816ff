"""Fault campaigns: a grid of single-fault rollouts, [operation x] fault kind x side x
magnitude x onset time x conveyance load, for each controller, run on any
``concurrent.futures.Executor``.

Each case injects one fault of a fixed window length (``window_s``) starting at its onset, on
one EMA. Without operations (the lab campaign) the run is ``duration_s`` seconds of the
preset's hoisting profile; with operations (:class:`Operation`: a fault-free scenario, e.g.
the deep shaft's loaded hoisting cycle or its lowering cycle with loading) each case runs one
operation for its own duration, with its profile, events and parameter overrides, and each
operation has its own onsets (its phases: acceleration, cruise, deceleration, loading). The
load scales the run's ``skip_mass_kg`` (conveyance plus payload). A case's seed comes from
the campaign seed and the case's identity alone (:func:`twin.studies.executors.case_seed`),
so a case gives the same numbers on a process pool, on a Dask cluster, alone or in any grid.
A lab case's identity (and so its seed) is what it was before operations existed; an
operation case's identity ends with the operation's name.

The table has one row per case. Rows are appended and flushed as cases finish, so an
interrupted campaign keeps what it finished, and a rerun on the same CSV (``--resume``, the
default when the file exists) runs only the missing cases. A diverged rollout is a row with
``within_regulation`` false and the error text, not a failure of the campaign (so is a case whose
controller failed).

The CSV of a campaign without operations has the columns it always had (``LAB_COLUMNS``), so a
lab campaign's table is bitwise what it was; a table that holds operation cases has two more,
``operation`` (its name) and ``operation_id`` (a fingerprint of the operation's parameters,
profile, events and duration: rows of a changed operation are not reused). An old table is read
with both empty, which is what a lab case's are, so it resumes as before; a table that holds
both kinds is written with the operation columns.
"""

from __future__ import annotations

import csv
import dataclasses
import hashlib
import io
import json
import math
import time
from collections.abc import Callable, Iterable
from concurrent.futures import FIRST_COMPLETED, Executor, Future, wait
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from controllers import registry
from twin.errors import BadInput, SimulationFailed
from twin.files import atomic_path
from twin.gains.factory import make_controller
from twin.plant.faults import ACTUATORS, KINDS, Fault
from twin.plant.params import PRESETS, PlantParams, design_model, inert_fields
from twin.plant.profile import Event, Profile
from twin.sim.metrics import REGULATION_LIMIT, json_value
from twin.sim.runner import RunFields, check_run, covers_a_sample, run
from twin.studies.executors import case_seed

DEFAULT_CONTROLLERS = registry.tuned_names()
# per kind, in its valid range (twin.plant.faults): efficiency z_mulf [0, 1] (the paper's conditions
# 2-4 use 0.3, 0.6, 1.0), resistance z_addf in N m (the paper's 0.1), transmission loss
# [0, 1); stuck has no magnitude.
DEFAULT_MAGNITUDES: dict[str, tuple[float, ...]] = {
    "efficiency": (0.3, 0.6, 1.0),
    "resistance": (0.05, 0.1, 0.2),
    "transmission": (0.1, 0.3, 0.5),
    "stuck": (0.0,),
}
# lab profile: accelerate 0.5-1.5 s, cruise to 10.5 s, decelerate to 11.5 s; the four onsets
# put a 1.5 s window across the end of acceleration, twice in the cruise, and over braking.
DEFAULT_ONSETS = (1.0, 4.0, 7.0, 10.0)
DEFAULT_LOADS = (1.0,)
DEFAULT_WINDOW_S = 1.5
DEFAULT_DURATION_S = 12.0
DEFAULT_CSV = "campaign.csv"

# The deep-shaft campaign (``--preset deep-shaft``). Operations are the built-in fault-free
# scenarios below, each with the fault onsets (s) that put a window in one of its phases. The
# default runs one phase of each of two operations: the loaded hoisting cycle with the fault
# in its acceleration (the longest rope, the highest tensions, the bounce mode excited) and
# the loading at the bottom with the fault while the ore flows; 84 cases, 24 min on one
# worker (docs/campaign.md; a 100 s hoisting case took 21-39 s of wall time, a 25 s loading
# case 4-9 s). ``--phases all`` and ``--operations`` with deep_shaft_lower make larger grids.
DEEP_PHASES: dict[str, dict[str, float]] = {
    # trapezoid: accelerate 0.5-18.5 s, cruise to 78.3 s, decelerate to 96.3 s (100 s run)
    "deep_shaft_hoist": {"acceleration": 8.0, "cruise": 40.0, "deceleration": 80.0},
    # s-curve: accelerate 0.5-20.5 s, cruise to 78.3 s, decelerate to 98.3 s, load 101-111 s
    "deep_shaft_lower": {"acceleration": 8.0, "cruise": 40.0, "deceleration": 80.0,
                         "loading": 101.0},
    # at rest at the bottom, loaded 5-15 s (25 s run)
    "deep_shaft_load": {"loading": 5.0},
}
PHASES = ("acceleration", "cruise", "deceleration", "loading")
DEEP_DEFAULT_PHASES = {"deep_shaft_hoist": ("acceleration",), "deep_shaft_load": ("loading",)}
# 10 s windows: ~3 periods of the 0.29 Hz bounce mode, over half of an 18-20 s acceleration
# or deceleration, the whole 10 s loading (the lab's 1.5 s is 1/8 of its 12 s run).
DEEP_WINDOW_S = 10.0
# efficiency and transmission as the lab's (dimensionless); resistance z_addf scaled by the
# drives' peak torques K_t i_max (lab 5.76 N m, deep shaft 480 N m: x83): the lab's 0.1 and
# 0.2 N m are 1.7 % and 3.5 % of its peak, 8 and 16 N m are 1.7 % and 3.3 % of the deep one's
# (and 0.22 / 0.44 of the ~36 N m a deep EMA's motor holds against the screw load).
DEEP_MAGNITUDES: dict[str, tuple[float, ...]] = {
    "efficiency": (0.6, 1.0),
    "resistance": (8.0, 16.0),
    "transmission": (0.3, 0.5),
    "stuck": (0.0,),
}
HEALTH_CHECK_S = 5.0         # while no case finishes, ask the executor whether it can go on
MAX_CASES = 100_000          # a grid beyond this is a typo (100 000 12 s cases: ~2 core-weeks)

LAB_COLUMNS = ("preset", "duration_s", "window_s", "controller", "kind", "side", "magnitude",
               "onset_s", "load_factor", "skip_mass_kg", "seed", "gains_id", "rms_n", "rss_n",
               "max_abs_n", "max_ratio", "within_regulation", "wall_s", "error")
COLUMNS = (LAB_COLUMNS[0], "operation", "operation_id", *LAB_COLUMNS[1:])
METRICS = ("rms_n", "rss_n", "max_abs_n", "max_ratio", "within_regulation")
_FLOATS = ("duration_s", "window_s", "magnitude", "onset_s", "load_factor", "skip_mass_kg",
           "rms_n", "rss_n", "max_abs_n", "max_ratio", "wall_s")


@dataclass(frozen=True)
class Case:
    """One rollout of the grid: ``controller`` against one fault."""

    controller: str
    kind: str
    side: str
    magnitude: float
    onset_s: float
    load_factor: float
    operation: str = ""             # "" = the preset's hoisting profile (the lab campaign)

    @property
    def identity(self) -> str:
        """What the case's seed is derived from (floats by their exact repr); a lab case's
        is what it was before operations existed."""
        base = (f"{self.controller}|{self.kind}|{self.side}|{self.magnitude!r}|"
                f"{self.onset_s!r}|{self.load_factor!r}")
        return f"{base}|{self.operation}" if self.operation else base


@dataclass(frozen=True)
class Operation:
    """A fault-free run that the campaign injects its faults into: ``params`` (the preset
    with the scenario's overrides; ``skip_mass_kg`` is what a load factor scales), the drum
    ``profile`` (None: the parameter set's trapezoid), ``events`` (estops, loading),
    ``duration_s`` (s), ``plant``, and the fault ``onsets_s`` (s) that are meaningful for it.
    Built from a scenario file by the CLI (``twin.io.cli``)."""

    name: str
    params: PlantParams
    duration_s: float
    onsets_s: tuple[float, ...]
    profile: Profile | None = None
    events: tuple[Event, ...] = ()
    plant: str = "mujoco"

    def __post_init__(self) -> None:
        object.__setattr__(self, "onsets_s", tuple(map(float, self.onsets_s)))
        object.__setattr__(self, "duration_s", float(self.duration_s))
        object.__setattr__(self, "events", tuple(self.events))

    @property
    def fingerprint(self) -> str:
        """12 hex digits of what the run is (not its name or onsets): a table's rows of an
        operation that has since changed are not reused."""
        params = {k: v for k, v in dataclasses.asdict(self.params).items()
                  if k not in inert_fields(self.params)}
        data = {"params": params, "duration_s": self.duration_s,
                "plant": self.plant,
                "profile": None if self.profile is None else self.profile.to_dict(),
                "events": [e.to_dict() for e in self.events]}
        text = json.dumps(data, sort_keys=True, default=repr)
        return hashlib.sha256(text.encode()).hexdigest()[:12]

    def with_onsets(self, onsets_s: Iterable[float]) -> Operation:
        return dataclasses.replace(self, onsets_s=tuple(onsets_s))


@dataclass(frozen=True)
class CampaignSpec:
    """The grid and the run settings shared by every case."""

    preset: str = "lab"
    duration_s: float = DEFAULT_DURATION_S
    window_s: float = DEFAULT_WINDOW_S
    seed: int = 0
    controllers: tuple[str, ...] = DEFAULT_CONTROLLERS
    kinds: tuple[str, ...] = KINDS
    sides: tuple[str, ...] = ACTUATORS
    magnitudes: dict[str, tuple[float, ...]] = field(
        default_factory=lambda: dict(DEFAULT_MAGNITUDES))
    onsets_s: tuple[float, ...] = DEFAULT_ONSETS
    loads: tuple[float, ...] = DEFAULT_LOADS
    # with operations, each case runs one of them (its duration, its onsets; ``duration_s``
    # and ``onsets_s`` are not used)
    operations: tuple[Operation, ...] = ()

    def __post_init__(self) -> None:
        # numbers as floats, so that 1 and 1.0 name the same case (and give the same seed)
        put = object.__setattr__
        for name in ("controllers", "kinds", "sides", "operations"):
            put(self, name, tuple(getattr(self, name)))
        put(self, "onsets_s", tuple(map(float, self.onsets_s)))
        put(self, "loads", tuple(map(float, self.loads)))
        put(self, "magnitudes", {k: tuple(map(float, v)) for k, v in self.magnitudes.items()})
        put(self, "duration_s", float(self.duration_s))
        put(self, "window_s", float(self.window_s))

    def cases(self) -> list[Case]:
        """The grid in a fixed order: controller, [operation,] kind, side, magnitude, onset,
        load."""
        if self.operations:
            return [Case(c, k, s, m, t, w, op.name) for c in self.controllers
                    for op in self.operations for k in self.kinds for s in self.sides
                    for m in self.magnitudes[k] for t in op.onsets_s for w in self.loads]
        return [Case(c, k, s, m, t, w) for c in self.controllers for k in self.kinds
                for s in self.sides for m in self.magnitudes[k] for t in self.onsets_s
                for w in self.loads]

    def operation(self, name: str) -> Operation | None:
        """The operation called ``name`` (None for "", the lab campaign's run)."""
        if not name:
            return None
        return next(op for op in self.operations if op.name == name)

    def duration_of(self, case: Case) -> float:
        op = self.operation(case.operation)
        return self.duration_s if op is None else op.duration_s

    def seed_of(self, case: Case) -> int:
        return case_seed(self.seed, case.identity)

    def fault(self, case: Case) -> Fault:
        return Fault(case.side, case.kind, case.magnitude, case.onset_s,
                     case.onset_s + self.window_s)

    def validate(self) -> None:
        """Every case's fault and run is valid (``twin.sim.runner.check_run``: ranges, the
        drive's peak torque, the physics step, steps and memory of a case); a bad value names
        the flag that set it."""
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise BadInput("--seed", f"must be an integer >= 0 (got {self.seed!r})")
        if self.preset not in PRESETS:
            raise BadInput("--preset", f"must be one of {', '.join(PRESETS)} "
                                       f"(got {self.preset!r})")
        if not (math.isfinite(self.duration_s) and self.duration_s > 0):
            raise BadInput("--duration", f"must be > 0 s (got {self.duration_s!r})")
        if not (math.isfinite(self.window_s) and 0 < self.window_s <= self.duration_s):
            raise BadInput("--window", f"must be in (0, duration] s (got {self.window_s!r})")
        names = tuple(op.name for op in self.operations)
        onset_lists = [("--onsets", op.onsets_s) for op in self.operations] or \
            [("--onsets", self.onsets_s)]
        for flag, values in (("--controllers", self.controllers), ("--kinds", self.kinds),
                             ("--sides", self.sides), *onset_lists, ("--loads", self.loads),
                             *([("--operations", names)] if names else [])):
            if not values:
                raise BadInput(flag, "needs at least one value")
            if len(set(values)) != len(values):
                raise BadInput(flag, f"lists a value twice ({', '.join(map(str, values))})")
        for flag, values, allowed in (("--controllers", self.controllers, registry.names()),
                                      ("--kinds", self.kinds, KINDS),
                                      ("--sides", self.sides, ACTUATORS)):
            for v in values:
                if v not in allowed and not (flag == "--controllers" and
                                             registry.is_import_path(v)):
                    raise BadInput(flag, f"{v!r} is not one of {', '.join(allowed)}")
        for op in self.operations:
            if not op.name or "|" in op.name:
                raise BadInput("--operations", f"operation {op.name!r}: needs a name without "
                                               "'|'")
            if op.params.preset_name != self.preset:
                raise BadInput("--operations", f"operation {op.name} is on the "
                                               f"{op.params.preset_name} preset, not "
                                               f"{self.preset}")
        for op in self.operations or (None,):
            duration = self.duration_s if op is None else op.duration_s
            run_name = "" if op is None else f" of {op.name}"
            for t in (self.onsets_s if op is None else op.onsets_s):
                if not (math.isfinite(t) and 0 <= t and t + self.window_s <= duration):
                    raise BadInput("--onsets", f"onset {t:g} s: the {self.window_s:g} s window "
                                               f"must lie inside the {duration:g} s "
                                               f"run{run_name}")
                period = (PRESETS[self.preset] if op is None else op.params).control_period_s
                if not covers_a_sample(Fault("left", "stuck", 0.0, t, t + self.window_s),
                                       period, duration):
                    raise BadInput("--window", f"the {self.window_s:g} s window at onset {t:g} s"
                                               f"{run_name} holds no control sample (one "
                                               f"every {period:g} s)")
        for k in self.kinds:
            mags = self.magnitudes.get(k, ())
            if not mags:
                raise BadInput("--magnitudes", f"no magnitudes for kind {k}")
            if len(set(mags)) != len(mags):
                raise BadInput("--magnitudes", f"{k} lists a magnitude twice")
        onsets = sum(len(op.onsets_s) for op in self.operations) if self.operations else \
            len(self.onsets_s)
        n = sum(len(self.magnitudes[k]) for k in self.kinds) * len(self.controllers) * \
            len(self.sides) * onsets * len(self.loads)
        if n > MAX_CASES:
            raise BadInput("--onsets", f"the grid has {n} cases (at most {MAX_CASES}): fewer "
                                       "controllers, kinds, sides, magnitudes, onsets or loads")
        for w in self.loads:
            if not (math.isfinite(w) and w > 0):
                raise BadInput("--loads", f"load factors must be > 0 (got {w!r})")
            for op in self.operations or (None,):
                self._check_run(w, op)

    def _check_run(self, w: float, op: Operation | None) -> None:
        """The runs of load factor ``w`` (on operation ``op``) and their faults are valid."""
        where = "" if op is None else f" on {op.name}"
        try:
            p = self.params(w, op)
        except BadInput as e:
            raise BadInput("--loads", f"load x{w:g}{where}: {e}") from None
        duration = self.duration_s if op is None else op.duration_s
        for k in self.kinds:
            for m in self.magnitudes[k]:
                try:
                    Fault("left", k, m, 0.0, self.window_s).validate(duration, "fault", p)
                except BadInput as e:
                    raise BadInput("--magnitudes", f"{k} {m!r}: {e}") from None
        try:
            if op is None:
                check_run(p, None, [], duration, 0, "mujoco",
                          fields=RunFields(duration="--duration"))
            else:
                check_run(p, None, [], duration, 0, op.plant, op.profile, op.events)
        except BadInput as e:
            if e.field == "--duration":
                raise
            flag = "--loads" if op is None or w != 1.0 else "--operations"
            raise BadInput(flag, f"load x{w:g}{where}: {e}") from None

    def params(self, load_factor: float, op: Operation | None = None) -> PlantParams:
        """The preset (or the operation's parameters) with the skip mass scaled by
        ``load_factor``."""
        base = PRESETS[self.preset] if op is None else op.params
        return base.replace(skip_mass_kg=base.skip_mass_kg * load_factor) \
            if load_factor != 1.0 else base

    def describe(self) -> dict[str, Any]:
        return {"preset": self.preset, "duration_s": self.duration_s,
                "window_s": self.window_s, "seed": self.seed,
                "controllers": list(self.controllers), "kinds": list(self.kinds),
                "sides": list(self.sides),
                "magnitudes": {k: list(self.magnitudes[k]) for k in self.kinds},
                "onsets_s": list(self.onsets_s), "loads": list(self.loads),
                "cases": len(self.cases()),
                **({"operations": [{"name": op.name, "operation_id": op.fingerprint,
                                    "duration_s": op.duration_s,
                                    "onsets_s": list(op.onsets_s)}
                                   for op in self.operations]} if self.operations else {})}


# --- one case -------------------------------------------------------------------------------

def resolve_gains(spec: CampaignSpec, gains_file: str | None = None) -> dict[str, Any]:
    """Each controller's gains as ``make_controller`` finds them now (those in
    ``gains_file``, as ``run --gains`` reads it, else the stored tuned gains, else the hand
    design; None for ``none``). They travel with every task, so all cases use the same gains
    wherever they run, even if the gains file changes or differs on a worker."""
    def tuned(c: str) -> bool:
        return not registry.is_import_path(c) and registry.get(c).tuned

    def resolve(c: str, p: PlantParams) -> Any:
        return getattr(make_controller(c, p, gains_file if tuned(c) else None,
                                       field="--controllers", gains_field="--gains"), "g", None)
    if spec.operations:
        # per operation, designed for its parameters as ``run --scenario`` does (the force
        # gains scale with its conveyance: AFSMC's boundary is not the same for 13 t and 25 t)
        return {(c, op.name): resolve(c, op.params) for c in spec.controllers
                for op in spec.operations}
    return {c: resolve(c, PRESETS[spec.preset]) for c in spec.controllers}


def gains_for(gains: dict[Any, Any], case: Case) -> Any:
    """The gains of ``case`` in a :func:`resolve_gains` dict (by controller and operation, or
    by controller)."""
    key = (case.controller, case.operation)
    return gains[key] if key in gains else gains[case.controller]


def gains_id(gains: Any) -> str:
    """A short fingerprint of a gain set ("-" for none): rows of other gains are not reused."""
    if gains is None:
        return "-"
    data = registry.identity_dict(gains)     # opt-in fields at their default left out
    text = json.dumps(data, sort_keys=True, default=repr)
    return hashlib.sha256(text.encode()).hexdigest()[:12]


Task = tuple[CampaignSpec, Case, Any]


def run_case(task: Task) -> dict[str, Any]:
    """Run one case (in a worker) with the given gains and return its table row."""
    spec, case, gains = task
    op = spec.operation(case.operation)
    p = spec.params(case.load_factor, op)
    seed = spec.seed_of(case)
    row = _row_head(spec, case, seed, p.skip_mass_kg, gains_id(gains))
    t0 = time.perf_counter()
    try:
        controller = make_controller(case.controller, p) if gains is None else \
            registry.build(case.controller, design_model(p), gains)
        if op is None:
            r = run(p, controller, [spec.fault(case)], spec.duration_s, seed)
        else:
            r = run(p, controller, [spec.fault(case)], op.duration_s, seed, op.plant,
                    profile=op.profile, events=op.events)
        row.update(r.metrics())
    except (SimulationFailed, ArithmeticError) as e:
        row.update({m: math.nan for m in METRICS}, within_regulation=False,
                   error=str(e) or type(e).__name__)
    row["wall_s"] = time.perf_counter() - t0
    return row


def _row_head(spec: CampaignSpec, case: Case, seed: int, skip_mass_kg: float,
              gains: str) -> dict[str, Any]:
    op = spec.operation(case.operation)
    return {"preset": spec.preset, "operation": case.operation,
            "operation_id": "" if op is None else op.fingerprint,
            "duration_s": spec.duration_of(case), "window_s": spec.window_s,
            "controller": case.controller, "kind": case.kind, "side": case.side,
            "magnitude": case.magnitude, "onset_s": case.onset_s,
            "load_factor": case.load_factor, "skip_mass_kg": skip_mass_kg, "seed": seed,
            "gains_id": gains, "error": ""}


def row_key(row: dict[str, Any]) -> tuple:
    """What makes a row the result of one case of one campaign."""
    return (row["preset"], row["operation"], row["operation_id"], row["duration_s"],
            row["window_s"], row["controller"], row["kind"], row["side"], row["magnitude"],
            row["onset_s"], row["load_factor"], row["seed"], row["gains_id"])


def case_key(spec: CampaignSpec, case: Case, gains: str) -> tuple:
    return row_key(_row_head(spec, case, spec.seed_of(case), math.nan, gains))


# --- the table on disk ------------------------------------------------------------------------

def _cell(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return "" if math.isnan(v) else repr(v)     # repr round-trips exactly
    return str(v)


def _csv_line(row: dict[str, Any], columns: tuple[str, ...] = COLUMNS) -> str:
    buf = io.StringIO()
    csv.writer(buf, lineterminator="\n").writerow([_cell(row[c]) for c in columns])
    return buf.getvalue()


def table_columns(rows: Iterable[dict[str, Any]]) -> tuple[str, ...]:
    """The lab columns if no row is of an operation (the table as it always was), else all."""
    return COLUMNS if any(r["operation"] for r in rows) else LAB_COLUMNS


def _parse(raw: dict[str, str]) -> dict[str, Any]:
    row: dict[str, Any] = {"operation": "", "operation_id": "", **raw}
    for c in _FLOATS:
        row[c] = float(raw[c]) if raw[c] != "" else math.nan
    row["seed"] = int(raw["seed"])
    if raw["within_regulation"] not in ("true", "false"):
        raise ValueError(raw["within_regulation"])
    row["within_regulation"] = raw["within_regulation"] == "true"
    return row


def read_table(path: str | Path) -> list[dict[str, Any]]:
    """The complete rows of a campaign CSV; a row cut short by an interruption is dropped."""
    try:
        text = Path(path).read_text(encoding="utf-8")
    except UnicodeDecodeError:
        raise BadInput("--csv", f"{path} is not a campaign table (not UTF-8 text); use "
                                "another file or --no-resume") from None
    except OSError as e:
        raise BadInput("--csv", f"cannot read {str(path)!r}: {e.strerror or e}") from None
    if not text.strip():
        return []
    reader = csv.DictReader(io.StringIO(text))
    columns = tuple(reader.fieldnames or ())
    if columns not in (COLUMNS, LAB_COLUMNS):
        raise BadInput("--csv", f"{path} is not a campaign table (its columns differ); "
                                "use another file or --no-resume")
    lines = text.endswith("\n")
    raws = list(reader)
    rows = []
    for i, raw in enumerate(raws):
        if i == len(raws) - 1 and not lines:
            break                           # the last line was being written
        try:
            if None in raw or any(raw[c] is None for c in columns):
                continue
            rows.append(_parse(raw))
        except ValueError:
            continue
    return rows


def write_table(path: str | Path, rows: Iterable[dict[str, Any]],
                columns: tuple[str, ...] | None = None) -> None:
    """Replace the CSV at once (a temporary file renamed over it), with ``columns`` (default
    :func:`table_columns`)."""
    rows = list(rows)
    columns = table_columns(rows) if columns is None else columns
    with atomic_path(path) as tmp, tmp.open("w", encoding="utf-8") as f:
        f.write(",".join(columns) + "\n")
        for row in rows:
            f.write(_csv_line(row, columns))


# --- the campaign ---------------------------------------------------------------------------

Runner = Callable[[Task], dict[str, Any]]


def run_campaign(spec: CampaignSpec, executor: Executor, csv_path: str | Path | None = None,
                 resume: bool = True, runner: Runner | None = None,
                 progress: Callable[[int, int], None] | None = None,
                 note: Callable[[str], None] | None = None,
                 gains: dict[str, Any] | None = None) -> list[dict[str, Any]]:
    """Run the grid's missing cases on ``executor`` (each through ``runner``, by default
    :func:`run_case`) with each controller's ``gains`` (default :func:`resolve_gains`) and
    return one row per case, in grid order.

    With ``csv_path`` finished rows are appended as they come; with ``resume`` the rows
    already in that file are reused (not run again). At the end the file holds the grid's rows
    in grid order, followed by any rows of other grids it held."""
    spec.validate()
    runner = runner or run_case
    gains = resolve_gains(spec) if gains is None else gains
    cases = spec.cases()
    keys = [case_key(spec, c, gains_id(gains_for(gains, c))) for c in cases]
    wanted = set(keys)
    done: dict[tuple, dict[str, Any]] = {}
    others: list[dict[str, Any]] = []
    path = Path(csv_path) if csv_path is not None else None
    if path is not None and resume and path.exists():
        for row in read_table(path):
            k = row_key(row)
            if k in wanted:
                done[k] = row
            else:
                others.append(row)
        if others and note:
            note(f"{len(others)} row(s) in {path} belong to another grid, seed or gain set: "
                 "kept, not summarised")
    columns = COLUMNS if spec.operations or any(r["operation"] for r in others) \
        else LAB_COLUMNS
    if path is not None:
        write_table(path, [*done.values(), *others], columns)   # drops a half-written line
    todo = [(c, k) for c, k in zip(cases, keys, strict=True) if k not in done]
    if progress:
        progress(len(cases) - len(todo), len(cases))
    sink = path.open("a") if path is not None else None

    def keep(fut: Future) -> None:
        row = fut.result()
        done[futures[fut]] = row
        if sink is not None:
            sink.write(_csv_line(row, columns))
            sink.flush()
        if progress:
            progress(1, len(cases))

    futures = {executor.submit(runner, (spec, c, gains_for(gains, c))): k for c, k in todo}
    health = getattr(executor, "health", None)     # a Dask cluster that lost its workers
    try:
        pending = set(futures)
        while pending:
            finished, pending = wait(pending, timeout=HEALTH_CHECK_S,
                                     return_when=FIRST_COMPLETED)
            for fut in finished:
                keep(fut)
            if not finished and health is not None:
                health()
    finally:
        # interrupted (or a case failed): start nothing new, keep every case that finished
        for fut in futures:
            fut.cancel()
        for fut in futures:
            if (futures[fut] not in done and fut.done() and not fut.cancelled()
                    and fut.exception() is None):
                keep(fut)
        if sink is not None:
            sink.close()
    rows = [done[k] for k in keys]
    if path is not None:
        write_table(path, [*rows, *others], columns)
    return rows


def summarize(rows: list[dict[str, Any]]) -> dict[str, dict[str, Any]]:
    """Per controller: cases, how many stayed within the 10 % band (and the fraction), how
    many diverged, and the worst max |dF|/F_avg of the runs that did not diverge."""
    out: dict[str, dict[str, Any]] = {}
    for r in rows:
        s = out.setdefault(r["controller"], {"cases": 0, "within_band": 0, "diverged": 0,
                                             "worst_max_ratio": None})
        s["cases"] += 1
        s["within_band"] += bool(r["within_regulation"])
        if r["error"]:
            s["diverged"] += 1
        elif s["worst_max_ratio"] is None or r["max_ratio"] > s["worst_max_ratio"]:
            s["worst_max_ratio"] = r["max_ratio"]
    for s in out.values():
        s["fraction_within_band"] = s["within_band"] / s["cases"]
    return out


def summary_text(summary: dict[str, dict[str, Any]],
                 rows: list[dict[str, Any]] | None = None) -> str:
    """The summary's lines (with ``rows``, each controller's worst case and mean too)."""
    lines = [f"fraction of cases kept within the {100 * REGULATION_LIMIT:.0f} % band "
             "(max |dF|/F_avg):"]
    for name, s in summary.items():
        worst = "-" if s["worst_max_ratio"] is None else f"{100 * s['worst_max_ratio']:.2f} %"
        lines.append(f"  {name:<7} {s['within_band']:4d}/{s['cases']:<4d} "
                     f"{100 * s['fraction_within_band']:6.1f} %   worst {worst:>9}   "
                     f"diverged {s['diverged']}")
    for t in controller_table(rows or []):
        lines.append(f"  {t['controller']:<7} worst: {t['worst_case']}; mean of the max "
                     f"ratios {_pct(t['mean_max_ratio'])}")
    return "\n".join(lines)


def _json_row(row: dict[str, Any], columns: tuple[str, ...]) -> dict[str, Any]:
    return {c: json_value(row[c]) for c in columns}


def _gains_key(key: Any) -> str:
    return key if isinstance(key, str) else "@".join(key)     # (controller, operation)


def to_json(spec: CampaignSpec, gains: dict[str, Any], rows: list[dict[str, Any]],
            summary: dict[str, dict[str, Any]], wall_s: float) -> dict[str, Any]:
    """The campaign's ``--json`` document: grid, gains, summary and rows (JSON-safe)."""
    columns = table_columns(rows)
    out = {"campaign": {**spec.describe(), "gains": {
                _gains_key(c): {"gains_id": gains_id(g), "gains": registry.identity_dict(g)
                                if dataclasses.is_dataclass(g) else None}
                for c, g in gains.items()}},
           "summary": {c: {k: json_value(v) for k, v in d.items()}
                       for c, d in summary.items()},
           "rows": [_json_row(r, columns) for r in rows], "wall_s": wall_s}
    if spec.operations:
        out["controllers"] = [{**t, "mean_max_ratio": json_value(t["mean_max_ratio"]),
                               "worst_max_ratio": json_value(t["worst_max_ratio"])}
                              for t in controller_table(rows)]
    return out


# --- per controller: in band, worst case, mean ---------------------------------------------

def _badness(row: dict[str, Any]) -> float:
    """A case's max ratio for ranking: a diverged case (no ratio) is the worst of all."""
    return math.inf if row["error"] or math.isnan(row["max_ratio"]) else row["max_ratio"]


def describe_case(row: dict[str, Any]) -> str:
    """A case in words: ``efficiency 1 on the right EMA at 5 s of deep_shaft_hoist``."""
    what = "stuck" if row["kind"] == "stuck" else f"{row['kind']} {row['magnitude']:g}" + \
        (" N m" if row["kind"] == "resistance" else "")
    where = f" of {row['operation']}" if row["operation"] else ""
    load = f", load x{row['load_factor']:g}" if row["load_factor"] != 1.0 else ""
    return f"{what} on the {row['side']} EMA at {row['onset_s']:g} s{where}{load}"


def controller_table(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Per controller (in the rows' order): ``cases``, ``within_band``, ``unbounded`` (cases
    without a finite max ratio: diverged, or both ropes slack so that F_avg = 0),
    ``mean_max_ratio`` (over the finite ones; NaN if none), ``worst_max_ratio`` (inf for a
    case without a finite ratio) and ``worst_case`` (:func:`describe_case`, with the error if
    it diverged)."""
    out: dict[str, dict[str, Any]] = {}
    for r in rows:
        t = out.setdefault(r["controller"], {"controller": r["controller"], "cases": 0,
                                             "within_band": 0, "unbounded": 0,
                                             "_finite": [], "_worst": None})
        t["cases"] += 1
        t["within_band"] += bool(r["within_regulation"])
        if math.isfinite(_badness(r)):
            t["_finite"].append(r["max_ratio"])
        else:
            t["unbounded"] += 1
        if t["_worst"] is None or _badness(r) > _badness(t["_worst"]):
            t["_worst"] = r
    table = []
    for t in out.values():
        finite, worst = t.pop("_finite"), t.pop("_worst")
        t["mean_max_ratio"] = sum(finite) / len(finite) if finite else math.nan
        t["worst_max_ratio"] = _badness(worst)
        t["worst_case"] = describe_case(worst) + (f" ({worst['error']})" if worst["error"]
                                                  else "")
        table.append(t)
    return table


def _pct(v: float) -> str:
    return "-" if math.isnan(v) else "inf" if math.isinf(v) else f"{100 * v:.2f} %"


def markdown_table(rows: list[dict[str, Any]]) -> str:
    """The per-controller table (docs, README): cases in band / total, the worst case with
    what it was, the mean of the max ratios."""
    lines = ["| controller | in the 10 % band | worst max dF/F_avg | worst case | "
             "mean max dF/F_avg |", "|---|---|---|---|---|"]
    for t in controller_table(rows):
        unbounded = f" ({t['unbounded']} unbounded)" if t["unbounded"] else ""
        lines.append(f"| {t['controller']} | {t['within_band']} / {t['cases']} | "
                     f"{_pct(t['worst_max_ratio'])} | {t['worst_case']} | "
                     f"{_pct(t['mean_max_ratio'])}{unbounded} |")
    return "\n".join(lines)


def readme_summary(csv_path: str | Path) -> str:
    """The markdown table of :func:`markdown_table` for the rows in a campaign CSV (e.g.
    ``docs/campaign/deep_shaft.csv``), for the README: ``python -c "from
    twin.studies.campaign import readme_summary; print(readme_summary('FILE'))"``."""
    return markdown_table(read_table(csv_path))


def figures(rows: list[dict[str, Any]], spec: CampaignSpec, out_dir: str | Path) -> list[str]:
    """Heat maps of max |dF|/F_avg over magnitude (rows) and onset (columns; with operations,
    each operation's onsets in turn): one figure per faulty side and load, one panel per
    controller (row) and fault kind (column). Green is inside the 10 % band, yellow at its
    edge, red outside (the colour saturates at 3x the limit; the cell text gives the value in
    %); a case without a finite ratio is black ("div" diverged, "inf" both ropes slack).
    Returns the paths written."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np
    from matplotlib.colors import TwoSlopeNorm

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    by = {(r["controller"], r["kind"], r["side"], r["magnitude"], r["operation"],
           r["onset_s"], r["load_factor"]): r for r in rows}
    if spec.operations:
        columns = [(op.name, t) for op in spec.operations for t in op.onsets_s]
        labels = [f"{op.removeprefix(spec.preset.replace('-', '_') + '_')}\n{t:g}"
                  for op, t in columns]
    else:
        columns = [("", t) for t in spec.onsets_s]
        labels = [f"{t:g}" for t in spec.onsets_s]
    limit = 100 * REGULATION_LIMIT
    # saturate well past the limit, so that the band edge, not the worst case, sets the scale
    norm = TwoSlopeNorm(vmin=0.0, vcenter=limit, vmax=3 * limit)
    cmap = plt.get_cmap("RdYlGn_r").with_extremes(bad="black")
    paths = []
    nc, nk = len(spec.controllers), len(spec.kinds)
    for side in spec.sides:
        for load in spec.loads:
            fig, axes = plt.subplots(nc, nk, figsize=(3.2 * nk + 1.2, 2.4 * nc + 0.8),
                                     squeeze=False, layout="constrained")
            image = None
            for i, c in enumerate(spec.controllers):
                for j, k in enumerate(spec.kinds):
                    ax = axes[i, j]
                    mags = spec.magnitudes[k]
                    grid = 100 * np.array([[by[c, k, side, m, op, t, load]["max_ratio"]
                                            for op, t in columns] for m in mags])
                    image = ax.imshow(np.ma.masked_invalid(grid), origin="lower", cmap=cmap,
                                      norm=norm, aspect="auto")
                    for (a, b), v in np.ndenumerate(grid):
                        ax.text(b, a, "div" if math.isnan(v) else "inf" if math.isinf(v)
                                else f"{v:.1f}",
                                ha="center", va="center", fontsize=7,
                                color="white" if not math.isfinite(v) else "black")
                    ax.set_xticks(range(len(columns)), labels,
                                  fontsize=7 if spec.operations else None)
                    unit = {"resistance": " (N m)"}.get(k, "")
                    ax.set_yticks(range(len(mags)),
                                  ["-" if k == "stuck" else f"{m:g}" for m in mags])
                    if i == nc - 1:
                        ax.set_xlabel("operation, onset (s)" if spec.operations
                                      else "onset (s)")
                    if j == 0:
                        ax.set_ylabel(f"{c}\nmagnitude")
                    ax.set_title(f"{c} / {k}{unit}", fontsize=9)
            fig.colorbar(image, ax=axes, label="max |dF| / F_avg (%)", shrink=0.8,
                         extend="max")
            runs = ", ".join(f"{op.name} {op.duration_s:g} s" for op in spec.operations) \
                if spec.operations else f"{spec.duration_s:g} s runs"
            fig.suptitle(f"{spec.preset}: {side} EMA faults of {spec.window_s:g} s, load "
                         f"x{load:g}, {runs} (10 % band at the colour midpoint)",
                         fontsize=10)
            stem = f"campaign_{spec.preset}" if spec.operations else "campaign"
            paths.append(str(out / f"{stem}_{side}_load{load:g}.png"))
            with atomic_path(paths[-1]) as tmp:
                fig.savefig(tmp, dpi=110)
            plt.close(fig)
    return paths
