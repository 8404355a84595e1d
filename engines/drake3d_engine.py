"""Drake replay of a 3-D impact: each free body a floating rigid body of a MultibodyPlant.

Frames: Drake's world is the scene's (z up); the ground is a ``HalfSpace`` in
its own frame (normal +z through the origin) on the world body. A free body
is a rigid body without a joint (Drake gives it a quaternion floating joint),
its frame the body frame with the origin at the cg (``SpatialInertia`` from
the scene's principal moments); ``SetFreeBodyPose`` / ``SetFreeBodySpatialVelocity``
take and ``EvalBodySpatialVelocityInWorld`` gives world vectors. Capsules and
cylinders, along local z in Drake, are turned onto the body's local x axis.

Contact model, settings and presets are the planar Drake adapter's
(``engines/drake_engine.py``): compliant point contact without a coefficient
of restitution; with ``restitution = "calibrated"`` the pair's stiffness and
dissipation come from the same per-solver calibration
(:func:`~impactbench.engines.drake_engine.calibrated_law`), with the 3-D
effective normal mass ``1 / (n . W n)`` and approach speed C0. Friction is
isotropic for every solver, by Drake's formulation: TAMSI regularises the
Coulomb law along the slip direction, SAP's friction cone constraint is the
Lorentz cone |f_t| <= mu f_n, and the ``similar`` and ``lagged``
approximations use SAP's solver on that cone.

Presets: the planar adapter's, plus ``accurate-sap``, ``accurate-lagged`` and
``accurate-continuous`` (the accurate preset with that approximation, its
restitution calibrated for it). ``depth`` (the planar boxes' extent along z)
has nothing to act on in 3-D.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from pydrake.common.eigen_geometry import Quaternion
from pydrake.geometry import Box as DrakeBox
from pydrake.geometry import Capsule, Cylinder, HalfSpace, Sphere
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.math import SpatialVelocity
from pydrake.multibody.plant import AddMultibodyPlant
from pydrake.multibody.tree import SpatialInertia, UnitInertia
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder

from impactbench import scene3d as s3
from impactbench.compare3d import approach_speed
from impactbench.engine3d import Spatial, Trace3D, with_variants
from impactbench.engine_api import EngineError, Settings

from ._spatial_loop import World3D, run_spatial, start_bodies
from .drake_engine import SCHEMA, DrakeEngine, advance, calibrated_law, config, ignored_law, properties

__all__ = ["Drake3DEngine", "contact_law3d"]

_ALONG_X = RigidTransform(RotationMatrix.MakeYRotation(math.pi / 2))
"""Drake's capsule / cylinder axis (local z) turned onto the body's local x."""


def contact_law3d(
    scene: s3.Scene3D, dt: float, params: Mapping[str, Any]
) -> tuple[tuple[float, float, float], list[str]]:
    """The pair's (stiffness N/m, HC dissipation s/m, SAP relaxation time s) and notes:
    the planar adapter's law with the 3-D normal inverse mass ``n . W n`` and C0."""
    if params["restitution"] == "ignored":
        return ignored_law(scene.e, params)
    where = s3.contact(scene)
    n = np.asarray(where.normal)
    b = float(n @ s3.inverse_inertia(scene, where) @ n)
    return calibrated_law(scene.e, b, approach_speed(scene), dt, params)


def _geometry(shape: s3.Shape3D) -> tuple[Any, RigidTransform]:
    if isinstance(shape, s3.Sphere):
        return Sphere(shape.radius), RigidTransform()
    if isinstance(shape, s3.Box):
        return DrakeBox(*shape.size), RigidTransform()
    if isinstance(shape, s3.Capsule):
        return Capsule(shape.radius, shape.length), _ALONG_X
    if isinstance(shape, s3.Cylinder):
        return Cylinder(shape.radius, shape.length), _ALONG_X
    raise EngineError(f"bodies: Drake has no shape for {shape!r}", category="unsupported")  # pragma: no cover


class _World:
    """A plant, its scene graph and one context holding a 3-D scene."""

    def __init__(self, scene: s3.Scene3D, settings: Settings, params: Mapping[str, Any]) -> None:
        self.law, self.notes = contact_law3d(scene, settings.dt, params)
        k, d, tau = self.law
        approximation = str(params["approximation"])
        builder = DiagramBuilder()
        plant, _ = AddMultibodyPlant(config(approximation, settings.dt, params), builder)
        plant.mutable_gravity_field().set_gravity_vector([0.0, 0.0, -float(scene.gravity)])
        self.bodies: list[Any] = []
        for i, body in enumerate(scene.bodies):
            props = properties(k, d, tau, float(scene.mu))
            if body.is_ground:
                plant.RegisterCollisionGeometry(plant.world_body(), RigidTransform(), HalfSpace(), "ground", props)
                continue
            unit = [moment / body.mass for moment in s3.principal_inertia(body)]
            inertia = SpatialInertia(body.mass, np.zeros(3), UnitInertia(*unit))  # type: ignore[arg-type]
            rigid = plant.AddRigidBody(f"body{i}", inertia)
            shape, pose = _geometry(body.shape)
            plant.RegisterCollisionGeometry(rigid, pose, shape, f"body{i}", props)
            self.bodies.append(rigid)
        plant.Finalize()
        self.plant = plant
        self.diagram = builder.Build()
        self.root = self.diagram.CreateDefaultContext()
        self.context = plant.GetMyMutableContextFromRoot(self.root)
        self.dt = settings.dt
        self.accuracy = float(params["accuracy"])
        self.simulator: Simulator | None = None
        self.continuous = approximation == "continuous"

    def place(self, bodies: Sequence[s3.Body3D]) -> None:
        for rigid, body in zip(self.bodies, bodies):
            pose = RigidTransform(Quaternion(*body.orientation), np.asarray(body.position))  # type: ignore[arg-type]
            self.plant.SetFreeBodyPose(self.context, rigid, pose)
            velocity = SpatialVelocity(w=np.asarray(body.omega), v=np.asarray(body.velocity))  # type: ignore[arg-type]
            self.plant.SetFreeBodySpatialVelocity(self.context, rigid, velocity)
        if self.continuous:
            self.simulator = Simulator(self.diagram, self.root)
            integrator = self.simulator.get_mutable_integrator()
            integrator.set_target_accuracy(self.accuracy)
            integrator.set_maximum_step_size(self.dt)
            integrator.request_initial_step_size_target(self.dt)
            self.simulator.Initialize()

    def step(self) -> None:
        advance(self.simulator, self.root, self.plant, self.context, self.dt)

    def velocities(self) -> list[s3.State3D]:
        out = []
        for rigid in self.bodies:
            spatial = self.plant.EvalBodySpatialVelocityInWorld(self.context, rigid)
            v, w = spatial.translational(), spatial.rotational()
            out.append(s3.State3D((v[0], v[1], v[2]), (w[0], w[1], w[2])))
        return out

    def orientations(self) -> list[s3.Quaternion]:
        """Each body's world rotation: its frame is the scene body frame (the capsule's and
        cylinder's turn onto local x is in their geometry's pose)."""
        poses = (self.plant.EvalBodyPoseInWorld(self.context, rigid) for rigid in self.bodies)
        return [s3.quaternion_of(pose.rotation().matrix()) for pose in poses]

    def depth(self) -> float | None:
        """The deepest point pair of the scene graph's penetration query (geometry only)."""
        query = self.plant.get_geometry_query_input_port().Eval(self.context)
        pairs = query.ComputePointPairPenetration()
        return max(pair.depth for pair in pairs) if pairs else None


class Drake3DEngine(Spatial):
    """Replays a Scene3D in Drake with floating bodies (TAMSI, SAP, lagged or continuous)."""

    name = "drake"
    PARAMS = SCHEMA
    EXPLICIT_PRESETS = ("accurate-continuous",)
    """The continuous plant took 1.2 s of CPU per 3-D box-corner replay in a full run
    (196 s for 160 scenes, 8x the rest of Drake's 3-D rows of that family together)."""

    def __init__(self) -> None:
        self._planar = DrakeEngine()

    @property
    def version(self) -> str:
        return self._planar.version

    def presets(self) -> Mapping[str, Settings]:
        """The planar adapter's presets plus ``accurate-sap``, ``accurate-lagged`` and
        ``accurate-continuous``."""
        return with_variants(
            self._planar.presets(),
            [("accurate", f"accurate-{a}", {"approximation": a}) for a in ("sap", "lagged", "continuous")],
        )

    def build(self, scene: s3.Scene3D, settings: Settings, params: Mapping[str, Any]) -> World3D:
        return _World(scene, settings, params)

    def run(self, world: Any, scene: s3.Scene3D, settings: Settings, params: Mapping[str, Any]) -> Trace3D:
        """Start the bodies for the lead-in, step until separation, note the contact law."""
        world.place(start_bodies(scene, params))
        trace = run_spatial(world, scene, settings, params)
        trace.notes += world.notes
        return trace
