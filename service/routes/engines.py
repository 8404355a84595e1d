"""``POST /compare`` (replays in the worker pool) and ``GET /engines``."""

from __future__ import annotations

import asyncio
import contextlib
import math
from collections.abc import Coroutine, Iterator, Mapping
from typing import Any, TypeVar

from fastapi import APIRouter, Depends, Request
from fastapi.responses import Response

from ..access import get_config, require_token
from ..bodies import body_doc, parse
from ..config import ServiceConfig
from ..errors import ApiError, json_response
from ..pool import BudgetExceeded, PoolBusy, PoolClosed, PoolError, PoolUnavailable, ReplayPool, WorkerCrashed
from ..schemas import CompareRequest, CompareResponse, EngineInfo, SettingsIn
from ..worker import INVALID_INPUT, CompareJob, EngineListing
from . import COMPARE_ERRORS, WORKER_ERRORS

router = APIRouter(tags=["engines"])
_T = TypeVar("_T")

_CAPPED_PARAMS = ("iteration", "substep")
"""``params`` knobs whose name holds one of these are capped like ``iterations``."""


@router.post(
    "/compare",
    response_model=CompareResponse,
    responses=COMPARE_ERRORS,
    dependencies=[Depends(require_token)],
    openapi_extra=body_doc(CompareRequest),
)
async def compare(http: Request) -> Response:
    """Replay a scene in each engine (in a worker process, within the time budget);
    the object of ``impactbench compare --json``."""
    job = _job(parse(CompareRequest, await http.body()), get_config(http))
    pool: ReplayPool = http.app.state.pool
    try:
        status, payload = await _unless_client_leaves(http, pool.run(job))
    except PoolError as error:
        raise _pool_error(error) from None
    if status != "ok":
        raise ApiError.invalid(None, payload if status == "invalid" else f"the compare failed: {payload}")
    _require_finite(payload)
    return json_response(payload)


async def _unless_client_leaves(http: Request, work: Coroutine[Any, Any, _T]) -> _T:
    """Await ``work``; if the client disconnects first, cancel it (the pool kills the worker)."""
    job = asyncio.ensure_future(work)
    gone = asyncio.ensure_future(_disconnected(http))
    try:
        await asyncio.wait({job, gone}, return_when=asyncio.FIRST_COMPLETED)
    finally:
        gone.cancel()
    if not job.done():
        job.cancel()
        with contextlib.suppress(asyncio.CancelledError):
            await job
        raise ApiError(503, "the client disconnected; the replay was cancelled")
    return job.result()


async def _disconnected(http: Request) -> None:
    while (await http.receive())["type"] != "http.disconnect":
        pass


def _pool_error(error: PoolError) -> ApiError:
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


def _job(request: CompareRequest, config: ServiceConfig) -> CompareJob:
    """The validated job: one scene, known engines, settings within the service's bounds."""
    from impactbench.engines import engine_names

    scene = _scene(request)
    known = engine_names()
    engines = tuple(dict.fromkeys(request.engines or known))
    for i, name in enumerate(engines):
        if name not in known:
            raise ApiError.invalid(f"engines[{i}]", f"unknown engine {name!r}; known: {', '.join(known)}")
    settings = None
    if request.settings is not None:
        settings = {name: _bounded(name, chosen, engines, config) for name, chosen in request.settings.items()}
    return CompareJob(scene=scene, engines=engines, preset=request.preset, settings=settings)


def _scene(request: CompareRequest) -> Any:
    from impactbench.registry import scenario
    from impactbench.scene import analytic, scene_from_dict

    if (request.scene is None) == (request.scenario is None):
        raise ApiError.invalid(None, "give exactly one of scene or scenario")
    field = "scene" if request.scene is not None else "scenario"
    try:
        scene = scene_from_dict(request.scene) if request.scene is not None else scenario(request.scenario or "")
        truth = analytic(scene)  # refuse a scene the solver cannot answer before it takes a worker
    except (*INVALID_INPUT, KeyError, RecursionError) as error:
        raise ApiError.invalid(field, str(error) or type(error).__name__) from None
    bad = [name for name, value in _floats(truth.outcome.to_dict()) if not math.isfinite(value)]
    if bad:
        raise ApiError.invalid(field, f"the analytic solution is not finite in {', '.join(bad[:5])}")
    return scene


def _bounded(name: str, chosen: SettingsIn, engines: tuple[str, ...], config: ServiceConfig) -> dict[str, Any]:
    where = f"settings.{name}"
    if name not in engines:
        raise ApiError.invalid(where, f"settings for an engine not in this compare ({', '.join(engines)})")
    if chosen.dt < config.min_dt:
        raise ApiError.invalid(f"{where}.dt", f"must be >= {config.min_dt:g} s (IMPACTBENCH_MIN_DT), got {chosen.dt!r}")
    if chosen.max_steps > config.max_steps:
        limit = f"must be <= {config.max_steps} (IMPACTBENCH_MAX_STEPS), got {chosen.max_steps!r}"
        raise ApiError.invalid(f"{where}.max_steps", limit)
    if chosen.iterations > config.max_iterations:
        limit = f"must be <= {config.max_iterations} (IMPACTBENCH_MAX_ITERATIONS), got {chosen.iterations!r}"
        raise ApiError.invalid(f"{where}.iterations", limit)
    for key, value in chosen.params.items():
        if any(part in key.lower() for part in _CAPPED_PARAMS) and _too_big(value, config.max_iterations):
            limit = f"must be <= {config.max_iterations} (IMPACTBENCH_MAX_ITERATIONS), got {value!r}"
            raise ApiError.invalid(f"{where}.params.{key}", limit)
    return chosen.model_dump()


def _too_big(value: Any, limit: int) -> bool:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return False  # the adapter checks the type
    return not value <= limit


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


def _require_finite(payload: Mapping[str, Any]) -> None:
    """The analytic parts must be finite (engine numbers may be null: an engine's own failure)."""
    bad = [name for name, value in _named_floats(payload) if not math.isfinite(value)]
    if bad:
        raise ApiError.invalid(None, f"the analytic solution is not finite in {', '.join(bad[:5])}")


def _named_floats(payload: Mapping[str, Any]) -> Iterator[tuple[str, float]]:
    for part in ("truth", "model"):
        yield from _floats(payload.get(part), part)


@router.get("/engines", response_model=list[EngineInfo], responses=WORKER_ERRORS)
async def engines(http: Request) -> Response:
    """Each registered engine: name, version and presets, or why it cannot load (asked of a worker
    process, so that no engine library is loaded into the server; remembered once answered)."""
    from impactbench.engines import engine_names

    names = engine_names()
    cache: dict[tuple[str, ...], Any] = http.app.state.engine_listing
    if names not in cache:
        pool: ReplayPool = http.app.state.pool
        try:
            status, payload = await pool.run(EngineListing())
        except PoolError as error:
            raise _pool_error(error) from None
        if status != "ok":
            raise ApiError(503, f"the engines could not be listed: {payload}")
        cache[names] = payload
    return json_response(cache[names])
