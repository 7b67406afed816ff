"""The rope, written once: how each span is cut into segments, the kinematics of their ends
(SPEC Sec. 2), and the per-segment law that the MJCF builder, the MuJoCo plant's run-time
updates and the ODE all use.

A span of length l cut into segments of length l_seg has, per segment (SI units):

* stiffness EA / l_seg (N/m) and Kelvin-Voigt damping tau EA / l_seg (N s/m);
* consistent (linear-shape) mass: kinetic energy rho l_seg (a^2 + a b + b^2)/6 for end
  velocities a, b, i.e. rho l_seg on the mean (a + b)/2 plus rho l_seg / 12 on the stretch
  rate a - b (the MJCF's tendon armatures). ``rope_mass_lumping`` = lambda moves the stretch
  share toward the lumped mass (rho l_seg / 4, half the segment at each end):
  rho l_seg (1 + 2 lambda) / 12. lambda = 1/2 is the mixed (averaged lumped and consistent)
  mass, which cancels the leading dispersion error of linear elements: consistent mass
  makes short waves travel too fast, lumped too slow;
* weight rho g l_seg, half carried at each end;
* tension-only: the segment force is T = max(0, EA/l_seg (e - o) + c e') for stretch e,
  stretch rate e' and natural-length offset o (the winding disturbance on the drum-end
  catenary segment, a longer right rope on its vertical segments): a Kelvin-Voigt rope whose
  force is clamped at zero, so it never pushes. A slack segment carries nothing, damping
  included; the damping force may start a segment pulling up to tau = c/(EA/l_seg) before its
  stretch reaches zero when it re-tightens fast (2 ms on the deep shaft, 20 us on the lab),
  which is the clamped law's smoothing of a Kelvin-Voigt snatch (a force jump c e' at e = 0).
  The load-cell links follow the same law.

Asymmetry: the right rope's EA is (1 + ``rope_ea_mismatch``) and its mass per metre
(1 + ``rope_density_mismatch``) times the left's; its unstretched vertical span is
``rope_length_mismatch_m`` longer (the extra length is in the hanging rope and stays there as
it winds).

Coordinates are material displacements along the rope, positive toward the drum.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from twin.errors import BadInput
from twin.plant.params import PlantParams

SIDES = ("left", "right")

Linear = dict[str, float]     # a linear form: coordinate name -> coefficient


def catenary_segments(p: PlantParams) -> int:
    """Segments of the catenary: the vertical span's segment length, at least one (N = 1 gives
    one segment per span, exactly SPEC). A short catenary cut as finely as a kilometre of
    vertical rope would only add stiff, light segments that shrink the stable time step."""
    if p.rope_segments == 1:
        return 1
    return max(1, round(p.rope_segments * p.catenary_length_m / p.vertical_rope_length_m))


def _combine(*terms: tuple[float, Linear]) -> Linear:
    out: dict[str, float] = {}
    for scale, form in terms:
        for name, coef in form.items():
            out[name] = out.get(name, 0.0) + scale * coef
    return {k: c for k, c in out.items() if c != 0.0}


@dataclass(frozen=True)
class RopeSegment:
    """One segment: ``a`` and ``b`` are the axial material displacements of its ends (``a``
    nearer the drum), as linear forms in the generalized coordinates."""

    side: int            # 0 left, 1 right
    span: str            # "catenary" | "vertical"
    index: int
    a: Linear
    b: Linear

    @property
    def side_name(self) -> str:
        return SIDES[self.side]

    @property
    def stretch(self) -> Linear:
        """a - b: positive in tension."""
        return _combine((1.0, self.a), (-1.0, self.b))

    @property
    def mean(self) -> Linear:
        """(a + b)/2."""
        return _combine((0.5, self.a), (0.5, self.b))


def segments(p: PlantParams) -> list[RopeSegment]:
    """Every segment, per side: the catenary from the drum groove (r_wd theta_wd) to the
    sheave (r_s theta_s - d_s sin theta_qx), then the vertical span from the sheave
    (r_s theta_s + d_s) to the rope end (d_cn); interior nodes are their own coordinates."""
    s, nc, n = p.sin_qx, catenary_segments(p), p.rope_segments
    out = []
    for i, (side, r_wd) in enumerate(zip(SIDES, p.drum_radii_m, strict=True)):
        sheave, carriage = f"{side}_sheave_hinge", f"{side}_carriage_slide"
        cat = ([{"drum_hinge": r_wd}] +
               [{f"{side}_catenary_node{j}_slide": 1.0} for j in range(1, nc)] +
               [{sheave: p.sheave_radius_m, carriage: -s}])
        ver = ([{sheave: p.sheave_radius_m, carriage: 1.0}] +
               [{f"{side}_vertical_node{j}_slide": 1.0} for j in range(1, n)] +
               [{f"{side}_rope_end_slide": 1.0}])
        for span, nodes in (("catenary", cat), ("vertical", ver)):
            out += [RopeSegment(i, span, k, nodes[k], nodes[k + 1])
                    for k in range(len(nodes) - 1)]
    return out


def vertical_length(p: PlantParams, side: int) -> float:
    """Unstretched vertical span of ``side`` at t = 0, m (the right one longer by
    ``rope_length_mismatch_m``)."""
    return p.vertical_rope_length_m + (p.rope_length_mismatch_m if side == 1 else 0.0)


def segment_length(p: PlantParams, span: str, length_m=None, side: int = 0):
    """Segment length of ``span`` (the vertical span at ``length_m``, default ``side``'s t = 0
    length), m; arrays broadcast."""
    if span == "catenary":
        return p.catenary_length_m / catenary_segments(p)
    return (vertical_length(p, side) if length_m is None else length_m) / p.rope_segments


def ea(p: PlantParams, side=0):
    """EA of ``side``'s rope, N (``side`` may be an array of 0/1)."""
    if isinstance(side, int):
        return p.rope_ea_n * (1.0 + p.rope_ea_mismatch) if side == 1 else p.rope_ea_n
    return p.rope_ea_n * (1.0 + p.rope_ea_mismatch * side)


def density(p: PlantParams, side=0):
    """Mass per metre of ``side``'s rope, kg/m (``side`` may be an array of 0/1)."""
    rho = p.rope_linear_density_kg_m
    if isinstance(side, int):
        return rho * (1.0 + p.rope_density_mismatch) if side == 1 else rho
    return rho * (1.0 + p.rope_density_mismatch * side)


def stiffness(p: PlantParams, l_seg, side=0):
    """EA / l_seg, N/m."""
    return ea(p, side) / l_seg


def damping(p: PlantParams, l_seg, side=0):
    """Kelvin-Voigt damping tau EA / l_seg, N s/m."""
    return p.rope_damping_time_s * stiffness(p, l_seg, side)


def mean_mass(p: PlantParams, l_seg, side=0):
    """rho l_seg: the element mass's share on the mean velocity (a + b)/2, kg."""
    return density(p, side) * l_seg


def stretch_mass(p: PlantParams, l_seg, side=0):
    """rho l_seg (1 + 2 lambda) / 12: the element mass's share on the stretch rate a - b, kg
    (lambda = ``rope_mass_lumping``: 0 consistent, 1/2 mixed, 1 lumped)."""
    return density(p, side) * l_seg / 12 * (1.0 + 2.0 * p.rope_mass_lumping)


def weight(p: PlantParams, l_seg, side=0):
    """rho g l_seg, N."""
    return density(p, side) * p.gravity_m_s2 * l_seg


def vertical_offset(p: PlantParams, side: int) -> float:
    """Natural-length offset o of each vertical segment of ``side``, m: the right rope's
    extra length spread over its N segments."""
    return p.rope_length_mismatch_m / p.rope_segments if side == 1 else 0.0


def tension(k, c, stretch, rate, offset=0.0):
    """The tension-only segment law T = max(0, k (e - o) + c e'), N; arrays broadcast."""
    return np.maximum(k * (stretch - offset) + c * rate, 0.0)


def check_taut(p: PlantParams, forces: np.ndarray) -> None:
    """Refuse a static equilibrium in which a rope element would have to push."""
    if forces.min() < -1e-9 * p.conveyance_weight_n:
        key = "plant_overrides.rope_length_mismatch_m" if p.rope_length_mismatch_m else \
            "plant_overrides.load_offset_m"
        raise BadInput(key, "leaves a rope slack at rest (the static equilibrium needs a "
                            f"push of {-forces.min():.4g} N from a rope element)")


def check_stops(p: PlantParams, carriage_m: Iterable[float]) -> None:
    """Refuse a static equilibrium with a carriage beyond its end stop (``carriage_stroke_m``
    smaller than the carriage's static displacement): the equilibrium is solved with the
    stops free, as they are in every run that starts between them."""
    if p.carriage_stroke_m <= 0:
        return
    worst = max(abs(float(d)) for d in carriage_m)
    if worst > p.carriage_stroke_m:
        raise BadInput("plant_overrides.carriage_stroke_m",
                       f"{p.carriage_stroke_m:g} m is less than the carriages' static "
                       f"displacement {worst:.4g} m: they would rest on their end stops")
