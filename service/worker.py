"""The body of a replay worker process, and the compare job it runs.

Engines hold the GIL for a whole replay and, being C libraries, can take
their process down with them; so replays run here, in a separate process
that the server can kill. The worker's stdout and stderr go to a log file
the server reads back when the worker dies (``faulthandler`` writes the
Python stack of a fatal signal there too): the engine's last words.
"""

from __future__ import annotations

import contextlib
import ctypes
import faulthandler
import math
import os
import signal
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass
from multiprocessing.connection import Connection
from typing import Any

import orjson

from impactbench.scene import Scene
from impactbench.scene3d import Scene3D

__all__ = [
    "INVALID_INPUT",
    "Compare3DJob",
    "CompareJob",
    "EngineListing",
    "ProbeJob",
    "Refused",
    "Solve3DJob",
    "finite_json",
    "serve",
]

INVALID_INPUT = (ValueError, TypeError, ArithmeticError)
"""Exceptions of a job that mean the request cannot be answered (422), not a broken server."""


class Refused(ValueError):
    """A job's input that cannot be answered, blamed on one request field (``None``: the request)."""

    def __init__(self, field: str | None, message: str) -> None:
        super().__init__(message)
        self.field = field
        self.message = message


def _floats(data: Any, path: str = "") -> Iterator[tuple[str, float]]:
    """Every float in a JSON-like value, with its path."""
    if isinstance(data, float):
        yield path, data
    elif isinstance(data, Mapping):
        for key, value in data.items():
            yield from _floats(value, f"{path}.{key}" if path else str(key))
    elif isinstance(data, (list, tuple)):
        for i, value in enumerate(data):
            yield from _floats(value, f"{path}[{i}]")


def finite_json(data: Mapping[str, Any], exact_parts: tuple[str, ...], field: str | None) -> bytes:
    """``data`` as strict JSON bytes; Refused if a float in one of ``exact_parts`` (the analytic
    answers) is not finite. Engine numbers may be non-finite: they are written as null."""
    bad = [name for part in exact_parts for name, value in _floats(data.get(part), part) if not math.isfinite(value)]
    if bad:
        raise Refused(field, f"the analytic solution is not finite in {', '.join(bad[:5])}")
    return orjson.dumps(data, option=orjson.OPT_SERIALIZE_NUMPY)


@dataclass(frozen=True, slots=True)
class CompareJob:
    """One planar ``POST /compare``, validated: what the worker hands to ``compare``."""

    scene: Scene
    engines: tuple[str, ...]
    preset: str
    settings: Mapping[str, Mapping[str, Any]] | None
    target: str = "scene"
    """The request field the scene came from (``scene`` or ``scenario``), blamed for an unsolvable scene."""

    def __call__(self) -> bytes:
        """``impactbench.compare.compare`` for the job, as strict JSON (the one conversion point)."""
        from impactbench.compare import compare
        from impactbench.scene import analytic

        try:
            truth = analytic(self.scene)  # the scene's own failure, told apart from the engines'
        except (*INVALID_INPUT, RecursionError) as error:
            raise Refused(self.target, str(error) or type(error).__name__) from None
        finite_json({"truth": truth.outcome.to_dict()}, ("truth",), self.target)
        data = compare(self.scene, engines=self.engines, preset=self.preset, settings=self.settings).to_dict()
        return finite_json(data, ("truth", "model"), None)


def _spatial_truth(scene: Scene3D, law: str = "poisson") -> Any:
    """The spatial solver's outcome; Refused (blaming ``scene``) if the scene has none."""
    from impactbench.spatial import solve_scene

    try:
        return solve_scene(scene, law=law)  # type: ignore[arg-type]
    except (*INVALID_INPUT, RecursionError) as error:
        raise Refused("scene", str(error) or type(error).__name__) from None


@dataclass(frozen=True, slots=True)
class Compare3DJob:
    """One ``POST /compare`` of a 3-D scene: the object of ``impactbench compare SCENE3D --json``."""

    scene: Scene3D
    engines: tuple[str, ...]
    preset: str

    def __call__(self) -> bytes:
        from impactbench.compare3d import Comparison3D, replay_named

        truth = _spatial_truth(self.scene)
        answers = {label: replay_named(label, self.scene, self.preset) for label in self.engines}
        return finite_json(Comparison3D(self.scene, truth, answers).to_dict(), ("truth",), "scene")


@dataclass(frozen=True, slots=True)
class ProbeJob:
    """One ``POST /probe``: ``impactbench.probe.probe`` (the object of ``probe --json``)."""

    scene: Scene3D
    engines: tuple[str, ...]
    angles: tuple[float, ...]
    preset: str

    def __call__(self) -> bytes:
        from impactbench.probe import probe

        _spatial_truth(self.scene)  # the scene's own failure, told apart from the engines' and the angles'
        data = probe(self.scene, self.engines, self.angles, self.preset).to_dict()
        return finite_json(data, ("truth_spread", "truth_per_angle"), "scene")


@dataclass(frozen=True, slots=True)
class Solve3DJob:
    """One ``POST /solve`` of a 3-D scene: ``impactbench.spatial.solve_scene`` (the object of ``solve SCENE3D``).

    Run in a worker because the general case integrates (tier 3) and may take long."""

    scene: Scene3D
    law: str

    def __call__(self) -> bytes:
        data = {"scene": self.scene.name, **_spatial_truth(self.scene, self.law).to_dict()}
        return finite_json(data, ("truth", "bodies"), "scene")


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
    """Import the engines and the solvers (planar and 3-D) now, so that the first job is not
    charged for it against its budget (the 3-D side alone imports SciPy). Whatever fails to
    load here reports itself in the job that needs it."""
    with contextlib.suppress(ImportError):
        from impactbench import compare, probe, spatial  # noqa: F401
    try:
        from impactbench.engines import engine_names, get_engine
    except ImportError:
        return
    load3d: Callable[[str], object] | None = None
    with contextlib.suppress(ImportError):
        from impactbench.engine3d import spatial_engine as load3d
    for name in engine_names():
        with contextlib.suppress(Exception):
            get_engine(name)
            if load3d is not None:
                load3d(name)


def serve(conn: Connection, log_path: str) -> None:
    """Worker main loop: receive a job (a callable), answer ``(status, payload)``, until the pipe closes.

    status: ``"ok"`` (payload: the job's result), ``"invalid"`` (payload:
    ``(field, message)`` of a :class:`Refused`, ValueError, TypeError or
    ArithmeticError; field None but for Refused) or ``"failed"`` (any other
    exception: its type and message).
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
        except Refused as error:
            answer = ("invalid", (error.field, error.message))
        except INVALID_INPUT as error:
            answer = ("invalid", (None, str(error)))
        except Exception as error:
            answer = ("failed", f"{type(error).__name__}: {error}")
        conn.send(answer)
