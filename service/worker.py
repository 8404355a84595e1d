"""The body of a replay worker process, and the compare job it runs.

Engines hold the GIL for a whole replay and, being C libraries, can take
their process down with them; so replays run here, in a separate process
that the server can kill. The worker's stdout and stderr go to a log file
the server reads back when the worker dies (``faulthandler`` writes the
Python stack of a fatal signal there too): the engine's last words.
"""

from __future__ import annotations

import ctypes
import faulthandler
import os
import signal
from collections.abc import Mapping
from dataclasses import dataclass
from multiprocessing.connection import Connection
from typing import Any

from impactbench.scene import Scene

__all__ = ["CompareJob", "EngineListing", "serve"]

INVALID_INPUT = (ValueError, TypeError, ArithmeticError)
"""Exceptions of a compare that mean the request cannot be answered (422), not a broken server."""


@dataclass(frozen=True, slots=True)
class CompareJob:
    """One ``POST /compare``, validated: what the worker hands to ``compare``."""

    scene: Scene
    engines: tuple[str, ...]
    preset: str
    settings: Mapping[str, Mapping[str, Any]] | None

    def __call__(self) -> dict[str, Any]:
        """``impactbench.compare.compare`` for the job, as its JSON object (the one conversion point)."""
        from impactbench.compare import compare

        data: dict[str, Any] = compare(
            self.scene, engines=self.engines, preset=self.preset, settings=self.settings
        ).to_dict()
        return data


@dataclass(frozen=True, slots=True)
class EngineListing:
    """``GET /engines``: each registered engine's name, version and presets, or why it cannot load.

    Run in a worker, so that no engine library is ever loaded into the server process."""

    def __call__(self) -> list[dict[str, Any]]:
        from impactbench.engines import engine_names, get_engine

        listing: list[dict[str, Any]] = []
        for name in engine_names():
            try:
                adapter = get_engine(name)
                presets = {key: value.to_dict() for key, value in adapter.presets().items()}
                listing.append({"name": name, "version": adapter.version, "presets": presets})
            except Exception as error:  # an engine that cannot load is listed with its reason
                listing.append({"name": name, "error": f"{type(error).__name__}: {error}"})
        return listing


def _die_with_parent() -> None:
    """Ask Linux to kill this process when the server dies (prctl PR_SET_PDEATHSIG)."""
    try:
        ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGKILL)
    except (OSError, AttributeError):  # not Linux: the closed pipe still ends an idle worker
        pass


def _preload() -> None:
    """Import the engines now, so that the first replay is not charged for it."""
    try:
        from impactbench import compare  # noqa: F401
        from impactbench.engines import engine_names, get_engine

        for name in engine_names():
            try:
                get_engine(name)
            except Exception:  # an engine that cannot load reports it in its compare entry
                pass
    except ImportError:
        pass


def serve(conn: Connection, log_path: str) -> None:
    """Worker main loop: receive a job (a callable), answer ``(status, payload)``, until the pipe closes.

    status: ``"ok"`` (payload: the job's result), ``"invalid"`` (payload:
    the message of a ValueError, TypeError or ArithmeticError) or ``"failed"``
    (any other exception: its type and message).
    """
    _die_with_parent()
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the server decides when workers stop
    log_fd = os.open(log_path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o600)
    os.dup2(log_fd, 1)
    os.dup2(log_fd, 2)
    faulthandler.enable(file=os.fdopen(os.dup(log_fd), "w"), all_threads=False)
    _preload()
    conn.send(("ready", os.getpid()))
    while True:
        try:
            job = conn.recv()
        except (EOFError, OSError):
            return
        try:
            answer: tuple[str, Any] = ("ok", job())
        except INVALID_INPUT as error:
            answer = ("invalid", str(error))
        except Exception as error:
            answer = ("failed", f"{type(error).__name__}: {error}")
        conn.send(answer)
