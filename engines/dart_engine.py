"""Replay a Scene in DART (dartpy): each free body on a PlanarJoint in the world's x-y plane.

DART's contact model, read from its ``ContactConstraint.cpp`` and
``BoxedLcpConstraintSolver.cpp`` and measured with this adapter:

- all contacts of a step form one boxed LCP, solved by Dantzig's pivoting
  method (projected Gauss-Seidel as the fallback); friction is a box of two
  tangent directions, ``|f_t| <= mu f_n`` each; in a planar scene one of them
  lies in the plane (the other pushes against the joint);
- restitution is Newton's, from the relative normal velocity at the start of
  the step, but only when ``e |v_n|`` exceeds 0.1 m/s
  (``DART_BOUNCING_VELOCITY_THRESHOLD``, a compile-time constant) and never
  above 100 m/s (``DART_MAX_BOUNCING_VELOCITY``);
- a pair's restitution is the *product* of the two shapes' coefficients, its
  friction the *smaller* of the two (``std::min``);
- overlap is pushed out by a velocity bias ``ERP depth / dt`` (ERP 0.01) capped
  at 1e-3 m/s that adds real separation velocity unless split impulses are
  on; every LCP row is softened by a constraint force mixing of 1e-5 of its
  diagonal (about 1e-5 of the normal velocity is lost);
- the default collision detector is FCL, which has no capsule (it puts a
  0.1 m sphere in its place): a rod is composed of two spheres and a box.

A disk is a sphere in DART (its in-plane contact is the cylinder's; inertia
comes from the scene). The thresholds cannot be changed, so the adapter can
scale time as the Box2D adapter does: ``time_scale = K`` runs DART with
velocities K times the scene's and time steps K times shorter, which lowers
the bounce threshold to 0.1/K m/s and the bounce cap to 100/K m/s.

Settings ``params`` (see :data:`PARAMS`): ``collision_detector`` (``fcl``,
``dart``, ``bullet``, ``ode``), ``lcp_solver`` (``dantzig`` or ``pgs``, whose
iteration count is ``Settings.iterations``), ``split_impulse``, ``time_scale``,
``depth`` (extent along z of boxes, m) and the procedure's ``lead_in``,
``lead_in_depth``, ``separation_steps``, ``slip_tolerance``.
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any

import dartpy
import numpy as np

from impactbench.engine_api import SWEEP_DTS, Replay, Settings, sweep_rung
from impactbench.scene import Box, Disk, Ground, Rod, Scene, bounding_radius, contact, radius_of_gyration

from ._replay_procedure import COMMON_PARAMS, ContactPoint, State, check_params, index1, replay_on

__all__ = ["BOUNCE_THRESHOLD", "PARAMS", "DartEngine", "Material", "material"]

PARAMS: Mapping[str, Any] = MappingProxyType(
    {
        "collision_detector": "fcl",
        "lcp_solver": "dantzig",
        "split_impulse": False,
        "time_scale": 1.0,
        "depth": 0.1,
        **COMMON_PARAMS,
    }
)
"""Accepted ``Settings.params`` keys and their values when not given (DART's own)."""

BOUNCE_THRESHOLD = 0.1
"""``DART_BOUNCING_VELOCITY_THRESHOLD``, m/s in engine units: no bounce unless e |v_n| exceeds it."""
MAX_BOUNCE = 100.0
"""``DART_MAX_BOUNCING_VELOCITY``, m/s in engine units."""
_VERSION = f"DART {dartpy.__version__} (dartpy)"
_DETECTORS = {
    "fcl": dartpy.collision.FCLCollisionDetector,
    "dart": dartpy.collision.DARTCollisionDetector,
    "bullet": dartpy.collision.BulletCollisionDetector,
    "ode": dartpy.collision.OdeCollisionDetector,
}
_GROUND_DEPTH = 1.0
"""Depth of the static box that stands for the half-space y <= 0, m."""


@dataclass(frozen=True, slots=True)
class Material:
    """Shape coefficients of scene body 0 and body 1 (the ground included)."""

    restitution: tuple[float, float]
    friction: tuple[float, float]


def material(scene: Scene) -> Material:
    """DART multiplies restitutions and takes the smaller friction: the first
    free body carries e, the other body 1 (e x 1 = e); both carry mu (min(mu, mu) = mu)."""
    first = 0 if not isinstance(scene.bodies[0].shape, Ground) else 1
    e = [1.0, 1.0]
    e[first] = float(scene.e)
    mu = float(scene.mu)
    return Material(restitution=(e[0], e[1]), friction=(mu, mu))


def _positive(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value) and value > 0


_RULES = {
    "collision_detector": (lambda v: v in _DETECTORS, f"one of {', '.join(_DETECTORS)}"),
    "lcp_solver": (lambda v: v in ("dantzig", "pgs"), "'dantzig' or 'pgs'"),
    "split_impulse": (lambda v: isinstance(v, bool), "true or false"),
    "time_scale": (_positive, "a finite number > 0"),
    "depth": (_positive, "a finite number > 0"),
}


def _family(scene: Scene, settings: Settings, params: Mapping[str, Any]) -> tuple[Any, ...]:
    """What a world depends on besides poses and velocities: replays with equal keys share one."""
    bodies = tuple(
        (b.shape, None if isinstance(b.shape, Ground) else (b.mass, radius_of_gyration(b))) for b in scene.bodies
    )
    span = max(abs(c) for b in scene.bodies for c in b.position) + sum(bounding_radius(b) for b in scene.bodies)
    knobs = tuple(params[k] for k in ("collision_detector", "lcp_solver", "split_impulse", "time_scale", "depth"))
    return (
        bodies,
        material(scene),
        float(scene.gravity),
        settings.dt,
        settings.iterations,
        knobs,
        max(100.0, 100.0 * span),
    )


class _World:
    """A DART world holding the scene's bodies, reused for every replay of its
    family: DART keeps no contact state between steps (no warm start), so
    setting poses, velocities and the clock makes it answer as a fresh one."""

    def __init__(
        self, scene: Scene, settings: Settings, params: Mapping[str, Any], mat: Material | None = None
    ) -> None:
        mat = mat or material(scene)
        self.k = float(params["time_scale"])
        world = dartpy.simulation.World()
        world.setTimeStep(settings.dt / self.k)
        world.setGravity([0.0, -float(scene.gravity) * self.k * self.k, 0.0])
        solver = world.getConstraintSolver()
        solver.setCollisionDetector(_DETECTORS[params["collision_detector"]]())
        solver.setSplitImpulseEnabled(bool(params["split_impulse"]))
        if params["lcp_solver"] == "pgs":
            option = dartpy.constraint.PgsBoxedLcpSolverOption(settings.iterations, 0.0, 0.0)
            solver.setBoxedLcpSolver(dartpy.constraint.PgsBoxedLcpSolver(option))
        span = max(abs(c) for b in scene.bodies for c in b.position) + sum(bounding_radius(b) for b in scene.bodies)
        self.joints: list[Any] = []
        for i, sb in enumerate(scene.bodies):
            skeleton = dartpy.dynamics.Skeleton(f"body{i}")
            if isinstance(sb.shape, Ground):
                joint, node = skeleton.createWeldJointAndBodyNodePair()
                W = max(100.0, 100.0 * span)
                _add_shape(
                    node, dartpy.dynamics.BoxShape([2 * W, _GROUND_DEPTH, 2 * W]), (0.0, -_GROUND_DEPTH / 2), mat, i
                )
            else:
                joint, node = skeleton.createPlanarJointAndBodyNodePair()
                joint.setXYPlane()
                k = radius_of_gyration(sb)
                moment = sb.mass * k * k
                node.setInertia(dartpy.dynamics.Inertia(sb.mass, [0.0, 0.0, 0.0], np.diag([moment] * 3)))
                for shape, offset in _shapes(sb.shape, float(params["depth"])):
                    _add_shape(node, shape, offset, mat, i)
                self.joints.append(joint)
            world.addSkeleton(skeleton)
        self.world = world
        self.key: tuple[Any, ...] = ()
        self.body1 = free_index(scene)

    def place(self, states: list[State]) -> None:
        for joint, (x, y, a, u, v, w) in zip(self.joints, states):
            joint.setPositions([x, y, a])
            joint.setVelocities([u, v, w])
        self.world.setTime(0.0)

    def step(self) -> None:
        self.world.step()

    def states(self) -> list[State]:
        out: list[State] = []
        for joint in self.joints:
            x, y, a = joint.getPositions()
            u, v, w = joint.getVelocities()
            out.append((float(x), float(y), float(a), float(u), float(v), float(w)))
        return out

    def contact(self) -> ContactPoint | None:
        result = self.world.getLastCollisionResult()
        n = result.getNumContacts()
        if n == 0:
            return None
        deepest = max((result.getContact(i) for i in range(n)), key=lambda c: c.penetrationDepth)
        px, py, _ = deepest.point
        nx, ny, _ = deepest.normal
        x1, y1 = self.joints[self.body1].getPositions()[:2]
        if nx * (x1 - px) + ny * (y1 - py) < 0.0:  # orient the normal into body 1
            nx, ny = -nx, -ny
        return ContactPoint(float(px), float(py), float(nx), float(ny), float(deepest.penetrationDepth))


def free_index(scene: Scene) -> int:
    """Position of the contact's body 1 among the scene's free bodies."""
    free = [i for i, b in enumerate(scene.bodies) if not isinstance(b.shape, Ground)]
    return free.index(index1(scene))


def _add_shape(node: Any, shape: Any, offset: tuple[float, float], mat: Material, i: int) -> None:
    shape_node = node.createShapeNode(shape)
    if offset != (0.0, 0.0):
        tf = dartpy.math.Isometry3()
        tf.set_translation([offset[0], offset[1], 0.0])
        shape_node.setRelativeTransform(tf)
    shape_node.createCollisionAspect()
    dynamics = shape_node.createDynamicsAspect()
    dynamics.setRestitutionCoeff(mat.restitution[i])
    dynamics.setFrictionCoeff(mat.friction[i])


def _shapes(shape: Any, depth: float) -> list[tuple[Any, tuple[float, float]]]:
    """DART shapes and their in-plane offsets (body frame, m) for a scene shape."""
    if isinstance(shape, Disk):
        return [(dartpy.dynamics.SphereShape(shape.radius), (0.0, 0.0))]
    if isinstance(shape, Box):
        return [(dartpy.dynamics.BoxShape([shape.width, shape.height, depth]), (0.0, 0.0))]
    if isinstance(shape, Rod):
        # A capsule: a sphere at each end and the box between them (its corners
        # in the plane lie on the end spheres; FCL has no capsule shape).
        half, r = shape.length / 2.0, shape.thickness / 2.0
        return [
            (dartpy.dynamics.SphereShape(r), (-half, 0.0)),
            (dartpy.dynamics.SphereShape(r), (half, 0.0)),
            (dartpy.dynamics.BoxShape([shape.length, shape.thickness, shape.thickness]), (0.0, 0.0)),
        ]
    raise ValueError(f"scene body shape must be disk, rod, box or ground, got {shape!r}")


def _approach(scene: Scene) -> float | None:
    """Approach speed C0 of a touching scene (eq. 10), m/s; None when it does not start touching."""
    try:
        where = contact(scene)
    except ValueError:
        return None
    b1, b2 = where.body1, where.body2
    return b2.v - b2.omega * b2.x - b1.v + b1.omega * b1.x


class DartEngine:
    """DART adapter (see the module docstring for the contact model)."""

    name = "dart"

    def __init__(self) -> None:
        self._worlds: dict[tuple[Any, ...], _World] = {}

    @property
    def version(self) -> str:
        return _VERSION

    def presets(self) -> Mapping[str, Settings]:
        """``default``: DART's own world (1 ms steps, FCL, Dantzig, no split
        impulse) with the bodies started touching; ``accurate``: 1e-4 s steps,
        split impulses, time scaled by 20 (bounce threshold 5 mm/s, cap 5 m/s),
        first overlap seen at the scene pose, slip below 1e-4 of the approach
        speed counted as zero (the constraint force mixing leaves up to 3e-5 m/s)."""
        return MappingProxyType(
            {
                "default": Settings(dt=1e-3, iterations=10, max_steps=5000, params=dict(PARAMS), preset="default"),
                "accurate": Settings(
                    dt=1e-4,
                    iterations=100,
                    max_steps=20000,
                    params={
                        **PARAMS,
                        "split_impulse": True,
                        "time_scale": 20.0,
                        "lead_in": "exact",
                        "slip_tolerance": 1e-4,
                    },
                    preset="accurate",
                ),
            }
        )

    def sweep(self) -> tuple[Settings, ...]:
        """Time step x LCP solver (Dantzig, PGS with 10 or 100 iterations) x split impulse."""
        base = self.presets()["default"]
        rungs = []
        for dt in SWEEP_DTS:
            for solver, iterations in (("dantzig", 10), ("pgs", 10), ("pgs", 100)):
                rungs.append(sweep_rung(base, dt=dt, iterations=iterations, lcp_solver=solver, lead_in="exact"))
            rungs.append(sweep_rung(base, dt=dt, split_impulse=True, time_scale=20.0, lead_in="exact"))
        return tuple(rungs)

    def replay(self, scene: Scene, settings: Settings | None = None) -> Replay:
        """Play the scene's impact; velocities world frame, impulses in the contact frame."""
        if settings is None:
            settings = self.presets()["default"]
        params = check_params("dart", settings.params, PARAMS, _RULES)
        notes = _threshold_notes(scene, float(params["time_scale"]))
        t0 = time.perf_counter()
        key = _family(scene, settings, params)
        world = self._worlds.pop(key, None)
        if world is None:
            world = _World(scene, settings, params)
            world.key = key
        build_s = time.perf_counter() - t0
        replay = replay_on(
            self.name, self.version, lambda: world, scene, settings, params, notes, build_s=build_s, time_scale=world.k
        )
        self._worlds[key] = world
        while len(self._worlds) > 8:
            del self._worlds[next(iter(self._worlds))]
        return replay


def _threshold_notes(scene: Scene, k: float) -> list[str]:
    c0 = _approach(scene)
    if c0 is None or scene.e == 0:
        return []
    bounce = scene.e * c0 * k
    if bounce <= BOUNCE_THRESHOLD:
        return [
            f"e C0 = {scene.e * c0:.3g} m/s is below DART's bounce threshold {BOUNCE_THRESHOLD / k:.3g} m/s: no bounce"
        ]
    if bounce > MAX_BOUNCE:
        return [f"e C0 = {scene.e * c0:.3g} m/s exceeds DART's bounce cap {MAX_BOUNCE / k:.3g} m/s"]
    return []
