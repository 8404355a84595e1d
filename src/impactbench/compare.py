"""One scene replayed in several engines and scored twice: against Routh's
solution (the physics) and against the one-step ``newton-lcp`` impulse (the
model these engines solve), so that an error can be told apart as the
engine's model or its numerics.

:func:`compare` returns a typed :class:`Comparison`; its ``to_dict()`` is
the object of ``impactbench compare --json`` and ``POST /compare``.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from types import MappingProxyType
from typing import TYPE_CHECKING, Any

from .metrics import Errors, errors, replay_metrics
from .scene import BodyState, Scene, Truth, analytic, load_scene, scene_to_dict

if TYPE_CHECKING:
    from impactbench.engines import Replay, Settings

__all__ = ["Comparison", "EngineResult", "compare", "format_table", "load_settings", "load_target", "model_truth"]


def load_target(target: str) -> Scene:
    """A scene file (``.json`` / ``.toml``) or the name of a registered scenario."""
    if target.endswith((".json", ".toml")) or Path(target).exists():
        return load_scene(target)
    from .registry import scenario

    return scenario(target)


def load_settings(source: str) -> dict[str, Settings]:
    """``--settings FILE|JSON``: ``{"engine": {Settings fields}}`` -> engine -> Settings.

    ValueError naming the engine and the field for a bad entry.
    """
    from impactbench.engines import Settings

    text = Path(source).read_text() if not source.lstrip().startswith("{") else source
    try:
        data = json.loads(text)
    except json.JSONDecodeError as error:
        raise ValueError(f"--settings: not valid JSON ({error})") from None
    if not isinstance(data, Mapping):
        raise ValueError('--settings: expected {"engine": {"dt": .., "iterations": .., "params": {..}}}')
    out = {}
    for engine, fields in data.items():
        if not isinstance(fields, Mapping):
            raise ValueError(f"--settings.{engine}: expected an object of Settings fields, got {fields!r}")
        try:
            out[str(engine)] = Settings(**{"preset": "custom", **fields})
        except TypeError as error:
            raise ValueError(f"--settings.{engine}: {error}") from None
    return out


def model_truth(scene: Scene) -> Truth:
    """The newton-lcp answer: the engines know one friction coefficient, so their model sticks at mu."""
    return analytic(replace(scene, mu_static=None), law="newton-lcp")


@dataclass(frozen=True, slots=True)
class EngineResult:
    """One engine's replay of the scene, scored; or why it has none."""

    engine: str
    version: str | None
    settings: Settings | None
    replay: Replay | None = None
    physics: Errors | None = None
    """Errors against Routh-Poisson."""
    model: Errors | None = None
    """Errors against newton-lcp."""
    error: str | None = None
    """Why the engine gave no answer (None when it did)."""
    category: str | None = None
    """The failure category of :data:`impactbench.store.FAILURE_CATEGORIES` (None when ok)."""

    @property
    def ok(self) -> bool:
        """Whether the engine answered."""
        return self.replay is not None

    def metrics(self) -> dict[str, float | None]:
        """Every metric column of the registry for this replay (empty when it failed)."""
        if self.replay is None or self.physics is None or self.model is None:
            return {}
        return replay_metrics(self.replay, {"physics": self.physics, "model": self.model})

    def to_dict(self) -> dict[str, Any]:
        """The engine's entry of ``compare --json``."""
        settings = None if self.settings is None else self.settings.to_dict()
        if self.replay is None or self.physics is None or self.model is None:
            out: dict[str, Any] = {"error": self.error or "no answer"}
            if self.version is not None:
                out["version"] = self.version
            if settings is not None:
                out["settings"] = settings
            return out
        replay = self.replay
        return {
            "version": replay.version,
            "settings": replay.settings.to_dict(),
            "bodies": [_state(b) for b in replay.bodies],
            "errors": {"physics": self.physics.to_dict(), "model": self.model.to_dict()},
            "regime": replay.regime,
            "impulse_normal": replay.impulse_normal,
            "impulse_tangent": replay.impulse_tangent,
            "max_penetration": replay.max_penetration,
            "steps": replay.steps,
            "wall_s": replay.wall_s,
            "build_s": replay.build_s,
            "notes": list(replay.notes),
        }


@dataclass(frozen=True, slots=True)
class Comparison:
    """A scene, its two analytic answers and each engine's result."""

    scene: Scene
    truth: Truth
    """Routh-Poisson."""
    model: Truth
    """newton-lcp."""
    engines: Mapping[str, EngineResult]
    """Engine name -> result, in the order asked."""

    def to_dict(self) -> dict[str, Any]:
        """The object of ``impactbench compare --json`` (CONTRACT.md)."""
        return {
            "scene": scene_to_dict(self.scene),
            "truth": _answer(self.truth),
            "model": _answer(self.model),
            "engines": {name: result.to_dict() for name, result in self.engines.items()},
        }


def _answer(truth: Truth) -> dict[str, Any]:
    return {**truth.outcome.to_dict(), "bodies": [_state(b) for b in truth.bodies]}


def _state(state: BodyState) -> dict[str, float]:
    return {"u": state.u, "v": state.v, "omega": state.omega}


def _chosen(adapter: Any, preset: str, given: Settings | Mapping[str, Any] | None) -> Settings:
    from impactbench.engines import Settings

    if given is None:
        presets = adapter.presets()
        if preset not in presets:
            raise ValueError(f"preset must be one of {', '.join(presets)}; got {preset!r}")
        chosen: Settings = presets[preset]
        return chosen
    if isinstance(given, Mapping):
        return Settings(**given)
    return given


def replay_one(scene: Scene, truth: Truth, model: Truth, name: str, settings: Settings) -> EngineResult:
    """Replay ``scene`` in engine ``name`` under ``settings`` and score it."""
    from impactbench.engines import EngineError, get_engine

    adapter = None
    try:
        adapter = get_engine(name)
        replay = adapter.replay(scene, settings)
    except EngineError as error:
        version = None if adapter is None else adapter.version
        category = getattr(error, "category", "diverged")
        return EngineResult(name, version, settings, error=str(error), category=category)
    except ImportError as error:
        return EngineResult(name, None, settings, error=f"engine not available: {error}", category="unsupported")
    return EngineResult(name, replay.version, replay.settings, replay, errors(truth, replay), errors(model, replay))


def compare(
    scene: Scene,
    *,
    engines: Sequence[str] | None = None,
    preset: str = "default",
    settings: Mapping[str, Settings | Mapping[str, Any]] | None = None,
) -> Comparison:
    """Replay ``scene`` in each engine (every registered engine when None).

    ``settings`` maps an engine name to a :class:`~impactbench.engines.Settings`
    (or to a dict of its fields) that replaces the preset for that engine. An
    engine that fails gets a result with ``error`` and its failure category.
    """
    from impactbench.engines import EngineError, get_engine

    if engines is None:
        from impactbench.engines import engine_names

        engines = engine_names()
    truth = analytic(scene)
    model = model_truth(scene)
    results: dict[str, EngineResult] = {}
    for name in engines:
        try:
            adapter = get_engine(name)
        except (ImportError, EngineError) as error:
            results[name] = EngineResult(
                name, None, None, error=f"engine not available: {error}", category="unsupported"
            )
            continue
        chosen = _chosen(adapter, preset, (settings or {}).get(name))
        results[name] = replay_one(scene, truth, model, name, chosen)
    return Comparison(scene, truth, model, MappingProxyType(results))


def format_table(result: Comparison) -> str:
    """The comparison as a text table: one row per engine."""
    truth, model = result.truth.outcome, result.model.outcome
    lines = [
        f"scene {result.scene.name}: Routh-Poisson {truth.regime} (Fig. 4{truth.diagram}), "
        f"I_N {truth.I_N:.6g}, I_F {truth.I_F:.6g}; newton-lcp {model.regime}",
        "errors over the approach speed C0: vs Routh-Poisson (physics) | vs newton-lcp (engine model)",
        f"{'engine':<10}{'regime':<10}{'velocity':>10}{'normal':>10}{'slip':>10}{' |':<3}"
        f"{'velocity':>10}{'normal':>10}{'slip':>10}{'steps':>7}{'wall ms':>9}",
    ]
    for name, entry in result.engines.items():
        if entry.replay is None or entry.physics is None or entry.model is None:
            lines.append(f"{name:<10}error: {entry.error}")
            continue
        phys, mod, replay = entry.physics, entry.model, entry.replay
        lines.append(
            f"{name:<10}{replay.regime or '?':<10}{phys.velocity:>10.2e}{phys.normal:>10.2e}"
            f"{phys.tangential:>10.2e}{' |':<3}{mod.velocity:>10.2e}{mod.normal:>10.2e}"
            f"{mod.tangential:>10.2e}{replay.steps:>7d}{replay.wall_s * 1e3:>9.2f}"
        )
        for note in replay.notes:
            lines.append(f"{'':<10}note: {note}")
    lines.append("post-impact velocities, world frame (u, v in m/s, omega in rad/s), per body in scene order")
    rows: list[tuple[str, Sequence[BodyState]]] = [("Routh", result.truth.bodies), ("newton-lcp", result.model.bodies)]
    rows += [(name, e.replay.bodies) for name, e in result.engines.items() if e.replay is not None]
    for name, bodies in rows:
        cells = "  ".join(f"({b.u:+.6g}, {b.v:+.6g}, {b.omega:+.6g})" for b in bodies)
        lines.append(f"{name:<12}{cells}")
    return "\n".join(lines) + "\n"
