"""Engines that misbehave on purpose, registered through IMPACTBENCH_ENGINES in
the service tests: one replay never ends, one takes its process down (planar and 3-D)."""

from __future__ import annotations

import os
import sys
import time
from collections.abc import Mapping
from typing import Any

from impactbench.engines import Settings

LAST_WORDS = "aborter: the engine gives up here"
"""What the aborting engine writes to stderr before it aborts."""


class _Fake:
    name = "fake"
    version = "0"

    def presets(self) -> Mapping[str, Settings]:
        return {"default": Settings(preset="default"), "accurate": Settings(preset="accurate")}

    def sweep(self) -> tuple[Settings, ...]:
        return (Settings(preset="sweep"),)


class Sleeper(_Fake):
    """A replay that runs for an hour (a stand-in for a tiny dt and a huge step budget)."""

    name = "sleeper"
    SPATIAL = "tests.service.fake_engines:Sleeper3D"

    def replay(self, scene: Any, settings: Settings | None = None) -> Any:
        time.sleep(3600)


class Aborter(_Fake):
    """A replay that aborts its process, as a C engine does on a failed assertion."""

    name = "aborter"
    SPATIAL = "tests.service.fake_engines:Aborter3D"

    def replay(self, scene: Any, settings: Settings | None = None) -> Any:
        print(LAST_WORDS, file=sys.stderr, flush=True)
        os.abort()


class Sleeper3D:
    """The 3-D side of Sleeper: a replay that runs for an hour."""

    def replay3d(self, scene: Any, preset: str = "default") -> Any:
        time.sleep(3600)


class Aborter3D:
    """The 3-D side of Aborter: a replay that aborts its process."""

    def replay3d(self, scene: Any, preset: str = "default") -> Any:
        print(LAST_WORDS, file=sys.stderr, flush=True)
        os.abort()
