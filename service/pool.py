"""A pool of replay worker processes, driven from the server's event loop.

Each worker is a ``spawn``-ed process with a pipe; the event loop listens
on the pipe for the worker's whole life (one ``loop.add_reader``), so no
thread is tied up, ``/healthz`` answers at once while replays run, and a
dispatch costs one pickled send and one wake-up each way (no per-job reader
registration, no helper task: ``benchmarks/bench_service.py`` measures it). A job past its budget gets its worker
killed (SIGKILL) and replaced; a worker that dies mid-job is reported with
its exit signal and the tail of its output; both leave the pool whole.
"""

from __future__ import annotations

import asyncio
import collections
import contextlib
import multiprocessing
import os
import signal
import tempfile
from typing import Any

from .worker import serve

__all__ = ["BudgetExceeded", "PoolBusy", "PoolClosed", "PoolUnavailable", "ReplayPool", "WorkerCrashed"]

_LAST_WORDS_BYTES = 4000
_START_TIMEOUT_S = 120.0


class PoolError(Exception):
    """A job that got no answer from a worker."""


class BudgetExceeded(PoolError):
    """The job ran past its wall-clock budget; its worker was killed."""


class WorkerCrashed(PoolError):
    """The worker process died during the job; the message carries its last output."""


class PoolBusy(PoolError):
    """Too many jobs are already waiting for a worker."""


class PoolUnavailable(PoolError):
    """No worker became free in time."""


class PoolClosed(PoolError):
    """The pool was shut down (the server is stopping); running jobs were cancelled."""


class _Worker:
    """One process, its pipe (read by an event-loop callback for its whole life) and its log file."""

    def __init__(self, context: Any, log_dir: str, loop: asyncio.AbstractEventLoop) -> None:
        fd, self.log_path = tempfile.mkstemp(prefix="worker-", suffix=".log", dir=log_dir)
        os.close(fd)
        self.conn, child = context.Pipe()
        self.process = context.Process(target=serve, args=(child, self.log_path), daemon=True)
        self.process.start()
        child.close()
        self.dead = False
        """The pipe closed: the process is gone (or going)."""
        self._loop = loop
        self._inbox: collections.deque[Any] = collections.deque()
        self._waiter: asyncio.Future[Any] | None = None
        loop.add_reader(self.conn.fileno(), self._on_readable)

    def _on_readable(self) -> None:
        try:
            self._inbox.append(self.conn.recv())
        except (EOFError, OSError):
            self._stop_listening()
        waiter, self._waiter = self._waiter, None
        if waiter is not None and not waiter.done():
            if self._inbox:
                waiter.set_result(self._inbox.popleft())
            else:
                waiter.set_exception(EOFError("the worker's pipe closed"))

    def _stop_listening(self) -> None:
        if not self.dead:
            self.dead = True
            with contextlib.suppress(ValueError, OSError):
                self._loop.remove_reader(self.conn.fileno())

    async def message(self) -> Any:
        """The worker's next message; EOFError once its pipe has closed."""
        if self._inbox:
            return self._inbox.popleft()
        if self.dead:
            raise EOFError("the worker's pipe closed")
        self._waiter = self._loop.create_future()
        return await self._waiter

    def kill(self) -> None:
        """SIGKILL (idempotent; safe in a signal handler)."""
        pid = self.process.pid
        if pid is not None:
            with contextlib.suppress(ProcessLookupError):
                os.kill(pid, signal.SIGKILL)

    def reap(self) -> None:
        """Kill, wait for the process and remove its pipe and log."""
        self.kill()
        self._stop_listening()
        self.process.join(timeout=5)
        self.conn.close()
        with contextlib.suppress(OSError):
            os.unlink(self.log_path)

    def clear_log(self) -> None:
        with contextlib.suppress(OSError):
            os.truncate(self.log_path, 0)

    def death(self) -> str:
        """How the process ended and the tail of what it wrote."""
        self.process.join(timeout=5)
        code = self.process.exitcode
        if code is not None and code < 0:
            how = f"killed by {signal.Signals(-code).name}"
        else:
            how = f"exited with status {code}"
        try:
            with open(self.log_path, "rb") as log:
                log.seek(max(0, os.path.getsize(self.log_path) - _LAST_WORDS_BYTES))
                words = log.read().decode("utf-8", "replace").strip()
        except OSError:
            words = ""
        return f"{how}; last output: {words}" if words else f"{how}; no output"


class ReplayPool:
    """``size`` worker processes, each running one job (a picklable callable) at a time."""

    def __init__(self, *, size: int, budget_s: float, max_waiting: int, wait_s: float) -> None:
        self.size = size
        self.budget_s = budget_s
        self.max_waiting = max_waiting
        self.wait_s = wait_s
        self._context = multiprocessing.get_context("spawn")
        self._log_dir = tempfile.mkdtemp(prefix="impactbench-workers-")
        self._workers: set[_Worker] = set()
        self._idle: asyncio.Queue[_Worker] | None = None
        self._admitting: set[asyncio.Task[None]] = set()
        self._waiting = 0
        self._closed = False

    @property
    def ready(self) -> int:
        """Workers idle now."""
        return 0 if self._idle is None else self._idle.qsize()

    def start(self) -> None:
        """Start the workers (idempotent; needs the running event loop)."""
        if self._idle is None and not self._closed:
            self._idle = asyncio.Queue()
            for _ in range(self.size):
                self._spawn()

    def _spawn(self) -> None:
        worker = _Worker(self._context, self._log_dir, asyncio.get_running_loop())
        self._workers.add(worker)
        task = asyncio.get_running_loop().create_task(self._admit(worker))
        self._admitting.add(task)  # keep a reference until it is done
        task.add_done_callback(self._admitting.discard)

    async def _admit(self, worker: _Worker) -> None:
        """Put a new worker in the idle queue once it says it is ready."""
        try:
            async with asyncio.timeout(_START_TIMEOUT_S):
                await worker.message()
        except (EOFError, OSError, TimeoutError):
            self._workers.discard(worker)
            worker.reap()
            if not self._closed:  # a worker that cannot start: try again, not in a tight loop
                await asyncio.sleep(1.0)
                self._spawn()
            return
        if self._closed:
            worker.reap()
        elif self._idle is not None:
            self._idle.put_nowait(worker)

    async def run(self, job: Any) -> tuple[str, Any]:
        """The worker's ``(status, payload)`` for ``job``; a PoolError if there is none."""
        if self._closed:
            raise PoolClosed("the server is shutting down")
        self.start()
        assert self._idle is not None
        worker = await self._idle_worker()
        return await self._run_on(worker, job)

    async def _idle_worker(self) -> _Worker:
        """An idle, live worker: at once if one is free, else after waiting (bounded in number and time)."""
        assert self._idle is not None
        while True:
            if not self._idle.empty():
                worker = self._idle.get_nowait()
            elif self._waiting >= self.max_waiting:
                raise PoolBusy(f"{self._waiting} jobs are already waiting for a worker")
            else:
                self._waiting += 1
                try:
                    async with asyncio.timeout(self.wait_s):
                        worker = await self._idle.get()
                except TimeoutError:
                    raise PoolUnavailable(f"no replay worker became free within {self.wait_s:g} s") from None
                finally:
                    self._waiting -= 1
            if not worker.dead:
                return worker
            self._replace(worker)  # it died while idle: its job would go nowhere

    async def _run_on(self, worker: _Worker, job: Any) -> tuple[str, Any]:
        worker.clear_log()
        try:
            worker.conn.send(job)
            async with asyncio.timeout(self.budget_s):
                answer: tuple[str, Any] = await worker.message()
        except TimeoutError:
            self._replace(worker)
            raise BudgetExceeded(
                f"the job ran past its budget of {self.budget_s:g} s (IMPACTBENCH_COMPARE_BUDGET_S); "
                "its worker process was killed"
            ) from None
        except (EOFError, OSError):
            if self._closed:
                raise PoolClosed("the server is shutting down; the replay was cancelled") from None
            words = worker.death()
            self._replace(worker)
            raise WorkerCrashed(f"the replay's worker process crashed: {words}") from None
        except asyncio.CancelledError:  # the client left or the server is stopping
            self._replace(worker)
            raise
        if self._idle is not None and not self._closed:
            self._idle.put_nowait(worker)
        return answer

    def _replace(self, worker: _Worker) -> None:
        self._workers.discard(worker)
        worker.reap()
        if not self._closed:
            self._spawn()

    def cancel_all(self) -> None:
        """Stop at once: kill every worker (running jobs end as PoolClosed). Safe in a signal handler."""
        self._closed = True
        for worker in list(self._workers):
            worker.kill()

    def close(self) -> None:
        """Kill and reap every worker and remove their logs."""
        self.cancel_all()
        for worker in list(self._workers):
            worker.reap()
        self._workers.clear()
        with contextlib.suppress(OSError):
            os.rmdir(self._log_dir)
