"""One APIRouter per resource; the error answers they share, for the OpenAPI document."""

from __future__ import annotations

from typing import Any

from ..schemas import ErrorResponse

__all__ = ["COMPARE_ERRORS", "INVALID", "PROTECTED", "WORKER_ERRORS"]


def _error(description: str) -> dict[str, Any]:
    return {"model": ErrorResponse, "description": description}


INVALID: dict[int | str, dict[str, Any]] = {
    413: _error("request body over the limit (IMPACTBENCH_MAX_BODY_BYTES / IMPACTBENCH_MAX_BATCH_BODY_BYTES)"),
    422: _error("invalid input, or a solver failure on it; errors name the fields"),
}
"""Answers of every POST route besides 200."""

PROTECTED: dict[int | str, dict[str, Any]] = {
    **INVALID,
    401: _error("IMPACTBENCH_TOKEN is set and the request has no matching bearer token"),
}
"""Answers of a route behind the optional bearer token."""

WORKER_ERRORS: dict[int | str, dict[str, Any]] = {
    429: _error("too many requests waiting for a worker (IMPACTBENCH_MAX_WAITING)"),
    502: _error("the worker process running the job crashed; detail carries its last output"),
    503: _error("no worker became free in time, or the server is shutting down"),
    504: _error("the job ran past its wall-clock budget (IMPACTBENCH_COMPARE_BUDGET_S); its worker was killed"),
}
"""Answers of a route whose work runs in a worker process."""

COMPARE_ERRORS: dict[int | str, dict[str, Any]] = {**PROTECTED, **WORKER_ERRORS}
"""Answers of ``POST /compare``."""
