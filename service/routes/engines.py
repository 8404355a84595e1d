"""``POST /compare`` (replays in the worker pool, planar or 3-D) and ``GET /engines``."""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter, Depends, FastAPI, Request
from fastapi.responses import Response
from starlette.types import Receive

from ..access import bearer_credentials, check_token, require_token
from ..bodies import body_doc, parse
from ..config import ServiceConfig
from ..errors import ApiError, json_response
from ..pool import PoolError, ReplayPool
from ..schemas import Compare3DResponse, CompareRequest, CompareResponse, EngineInfo, SettingsIn
from ..worker import INVALID_INPUT, Compare3DJob, CompareJob, EngineListing
from . import COMPARE_ERRORS, WORKER_ERRORS
from .jobs import pool_error, run_job

__all__ = ["compare_answer", "engine_labels", "router", "scene3d_of"]

router = APIRouter(tags=["engines"])

_CAPPED_PARAMS = ("iteration", "substep")
"""``params`` knobs whose name holds one of these are capped like ``iterations``."""


@router.post(
    "/compare",
    response_model=CompareResponse | Compare3DResponse,
    responses=COMPARE_ERRORS,
    dependencies=[Depends(require_token)],
    openapi_extra=body_doc(CompareRequest),
)
async def compare(http: Request) -> Response:
    """Replay a scene in each engine (in a worker process, within the time budget); the object of
    ``impactbench compare --json``. A 3-D scene (``"dimension": 3``) answers as ``compare SCENE3D``."""
    return await compare_answer(http.app, http.receive, await http.body(), http.headers.get("authorization"))


async def compare_answer(app: FastAPI, receive: Receive, body: bytes, authorization: str | None) -> Response:
    """The whole of ``POST /compare`` once the body is read (shared with the edge's fast path):
    the bearer token of ``authorization`` (the header), the request, the job in a worker."""
    config: ServiceConfig = app.state.config
    check_token(config, bearer_credentials(authorization))
    job = _job(parse(CompareRequest, body), config)
    return await run_job(app.state.pool, receive, job, "compare")


def _job(request: CompareRequest, config: ServiceConfig) -> CompareJob | Compare3DJob:
    """The validated job: one scene, known engines, settings within the service's bounds.

    The scene's analytic solution is left to the worker (it is part of the compare)."""
    if (request.scene is None) == (request.scenario is None):
        raise ApiError.invalid(None, "give exactly one of scene or scenario")
    spatial = scene3d_of(request.scene)
    if spatial is not None:
        if request.settings is not None:
            message = "not taken for a 3-D scene: name an engine's preset as name:preset in engines"
            raise ApiError.invalid("settings", message)
        return Compare3DJob(scene=spatial, engines=engine_labels(request.engines, "engines"), preset=request.preset)
    scene, target = _scene(request)
    engines = engine_labels(request.engines, "engines", presets=False)
    settings = None
    if request.settings is not None:
        settings = {name: _bounded(name, chosen, engines, config) for name, chosen in request.settings.items()}
    return CompareJob(scene=scene, engines=engines, preset=request.preset, settings=settings, target=target)


def engine_labels(requested: list[str] | None, field: str, *, presets: bool = True) -> tuple[str, ...]:
    """Known engines (each ``name``, or ``name:preset`` when ``presets``), repeats dropped; every
    registered engine when None."""
    from impactbench.engines import engine_names

    known = engine_names()
    labels = tuple(dict.fromkeys(requested or known))
    for i, label in enumerate(labels):
        name = label.partition(":")[0] if presets else label
        if name not in known:
            raise ApiError.invalid(f"{field}[{i}]", f"unknown engine {label!r}; known: {', '.join(known)}")
    return labels


def scene3d_of(data: dict[str, Any] | None, field: str = "scene") -> Any:
    """The Scene3D of a scene object that declares ``"dimension": 3`` (422 naming ``field`` if invalid), else None."""
    from impactbench.scene3d import is_scene3d, scene_from_dict

    if data is None or not is_scene3d(data):
        return None
    try:
        return scene_from_dict(data)
    except (*INVALID_INPUT, KeyError, RecursionError) as error:
        raise ApiError.invalid(field, str(error) or type(error).__name__) from None


def _scene(request: CompareRequest) -> tuple[Any, str]:
    from impactbench.registry import scenario
    from impactbench.scene import scene_from_dict

    field = "scene" if request.scene is not None else "scenario"
    try:
        scene = scene_from_dict(request.scene) if request.scene is not None else scenario(request.scenario or "")
    except (*INVALID_INPUT, KeyError, RecursionError) as error:
        raise ApiError.invalid(field, str(error) or type(error).__name__) from None
    return scene, field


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
            raise pool_error(error) from None
        if status != "ok":
            raise ApiError(503, f"the engines could not be listed: {payload}")
        cache[names] = payload
    return json_response(cache[names])
