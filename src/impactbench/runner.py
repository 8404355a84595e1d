"""Running replays: one job = one scene x engine x settings, timed over repeats.

:func:`run_job` is the whole of a job and runs wherever the executor puts
it. Two executors:

- :class:`LocalPool` (the default): ``jobs`` worker processes of this
  machine, one job at a time each. A job past ``timeout`` seconds (counted
  from the engine's loading, or from its last finished repeat) kills its worker and is
  recorded as ``timeout``; a worker that dies (a segfault or an abort inside
  an engine) is recorded as ``crashed`` with the last lines it wrote to
  stderr. A new worker takes the dead one's place and the run carries on.
- :class:`DaskPool`: the same jobs on a ``distributed`` cluster (its workers
  need impactbench installed). A worker lost while running a job is
  recorded as ``crashed``; the scheduler, not this module, bounds the time.

Timing: the stepping loop's wall time (``Replay.wall_s``) and the world's
build time (``Replay.build_s``) are kept apart, each the median over the
job's ``repeats`` replays.
"""

from __future__ import annotations

import contextlib
import functools
import math
import multiprocessing
import os
import signal
import statistics
import tempfile
import threading
import time
import traceback
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from multiprocessing.connection import Connection, wait
from pathlib import Path
from typing import Any

__all__ = ["DaskPool", "Job", "JobResult", "LocalPool", "run_job", "stderr_tail"]

TAIL_LINES = 12
"""Lines of a dead worker's stderr kept as its last words."""
TICK_S = 0.5
"""A worker reports a finished repeat when this long has passed since its last report, s."""


@dataclass(frozen=True, slots=True)
class Job:
    """One replay to run (picklable: plain data only)."""

    index: int
    """Position in the run's job list."""
    scene: Mapping[str, Any]
    """The scene JSON (CONTRACT.md shape)."""
    engine: str
    settings: Mapping[str, Any]
    """``Settings.to_dict()``."""
    repeats: int = 3


@dataclass(frozen=True, slots=True)
class JobResult:
    """What a job gives back: a status, the metrics, the times."""

    index: int
    engine_version: str
    status: str
    """``ok`` or a failure category."""
    reason: str = ""
    metrics: Mapping[str, float | None] = field(default_factory=dict)
    engine_regime: str | None = None
    time_per_impact_s: float | None = None
    """Median stepping-loop wall time over the repeats, s."""
    build_s: float | None = None
    """Median world-building wall time over the repeats, s."""
    repeats: int = 0
    steps: int | None = None


_local = threading.local()


def _adapter(name: str) -> Any:
    """This thread's adapter for engine ``name`` (made once per thread)."""
    cache = _local.__dict__.setdefault("adapters", {})
    if name not in cache:
        from impactbench.engines import get_engine

        cache[name] = get_engine(name)
    return cache[name]


@functools.lru_cache(maxsize=64)
def _answers(scene_json: str) -> tuple[Any, Any, Any]:
    """Scene, Routh-Poisson and newton-lcp answers of a scene's canonical JSON (cached per process)."""
    import json

    from .compare import model_truth
    from .scene import analytic, scene_from_dict

    scene = scene_from_dict(json.loads(scene_json))
    return scene, analytic(scene), model_truth(scene)


@functools.lru_cache(maxsize=256)
def _settings(settings_json: str) -> Any:
    """The Settings of a canonical settings JSON, one object per text (adapters reuse work per object)."""
    import json

    from impactbench.engines import Settings

    return Settings(**json.loads(settings_json))


def _failure(job: Job, version: str, error: BaseException, category: str) -> JobResult:
    return JobResult(job.index, version, category, reason=f"{type(error).__name__}: {error}"[:2000])


def run_job(job: Job, tick: Callable[[], None] | None = None) -> JobResult:
    """Replay ``job.scene`` ``job.repeats`` times; score the first, time them all.

    ``tick`` is called once the engine is loaded and after each repeat (a worker's sign of life).
    A 3-D scene (``"dimension": 3``) is :func:`impactbench.bench3d.run_job3d`'s.
    """
    if job.scene.get("dimension") == 3:
        from .bench3d import run_job3d

        return run_job3d(job, tick)
    from impactbench.engines import EngineError

    from .metrics import errors, replay_metrics
    from .store import FAILURE_CATEGORIES, canonical_json

    try:
        adapter = _adapter(job.engine)
    except EngineError as error:
        return _failure(job, "unavailable", error, getattr(error, "category", "unsupported"))
    if tick is not None:
        tick()  # loading the engine is not the replay: the timeout counts from here
    version = str(adapter.version)
    scene, truth, model = _answers(canonical_json(dict(job.scene)))
    settings = _settings(canonical_json(dict(job.settings)))
    replays = []
    for _ in range(max(job.repeats, 1)):
        try:
            replays.append(adapter.replay(scene, settings))
        except EngineError as error:
            category = getattr(error, "category", "diverged")
            return _failure(job, version, error, category if category in FAILURE_CATEGORIES else "diverged")
        except ValueError as error:  # the adapter refuses a scene or settings it cannot represent
            return _failure(job, version, error, "unsupported")
        if tick is not None:
            tick()
    first = replays[0]
    metrics = replay_metrics(first, {"physics": errors(truth, first), "model": errors(model, first)})
    return JobResult(
        job.index,
        version,
        "ok",
        reason="; ".join(first.notes),
        metrics=metrics,
        engine_regime=first.regime,
        time_per_impact_s=statistics.median(r.wall_s for r in replays),
        build_s=statistics.median(r.build_s for r in replays),
        repeats=len(replays),
        steps=first.steps,
    )


def stderr_tail(path: Path, lines: int = TAIL_LINES) -> str:
    """The last ``lines`` lines of a file (its last 8 kB at most), as text."""
    try:
        with path.open("rb") as file:
            file.seek(0, os.SEEK_END)
            size = file.tell()
            file.seek(max(size - 8192, 0))
            text = file.read().decode("utf-8", "replace")
    except OSError:
        return ""
    return "\n".join(text.strip().splitlines()[-lines:])


# ---------------------------------------------------------------------------
# Local worker processes
# ---------------------------------------------------------------------------


def _worker_main(conn: Connection, stderr_path: str) -> None:
    """A worker: redirect stdout/stderr (C level too) to its file, then run jobs until told to stop."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent owns Ctrl-C
    fd = os.open(stderr_path, os.O_WRONLY | os.O_CREAT | os.O_APPEND)
    os.dup2(fd, 1)
    os.dup2(fd, 2)
    import impactbench.engines
    import impactbench.metrics  # noqa: F401  (imported before the first job's clock starts)

    conn.send(("ready", None))
    last = time.monotonic()

    def tick() -> None:
        nonlocal last
        now = time.monotonic()
        if now - last > TICK_S:
            conn.send(("tick", None))
            last = now

    while True:
        job = conn.recv()
        if job is None:
            return
        last = time.monotonic()
        try:
            result = run_job(job, tick)
        except Exception as error:  # an adapter's bug: recorded, and the worker lives on
            tail = "".join(traceback.format_exception(error)[-6:])
            result = JobResult(
                job.index, "unknown", "crashed", reason=f"{type(error).__name__}: {error}\n{tail}"[-4000:]
            )
        conn.send(("done", result))


@dataclass
class _Worker:
    process: Any
    conn: Connection
    stderr: Path
    job: Job | None = None
    deadline: float = math.inf
    ready: bool = False
    """Whether the worker has started and said so (a job's clock starts only then)."""


class LocalPool:
    """``jobs`` local worker processes (spawned, so no engine state is inherited)."""

    def __init__(self, jobs: int | None = None, *, timeout: float = 30.0) -> None:
        if jobs is not None and jobs < 1:
            raise ValueError(f"--jobs must be >= 1, got {jobs}")
        if not timeout > 0:
            raise ValueError(f"--timeout must be positive, got {timeout}")
        self.jobs = jobs or os.cpu_count() or 1
        self.timeout = timeout
        self._context = multiprocessing.get_context("spawn")

    def _spawn(self, folder: Path, number: int) -> _Worker:
        parent, child = self._context.Pipe()
        stderr = folder / f"worker-{number}.log"
        process = self._context.Process(target=_worker_main, args=(child, str(stderr)), daemon=True)
        process.start()
        child.close()
        return _Worker(process, parent, stderr)

    def run(self, jobs: Iterable[Job], on_result: Callable[[JobResult], None]) -> None:
        """Run ``jobs``, calling ``on_result`` (in this process) as each finishes."""
        pending = iter(jobs)
        with tempfile.TemporaryDirectory(prefix="impactbench-workers-") as tmp:
            folder = Path(tmp)
            spawned = 0
            workers = []
            for _ in range(self.jobs):
                workers.append(self._spawn(folder, spawned))
                spawned += 1
            try:
                self._loop(workers, pending, on_result, folder, spawned)
            finally:
                for worker in workers:
                    _stop(worker)

    def _loop(
        self,
        workers: list[_Worker],
        pending: Iterator[Job],
        on_result: Callable[[JobResult], None],
        folder: Path,
        spawned: int,
    ) -> None:
        exhausted = False
        while True:
            for worker in workers:
                if worker.ready and worker.job is None and not exhausted:
                    job = next(pending, None)
                    if job is None:
                        exhausted = True
                        break
                    worker.job, worker.deadline = job, time.monotonic() + self.timeout
                    worker.conn.send(job)
            busy = [w for w in workers if w.job is not None]
            if exhausted and not busy:
                return
            watched = [w for w in workers if w.job is not None or not w.ready]
            soonest = min((w.deadline for w in busy), default=time.monotonic() + 60.0)
            ready = wait([w.conn for w in watched], timeout=max(soonest - time.monotonic(), 0.0))
            for i, worker in enumerate(workers):
                result = self._collect(worker, ready)
                if result is None:
                    continue
                on_result(result)
                if not worker.process.is_alive() or result.status in ("timeout", "crashed"):
                    _stop(worker)
                    workers[i] = self._spawn(folder, spawned)
                    spawned += 1

    def _collect(self, worker: _Worker, ready: Sequence[Any]) -> JobResult | None:
        """The worker's finished job, if any: a result, a crash or a timeout."""
        job = worker.job
        if worker.conn in ready:
            try:
                kind, payload = worker.conn.recv()
            except (EOFError, OSError):
                worker.process.join(5.0)
                if job is None:
                    raise RuntimeError(f"a worker failed to start: {_last_words(worker)}") from None
                worker.job = None
                return JobResult(job.index, "unknown", "crashed", reason=_last_words(worker))
            if kind == "ready":
                worker.ready = True
                return None
            if kind == "tick":
                worker.deadline = time.monotonic() + self.timeout
                return None
            worker.job = None
            result: JobResult = payload
            return result
        if job is not None and time.monotonic() >= worker.deadline:
            worker.process.kill()
            worker.process.join(5.0)
            worker.job = None
            return JobResult(
                job.index, "unknown", "timeout", reason=f"killed after {self.timeout:g} s without an answer"
            )
        return None


def _last_words(worker: _Worker) -> str:
    code = worker.process.exitcode
    how = f"signal {signal.Signals(-code).name}" if code is not None and code < 0 else f"exit code {code}"
    tail = stderr_tail(worker.stderr)
    return f"worker died ({how}); last stderr lines:\n{tail}" if tail else f"worker died ({how}); no stderr output"


def _stop(worker: _Worker) -> None:
    """Stop a worker: ask it to leave, kill it if it does not."""
    with contextlib.suppress(OSError, ValueError):
        if worker.process.is_alive() and worker.job is None:
            worker.conn.send(None)
            worker.process.join(2.0)
    if worker.process.is_alive():
        worker.process.kill()
        worker.process.join(5.0)
    worker.conn.close()


# ---------------------------------------------------------------------------
# Dask distributed
# ---------------------------------------------------------------------------


def _run_chunk(jobs: Sequence[Job]) -> list[JobResult]:
    return [run_job(job) for job in jobs]


class DaskPool:
    """The jobs on an existing ``distributed`` cluster at ``address`` (``tcp://host:port``)."""

    def __init__(self, address: str, *, chunk: int = 32) -> None:
        self.address = address
        self.chunk = chunk

    def run(self, jobs: Iterable[Job], on_result: Callable[[JobResult], None]) -> None:
        """Run ``jobs`` in chunks of ``chunk`` on the cluster, calling ``on_result`` here."""
        from distributed import Client, as_completed

        listed = list(jobs)
        chunks = [listed[i : i + self.chunk] for i in range(0, len(listed), self.chunk)]
        with Client(self.address) as client:
            futures = {client.submit(_run_chunk, c, pure=False): c for c in chunks}
            running = as_completed(futures)
            for future in running:
                chunk = futures.pop(future)
                try:
                    results = future.result()
                except Exception as error:  # a lost worker, or an error outside the engines
                    if len(chunk) > 1:  # run each job alone, so only the culprit is recorded
                        for job in chunk:
                            single = client.submit(_run_chunk, [job], pure=False)
                            futures[single] = [job]
                            running.add(single)
                        continue
                    reason = f"{type(error).__name__} on the cluster: {error}"[:2000]
                    results = [JobResult(chunk[0].index, "unknown", "crashed", reason=reason)]
                for result in results:
                    on_result(result)
