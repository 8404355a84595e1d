"""The 3-D stepping loop and readout of the DART and Drake 3-D adapters.

Each adapter supplies a world (:class:`World3D`: place the free bodies, step,
read their velocities, orientations and the deepest overlap) and hands it to
:func:`run_spatial`, which steps it until the contact has carried no impulse
for ``separation_steps`` steps and returns the harness's
:class:`~impactbench.engine3d.Trace3D`. As in the planar loop
(``_planar_loop.py``) the impulse is body 1's momentum change (gravity's
``m g dt`` per step taken off), so no engine's own impulse bookkeeping is
needed, and the loop's knobs are the planar ``LOOP_PARAMS``: the ``exact``
lead-in starts body 1 ``lead_in_depth`` deeper along the contact normal, so
that an engine that detects contact at the pose a step starts from sees it
at the scene pose in its first step.

Frames: world (z up), SI units, scene units (an engine that scales time
converts inside its world).
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import replace
from typing import Any, Protocol

import numpy as np

from impactbench import scene3d as s3
from impactbench.engine3d import Trace3D
from impactbench.engine_api import Settings

__all__ = ["REST", "World3D", "free_indices", "run_spatial", "start_bodies"]

REST = s3.State3D((0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
"""The ground's velocity."""
_QUIET = 1e-12
"""A step whose momentum change is below this fraction of the largest so far, or of
body 1's momentum at the scene's largest speed, carries no impulse (rounding)."""


class World3D(Protocol):
    """An engine world holding one 3-D scene's bodies (engine objects stay inside)."""

    def place(self, bodies: Sequence[s3.Body3D]) -> None:
        """Pose and set moving each free body (scene order of the free bodies)."""
        ...

    def step(self) -> None:
        """Advance one time step."""
        ...

    def velocities(self) -> list[s3.State3D]:
        """World velocity and spin of each free body now (scene order of the free bodies)."""
        ...

    def depth(self) -> float | None:
        """The deepest overlap between the two bodies now, m, or None when they do not touch."""
        ...

    def orientations(self) -> list[s3.Quaternion]:
        """Orientation of each free body's scene body frame now, [w, x, y, z] (scene order
        of the free bodies)."""
        ...


def free_indices(scene: s3.Scene3D) -> tuple[int, ...]:
    """Scene indices of the free bodies."""
    return tuple(i for i, b in enumerate(scene.bodies) if not b.is_ground)


def start_bodies(scene: s3.Scene3D, params: Mapping[str, Any]) -> list[s3.Body3D]:
    """The free bodies as the lead-in of ``params`` starts them: the scene pose, and
    for the ``exact`` lead-in body 1 moved ``lead_in_depth`` deeper along the normal."""
    bodies = [scene.bodies[i] for i in free_indices(scene)]
    if params["lead_in"] != "exact":
        return bodies
    where = s3.contact(scene)
    depth = float(params["lead_in_depth"])
    moved = _vec(np.asarray(scene.bodies[where.index1].position) - depth * np.asarray(where.normal))
    return [replace(b, position=moved) if i == where.index1 else b for i, b in zip(free_indices(scene), bodies)]


def _vec(values: Any) -> tuple[float, float, float]:
    return (float(values[0]), float(values[1]), float(values[2]))


def run_spatial(world: World3D, scene: s3.Scene3D, settings: Settings, params: Mapping[str, Any]) -> Trace3D:
    """Step a placed ``world`` until the contact has carried no impulse for
    ``separation_steps`` steps after it carried some, or ``settings.max_steps``."""
    free = free_indices(scene)
    one = free.index(s3.contact(scene).index1)
    mass = scene.bodies[free[one]].mass
    g_dv = np.array([0.0, 0.0, -scene.gravity * settings.dt])
    quiet_needed = int(params["separation_steps"])
    speed = max(max(float(np.linalg.norm(scene.bodies[i].velocity)) for i in free), scene.gravity * settings.dt)
    floor = _QUIET * mass * speed
    before = np.asarray(world.velocities()[one].velocity)
    impulse = np.zeros(3)
    peak = penetration = 0.0
    contact_steps = quiet = steps = 0
    separated = False
    t0 = time.perf_counter()
    while steps < settings.max_steps:
        world.step()
        steps += 1
        after = np.asarray(world.velocities()[one].velocity)
        jump = mass * (after - before - g_dv)
        before = after
        size = float(np.linalg.norm(jump))
        if not math.isfinite(size):
            break
        peak = max(peak, size)
        if size > _QUIET * peak and size > floor:
            impulse += jump
            contact_steps += 1
            quiet = 0
            penetration = max(penetration, world.depth() or 0.0)
        elif contact_steps:
            quiet += 1
            if quiet >= quiet_needed:
                separated = True
                break
    wall = time.perf_counter() - t0
    states = [REST, REST]
    turns = [body.orientation for body in scene.bodies]
    for index, state, turn in zip(free, world.velocities(), world.orientations()):
        states[index] = s3.State3D(_vec(state.velocity), _vec(state.omega))
        turns[index] = turn
    notes = [f"impulse spread over {contact_steps} steps"] if contact_steps > 1 else []
    return Trace3D(
        bodies=(states[0], states[1]),
        impulse=_vec(impulse),
        max_penetration=penetration,
        steps=steps,
        contact_steps=contact_steps,
        separated=separated,
        wall_s=wall,
        notes=notes,
        orientations=(turns[0], turns[1]),
    )
