"""Replay a Scene in DART (dartpy): each free body on a PlanarJoint in the world's x-y plane.

DART's contact model, read from its ``ContactConstraint.cpp`` and
``BoxedLcpConstraintSolver.cpp`` and measured with this adapter:

- all contacts of a step form one boxed LCP, solved by Dantzig's pivoting
  method with projected Gauss-Seidel as the fallback; friction is a box of two
  tangent directions, ``|f_t| <= mu f_n`` each; in a planar scene one of them
  lies in the plane and the other (out of the plane) has no response under the
  PlanarJoint, so its LCP row is singular: **Dantzig fails on every planar
  contact** (its solution holds NaN) and every answer is the PGS fallback's
  (30 sweeps, stopping at a change of 1e-6 absolute or 1e-3 relative);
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
``dart``, ``bullet``, ``ode``), ``pgs_tolerance`` (the fallback PGS's relative
stop; its sweeps are ``Settings.iterations``), ``split_impulse``, ``time_scale``,
``depth`` (extent along z of boxes, m) and the loop's ``lead_in``,
``lead_in_depth``, ``separation_steps``.
"""

from __future__ import annotations

import time
from collections.abc import Hashable, Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any

import dartpy
import numpy as np

from impactbench.engine_api import (
    SWEEP_DTS,
    EngineBase,
    Limits,
    Param,
    Settings,
    Trace,
    choice,
    contact_pair,
    flag,
    number,
    sweep_rung,
)
from impactbench.routh import approach_velocities
from impactbench.scene import Box, Disk, Ground, Rod, Scene, bounding_radius, radius_of_gyration

from ._planar_loop import LOOP_PARAMS, ContactPoint, State, free_bodies, run_world, scene_contact, start_states

__all__ = [
    "BOUNCE_THRESHOLD",
    "MAX_BOUNCE",
    "PARAMS",
    "SCHEMA",
    "DartEngine",
    "Material",
    "attach_shape",
    "bounce_notes",
    "dart_world",
    "material",
    "material_for",
]

_DETECTORS = {
    "fcl": dartpy.collision.FCLCollisionDetector,
    "dart": dartpy.collision.DARTCollisionDetector,
    "bullet": dartpy.collision.BulletCollisionDetector,
    "ode": dartpy.collision.OdeCollisionDetector,
}
SCHEMA: Mapping[str, Param] = MappingProxyType(
    {
        "collision_detector": Param("fcl", *choice(*_DETECTORS), "DART's collision detector"),
        "pgs_tolerance": Param(1e-3, *number(0.0), "PGS stops when no impulse changes by more than this fraction"),
        "split_impulse": Param(False, *flag(), "overlap correction on positions only"),
        "time_scale": Param(1.0, *number(0.0, open_lo=True), "engine velocities over the scene's (module docstring)"),
        "depth": Param(0.1, *number(0.0, open_lo=True), "extent of boxes along z, m"),
        **LOOP_PARAMS,
    }
)
"""The settings schema: accepted ``Settings.params`` keys, DART's own defaults, rules."""
PARAMS: Mapping[str, Any] = MappingProxyType({name: p.default for name, p in SCHEMA.items()})
"""Accepted ``Settings.params`` keys and their values when not given (DART's own)."""

BOUNCE_THRESHOLD = 0.1
"""``DART_BOUNCING_VELOCITY_THRESHOLD``, m/s in engine units: no bounce unless e |v_n| exceeds it."""
MAX_BOUNCE = 100.0
"""``DART_MAX_BOUNCING_VELOCITY``, m/s in engine units."""
_VERSION = f"DART {dartpy.__version__} (dartpy)"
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
    return material_for(0 if not isinstance(scene.bodies[0].shape, Ground) else 1, scene.e, scene.mu)


def material_for(first: int, e: float, mu: float) -> Material:
    """The material of :func:`material` with scene body ``first`` (the first free body) carrying ``e``."""
    restitution = [1.0, 1.0]
    restitution[first] = float(e)
    mu = float(mu)
    return Material(restitution=(restitution[0], restitution[1]), friction=(mu, mu))


def dart_world(settings: Settings, params: Mapping[str, Any], gravity: list[float]) -> Any:
    """An empty DART world with the settings' solver: time step ``dt / time_scale``,
    ``gravity`` (engine units, m/s^2), the collision detector, split impulses and
    the fallback PGS's options."""
    world = dartpy.simulation.World()
    world.setTimeStep(settings.dt / float(params["time_scale"]))
    world.setGravity(gravity)
    solver = world.getConstraintSolver()
    solver.setCollisionDetector(_DETECTORS[params["collision_detector"]]())
    solver.setSplitImpulseEnabled(bool(params["split_impulse"]))
    # Dantzig fails on every planar contact (module docstring): the fallback
    # PGS answers, with at most Settings.iterations sweeps (DART's 30 by
    # default), stopping at DART's 1e-6 absolute change or pgs_tolerance.
    option = dartpy.constraint.PgsBoxedLcpSolverOption(settings.iterations, 1e-6, float(params["pgs_tolerance"]))
    solver.getSecondaryBoxedLcpSolver().setOption(option)
    return world


def _ground_width(scene: Scene) -> float:
    """Half-width of the ground box, m: 100 times the scene's size, at least 100 m."""
    span = max(abs(c) for b in scene.bodies for c in b.position) + sum(bounding_radius(b) for b in scene.bodies)
    return max(100.0, 100.0 * span)


class _World:
    """A DART world holding the scene's bodies, in scene units outside
    (velocities times ``time_scale`` inside), reused for every replay of its
    family: DART keeps no contact state between steps (no warm start), so
    setting poses, velocities and the clock makes it answer as a fresh one."""

    def __init__(
        self, scene: Scene, settings: Settings, params: Mapping[str, Any], mat: Material | None = None
    ) -> None:
        mat = mat or material(scene)
        self.k = float(params["time_scale"])
        world = dart_world(settings, params, [0.0, -float(scene.gravity) * self.k * self.k, 0.0])
        self.joints: list[Any] = []
        for i, sb in enumerate(scene.bodies):
            skeleton = dartpy.dynamics.Skeleton(f"body{i}")
            if isinstance(sb.shape, Ground):
                joint, node = skeleton.createWeldJointAndBodyNodePair()
                W = _ground_width(scene)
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
        self.body1 = free_bodies(scene).index(contact_pair(scene)[0])

    def place(self, states: list[State]) -> None:
        k = self.k
        for joint, (x, y, a, u, v, w) in zip(self.joints, states):
            joint.setPositions([x, y, a])
            joint.setVelocities([u * k, v * k, w * k])
        self.world.setTime(0.0)

    def step(self) -> None:
        self.world.step()

    def states(self) -> list[State]:
        out: list[State] = []
        for joint in self.joints:
            x, y, a = joint.getPositions()
            u, v, w = joint.getVelocities() / self.k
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


def _add_shape(node: Any, shape: Any, offset: tuple[float, float], mat: Material, i: int) -> None:
    tf = None
    if offset != (0.0, 0.0):
        tf = dartpy.math.Isometry3()
        tf.set_translation([offset[0], offset[1], 0.0])
    attach_shape(node, shape, tf, mat, i)


def attach_shape(node: Any, shape: Any, transform: Any, mat: Material, i: int) -> None:
    """Add ``shape`` to a body node at ``transform`` (an Isometry3 in the body frame,
    None for the identity) with scene body ``i``'s restitution and friction."""
    shape_node = node.createShapeNode(shape)
    if transform is not None:
        shape_node.setRelativeTransform(transform)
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
    where = scene_contact(scene)
    return None if where is None else approach_velocities(where.body1, where.body2)[1]


class DartEngine(EngineBase[_World]):
    """DART adapter (see the module docstring for the contact model)."""

    name = "dart"
    PARAMS = SCHEMA
    SPATIAL = "impactbench.engines.dart3d_engine:Dart3DEngine"
    LIMITS = Limits(max_speed=100.0)
    """DART_MAX_BOUNCING_VELOCITY. Measured at the accurate preset on a sliding
    sphere: 1.5e-5 C0 from r = 1e-4 m to 1e3 m and at 10 m/s; at 100 m/s 0.34,
    because time scale 20 leaves a 5 m/s bounce cap (the replay notes it)."""
    ACCURACY = MappingProxyType(
        {
            "accurate": {"sliding": 2e-5, "sticking": 5e-5},  # measured 1.6e-5, 2.2e-5 (the CFM)
            "default": {"sliding": 5e-3, "sticking": 1e-2},  # measured 3.2e-3, 6.9e-3
        }
    )
    """Velocity error over C0 against newton-lcp on the single-mode registry scenes, per preset and regime."""

    @property
    def version(self) -> str:
        return _VERSION

    def presets(self) -> Mapping[str, Settings]:
        """``default``: DART's own world (1 ms steps, FCL, Dantzig, no split
        impulse) with the bodies started touching; ``accurate``: 1e-4 s steps,
        split impulses, time scaled by 20 (bounce threshold 5 mm/s, cap 5 m/s),
        first overlap seen at the scene pose."""
        return MappingProxyType(
            {
                "default": Settings(dt=1e-3, iterations=30, max_steps=5000, params=dict(PARAMS), preset="default"),
                "accurate": Settings(
                    dt=1e-4,
                    iterations=100,
                    max_steps=20000,
                    params={
                        **PARAMS,
                        "split_impulse": True,
                        "time_scale": 20.0,
                        "pgs_tolerance": 0.0,
                        "lead_in": "exact",
                    },
                    preset="accurate",
                ),
            }
        )

    def sweep(self) -> tuple[Settings, ...]:
        """Time step x (PGS with 5, 30 or 100 iterations; 30 with split impulses
        and time scale 20): 20 settings, exact lead-in."""
        base = self.presets()["default"]
        rungs = []
        for dt in SWEEP_DTS:
            for iterations in (5, 30, 100):
                rungs.append(sweep_rung(base, dt=dt, iterations=iterations, lead_in="exact"))
            rungs.append(sweep_rung(base, dt=dt, split_impulse=True, time_scale=20.0, lead_in="exact"))
        return tuple(rungs)

    def family(self, scene: Scene, settings: Settings, params: Mapping[str, Any]) -> Hashable:
        return (super().family(scene, settings, params), _ground_width(scene))

    def build(self, scene: Scene, settings: Settings, params: Mapping[str, Any]) -> _World:
        return _World(scene, settings, params)

    def reset(self, world: _World, scene: Scene, settings: Settings, params: Mapping[str, Any]) -> None:
        """Pose the bodies for the lead-in (DART keeps no contact state between steps)."""
        world.place(start_states(scene, params))

    def bare_loop(self, world: _World, settings: Settings, steps: int) -> float:
        step = world.world.step
        t0 = time.perf_counter()
        for _ in range(steps):
            step()
        return time.perf_counter() - t0

    def run(self, world: _World, scene: Scene, settings: Settings, params: Mapping[str, Any]) -> Trace:
        trace = run_world(world, scene, settings, params)
        trace.notes += _threshold_notes(scene, world.k)
        return trace


def _threshold_notes(scene: Scene, k: float) -> list[str]:
    return bounce_notes(scene.e, _approach(scene), k)


def bounce_notes(e: float, c0: float | None, k: float) -> list[str]:
    """Notes on a bounce ``e C0`` (m/s, scene units; C0 None when the scene does not start
    touching) below DART's threshold or above its cap at time scale ``k``."""
    if c0 is None or e == 0:
        return []
    bounce = e * c0 * k
    if bounce <= BOUNCE_THRESHOLD:
        return [f"e C0 = {e * c0:.3g} m/s is below DART's bounce threshold {BOUNCE_THRESHOLD / k:.3g} m/s: no bounce"]
    if bounce > MAX_BOUNCE:
        return [f"e C0 = {e * c0:.3g} m/s exceeds DART's bounce cap {MAX_BOUNCE / k:.3g} m/s"]
    return []
