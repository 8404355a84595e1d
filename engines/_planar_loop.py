"""The stepping loop and readout of the Box2D, DART and Drake adapters.

Each of these adapters supplies a world (:class:`World`: place the free bodies,
step, read their states and the contact) and hands it to :func:`run_world`,
which steps it until the bodies separate and returns the harness's
:class:`~impactbench.engine_api.Trace`:

- impulses from the momentum of body 1 (no other force changes it during an
  impact without gravity; with gravity, ``m g dt`` per step is taken off), so
  no engine's own impulse bookkeeping (warm starts, sub-steps) is needed;
- the slip ``S`` (eq. 11) of the scene contact's material points: the points of
  bodies 1 and 2 at the contact of :func:`impactbench.scene.contact`, fixed in
  each body, evaluated at the pose where a step's impulse acted (its start)
  with the velocities after it, so it is the seed's ``S`` whatever point the
  engine reports;
- the deepest overlap the engine reports.

Seed symbols: ``I_N``, ``I_F`` normal and friction impulse on body 1 (eq. 1:
friction acts on body 1 as -I_F along the tangent). Contact frame: normal
``n`` into body 1, tangent ``t = (n_y, -n_x)``.
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from impactbench.engine_api import (
    SEPARATED_STEPS,
    BodyState,
    EngineError,
    Param,
    Settings,
    Trace,
    choice,
    contact_pair,
    number,
)
from impactbench.scene import Contact, Ground, Scene, contact

__all__ = [
    "LOOP_PARAMS",
    "ContactPoint",
    "State",
    "World",
    "free_bodies",
    "run_world",
    "scene_contact",
    "start_states",
]

State = tuple[float, float, float, float, float, float]
"""One free body: x, y (m), angle (rad), u, v (m/s), omega (rad/s), world frame, scene units."""


@dataclass(frozen=True, slots=True)
class ContactPoint:
    """The engine's contact now: point (world, m), unit normal into the scene's
    body 1, and overlap depth (m, > 0 overlapping)."""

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
        """Pose and velocity of each free body now."""
        ...

    def contact(self) -> ContactPoint | None:
        """The deepest contact between the two bodies now, or None when they do not touch."""
        ...


LOOP_PARAMS: Mapping[str, Param] = {
    "lead_in": Param(
        "touching",
        *choice("touching", "exact"),
        "'touching': start at the scene pose (contact is seen when the engine counts touching "
        "as contact, else a step of motion deeper); 'exact': start lead_in_depth deeper along "
        "the normal, so that the first step sees the contact at the scene pose",
    ),
    "lead_in_depth": Param(1e-9, *number(0.0), "overlap at which the exact lead-in sees contact, m"),
    "separation_steps": Param(SEPARATED_STEPS, *number(1, integer=True), "steps without impulse that end the impact"),
}
"""The loop's knobs, part of each of the three adapters' schemas."""

_QUIET = 1e-12
"""A step whose momentum change is below this fraction of the largest so far carries no impulse."""


_LAST_CONTACT: list[tuple[Scene, Contact | None]] = []


def scene_contact(scene: Scene) -> Contact | None:
    """:func:`impactbench.scene.contact` of the scene, or None when it does not
    start touching (remembered for the last scene object, which is immutable)."""
    last = _LAST_CONTACT[0] if _LAST_CONTACT else None  # one read: threads may replace it
    if last is not None and last[0] is scene:
        return last[1]
    try:
        where: Contact | None = contact(scene)
    except ValueError:
        where = None
    _LAST_CONTACT[:] = [(scene, where)]
    return where


def free_bodies(scene: Scene) -> tuple[int, ...]:
    """Scene indices of the free bodies."""
    return tuple(i for i, b in enumerate(scene.bodies) if not isinstance(b.shape, Ground))


def start_states(scene: Scene, params: Mapping[str, Any]) -> list[State]:
    """Initial states of the free bodies for the lead-in of ``params``: the scene
    pose, and for the ``exact`` lead-in body 1 moved ``lead_in_depth`` deeper
    along the contact normal (these engines detect contact at the pose a step
    starts from, so the first step then sees it at the scene pose; a scene
    that does not start touching is left as it is)."""
    states: list[State] = [
        (
            float(b.position[0]),
            float(b.position[1]),
            float(b.angle),
            float(b.velocity[0]),
            float(b.velocity[1]),
            float(b.omega),
        )
        for b in (scene.bodies[i] for i in free_bodies(scene))
    ]
    where = scene_contact(scene) if params["lead_in"] == "exact" else None
    if where is None:
        return states
    depth = float(params["lead_in_depth"])
    out: list[State] = []
    for i, (x, y, a, u, v, w) in zip(free_bodies(scene), states):
        if i == where.index1:
            x, y = x - depth * where.normal[0], y - depth * where.normal[1]
        out.append((x, y, a, u, v, w))
    return out


def run_world(world: World, scene: Scene, settings: Settings, params: Mapping[str, Any]) -> Trace:
    """Step a placed ``world`` until the contact has carried no impulse for
    ``separation_steps`` steps after it carried some, or ``settings.max_steps``."""
    free = free_bodies(scene)
    one = free.index(contact_pair(scene)[0])
    mass = scene.bodies[free[one]].mass
    g_dt = scene.gravity * settings.dt
    ground = len(free) == 1
    quiet_needed = int(params["separation_steps"])
    step, states, touching = world.step, world.states, world.contact
    before = states()
    poses: list[list[State]] = []
    impulses: list[tuple[float, float]] = []
    points: list[ContactPoint | None] = []
    peak = 0.0
    quiet = steps = 0
    separated = False
    through: str | None = None
    t0 = time.perf_counter()
    while steps < settings.max_steps:
        step()
        steps += 1
        after = states()
        b0, b1 = before[one], after[one]
        jx, jy = mass * (b1[3] - b0[3]), mass * (b1[4] - b0[4] + g_dt)
        size = math.hypot(jx, jy)
        if not math.isfinite(size):
            break
        if size > peak:
            peak = size
        if size > _QUIET * peak and size > 0.0:
            # The pose where the impulse acted (before the step), the velocity after it.
            poses.append([(*p[:3], *q[3:]) for p, q in zip(before, after)])  # type: ignore[misc]
            impulses.append((jx, jy))
            points.append(touching())
            quiet = 0
        elif impulses:
            quiet += 1
            if quiet >= quiet_needed:
                separated = True
                break
        elif ground and after[0][1] < 0.0:
            through = f"the body passed below the ground (y = {after[0][1]:.3g} m) without a contact in step {steps}"
            break
        before = after
    wall_s = time.perf_counter() - t0
    final = states()
    if through is None and ground and final[0][1] < 0.0:
        through = f"the body's centre ended below the ground (y = {final[0][1]:.3g} m)"
    bodies = [BodyState(0.0, 0.0, 0.0)] * len(scene.bodies)
    for i, (_, _, _, u, v, w) in zip(free, final):
        bodies[i] = BodyState(u, v, w)
    slip, path, depth = _readout(scene, free, one, poses, impulses, points)
    return Trace(
        bodies=tuple(bodies),
        slip=slip,
        impulse_path=path,
        max_penetration=depth,
        steps=steps,
        wall_s=wall_s,
        contact_steps=len(impulses),
        separated=separated,
        passed_through=through,
        notes=_notes(params, points),
    )


def _readout(
    scene: Scene,
    free: tuple[int, ...],
    one: int,
    poses: list[list[State]],
    impulses: list[tuple[float, float]],
    points: list[ContactPoint | None],
) -> tuple[np.ndarray, np.ndarray, float]:
    """Slip history (S0 first), accumulated (I_F, I_N) path and deepest overlap."""
    two = None if len(free) == 1 else 1 - one
    if not impulses:
        return np.zeros(0), np.zeros((0, 2)), 0.0
    px, py, nx, ny = _frame(scene, next((p for p in points if p is not None), None))
    tx, ty = ny, -nx
    bodies = [scene.bodies[i] for i in free]
    offsets = [_local(b.position, b.angle, px, py) for b in bodies]
    pre: list[State] = [(*b.position, b.angle, *b.velocity, b.omega) for b in bodies]  # type: ignore[misc]
    slip = [_slip(pre, offsets, one, two, tx, ty)]
    path = np.zeros((len(impulses), 2))
    i_n = i_f = depth = 0.0
    for k, (states, (jx, jy), point) in enumerate(zip(poses, impulses, points)):
        slip.append(_slip(states, offsets, one, two, tx, ty))
        i_n += jx * nx + jy * ny
        i_f -= jx * tx + jy * ty
        path[k] = (i_f, i_n)
        if point is not None and point.depth > depth:
            depth = point.depth
    return np.asarray(slip, dtype=np.float64), path, depth


def _frame(scene: Scene, first: ContactPoint | None) -> tuple[float, float, float, float]:
    """Contact point and normal into body 1: the scene's when it starts
    touching (:func:`impactbench.scene.contact`), else the engine's first contact."""
    where = scene_contact(scene)
    if where is not None:
        return (*where.point, *where.normal)
    if first is None:
        raise EngineError("the bodies' momentum changed without a contact the engine reports", category="diverged")
    return first.x, first.y, first.nx, first.ny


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


def _notes(params: Mapping[str, Any], points: list[ContactPoint | None]) -> list[str]:
    notes = []
    first = next((p for p in points if p is not None), None)
    if params["lead_in"] == "touching" and first is not None and first.depth > 0:
        notes.append(f"contact seen {first.depth:.3g} m deep after the first impulse step")
    if len(points) > 1:
        notes.append(f"impulse spread over {len(points)} steps")
    return notes
