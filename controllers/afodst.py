"""``afodst``: the paper's scheme (Sec. 3): adaptive fault observer (eqs. 10-14) -> fault
indicators (eq. 27) -> fuzzy allocation mu (eqs. 31-33) -> dynamic surface control with a
barrier Lyapunov function (eqs. 28-44). See observer.py, allocation.py, dsc.py."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np

from controllers.allocation import allocation
from controllers.base import DesignModel, Measurements
from controllers.dsc import DscGains, DynamicSurface
from controllers.observer import FaultObserver, ObserverGains


@dataclass(frozen=True)
class AfodstGains:
    observer: ObserverGains = field(default_factory=ObserverGains)
    dsc: DscGains = field(default_factory=DscGains)
    indicator_ref: float = 50.0     # rad/s: indicator value that counts as a 'medium' fault
    #                                 (calibrated with the dead band: twin/gains/tuning.py)
    lmi_w: tuple[tuple[float, float], tuple[float, float]] | None = None   # solved W of eq. 15
    share_weighted_compensation: bool = True   # False: the paper's full -f_hat (see step)

    @classmethod
    def from_dict(cls, d: dict) -> AfodstGains:
        d = dict(d)
        obs = ObserverGains(**{k: tuple(v) if isinstance(v, list) else v
                               for k, v in d.pop("observer", {}).items()})
        dsc = DscGains(**d.pop("dsc", {}))
        w = d.pop("lmi_w", None)
        return cls(observer=obs, dsc=dsc, lmi_w=tuple(map(tuple, w)) if w else None, **d)

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)


class AfodstControl:
    name = "afodst"
    brakes_on = False
    telemetry_keys = {"fault_indicator": 2, "allocation_mu": 1, "fault_estimate": 2,
                      "speed_estimate": 2, "speed_reference": 2, "speed_tracking_error": 2}

    def __init__(self, model: DesignModel, gains: AfodstGains | None = None):
        self.m = model
        self.g = g = gains or AfodstGains()
        w = np.array(g.lmi_w) if g.lmi_w is not None else None
        self.observer = FaultObserver(model, g.observer, w)
        self.dsc = DynamicSurface(model, g.dsc)
        self.telemetry: dict[str, float | np.ndarray] = {}
        self.reset()

    def reset(self) -> None:
        self.observer.reset()
        self.dsc.reset()
        self.mu = 0.5

    def step(self, t: float, y: Measurements) -> np.ndarray:
        obs = self.observer
        obs.update(y.motor_angle_rad, y.motor_speed_rad_s, y.current_a, y.ema_force_n)
        self.mu = allocation(obs.indicator, self.g.indicator_ref)
        t1, t2 = y.tension_n.tolist()
        d_f = t1 - t2
        self.dsc.virtual_speeds(d_f, y.carriage_velocity_m_s, self.mu)
        f_hat = [obs.fault[0][1], obs.fault[1][1]]             # = obs.fault_estimate
        # The paper adds -f_hat to each EMA's current. For an efficiency loss z_mulf that is a
        # geometric series u/(1 - z_mulf): fine for partial loss, but for a dead EMA it drives
        # the current to the limit and kicks when torque returns. The compensation is weighted
        # by the EMA's allocation share, min(1, 2 share): full (as the paper) while mu = 0.5,
        # fading on an EMA the allocation has written off. Measured cost: where an EMA must
        # hold a load torque well above its friction (deep shaft, 13 N m against 2 N m) the
        # fading also starves a merely weakened EMA (docs/deep_shaft.md).
        if self.g.share_weighted_compensation:
            w1, w2 = min(1.0, 2.0 * self.mu), min(1.0, 2.0 * (1.0 - self.mu))
        else:
            w1 = w2 = 1.0
        u = self.dsc.currents(y.motor_speed_rad_s, y.ema_force_n,
                              [-w1 * f_hat[0], -w2 * f_hat[1]])
        tel = self.telemetry
        tel["fault_indicator"] = tuple(obs.indicator)      # snapshots: updated in place
        tel["allocation_mu"] = self.mu
        tel["fault_estimate"] = f_hat
        tel["speed_estimate"] = obs.speed_estimate
        tel["speed_reference"] = tuple(self.dsc.zbar)
        tel["speed_tracking_error"] = tuple(self.dsc.e2)
        return u
