"""Engine adapters: the same planar impact replayed in pymunk, PyBullet and MuJoCo.

Each adapter module is imported on first use, so that a missing or broken
engine does not stop the others.
"""

from __future__ import annotations

import importlib

from .base import BodyState, EngineAdapter, EngineError, Replay, Settings, regime_from_slip

__all__ = [
    "ENGINE_NAMES",
    "BodyState",
    "EngineAdapter",
    "EngineError",
    "Replay",
    "Settings",
    "get_engine",
    "regime_from_slip",
]

ENGINE_NAMES: tuple[str, ...] = ("pymunk", "pybullet", "mujoco")
_MODULES = {
    "pymunk": ("pymunk_engine", "PymunkEngine"),
    "pybullet": ("pybullet_engine", "PybulletEngine"),
    "mujoco": ("mujoco_engine", "MujocoEngine"),
}


def get_engine(name: str) -> EngineAdapter:
    """The adapter called ``name`` (one of :data:`ENGINE_NAMES`)."""
    if name not in _MODULES:
        raise ValueError(f"engine must be one of {', '.join(ENGINE_NAMES)}; got {name!r}")
    module_name, class_name = _MODULES[name]
    module = importlib.import_module(f"{__name__}.{module_name}")
    adapter: EngineAdapter = getattr(module, class_name)()
    return adapter
