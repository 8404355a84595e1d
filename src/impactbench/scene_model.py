"""The scene model: shapes, bodies posed and moving in the x-y plane, a scene.

World frame: x to the right, y up; ``angle`` is the counter-clockwise rotation
of a body's local x axis from world x (rad); ``omega`` counter-clockwise
(rad/s). Every record is a frozen dataclass; :mod:`impactbench.scene_io`
validates them and reads and writes their JSON / TOML shape.

What planar and 3-D scenes (:mod:`impactbench.scene3d`) have in common is
here once: the :class:`Ground`, a body's leading fields (:class:`BodyBase`:
shape and mass) and a scene's fields (:class:`SceneBase`: name, two bodies,
material, gravity, tags).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Generic, Literal, TypeVar

__all__ = [
    "BodyBase",
    "BodyState",
    "Box",
    "Disk",
    "Ground",
    "Rod",
    "Scene",
    "SceneBase",
    "SceneBody",
    "Shape",
    "bounding_radius",
    "radius_of_gyration",
]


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
    """The immovable ground: the half-space below the scene's floor, y <= 0 in a
    planar scene, z <= 0 in a 3-D one."""


Shape = Disk | Rod | Box | Ground
ShapeT = TypeVar("ShapeT")
BodyT = TypeVar("BodyT")


@dataclass(frozen=True, slots=True)
class BodyBase(Generic[ShapeT]):
    """The leading fields of a body, planar or 3-D: its shape and mass."""

    shape: ShapeT
    mass: float = math.inf
    """kg; ``math.inf`` for the ground."""

    @property
    def is_ground(self) -> bool:
        return isinstance(self.shape, Ground)


@dataclass(frozen=True, slots=True)
class SceneBase(Generic[BodyT]):
    """The fields of a scene, planar or 3-D: two bodies about to collide, with their
    contact's material."""

    name: str
    bodies: tuple[BodyT, BodyT]
    e: float
    mu: float
    mu_static: float | None = None
    gravity: float = 0.0
    """Magnitude of gravity along the scene's down axis (-y planar, -z in 3-D), m/s**2
    (0: the impact alone)."""
    tags: tuple[str, ...] = ()


@dataclass(frozen=True, slots=True)
class SceneBody(BodyBase[Shape]):
    """One body of a scene: shape, mass, pose and velocity (world frame)."""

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
class Scene(SceneBase[SceneBody]):
    """Two bodies in the plane about to collide, with their contact's material (gravity along -y)."""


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
