"""Scenes: two shapes in the x-y plane, posed and moving, about to touch.

World frame: x to the right, y up; ``angle`` is the counter-clockwise rotation
of a body's local x axis from world x (rad); ``omega`` counter-clockwise
(rad/s). A scene is the one input of both the analytic solver (through
:func:`contact`) and the engine adapters.

:func:`scene_from_dict` / :func:`scene_to_dict` / :func:`load_scene` read and
write the JSON / TOML shape of the contract; :func:`contact` finds the point
of impact and expresses both bodies in the seed's contact frame
(``seeds/routh-impulse-diagram.txt``, Fig. 1: normal +y into body 1, tangent
+x); :func:`analytic` solves the impact there and rotates the answer back to
the world.

Contact tolerances (metres): the shapes may start up to
:data:`GAP_TOLERANCE` apart or :data:`OVERLAP_TOLERANCE` into each other;
two candidate contact points whose gaps differ by less than
:data:`FLAT_TOLERANCE` times the size of the pair count as a line contact
(a box or rod lying flat), which has no single point of impact and is
rejected.
"""

from __future__ import annotations

import json
import math
import os
import tomllib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

from .body import Body
from .routh import LAWS, Outcome, solve

__all__ = [
    "FLAT_TOLERANCE",
    "GAP_TOLERANCE",
    "OVERLAP_TOLERANCE",
    "BodyState",
    "Box",
    "Contact",
    "Disk",
    "Ground",
    "Rod",
    "Scene",
    "SceneBody",
    "Shape",
    "Truth",
    "analytic",
    "bounding_radius",
    "contact",
    "contact_velocity",
    "load_scene",
    "radius_of_gyration",
    "scene_from_dict",
    "scene_to_dict",
    "validate_scene",
    "world_state",
]

GAP_TOLERANCE = 1e-4
"""Largest gap between the two shapes that still counts as touching, m."""
OVERLAP_TOLERANCE = 1e-5
"""Largest overlap of the two shapes that is accepted (and reported as a negative gap), m."""
FLAT_TOLERANCE = 1e-6
"""Relative tie of two candidate contact points (a line contact), fraction of the pair's size."""


@dataclass(frozen=True, slots=True)
class Disk:
    """A disk of ``radius`` m; in 3-D engines a cylinder with its axis normal to
    the plane, or a sphere when ``solid == "sphere"``."""

    radius: float
    solid: Literal["cylinder", "sphere"] = "cylinder"


@dataclass(frozen=True, slots=True)
class Rod:
    """A capsule along the local x axis: ``length`` m between the centres of its
    round ends, radius ``thickness / 2`` m."""

    length: float
    thickness: float


@dataclass(frozen=True, slots=True)
class Box:
    """A rectangle ``width`` m along local x and ``height`` m along local y."""

    width: float
    height: float


@dataclass(frozen=True, slots=True)
class Ground:
    """The immovable half-space y <= 0."""


Shape = Disk | Rod | Box | Ground


@dataclass(frozen=True, slots=True)
class SceneBody:
    """One body of a scene: shape, mass, pose and velocity (world frame)."""

    shape: Shape
    mass: float = math.inf
    """kg; ``math.inf`` for the ground."""
    position: tuple[float, float] = (0.0, 0.0)
    """Centre of gravity, m."""
    angle: float = 0.0
    """Rotation of the local x axis from world x, counter-clockwise, rad."""
    velocity: tuple[float, float] = (0.0, 0.0)
    """Velocity of the cg, m/s."""
    omega: float = 0.0
    """Angular velocity, counter-clockwise, rad/s."""
    k: float | None = None
    """Radius of gyration about the cg, m; None for the uniform shape's value."""


@dataclass(frozen=True, slots=True)
class Scene:
    """Two bodies about to collide, with their contact's material."""

    name: str
    bodies: tuple[SceneBody, SceneBody]
    e: float
    mu: float
    mu_static: float | None = None
    gravity: float = 0.0
    """Magnitude of gravity along -y, m/s**2 (0: the impact alone)."""
    tags: tuple[str, ...] = ()


@dataclass(frozen=True, slots=True)
class BodyState:
    """Velocity of one body in the world frame (after an impact, say)."""

    u: float
    """Velocity of the cg along world x, m/s."""
    v: float
    """Velocity of the cg along world y, m/s."""
    omega: float
    """Angular velocity, counter-clockwise, rad/s."""


def bounding_radius(body: SceneBody) -> float:
    """Largest distance of the body's surface from its cg, m (0 for the ground)."""
    shape = body.shape
    if isinstance(shape, Disk):
        return shape.radius
    if isinstance(shape, Rod):
        return shape.length / 2.0 + shape.thickness / 2.0
    if isinstance(shape, Box):
        return 0.5 * math.hypot(shape.width, shape.height)
    return 0.0


def radius_of_gyration(body: SceneBody) -> float:
    """The body's radius of gyration about its cg, m: ``body.k`` if given, else
    the uniform shape's (disk as a cylinder r/sqrt(2) or a sphere r*sqrt(2/5),
    box sqrt((w**2 + h**2)/12), rod as a uniform planar capsule; the ground
    has none and gets 1.0, which no formula uses)."""
    if body.k is not None:
        return body.k
    shape = body.shape
    if isinstance(shape, Disk):
        return shape.radius * math.sqrt(0.4 if shape.solid == "sphere" else 0.5)
    if isinstance(shape, Box):
        return math.sqrt((shape.width**2 + shape.height**2) / 12.0)
    if isinstance(shape, Rod):
        # Planar capsule: rectangle L x 2r plus a disk of radius r split at the ends.
        L, r = shape.length, shape.thickness / 2.0
        area_rect, area_disk = 2.0 * r * L, math.pi * r * r
        i_rect = area_rect * (L * L + 4.0 * r * r) / 12.0
        # Each half disk: own centroidal moment plus parallel axis to its centroid.
        d = L / 2.0 + 4.0 * r / (3.0 * math.pi)  # centroid of a half disk from the centre
        half = area_disk / 2.0
        i_half_centroid = half * r * r / 4.0 * 2.0 - half * (4.0 * r / (3.0 * math.pi)) ** 2
        i_caps = 2.0 * (i_half_centroid + half * d * d)
        return math.sqrt((i_rect + i_caps) / (area_rect + area_disk))
    return 1.0


# ---------------------------------------------------------------------------
# Validation, and the JSON / TOML shape
# ---------------------------------------------------------------------------

_SCENE_KEYS = ("name", "bodies", "e", "mu", "mu_static", "gravity", "tags")
_BODY_KEYS = ("shape", "mass", "position", "angle", "velocity", "omega", "k")
_SHAPE_KEYS: dict[str, tuple[str, ...]] = {
    "disk": ("type", "radius", "solid"),
    "rod": ("type", "length", "thickness"),
    "box": ("type", "width", "height"),
    "ground": ("type",),
}
_SOLIDS = ("cylinder", "sphere")


def _is_real(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _real(value: Any, path: str) -> float:
    """``value`` as a float; ValueError naming ``path`` unless it is a finite real number."""
    if not _is_real(value):
        raise ValueError(f"{path} must be a number, got {value!r}")
    if not math.isfinite(value):
        raise ValueError(f"{path} must be finite, got {value!r}")
    return float(value)


def _positive(value: Any, path: str) -> float:
    number = _real(value, path)
    if not number > 0.0:
        raise ValueError(f"{path} must be positive, got {value!r}")
    return number


def _pair(value: Any, path: str) -> tuple[float, float]:
    if isinstance(value, (str, bytes)) or not isinstance(value, Sequence) or len(value) != 2:
        raise ValueError(f"{path} must be a pair [x, y] of numbers, got {value!r}")
    return (_real(value[0], f"{path}[0]"), _real(value[1], f"{path}[1]"))


def _check_keys(data: Mapping[str, Any], allowed: Sequence[str], path: str) -> None:
    unknown = [key for key in data if key not in allowed]
    if unknown:
        where = f"{path}: " if path else ""
        raise ValueError(f"{where}unknown key {unknown[0]!r} (allowed: {', '.join(allowed)})")


def _check_shape(shape: Any, path: str) -> None:
    if isinstance(shape, Disk):
        _positive(shape.radius, f"{path}.radius")
        if shape.solid not in _SOLIDS:
            raise ValueError(f"{path}.solid must be one of {', '.join(_SOLIDS)}, got {shape.solid!r}")
    elif isinstance(shape, Rod):
        _positive(shape.length, f"{path}.length")
        _positive(shape.thickness, f"{path}.thickness")
    elif isinstance(shape, Box):
        _positive(shape.width, f"{path}.width")
        _positive(shape.height, f"{path}.height")
    elif not isinstance(shape, Ground):
        raise ValueError(f"{path} must be a Disk, Rod, Box or Ground, got {shape!r}")


def validate_scene(scene: Scene) -> Scene:
    """Check every field of ``scene``; return it unchanged or raise ValueError naming the field.

    Rules: a non-empty name; exactly two bodies, at most one the ground; shape
    sizes positive and finite; a free body has a finite positive mass, finite
    pose and velocity and, if given, a positive finite ``k``; the ground keeps
    its defaults (no mass, pose or velocity of its own); ``e`` in [0, 1],
    ``mu`` >= 0, ``mu_static`` >= ``mu`` (or None), ``gravity`` >= 0 (m/s**2);
    tags are non-empty strings.
    """
    if not isinstance(scene, Scene):
        raise TypeError(f"scene must be an impactbench Scene, got {type(scene).__name__}")
    if not isinstance(scene.name, str) or not scene.name.strip():
        raise ValueError(f"name must be a non-empty string, got {scene.name!r}")
    if not isinstance(scene.bodies, tuple) or len(scene.bodies) != 2:
        count = len(scene.bodies) if isinstance(scene.bodies, Sequence) else scene.bodies
        raise ValueError(f"bodies must hold exactly two bodies, got {count!r}")
    grounds = 0
    for i, body in enumerate(scene.bodies):
        path = f"bodies[{i}]"
        if not isinstance(body, SceneBody):
            raise ValueError(f"{path} must be a SceneBody, got {body!r}")
        _check_shape(body.shape, f"{path}.shape")
        if isinstance(body.shape, Ground):
            grounds += 1
            rest = SceneBody(Ground())
            for name in ("mass", "position", "angle", "velocity", "omega", "k"):
                if getattr(body, name) != getattr(rest, name):
                    raise ValueError(
                        f"{path}.{name}: the ground is the immovable half-space y <= 0 "
                        f"and takes no {name}, got {getattr(body, name)!r}"
                    )
            continue
        if not _is_real(body.mass) or not (0.0 < body.mass < math.inf):
            raise ValueError(f"{path}.mass: a free body needs a finite positive mass, got {body.mass!r}")
        _pair(body.position, f"{path}.position")
        _real(body.angle, f"{path}.angle")
        _pair(body.velocity, f"{path}.velocity")
        _real(body.omega, f"{path}.omega")
        if body.k is not None:
            _positive(body.k, f"{path}.k")
    if grounds > 1:
        raise ValueError("bodies: at most one body may be the ground")
    if not _is_real(scene.e) or not 0.0 <= scene.e <= 1.0:
        raise ValueError(f"e must be in [0, 1], got {scene.e!r}")
    mu = _real(scene.mu, "mu")
    if mu < 0.0:
        raise ValueError(f"mu must be >= 0, got {scene.mu!r}")
    if scene.mu_static is not None and _real(scene.mu_static, "mu_static") < mu:
        raise ValueError(f"mu_static must be >= mu ({scene.mu!r}), got {scene.mu_static!r}")
    if _real(scene.gravity, "gravity") < 0.0:
        raise ValueError(f"gravity must be >= 0 (its magnitude along -y), got {scene.gravity!r}")
    if not isinstance(scene.tags, tuple):
        raise ValueError(f"tags must be a tuple of strings, got {scene.tags!r}")
    for i, tag in enumerate(scene.tags):
        if not isinstance(tag, str) or not tag.strip():
            raise ValueError(f"tags[{i}] must be a non-empty string, got {tag!r}")
    return scene


def _shape_from_dict(data: Any, path: str) -> Shape:
    if not isinstance(data, Mapping):
        raise ValueError(f"{path} must be a table with a 'type', got {data!r}")
    kind = data.get("type")
    if kind not in _SHAPE_KEYS:
        raise ValueError(f"{path}.type must be one of {', '.join(_SHAPE_KEYS)}, got {kind!r}")
    _check_keys(data, _SHAPE_KEYS[kind], path)
    for key in _SHAPE_KEYS[kind][1:]:
        if key != "solid" and key not in data:
            raise ValueError(f"{path}.{key} is required for a {kind}")
    if kind == "disk":
        solid = data.get("solid", "cylinder")
        if solid not in _SOLIDS:
            raise ValueError(f"{path}.solid must be one of {', '.join(_SOLIDS)}, got {solid!r}")
        return Disk(radius=_positive(data["radius"], f"{path}.radius"), solid=solid)
    if kind == "rod":
        return Rod(
            length=_positive(data["length"], f"{path}.length"),
            thickness=_positive(data["thickness"], f"{path}.thickness"),
        )
    if kind == "box":
        return Box(
            width=_positive(data["width"], f"{path}.width"),
            height=_positive(data["height"], f"{path}.height"),
        )
    return Ground()


def _body_from_dict(data: Any, path: str) -> SceneBody:
    if not isinstance(data, Mapping):
        raise ValueError(f"{path} must be a table, got {data!r}")
    _check_keys(data, _BODY_KEYS, path)
    if "shape" not in data:
        raise ValueError(f"{path}.shape is required")
    shape = _shape_from_dict(data["shape"], f"{path}.shape")
    if isinstance(shape, Ground):
        for key in _BODY_KEYS[1:]:
            if key in data:
                raise ValueError(f"{path}.{key}: the ground is the immovable half-space y <= 0 and takes no {key}")
        return SceneBody(shape)
    for key in ("mass", "position", "velocity"):
        if key not in data:
            raise ValueError(f"{path}.{key} is required for a free body")
    mass = data["mass"]
    if not _is_real(mass) or not (0.0 < mass < math.inf):
        raise ValueError(f"{path}.mass: a free body needs a finite positive mass, got {mass!r}")
    k = data.get("k")
    return SceneBody(
        shape=shape,
        mass=float(mass),
        position=_pair(data["position"], f"{path}.position"),
        angle=_real(data.get("angle", 0.0), f"{path}.angle"),
        velocity=_pair(data["velocity"], f"{path}.velocity"),
        omega=_real(data.get("omega", 0.0), f"{path}.omega"),
        k=None if k is None else _positive(k, f"{path}.k"),
    )


def scene_from_dict(data: Mapping[str, Any]) -> Scene:
    """A validated :class:`Scene` from the contract's JSON / TOML shape.

    Required: ``name``, ``bodies`` (two tables: ``shape`` {type: disk | rod |
    box | ground, sizes in m}, and for a free body ``mass`` kg, ``position``
    [x, y] m, ``velocity`` [vx, vy] m/s; optional ``angle`` rad and ``omega``
    rad/s, default 0, and ``k`` m), ``e``, ``mu``. Optional: ``mu_static``
    (null or absent: ``mu``), ``gravity`` (m/s**2 along -y, default 0),
    ``tags``. Unknown keys are rejected by name; every error names the path
    of the field (e.g. ``bodies[0].shape.radius``).
    """
    if not isinstance(data, Mapping):
        raise ValueError(f"a scene must be a table / object, got {type(data).__name__}")
    _check_keys(data, _SCENE_KEYS, "")
    for key in ("name", "bodies", "e", "mu"):
        if key not in data:
            raise ValueError(f"{key} is required")
    name = data["name"]
    if not isinstance(name, str) or not name.strip():
        raise ValueError(f"name must be a non-empty string, got {name!r}")
    raw_bodies = data["bodies"]
    if isinstance(raw_bodies, (str, bytes, Mapping)) or not isinstance(raw_bodies, Sequence):
        raise ValueError(f"bodies must be a list of two bodies, got {raw_bodies!r}")
    if len(raw_bodies) != 2:
        raise ValueError(f"bodies must hold exactly two bodies, got {len(raw_bodies)}")
    bodies = tuple(_body_from_dict(b, f"bodies[{i}]") for i, b in enumerate(raw_bodies))
    e = _real(data["e"], "e")
    mu = _real(data["mu"], "mu")
    mu_static = data.get("mu_static")
    gravity = data.get("gravity", 0.0)
    raw_tags = data.get("tags", ())
    if isinstance(raw_tags, (str, bytes)) or not isinstance(raw_tags, Sequence):
        raise ValueError(f"tags must be a list of strings, got {raw_tags!r}")
    scene = Scene(
        name=name,
        bodies=(bodies[0], bodies[1]),
        e=e,
        mu=mu,
        mu_static=None if mu_static is None else _real(mu_static, "mu_static"),
        gravity=_real(gravity, "gravity"),
        tags=tuple(raw_tags),
    )
    return validate_scene(scene)


def _shape_to_dict(shape: Shape) -> dict[str, Any]:
    if isinstance(shape, Disk):
        out: dict[str, Any] = {"type": "disk", "radius": shape.radius}
        if shape.solid != "cylinder":
            out["solid"] = shape.solid
        return out
    if isinstance(shape, Rod):
        return {"type": "rod", "length": shape.length, "thickness": shape.thickness}
    if isinstance(shape, Box):
        return {"type": "box", "width": shape.width, "height": shape.height}
    return {"type": "ground"}


def scene_to_dict(scene: Scene) -> dict[str, Any]:
    """The JSON-ready dictionary of ``scene``; :func:`scene_from_dict` reads it back equal."""
    bodies: list[dict[str, Any]] = []
    for body in scene.bodies:
        entry: dict[str, Any] = {"shape": _shape_to_dict(body.shape)}
        if not isinstance(body.shape, Ground):
            entry.update(
                mass=body.mass,
                position=list(body.position),
                angle=body.angle,
                velocity=list(body.velocity),
                omega=body.omega,
            )
            if body.k is not None:
                entry["k"] = body.k
        bodies.append(entry)
    return {
        "name": scene.name,
        "bodies": bodies,
        "e": scene.e,
        "mu": scene.mu,
        "mu_static": scene.mu_static,
        "gravity": scene.gravity,
        "tags": list(scene.tags),
    }


def load_scene(source: str | os.PathLike[str]) -> Scene:
    """Read one scene from a ``.toml`` or ``.json`` file (by suffix).

    Errors (unreadable file, syntax, invalid field) are ValueError starting
    with the file name. A TOML file holds the scene's keys at its top level.
    """
    path = Path(source)
    suffix = path.suffix.lower()
    if suffix not in (".toml", ".json"):
        raise ValueError(f"{path}: a scene file must end in .toml or .json")
    try:
        if suffix == ".toml":
            with path.open("rb") as handle:
                data: Any = tomllib.load(handle)
        else:
            with path.open("r", encoding="utf-8") as handle:
                data = json.load(handle)
    except OSError as error:
        raise ValueError(f"{path}: cannot read the scene: {error.strerror or error}") from error
    except (tomllib.TOMLDecodeError, json.JSONDecodeError) as error:
        raise ValueError(f"{path}: not valid {suffix[1:].upper()}: {error}") from error
    try:
        return scene_from_dict(data)
    except ValueError as error:
        raise ValueError(f"{path}: {error}") from error


# ---------------------------------------------------------------------------
# Contact geometry
# ---------------------------------------------------------------------------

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


# ---------------------------------------------------------------------------
# The analytic answer in the world frame
# ---------------------------------------------------------------------------


def world_state(body: Body, contact: Contact) -> BodyState:
    """The world-frame velocity of ``body``, whose u, v, omega are in ``contact``'s frame."""
    t, n = contact.tangent, contact.normal
    return BodyState(
        u=body.u * t[0] + body.v * n[0],
        v=body.u * t[1] + body.v * n[1],
        omega=body.omega,
    )


def contact_velocity(state: BodyState, contact: Contact) -> tuple[float, float, float]:
    """``(u, v, omega)`` of a world-frame velocity in ``contact``'s frame (m/s, m/s, rad/s)."""
    velocity = (state.u, state.v)
    return _dot(velocity, contact.tangent), _dot(velocity, contact.normal), state.omega


@dataclass(frozen=True, slots=True)
class Truth:
    """The analytic answer for a scene: the solver's outcome and world velocities."""

    outcome: Outcome
    """Routh's solution in the contact frame (:func:`impactbench.solve`)."""
    contact: Contact
    """The contact the solution was computed for."""
    bodies: tuple[BodyState, ...]
    """Post-impact velocities, world frame, in ``scene.bodies`` order (ground at rest)."""


def analytic(scene: Scene, *, law: str = "poisson") -> Truth:
    """Solve ``scene``'s impact by Routh's method (``law`` as in :func:`impactbench.solve`).

    Gravity plays no part: the impact is instantaneous. Raises ValueError for
    an invalid scene, a contact :func:`contact` rejects, or bodies that are
    not approaching.
    """
    if law not in LAWS:
        raise ValueError(f"law must be one of {', '.join(LAWS)}; got {law!r}")
    where = contact(scene)
    outcome = solve(
        where.body1,
        where.body2,
        e=scene.e,
        mu=scene.mu,
        mu_static=scene.mu_static,
        law=law,  # type: ignore[arg-type]
    )
    states = [BodyState(0.0, 0.0, 0.0), BodyState(0.0, 0.0, 0.0)]
    states[where.index1] = world_state(outcome.body1, where)
    if not outcome.body2.is_fixed:
        states[where.index2] = world_state(outcome.body2, where)
    return Truth(outcome=outcome, contact=where, bodies=tuple(states))
