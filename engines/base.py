"""The engine contract, re-exported from :mod:`impactbench.engine_api` (where it lives)."""

from __future__ import annotations

from impactbench.engine_api import (
    FAILURE_CATEGORIES,
    BodyState,
    EngineAdapter,
    EngineError,
    Replay,
    Settings,
    regime_from_slip,
)

__all__ = [
    "FAILURE_CATEGORIES",
    "BodyState",
    "EngineAdapter",
    "EngineError",
    "Replay",
    "Settings",
    "regime_from_slip",
]
