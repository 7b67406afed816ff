"""``hoist-twin validate``: the MuJoCo twin against the analytic ODE (``twin.plant.ode_plant``).

Every case runs with one rope segment per span, where the MJCF and the ODE describe the same
physics (SPEC Sec. 8), from the same parameter set, seed and schedules. The ODE is the
reference: a trace's NRMSE is rms(MJCF - ODE) / (max - min of the ODE trace); a scalar's is
the largest |MJCF/ODE - 1|. Each case states its tolerance (at most 5 %) and why.

Cases (CONTRACT ``validate --json``; ``reason`` and the reference values are extensions):

a. static equilibrium tensions;
b. open-loop EMA current step on the left EMA, drum at rest, rotors free (a tiny controller
   holds the measured holding currents and adds the step after 0.1 s): the tension difference;
c. drum hoisting ramp with the brakes on (``none``): both rope tensions;
d. closed loop, ``afodst`` (hand-design gains) on condition 2 without drivetrain friction
   (SPEC's dynamics): the tension difference;
e. the lowest natural frequencies, drum held and brakes on: ``twin.plant.modes`` (MJCF linearized
   with mjd_transitionFD) against the eigenvalues of the ODE's linearization;
f. (when the preset has drivetrain friction) open-loop stick-slip: a sine current peaking just
   above breakaway on the left EMA, drum at rest: the tension difference. This is the regime
   the friction closed loop lives in (currents held at breakaway between slips), compared
   trace by trace.
g. slack and snatch: an emergency stop hard enough (lab 30 m/s^2, deep shaft 5 m/s^2) that
   the load cells go slack and snatch: the stop's transient up to the first slack sample, the
   first slack interval and the first snatch peak;
h. an emergency stop at full speed (lab 0.5 m/s^2 after 50 ms, deep shaft 2.5 m/s^2 after
   0.2 s): both tensions;
i. loading: a quarter of the conveyance's mass added over 0.5 s (deep shaft 5 s), drum at
   rest: both tensions;
j. a lowering trip (the preset's trapezoid, negative distance): both tensions.
Cases b, c, d and g-j run without drivetrain friction: SPEC's EMA (eqs 7-9) has none (in c the
braked rotors carry it no load anyway). The closed loop with friction is chaotic run by run
and is checked over seeds instead (tests/test_ode.py; the results: docs/validation.md).
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from controllers import AfodstControl, AfodstGains
from controllers.base import Measurements
from controllers.none import NoControl
from twin.errors import SimulationDiverged
from twin.gains.scaling import plant_scale, scaled
from twin.plant import modes, ode_plant
from twin.plant.faults import condition_faults
from twin.plant.mujoco_plant import MujocoPlant
from twin.plant.params import PlantParams, design_model, preset
from twin.plant.profile import Estop, LoadChange, Profile
from twin.sim.rollout import Rollout
from twin.sim.runner import run

STEP_AT_S = 0.1
STEP_DURATION_S = 1.0
STEP_TENSION_RISE = 0.05        # the current step raises the left tension by ~5 % at rest
RUN_S = 12.0                    # the paper's run length
MODES_COMPARED = 8
STICK_SLIP_OVERDRIVE = 1.02     # case f: the sine's peak torque over the breakaway torque
STICK_SLIP_HZ = 1.0
STICK_SLIP_S = 2.1              # two slips each way


class CurrentStep:
    """Open-loop EMA test input: hold the currents measured at t = 0 (the rotors' holding
    currents), then add ``step_a`` on the left EMA from ``at_s``. Rotors free (no brakes)."""

    name = "current-step"
    brakes_on = False
    telemetry: dict[str, Any] = {}
    telemetry_keys: dict[str, int] = {}

    def __init__(self, step_a: float, at_s: float = STEP_AT_S):
        self.step_a, self.at_s = step_a, at_s
        self.reset()

    def reset(self) -> None:
        self.hold: np.ndarray | None = None

    def step(self, t: float, y: Measurements) -> np.ndarray:
        if self.hold is None:
            self.hold = y.current_a.copy()
        u = self.hold.copy()
        if t >= self.at_s - 1e-12:
            u[0] += self.added_a(t)
        return u

    def added_a(self, t: float) -> float:
        """The current added to the left EMA's hold from ``at_s`` on, A."""
        return self.step_a


class SineCurrent(CurrentStep):
    """Open-loop friction test input: hold the currents measured at t = 0, then add
    ``amp_a sin(2 pi hz (t - at_s))`` on the left EMA from ``at_s``. Rotors free."""

    name = "sine-current"

    def __init__(self, amp_a: float, hz: float, at_s: float = STEP_AT_S):
        self.hz = hz
        super().__init__(amp_a, at_s)

    def added_a(self, t: float) -> float:
        return self.step_a * math.sin(2 * math.pi * self.hz * (t - self.at_s))


def nrmse(x: np.ndarray, ref: np.ndarray) -> float:
    """rms(x - ref) / (max - min of ref)."""
    span = float(np.ptp(ref))
    return float(np.sqrt(np.mean((x - ref) ** 2)) / span) if span > 0 else math.inf


def _without_drivetrain_friction(p: PlantParams) -> PlantParams:
    if getattr(p, "drivetrain_friction_n_m", 0.0):
        return dataclasses.replace(p, drivetrain_friction_n_m=0.0)
    return p


def _case(name: str, quantity: str, value: float, tolerance: float, reason: str,
          **extra: Any) -> dict[str, Any]:
    return {"name": name, "quantity": quantity, "nrmse": float(value), "tolerance": tolerance,
            "passed": bool(value <= tolerance), "reason": reason, **extra}


def _both(p: PlantParams, make: Callable[[], Any], faults: list, duration: float,
          seed: int = 0) -> tuple[Rollout, Rollout]:
    return (run(p, make(), faults, duration, seed),
            run(p, make(), faults, duration, seed, plant="ode"))


def _diff(r: Rollout) -> np.ndarray:
    t = r.tension_n[: r.samples_done]
    return t[:, 0] - t[:, 1]


def case_static(p: PlantParams) -> dict[str, Any]:
    mj = MujocoPlant.from_params(p).solve_equilibrium().tension_n
    od = ode_plant.OdePlant(p).solve_equilibrium().tension_n
    err = float(np.max(np.abs(mj / od - 1)))
    return _case("a. static equilibrium tensions", "F_cn(1), F_cn(2) at t = 0, max relative "
                 "error", err, 1e-6, "the same linear static equations; only round-off and the "
                 "MJCF's 1e-9 kg placeholder bodies differ",
                 mujoco_n=mj.tolist(), ode_n=od.tolist())


def case_current_step(p: PlantParams) -> dict[str, Any]:
    p = _without_drivetrain_friction(p.replace(hoist_distance_m=0.0))
    static = ode_plant.OdePlant(p).solve_equilibrium().tension_n[0]
    step = STEP_TENSION_RISE * static * (1 + p.sin_qx) * p.transmission_m_rad / \
        p.torque_constant_n_m_a
    mj, od = _both(p, lambda: CurrentStep(step), [], STEP_DURATION_S)
    return _case("b. open-loop EMA current step (left), drum at rest", "tension difference "
                 f"F_cn(1) - F_cn(2) after a {step:.3g} A step at {STEP_AT_S:g} s, NRMSE over "
                 "the ODE trace's range", nrmse(_diff(mj), _diff(od)), 0.01,
                 "1 %: only MuJoCo's step error remains (implicitfast, omega_max dt <= 0.25: "
                 "first order in dt in the damping, a 1-step lag of the current)",
                 step_a=step, ode_range_n=float(np.ptp(_diff(od))))


def case_hoisting(p: PlantParams) -> list[dict[str, Any]]:
    # the braked rotors creep at ~1e-7 rad/s: drivetrain friction carries no load here
    p = _without_drivetrain_friction(p)
    duration = min(RUN_S, _cycle_s(p))
    mj, od = _both(p, NoControl, [], duration)
    n = mj.samples_done
    out = []
    for i, side in enumerate(("left", "right")):
        out.append(_case(f"c. hoisting ramp, brakes on: {side} tension", f"F_cn({i + 1}) over "
                         f"{duration:g} s of the hoisting profile (winding disturbance on, "
                         "seed 0), NRMSE over the ODE trace's range",
                         nrmse(mj.tension_n[:n, i], od.tension_n[:n, i]), 0.01,
                         "1 %: same schedules; MuJoCo's step error and its one-step lag of "
                         "the rope-length updates remain", ode_range_n=float(np.ptp(
                             od.tension_n[:n, i]))))
    return out


def _cycle_s(p: PlantParams) -> float:
    """End of the hoisting profile plus 0.5 s at rest."""
    v = min(p.hoist_speed_m_s, math.sqrt(p.hoist_distance_m * p.hoist_accel_m_s2))
    cruise = max(p.hoist_distance_m - v * v / p.hoist_accel_m_s2, 0.0) / v
    return p.hoist_start_s + 2 * v / p.hoist_accel_m_s2 + cruise + 0.5


def case_closed_loop(p: PlantParams, preset_name: str = "lab") -> dict[str, Any]:
    """Closed loop on condition 2 in SPEC's dynamics (no drivetrain friction), AFODST with its
    hand-design gains, compared trace by trace.

    The hand design, not the stored gains: a validation case should not change with each
    re-tune, and earlier tunings were unstable without the friction (the present ones are
    not: 2.1 % NRMSE, rms 0.0692 against 0.0709 N). With the friction the stored gains are
    compared over seeds (module doc); the friction mechanism itself open loop (case f)."""
    name, label = "afodst", "afodst (hand-design gains)"
    faults = condition_faults(2, RUN_S)
    q = _without_drivetrain_friction(p)

    def make() -> Any:
        gains = AfodstGains()
        if preset_name != "lab":             # the lab hand design, tension loop scaled
            gains = scaled("afodst", gains, plant_scale(q))
        return AfodstControl(design_model(q), gains)
    try:
        mj, od = _both(q, make, faults, RUN_S)
    except SimulationDiverged as e:
        return _case(f"d. closed loop, {label}, condition 2", "diverged", math.inf, 0.05,
                     str(e))
    return _case(f"d. closed loop, {label}, condition 2", "tension difference over 12 s, "
                 "NRMSE over the ODE trace's range", nrmse(_diff(mj), _diff(od)), 0.05,
                 "5 %: MuJoCo's step error, first order in dt (halves with each halving of "
                 "dt), fed back through the controller",
                 controller=name, mujoco_rms_n=mj.metrics()["rms_n"],
                 ode_rms_n=od.metrics()["rms_n"])


def case_modes(p: PlantParams) -> dict[str, Any]:
    f_mj = modes.natural_frequencies_hz(p)
    f_od = ode_plant.natural_frequencies_hz(p)
    k = min(MODES_COMPARED, len(f_mj), len(f_od))
    err = float(np.max(np.abs(f_mj[:k] / f_od[:k] - 1))) if len(f_mj) == len(f_od) \
        else math.inf
    return _case(f"e. lowest {k} natural frequencies, drum held, brakes on",
                 "|s|/2 pi of the oscillatory modes, max relative error", err, 0.01,
                 "1 %: same M, C, K (the dropped drum cross inertia does not enter with the "
                 "drum held); the MJCF's discrete-time eigenvalues carry implicitfast's "
                 "first-order damping error at dt/4 (~0.1 %)",
                 mujoco_hz=f_mj[:k].tolist(), ode_hz=f_od[:k].tolist())


def case_stick_slip(p: PlantParams) -> dict[str, Any]:
    """Drivetrain friction on, drum at rest: the left EMA's current swings sinusoidally to
    ``STICK_SLIP_OVERDRIVE`` times the breakaway current and back, so the rotor sticks, slips
    when the torque just exceeds F and sticks again while the torque stays near F. The result
    there hangs on how each model holds a nearly broken-away rotor: the ODE's tanh law creeps
    at v_eps atanh(torque/F); MuJoCo's friction constraint is a time-stepping Coulomb law."""
    p = p.replace(hoist_distance_m=0.0)
    amp = STICK_SLIP_OVERDRIVE * p.drivetrain_friction_n_m / p.torque_constant_n_m_a
    mj, od = _both(p, lambda: SineCurrent(amp, STICK_SLIP_HZ), [], STICK_SLIP_S)
    return _case("f. open-loop stick-slip at breakaway (left EMA), friction on",
                 f"tension difference F_cn(1) - F_cn(2) under a {amp:.3g} A, "
                 f"{STICK_SLIP_HZ:g} Hz sine current ({STICK_SLIP_OVERDRIVE:g} x breakaway), "
                 "NRMSE over the ODE trace's range", nrmse(_diff(mj), _diff(od)), 0.02,
                 "2 %: MuJoCo's step error at the slip-stick transitions and the ODE's "
                 "friction regularization (measured at the default step: lab 0.12 %, deep "
                 "shaft 1.2 %; at 0.2 ms the lab gave 0.6 %; against the MJCF at 12.5 us, lab "
                 "0.5 %, so the default step's 0.12 % is partly cancelling errors); the ODE's "
                 "former v_eps let the rotor creep on after each slip: lab 4.4 %, deep shaft "
                 "28 %",
                 amplitude_a=amp, ode_range_n=float(np.ptp(_diff(od))),
                 mujoco_rms_n=mj.metrics()["rms_n"], ode_rms_n=od.metrics()["rms_n"])


CASES = ("a", "b", "c", "d", "e", "f", "g", "h", "i", "j")


# Operations cases (g-j): the same schedules on both plants, brakes on (``none``), drivetrain
# friction off (the braked rotors carry it no load), seed 0. Per preset: the hoisting cruise
# instant of the emergency stops and the loading payload.
OPS = {"lab": {"stop_at_s": 3.0, "slack_decel": 30.0, "decel": 0.5, "delay": 0.05,
               "load_s": 0.5, "after_s": 1.0},
       "deep-shaft": {"stop_at_s": 25.0, "slack_decel": 5.0, "decel": 2.5, "delay": 0.2,
                      "load_s": 5.0, "after_s": 6.0}}


def _ops_compare(p: PlantParams, name: str, quantity: str, duration: float,
                 profile: Profile | None, events: tuple, tolerance: float,
                 reason: str) -> dict[str, Any]:
    p = _without_drivetrain_friction(p)
    mj = run(p, NoControl(), [], duration, 0, profile=profile, events=events)
    od = run(p, NoControl(), [], duration, 0, plant="ode", profile=profile, events=events)
    n = mj.samples_done
    err = max(nrmse(mj.tension_n[:n, i], od.tension_n[:n, i]) for i in range(2))
    m_mj, m_od = mj.metrics(), od.metrics()
    return _case(name, quantity, err, tolerance, reason,
                 mujoco_peak_n=m_mj["peak_tension_n"], ode_peak_n=m_od["peak_tension_n"],
                 mujoco_min_rope_n=m_mj["min_rope_tension_n"],
                 ode_min_rope_n=m_od["min_rope_tension_n"])


SNATCH_WINDOW_S = 0.3           # case g: the first snatch peak is sought this long after


def snatch_features(r: Rollout, stop_s: float) -> dict[str, float]:
    """The first slack interval of the load cells after ``stop_s`` (from the first sample at
    which either reads zero to the first at which both pull again) and the largest load-cell
    tension in the SNATCH_WINDOW_S after it; samples (ints) and N. None if no load cell
    goes slack."""
    period = r.params.control_period_s
    k_stop = int(round(stop_s / period))
    t = r.tension_n[:r.samples_done]
    low = t.min(axis=1)
    slack = np.nonzero(low[k_stop:] <= 0.0)[0]
    if not len(slack):
        return {}
    k0 = k_stop + int(slack[0])
    taut = np.nonzero(low[k0:] > 0.0)[0]
    k1 = k0 + int(taut[0]) if len(taut) else len(low)
    peak = float(t[k1:k1 + int(round(SNATCH_WINDOW_S / period))].max()) if k1 < len(low) \
        else math.nan
    return {"slack_start": k0, "slack_end": k1, "peak_n": peak}


def case_slack_snatch(p: PlantParams, preset_name: str) -> dict[str, Any]:
    """An emergency stop that slackens the load cells: the stop's transient up to the first
    slack sample (NRMSE of both tensions), the duration of that first slack interval and the
    first snatch peak after it (relative errors); the case's value is the largest of the
    three. Past the first snatch the traces are not compared: on one rope segment the deep
    shaft's skip then slaps between its two ropes, one taut at a time, a regime in which a
    snatch peak's timing, and with it any trace-by-trace measure, hangs on its last
    millisecond."""
    o = OPS[preset_name]
    q = _without_drivetrain_friction(p)
    stop = Estop(time=o["stop_at_s"], decel_m_s2=o["slack_decel"], delay_s=0.0)
    duration = o["stop_at_s"] + o["after_s"]
    mj = run(q, NoControl(), [], duration, 0, events=(stop,))
    od = run(q, NoControl(), [], duration, 0, plant="ode", events=(stop,))
    f_mj, f_od = snatch_features(mj, stop.time), snatch_features(od, stop.time)
    name = f"g. slack and snatch: emergency stop at {o['slack_decel']:g} m/s^2 hoisting"
    quantity = ("max of: F_cn(1), F_cn(2) NRMSE from 0.5 s before the stop to the first slack "
                "sample; the load cells' first slack interval and first snatch peak, "
                "relative error")
    reason = ("5 %: the same clamped law; the ODE locates each taut/slack switch inside its "
              "interval, MuJoCo acts on it at its step (first order in dt). Measured at the "
              "default step: lab 0.3 / 0.0 / 2.1 %, deep shaft 0.3 / 0.8 / 0.9 % (transient / "
              "slack interval / peak; deep shaft at a fixed 0.25 ms: 0.1 / 0.3 / 0.6 %)")
    if not f_mj or not f_od:
        return _case(name, "no load cell went slack", math.inf, 0.05, reason)
    period = q.control_period_s
    w = slice(max(0, int(round(stop.time / period)) - int(round(0.5 / period))),
              f_od["slack_start"])
    transient = max(nrmse(mj.tension_n[w, i], od.tension_n[w, i]) for i in range(2))
    dur = (f_mj["slack_end"] - f_mj["slack_start"]) / (f_od["slack_end"] - f_od["slack_start"])
    peak = f_mj["peak_n"] / f_od["peak_n"]
    err = max(transient, abs(dur - 1), abs(peak - 1))
    return _case(name, quantity, err, 0.05, reason, transient_nrmse=transient,
                 slack_interval_error=dur - 1, snatch_peak_error=peak - 1,
                 mujoco_slack_s=(f_mj["slack_end"] - f_mj["slack_start"]) * period,
                 ode_slack_s=(f_od["slack_end"] - f_od["slack_start"]) * period,
                 mujoco_peak_n=f_mj["peak_n"], ode_peak_n=f_od["peak_n"])


def case_estop(p: PlantParams, preset_name: str) -> dict[str, Any]:
    o = OPS[preset_name]
    stop = Estop(time=o["stop_at_s"], decel_m_s2=o["decel"], delay_s=o["delay"])
    return _ops_compare(
        p, f"h. emergency stop at {o['decel']:g} m/s^2 after {o['delay']:g} s, hoisting",
        "F_cn(1), F_cn(2) through the stop, NRMSE over the ODE trace's range (larger side)",
        o["stop_at_s"] + o["after_s"], None, (stop,), 0.01,
        "1 %: same schedules; MuJoCo's step error and its one-step lag of the rope-length "
        "updates remain (as case c)")


def case_load_change(p: PlantParams, preset_name: str) -> dict[str, Any]:
    o = OPS[preset_name]
    rest = Profile.from_params(p.replace(hoist_distance_m=0.0))
    mass = 0.25 * p.skip_mass_kg
    load = LoadChange(start=0.1, stop=0.1 + o["load_s"], mass_kg=mass)
    return _ops_compare(
        p, f"i. loading {mass:.4g} kg over {o['load_s']:g} s, drum at rest",
        "F_cn(1), F_cn(2), NRMSE over the ODE trace's range (larger side)",
        0.1 + o["load_s"] + o["after_s"], rest, (load,), 0.01,
        "1 %: the same mass, inertia and weight schedule; MuJoCo's step error remains")


def case_lowering(p: PlantParams) -> dict[str, Any]:
    down = dataclasses.replace(Profile.from_params(p), distance_m=(-p.hoist_distance_m,))
    duration = min(RUN_S, down.end_s() + 0.5)
    return _ops_compare(
        p, "j. lowering trip, brakes on", f"F_cn(1), F_cn(2) over {duration:g} s of a "
        f"{p.hoist_distance_m:g} m lowering trapezoid, NRMSE over the ODE trace's range",
        duration, down, (), 0.01,
        "1 %: as case c, paying rope out: the vertical segments lengthen")


def run_validation(preset_name: str = "lab", print_fn: Callable[[str], None] = print,
                   friction_case: bool = True, cases: tuple[str, ...] | None = None,
                   progress: Callable[[int, int], None] | None = None) -> dict[str, Any]:
    """All cases (or the letters in ``cases``) on ``preset_name`` with one rope segment;
    prints a table as it goes and calls ``progress(done, total)`` after each case.
    ``friction_case``: add case f (when the preset has drivetrain friction)."""
    p = preset(preset_name).replace(rope_segments=1)
    print_fn(f"MJCF vs ODE, preset {preset_name}, one rope segment per span "
             "(reference: the ODE)")
    print_fn(f"  {'case':<62} {'nrmse':>10} {'tol':>8}  result  wall")
    results: list[dict[str, Any]] = []
    steps: list[tuple[str, Callable[[], list[dict[str, Any]] | dict[str, Any]]]] = [
        ("a", lambda: case_static(p)), ("b", lambda: case_current_step(p)),
        ("c", lambda: case_hoisting(p)),
        ("d", lambda: case_closed_loop(p, preset_name=preset_name)),
        ("e", lambda: case_modes(p))]
    if friction_case and getattr(p, "drivetrain_friction_n_m", 0.0) > 0:
        steps.append(("f", lambda: case_stick_slip(p)))
    steps += [("g", lambda: case_slack_snatch(p, preset_name)),
              ("h", lambda: case_estop(p, preset_name)),
              ("i", lambda: case_load_change(p, preset_name)),
              ("j", lambda: case_lowering(p))]
    if cases is not None:
        steps = [(letter, step) for letter, step in steps if letter in cases]
    for i, (_, step) in enumerate(steps, 1):
        t0 = time.perf_counter()
        got = step()
        wall = time.perf_counter() - t0
        for c in got if isinstance(got, list) else [got]:
            results.append(c)
            print_fn(f"  {c['name']:<62} {c['nrmse']:>10.3g} {c['tolerance']:>8.3g}  "
                     f"{'pass' if c['passed'] else 'FAIL':<6}  {wall:.1f} s")
        if progress is not None:
            progress(i, len(steps))
    failed = [c["name"] for c in results if not c["passed"]]
    print_fn("all cases pass" if not failed else f"{len(failed)} case(s) fail: " +
             "; ".join(failed))
    return {"preset": preset_name, "cases": results}
