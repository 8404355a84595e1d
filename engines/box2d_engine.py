"""Replay a Scene in Box2D 2.3 (pybox2d): the engine is planar, so scene x-y is world x-y.

Box2D's contact model, read from its ``b2ContactSolver.cpp``, ``b2Contact.h``
and ``b2Settings.h`` (all in single precision, ``float32``):

- restitution is Newton's, per contact point, from the relative normal
  velocity at the start of the step, and only when that approach is faster
  than ``b2_velocityThreshold`` = 1 m/s (a compile-time constant): slower
  impacts do not bounce at all;
- a pair's restitution is the *larger* of the two fixtures' (``b2MixRestitution``),
  its friction the *square root of the product* (``b2MixFriction``); one
  coefficient of friction, a Coulomb box per point, tangent solved before normal
  by sequential impulses (a block solver for two-point manifolds);
- polygons and edges carry a skin ``b2_polygonRadius`` = 0.01 m: a box collides
  as a rounded box 0.01 m larger all round, and the contact point lies
  midway between the two skins;
- there is no capsule: a rod is an edge shape whose skin radius is set to
  half the rod's thickness, or, when the rod is thicker than twice the skin,
  two circles with a box between them (both a capsule exactly; edge-edge
  pairs do not collide, so two thin rods are unsupported);
- overlap is removed by a separate position pass (``b2_contactBaumgarte``)
  that moves the bodies without changing their velocities.

The 1 m/s threshold cannot be changed, so the adapter can scale time:
``time_scale = K`` runs the engine with velocities K times the scene's and a
time step K times shorter (the same positions per step), which lowers the
threshold to 1/K m/s in scene units; states are divided by K on the way back.

Settings ``params`` (see :data:`PARAMS`): ``polygon_radius`` (m, the skin of
boxes and of the ground, Box2D's 0.01 by default), ``time_scale``,
``position_iterations``, ``warm_starting``, ``continuous`` (Box2D's
time-of-impact sub-steps) and the loop's ``lead_in``, ``lead_in_depth``,
``separation_steps``. ``iterations`` is Box2D's velocity
iteration count.
"""

from __future__ import annotations

import math
import time
import warnings
from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any

with warnings.catch_warnings():
    # pybox2d's SWIG types warn on import ("builtin type SwigPyPacked has no
    # __module__ attribute"); raised as errors (python -W error) they crash the
    # interpreter inside the extension's initialisation.
    warnings.filterwarnings("ignore", message="builtin type [Ss]wig", category=DeprecationWarning)
    import Box2D as b2

from impactbench.engine_api import (
    SWEEP_DTS,
    EngineBase,
    EngineError,
    Limits,
    Param,
    Settings,
    Trace,
    contact_pair,
    flag,
    number,
    sweep_rung,
)
from impactbench.routh import approach_velocities
from impactbench.scene import Box, Disk, Ground, Rod, Scene, bounding_radius, radius_of_gyration

from ._planar_loop import LOOP_PARAMS, ContactPoint, State, run_world, scene_contact, start_states

__all__ = ["PARAMS", "SCHEMA", "VELOCITY_THRESHOLD", "Box2dEngine", "Material", "material"]

SCHEMA: Mapping[str, Param] = MappingProxyType(
    {
        "polygon_radius": Param(float(b2.b2_polygonRadius), *number(0.0), "skin of boxes and the ground, m"),
        "time_scale": Param(1.0, *number(0.0, open_lo=True), "engine velocities over the scene's (module docstring)"),
        "position_iterations": Param(3, *number(0, integer=True), "Box2D's position iterations"),
        "warm_starting": Param(True, *flag(), "Box2D's warm starting"),
        "continuous": Param(True, *flag(), "Box2D's time-of-impact sub-steps"),
        **LOOP_PARAMS,
    }
)
"""The settings schema: accepted ``Settings.params`` keys, Box2D's own defaults, rules."""
PARAMS: Mapping[str, Any] = MappingProxyType({name: p.default for name, p in SCHEMA.items()})
"""Accepted ``Settings.params`` keys and their values when not given (Box2D's own)."""

VELOCITY_THRESHOLD = float(b2.b2_velocityThreshold)
"""Box2D's ``b2_velocityThreshold``, m/s in engine units: no bounce below it."""
_VERSION = f"Box2D {b2.__version__} (pybox2d)"
_GROUND_DEPTH = 1.0
"""Depth of the static box that stands for the half-space y <= 0, m."""


@dataclass(frozen=True, slots=True)
class Material:
    """Fixture coefficients of scene body 0 and body 1 (the ground included)."""

    restitution: tuple[float, float]
    friction: tuple[float, float]


def material(scene: Scene) -> Material:
    """Both fixtures carry the scene's e and mu: Box2D takes the larger
    restitution (max(e, e) = e) and the square root of the frictions' product
    (sqrt(mu * mu) = mu)."""
    e, mu = float(scene.e), float(scene.mu)
    return Material(restitution=(e, e), friction=(mu, mu))


class _World:
    """A b2World holding the scene's bodies, in scene units outside (velocities
    are multiplied by ``time_scale`` on the way in and divided on the way out).
    Box2D keeps contacts and their warm-start impulses between steps, so a used
    world is rebuilt (about 50 us) rather than reset."""

    def __init__(
        self, scene: Scene, settings: Settings, params: Mapping[str, Any], mat: Material | None = None
    ) -> None:
        self._recipe = (scene, settings, params, mat)
        self.rebuild()

    def rebuild(self) -> None:
        """Make the b2World anew (a used one keeps contacts and warm-start impulses)."""
        scene, settings, params, mat = self._recipe
        mat = mat or material(scene)
        self.k = float(params["time_scale"])
        self.dt = settings.dt / self.k
        self.iterations = settings.iterations
        self.position_iterations = int(params["position_iterations"])
        world = b2.b2World(gravity=(0.0, -float(scene.gravity) * self.k * self.k), doSleep=False)
        world.warmStarting = bool(params["warm_starting"])
        world.continuousPhysics = bool(params["continuous"])
        skin = float(params["polygon_radius"])
        self.bodies: list[Any] = []
        self.radius: dict[int, float] = {}
        span = max(abs(c) for b in scene.bodies for c in b.position) + sum(bounding_radius(b) for b in scene.bodies)
        for i, sb in enumerate(scene.bodies):
            if isinstance(sb.shape, Ground):
                body = world.CreateStaticBody(position=(0.0, 0.0))
                W = max(100.0, 100.0 * span)
                shape = b2.b2PolygonShape(box=(W, _GROUND_DEPTH / 2, (0.0, -_GROUND_DEPTH / 2), 0.0))
                shape.radius = skin
            else:
                body = world.CreateDynamicBody(position=sb.position, angle=sb.angle)
                shape = _shapes(sb.shape, skin)
            for part in shape if isinstance(shape, list) else [shape]:
                body.CreateFixture(shape=part, density=1.0, friction=mat.friction[i], restitution=mat.restitution[i])
            if not isinstance(sb.shape, Ground):
                k = radius_of_gyration(sb)
                body.massData = b2.b2MassData(mass=sb.mass, center=(0.0, 0.0), I=sb.mass * k * k)
                body.bullet = False
            self.bodies.append(body)
        self.world = world
        self.free = [b for b, sb in zip(self.bodies, scene.bodies) if not isinstance(sb.shape, Ground)]
        self.body1 = self.bodies[contact_pair(scene)[0]]
        self.used = False

    def place(self, states: list[State]) -> None:
        k = self.k
        for body, (x, y, a, u, v, w) in zip(self.free, states):
            body.transform = ((x, y), a)
            body.linearVelocity = (u * k, v * k)
            body.angularVelocity = w * k

    def step(self) -> None:
        self.world.Step(self.dt, self.iterations, self.position_iterations)

    def states(self) -> list[State]:
        out: list[State] = []
        k = self.k
        for body in self.free:
            p, v = body.position, body.linearVelocity
            out.append((p.x, p.y, body.angle, v.x / k, v.y / k, body.angularVelocity / k))
        return out

    def contact(self) -> ContactPoint | None:
        for c in self.world.contacts:
            if not c.touching:
                continue
            m, wm = c.manifold, c.worldManifold
            n = m.pointCount
            if n == 0:
                continue
            depth = _manifold_depth(c)
            px = sum(p[0] for p in wm.points[:n]) / n
            py = sum(p[1] for p in wm.points[:n]) / n
            sgn = -1.0 if c.fixtureA.body == self.body1 else 1.0  # world normal points from A to B
            return ContactPoint(px, py, sgn * wm.normal[0], sgn * wm.normal[1], depth)
        return None


def _shapes(shape: Any, skin: float) -> list[Any]:
    """Box2D shapes for a scene shape (one body's fixtures)."""
    if isinstance(shape, Disk):
        return [b2.b2CircleShape(radius=shape.radius)]
    if isinstance(shape, Box):
        poly = b2.b2PolygonShape(box=(shape.width / 2.0, shape.height / 2.0))
        poly.radius = skin
        return [poly]
    if isinstance(shape, Rod):
        return _capsule(shape.length / 2.0, shape.thickness / 2.0, skin)
    raise ValueError(f"scene body shape must be disk, rod, box or ground, got {shape!r}")


def _capsule(half: float, r: float, skin: float) -> list[Any]:
    """A capsule (Box2D 2.3 has none): a circle at each end and, between them, a
    box whose skin-inflated outline is the capsule's straight part (its corners
    lie on the end circles). A rod whose radius exceeds the skin by less than
    ``b2_linearSlop`` cannot hold such a box (Box2D asserts on thin polygons):
    it is an edge whose skin is the rod's radius instead, and
    Box2D's edge-polygon collider then makes contact up to 2 x 0.01 m - r early
    (``b2EPCollider``'s fixed ``m_radius``)."""
    if r - skin < float(b2.b2_linearSlop):
        edge = b2.b2EdgeShape(vertices=[(-half, 0.0), (half, 0.0)])
        edge.radius = r
        return [edge]
    core = b2.b2PolygonShape(box=(half, r - skin))
    core.radius = skin
    return [b2.b2CircleShape(radius=r, pos=(-half, 0.0)), b2.b2CircleShape(radius=r, pos=(half, 0.0)), core]


def _frame_of(body: Any) -> tuple[float, float, float, float]:
    """(x, y, cos, sin) of a body's transform, as plain floats."""
    p, a = body.position, body.angle
    return p[0], p[1], math.cos(a), math.sin(a)


def _apply(f: tuple[float, float, float, float], point: Any) -> tuple[float, float]:
    x, y, c, s = f
    return x + c * point[0] - s * point[1], y + s * point[0] + c * point[1]


def _manifold_depth(c: Any) -> float:
    """Deepest overlap of a contact's manifold points, m (``b2WorldManifold::Initialize``'s
    separation with the sign turned: both radii less the points' distance along the normal)."""
    m = c.manifold
    fa, fb = c.fixtureA, c.fixtureB
    ra, rb = fa.shape.radius, fb.shape.radius
    xa, xb = _frame_of(fa.body), _frame_of(fb.body)
    kind = m.type_
    if kind == b2.b2Manifold.e_circles:
        pa, pb = _apply(xa, m.localPoint), _apply(xb, m.points[0].localPoint)
        return ra + rb - math.hypot(pb[0] - pa[0], pb[1] - pa[1])
    plane_xf, clip_xf = (xa, xb) if kind == b2.b2Manifold.e_faceA else (xb, xa)
    n_local = m.localNormal
    _, _, co, si = plane_xf
    nx, ny = co * n_local[0] - si * n_local[1], si * n_local[0] + co * n_local[1]
    px, py = _apply(plane_xf, m.localPoint)
    deepest = -math.inf
    for point in m.points[: m.pointCount]:
        cx, cy = _apply(clip_xf, point.localPoint)
        deepest = max(deepest, ra + rb - ((cx - px) * nx + (cy - py) * ny))
    return deepest


def _check_rods(scene: Scene, skin: float) -> None:
    """EngineError ``unsupported`` for two rods that would both be edges (edges do not collide with edges)."""
    edges = [
        b for b in scene.bodies if isinstance(b.shape, Rod) and b.shape.thickness / 2.0 - skin < float(b2.b2_linearSlop)
    ]
    if len(edges) == 2:
        raise EngineError(
            "Box2D edges do not collide with each other, and rods this thin (radius within b2_linearSlop of "
            f"the {skin:g} m skin) are edges: rod-rod is unsupported at this polygon_radius",
            category="unsupported",
        )


class Box2dEngine(EngineBase[_World]):
    """Box2D adapter (see the module docstring for the contact model)."""

    name = "box2d"
    PARAMS = SCHEMA
    LIMITS = Limits(min_size=1e-2, max_speed=100.0)
    """Measured at the accurate preset on a sliding sphere: 3.6e-5 C0 at r = 1e-2 m
    (3.6e-3 at 1e-4 m: the 1e-6 m lead-in against the size), 3.5e-6 at 100 m/s;
    Box2D clamps a body's motion to ``b2_maxTranslation`` = 2 m per step (120 m/s at 60 Hz)."""
    ACCURACY = MappingProxyType(
        {
            "accurate": {"sliding": 1e-5, "sticking": 1e-5},  # measured 6.7e-6, 6.8e-6 (float32, 1e-6 m lead-in)
            "default": {"sliding": 1.0, "sticking": 1.0},  # measured 0.50, 0.50: no bounce at C0 = 1 m/s
        }
    )
    """Velocity error over C0 against newton-lcp on the single-mode registry scenes, per preset and regime."""
    CONTINUOUS_COLLISION = True
    """The default preset finds a dynamic body's time of impact on static bodies
    (``continuous``): a fast body that would pass the ground in one step is caught."""

    @property
    def version(self) -> str:
        return _VERSION

    def presets(self) -> Mapping[str, Settings]:
        """``default``: Box2D's own world (60 Hz, 8 velocity and 3 position
        iterations, 0.01 m skins, warm starting, time-of-impact sub-steps) with
        the bodies started touching; ``accurate``: 1e-4 s steps, 500
        iterations, no skins, no warm starting or sub-steps, time scaled by
        1e7 (bounce threshold 1e-7 m/s), first overlap seen 1e-6 m deep at the
        scene pose (less is lost in single precision)."""
        return MappingProxyType(
            {
                "default": Settings(dt=1.0 / 60.0, iterations=8, max_steps=2000, params=dict(PARAMS), preset="default"),
                "accurate": Settings(
                    dt=1e-4,
                    iterations=500,
                    max_steps=20000,
                    params={
                        **PARAMS,
                        "polygon_radius": 0.0,
                        "time_scale": 1e7,
                        "warm_starting": False,
                        "continuous": False,
                        "lead_in": "exact",
                        "lead_in_depth": 1e-6,
                    },
                    preset="accurate",
                ),
            }
        )

    def sweep(self) -> tuple[Settings, ...]:
        """Time step x velocity iterations (8, 50) x (0.01 m skin, threshold 1 m/s)
        or (no skin, time scale 1e3): 20 settings, exact lead-in."""
        base = self.presets()["default"]
        return tuple(
            sweep_rung(
                base, dt=dt, iterations=n, polygon_radius=skin, time_scale=k, lead_in="exact", lead_in_depth=1e-6
            )
            for dt in SWEEP_DTS
            for n in (8, 50)
            for skin, k in ((float(b2.b2_polygonRadius), 1.0), (0.0, 1e3))
        )

    def build(self, scene: Scene, settings: Settings, params: Mapping[str, Any]) -> _World:
        _check_rods(scene, float(params["polygon_radius"]))
        return _World(scene, settings, params)

    def reset(self, world: _World, scene: Scene, settings: Settings, params: Mapping[str, Any]) -> None:
        """Rebuild a used world (Box2D keeps contacts), then pose the bodies for the lead-in."""
        if world.used:
            world.rebuild()
        world.used = True
        world.place(start_states(scene, params))

    def bare_loop(self, world: _World, settings: Settings, steps: int) -> float:
        step, dt, n, p = world.world.Step, world.dt, world.iterations, world.position_iterations
        t0 = time.perf_counter()
        for _ in range(steps):
            step(dt, n, p)
        return time.perf_counter() - t0

    def run(self, world: _World, scene: Scene, settings: Settings, params: Mapping[str, Any]) -> Trace:
        trace = run_world(world, scene, settings, params)
        trace.notes += _threshold_notes(scene, world.k)
        return trace


def _threshold_notes(scene: Scene, k: float) -> list[str]:
    """A note when the approach is below Box2D's velocity threshold (in scene units)."""
    where = scene_contact(scene)
    if where is None:
        return []
    c0 = approach_velocities(where.body1, where.body2)[1]
    if scene.e > 0 and c0 * k <= VELOCITY_THRESHOLD:
        return [
            f"C0 = {c0:.3g} m/s is not above Box2D's velocity threshold {VELOCITY_THRESHOLD / k:.3g} m/s: no bounce"
        ]
    return []
