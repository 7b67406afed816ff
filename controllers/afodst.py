"""``afodst``: the paper's scheme (Sec. 3): adaptive fault observer (eqs. 10-14) -> fault
indicators (eq. 27) -> fuzzy allocation mu (eqs. 31-33) -> dynamic surface control with a
barrier Lyapunov function (eqs. 28-44). See observer.py, allocation.py, dsc.py."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np

from controllers import kernels
from controllers.allocation import allocation
from controllers.allocation import constants as allocation_constants
from controllers.base import DesignModel, Measurements
from controllers.dsc import DscGains, DynamicSurface
from controllers.observer import FaultObserver, ObserverGains

COMPENSATION_RULES = ("efficiency", "share", "full")
# The opt-in step-1 variant "follow" (dsc.py): its gate h is a latch on the
# weaker EMA's estimated torque efficiency eta_hat: h = 0 from the sample eta_hat falls to the
# first value (it cannot track: a dead EMA reads 0-0.06 within 0.5 s on the deep shaft) until
# it is back above the second (recovered), h = 1 otherwise. A weakened EMA keeps h = 1 (60 %
# loss: 0.42 on the deep shaft, 0.25-0.33 on the lab; the lab's dead EMA of condition 4 reads
# 0.17-0.33, the estimate's floor band^2/b1 at its small currents: docs/deep_shaft.md). A
# latch because a dead EMA's estimate wanders up to ~0.2 and h must be exactly 0 while it is
# back-driven: at h = 0.015 (a continuous gate) the healthy carriage still ran the opposite
# way at 0.6 times the dead one's speed. With the "share" or "full" compensation, or without
# the calibrated dead band, eta_hat stays 1 and so does h.
STEP1_GATE_EFFICIENCY = (0.1, 0.5)


@dataclass(frozen=True)
class AfodstGains:
    observer: ObserverGains = field(default_factory=ObserverGains)
    dsc: DscGains = field(default_factory=DscGains)
    indicator_ref: float = 50.0     # rad/s: indicator value that counts as a 'medium' fault
    #                                 (calibrated with the dead band: twin/gains/tuning.py)
    lmi_w: tuple[tuple[float, float], tuple[float, float]] | None = None   # solved W of eq. 15
    # How -f_hat is weighted per EMA (see step): "efficiency" (from the estimated torque
    # efficiency eta_hat), "share" (by the allocation share, min(1, 2 share)) or "full" (the
    # paper's -f_hat unweighted).
    compensation: str = "efficiency"
    efficiency_time_s: float = 0.5    # s: forgetting time of the eta_hat regression
    efficiency_floor: float = 0.3     # eta_hat below which the compensation fades to zero

    @classmethod
    def from_dict(cls, d: dict) -> AfodstGains:
        d = dict(d)
        for part in ("observer", "dsc"):
            if not isinstance(d.get(part, {}), dict):
                raise ValueError(f"{part} must be a table of gains (got {d[part]!r})")
        obs = ObserverGains(**{k: tuple(v) if isinstance(v, list) else v
                               for k, v in d.pop("observer", {}).items()})
        dsc = DscGains(**d.pop("dsc", {}))
        w = d.pop("lmi_w", None)
        if "share_weighted_compensation" in d:      # the gains files' former flag
            d["compensation"] = "share" if d.pop("share_weighted_compensation") else "full"
        return cls(observer=obs, dsc=dsc, lmi_w=tuple(map(tuple, w)) if w else None, **d)

    def __post_init__(self) -> None:
        if self.compensation not in COMPENSATION_RULES:
            raise ValueError(f"compensation must be one of {', '.join(COMPENSATION_RULES)} "
                             f"(got {self.compensation!r})")
        if not (self.efficiency_time_s > 0 and 0 < self.efficiency_floor <= 1):
            raise ValueError("efficiency_time_s must be > 0 and efficiency_floor in (0, 1]")

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)


class AfodstControl:
    name = "afodst"
    brakes_on = False
    telemetry_keys = {"fault_indicator": 2, "allocation_mu": 1, "fault_estimate": 2,
                      "efficiency_estimate": 2,
                      "speed_estimate": 2, "speed_reference": 2, "speed_tracking_error": 2}

    def __init__(self, model: DesignModel, gains: AfodstGains | None = None,
                 compiled: bool | None = None):
        """``compiled``: step with the compiled form (``controllers.kernels``, the same
        numbers ~10x faster; default: where numba is installed) or as Python
        (:meth:`step_python`). The compiled form keeps its state in :attr:`state`: the
        ``observer`` and ``dsc`` objects then hold the design only."""
        self.m = model
        self.g = g = gains or AfodstGains()
        w = np.array(g.lmi_w) if g.lmi_w is not None else None
        self.observer = FaultObserver(model, g.observer, w)
        self.dsc = DynamicSurface(model, g.dsc)
        # the weight rule's constants (see _weights_of)
        self._weight_constants = (g.compensation, g.observer.indicator_deadband, self.dsc.b1,
                                  model.sample_period_s / g.efficiency_time_s,
                                  g.efficiency_floor)
        self._telemetry: dict[str, float | np.ndarray] = {}
        self.compiled = kernels.COMPILED if compiled is None else bool(compiled)
        self.constants = self._kernel_constants()
        self.state = np.zeros(kernels.AFODST_STATE)
        self.telemetry_buffer: np.ndarray | None = (np.zeros(kernels.AFODST_TELEMETRY)
                                                    if self.compiled else None)
        self.output = np.zeros(2)                # the compiled form's currents (reused)
        self.reset()

    def fused_kind(self) -> str | None:
        """"afodst" where the sampled loop may run this step compiled inside its own
        compiled sample (twin.plant.fused): the compiled form, with this class's step."""
        return "afodst" if (self.compiled and type(self).step is AfodstControl.step and
                            "step" not in vars(self)) else None

    def _kernel_constants(self) -> np.ndarray:
        """The constants of the compiled step, ``kernels.AFODST_CONSTANTS`` order: the same
        values the Python form unpacks."""
        rule, band, b1, a, ef = self._weight_constants
        values = (*self.observer.constants(), *self.dsc.constants(), self.g.indicator_ref,
                  kernels.RULE_CODES[rule], band, b1, a, ef, *STEP1_GATE_EFFICIENCY,
                  *allocation_constants(), 2.0)
        if len(values) != len(kernels.AFODST_CONSTANTS):
            raise RuntimeError("the compiled AFODST's constants do not match its layout")
        return np.array(values, dtype=float)

    @property
    def mu(self) -> float:
        """The allocation's last left share (the compiled form's state, or the Python's)."""
        return float(self.state[kernels.MU]) if self.compiled else self._mu

    @property
    def eta_hat(self) -> list[float]:
        """The last estimated torque efficiency per EMA (see :meth:`_compensation_weights`)."""
        return self.state[kernels.ETA:kernels.ETA + 2].tolist() if self.compiled \
            else list(self._eta_hat)

    @property
    def telemetry(self) -> dict[str, float | np.ndarray]:
        """The last step's telemetry (``telemetry_keys``)."""
        b = self.telemetry_buffer
        if b is None:
            return self._telemetry
        return {"fault_indicator": tuple(b[0:2].tolist()), "allocation_mu": float(b[2]),
                "fault_estimate": b[3:5].tolist(), "efficiency_estimate": tuple(b[5:7].tolist()),
                "speed_estimate": b[7:9].tolist(), "speed_reference": tuple(b[9:11].tolist()),
                "speed_tracking_error": tuple(b[11:13].tolist())}

    def reset(self) -> None:
        s = self.state
        s[:] = 0.0
        s[kernels.MU] = 0.5
        s[kernels.ETA:kernels.ETA + 2] = 1.0
        if self.telemetry_buffer is not None:
            self.telemetry_buffer[:] = 0.0
        self.observer.reset()
        self.dsc.reset()
        self._mu = 0.5
        self._eta_hat = [1.0, 1.0]
        self._eta_num = [0.0, 0.0]
        self._eta_den = [0.0, 0.0]
        self._u_prev: list[float] | None = None
        self._cannot_track = False      # the latch of the opt-in step-1 variant's gate

    def _compensation_weights(self, current: np.ndarray) -> tuple[float, float]:
        """The weight of -f_hat per EMA. The paper adds -f_hat to each EMA's current. For an
        efficiency loss z_mulf that is a geometric series u/(1 - z_mulf): right for a partial
        loss, but for a dead EMA it drives the current to the limit and kicks when torque
        returns.

        "efficiency": weight min(1, eta_hat / efficiency_floor), eta_hat the EMA's estimated
        torque efficiency (produced over commanded torque). The observer's model is
        z2' = b1 u - b3 F - b2 z2 + f, so an efficiency loss shows as f = -z_mulf b1 u and
        eta = 1 + f / (b1 u). eta_hat is its least-squares fit over a forgetting time:
        1 + <f_x u> / (<b1 u^2> + band^2 / b1), with f_x the residual where it exceeds the
        friction dead band and 0 where it does not (a residual inside the friction bound
        F_c/J_hs is no evidence, observer.py; subtracting the band instead biased a dead
        EMA's estimate to 0.2-0.3 and cost the campaign's dead-EMA case 5.3 % against 2.5 %), and
        the regulariser band^2 / b1 = b1 i_c^2, i_c = band / b1 the current that makes the
        friction torque: while the current stays below it eta_hat stays near 1. A weakened
        EMA that must still hold its load keeps its full compensation (deep shaft); a dead
        one is compensated less (lab condition 4; measured in docs/deep_shaft.md). The estimate
        needs the calibrated dead band: without it (``indicator_deadband`` 0, the hand
        design before calibration) a healthy EMA in stick reads as faulty (observer.py), and
        the rule falls back to "share".

        "share": weight min(1, 2 share) by the allocation share: full while mu = 0.5, fading
        on an EMA the allocation has written off. Measured cost: where an EMA must hold a load
        torque well above its friction (deep shaft, 13 N m against 2 N m) it starves a merely
        weakened EMA (docs/deep_shaft.md). "full": the paper's -f_hat."""
        return self._weights_of(current.tolist())

    def _weights_of(self, current: list[float]) -> tuple[float, float]:
        """:meth:`_compensation_weights` with the measured currents as a list of floats. The
        clamps are comparisons: builtin min/max cost ~0.3 us a call here, and
        ``1.0 if 1.0 < x else x`` is what min(x, 1.0) returns for every float (min keeps its
        first argument unless a later one is smaller)."""
        rule, band, b1, a, ef = self._weight_constants
        if rule == "full":
            return 1.0, 1.0
        if rule == "share" or not band > 0:
            s1, s2 = 2.0 * self._mu, 2.0 * (1.0 - self._mu)
            return (s1 if s1 < 1.0 else 1.0), (s2 if s2 < 1.0 else 1.0)   # min(1.0, s)
        u_prev = self._u_prev or current   # the current held over the last sample
        floor = band * band / b1
        fault, nums, dens = self.observer.fault, self._eta_num, self._eta_den
        eta_hat = self._eta_hat
        weights = []
        for i in range(2):
            f = fault[i][1]
            fx = f if abs(f) > band else 0.0
            u, num, den = u_prev[i], nums[i], dens[i]
            nums[i] = num = num + a * (fx * u - num)
            dens[i] = den = den + a * (b1 * u * u - den)
            eta = 1.0 + num / (den + floor)
            eta = 0.0 if eta < 0.0 else eta                    # min(max(eta, 0.0), 1.0)
            eta = 1.0 if 1.0 < eta else eta
            eta_hat[i] = eta
            q = eta / ef
            weights.append(q if q < 1.0 else 1.0)              # min(1.0, eta / floor)
        self._u_prev = current
        return weights[0], weights[1]

    def step(self, t: float, y: Measurements) -> np.ndarray:
        if not self.compiled:
            return self.step_python(t, y)
        out = self.output
        kernels.afodst_step(self.state, self.constants, Measurements.rows(y), out,
                            self.telemetry_buffer)
        return out

    def step_python(self, t: float, y: Measurements) -> np.ndarray:
        """The step as Python: the readable reference of the compiled form."""
        # scalar form: each measurement is converted to floats once (a numpy call on a
        # 2-vector costs ~1 us in the loop, where physics steps evict the caches)
        obs, dsc = self.observer, self.dsc
        speeds, forces = y.motor_speed_rad_s.tolist(), y.ema_force_n.tolist()
        currents = y.current_a.tolist()
        obs.update_of(y.motor_angle_rad.tolist(), speeds, currents, forces)
        indicator = obs.indicator
        self._mu = mu = allocation(indicator, self.g.indicator_ref)
        t1, t2 = y.tension_n.tolist()
        d_f = t1 - t2
        if not dsc.follow:
            dsc.virtual_speeds(d_f, y.carriage_velocity_m_s, mu)
        else:                     # the opt-in step-1 variant (dsc.py); gate: last sample's eta_hat
            e1, e2 = self._eta_hat
            lo, hi = STEP1_GATE_EFFICIENCY
            weakest = e1 if e1 < e2 else e2
            if weakest <= lo:
                self._cannot_track = True
            elif weakest >= hi:
                self._cannot_track = False
            health = 0.0 if self._cannot_track else 1.0
            dsc.virtual_speeds(d_f, y.carriage_velocity_m_s, mu, y.carriage_position_m,
                               health, 0 if e1 < e2 else 1)
        fault = obs.fault
        f_hat = [fault[0][1], fault[1][1]]                     # = obs.fault_estimate
        w1, w2 = self._weights_of(currents)
        u = dsc.currents_of(speeds, forces, [-w1 * f_hat[0], -w2 * f_hat[1]])
        zhat = obs.zhat
        tel = self._telemetry
        tel["fault_indicator"] = tuple(indicator)          # snapshots: updated in place
        tel["allocation_mu"] = mu
        tel["fault_estimate"] = f_hat
        tel["efficiency_estimate"] = tuple(self._eta_hat)
        tel["speed_estimate"] = [zhat[0][1], zhat[1][1]]   # = obs.speed_estimate
        tel["speed_reference"] = tuple(dsc.zbar)
        tel["speed_tracking_error"] = tuple(dsc.e2)
        return u
