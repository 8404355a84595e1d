"""Engines that exist only for tests of the registry (registered through IMPACTBENCH_ENGINES)."""

from __future__ import annotations

from collections.abc import Mapping
from types import MappingProxyType
from typing import Any

import numpy as np

from impactbench.engine_api import (
    SEPARATED_STEPS,
    SWEEP_DTS,
    BodyState,
    EngineBase,
    Limits,
    Settings,
    Trace,
    make_param,
    number,
    sweep_rung,
)
from impactbench.engines import EngineError
from impactbench.scene import Scene, analytic


class Unbuildable:
    """An adapter whose constructor fails as an engine without its library would."""

    name = "unbuildable"

    def __init__(self) -> None:
        raise EngineError("no library", category="unsupported")


class Named:
    """The smallest object the registry can hand out."""

    name = "named"


class Ideal(EngineBase[dict]):  # type: ignore[type-arg]
    """The smallest adapter on the harness: one step that applies the one-step
    newton-lcp impulse exactly (``impactbench.scene.analytic``). It shows what an
    adapter has to supply; the harness does the rest."""

    name = "ideal"
    PARAMS = MappingProxyType({"gain": make_param(1.0, number(0.0, 1.0), "fraction of the impulse applied")})
    LIMITS = Limits(min_size=1e-3, max_size=10.0)
    built = 0

    @property
    def version(self) -> str:
        return "1.0"

    def presets(self) -> Mapping[str, Settings]:
        return {"default": Settings(preset="default"), "accurate": Settings(preset="accurate")}

    def sweep(self) -> tuple[Settings, ...]:
        return tuple(sweep_rung(Settings(), dt=dt) for dt in SWEEP_DTS)

    def build(self, scene: Scene, settings: Settings, params: Mapping[str, Any]) -> dict:  # type: ignore[type-arg]
        Ideal.built += 1
        return {}

    def reset(self, world: dict, scene: Scene, settings: Settings, params: Mapping[str, Any]) -> None:  # type: ignore[type-arg]
        world["scene"] = scene

    def run(self, world: dict, scene: Scene, settings: Settings, params: Mapping[str, Any]) -> Trace:  # type: ignore[type-arg]
        truth = analytic(world["scene"], law="newton-lcp")
        gain, out = float(params["gain"]), truth.outcome
        bodies = tuple(
            BodyState(
                b.velocity[0] + gain * (t.u - b.velocity[0]),
                b.velocity[1] + gain * (t.v - b.velocity[1]),
                b.omega + gain * (t.omega - b.omega),
            )
            for b, t in zip(scene.bodies, truth.bodies)
        )
        steps = min(settings.max_steps, 1 + SEPARATED_STEPS)
        return Trace(
            bodies=bodies,
            slip=np.array([out.S0, out.S0 + gain * (out.S_end - out.S0)]),
            impulse_path=np.array([[gain * out.I_F, gain * out.I_N]]),
            max_penetration=0.0,
            steps=steps,
            wall_s=0.0,
            contact_steps=1,
            separated=steps == 1 + SEPARATED_STEPS,
        )
