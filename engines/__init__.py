"""Engine adapters: the same planar impact replayed in several engines.

Engines are discovered, not listed: each registers under the entry-point
group ``impactbench.engines`` (``name = "module:Class"`` in its package's
``pyproject.toml``), and the environment variable ``IMPACTBENCH_ENGINES``
(``"name=module:Class,..."``) adds or overrides engines that are not packaged.
An engine's module is imported on first use, so a missing or broken engine is
listed as unavailable (with the reason) and does not stop the others.
"""

from __future__ import annotations

import functools
import importlib
import importlib.metadata
import os
import threading
from typing import Any

from impactbench.engine_api import (
    FAILURE_CATEGORIES,
    BodyState,
    EngineAdapter,
    EngineBase,
    EngineError,
    Limits,
    Param,
    Replay,
    Settings,
    Trace,
    regime_from_slip,
)

__all__ = [
    "ENGINE_NAMES",
    "ENTRY_POINT_GROUP",
    "ENV_VAR",
    "FAILURE_CATEGORIES",
    "BodyState",
    "EngineAdapter",
    "EngineBase",
    "EngineError",
    "Limits",
    "Param",
    "Replay",
    "Settings",
    "Trace",
    "engine_names",
    "engine_status",
    "get_engine",
    "regime_from_slip",
]

ENTRY_POINT_GROUP = "impactbench.engines"
"""Entry-point group under which packages register engine adapters."""
ENV_VAR = "IMPACTBENCH_ENGINES"
"""Environment variable with extra engines, ``"name=module:Class,..."``."""

_LOADED: dict[str, type[Any] | str] = {}
"""Adapter class, or the reason it could not be loaded, per (name, target)."""
_LOCK = threading.Lock()


@functools.cache
def _entry_points() -> tuple[tuple[str, str], ...]:
    """(name, ``"module:Class"``) of the installed entry points (read once per process:
    scanning the installed distributions takes milliseconds)."""
    return tuple((ep.name, ep.value) for ep in importlib.metadata.entry_points(group=ENTRY_POINT_GROUP))


def _registered() -> dict[str, str]:
    """Engine name -> ``"module:Class"``: entry points, then the environment variable."""
    table = dict(_entry_points())
    extra = os.environ.get(ENV_VAR, "")
    for item in extra.split(","):
        if not item.strip():
            continue
        name, sep, target = item.partition("=")
        if not sep or ":" not in target or not name.strip():
            raise ValueError(f"{ENV_VAR}: each entry must be name=module:Class, got {item.strip()!r}")
        table[name.strip()] = target.strip()
    return table


def engine_names() -> tuple[str, ...]:
    """Every registered engine, available or not, in registration order."""
    return tuple(_registered())


def _load(name: str, target: str) -> type[Any] | str:
    """The adapter class at ``target``, or why it cannot be loaded (remembered)."""
    key = f"{name}={target}"
    with _LOCK:
        if key not in _LOADED:
            module_name, _, class_name = target.partition(":")
            try:
                module = importlib.import_module(module_name)
                _LOADED[key] = getattr(module, class_name)
            except Exception as error:  # an engine that fails to import is unavailable, not fatal
                _LOADED[key] = f"{type(error).__name__}: {error}"
        return _LOADED[key]


def engine_status() -> dict[str, str | None]:
    """Engine name -> None when available, else the reason it is not (e.g. the import error)."""
    out: dict[str, str | None] = {}
    for name, target in _registered().items():
        loaded = _load(name, target)
        out[name] = loaded if isinstance(loaded, str) else None
    return out


def get_engine(name: str) -> EngineAdapter:
    """A new adapter for the engine called ``name``.

    ValueError (listing the known names) for an unknown name; EngineError with
    category ``"unsupported"`` for a registered engine that cannot be loaded.
    """
    table = _registered()
    if name not in table:
        raise ValueError(f"engine must be one of {', '.join(table)}; got {name!r}")
    loaded = _load(name, table[name])
    if isinstance(loaded, str):
        raise EngineError(f"engine {name!r} is not available: {loaded}", category="unsupported")
    adapter: EngineAdapter = loaded()
    return adapter


def __getattr__(name: str) -> Any:
    # ENGINE_NAMES is derived from the registry each time it is read.
    if name == "ENGINE_NAMES":
        return engine_names()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
