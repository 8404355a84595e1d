"""Running replays: one job = one scene x engine x settings, timed over repeats.

:func:`run_job` is the whole of a job and runs wherever the executor puts
it. Two executors:

- :class:`LocalPool` (the default): ``jobs`` worker processes of this
  machine, forked from one loader process that loaded the engines once,
  each running one job at a time with the next one queued. A job
  past ``timeout`` seconds (counted from the engine's loading, or from its
  last finished repeat) kills its worker and is recorded as ``timeout``; a
  worker that dies (a segfault or an abort inside an engine) is recorded as
  ``crashed`` with the last lines it wrote to stderr. A new worker takes the
  dead one's place, the queued job runs elsewhere, and the run carries on.
- :class:`DaskPool`: the same jobs on a ``distributed`` cluster (its workers
  need impactbench installed), in chunks. Each Dask worker thread runs its
  replays through a one-worker :class:`LocalPool` of its own, so the timeout
  and the crash handling are the same; a Dask worker lost while running a
  chunk is recorded as ``crashed`` against the job that killed it.

Timing: the stepping loop's wall time (``Replay.wall_s``) and the world's
build time (``Replay.build_s``) are kept apart, each the median over the
job's ``repeats`` replays.
"""

from __future__ import annotations

import atexit
import contextlib
import functools
import json
import os
import select
import selectors
import shutil
import signal
import socket
import statistics
import subprocess
import sys
import tempfile
import threading
import time
import traceback
from collections import deque
from collections.abc import Callable, Collection, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from multiprocessing.connection import Connection
from pathlib import Path
from typing import Any, NoReturn

__all__ = ["DaskPool", "Job", "JobResult", "LocalPool", "run_job", "stderr_tail"]

TAIL_LINES = 12
"""Lines of a dead worker's stderr kept as its last words."""
TICK_S = 0.5
"""A worker reports a finished repeat when this long has passed since its last report, s."""
PREFETCH = 2
"""Jobs sent ahead to a local worker: the one it runs and the next."""
START_TIMEOUT_S = 120.0
"""A local worker that has not said it is ready this long after it was started (an engine's
import that hangs) stops the run with a RuntimeError, s."""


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
    group: int | None = None
    """Jobs of one group go to one local worker while it has work (they share
    per-scene work such as a calibration of restitution); ``None``: any worker."""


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


def _adapter(name: str, dimension: int = 2) -> Any:
    """This thread's adapter for engine ``name``, planar or 3-D (made once per thread;
    None for the 3-D adapter of a planar engine)."""
    cache = _local.__dict__.setdefault("adapters", {})
    if (dimension, name) not in cache:
        from impactbench.engines import get_engine

        from .engine3d import spatial_engine

        cache[(dimension, name)] = spatial_engine(name) if dimension == 3 else get_engine(name)
    return cache[(dimension, name)]


ANSWERS_CACHE = 1024
"""Planar scenes whose answers a worker keeps (about 2 kB each). A worker replays a family's
scenes once per settings rung, in the same order: the cache must hold a whole family (the full
suite's hold 160 samples and their fixtures), else every job misses (0.2 ms each)."""


@functools.lru_cache(maxsize=ANSWERS_CACHE)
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


def _attempt(job: Job, version: str, play: Callable[[], Any]) -> Any:
    """``play()``'s replay, or the job's failure row (a :class:`JobResult`) when the adapter raises:
    an EngineError gives its category, a ValueError (a scene or settings the adapter cannot
    represent) ``unsupported``."""
    from impactbench.engines import EngineError

    from .store import FAILURE_CATEGORIES

    try:
        return play()
    except EngineError as error:
        category = getattr(error, "category", "diverged")
        return _failure(job, version, error, category if category in FAILURE_CATEGORIES else "diverged")
    except ValueError as error:
        return _failure(job, version, error, "unsupported")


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
    from .store import canonical_json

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
        outcome = _attempt(job, version, lambda: adapter.replay(scene, settings))
        if isinstance(outcome, JobResult):
            return outcome
        replays.append(outcome)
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

_BOOT = (
    "import json, sys; sys.path[:] = json.loads(sys.argv[2]); "
    "from impactbench.runner import _loader_main; "
    "_loader_main(int(sys.argv[1]), json.loads(sys.argv[3]))"
)
"""The loader's program: the parent's import path, then :func:`_loader_main` on the inherited socket."""


def _loader_main(fd: int, preload: Sequence[str] = ()) -> None:
    """The loader: load the engines named in ``preload`` once, then fork a worker per request.

    A request on the socket ``fd`` is a datagram (the worker's log path and environment, as JSON)
    carrying the worker's socket. Each worker is forked from this process, so it starts with what
    was loaded here and nothing else (no world has been built). When a worker ends, the loader
    sends its pid and exit status (minus the signal's number when a signal ended it). It leaves
    when the parent is gone, without the interpreter's tear-down. Its stdout and stderr are its
    log file, opened by the parent.
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent owns Ctrl-C
    control = socket.socket(fileno=fd)
    import impactbench.engines
    import impactbench.metrics  # noqa: F401  (imported before the first job's clock starts)

    _preload(preload)
    sys.stdout.flush()
    sys.stderr.flush()
    woken, wake = os.pipe()
    os.set_blocking(wake, False)
    signal.set_wakeup_fd(wake)
    signal.signal(signal.SIGCHLD, lambda *_: None)  # a worker's end wakes the loop below
    try:
        while True:
            readable, _, _ = select.select([control.fileno(), woken], [], [])
            if woken in readable:
                os.read(woken, 4096)
                _report_exits(control)
            if control.fileno() in readable:
                request, fds, _, _ = socket.recv_fds(control, 1 << 20, 1)
                if not request:
                    break  # the parent is gone
                if os.fork() == 0:
                    signal.set_wakeup_fd(-1)
                    signal.signal(signal.SIGCHLD, signal.SIG_DFL)
                    for fd_ in (control.detach(), woken, wake):
                        os.close(fd_)
                    _become_worker(fds[0], *json.loads(request))
                os.close(fds[0])
    except OSError:  # the parent closed its end while a report was on its way
        pass
    os._exit(0)


def _report_exits(control: socket.socket) -> None:
    """Send (pid, exit status) of every worker that has ended."""
    while True:
        try:
            pid, status = os.waitpid(-1, os.WNOHANG)
        except ChildProcessError:
            return
        if pid == 0:
            return
        control.send(json.dumps([pid, os.waitstatus_to_exitcode(status)]).encode())


def _become_worker(fd: int, log: str, environment: dict[str, str]) -> NoReturn:
    """The forked worker: its own log file as stdout and stderr, the parent's environment, then
    :func:`_serve` on the socket ``fd``; it leaves without the interpreter's tear-down."""
    out = os.open(log, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
    os.dup2(out, 1)
    os.dup2(out, 2)
    os.close(out)
    os.environ.clear()
    os.environ.update(environment)
    code = 0
    try:
        _serve(Connection(fd))
    except BaseException:  # outside a job (a result that cannot be sent): its last words, exit code 1
        traceback.print_exc()
        code = 1
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)


def _serve(conn: Connection) -> None:
    """A worker: say it is ready (with its pid), then run the jobs that arrive on ``conn`` until
    told to stop (or the parent is gone)."""
    conn.send(("ready", os.getpid()))
    last = time.monotonic()

    def tick() -> None:
        nonlocal last
        now = time.monotonic()
        if now - last > TICK_S:
            conn.send(("tick", None))
            last = now

    while True:
        try:
            job = conn.recv()
        except EOFError:
            return
        if job is None:  # leave at once: the results are sent, and the engines need no tear-down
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


def _preload(engines: Sequence[str]) -> None:
    """Make this process's planar and 3-D adapters of ``engines`` and import the code that scores
    replays (the spatial solver too when a 3-D adapter is made), so that the loader does it once
    while the parent plans, not every worker in its first jobs. An engine that cannot be loaded
    is skipped here: its jobs record why."""
    from . import compare, scene  # noqa: F401

    for name in engines:
        with contextlib.suppress(Exception):
            _adapter(name)
            if _adapter(name, 3) is not None:
                from . import bench3d, spatial  # noqa: F401


class _Loader:
    """The process a pool's workers are forked from, started by :mod:`subprocess` (a daemonic
    process, such as a Dask worker, may start it): it loads ``preload``'s engines once, while
    the parent plans, and each worker forked from it starts ready. It is single-threaded
    (OpenBLAS without threads), as a process that forks should be."""

    def __init__(self, log: Path, preload: Sequence[str] = ()) -> None:
        ours, theirs = socket.socketpair(socket.AF_UNIX, socket.SOCK_SEQPACKET)
        with theirs, log.open("ab") as out:
            self._popen = subprocess.Popen(
                [sys.executable, "-c", _BOOT, str(theirs.fileno()), json.dumps(sys.path), json.dumps(list(preload))],
                pass_fds=(theirs.fileno(),),
                stdin=subprocess.DEVNULL,
                stdout=out,
                stderr=out,
                env={**os.environ, **_WORKER_ENVIRONMENT, "OPENBLAS_NUM_THREADS": "1"},
            )
        self.log = log
        self._control = ours
        self._exits: dict[int, int] = {}

    def fork(self, log: Path) -> Connection:
        """The connection to a new worker, which says it is ready once the loader has forked it."""
        ours, theirs = socket.socketpair()
        with theirs:
            request = json.dumps([str(log), {**os.environ, **_WORKER_ENVIRONMENT}]).encode()
            with contextlib.suppress(OSError):  # a loader gone: the worker's socket reads as closed
                socket.send_fds(self._control, [request], [theirs.fileno()])
        return Connection(ours.detach())

    def exit_status(self, pid: int, timeout: float = 0.0) -> int | None:
        """The worker's exit status once the loader has reported it (waiting up to ``timeout`` s)."""
        deadline = time.monotonic() + timeout
        while pid not in self._exits:
            if not select.select([self._control], [], [], max(deadline - time.monotonic(), 0.0))[0]:
                return None
            report = self._control.recv(4096)
            if not report:
                return None  # the loader is gone (and with it the reports)
            ended, status = json.loads(report)
            self._exits[ended] = status
        return self._exits[pid]

    @property
    def exitcode(self) -> int | None:
        return self._popen.poll()

    def close(self) -> None:
        """Stop the loader (it leaves when its socket closes; killed if it does not at once)."""
        self._control.close()
        with contextlib.suppress(subprocess.TimeoutExpired):
            self._popen.wait(2.0)
            return
        self._popen.kill()
        self._popen.wait()


_WORKER_ENVIRONMENT = {"MUJOCO_GL": "disable"}
"""Set for the loader and its workers: they never render, so MuJoCo skips loading OpenGL."""


class _Process:
    """A worker forked by the pool's :class:`_Loader`; until it says it is ready (and gives its
    pid), it stands for the loader."""

    def __init__(self, loader: _Loader, log: Path) -> None:
        self.conn = loader.fork(log)
        self.pid: int | None = None
        self._loader = loader

    @property
    def loader_log(self) -> Path:
        """The loader's log: a worker's last words before it was forked."""
        return self._loader.log

    def is_alive(self) -> bool:
        return self.exitcode is None

    def kill(self) -> None:
        if self.pid is None:  # not forked yet: the loader is what hangs
            self._loader.close()
            return
        with contextlib.suppress(ProcessLookupError):
            os.kill(self.pid, signal.SIGKILL)

    def join(self, timeout: float) -> None:
        if self.pid is not None:
            self._loader.exit_status(self.pid, timeout)

    @property
    def exitcode(self) -> int | None:
        """The exit status; minus the signal's number when a signal ended it."""
        return self._loader.exitcode if self.pid is None else self._loader.exit_status(self.pid)


@dataclass
class _Worker:
    process: _Process
    stderr: Path
    queue: deque[Job] = field(default_factory=deque)
    """Jobs sent and not answered yet, the running one first."""
    deadline: float = field(default_factory=lambda: time.monotonic() + START_TIMEOUT_S)
    """When the running job is overdue, or (before it is ready) the worker's start (monotonic clock, s)."""
    ready: bool = False
    """Whether the worker has started and said so (a job's clock starts only then)."""

    @property
    def conn(self) -> Connection:
        return self.process.conn


class LocalPool:
    """``jobs`` local worker processes, forked from one loader process (a new interpreter that
    loaded the engines, so no engine state is inherited).

    Each worker holds up to :data:`PREFETCH` jobs, so that it starts the next
    as soon as one is done. Used as a context manager, the workers live across
    :meth:`run` calls (and start loading while the caller prepares its jobs);
    otherwise each :meth:`run` starts and stops its own. ``preload`` names the
    engines a worker loads before its first job (a replacement worker too).
    """

    def __init__(self, jobs: int | None = None, *, timeout: float = 30.0, preload: Sequence[str] = ()) -> None:
        if jobs is not None and jobs < 1:
            raise ValueError(f"--jobs must be >= 1, got {jobs}")
        if not timeout > 0:
            raise ValueError(f"--timeout must be positive, got {timeout}")
        self.jobs = jobs or os.cpu_count() or 1
        self.timeout = timeout
        self.preload = tuple(preload)
        self._folder: Path | None = None
        self._loader: _Loader | None = None
        self._workers: list[_Worker] = []
        self._selector: selectors.BaseSelector | None = None
        """The workers' connections, watched for answers (made once: one system call per wait)."""
        self._spawned = 0

    def __enter__(self) -> LocalPool:
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def start(self) -> None:
        """Start the workers (the loader loads the engines in the background); a no-op when started."""
        if self._folder is None:
            self._folder = Path(tempfile.mkdtemp(prefix="impactbench-workers-"))
            self._loader = _Loader(self._folder / "loader.log", self.preload)
            self._selector = selectors.DefaultSelector()
            self._workers = [self._spawn() for _ in range(self.jobs)]

    def close(self) -> None:
        """Stop the workers and the loader, and remove their log files."""
        _stop(*self._workers)
        self._workers = []
        if self._selector is not None:
            self._selector.close()
            self._selector = None
        if self._loader is not None:
            self._loader.close()
            self._loader = None
        if self._folder is not None:
            shutil.rmtree(self._folder, ignore_errors=True)
            self._folder = None

    def _spawn(self) -> _Worker:
        assert self._folder is not None and self._loader is not None and self._selector is not None
        stderr = self._folder / f"worker-{self._spawned}.log"
        self._spawned += 1
        worker = _Worker(_Process(self._loader, stderr), stderr)
        self._selector.register(worker.conn, selectors.EVENT_READ)
        return worker

    def _replace(self, i: int) -> None:
        """Stop worker ``i`` (dead or overdue) and start another in its place."""
        assert self._selector is not None
        self._selector.unregister(self._workers[i].conn)
        _stop(self._workers[i])
        self._workers[i] = self._spawn()

    def run(self, jobs: Iterable[Job], on_result: Callable[[JobResult], None]) -> None:
        """Run ``jobs``, calling ``on_result`` (in this process) as each finishes."""
        if self._folder is not None:
            self._loop(share(jobs, len(self._workers)), on_result)
            return
        with self:
            self._loop(share(jobs, len(self._workers)), on_result)

    def _loop(self, pending: list[deque[Job]], on_result: Callable[[JobResult], None]) -> None:
        """Hand out each worker's queue in ``pending`` until all are answered.

        A worker whose queue is empty takes the last job of the longest other
        queue (the work its owner would reach last); jobs given back by a
        replaced worker go first in its replacement's queue.
        """
        while True:
            left = sum(len(q) for q in pending)
            # Near the end no job waits behind another: an idle worker could have run it.
            depth = PREFETCH if left > PREFETCH * len(self._workers) else 1
            for worker, own in zip(self._workers, pending):
                while worker.ready and len(worker.queue) < depth and left:
                    job = own.popleft() if own else max(pending, key=len).pop()
                    try:
                        worker.conn.send(job)
                    except OSError:  # died while idle: its connection reads as closed below, and it is replaced
                        own.appendleft(job)
                        break
                    left -= 1
                    if not worker.queue:
                        worker.deadline = time.monotonic() + self.timeout
                    worker.queue.append(job)
            busy = [w for w in self._workers if w.queue]
            if not busy and not left:
                return
            waiting = [w for w in self._workers if w.queue or not w.ready]  # for an answer or to start
            soonest = min((w.deadline for w in waiting), default=time.monotonic() + 60.0)
            assert self._selector is not None
            events = self._selector.select(timeout=max(soonest - time.monotonic(), 0.0))
            ready = {key.fileobj for key, _ in events}
            for i, worker in enumerate(self._workers):
                result, gone = self._collect(worker, ready)
                if result is not None:
                    on_result(result)
                # A dead or killed worker is replaced; an adapter's exception leaves its worker alive.
                if gone:
                    pending[i].extendleft(reversed(worker.queue))  # sent, not started: the replacement runs them
                    worker.queue.clear()
                    self._replace(i)

    def _collect(self, worker: _Worker, ready: Collection[Any]) -> tuple[JobResult | None, bool]:
        """The worker's finished job, if any (a result, a crash or a timeout), and whether the
        worker is gone (dead, or killed for a timeout)."""
        job = worker.queue[0] if worker.queue else None
        if worker.conn in ready:
            try:
                kind, payload = worker.conn.recv()
            except (EOFError, OSError):
                worker.process.join(5.0)
                if not worker.ready:
                    raise RuntimeError(f"a worker failed to start: {_last_words(worker)}") from None
                if job is None:  # died while idle: nothing to record
                    return None, True
                worker.queue.popleft()
                return JobResult(job.index, "unknown", "crashed", reason=_last_words(worker)), True
            if kind == "ready":
                worker.ready = True
                worker.process.pid = payload
                return None, False
            if kind == "tick":
                worker.deadline = time.monotonic() + self.timeout
                return None, False
            worker.queue.popleft()
            worker.deadline = time.monotonic() + self.timeout  # the next queued job starts now
            result: JobResult = payload
            return result, False
        if not worker.ready and time.monotonic() >= worker.deadline:
            worker.process.kill()
            worker.process.join(5.0)
            loading = ", ".join(self.preload) or "impactbench"
            raise RuntimeError(
                f"a worker did not start within {START_TIMEOUT_S:g} s (loading {loading}); "
                f"its last stderr lines: {stderr_tail(self._loader.log) if self._loader else 'none'}"
            )
        if job is not None and time.monotonic() >= worker.deadline:
            worker.process.kill()
            worker.process.join(5.0)
            worker.queue.popleft()
            reason = f"killed after {self.timeout:g} s without an answer"
            return JobResult(job.index, "unknown", "timeout", reason=reason), True
        return None, False


def share(jobs: Iterable[Job], workers: int) -> list[deque[Job]]:
    """One queue per worker, each in the jobs' order: a group's jobs in one queue, jobs of no group in turn."""
    queues: list[deque[Job]] = [deque() for _ in range(workers)]
    for i, job in enumerate(jobs):
        queues[(i if job.group is None else job.group) % workers].append(job)
    return queues


def _last_words(worker: _Worker) -> str:
    """How the worker ended and its last stderr lines (the loader's, if it never started)."""
    process = worker.process
    who = "worker" if process.pid is not None else "worker's loader"
    code = process.exitcode
    how = f"signal {signal.Signals(-code).name}" if code is not None and code < 0 else f"exit code {code}"
    tail = stderr_tail(worker.stderr if process.pid is not None else process.loader_log)
    return f"{who} died ({how}); last stderr lines:\n{tail}" if tail else f"{who} died ({how}); no stderr output"


def _stop(*workers: _Worker) -> None:
    """Stop workers: ask the idle ones to leave (all at once), kill those that do not (and busy ones at once)."""
    asked = []
    for worker in workers:
        with contextlib.suppress(OSError, ValueError):
            if worker.process.is_alive() and not worker.queue:
                worker.conn.send(None)
                asked.append(worker)
    deadline = time.monotonic() + 2.0
    for worker in asked:
        worker.process.join(max(deadline - time.monotonic(), 0.0))
    for worker in workers:
        if worker.process.is_alive():
            worker.process.kill()
            worker.process.join(5.0)
        worker.conn.close()


# ---------------------------------------------------------------------------
# Dask distributed
# ---------------------------------------------------------------------------


_sidecars = threading.local()
"""On a Dask worker: per worker thread, the local pool that runs its replays."""


def _sidecar(timeout: float) -> LocalPool:
    """This thread's one-worker pool with ``timeout`` (kept between chunks; stopped at exit)."""
    pool: LocalPool | None = getattr(_sidecars, "pool", None)
    if pool is None or pool.timeout != timeout:
        if pool is not None:
            pool.close()
        pool = LocalPool(1, timeout=timeout)
        pool.start()
        atexit.register(pool.close)
        _sidecars.pool = pool
    return pool


def _run_chunk(jobs: Sequence[Job], timeout: float | None = None) -> list[JobResult]:
    """A chunk's results, on a Dask worker: with ``timeout``, each job runs in a child
    process of the worker with the local pool's timeout and crash handling; without, here."""
    if timeout is None:
        return [run_job(job) for job in jobs]
    results: list[JobResult] = []
    _sidecar(timeout).run(jobs, results.append)
    return results


class DaskPool:
    """The jobs on an existing ``distributed`` cluster at ``address`` (``tcp://host:port``).

    Each Dask worker thread runs its chunks' replays in a child process of its
    own, kept between chunks: a replay past ``timeout`` seconds kills that child
    and is recorded as ``timeout``, one that kills it as ``crashed`` with its
    last stderr lines, as in :class:`LocalPool`.
    """

    def __init__(self, address: str, *, chunk: int = 32, timeout: float = 30.0) -> None:
        if not timeout > 0:
            raise ValueError(f"--timeout must be positive, got {timeout}")
        self.address = address
        self.chunk = chunk
        self.timeout = timeout

    def run(self, jobs: Iterable[Job], on_result: Callable[[JobResult], None]) -> None:
        """Run ``jobs`` in chunks of ``chunk`` on the cluster, calling ``on_result`` here."""
        from distributed import Client, as_completed

        listed = list(jobs)
        chunks = [listed[i : i + self.chunk] for i in range(0, len(listed), self.chunk)]
        with Client(self.address) as client:
            futures = {client.submit(_run_chunk, c, self.timeout, pure=False): c for c in chunks}
            running = as_completed(futures)
            for future in running:
                chunk = futures.pop(future)
                try:
                    results = future.result()
                except Exception as error:  # a lost worker, or an error outside the engines
                    if len(chunk) > 1:  # run each job alone, so only the culprit is recorded
                        for job in chunk:
                            single = client.submit(_run_chunk, [job], self.timeout, pure=False)
                            futures[single] = [job]
                            running.add(single)
                        continue
                    reason = f"{type(error).__name__} on the cluster: {error}"[:2000]
                    results = [JobResult(chunk[0].index, "unknown", "crashed", reason=reason)]
                for result in results:
                    on_result(result)
