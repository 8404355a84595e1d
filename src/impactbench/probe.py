"""The rotation probe: how much an engine's friction depends on the direction of slip.

A scene turned by an angle about its contact normal (through the contact
point) is the same impact seen from another side: the exact answer only turns
with it. So each engine replays the scene turned through a set of angles,
each answer is turned back, and its deviation from the answer at the first
angle is the velocity error over C0 of :func:`~impactbench.compare3d.velocity_error3d`.
The spread, the largest deviation over the angles, is zero for an isotropic
friction cone (up to the engine's rounding) and measures the anisotropy of
a pyramidal or boxed one. The exact solver's own spread (``truth_spread``)
shows the rounding floor of the procedure.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from impactbench import scene3d as s3
from impactbench.compare3d import Truth3D, approach_speed, exact, replay_named, velocity_error3d

__all__ = ["DEFAULT_ANGLES", "EngineSpread", "ProbeResult", "probe", "spread_of", "turned_back"]

DEFAULT_ANGLES: tuple[float, ...] = (0.0, 15.0, 30.0, 45.0)
"""Angles of the probe, degrees (a pyramid or box with axes 90 degrees apart
repeats every 90 degrees and is symmetric about 45)."""


def turned_back(states: Sequence[s3.State3D], normal: Sequence[float], degrees: float) -> tuple[s3.State3D, ...]:
    """Velocities and spins turned by ``-degrees`` about ``normal`` (undoing the scene's turn)."""
    half = -0.5 * math.radians(degrees)
    n = np.asarray(normal, dtype=np.float64)
    rotation = s3.rotation_matrix((math.cos(half), *(math.sin(half) * n)))

    def turn(vector: Sequence[float]) -> tuple[float, float, float]:
        x, y, z = rotation @ np.asarray(vector, dtype=np.float64)
        return (float(x), float(y), float(z))

    return tuple(s3.State3D(turn(s.velocity), turn(s.omega)) for s in states)


def spread_of(scene: s3.Scene3D, answers: Sequence[Sequence[s3.State3D]], angles: Sequence[float]) -> tuple[float, ...]:
    """Per angle (degrees): the deviation of the answer to ``scene`` turned by that
    angle, turned back, from the first angle's, over C0."""
    normal, c0 = s3.contact(scene).normal, approach_speed(scene)
    back = [turned_back(states, normal, angle) for states, angle in zip(answers, angles)]
    return tuple(velocity_error3d(scene, b, back[0], c0) for b in back)


@dataclass(frozen=True, slots=True)
class EngineSpread:
    """One engine's probe: its deviation per angle, or why there is none."""

    per_angle: tuple[float, ...]
    error: str | None = None
    category: str | None = None

    @property
    def spread(self) -> float | None:
        return max(self.per_angle) if self.error is None else None

    def to_dict(self) -> dict[str, Any]:
        if self.error is not None:
            out: dict[str, Any] = {"error": self.error}
            if self.category is not None:
                out["category"] = self.category
            return out
        return {"spread": self.spread, "per_angle": list(self.per_angle)}


@dataclass(frozen=True, slots=True)
class ProbeResult:
    """The probe of one scene: angles (degrees), the exact solver's spread, each engine's."""

    scene: str
    angles: tuple[float, ...]
    truth_per_angle: tuple[float, ...]
    engines: dict[str, EngineSpread]

    @property
    def truth_spread(self) -> float:
        return max(self.truth_per_angle)

    def to_dict(self) -> dict[str, Any]:
        """The contract's ``probe --json`` object."""
        return {
            "scene": self.scene,
            "angles": list(self.angles),
            "truth_spread": self.truth_spread,
            "truth_per_angle": list(self.truth_per_angle),
            "engines": {label: spread.to_dict() for label, spread in self.engines.items()},
        }


def _engine_spread(
    label: str, scene: s3.Scene3D, scenes: Sequence[s3.Scene3D], angles: Sequence[float], preset: str
) -> EngineSpread:
    answers = []
    for turned in scenes:
        answer = replay_named(label, turned, preset)
        if answer.replay is None:
            return EngineSpread((), answer.error, answer.category)
        answers.append(answer.replay.bodies)
    return EngineSpread(spread_of(scene, answers, angles))


def probe(
    scene: s3.Scene3D,
    engines: Sequence[str],
    angles: Sequence[float] = DEFAULT_ANGLES,
    preset: str = "default",
    truth: Truth3D = exact,
) -> ProbeResult:
    """Turn ``scene`` about its contact normal through ``angles`` (degrees, at least
    two), replay it in each engine (``name`` or ``name:preset``) and measure the spread."""
    if len(angles) < 2 or not all(math.isfinite(a) for a in angles):
        raise ValueError(f"angles must be at least two finite angles in degrees, got {list(angles)!r}")
    scenes = [s3.rotated_about_normal(scene, math.radians(a)) for a in angles]
    truth_answers = [truth(turned) for turned in scenes]
    return ProbeResult(
        scene=scene.name,
        angles=tuple(float(a) for a in angles),
        truth_per_angle=spread_of(scene, truth_answers, angles),
        engines={label: _engine_spread(label, scene, scenes, angles, preset) for label in engines},
    )
