"""The FastAPI application: a thin edge over the library (no physics here)."""

from __future__ import annotations

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse

import impactbench

from .routes import scenes, solve

__all__ = ["create_app"]


def create_app() -> FastAPI:
    """Build the app: solve, batch, diagram, compare, scenarios, engines, healthz."""
    app = FastAPI(
        title="impactbench",
        version=impactbench.__version__,
        description="Routh's exact planar impact with friction, and engine comparisons.",
    )
    app.include_router(solve.router)
    app.include_router(scenes.router)

    @app.get("/healthz", tags=["health"])
    def healthz() -> dict[str, str]:
        return {"status": "ok", "version": impactbench.__version__}

    @app.exception_handler(RequestValidationError)
    async def validation_error(_: Request, error: RequestValidationError) -> JSONResponse:
        # Name each offending field by its path, e.g. "body1.mass".
        problems = [
            {"field": ".".join(str(p) for p in item["loc"] if p != "body"), "message": item["msg"]}
            for item in error.errors()
        ]
        detail = "; ".join(f"{p['field']}: {p['message']}" for p in problems)
        return JSONResponse(status_code=422, content={"detail": detail, "errors": problems})

    return app
