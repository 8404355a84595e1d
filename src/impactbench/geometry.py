"""Contact geometry: the point of impact of a scene, and its bodies in the contact frame.

:func:`contact` finds where the two shapes of a scene touch and expresses both
bodies in the contact frame of Routh's method (*General Solution of the Rigid
Body Impact Problem*, Fig. 1: normal +y into body 1, tangent +x), as
:func:`impactbench.solve` takes them.

Contact tolerances (metres): the shapes may start up to
:data:`GAP_TOLERANCE` apart or :data:`OVERLAP_TOLERANCE` into each other;
two candidate contact points whose gaps differ by less than
:data:`FLAT_TOLERANCE` times the size of the pair count as a line contact
(a box or rod lying flat), which has no single point of impact and is
rejected.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from .body import Body
from .scene_io import validate_scene
from .scene_model import Box, Disk, Ground, Rod, Scene, SceneBody, radius_of_gyration

__all__ = ["FLAT_TOLERANCE", "GAP_TOLERANCE", "OVERLAP_TOLERANCE", "Contact", "contact"]

GAP_TOLERANCE = 1e-4
"""Largest gap between the two shapes that still counts as touching, m."""
OVERLAP_TOLERANCE = 1e-5
"""Largest overlap of the two shapes that is accepted (and reported as a negative gap), m."""
FLAT_TOLERANCE = 1e-6
"""Relative tie of two candidate contact points (a line contact), fraction of the pair's size."""

Vec = tuple[float, float]


@dataclass(frozen=True, slots=True)
class Contact:
    """The point of impact of a scene and both bodies in the seed's contact frame.

    The contact frame has its origin at ``point``, +y along ``normal`` (into
    body 1) and +x along ``tangent = (normal_y, -normal_x)``: a rotation of
    the world frame (tangent x normal = +z), so counter-clockwise ``omega``
    keeps its sign. ``body1`` / ``body2`` carry x, y (m), u, v (m/s) and omega
    (rad/s) in that frame, as :func:`impactbench.solve` takes them.
    """

    body1: Body
    """The body the normal points into, in the contact frame."""
    body2: Body
    """The other body (``Body.fixed()`` for the ground), in the contact frame."""
    index1: int
    """Index in ``scene.bodies`` of body 1."""
    index2: int
    """Index in ``scene.bodies`` of body 2."""
    point: Vec
    """Point of impact, world frame, m (midway between the two surfaces)."""
    normal: Vec
    """Unit common normal, world frame, pointing from body 2 into body 1."""
    tangent: Vec
    """Unit tangent, world frame, ``(normal[1], -normal[0])``."""
    gap: float
    """Distance between the surfaces along the normal, m: > 0 apart, < 0 overlapping."""


def _sub(p: Vec, q: Vec) -> Vec:
    return (p[0] - q[0], p[1] - q[1])


def _dot(p: Vec, q: Vec) -> float:
    return p[0] * q[0] + p[1] * q[1]


def _cross(p: Vec, q: Vec) -> float:
    return p[0] * q[1] - p[1] * q[0]


def _core(body: SceneBody) -> tuple[list[Vec], float]:
    """The shape as a convex core (1, 2 or 4 world vertices, CCW) swept by a radius, m."""
    shape = body.shape
    cx, cy = body.position
    ca, sa = math.cos(body.angle), math.sin(body.angle)

    def world(lx: float, ly: float) -> Vec:
        return (cx + ca * lx - sa * ly, cy + sa * lx + ca * ly)

    if isinstance(shape, Disk):
        return [(cx, cy)], shape.radius
    if isinstance(shape, Rod):
        h = shape.length / 2.0
        return [world(-h, 0.0), world(h, 0.0)], shape.thickness / 2.0
    if isinstance(shape, Box):
        w, h = shape.width / 2.0, shape.height / 2.0
        return [world(-w, -h), world(w, -h), world(w, h), world(-w, h)], 0.0
    raise ValueError("the ground has no core")  # pragma: no cover - callers exclude it


def _edges(core: list[Vec]) -> list[tuple[Vec, Vec]]:
    if len(core) == 1:
        return []
    if len(core) == 2:
        return [(core[0], core[1])]
    return [(core[i], core[(i + 1) % len(core)]) for i in range(len(core))]


def _closest(p: Vec, core: list[Vec], tiny: float) -> tuple[float, Vec, Vec | None]:
    """Signed distance of point ``p`` from ``core`` (negative inside a polygon), the
    closest point of the core, and the unit normal from the core towards ``p`` (None
    when it is not defined: ``p`` within ``tiny`` m of a vertex, or on a segment's line)."""
    if len(core) == 1:
        d = _sub(p, core[0])
        dist = math.hypot(*d)
        return dist, core[0], (d[0] / dist, d[1] / dist) if dist > tiny else None
    polygon = len(core) > 2
    inside = polygon
    best: tuple[float, Vec, Vec | None] = (math.inf, core[0], None)
    for a, b in _edges(core):
        ab = _sub(b, a)
        length = math.hypot(*ab)
        t = min(1.0, max(0.0, _dot(_sub(p, a), ab) / (length * length)))
        q = (a[0] + t * ab[0], a[1] + t * ab[1])
        d = _sub(p, q)
        dist = math.hypot(*d)
        side = _cross(ab, _sub(p, a)) / length  # > 0: left of a->b, inside a CCW polygon
        inside = inside and side > 0.0
        interior = tiny < t * length < length - tiny  # closest to the edge, not an end
        if interior and polygon:
            normal: Vec | None = (ab[1] / length, -ab[0] / length)  # outward
        elif interior:
            sign = 1.0 if side < 0.0 else -1.0
            normal = (sign * ab[1] / length, -sign * ab[0] / length) if abs(side) > tiny else None
        else:
            normal = (d[0] / dist, d[1] / dist) if dist > tiny else None
        if dist < best[0]:
            best = (dist, q, normal)
    if inside:
        # Inside the polygon: the nearest edge, its outward normal, a negative distance.
        return -best[0], best[1], best[2]
    return best


def _proper_crossing(core_a: list[Vec], core_b: list[Vec], eps: float) -> bool:
    """True when an edge of one core crosses an edge of the other (beyond ``eps``, m**2)."""
    for a0, a1 in _edges(core_a):
        for b0, b1 in _edges(core_b):
            d1 = _cross(_sub(a1, a0), _sub(b0, a0))
            d2 = _cross(_sub(a1, a0), _sub(b1, a0))
            d3 = _cross(_sub(b1, b0), _sub(a0, b0))
            d4 = _cross(_sub(b1, b0), _sub(a1, b0))
            if ((d1 > eps and d2 < -eps) or (d1 < -eps and d2 > eps)) and (
                (d3 > eps and d4 < -eps) or (d3 < -eps and d4 > eps)
            ):
                return True
    return False


def _size(core: list[Vec], radius: float) -> float:
    span = max((math.dist(p, q) for p in core for q in core), default=0.0)
    return span + 2.0 * radius


def _describe(body: SceneBody) -> str:
    return type(body.shape).__name__.lower()


def _ground_contact(scene: Scene, free: int) -> tuple[Vec, Vec, float]:
    """Point, normal and gap of the free body ``free`` against the ground y <= 0."""
    body = scene.bodies[free]
    core, radius = _core(body)
    lowest = min(core, key=lambda p: p[1])
    scale = _size(core, radius)
    ties = [p for p in core if p is not lowest and p[1] - lowest[1] <= FLAT_TOLERANCE * scale]
    if ties:
        raise ValueError(
            f"bodies[{free}]: the {_describe(body)} lies flat on the ground (two points at "
            f"the same height within {FLAT_TOLERANCE:g} of its size): a line contact, "
            "not a single point of impact"
        )
    gap = lowest[1] - radius
    return (lowest[0], gap / 2.0), (0.0, 1.0), gap


def _pair_contact(scene: Scene) -> tuple[Vec, Vec, float]:
    """Point, normal (into body 0) and gap of two free bodies, scene order."""
    body_a, body_b = scene.bodies
    core_a, r_a = _core(body_a)
    core_b, r_b = _core(body_b)
    scale = max(_size(core_a, r_a), _size(core_b, r_b))
    tiny = 1e-9 * scale
    candidates: list[tuple[float, Vec, Vec | None]] = []  # (gap, point, normal B->A)
    for v in core_a:
        dist, w, n = _closest(v, core_b, tiny)
        if n is None:
            candidates.append((dist - r_a - r_b, v, None))
            continue
        p_a = (v[0] - r_a * n[0], v[1] - r_a * n[1])
        p_b = (w[0] + r_b * n[0], w[1] + r_b * n[1])
        candidates.append((dist - r_a - r_b, ((p_a[0] + p_b[0]) / 2, (p_a[1] + p_b[1]) / 2), n))
    for v in core_b:
        dist, w, n_ab = _closest(v, core_a, tiny)
        if n_ab is None:
            candidates.append((dist - r_a - r_b, v, None))
            continue
        n = (-n_ab[0], -n_ab[1])
        p_b = (v[0] + r_b * n[0], v[1] + r_b * n[1])
        p_a = (w[0] - r_a * n[0], w[1] - r_a * n[1])
        candidates.append((dist - r_a - r_b, ((p_a[0] + p_b[0]) / 2, (p_a[1] + p_b[1]) / 2), n))
    gap, point, normal = min(candidates, key=lambda c: c[0])
    names = f"the {_describe(body_a)} (bodies[0]) and the {_describe(body_b)} (bodies[1])"
    if gap < -OVERLAP_TOLERANCE:
        raise ValueError(f"bodies: {names} overlap by {-gap:.3g} m (more than {OVERLAP_TOLERANCE:g} m)")
    if gap + r_a + r_b > 0.0 and _proper_crossing(core_a, core_b, 1e-12 * scale * scale):
        # No vertex inside the other core, yet the cores cross: a deep overlap.
        raise ValueError(f"bodies: {names} cross each other (they overlap)")
    tol = FLAT_TOLERANCE * scale
    for other_gap, other_point, _ in candidates:
        if other_gap - gap <= tol and math.dist(other_point, point) > tol:
            raise ValueError(
                f"bodies: {names} touch along a line (two contact points at the same "
                f"distance within {FLAT_TOLERANCE:g} of their size), not at a single point"
            )
    if normal is None:
        raise ValueError(f"bodies: {names} touch vertex on vertex; the common normal is not defined")
    return point, normal, gap


def _contact_body(body: SceneBody, point: Vec, normal: Vec, tangent: Vec, upper: bool) -> Body:
    """``body`` in the contact frame: x, y of its cg from ``point`` (y into the body)."""
    if isinstance(body.shape, Ground):
        return Body.fixed()
    r = _sub(body.position, point)
    y = _dot(r, normal)
    # A disk's normal passes through its centre: x = 0 exactly, not a rounding residue.
    x = 0.0 if isinstance(body.shape, Disk) else _dot(r, tangent)
    return Body(
        mass=body.mass,
        k=radius_of_gyration(body),
        x=x,
        y=y if upper else -y,
        u=_dot(body.velocity, tangent),
        v=_dot(body.velocity, normal),
        omega=body.omega,
    )


def contact(scene: Scene) -> Contact:
    """The point of impact of ``scene`` and its bodies in the seed's contact frame.

    Supported: any shape on the ground (a disk's lowest point, a rod's lower
    end cap, a box's lowest corner) and any pair of free disks, rods and
    boxes whose closest points are unique (disk-disk, disk-rod, disk-box,
    rod-rod, box corner on a box or rod, rod end on a box). Body 1 is
    ``scene.bodies[0]`` unless that is the ground; for a ground contact the
    free body is body 1 and the ground body 2.

    Raises ValueError when the shapes are farther apart than
    :data:`GAP_TOLERANCE`, overlap by more than :data:`OVERLAP_TOLERANCE`, or
    touch along a line (a box or rod lying flat, parallel edges).
    """
    validate_scene(scene)
    grounds = [i for i, b in enumerate(scene.bodies) if isinstance(b.shape, Ground)]
    if grounds:
        index2 = grounds[0]
        index1 = 1 - index2
        point, normal, gap = _ground_contact(scene, index1)
        names = f"the {_describe(scene.bodies[index1])} (bodies[{index1}]) and the ground"
    else:
        index1, index2 = 0, 1
        point, normal, gap = _pair_contact(scene)
        names = "bodies[0] and bodies[1]"
    if gap > GAP_TOLERANCE:
        raise ValueError(f"bodies: {names} are {gap:.3g} m apart; they must touch (gap <= {GAP_TOLERANCE:g} m)")
    if gap < -OVERLAP_TOLERANCE:
        raise ValueError(f"bodies: {names} overlap by {-gap:.3g} m (more than {OVERLAP_TOLERANCE:g} m)")
    tangent = (normal[1], -normal[0])
    return Contact(
        body1=_contact_body(scene.bodies[index1], point, normal, tangent, upper=True),
        body2=_contact_body(scene.bodies[index2], point, normal, tangent, upper=False),
        index1=index1,
        index2=index2,
        point=point,
        normal=normal,
        tangent=tangent,
        gap=gap,
    )
