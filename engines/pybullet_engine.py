"""PyBullet adapter: a Scene replayed in Bullet's Featherstone multibody solver.

Frame mapping: the scene's plane (x right, y up) is PyBullet's x-z plane;
scene y is world z. Each free body is a fixed-base multibody with three
joints in a chain: prismatic along world x, prismatic along world z and a
revolute joint about world -y, so the joint positions are exactly the
scene's (x, y, angle) and the joint velocities its (u, v, omega) (a
counter-clockwise turn in the scene's x-y plane is a turn about -y in x-z).
Motion out of the plane is impossible by construction, whatever the contact
manifold does. The two intermediate links are massless; the third carries
the body's mass and inertia. The ground is a static GEOM_PLANE through the
origin with normal +z.

Material mapping: Bullet multiplies the restitution and the friction of the
two bodies in contact (``btManifoldResult::calculateCombinedRestitution`` and
``calculateCombinedFriction``, the latter clamped to 10). The adapter gives
the contact's body 1 ``restitution = e`` and ``lateralFriction = mu`` and the
other body 1 and 1, so the products are e and mu. Bullet has one friction
coefficient: ``mu_static`` is not used (noted when it differs from mu).

Contact impulses come from ``getContactPoints``: ``normalForce`` and
``lateralFriction1/2`` are the solver's impulses divided by the time step,
so impulse = force * dt, summed over the contact points and steps.

Units SI; angles in rad, counter-clockwise in the scene's plane.
"""

from __future__ import annotations

import importlib.metadata
import math
import time
from collections import OrderedDict
from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

import numpy as np
import pybullet

from impactbench.scene import Box, Disk, Ground, Rod, Scene, SceneBody, radius_of_gyration, validate_scene

from .base import BodyState, EngineError, Replay, Settings, regime_from_slip

__all__ = [
    "ADAPTER_PARAMS",
    "BODY_PARAMS",
    "ENGINE_PARAMS",
    "PYBULLET_DEFAULTS",
    "PybulletEngine",
    "set_mass_and_inertia",
]

ENGINE_PARAMS: tuple[str, ...] = (
    "restitutionVelocityThreshold",
    "contactSlop",
    "erp",
    "contactERP",
    "frictionERP",
    "globalCFM",
    "enableConeFriction",
    "deterministicOverlappingPairs",
    "numSubSteps",
    "useSplitImpulse",
    "splitImpulsePenetrationThreshold",
    "contactBreakingThreshold",
    "solverResidualThreshold",
)
"""Names passed unchanged to ``setPhysicsEngineParameter``."""

BODY_PARAMS: tuple[str, ...] = (
    "linearDamping",
    "angularDamping",
    "jointDamping",
    "maxJointVelocity",
    "contactProcessingThreshold",
)
"""Names passed to ``changeDynamics`` of every free body (``jointDamping`` on each of its joints)."""

ADAPTER_PARAMS: tuple[str, ...] = ("advanceToContact", "diskAsSphere")
"""The adapter's own knobs (bools): ``advanceToContact`` moves the bodies
along their exact free flight until the gap is closed before the first step,
so that no contact is first seen at a positive distance; ``diskAsSphere``
collides every disk as a sphere of the same radius (the same section in the
plane of motion, and Bullet's exact sphere algorithms instead of GJK/EPA on
cylinders)."""

PYBULLET_DEFAULTS: Mapping[str, float] = MappingProxyType(
    {
        "fixedTimeStep": 1.0 / 240.0,
        "numSolverIterations": 50,
        "restitutionVelocityThreshold": 0.2,
        "contactSlop": 1e-5,
        "contactERP": 0.08,
        "frictionERP": 0.2,
        "solverResidualThreshold": 1e-7,
        "contactBreakingThreshold": 0.02,
        "linearDamping": 0.04,
        "angularDamping": 0.04,
        "maxJointVelocity": 100.0,
    }
)
"""What a fresh PyBullet world uses (see docs/engines/pybullet.md for the sources)."""

MAX_COMBINED_FRICTION = 10.0
"""Bullet clamps the combined friction coefficient to this value."""
_SEPARATED_STEPS = 2
"""Steps with zero normal impulse (and not approaching) that end an impact."""
_QUIET_IMPULSE = 1e-9
"""A step's normal impulse below this fraction of the total counts as zero;
a closing speed below this fraction of the approach speed counts as none."""
_FAR = 1.0e3
"""Distance, m, to which bodies are moved to flush old contact manifolds."""
_CACHE_SIZE = 4
"""Worlds kept alive per adapter (least recently used are disconnected)."""
_GAP_TOLERANCE = 1e-12
"""Gaps and overlaps smaller than this, m, are rounding of the scene's pose."""
_SEARCH_DISTANCE = 1.0
"""Largest initial gap, m, at which the adapter looks for the contact."""


@dataclass(slots=True)
class _World:
    """One PyBullet world built for a scene family (shapes, masses, inertias, params)."""

    client: int
    body_ids: tuple[int, ...]
    """PyBullet body id per scene body."""
    free: tuple[bool, ...]
    """True for a movable scene body."""
    build_s: float
    """Wall time of the build, s."""
    applied: dict[str, Any] = field(default_factory=dict)
    """Last values sent to the engine (time step, gravity, material), to skip repeats."""


def _contact_pair(scene: Scene) -> tuple[int, int]:
    """Scene indices (body 1, body 2) of the contact: with the ground, body 1
    is the free body; with two free bodies, body 1 is the first one."""
    grounds = [isinstance(b.shape, Ground) for b in scene.bodies]
    if all(grounds):
        raise ValueError("scene.bodies: at most one body may be the ground")
    return (1, 0) if grounds[0] else (0, 1)


def set_mass_and_inertia(
    client: int, body_id: int, link: int, mass: float, inertia: tuple[float, float, float]
) -> None:
    """Set a link's mass (kg) and principal moments of inertia (kg*m**2) and
    check both read back. Both go in one call: ``changeDynamics`` with
    ``localInertiaDiagonal`` but no ``mass`` leaves a maximal-coordinate
    body with mass 0 (immovable)."""
    pybullet.changeDynamics(body_id, link, mass=float(mass), localInertiaDiagonal=list(inertia), physicsClientId=client)
    info = pybullet.getDynamicsInfo(body_id, link, physicsClientId=client)
    if not math.isclose(info[0], mass, rel_tol=1e-12) or not np.allclose(info[2], inertia, rtol=1e-12):
        raise EngineError(f"PyBullet kept mass {info[0]!r} and inertia {info[2]!r} instead of {mass!r} and {inertia!r}")


def _collision_shape(client: int, shape: Disk | Rod | Box, disk_as_sphere: bool = False) -> int:
    """The Bullet collision shape of a scene shape, in the link frame (x, y out of plane, z)."""
    if isinstance(shape, Disk):
        if not shape.radius > 0:
            raise ValueError(f"Disk.radius must be positive, got {shape.radius!r}")
        if shape.solid == "sphere" or disk_as_sphere:
            return pybullet.createCollisionShape(pybullet.GEOM_SPHERE, radius=shape.radius, physicsClientId=client)
        # GEOM_CYLINDER's axis is local z; a quarter turn about x lays it along y.
        return pybullet.createCollisionShape(
            pybullet.GEOM_CYLINDER,
            radius=shape.radius,
            height=2.0 * shape.radius,
            collisionFrameOrientation=pybullet.getQuaternionFromEuler([math.pi / 2, 0, 0]),
            physicsClientId=client,
        )
    if isinstance(shape, Rod):
        if not (shape.length > 0 and shape.thickness > 0):
            raise ValueError("Rod.length and Rod.thickness must be positive")
        # GEOM_CAPSULE's axis is local z and its height the distance between the
        # cap centres; a quarter turn about y lays it along x.
        return pybullet.createCollisionShape(
            pybullet.GEOM_CAPSULE,
            radius=shape.thickness / 2.0,
            height=shape.length,
            collisionFrameOrientation=pybullet.getQuaternionFromEuler([0, math.pi / 2, 0]),
            physicsClientId=client,
        )
    if isinstance(shape, Box):
        if not (shape.width > 0 and shape.height > 0):
            raise ValueError("Box.width and Box.height must be positive")
        depth = max(shape.width, shape.height)
        return pybullet.createCollisionShape(
            pybullet.GEOM_BOX, halfExtents=[shape.width / 2, depth / 2, shape.height / 2], physicsClientId=client
        )
    raise ValueError(f"SceneBody.shape: unsupported shape {shape!r}")  # pragma: no cover


def _build_body(client: int, body: SceneBody, disk_as_sphere: bool = False) -> int:
    """One scene body as a PyBullet body id (see the module docstring)."""
    shape = body.shape
    if isinstance(shape, Ground):
        plane = pybullet.createCollisionShape(pybullet.GEOM_PLANE, planeNormal=[0, 0, 1], physicsClientId=client)
        return int(pybullet.createMultiBody(baseMass=0.0, baseCollisionShapeIndex=plane, physicsClientId=client))
    if not (body.mass > 0 and math.isfinite(body.mass)):
        raise ValueError(f"SceneBody.mass must be positive and finite, got {body.mass!r}")
    col = _collision_shape(client, shape, disk_as_sphere)
    identity = [0.0, 0.0, 0.0, 1.0]
    body_id = int(
        pybullet.createMultiBody(
            baseMass=0.0,
            linkMasses=[0.0, 0.0, float(body.mass)],
            linkCollisionShapeIndices=[-1, -1, col],
            linkVisualShapeIndices=[-1, -1, -1],
            linkPositions=[[0.0, 0.0, 0.0]] * 3,
            linkOrientations=[identity] * 3,
            linkInertialFramePositions=[[0.0, 0.0, 0.0]] * 3,
            linkInertialFrameOrientations=[identity] * 3,
            linkParentIndices=[0, 1, 2],
            linkJointTypes=[pybullet.JOINT_PRISMATIC, pybullet.JOINT_PRISMATIC, pybullet.JOINT_REVOLUTE],
            linkJointAxis=[[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]],
            physicsClientId=client,
        )
    )
    # Only the moment about the joint axis (world y) acts; all three are set alike.
    inertia = body.mass * radius_of_gyration(body) ** 2
    set_mass_and_inertia(client, body_id, 2, body.mass, (inertia, inertia, inertia))
    # Every prismatic and revolute joint comes with a velocity motor (target 0)
    # that brakes it; a force limit of 0 switches it off.
    pybullet.setJointMotorControlArray(
        body_id,
        [0, 1, 2],
        pybullet.VELOCITY_CONTROL,
        targetVelocities=[0.0] * 3,
        forces=[0.0] * 3,
        physicsClientId=client,
    )
    return body_id


def _extent(body: SceneBody) -> float:
    """Largest distance of the body's surface from its cg, m."""
    shape = body.shape
    if isinstance(shape, Disk):
        return shape.radius
    if isinstance(shape, Rod):
        return shape.length / 2 + shape.thickness / 2
    if isinstance(shape, Box):
        return math.hypot(shape.width, shape.height) / 2
    return 0.0


State = tuple[float, float, float, float, float, float]
"""(x, y, angle, u, v, omega) of one body, scene frame."""


class PybulletEngine:
    """Replays a Scene in PyBullet (DIRECT mode, no display).

    Worlds are built once per scene family (shapes, masses, inertias and
    engine parameters) and reused: a replay only resets poses, velocities,
    material and time step, after flushing old contact manifolds.
    """

    name = "pybullet"

    def __init__(self) -> None:
        self._worlds: OrderedDict[tuple[Any, ...], _World] = OrderedDict()
        self._version = f"{importlib.metadata.version('pybullet')} (api {pybullet.getAPIVersion()})"

    def __del__(self) -> None:
        try:
            self.close()
        except (AttributeError, TypeError):  # interpreter shutdown: pybullet already torn down
            pass

    def close(self) -> None:
        """Disconnect every cached PyBullet world."""
        worlds = getattr(self, "_worlds", None)
        while worlds:
            _, world = worlds.popitem()
            if pybullet.isConnected(world.client):
                pybullet.disconnect(world.client)

    @property
    def version(self) -> str:
        """PyBullet's package version and Bullet API version."""
        return self._version

    def presets(self) -> Mapping[str, Settings]:
        """``default``: a fresh PyBullet world, nothing changed but the bodies'
        material; ``accurate``: every bias, threshold and damping off."""
        return MappingProxyType(
            {
                "default": Settings(
                    dt=float(PYBULLET_DEFAULTS["fixedTimeStep"]),
                    iterations=int(PYBULLET_DEFAULTS["numSolverIterations"]),
                    max_steps=2000,
                    params={},
                    preset="default",
                ),
                "accurate": Settings(
                    dt=1e-3,
                    iterations=200,
                    max_steps=5000,
                    params={
                        "restitutionVelocityThreshold": 0.0,
                        "contactSlop": 0.0,
                        "erp": 0.0,
                        "contactERP": 0.0,
                        "frictionERP": 0.0,
                        "globalCFM": 0.0,
                        "solverResidualThreshold": 0.0,
                        "numSubSteps": 0,
                        "enableConeFriction": 0,
                        "linearDamping": 0.0,
                        "angularDamping": 0.0,
                        "jointDamping": 0.0,
                        "maxJointVelocity": 1.0e6,
                        "advanceToContact": True,
                        "diskAsSphere": True,
                    },
                    preset="accurate",
                ),
            }
        )

    # ------------------------------------------------------------------ build
    @staticmethod
    def _check_params(params: Mapping[str, Any]) -> None:
        accepted = ENGINE_PARAMS + BODY_PARAMS + ADAPTER_PARAMS
        unknown = sorted(set(params) - set(accepted))
        if unknown:
            raise ValueError(
                f"Settings.params: unknown PyBullet parameter(s) {', '.join(unknown)}; accepted: {', '.join(accepted)}"
            )
        for key, value in params.items():
            if key in ADAPTER_PARAMS:
                if not isinstance(value, bool):
                    raise ValueError(f"Settings.params.{key} must be a bool, got {value!r}")
            elif isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
                raise ValueError(f"Settings.params.{key} must be a finite number, got {value!r}")

    def _world(self, scene: Scene, params: Mapping[str, Any]) -> _World:
        """The cached world for this scene family and these parameters (built on first use)."""
        family = tuple(
            (b.shape, b.mass, None if isinstance(b.shape, Ground) else radius_of_gyration(b)) for b in scene.bodies
        )
        key = (family, tuple(sorted(params.items())))
        world = self._worlds.get(key)
        if world is not None:
            self._worlds.move_to_end(key)
            return world
        start = time.perf_counter()
        client = pybullet.connect(pybullet.DIRECT)
        if client < 0:
            raise EngineError("PyBullet could not open a DIRECT connection")
        try:
            engine_kw = {k: v for k, v in params.items() if k in ENGINE_PARAMS}
            if engine_kw:
                pybullet.setPhysicsEngineParameter(physicsClientId=client, **engine_kw)
            as_sphere = bool(params.get("diskAsSphere", False))
            ids = tuple(_build_body(client, body, as_sphere) for body in scene.bodies)
            free = tuple(not isinstance(b.shape, Ground) for b in scene.bodies)
            body_kw = {k: float(v) for k, v in params.items() if k in BODY_PARAMS and k != "jointDamping"}
            for body_id, is_free in zip(ids, free):
                if not is_free:
                    continue
                if body_kw:
                    pybullet.changeDynamics(body_id, -1, physicsClientId=client, **body_kw)
                if "jointDamping" in params:
                    for j in range(3):
                        pybullet.changeDynamics(
                            body_id, j, jointDamping=float(params["jointDamping"]), physicsClientId=client
                        )
        except BaseException:
            pybullet.disconnect(client)
            raise
        world = _World(client=client, body_ids=ids, free=free, build_s=time.perf_counter() - start)
        self._worlds[key] = world
        while len(self._worlds) > _CACHE_SIZE:
            _, old = self._worlds.popitem(last=False)
            pybullet.disconnect(old.client)
        return world

    # ----------------------------------------------------------------- replay
    def replay(self, scene: Scene, settings: Settings | None = None) -> Replay:
        """Play the scene's impact until the bodies separate and return the
        post-impact state (world frame) and the contact impulses (contact frame)."""
        if settings is None:
            settings = self.presets()["default"]
        params = dict(settings.params)
        self._check_params(params)
        validate_scene(scene)
        if scene.mu > MAX_COMBINED_FRICTION:
            raise ValueError(
                f"scene.mu must be in [0, {MAX_COMBINED_FRICTION:g}] (Bullet clamps friction at 10), got {scene.mu!r}"
            )
        i1, i2 = _contact_pair(scene)
        world = self._world(scene, params)
        cid = world.client
        notes: list[str] = []
        if scene.mu_static is not None and scene.mu_static != scene.mu:
            notes.append(
                f"mu_static {scene.mu_static:g} ignored: Bullet has one friction coefficient (mu {scene.mu:g})"
            )

        applied = world.applied
        step_key = (settings.dt, settings.iterations)
        if applied.get("step") != step_key:
            pybullet.setPhysicsEngineParameter(
                fixedTimeStep=settings.dt, numSolverIterations=settings.iterations, physicsClientId=cid
            )
            applied["step"] = step_key
        if applied.get("gravity") != scene.gravity:
            pybullet.setGravity(0.0, 0.0, -scene.gravity, physicsClientId=cid)
            applied["gravity"] = scene.gravity
        material = (i1, scene.e, scene.mu)
        if applied.get("material") != material:
            for index, body_id in enumerate(world.body_ids):
                own = index == i1
                pybullet.changeDynamics(
                    body_id,
                    2 if world.free[index] else -1,
                    restitution=float(scene.e) if own else 1.0,
                    lateralFriction=float(scene.mu) if own else 1.0,
                    rollingFriction=0.0,
                    spinningFriction=0.0,
                    physicsClientId=cid,
                )
            applied["material"] = material

        # Flush contact manifolds left by an earlier replay, then pose the bodies.
        if applied.get("used"):
            for index, body_id in enumerate(world.body_ids):
                if world.free[index]:
                    pybullet.resetJointState(body_id, 1, _FAR * (index + 1), 0.0, physicsClientId=cid)
            pybullet.performCollisionDetection(physicsClientId=cid)
        applied["used"] = True
        states: list[State] = [
            (b.position[0], b.position[1], b.angle, b.velocity[0], b.velocity[1], b.omega) for b in scene.bodies
        ]
        self._set_states(world, states)
        if params.get("advanceToContact", False):
            states = self._advance(world, scene, states, i1, i2)
        return self._run(scene, settings, world, i1, i2, notes, params)

    @staticmethod
    def _set_states(world: _World, states: list[State]) -> None:
        for index, body_id in enumerate(world.body_ids):
            if world.free[index]:
                x, y, a, u, v, w = states[index]
                pybullet.resetJointStatesMultiDof(
                    body_id,
                    [0, 1, 2],
                    targetValues=[[x], [y], [a]],
                    targetVelocities=[[u], [v], [w]],
                    physicsClientId=world.client,
                )

    @staticmethod
    def _closest(world: _World, i1: int, i2: int) -> tuple[float, tuple[float, float], tuple[float, float]]:
        """(gap m, normal into body 1, point on body 1), scene frame, of the closest points."""
        pts = pybullet.getClosestPoints(
            world.body_ids[i1], world.body_ids[i2], _SEARCH_DISTANCE, physicsClientId=world.client
        )
        if not pts:
            raise EngineError(f"no contact: the bodies are more than {_SEARCH_DISTANCE:g} m apart")
        first = min(pts, key=lambda p: p[8])
        nx, nz = first[7][0], first[7][2]  # contactNormalOnB, from body 2 towards body 1
        norm = math.hypot(nx, nz)
        if not norm > 0.5:
            raise EngineError(f"contact normal {first[7]!r} leaves the x-z plane")
        return float(first[8]), (nx / norm, nz / norm), (first[5][0], first[5][2])

    def _advance(self, world: _World, scene: Scene, states: list[State], i1: int, i2: int) -> list[State]:
        """Exact free flight (constant velocity, gravity along -y) until the gap closes."""
        g = scene.gravity
        base = list(states)
        t = 0.0
        for _ in range(50):
            gap, n, p = self._closest(world, i1, i2)
            if gap <= _GAP_TOLERANCE:
                break
            v1 = _point_velocity(states[i1], p)
            v2 = _point_velocity(states[i2], p)
            closing = -((v1[0] - v2[0]) * n[0] + (v1[1] - v2[1]) * n[1])
            if not closing > 0:
                break
            t += gap / closing
            states = [
                (x + u * t, y + v * t - 0.5 * g * t * t, a + w * t, u, v - g * t, w) if world.free[k] else base[k]
                for k, (x, y, a, u, v, w) in enumerate(base)
            ]
            self._set_states(world, states)
        return states

    def _read(self, world: _World, index: int) -> State:
        if not world.free[index]:
            return (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
        (x, u, *_), (y, v, *_), (a, w, *_) = pybullet.getJointStates(
            world.body_ids[index], [0, 1, 2], physicsClientId=world.client
        )
        return (x, y, a, u, v, w)

    def _run(
        self,
        scene: Scene,
        settings: Settings,
        world: _World,
        i1: int,
        i2: int,
        notes: list[str],
        params: Mapping[str, Any],
    ) -> Replay:
        cid = world.client
        id1, id2 = world.body_ids[i1], world.body_ids[i2]
        dt = settings.dt
        threshold = float(params.get("restitutionVelocityThreshold", PYBULLET_DEFAULTS["restitutionVelocityThreshold"]))
        slop = float(params.get("contactSlop", PYBULLET_DEFAULTS["contactSlop"]))
        vmax = float(params.get("maxJointVelocity", PYBULLET_DEFAULTS["maxJointVelocity"]))
        substeps = int(params.get("numSubSteps", 0))

        gap0, (nx, ny), point = self._closest(world, i1, i2)
        tx, ty = ny, -nx
        s1, s2 = self._read(world, i1), self._read(world, i2)
        # Lever arms of the first contact point from each cg, held through the
        # impact (the rigid model's contact frame): slip and closing speed use them.
        a1 = (point[0] - s1[0], point[1] - s1[1])
        a2 = (point[0] - s2[0], point[1] - s2[1])

        def relative(s1: State, s2: State) -> tuple[float, float]:
            rx = (s1[3] - s1[5] * a1[1]) - (s2[3] - s2[5] * a2[1])
            ry = (s1[4] + s1[5] * a1[0]) - (s2[4] + s2[5] * a2[0])
            return rx * tx + ry * ty, -(rx * nx + ry * ny)  # slip S, closing speed C

        S0, C0 = relative(s1, s2)
        slip = [S0]
        scale = max(abs(C0), abs(S0), 1e-12)
        b1, b2 = scene.bodies[i1], scene.bodies[i2]
        if isinstance(b1.shape, Disk) and isinstance(b2.shape, Disk):
            cx, cy = s1[0] - s2[0], s1[1] - s2[1]
            tilt = abs(math.atan2(cx * ny - cy * nx, cx * nx + cy * ny))
            if tilt > 1e-9:
                notes.append(
                    f"contact normal {tilt:.2g} rad off the line of centres "
                    "(GJK/EPA on two cylinders; diskAsSphere avoids it)"
                )
        reach = 0.25 * _extent(b1)
        if gap0 > _GAP_TOLERANCE:
            notes.append(f"first contact at a gap of {gap0:.3g} m: the bounce loses up to gap/dt = {gap0 / dt:.3g} m/s")
        elif gap0 < -_GAP_TOLERANCE:
            notes.append(f"bodies start overlapping by {-gap0:.3g} m: the solver pushes them apart")
        if 0.0 < C0 < threshold and scene.e > 0:
            notes.append(f"approach speed {C0:.3g} m/s below restitutionVelocityThreshold {threshold:g}: e forced to 0")
        if slop > 0 and scene.e > 0:
            notes.append(f"contactSlop {slop:g} m lowers the bounce by slop/dt = {slop / dt:.3g} m/s")
        for key in ("linearDamping", "angularDamping"):
            value = float(params.get(key, PYBULLET_DEFAULTS[key]))
            if value > 0:
                notes.append(f"{key} {value:g} slows the free bodies every step")
        if substeps > 1:
            notes.append(
                f"numSubSteps {substeps}: contact forces are those of the last sub-step only; impulses not reported"
            )

        I_N = 0.0
        I_T = 0.0  # impulse on body 1 along the tangent
        max_pen = max(0.0, -gap0)
        touched = False
        quiet = 0
        steps = 0
        # Tunnelling: body 1 moved through body 2 along the first normal.
        through = -(gap0 + _extent(b1) + _extent(b2))
        start1, start2 = s1, s2
        free2 = world.free[i2]
        clamp = vmax * (1 - 1e-9)
        step = pybullet.stepSimulation
        contact_points = pybullet.getContactPoints
        start = time.perf_counter()
        while True:
            if steps >= settings.max_steps:
                raise EngineError(
                    f"no separation within {settings.max_steps} steps of {dt:g} s (normal impulse so far {I_N:.6g} N*s)"
                )
            step(physicsClientId=cid)
            steps += 1
            step_N = 0.0
            for cp in contact_points(id1, id2, physicsClientId=cid):
                # contactNormalOnB points from body 2 into body 1 (A); forces act on A.
                n_w, d1, d2 = cp[7], cp[11], cp[13]
                fx = cp[9] * n_w[0] + cp[10] * d1[0] + cp[12] * d2[0]
                fz = cp[9] * n_w[2] + cp[10] * d1[2] + cp[12] * d2[2]
                step_N += (fx * nx + fz * ny) * dt
                I_T += (fx * tx + fz * ty) * dt
                if -cp[8] > max_pen:
                    max_pen = -cp[8]
                if cp[9] > 0.0 and math.hypot(cp[5][0] - point[0], cp[5][2] - point[1]) > reach:
                    notes.append(
                        f"a second contact at ({cp[5][0]:.3g}, {cp[5][2]:.3g}) took impulse after {steps} steps: "
                        "the replay includes a second impact"
                    )
            s1 = self._read(world, i1)
            if free2:
                s2 = self._read(world, i2)
            fastest = max(abs(s1[3]), abs(s1[4]), abs(s1[5]), abs(s2[3]), abs(s2[4]), abs(s2[5]))
            if not fastest < clamp:  # also catches NaN
                if not all(map(math.isfinite, s1 + s2)):
                    raise EngineError(f"NaN or infinite state after {steps} steps")
                notes.append(f"a joint velocity reached maxJointVelocity {vmax:g} and was clamped")
            moved = ((s1[0] - start1[0]) - (s2[0] - start2[0])) * nx + ((s1[1] - start1[1]) - (s2[1] - start2[1])) * ny
            if moved < through:
                raise EngineError(
                    f"tunnelling: body {i1} passed through body {i2} after {steps} steps "
                    f"(moved {-moved:.3g} m along the normal without a stopping contact)"
                )
            I_N += step_N
            S, C = relative(s1, s2)
            if abs(step_N) > _QUIET_IMPULSE * abs(I_N):
                slip.append(S)
                touched = True
                quiet = 0
            elif not touched and substeps > 1 and C <= _QUIET_IMPULSE * scale:
                touched = True  # the impact happened in an earlier sub-step
            elif touched:
                quiet += 1
                if quiet >= _SEPARATED_STEPS and C <= _QUIET_IMPULSE * scale:
                    break
        wall = time.perf_counter() - start
        if max_pen > 0.5 * _extent(scene.bodies[i1]):
            raise EngineError(f"tunnelling: overlap reached {max_pen:.3g} m")
        final = {i1: s1, i2: s2}
        bodies = tuple(BodyState(u=final[k][3], v=final[k][4], omega=final[k][5]) for k in range(2))
        slip_arr = np.asarray(slip, dtype=np.float64)
        report = substeps <= 1
        return Replay(
            engine=self.name,
            version=self._version,
            settings=settings,
            bodies=bodies,
            impulse_normal=I_N if report else None,
            impulse_tangent=-I_T if report else None,
            slip=slip_arr,
            regime=regime_from_slip(slip_arr, tolerance=1e-6 * scale),
            max_penetration=max_pen,
            steps=steps,
            wall_s=wall,
            build_s=world.build_s,
            notes=tuple(dict.fromkeys(notes)),
        )


def _point_velocity(state: State, point: tuple[float, float]) -> tuple[float, float]:
    """Velocity (scene x, y), m/s, of the body's material point at ``point`` (scene frame)."""
    x, y, _, u, v, w = state
    return (u - w * (point[1] - y), v + w * (point[0] - x))
