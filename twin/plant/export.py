"""The standalone MJCF for MuJoCo's own viewer (``hoist-twin export-mjcf``, ``models/``).

MuJoCo's ``simulate`` (and ``python -m mujoco.viewer``) opens a model with ``mj_makeData``
and its Reset button calls ``mj_resetData``: the state shown is the default one (``qpos0``,
zero velocities, activations and controls); keyframes load only from the Simulation panel.
So the exported model is made to be at rest in that default state, without changing its
physics (the run-time model, ``mjcf.build_xml`` without a keyframe, is untouched):

* ``qpos0`` is the static equilibrium: every joint's ``ref`` is its equilibrium value.
  Fixed tendons, joint springs (``springref`` 0) and gravity act on the joint values, not on
  ``ref``, so only the drawn pose changes: at rest the bodies sit where the MJCF puts them.
* The rotors' holding current is a constant bias of the EMA motors (``biasprm``), so zero
  control holds them; the control is the q-axis current command *about* the holding current
  (A), its range shifted so the total stays within +/- i_max. The drum servo carries its
  holding torque as before.
* Inputs that only the twin's schedules drive (drum servo, the rope and attachment weights,
  the load-offset moment, the movement-resistance fault torques) are actuator group 3, which
  MuJoCo's viewers hide by default (``mjv_defaultOption`` shows groups 0-2, and ``simulate``
  lists sliders only for shown groups); the EMA currents stay in group 0.
* The ropes are drawn: per side a spatial tendon from the drum's tangent point over the
  sheave (wrapping its wheel) down to the skip's attachment, with no stiffness, damping,
  mass or limit, so it exerts no force (display only; the ropes' physics are the fixed
  tendons).
* Keyframe ``static`` holds the same default state, for code that loads keyframe 0.

These are edits of the generated text, anchored on element names, kept apart from the
builder so that ``mjcf.py`` stays the one description of the physics.
"""

from __future__ import annotations

import math
import re

import mujoco
import numpy as np

from twin.plant import dispatch
from twin.plant.params import PlantParams
from twin.plant.rope import SIDES

SCHEDULE_GROUP = 3           # hidden by default in MuJoCo's viewers (groups 0-2 are shown)
ROPE_RGBA = ("0.12 0.47 0.71 1", "1 0.5 0.05 1")     # left, right (the recordings' colours)


def _g(x: float) -> str:
    return f"{x:.17g}"


USER_ACTUATORS = tuple(f"{s}_ema_motor" for s in SIDES)


def schedule_actuators(m: mujoco.MjModel) -> tuple[str, ...]:
    """Every actuator but the EMA motors: what the twin's schedules drive (drum servo, weights,
    load offset, fault inputs, guide drag) and the ropes' tension-only force elements, none of
    which a user of the viewer should move."""
    names = (mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_ACTUATOR, i) for i in range(m.nu))
    return tuple(n for n in names if n not in USER_ACTUATORS)


def _insert(xml: str, tag: str, name: str, attrs: str) -> str:
    """Add ``attrs`` to the one ``<tag name="name" ...>`` element (KeyError if not one)."""
    pattern = re.compile(rf'(<{tag}\s+name="{re.escape(name)}")')
    xml, count = pattern.subn(rf"\1 {attrs}", xml)
    if count != 1:
        raise KeyError(f"expected one <{tag} name={name!r}> in the MJCF, found {count}")
    return xml


def _insert_any(xml: str, tags: tuple[str, ...], name: str, attrs: str) -> str:
    """:func:`_insert` on the one element of any of ``tags`` named ``name``."""
    pattern = re.compile(rf'(<(?:{"|".join(tags)})\s+name="{re.escape(name)}")')
    xml, count = pattern.subn(rf"\1 {attrs}", xml)
    if count != 1:
        raise KeyError(f"expected one actuator named {name!r} in the MJCF, found {count}")
    return xml


def _set_attr(xml: str, tag: str, name: str, attr: str, value: str) -> str:
    """Replace ``attr`` of the one ``<tag name="name" ...>`` element."""
    pattern = re.compile(rf'(<{tag}\s+name="{re.escape(name)}"[^>]*?\s{attr}=")[^"]*(")')
    xml, count = pattern.subn(rf"\g<1>{value}\g<2>", xml)
    if count != 1:
        raise KeyError(f"expected one {attr} on <{tag} name={name!r}>, found {count}")
    return xml


def _before(xml: str, closing: str, text: str) -> str:
    i = xml.index(closing)
    return xml[:i] + text + xml[i:]


def _upper_tangent(c1: np.ndarray, r1: float, c2: np.ndarray, r2: float) -> np.ndarray:
    """Point on circle 1 (y-z plane) of the common tangent over the top of both circles."""
    delta = c2 - c1
    dist = float(np.linalg.norm(delta))
    u = delta / dist
    perp = np.array([-u[1], u[0]])
    perp *= np.sign(perp[1]) or 1.0                     # the side facing up
    c = (r1 - r2) / dist
    normal = c * u + math.sqrt(max(1 - c * c, 0.0)) * perp
    return c1 + r1 * normal


def viewer_xml(xml: str, p: PlantParams, qpos: np.ndarray,
               holding_current_a: np.ndarray | None, display_ropes: bool = True) -> str:
    """``xml`` (``mjcf.build_xml`` with a keyframe) made to open at rest in MuJoCo's viewer:
    see the module docstring. ``qpos``: the static equilibrium; ``holding_current_a``: the
    rotors' holding currents (None when the rotors are not in the model); ``display_ropes``:
    draw the ropes (they cost ~12 % of a bare lab step, for the wrap and site Jacobians)."""
    m = dispatch.compile_xml(xml)
    for j in range(m.njnt):
        if int(m.jnt_type[j]) in (mujoco.mjtJoint.mjJNT_HINGE.value,
                                  mujoco.mjtJoint.mjJNT_SLIDE.value):
            name = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, j)
            xml = _insert(xml, "joint", name, f'ref="{_g(qpos[m.jnt_qposadr[j]])}"')
    if holding_current_a is not None:
        i_max = p.current_limit_a
        for side, i_hold in zip(SIDES, holding_current_a, strict=True):
            motor = f"{side}_ema_motor"
            xml = _insert(xml, "general", motor,
                          f'biastype="affine" biasprm="{_g(i_hold)} 0 0"')
            xml = _set_attr(xml, "general", motor, "ctrlrange",
                            f"{_g(-i_max - i_hold)} {_g(i_max - i_hold)}")
    for name in schedule_actuators(m):
        if m.actuator_group[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, name)] < 3:
            xml = _insert_any(xml, ("general", "motor"), name, f'group="{SCHEDULE_GROUP}"')
    return _display_ropes(xml, p) if display_ropes else xml


def _display_ropes(xml: str, p: PlantParams) -> str:
    """Sites and one spatial tendon per rope, drawn only (see the module docstring)."""
    s = p.sin_qx
    r_s = p.sheave_radius_m
    h = p.vertical_rope_length_m
    drum = np.array([r_s + p.catenary_length_m * math.sqrt(1 - s * s),
                     h - p.catenary_length_m * s])            # as mjcf.build_xml places it
    width = 0.015 * p.rope_spacing_m
    world, tendons = [], []
    for i, side in enumerate(SIDES):
        x = (-1 if i == 0 else 1) * p.rope_spacing_m / 2
        y, z = _upper_tangent(drum, p.drum_radii_m[i], np.array([r_s, h]), r_s)
        world.append(f'    <site name="{side}_rope_drum_site" pos="{_g(x)} {_g(y)} {_g(z)}" '
                     f'size="{_g(width)}" rgba="{ROPE_RGBA[i]}"/>\n')
        xml = _after_open(xml, "body", f"{side}_carriage",
                          f'      <site name="{side}_rope_sheave_side" pos="0 {_g(-0.5 * r_s)} '
                          f'{_g(1.5 * r_s)}" size="{_g(width)}" group="{SCHEDULE_GROUP}"/>\n')
        xml = _after_open(xml, "body", "skip",
                          f'      <site name="{side}_rope_skip_site" pos="{_g(x)} 0 0" '
                          f'size="{_g(width)}" rgba="{ROPE_RGBA[i]}"/>\n')
        tendons.append(f'    <spatial name="{side}_rope_display" width="{_g(width)}" '
                       f'rgba="{ROPE_RGBA[i]}"><site site="{side}_rope_drum_site"/>'
                       f'<geom geom="{side}_sheave_wheel" sidesite="{side}_rope_sheave_side"/>'
                       f'<site site="{side}_rope_skip_site"/></spatial>\n')
    xml = _before(xml, "  </worldbody>", "".join(world))
    return _before(xml, "  </tendon>", "".join(tendons))


def _after_open(xml: str, tag: str, name: str, text: str) -> str:
    """Insert ``text`` as the first child of the one ``<tag name="name" ...>`` element."""
    m = re.search(rf'<{tag}\s+name="{re.escape(name)}"[^>]*>\n', xml)
    if m is None:
        raise KeyError(f"no <{tag} name={name!r}> in the MJCF")
    return xml[:m.end()] + text + xml[m.end():]
