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
from collections.abc import Hashable, Iterator, Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

import numpy as np
import pybullet

from impactbench.engine_api import (
    SEPARATED_STEPS,
    SWEEP_DTS,
    BodyState,
    EngineBase,
    EngineError,
    Limits,
    Param,
    Settings,
    Trace,
    contact_pair,
    family_of_bodies,
    flag,
    make_param,
    number,
    sweep_rung,
)
from impactbench.scene import Box, Disk, Ground, Rod, Scene, SceneBody, bounding_radius, radius_of_gyration

__all__ = [
    "ADAPTER_PARAMS",
    "BODY_PARAMS",
    "ENGINE_PARAMS",
    "PYBULLET_DEFAULTS",
    "SCHEMA",
    "SPARE_CONNECTIONS",
    "PybulletEngine",
    "close_spares",
    "connect",
    "disconnect",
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

SCHEMA: Mapping[str, Param] = MappingProxyType(
    {
        **{
            name: make_param(None, number(), "passed to setPhysicsEngineParameter (None: PyBullet's own)")
            for name in ENGINE_PARAMS
        },
        **{name: make_param(None, number(), "passed to changeDynamics (None: PyBullet's own)") for name in BODY_PARAMS},
        **{name: make_param(False, flag(), "the adapter's own knob (ADAPTER_PARAMS)") for name in ADAPTER_PARAMS},
    }
)
"""The settings schema: PyBullet's knobs default to None (PyBullet's own value,
see :data:`PYBULLET_DEFAULTS`), the adapter's own to False."""

MAX_COMBINED_FRICTION = 10.0
"""Bullet clamps the combined friction coefficient to this value."""
_QUIET_IMPULSE = 1e-9
"""A step's normal impulse below this fraction of the total counts as zero;
a closing speed below this fraction of the approach speed counts as none."""
_FAR = 1.0e3
"""Distance, m, to which bodies are moved to flush old contact manifolds."""
_GAP_TOLERANCE = 1e-12
"""Gaps and overlaps smaller than this, m, are rounding of the scene's pose."""
_SEARCH_DISTANCE = 1.0
"""Largest initial gap, m, at which the adapter looks for the contact."""
_LOOKUP_SIZE = 64
"""Scenes and settings whose checked, derived values are kept per adapter."""
_JOINTS = (0, 1, 2)
"""Joint indices of a free body: prismatic x, prismatic z, revolute about -y."""
_REST: tuple[float, float, float, float, float, float] = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
"""State of the ground."""
_REST_JOINTS = ((0.0, 0.0, (0.0,) * 6, 0.0),) * 3
"""The ground's joint records, shaped like ``getJointStates``: (position, velocity, reaction, torque)."""


@dataclass(slots=True)
class _World:
    """One PyBullet world built for a scene family (shapes, masses, inertias, params)."""

    client: int
    body_ids: tuple[int, ...]
    """PyBullet body id per scene body."""
    free: tuple[bool, ...]
    """True for a movable scene body."""
    applied: dict[str, Any] = field(default_factory=dict)
    """Last values sent to the engine (time step, gravity, material), to skip repeats."""
    states: list[tuple[float, float, float, float, float, float]] = field(default_factory=list)
    """(x, y, angle, u, v, omega) per scene body as posed by the last reset, scene frame."""
    closest: Any = None
    """Closest points found while advancing to contact (None: not yet known)."""


@dataclass(frozen=True, slots=True)
class _SceneData:
    """What the replay needs of a scene beyond the harness's checks."""

    pair: tuple[int, int]
    """Scene indices (body 1, body 2) of the contact."""
    states: tuple[tuple[float, float, float, float, float, float], ...]
    """(x, y, angle, u, v, omega) per scene body, scene frame."""
    extents: tuple[float, float]
    """Largest distance of each contact body's surface from its cg, m."""


@dataclass(frozen=True, slots=True)
class _Prepared:
    """Checked settings and what follows from them alone."""

    key: tuple[tuple[str, Any], ...]
    """The parameters given, sorted: part of the world cache key."""
    step_key: tuple[float, int]
    """(time step s, solver iterations)."""
    threshold: float
    """restitutionVelocityThreshold in effect, m/s."""
    vmax: float
    """maxJointVelocity in effect, m/s or rad/s."""
    breaking: float
    """contactBreakingThreshold in effect, m."""
    substeps: int
    advance: bool
    slop_note: str | None
    """The contactSlop note, given when the scene's e > 0."""
    fixed_notes: tuple[str, ...]
    """Notes that hold for every replay with these settings (damping, sub-steps)."""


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
        raise EngineError(
            f"PyBullet kept mass {info[0]!r} and inertia {info[2]!r} instead of {mass!r} and {inertia!r}",
            category="unsupported",
        )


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


SPARE_CONNECTIONS = 2
"""Connections kept, their world emptied, for the next worlds built in this process."""
_spare: list[int] = []


def connect() -> int:
    """A DIRECT connection holding an empty world with a new connection's parameters: a spare
    one (see :func:`disconnect`), else a new connection, which costs some 18 ms (it allocates
    and writes about 28 MB)."""
    for client in _take_spares():
        return client
    client = pybullet.connect(pybullet.DIRECT)
    if client < 0:
        raise EngineError("PyBullet could not open a DIRECT connection", category="crashed")
    return client


def disconnect(client: int) -> None:
    """Be done with a connection's world: the connection is kept as a spare (up to
    :data:`SPARE_CONNECTIONS`) with its world emptied by ``resetSimulation``, which makes a new
    world with the solver's defaults, and the two parameters that belong to the connection
    rather than to the world (the time step and the sub-steps) set back to a new connection's."""
    if not pybullet.isConnected(client):
        return
    if len(_spare) >= SPARE_CONNECTIONS:
        pybullet.disconnect(client)
        return
    pybullet.resetSimulation(physicsClientId=client)
    pybullet.setPhysicsEngineParameter(
        fixedTimeStep=PYBULLET_DEFAULTS["fixedTimeStep"], numSubSteps=0, physicsClientId=client
    )
    _spare.append(client)


def close_spares() -> None:
    """Disconnect the spare connections."""
    for client in _take_spares():
        pybullet.disconnect(client)


def _take_spares() -> Iterator[int]:
    """The spare connections still connected, each taken off the list as it is yielded (one
    ``pop``, so that two threads never take the same one)."""
    while True:
        try:
            client = _spare.pop()
        except IndexError:
            return
        if pybullet.isConnected(client):
            yield client


State = tuple[float, float, float, float, float, float]
"""(x, y, angle, u, v, omega) of one body, scene frame."""
Closest = tuple[float, tuple[float, float], tuple[float, float]]
"""(gap m, unit normal into body 1, point on body 1), scene frame."""


class PybulletEngine(EngineBase[_World]):
    """Replays a Scene in PyBullet (DIRECT mode, no display).

    Worlds are built once per scene family (shapes, masses, inertias and
    engine parameters) and reused: a replay only resets poses, velocities,
    material and time step, after flushing old contact manifolds.
    """

    name = "pybullet"
    SPATIAL = "impactbench.engines.pybullet3d_engine:Pybullet3DEngine"
    """The 3-D replay (:mod:`impactbench.engine3d`)."""
    PARAMS = SCHEMA
    LIMITS = Limits(min_size=1e-4, max_size=1e4, min_mass=1e-12, max_mass=1e9, max_speed=1e4)
    """Measured with the accurate preset (docs/engines/pybullet.md): a sliding sphere
    within 1.5e-16 of newton-lcp from radius 1e-5 m to 1e5 m, 1e-12 to 1e9 kg and
    1e-6 to 1e4 m/s; off by 0.08 C0 at radius 1e-6 m or 1e5 m/s, by 0.5 at 1e12 kg;
    a rod 2e-5 m thick off by 0.65, one 2e-4 m thick within 6e-16."""
    ACCURACY = MappingProxyType(
        {
            "accurate": {"sliding": 1e-15, "sticking": 1e-15},  # measured 4.4e-16, 6.7e-16
            "default": {"sliding": 0.2, "sticking": 0.2},  # measured 0.10, 0.13
        }
    )
    CACHE_SIZE = 4

    def __init__(self) -> None:
        super().__init__()
        self._prepared: OrderedDict[int, tuple[Settings, _Prepared]] = OrderedDict()
        self._last_scene: tuple[Scene, _SceneData] | None = None
        self._version = f"{importlib.metadata.version('pybullet')} (api {pybullet.getAPIVersion()})"

    @classmethod
    def close(cls) -> None:
        """Disconnect every cached PyBullet world and the spare connections."""
        cls.clear_cache()
        close_spares()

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

    def sweep(self) -> tuple[Settings, ...]:
        """The settings ladder: PyBullet's defaults over the time steps of
        :data:`~impactbench.engine_api.SWEEP_DTS` down to 1e-4 s; at 1/240 s 10
        and 200 iterations, contact ERP 0 and 0.2, contact slop 0 and 1 mm,
        restitution threshold 0 and 1 m/s; and the ``accurate`` recipe over
        every time step (17 settings). The defaults at 1e-5 s were the costliest
        rung (8 % of the full suite's CPU) and on no Pareto front
        (``benchmarks/bench_runner.py --project``)."""
        presets = self.presets()
        base, accurate = presets["default"], presets["accurate"]
        return (
            *(sweep_rung(base, dt=dt) for dt in SWEEP_DTS if dt >= 1e-4),
            *(sweep_rung(base, iterations=n) for n in (10, 200)),
            *(sweep_rung(base, contactERP=erp) for erp in (0.0, 0.2)),
            *(sweep_rung(base, contactSlop=slop) for slop in (0.0, 1e-3)),
            *(sweep_rung(base, restitutionVelocityThreshold=v) for v in (0.0, 1.0)),
            *(sweep_rung(accurate, dt=dt) for dt in SWEEP_DTS),
        )

    def check_scene(self, scene: Scene) -> None:
        if scene.mu > MAX_COMBINED_FRICTION:
            raise ValueError(
                f"scene.mu must be in [0, {MAX_COMBINED_FRICTION:g}] (Bullet clamps friction at 10), got {scene.mu!r}"
            )

    def family(self, scene: Scene, settings: Settings, params: Mapping[str, Any]) -> Hashable:
        """Shapes, masses, inertias and the parameters: time step, gravity and
        material are set per replay."""
        return (family_of_bodies(scene), self._prepare(settings, params).key)

    def build(self, scene: Scene, settings: Settings, params: Mapping[str, Any]) -> _World:
        """A DIRECT connection holding the scene's bodies, with the parameters applied."""
        client = connect()
        try:
            engine_kw = {k: params[k] for k in ENGINE_PARAMS if params[k] is not None}
            if engine_kw:
                pybullet.setPhysicsEngineParameter(physicsClientId=client, **engine_kw)
            as_sphere = bool(params["diskAsSphere"])
            ids = tuple(_build_body(client, body, as_sphere) for body in scene.bodies)
            free = tuple(not isinstance(b.shape, Ground) for b in scene.bodies)
            body_kw = {k: float(params[k]) for k in BODY_PARAMS if k != "jointDamping" and params[k] is not None}
            for body_id, is_free in zip(ids, free):
                if not is_free:
                    continue
                if body_kw:
                    pybullet.changeDynamics(body_id, -1, physicsClientId=client, **body_kw)
                if params["jointDamping"] is not None:
                    for j in range(3):
                        pybullet.changeDynamics(
                            body_id, j, jointDamping=float(params["jointDamping"]), physicsClientId=client
                        )
        except BaseException:
            disconnect(client)
            raise
        return _World(client=client, body_ids=ids, free=free)

    def bare_loop(self, world: _World, settings: Settings, steps: int) -> float:
        """``steps`` bare ``stepSimulation`` calls, s."""
        step, cid = pybullet.stepSimulation, world.client
        t0 = time.perf_counter()
        for _ in range(steps):
            step(physicsClientId=cid)
        return time.perf_counter() - t0

    @staticmethod
    def release(world: _World) -> None:
        disconnect(world.client)

    def reset(self, world: _World, scene: Scene, settings: Settings, params: Mapping[str, Any]) -> None:
        """Time step, gravity and material (when changed), old contact manifolds
        flushed, then the scene's poses and velocities (advanced to contact if asked)."""
        prep = self._prepare(settings, params)
        known = self._scene_data(scene)
        i1, i2 = known.pair
        cid = world.client
        applied = world.applied
        if applied.get("step") != prep.step_key:
            pybullet.setPhysicsEngineParameter(
                fixedTimeStep=settings.dt, numSolverIterations=settings.iterations, physicsClientId=cid
            )
            applied["step"] = prep.step_key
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
        states = list(known.states)
        self._set_states(world, states)
        world.closest = None
        if prep.advance:
            states, world.closest = self._advance(world, scene, states, i1, i2)
        world.states = states

    def _scene_data(self, scene: Scene) -> _SceneData:
        """The contact pair, initial states and sizes of the scene (remembered for the last Scene object)."""
        last = self._last_scene
        if last is not None and last[0] is scene:
            return last[1]
        pair = contact_pair(scene)
        data = _SceneData(
            pair=pair,
            states=tuple(
                (b.position[0], b.position[1], b.angle, b.velocity[0], b.velocity[1], b.omega) for b in scene.bodies
            ),
            extents=(bounding_radius(scene.bodies[pair[0]]), bounding_radius(scene.bodies[pair[1]])),
        )
        self._last_scene = (scene, data)
        return data

    def _prepare(self, settings: Settings, params: Mapping[str, Any]) -> _Prepared:
        """What follows from the settings alone (remembered per Settings object)."""
        entry = self._prepared.get(id(settings))
        if entry is not None and entry[0] is settings:
            return entry[1]
        dt = settings.dt
        given = {k: v for k, v in params.items() if v is not None and (k not in ADAPTER_PARAMS or v)}
        slop = float(params["contactSlop"] if params["contactSlop"] is not None else PYBULLET_DEFAULTS["contactSlop"])
        substeps = int(params["numSubSteps"] or 0)
        fixed: list[str] = []
        for key in ("linearDamping", "angularDamping"):
            value = float(params[key] if params[key] is not None else PYBULLET_DEFAULTS[key])
            if value > 0:
                fixed.append(f"{key} {value:g} slows the free bodies every step")
        if substeps > 1:
            fixed.append(
                f"numSubSteps {substeps}: contact forces are those of the last sub-step only; impulses not reported"
            )

        def own(key: str) -> float:
            return float(params[key] if params[key] is not None else PYBULLET_DEFAULTS[key])

        prepared = _Prepared(
            key=tuple(sorted(given.items())),
            step_key=(dt, settings.iterations),
            threshold=own("restitutionVelocityThreshold"),
            vmax=own("maxJointVelocity"),
            breaking=own("contactBreakingThreshold"),
            substeps=substeps,
            advance=bool(params["advanceToContact"]),
            slop_note=f"contactSlop {slop:g} m: slop/dt = {slop / dt:.3g} m/s" if slop > 0 else None,
            fixed_notes=tuple(fixed),
        )
        self._prepared[id(settings)] = (settings, prepared)
        while len(self._prepared) > _LOOKUP_SIZE:
            self._prepared.popitem(last=False)
        return prepared

    @staticmethod
    def _set_states(world: _World, states: list[State]) -> None:
        for index, body_id in enumerate(world.body_ids):
            if world.free[index]:
                x, y, a, u, v, w = states[index]
                pybullet.resetJointStatesMultiDof(
                    body_id,
                    _JOINTS,
                    targetValues=[[x], [y], [a]],
                    targetVelocities=[[u], [v], [w]],
                    physicsClientId=world.client,
                )

    @staticmethod
    def _closest(world: _World, i1: int, i2: int) -> Closest:
        """(gap m, normal into body 1, point on body 1), scene frame, of the closest points."""
        pts = pybullet.getClosestPoints(
            world.body_ids[i1], world.body_ids[i2], _SEARCH_DISTANCE, physicsClientId=world.client
        )
        if not pts:
            raise EngineError(
                f"no contact: the bodies are more than {_SEARCH_DISTANCE:g} m apart", category="no-contact"
            )
        first = min(pts, key=lambda p: p[8])
        nx, nz = first[7][0], first[7][2]  # contactNormalOnB, from body 2 towards body 1
        norm = math.hypot(nx, nz)
        if not norm > 0.5:
            raise EngineError(f"contact normal {first[7]!r} leaves the x-z plane", category="unsupported")
        return float(first[8]), (nx / norm, nz / norm), (first[5][0], first[5][2])

    def _advance(
        self, world: _World, scene: Scene, states: list[State], i1: int, i2: int
    ) -> tuple[list[State], Closest | None]:
        """Exact free flight (constant velocity, gravity along -y) until the gap
        closes; also the closest points of the final pose when already known."""
        g = scene.gravity
        base = list(states)
        t = 0.0
        for _ in range(50):
            found = self._closest(world, i1, i2)
            gap, n, p = found
            if gap <= _GAP_TOLERANCE:
                return states, found
            v1 = _point_velocity(states[i1], p)
            v2 = _point_velocity(states[i2], p)
            closing = -((v1[0] - v2[0]) * n[0] + (v1[1] - v2[1]) * n[1])
            if not closing > 0:
                return states, found
            t += gap / closing
            states = [
                (x + u * t, y + v * t - 0.5 * g * t * t, a + w * t, u, v - g * t, w) if world.free[k] else base[k]
                for k, (x, y, a, u, v, w) in enumerate(base)
            ]
            self._set_states(world, states)
        return states, None

    def _read(self, world: _World, index: int) -> State:
        if not world.free[index]:
            return (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
        (x, u, *_), (y, v, *_), (a, w, *_) = pybullet.getJointStates(
            world.body_ids[index], _JOINTS, physicsClientId=world.client
        )
        return (x, y, a, u, v, w)

    def run(self, world: _World, scene: Scene, settings: Settings, params: Mapping[str, Any]) -> Trace:
        """Step until separation. Per step: the three engine calls (step, the
        pair's contact points, joint states), then sums and checks on floats
        unpacked from the returned tuples; the slip only on steps with impulse,
        the closing speed only once the impulse has stopped. Nothing is kept
        but the sums, the slip and the impulse path; notes name the step they occur in."""
        prep = self._prepare(settings, params)
        known = self._scene_data(scene)
        cid = world.client
        i1, i2 = known.pair
        id1, id2 = world.body_ids[i1], world.body_ids[i2]
        free2 = world.free[i2]
        dt = settings.dt
        vmax, substeps = prep.vmax, prep.substeps
        ext1, ext2 = known.extents
        states = world.states
        closest = world.closest if world.closest is not None else self._closest(world, i1, i2)
        gap0, (nx, ny), point = closest
        tx, ty = ny, -nx
        # The poses and velocities just set read back exactly (double precision).
        s1 = states[i1]
        s2 = states[i2] if free2 else _REST
        # Lever arms of the first contact point from each cg, held through the
        # impact (the rigid model's contact frame): slip and closing speed use them.
        a1x, a1y = point[0] - s1[0], point[1] - s1[1]
        a2x, a2y = point[0] - s2[0], point[1] - s2[1]

        def relative(u1: float, v1: float, w1: float, u2: float, v2: float, w2: float) -> tuple[float, float]:
            rx = (u1 - w1 * a1y) - (u2 - w2 * a2y)
            ry = (v1 + w1 * a1x) - (v2 + w2 * a2x)
            return rx * tx + ry * ty, -(rx * nx + ry * ny)  # slip S, closing speed C

        S0, C0 = relative(s1[3], s1[4], s1[5], s2[3], s2[4], s2[5])
        notes = _setup_notes(scene, settings, prep, closest, (s1, s2), C0)

        # ---- the stepping loop: one pass, nothing kept but sums, the slip and the path
        I_N = 0.0
        I_T = 0.0  # impulse on body 1 along the tangent
        max_pen = max(0.0, -gap0)
        touched = False
        quiet = contact_steps = 0
        steps = 0
        max_steps = settings.max_steps
        quiet_closing = _QUIET_IMPULSE * max(abs(C0), abs(S0), 1e-12)
        reach = 0.25 * ext1
        # Tunnelling: body 1 moved through body 2 along the first normal.
        through = -(gap0 + ext1 + ext2)
        passed: str | None = None
        clamp = vmax * (1 - 1e-9)
        x10, y10, x20, y20 = s1[0], s1[1], s2[0], s2[1]
        px, py = point
        slip = [S0]
        keep_slip = slip.append
        path: list[tuple[float, float]] = []
        keep_path = path.append
        step = pybullet.stepSimulation
        contact_points = pybullet.getContactPoints
        joint_states = pybullet.getJointStates
        hypot = math.hypot
        joints = _JOINTS
        j2 = _REST_JOINTS
        separated = False
        start = time.perf_counter()
        while steps < max_steps:
            step(physicsClientId=cid)
            steps += 1
            pts = contact_points(id1, id2, physicsClientId=cid)
            (x1, u1, _, _), (y1, v1, _, _), (r1, w1, _, _) = joint_states(id1, joints, physicsClientId=cid)
            if free2:
                j2 = joint_states(id2, joints, physicsClientId=cid)
            (x2, u2, _, _), (y2, v2, _, _), (r2, w2, _, _) = j2
            step_N = 0.0
            for cp in pts:
                # contactNormalOnB points from body 2 into body 1 (A); forces act on A.
                n_w, d1, d2, fn, f1, f2 = cp[7], cp[11], cp[13], cp[9], cp[10], cp[12]
                fx = fn * n_w[0] + f1 * d1[0] + f2 * d2[0]
                fz = fn * n_w[2] + f1 * d1[2] + f2 * d2[2]
                step_N += (fx * nx + fz * ny) * dt
                I_T += (fx * tx + fz * ty) * dt
                if -cp[8] > max_pen:
                    max_pen = -cp[8]
                if fn > 0.0 and hypot(cp[5][0] - px, cp[5][2] - py) > reach:
                    notes.append(
                        f"a second contact at ({cp[5][0]:.3g}, {cp[5][2]:.3g}) took impulse after {steps} steps: "
                        "the replay includes a second impact"
                    )
            if not (  # also catches NaN
                -clamp < u1 < clamp
                and -clamp < v1 < clamp
                and -clamp < w1 < clamp
                and -clamp < u2 < clamp
                and -clamp < v2 < clamp
                and -clamp < w2 < clamp
            ):
                if not all(map(math.isfinite, (x1, y1, r1, u1, v1, w1, x2, y2, r2, u2, v2, w2))):
                    break  # the harness reports the non-finite state
                notes.append(f"a joint velocity reached maxJointVelocity {vmax:g} and was clamped")
            moved = ((x1 - x10) - (x2 - x20)) * nx + ((y1 - y10) - (y2 - y20)) * ny
            if moved < through:
                passed = (
                    f"body {i1} passed through body {i2} after {steps} steps "
                    f"(moved {-moved:.3g} m along the normal without a stopping contact)"
                )
                break
            I_N += step_N
            if abs(step_N) > _QUIET_IMPULSE * abs(I_N):
                keep_slip(relative(u1, v1, w1, u2, v2, w2)[0])
                keep_path((-I_T, I_N))
                contact_steps += 1
                touched = True
                quiet = 0
            elif not touched and substeps > 1:
                if relative(u1, v1, w1, u2, v2, w2)[1] <= quiet_closing:
                    touched = True  # the impact happened in an earlier sub-step
                    contact_steps += 1
            elif touched:
                quiet += 1
                if quiet >= SEPARATED_STEPS and relative(u1, v1, w1, u2, v2, w2)[1] <= quiet_closing:
                    separated = True
                    break
        wall = time.perf_counter() - start
        c_end = relative(u1, v1, w1, u2, v2, w2)[1]
        if separated and abs(c_end + scene.e * C0) > 1e-4 * max(abs(C0), abs(S0)):
            cause = f" ({prep.slop_note})" if prep.slop_note is not None and scene.e > 0 else ""
            notes.append(
                f"the contact separates at {-c_end:.4g} m/s where Newton's e*C0 is {scene.e * C0:.4g} m/s{cause}"
            )
        if path:  # the totals include the steps of rounding-level impulse after the last row
            path[-1] = (-I_T, I_N)
        final = {i1: BodyState(u=u1, v=v1, omega=w1), i2: BodyState(u=u2, v=v2, omega=w2)}
        return Trace(
            bodies=(final[0], final[1]),
            slip=np.array(slip, dtype=np.float64),
            impulse_path=np.array(path, dtype=np.float64).reshape(-1, 2) if substeps <= 1 else None,
            max_penetration=max_pen,
            steps=steps,
            wall_s=wall,
            contact_steps=contact_steps,
            separated=separated,
            passed_through=passed,
            notes=notes,
        )


def _setup_notes(
    scene: Scene, settings: Settings, prep: _Prepared, closest: Closest, states: tuple[State, State], C0: float
) -> list[str]:
    """PyBullet's distortions known before the first step: the disks' normal,
    the gap the contact is made at, the restitution threshold, slop, damping."""
    notes: list[str] = []
    gap0, (nx, ny), _ = closest
    s1, s2 = states
    i1, i2 = contact_pair(scene)
    if isinstance(scene.bodies[i1].shape, Disk) and isinstance(scene.bodies[i2].shape, Disk):
        cx, cy = s1[0] - s2[0], s1[1] - s2[1]
        tilt = abs(math.atan2(cx * ny - cy * nx, cx * nx + cy * ny))
        if tilt > 1e-9:
            notes.append(
                f"contact normal {tilt:.2g} rad off the line of centres (GJK/EPA on two cylinders; diskAsSphere avoids it)"
            )
    if gap0 > _GAP_TOLERANCE:
        # Bullet makes the contact once the gap is below contactBreakingThreshold,
        # so that (or the starting gap, if smaller) bounds the gap it is seen at.
        seen = min(gap0, prep.breaking)
        notes.append(
            f"first contact at a gap of {seen:.3g} m (bodies start {gap0:.3g} m apart, contacts are made "
            f"within contactBreakingThreshold {prep.breaking:g} m): the bounce loses up to gap/dt = "
            f"{seen / settings.dt:.3g} m/s"
        )
    elif gap0 < -_GAP_TOLERANCE:
        notes.append(f"bodies start overlapping by {-gap0:.3g} m: the solver pushes them apart")
    if 0.0 < C0 < prep.threshold and scene.e > 0:
        notes.append(
            f"approach speed {C0:.3g} m/s below restitutionVelocityThreshold {prep.threshold:g}: e forced to 0"
        )
    notes.extend(prep.fixed_notes)
    return notes


def _point_velocity(state: State, point: tuple[float, float]) -> tuple[float, float]:
    """Velocity (scene x, y), m/s, of the body's material point at ``point`` (scene frame)."""
    x, y, _, u, v, w = state
    return (u - w * (point[1] - y), v + w * (point[0] - x))
