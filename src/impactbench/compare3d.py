"""A 3-D scene replayed in each engine and scored against the exact answer.

The error is the planar metric's (:mod:`impactbench.metrics`) made
frame-free: the largest, over the free bodies, of the cg velocity error
|dv| and the spin error as a speed, sqrt(dw . J dw / m) (J the body's inertia
tensor about its cg, world axes; the planar k*|d omega|), over the approach
speed C0 (minus the normal component of the contact velocity, m/s).

Engines are named ``name`` (with the preset given to :func:`compare3d`) or
``name:preset`` (that engine's preset, e.g. ``mujoco:default-elliptic``), so
one call can hold an engine under several presets. A planar-only engine
answers :data:`~impactbench.engine3d.PLANAR`.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from impactbench import scene3d as s3
from impactbench.engine3d import PLANAR, Replay3D, spatial_engine
from impactbench.engine_api import EngineError

__all__ = [
    "Answer3D",
    "Comparison3D",
    "Truth3D",
    "approach_speed",
    "compare3d",
    "exact",
    "replay_named",
    "velocity_error3d",
]

Truth3D = Callable[[s3.Scene3D], tuple[s3.State3D, s3.State3D]]
"""The exact post-impact velocities of a scene, scene order."""


def exact(scene: s3.Scene3D) -> tuple[s3.State3D, s3.State3D]:
    """The spatial solver's post-impact velocities (Poisson's law)."""
    from impactbench.spatial import solve_scene

    return solve_scene(scene).bodies


def approach_speed(scene: s3.Scene3D) -> float:
    """C0 of a 3-D scene: the contact points' approach speed along the normal, m/s."""
    where = s3.contact(scene)
    return -float(np.dot(s3.contact_velocity(scene, where), where.normal))


def velocity_error3d(
    scene: s3.Scene3D, got: Sequence[s3.State3D], want: Sequence[s3.State3D], c0: float | None = None
) -> float:
    """Largest cg-velocity or spin-as-speed error of a free body, over C0 (module docstring)."""
    scale = approach_speed(scene) if c0 is None else c0
    worst = 0.0
    for body, a, b in zip(scene.bodies, got, want):
        if body.is_ground:
            continue
        dv = np.subtract(a.velocity, b.velocity)
        dw = np.subtract(a.omega, b.omega)
        rotation = s3.rotation_matrix(body.orientation)
        inertia = (rotation * np.asarray(s3.principal_inertia(body))) @ rotation.T
        spin = math.sqrt(max(float(dw @ inertia @ dw), 0.0) / body.mass)
        worst = max(worst, float(np.linalg.norm(dv)), spin)
    return worst / scale


@dataclass(frozen=True, slots=True)
class Answer3D:
    """One engine's answer: a replay, or why there is none."""

    replay: Replay3D | None
    error: str | None = None
    """The reason (``"planar engine"`` for an engine without 3-D replays)."""
    category: str | None = None
    """The failure category (:data:`~impactbench.engine_api.FAILURE_CATEGORIES`), None for a planar engine."""


def replay_named(label: str, scene: s3.Scene3D, preset: str = "default") -> Answer3D:
    """Replay ``scene`` in the engine ``label`` (``name`` or ``name:preset``)."""
    name, _, own = label.partition(":")
    try:
        adapter = spatial_engine(name)
    except EngineError as error:
        return Answer3D(None, str(error), error.category)
    if adapter is None:
        return Answer3D(None, PLANAR)
    try:
        return Answer3D(adapter.replay3d(scene, own or preset))
    except EngineError as error:
        return Answer3D(None, str(error), error.category)


@dataclass(frozen=True, slots=True)
class Comparison3D:
    """A 3-D scene, its exact answer and each engine's."""

    scene: s3.Scene3D
    truth: Any
    """The spatial solver's outcome (``to_dict()`` gives ``truth`` and ``bodies``)."""
    engines: dict[str, Answer3D]

    def to_dict(self) -> dict[str, Any]:
        """The contract's ``compare SCENE3D --json`` object."""
        truth = self.truth.to_dict()
        states = self.truth.bodies
        engines: dict[str, Any] = {}
        for label, answer in self.engines.items():
            if answer.replay is None:
                engines[label] = {"error": answer.error}
                if answer.category is not None:
                    engines[label]["category"] = answer.category
                continue
            entry = answer.replay.to_dict()
            entry["errors"] = {"velocity": velocity_error3d(self.scene, answer.replay.bodies, states)}
            engines[label] = entry
        return {
            "scene": s3.scene_to_dict(self.scene),
            "truth": {**truth["truth"], "bodies": truth["bodies"]},
            "engines": engines,
        }


def compare3d(scene: s3.Scene3D, engines: Sequence[str], preset: str = "default") -> Comparison3D:
    """Replay ``scene`` in each engine (``name`` or ``name:preset``) against the spatial solver."""
    from impactbench.spatial import solve_scene

    truth = solve_scene(scene)
    return Comparison3D(scene, truth, {label: replay_named(label, scene, preset) for label in engines})
