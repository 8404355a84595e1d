"""Replay a Scene in pymunk (Chipmunk2D): the engine is planar, so scene x-y is world x-y.

Chipmunk's contact model, read from its ``cpArbiter.c`` and ``cpSpaceStep.c``:

- each step integrates positions first, then finds overlapping shapes, then
  solves; a contact is seen only once the shapes overlap (``distance <= 0``);
- restitution is Newton's: at the pre-step the target ``bounce = e * vrn`` is
  taken from the relative normal velocity at the contact point, and the solver
  drives the normal velocity to ``-bounce``; ``e`` and the friction
  coefficient of a pair are the *products* of the two shapes' values;
- friction is a Coulomb box ``|jt| <= mu * jn`` with one coefficient (no
  static/kinetic distinction), solved by sequential impulses per contact
  point (normal and tangent from the same velocities, so ``iterations``
  matter when the normal and tangent are coupled, as for a tilted rod);
- penetration recovery (``collision_slop``, ``collision_bias``) works on
  separate bias velocities that move positions only; it adds no real velocity;
- ``damping`` is the fraction of velocity kept after one second (1 = none);
  sleeping is off unless ``sleep_time_threshold`` is set (default inf).

Settings ``params`` accepted (see :data:`PARAMS`): ``collision_slop`` (m),
``collision_bias`` (fraction of overlap left after 1 s), ``collision_persistence``
(steps), ``damping`` (fraction of velocity left after 1 s), ``lead_in``
(``"touching"``: start at the scene pose as a user would, so the first contact
is seen one step of motion later, overlapping; ``"exact"``: start so that the
first overlap is seen at the scene pose, ``lead_in_depth`` m deep),
``lead_in_depth`` (m) and ``separation_steps`` (steps without contact impulse
that end the impact). The regime is classified by the harness, with its one
slip tolerance (:data:`~impactbench.engine_api.SLIP_TOLERANCE`).
"""

from __future__ import annotations

import math
import time
from collections.abc import Hashable, Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any

import numpy as np
import pymunk
import pymunk.batch
from pymunk._chipmunk_cffi import ffi as _ffi
from pymunk._chipmunk_cffi import lib as _cp

from impactbench.engine_api import (
    SEPARATED_STEPS,
    SLIP_TOLERANCE,
    SWEEP_DTS,
    BodyState,
    EngineBase,
    EngineError,
    Limits,
    Param,
    Settings,
    Trace,
    choice,
    contact_pair,
    family_of_bodies,
    make_param,
    number,
    sweep_rung,
)
from impactbench.scene import Box, Disk, Ground, Rod, Scene, SceneBody, bounding_radius, radius_of_gyration

__all__ = ["PARAMS", "SCHEMA", "PymunkEngine", "material"]

SCHEMA: Mapping[str, Param] = MappingProxyType(
    {
        "collision_slop": make_param(0.1, number(0.0), "overlap left alone by position recovery, m"),
        "collision_bias": make_param(
            0.0017970074436457143,  # Chipmunk's cpfpow(1 - 0.1f, 60)
            number(0.0, 1.0),
            "fraction of overlap left after 1 s of position recovery",
        ),
        "collision_persistence": make_param(3, number(1, integer=True), "steps a separated contact is kept"),
        "damping": make_param(1.0, number(0.0, 1.0), "fraction of velocity left after 1 s"),
        "lead_in": make_param("touching", choice("touching", "exact"), "start pose (module docstring)"),
        "lead_in_depth": make_param(1e-9, number(0.0), "overlap at which the exact lead-in sees contact, m"),
        "separation_steps": make_param(
            SEPARATED_STEPS, number(1, integer=True), "steps without impulse that end the impact"
        ),
    }
)
"""The settings schema: accepted ``Settings.params`` keys, pymunk's own defaults
for the Space knobs (checked against ``pymunk.Space()`` in the tests) and rules."""
PARAMS: Mapping[str, Any] = MappingProxyType({name: p.default for name, p in SCHEMA.items()})
"""Accepted ``Settings.params`` keys and their values when not given."""

_VERSION = f"pymunk {pymunk.version} (Chipmunk {pymunk.chipmunk_version.split('-')[0]})"
_QUIET = 1e-12
"""A step whose contact impulse is below this fraction of the largest one so far
counts as without impulse (rounding after the impact)."""
_GROUND_DEPTH = 1.0
_SHAPE_ORDER = {pymunk.Circle: 0, pymunk.Segment: 1, pymunk.Poly: 2}
"""Depth of the static box that stands for the half-space y <= 0, m."""


@dataclass(frozen=True, slots=True)
class Material:
    """Per-shape coefficients whose Chipmunk products are the scene's e and mu."""

    elasticity: tuple[float, float]
    """Shape elasticity of scene body 0 and body 1 (product = scene e)."""
    friction: tuple[float, float]
    """Shape friction of scene body 0 and body 1 (product = scene mu)."""


def material(scene: Scene) -> Material:
    """Shape coefficients for the scene: Chipmunk multiplies the two shapes'
    elasticities and frictions, so the first free body carries e and mu and the
    other body carries 1."""
    first = 0 if not isinstance(scene.bodies[0].shape, Ground) else 1
    el = [1.0, 1.0]
    fr = [1.0, 1.0]
    el[first] = float(scene.e)
    fr[first] = float(scene.mu)
    return Material(elasticity=(el[0], el[1]), friction=(fr[0], fr[1]))


def _ground_half_width(scene: Scene) -> float:
    """Half-width of the static box that stands for the ground, m: 100 times the
    scene's size, at least 100 m."""
    span = max(abs(c) for b in scene.bodies for c in b.position) + sum(bounding_radius(b) for b in scene.bodies)
    return max(100.0, 100.0 * span)


def _family(scene: Scene, settings: Settings, params: Mapping[str, Any]) -> tuple[Any, ...]:
    """What a Space depends on besides poses and velocities: replays with equal
    keys can share one Space."""
    return (
        family_of_bodies(scene),
        _ground_half_width(scene),
        float(scene.e),
        float(scene.mu),
        float(scene.gravity),
        settings.iterations,
        float(params["collision_slop"]),
        float(params["collision_bias"]),
        int(params["collision_persistence"]),
        float(params["damping"]),
    )


def _make_shape(body: pymunk.Body, shape: Any, ground_half_width: float) -> pymunk.Shape:
    if isinstance(shape, Disk):
        return pymunk.Circle(body, shape.radius)
    if isinstance(shape, Rod):
        half = shape.length / 2.0
        return pymunk.Segment(body, (-half, 0.0), (half, 0.0), shape.thickness / 2.0)
    if isinstance(shape, Box):
        w, h = shape.width / 2.0, shape.height / 2.0
        return pymunk.Poly(body, [(-w, -h), (w, -h), (w, h), (-w, h)], radius=0.0)
    if isinstance(shape, Ground):
        W = ground_half_width
        return pymunk.Poly(body, [(-W, -_GROUND_DEPTH), (W, -_GROUND_DEPTH), (W, 0.0), (-W, 0.0)], radius=0.0)
    raise ValueError(f"scene body shape must be disk, rod, box or ground, got {shape!r}")


_A = pymunk.batch.ArbiterFields
_B = pymunk.batch.BodyFields
_ARB_FIELDS = (
    _A.BODY_A_ID
    | _A.TOTAL_IMPULSE
    | _A.NORMAL
    | _A.CONTACT_COUNT
    | _A.POINT_A_1
    | _A.POINT_B_1
    | _A.POINT_A_2
    | _A.POINT_B_2
)
_PROBE_FIELDS = _A.CONTACT_COUNT
_BODY_FIELDS = _B.POSITION | _B.VELOCITY | _B.ANGULAR_VELOCITY
_ARB_LAYOUT = pymunk.batch.get_arbiter_layout(_ARB_FIELDS)
_BODY_LAYOUT = pymunk.batch.get_body_layout(_BODY_FIELDS)
_ARB_STRIDE = _ARB_LAYOUT.float_stride
_BODY_STRIDE = _BODY_LAYOUT.float_stride
_ARB_INTS = _ARB_LAYOUT.int_stride
_BODY_A = _ARB_LAYOUT[_A.BODY_A_ID][0]
_COUNT = _ARB_LAYOUT[_A.CONTACT_COUNT][0]
_J = _ARB_LAYOUT[_A.TOTAL_IMPULSE][0]
_N = _ARB_LAYOUT[_A.NORMAL][0]
_PA = (_ARB_LAYOUT[_A.POINT_A_1][0], _ARB_LAYOUT[_A.POINT_A_2][0])
_PB = (_ARB_LAYOUT[_A.POINT_B_1][0], _ARB_LAYOUT[_A.POINT_B_2][0])
_P = _BODY_LAYOUT[_B.POSITION][0]
_V = _BODY_LAYOUT[_B.VELOCITY][0]
_W = _BODY_LAYOUT[_B.ANGULAR_VELOCITY][0]
"""Record layouts of pymunk's batch readers (``pmSpaceArbiterIteratorFuncBatched``,
``pmSpaceBodyGetIteratorFuncBatched``), which append one record per call (doubles;
the body id of ``cpArbiterGetBodies``' first body and the contact count as
integers). The arbiter record holds ``cpArbiterGetNormal``, in the order of
``cpArbiterGetBodies``, and ``cpArbiterGetPointA/B`` in the arbiter's internal
order; the two agree because the Space has only Chipmunk's default collision
handler, whose type A is the wildcard, so no arbiter is ever ``swapped``
(``cpArbiterUpdate``). The distances are computed from the points as
``cpArbiterGetContactPointSet`` does (``cpArbiterGetDepth`` rounds differently)."""
_ARBITER_READER = _ffi.addressof(_cp, "pmSpaceArbiterIteratorFuncBatched")


class _Records:
    """A growing C array of doubles (and one of integers) that pymunk's batch
    readers append records to, freed with the object."""

    def __init__(self, fields: Any) -> None:
        self.floats = _ffi.gc(_cp.pmFloatArrayNew(256), _cp.pmFloatArrayFree)
        self.ints = _ffi.gc(_cp.pmIntArrayNew(16), _cp.pmIntArrayFree)
        self.data = _ffi.new("pmBatchedData *")
        self.data.fields = fields.value
        self.data.floatArray = self.floats
        self.data.intArray = self.ints

    def clear(self) -> None:
        self.floats.num = 0
        self.ints.num = 0

    def values(self) -> list[float]:
        """All doubles appended since the last clear."""
        return _ffi.unpack(self.floats.arr, self.floats.num)  # type: ignore[no-any-return]


class _World:
    """One pymunk Space holding the scene's two bodies, and the contact readout.

    A Space serves every replay of one scene family (same shapes, masses,
    material and Space settings): :meth:`reset` makes a used Space behave as a
    fresh one. No Python runs inside a step (no collision handler): after each
    step one call of pymunk's batch arbiter reader over the Space's cached
    arbiters (at most one: the Space holds one pair of shapes) with only the
    contact count tells whether the pair is in contact (a cached, separated
    arbiter has count 0); while it is, the step appends one arbiter record and
    one record per free body to C arrays, so the loop creates no Python objects.
    """

    def __init__(self, scene: Scene, settings: Settings, params: Mapping[str, Any]) -> None:
        space = pymunk.Space()
        space.iterations = settings.iterations
        space.collision_slop = float(params["collision_slop"])
        space.collision_bias = float(params["collision_bias"])
        space.collision_persistence = int(params["collision_persistence"])
        space.damping = float(params["damping"])
        space.gravity = (0.0, -float(scene.gravity))
        ground_half_width = _ground_half_width(scene)
        mat = material(scene)
        self.bodies: list[pymunk.Body] = []
        self.shapes: list[pymunk.Shape] = []
        for i, sb in enumerate(scene.bodies):
            if isinstance(sb.shape, Ground):
                body = space.static_body
            else:
                k = radius_of_gyration(sb)
                body = pymunk.Body(sb.mass, sb.mass * k * k)
                space.add(body)
            shape = _make_shape(body, sb.shape, ground_half_width)
            shape.elasticity = mat.elasticity[i]
            shape.friction = mat.friction[i]
            space.add(shape)
            self.bodies.append(body)
            self.shapes.append(shape)
        self.space = space
        self.space_ptr = space._space
        self.free = [i for i, sb in enumerate(scene.bodies) if not isinstance(sb.shape, Ground)]
        """Indices (scene order) of the free bodies: their state is recorded each contact step."""
        self.body_ptrs = [b._body for b in self.bodies]
        self._pair = tuple(s._shape for s in sorted(self.shapes, key=lambda s: _SHAPE_ORDER[type(s)]))
        self.body0_id = int(_ffi.cast("uintptr_t", _cp.cpBodyGetUserData(self.body_ptrs[0])))
        """Chipmunk user data of scene body 0 (pymunk's ``Body.id``), as the batch reader writes it."""
        self.probe = _Records(_PROBE_FIELDS)
        self.arb = _Records(_ARB_FIELDS)
        self.body = _Records(_BODY_FIELDS)
        self.used = False
        """True once a replay has stepped this Space (it then needs :meth:`reset`)."""

    def reset(self) -> None:
        """Make a used Space behave as a fresh one. Chipmunk keeps a separated
        contact's arbiter cached for ``collision_persistence`` steps, and a new
        contact of the same pair would inherit its accumulated impulses
        (``cpArbiterUpdate`` copies ``jnAcc``, ``jtAcc``): removing and re-adding
        the free bodies' shapes, in their original order, drops the arbiter
        (``cpSpaceFilterArbiters``). ``cpBodyUpdatePosition`` with dt = 0 clears the
        bias velocities position recovery may have left, without moving the body."""
        sp = self.space_ptr
        shapes = [self.shapes[i]._shape for i in self.free]
        for shape in shapes:
            _cp.cpSpaceRemoveShape(sp, shape)
        for shape in shapes:
            _cp.cpSpaceAddShape(sp, shape)
        for i in self.free:
            _cp.cpBodyUpdatePosition(self.body_ptrs[i], 0.0)
        self.probe.clear()
        self.arb.clear()
        self.body.clear()

    def place(self, scene: Scene, advance: float) -> None:
        """Put each free body at its scene pose moved along its own motion by ``advance`` s."""
        for i in self.free:
            sb, ptr = scene.bodies[i], self.body_ptrs[i]
            _cp.cpBodySetPosition(
                ptr, (sb.position[0] + sb.velocity[0] * advance, sb.position[1] + sb.velocity[1] * advance)
            )
            _cp.cpBodySetAngle(ptr, sb.angle + sb.omega * advance)
            _cp.cpBodySetVelocity(ptr, sb.velocity)
            _cp.cpBodySetAngularVelocity(ptr, sb.omega)
        for i in self.free:
            _cp.cpSpaceReindexShapesForBody(self.space_ptr, self.body_ptrs[i])

    def overlap(self) -> float:
        """Deepest overlap of the two shapes at their current poses, m (<= 0 when apart)."""
        # Shape.shapes_collide of pymunk 7.4 asserts when the shapes are apart
        # (count 0), so the Chipmunk call behind it is used directly, with the
        # shapes in Chipmunk's own order (circle, segment, poly): in the other
        # order the distance comes back with the wrong sign.
        cps = _cp.cpShapesCollide(*self._pair)
        if cps.count == 0:
            return -math.inf
        return max(-cps.points[i].distance for i in range(cps.count))


def _time_of_first_overlap(world: _World, scene: Scene, depth: float, dt: float) -> float:
    """Time, s from the scene pose along the bodies' own motion, at which the
    shapes overlap by ``depth`` m (found by probing Chipmunk's own collision
    test; negative times would mean the scene starts overlapping)."""
    h = 1e-6 * dt
    for _ in range(60):
        world.place(scene, h)
        d1 = world.overlap()
        world.place(scene, 2.0 * h)
        d2 = world.overlap()
        if math.isfinite(d1) and math.isfinite(d2) and d2 > d1 >= 0.0:
            rate = (d2 - d1) / h
            return h + (depth - d1) / rate
        h *= 2.0
    raise EngineError("no contact: the scene's bodies do not approach within the probe horizon", category="no-contact")


def _velocity_at(state: list[float], at: int | None, px: float, py: float) -> tuple[float, float]:
    """Velocity of the material point at world point (px, py) of the body whose
    record starts at ``state[at]`` (None: the ground), m/s."""
    if at is None:
        return 0.0, 0.0
    vx, vy, w = state[at + _V], state[at + _V + 1], state[at + _W]
    rx, ry = px - state[at + _P], py - state[at + _P + 1]
    return vx - w * ry, vy + w * rx


def _mean_points(arb: list[float], a: int, npts: int, nx: float, ny: float) -> tuple[float, float, float, float, float]:
    """Mean contact points on the two shapes of the arbiter record at ``arb[a]``
    and the deepest overlap, m; distance of a point pair = dot(point on b - point
    on a, normal)."""
    ax = ay = bx = by = depth = 0.0
    for i in range(npts):
        pax, pay, pbx, pby = arb[a + _PA[i]], arb[a + _PA[i] + 1], arb[a + _PB[i]], arb[a + _PB[i] + 1]
        ax += pax
        ay += pay
        bx += pbx
        by += pby
        depth = max(depth, -((pbx - pax) * nx + (pby - pay) * ny))
    c = 1.0 / max(npts, 1)
    return ax * c, ay * c, bx * c, by * c, depth


def _reversed_first_normal(nx: float, ny: float, on1: bool) -> str | None:
    """How the first contact shows tunnelling, or None: the normal into body 1
    (from the arbiter's normal (nx, ny) and whether its first shape is body 1's)
    must be the ground's +y."""
    sgn = 1.0 if on1 else -1.0
    n1x, n1y = -sgn * nx, -sgn * ny
    if n1y < 0.5:
        return f"first contact normal into body 1 is ({n1x:.3g}, {n1y:.3g}), not the ground's +y"
    return None


class PymunkEngine(EngineBase[_World]):
    """pymunk / Chipmunk2D adapter (see the module docstring for the contact model)."""

    name = "pymunk"
    PARAMS = SCHEMA
    LIMITS = Limits(min_size=1e-5, max_size=1e5, min_mass=1e-12, max_mass=1e12, max_speed=1e5)
    """Measured with the accurate preset (docs/engines/pymunk.md): a sliding sphere
    of radius 1e-9..1e5 m, mass 1e-12..1e12 kg, speed 1e-6..1e5 m/s within 2e-16 of
    newton-lcp; a rod 2e-6 m thick is off by 0.65 C0, one 2e-5 m thick within 2e-16."""
    ACCURACY = MappingProxyType(
        {
            "accurate": {"sliding": 1e-11, "sticking": 1e-11},  # measured 4.6e-12, 3.4e-12
            "default": {"sliding": 0.5, "sticking": 0.5},  # measured 0.39, 0.30
        }
    )

    @property
    def version(self) -> str:
        return _VERSION

    def presets(self) -> Mapping[str, Settings]:
        """``default``: pymunk's own Space settings, a 1/60 s step (the step of
        pymunk's examples and tutorial) and bodies started touching;
        ``accurate``: 1e-4 s steps, 1000 iterations, no slop, no position
        recovery, first overlap seen at the scene pose."""
        return MappingProxyType(
            {
                "default": Settings(
                    dt=1.0 / 60.0,
                    iterations=10,
                    max_steps=2000,
                    params=dict(PARAMS),
                    preset="default",
                ),
                "accurate": Settings(
                    dt=1e-4,
                    iterations=1000,
                    max_steps=20000,
                    params={
                        **PARAMS,
                        "collision_slop": 0.0,
                        "collision_bias": 1.0,
                        "lead_in": "exact",
                        "lead_in_depth": 1e-12,
                    },
                    preset="accurate",
                ),
            }
        )

    def sweep(self) -> tuple[Settings, ...]:
        """The settings ladder: pymunk's defaults over the time steps of
        :data:`~impactbench.engine_api.SWEEP_DTS`; iterations 1-100 and each of
        slop and bias at 1 ms; and the no-recovery, exact-lead-in recipe over the
        time steps (18 settings)."""
        base = self.presets()["default"]
        exact = {"collision_slop": 0.0, "collision_bias": 1.0, "lead_in": "exact", "lead_in_depth": 1e-12}
        return (
            *(sweep_rung(base, dt=dt) for dt in SWEEP_DTS),
            *(sweep_rung(base, dt=1e-3, iterations=n) for n in (1, 3, 30, 100)),
            *(sweep_rung(base, dt=1e-3, collision_slop=slop) for slop in (0.0, 1e-3, 1e-2)),
            *(sweep_rung(base, dt=1e-3, collision_bias=bias) for bias in (0.1, 1.0)),
            *(sweep_rung(base, dt=dt, iterations=100, **exact) for dt in (1.0 / 60.0, 1e-3, 1e-4, 1e-5)),
        )

    def bare_loop(self, world: _World, settings: Settings, steps: int) -> float:
        """``steps`` bare ``cpSpaceStep`` calls, s."""
        step, ptr, dt = _cp.cpSpaceStep, world.space_ptr, settings.dt
        t0 = time.perf_counter()
        for _ in range(steps):
            step(ptr, dt)
        return time.perf_counter() - t0

    def family(self, scene: Scene, settings: Settings, params: Mapping[str, Any]) -> Hashable:
        return _family(scene, settings, params)

    def build(self, scene: Scene, settings: Settings, params: Mapping[str, Any]) -> _World:
        return _World(scene, settings, params)

    def reset(self, world: _World, scene: Scene, settings: Settings, params: Mapping[str, Any]) -> None:
        """Drop a used Space's cached arbiter, then pose the bodies (for the exact
        lead-in, one step before the first overlap of ``lead_in_depth``)."""
        if world.used:
            world.reset()
        world.used = True
        if params["lead_in"] == "exact":
            t_hit = _time_of_first_overlap(world, scene, float(params["lead_in_depth"]), settings.dt)
            world.place(scene, t_hit - settings.dt)
        else:
            world.place(scene, 0.0)

    def run(self, world: _World, scene: Scene, settings: Settings, params: Mapping[str, Any]) -> Trace:
        """Step until separation, appending raw C records while in contact; the
        contact frame, impulses, slip and depth are derived after the loop."""
        index1 = contact_pair(scene)[0]
        kinds = [isinstance(b.shape, Ground) for b in scene.bodies]
        ground = any(kinds)
        free_ptr = world.body_ptrs[kinds.index(False)] if ground else None
        movers = [world.body_ptrs[i] for i in world.free]
        mover0 = movers[0]
        mover1 = movers[1] if len(movers) > 1 else None
        step = _cp.cpSpaceStep
        each_arbiter = _cp.cpSpaceEachCachedArbiter
        reader = _ARBITER_READER
        push_body = _cp.pmSpaceBodyGetIteratorFuncBatched
        space_ptr = world.space_ptr
        probe_data, probe_ints = world.probe.data, world.probe.ints
        arb_data, arb_floats, arb_ints = world.arb.data, world.arb.floats, world.arb.ints
        body_data = world.body.data
        records = 0
        peak = 0.0
        contact_steps = quiet = 0
        sep_steps = int(params["separation_steps"])
        max_steps = settings.max_steps
        dt = settings.dt
        steps = 0
        separated = False
        through: str | None = None
        t1 = time.perf_counter()
        # The loop steps Chipmunk directly (pymunk's Space.step adds only Python
        # bookkeeping for deferred adds/removes and post-step callbacks, unused
        # here) and, while a contact lasts, appends raw records in C.
        while steps < max_steps:
            step(space_ptr, dt)
            steps += 1
            # Contact count of the pair's cached arbiter, if any (0: separated).
            each_arbiter(space_ptr, reader, probe_data)
            touching = False
            if probe_ints.num:
                probe_ints.num = 0
                touching = probe_ints.arr[0] != 0
            if touching:
                each_arbiter(space_ptr, reader, arb_data)
                push_body(mover0, body_data)
                if mover1 is not None:
                    push_body(mover1, body_data)
                f = arb_floats.arr
                k = records * _ARB_STRIDE + _J
                size = math.hypot(f[k], f[k + 1])
                if records == 0 and ground:
                    first_is_0 = arb_ints.arr[_BODY_A] == world.body0_id
                    through = _reversed_first_normal(f[_N], f[_N + 1], first_is_0 == (index1 == 0))
                    if through is not None:
                        break
                records += 1
                if size > peak:
                    peak = size
                if size > _QUIET * peak:
                    contact_steps += 1
                    quiet = 0
                    continue
            elif contact_steps == 0 and free_ptr is not None:
                y = _cp.cpBodyGetPosition(free_ptr).y
                if y < 0.0:
                    through = f"the body passed below the ground (y = {y:.3g} m) without a contact in step {steps}"
                    break
            if contact_steps:
                quiet += 1
                if quiet >= sep_steps:
                    separated = True
                    break
        wall_s = time.perf_counter() - t1
        trace, residual = _read_records(world, scene, records, index1)
        if through is None and free_ptr is not None and _cp.cpBodyGetPosition(free_ptr).y < 0.0:
            through = f"the body's centre ended below the ground (y = {_cp.cpBodyGetPosition(free_ptr).y:.3g} m)"
        trace.steps, trace.wall_s, trace.separated, trace.passed_through = steps, wall_s, separated, through
        trace.contact_steps = contact_steps
        _add_notes(trace, scene, settings, params, residual)
        return trace


def _read_records(world: _World, scene: Scene, records: int, index1: int) -> tuple[Trace, float]:
    """The trace of a replay from the C records of its contact steps: arbiter
    (impulse on its first body, normal from its first shape to its second, up
    to two contact points on each shape) and the free bodies' state after the
    step; steps, timing and separation are filled in by the caller. Also the
    first impulse step's miss of Newton's ``-e*C0``, m/s."""
    arb = world.arb.values()
    ints = _ffi.unpack(world.arb.ints.arr, records * _ARB_INTS)
    movers_state = world.body.values()
    per_step = len(world.free) * _BODY_STRIDE
    # Where body 1's and body 2's states sit in a step's body records (None: the ground).
    slot = {i: j * _BODY_STRIDE for j, i in enumerate(world.free)}
    slot1, slot2 = slot.get(index1), slot.get(1 - index1)
    sb1, sb2 = scene.bodies[index1], scene.bodies[1 - index1]
    slip: list[float] = []
    path: list[tuple[float, float]] = []
    jn_total = jt_total = 0.0
    max_depth = 0.0
    first_depth: float | None = None
    c0 = residual = 0.0
    most_points = 0
    peak = 0.0
    body0_id = world.body0_id
    for r in range(records):
        a = r * _ARB_STRIDE
        first_is_0 = ints[r * _ARB_INTS + _BODY_A] == body0_id
        npts = ints[r * _ARB_INTS + _COUNT]
        jx, jy, nx, ny = arb[a + _J], arb[a + _J + 1], arb[a + _N], arb[a + _N + 1]
        # Contact points (on the first body of cpArbiterGetBodies, then the
        # second); distance = dot(point on b - point on a, normal).
        if npts == 1:
            ax, ay, bx, by = arb[a + _PA[0]], arb[a + _PA[0] + 1], arb[a + _PB[0]], arb[a + _PB[0] + 1]
            distance = (bx - ax) * nx + (by - ay) * ny
            depth = -distance if distance < 0.0 else 0.0
        else:
            ax, ay, bx, by, depth = _mean_points(arb, a, npts, nx, ny)
        on1 = first_is_0 == (index1 == 0)  # the arbiter's first shape is body 1's
        sgn = 1.0 if on1 else -1.0
        # Normal into body 1: the arbiter's normal points from its first shape to its second.
        n1x, n1y = -sgn * nx, -sgn * ny
        j1x, j1y = sgn * jx, sgn * jy
        tx, ty = n1y, -n1x
        # Contact points on body 1 and body 2 (Chipmunk's r1, r2 ends).
        p1x, p1y, p2x, p2y = (ax, ay, bx, by) if on1 else (bx, by, ax, ay)
        s = r * per_step
        s1 = None if slot1 is None else s + slot1
        s2 = None if slot2 is None else s + slot2
        if first_depth is None:
            first_depth = depth
            # Slip before the impact, at the first contact points.
            dvx, dvy = _scene_relative(sb1, movers_state, s1, p1x, p1y, sb2, s2, p2x, p2y)
            slip.append(dvx * tx + dvy * ty)
            c0 = -(dvx * n1x + dvy * n1y)
        if depth > max_depth:
            max_depth = depth
        if npts > most_points:
            most_points = npts
        size = math.hypot(jx, jy)
        if size > peak:
            peak = size
        if size > _QUIET * peak:
            jn_total += j1x * n1x + j1y * n1y
            jt_total -= j1x * tx + j1y * ty
            path.append((jt_total, jn_total))
            v1 = _velocity_at(movers_state, s1, p1x, p1y)
            v2 = _velocity_at(movers_state, s2, p2x, p2y)
            slip.append((v1[0] - v2[0]) * tx + (v1[1] - v2[1]) * ty)
            if len(path) == 1 and npts == 1:
                c_after = -((v1[0] - v2[0]) * n1x + (v1[1] - v2[1]) * n1y)
                residual = c_after + scene.e * c0
    states = []
    for sb, ptr in zip(scene.bodies, world.body_ptrs):
        if isinstance(sb.shape, Ground):
            states.append(BodyState(0.0, 0.0, 0.0))
        else:
            v, w = _cp.cpBodyGetVelocity(ptr), _cp.cpBodyGetAngularVelocity(ptr)
            states.append(BodyState(v.x, v.y, w))
    notes = []
    if first_depth is not None and first_depth > 0:
        notes.append(f"first contact seen {first_depth:.3g} m deep")
    if most_points > 1:
        notes.append(f"{most_points} contact points, solved one after the other")
    return Trace(
        bodies=tuple(states),
        slip=np.asarray(slip, dtype=np.float64),
        impulse_path=np.asarray(path, dtype=np.float64).reshape(-1, 2),
        max_penetration=max_depth,
        steps=0,
        wall_s=0.0,
        contact_steps=0,
        separated=False,
        notes=notes,
    ), residual


def _add_notes(trace: Trace, scene: Scene, settings: Settings, params: Mapping[str, Any], residual: float) -> None:
    """pymunk's own distortions seen in this replay, as measured by the trace."""
    notes = trace.notes
    if params["lead_in"] == "touching" and notes and notes[0].startswith("first contact seen"):
        notes[0] += ", one step of motion past the touching pose"
    elif notes and notes[0].startswith("first contact seen"):
        notes.pop(0)
    slip = trace.slip
    scale = max(abs(float(slip[0])) if slip.size else 0.0, *(math.hypot(*b.velocity) for b in scene.bodies))
    if abs(residual) > SLIP_TOLERANCE * scale:
        notes.append(
            f"solver not converged in {settings.iterations} iterations: normal velocity after the "
            f"impact step misses Newton's -e*C0 by {residual:.3g} m/s"
        )
    if trace.contact_steps > 1:
        notes.append(f"impulse spread over {trace.contact_steps} steps")
    if scene.gravity and trace.contact_steps:
        notes.append("gravity acts during the impact steps")


def _scene_relative(
    sb1: SceneBody,
    state: list[float],
    at1: int | None,
    p1x: float,
    p1y: float,
    sb2: SceneBody,
    at2: int | None,
    p2x: float,
    p2y: float,
) -> tuple[float, float]:
    """Velocity of body 1's contact point relative to body 2's before the impact
    (the scene's velocities, lever arms from the recorded positions ``state[at]``),
    world frame, m/s."""

    def vel(sb: SceneBody, at: int | None, px: float, py: float) -> tuple[float, float]:
        if at is None:
            return 0.0, 0.0
        rx, ry = px - state[at + _P], py - state[at + _P + 1]
        return sb.velocity[0] - sb.omega * ry, sb.velocity[1] + sb.omega * rx

    v1, v2 = vel(sb1, at1, p1x, p1y), vel(sb2, at2, p2x, p2y)
    return v1[0] - v2[0], v1[1] - v2[1]
