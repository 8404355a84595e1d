"""The FastAPI application: a thin edge over the library (no physics here)."""

from __future__ import annotations

from collections.abc import AsyncIterator
from contextlib import asynccontextmanager
from typing import Any

from fastapi import FastAPI
from fastapi.middleware.cors import CORSMiddleware
from fastapi.responses import Response
from fastapi_offline import FastAPIOffline
from pydantic.json_schema import models_json_schema
from starlette.types import Receive, Scope

import impactbench

from .bodies import DOCUMENTED
from .config import ServiceConfig
from .edge import FastPath, Handler, header
from .errors import install_handlers
from .limits import BodyLimit
from .pool import ReplayPool
from .routes import batch, engines, probe, scenes, solve
from .schemas import Health

__all__ = ["create_app"]

_DESCRIPTION = """Routh's exact planar impact with friction, and engine comparisons.

Every error is `{"detail": "...", "errors": [{"field": "body1.k", "message": "..."}]}`.
Limits come from `IMPACTBENCH_*` environment variables (see docs/http.md); each field of
each model gives its unit as `x-unit`."""


def create_app(config: ServiceConfig | None = None) -> FastAPI:
    """Build the app: solve, batch, diagram, compare, probe, scenarios, engines, healthz; docs at /docs and /redoc."""
    from impactbench.engines import engine_names

    config = ServiceConfig.from_env() if config is None else config
    engine_names()  # a malformed IMPACTBENCH_ENGINES stops the server here, with its message
    pool = ReplayPool(
        size=config.workers,
        budget_s=config.compare_budget_s,
        max_waiting=config.max_waiting,
        wait_s=config.worker_wait_s,
    )

    @asynccontextmanager
    async def lifespan(_: FastAPI) -> AsyncIterator[None]:
        pool.start()
        try:
            yield
        finally:
            pool.close()

    app = FastAPIOffline(
        title="impactbench", version=impactbench.__version__, description=_DESCRIPTION, lifespan=lifespan
    )
    app.state.config = config
    app.state.pool = pool
    app.state.engine_listing = {}  # engine names -> the listing a worker gave
    for router in (solve.router, batch.router, engines.router, probe.router, scenes.router):
        app.include_router(router)

    @app.get("/healthz", tags=["health"], response_model=Health)
    async def healthz() -> dict[str, Any]:
        """Liveness: answered by the event loop at once, whatever the workers are doing."""
        return {"status": "ok", "version": impactbench.__version__, "workers": pool.ready}

    install_handlers(app)
    if config.cors_origins:
        app.add_middleware(CORSMiddleware, allow_origins=list(config.cors_origins), allow_methods=["GET", "POST"],
                           allow_headers=["Authorization", "Content-Type"])  # fmt: skip
    _add_edge(app, config)
    _document_extra_models(app)
    return app


def _add_edge(app: FastAPI, config: ServiceConfig) -> None:
    """Put the body limit and the fast path outside all of FastAPI's own middleware."""
    build = app.build_middleware_stack

    async def solve_at_edge(scope: Scope, receive: Receive, body: bytes) -> Response:
        return await solve.solve_answer(app, receive, body)

    async def compare_at_edge(scope: Scope, receive: Receive, body: bytes) -> Response:
        return await engines.compare_answer(app, receive, body, header(scope, b"authorization"))

    fast_routes: dict[tuple[str, str], Handler] = {
        ("POST", "/solve"): solve_at_edge,
        ("POST", "/compare"): compare_at_edge,
    }
    if config.cors_origins:
        fast_routes = {}  # CORS needs FastAPI's path

    def build_with_edge() -> Any:
        inner = FastPath(build(), fast_routes)
        return BodyLimit(inner, max_bytes=config.max_body_bytes, max_batch_bytes=config.max_batch_body_bytes)

    app.build_middleware_stack = build_with_edge  # type: ignore[method-assign]


def _document_extra_models(app: FastAPI) -> None:
    """Add the models that routes reference by hand (``openapi_extra``) to the document's components,
    and mark the bearer token optional."""
    build = app.openapi

    def openapi() -> dict[str, Any]:
        if app.openapi_schema is None:
            document = build()
            _, extra = models_json_schema(DOCUMENTED, ref_template="#/components/schemas/{model}")  # type: ignore[arg-type]
            schemas = document.setdefault("components", {}).setdefault("schemas", {})
            for name, schema in extra.get("$defs", {}).items():
                schemas.setdefault(name, schema)
            for operation in (op for path in document["paths"].values() for op in path.values()):
                if operation.get("security") == [{"HTTPBearer": []}]:
                    operation["security"].append({})  # the token is needed only when one is configured
            app.openapi_schema = document
        return app.openapi_schema

    app.openapi = openapi  # type: ignore[method-assign]
