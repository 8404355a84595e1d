"""Running a validated job in the replay worker pool, and the answers of its failures.

Shared by every route whose work runs in a worker (``/compare``, ``/probe``,
a 3-D ``/solve``): the same budget (504), crash (502), queue (429, 503) and
disconnect rules. A job answers strict JSON bytes, sent as they are.
"""

from __future__ import annotations

import asyncio
from collections.abc import Coroutine
from typing import Any, TypeVar

from fastapi.responses import Response
from starlette.types import Receive

from ..errors import ApiError
from ..pool import BudgetExceeded, PoolBusy, PoolClosed, PoolError, PoolUnavailable, ReplayPool, WorkerCrashed

__all__ = ["pool_error", "run_job", "unless_client_leaves"]

_T = TypeVar("_T")


async def run_job(pool: ReplayPool, receive: Receive, job: Any, what: str) -> Response:
    """The job's JSON answer (200), or its failure as an ApiError; cancelled if the client leaves."""
    try:
        status, payload = await unless_client_leaves(receive, pool.run(job))
    except PoolError as error:
        raise pool_error(error) from None
    if status == "invalid":
        raise ApiError.invalid(*payload)
    if status != "ok":
        raise ApiError.invalid(None, f"the {what} failed: {payload}")
    return Response(payload, media_type="application/json")


async def unless_client_leaves(receive: Receive, work: Coroutine[Any, Any, _T]) -> _T:
    """Await ``work`` in this task; if the client disconnects first, cancel it (the pool kills
    the worker) and answer 503. One watcher task, no other hop through the event loop."""
    request = asyncio.current_task()
    assert request is not None
    left = False

    async def watch() -> None:
        nonlocal left
        await _disconnected(receive)
        left = True
        request.cancel()

    watcher = asyncio.ensure_future(watch())
    try:
        return await work
    except asyncio.CancelledError:
        if not left:
            raise  # the server is stopping
        request.uncancel()
        raise ApiError(503, "the client disconnected; the replay was cancelled") from None
    finally:
        watcher.cancel()


async def _disconnected(receive: Receive) -> None:
    while (await receive())["type"] != "http.disconnect":
        pass


def pool_error(error: PoolError) -> ApiError:
    """The answer for a job that got no result from a worker."""
    statuses: list[tuple[type[PoolError], int, dict[str, str]]] = [
        (BudgetExceeded, 504, {}),
        (WorkerCrashed, 502, {}),
        (PoolBusy, 429, {"Retry-After": "1"}),
        (PoolUnavailable, 503, {"Retry-After": "5"}),
        (PoolClosed, 503, {"Connection": "close"}),
    ]
    for kind, status, headers in statuses:
        if isinstance(error, kind):
            return ApiError(status, str(error), headers=headers)
    return ApiError(503, str(error))
