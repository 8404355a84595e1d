"""DART replay of a 3-D impact: each free body a skeleton on a FreeJoint.

Frames: DART's world is the scene's (z up); the ground is a welded box whose
top face is the plane z = 0. A free body's frame is its body frame with the
origin at the cg (inertia from the scene's principal moments, no offset);
``FreeJoint.setLinearVelocity`` / ``setAngularVelocity`` take, and
``BodyNode.getLinearVelocity`` / ``getAngularVelocity`` give, world vectors.
A capsule is two spheres and a cylinder between them (FCL has no capsule,
as in the planar adapter), a cylinder a ``CylinderShape`` turned from DART's
local z axis onto the scene's local x.

Contact model, settings and presets are the planar DART adapter's
(``engines/dart_engine.py``: restitution multiplied and friction the smaller
of a pair's, e on the contact's first free body; the bounce threshold and cap,
scaled by ``time_scale``; CFM and the overlap correction). The friction of
DART's ContactConstraint is a box: two tangent rows bounded by mu P_n each,
along -x and y for a contact normal +z (``getTangentBasisMatrixODE`` crosses
the normal with the default first friction direction z, and with x when they
are parallel), so slip along a diagonal of the box can get sqrt(2) mu.
Unlike the planar replays, Dantzig has no singular row in 3-D.

The 3-D schema adds ``lcp_solver``, the boxed LCP solver of each step:
``dantzig`` (DART's default, the box), or DART's friction solvers
``nsgs-coulomb`` (non-smooth Gauss-Seidel with the exact Coulomb cone),
``nsgs-associated`` (the associated law: the cone as a convex set, which
pushes the bodies apart while they slide) and ``fbf`` (forward-backward-forward,
exact Coulomb), each at DART's own options; a step the friction solver fails
falls back to DART's PGS (the box) and the replay notes how often.
Presets: the planar adapter's, plus ``default-coulomb``, ``accurate-coulomb``,
``accurate-associated`` and ``accurate-fbf``. ``depth`` (the planar boxes'
extent along z) has nothing to act on in 3-D.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from types import MappingProxyType
from typing import Any

import dartpy
import numpy as np

from impactbench import scene3d as s3
from impactbench.compare3d import approach_speed
from impactbench.engine3d import Spatial, Trace3D, with_variants
from impactbench.engine_api import EngineError, Param, Settings, choice

from ._spatial_loop import World3D, free_indices, run_spatial, start_bodies
from .dart_engine import SCHEMA, DartEngine, Material, attach_shape, bounce_notes, dart_world, material_for

__all__ = ["LCP_SOLVERS", "SCHEMA3D", "Dart3DEngine"]

LCP_SOLVERS = ("dantzig", "nsgs-coulomb", "nsgs-associated", "fbf")
"""The boxed LCP solvers of a 3-D replay (module docstring)."""
SCHEMA3D: Mapping[str, Param] = MappingProxyType(
    {**SCHEMA, "lcp_solver": Param("dantzig", *choice(*LCP_SOLVERS), "the step's boxed LCP solver (3-D)")}
)
"""The planar schema plus ``lcp_solver``."""
_GROUND_DEPTH = 1.0
"""Depth of the welded box that stands for the half-space z <= 0, m."""
_Y_TO_X = np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]])
"""Rotation about y by +90 degrees: DART's cylinder axis (local z) onto local x."""


def _lcp_solver(name: str) -> Any:
    """A new primary boxed LCP solver; None keeps DART's Dantzig."""
    if name == "dantzig":
        return None
    if name == "fbf":
        return dartpy.constraint.FbfFrictionSolver()
    options = dartpy.constraint.NsgsFrictionSolver.Options()
    law = dartpy.constraint.NsgsFrictionSolver.Law
    options.law = law.Coulomb if name == "nsgs-coulomb" else law.Associated
    return dartpy.constraint.NsgsFrictionSolver(options)


def _isometry(rotation: Any = None, translation: Sequence[float] = (0.0, 0.0, 0.0)) -> Any:
    tf = dartpy.math.Isometry3()
    if rotation is not None:
        tf.set_rotation(np.asarray(rotation))
    tf.set_translation(list(translation))
    return tf


def _shapes(shape: s3.Shape3D) -> list[tuple[Any, Any]]:
    """DART shapes and their transforms in the body frame (None: identity)."""
    if isinstance(shape, s3.Sphere):
        return [(dartpy.dynamics.SphereShape(shape.radius), None)]
    if isinstance(shape, s3.Box):
        return [(dartpy.dynamics.BoxShape(list(shape.size)), None)]
    if isinstance(shape, s3.Capsule):
        half = 0.5 * shape.length
        return [
            (dartpy.dynamics.SphereShape(shape.radius), _isometry(translation=(-half, 0.0, 0.0))),
            (dartpy.dynamics.SphereShape(shape.radius), _isometry(translation=(half, 0.0, 0.0))),
            (dartpy.dynamics.CylinderShape(shape.radius, shape.length), _isometry(_Y_TO_X)),
        ]
    if isinstance(shape, s3.Cylinder):
        return [(dartpy.dynamics.CylinderShape(shape.radius, shape.length), _isometry(_Y_TO_X))]
    raise EngineError(f"bodies: DART has no shape for {shape!r}", category="unsupported")  # pragma: no cover


_NO_CYLINDER = {
    "dart": "DART's own collision detector has no cylinder (measured: a tilted cylinder bounces as a sphere)",
    "bullet": "DART's Bullet detector reports no contact between a cylinder and the ground box (measured)",
}


def _check_shapes(scene: s3.Scene3D, detector: str) -> None:
    """EngineError "unsupported", naming the body, for a shape the detector cannot collide."""
    for i, body in enumerate(scene.bodies):
        if isinstance(body.shape, s3.Cylinder) and detector in _NO_CYLINDER:
            raise EngineError(f"bodies[{i}].shape: {_NO_CYLINDER[detector]}", category="unsupported")


def _ground_half_width(scene: s3.Scene3D) -> float:
    """Half-width of the ground box, m: 100 times the scene's extent, at least 100 m."""
    span = max(abs(c) for b in scene.bodies if not b.is_ground for c in b.position)
    return max(100.0, 100.0 * (span + 1.0))


class _World:
    """A DART world holding one 3-D scene, scene units outside (velocities times
    ``time_scale`` inside)."""

    def __init__(self, scene: s3.Scene3D, settings: Settings, params: Mapping[str, Any]) -> None:
        _check_shapes(scene, str(params["collision_detector"]))
        self.k = float(params["time_scale"])
        self.world = dart_world(settings, params, [0.0, 0.0, -float(scene.gravity) * self.k * self.k])
        self.lcp = _lcp_solver(str(params["lcp_solver"]))
        if self.lcp is not None:
            self.world.getConstraintSolver().setBoxedLcpSolver(self.lcp)
        first = free_indices(scene)[0]
        mat: Material = material_for(first, scene.e, scene.mu)
        self.joints: list[Any] = []
        self.nodes: list[Any] = []
        for i, body in enumerate(scene.bodies):
            skeleton = dartpy.dynamics.Skeleton(f"body{i}")
            if body.is_ground:
                _, node = skeleton.createWeldJointAndBodyNodePair()
                w = _ground_half_width(scene)
                box = dartpy.dynamics.BoxShape([2 * w, 2 * w, _GROUND_DEPTH])
                attach_shape(node, box, _isometry(translation=(0.0, 0.0, -_GROUND_DEPTH / 2)), mat, i)
            else:
                joint, node = skeleton.createFreeJointAndBodyNodePair()
                inertia = np.diag(s3.principal_inertia(body))
                node.setInertia(dartpy.dynamics.Inertia(body.mass, [0.0, 0.0, 0.0], inertia))
                for shape, tf in _shapes(body.shape):
                    attach_shape(node, shape, tf, mat, i)
                self.joints.append(joint)
                self.nodes.append(node)
            self.world.addSkeleton(skeleton)

    def place(self, bodies: Sequence[s3.Body3D]) -> None:
        world_frame = dartpy.dynamics.Frame.World()
        for joint, body in zip(self.joints, bodies):
            pose = _isometry(s3.rotation_matrix(body.orientation), body.position)
            joint.setPositions(dartpy.dynamics.FreeJoint.convertToPositions(pose))
            joint.setLinearVelocity(np.asarray(body.velocity) * self.k, world_frame, world_frame)
            joint.setAngularVelocity(np.asarray(body.omega) * self.k, world_frame, world_frame)
        self.world.setTime(0.0)

    def step(self) -> None:
        self.world.step()

    def velocities(self) -> list[s3.State3D]:
        out = []
        for node in self.nodes:
            v, w = node.getLinearVelocity() / self.k, node.getAngularVelocity() / self.k
            out.append(s3.State3D((v[0], v[1], v[2]), (w[0], w[1], w[2])))
        return out

    def orientations(self) -> list[s3.Quaternion]:
        """Each node's world rotation: its frame is the scene body frame (shapes offset within)."""
        return [s3.quaternion_of(node.getWorldTransform().rotation()) for node in self.nodes]

    def depth(self) -> float | None:
        result = self.world.getLastCollisionResult()
        n = result.getNumContacts()
        return max(result.getContact(i).penetrationDepth for i in range(n)) if n else None

    def solver_notes(self) -> list[str]:
        if self.lcp is None:
            return []
        stats = self.lcp.getStats()
        if stats.numFailed == 0:
            return []
        return [
            f"{type(self.lcp).__name__} failed on {stats.numFailed} of {stats.numSolves} solves: PGS answered those"
        ]


class Dart3DEngine(Spatial):
    """Replays a Scene3D in DART with FreeJoints (the box, or DART's Coulomb friction solvers)."""

    name = "dart"
    PARAMS = SCHEMA3D

    def __init__(self) -> None:
        self._planar = DartEngine()

    @property
    def version(self) -> str:
        return self._planar.version

    def presets(self) -> Mapping[str, Settings]:
        """The planar adapter's presets plus ``default-coulomb``, ``accurate-coulomb``,
        ``accurate-associated`` and ``accurate-fbf`` (the same with that ``lcp_solver``)."""
        return with_variants(
            self._planar.presets(),
            [
                ("default", "default-coulomb", {"lcp_solver": "nsgs-coulomb"}),
                ("accurate", "accurate-coulomb", {"lcp_solver": "nsgs-coulomb"}),
                ("accurate", "accurate-associated", {"lcp_solver": "nsgs-associated"}),
                ("accurate", "accurate-fbf", {"lcp_solver": "fbf"}),
            ],
        )

    def build(self, scene: s3.Scene3D, settings: Settings, params: Mapping[str, Any]) -> World3D:
        return _World(scene, settings, params)

    def run(self, world: Any, scene: s3.Scene3D, settings: Settings, params: Mapping[str, Any]) -> Trace3D:
        """Start the bodies for the lead-in, step until separation, note the thresholds."""
        world.place(start_bodies(scene, params))
        trace = run_spatial(world, scene, settings, params)
        trace.notes += bounce_notes(scene.e, approach_speed(scene), world.k)
        trace.notes += world.solver_notes()
        return trace
