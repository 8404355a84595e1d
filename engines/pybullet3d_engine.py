"""PyBullet replay of a 3-D impact: each free body a free-floating base.

Frames: PyBullet's world is the scene's (z up); the ground is a static
GEOM_PLANE through the origin with normal +z. A free body is a multibody
with no links whose base frame is the body frame (pose from the scene's
position and quaternion, PyBullet's [x, y, z, w] order); its inertia is the
scene's principal moments (``localInertiaDiagonal``). Capsules and cylinders,
along local z in Bullet, are turned onto the body's local x axis by their
collision frame. ``resetBaseVelocity`` / ``getBaseVelocity`` take and give
world vectors, ``getBasePositionAndOrientation`` the end orientation (the
base frame's: the collision frame's turn stays inside the shape). Material as the planar adapter: the contact's body 1 gets
``restitution = e`` and ``lateralFriction = mu``, the other body 1 and 1
(Bullet multiplies them).

Settings are the planar PyBullet adapter's (schema and presets,
``engines/pybullet_engine.py``) plus ``default-cone-friction`` and
``accurate-cone-friction``: the same with ``enableConeFriction`` 1.
Without cone friction Bullet clamps each of its two friction directions
separately (a box, strongest on its diagonals); with it, the friction
impulse is scaled back into the cone. ``jointDamping`` (no joints) and the
adapter's ``diskAsSphere`` (no disks) have nothing to act on in 3-D;
``advanceToContact`` is noted when the scene starts with a gap.
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
import pybullet

from impactbench import scene3d as s3
from impactbench.engine3d import Spatial, Trace3D, with_variants
from impactbench.engine_api import SEPARATED_STEPS, Settings

from .pybullet_engine import (
    BODY_PARAMS,
    ENGINE_PARAMS,
    MAX_COMBINED_FRICTION,
    SCHEMA,
    PybulletEngine,
    connect,
    disconnect,
)

__all__ = ["Pybullet3DEngine"]

_X_FROM_Z = (0.0, math.sqrt(0.5), 0.0, math.sqrt(0.5))
"""Quaternion [x, y, z, w] turning Bullet's capsule / cylinder axis (local z) onto local x."""


def _xyzw(q: tuple[float, float, float, float]) -> list[float]:
    return [q[1], q[2], q[3], q[0]]


def _wxyz(q: Any) -> s3.Quaternion:
    """PyBullet's [x, y, z, w] base orientation as the scene's [w, x, y, z], normalised."""
    x, y, z, w = (float(c) for c in q)
    norm = math.sqrt(w * w + x * x + y * y + z * z)
    return (w / norm, x / norm, y / norm, z / norm)


def _collision_shape(client: int, shape: s3.Shape3D) -> int:
    if isinstance(shape, s3.Ground):
        return int(pybullet.createCollisionShape(pybullet.GEOM_PLANE, physicsClientId=client))
    if isinstance(shape, s3.Sphere):
        return int(pybullet.createCollisionShape(pybullet.GEOM_SPHERE, radius=shape.radius, physicsClientId=client))
    if isinstance(shape, s3.Box):
        half = [0.5 * c for c in shape.size]
        return int(pybullet.createCollisionShape(pybullet.GEOM_BOX, halfExtents=half, physicsClientId=client))
    kind = pybullet.GEOM_CAPSULE if isinstance(shape, s3.Capsule) else pybullet.GEOM_CYLINDER
    return int(
        pybullet.createCollisionShape(
            kind,
            radius=shape.radius,
            height=shape.length,
            collisionFrameOrientation=_X_FROM_Z,
            physicsClientId=client,
        )
    )


def _configure(client: int, scene: s3.Scene3D, settings: Settings, params: Mapping[str, Any]) -> None:
    """The engine parameters and gravity."""
    engine_kw = {k: params[k] for k in ENGINE_PARAMS if params[k] is not None}
    pybullet.setPhysicsEngineParameter(
        fixedTimeStep=settings.dt, numSolverIterations=settings.iterations, physicsClientId=client, **engine_kw
    )
    pybullet.setGravity(0.0, 0.0, -scene.gravity, physicsClientId=client)


def _add_bodies(client: int, scene: s3.Scene3D, params: Mapping[str, Any], shapes: tuple[int, int]) -> tuple[int, int]:
    """The scene's bodies (scene order) on their collision shapes, posed and moving."""
    index1 = s3.contact(scene).index1
    body_kw = {k: float(params[k]) for k in BODY_PARAMS if k != "jointDamping" and params[k] is not None}
    ids = []
    for index, (body, shape) in enumerate(zip(scene.bodies, shapes)):
        if body.is_ground:
            ids.append(pybullet.createMultiBody(0.0, shape, physicsClientId=client))
            pybullet.changeDynamics(ids[-1], -1, restitution=1.0, lateralFriction=1.0, physicsClientId=client)
            continue
        body_id = pybullet.createMultiBody(
            body.mass,
            shape,
            basePosition=list(body.position),
            baseOrientation=_xyzw(body.orientation),
            physicsClientId=client,
        )
        first = index == index1
        pybullet.changeDynamics(
            body_id,
            -1,
            localInertiaDiagonal=list(s3.principal_inertia(body)),
            restitution=scene.e if first else 1.0,
            lateralFriction=scene.mu if first else 1.0,
            physicsClientId=client,
            **body_kw,
        )
        pybullet.resetBaseVelocity(body_id, list(body.velocity), list(body.omega), physicsClientId=client)
        ids.append(body_id)
    return ids[0], ids[1]


@dataclass(slots=True)
class _World:
    client: int
    shapes: tuple[int, int]
    """Collision shapes, scene order."""
    ids: tuple[int, int]
    """Bodies, scene order."""


class Pybullet3DEngine(Spatial):
    """Replays a Scene3D in PyBullet with free-floating bodies (box or cone friction)."""

    name = "pybullet"
    PARAMS = SCHEMA

    def __init__(self) -> None:
        self._planar = PybulletEngine()

    @property
    def version(self) -> str:
        return self._planar.version

    def presets(self) -> Mapping[str, Settings]:
        """The planar adapter's presets plus ``default-cone-friction`` and ``accurate-cone-friction``."""
        return with_variants(
            self._planar.presets(),
            [(name, f"{name}-cone-friction", {"enableConeFriction": 1}) for name in ("default", "accurate")],
        )

    def build(self, scene: s3.Scene3D, settings: Settings, params: Mapping[str, Any]) -> _World:
        """A DIRECT connection with the parameters, the two bodies posed and moving."""
        if scene.mu > MAX_COMBINED_FRICTION:
            raise ValueError(f"mu must be in [0, {MAX_COMBINED_FRICTION:g}] (Bullet clamps friction at 10)")
        client = connect()
        try:
            _configure(client, scene, settings, params)
            first, second = (_collision_shape(client, body.shape) for body in scene.bodies)
            return _World(client, (first, second), _add_bodies(client, scene, params, (first, second)))
        except BaseException:
            disconnect(client)
            raise

    def reset(self, world: _World, scene: s3.Scene3D, settings: Settings, params: Mapping[str, Any]) -> None:
        """The bodies removed (and their contact manifolds with them) and made again on
        the same collision shapes, as :meth:`build` makes them (the parameters, gravity
        and shapes are the family's): the connection is what a cached world saves."""
        for body_id in world.ids:
            pybullet.removeBody(body_id, physicsClientId=world.client)
        world.ids = _add_bodies(world.client, scene, params, world.shapes)

    def release(self, world: _World) -> None:
        disconnect(world.client)

    def run(self, world: _World, scene: s3.Scene3D, settings: Settings, params: Mapping[str, Any]) -> Trace3D:
        """Step until the pair's contact points have carried no force for
        SEPARATED_STEPS steps after carrying some; the impulse is the sum of the
        contact forces times dt (forces act on body A, the contact's body 1)."""
        where = s3.contact(scene)
        cid, dt = world.client, settings.dt
        id1, id2 = world.ids[where.index1], world.ids[where.index2]
        impulse = np.zeros(3)
        penetration, contact_steps, last, step, separated = 0.0, 0, 0, 0, False
        t0 = time.perf_counter()
        for step in range(1, settings.max_steps + 1):
            pybullet.stepSimulation(physicsClientId=cid)
            carried = False
            for cp in pybullet.getContactPoints(id1, id2, physicsClientId=cid):
                penetration = max(penetration, -float(cp[8]))
                force = cp[9] * np.asarray(cp[7]) + cp[10] * np.asarray(cp[11]) + cp[12] * np.asarray(cp[13])
                if cp[9] > 0.0 or cp[10] != 0.0 or cp[12] != 0.0:
                    impulse += force * dt
                    carried = True
            if carried:
                contact_steps += 1
                last = step
            elif last and step - last >= SEPARATED_STEPS:
                separated = True
                break
        wall = time.perf_counter() - t0
        states = [s3.State3D((0.0, 0.0, 0.0), (0.0, 0.0, 0.0))] * 2
        turns = [body.orientation for body in scene.bodies]
        for index, body in enumerate(scene.bodies):
            if not body.is_ground:
                v, w = pybullet.getBaseVelocity(world.ids[index], physicsClientId=cid)
                states[index] = s3.State3D(tuple(map(float, v)), tuple(map(float, w)))  # type: ignore[arg-type]
                _, xyzw = pybullet.getBasePositionAndOrientation(world.ids[index], physicsClientId=cid)
                turns[index] = _wxyz(xyzw)
        notes = []
        if params["advanceToContact"] and where.gap > 0.0:
            notes.append(f"advanceToContact is not applied in 3-D: the scene starts {where.gap:.3g} m apart")
        return Trace3D(
            bodies=(states[0], states[1]),
            impulse=(float(impulse[0]), float(impulse[1]), float(impulse[2])),
            max_penetration=penetration,
            steps=step,
            contact_steps=contact_steps,
            separated=separated,
            wall_s=wall,
            notes=notes,
            orientations=(turns[0], turns[1]),
        )
