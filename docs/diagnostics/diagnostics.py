"""Diagnostics behind the findings in docs/table2.md, docs/validation.md and
docs/deep_shaft.md (measurements, not designs; stored gains throughout):
`python docs/diagnostics/diagnostics.py NAME`, NAME one of

* ``feedforward``: AFODST with its step-1 carriage-velocity feedforward as the paper has it,
  removed, or low-passed; conditions 1 and 4, seeds 0-3 (docs/table2.md);
* ``speed-integral``: AFODST's speed-loop RBF term without leak and learning 100-10 000x faster
  (integral-like action); condition 1, seeds 0-2 (an earlier finding, with the gains tuned
  at 0.2 ms before these: no help);
* ``creep``: the MuJoCo closed loop (AFODST, condition 2) with the rotor friction constraint's
  impedance raised so that a rotor below breakaway creeps 10x and 100x less; 32 seeds
  (an earlier hunt for the MJCF/ODE gap that ``timestep`` explains, previous gains: no
  effect);
* ``friction-level``: the same closed loop at 0.095 / 0.1 / 0.105 N m drivetrain friction;
  32 seeds (the same hunt: no effect);
* ``plants``: condition 2 with friction on both plants (MuJoCo, ODE), 24 seeds each, for PID,
  AFODST and AFODST without its carriage-velocity feedforward (the same hunt; the ODE
  runs take ~12 s each: ~8 min on two workers);
* ``allocation-held``: AFODST with its fault indicator's dead band disabled (so mu stays at 0.5
  and the dead EMA is also fully compensated), conditions 3 and 4, seeds 0-4 (docs/table2.md,
  Table 2). Columns: rms, max ratio;
* ``timestep``: AFODST on condition 2 with friction, the MuJoCo plant at dt 0.2 / 0.1 / 0.05 ms
  against the ODE plant, 64 seeds each, paired by seed: the ratio of the mean rms (ODE over
  MJCF) with a 95 % bootstrap interval (docs/validation.md; sets ACCURACY_OMEGA_DT in
  twin/plant/mujoco_plant.py; the ODE runs take ~12 s each: ~9 min on two workers);
* ``deep-allocation``: AFODST on the deep-shaft cycle (scenarios/deep_shaft_cycle.toml) with the
  lab's fault indicator and with the deep shaft's own (stored), under each fault-compensation
  rule (efficiency, share, full); and the lab's condition 4 under each rule, seeds 0-4
  (docs/deep_shaft.md). Columns: rms, max ratio, max mu.

Each runs its rollouts on two worker processes and prints one line per variant."""

from __future__ import annotations

import dataclasses
import sys
from concurrent.futures import ProcessPoolExecutor

import numpy as np

from controllers import AfodstControl, dsc
from twin import design_model, make_controller, simulate
from twin.gains.factory import with_indicator
from twin.plant.faults import condition_faults
from twin.plant.mujoco_plant import MujocoPlant
from twin.plant.params import PRESETS

LAB = PRESETS["lab"]
_VIRTUAL_SPEEDS = dsc.DynamicSurface.virtual_speeds
_FROM_PARAMS = MujocoPlant.from_params.__func__


def _afodst(cond: int, seed: int, gains=None, plant=LAB):
    c = AfodstControl(design_model(LAB), gains) if gains else make_controller("afodst", LAB)
    return simulate(plant, c, faults=condition_faults(cond, 12.0), duration_s=12.0, seed=seed)


def _feedforward_off(off: bool) -> None:
    """Remove (or restore) the step-1 carriage-velocity feedforward in this worker."""
    dsc.DynamicSurface.virtual_speeds = (lambda self, d_f, v, mu: _VIRTUAL_SPEEDS(
        self, d_f, 0 * v, mu)) if off else _VIRTUAL_SPEEDS


def _feedforward(args: tuple[str, int, int]) -> tuple:
    variant, cond, seed = args
    _feedforward_off(variant == "removed")               # workers are reused: always set
    if variant == "low-passed":
        kept: dict[int, np.ndarray] = {}

        def low_passed(self, d_f, v, mu):
            f = kept.setdefault(id(self), v.copy())
            f += 0.2 * (v - f)                     # ~4.5 ms first-order filter at 1 kHz
            return _VIRTUAL_SPEEDS(self, d_f, f, mu)
        dsc.DynamicSurface.virtual_speeds = low_passed
    m = _afodst(cond, seed).metrics()
    return (variant, cond), (m["rms_n"], m["max_ratio"])


def _speed_integral(args: tuple[float, float, int]) -> tuple:
    varpi2, rho2, seed = args
    g = make_controller("afodst", LAB).g
    g = dataclasses.replace(g, dsc=dataclasses.replace(g.dsc, varpi2=varpi2, rho2=rho2))
    r = _afodst(1, seed, g)
    e2 = np.abs(r.telemetry["speed_tracking_error"][2000:]).max(axis=1)
    m = r.metrics()
    return (varpi2, rho2), (m["rms_n"], m["max_ratio"], float(np.median(e2)))


def _creep(args: tuple) -> tuple:
    impedance, seed = args

    def stiffer(cls, p, opts=None):
        from twin.plant.mjcf import FREE
        plant = _FROM_PARAMS(cls, p, FREE if opts is None else opts)
        if impedance:
            for dof in plant.rotor_dof:
                plant.model.dof_solimp[dof, :2] = impedance
        return plant
    MujocoPlant.from_params = classmethod(stiffer)
    return impedance, (_afodst(2, seed).metrics()["rms_n"],)


def _friction_level(args: tuple[float, int]) -> tuple:
    friction, seed = args
    r = _afodst(2, seed, plant=LAB.replace(drivetrain_friction_n_m=friction))
    return friction, (r.metrics()["rms_n"],)


def _plants(args: tuple[str, str, int]) -> tuple:
    controller, plant, seed = args
    _feedforward_off(controller == "afodst without feedforward")
    c = make_controller(controller.split()[0], LAB)
    r = simulate(LAB, c, faults=condition_faults(2, 12.0), seed=seed, plant=plant)
    return (controller, plant), (r.metrics()["rms_n"],)


def _allocation_held(args: tuple[int, int]) -> tuple:
    cond, seed = args
    g = make_controller("afodst", LAB).g
    g = dataclasses.replace(g, observer=dataclasses.replace(g.observer, indicator_deadband=1e12))
    m = _afodst(cond, seed, g).metrics()
    return cond, (m["rms_n"], m["max_ratio"])


def _timestep(args: tuple[str, float, int]) -> tuple:
    plant, dt, seed = args
    c = make_controller("afodst", LAB)
    p = LAB if plant == "ode" else LAB.replace(timestep_s=dt)
    r = simulate(p, c, faults=condition_faults(2, 12.0), seed=seed, plant=plant)
    return (plant, dt), (r.metrics()["rms_n"],)


def paired_ratio(ref: np.ndarray, x: np.ndarray, resamples: int = 20000) -> tuple:
    """mean(ref) / mean(x) over the same seeds, and its 95 % bootstrap interval (seeds
    resampled in pairs, so the per-seed correlation of the two plants narrows it)."""
    idx = np.random.default_rng(0).integers(0, len(x), (resamples, len(x)))
    boot = ref[idx].mean(axis=1) / x[idx].mean(axis=1)
    return ref.mean() / x.mean(), *np.quantile(boot, [0.025, 0.975])


def _deep_allocation(args: tuple[str, str, int]) -> tuple:
    """(where, compensation rule, seed): "lab 4" the lab's condition 4; "deep, lab indicator"
    the deep-shaft cycle with the lab's dead band (2502 rad/s^2, as before the preset's own
    calibration); "deep" the cycle with the stored deep-shaft calibration."""
    where, rule, seed = args
    if where == "lab 4":
        g = dataclasses.replace(make_controller("afodst", LAB).g, compensation=rule)
        r = _afodst(4, seed, g)
    else:
        from twin.io.scenario import load
        sc = load("scenarios/deep_shaft_cycle.toml")
        p = sc.params()
        g = dataclasses.replace(make_controller("afodst", p).g, compensation=rule)
        if where == "deep, lab indicator":
            lab = make_controller("afodst", LAB).g
            g = with_indicator(g, lab.observer.indicator_deadband, lab.indicator_ref)
        r = simulate(p, AfodstControl(design_model(p), g), faults=sc.fault_list(),
                     duration_s=sc.duration, seed=sc.seed)
    m = r.metrics()
    return (where, rule), (m["rms_n"], m["max_ratio"],
                           float(np.nanmax(r.telemetry["allocation_mu"])))


RUNS = {
    "feedforward": (_feedforward, [(v, c, s) for v in ("paper", "removed", "low-passed")
                                   for c in (1, 4) for s in range(4)]),
    "speed-integral": (_speed_integral, [(w, r, s) for w, r in ((0.5, 0.1), (50.0, 0.0),
                                                                (500.0, 0.0), (5000.0, 0.0))
                                         for s in range(3)]),
    "creep": (_creep, [(i, s) for i in (None, (0.999, 0.9999), (0.9999, 0.99999))
                       for s in range(32)]),
    "friction-level": (_friction_level, [(f, s) for f in (0.095, 0.1, 0.105) for s in range(32)]),
    "deep-allocation": (_deep_allocation, [
        ("deep, lab indicator", "efficiency", 0),
        *[("deep", rule, 0) for rule in ("efficiency", "share", "full")],
        *[("lab 4", rule, s) for rule in ("efficiency", "share", "full") for s in range(5)]]),
    "allocation-held": (_allocation_held, [(c, s) for c in (3, 4) for s in range(5)]),
    "timestep": (_timestep, [(pl, dt, s) for pl, dt in (("ode", 0.0), ("mujoco", 2e-4),
                                                          ("mujoco", 1e-4), ("mujoco", 5e-5))
                             for s in range(64)]),
    "plants": (_plants, [(c, p, s) for c in ("pid", "afodst", "afodst without feedforward")
                         for p in ("mujoco", "ode") for s in range(24)]),
}


def main(name: str) -> None:
    fn, jobs = RUNS[name]
    results: dict = {}
    with ProcessPoolExecutor(2) as ex:          # each job sets its own patch in its worker
        for key, values in ex.map(fn, jobs):
            results.setdefault(key, []).append(values)
    for key, rows in results.items():
        v = np.array(rows)
        se = v[:, 0].std(ddof=1) / np.sqrt(len(v)) if len(v) > 1 else float("nan")
        extra = "".join(f"  col{j} mean {v[:, j].mean():.4g} max {v[:, j].max():.4g}"
                        for j in range(1, v.shape[1]))
        print(f"{name} {key}: rms mean {v[:, 0].mean():.4f} N (se {se:.4f}, n {len(v)}){extra}")
    if name == "timestep":     # paired by seed: ex.map keeps the jobs' (seed) order per key
        ref = np.array(results[("ode", 0.0)])[:, 0]
        for key, rows in results.items():
            if key[0] == "mujoco":
                x = np.array(rows)[:, 0]
                ratio, lo, hi = paired_ratio(ref, x)
                print(f"  ODE / MJCF at dt {key[1] * 1e3:g} ms: {ratio:.4f} "
                      f"(95 % {lo:.4f}-{hi:.4f}), per-seed corr {np.corrcoef(ref, x)[0, 1]:.2f}")


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "feedforward")
