"""``POST /probe``: the rotation probe of a 3-D scene, in the worker pool (``impactbench probe --json``)."""

from __future__ import annotations

from fastapi import APIRouter, Depends, Request
from fastapi.responses import Response

from ..access import require_token
from ..bodies import body_doc, parse
from ..config import ServiceConfig
from ..errors import ApiError
from ..schemas import ProbeRequest, ProbeResponse
from ..worker import ProbeJob
from . import COMPARE_ERRORS
from .engines import engine_labels, scene3d_of
from .jobs import run_job

__all__ = ["router"]

router = APIRouter(tags=["engines"])


@router.post(
    "/probe",
    response_model=ProbeResponse,
    responses=COMPARE_ERRORS,
    dependencies=[Depends(require_token)],
    openapi_extra=body_doc(ProbeRequest),
)
async def probe(http: Request) -> Response:
    """Turn a 3-D scene about its contact normal through the angles, replay it in each engine and
    give the spread of the answers turned back (velocity error over C0: zero for an isotropic
    friction cone). One job in a worker process, under the compare budget; the angles and
    engines are capped (IMPACTBENCH_MAX_PROBE_ANGLES, IMPACTBENCH_MAX_PROBE_ENGINES)."""
    config: ServiceConfig = http.app.state.config
    job = _job(parse(ProbeRequest, await http.body()), config)
    return await run_job(http.app.state.pool, http.receive, job, "probe")


def _job(request: ProbeRequest, config: ServiceConfig) -> ProbeJob:
    if len(request.angles) > config.max_probe_angles:
        limit = f"at most {config.max_probe_angles} angles (IMPACTBENCH_MAX_PROBE_ANGLES), got {len(request.angles)}"
        raise ApiError.invalid("angles", limit)
    engines = engine_labels(request.engines, "engines")
    if len(engines) > config.max_probe_engines:
        limit = f"at most {config.max_probe_engines} engines (IMPACTBENCH_MAX_PROBE_ENGINES), got {len(engines)}"
        raise ApiError.invalid("engines", limit)
    scene = scene3d_of(request.scene)
    if scene is None:
        raise ApiError.invalid("scene", 'must be a 3-D scene ("dimension": 3)')
    return ProbeJob(scene=scene, engines=engines, angles=tuple(request.angles), preset=request.preset)
