"""3-D scenes: two shapes in space, posed and moving, about to touch at one point.

World frame: z up; the ground is the immovable half-space z <= 0. A body's
``position`` is its centre of gravity (m), ``orientation`` a unit quaternion
[w, x, y, z] taking body axes to world axes, ``velocity`` (m/s) and ``omega``
(rad/s) world vectors, ``inertia`` the principal moments [Ixx, Iyy, Izz]
about the body axes (kg m**2; None: the uniform shape's).

:func:`scene_from_dict` / :func:`scene_to_dict` / :func:`load_scene` read and
write the contract's JSON / TOML shape (``"dimension": 3``). :func:`contact`
finds the single point of impact and the common normal (into body 1),
:func:`inverse_inertia` the 3x3 matrix W with d(v_rel) = W dP at that point,
:func:`apply_impulse` the velocities after an impulse, and
:func:`rotated_about_normal` turns a whole scene about the contact normal
(the exact answer only turns with it).

Tolerances are the planar scenes' (:mod:`impactbench.scene`): a gap up to
:data:`GAP_TOLERANCE` m, an overlap up to :data:`OVERLAP_TOLERANCE` m, and
two candidate points tied within :data:`FLAT_TOLERANCE` of the body's size
make a line or face contact, which is rejected. A quaternion counts as unit
when its norm is within :data:`QUATERNION_TOLERANCE` of 1 (it is normalised
before use).
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
import numpy.typing as npt

from .scene import FLAT_TOLERANCE, GAP_TOLERANCE, OVERLAP_TOLERANCE
from .scene_io import (
    check_bare_ground,
    check_body_keys,
    check_material,
    finite_number,
    free_mass,
    load_document,
    positive_number,
)
from .scene_model import BodyBase, Ground, SceneBase

__all__ = [
    "FLAT_TOLERANCE",
    "GAP_TOLERANCE",
    "OVERLAP_TOLERANCE",
    "QUATERNION_TOLERANCE",
    "Body3D",
    "Box",
    "Capsule",
    "Contact3D",
    "Cylinder",
    "Ground",
    "Scene3D",
    "Shape3D",
    "Sphere",
    "State3D",
    "apply_impulse",
    "contact",
    "contact_velocity",
    "inverse_inertia",
    "inverse_inertia_world",
    "is_scene3d",
    "kinetic_energy",
    "load_scene",
    "placed_on_ground",
    "principal_inertia",
    "quaternion_of",
    "quaternion_product",
    "rotated_about_normal",
    "rotation_matrix",
    "scene_from_dict",
    "scene_to_dict",
    "spin_at_scene_orientation",
    "tangent_basis",
    "validate_scene",
]

QUATERNION_TOLERANCE = 1e-6
"""Largest accepted | |q| - 1 | of an orientation quaternion."""

Vec3 = tuple[float, float, float]
Quaternion = tuple[float, float, float, float]
"""A unit quaternion [w, x, y, z]."""
Array = npt.NDArray[np.float64]


@dataclass(frozen=True, slots=True)
class Sphere:
    """A solid sphere of ``radius`` m."""

    radius: float


@dataclass(frozen=True, slots=True)
class Box:
    """A solid box of full edge lengths ``size`` = (along local x, y, z), m."""

    size: Vec3


@dataclass(frozen=True, slots=True)
class Capsule:
    """A solid capsule along local x: ``length`` m between the centres of its
    round ends, ``radius`` m."""

    length: float
    radius: float


@dataclass(frozen=True, slots=True)
class Cylinder:
    """A solid cylinder along local x: ``length`` m end to end, ``radius`` m."""

    length: float
    radius: float


Shape3D = Sphere | Box | Capsule | Cylinder | Ground


@dataclass(frozen=True, slots=True)
class Body3D(BodyBase[Shape3D]):
    """One body of a 3-D scene: shape, mass, pose and motion (world frame)."""

    position: Vec3 = (0.0, 0.0, 0.0)
    """Centre of gravity, m."""
    orientation: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)
    """Unit quaternion [w, x, y, z], body axes to world axes."""
    velocity: Vec3 = (0.0, 0.0, 0.0)
    """Velocity of the cg, world, m/s."""
    omega: Vec3 = (0.0, 0.0, 0.0)
    """Angular velocity, world, rad/s."""
    inertia: Vec3 | None = None
    """Principal moments about the body axes, kg m**2; None for the uniform shape's."""


@dataclass(frozen=True, slots=True)
class Scene3D(SceneBase[Body3D]):
    """Two bodies about to collide at one point, with their contact's material (gravity along -z)."""


@dataclass(frozen=True, slots=True)
class State3D:
    """Velocity of one body, world frame."""

    velocity: Vec3
    """Velocity of the cg, m/s."""
    omega: Vec3
    """Angular velocity, rad/s."""


@dataclass(frozen=True, slots=True)
class Contact3D:
    """The single point of impact of a 3-D scene.

    Body 1 is the body the normal points into: ``scene.bodies[0]`` unless that
    is the ground. ``arm1`` / ``arm2`` are the contact point seen from each
    body's cg (world, m; zero for the ground).
    """

    index1: int
    """Index in ``scene.bodies`` of body 1."""
    index2: int
    """Index in ``scene.bodies`` of body 2."""
    point: Vec3
    """Point of impact, world, m (midway between the two surfaces)."""
    normal: Vec3
    """Unit common normal, world, from body 2 into body 1."""
    gap: float
    """Distance between the surfaces along the normal, m: > 0 apart, < 0 overlapping."""
    arm1: Vec3
    """``point`` minus body 1's cg, world, m."""
    arm2: Vec3
    """``point`` minus body 2's cg, world, m (zero for the ground)."""


# ---------------------------------------------------------------------------
# Rotations and inertia
# ---------------------------------------------------------------------------


def rotation_matrix(quaternion: Sequence[float]) -> Array:
    """The 3x3 rotation matrix (body -> world) of a quaternion [w, x, y, z] (normalised first)."""
    w, x, y, z = np.asarray(quaternion, dtype=np.float64) / math.sqrt(sum(c * c for c in quaternion))
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def quaternion_of(rotation: npt.ArrayLike) -> Quaternion:
    """The unit quaternion [w, x, y, z] (w >= 0) of a 3x3 rotation matrix (body -> world),
    the inverse of :func:`rotation_matrix` (Shepperd's method: the largest of the four
    squared components first, for accuracy)."""
    m = np.asarray(rotation, dtype=np.float64)
    trace = float(m[0, 0] + m[1, 1] + m[2, 2])
    squares = (1.0 + trace, 1.0 + 2.0 * m[0, 0] - trace, 1.0 + 2.0 * m[1, 1] - trace, 1.0 + 2.0 * m[2, 2] - trace)
    k = int(np.argmax(squares))
    big = 0.5 * math.sqrt(squares[k])
    quarter = 0.25 / big
    if k == 0:
        q = (big, (m[2, 1] - m[1, 2]) * quarter, (m[0, 2] - m[2, 0]) * quarter, (m[1, 0] - m[0, 1]) * quarter)
    elif k == 1:
        q = ((m[2, 1] - m[1, 2]) * quarter, big, (m[0, 1] + m[1, 0]) * quarter, (m[0, 2] + m[2, 0]) * quarter)
    elif k == 2:
        q = ((m[0, 2] - m[2, 0]) * quarter, (m[0, 1] + m[1, 0]) * quarter, big, (m[1, 2] + m[2, 1]) * quarter)
    else:
        q = ((m[1, 0] - m[0, 1]) * quarter, (m[0, 2] + m[2, 0]) * quarter, (m[1, 2] + m[2, 1]) * quarter, big)
    sign = -1.0 if q[0] < 0.0 else 1.0
    return (sign * float(q[0]), sign * float(q[1]), sign * float(q[2]), sign * float(q[3]))


def spin_at_scene_orientation(body: Body3D, omega: Sequence[float], orientation: Sequence[float]) -> Vec3:
    """The world spin, rad/s, that the free ``body`` has at its scene orientation when it
    spins at ``omega`` (world) at ``orientation`` (quaternion [w, x, y, z]) after torque-free
    motion: the world angular momentum about the cg, L = R I R^T omega, is conserved, so the
    spin is R0 I^-1 R0^T L (R0 the scene orientation, I the principal moments). An
    isotropic body's spin is returned unchanged (L = i omega for every orientation)."""
    moments = np.asarray(principal_inertia(body))
    if moments[0] == moments[1] == moments[2]:
        return _vec(np.asarray(omega, dtype=np.float64))
    final = rotation_matrix(orientation)
    momentum = final @ (moments * (final.T @ np.asarray(omega, dtype=np.float64)))
    start = rotation_matrix(body.orientation)
    return _vec(start @ ((start.T @ momentum) / moments))


def quaternion_product(p: Sequence[float], q: Sequence[float]) -> tuple[float, float, float, float]:
    """The Hamilton product p q of two quaternions [w, x, y, z] (the rotation q, then p)."""
    pw, px, py, pz = p
    qw, qx, qy, qz = q
    return (
        pw * qw - px * qx - py * qy - pz * qz,
        pw * qx + px * qw + py * qz - pz * qy,
        pw * qy - px * qz + py * qw + pz * qx,
        pw * qz + px * qy - py * qx + pz * qw,
    )


def principal_inertia(body: Body3D) -> Vec3:
    """Principal moments [Ixx, Iyy, Izz] about the body axes, kg m**2: ``body.inertia``
    if given, else the uniform solid's (sphere 2/5 m r**2; box m (b**2 + c**2)/12 ...;
    cylinder and capsule with their axis along local x, the capsule as a cylinder
    plus two hemispheres of the same density)."""
    if body.inertia is not None:
        return body.inertia
    shape, m = body.shape, body.mass
    if isinstance(shape, Sphere):
        i = 0.4 * m * shape.radius**2
        return (i, i, i)
    if isinstance(shape, Box):
        a, b, c = shape.size
        return (m * (b * b + c * c) / 12.0, m * (a * a + c * c) / 12.0, m * (a * a + b * b) / 12.0)
    if isinstance(shape, Cylinder):
        r, L = shape.radius, shape.length
        across = m * (3.0 * r * r + L * L) / 12.0
        return (0.5 * m * r * r, across, across)
    if isinstance(shape, Capsule):
        r, L = shape.radius, shape.length
        v_cyl, v_caps = math.pi * r * r * L, 4.0 / 3.0 * math.pi * r**3
        m_cyl, m_half = m * v_cyl / (v_cyl + v_caps), 0.5 * m * v_caps / (v_cyl + v_caps)
        axial = 0.5 * m_cyl * r * r + 2.0 * 0.4 * m_half * r * r
        # Each hemisphere about a transverse axis through the capsule's centre:
        # 2/5 m r**2 about its flat face's centre, shifted by L/2 (with its centroid 3r/8 beyond).
        across = m_cyl * (L * L / 12.0 + r * r / 4.0) + 2.0 * m_half * (0.4 * r * r + L * L / 4.0 + 3.0 * r * L / 8.0)
        return (axial, across, across)
    raise ValueError("the ground has no inertia")


def inverse_inertia_world(body: Body3D) -> Array:
    """The body's inverse inertia tensor about its cg in world axes, 1/(kg m**2), 3x3."""
    rotation = rotation_matrix(body.orientation)
    inverse = np.array([1.0 / i for i in principal_inertia(body)])
    return (rotation * inverse) @ rotation.T


def _skew(a: Sequence[float]) -> Array:
    return np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])


# ---------------------------------------------------------------------------
# Validation, and the JSON / TOML shape
# ---------------------------------------------------------------------------

_SCENE_KEYS = ("name", "dimension", "bodies", "e", "mu", "mu_static", "gravity", "tags")
_BODY_KEYS = ("shape", "mass", "position", "orientation", "velocity", "omega", "inertia")
_SHAPE_KEYS: dict[str, tuple[str, ...]] = {
    "sphere": ("type", "radius"),
    "box": ("type", "size"),
    "capsule": ("type", "length", "radius"),
    "cylinder": ("type", "length", "radius"),
    "ground": ("type",),
}


def _vector(value: Any, size: int, path: str) -> tuple[float, ...]:
    if isinstance(value, (str, bytes)) or not isinstance(value, Sequence) or len(value) != size:
        raise ValueError(f"{path} must be a list of {size} numbers, got {value!r}")
    return tuple(finite_number(c, f"{path}[{i}]") for i, c in enumerate(value))


def _vec3(value: Any, path: str) -> Vec3:
    x, y, z = _vector(value, 3, path)
    return (x, y, z)


def _quaternion(value: Any, path: str) -> tuple[float, float, float, float]:
    w, x, y, z = _vector(value, 4, path)
    norm = math.sqrt(w * w + x * x + y * y + z * z)
    if abs(norm - 1.0) > QUATERNION_TOLERANCE:
        raise ValueError(
            f"{path} must be a unit quaternion [w, x, y, z] (norm within {QUATERNION_TOLERANCE:g} of 1), "
            f"got norm {norm:.9g}"
        )
    return (w, x, y, z)


def _check_shape(shape: Any, path: str) -> None:
    if isinstance(shape, Sphere):
        positive_number(shape.radius, f"{path}.radius")
    elif isinstance(shape, Box):
        if not isinstance(shape.size, tuple):
            raise ValueError(f"{path}.size must be a tuple of 3 numbers, got {shape.size!r}")
        for i, c in enumerate(_vector(shape.size, 3, f"{path}.size")):
            positive_number(c, f"{path}.size[{i}]")
    elif isinstance(shape, (Capsule, Cylinder)):
        positive_number(shape.length, f"{path}.length")
        positive_number(shape.radius, f"{path}.radius")
    elif not isinstance(shape, Ground):
        raise ValueError(f"{path} must be a Sphere, Box, Capsule, Cylinder or Ground, got {shape!r}")


def _check_inertia(inertia: Any, path: str) -> None:
    if not isinstance(inertia, tuple):
        raise ValueError(f"{path} must be a tuple [Ixx, Iyy, Izz], got {inertia!r}")
    moments = [positive_number(c, f"{path}[{i}]") for i, c in enumerate(_vector(inertia, 3, path))]
    for i in range(3):
        others = moments[(i + 1) % 3] + moments[(i + 2) % 3]
        if moments[i] > others * (1.0 + 1e-12):
            raise ValueError(
                f"{path}: principal moments must satisfy the triangle inequality "
                f"(I[{i}] = {moments[i]!r} > {others!r}, the sum of the other two), got {inertia!r}"
            )


def _check_body(body: Any, path: str) -> None:
    if not isinstance(body, Body3D):
        raise ValueError(f"{path} must be a Body3D, got {body!r}")
    _check_shape(body.shape, f"{path}.shape")
    if body.is_ground:
        fields = ("mass", "position", "orientation", "velocity", "omega", "inertia")
        check_bare_ground(body, Body3D(Ground()), fields, path, half_space="z <= 0")
        return
    free_mass(body.mass, f"{path}.mass")
    _vec3(body.position, f"{path}.position")
    _quaternion(body.orientation, f"{path}.orientation")
    _vec3(body.velocity, f"{path}.velocity")
    _vec3(body.omega, f"{path}.omega")
    if body.inertia is not None:
        _check_inertia(body.inertia, f"{path}.inertia")


def validate_scene(scene: Scene3D) -> Scene3D:
    """Check every field of ``scene``; return it unchanged or raise ValueError naming the field.

    Rules: a non-empty name; exactly two bodies, at most one the ground; shape
    sizes positive and finite; a free body has a finite positive mass, finite
    position, velocity and omega, a unit quaternion and, if given, positive
    principal moments obeying the triangle inequality; the ground keeps its
    defaults; ``e`` in [0, 1], ``mu`` >= 0, ``mu_static`` >= ``mu`` (or None),
    ``gravity`` >= 0; tags non-empty strings. (Touching at one point is
    checked by :func:`contact`.)
    """
    if not isinstance(scene, Scene3D):
        raise TypeError(f"scene must be an impactbench Scene3D, got {type(scene).__name__}")
    if not isinstance(scene.name, str) or not scene.name.strip():
        raise ValueError(f"name must be a non-empty string, got {scene.name!r}")
    if not isinstance(scene.bodies, tuple) or len(scene.bodies) != 2:
        count = len(scene.bodies) if isinstance(scene.bodies, Sequence) else scene.bodies
        raise ValueError(f"bodies must hold exactly two bodies, got {count!r}")
    for i, body in enumerate(scene.bodies):
        _check_body(body, f"bodies[{i}]")
    if all(body.is_ground for body in scene.bodies):
        raise ValueError("bodies: at most one body may be the ground")
    check_material(scene, down="-z")
    return scene


def _shape_from_dict(data: Any, path: str) -> Shape3D:
    if not isinstance(data, Mapping):
        raise ValueError(f"{path} must be a table with a 'type', got {data!r}")
    kind = data.get("type")
    if kind not in _SHAPE_KEYS:
        raise ValueError(f"{path}.type must be one of {', '.join(_SHAPE_KEYS)}, got {kind!r}")
    unknown = [key for key in data if key not in _SHAPE_KEYS[kind]]
    if unknown:
        raise ValueError(f"{path}: unknown key {unknown[0]!r} for a {kind} (allowed: {', '.join(_SHAPE_KEYS[kind])})")
    for key in _SHAPE_KEYS[kind][1:]:
        if key not in data:
            raise ValueError(f"{path}.{key} is required for a {kind}")
    if kind == "sphere":
        return Sphere(radius=positive_number(data["radius"], f"{path}.radius"))
    if kind == "box":
        sx, sy, sz = (
            positive_number(c, f"{path}.size[{i}]") for i, c in enumerate(_vector(data["size"], 3, f"{path}.size"))
        )
        return Box(size=(sx, sy, sz))
    if kind in ("capsule", "cylinder"):
        cls = Capsule if kind == "capsule" else Cylinder
        return cls(
            length=positive_number(data["length"], f"{path}.length"),
            radius=positive_number(data["radius"], f"{path}.radius"),
        )
    return Ground()


def _body_from_dict(data: Any, path: str) -> Body3D:
    if not isinstance(data, Mapping):
        raise ValueError(f"{path} must be a table, got {data!r}")
    unknown = [key for key in data if key not in _BODY_KEYS]
    if unknown:
        raise ValueError(f"{path}: unknown key {unknown[0]!r} (allowed: {', '.join(_BODY_KEYS)})")
    if "shape" not in data:
        raise ValueError(f"{path}.shape is required")
    shape = _shape_from_dict(data["shape"], f"{path}.shape")
    check_body_keys(data, _BODY_KEYS, path, ground=isinstance(shape, Ground), half_space="z <= 0")
    if isinstance(shape, Ground):
        return Body3D(shape)
    mass = free_mass(data["mass"], f"{path}.mass")
    inertia = data.get("inertia")
    body = Body3D(
        shape=shape,
        mass=mass,
        position=_vec3(data["position"], f"{path}.position"),
        orientation=_quaternion(data.get("orientation", (1.0, 0.0, 0.0, 0.0)), f"{path}.orientation"),
        velocity=_vec3(data["velocity"], f"{path}.velocity"),
        omega=_vec3(data.get("omega", (0.0, 0.0, 0.0)), f"{path}.omega"),
        inertia=None if inertia is None else _vec3(inertia, f"{path}.inertia"),
    )
    _check_body(body, path)
    return body


def is_scene3d(data: Any) -> bool:
    """True when ``data`` (a parsed JSON / TOML object) declares ``"dimension": 3``."""
    return isinstance(data, Mapping) and data.get("dimension") == 3 and not isinstance(data.get("dimension"), bool)


def scene_from_dict(data: Mapping[str, Any]) -> Scene3D:
    """A validated :class:`Scene3D` from the contract's JSON / TOML shape.

    Required: ``name``, ``"dimension": 3``, ``bodies`` (two tables: ``shape``
    {type: sphere | box | capsule | cylinder | ground, sizes in m}, and for a
    free body ``mass`` kg, ``position`` [x, y, z] m, ``velocity`` m/s;
    optional ``orientation`` [w, x, y, z] (default identity), ``omega``
    rad/s (default 0), ``inertia`` [Ixx, Iyy, Izz] kg m**2), ``e``, ``mu``.
    Optional: ``mu_static``, ``gravity`` (m/s**2 along -z), ``tags``.
    Unknown keys are rejected by name; every error names the field's path.
    """
    if not isinstance(data, Mapping):
        raise ValueError(f"a scene must be a table / object, got {type(data).__name__}")
    unknown = [key for key in data if key not in _SCENE_KEYS]
    if unknown:
        raise ValueError(f"unknown key {unknown[0]!r} (allowed: {', '.join(_SCENE_KEYS)})")
    for key in ("name", "dimension", "bodies", "e", "mu"):
        if key not in data:
            raise ValueError(f"{key} is required" + (" (3 for a 3-D scene)" if key == "dimension" else ""))
    if not is_scene3d(data):
        raise ValueError(f"dimension must be 3 for a 3-D scene, got {data['dimension']!r}")
    raw_bodies = data["bodies"]
    if isinstance(raw_bodies, (str, bytes, Mapping)) or not isinstance(raw_bodies, Sequence):
        raise ValueError(f"bodies must be a list of two bodies, got {raw_bodies!r}")
    if len(raw_bodies) != 2:
        raise ValueError(f"bodies must hold exactly two bodies, got {len(raw_bodies)}")
    bodies = tuple(_body_from_dict(b, f"bodies[{i}]") for i, b in enumerate(raw_bodies))
    mu_static = data.get("mu_static")
    raw_tags = data.get("tags", ())
    if isinstance(raw_tags, (str, bytes)) or not isinstance(raw_tags, Sequence):
        raise ValueError(f"tags must be a list of strings, got {raw_tags!r}")
    scene = Scene3D(
        name=data["name"],
        bodies=(bodies[0], bodies[1]),
        e=finite_number(data["e"], "e"),
        mu=finite_number(data["mu"], "mu"),
        mu_static=None if mu_static is None else finite_number(mu_static, "mu_static"),
        gravity=finite_number(data.get("gravity", 0.0), "gravity"),
        tags=tuple(raw_tags),
    )
    return validate_scene(scene)


def _shape_to_dict(shape: Shape3D) -> dict[str, Any]:
    if isinstance(shape, Sphere):
        return {"type": "sphere", "radius": shape.radius}
    if isinstance(shape, Box):
        return {"type": "box", "size": list(shape.size)}
    if isinstance(shape, (Capsule, Cylinder)):
        kind = "capsule" if isinstance(shape, Capsule) else "cylinder"
        return {"type": kind, "length": shape.length, "radius": shape.radius}
    return {"type": "ground"}


def scene_to_dict(scene: Scene3D) -> dict[str, Any]:
    """The JSON-ready dictionary of ``scene``; :func:`scene_from_dict` reads it back equal."""
    bodies: list[dict[str, Any]] = []
    for body in scene.bodies:
        entry: dict[str, Any] = {"shape": _shape_to_dict(body.shape)}
        if not body.is_ground:
            entry.update(
                mass=body.mass,
                position=list(body.position),
                orientation=list(body.orientation),
                velocity=list(body.velocity),
                omega=list(body.omega),
            )
            if body.inertia is not None:
                entry["inertia"] = list(body.inertia)
        bodies.append(entry)
    return {
        "name": scene.name,
        "dimension": 3,
        "bodies": bodies,
        "e": scene.e,
        "mu": scene.mu,
        "mu_static": scene.mu_static,
        "gravity": scene.gravity,
        "tags": list(scene.tags),
    }


def load_scene(source: str | os.PathLike[str]) -> Scene3D:
    """Read one 3-D scene from a ``.toml`` or ``.json`` file (by suffix).

    Errors (unreadable file, syntax, invalid field) are ValueError starting
    with the file name.
    """
    return load_document(source, scene_from_dict)


# ---------------------------------------------------------------------------
# Contact geometry
# ---------------------------------------------------------------------------

_Z = np.array([0.0, 0.0, 1.0])


def _describe(body: Body3D) -> str:
    return type(body.shape).__name__.lower()


def _size(body: Body3D) -> float:
    """The body's largest extent, m (the scale of the tie tolerance)."""
    shape = body.shape
    if isinstance(shape, Sphere):
        return 2.0 * shape.radius
    if isinstance(shape, Box):
        return math.sqrt(sum(c * c for c in shape.size))
    if isinstance(shape, Capsule):
        return shape.length + 2.0 * shape.radius
    if isinstance(shape, Cylinder):
        return math.hypot(shape.length, 2.0 * shape.radius)
    return 0.0


def _axis(body: Body3D) -> Array:
    """The body's local x axis in world axes."""
    return rotation_matrix(body.orientation)[:, 0]


def _core(body: Body3D) -> tuple[Array, float]:
    """A sphere or capsule as its core (a point, or a segment's two ends, world, m) and its radius."""
    centre = np.asarray(body.position, dtype=np.float64)
    shape = body.shape
    if isinstance(shape, Sphere):
        return centre[None, :], shape.radius
    assert isinstance(shape, Capsule)
    half = 0.5 * shape.length * _axis(body)
    return np.stack([centre - half, centre + half]), shape.radius


def _lowest_point(body: Body3D, where: str) -> Array:
    """The free body's unique lowest surface point, world, m; ValueError for a line or face on the ground."""
    centre = np.asarray(body.position, dtype=np.float64)
    shape, tie = body.shape, FLAT_TOLERANCE * _size(body)
    if isinstance(shape, Sphere):
        return centre - shape.radius * _Z
    if isinstance(shape, Box):
        rotation = rotation_matrix(body.orientation)
        signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], dtype=np.float64)
        corners = centre + (signs * (0.5 * np.asarray(shape.size))) @ rotation.T
        order = np.argsort(corners[:, 2])
        if corners[order[1], 2] - corners[order[0], 2] <= tie:
            raise ValueError(
                f"{where}: the box rests on an edge or face (two corners at the same height within "
                f"{FLAT_TOLERANCE:g} of its size): not a single point of impact"
            )
        return corners[order[0]]
    axis = _axis(body)
    if isinstance(shape, Capsule):
        if shape.length * abs(axis[2]) <= tie:
            raise ValueError(
                f"{where}: the capsule lies flat (both ends at the same height within {FLAT_TOLERANCE:g} "
                "of its size): a line contact, not a single point of impact"
            )
        end = centre - math.copysign(0.5 * shape.length, axis[2]) * axis
        return end - shape.radius * _Z
    assert isinstance(shape, Cylinder)
    across = _Z - axis[2] * axis  # the up direction in the end faces' plane
    if shape.length * abs(axis[2]) <= tie:
        raise ValueError(f"{where}: the cylinder lies on its side: a line contact, not a single point of impact")
    if shape.radius * np.linalg.norm(across) <= tie:
        raise ValueError(f"{where}: the cylinder stands on an end face: a face contact, not a single point of impact")
    end = centre - math.copysign(0.5 * shape.length, axis[2]) * axis
    return end - shape.radius * across / np.linalg.norm(across)


def placed_on_ground(body: Body3D, x: float = 0.0, y: float = 0.0) -> Body3D:
    """``body`` moved so that its cg is over (x, y) and its unique lowest point touches z = 0
    (ValueError, as :func:`contact` gives, for an edge, face or line on the ground)."""
    _check_body(body, "body")
    if body.is_ground:
        raise ValueError("body: the ground cannot be placed on the ground")
    low = _lowest_point(replace(body, position=(0.0, 0.0, 0.0)), "body")
    return replace(body, position=(float(x), float(y), -float(low[2])))


def _closest_on_segment(p: Array, a: Array, b: Array) -> Array:
    ab = b - a
    t = float(np.clip(np.dot(p - a, ab) / np.dot(ab, ab), 0.0, 1.0))
    return a + t * ab


def _closest_between_cores(core_a: Array, core_b: Array, tie: float) -> tuple[Array, Array]:
    """Closest points of two cores (points or segments); ValueError for parallel overlapping segments."""
    if len(core_a) == 1 and len(core_b) == 1:
        return core_a[0], core_b[0]
    if len(core_a) == 1:
        return core_a[0], _closest_on_segment(core_a[0], core_b[0], core_b[1])
    if len(core_b) == 1:
        return _closest_on_segment(core_b[0], core_a[0], core_a[1]), core_b[0]
    a0, a1 = core_a
    b0, b1 = core_b
    d1, d2, r = a1 - a0, b1 - b0, a0 - b0
    aa, ee, bb = float(d1 @ d1), float(d2 @ d2), float(d1 @ d2)
    cc, ff = float(d1 @ r), float(d2 @ r)
    denominator = aa * ee - bb * bb
    if denominator <= 1e-24 * aa * ee:
        # Parallel: a single closest pair only when the projections do not overlap.
        u = d1 / math.sqrt(aa)
        lo, hi = sorted((float((b0 - a0) @ u), float((b1 - a0) @ u)))
        if min(hi, math.sqrt(aa)) - max(lo, 0.0) > -tie:
            raise ValueError("bodies: the capsules are parallel side by side: a line contact, not a single point")
        candidates = [(p, _closest_on_segment(p, b0, b1)) for p in (a0, a1)]
        return min(candidates, key=lambda c: float(np.linalg.norm(c[0] - c[1])))
    s = float(np.clip((bb * ff - cc * ee) / denominator, 0.0, 1.0))
    t = (bb * s + ff) / ee
    if t < 0.0 or t > 1.0:
        t = float(np.clip(t, 0.0, 1.0))
        s = float(np.clip((bb * t - cc) / aa, 0.0, 1.0))
    return a0 + s * d1, b0 + t * d2


def _sphere_box(sphere: Body3D, box: Body3D) -> tuple[Array, Array, float, float]:
    """Closest points (sphere centre, box surface) and the sphere's radius; ValueError if the centre is inside."""
    assert isinstance(sphere.shape, Sphere) and isinstance(box.shape, Box)
    rotation = rotation_matrix(box.orientation)
    centre_box = np.asarray(box.position, dtype=np.float64)
    local = rotation.T @ (np.asarray(sphere.position, dtype=np.float64) - centre_box)
    half = 0.5 * np.asarray(box.shape.size)
    if np.all(np.abs(local) < half):
        raise ValueError("bodies: the sphere's centre is inside the box (they overlap)")
    closest = centre_box + rotation @ np.clip(local, -half, half)
    return np.asarray(sphere.position, dtype=np.float64), closest, sphere.shape.radius, 0.0


_PAIRS = "sphere-sphere, sphere-capsule, capsule-capsule, sphere-box"


def _pair_contact(scene: Scene3D) -> tuple[Array, Array, float]:
    """Point, normal (into bodies[0]) and gap of two free bodies."""
    body_a, body_b = scene.bodies
    kinds = {type(body_a.shape), type(body_b.shape)}
    tie = FLAT_TOLERANCE * max(_size(body_a), _size(body_b))
    if kinds <= {Sphere, Capsule}:
        core_a, r_a = _core(body_a)
        core_b, r_b = _core(body_b)
        q_a, q_b = _closest_between_cores(core_a, core_b, tie)
    elif kinds == {Sphere, Box}:
        if isinstance(body_a.shape, Sphere):
            q_a, q_b, r_a, r_b = _sphere_box(body_a, body_b)
        else:
            q_b, q_a, r_b, r_a = _sphere_box(body_b, body_a)
    else:
        raise ValueError(
            f"bodies: a contact between a {_describe(body_a)} and a {_describe(body_b)} is not supported "
            f"between two free bodies (supported: {_PAIRS}, and any shape on the ground)"
        )
    distance = float(np.linalg.norm(q_a - q_b))
    gap = distance - r_a - r_b
    if gap < -OVERLAP_TOLERANCE:
        raise ValueError(f"bodies: the {_describe(body_a)} and the {_describe(body_b)} overlap by {-gap:.3g} m")
    if distance <= 1e-12 * max(_size(body_a), _size(body_b)):
        raise ValueError("bodies: the closest points coincide; the common normal is not defined")
    normal = (q_a - q_b) / distance
    point = 0.5 * ((q_a - r_a * normal) + (q_b + r_b * normal))
    return point, normal, gap


def _vec(array: Array) -> Vec3:
    return (float(array[0]), float(array[1]), float(array[2]))


def contact(scene: Scene3D) -> Contact3D:
    """The single point of impact of ``scene``, its common normal and lever arms.

    Supported: any free shape on the ground (a sphere's lowest point, a box's
    lowest corner, a capsule's lower end cap, a tilted cylinder's lowest rim
    point) and the free pairs sphere-sphere, sphere-capsule, capsule-capsule
    and sphere-box. Raises ValueError (naming ``bodies``) when the shapes are
    farther apart than :data:`GAP_TOLERANCE`, overlap by more than
    :data:`OVERLAP_TOLERANCE`, or touch along a line or a face.
    """
    validate_scene(scene)
    grounds = [i for i, b in enumerate(scene.bodies) if b.is_ground]
    if grounds:
        index2 = grounds[0]
        index1 = 1 - index2
        lowest = _lowest_point(scene.bodies[index1], f"bodies[{index1}]")
        gap = float(lowest[2])
        point, normal = np.array([lowest[0], lowest[1], 0.5 * gap]), _Z.copy()
        names = f"the {_describe(scene.bodies[index1])} (bodies[{index1}]) and the ground"
    else:
        index1, index2 = 0, 1
        point, normal, gap = _pair_contact(scene)
        names = "bodies[0] and bodies[1]"
    if gap > GAP_TOLERANCE:
        raise ValueError(f"bodies: {names} are {gap:.3g} m apart; they must touch (gap <= {GAP_TOLERANCE:g} m)")
    if gap < -OVERLAP_TOLERANCE:
        raise ValueError(f"bodies: {names} overlap by {-gap:.3g} m (more than {OVERLAP_TOLERANCE:g} m)")
    body2 = scene.bodies[index2]
    arm2 = np.zeros(3) if body2.is_ground else point - np.asarray(body2.position)
    return Contact3D(
        index1=index1,
        index2=index2,
        point=_vec(point),
        normal=_vec(normal),
        gap=gap,
        arm1=_vec(point - np.asarray(scene.bodies[index1].position)),
        arm2=_vec(arm2),
    )


def tangent_basis(normal: Sequence[float]) -> tuple[Array, Array]:
    """Two unit tangents (t1, t2) with (t1, t2, normal) right-handed; (x, y) for the normal +z."""
    n = np.asarray(normal, dtype=np.float64)
    helper = np.array([1.0, 0.0, 0.0]) if abs(n[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    t1 = helper - (helper @ n) * n
    t1 /= np.linalg.norm(t1)
    return t1, np.cross(n, t1)


# ---------------------------------------------------------------------------
# Dynamics at the contact point
# ---------------------------------------------------------------------------


def _body_term(body: Body3D, arm: Sequence[float]) -> Array:
    """1/m I - [arm]x J^-1 [arm]x for one free body, world axes."""
    skew = _skew(arm)
    return np.eye(3) / body.mass - skew @ inverse_inertia_world(body) @ skew


def inverse_inertia(scene: Scene3D, where: Contact3D) -> Array:
    """W, 3x3, world axes, 1/kg: the relative contact velocity (body 1 minus body 2)
    changes by W @ P for an impulse P on body 1 (and -P on body 2) at the contact point.
    Symmetric positive definite."""
    w = _body_term(scene.bodies[where.index1], where.arm1)
    body2 = scene.bodies[where.index2]
    if not body2.is_ground:
        w = w + _body_term(body2, where.arm2)
    return 0.5 * (w + w.T)


def _point_velocity(body: Body3D, arm: Sequence[float]) -> Array:
    if body.is_ground:
        return np.zeros(3)
    return np.asarray(body.velocity) + np.cross(body.omega, arm)


def contact_velocity(scene: Scene3D, where: Contact3D) -> Array:
    """Velocity of body 1's contact point relative to body 2's, world, m/s
    (its normal component is < 0 while approaching)."""
    body1, body2 = scene.bodies[where.index1], scene.bodies[where.index2]
    return _point_velocity(body1, where.arm1) - _point_velocity(body2, where.arm2)


def _after(body: Body3D, arm: Sequence[float], impulse: Array) -> State3D:
    if body.is_ground:
        return State3D((0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    velocity = np.asarray(body.velocity) + impulse / body.mass
    omega = np.asarray(body.omega) + inverse_inertia_world(body) @ np.cross(arm, impulse)
    return State3D(_vec(velocity), _vec(omega))


def apply_impulse(scene: Scene3D, where: Contact3D, impulse: npt.ArrayLike) -> tuple[State3D, State3D]:
    """Both bodies' velocities (scene order) after ``impulse`` (world, N s) on body 1
    at the contact point and its opposite on body 2."""
    p = np.asarray(impulse, dtype=np.float64)
    states = [State3D((0.0, 0.0, 0.0), (0.0, 0.0, 0.0))] * 2
    states[where.index1] = _after(scene.bodies[where.index1], where.arm1, p)
    states[where.index2] = _after(scene.bodies[where.index2], where.arm2, -p)
    return states[0], states[1]


def kinetic_energy(
    scene: Scene3D,
    states: Sequence[State3D] | None = None,
    orientations: Sequence[Sequence[float]] | None = None,
) -> float:
    """Total kinetic energy, J, of the scene's bodies (or of their ``states``, scene order),
    each at its scene orientation or at ``orientations`` (quaternions [w, x, y, z], scene order)."""
    total = 0.0
    for i, body in enumerate(scene.bodies):
        if body.is_ground:
            continue
        v = np.asarray(body.velocity if states is None else states[i].velocity)
        w = np.asarray(body.omega if states is None else states[i].omega)
        rotation = rotation_matrix(body.orientation if orientations is None else orientations[i])
        w_body = rotation.T @ w
        total += 0.5 * body.mass * float(v @ v) + 0.5 * float(np.dot(principal_inertia(body), w_body**2))
    return total


def rotated_about_normal(scene: Scene3D, angle: float) -> Scene3D:
    """``scene`` turned by ``angle`` rad (right-handed) about its contact normal through the
    contact point: positions, orientations, velocities and spins of both bodies."""
    where = contact(scene)
    n, p = np.asarray(where.normal), np.asarray(where.point)
    half = 0.5 * angle
    turn = (math.cos(half), *(math.sin(half) * n))
    rotation = rotation_matrix(turn)

    def moved(body: Body3D) -> Body3D:
        if body.is_ground:
            return body
        w, x, y, z = quaternion_product(turn, body.orientation)
        norm = math.sqrt(w * w + x * x + y * y + z * z)
        return replace(
            body,
            position=_vec(p + rotation @ (np.asarray(body.position) - p)),
            orientation=(w / norm, x / norm, y / norm, z / norm),
            velocity=_vec(rotation @ np.asarray(body.velocity)),
            omega=_vec(rotation @ np.asarray(body.omega)),
        )

    return validate_scene(replace(scene, bodies=(moved(scene.bodies[0]), moved(scene.bodies[1]))))
