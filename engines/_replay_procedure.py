"""The replay procedure of the Box2D, DART and Drake adapters.

An adapter supplies a world (:class:`World`: place the free bodies, step, read
their states and the contact); this module runs the impact on it and turns
the trace into a :class:`Replay`: the contact frame, the impulses (from the
momentum of body 1, which no other force changes during an impact without
gravity), the slip history, the regime, and the notes.

Seed symbols: ``S`` slip velocity (eq. 11), ``I_N``, ``I_F`` normal and
friction impulse on body 1 (eq. 1; friction acts on body 1 as -I_F along the
tangent). Contact frame: normal ``n`` into body 1, tangent ``t = (n_y, -n_x)``.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from impactbench.engine_api import BodyState, EngineError, Replay, Settings, regime_from_slip
from impactbench.scene import Ground, Scene, contact

__all__ = ["COMMON_PARAMS", "ContactPoint", "State", "World", "check_params", "replay_on"]

State = tuple[float, float, float, float, float, float]
"""One free body: x, y (m), angle (rad), u, v (m/s), omega (rad/s), world frame."""


@dataclass(frozen=True, slots=True)
class ContactPoint:
    """The engine's contact after a step: point (world, m), unit normal into the
    scene's body 1 of the contact, and overlap depth (m, >= 0 overlapping)."""

    x: float
    y: float
    nx: float
    ny: float
    depth: float


class World(Protocol):
    """An engine world holding one scene's bodies (engine objects stay inside)."""

    def place(self, states: list[State]) -> None:
        """Set pose and velocity of each free body (scene order of the free bodies)."""
        ...

    def step(self) -> None:
        """Advance one time step."""
        ...

    def states(self) -> list[State]:
        """Pose and velocity of each free body after the last step."""
        ...

    def contact(self) -> ContactPoint | None:
        """The deepest contact between the two bodies now, or None when they do not touch."""
        ...


COMMON_PARAMS: Mapping[str, Any] = {
    "lead_in": "touching",
    "lead_in_depth": 1e-9,
    "separation_steps": 2,
    "slip_tolerance": 1e-3,
}
"""Procedure knobs every adapter accepts: ``lead_in`` ``"touching"`` (start at the
scene pose, so the first contact is seen one step of motion deep) or ``"exact"``
(start one step of motion back and ``lead_in_depth`` m deeper along the normal,
so the contact is first seen at the scene pose); ``separation_steps`` (steps
without impulse that end the impact); ``slip_tolerance`` (fraction of the
approach speed below which slip counts as zero)."""

Rule = Callable[[Any], bool]


def check_params(
    engine: str, params: Mapping[str, Any], defaults: Mapping[str, Any], rules: Mapping[str, tuple[Rule, str]]
) -> dict[str, Any]:
    """``params`` over ``defaults``; ValueError naming an unknown key or a value
    that breaks its rule (``rules[key] = (test, "what it must be")``)."""
    unknown = sorted(set(params) - set(defaults))
    if unknown:
        raise ValueError(f"Settings.params: unknown {engine} keys {unknown}; accepted: {', '.join(defaults)}")
    merged = {**defaults, **params}
    checks: dict[str, tuple[Rule, str]] = {
        "lead_in": (lambda v: v in ("touching", "exact"), "'touching' or 'exact'"),
        "lead_in_depth": (_non_negative, "a finite number >= 0"),
        "separation_steps": (lambda v: isinstance(v, int) and not isinstance(v, bool) and v >= 1, "an integer >= 1"),
        "slip_tolerance": (_non_negative, "a finite number >= 0"),
        **rules,
    }
    for key, (test, what) in checks.items():
        if key in merged and not test(merged[key]):
            raise ValueError(f"Settings.params.{key} must be {what}, got {merged[key]!r}")
    return merged


def _non_negative(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value) and value >= 0


def check_scene(scene: Scene) -> tuple[int, ...]:
    """Indices of the scene's free bodies; ValueError for a scene the procedure cannot play."""
    if len(scene.bodies) != 2:
        raise ValueError(f"scene.bodies must hold two bodies, got {len(scene.bodies)}")
    free = tuple(i for i, b in enumerate(scene.bodies) if not isinstance(b.shape, Ground))
    if not free:
        raise ValueError("scene.bodies: at most one body may be the ground")
    for i in free:
        b = scene.bodies[i]
        values = (*b.position, *b.velocity, b.angle, b.omega, b.mass)
        if not all(math.isfinite(q) for q in values) or not b.mass > 0:
            raise ValueError(f"scene.bodies[{i}]: pose, velocity and mass must be finite (mass > 0)")
    return free


def index1(scene: Scene) -> int:
    """The contact's body 1 (the normal points into it): the free body of a
    ground scene, else ``scene.bodies[0]`` (the rule of :func:`impactbench.scene.contact`)."""
    return 1 if isinstance(scene.bodies[0].shape, Ground) else 0


def start_states(scene: Scene, free: tuple[int, ...], params: Mapping[str, Any], dt: float) -> list[State]:
    """Initial states of the free bodies for the lead-in of ``params``."""
    states = [
        (*scene.bodies[i].position, scene.bodies[i].angle, *scene.bodies[i].velocity, scene.bodies[i].omega)
        for i in free
    ]
    if params["lead_in"] != "exact":
        return [tuple(float(q) for q in s) for s in states]  # type: ignore[misc]
    try:
        where = contact(scene)
    except ValueError:
        return [tuple(float(q) for q in s) for s in states]  # type: ignore[misc]
    depth = float(params["lead_in_depth"])
    out: list[State] = []
    for i, (x, y, a, u, v, w) in zip(free, states):
        if i == where.index1:
            x, y = x - depth * where.normal[0], y - depth * where.normal[1]
        out.append((x - u * dt, y - v * dt, a - w * dt, u, v, w))
    return out


def run(world: World, scene: Scene, settings: Settings, params: Mapping[str, Any], free: tuple[int, ...]) -> Trace:
    """Step ``world`` from its placed state until the bodies separate; the trace of the contact steps.

    A step is an impulse step when the contact changed body 1's momentum
    (beyond gravity) by more than 1e-12 of the largest change so far. The
    impact ends after ``separation_steps`` steps without impulse.
    """
    one = free.index(index1(scene))
    mass = scene.bodies[free[one]].mass
    g_dt = scene.gravity * settings.dt
    ground = len(free) == 1
    before = world.states()
    trace = Trace(before=before)
    peak = 0.0
    quiet = 0
    steps = 0
    while True:
        if steps >= settings.max_steps:
            if not trace.impulses:
                raise EngineError(f"no contact within max_steps {settings.max_steps}", category="no-contact")
            raise EngineError(
                f"no separation within max_steps {settings.max_steps} ({len(trace.impulses)} steps with impulse)",
                category="no-separation",
            )
        world.step()
        steps += 1
        after = world.states()
        b0, b1 = before[one], after[one]
        jx, jy = mass * (b1[3] - b0[3]), mass * (b1[4] - b0[4] + g_dt)
        size = math.hypot(jx, jy)
        if not math.isfinite(size):
            raise EngineError(f"non-finite state after {steps} steps", category="nan")
        peak = max(peak, size)
        if size > 1e-12 * peak and size > 0.0:
            point = world.contact()
            # Pose where the impulse acted (before the step), velocity after it.
            trace.add([(*b[:3], *a[3:]) for b, a in zip(before, after)], (jx, jy), point)  # type: ignore[misc]
            quiet = 0
        else:
            if ground and not trace.impulses and after[0][1] < 0.0:
                raise EngineError(
                    f"tunnelling: the body passed below the ground (y = {after[0][1]:.3g} m) without a contact",
                    category="tunnelled",
                )
            if trace.impulses:
                quiet += 1
                if quiet >= int(params["separation_steps"]):
                    break
        before = after
    trace.steps = steps
    trace.final = after
    return trace


@dataclass(slots=True)
class Trace:
    """What the stepping loop saw: states before; for each impulse step the pose
    before it with the velocity after it; the states at the end."""

    before: list[State]
    states: list[list[State]] = None  # type: ignore[assignment]
    impulses: list[tuple[float, float]] = None  # type: ignore[assignment]
    points: list[ContactPoint | None] = None  # type: ignore[assignment]
    steps: int = 0
    final: list[State] = None  # type: ignore[assignment]

    def __post_init__(self) -> None:
        self.states, self.impulses, self.points = [], [], []

    def add(self, states: list[State], impulse: tuple[float, float], point: ContactPoint | None) -> None:
        self.states.append(states)
        self.impulses.append(impulse)
        self.points.append(point)


def _frame(scene: Scene, first: ContactPoint | None) -> tuple[float, float, float, float]:
    """Contact point and normal into body 1: the scene's (:func:`impactbench.scene.contact`)
    when the scene starts touching, else the engine's first contact."""
    try:
        where = contact(scene)
    except ValueError:
        if first is None:
            raise EngineError(
                "the bodies' momentum changed without a contact the engine reports", category="diverged"
            ) from None
        return first.x, first.y, first.nx, first.ny
    return (*where.point, *where.normal)


def _local(position: tuple[float, float], angle: float, px: float, py: float) -> tuple[float, float]:
    """World point (px, py) in the frame of a body at ``position``, ``angle``, m."""
    c, s = math.cos(angle), math.sin(angle)
    dx, dy = px - position[0], py - position[1]
    return c * dx + s * dy, -s * dx + c * dy


def _slip(
    states: list[State], offsets: list[tuple[float, float]], one: int, two: int | None, tx: float, ty: float
) -> float:
    """Tangential velocity of body 1's contact point relative to body 2's, m/s."""
    vx = vy = 0.0
    for j, sign in ((one, 1.0), (two, -1.0)):
        if j is None:
            continue
        _, _, a, u, v, w = states[j]
        c, s = math.cos(a), math.sin(a)
        lx, ly = offsets[j]
        rx, ry = c * lx - s * ly, s * lx + c * ly
        vx += sign * (u - w * ry)
        vy += sign * (v + w * rx)
    return vx * tx + vy * ty


def replay_on(
    name: str,
    version: str,
    world_for: Callable[[], World],
    scene: Scene,
    settings: Settings,
    params: Mapping[str, Any],
    notes: list[str],
    *,
    build_s: float = 0.0,
    time_scale: float = 1.0,
) -> Replay:
    """Play ``scene`` on a placed-anew world and return the Replay.

    ``world_for()`` gives a world with the free bodies (in scene order) and is
    called after the lead-in states are known; ``time_scale`` is the factor by
    which the world's velocities exceed the scene's (its states are divided by it).
    """
    free = check_scene(scene)
    world = world_for()
    t0 = time.perf_counter()
    world.place([_scaled(s, time_scale) for s in start_states(scene, free, params, settings.dt)])
    trace = run(_Unscaled(world, time_scale) if time_scale != 1.0 else world, scene, settings, params, free)
    wall_s = time.perf_counter() - t0
    return _replay(name, version, scene, settings, params, free, trace, notes, wall_s, build_s)


def _scaled(state: State, k: float) -> State:
    x, y, a, u, v, w = state
    return (x, y, a, u * k, v * k, w * k)


class _Unscaled:
    """A world seen in scene units: its velocities divided by ``k``."""

    def __init__(self, world: World, k: float) -> None:
        self.world, self.k = world, k

    def place(self, states: list[State]) -> None:  # pragma: no cover - placed before wrapping
        self.world.place([_scaled(s, self.k) for s in states])

    def step(self) -> None:
        self.world.step()

    def states(self) -> list[State]:
        return [_scaled(s, 1.0 / self.k) for s in self.world.states()]

    def contact(self) -> ContactPoint | None:
        return self.world.contact()


def _replay(
    name: str,
    version: str,
    scene: Scene,
    settings: Settings,
    params: Mapping[str, Any],
    free: tuple[int, ...],
    trace: Trace,
    notes: list[str],
    wall_s: float,
    build_s: float,
) -> Replay:
    one = free.index(index1(scene))
    two = None if len(free) == 1 else 1 - one
    px, py, nx, ny = _frame(scene, next((p for p in trace.points if p is not None), None))
    tx, ty = ny, -nx
    sb = [scene.bodies[i] for i in free]
    # Slip at the contact's material points of bodies 1 and 2 (fixed in each body
    # at the scene pose), so it is the seed's S whatever point the engine reports.
    offsets = [_local(b.position, b.angle, px, py) for b in sb]
    pre = [(*b.position, b.angle, *b.velocity, b.omega) for b in sb]
    slip = [_slip(pre, offsets, one, two, tx, ty)]
    path = np.zeros((len(trace.impulses), 2))
    i_n = i_f = depth = 0.0
    for k, (states, (jx, jy), point) in enumerate(zip(trace.states, trace.impulses, trace.points)):
        slip.append(_slip(states, offsets, one, two, tx, ty))
        i_n += jx * nx + jy * ny
        i_f -= jx * tx + jy * ty
        path[k] = (i_f, i_n)
        if point is not None:
            depth = max(depth, point.depth)
    bodies = [BodyState(0.0, 0.0, 0.0), BodyState(0.0, 0.0, 0.0)]
    for j, i in enumerate(free):
        x, y, _, u, v, w = trace.final[j]
        if not all(math.isfinite(q) for q in (x, y, u, v, w)):
            raise EngineError(f"non-finite state after {trace.steps} steps", category="nan")
        if two is None and y < 0.0:
            raise EngineError(
                f"tunnelling: the body's centre ended below the ground (y = {y:.3g} m)", category="tunnelled"
            )
        bodies[i] = BodyState(u, v, w)
    slip_arr = np.asarray(slip, dtype=np.float64)
    speeds = [math.hypot(*b.velocity) for b in sb]
    scale = max([abs(slip_arr[0]), *speeds]) or 1.0
    regime = regime_from_slip(slip_arr, tolerance=float(params["slip_tolerance"]) * scale)
    notes = list(notes)
    if scene.mu_static is not None and scene.mu_static != scene.mu:
        notes.append(f"one friction coefficient: mu_static {scene.mu_static} ignored, mu {scene.mu} used")
    first = next((p for p in trace.points if p is not None), None)
    if params["lead_in"] == "touching" and first is not None and first.depth > 0:
        notes.append(f"contact seen {first.depth:.3g} m deep after the first impulse step")
    if len(trace.impulses) > 1:
        notes.append(f"impulse spread over {len(trace.impulses)} steps")
    if scene.gravity:
        notes.append("gravity acts during the impact steps")
    return Replay(
        engine=name,
        version=version,
        settings=settings,
        bodies=tuple(bodies),
        impulse_normal=i_n,
        impulse_tangent=i_f,
        slip=slip_arr,
        regime=regime,
        max_penetration=depth,
        steps=trace.steps,
        wall_s=wall_s,
        build_s=build_s,
        notes=tuple(notes),
        impulse_path=path,
    )
