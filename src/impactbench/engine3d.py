"""The 3-D path of the engine harness: a spatial scene replayed in an engine.

World frame: z up, the ground the half-space z <= 0 (:mod:`impactbench.scene3d`).
Velocities and spins are world vectors, the impulse the world impulse on the
contact's body 1 (N s).

A planar adapter that can also replay 3-D scenes names its 3-D counterpart in
the class attribute ``SPATIAL = "module:Class"`` (a subclass of
:class:`Spatial`); :func:`spatial_engine` finds it and an adapter without one
is planar (:data:`PLANAR`). The 3-D adapter shares the planar adapter's
settings: the same :class:`~impactbench.engine_api.Settings`, schema, presets
(plus variants of its own, e.g. the friction cone) and failure categories.

The procedure mirrors :meth:`~impactbench.engine_api.EngineBase.replay`: the
base checks the scene (one contact point, touching) and the params, times
the build and the loop, and applies the harness's rules to the adapter's
:class:`Trace3D` (NaN, tunnelling, no contact, no separation, energy gain
without gravity); the adapter supplies ``build`` (a fresh world) and ``run``
(the stepping loop until :data:`~impactbench.engine_api.SEPARATED_STEPS` quiet
steps after the contact carried impulse). Worlds are not cached: a 3-D build
costs well under a millisecond for these two-body scenes.
"""

from __future__ import annotations

import abc
import importlib
import math
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, ClassVar

from impactbench import scene3d as s3
from impactbench.engine_api import ENERGY_GAIN, EngineError, Param, Settings, check_params, mu_static_note

__all__ = ["PLANAR", "Replay3D", "Spatial", "Trace3D", "check_trace3d", "spatial_engine"]

PLANAR = "planar engine"
"""The answer of an engine that has no 3-D replay."""


@dataclass(slots=True)
class Trace3D:
    """What a 3-D adapter's stepping loop saw (SI units, world frame, scene body order)."""

    bodies: tuple[s3.State3D, s3.State3D]
    """Velocities when the loop stopped."""
    impulse: tuple[float, float, float]
    """Accumulated contact impulse on the contact's body 1, world, N s."""
    max_penetration: float
    """Deepest overlap seen, m."""
    steps: int
    contact_steps: int
    """Steps with contact impulse."""
    separated: bool
    """True if the loop ended on separation (not on the step budget)."""
    wall_s: float = 0.0
    notes: list[str] = field(default_factory=list)


@dataclass(frozen=True, slots=True)
class Replay3D:
    """One 3-D impact as an engine played it."""

    engine: str
    version: str
    settings: Settings
    bodies: tuple[s3.State3D, s3.State3D]
    """Post-impact velocities, world, scene order (the ground at rest)."""
    impulse: tuple[float, float, float]
    """Accumulated contact impulse on the contact's body 1, world, N s."""
    max_penetration: float
    steps: int
    wall_s: float
    build_s: float
    notes: tuple[str, ...] = ()

    def to_dict(self) -> dict[str, Any]:
        """The contract's per-engine object of ``compare SCENE3D --json`` (without errors)."""
        return {
            "bodies": [{"velocity": list(b.velocity), "omega": list(b.omega)} for b in self.bodies],
            "impulse": list(self.impulse),
            "steps": self.steps,
            "wall_s": self.wall_s,
            "max_penetration": self.max_penetration,
            "settings": self.settings.to_dict(),
            "notes": list(self.notes),
        }


def _smallest_extent(body: s3.Body3D) -> float:
    """Half the body's smallest width, m (what an overlap may not exceed)."""
    shape = body.shape
    if isinstance(shape, s3.Sphere | s3.Capsule | s3.Cylinder):
        return shape.radius
    if isinstance(shape, s3.Box):
        return 0.5 * min(shape.size)
    return math.inf


def check_trace3d(scene: s3.Scene3D, settings: Settings, trace: Trace3D) -> None:
    """Raise EngineError, with its category, when a 3-D trace is no answer (the
    planar :func:`~impactbench.engine_api.check_trace`'s rules; tunnelling is an
    overlap beyond the thinner body's half-width)."""
    values = [q for b in trace.bodies for q in (*b.velocity, *b.omega)]
    if not all(math.isfinite(q) for q in values):
        raise EngineError(f"non-finite velocities after {trace.steps} steps", category="nan")
    depth = min(_smallest_extent(b) for b in scene.bodies)
    if trace.max_penetration > depth:
        raise EngineError(
            f"tunnelling: overlap {trace.max_penetration:.3g} m exceeds the thinner body's half-width {depth:.3g} m",
            category="tunnelled",
        )
    if trace.contact_steps == 0:
        raise EngineError(
            f"no contact within {trace.steps} steps of {settings.dt:g} s: the bodies missed", category="no-contact"
        )
    if not trace.separated:
        raise EngineError(
            f"no separation within max_steps {settings.max_steps} ({trace.contact_steps} steps with impulse)",
            category="no-separation",
        )
    if scene.gravity == 0.0:
        before, after = s3.kinetic_energy(scene), s3.kinetic_energy(scene, trace.bodies)
        if after > before * (1.0 + ENERGY_GAIN):
            raise EngineError(
                f"energy gain: kinetic energy {before:.6g} J before the impact, {after:.6g} J after",
                category="energy-gain",
            )


class Spatial(abc.ABC):
    """A 3-D adapter: the planar adapter's settings, a 3-D world and loop."""

    name: ClassVar[str]
    PARAMS: ClassVar[Mapping[str, Param]]
    """The planar adapter's settings schema (the same knobs, the same rules)."""
    ONE_FRICTION: ClassVar[bool] = True
    """True if the engine has one friction coefficient (``mu_static`` is noted as ignored)."""

    @property
    @abc.abstractmethod
    def version(self) -> str:
        """The engine's version string."""

    @abc.abstractmethod
    def presets(self) -> Mapping[str, Settings]:
        """The planar adapter's presets, plus 3-D variants (documented per adapter)."""

    @abc.abstractmethod
    def build(self, scene: s3.Scene3D, settings: Settings, params: Mapping[str, Any]) -> Any:
        """A fresh world holding the scene's bodies, posed and moving."""

    @abc.abstractmethod
    def run(self, world: Any, scene: s3.Scene3D, settings: Settings, params: Mapping[str, Any]) -> Trace3D:
        """The stepping loop with its readout (the planar rules, 3-D quantities)."""

    def release(self, world: Any) -> None:  # noqa: B027 - optional, like EngineBase.release
        """Free a world's engine resources (optional; nothing by default)."""

    def _common_notes(self, scene: s3.Scene3D) -> list[str]:
        note = mu_static_note(self.name, scene) if self.ONE_FRICTION else None
        return [note] if note else []

    def replay3d(self, scene: s3.Scene3D, settings: Settings | str | None = None) -> Replay3D:
        """Play the scene's impact; ``settings`` a Settings or a preset name (None: ``default``)."""
        if settings is None or isinstance(settings, str):
            name = settings or "default"
            presets = self.presets()
            if name not in presets:
                raise ValueError(f"preset must be one of {', '.join(presets)} for {self.name}, got {name!r}")
            settings = presets[name]
        params = check_params(self.name, self.PARAMS, settings.params)
        s3.contact(scene)  # one point, touching; ValueError naming the field otherwise
        t0 = time.perf_counter()
        world = self.build(scene, settings, params)
        try:
            build_s = time.perf_counter() - t0
            trace = self.run(world, scene, settings, params)
        finally:
            self.release(world)
        check_trace3d(scene, settings, trace)
        return Replay3D(
            engine=self.name,
            version=self.version,
            settings=settings,
            bodies=trace.bodies,
            impulse=trace.impulse,
            max_penetration=max(trace.max_penetration, 0.0),
            steps=trace.steps,
            wall_s=trace.wall_s,
            build_s=build_s,
            notes=tuple(dict.fromkeys([*self._common_notes(scene), *trace.notes])),
        )


def spatial_engine(name: str) -> Spatial | None:
    """The 3-D adapter of the registered engine ``name``, or None for a planar engine
    (ValueError for an unknown name, EngineError "unsupported" for an unavailable one)."""
    from impactbench.engines import get_engine

    planar = get_engine(name)
    target = getattr(type(planar), "SPATIAL", None)
    if target is None:
        return None
    module, _, cls = str(target).partition(":")
    adapter: Spatial = getattr(importlib.import_module(module), cls)()
    return adapter
