"""One scene replayed in several engines and scored twice: against Routh's
solution (the physics) and against the one-step ``newton-lcp`` impulse (the
model these engines solve), so that an error can be told apart as the
engine's model or its numerics."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

from .metrics import errors
from .scene import Scene, analytic, load_scene, scene_to_dict

__all__ = ["compare", "format_table", "load_target"]


def load_target(target: str) -> Scene:
    """A scene file (``.json`` / ``.toml``) or the name of a registered scenario."""
    if target.endswith((".json", ".toml")) or Path(target).exists():
        return load_scene(target)
    from .registry import scenario

    return scenario(target)


def compare(
    scene: Scene,
    *,
    engines: Sequence[str] | None = None,
    preset: str = "default",
    settings: Mapping[str, Any] | None = None,
) -> dict[str, Any]:
    """Replay ``scene`` in each engine; the object of ``impactbench compare --json``.

    ``settings`` maps an engine name to a :class:`~impactbench.engines.Settings`
    (or to a dict of its fields) that replaces the preset for that engine. An
    engine that fails gets ``{"error": reason}`` instead of its bodies.
    ``engines`` defaults to every registered engine.
    """
    from impactbench.engines import EngineError, Settings, engine_names, get_engine

    if engines is None:
        engines = engine_names()

    truth = analytic(scene)
    # The engines know one friction coefficient: their own model sticks at mu.
    model = analytic(replace(scene, mu_static=None), law="newton-lcp")
    result: dict[str, Any] = {
        "scene": scene_to_dict(scene),
        "truth": {**truth.outcome.to_dict(), "bodies": [_state(b) for b in truth.bodies]},
        "model": {**model.outcome.to_dict(), "bodies": [_state(b) for b in model.bodies]},
        "engines": {},
    }
    for name in engines:
        try:
            adapter = get_engine(name)
        except (ImportError, EngineError) as error:
            result["engines"][name] = {"error": f"engine not available: {error}"}
            continue
        chosen = (settings or {}).get(name)
        if chosen is None:
            presets = adapter.presets()
            if preset not in presets:
                raise ValueError(f"preset must be one of {', '.join(presets)}; got {preset!r}")
            chosen = presets[preset]
        elif isinstance(chosen, Mapping):
            chosen = Settings(**chosen)
        try:
            replay = adapter.replay(scene, chosen)
        except EngineError as error:
            result["engines"][name] = {"error": str(error), "version": adapter.version, "settings": chosen.to_dict()}
            continue
        result["engines"][name] = {
            "version": replay.version,
            "settings": replay.settings.to_dict(),
            "bodies": [_state(b) for b in replay.bodies],
            "errors": {"physics": errors(truth, replay).to_dict(), "model": errors(model, replay).to_dict()},
            "regime": replay.regime,
            "impulse_normal": replay.impulse_normal,
            "impulse_tangent": replay.impulse_tangent,
            "max_penetration": replay.max_penetration,
            "steps": replay.steps,
            "wall_s": replay.wall_s,
            "build_s": replay.build_s,
            "notes": list(replay.notes),
        }
    return result


def _state(state: Any) -> dict[str, float]:
    return {"u": state.u, "v": state.v, "omega": state.omega}


def format_table(result: Mapping[str, Any]) -> str:
    """The comparison as a text table: one row per engine."""
    truth = result["truth"]
    lines = [
        f"scene {result['scene']['name']}: Routh-Poisson {truth['regime']} (Fig. 4{truth['diagram']}), "
        f"I_N {truth['I_N']:.6g}, I_F {truth['I_F']:.6g}; newton-lcp {result['model']['regime']}",
        "errors over the approach speed C0: vs Routh-Poisson (physics) | vs newton-lcp (engine model)",
        f"{'engine':<10}{'regime':<10}{'velocity':>10}{'normal':>10}{'slip':>10}{' |':<3}"
        f"{'velocity':>10}{'normal':>10}{'slip':>10}{'steps':>7}{'wall ms':>9}",
    ]
    for name, entry in result["engines"].items():
        if "error" in entry:
            lines.append(f"{name:<10}error: {entry['error']}")
            continue
        phys, model = entry["errors"]["physics"], entry["errors"]["model"]
        lines.append(
            f"{name:<10}{entry['regime'] or '?':<10}{phys['velocity']:>10.2e}{phys['normal']:>10.2e}"
            f"{phys['tangential']:>10.2e}{' |':<3}{model['velocity']:>10.2e}{model['normal']:>10.2e}"
            f"{model['tangential']:>10.2e}{entry['steps']:>7d}{entry['wall_s'] * 1e3:>9.2f}"
        )
        for note in entry["notes"]:
            lines.append(f"{'':<10}note: {note}")
    lines.append("post-impact velocities, world frame (u, v in m/s, omega in rad/s), per body in scene order")
    rows = [("Routh", truth), ("newton-lcp", result["model"])]
    rows += [(name, entry) for name, entry in result["engines"].items() if "bodies" in entry]
    for name, entry in rows:
        cells = "  ".join(f"({b['u']:+.6f}, {b['v']:+.6f}, {b['omega']:+.6f})" for b in entry["bodies"])
        lines.append(f"{name:<12}{cells}")
    return "\n".join(lines) + "\n"
