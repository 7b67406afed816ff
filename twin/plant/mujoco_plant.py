"""The MuJoCo plant: compiled model, name-based accessors, time step, static equilibrium, the
run-time updates (rope lengths, winding disturbance, faults) and the stepping between samples
(the controller runs in MuJoCo's control callback, routed by ``twin.sim.dispatch``).
``twin/plant`` is the only place that indexes ``qpos``.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Callable

import mujoco
import numpy as np
import scipy.linalg

from controllers.base import Measurements
from twin.errors import BadInput, SimulationDiverged
from twin.plant import dispatch, fused, kernels, rope
from twin.plant.base import Equilibrium
from twin.plant.export import viewer_xml
from twin.plant.faults import FaultSchedule
from twin.plant.mjcf import FREE, SIDES, BuildOptions, Keyframe, build_xml
from twin.plant.params import PlantParams
from twin.plant.profile import DrumSchedule, guide_law
from twin.plant.rope import check_stops, check_taut

# Default dt: omega_max dt <= 0.25 (the highest mode sampled >= 25 times per period). Set by
# the accuracy of the friction closed loop, not by the modes (0.5 keeps those within ~1 %):
# MuJoCo's step is first order in dt, and at 0.25 AFODST's condition-2 rms is within 6 % of
# the ODE's (docs/validation.md; the measurements at other steps: CHANGELOG.md).
ACCURACY_OMEGA_DT = 0.25
STABILITY_OMEGA_DT = 1.9    # semi-implicit Euler is stable for omega dt < 2; keep a 5 % margin
# MuJoCo's implicit integrators keep only the part of the damping matrix D with the sparsity of
# M (MuJoCo's documentation, Computation > Integrators: the restriction "will exclude damping in
# tendons which connect bodies that are on different branches of the kinematic tree"). An
# element joining two trees (the load-cell links, rope end to skip; the drum-end catenary
# segments, drum to sheave chain; the EMA links, rotor to carriage) is then implicit only on
# each tree's own block: the step integrates (M + h D_kept) a = f, whose error h (D - D_kept)
# does not vanish in rigid motion, so while the hoist accelerates at a each end of such an
# element carries a spurious force h c a (exactly that in a two-body model: tests/test_model.py).
# The default step bounds that error relative to M in every motion (cross_tree_damping_rate):
# h max|v^T (D - D_kept) v| / v^T M v <= ACCURACY_CROSS_DAMPING, set just above the largest a
# preset reaches (lab 0.0073, deep shaft 0.0014), so no preset is affected and a raised damping
# between trees is held near the accuracy the lab preset is validated at: lab link damping
# 1000 N s/m read 10.5 % of the tension range from the ODE at the default 0.1 ms step, 1.0 % at
# the rule's 9.5 us; 2 % at 0.02 (docs/validation.md).
ACCURACY_CROSS_DAMPING = 0.01
SENSORS_PER_SIDE = 8        # order as written by mjcf.build_xml


def _id(m: mujoco.MjModel, kind: mujoco.mjtObj, name: str) -> int:
    i = mujoco.mj_name2id(m, kind, name)
    if i < 0:
        raise KeyError(f"no {kind.name} named {name!r} in the model")
    return i


def _as_slice(ids: np.ndarray) -> slice | np.ndarray:
    """A slice when the ids are consecutive (cheaper writes), else the ids themselves."""
    if len(ids) and np.all(np.diff(ids) == 1):
        return slice(int(ids[0]), int(ids[-1]) + 1)
    return ids


def stiffness_and_mass(m: mujoco.MjModel) -> tuple[np.ndarray, np.ndarray]:
    """(K, M) of the compiled model about qpos = 0 at rest.

    K = -d(qfrc_smooth)/dq by central differences (exact here: every force is linear in q)."""
    d = mujoco.MjData(m)
    saved = m.dof_frictionloss.copy()
    limited = m.actuator_forcelimited.copy()
    m.dof_frictionloss[:] = 0.0
    m.actuator_forcelimited[:] = 0          # the ropes' tension-only clamps sit at e = 0
    try:
        with dispatch.inert(d):
            mujoco.mj_forward(m, d)
            mass = np.zeros((m.nv, m.nv))
            mujoco.mj_fullM(m, d, mass)
            k = np.zeros((m.nv, m.nv))
            h = 1e-7
            for j in range(m.nv):
                d.qpos[:] = 0.0
                d.qpos[j] = h
                mujoco.mj_forward(m, d)
                fp = d.qfrc_smooth.copy()
                d.qpos[j] = -h
                mujoco.mj_forward(m, d)
                k[:, j] = -(fp - d.qfrc_smooth) / (2 * h)
    finally:
        m.dof_frictionloss[:] = saved
        m.actuator_forcelimited[:] = limited
    return 0.5 * (k + k.T), mass


def cross_tree_damping_rate(m: mujoco.MjModel, mass: np.ndarray) -> float:
    """max |v^T E v| / v^T M v over all motions v, 1/s, for E = sum_e c_e (J_e^T J_e - its
    blocks within one kinematic tree): the damping couplings MuJoCo's implicit step drops, of
    every damped element e (a fixed tendon's damping, and the velocity term of an
    affine-bias actuator on it, times gear^2) whose tendon spans more than one tree; ``mass``
    the full mass matrix M. To first order in h the step integrates (M + h D_kept) a = f
    instead of (M + h D) a = f; h times this rate is the largest relative error of that mass
    matrix in any motion (ACCURACY_CROSS_DAMPING). For one element between two bodies it is
    h c |J_a J_b| / sqrt(m_a m_b): a light rope end pulled by a heavy drum (the deep shaft's
    catenary nodes) reads little, a load cell between a rope end and the skip reads much."""
    c = np.array(m.tendon_damping, dtype=float).reshape(m.ntendon, -1).max(axis=1)
    for a in range(m.nu):
        if m.actuator_trntype[a] == mujoco.mjtTrn.mjTRN_TENDON and \
                m.actuator_biastype[a] == mujoco.mjtBias.mjBIAS_AFFINE:
            c[m.actuator_trnid[a, 0]] -= m.actuator_biasprm[a, 2] * m.actuator_gear[a, 0] ** 2
    tree = m.dof_treeid
    other_tree = tree[:, None] != tree[None, :]
    dropped = np.zeros((m.nv, m.nv))
    for t in np.flatnonzero(c > 0):
        jac = np.zeros(m.nv)
        for w in range(m.tendon_adr[t], m.tendon_adr[t] + m.tendon_num[t]):
            if m.wrap_type[w] == mujoco.mjtWrap.mjWRAP_JOINT:     # the twin's are all fixed
                jac[m.jnt_dofadr[m.wrap_objid[w]]] += m.wrap_prm[w]
        dropped += c[t] * np.outer(jac, jac) * other_tree
    if not dropped.any():
        return 0.0
    return float(np.abs(scipy.linalg.eigh(dropped, mass, eigvals_only=True)).max())


@functools.lru_cache(maxsize=32)
def step_limits(p: PlantParams, wound_m: float | None = None) -> tuple[float, float]:
    """(omega_max rad/s, cross-tree damping rate 1/s) at the shortest vertical rope of the run,
    where segments are stiffest and the rope ends lightest: ``wound_m`` of rope wound onto the
    left compartment at most (the right one winds (1 + eps_r) as much), default the parameter
    set's hoisting distance (its trapezoid). omega_max is the undamped model's (drum and rotors
    free), from K v = w^2 M v; the rate is :func:`cross_damping_rates_s`'s. Cached per
    parameter set and wound length: a run's checks and its plant ask for the same one. With
    end stops, they are taken as engaged (an engaged stop only adds stiffness, so this bounds
    both cases)."""
    wound = p.hoist_distance_m
    if wound_m is not None:
        wound = max(wound_m, wound_m * (1.0 + p.drum_radius_mismatch))
    shortest = dataclasses.replace(p, vertical_rope_length_m=p.vertical_rope_length_m - wound)
    opts = BuildOptions(stops_engaged=True) if p.carriage_stroke_m > 0 else FREE
    m = dispatch.compile_xml(build_xml(shortest, 1e-4, opts))
    k, mass = stiffness_and_mass(m)
    w2 = scipy.linalg.eigh(k, mass, eigvals_only=True)
    return (math.sqrt(max(w2.max(), 0.0)),
            cross_damping_rates_s(p, (shortest.vertical_rope_length_m,))[0])


@functools.lru_cache(maxsize=64)
def cross_damping_rates_s(p: PlantParams, vertical_m: tuple[float, ...]) -> tuple[float, ...]:
    """:func:`cross_tree_damping_rate` of the run's model (built at the parameter set's
    length, as a run builds it: its catenary keeps its segments) with both vertical ropes at
    each length of ``vertical_m`` (the shorter one's length for both: lighter rope ends,
    conservative). One model for all the lengths: a deep-shaft run asks for its adaptive grid."""
    plant = MujocoPlant(p, 1e-4)
    m, d = plant.model, plant.data
    mass = np.zeros((m.nv, m.nv))
    rates = []
    for length in vertical_m:
        plant.set_vertical_lengths(np.array([length, length]))
        plant.forward()
        mujoco.mj_fullM(m, d, mass)
        rates.append(cross_tree_damping_rate(m, mass))
    return tuple(rates)


def highest_frequency_rad_s(p: PlantParams, wound_m: float | None = None) -> float:
    """omega_max of the undamped model at the shortest rope of the run (:func:`step_limits`)."""
    return step_limits(p, wound_m)[0]


def steps_for(w: float, ts: float, cross_rate: float = 0.0) -> int:
    """Physics steps per control period for omega_max ``w`` and cross-tree damping rate
    ``cross_rate`` (:func:`step_limits`): omega_max dt <= ACCURACY_OMEGA_DT and
    cross_rate dt <= ACCURACY_CROSS_DAMPING."""
    return max(1, math.ceil(max(w * ts / ACCURACY_OMEGA_DT,
                                cross_rate * ts / ACCURACY_CROSS_DAMPING)))


def choose_timestep(p: PlantParams, field: str = "plant_overrides.timestep_s",
                    wound_m: float | None = None) -> float:
    """The physics step: the user's (refused if unstable) or the largest T_s/n with
    omega_max dt <= ACCURACY_OMEGA_DT and the cross-tree damping bound (ACCURACY_CROSS_DAMPING)
    at the shortest rope of the run (``wound_m`` of rope wound at most; default the parameter
    set's trapezoid). MuJoCo's implicit integrators are explicit in stiffness, so the rope's
    highest segment frequency sets the limit, unless a damping that joins two kinematic trees
    does. A user's step is taken as given where it is stable: its accuracy is theirs."""
    w, cross = step_limits(p, wound_m)
    ts = p.control_period_s
    auto = ts / steps_for(w, ts, cross)
    if p.timestep_s <= 0:
        return auto
    if w * p.timestep_s >= STABILITY_OMEGA_DT:
        raise BadInput(field, f"{p.timestep_s:g} s is unstable: the highest segment mode "
                              f"({w / (2 * math.pi):.0f} Hz) needs dt < "
                              f"{STABILITY_OMEGA_DT / w:.3g} s (default {auto:.3g} s)")
    return p.timestep_s


# The full state is checked, and an error raised in the control callback re-raised, after
# every CHECK_EVERY_S of simulated time (rounded to whole samples): a failed sample runs on
# for at most that long.
CHECK_EVERY_S = 0.01


def steps_per_sample(period_s: float, dt: float, field: str = "timestep_s") -> int:
    """Physics steps per control period; refuses a period that is not a whole multiple."""
    ratio = period_s / dt
    n = int(round(ratio))
    if n < 1 or abs(ratio - n) > 1e-9 * ratio:
        raise BadInput(field, f"the control period {period_s:g} s is not a whole multiple of "
                              f"the physics step {dt:g} s")
    return n


class _Gate:
    """Runs ``on_sample`` from the dispatcher at the first physics step of each control
    period (``next_t``: half a step before the instant, so round-off in ``d.time`` cannot
    skip a sample), and goes quiet past ``k1``."""

    __slots__ = ("on_sample", "k", "k1", "period", "half_dt", "reg")

    def __init__(self, on_sample: Callable[[int], None], k0: int, k1: int, period: float,
                 dt: float):
        self.on_sample, self.k, self.k1 = on_sample, k0, k1
        self.period, self.half_dt = period, 0.5 * dt
        self.reg: dispatch.Registration | None = None

    def first_time(self) -> float:
        return self.k * self.period - self.half_dt if self.k < self.k1 else math.inf

    def __call__(self) -> None:
        k = self.k
        self.on_sample(k)
        self.k = k = k + 1
        self.reg.next_t = k * self.period - self.half_dt if k < self.k1 else math.inf


SLACK_REFINE = 4            # adaptive step: x this many steps while a rope element is slack
SLACK_HOLD_SAMPLES = 10     # ... and for this many samples after it re-tightens
ADAPTIVE_GRID = 12          # vertical lengths at which omega_max is computed for adaptive dt


def adaptive_steps(p: PlantParams, vertical_length: np.ndarray) -> list[int]:
    """Physics steps per sample when the step follows the ropes' lengths: omega_max and the
    cross-tree damping rate are computed (:func:`step_limits`) at ADAPTIVE_GRID lengths spaced
    geometrically over the run's range of the shorter rope, and each sample takes the value at
    the next shorter grid length (both only grow as a rope shortens: its segments get stiffer
    and its rope end lighter), so both bounds of :func:`steps_for` hold at every sample. A grid
    length is given to the left rope (a longer right rope keeps its extra length; a shorter one is
    then shorter still: conservative)."""
    shortest = vertical_length.min(axis=1)
    lo, hi = float(shortest.min()), float(shortest.max())
    grid = np.array([lo]) if hi - lo < 1e-9 * hi else np.geomspace(lo, hi, ADAPTIVE_GRID)
    cross = cross_damping_rates_s(p, tuple(float(g) for g in grid))
    steps = np.array([steps_for(highest_frequency_rad_s(dataclasses.replace(
        p, vertical_rope_length_m=float(g), hoist_distance_m=0.0)), p.control_period_s, r)
        for g, r in zip(grid, cross, strict=True)])
    idx = np.clip(np.searchsorted(grid, shortest, side="right") - 1, 0, len(grid) - 1)
    return steps[idx].tolist()


class MujocoPlant:
    """The compiled twin and its accessors. Build with :meth:`from_params`."""

    def __init__(self, p: PlantParams, timestep_s: float, opts: BuildOptions = FREE):
        self.p = p
        self.opts = opts
        self.xml = build_xml(p, timestep_s, opts)
        self.model = m = dispatch.compile_xml(self.xml)
        self.data = mujoco.MjData(m)
        self.dt = timestep_s
        self.period = p.control_period_s
        T = mujoco.mjtObj
        n = p.rope_segments
        self._n = n
        self.vert_stretch = np.array([_id(m, T.mjOBJ_TENDON, f"{s}_vertical_segment{k}")
                                      for s in SIDES for k in range(n)])
        self.vert_mass = np.array([_id(m, T.mjOBJ_TENDON, f"{s}_vertical_segment{k}_mass")
                                   for s in SIDES for k in range(n)])
        self.vert_weight = np.array([_id(m, T.mjOBJ_ACTUATOR, f"{s}_vertical_rope_weight")
                                     for s in SIDES])
        self.vert_force = np.array([_id(m, T.mjOBJ_ACTUATOR, f"{s}_vertical_segment{k}_force")
                                    for s in SIDES for k in range(n)])
        self.cat_drum_force = np.array([_id(m, T.mjOBJ_ACTUATOR, f"{s}_catenary_segment0_force")
                                        for s in SIDES])
        self.link_force = np.array([_id(m, T.mjOBJ_ACTUATOR, f"{s}_tension_link_force")
                                    for s in SIDES])
        # every tension-only element, contiguous (vertical, catenary, links: mjcf.build_xml)
        first = int(self.vert_force[0])
        self.rope_forces = slice(first, int(self.link_force[-1]) + 1)
        self.guide_drag = _id(m, T.mjOBJ_ACTUATOR, "skip_guide_drag")
        self.skip_body = _id(m, T.mjOBJ_BODY, "skip")
        self.skip_dof = m.jnt_dofadr[_id(m, T.mjOBJ_JOINT, "skip_slide")]   # roll: + 1
        self._skip_m0 = m.dof_M0[self.skip_dof:self.skip_dof + 2].copy()
        self.ema_link = np.array([_id(m, T.mjOBJ_TENDON, f"{s}_ema_link") for s in SIDES])
        self.sensor0 = m.sensor_adr[_id(m, T.mjOBJ_SENSOR, "left_tension_sensor_stretch")]
        self.has_rotors = not opts.rotors_held
        self.has_drum = not opts.drum_held
        if self.has_rotors:
            self.motor = np.array([_id(m, T.mjOBJ_ACTUATOR, f"{s}_ema_motor") for s in SIDES])
            self.fault_torque = np.array([_id(m, T.mjOBJ_ACTUATOR, f"{s}_resistance_fault")
                                          for s in SIDES])
            rot = [_id(m, T.mjOBJ_JOINT, f"{s}_rotor_hinge") for s in SIDES]
            self.rotor_dof = np.array([m.jnt_dofadr[j] for j in rot])
            self.rotor_qpos = np.array([m.jnt_qposadr[j] for j in rot])
            self.motor_act = np.array([m.actuator_actadr[a] for a in self.motor])
            self._motor = _as_slice(self.motor)
            self._act = self.data.act[_as_slice(self.motor_act)]    # a view: no copy
            # wrap index of the rotor coefficient in each EMA link (written first)
            self.ema_rotor_wrap = m.tendon_adr[self.ema_link]
        if self.has_drum:
            self.drum_servo = _id(m, T.mjOBJ_ACTUATOR, "drum_servo")
            self.drum_dof = m.jnt_dofadr[_id(m, T.mjOBJ_JOINT, "drum_hinge")]
            self.drum_qpos = m.jnt_qposadr[_id(m, T.mjOBJ_JOINT, "drum_hinge")]
        self.skip_qpos = m.jnt_qposadr[_id(m, T.mjOBJ_JOINT, "skip_slide")]
        self.carriage_qpos = np.array([m.jnt_qposadr[_id(m, T.mjOBJ_JOINT,
                                                         f"{s}_carriage_slide")]
                                       for s in SIDES])
        self.roll_qpos = m.jnt_qposadr[_id(m, T.mjOBJ_JOINT, "skip_roll")]
        self._ctrl = self.data.ctrl
        self.transmission = np.ones(2)           # f_af3 per side
        # [the nut offset is non-zero (after a transmission change), the tension limit, the
        # current limit, the sample whose rows open_sample wrote] (twin.plant.fused)
        self._flags = np.zeros(4)
        self.ema_springlength = np.zeros(2)
        per_side = SENSORS_PER_SIDE if self.has_rotors else SENSORS_PER_SIDE - 2
        self._sd = self.data.sensordata[self.sensor0:self.sensor0 + 2 * per_side]
        self._sd = self._sd.reshape(2, per_side)
        # measurements = W @ sensors: rows tension, angle, speed, position, velocity, force
        # (Measurements field order), the current is copied from the actuator state
        self._buf = np.zeros((7, 2))
        self.meas = Measurements.view(self._buf)
        self._q_ids = (int(self.skip_qpos), int(self.roll_qpos),
                       int(self.drum_qpos) if self.has_drum else -1)
        # the measurement's gains (kernels.measure): link, then EMA, stiffness and damping
        self._kc = np.array([p.link_stiffness_n_m, p.link_damping_n_s_m, p.ema_stiffness_n_m,
                             p.ema_damping_n_s_m])
        self._open: tuple | None = None          # bind_records: the kernels' arguments
        self._close: tuple | None = None
        self._vert = (_as_slice(self.vert_stretch), _as_slice(self.vert_mass))
        self._weight_bias = m.actuator_biasprm[_as_slice(self.vert_weight), 0]   # a view
        self._vert_bias = m.actuator_biasprm[_as_slice(self.vert_force), :3]     # a view
        self._bias0 = m.actuator_biasprm[:, 0]                                  # a view
        self._cat_drum = tuple(int(i) for i in self.cat_drum_force)
        self._cat_k = np.array([rope.stiffness(p, rope.segment_length(p, "catenary"), i)
                                for i in range(2)])
        self._rope_bias = m.actuator_biasprm[self.rope_forces, :3]              # views
        self._rope_len = self.data.actuator_length[self.rope_forces]
        self._rope_vel = self.data.actuator_velocity[self.rope_forces]
        self._rope_force = self.data.actuator_force[self.rope_forces]
        self.last_min_force = math.inf
        self._link_kc = (p.link_stiffness_n_m, p.link_damping_n_s_m)
        self._qvel = self.data.qvel
        self._qacc = self.data.qacc
        self._badqacc = self.data.warning[mujoco.mjtWarning.mjWARN_BADQACC]  # check_state
        self._steps: list[int] | None = None      # per-sample physics steps (adaptive dt)
        self._slack_hold = 0                      # samples of refined step still to run

    @classmethod
    def from_params(cls, p: PlantParams, opts: BuildOptions = FREE,
                    wound_m: float | None = None) -> MujocoPlant:
        """The plant with its step chosen for the shortest rope of the run (``wound_m`` of
        rope wound at most; default the parameter set's trapezoid)."""
        return cls(p, choose_timestep(p, wound_m=wound_m), opts)

    @property
    def ncoord(self) -> int:
        return self.model.nq

    @property
    def steps_per_sample(self) -> int:
        """Physics steps per control period (BadInput if the period is not a multiple)."""
        return steps_per_sample(self.period, self.dt)

    @property
    def measurement_rows(self) -> np.ndarray:
        return self._buf

    @property
    def _ema_offset(self) -> bool:
        """The nut offset is non-zero (after a transmission change)."""
        return bool(self._flags[0] != 0.0)

    @_ema_offset.setter
    def _ema_offset(self, on: bool) -> None:
        self._flags[0] = 1.0 if on else 0.0

    # ---------------------------------------------------------------- equilibrium
    def forward(self) -> None:
        """mj_forward of the plant's data, reaching no control callback."""
        with dispatch.inert(self.data):
            mujoco.mj_forward(self.model, self.data)

    def solve_equilibrium(self) -> Equilibrium:
        """Static equilibrium at t = 0 (drum and rotors held at zero), solved as the linear
        system K q = f_gravity on the free coordinates; not settled by simulation. Sets the
        drum servo's holding torque and returns the rotor holding currents."""
        m, d = self.model, self.data
        held = []
        if self.has_drum:
            held.append(self.drum_dof)
        if self.has_rotors:
            held += list(self.rotor_dof)
        free = np.setdiff1d(np.arange(m.nv), held)
        saved = m.dof_frictionloss.copy()
        m.dof_frictionloss[:] = 0.0
        limited = m.actuator_forcelimited.copy()
        m.actuator_forcelimited[:] = 0           # solved as linear, checked taut below
        try:
            k, _ = stiffness_and_mass(m)
            d.qpos[:] = 0.0
            d.qvel[:] = 0.0
            d.act[:] = 0.0
            d.ctrl[:] = 0.0
            for i in range(2):     # the second pass only polishes round-off
                self.forward()
                f = d.qfrc_smooth[free].copy()
                d.qpos[free] += np.linalg.solve(k[np.ix_(free, free)], f)
                if i == 0:         # K has the stops free: beyond them, the polish is not one
                    carriages = d.qpos[self.carriage_qpos].copy()
            self.forward()
            resid = d.qfrc_smooth.copy()
            forces = d.actuator_force[self.rope_forces].copy()
        finally:
            m.dof_frictionloss[:] = saved
            m.actuator_forcelimited[:] = limited
        check_stops(self.p, carriages)
        check_taut(self.p, forces)
        drum_torque = 0.0
        if self.has_drum:
            drum_torque = -resid[self.drum_dof]
            m.actuator_biasprm[self.drum_servo, 0] = drum_torque
        current = np.zeros(2)
        if self.has_rotors:
            current = -resid[self.rotor_dof] / self.p.torque_constant_n_m_a
        self.forward()
        return Equilibrium(d.qpos.copy(), current, drum_torque, self.tension().copy())

    def reset(self, eq: Equilibrium, hold_current: bool) -> None:
        """Put the data at the equilibrium; rotors held by current (or by brakes)."""
        d = self.data
        mujoco.mj_resetData(self.model, d)
        d.qpos[:] = eq.qpos
        if self.has_rotors and hold_current:
            d.act[self.motor_act] = eq.current_a
            d.ctrl[self.motor] = eq.current_a
        self.forward()

    def standalone_xml(self, eq: Equilibrium, display_ropes: bool = True) -> str:
        """MJCF of the compiled plant whose default state (``qpos0``, zero controls; also
        keyframe ``static``) is the static equilibrium ``eq``, rotors held by their holding
        current as a motor bias and the drum by its servo: it opens at rest in MuJoCo's
        viewer and steps in plain MuJoCo (``twin.plant.export``). ``display_ropes``: the
        ropes drawn as force-free spatial tendons (not in the twin's run-time model)."""
        key = Keyframe("static", tuple(eq.qpos), tuple(np.zeros(self.model.na)),
                       tuple(np.zeros(self.model.nu)), eq.drum_torque_n_m)
        return viewer_xml(build_xml(self.p, self.dt, self.opts, key), self.p, eq.qpos,
                          eq.current_a if self.has_rotors else None, display_ropes)

    # ---------------------------------------------------------------- accessors
    def tension(self) -> np.ndarray:
        """Rope tensions at the links (load cells), N: max(0, k_cn stretch + c_cn rate), the
        force of the link's tension-only element."""
        sd, (k, c) = self._sd, self._link_kc
        return np.maximum(k * sd[:, 0] + c * sd[:, 1], 0.0)

    def measure(self) -> Measurements:
        """Fill the (reused) measurement record from the sensors; see controllers.base.
        F_cn = max(0, k_cn stretch + c_cn rate) (the load cell: the link element's force);
        F_ema = k_ema (stretch - offset) + c rate; in scalar form (``kernels.measure``)."""
        kernels.measure(self._sd, self._kc, self._ema_offset, self.ema_springlength,
                        self._act, self._buf)
        return self.meas

    def bind_records(self, raw: np.ndarray, min_force: np.ndarray, u: np.ndarray,
                     q: np.ndarray, frames: np.ndarray, frame_every: int, limit: float,
                     telemetry: np.ndarray) -> None:
        """The run's record arrays, which :meth:`open_sample` and :meth:`close_sample` fill
        (see ``twin.plant.base.Plant``)."""
        if not self.has_rotors:
            raise ValueError("a sampled run needs the rotors free (BuildOptions)")
        self._open = (self._sd, self._kc, self._buf, self._act, self._rope_force, limit, raw,
                      min_force)
        self._close = (self._ctrl, self.motor.astype(np.int64), self.data.qpos,
                       np.array(self._q_ids, dtype=np.int64), u, q, frames, frame_every,
                       telemetry)

    def fuse(self, controller: object, current_limit: float,
             telemetry: np.ndarray) -> tuple | None:
        """The whole sample as one compiled call (``twin.plant.fused``) for a built-in
        controller's compiled form (``controller.fused_kind()``), after :meth:`bind_records`:
        ``(fn, P, D)``, ``fn(k, P, D) -> (status, smallest element force)``; None where it
        does not apply (another controller, or numba missing)."""
        kind = getattr(controller, "fused_kind", lambda: None)()
        if not fused.COMPILED or kind not in fused.KINDS or self._open is None or \
                len(telemetry) != self._close[-1].shape[1]:
            return None
        sd, kc, buf, act, rope_force, limit, raw, min_force = self._open
        ctrl, servo, drum, moving, bias, armature, tables = self._rows
        _, motor, qpos, q_ids, u, q, frames, every, block = self._close
        self._flags[fused.FLAG_LIMIT] = limit
        self._flags[fused.FLAG_CURRENT_LIMIT] = current_limit
        F = fused
        arrays = {F.SD: sd, F.KC: kc, F.FLAGS: self._flags, F.SPRING: self.ema_springlength,
                  F.ACT: act, F.BUF: buf, F.ROPE: rope_force, F.RAW: raw, F.MINF: min_force,
                  F.CTRL: ctrl, F.DRUM: drum, F.MOVING: moving, F.BIAS: bias, F.ARM: armature,
                  F.BE: tables.bias_entries, F.BT: tables.bias_table,
                  F.AE: tables.armature_entries, F.AT: tables.armature_table, F.MOTOR: motor,
                  F.QPOS: qpos, F.QIDS: q_ids, F.U: u, F.Q: q, F.FRAMES: frames,
                  F.TEL: telemetry, F.BLOCK: block, F.STATE: controller.state,
                  F.CONST: controller.constants, F.OUT: controller.output}
        sizes = {F.D_N: len(raw), F.D_NROPE: len(rope_force), F.D_NU: len(ctrl),
                 F.D_NBCOL: bias.shape[1], F.D_NTEN: len(armature),
                 F.D_M: len(tables.bias_entries), F.D_A: len(tables.armature_entries),
                 F.D_NQ: len(qpos), F.D_NF: len(frames), F.D_W: block.shape[1],
                 F.D_EVERY: every, F.D_SERVO: servo, F.D_NS: len(controller.state),
                 F.D_NC: len(controller.constants), F.D_KIND: F.KINDS[kind]}
        self._table = fused.Table(arrays, sizes)
        return self._table.runner()

    def open_sample(self, k: int) -> bool:
        """Measure into :attr:`meas` and record sample ``k``'s measurement row and smallest
        element force (kept as ``last_min_force``); False if a tension exceeds the limit.
        Also writes the part of :meth:`apply` that changes at every sample (the drum's
        reference, the moving ropes' values; in the same compiled call: the measurement has
        been read, and the model values act from the sample's first step on)."""
        sd, kc, buf, act, rope_force, limit, raw, min_force = self._open
        ctrl, servo, drum, moving, bias, armature, tables = self._rows
        ok, self.last_min_force = kernels.open_sample(
            k, sd, kc, self._ema_offset, self.ema_springlength, act, buf, rope_force, limit,
            raw, min_force, ctrl, servo, drum, moving, bias, armature, *tables)
        self._flags[fused.FLAG_APPLIED] = k
        return ok

    def close_sample(self, k: int, a: float, b: float, ca: float, cb: float,
                     telemetry: np.ndarray) -> None:
        """Currents ``ca``, ``cb`` to the motors; record the commands ``a``, ``b``, the
        positions and the ``telemetry`` row of sample ``k``."""
        ctrl, motor, qpos, q_ids, u, q, frames, every, tel = self._close
        kernels.close_sample(k, a, b, ca, cb, ctrl, motor, qpos, q_ids, u, q, frames, every,
                             telemetry, tel)

    def sense(self) -> Measurements:
        """:meth:`measure` between periods: the position and velocity stages and their
        sensors are recomputed first (not the control callback, which a full forward would
        call), exactly what the next step's forward will compute."""
        m, d = self.model, self.data
        mujoco.mj_fwdPosition(m, d)
        mujoco.mj_sensorPos(m, d)
        mujoco.mj_fwdVelocity(m, d)
        mujoco.mj_sensorVel(m, d)
        return self.measure()

    def positions(self) -> tuple[float, float, float]:
        q, (i0, i1, i2) = self.data.qpos.tolist(), self._q_ids    # one numpy call, not three
        return (q[i0], q[i1], q[i2] if i2 >= 0 else 0.0)

    def coordinates(self) -> np.ndarray:
        return self.data.qpos

    def describe(self) -> dict:
        out = {"plant": "mujoco", "timestep_s": self.dt}
        if self._steps is not None:
            out["timestep_max_s"] = self.period / min(self._steps)
        return out

    def segment_forces(self) -> np.ndarray:
        """Forces of every tension-only element (rope segments: vertical, catenary; then the
        links) at the present state, N: the clamped affine law of each element from the
        actuator lengths and velocities (current after the position and velocity stages,
        so also inside the control callback, before MuJoCo computes ``actuator_force``)."""
        b, ln, vel = self._rope_bias, self._rope_len, self._rope_vel
        return np.maximum(b[:, 0] + b[:, 1] * ln + b[:, 2] * vel, 0.0)

    def min_segment_force(self) -> float:
        """The smallest element force, N (0 = something is slack), as MuJoCo applied it over
        the last physics step (``actuator_force``: one step before the sample instant; the
        smallest of a view's values, where evaluating the law at the instant cost ~8 us per
        sample; Python's ``min`` of the list, ~0.7 us, where numpy's reduction takes ~2.4);
        kept as ``last_min_force`` for the adaptive step's slack test."""
        self.last_min_force = f = min(self._rope_force.tolist())
        return f

    def skip_position(self) -> float:
        return float(self.data.qpos[self.skip_qpos])

    def skip_roll(self) -> float:
        return float(self.data.qpos[self.roll_qpos])

    def drum_angle(self) -> float:
        return float(self.data.qpos[self.drum_qpos]) if self.has_drum else 0.0

    def motor_torque(self) -> np.ndarray:
        """Electromagnetic torque produced at the rotor, N m (after efficiency faults)."""
        m, d = self.model, self.data
        return (m.actuator_gainprm[self.motor, 0] * d.act[self.motor_act] *
                m.actuator_gear[self.motor, 0])

    # ---------------------------------------------------------------- run-time updates
    def vertical_length_table(self, l_v: np.ndarray) -> np.ndarray:
        """Per-sample model values for vertical rope lengths ``l_v`` (n, 2): rows of
        [force-element bias [-k o, -k, -c] per segment (3 x 2N, segment-major), stretch
        armature (2N), mass armature (2N), weight (2)]."""
        p, n = self.p, self._n
        l_each = rope.segment_length(p, "vertical", l_v)           # (n, 2)
        l_seg = np.repeat(l_each, n, axis=1)
        side = np.repeat(np.array([0, 1]), n)
        offset = np.repeat([rope.vertical_offset(p, 0), rope.vertical_offset(p, 1)], n)
        k = rope.stiffness(p, l_seg, side)
        bias = np.stack([-k * offset, -k, -rope.damping(p, l_seg, side)], axis=2)
        return np.hstack([bias.reshape(len(l_v), -1), rope.stretch_mass(p, l_seg, side),
                          rope.mean_mass(p, l_seg, side),
                          rope.weight(p, l_each, np.array([0, 1]))])

    def set_vertical_row(self, row: np.ndarray) -> None:
        """Apply one row of :meth:`vertical_length_table` (quasi-static length change; the
        d(M)/dt terms of the varying rope mass are neglected)."""
        m, n2 = self.model, 2 * self._n
        stretch, mass = self._vert
        self._vert_bias[:] = row[:3 * n2].reshape(n2, 3)
        m.tendon_armature[stretch] = row[3 * n2:4 * n2]
        m.tendon_armature[mass] = row[4 * n2:5 * n2]
        self._weight_bias[:] = row[5 * n2:]

    def moving_tables(self, l_v: np.ndarray, delta: np.ndarray) -> kernels.MovingRows:
        """What :meth:`set_vertical_row` and :meth:`set_winding_row` write for vertical
        lengths ``l_v`` and wound extra rope ``delta`` (n, 2), as one table per model array
        with the entries it writes (``kernels.apply_rows`` copies row k at a moving
        sample): actuator bias entries (row, column) [-k o, -k, -c] of each vertical segment,
        the drum-end catenary segments' -k o, the weights; tendon armatures of the segments'
        stretch and mass."""
        n2 = 2 * self._n
        vt = self.vertical_length_table(l_v)
        rows = [(int(self.vert_force[j]), c) for j in range(n2) for c in range(3)]
        rows += [(int(i), 0) for i in self.cat_drum_force]
        rows += [(int(i), 0) for i in self.vert_weight]
        bias_table = np.hstack([vt[:, :3 * n2], self.winding_table(delta), vt[:, 5 * n2:]])
        tendons = np.concatenate([self.vert_stretch, self.vert_mass]).astype(np.int64)
        return kernels.MovingRows(np.array(rows, dtype=np.int64), np.ascontiguousarray(bias_table),
                                  tendons, np.ascontiguousarray(vt[:, 3 * n2:5 * n2]))

    def set_vertical_lengths(self, l_v: np.ndarray) -> None:
        """Vertical rope lengths (2,), m: segment stiffness, damping, mass and weight follow."""
        self.set_vertical_row(self.vertical_length_table(np.asarray(l_v)[None, :])[0])

    def winding_table(self, delta: np.ndarray) -> np.ndarray:
        """Per-sample force-element constants (n, 2) of the drum-end catenary segments for
        extra rope ``delta`` (n, 2), m, wound onto each groove (layers, crossovers,
        irregularity): offset o = -delta, bias -k o = k delta."""
        return delta * self._cat_k

    def set_winding_row(self, row: np.ndarray) -> None:
        """Apply one row of :meth:`winding_table`."""
        (left, right), bias = self._cat_drum, self._bias0
        bias[left] = row[0]
        bias[right] = row[1]

    def set_winding_offsets(self, delta: np.ndarray) -> None:
        """Extra rope length wound onto each drum groove (2,), m."""
        self.set_winding_row(self.winding_table(np.asarray(delta)[None, :])[0])

    def drum_control(self, theta: np.ndarray, omega: np.ndarray) -> np.ndarray:
        """Drum servo control for angle and speed references: theta + (kv/kp) omega."""
        kp = self.model.actuator_gainprm[self.drum_servo, 0]
        kv = -self.model.actuator_biasprm[self.drum_servo, 2]
        return theta + kv / kp * omega

    def set_drum_reference(self, theta: float, omega: float) -> None:
        self.data.ctrl[self.drum_servo] = self.drum_control(theta, omega)

    def set_currents(self, i_cmd: np.ndarray) -> None:
        self._ctrl[self._motor] = i_cmd

    def set_efficiency(self, factor: np.ndarray) -> None:
        """Torque produced per unit q-axis current, 1 - z_mulf (f_af2 = -z_mulf i_q)."""
        self.model.actuator_gainprm[self.motor, 0] = factor

    def set_resistance(self, torque: np.ndarray) -> None:
        """Movement-resistance fault torque f_af1 (2,), N m, opposing positive rotation."""
        self.data.ctrl[self.fault_torque] = -torque

    def set_payload(self, added_kg: float) -> None:
        """Payload added to the conveyance, kg: its mass and (in proportion) inertia. The
        skip is a "simple" body for MuJoCo, whose mass-matrix diagonal comes from
        ``dof_M0`` (set at compile time, not from ``body_mass``): both are written."""
        p, m = self.p, self.model
        mass = p.skip_mass_kg + added_kg
        m.body_mass[self.skip_body] = mass
        m.body_inertia[self.skip_body] = p.skip_inertia_kg_m2 * mass / p.skip_mass_kg
        m.dof_M0[self.skip_dof] = self._skip_m0[0] + added_kg
        m.dof_M0[self.skip_dof + 1] = self._skip_m0[1] + \
            p.skip_inertia_kg_m2 * added_kg / p.skip_mass_kg

    def set_guide_force(self, force_n: float) -> None:
        """Guide and aerodynamic drag on the conveyance, N (up positive)."""
        self._ctrl[self.guide_drag] = force_n

    def set_brakes(self, on: np.ndarray) -> None:
        self.model.dof_damping[self.rotor_dof] = (self.p.motor_damping_n_m_s_rad +
                                                  on * self.p.brake_damping_n_m_s_rad)

    # ---------------------------------------------------------------- the sampled run
    def prepare(self, drum: DrumSchedule, faults: FaultSchedule, brakes: bool) -> None:
        """Tabulate the run's per-sample model values up front, so that :meth:`apply` does
        little more than copy rows; rows that do not change are not rewritten."""
        n = len(drum.theta_ref)
        self._faults = faults
        self._brakes = brakes
        moving = np.ones(n, dtype=bool)
        moving[1:] = np.any(np.diff(drum.vertical_length, axis=0) != 0, axis=1) | \
            np.any(np.diff(drum.winding_offset, axis=0) != 0, axis=1)
        # the rows written at every sample (kernels.apply_rows): the drum servo's reference,
        # and the moving ropes' model values where they change
        m = self.model
        self._rows = (self._ctrl, int(self.drum_servo),
                      self.drum_control(drum.theta_ref, drum.omega_ref),
                      moving.astype(np.float64),
                      m.actuator_biasprm, m.tendon_armature,
                      self.moving_tables(drum.vertical_length, drum.winding_offset))
        self._flags[fused.FLAG_APPLIED] = -1      # the sample whose rows open_sample wrote
        changed = np.ones(n, dtype=bool)
        changed[1:] = (np.any(np.diff(faults.efficiency, axis=0) != 0, axis=1) |
                       np.any(np.diff(faults.stuck, axis=0), axis=1))
        self._fault_changed = changed.tolist()
        resistance_on = np.any(faults.resistance != 0, axis=1)
        resistance_on[1:] |= resistance_on[:-1]                 # write the zero after a window
        self._resistance_on = resistance_on.tolist()
        self._transmission_on = faults.any_transmission
        pay = drum.payload_kg if len(drum.payload_kg) else np.zeros(n)
        loading = np.zeros(n, dtype=bool)
        loading[1:] = np.diff(pay) != 0
        loading[0] = pay[0] != 0
        self._loading = loading.tolist()
        self._payload = pay.tolist()
        self._guide = guide_law(self.p)
        self._steps = None
        self._slack_hold = 0
        if self.p.adaptive_timestep and self.p.timestep_s <= 0:
            self._steps = adaptive_steps(self.p, drum.vertical_length)
            self.model.opt.timestep = self.period / self._steps[0]

    def apply(self, k: int) -> None:
        if self._flags.item(fused.FLAG_APPLIED) != k:     # not yet written by open_sample(k)
            ctrl, servo, drum, moving, bias, armature, tables = self._rows
            kernels.apply_rows(k, ctrl, servo, drum, moving, bias, armature, *tables)
        if self._loading[k]:
            self.set_payload(self._payload[k])
        if self._guide is not None:
            self._ctrl[self.guide_drag] = self._guide(self._qvel.item(self.skip_dof))
        faults = self._faults
        if self._fault_changed[k]:
            self.set_efficiency(faults.efficiency[k])
            self.set_brakes(faults.stuck[k] | self._brakes)
        if self._resistance_on[k]:
            self.set_resistance(faults.resistance[k])
        if self._transmission_on:
            self.set_transmission(faults.transmission[k])

    def run(self, on_sample: Callable[[int], None], k0: int, k1: int) -> None:
        """mj_step from sample ``k0`` to ``k1`` (the data must be at t_k0), with ``on_sample``
        called from the control callback at each sample instant; the full state is checked
        every CHECK_EVERY_S. Raises RuntimeError if the callback did not run (another
        callback was put in MuJoCo's slot meanwhile). With the adaptive step, the plant
        steps one sample at a time (:meth:`_run_adaptive`)."""
        self.last_min_force = math.inf
        if self._steps is not None:
            self._run_adaptive(on_sample, k0, k1)
            return
        m, d = self.model, self.data
        spp = self.steps_per_sample
        gate = _Gate(on_sample, k0, k1, self.period, self.dt)
        check_every = max(1, int(round(CHECK_EVERY_S / self.period)))
        first = dispatch.step_firing
        with dispatch.owning(d, gate, gate.first_time(), sampled=True) as reg:
            gate.reg = reg
            k = k0
            while k < k1:
                kend = min(k1, k + check_every)
                for _ in range(k, kend):
                    first(m, d, reg, spp)        # the sample's callback runs in its first step
                k = kend
                reg.raise_error()
                self.check_state()
        if gate.k != k1:
            raise RuntimeError(f"the sampled loop ran {gate.k - k0} of {k1 - k0} samples: "
                               "MuJoCo's control callback was replaced during the run")

    def _run_adaptive(self, on_sample: Callable[[int], None], k0: int, k1: int) -> None:
        """:meth:`run` with the step re-chosen at every sample: the tabulated
        ``adaptive_steps`` count, times SLACK_REFINE while a rope element is slack and for
        SLACK_HOLD_SAMPLES after: MuJoCo acts on a taut/slack switch at its step, an error
        first order in dt. Measured on deep-shaft validate case g (a 5 m/s^2 stop, one rope
        segment, 1 ms adaptive step there), against the ODE: the load cells' first slack
        interval -1.0 % and first snatch peak +1.6 % without the refinement, -0.8 % and
        +0.9 % with it (at a fixed 0.25 ms: -0.3 %, +0.6 %). Refining also from the stop
        on, before anything is slack, made them -3.7 % and +1.3 %: not kept. The slack test
        is the loop's per-sample smallest element force (a state function: deterministic)."""
        m, d, period = self.model, self.data, self.period
        steps = self._steps
        dt_min = period / (max(steps[k0:k1]) * SLACK_REFINE)
        gate = _Gate(on_sample, k0, k1, period, dt_min)
        check_every = max(1, int(round(CHECK_EVERY_S / period)))
        with dispatch.owning(d, gate, gate.first_time(), sampled=True) as reg:
            gate.reg = reg
            for k in range(k0, k1):
                n = steps[k] * (SLACK_REFINE if self._slack_hold > 0 else 1)
                m.opt.timestep = period / n
                dispatch.step_firing(m, d, reg, n)   # the sample's callback: first step
                # the loop's measurement of sample k (``min_segment_force`` at t_k) decides
                # the refinement from sample k + 1 on
                if self.last_min_force <= 0.0:
                    self._slack_hold = SLACK_HOLD_SAMPLES
                elif self._slack_hold > 0:
                    self._slack_hold -= 1
                if (k + 1 - k0) % check_every == 0 or k == k1 - 1:
                    reg.raise_error()
                    self.check_state()
        if gate.k != k1:
            raise RuntimeError(f"the sampled loop ran {gate.k - k0} of {k1 - k0} samples: "
                               "MuJoCo's control callback was replaced during the run")

    def check_state(self) -> None:
        """Raise SimulationDiverged if MuJoCo flagged a bad acceleration or the state is
        not finite. The common case costs two sums (a sum is finite only if every term is;
        one that overflows is a diverged state too) and a cached counter: the full test and
        ``d.warning[...]``, which builds a new wrapper at every access, cost ~16 us a call."""
        if self._badqacc.number == 0 and math.isfinite(self._qacc.sum()) and \
                math.isfinite(self.data.qpos.sum()):
            return
        m, d = self.model, self.data
        if self._badqacc.number > 0 or not math.isfinite(d.qacc.sum()):
            bad = int(np.argmax(~np.isfinite(d.qacc))) if not np.all(np.isfinite(d.qacc)) \
                else int(np.argmax(np.abs(d.qacc)))
            name = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, m.dof_jntid[bad])
            raise SimulationDiverged(d.time, f"acceleration of {name}", float(d.qacc[bad]))
        bad = int(np.argmax(~np.isfinite(d.qpos))) if not np.all(np.isfinite(d.qpos)) \
            else int(np.argmax(np.abs(d.qpos)))
        name = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, int(np.searchsorted(
            m.jnt_qposadr, bad, side="right") - 1))
        raise SimulationDiverged(d.time, f"position of {name}", float(d.qpos[bad]))

    def set_transmission(self, f_af3: np.ndarray) -> None:
        """Transmission coefficient f_af3 (2,). The nut offset is re-based at each change so
        the EMA force is continuous when the fault switches on or off."""
        changed = f_af3 != self.transmission
        if not changed.any():
            return
        z = self.p.transmission_m_rad
        theta = self.data.qpos[self.rotor_qpos]
        self.ema_springlength += np.where(changed, (f_af3 - self.transmission) * z * theta, 0)
        self.transmission = f_af3.copy()
        self._ema_offset = True
        self.model.wrap_prm[self.ema_rotor_wrap] = f_af3 * z
        self.model.tendon_lengthspring[self.ema_link, :] = self.ema_springlength[:, None]
