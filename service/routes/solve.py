"""``POST /solve``, ``POST /solve/batch`` and ``POST /diagram``."""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter, HTTPException
from fastapi.responses import Response

from impactbench.routh import Outcome

from ..schemas import BatchRequest, SolveRequest

router = APIRouter(tags=["solve"])


def _solve(request: SolveRequest) -> Outcome:
    try:
        return request.to_impact().solve()
    except ValueError as error:
        raise HTTPException(status_code=422, detail=str(error)) from None


@router.post("/solve")
def solve(request: SolveRequest) -> dict[str, Any]:
    """Solve one impact by Routh's method; the outcome with every field of the Python API."""
    return _solve(request).to_dict()


@router.post("/solve/batch")
def solve_batch(request: BatchRequest) -> dict[str, Any]:
    """Solve many impacts; a bad impact gets ``{"error": reason}`` in its place."""
    results: list[dict[str, Any]] = []
    for i, item in enumerate(request.impacts):
        try:
            results.append(item.to_impact().solve().to_dict())
        except ValueError as error:
            results.append({"error": f"impacts[{i}]: {error}"})
    return {"results": results, "count": len(results), "errors": sum("error" in r for r in results)}


@router.post("/diagram", response_class=Response, responses={200: {"content": {"image/svg+xml": {}}}})
def diagram(request: SolveRequest) -> Response:
    """The impulse diagram of one impact, as SVG."""
    from impactbench.diagram import to_svg

    return Response(content=to_svg(_solve(request)), media_type="image/svg+xml")
