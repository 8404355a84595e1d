"""Scenes: two shapes in the x-y plane, posed and moving, about to touch.

World frame: x to the right, y up; ``angle`` is the counter-clockwise rotation
of a body's local x axis from world x (rad); ``omega`` counter-clockwise
(rad/s). A scene is the one input of both the analytic solver (through
:func:`contact`) and the engine adapters. The file format, key by key, is
``docs/scene-format.md``.

This module gathers the public names of four modules, one per concept:

- :mod:`impactbench.scene_model`: the records (shapes, :class:`SceneBody`,
  :class:`Scene`, :class:`BodyState`, and the bases they share with the 3-D
  records) and the shapes' sizes and inertia;
- :mod:`impactbench.scene_io`: :func:`validate_scene`, and the JSON / TOML
  shape (:func:`scene_from_dict`, :func:`scene_to_dict`, :func:`load_scene`);
- :mod:`impactbench.geometry`: :func:`contact`, the point of impact and both
  bodies in the contact frame of Routh's method (normal +y into body 1,
  tangent +x), with its tolerances;
- :mod:`impactbench.truth`: :func:`analytic`, the solution rotated back to
  the world frame.
"""

from __future__ import annotations

from .geometry import FLAT_TOLERANCE, GAP_TOLERANCE, OVERLAP_TOLERANCE, Contact, contact
from .scene_io import load_scene, scene_from_dict, scene_to_dict, validate_scene
from .scene_model import (
    BodyBase,
    BodyState,
    Box,
    Disk,
    Ground,
    Rod,
    Scene,
    SceneBase,
    SceneBody,
    Shape,
    bounding_radius,
    radius_of_gyration,
)
from .truth import Truth, analytic, contact_velocity, world_state

__all__ = [
    "FLAT_TOLERANCE",
    "GAP_TOLERANCE",
    "OVERLAP_TOLERANCE",
    "BodyBase",
    "BodyState",
    "Box",
    "Contact",
    "Disk",
    "Ground",
    "Rod",
    "Scene",
    "SceneBase",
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
