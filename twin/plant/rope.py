"""The rope, written once: how each span is cut into segments, the kinematics of their ends
(SPEC Sec. 2), and the per-segment law that the MJCF builder, the MuJoCo plant's run-time
updates and the ODE all use.

A span of length l cut into segments of length l_seg has, per segment (SI units):

* stiffness EA / l_seg (N/m) and Kelvin-Voigt damping tau EA / l_seg (N s/m);
* consistent (linear-shape) mass: kinetic energy rho l_seg (a^2 + a b + b^2)/6 for end
  velocities a, b, i.e. rho l_seg on the mean (a + b)/2 plus rho l_seg / 12 on the stretch
  rate a - b (the MJCF's tendon armatures);
* weight rho g l_seg, half carried at each end.

Coordinates are material displacements along the rope, positive toward the drum.
"""

from __future__ import annotations

from dataclasses import dataclass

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


def segment_length(p: PlantParams, span: str, length_m=None):
    """Segment length of ``span`` (the vertical span at ``length_m``, default its t = 0
    length), m; arrays broadcast."""
    if span == "catenary":
        return p.catenary_length_m / catenary_segments(p)
    return (p.vertical_rope_length_m if length_m is None else length_m) / p.rope_segments


def stiffness(p: PlantParams, l_seg):
    """EA / l_seg, N/m."""
    return p.rope_ea_n / l_seg


def damping(p: PlantParams, l_seg):
    """Kelvin-Voigt damping tau EA / l_seg, N s/m."""
    return p.rope_damping_time_s * stiffness(p, l_seg)


def mean_mass(p: PlantParams, l_seg):
    """rho l_seg: the consistent mass's share on the mean velocity (a + b)/2, kg."""
    return p.rope_linear_density_kg_m * l_seg


def stretch_mass(p: PlantParams, l_seg):
    """rho l_seg / 12: the consistent mass's share on the stretch rate a - b, kg."""
    return p.rope_linear_density_kg_m * l_seg / 12


def weight(p: PlantParams, l_seg):
    """rho g l_seg, N."""
    return p.rope_linear_density_kg_m * p.gravity_m_s2 * l_seg
