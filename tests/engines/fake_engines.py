"""Engines that exist only for tests of the registry (registered through IMPACTBENCH_ENGINES)."""

from __future__ import annotations

from impactbench.engines import EngineError


class Unbuildable:
    """An adapter whose constructor fails as an engine without its library would."""

    name = "unbuildable"

    def __init__(self) -> None:
        raise EngineError("no library", category="unsupported")


class Named:
    """The smallest object the registry can hand out."""

    name = "named"
