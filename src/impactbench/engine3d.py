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

The procedure is the planar replays' own
(:class:`~impactbench.engine_api.Harness`, which
:class:`~impactbench.engine_api.EngineBase` is built on too): the base checks
the params and the scene (one contact point, touching), takes a world from
the cache or builds one, times the build apart from the loop, applies the
one set of rules to the adapter's :class:`Trace3D` (NaN, tunnelling beyond
the thinner body's width along the normal, no contact, no separation,
energy gain without gravity, the end energy at the bodies' end orientations),
maps each body's end spin back to the impact orientation
(:func:`spins_at_impact`) and adds the common notes (deep overlap, an
ignored ``mu_static``). The adapter supplies ``build`` (a fresh world, posed
and moving) and ``run`` (the stepping loop until
:data:`~impactbench.engine_api.SEPARATED_STEPS` quiet steps after the contact
carried impulse), optionally ``release`` (free a world) and ``reset`` (pose a
used world of the same :meth:`Spatial.family` as good as fresh): with
``reset`` its worlds are cached per family, as the planar ones, and a failed
replay leaves no cache behind.
"""

from __future__ import annotations

import abc
import importlib
import math
from collections.abc import Hashable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Any, ClassVar

import numpy as np

from impactbench import scene3d as s3
from impactbench.engine_api import (
    Facts,
    Harness,
    Param,
    Settings,
    apply_rules,
    common_notes,
    mu_static_note,
    world_family,
)

__all__ = [
    "PLANAR",
    "Replay3D",
    "Spatial",
    "Trace3D",
    "check_trace3d",
    "end_orientations",
    "extent_along3d",
    "family_of_bodies3d",
    "half_thickness3d",
    "spatial_engine",
    "spins_at_impact",
    "tunnel_depth3d",
    "with_variants",
]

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
    orientations: tuple[s3.Quaternion, s3.Quaternion] | None = None
    """Orientations when the loop stopped, unit quaternions [w, x, y, z] of the scene's
    body frames (body -> world); None: taken as the scene's (no spin mapped back)."""


def end_orientations(scene: s3.Scene3D, trace: Trace3D) -> tuple[s3.Quaternion, s3.Quaternion]:
    """The bodies' orientations when the trace's loop stopped (the scene's where it has none)."""
    if trace.orientations is None:
        return (scene.bodies[0].orientation, scene.bodies[1].orientation)
    return trace.orientations


def spins_at_impact(scene: s3.Scene3D, trace: Trace3D) -> tuple[s3.State3D, s3.State3D]:
    """The trace's end velocities with each free body's spin mapped back to its scene
    orientation through the conserved world angular momentum
    (:func:`~impactbench.scene3d.spin_at_scene_orientation`: after separation a body moves
    torque-free about its cg, with or without uniform gravity); cg velocities as read."""
    ends = end_orientations(scene, trace)
    states = list(trace.bodies)
    for i, body in enumerate(scene.bodies):
        if not body.is_ground and trace.orientations is not None:
            omega = s3.spin_at_scene_orientation(body, states[i].omega, ends[i])
            states[i] = s3.State3D(states[i].velocity, omega)
    return (states[0], states[1])


@dataclass(frozen=True, slots=True)
class Replay3D:
    """One 3-D impact as an engine played it.

    ``bodies`` are the velocities at the end of the stepping loop with the post-impact
    spin mapped back to the impact orientation through the conserved angular momentum:
    a body whose principal moments differ precesses torque-free between separation and
    the loop's end, which turns its world spin while its world angular momentum
    L = R I R^T omega stays; R0 I^-1 R0^T L (R0 the scene orientation) is the spin the
    ground truth's post-impact state is compared with."""

    engine: str
    version: str
    settings: Settings
    bodies: tuple[s3.State3D, s3.State3D]
    """Post-impact velocities, world, scene order (the ground at rest), spins at the
    scene orientation (class docstring)."""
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


def half_thickness3d(body: s3.Body3D) -> float:
    """Half the thinnest size of a body's shape, m (inf for the ground): a sphere's or
    capsule's radius, half a box's smallest edge, a cylinder's radius or half length."""
    shape = body.shape
    if isinstance(shape, s3.Sphere | s3.Capsule):
        return shape.radius
    if isinstance(shape, s3.Box):
        return 0.5 * min(shape.size)
    if isinstance(shape, s3.Cylinder):
        return min(shape.radius, 0.5 * shape.length)
    return math.inf


def extent_along3d(body: s3.Body3D, normal: Sequence[float]) -> float:
    """Width of a body's shape along the unit vector ``normal`` (world) at its scene pose, m
    (inf for the ground): the overlap at which it lies wholly inside the other body."""
    shape = body.shape
    if isinstance(shape, s3.Ground):
        return math.inf
    if isinstance(shape, s3.Sphere):
        return 2.0 * shape.radius
    along = np.abs(s3.rotation_matrix(body.orientation).T @ np.asarray(normal, dtype=np.float64))
    if isinstance(shape, s3.Box):
        return float(np.dot(shape.size, along))
    if isinstance(shape, s3.Capsule):
        return shape.length * float(along[0]) + 2.0 * shape.radius
    return shape.length * float(along[0]) + 2.0 * shape.radius * math.sqrt(max(1.0 - float(along[0]) ** 2, 0.0))


def tunnel_depth3d(scene: s3.Scene3D) -> float:
    """The overlap, m, beyond which a 3-D replay has tunnelled: the smaller of the two
    bodies' widths along the contact normal (the planar
    :func:`~impactbench.engine_api.tunnel_depth`'s rule)."""
    normal = s3.contact(scene).normal
    return min(extent_along3d(b, normal) for b in scene.bodies)


def family_of_bodies3d(scene: s3.Scene3D) -> tuple[Any, ...]:
    """Shape, mass and principal moments of each body (what a world's bodies are made of)."""
    return tuple((b.shape, None if b.is_ground else (float(b.mass), s3.principal_inertia(b))) for b in scene.bodies)


def check_trace3d(scene: s3.Scene3D, settings: Settings, trace: Trace3D, facts: Facts | None = None) -> None:
    """Raise EngineError, with its category, when a 3-D trace is no answer (the planar
    rules, :func:`~impactbench.engine_api.apply_rules`; the overlap limit is
    :func:`tunnel_depth3d`)."""

    def energies() -> tuple[float, float]:
        before = s3.kinetic_energy(scene) if facts is None else facts.energy
        return before, s3.kinetic_energy(scene, trace.bodies, end_orientations(scene, trace))

    apply_rules(
        trace,
        settings,
        finite=math.isfinite(sum(q for b in trace.bodies for q in (*b.velocity, *b.omega))),
        depth=tunnel_depth3d(scene) if facts is None else facts.tunnel_depth,
        gravity=scene.gravity,
        energies=energies,
    )


def with_variants(
    presets: Mapping[str, Settings], variants: Sequence[tuple[str, str, Mapping[str, Any]]]
) -> dict[str, Settings]:
    """``presets`` plus, for each ``(base, name, params)``, preset ``base`` with ``params``
    laid over its own, named ``name``: how a 3-D adapter adds its variants to the planar presets."""
    out = dict(presets)
    for base, name, params in variants:
        settings = presets[base]
        out[name] = replace(settings, params={**settings.params, **params}, preset=name)
    return out


class Spatial(Harness[s3.Scene3D, Trace3D, Any, Replay3D]):
    """A 3-D adapter: the planar adapter's settings, a 3-D world and loop, on the
    planar replays' procedure (:class:`~impactbench.engine_api.Harness`)."""

    name: ClassVar[str]
    PARAMS: ClassVar[Mapping[str, Param]]
    """The planar adapter's settings schema (the same knobs, the same rules)."""
    EXPLICIT_PRESETS: ClassVar[tuple[str, ...]] = ()
    """Presets the benchmark runs only when named (``bench --presets``), not as a
    3-D variant ``P-*`` of a chosen preset ``P`` (too costly for every sample)."""

    @abc.abstractmethod
    def presets(self) -> Mapping[str, Settings]:
        """The planar adapter's presets, plus 3-D variants (documented per adapter)."""

    @abc.abstractmethod
    def build(self, scene: s3.Scene3D, settings: Settings, params: Mapping[str, Any]) -> Any:
        """A fresh world holding the scene's bodies, posed and moving."""

    @abc.abstractmethod
    def run(self, world: Any, scene: s3.Scene3D, settings: Settings, params: Mapping[str, Any]) -> Trace3D:
        """The stepping loop with its readout (the planar rules, 3-D quantities)."""

    def reset(self, world: Any, scene: s3.Scene3D, settings: Settings, params: Mapping[str, Any]) -> None:
        """Optional: pose and set moving the scene's bodies in a world that ``build`` made
        for an earlier scene of the same :meth:`family` and that has run, so that it then
        behaves as a fresh one. An adapter that supplies it has its worlds cached."""
        raise NotImplementedError(f"{self.name}: 3-D worlds are built afresh for every replay")

    def family(self, scene: s3.Scene3D, settings: Settings, params: Mapping[str, Any]) -> Hashable:
        """What a built world depends on besides poses and velocities: replays with
        equal keys share a world (when the adapter has :meth:`reset`). Default:
        shapes, masses, inertia, material, gravity, time step, iterations and params."""
        return world_family(family_of_bodies3d(scene), scene, settings, params)

    def replay3d(self, scene: s3.Scene3D, settings: Settings | str | None = None) -> Replay3D:
        """Play the scene's impact; ``settings`` a Settings or a preset name (None: ``default``)."""
        if settings is None or isinstance(settings, str):
            name = settings or "default"
            presets = self.presets()
            if name not in presets:
                raise ValueError(f"preset must be one of {', '.join(presets)} for {self.name}, got {name!r}")
            settings = presets[name]
        return self._play(scene, settings)

    def _facts(self, scene: s3.Scene3D, settings: Settings, params: Mapping[str, Any]) -> Facts:
        """One contact point, touching (ValueError naming the field otherwise), and the rules' facts."""
        normal = s3.contact(scene).normal
        reuses = type(self).reset is not Spatial.reset
        return Facts(
            family=self.family(scene, settings, params) if reuses else None,
            tunnel_depth=min(extent_along3d(b, normal) for b in scene.bodies),
            thinnest=min(half_thickness3d(b) for b in scene.bodies),
            energy=s3.kinetic_energy(scene),
            speed=max(math.sqrt(sum(c * c for c in b.velocity)) for b in scene.bodies),
            mu_static_note=mu_static_note(self.name, scene) if self.ONE_FRICTION else None,
        )

    def _ready(self, world: Any, fresh: bool, scene: s3.Scene3D, settings: Settings, params: Mapping[str, Any]) -> None:
        if not fresh:
            self.reset(world, scene, settings, params)

    def _finish(self, scene: s3.Scene3D, settings: Settings, facts: Facts, trace: Trace3D, build_s: float) -> Replay3D:
        check_trace3d(scene, settings, trace, facts)
        return Replay3D(
            engine=self.name,
            version=self.version,
            settings=settings,
            bodies=spins_at_impact(scene, trace),
            impulse=trace.impulse,
            max_penetration=max(trace.max_penetration, 0.0),
            steps=trace.steps,
            wall_s=trace.wall_s,
            build_s=build_s,
            notes=common_notes(trace.notes, trace.max_penetration, facts),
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
