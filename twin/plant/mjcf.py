"""Build the MJCF of the two-rope Blair hoist from a :class:`PlantParams`.

Physics (SPEC Sec. 2-4, N = ``rope_segments`` per span):

* Rope stretches are fixed tendons, linear in the joint coordinates, exactly SPEC's
  ``e_c = r_wd theta_wd - r_s theta_s + d_s sin(theta_qx)`` and
  ``e_v = r_s theta_s + d_s - d_cn`` when N = 1. Each segment's force is a tension-only
  Kelvin-Voigt element (``twin.plant.rope``): a force actuator ``{segment}_force`` on the
  stretch tendon, gear -1 (actuator length -e), affine bias ``biasprm = [-k o, -k, -c]``:
  T = k (e - o) + c e' with k = EA/l_seg, c = tau EA/l_seg, clamped to ``forcerange``
  [0, inf) so that it never pushes.
  (A tendon spring with a two-value ``springlength`` dead band is zero in compression, but
  the tendon's damping still acts there; the clamped actuator switches both.) MuJoCo's
  implicitfast step includes each actuator's velocity derivative c also while it is clamped
  (``mjd_actuator_vel`` does not test the clamp), which only damps the accelerations of a slack
  segment's nodes by h c / m ~ 3e-4 of themselves on the deep shaft (h = the step, m = rho
  l_seg); no force results. The link tendons (load cells) are the same element, and their
  ``actuatorfrc`` sensors ``{side}_load_cell`` read the tension in newtons.
* Rope mass is the consistent (linear-shape) mass of every segment,
  ``rho l (a^2 + a b + b^2)/6 = 1/2 rho l ((a+b)/2)^2 + 1/2 (rho l/12)(a-b)^2``: tendon
  armature ``rho l`` on a "mean" tendon and ``rho l/12`` on the stretch tendon.
  MuJoCo adds tendon armature only between DOFs of one kinematic tree (checked in
  ``tests/test_model.py``), so each side is one chain: carriage slide -> sheave hinge ->
  rope-end slide -> rope nodes. The rope nodes and the rope end carry no body mass (their
  mass is tendon/joint armature), so it does not matter that their frames turn with the
  sheave; their coordinates are material displacements along the rope, as in SPEC.
  The drum is its own tree, so the one cross term between the drum and the first catenary
  node (``rho l_seg r_wd/6``) is dropped; both self terms stay exact. The drum is servo
  driven, so this only removes a force ``rho l_seg r_wd theta_wd''/6`` on that node
  (1e-4 N on the lab rig during the ramps).
* Rope weight and the attachment weight are constant generalized forces applied through
  force tendons (a fixed tendon whose coefficients are the generalized forces, driven by a
  constant-bias actuator), so the exported MJCF carries them.
* EMA: rotor hinge with a current-lag motor (``filterexact``, gear 1.5 p psi_f), screw link
  tendon ``z_bc z_gb theta_hs - d_s`` with stiffness k_ema.
* End stops (``carriage_stroke_m`` > 0): a fixed tendon ``{side}_end_stop`` = d_s with a
  dead-band spring, zero force for |d_s| <= stroke, ``end_stop_stiffness_n_m`` times the
  excess beyond it (an elastic buffer; undamped, because a tendon's damping would act inside
  the band too).
* Skip on guide rails: vertical slide + roll hinge; the tension links are tendons
  ``d_cn(i) - (y_k -+ (b/2) phi_k)``: SPEC Sec. 3's small-angle attachment kinematics.
  The load offset enters as the static moment ``-m_k g e_k`` on the roll joint.
"""

from __future__ import annotations

import dataclasses
import math
from collections import defaultdict
from dataclasses import dataclass

from twin.plant import rope
from twin.plant.params import PlantParams
from twin.plant.rope import SIDES, RopeSegment, catenary_segments

PLACEHOLDER_MASS_KG = 1e-9   # MuJoCo needs a positive body mass; these bodies carry none.


def _g(x: float) -> str:
    return f"{x:.17g}"


Combo = dict[str, float]


def _add(*terms: tuple[float, Combo]) -> Combo:
    out: dict[str, float] = defaultdict(float)
    for scale, combo in terms:
        for joint, coef in combo.items():
            out[joint] += scale * coef
    return {j: c for j, c in out.items() if c != 0.0}


@dataclass(frozen=True)
class BuildOptions:
    """``drum_held`` removes the drum DOF and ``rotors_held`` the EMA rotor DOFs (SPEC's
    'drum held, brakes on' linearization); the removed coordinates are fixed at zero."""

    drum_held: bool = False
    rotors_held: bool = False
    stops_engaged: bool = False      # end-stop springs about d_s = 0: omega_max's upper bound


FREE = BuildOptions()


def rope_segments(p: PlantParams, opts: BuildOptions = FREE) -> list[RopeSegment]:
    """Every rope segment (``twin.plant.rope``), with a held drum's coordinate dropped."""
    if not opts.drum_held:
        return rope.segments(p)
    return [dataclasses.replace(seg, a={k: v for k, v in seg.a.items() if k != "drum_hinge"})
            for seg in rope.segments(p)]


def static_weight_forces(p: PlantParams, side: str, opts: BuildOptions) -> Combo:
    """Constant generalized forces: catenary weight and attachment weight (SPEC App. A)."""
    n, s = catenary_segments(p), p.sin_qx
    i = SIDES.index(side)
    r_wd = p.drum_radii_m[i]
    axial = rope.weight(p, rope.segment_length(p, "catenary"), i) * s   # along the incline
    g, rho = p.gravity_m_s2, rope.density(p, i)
    cos2 = 1.0 - s * s
    terms: list[tuple[float, Combo]] = []
    if not opts.drum_held:
        terms.append((axial / 2, {"drum_hinge": r_wd}))
    terms += [(axial, {f"{side}_catenary_node{j}_slide": 1.0}) for j in range(1, n)]
    terms.append((axial / 2, {f"{side}_sheave_hinge": p.sheave_radius_m,
                              f"{side}_carriage_slide": -s}))
    # The transverse weight component is carried half by each end; its vertical share on
    # the carriage end is rho g l_c cos^2/2 (with the axial share: rho g l_c / 2 in all).
    terms.append((-rho * g * p.catenary_length_m * cos2 / 2, {f"{side}_carriage_slide": 1.0}))
    terms.append((-p.attachment_mass_kg * g, {f"{side}_rope_end_slide": 1.0}))
    return _add(*terms)


def vertical_weight_pattern(p: PlantParams, side: str) -> Combo:
    """Vertical-span weight per unit segment weight (rho g l_seg), which varies with l_v."""
    n = p.rope_segments
    terms: list[tuple[float, Combo]] = [
        (-0.5, {f"{side}_sheave_hinge": p.sheave_radius_m, f"{side}_carriage_slide": 1.0})]
    terms += [(-1.0, {f"{side}_vertical_node{j}_slide": 1.0}) for j in range(1, n)]
    terms.append((-0.5, {f"{side}_rope_end_slide": 1.0}))
    return _add(*terms)


def drum_servo_gains(p: PlantParams) -> tuple[float, float]:
    """PD gains of the stiff hoist speed servo: (kp N m/rad, kv N m s/rad), zeta = 0.7."""
    w = 2 * math.pi * p.drum_servo_bandwidth_hz
    return p.drum_inertia_kg_m2 * w * w, 2 * 0.7 * p.drum_inertia_kg_m2 * w


TENSION_MAX_N = 1e30          # the clamp's open end (MuJoCo needs a finite forcerange)


def _tension_only(name: str, tendon: str, k: float, c: float, offset: float) -> str:
    """A tension-only Kelvin-Voigt element on ``tendon`` (gear -1: the actuator length is
    -e): T = -k o + k e + c e', clamped to [0, TENSION_MAX_N]; group 4, not a user input."""
    return (f'    <general name="{name}" tendon="{tendon}" gear="-1" gainprm="0" '
            f'biastype="affine" biasprm="{_g(-k * offset)} {_g(-k)} {_g(-c)}" '
            f'forcelimited="true" forcerange="0 {_g(TENSION_MAX_N)}" group="4"/>')


def _stiff_friction(timestep_s: float) -> str:
    """Coulomb friction (``frictionloss``) that sticks: MuJoCo's default friction constraint
    (solref 0.02 s, solimp 0.9) lets a joint creep while it should stick, like a damper: the
    light rotor like a ~0.04 N m s/rad one, and the skip on its guides lags its breakaway (lab,
    brakes on, the hoisting start, guide friction 2 / 10 / 35 N: load cells 7.0 / 27 / 56 % of
    their range from the ODE plant). A stiff constraint (time constant 2 dt, impedance
    0.99-0.999) makes both hold: 0.54 / 0.31 / 0.16 % (measured against the ODE plant)."""
    return (f'solreffriction="{_g(2 * timestep_s)} 1" '
            'solimpfriction="0.99 0.999 0.001 0.5 2"')


def _fixed(name: str, combo: Combo, attrs: str = "") -> str:
    joints = "".join(f'<joint joint="{j}" coef="{_g(c)}"/>' for j, c in combo.items())
    return f'    <fixed name="{name}" {attrs}>{joints}</fixed>'


@dataclass(frozen=True)
class Keyframe:
    """An operating point to store in the MJCF (the solved static equilibrium)."""

    name: str
    qpos: tuple[float, ...]
    act: tuple[float, ...]
    ctrl: tuple[float, ...]
    drum_hold_torque_n_m: float


def build_xml(p: PlantParams, timestep_s: float, opts: BuildOptions = FREE,
              key: Keyframe | None = None) -> str:
    """The MJCF text of the plant at its t = 0 rope lengths (lengths are updated at run time).
    With ``key``, the drum servo carries its holding torque and the keyframe is stored."""
    n = p.rope_segments
    s = p.sin_qx
    c_q = math.sqrt(1 - s * s)
    h = p.vertical_rope_length_m                     # sheave height above the skip at t = 0
    half_b = p.rope_spacing_m / 2
    scale = p.rope_spacing_m                         # visual sizes follow the rope spacing
    r_s, r_wd = p.sheave_radius_m, p.drum_radius_m
    drum_y = r_s + p.catenary_length_m * c_q
    drum_z = h - p.catenary_length_m * s
    ph = _g(PLACEHOLDER_MASS_KG)
    massless = f'<inertial pos="0 0 0" mass="{ph}" diaginertia="{ph} {ph} {ph}"/>'

    L: list[str] = []
    L.append('<mujoco model="blair_hoist">')
    L.append('  <compiler angle="radian" inertiafromgeom="false" autolimits="true"/>')
    L.append(f'  <option timestep="{_g(timestep_s)}" integrator="implicitfast" '
             f'gravity="0 0 {_g(-p.gravity_m_s2)}">')
    L.append('    <flag contact="disable"/>')
    L.append('  </option>')
    L.append('  <default>')
    L.append('    <geom contype="0" conaffinity="0" group="1"/>')
    L.append('    <default class="rope_node"><joint type="slide" axis="0 0 1"/></default>')
    L.append('  </default>')
    L.append('  <visual><global offwidth="1280" offheight="720"/></visual>')
    L.append('  <asset><material name="steel" rgba="0.6 0.62 0.65 1"/>'
             '<material name="skip" rgba="0.85 0.55 0.1 1"/>'
             '<material name="rail" rgba="0.3 0.3 0.3 1"/></asset>')
    L.append('  <worldbody>')
    L.append(f'    <light name="top" pos="0 {_g(drum_y / 2)} {_g(h + 5 * scale)}" '
             'dir="0 0 -1" directional="true"/>')
    # guide rails beside the skip, over the whole shaft
    for sx in (-1, 1):
        L.append(f'    <geom name="{"left" if sx < 0 else "right"}_guide_rail" type="box" '
                 f'material="rail" pos="{_g(sx * 1.1 * scale)} 0 {_g(h / 2)}" '
                 f'size="{_g(0.03 * scale)} {_g(0.03 * scale)} {_g(h / 2)}"/>')
    # drum: its own tree
    L.append(f'    <body name="drum" pos="0 {_g(drum_y)} {_g(drum_z)}">')
    if not opts.drum_held:
        L.append('      <joint name="drum_hinge" type="hinge" axis="1 0 0"/>')
    L.append(f'      <inertial pos="0 0 0" mass="1" diaginertia="{_g(p.drum_inertia_kg_m2)} '
             f'{_g(p.drum_inertia_kg_m2)} {_g(p.drum_inertia_kg_m2)}"/>')
    L.append(f'      <geom name="drum_shell" type="cylinder" material="steel" euler="0 1.5708 0" '
             f'size="{_g(r_wd)} {_g(0.9 * scale)}"/>')
    L.append(f'      <geom name="drum_marker" type="box" rgba="0.8 0.1 0.1 1" '
             f'pos="0 0 {_g(r_wd)}" size="{_g(0.92 * scale)} {_g(0.05 * r_wd)} '
             f'{_g(0.05 * r_wd)}"/>')
    L.append('    </body>')
    m_half = p.carriage_mass_kg / 2
    for i, side in enumerate(SIDES):
        x = (-1 if i == 0 else 1) * half_b
        # carriage -> sheave -> rope end -> vertical nodes -> catenary nodes: one chain
        L.append(f'    <body name="{side}_carriage" pos="{_g(x)} {_g(r_s)} {_g(h)}">')
        L.append(f'      <joint name="{side}_carriage_slide" type="slide" axis="0 0 1"/>')
        L.append(f'      <inertial pos="0 0 0" mass="{_g(m_half)}" diaginertia="1e-3 1e-3 1e-3"/>')
        L.append(f'      <geom name="{side}_carriage_block" type="box" material="rail" '
                 f'pos="0 0 {_g(-1.6 * r_s)}" size="{_g(0.2 * scale)} {_g(1.2 * r_s)} '
                 f'{_g(0.4 * r_s)}"/>')
        L.append(f'      <body name="{side}_sheave">')
        L.append(f'        <joint name="{side}_sheave_hinge" type="hinge" axis="1 0 0"/>')
        L.append(f'        <inertial pos="0 0 0" mass="{_g(m_half)}" diaginertia='
                 f'"{_g(p.sheave_inertia_kg_m2)} {_g(p.sheave_inertia_kg_m2)} '
                 f'{_g(p.sheave_inertia_kg_m2)}"/>')
        L.append(f'        <geom name="{side}_sheave_wheel" type="cylinder" material="steel" '
                 f'euler="0 1.5708 0" size="{_g(r_s)} {_g(0.1 * scale)}"/>')
        L.append(f'        <geom name="{side}_sheave_spoke" type="box" rgba="0.8 0.1 0.1 1" '
                 f'size="{_g(0.11 * scale)} {_g(0.9 * r_s)} {_g(0.08 * r_s)}"/>')
        L.append(f'        <body name="{side}_rope_end">')
        L.append(f'          <joint name="{side}_rope_end_slide" type="slide" axis="0 0 1" '
                 f'armature="{_g(p.attachment_mass_kg)}"/>')
        L.append(f'          {massless}')
        depth = 0
        for span, count in (("vertical", n), ("catenary", catenary_segments(p))):
            for j in range(1, count):
                L.append('  ' * depth + f'          <body name="{side}_{span}_node{j}" '
                         'gravcomp="1">')
                L.append('  ' * depth + f'            <joint name="{side}_{span}_node{j}_slide"'
                         ' class="rope_node"/>')
                L.append('  ' * depth + f'            {massless}')
                depth += 1
        for _ in range(depth):
            depth -= 1
            L.append('  ' * depth + '          </body>')
        L.append('        </body>')
        L.append('      </body>')
        L.append('    </body>')
        # EMA rotor: its own tree
        L.append(f'    <body name="{side}_rotor" pos="{_g(x)} {_g(r_s)} '
                 f'{_g(h - 3.5 * r_s)}">')
        if not opts.rotors_held:
            L.append(f'      <joint name="{side}_rotor_hinge" type="hinge" axis="0 0 1" '
                     f'damping="{_g(p.motor_damping_n_m_s_rad)}" '
                     f'frictionloss="{_g(p.drivetrain_friction_n_m)}" '
                     f'{_stiff_friction(timestep_s)}/>')
        L.append(f'      <inertial pos="0 0 0" mass="1" diaginertia="{_g(p.motor_inertia_kg_m2)} '
                 f'{_g(p.motor_inertia_kg_m2)} {_g(p.motor_inertia_kg_m2)}"/>')
        L.append(f'      <geom name="{side}_motor_can" type="cylinder" rgba="0.15 0.2 0.5 1" '
                 f'size="{_g(0.6 * r_s)} {_g(0.6 * r_s)}"/>')
        L.append('    </body>')
    # skip: its own tree, vertical slide then roll about -y (phi > 0 raises the right rope)
    L.append('    <body name="skip" pos="0 0 0">')
    L.append(f'      <joint name="skip_slide" type="slide" axis="0 0 1" '
             f'damping="{_g(p.guide_viscous_n_s_m)}" frictionloss="{_g(p.guide_friction_n)}" '
             f'{_stiff_friction(timestep_s)}/>')
    L.append(f'      <joint name="skip_roll" type="hinge" axis="0 -1 0" '
             f'stiffness="{_g(p.guide_stiffness_n_m_rad)}" '
             f'damping="{_g(p.guide_damping_n_m_s_rad)}"/>')
    L.append(f'      <inertial pos="0 0 0" mass="{_g(p.skip_mass_kg)}" diaginertia='
             f'"{_g(p.skip_inertia_kg_m2)} {_g(p.skip_inertia_kg_m2)} '
             f'{_g(p.skip_inertia_kg_m2)}"/>')
    L.append(f'      <geom name="skip_body" type="box" material="skip" pos="0 0 {_g(-0.9 * scale)}"'
             f' size="{_g(0.9 * scale)} {_g(0.5 * scale)} {_g(0.9 * scale)}"/>')
    L.append('    </body>')
    L.append('  </worldbody>')

    # ---- tendons ----
    L.append('  <tendon>')
    # Grouped so that the vertical segments' stretch and mass tendons are contiguous: the
    # plant rewrites them at every sample as the rope winds, as slices.
    groups: dict[tuple[str, str], list[str]] = defaultdict(list)
    forces: dict[str, list[str]] = defaultdict(list)
    for seg in rope_segments(p, opts):
        l_seg = rope.segment_length(p, seg.span, side=seg.side)
        name = f"{seg.side_name}_{seg.span}_segment{seg.index}"
        groups[seg.span, "stretch"].append(_fixed(
            name, seg.stretch, f'armature="{_g(rope.stretch_mass(p, l_seg, seg.side))}"'))
        groups[seg.span, "mass"].append(_fixed(
            f"{name}_mass", seg.mean, f'armature="{_g(rope.mean_mass(p, l_seg, seg.side))}"'))
        k = rope.stiffness(p, l_seg, seg.side)
        o = rope.vertical_offset(p, seg.side) if seg.span == "vertical" else 0.0
        forces[seg.span].append(_tension_only(f"{name}_force", name, k,
                                              rope.damping(p, l_seg, seg.side), o))
    for group in (("vertical", "stretch"), ("vertical", "mass"), ("catenary", "stretch"),
                  ("catenary", "mass")):
        L.extend(groups[group])
    for i, side in enumerate(SIDES):
        roll = half_b if i == 0 else -half_b
        L.append(_fixed(f"{side}_tension_link",
                        {f"{side}_rope_end_slide": 1.0, "skip_slide": -1.0, "skip_roll": roll}))
        forces["link"].append(_tension_only(f"{side}_tension_link_force", f"{side}_tension_link",
                                            p.link_stiffness_n_m, p.link_damping_n_s_m, 0.0))
        ema = {f"{side}_carriage_slide": -1.0}
        if not opts.rotors_held:
            ema = {f"{side}_rotor_hinge": p.transmission_m_rad, **ema}
        L.append(_fixed(f"{side}_ema_link", ema,
                        f'stiffness="{_g(p.ema_stiffness_n_m)}" '
                        f'damping="{_g(p.ema_damping_n_s_m)}" springlength="0"'))
        L.append(_fixed(f"{side}_static_weight", static_weight_forces(p, side, opts)))
        L.append(_fixed(f"{side}_vertical_rope_weight", vertical_weight_pattern(p, side)))
    if p.carriage_stroke_m > 0:
        # end stops: a spring with a dead band (MuJoCo: zero force while springlength[0] <=
        # length <= springlength[1], k times the excess outside), no damping (a tendon's
        # damping would act inside the band too); last, so no other index moves
        band = "0 0" if opts.stops_engaged else \
            f"{_g(-p.carriage_stroke_m)} {_g(p.carriage_stroke_m)}"
        for side in SIDES:
            L.append(_fixed(f"{side}_end_stop", {f"{side}_carriage_slide": 1.0},
                            f'stiffness="{_g(p.end_stop_stiffness_n_m)}" '
                            f'springlength="{band}"'))
    L.append('  </tendon>')

    # ---- actuators ----
    kp, kv = drum_servo_gains(p)
    kt = p.torque_constant_n_m_a
    L.append('  <actuator>')
    if not opts.drum_held:
        hold = key.drum_hold_torque_n_m if key else 0.0
        L.append(f'    <general name="drum_servo" joint="drum_hinge" gainprm="{_g(kp)}" '
                 f'biastype="affine" biasprm="{_g(hold)} {_g(-kp)} {_g(-kv)}"/>')
    # motors first and side by side: the controller's currents are written as one slice
    if not opts.rotors_held:
        for side in SIDES:
            # actearly: the torque uses the current at the end of the step (the lag state
            # integrated first), not the one a physics step old
            L.append(f'    <general name="{side}_ema_motor" joint="{side}_rotor_hinge" '
                     f'gear="{_g(kt)}" dyntype="filterexact" actearly="true" '
                     f'dynprm="{_g(p.current_loop_time_s)}" gainprm="1" ctrllimited="true" '
                     f'ctrlrange="{_g(-p.current_limit_a)} {_g(p.current_limit_a)}"/>')
        for side in SIDES:
            L.append(f'    <motor name="{side}_resistance_fault" joint="{side}_rotor_hinge" '
                     'gear="1"/>')
    for side in SIDES:
        L.append(f'    <general name="{side}_static_weight" tendon="{side}_static_weight" '
                 'gainprm="0" biastype="affine" biasprm="1 0 0"/>')
    for i, side in enumerate(SIDES):
        weight_v = rope.weight(p, rope.segment_length(p, "vertical", side=i), i)
        L.append(f'    <general name="{side}_vertical_rope_weight" '
                 f'tendon="{side}_vertical_rope_weight" gainprm="0" biastype="affine" '
                 f'biasprm="{_g(weight_v)} 0 0"/>')
    moment = -p.skip_mass_kg * p.gravity_m_s2 * p.load_offset_m
    L.append(f'    <general name="skip_load_offset" joint="skip_roll" gainprm="0" '
             f'biastype="affine" biasprm="{_g(moment)} 0 0"/>')
    # guide rolling resistance and aerodynamic drag, evaluated at each sample (ctrl = N)
    L.append('    <motor name="skip_guide_drag" joint="skip_slide" gear="1" group="4"/>')
    # the rope's force elements last, vertical segments contiguous: rewritten as a slice
    for group in ("vertical", "catenary", "link"):
        L.extend(forces[group])
    L.append('  </actuator>')

    # ---- sensors ----
    L.append('  <sensor>')
    for side in SIDES:
        L.append(f'    <tendonpos name="{side}_tension_sensor_stretch" '
                 f'tendon="{side}_tension_link"/>')
        L.append(f'    <tendonvel name="{side}_tension_sensor_rate" tendon="{side}_tension_link"/>')
        L.append(f'    <tendonpos name="{side}_ema_force_stretch" tendon="{side}_ema_link"/>')
        L.append(f'    <tendonvel name="{side}_ema_force_rate" tendon="{side}_ema_link"/>')
        if not opts.rotors_held:
            L.append(f'    <jointpos name="{side}_rotor_angle" joint="{side}_rotor_hinge"/>')
            L.append(f'    <jointvel name="{side}_rotor_speed" joint="{side}_rotor_hinge"/>')
        L.append(f'    <jointpos name="{side}_carriage_position" joint="{side}_carriage_slide"/>')
        L.append(f'    <jointvel name="{side}_carriage_velocity" joint="{side}_carriage_slide"/>')
    for side in SIDES:
        L.append(f'    <actuatorfrc name="{side}_load_cell" actuator="{side}_tension_link_force"/>')
    L.append('  </sensor>')
    if key is not None:
        L.append('  <keyframe>')
        L.append(f'    <key name="{key.name}" qpos="{" ".join(map(_g, key.qpos))}" '
                 f'act="{" ".join(map(_g, key.act))}" ctrl="{" ".join(map(_g, key.ctrl))}"/>')
        L.append('  </keyframe>')
    L.append('</mujoco>')
    return "\n".join(L) + "\n"
