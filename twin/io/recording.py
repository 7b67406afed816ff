"""Rerun recordings of rollouts, for review in the rerun viewer (``rerun run.rrd``).

A recording holds

* the 1 kHz signals on the ``sim_time`` duration timeline, one row per controller sample, under
  hierarchical entity paths (``tension/left``, ``ema/right/current_cmd``, ``observer/left/
  indicator``, ...; :func:`signal_series`), with legend names (units included) and colours
  logged once as static ``SeriesLines``;
* a 3D hoist at the stored frames (``FRAME_EVERY`` samples, 50 Hz): the MuJoCo model's own
  geoms, posed by ``mj_kinematics`` of each stored ``frame_qpos`` row, and the ropes as line
  strips computed from the rope coordinates (:class:`HoistGeometry`). Carriage and skip
  motion can be exaggerated (lab displacements are micrometres); the factor is in the 3D view's
  name, in a label in the scene and in the ``about`` document;
* a default blueprint (3D view, tension, EMA, observer/allocation panels);
* an event log (``events``): the run, the fault windows (ground truth) and, for a run that
  stopped, its error at the failure time.

Data go out through ``send_columns`` (one call per entity, not per sample). A file is written
under a temporary name in the target directory and renamed when complete, so ``path`` holds a
complete recording or nothing; rerun is in strict mode while writing, so bad data raise
instead of being dropped with a warning.

We draw the scene with our own few lines rather than ``rerun-loader-mjcf``: the ropes are
tendons, which that loader does not draw, and our exaggerated poses need a modified ``qpos``
anyway; what is left (boxes and cylinders) is short.
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
import os
import uuid
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np
import rerun as rr
import rerun.blueprint as rrb
from rerun.error_utils import catch_and_log_exceptions

from twin import files
from twin.errors import BadInput
from twin.plant.mjcf import SIDES, catenary_segments
from twin.plant.mujoco_plant import MujocoPlant, choose_timestep
from twin.plant.params import PlantParams
from twin.sim.metrics import REGULATION_LIMIT
from twin.sim.rollout import FRAME_EVERY, Rollout, fault_windows

TIMELINE = "sim_time"
APPLICATION_ID = "hoist-twin"
COMPARISON_APPLICATION_ID = "hoist-twin-comparison"
DEFAULT_EXAGGERATION = {"lab": 1000.0, "deep-shaft": 1.0}
ARC_POINTS = 12              # rope polyline points over each sheave
CATENARY_POINTS_PER_SEGMENT = 8

Color = tuple[int, int, int]
PALETTE: tuple[Color, ...] = ((31, 119, 180), (255, 127, 14), (44, 160, 44), (214, 39, 40),
                              (148, 103, 189), (140, 86, 75), (227, 119, 194), (127, 127, 127),
                              (188, 189, 34), (23, 190, 207))
SIDE_COLORS: tuple[Color, Color] = (PALETTE[0], PALETTE[1])
DIFF_COLOR, RATIO_COLOR, LIMIT_COLOR = PALETTE[2], PALETTE[4], PALETTE[3]

# groups of panels in the blueprint, in display order
TENSION, EMA, OBSERVER, PLANT = "tension", "ema", "observer", "plant"


def _shade(c: Color, f: float) -> Color:
    """Darker (f < 1) or lighter (f > 1, towards white) version of a colour."""
    if f <= 1:
        return (int(c[0] * f), int(c[1] * f), int(c[2] * f))
    g = 1 - 1 / f
    return tuple(int(x + (255 - x) * g) for x in c)  # type: ignore[return-value]


@dataclass(frozen=True)
class Series:
    """One time series: ``values`` (n,) or (n, w) on entity ``path``, shown in ``panel``."""

    path: str
    label: str            # legend name; for w columns, a list of w names is made from it
    unit: str
    values: np.ndarray
    color: Color
    group: str
    panel: str
    stride: int = 1       # every stride-th sample (slow schedules); 1 = every 1 kHz sample

    @property
    def width(self) -> int:
        return 1 if self.values.ndim == 1 else self.values.shape[1]


def _pair(path: str, label: str, unit: str, values: np.ndarray, group: str, panel: str,
          colors: tuple[Color, Color] = SIDE_COLORS, stride: int = 1) -> list[Series]:
    """A (n, 2) record as ``path`` with ``{side}`` replaced by left and right."""
    return [Series(path.format(side=s), f"{s} {label}".strip(), unit, values[::stride, i],
                   colors[i], group, panel, stride) for i, s in enumerate(SIDES)]


def signal_series(r: Rollout, n: int | None = None, start: int = 0) -> list[Series]:
    """The plant and controller records of samples ``start`` .. ``n - 1`` (default: all that
    ran); a strided series starts at the first multiple of its stride from ``start``."""
    n = r.samples_done if n is None else n
    a = start
    t = r.tension_n[a:n]
    d_f = t[:, 0] - t[:, 1]
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = d_f / t.mean(axis=1)
    cmd_colors = (_shade(SIDE_COLORS[0], 0.6), _shade(SIDE_COLORS[1], 0.6))
    out = [*_pair("tension/{side}", "", "N", t, TENSION, "Rope tension at the load cells (N)"),
           Series("tension/diff", "dF = left - right", "N", d_f, DIFF_COLOR, TENSION,
                  "Rope tension at the load cells (N)"),
           Series("tension/ratio", "dF / F_avg", "1", ratio, RATIO_COLOR, TENSION,
                  f"Tension ratio dF / F_avg (limits +/-{100 * REGULATION_LIMIT:g} %)")]
    ema = "ema/{side}/"
    out += _pair(ema + "current_cmd", "commanded", "A", r.current_cmd_a[a:n], EMA,
                 "EMA q-axis current (A)", cmd_colors)
    out += _pair(ema + "current", "measured", "A", r.current_a[a:n], EMA,
                 "EMA q-axis current (A)")
    out += _pair(ema + "position", "carriage", "m", r.carriage_m[a:n], EMA,
                 "Carriage position d_s (m, up)")
    out += _pair(ema + "force", "EMA force", "N", r.ema_force_n[a:n], EMA, "EMA force (N)")
    out += _pair(ema + "speed", "motor speed", "rad/s", r.motor_speed_rad_s[a:n], EMA,
                 "Motor speed (rad/s)")
    out += _pair(ema + "torque", "motor torque", "N m", r.motor_torque_n_m[a:n], EMA,
                 "Motor torque (N m)")
    out += telemetry_series(r.telemetry, n, a)
    out += _pair("faults/{side}/injected", "injected fault", "1", r.fault_injected[a:n],
                 OBSERVER, "Injected faults (ground truth)")
    out += [Series("skip/roll", "skip roll", "rad", r.skip_roll_rad[a:n], PALETTE[5], PLANT,
                   "Skip roll (rad)"),
            Series("skip/position", "skip position", "m", r.skip_position_m[a:n], PALETTE[5],
                   PLANT, "Skip position (m, up)"),
            Series("drum/angle", "drum angle", "rad", r.drum_angle_rad[a:n], PALETTE[7], PLANT,
                   "Drum angle (rad)")]
    # the winding schedule is smooth: the 3D frame rate is plenty
    out += _pair("rope/{side}/vertical_length", "vertical rope length", "m",
                 r.vertical_length_m[_first(a, FRAME_EVERY):n], PLANT,
                 "Vertical rope length l_v (m)", stride=FRAME_EVERY)
    return out


def _first(start: int, stride: int) -> int:
    """The first multiple of ``stride`` at or after ``start``."""
    return -(-start // stride) * stride


# telemetry key -> (entity path, legend label, unit, panel); "{side}" for (n, 2) records
KNOWN_TELEMETRY = {
    "fault_indicator": ("observer/{side}/indicator", "fault indicator", "1", "Fault indicator"),
    "fault_estimate": ("observer/{side}/fault_estimate", "fault estimate", "",
                       "Fault estimate"),
    "speed_estimate": ("observer/{side}/estimate", "speed estimate", "rad/s",
                       "Observer speed estimate (rad/s)"),
    "allocation_mu": ("allocation/mu", "allocation mu", "1", "Allocation mu"),
}


def _telemetry_place(key: str, width: int) -> tuple[str, str, str, str]:
    if key in KNOWN_TELEMETRY:
        return KNOWN_TELEMETRY[key]
    words = key.replace("_", " ")
    side = "/{side}" if width == 2 else ""
    if key.startswith("allocation_"):
        return f"allocation{side}/{key.removeprefix('allocation_')}", words, "", "Allocation"
    if key.endswith(("_estimate", "_indicator", "_residual")):
        return f"observer{side}/{key}", words, "", words.capitalize()
    return f"controller{side}/{key}", words, "", words.capitalize()


def telemetry_series(telemetry: Mapping[str, np.ndarray], n: int,
                     start: int = 0) -> list[Series]:
    """Every 1-D or 2-D telemetry record (samples ``start`` .. ``n - 1``): two columns map to
    left/right, other widths stay one entity with one series per column."""
    out: list[Series] = []
    for i, (key, arr) in enumerate(sorted(telemetry.items())):
        arr = np.asarray(arr, dtype=float)
        if arr.ndim not in (1, 2) or len(arr) < n:
            continue
        arr = arr[start:n]
        width = 1 if arr.ndim == 1 else arr.shape[1]
        path, label, unit, panel = _telemetry_place(key, width)
        if width == 2 and "{side}" in path:
            out += _pair(path, label, unit, arr, OBSERVER, panel)
        else:
            if width == 1 and arr.ndim == 2:
                arr = arr[:, 0]
            out.append(Series(path.format(side=""), label, unit, arr,
                              PALETTE[(i + 4) % len(PALETTE)], OBSERVER, panel))
    return out


# ----------------------------------------------------------------------------------- 3D scene
def _name_id(m: mujoco.MjModel, kind: mujoco.mjtObj, name: str) -> int:
    i = mujoco.mj_name2id(m, kind, name)
    if i < 0:
        raise KeyError(f"no {kind.name} named {name!r} in the model")
    return i


@dataclass
class Frames:
    """The 3D scene at F stored frames: poses of the bodies that carry geoms (world frame,
    MuJoCo's wxyz quaternions), rope polylines (F, 2, P, 3) and load-cell links (F, 2, 2, 3)."""

    xpos: np.ndarray
    xquat: np.ndarray
    ropes: np.ndarray
    links: np.ndarray


class HoistGeometry:
    """The hoist's geometry from the compiled model: its geoms, and the ropes drawn from the
    rope coordinates.

    The rope node bodies are massless placeholders in the turning sheave frame (models/
    README.md), so their poses mean nothing; the ropes are placed geometrically instead:

    * vertical span: a straight line from the sheave's tangent point (y = 0, at the carriage
      height) down to the rope end (the load cell, at height ``d_cn``). Node j sits at j/N of
      it, moved along the rope by its material displacement minus the uniform-strain share
      (so the drawn nodes show the rope's waves, not the winding);
    * over the sheave: an arc from the catenary tangent point to the vertical one;
    * catenary: the common upper tangent of drum and sheave, sagging as a catenary under the
      rope weight with horizontal tension ``T cos(theta_qx)`` (T: load-cell tension plus the
      weight of the attachment and the vertical rope), nodes displaced as above;
    * load cell: a line from the rope end to the skip's attachment point.

    ``exaggeration`` k scales carriage, skip (slide and roll) and rope-end motion and the
    rope-node waves about the first frame (the static equilibrium) and the nominal hoisting
    (the mean rope length wound by the drum's actual rotation), so a still hoist looks true
    to scale and only motion relative to the rigid hoisting is enlarged.
    """

    def __init__(self, plant: MujocoPlant):
        m, p = plant.model, plant.p
        self.model, self.p = m, p
        self.data = mujoco.MjData(m)
        joint = mujoco.mjtObj.mjOBJ_JOINT

        def q(name: str) -> int:
            return int(m.jnt_qposadr[_name_id(m, joint, name)])

        body = mujoco.mjtObj.mjOBJ_BODY
        self.n, self.nc = p.rope_segments, catenary_segments(p)
        self.q_drum, self.q_skip, self.q_roll = q("drum_hinge"), q("skip_slide"), q("skip_roll")
        self.q_carriage = np.array([q(f"{s}_carriage_slide") for s in SIDES])
        self.q_sheave = np.array([q(f"{s}_sheave_hinge") for s in SIDES])
        self.q_end = np.array([q(f"{s}_rope_end_slide") for s in SIDES])
        self.q_vert = np.array([[q(f"{s}_vertical_node{j}_slide") for j in range(1, self.n)]
                                for s in SIDES], dtype=int).reshape(2, self.n - 1)
        self.q_cat = np.array([[q(f"{s}_catenary_node{j}_slide") for j in range(1, self.nc)]
                               for s in SIDES], dtype=int).reshape(2, self.nc - 1)
        self.b_sheave = np.array([_name_id(m, body, f"{s}_sheave") for s in SIDES])
        self.b_skip = _name_id(m, body, "skip")
        self.b_drum = _name_id(m, body, "drum")
        self.side_x = np.array([-0.5, 0.5]) * p.rope_spacing_m
        self.bodies = sorted({int(b) for b in m.geom_bodyid} - {0})   # moving, with geoms
        # linear interpolation of the catenary nodes onto the drawn points
        phi = np.linspace(0.0, 1.0, CATENARY_POINTS_PER_SEGMENT * self.nc + 1)
        self.cat_phi = phi
        self.cat_interp = np.array([np.interp(phi, np.linspace(0, 1, self.nc + 1), e)
                                    for e in np.eye(self.nc + 1)]).T

    def body_name(self, b: int) -> str:
        return mujoco.mj_id2name(self.model, mujoco.mjtObj.mjOBJ_BODY, b) or f"body{b}"

    def geom_name(self, g: int) -> str:
        return mujoco.mj_id2name(self.model, mujoco.mjtObj.mjOBJ_GEOM, g) or f"geom{g}"

    def geom_archetype(self, g: int) -> rr.AsComponents | None:
        """A geom in its body frame, with its material colour."""
        m = self.model
        mat = m.geom_matid[g]
        rgba = m.mat_rgba[mat] if mat >= 0 else m.geom_rgba[g]
        color = (np.asarray(rgba) * 255).astype(np.uint8)
        size, pos = m.geom_size[g], m.geom_pos[g]
        quat = m.geom_quat[g][[1, 2, 3, 0]]
        kind = m.geom_type[g]
        solid = rr.components.FillMode.Solid
        if kind == mujoco.mjtGeom.mjGEOM_BOX:
            return rr.Boxes3D(half_sizes=[size], centers=[pos], quaternions=[quat],
                              colors=[color], fill_mode=solid)
        if kind == mujoco.mjtGeom.mjGEOM_CYLINDER:
            return rr.Cylinders3D(lengths=[2 * size[1]], radii=[size[0]], centers=[pos],
                                  quaternions=[quat], colors=[color], fill_mode=solid)
        if kind == mujoco.mjtGeom.mjGEOM_CAPSULE:
            return rr.Capsules3D(lengths=[2 * size[1]], radii=[size[0]],
                                 translations=[pos - _rotate(m.geom_quat[g], [0, 0, size[1]])],
                                 quaternions=[quat], colors=[color])
        if kind in (mujoco.mjtGeom.mjGEOM_SPHERE, mujoco.mjtGeom.mjGEOM_ELLIPSOID):
            half = [size[0]] * 3 if kind == mujoco.mjtGeom.mjGEOM_SPHERE else size
            return rr.Ellipsoids3D(half_sizes=[half], centers=[pos], quaternions=[quat],
                                   colors=[color], fill_mode=solid)
        return None

    def frames(self, qpos: np.ndarray, tension: np.ndarray, exaggeration: float,
               q0: np.ndarray | None = None) -> Frames:
        """The scene at F frames from their qpos (F, nq) and load-cell tensions (F, 2).
        Motion is exaggerated about the first frame, or about ``q0`` when given (a live
        stream passes the run's first frame with each chunk: the same frames result)."""
        if q0 is None:
            return self._frames(qpos, tension, exaggeration)
        f = self._frames(np.vstack([q0, qpos]), np.vstack([tension[:1], tension]),
                         exaggeration)
        return Frames(f.xpos[1:], f.xquat[1:], f.ropes[1:], f.links[1:])

    def _frames(self, qpos: np.ndarray, tension: np.ndarray, exaggeration: float) -> Frames:
        p, k = self.p, exaggeration
        q0 = qpos[0]
        # rope wound onto each groove since the first frame, from the drum's actual angle (the
        # servo's tracking lag is rigid motion, not rope dynamics)
        wound = np.outer(qpos[:, self.q_drum] - q0[self.q_drum], p.drum_radii_m)
        qv = qpos.copy()
        around = np.concatenate([self.q_carriage, [self.q_roll]])
        qv[:, around] = q0[around] + k * (qpos[:, around] - q0[around])
        skip_nominal = q0[self.q_skip] + wound.mean(axis=1)
        qv[:, self.q_skip] = skip_nominal + k * (qpos[:, self.q_skip] - skip_nominal)
        end_nominal = q0[self.q_end] + wound.mean(axis=1, keepdims=True)
        rope_end = end_nominal + k * (qpos[:, self.q_end] - end_nominal)

        m, d = self.model, self.data
        nf = len(qpos)
        xpos = np.empty((nf, m.nbody, 3))
        xquat = np.empty((nf, m.nbody, 4))
        xmat = np.empty((nf, m.nbody, 9))
        for f in range(nf):
            d.qpos[:] = qv[f]
            mujoco.mj_kinematics(m, d)
            xpos[f], xquat[f], xmat[f] = d.xpos, d.xquat, d.xmat

        ropes, links = [], []
        drum = xpos[0, self.b_drum]
        skip_pos, skip_rot = xpos[:, self.b_skip], xmat[:, self.b_skip].reshape(nf, 3, 3)
        for i in range(2):
            x = self.side_x[i]
            centre = xpos[:, self.b_sheave[i]]
            u_top = p.sheave_radius_m * qpos[:, self.q_sheave[i]] + qpos[:, self.q_carriage[i]]
            u_vert = np.column_stack([u_top, qpos[:, self.q_vert[i]], qpos[:, self.q_end[i]]])
            top = np.column_stack([np.full(nf, x), np.zeros(nf), centre[:, 2]])
            bottom = np.column_stack([np.full(nf, x), np.zeros(nf), rope_end[:, i]])
            vertical = _span(top, bottom, _waves(u_vert, k))
            r_wd = p.drum_radii_m[i]
            u_cat = np.column_stack([r_wd * qpos[:, self.q_drum], qpos[:, self.q_cat[i]],
                                     p.sheave_radius_m * qpos[:, self.q_sheave[i]]
                                     - p.sin_qx * qpos[:, self.q_carriage[i]]])
            t_sheave, t_drum, normal = _upper_tangent(centre[:, 1:], p.sheave_radius_m,
                                                      drum[1:], r_wd)
            rope_tension = (tension[:, i] + p.gravity_m_s2 * (
                p.attachment_mass_kg + p.rope_linear_density_kg_m * (
                    p.vertical_rope_length_m - wound[:, i])))
            catenary = self._catenary(x, t_drum, t_sheave, _waves(u_cat, k), rope_tension)
            start = np.arctan2(normal[:, 1], normal[:, 0])
            angle = start[:, None] + (np.pi - start[:, None]) * np.linspace(0, 1, ARC_POINTS)
            arc = np.stack([np.full(angle.shape, x),
                            centre[:, 1:2] + p.sheave_radius_m * np.cos(angle),
                            centre[:, 2:3] + p.sheave_radius_m * np.sin(angle)], axis=-1)
            ropes.append(np.concatenate([catenary, arc[:, 1:], vertical[:, 1:]], axis=1))
            attach = skip_pos + skip_rot @ np.array([x, 0.0, 0.0])
            links.append(np.stack([bottom, attach], axis=1))
        return Frames(xpos[:, self.bodies], xquat[:, self.bodies],
                      np.stack(ropes, axis=1), np.stack(links, axis=1))

    def _catenary(self, x: float, t_drum: np.ndarray, t_sheave: np.ndarray, waves: np.ndarray,
                  tension: np.ndarray) -> np.ndarray:
        """Polyline (F, M, 3) from the drum to the sheave tangent point (y-z points (F, 2))."""
        p = self.p
        nf = len(t_drum)
        phi = self.cat_phi
        chord = t_sheave - t_drum                                   # (F, 2), up and towards y=0
        yz = t_drum[:, None, :] + phi[None, :, None] * chord[:, None, :]
        length = np.linalg.norm(chord, axis=1)
        along = waves @ self.cat_interp.T
        yz -= along[..., None] * (chord / length[:, None])[:, None, :]  # + is towards the drum
        span = np.abs(chord[:, 0])
        rise = chord[:, 1]
        h = tension * np.cos(math.radians(p.catenary_angle_deg))
        a = h / (p.rope_linear_density_kg_m * p.gravity_m_s2)
        sag = np.zeros((nf, len(phi)))
        ok = np.isfinite(a) & (a > 0) & (span > 0)
        if ok.any():
            a_, l_, r_ = a[ok, None], span[ok, None], rise[ok, None]
            s0 = l_ / 2 - a_ * np.arcsinh(r_ / (2 * a_ * np.sinh(l_ / (2 * a_))))
            s = phi[None, :] * l_
            z = 2 * a_ * np.sinh((s - 2 * s0) / (2 * a_)) * np.sinh(s / (2 * a_))
            sag[ok] = phi[None, :] * r_ - z
        yz[..., 1] -= sag
        return np.concatenate([np.full((nf, len(phi), 1), x), yz], axis=-1)


def _rotate(quat_wxyz: np.ndarray, v) -> np.ndarray:
    out = np.zeros(3)
    mujoco.mju_rotVecQuat(out, np.asarray(v, dtype=float), quat_wxyz)
    return out


def _waves(u: np.ndarray, k: float) -> np.ndarray:
    """Material displacements (F, j+1) of a span's node chain minus their uniform-strain share,
    exaggerated by ``k`` about the first frame (F, j+1; both ends 0)."""
    frac = np.linspace(0.0, 1.0, u.shape[1])
    w = u - (u[:, :1] + frac * (u[:, -1:] - u[:, :1]))
    return w[:1] + k * (w - w[:1])


def _span(top: np.ndarray, bottom: np.ndarray, waves: np.ndarray) -> np.ndarray:
    """Points (F, N+1, 3) at j/N from ``top`` to ``bottom``, node j moved up by waves[:, j]."""
    frac = np.linspace(0.0, 1.0, waves.shape[1])
    pts = top[:, None, :] + frac[None, :, None] * (bottom - top)[:, None, :]
    pts[..., 2] += waves
    return pts


def _upper_tangent(c1: np.ndarray, r1: float, c2: np.ndarray, r2: float
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Common tangent over the top of two circles in the y-z plane (centres (F, 2) and (2,)):
    tangent points on circle 1 and circle 2, and the unit normal pointing away from both."""
    delta = c2[None, :] - c1
    dist = np.linalg.norm(delta, axis=1, keepdims=True)
    u = delta / dist
    perp = np.column_stack([-u[:, 1], u[:, 0]])
    perp *= np.sign(perp[:, 1:2] + 1e-300)                 # the side facing up
    c = (r1 - r2) / dist
    normal = c * u + np.sqrt(np.clip(1 - c * c, 0, None)) * perp
    return c1 + r1 * normal, c2[None, :] + r2 * normal, normal


# ----------------------------------------------------------------------------------- writing
@dataclass
class _Run:
    """One rollout to write, under ``prefix`` (``""`` or ``"pid/"``)."""

    name: str
    prefix: str
    rollout: Rollout
    error: str | None
    series: list[Series]
    color: Color | None     # one colour for every series (comparisons), else per series


def default_exaggeration(r: Rollout) -> float:
    """1000 for the lab preset (micrometre motion), 1 otherwise (the deep shaft moves cm)."""
    return DEFAULT_EXAGGERATION.get(r.meta.get("preset"), 1.0)


def write_recording(rollout: Rollout, path: str | os.PathLike, params: PlantParams,
                    error: str | None = None, *, exaggeration: float | None = None) -> None:
    """Write one rollout as a rerun recording at ``path`` (.rrd).

    ``rollout.samples_done`` samples are written; ``error`` (a run that stopped) is logged at
    the failure time. ``exaggeration`` scales carriage and skip motion in the 3D view
    (default :func:`default_exaggeration`)."""
    k = default_exaggeration(rollout) if exaggeration is None else float(exaggeration)
    run = _Run(_run_title(rollout.meta), "", rollout, error, signal_series(rollout), None)
    _write(path, [run], params, k, APPLICATION_ID, run.name)


def record(rollout: Rollout, path: str | os.PathLike, *, error: str | None = None,
           exaggeration: float | None = None) -> None:
    """Write ``rollout`` as a rerun recording at ``path`` (open it with ``rerun PATH``), with
    the parameter set it ran on.

    >>> import twin, tempfile, os
    >>> r = twin.simulate(twin.preset("lab"), "pid", duration_s=0.2)
    >>> path = os.path.join(tempfile.mkdtemp(), "run.rrd")
    >>> twin.record(r, path); os.path.getsize(path) > 0
    True
    """
    if not isinstance(rollout, Rollout):
        raise BadInput("rollout", f"must be a twin.Rollout (got {type(rollout).__name__})")
    if rollout.params is None:
        raise BadInput("rollout", "has no parameter set (made outside twin.simulate?); use "
                                  "write_recording(rollout, path, params)")
    check_record_path(path, "path")
    files.check_output_file(path, "path")
    write_recording(rollout, path, rollout.params, error, exaggeration=exaggeration)


def check_record_path(path: str | os.PathLike, field: str) -> None:
    """Refuse a recording path not ending in .rrd (BadInput naming ``field``): the viewer
    (``rerun PATH``) picks its loader by the extension, so e.g. ``run.txt`` would open as a
    text document."""
    if Path(path).suffix.lower() != ".rrd":
        raise BadInput(field, f"must end in .rrd (got {str(path)!r})")


def write_comparison(rollouts: Mapping[str, Rollout], path: str | os.PathLike,
                     params: PlantParams, *, errors: Mapping[str, str] | None = None,
                     exaggeration: float | None = None, title: str | None = None) -> None:
    """Write several rollouts of one plant into one recording, each under its own entity
    prefix (``{name}/tension/left``, ``{name}/hoist/...``) so their signals overlay; the hoists
    stand side by side in the 3D view. ``errors`` maps a name to the error of a run that
    stopped (its rollout is then partial)."""
    if not rollouts:
        raise ValueError("write_comparison needs at least one rollout")
    errors = errors or {}
    first = next(iter(rollouts.values()))
    k = default_exaggeration(first) if exaggeration is None else float(exaggeration)
    runs = []
    for i, (name, r) in enumerate(rollouts.items()):
        color = PALETTE[i % len(PALETTE)]
        series = comparison_series(signal_series(r), name, color)
        runs.append(_Run(name, f"{name}/", r, errors.get(name), series, color))
    meta = dict(first.meta)
    meta.pop("controller", None)
    _write(path, runs, params, k, COMPARISON_APPLICATION_ID,
           title or f"{_run_title(meta)}: {', '.join(rollouts)}")


def comparison_series(series: list[Series], name: str, color: Color) -> list[Series]:
    """A comparison's series of run ``name``: labels prefixed, one colour (lighter right)."""
    return [dataclasses.replace(s, label=f"{name} {s.label}", color=_shade(
        color, 1.8) if "/right" in s.path else color) for s in series]


def _run_title(meta: Mapping) -> str:
    parts = [str(meta[key]) for key in ("preset", "controller") if meta.get(key)]
    if meta.get("condition") is not None:
        parts.append(f"condition {meta['condition']}")
    return " / ".join(parts) or "hoist-twin run"


def _write(path: str | os.PathLike, runs: list[_Run], params: PlantParams, k: float,
           app_id: str, title: str) -> None:
    scenes = [_scene(run, params, k) for run in runs]
    blueprint = default_blueprint(runs, k, any(s is not None for s, _ in scenes))
    with _atomic_recording(path, app_id, blueprint) as rec, \
            catch_and_log_exceptions(context="hoist-twin recording", strict=True):
        rec.send_recording_name(title)
        rec.log("/", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        for i, (run, (scene, note)) in enumerate(zip(runs, scenes, strict=True)):
            _log_signals(rec, run)
            _log_events(rec, run)
            _log_about(rec, run, k, note)
            if scene is not None:
                geometry, frames, times = scene
                offset = np.array([3.0 * params.rope_spacing_m * i, 0.0, 0.0])
                _log_scene(rec, run, geometry, frames, times, k, offset)


def scene_geometry(r: Rollout, params: PlantParams) -> tuple[HoistGeometry | None, str | None]:
    """The 3D geometry for a run's stored frames, or None and a note saying why there is
    none (an ODE run, frames that do not fit the model)."""
    if r.meta.get("plant", "mujoco") != "mujoco":
        return None, f"no 3D scene: the {r.meta['plant']} plant stores no MuJoCo qpos frames"
    plant = MujocoPlant(params, r.meta.get("timestep_s") or choose_timestep(params))
    if r.frame_qpos.ndim != 2 or r.frame_qpos.shape[1] != plant.model.nq:
        return None, (f"no 3D scene: the stored frames have {r.frame_qpos.shape[-1]} columns, "
                      f"the model has nq = {plant.model.nq}")
    return HoistGeometry(plant), None


def _scene(run: _Run, params: PlantParams, k: float):
    """(HoistGeometry, Frames, frame times) or None, and a note when there is no 3D scene."""
    r = run.rollout
    geometry, note = scene_geometry(r, params)
    if geometry is None:
        return None, note
    idx = r.frame_samples
    if len(idx) == 0:
        return None, "no 3D scene: no frame was reached"
    frames = geometry.frames(r.frame_qpos[: len(idx)], r.tension_n[idx], k)
    return (geometry, frames, r.time_s[idx]), None


def _off() -> BadInput:
    return BadInput("--record", "rerun logging is switched off (RERUN=off in the environment): "
                                "no recording written")


def check_recording_enabled() -> None:
    """BadInput naming --record when rerun logging is switched off (``RERUN=off``): checked
    before a run that is to be recorded, not after it."""
    if os.environ.get("RERUN", "").strip().lower() in ("0", "false", "off", "no"):
        raise _off()


@contextlib.contextmanager
def _atomic_recording(path: str | os.PathLike, app_id: str,
                      blueprint: rrb.Blueprint) -> Iterator[rr.RecordingStream]:
    """A recording stream saving to a temporary file renamed to ``path`` on success only."""
    target = Path(path)
    tmp = files.temp_beside(target, "")
    off = _off()
    check_recording_enabled()   # before making a stream, which would warn when dropped
    rec = rr.RecordingStream(app_id, recording_id=uuid.uuid4())
    if not rr.is_enabled(rec):
        raise off
    done = False
    try:
        rec.save(tmp, default_blueprint=blueprint)
        yield rec
        rec.flush()
        done = True
    finally:
        rec.disconnect()
        if done:
            os.replace(tmp, target)
        else:
            tmp.unlink(missing_ok=True)


def _duration(times: np.ndarray) -> rr.TimeColumn:
    return rr.TimeColumn(TIMELINE, duration=np.asarray(times, dtype=float))


def _log_signals(rec: rr.RecordingStream, run: _Run, start: int = 0, stop: int | None = None,
                 static: bool = True) -> None:
    """Send ``run.series`` (samples ``start`` .. ``stop - 1``, default up to ``samples_done``,
    as the series were made) and the +/-10 % limit lines over that span; ``static``: the
    legend names and colours too (once per entity)."""
    r = run.rollout
    n = r.samples_done if stop is None else stop
    if n <= start:
        return
    indexes = {1: [_duration(r.time_s[start:n])]}
    for s in run.series:
        if s.stride not in indexes:
            indexes[s.stride] = [_duration(r.time_s[_first(start, s.stride):n:s.stride])]
        path = run.prefix + s.path
        unit = f" ({s.unit})" if s.unit and s.unit != "1" else ""
        if static:
            if s.width == 1:
                names = [f"{s.label}{unit}"]
                colors = [s.color]
            else:
                names = [f"{s.label}[{j}]{unit}" for j in range(s.width)]
                colors = [PALETTE[j % len(PALETTE)] for j in range(s.width)]
            rec.log(path, rr.SeriesLines(names=names, colors=colors, widths=1.5), static=True)
        if len(s.values):
            rec.send_columns(path, indexes=indexes[s.stride],
                             columns=rr.Scalars.columns(scalars=s.values))
    ends = [_duration(r.time_s[[start, n - 1]])]
    for sign, name in ((1, "upper"), (-1, "lower")):
        path = f"{run.prefix}tension/ratio_limits/{name}"
        if static:
            label = f"{'+' if sign > 0 else '-'}{100 * REGULATION_LIMIT:g} % limit"
            rec.log(path, rr.SeriesLines(names=[label], colors=[LIMIT_COLOR], widths=1.0),
                    static=True)
        rec.send_columns(path, indexes=ends, columns=rr.Scalars.columns(
            scalars=np.full(2, sign * REGULATION_LIMIT)))


def _period(r: Rollout) -> float:
    return r.meta.get("control_period_s") or (
        float(r.time_s[1] - r.time_s[0]) if r.samples > 1 else 1e-3)


def fault_events(r: Rollout, n: int) -> list[tuple[float, str, str]]:
    """(time, level, text) of the injected fault windows over the first ``n`` samples."""
    period = _period(r)
    events = []
    for i, side in enumerate(SIDES):
        for a, b in fault_windows(r.time_s[:n], r.fault_injected[:n, i]):
            events.append((a, "WARN", f"{side} EMA fault injected (ground truth)"))
            if b < r.time_s[n - 1]:
                events.append((b + period, "INFO", f"{side} EMA fault removed"))
    return events


def end_event(run: _Run) -> tuple[float, str, str]:
    """The run's last event: its error at the failure time, or its completion."""
    r, n = run.rollout, run.rollout.samples_done
    period = _period(r)
    if run.error:
        return (n * period, "ERROR", run.error)
    return ((n - 1) * period if n else 0.0, "INFO", f"{run.name}: run complete, {n} samples")


def _send_events(rec: rr.RecordingStream, run: _Run,
                 events: list[tuple[float, str, str]]) -> None:
    if not events:
        return
    events = sorted(events, key=lambda e: e[0])
    t, level, text = zip(*events, strict=True)
    rec.send_columns(f"{run.prefix}events", indexes=[_duration(np.array(t))],
                     columns=rr.TextLog.columns(text=list(text), level=list(level)))


def _log_events(rec: rr.RecordingStream, run: _Run) -> None:
    r = run.rollout
    _send_events(rec, run, [(0.0, "INFO", f"{run.name}: run started"),
                            *fault_events(r, r.samples_done), end_event(run)])


def _log_about(rec: rr.RecordingStream, run: _Run, k: float, note: str | None) -> None:
    r, n = run.rollout, run.rollout.samples_done
    meta = r.meta
    lines = [f"# {run.name}", ""]
    if run.error:
        lines += [f"**The run stopped:** {run.error}", "",
                  f"The recording holds the {n} samples that ran.", ""]
    lines += ["| | |", "|---|---|"]
    lines += [f"| {key} | {meta[key]} |" for key in
              ("preset", "controller", "plant", "condition", "seed", "duration_s",
               "control_period_s", "timestep_s") if key in meta]
    lines.append(f"| samples recorded | {n} |")
    if n:
        m = r.metrics()
        lines += [f"| rms dF | {m['rms_n']:.5g} N |", f"| max abs dF | {m['max_abs_n']:.5g} N |",
                  f"| max dF / F_avg | {100 * m['max_ratio']:.3g} % |",
                  f"| within +/-{100 * REGULATION_LIMIT:g} % | {m['within_regulation']} |"]
    lines += ["", "## 3D view", ""]
    if note:
        lines.append(note + ".")
    elif k != 1:
        lines.append(f"**Carriage, skip and rope-end motion and the rope waves are exaggerated "
                     f"x{k:g}** about the static equilibrium and the nominal hoisting; the "
                     "drum, sheave and rotor angles are true.")
    else:
        lines.append("True scale (no exaggeration).")
    lines += ["", "## Signals (SI units)", "",
              "`tension/*` N (ratio dimensionless, limits +/-10 %), `ema/*/current*` A, "
              "`ema/*/position` m (carriage d_s, up), `ema/*/force` N, `ema/*/speed` rad/s "
              "(motor), `ema/*/torque` N m (produced), `skip/roll` rad, `skip/position` m, "
              "`faults/*/injected` lost-effectiveness ground truth, `observer/*`, "
              "`allocation/*`, `controller/*` controller telemetry."]
    rec.log(f"{run.prefix}about", rr.TextDocument("\n".join(lines),
                                                  media_type=rr.MediaType.MARKDOWN), static=True)


def _log_scene(rec: rr.RecordingStream, run: _Run, g: HoistGeometry, frames: Frames,
               times: np.ndarray, k: float, offset: np.ndarray) -> None:
    _log_scene_static(rec, run, g, k, offset)
    _log_frames(rec, run, g, frames, times)


def _log_scene_static(rec: rr.RecordingStream, run: _Run, g: HoistGeometry, k: float,
                      offset: np.ndarray) -> None:
    """The hoist's geoms in their body frames, the rope and load-cell line styles, the
    scene label."""
    root = f"{run.prefix}hoist"
    rec.log(root, rr.Transform3D(translation=offset), static=True)
    m, p = g.model, g.p
    for geom in range(m.ngeom):
        arch = g.geom_archetype(geom)
        body = int(m.geom_bodyid[geom])
        parent = "world" if body == 0 else g.body_name(body)
        if arch is not None:
            rec.log(f"{root}/{parent}/{g.geom_name(geom)}", arch, static=True)
    rope_colors = [_shade(c, 0.8) for c in SIDE_COLORS] if run.color is None else \
        [run.color, _shade(run.color, 0.6)]
    for name, radius in (("ropes", 1.5), ("load_cells", 3.0)):
        rec.log(f"{root}/{name}", rr.LineStrips3D.from_fields(
            colors=rope_colors, radii=rr.components.Radius.ui_points([radius, radius]),
            labels=list(SIDES)), static=True)
    label = f"{run.name}: carriage and skip motion x{k:g}" if k != 1 else f"{run.name}: true scale"
    top = [0.0, 0.0, p.vertical_rope_length_m + 3 * p.sheave_radius_m]
    rec.log(f"{root}/label", rr.Points3D([top], labels=[label], radii=[1e-6],
                                         show_labels=True), static=True)


def _log_frames(rec: rr.RecordingStream, run: _Run, g: HoistGeometry, frames: Frames,
                times: np.ndarray) -> None:
    """Body poses and rope polylines at the stored frames' ``times``."""
    nf = len(times)
    if nf == 0:
        return
    root = f"{run.prefix}hoist"
    index = [_duration(times)]
    for j, body in enumerate(g.bodies):
        rec.send_columns(f"{root}/{g.body_name(body)}", indexes=index,
                         columns=rr.Transform3D.columns(
                             translation=frames.xpos[:, j],
                             quaternion=frames.xquat[:, j][:, [1, 2, 3, 0]]))
    for name, strips in (("ropes", frames.ropes), ("load_cells", frames.links)):
        rec.send_columns(f"{root}/{name}", indexes=index, columns=rr.LineStrips3D.columns(
            strips=strips.reshape(nf * 2, *strips.shape[2:])).partition(np.full(nf, 2)))


# --------------------------------------------------------------------------------- blueprint
def _contents(runs: list[_Run], paths: list[str]) -> list[str]:
    return [f"+ /{run.prefix}{path}" for run in runs for path in paths]


def default_blueprint(runs: list[_Run], k: float, has_scene: bool) -> rrb.Blueprint:
    """3D view and run information on the left; tension, EMA and observer/allocation panels
    (views grouped as the series say) on the right."""
    panels: dict[str, dict[str, list[str]]] = {g: {} for g in (TENSION, EMA, OBSERVER, PLANT)}
    for s in runs[0].series:
        panels[s.group].setdefault(s.panel, []).append(s.path)
    injected = [s.path for s in runs[0].series if s.path.startswith("faults/")]

    def view(title: str, paths: list[str]) -> rrb.TimeSeriesView:
        contents = _contents(runs, paths)
        if "tension/ratio" in paths:        # the limits once, also in comparisons
            contents += _contents(runs[:1], ["tension/ratio_limits/**"])
        if any(path.endswith("/indicator") for path in paths):   # against the ground truth
            contents += _contents(runs, injected)
        return rrb.TimeSeriesView(name=title, origin="/", contents=contents)

    def tabs(group: str, name: str) -> rrb.Tabs:
        return rrb.Tabs(*[view(title, paths) for title, paths in panels[group].items()],
                        name=name)

    views = [view(title, paths) for title, paths in panels[TENSION].items()]

    scene_name = (f"Hoist 3D: carriage and skip motion x{k:g} (exaggerated)" if k != 1
                  else "Hoist 3D (true scale)")
    left: list[rrb.View | rrb.Container] = []
    if has_scene:
        left.append(rrb.Spatial3DView(name=scene_name, origin="/",
                                      contents=_contents(runs, ["hoist/**"])))
    info = [rrb.TextDocumentView(name=f"About {run.name}", origin=f"/{run.prefix}about")
            for run in runs]
    info += [rrb.TextLogView(name="Events", origin="/",
                             contents=_contents(runs, ["events"]))]
    left.append(rrb.Tabs(*info, tabs(PLANT, "Plant"), name="Run"))
    right = rrb.Vertical(*views, tabs(EMA, "EMA"), tabs(OBSERVER, "Observer / allocation"),
                         row_shares=[2] * len(views) + [2, 2])
    layout = rrb.Horizontal(rrb.Vertical(*left, row_shares=[3, 1][:len(left)]), right,
                            column_shares=[2, 3])
    return rrb.Blueprint(layout, rrb.TimePanel(timeline=TIMELINE, state="expanded"),
                         rrb.BlueprintPanel(state="collapsed"),
                         rrb.SelectionPanel(state="collapsed"))
