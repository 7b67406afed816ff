"""The one parameter set from which both the MJCF twin and the analytic ODE are built.

Every field carries its SI unit in its name and, in its metadata, a one-line source or reason
(``P`` = the paper, Chen et al. 2022 Sec. 4; ``D`` = derived from the paper's data; ``A`` =
assumed, with the reason). Two presets: ``lab`` (the authors' xPC rig) and ``deep-shaft``
(a full-scale Blair hoist). ``hoist-twin params`` prints the resolved set.

Every field also has a plausible range (``low``/``high`` in its metadata, the ``range`` column
of the parameter table): a value outside it is refused as bad input naming the field. The
ranges are plausibility limits, not design limits: they enclose both presets with one to three
decades of margin, and stop at physical limits where there are some (a fraction in [0, 1], an
angle in (0, 90] deg, no winder faster than ~20 m/s, no shaft deeper than ~4 km, the Nyquist
band of the 1 kHz sampling). A combination of values each inside its range can still be refused
before a run (:func:`validate` here; the physics step, step count and memory a run would need
in ``twin.sim.runner.check_run``).

Sign conventions (SPEC Sec. 2-3): carriage displacement ``d_s`` and rope-end displacement
``d_cn`` are positive up; rope stretches are positive in tension; side 1 = left, 2 = right.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from controllers.base import DesignModel
from twin.errors import BadInput


def _f(default: float, source: str, *, low: float | None = 0.0, strict: bool = True,
       high: float | None = None, zero: bool = False) -> Any:
    """A float field with its source and plausible range: ``low < x`` if ``strict``, else
    ``low <= x``; ``x <= high``; ``zero``: 0 is accepted too (it means "choose for me")."""
    return field(default=default, metadata={"source": source, "low": low, "strict": strict,
                                            "high": high, "zero": zero})


def _i(default: int, source: str, *, low: int = 0, high: int | None = None) -> Any:
    """An integer field with its source and range ``low <= x <= high``."""
    return field(default=default, metadata={"source": source, "low": low, "strict": False,
                                            "high": high, "int": True})


@dataclass(frozen=True)
class PlantParams:
    """Resolved plant parameters, SI units. Defaults are the ``lab`` preset."""

    # --- environment and discretization -------------------------------------------------
    gravity_m_s2: float = _f(9.81, "standard gravity", low=1.0, strict=False, high=30.0)
    rope_segments: int = _i(1, "A: N tendon segments per vertical span (the catenary gets "
                               "the same segment length); N = 1 is exactly SPEC Sec. 2",
                            low=1, high=128)
    timestep_s: float = _f(0.0, "A: physics step; 0 = choose from the highest segment "
                                "frequency (omega_max dt <= 0.25) and the damping between "
                                "MuJoCo's kinematic trees (docs/validation.md)",
                           low=1e-7, strict=False, high=0.1, zero=True)
    control_period_s: float = _f(1e-3, "P: the xPC target samples at 1 kHz",
                                 low=1e-4, strict=False, high=0.1)

    # --- rope -----------------------------------------------------------------------------
    rope_linear_density_kg_m: float = _f(0.004, "P: rho_wr = 0.004 kg/m",
                                         low=1e-4, strict=False, high=50.0)
    rope_ea_n: float = _f(2e6, "P: EA = 2e6 N", low=1e3, strict=False, high=1e10)
    rope_damping_time_s: float = _f(2e-5, "A: Kelvin-Voigt c = tau EA/l; ~1-2 % damping of the "
                                          "rig's 1-2 krad/s rope modes (wire-rope hysteresis)",
                                    strict=False, high=0.1)
    rope_mass_lumping: float = _f(0.0, "A: element mass between consistent (0) and lumped (1); "
                                       "0.5 (mixed) cancels the leading dispersion error of "
                                       "linear elements; 0 at N = 1 is SPEC's eqs (4)-(6)",
                                  strict=False, high=1.0)
    rope_ea_mismatch: float = _f(0.0, "A: right rope EA = (1 + x) left EA (e.g. another rope "
                                      "batch or wear); 0 = identical ropes",
                                 low=-0.5, strict=False, high=0.5)
    rope_density_mismatch: float = _f(0.0, "A: right rope mass per metre = (1 + x) left",
                                      low=-0.5, strict=False, high=0.5)
    rope_length_mismatch_m: float = _f(0.0, "A: the right unstretched vertical rope is this "
                                            "much longer (cappel or splice position); "
                                            "negative = shorter", low=-10.0, strict=False,
                                       high=10.0)
    vertical_rope_length_m: float = _f(2.5, "A: lab headgear height above the skip at t = 0",
                                       low=0.1, strict=False, high=4000.0)
    catenary_length_m: float = _f(1.5, "A: drum-to-sheave span of a bench rig",
                                  low=0.1, strict=False, high=500.0)
    catenary_angle_deg: float = _f(45.0, "P: theta_qx = 45 deg", high=90.0)

    # --- drum and winding disturbance ----------------------------------------------------
    drum_radius_m: float = _f(0.1, "A: bench-rig drum, 200 mm diameter",
                              low=0.01, strict=False, high=10.0)
    drum_radius_mismatch: float = _f(1e-4, "A: eps_r, a 10 um groove-radius difference",
                                     low=-0.1, strict=False, high=0.1)
    drum_inertia_kg_m2: float = _f(1.0, "A: drum shell plus hoist motor reflected through its "
                                        "gearbox", low=1e-3, strict=False, high=1e8)
    drum_servo_bandwidth_hz: float = _f(20.0, "A: stiff hoist speed servo (PD, zeta 0.7)",
                                        low=0.01, strict=False, high=200.0)
    crossover_bump_m: float = _f(2e-5, "A: per-revolution rope-crossover length bump "
                                       "(peak-to-peak), phase-shifted between grooves",
                                 strict=False, high=0.05)
    winding_noise_m: float = _f(5e-6, "A: rms of the seeded band-limited winding length noise",
                                strict=False, high=0.05)
    winding_noise_low_hz: float = _f(0.5, "A: lower edge of the winding noise band", high=100.0)
    winding_noise_high_hz: float = _f(5.0, "A: upper edge of the winding noise band", high=500.0)
    drum_turns_per_layer: float = _f(0.0, "A: turns per winding layer (multi-layer Blair "
                                          "drum); 0 = a single layer", strict=False,
                                     high=1000.0)
    layer_rise_m: float = _f(0.0, "A: winding-radius rise per layer, ~0.87 rope diameters "
                                  "for close-packed layers", strict=False, high=1.0)
    layer_phase_turns: float = _f(0.0, "A: the right compartment changes layer this many "
                                       "turns after the left", low=-1000.0, strict=False,
                                  high=1000.0)
    hoist_start_s: float = _f(0.5, "A: the drum starts after a short rest",
                              strict=False, high=3600.0)
    hoist_distance_m: float = _f(1.0, "A: skip travel of one lab run (negative: lowering)",
                                 low=-4000.0, strict=False, high=4000.0)
    hoist_speed_m_s: float = _f(0.1, "A: lab cruise speed", low=1e-3, strict=False, high=25.0)
    hoist_accel_m_s2: float = _f(0.1, "A: lab acceleration and deceleration",
                                 low=1e-3, strict=False, high=10.0)

    # --- headgear sheave, carriage, EMA ----------------------------------------------------
    sheave_radius_m: float = _f(0.03, "P: r_s = 0.03 m", low=5e-3, strict=False, high=5.0)
    sheave_inertia_kg_m2: float = _f(0.005, "P: J_s = 0.005 kg m^2",
                                     low=1e-7, strict=False, high=1e6)
    carriage_mass_kg: float = _f(2.0, "A: m_s, sheave + bearing block + slider of the rig",
                                 low=0.01, strict=False, high=1e6)
    ema_stiffness_n_m: float = _f(2e6, "A: k_ema, small ball screw + support bearings",
                                  low=1e3, strict=False, high=1e11)
    ema_damping_n_s_m: float = _f(200.0, "A: ~5 % structural damping of the carriage mode",
                                  strict=False, high=1e8)
    carriage_stroke_m: float = _f(0.0, "A: end stops (buffers on the guide frame) at d_s = "
                                       "+-this; 0 = no end stops, as in the paper's model",
                                  strict=False, high=100.0)
    end_stop_stiffness_n_m: float = _f(2e6, "A: buffer stiffness, as stiff as the EMA's screw "
                                            "and supports (k_ema); elastic (the EMA link's "
                                            "damping still acts); used with carriage_stroke_m",
                                       low=1e3, strict=False, high=1e11)
    motor_inertia_kg_m2: float = _f(4e-5, "A: J_hs, 400 W servo rotor (~2.6e-5) + gearbox input",
                                    low=1e-7, strict=False, high=100.0)
    motor_damping_n_m_s_rad: float = _f(1e-3, "A: B_hs, motor + gearbox viscous drag",
                                        strict=False, high=100.0)
    motor_pole_pairs: int = _i(4, "P: p = 4", low=1, high=64)
    motor_flux_wb: float = _f(0.32, "P: psi_f = 0.32 Wb", low=1e-3, strict=False, high=20.0)
    motor_inductance_h: float = _f(2.8e-3, "P: L_d = L_q = 2.8 mH (enters only via the lag)",
                                   low=1e-6, strict=False, high=1.0)
    current_loop_time_s: float = _f(5e-4, "A: first-order current-loop lag, ~300 Hz bandwidth "
                                          "with L = 2.8 mH", low=1e-6, strict=False, high=0.1)
    current_limit_a: float = _f(3.0, "A: i_max, peak current of a 400 W servo drive",
                                low=0.01, strict=False, high=1e4)
    gearbox_ratio: float = _f(0.1, "P: gearbox 1:10 (output/input speed)",
                              low=1e-4, strict=False, high=1.0)
    screw_lead_m_rad: float = _f(5e-3 / (2 * math.pi), "A: z_bc, 5 mm ball-screw lead per rev",
                                 low=1e-5, strict=False, high=0.1)
    drivetrain_friction_n_m: float = _f(0.1, "A: Coulomb drag at the motor shaft: 1:10 size-60 "
                                              "planetary no-load torque ~0.07 + servo motor "
                                              "~0.02 + screw preload ~0.01 N m",
                                        strict=False, high=1e4)
    brake_damping_n_m_s_rad: float = _f(1e5, "A: holding brake modelled as a viscous lock; "
                                             "creep = torque/this",
                                        low=1.0, strict=False, high=1e10)

    # --- rope end, tension link, skip -----------------------------------------------------
    attachment_mass_kg: float = _f(0.5, "A: m_cn, rope clamp + S-type load cell + shackles",
                                   low=1e-3, strict=False, high=1e5)
    link_stiffness_n_m: float = _f(1e6, "A: k_cn, S-type 50 kg load cell + shackle",
                                   low=1e3, strict=False, high=1e11)
    link_damping_n_s_m: float = _f(70.0, "A: ~5 % damping of the attachment mode",
                                   strict=False, high=1e8)
    skip_mass_kg: float = _f(3.62, "D: 2 x 17.76 N / g; mean tension 0.927 N / 5.22 % "
                                   "(paper Sec. 4)", low=0.01, strict=False, high=2e5)
    skip_inertia_kg_m2: float = _f(0.039, "A: J_k of a 0.2 m x 0.3 m box of mass m_k",
                                   low=1e-6, strict=False, high=1e8)
    rope_spacing_m: float = _f(0.2, "A: b, lateral distance of the two rope attachments",
                               low=0.01, strict=False, high=10.0)
    guide_stiffness_n_m_rad: float = _f(500.0, "A: k_g, rubber-tyred guide rollers "
                                              "(2 k_roll (h/2)^2)", strict=False, high=1e10)
    guide_damping_n_m_s_rad: float = _f(1.0, "A: c_g, ~10 % damping of the roll mode",
                                        strict=False, high=1e8)
    guide_friction_n: float = _f(0.0, "A: Coulomb guide friction (off on the rig: rollers)",
                                 strict=False, high=1e6)
    guide_viscous_n_s_m: float = _f(2.0, "A: viscous guide drag", strict=False, high=1e7)
    guide_rolling_n: float = _f(0.0, "A: rolling resistance of the roller guides (roller "
                                     "preload x rolling coefficient, summed), N, opposing the "
                                     "skip's motion", strict=False, high=1e6)
    skip_drag_area_m2: float = _f(0.0, "A: aerodynamic C_d A of the conveyance in its shaft "
                                       "compartment (blockage included), m^2; drag "
                                       "1/2 rho_air C_d A v|v|", strict=False, high=100.0)
    air_density_kg_m3: float = _f(1.2, "standard air; ~1.4 at 2 km depth (auto-compression)",
                                  high=3.0)
    adaptive_timestep: int = _i(0, "A: 1 = re-choose the MuJoCo step as the ropes' lengths "
                                   "change (both bounds of timestep_s at every sample); 0 = one "
                                   "step for the shortest rope of the run", high=1)
    load_offset_m: float = _f(0.0, "A: e_k, lateral load offset toward the right rope",
                              low=-5.0, strict=False, high=5.0)

    # --- sensors --------------------------------------------------------------------------
    tension_noise_n: float = _f(0.0, "A: rms load-cell noise (off by default)",
                                strict=False, high=1e6)
    encoder_counts_per_rev: int = _i(0, "A: encoder quantization, 0 = ideal", high=2**30)

    # --- not a physical parameter: the preset these values started from -------------------
    preset_name: str = field(default="lab", metadata={"meta": True})

    # ------------------------------------------------------------------------------------
    @property
    def sin_qx(self) -> float:
        return math.sin(math.radians(self.catenary_angle_deg))

    @property
    def peak_torque_n_m(self) -> float:
        """The drive's peak torque K_t i_max, N m."""
        return self.torque_constant_n_m_a * self.current_limit_a

    @property
    def torque_constant_n_m_a(self) -> float:
        """1.5 p psi_f: q-axis current to torque (SPEC Sec. 4)."""
        return 1.5 * self.motor_pole_pairs * self.motor_flux_wb

    @property
    def transmission_m_rad(self) -> float:
        """z_bc z_gb: nut travel per motor radian."""
        return self.screw_lead_m_rad * self.gearbox_ratio

    @property
    def drum_radii_m(self) -> tuple[float, float]:
        return (self.drum_radius_m, self.drum_radius_m * (1.0 + self.drum_radius_mismatch))

    @property
    def conveyance_weight_n(self) -> float:
        return self.skip_mass_kg * self.gravity_m_s2

    def replace(self, **changes: Any) -> PlantParams:
        return resolve_overrides(self, changes, prefix="")

    def as_dict(self) -> dict[str, Any]:
        """The physical parameters by name (what ``hoist-twin params`` prints)."""
        return {name: getattr(self, name) for name in FIELDS}


DEEP_SHAFT = PlantParams(
    preset_name="deep-shaft",
    rope_segments=16,
    timestep_s=0.0,
    rope_linear_density_kg_m=7.5,        # issue: a 45 mm rope weighs ~7-8 kg/m
    rope_ea_n=8.7e7,                     # 45 mm rope: metallic area ~8.7e-4 m^2, E ~100 GPa
    rope_damping_time_s=2e-3,            # ~1 % at the 5-10 rad/s rope modes of a 1.5 km rope
    vertical_rope_length_m=1500.0,       # issue: rope length 1000-2000 m
    catenary_length_m=75.0,              # headframe ~55 m high, winder house ~50 m away
    catenary_angle_deg=45.0,
    drum_radius_m=3.55,                  # South Deep: 7.1 m drums
    drum_radius_mismatch=2e-4,           # 0.7 mm radius difference from uneven groove wear
    drum_inertia_kg_m2=1.0e6,            # ~80 t shell at 3.55 m plus reflected motors
    drum_servo_bandwidth_hz=2.0,         # winder speed loop
    crossover_bump_m=5e-3,               # rope-diameter-scale crossover bump
    winding_noise_m=1e-3,
    winding_noise_low_hz=0.05,
    winding_noise_high_hz=1.0,
    hoist_start_s=0.5,
    hoist_distance_m=1400.0,             # full trip over a 1.5 km rope
    hoist_speed_m_s=18.0,                # issue: drum winders reach ~18 m/s
    hoist_accel_m_s2=1.0,                # typical winder acceleration
    sheave_radius_m=2.85,                # D/d ~ 125 for a 45 mm rope
    sheave_inertia_kg_m2=6.0e4,          # ~15 t sheave, 0.5 m r^2 scaled for a spoked wheel
    carriage_mass_kg=25000.0,            # sheave + bearings + carriage
    ema_stiffness_n_m=2e8,               # heavy screw jack + frame
    ema_damping_n_s_m=2.2e5,             # ~5 % of the carriage mode
    end_stop_stiffness_n_m=2e8,          # as k_ema (no end stops unless carriage_stroke_m > 0)
    motor_inertia_kg_m2=0.05,            # 30 kW class PMSM
    motor_damping_n_m_s_rad=0.05,
    motor_pole_pairs=4,
    motor_flux_wb=1.0,
    motor_inductance_h=5e-3,
    current_loop_time_s=1e-3,
    current_limit_a=80.0,
    gearbox_ratio=0.02,                  # 1:50 planetary
    screw_lead_m_rad=0.02 / (2 * math.pi),
    brake_damping_n_m_s_rad=1e6,
    drivetrain_friction_n_m=2.0,         # ~2 % of a ~100 N m drive's rated torque
    attachment_mass_kg=500.0,            # cappel + suspension gear + load pin
    link_stiffness_n_m=1e8,              # suspension gear
    link_damping_n_s_m=2.2e4,            # ~5 % of the attachment mode
    skip_mass_kg=25000.0,                # skip + payload; rope mass 2 x 11 t is comparable
    skip_inertia_kg_m2=4.8e5,            # 2 m x 15 m skip body of 25 t
    rope_spacing_m=0.6,
    guide_stiffness_n_m_rad=3.6e7,       # rollers k ~5e5 N/m at +-6 m
    guide_damping_n_m_s_rad=3e5,
    guide_friction_n=0.0,
    guide_viscous_n_s_m=0.0,             # replaced by the guide law below (was 2e3: 36 kN
                                         # at 18 m/s, 15 % of the conveyance weight)
    guide_rolling_n=1500.0,              # 12 polyurethane rollers, ~3 kN preload each,
                                         # rolling coefficient ~0.04
    skip_drag_area_m2=6.0,               # C_d ~1.7 on a 2 m x 1.8 m skip section in a
                                         # close-fitting compartment: 1.2 kN at 18 m/s
    adaptive_timestep=1,
    rope_mass_lumping=0.5,               # mixed mass: waves at the right speed
    load_offset_m=0.0,
)

PRESETS: dict[str, PlantParams] = {"lab": PlantParams(), "deep-shaft": DEEP_SHAFT}

FIELDS = {f.name: f for f in dataclasses.fields(PlantParams) if not f.metadata.get("meta")}


def preset(name: str, **overrides: Any) -> PlantParams:
    """The parameter set of preset ``name`` (``lab`` or ``deep-shaft``) with ``overrides``
    (any field by name, validated as in a scenario's ``[plant_overrides]``).

    >>> p = preset("lab", load_offset_m=0.002)
    >>> p.skip_mass_kg, p.load_offset_m
    (3.62, 0.002)
    """
    if not isinstance(name, str) or name not in PRESETS:
        raise BadInput("preset", f"unknown preset {name!r} (choose from "
                                 f"{', '.join(PRESETS)})")
    base = PRESETS[name]
    return resolve_overrides(base, overrides, prefix="") if overrides else base


def require_params(p: Any, field: str = "params") -> PlantParams:
    """``p`` if it is a valid parameter set, else BadInput naming ``field``."""
    if not isinstance(p, PlantParams):
        raise BadInput(field, f"must be a PlantParams, e.g. twin.preset('lab') (got "
                              f"{type(p).__name__})")
    validate(p, prefix=f"{field}.")
    return p


def design_model(p: PlantParams) -> DesignModel:
    """The nominal numbers a controller is designed with (``controllers.DesignModel``), from
    the parameter set: the designer's model, not the plant's truth under faults.

    >>> design_model(preset("lab")).torque_constant_n_m_a
    1.92
    """
    require_params(p)
    return DesignModel(
        torque_constant_n_m_a=p.torque_constant_n_m_a,
        motor_inertia_kg_m2=p.motor_inertia_kg_m2,
        motor_damping_n_m_s_rad=p.motor_damping_n_m_s_rad,
        transmission_m_rad=p.transmission_m_rad,
        ema_stiffness_n_m=p.ema_stiffness_n_m,
        sin_qx=p.sin_qx,
        current_limit_a=p.current_limit_a,
        sample_period_s=p.control_period_s)


def range_text(name: str) -> str:
    """The accepted values of field ``name``, e.g. ``[0.01, 1e+06]`` or ``0 or [1e-07, 0.1]``."""
    meta = FIELDS[name].metadata
    low, high = meta.get("low"), meta.get("high")
    fmt = "{:d}" if meta.get("int") else "{:g}"
    left = "(-inf" if low is None else ("(" if meta.get("strict") else "[") + fmt.format(low)
    right = "inf)" if high is None else fmt.format(high) + "]"
    text = f"{left}, {right}"
    return f"0 or {text}" if meta.get("zero") else text


def _check_value(name: str, value: Any, key: str) -> Any:
    meta = FIELDS[name].metadata
    if meta.get("int"):
        if isinstance(value, bool | np.bool_) or not isinstance(value, numbers.Integral):
            raise BadInput(key, f"must be an integer in {range_text(name)} (got {value!r})")
        value = int(value)
    else:
        if isinstance(value, bool | np.bool_) or not isinstance(value, numbers.Real):
            raise BadInput(key, f"must be a number in {range_text(name)} (got {value!r})")
        value = float(value)
        if not math.isfinite(value):
            raise BadInput(key, f"must be finite, in {range_text(name)} (got {value!r})")
        if meta.get("zero") and value == 0.0:
            return value
    low, high = meta.get("low"), meta.get("high")
    inside = (low is None or (value > low if meta.get("strict") else value >= low)) and \
        (high is None or value <= high)
    if not inside:
        raise BadInput(key, f"must be in {range_text(name)} (got {value!r})")
    return value


def resolve_overrides(base: PlantParams, overrides: dict[str, Any],
                      prefix: str = "plant_overrides.") -> PlantParams:
    """Apply ``overrides`` (names as in ``params``), validating each; BadInput names the key."""
    clean: dict[str, Any] = {}
    for name, value in overrides.items():
        key = f"{prefix}{name}"
        if name not in FIELDS:
            raise BadInput(key, "unknown parameter (see `hoist-twin params`)")
        clean[name] = _check_value(name, value, key)
    params = dataclasses.replace(base, **clean)
    validate(params, prefix)
    return params


MAX_STEPS_PER_SAMPLE = 1000   # physics steps per control period: dt >= 1 us at 1 kHz
MAX_STATIC_STRAIN = 0.02      # rope strain at rest under its top tension (presets: 9e-6, 0.27 %)


def validate(p: PlantParams, prefix: str = "plant_overrides.") -> None:
    """Every field in its range, and the cross-field checks that a single range cannot
    express; BadInput names the field (``prefix`` + name)."""
    for name in FIELDS:
        _check_value(name, getattr(p, name), f"{prefix}{name}")
    if p.winding_noise_high_hz <= p.winding_noise_low_hz:
        raise BadInput(f"{prefix}winding_noise_high_hz", "must exceed winding_noise_low_hz")
    nyquist = 0.5 / p.control_period_s
    if p.winding_noise_high_hz > nyquist:
        raise BadInput(f"{prefix}winding_noise_high_hz", f"must not exceed the Nyquist "
                                                         f"frequency {nyquist:g} Hz of "
                                                         "control_period_s")
    if p.timestep_s > p.control_period_s:
        raise BadInput(f"{prefix}timestep_s", "must not exceed control_period_s")
    ratio = p.control_period_s / p.timestep_s if p.timestep_s > 0 else 1.0
    if p.timestep_s > 0 and abs(ratio - round(ratio)) > 1e-9 * ratio:
        raise BadInput(f"{prefix}timestep_s", f"control_period_s = {p.control_period_s:g} s "
                                              f"is not a whole multiple of {p.timestep_s:g} s")
    if p.timestep_s > p.control_period_s:
        raise BadInput(f"{prefix}timestep_s", "must not exceed control_period_s")
    if p.layer_rise_m > 0 and p.drum_turns_per_layer == 0:
        raise BadInput(f"{prefix}layer_rise_m", "needs drum_turns_per_layer > 0")
    if p.rope_length_mismatch_m <= -p.vertical_rope_length_m:
        raise BadInput(f"{prefix}rope_length_mismatch_m", "must be longer than "
                                                          "-vertical_rope_length_m")
    if ratio > MAX_STEPS_PER_SAMPLE:
        raise BadInput(f"{prefix}timestep_s", f"{p.timestep_s:g} s is {round(ratio)} physics "
                                              f"steps per control period (at most "
                                              f"{MAX_STEPS_PER_SAMPLE}: >= "
                                              f"{p.control_period_s / MAX_STEPS_PER_SAMPLE:g} s)")
    # hoist_distance_m against the rope length is a property of a run's trip, not of the
    # parameter set (a [profile] replaces the trapezoid): twin.plant.profile.check_operations
    share = 0.5 + abs(p.load_offset_m) / p.rope_spacing_m
    top = p.gravity_m_s2 * (share * p.skip_mass_kg + p.attachment_mass_kg +
                            p.rope_linear_density_kg_m * p.vertical_rope_length_m)
    if top / p.rope_ea_n > MAX_STATIC_STRAIN:
        raise BadInput(f"{prefix}rope_ea_n", f"{p.rope_ea_n:g} N stretches the rope "
                                             f"{100 * top / p.rope_ea_n:.3g} % at rest under "
                                             f"its {top:.4g} N top tension (at most "
                                             f"{100 * MAX_STATIC_STRAIN:g} %: steel wire "
                                             "ropes break at ~1.5-2.5 %)")
    if p.guide_friction_n > p.conveyance_weight_n:
        # the skip's own weight could not move it in its guides (rollers: ~1-3 % of it)
        raise BadInput(f"{prefix}guide_friction_n", f"{p.guide_friction_n:g} N exceeds the "
                                                    f"conveyance weight skip_mass_kg * "
                                                    f"gravity_m_s2 = "
                                                    f"{p.conveyance_weight_n:.4g} N")
    peak = p.peak_torque_n_m
    if p.drivetrain_friction_n_m > peak:
        raise BadInput(f"{prefix}drivetrain_friction_n_m", f"{p.drivetrain_friction_n_m:g} N m "
                                                           f"exceeds the drive's peak torque "
                                                           f"K_t i_max = {peak:.4g} N m: the "
                                                           "motor could never turn")
    if not abs(p.load_offset_m) < 0.5 * p.rope_spacing_m:
        # beyond half the spacing one rope would carry more than the whole skip and the
        # other push: a rope cannot push
        raise BadInput(f"{prefix}load_offset_m", f"|{p.load_offset_m:g}| m must be less than "
                                                 f"half rope_spacing_m ({p.rope_spacing_m:g} m)"
                                                 ": the load must hang between the ropes")


def inert_fields(p: PlantParams) -> set[str]:
    """Fields that cannot affect a run of ``p``: an optional feature's parameters while it is
    off (end stops with ``carriage_stroke_m`` = 0). Left out of fingerprints, so a parameter
    set keeps its fingerprint from before the feature existed."""
    return {"carriage_stroke_m", "end_stop_stiffness_n_m"} if p.carriage_stroke_m == 0 else set()


def sources() -> dict[str, str]:
    return {name: f.metadata["source"] for name, f in FIELDS.items()}


def params_markdown(p: PlantParams | None = None) -> str:
    """The parameter table (name, lab, deep-shaft, accepted range, source) for
    models/README.md."""
    lab, deep = PRESETS["lab"], PRESETS["deep-shaft"]
    rows = ["| name | lab | deep-shaft | range | source / reason |", "|---|---|---|---|---|"]
    for name, f in FIELDS.items():
        src = f.metadata["source"].replace("|", "/")
        rows.append(f"| `{name}` | {getattr(lab, name):.6g} | {getattr(deep, name):.6g} | "
                    f"{range_text(name)} | {src} |")
    return "\n".join(rows) + "\n"
