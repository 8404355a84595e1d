"""``POST /solve`` and ``POST /diagram``: one impact by Routh's method."""

from __future__ import annotations

import math
from typing import Annotated

import numpy as np
from fastapi import APIRouter, FastAPI, Query, Request
from fastapi.concurrency import run_in_threadpool
from fastapi.exceptions import RequestValidationError
from fastapi.responses import Response
from starlette.types import Receive

from impactbench.impact import Impact
from impactbench.routh import Outcome, approach_velocities

from ..bodies import body_doc, parse
from ..errors import ApiError, json_response
from ..schemas import BodyIn, DiagramFormat, Solve3DResponse, SolveRequest, SolveSceneRequest
from ..schemas import Outcome as OutcomeModel
from ..worker import Solve3DJob
from . import INVALID, WORKER_ERRORS
from .engines import scene3d_of
from .jobs import run_job

router = APIRouter(tags=["solve"])

_C0_INPUTS = (("body2", "v"), ("body2", "omega"), ("body2", "x"), ("body1", "v"), ("body1", "omega"), ("body1", "x"))


def solve_request(request: SolveRequest) -> Outcome:
    """The outcome of one request; ApiError (422) for input the library refuses
    or an outcome that is not finite (a solver failure at the edge of float range)."""
    try:
        impact = request.to_impact()
    except ValueError as error:
        raise ApiError.invalid(*_blame(str(error))) from None
    try:
        outcome = impact.solve()
    except ValueError as error:
        if "not approaching" in str(error):
            raise ApiError.invalid(None, _not_approaching(request, impact)) from None
        raise ApiError.invalid(*_blame(str(error))) from None
    except (ArithmeticError, RuntimeError) as error:  # the solver's own failure on extreme input
        raise ApiError.invalid(None, f"the solver failed on this input ({type(error).__name__}: {error})") from None
    bad = _non_finite(outcome)
    if bad:
        raise ApiError.invalid(
            None,
            f"the solution is not finite in {', '.join(bad)}: the inputs are beyond the solver's floating-point range",
        )
    return outcome


def _blame(message: str) -> tuple[str | None, str]:
    """(field, message) from the library's words: ``"body1.k: ..."`` or ``"mu_static must ..."``."""
    head, sep, rest = message.partition(": ")
    if sep and (head in ("body1", "body2") or head.startswith(("body1.", "body2."))):
        return head, rest
    first = message.split(" ", 1)[0]
    return (first if first in ("e", "mu", "mu_static", "law") else None), message


_FLOATS = ("I_N", "I_F", "energy_loss", "S0", "C0", "a", "b", "c", "S_end", "C_end", "work_compression",
           "work_restitution")  # fmt: skip


def _non_finite(outcome: Outcome) -> list[str]:
    """The outcome's fields that are NaN or infinite (none, almost always: checked in one pass first)."""
    b1, b2 = outcome.body1, outcome.body2
    values = [getattr(outcome, name) for name in _FLOATS]
    values += [b1.u, b1.v, b1.omega, b2.u, b2.v, b2.omega, *outcome.compression]
    path_ok = bool(np.isfinite(outcome.path).all())
    if path_ok and all(map(math.isfinite, values)):
        return []
    bad = [name for name in _FLOATS if not math.isfinite(getattr(outcome, name))]
    for label, body in (("body1", b1), ("body2", b2)):
        bad += [f"{label}.{key}" for key in ("u", "v", "omega") if not math.isfinite(getattr(body, key))]
    if not all(map(math.isfinite, outcome.compression)):
        bad.append("compression")
    return bad if path_ok else [*bad, "path"]


def _not_approaching(request: SolveRequest, impact: Impact) -> str:
    """Name every input of C0 (eq. 10), saying which were not given (default 0)."""
    _, C0 = approach_velocities(impact.body1, impact.body2)
    given: dict[str, BodyIn] = {"body1": request.body1, "body2": request.body2}
    parts = []
    for body, key in _C0_INPUTS:
        value = getattr(given[body], key)
        note = "" if key in given[body].model_fields_set else " (not given: default 0)"
        parts.append(f"{body}.{key} = {value!r}{note}")
    return (
        f"not approaching: C0 = v2 - omega2*x2 - v1 + omega1*x1 = {C0!r} m/s must be > 0 (eq. 10); "
        f"from {', '.join(parts)}"
    )


async def solve_answer(app: FastAPI, receive: Receive, body: bytes) -> Response:
    """The whole of ``POST /solve`` after the body is read (shared with the edge's fast path):
    a planar impact solved here, or a 3-D scene (``{"scene": ...}``) solved in a worker."""
    try:
        request = parse(SolveRequest, body)
    except RequestValidationError as error:
        if not any(item["type"] == "extra_forbidden" and tuple(item["loc"]) == ("scene",) for item in error.errors()):
            raise
        return await _solve_scene(app, receive, parse(SolveSceneRequest, body))
    return json_response(solve_request(request).to_dict())


async def _solve_scene(app: FastAPI, receive: Receive, request: SolveSceneRequest) -> Response:
    scene = scene3d_of(request.scene)
    if scene is None:
        message = 'must be a 3-D scene ("dimension": 3); a planar impact is given as body1, body2, e, mu'
        raise ApiError.invalid("scene", message)
    return await run_job(app.state.pool, receive, Solve3DJob(scene=scene, law=request.law), "solve")


@router.post(
    "/solve",
    response_model=OutcomeModel | Solve3DResponse,
    responses={**INVALID, **WORKER_ERRORS},
    openapi_extra=body_doc(SolveRequest, SolveSceneRequest),
)
async def solve(http: Request) -> Response:
    """Solve one impact by Routh's method (every field of the Python ``Outcome``), or a 3-D scene
    by the spatial solver (the object of ``impactbench solve SCENE3D``, computed in a worker)."""
    return await solve_answer(http.app, http.receive, await http.body())


@router.post(
    "/diagram",
    response_class=Response,
    responses={200: {"content": {"image/svg+xml": {}, "image/png": {}}, "description": "the figure"}, **INVALID},
    openapi_extra=body_doc(SolveRequest),
)
async def diagram(
    http: Request,
    format: Annotated[
        DiagramFormat,
        Query(description="svg (text) or png (image)", examples=["svg"], json_schema_extra={"x-unit": "none"}),
    ] = "svg",
) -> Response:
    """The impulse diagram of one impact (the seed's Figs. 3 and 4), as SVG or PNG."""
    outcome = solve_request(parse(SolveRequest, await http.body()))
    return await run_in_threadpool(_draw, outcome, format)


def _draw(outcome: Outcome, format: str) -> Response:
    from impactbench.diagram import to_png, to_svg

    try:
        if format == "png":
            return Response(content=to_png(outcome), media_type="image/png")
        return Response(content=to_svg(outcome), media_type="image/svg+xml")
    except (ArithmeticError, ValueError, RuntimeError) as error:
        raise ApiError.invalid(None, f"the diagram cannot be drawn for this impact ({error})") from None
