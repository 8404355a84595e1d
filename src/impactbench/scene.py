"""Scenes: two shapes in the x-y plane, posed and moving, about to touch.

World frame: x to the right, y up; ``angle`` is the counter-clockwise rotation
of a body's local x axis from world x (rad); ``omega`` counter-clockwise
(rad/s). A scene is the one input of both the analytic solver (through
:func:`contact`) and the engine adapters.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

__all__ = ["Box", "Disk", "Ground", "Rod", "Scene", "SceneBody", "Shape"]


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
