"""Sampled 3-D impacts: the builders of the 3-D scenario families and their classification.

A family with ``dimension = 3`` in its ``[family]`` table is sampled by the
same seeded design as the planar ones (:func:`impactbench.sampling.sample_family`);
its builders, listed here, turn one parameter set into a
:class:`~impactbench.scene3d.Scene3D` (z up, the ground z <= 0, the cg above the
origin before the scene is turned by ``yaw``), and :func:`classify3d`
solves it exactly (:func:`impactbench.spatial.solve_scene`, Poisson's law).

Parameters common to the builders: the contact point's velocity as ``slip``
(m/s, its tangential speed), ``heading`` (rad, the direction of slip from
+x before ``yaw``; with the option ``heading = "coupling"``, from the
direction ``-W_tn`` in which the normal impulse slows the slip) and ``normal_speed`` (m/s towards the ground); ``yaw``
(rad: the whole scene turned about the contact normal, so the engines see the
same impact along other axes of their friction cone); ``mu`` or ``mu_ratio``
(mu as a multiple of the 3-D stick value ``|W_tt^-1 W_tn|``, the 3-D form of
Routh's condition: below 1 a stopped slip resumes, above 1 it sticks); ``e``;
``mass`` (kg, default 1).

- ``sphere3d``: a solid sphere of ``radius`` (m) with spin ``spin`` (rad/s)
  about an axis ``spin_tilt`` (rad from the normal +z) and ``spin_heading``
  (rad from the slip direction, about +z).
- ``capsule3d``: a capsule (``length``, ``radius``, m) on its lower end cap,
  its axis ``tilt`` (rad) above the ground in the x-z plane; a slip
  ``heading`` of 0 or pi lies in its symmetry plane (the planar reduction),
  any other crosses it.
- ``box3d``: a box (``size_x``, ``size_y``, ``size_z``, m) on its lowest
  corner, turned by ``pitch`` about y after ``roll`` about x (rad).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, replace
from types import MappingProxyType

import numpy as np

from . import scene3d as s3

__all__ = ["BUILDERS3D", "UNSOLVED", "Sample3D", "classify3d", "stick_value"]

UNSOLVED = "unsolved"
"""The regime of a sample the spatial solver could not solve: counted in the coverage, never replayed."""


@dataclass(frozen=True, slots=True)
class Sample3D:
    """One sampled 3-D impact: where it came from, its scene and its exact classification."""

    family: str
    index: int
    """Position in the family's design for (seed, n); -1 for a named probe scene."""
    region: str
    params: Mapping[str, float]
    scene: s3.Scene3D
    regime: str
    """The spatial solver's regime (Poisson): sliding, sticking or reversal."""
    diagram: str
    """The seed's Fig. 4 type of the planar solution in tiers 1 and 2; empty in tier 3."""
    tier: int
    """The solver's tier: 1 closed form, 2 planar reduction, 3 integration."""
    unsolved: str = ""
    """Why the spatial solver gave no answer (then ``regime`` is :data:`UNSOLVED`); empty when it did."""
    model_regime: str = ""
    """No one-step model is solved in 3-D: always empty."""

    @property
    def dimension(self) -> int:
        return 3


def classify3d(family: str, index: int, region: str, params: Mapping[str, float], scene: s3.Scene3D) -> Sample3D:
    """The sample of ``scene``, classified by the spatial solver."""
    from .spatial import solve_scene

    try:
        solution = solve_scene(scene).solution
    except RuntimeError as error:  # the integrator gave up (e.g. chattering at the stick boundary)
        return Sample3D(family, index, region, MappingProxyType(dict(params)), scene, UNSOLVED, "", 3, str(error))
    diagram = solution.planar.diagram if solution.planar is not None else ""
    return Sample3D(
        family, index, region, MappingProxyType(dict(params)), scene, solution.regime, diagram, solution.tier
    )


def _contact_frame(scene: s3.Scene3D) -> tuple[np.ndarray, np.ndarray]:
    """W (1/kg) and v0 (m/s) in the contact frame (t1, t2, n)."""
    where = s3.contact(scene)
    t1, t2 = s3.tangent_basis(where.normal)
    basis = np.array([t1, t2, where.normal])
    return basis @ s3.inverse_inertia(scene, where) @ basis.T, basis @ s3.contact_velocity(scene, where)


def stick_value(scene: s3.Scene3D) -> float:
    """``|W_tt^-1 W_tn|``: the least mu_static at which a stopped slip sticks (3-D Routh condition)."""
    W, _ = _contact_frame(scene)
    return float(np.linalg.norm(np.linalg.solve(W[:2, :2], W[:2, 2])))


def _quaternion(axis: Sequence[float], angle: float) -> tuple[float, float, float, float]:
    half = 0.5 * angle
    return (math.cos(half), *(math.sin(half) * float(a) for a in axis))  # type: ignore[return-value]


def _on_ground(
    name: str,
    tags: Sequence[str],
    shape: s3.Shape3D,
    orientation: Sequence[float],
    spin: Sequence[float],
    p: Mapping[str, float],
    options: Mapping[str, str],
) -> s3.Scene3D:
    """The body touching the ground below its cg, its contact point moving as ``p`` says, then turned by ``yaw``."""
    body = s3.placed_on_ground(s3.Body3D(shape, mass=p.get("mass", 1.0), orientation=tuple(orientation)))  # type: ignore[arg-type]
    scene = s3.Scene3D(name, (body, s3.Body3D(s3.Ground())), e=p["e"], mu=p.get("mu", 0.0), tags=tuple(tags))
    arm = np.asarray(s3.contact(scene).arm1)
    heading, slip = p.get("heading", 0.0), p.get("slip", 0.0)
    if options.get("heading") == "coupling":
        W, _ = _contact_frame(scene)
        heading += math.atan2(-W[1, 2], -W[0, 2])
    point_velocity = np.array([slip * math.cos(heading), slip * math.sin(heading), -p["normal_speed"]])
    omega = np.asarray(spin, dtype=np.float64)
    velocity = point_velocity - np.cross(omega, arm)
    moving = replace(body, velocity=tuple(float(v) for v in velocity), omega=tuple(float(w) for w in omega))  # type: ignore[arg-type]
    scene = replace(scene, bodies=(moving, scene.bodies[1]))
    if "mu_ratio" in p:
        scene = replace(scene, mu=p["mu_ratio"] * stick_value(scene))
    if p.get("yaw", 0.0):
        scene = s3.rotated_about_normal(scene, p["yaw"])
    return s3.validate_scene(scene)


def build_sphere(name: str, tags: Sequence[str], p: Mapping[str, float], options: Mapping[str, str]) -> s3.Scene3D:
    """A spinning sphere landing (module docstring: ``sphere3d``)."""
    tilt, axis_heading = p.get("spin_tilt", 0.0), p.get("heading", 0.0) + p.get("spin_heading", 0.0)
    axis = (math.sin(tilt) * math.cos(axis_heading), math.sin(tilt) * math.sin(axis_heading), math.cos(tilt))
    spin = tuple(p.get("spin", 0.0) * a for a in axis)
    return _on_ground(name, tags, s3.Sphere(p.get("radius", 0.1)), (1.0, 0.0, 0.0, 0.0), spin, p, options)


def build_capsule(name: str, tags: Sequence[str], p: Mapping[str, float], options: Mapping[str, str]) -> s3.Scene3D:
    """A tilted capsule landing on its lower end cap (module docstring: ``capsule3d``)."""
    shape = s3.Capsule(p.get("length", 0.4), p.get("radius", 0.05))
    orientation = _quaternion((0.0, 1.0, 0.0), -p["tilt"])  # local +x raised by tilt in the x-z plane
    return _on_ground(name, tags, shape, orientation, (0.0, 0.0, 0.0), p, options)


def build_box(name: str, tags: Sequence[str], p: Mapping[str, float], options: Mapping[str, str]) -> s3.Scene3D:
    """A box landing on its lowest corner (module docstring: ``box3d``)."""
    shape = s3.Box((p.get("size_x", 0.2), p.get("size_y", 0.1), p.get("size_z", 0.05)))
    orientation = s3.quaternion_product(
        _quaternion((0.0, 1.0, 0.0), p["pitch"]), _quaternion((1.0, 0.0, 0.0), p["roll"])
    )
    return _on_ground(name, tags, shape, orientation, (0.0, 0.0, 0.0), p, options)


Builder3D = Callable[[str, Sequence[str], Mapping[str, float], Mapping[str, str]], s3.Scene3D]
BUILDERS3D: Mapping[str, Builder3D] = MappingProxyType(
    {"sphere3d": build_sphere, "capsule3d": build_capsule, "box3d": build_box}
)
"""Builder name -> function (scene name, tags, parameters, options) -> Scene3D."""
