"""The analytic plant: SPEC Sec. 2-4 (``docs/equations.md``) as
``M(l) q'' + C(l) q' + K(l) q = F(t)``, integrated between controller samples. The
independent reference for the MuJoCo twin (``twin.studies.validate``).

Built from the same :class:`~twin.plant.params.PlantParams` as the MJCF, never from the MJCF
itself: M, C and K are the Hessians of the kinetic energy, dissipation and potential energy
quadratic forms, accumulated term by term in code (:class:`QuadraticForm`; nothing is typed in
expanded form); gravity is a constant generalized force. It keeps the drum-to-catenary cross
inertia rho l_seg r_wd/6 that the MJCF's tree layout drops (models/README.md). Actuation,
faults, schedules and the winding disturbance are the MJCF's: the drum's PD servo
(``drum_servo_gains``), each EMA's 1.5 p psi_f (1 - z_mulf) i_q with the current loop
i_q' = (clip(i_q*, +-i_max) - i_q)/tau, f_af1 opposing positive rotation, f_af3 in the EMA
link with the nut re-based, a stuck rotor as the brake (a viscous lock); the vertical rope
lengths follow ``DrumSchedule.vertical_length`` (stiffness, damping, mass and weight updated
at the sample instants and held in between; d(M)/dt neglected, as in the MJCF and the paper).

Coulomb friction (``guide_friction_n`` on the skip, ``drivetrain_friction_n_m`` on the
rotors) is the smooth law ``F tanh(v / v_eps)``: at the skip ``v_eps = 1e-6
hoist_speed_m_s``; at the rotors ``v_eps = F / (ROTOR_FRICTION_RATE J_hs)``, the same arrest
rate on every preset, set against the MJCF at a converged step in the regime a friction
closed loop lives in (validate case f; the measurements behind it are in CHANGELOG.md). A
braked rotor's friction is left out where the brake holds it (:meth:`OdePlant.active_friction`).

Ropes are tension-only (``twin.plant.rope``): each segment and load-cell link carries
max(0, k (e - o) + c e'), the same law as the MJCF's clamped force elements; the right rope's
EA, mass per metre and length offsets, the payload of load events (mass, roll inertia in
proportion, weight) and the guide rolling + aerodynamic drag (evaluated at each sample, held)
follow the same parameter set and schedules as the MJCF.

Integration: within one sample interval every input and parameter is held (zero-order hold of
the currents, the drum reference, the guide force and the fault values), so without Coulomb
friction the plant is linear time-invariant there while no rope element changes between taut
and slack, ``x' = A x + B w``. A change is located inside the interval by bisection and the
rest of the interval is propagated in the new mode (:meth:`OdePlant.advance`): exact
piecewise-linear dynamics with the switch located to 1e-10 of the period, which makes the ODE
the reference for slack and snatch (validate case g). Bisection rather than solve_ivp's event
location, because the pieces are linear: each trial is one exact propagation.

* ``"expm"`` (what ``"auto"`` uses whenever no Coulomb term acts): the exact step in increment
  form ``x(T) = x(0) + Gamma_1 (A x(0) + B w)``, ``Gamma_1 = int_0^T expm(A s) ds`` from
  scipy.linalg.expm of an augmented matrix (cached while A is unchanged). The increment form
  keeps the round-off of the braked rotor's -2.5e9 1/s eigenvalue off the state.
* ``scipy.integrate.solve_ivp`` (the reference path, and the only one with Coulomb friction)
  from sample to sample, Radau or LSODA (the system is stiff: rope modes to ~2.3 krad/s, the
  current loop, the brake, the friction law), with the Jacobian supplied; ``rtol = 1e-8``,
  ``atol`` per state 1e-6 of the static tension-link stretch in each coordinate's own units,
  times 1/T_s for the rates, 1e-9 i_max for the currents.

All single-threaded (:func:`single_threaded_blas`). The ODE coordinates are ordered and named
as the MJCF's ``qpos`` (``drum_hinge``, per side carriage, sheave, rope end, vertical then
catenary nodes, rotor; ``skip_slide``, ``skip_roll``), so ``Rollout.frame_qpos`` holds the
same quantities for either plant; measurements, records and faults follow
``twin.sim.loop.SampledLoop`` sample by sample, and the same seed gives the same winding
disturbance and sensor noise as the MuJoCo run.
"""

from __future__ import annotations

import contextlib
import ctypes
import math
import threading
from collections.abc import Callable, Iterable, Iterator

import numpy as np
import scipy.integrate
import scipy.linalg

from controllers.base import Measurements
from twin.errors import BadInput, SimulationDiverged
from twin.plant import rope
from twin.plant.base import Equilibrium, RecordsInPython
from twin.plant.faults import FaultSchedule
from twin.plant.mjcf import drum_servo_gains
from twin.plant.params import PlantParams
from twin.plant.profile import DrumSchedule, guide_law
from twin.plant.rope import SIDES, Linear, catenary_segments, check_stops, check_taut

METHODS = ("expm", "Radau", "BDF", "LSODA")
RTOL = 1e-8
ATOL_FRACTION = 1e-6          # of the static tension-link stretch, per coordinate
FRICTION_SMOOTHING = 1e-6     # v_eps / (cruise speed) for the guides' tanh Coulomb law
ROTOR_FRICTION_RATE = 2e6     # 1/s: F / (v_eps J_hs) of the rotors' tanh law (see above)
FRICTION_ATOL_DIVISOR = 10.0  # rotor-speed atol <= v_eps / this
# Work bound of the adaptive solver in one control period: the presets' closed loops take
# 34-72 right-hand-side and 1.5-3.7 Jacobian evaluations per period on average, at most 3416
# and 17 (3 s, condition 4, PID/AFSMC/AFODST); a parameter set that needs far more is a run
# that would crawl for hours (one found by random parameter sets took > 20 s per period).
MAX_EVALUATIONS_PER_PERIOD = 20_000
MAX_JACOBIANS_PER_PERIOD = 1_000


class _TooMuchWork(Exception):
    pass

_BLAS_THREADS = (("scipy_openblas_get_num_threads64_", "scipy_openblas_set_num_threads64_"),
                 ("scipy_openblas_get_num_threads", "scipy_openblas_set_num_threads"),
                 ("openblas_get_num_threads", "openblas_set_num_threads"))


_blas_lock = threading.Lock()
_blas_state: list = [0, []]   # blocks inside single_threaded_blas; (setter, threads) to restore


def _set_blas_threads_to_one() -> list:
    restore = []
    try:
        with open("/proc/self/maps") as maps:
            paths = {line.split()[-1] for line in maps
                     if "openblas" in line.lower() and ".so" in line.split()[-1]}
        for path in sorted(paths):
            lib = ctypes.CDLL(path)
            for get, put in _BLAS_THREADS:
                if hasattr(lib, get) and hasattr(lib, put):
                    restore.append((getattr(lib, put), int(getattr(lib, get)())))
                    getattr(lib, put)(1)
                    break
    except OSError:
        pass
    return restore


@contextlib.contextmanager
def single_threaded_blas() -> Iterator[None]:
    """Run the block with every loaded OpenBLAS at one thread, then restore it (threadpoolctl
    does this too, but is not a dependency here and finds no scipy-openblas64 symbols on all
    versions). The matrices here have tens of rows: threads only cost, and with other
    processes on the cores OpenBLAS's waiting threads made each expm 50x slower (measured:
    a 4 s run took 25 s instead of 2 s). Counted, so that concurrent runs in threads restore
    the setting only when the last one ends. Linux (/proc/self/maps); elsewhere a no-op."""
    with _blas_lock:
        if _blas_state[0] == 0:
            _blas_state[1] = _set_blas_threads_to_one()
        _blas_state[0] += 1
    try:
        yield
    finally:
        with _blas_lock:
            _blas_state[0] -= 1
            if _blas_state[0] == 0:
                for put, threads in _blas_state[1]:
                    put(threads)


class QuadraticForm:
    """A quadratic form 1/2 x^T H x accumulated from terms w (u.x)(v.x); ``hessian`` is H."""

    def __init__(self, index: dict[str, int]):
        self.index = index
        self.h = np.zeros((len(index), len(index)))

    def vector(self, form: Linear) -> np.ndarray:
        v = np.zeros(len(self.index))
        for name, coef in form.items():
            if name in self.index:          # a held coordinate contributes nothing
                v[self.index[name]] += coef
        return v

    def add(self, w: float, u: Linear, v: Linear | None = None) -> QuadraticForm:
        a = self.vector(u)
        b = a if v is None else self.vector(v)
        self.h += w * (np.outer(a, b) + np.outer(b, a))
        return self

    def add_square(self, half_w: float, u: Linear) -> QuadraticForm:
        """Add 1/2 half_w (u.x)^2 (a lumped inertia, a spring, a dashpot)."""
        return self.add(half_w / 2, u)

    def add_segment(self, mass: float, a: Linear, b: Linear,
                    lumping: float = 0.0) -> QuadraticForm:
        """Consistent (linear-shape) span energy mass (a^2 + a b + b^2)/6 (SPEC Sec. 2); with
        ``lumping`` lambda > 0, mass ((a+b)/2)^2 / 2 + mass (1 + 2 lambda)/12 (a-b)^2 / 2
        (``twin.plant.rope``)."""
        if lumping == 0.0:
            return self.add(mass / 6, a).add(mass / 6, a, b).add(mass / 6, b)
        mean = {k: 0.5 * v for k, v in a.items()}
        for k, v in b.items():
            mean[k] = mean.get(k, 0.0) + 0.5 * v
        stretch = dict(a)
        for k, v in b.items():
            stretch[k] = stretch.get(k, 0.0) - v
        return self.add_square(mass, mean).add_square(mass * (1 + 2 * lumping) / 12, stretch)

    @property
    def hessian(self) -> np.ndarray:
        return self.h.copy()


def coordinate_names(p: PlantParams, drum_held: bool = False,
                     rotors_held: bool = False) -> list[str]:
    """Generalized coordinates, in the MJCF's qpos order (held ones removed)."""
    names = [] if drum_held else ["drum_hinge"]
    nc = catenary_segments(p)
    for side in SIDES:
        names += [f"{side}_carriage_slide", f"{side}_sheave_hinge", f"{side}_rope_end_slide"]
        names += [f"{side}_vertical_node{j}_slide" for j in range(1, p.rope_segments)]
        names += [f"{side}_catenary_node{j}_slide" for j in range(1, nc)]
        if not rotors_held:
            names.append(f"{side}_rotor_hinge")
    return names + ["skip_slide", "skip_roll"]


class OdeModel:
    """The assembled matrices of SPEC Sec. 2-4, split by what varies at run time.

    ``M(l_v) = M0 + sum_i (l_v(i)/N) M_v(i)``, ``K = K0 + sum_i (N EA / l_v(i)) S_v(i) +
    K_ema(f_af3)``, ``C = C0 + tau (same rope term) + C_ema(f_af3) + brake``, where ``M_v(i)``
    is side i's vertical rope mass per metre of segment and ``S_v(i)`` its stretch form."""

    def __init__(self, p: PlantParams, drum_held: bool = False, rotors_held: bool = False):
        self.p = p
        self.drum_held, self.rotors_held = drum_held, rotors_held
        self.names = coordinate_names(p, drum_held, rotors_held)
        self.index = {name: j for j, name in enumerate(self.names)}
        self.n = len(self.names)
        self.segments = rope.segments(p)
        g, s = p.gravity_m_s2, p.sin_qx
        qf = lambda: QuadraticForm(self.index)  # noqa: E731
        l_cat = rope.segment_length(p, "catenary")

        # kinetic energy: lumped inertias and the catenary (fixed length)
        t0 = qf()
        t0.add_square(p.drum_inertia_kg_m2, {"drum_hinge": 1.0})
        for side in SIDES:
            t0.add_square(p.carriage_mass_kg, {f"{side}_carriage_slide": 1.0})
            t0.add_square(p.sheave_inertia_kg_m2, {f"{side}_sheave_hinge": 1.0})
            t0.add_square(p.attachment_mass_kg, {f"{side}_rope_end_slide": 1.0})
            t0.add_square(p.motor_inertia_kg_m2, {f"{side}_rotor_hinge": 1.0})
        t0.add_square(p.skip_mass_kg, {"skip_slide": 1.0})
        t0.add_square(p.skip_inertia_kg_m2, {"skip_roll": 1.0})
        # potential (elastic part) and dissipation that do not vary; the rope's tension-only
        # elements are kept apart (``elements``), as they switch between taut and slack
        u0, d0 = qf(), qf()
        lam = p.rope_mass_lumping
        self.m_vertical = [qf(), qf()]
        rows: dict[str, list[np.ndarray]] = {"vertical": [], "catenary": []}
        for side in (0, 1):
            for seg in self.segments:
                if seg.side != side:
                    continue
                if seg.span == "catenary":
                    t0.add_segment(rope.mean_mass(p, l_cat, side), seg.a, seg.b, lam)
                else:               # per unit segment mass: scaled at run time
                    self.m_vertical[side].add_segment(1.0, seg.a, seg.b, lam)
                rows[seg.span].append(t0.vector(seg.stretch))
        nv = 2 * p.rope_segments
        ncat = len(rows["catenary"])
        links = [t0.vector(self.tension_link(i)) for i in range(2)]
        # element stretch vectors, MuJoCo's order: vertical (left, right), catenary, links
        self.elements = np.array(rows["vertical"] + rows["catenary"] + links)
        self.vertical_elements = slice(0, nv)
        self.catenary_elements = slice(nv, nv + ncat)
        self.first_catenary_element = [nv, nv + ncat // 2]
        k_cat = [rope.stiffness(p, l_cat, i) for i in (0, 1)]
        c_cat = [rope.damping(p, l_cat, i) for i in (0, 1)]
        self.k_fixed = np.array([0.0] * nv + [k_cat[0]] * (ncat // 2) +
                                [k_cat[1]] * (ncat // 2) + [p.link_stiffness_n_m] * 2)
        self.c_fixed = np.array([0.0] * nv + [c_cat[0]] * (ncat // 2) +
                                [c_cat[1]] * (ncat // 2) + [p.link_damping_n_s_m] * 2)
        self.o_vertical = np.repeat([rope.vertical_offset(p, 0), rope.vertical_offset(p, 1)],
                                    p.rope_segments)
        # End stops (carriage_stroke_m > 0) are one-sided elements of the same kind, after the
        # rope's: stretch +d_s (upper stop) and -d_s (lower), natural length the stroke,
        # stiffness end_stop_stiffness_n_m, no damping; they start free (``default_mode``).
        self.rope_elements = len(self.elements)
        if p.carriage_stroke_m > 0:
            stops = [sign * t0.vector({f"{side}_carriage_slide": 1.0})
                     for side in SIDES for sign in (1.0, -1.0)]
            self.elements = np.vstack([self.elements, *stops])
            self.k_fixed = np.concatenate([self.k_fixed, [p.end_stop_stiffness_n_m] * 4])
            self.c_fixed = np.concatenate([self.c_fixed, np.zeros(4)])
        self.default_mode = np.arange(len(self.elements)) < self.rope_elements
        for side in SIDES:
            d0.add_square(p.motor_damping_n_m_s_rad, {f"{side}_rotor_hinge": 1.0})
        u0.add_square(p.guide_stiffness_n_m_rad, {"skip_roll": 1.0})
        d0.add_square(p.guide_damping_n_m_s_rad, {"skip_roll": 1.0})
        d0.add_square(p.guide_viscous_n_s_m, {"skip_slide": 1.0})
        self.m0, self.k0, self.c0 = t0.hessian, u0.hessian, d0.hessian
        self.mv = [f.hessian for f in self.m_vertical]

        # gravity: U_g = grad . q (linear), generalized force -grad; vertical rope per metre
        ug0 = np.zeros(self.n)
        self.ug_vertical = [np.zeros(self.n), np.zeros(self.n)]
        vec = t0.vector
        for seg in self.segments:
            mean = 0.5 * (vec(seg.a) + vec(seg.b))
            if seg.span == "catenary":       # toward the drum is down the incline
                ug0 += rope.weight(p, l_cat, seg.side) * (-s) * mean
            else:                            # toward the sheave is up; per unit weight
                self.ug_vertical[seg.side] += mean
        for i, side in enumerate(SIDES):
            carriage = vec({f"{side}_carriage_slide": 1.0})
            # transverse lift of the catenary by the carriage: mean cos^2 d_s / 2
            ug0 += rope.weight(p, p.catenary_length_m, i) * (1 - s * s) / 2 * carriage
            ug0 += p.carriage_mass_kg * g * carriage
            ug0 += p.attachment_mass_kg * g * vec({f"{side}_rope_end_slide": 1.0})
        ug0 += p.skip_mass_kg * g * vec({"skip_slide": 1.0})
        ug0 += p.skip_mass_kg * g * p.load_offset_m * vec({"skip_roll": 1.0})
        self.f_gravity0 = -ug0
        self.f_gravity_vertical = [-u for u in self.ug_vertical]

        # the EMA link's pieces: k (f z e_rotor - e_carriage)^2 = k (f^2 Rr - f Rc + Cc)
        z = p.transmission_m_rad
        self.ema = []
        for side in SIDES:
            rot = qf().add_square(1.0, {f"{side}_rotor_hinge": z}).hessian
            car = qf().add_square(1.0, {f"{side}_carriage_slide": 1.0}).hessian
            cross = qf().add(1.0, {f"{side}_rotor_hinge": z},
                             {f"{side}_carriage_slide": 1.0}).hessian
            self.ema.append((rot, cross, car))
        self.rotor = [self.index.get(f"{side}_rotor_hinge") for side in SIDES]
        self.carriage = [self.index[f"{side}_carriage_slide"] for side in SIDES]
        self.rope_end = [self.index[f"{side}_rope_end_slide"] for side in SIDES]
        self.drum = self.index.get("drum_hinge")
        self.skip, self.roll = self.index["skip_slide"], self.index["skip_roll"]
        self.link_vectors = [vec(self.tension_link(i)) for i in range(2)]
        self.kp, self.kv = drum_servo_gains(p)

    def tension_link(self, i: int) -> Linear:
        """d_cn(i) - p_i, p_1 = y - (b/2) phi, p_2 = y + (b/2) phi (SPEC Sec. 3)."""
        half_b = self.p.rope_spacing_m / 2
        return {f"{SIDES[i]}_rope_end_slide": 1.0, "skip_slide": -1.0,
                "skip_roll": half_b if i == 0 else -half_b}

    def ema_link_vector(self, i: int, f_af3: float = 1.0) -> np.ndarray:
        """Coefficients of the EMA link stretch f_af3 z theta_hs - d_s."""
        v = np.zeros(self.n)
        v[self.carriage[i]] = -1.0
        if self.rotor[i] is not None:
            v[self.rotor[i]] = f_af3 * self.p.transmission_m_rad
        return v

    def element_laws(self, l_v: Iterable[float], delta: Iterable[float] = (0.0, 0.0)
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(k, c, o) of every tension-only element (``elements`` order) for vertical rope
        lengths ``l_v`` and extra wound rope ``delta`` (offset -delta on the drum-end catenary
        segments)."""
        p, n = self.p, self.p.rope_segments
        k, c = self.k_fixed.copy(), self.c_fixed.copy()
        o = np.zeros(len(k))
        for i, length in enumerate(l_v):
            l_seg = rope.segment_length(p, "vertical", length)
            k[i * n:(i + 1) * n] = rope.stiffness(p, l_seg, i)
            c[i * n:(i + 1) * n] = rope.damping(p, l_seg, i)
        o[self.vertical_elements] = self.o_vertical
        o[self.rope_elements:] = p.carriage_stroke_m          # the end stops, if any
        for i, d in enumerate(delta):
            o[self.first_catenary_element[i]] = -d
        return k, c, o

    def matrices(self, l_v: Iterable[float], f_af3: Iterable[float] = (1.0, 1.0),
                 brakes: Iterable[bool] = (False, False), servo: bool = False,
                 taut: np.ndarray | None = None, payload_kg: float = 0.0
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(M, C, K) for vertical rope lengths ``l_v`` with the tension-only elements
        ``taut`` (default: the rope's all taut, the end stops free) carrying their stiffness
        and damping; with ``servo`` the drum's PD servo is included in C and K (the closed
        drum loop)."""
        p = self.p
        l_v = list(l_v)
        m, c, k = self.m0.copy(), self.c0.copy(), self.k0.copy()
        ke, ce, _ = self.element_laws(l_v)
        if taut is None and self.rope_elements < len(ke):
            taut = self.default_mode
        if taut is not None:
            ke, ce = ke * taut, ce * taut
        s = self.elements
        kr, cr = (s.T * ke) @ s, (s.T * ce) @ s
        k += 0.5 * (kr + kr.T)          # exactly symmetric (the products round differently)
        c += 0.5 * (cr + cr.T)
        if payload_kg:
            m[self.skip, self.skip] += payload_kg
            m[self.roll, self.roll] += p.skip_inertia_kg_m2 * payload_kg / p.skip_mass_kg
        for i, (length, f, brake) in enumerate(zip(l_v, f_af3, brakes, strict=True)):
            l_seg = rope.segment_length(p, "vertical", length)
            m += rope.mean_mass(p, l_seg, i) * self.mv[i]
            rot, cross, car = self.ema[i]
            pattern = f * f * rot - f * cross + car
            k += p.ema_stiffness_n_m * pattern
            c += p.ema_damping_n_s_m * pattern
            if brake and self.rotor[i] is not None:
                c[self.rotor[i], self.rotor[i]] += p.brake_damping_n_m_s_rad
        if servo and self.drum is not None:
            k[self.drum, self.drum] += self.kp
            c[self.drum, self.drum] += self.kv
        return m, c, k

    def gravity(self, l_v: Iterable[float], payload_kg: float = 0.0) -> np.ndarray:
        """Constant generalized gravity forces for vertical rope lengths ``l_v``."""
        p = self.p
        f = self.f_gravity0.copy()
        for i, length in enumerate(l_v):
            w = rope.weight(p, rope.segment_length(p, "vertical", length), i)
            f += w * self.f_gravity_vertical[i]
        if payload_kg:
            f[self.skip] -= payload_kg * p.gravity_m_s2
        return f

    def offset_force(self, l_v: Iterable[float], delta: Iterable[float],
                     taut: np.ndarray) -> np.ndarray:
        """Generalized force of the elements' natural-length offsets, sum taut k o s_j (from
        1/2 k (e - o)^2)."""
        k, _, o = self.element_laws(l_v, delta)
        return self.elements.T @ (taut * k * o)

    def element_forces(self, x: np.ndarray, l_v: Iterable[float],
                       delta: Iterable[float] = (0.0, 0.0)) -> np.ndarray:
        """Unclamped forces k (e - o) + c e' of every tension-only element at state ``x``
        ([q, q', ...]), N; the element's force is max(0, this)."""
        n = self.n
        k, c, o = self.element_laws(l_v, delta)
        s = self.elements
        return k * (s @ x[:n] - o) + c * (s @ x[n:2 * n])

    def state_matrix(self, l_v: Iterable[float], brakes: Iterable[bool] = (True, True),
                     servo: bool = True) -> np.ndarray:
        """A of the free mechanical system x = [q, q'] (no current states)."""
        m, c, k = self.matrices(l_v, brakes=brakes, servo=servo)
        minv_k, minv_c = np.linalg.solve(m, k), np.linalg.solve(m, c)
        n = self.n
        a = np.zeros((2 * n, 2 * n))
        a[:n, n:] = np.eye(n)
        a[n:, :n], a[n:, n:] = -minv_k, -minv_c
        return a


def natural_frequencies_hz(p: PlantParams, segments: int | None = None) -> np.ndarray:
    """Ascending undamped natural frequencies |s|/2pi of the ODE's oscillatory modes, Hz, drum
    held and brakes on (drum and rotor coordinates removed), at the t = 0 rope lengths:
    eigenvalues of the linearization, as ``twin.plant.modes`` does for the MJCF."""
    if segments is not None:
        p = p.replace(rope_segments=segments)
    model = OdeModel(p, drum_held=True, rotors_held=True)
    l_v = (p.vertical_rope_length_m,) * 2
    s = scipy.linalg.eigvals(model.state_matrix(l_v, servo=False))
    return np.sort(np.abs(s[s.imag > 1e-9])) / (2 * np.pi)


class OdePlant(RecordsInPython):
    """The ODE plant with the MuJoCo plant's interface (the ``twin.plant.base.Plant``
    protocol, as ``twin.plant.mujoco_plant.MujocoPlant``): solve and
    reset to the static equilibrium, ``measure()``, the ``set_*`` run-time updates, and
    ``advance()`` over one sample period with every input held.

    State x = [q (n), q' (n), i_q (2)]; inputs w = [1, drum control, f_af1 left, f_af1 right,
    i_q* left, i_q* right] (the first column carries every constant force)."""

    def __init__(self, p: PlantParams, method: str = "auto"):
        self.model = mo = OdeModel(p)
        # Coulomb friction F tanh(v / v_eps): (coordinate, F, v_eps, rotor side or None).
        # The drivetrain's (a newer parameter, absent from older parameter sets) switches at
        # v_eps = F / (ROTOR_FRICTION_RATE J_hs), the guides' at a fraction of the cruise speed
        # (module docstring).
        self.coulomb: list[tuple[int, float, float, int | None]] = []
        if p.guide_friction_n > 0:
            self.coulomb.append((mo.skip, p.guide_friction_n,
                                 FRICTION_SMOOTHING * p.hoist_speed_m_s, None))
        drivetrain = getattr(p, "drivetrain_friction_n_m", 0.0)
        if drivetrain > 0:
            eps = drivetrain / (ROTOR_FRICTION_RATE * p.motor_inertia_kg_m2)
            self.coulomb += [(r, drivetrain, eps, i) for i, r in enumerate(mo.rotor)]
        # the brake holds the rotors within the friction law's resolution (active_friction)
        self.brake_holds = p.brake_damping_n_m_s_rad >= ROTOR_FRICTION_RATE * p.motor_inertia_kg_m2
        if method != "auto" and method not in METHODS:
            raise BadInput("method", f"must be one of auto, {', '.join(METHODS)} "
                                     f"(got {method!r})")
        if method == "expm" and self.coulomb:
            raise BadInput("method", "expm needs a linear plant: Coulomb friction "
                                     "(guide_friction_n or drivetrain_friction_n_m > 0) "
                                     "requires a solve_ivp method (or auto)")
        self.methods_used: set[str] = set()
        self.p, self.method = p, method
        self.n = n = mo.n
        self.nx = 2 * n + 2
        self.period = p.control_period_s
        self.dt = None                       # no fixed physics step: adaptive or exact
        self.steps_per_sample = 1
        self.x = np.zeros(self.nx)
        self.l_v = np.array([rope.vertical_length(p, 0), rope.vertical_length(p, 1)])
        self.payload = 0.0
        self.taut = mo.default_mode.copy()
        self.mode_switches = 0               # taut/slack switches located inside intervals
        self.delta = np.zeros(2)
        self.f_af3 = np.ones(2)
        self.ema_offset = np.zeros(2)
        self.brakes = np.zeros(2, dtype=bool)
        self.efficiency = np.ones(2)
        self.hold_torque = 0.0
        self.w = np.zeros(7)                 # [1, drum ctrl, f_af1 (2), i_q* (2), guide N]
        self.w[0] = 1.0
        self._guide = guide_law(p)
        self._dirty = True
        self._a = self._b = self._gamma = None
        self._uses = 0
        self._rows = np.zeros((7, 2))
        self.meas = Measurements.view(self._rows)
        self.atol = self._atol()
        self.steps_taken = 0

    # ---------------------------------------------------------------- equilibrium
    def solve_equilibrium(self) -> Equilibrium:
        """Static equilibrium at t = 0, drum and rotors held at zero: the linear solve
        K_ff q_f = F_f on the free coordinates (as ``MujocoPlant.solve_equilibrium``). The
        drum's holding torque balances the residual on the drum; the rotor holding currents
        balance the screw load z F_ema."""
        mo = self.model
        _, _, k = mo.matrices(self.l_v, self.f_af3)
        f = mo.gravity(self.l_v) + mo.offset_force(self.l_v, self.delta, self.taut)
        held = [mo.drum] + mo.rotor
        free = np.setdiff1d(np.arange(self.n), held)
        q = np.zeros(self.n)
        q[free] = np.linalg.solve(k[np.ix_(free, free)], f[free])
        resid = f - k @ q
        x = np.zeros(self.nx)
        x[:self.n] = q
        check_taut(self.p, mo.element_forces(x, self.l_v, self.delta)[:mo.rope_elements])
        check_stops(self.p, q[mo.carriage])
        self.hold_torque = float(-resid[mo.drum])
        current = -resid[mo.rotor] / self.p.torque_constant_n_m_a
        self._dirty = True
        return Equilibrium(q.copy(), current, self.hold_torque, self._tension(x))

    def reset(self, eq: Equilibrium, hold_current: bool) -> None:
        """State at the equilibrium, at rest; rotors held by current (or by brakes)."""
        self.x[:] = 0.0
        self.x[:self.n] = eq.qpos
        self.hold_torque = eq.drum_torque_n_m
        if hold_current:
            self.x[2 * self.n:] = eq.current_a
            self.w[4:6] = eq.current_a
        self._dirty = True

    # ---------------------------------------------------------------- accessors
    def _tension(self, x: np.ndarray) -> np.ndarray:
        n, mo, p = self.n, self.model, self.p
        q, v = x[:n], x[n:2 * n]
        return np.array([max(p.link_stiffness_n_m * (lv @ q) + p.link_damping_n_s_m * (lv @ v),
                             0.0) for lv in mo.link_vectors])

    def segment_forces(self) -> np.ndarray:
        """Forces of every tension-only rope element now (segments: vertical, catenary; then
        the links), N."""
        forces = self.model.element_forces(self.x, self.l_v, self.delta)
        return np.maximum(forces[:self.model.rope_elements], 0.0)

    def min_segment_force(self) -> float:
        return float(self.segment_forces().min())

    def tension(self) -> np.ndarray:
        """Rope tensions at the links (load cells), N: k_cn stretch + c_cn rate."""
        return self._tension(self.x)

    def measure(self) -> Measurements:
        """Fill the (reused) measurement record (controllers.base): F_cn, theta_hs, theta_hs',
        d_s, d_s', F_ema = k_ema (f z theta_hs - d_s - offset) + c_ema rate, i_q."""
        p, mo, n, x, ms = self.p, self.model, self.n, self.x, self.meas
        q, v = x[:n], x[n:2 * n]
        ms.tension_n[:] = self._tension(x)
        for i in range(2):
            r, c = mo.rotor[i], mo.carriage[i]
            fz = self.f_af3[i] * p.transmission_m_rad
            ms.motor_angle_rad[i] = q[r]
            ms.motor_speed_rad_s[i] = v[r]
            ms.carriage_position_m[i] = q[c]
            ms.carriage_velocity_m_s[i] = v[c]
            ms.ema_force_n[i] = (p.ema_stiffness_n_m * (fz * q[r] - q[c] - self.ema_offset[i]) +
                                 p.ema_damping_n_s_m * (fz * v[r] - v[c]))
        ms.current_a[:] = x[2 * n:]
        return ms

    @property
    def ncoord(self) -> int:
        return self.n

    @property
    def measurement_rows(self) -> np.ndarray:
        return self._rows

    def sense(self) -> Measurements:
        return self.measure()

    def coordinates(self) -> np.ndarray:
        return self.x[:self.n]

    def positions(self) -> tuple[float, float, float]:
        x, mo = self.x, self.model
        return (x[mo.skip], x[mo.roll], x[mo.drum])

    def describe(self) -> dict:
        used = sorted(self.methods_used)
        return {"plant": "ode", "ode_method": "+".join(used),
                "ode_rtol": RTOL if used and used != ["expm"] else None}

    # ---------------------------------------------------------------- the sampled run
    def prepare(self, drum: DrumSchedule, faults: FaultSchedule, brakes: bool) -> None:
        self._drum, self._faults, self._brakes = drum, faults, brakes

    def apply(self, k: int) -> None:
        drum, faults = self._drum, self._faults
        self.set_drum_reference(drum.theta_ref[k], drum.omega_ref[k])
        self.set_vertical_lengths(drum.vertical_length[k])
        self.set_winding_offsets(drum.winding_offset[k])
        if len(drum.payload_kg):
            self.set_payload(drum.payload_kg[k])
        if self._guide is not None:
            self.w[6] = self._guide(self.x[self.n + self.model.skip])
        self.set_efficiency(faults.efficiency[k])
        self.set_brakes(faults.stuck[k] | self._brakes)
        self.set_resistance(faults.resistance[k])
        self.set_transmission(faults.transmission[k])

    def run(self, on_sample: Callable[[int], None], k0: int, k1: int) -> None:
        """Samples ``k0`` .. ``k1 - 1``: ``on_sample(k)``, then one period with every input
        and parameter held."""
        with single_threaded_blas():
            for k in range(k0, k1):
                on_sample(k)
                try:
                    self.advance()
                except SimulationDiverged as e:
                    if not math.isnan(e.time_s):
                        raise
                    raise SimulationDiverged(k * self.period, e.quantity, e.value) from None
                if not np.all(np.isfinite(self.x)):
                    bad = int(np.argmax(~np.isfinite(self.x)))
                    name = self.model.names[bad % self.n] if bad < 2 * self.n else "i_q"
                    raise SimulationDiverged((k + 1) * self.period, f"state of {name}",
                                             float(self.x[bad]))

    def skip_position(self) -> float:
        return float(self.x[self.model.skip])

    def skip_roll(self) -> float:
        return float(self.x[self.model.roll])

    def drum_angle(self) -> float:
        return float(self.x[self.model.drum])

    def motor_torque(self) -> np.ndarray:
        """Electromagnetic torque produced at the rotor, N m (after efficiency faults)."""
        return self.p.torque_constant_n_m_a * self.efficiency * self.x[2 * self.n:]

    # ---------------------------------------------------------------- run-time updates
    def set_vertical_lengths(self, l_v: np.ndarray) -> None:
        if np.any(l_v != self.l_v):
            self.l_v[:] = l_v
            self._dirty = True

    def set_winding_offsets(self, delta: np.ndarray) -> None:
        if np.any(delta != self.delta):
            self.delta[:] = delta
            self._dirty = True

    def set_payload(self, added_kg: float) -> None:
        if added_kg != self.payload:
            self.payload = float(added_kg)
            self._dirty = True

    def set_guide_force(self, force_n: float) -> None:
        self.w[6] = force_n

    def set_drum_reference(self, theta: float, omega: float) -> None:
        self.w[1] = theta + self.model.kv / self.model.kp * omega

    def set_currents(self, i_cmd: np.ndarray) -> None:
        lim = self.p.current_limit_a
        self.w[4:6] = np.clip(i_cmd, -lim, lim)

    def set_efficiency(self, factor: np.ndarray) -> None:
        if np.any(factor != self.efficiency):
            self.efficiency[:] = factor
            self._dirty = True

    def set_resistance(self, torque: np.ndarray) -> None:
        self.w[2:4] = torque

    def set_brakes(self, on: np.ndarray) -> None:
        on = np.asarray(on, dtype=bool)
        if np.any(on != self.brakes):
            self.brakes[:] = on
            self._dirty = True

    def set_transmission(self, f_af3: np.ndarray) -> None:
        """f_af3 (2,); the nut offset is re-based so F_ema is continuous at a change."""
        changed = f_af3 != self.f_af3
        if not changed.any():
            return
        theta = self.x[self.model.rotor]
        z = self.p.transmission_m_rad
        self.ema_offset += np.where(changed, (f_af3 - self.f_af3) * z * theta, 0.0)
        self.f_af3[:] = f_af3
        self._dirty = True

    # ---------------------------------------------------------------- dynamics
    def system(self) -> tuple[np.ndarray, np.ndarray]:
        """(A, B) of x' = A x + B w over the current sample interval, with the tension-only
        elements in mode ``taut``."""
        if not self._dirty and self._a is not None:
            return self._a, self._b
        p, mo, n = self.p, self.model, self.n
        m, c, k = mo.matrices(self.l_v, self.f_af3, self.brakes, servo=True, taut=self.taut,
                              payload_kg=self.payload)
        f0 = mo.gravity(self.l_v, self.payload) + mo.offset_force(self.l_v, self.delta,
                                                                  self.taut)
        for i in range(2):
            f0 += p.ema_stiffness_n_m * self.ema_offset[i] * mo.ema_link_vector(i, self.f_af3[i])
        f0[mo.drum] += self.hold_torque
        forces = np.zeros((n, 5))     # columns: constant, drum ctrl, f_af1 (2), motor i_q (2)
        forces[:, 0] = f0
        forces[mo.drum, 1] = mo.kp
        kt = p.torque_constant_n_m_a
        minv = np.linalg.inv(m)
        a = np.zeros((self.nx, self.nx))
        b = np.zeros((self.nx, 7))
        a[:n, n:2 * n] = np.eye(n)
        a[n:2 * n, :n] = -minv @ k
        a[n:2 * n, n:2 * n] = -minv @ c
        for i in range(2):
            r = mo.rotor[i]
            forces[r, 2 + i] = -1.0                                  # opposes + rotation
            a[n:2 * n, 2 * n + i] = minv[:, r] * kt * self.efficiency[i]
            a[2 * n + i, 2 * n + i] = -1.0 / p.current_loop_time_s
            b[2 * n + i, 4 + i] = 1.0 / p.current_loop_time_s
        b[n:2 * n, :4] = minv @ forces[:, :4]
        b[n:2 * n, 6] = minv[:, mo.skip]                            # the guide force
        self._a, self._b, self._minv = a, b, minv
        self._gamma, self._uses = None, 0
        self._dirty = False
        return a, b

    def _increment(self, f: np.ndarray, span: float | None = None) -> np.ndarray:
        """x(T) - x(0) = Gamma_1 f(x(0)), Gamma_1 = integral_0^T expm(A s) ds: the exact LTI
        step in increment form, so the round-off of expm's scaling and squaring (~2^22
        squarings for a braked rotor) multiplies the small increment, not the state. A
        ``span`` other than the period (a piece between mode switches) is not cached."""
        nx, t = self.nx, self.period
        if span is not None and span != t:
            z = np.zeros((nx + 1, nx + 1))
            z[:nx, :nx] = self._a * span
            z[:nx, nx] = f * span
            return scipy.linalg.expm(z)[:nx, nx]
        if self._gamma is None and self._uses > 0:      # A held for a second sample: cache
            z = np.zeros((2 * nx, 2 * nx))
            z[:nx, :nx] = self._a * t
            z[:nx, nx:] = np.eye(nx) * t
            self._gamma = scipy.linalg.expm(z)[:nx, nx:]
        self._uses += 1
        if self._gamma is not None:
            return self._gamma @ f
        z = np.zeros((nx + 1, nx + 1))
        z[:nx, :nx] = self._a * t
        z[:nx, nx] = f * t
        return scipy.linalg.expm(z)[:nx, nx]

    def _atol(self) -> np.ndarray:
        p, mo, n = self.p, self.model, self.n
        u0 = ATOL_FRACTION * 0.5 * p.conveyance_weight_n / p.link_stiffness_n_m
        scale = np.ones(n)
        scale[mo.drum] = p.drum_radius_m
        for i, side in enumerate(SIDES):
            scale[mo.index[f"{side}_sheave_hinge"]] = p.sheave_radius_m
            scale[mo.rotor[i]] = p.transmission_m_rad
        scale[mo.roll] = p.rope_spacing_m / 2
        atol_q = u0 / scale
        atol = np.concatenate([atol_q, atol_q / p.control_period_s,
                               np.full(2, 1e-9 * p.current_limit_a)])
        for j, _, eps, side in self.coulomb:      # resolve the friction law's switching speed
            if side is not None:
                atol[n + j] = min(atol[n + j], eps / FRICTION_ATOL_DIVISOR)
        return atol

    def active_friction(self) -> list[tuple[int, float, float, int | None]]:
        """The Coulomb terms acting over this interval. A braked rotor's drivetrain friction
        is left out where the brake holds it within the friction law's own resolution: when
        brake >= F / v_eps = ROTOR_FRICTION_RATE J_hs, the rotor's speed under the friction
        torque, F / brake, is below v_eps, where F tanh(v / v_eps) is a viscous term no larger
        than the brake's (lab rig: the brake 1250 times it, creep torque/brake ~1e-7 rad/s;
        deep shaft 10 times). A weaker brake lets the rotor creep at F / brake and more, and
        the MJCF's friction (a constraint, kept while braked) acts: so does this one. Measured
        at lab brake damping 1 N m s/rad, no control: the carriages 40 % of their range from
        the MJCF with the friction left out, 1.1 % with it (``tests/test_ode.py``)."""
        return [c for c in self.coulomb
                if c[3] is None or not self.brakes[c[3]] or not self.brake_holds]

    def interval_method(self) -> str:
        """The propagator for this interval. ``auto``: ``expm`` while no Coulomb term acts,
        else LSODA (fastest here), but Radau while a rotor is braked: LSODA's stiffness
        detection misses the braked rotor's -brake/J_hs ~ -2.5e9 1/s eigenvalue and it crawls
        in its non-stiff mode (~1600 steps per sample, measured)."""
        if self.method != "auto":
            return self.method
        if not self.active_friction():
            return "expm"
        return "Radau" if self.brakes.any() else "LSODA"

    def _mode(self, x: np.ndarray) -> np.ndarray:
        """Which tension-only elements are taut at state ``x`` (unclamped force > 0)."""
        return self.model.element_forces(x, self.l_v, self.delta) > 0.0

    def _set_mode(self, taut: np.ndarray) -> None:
        if np.any(taut != self.taut):
            self.taut = taut.copy()
            self._dirty = True

    def advance(self) -> None:
        """Integrate over one sample period with every input and parameter held.

        The tension-only ropes make the plant piecewise linear: linear while no element
        changes between taut and slack. The interval is propagated in the mode of its start;
        if the mode at its end differs, the first switching instant is located by bisection
        on the propagated state (to 1e-10 of the period: each trial is the same exact or
        solve_ivp propagation from the interval's start) and the rest of the interval is
        propagated again from there in the new mode, until no element switches. A switch
        and a switch back inside the same remaining piece (shorter than a sample) is not
        seen: the MuJoCo plant resolves it at its step instead (documented limitation)."""
        self._set_mode(self._mode(self.x))
        t, x = 0.0, self.x
        for _ in range(4 * len(self.taut) + 4):
            x_end = self._propagate(x, self.period - t)
            end_mode = self._mode(x_end)
            if np.array_equal(end_mode, self.taut):
                self.x = x_end
                return
            lo, hi = 0.0, self.period - t
            while hi - lo > 1e-10 * self.period:
                mid = 0.5 * (lo + hi)
                if np.array_equal(self._mode(self._propagate(x, mid)), self.taut):
                    lo = mid
                else:
                    hi = mid
            x = self._propagate(x, hi)
            t += hi
            self.mode_switches += 1
            self._set_mode(self._mode(x))
        self.x = x_end

    def _propagate(self, x0: np.ndarray, span: float) -> np.ndarray:
        """The state ``span`` seconds after ``x0`` in the present mode, inputs held."""
        if span <= 0:
            return x0
        a, b = self.system()
        method = self.interval_method()
        self.methods_used.add(method)
        if method == "expm":
            return x0 + self._increment(a @ x0 + b @ self.w, span)
        bw = b @ self.w
        n = self.n
        friction = self.active_friction()
        if friction:
            minv = self._minv
            terms = [(n + j, force * minv[:, j], eps) for j, force, eps, _ in friction]

            def fun(t: float, x: np.ndarray) -> np.ndarray:
                dx = a @ x + bw
                for iv, col, eps in terms:
                    dx[n:2 * n] -= col * math.tanh(x[iv] / eps)
                return dx

            def jac(t: float, x: np.ndarray) -> np.ndarray:
                jm = a.copy()
                for iv, col, eps in terms:
                    jm[n:2 * n, iv] -= col * (1.0 - math.tanh(x[iv] / eps) ** 2) / eps
                return jm
        else:
            def fun(t: float, x: np.ndarray) -> np.ndarray:
                return a @ x + bw
            jac = a
        if method == "LSODA" and not callable(jac):
            const = jac
            jac = lambda t, x: const  # noqa: E731  (scipy's LSODA rejects an array jac)
        calls = [0, 0]

        def bounded(t: float, x: np.ndarray) -> np.ndarray:
            calls[0] += 1
            if calls[0] > MAX_EVALUATIONS_PER_PERIOD:
                raise _TooMuchWork
            return fun(t, x)

        def bounded_jac(t: float, x: np.ndarray) -> np.ndarray:
            calls[1] += 1
            if calls[1] > MAX_JACOBIANS_PER_PERIOD:
                raise _TooMuchWork
            return jac(t, x)
        try:
            sol = scipy.integrate.solve_ivp(bounded, (0.0, span), x0, method=method,
                                            rtol=RTOL, atol=self.atol,
                                            jac=bounded_jac if callable(jac) else jac)
        except _TooMuchWork:
            raise SimulationDiverged(math.nan, f"solve_ivp ({method}) work in one control "
                                               "period (evaluations, Jacobians)",
                                     calls) from None
        if not sol.success:
            raise SimulationDiverged(math.nan, f"solve_ivp ({method})", sol.message)
        self.steps_taken += sol.t.size - 1
        return sol.y[:, -1].copy()
