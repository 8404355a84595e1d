"""A pool of replay worker processes, driven from the server's event loop.

Each worker is a ``spawn``-ed process with a pipe; the event loop waits on
the pipe (``loop.add_reader``), so no thread is tied up and ``/healthz``
answers at once while replays run. A job past its budget gets its worker
killed (SIGKILL) and replaced; a worker that dies mid-job is reported with
its exit signal and the tail of its output; both leave the pool whole.
"""

from __future__ import annotations

import asyncio
import contextlib
import multiprocessing
import os
import signal
import tempfile
from multiprocessing.connection import Connection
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
    """One process, its pipe and its log file."""

    def __init__(self, context: Any, log_dir: str) -> None:
        fd, self.log_path = tempfile.mkstemp(prefix="worker-", suffix=".log", dir=log_dir)
        os.close(fd)
        self.conn, child = context.Pipe()
        self.process = context.Process(target=serve, args=(child, self.log_path), daemon=True)
        self.process.start()
        child.close()

    def kill(self) -> None:
        """SIGKILL (idempotent; safe in a signal handler)."""
        pid = self.process.pid
        if pid is not None:
            with contextlib.suppress(ProcessLookupError):
                os.kill(pid, signal.SIGKILL)

    def reap(self) -> None:
        """Kill, wait for the process and remove its pipe and log."""
        self.kill()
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
        worker = _Worker(self._context, self._log_dir)
        self._workers.add(worker)
        task = asyncio.get_running_loop().create_task(self._admit(worker))
        self._admitting.add(task)  # keep a reference until it is done
        task.add_done_callback(self._admitting.discard)

    async def _admit(self, worker: _Worker) -> None:
        """Put a new worker in the idle queue once it says it is ready."""
        try:
            await asyncio.wait_for(_receive(worker.conn), _START_TIMEOUT_S)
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
        if self._idle.empty() and self._waiting >= self.max_waiting:
            raise PoolBusy(f"{self._waiting} compares are already waiting for a worker")
        self._waiting += 1
        try:
            worker = await asyncio.wait_for(self._idle.get(), self.wait_s)
        except TimeoutError:
            raise PoolUnavailable(f"no replay worker became free within {self.wait_s:g} s") from None
        finally:
            self._waiting -= 1
        return await self._run_on(worker, job)

    async def _run_on(self, worker: _Worker, job: Any) -> tuple[str, Any]:
        worker.clear_log()
        try:
            worker.conn.send(job)
            answer: tuple[str, Any] = await asyncio.wait_for(_receive(worker.conn), self.budget_s)
        except TimeoutError:
            self._replace(worker)
            raise BudgetExceeded(
                f"the compare ran past its budget of {self.budget_s:g} s (IMPACTBENCH_COMPARE_BUDGET_S); "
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


async def _receive(conn: Connection) -> Any:
    """``conn.recv()`` once the pipe is readable, without blocking the event loop."""
    loop = asyncio.get_running_loop()
    readable: asyncio.Future[None] = loop.create_future()
    fd = conn.fileno()

    def wake() -> None:
        if not readable.done():
            readable.set_result(None)

    loop.add_reader(fd, wake)
    try:
        await readable
    finally:
        loop.remove_reader(fd)
    return conn.recv()
