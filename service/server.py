"""Run the service under uvicorn; SIGTERM or SIGINT cancels running replays at once."""

from __future__ import annotations

from types import FrameType

import uvicorn
from fastapi import FastAPI

from .app import create_app
from .config import ServiceConfig

__all__ = ["serve"]

GRACE_S = 2.0
"""How long open requests may finish after SIGTERM before they are cancelled, s."""


class _Server(uvicorn.Server):
    """uvicorn's server, which also kills the replay workers when told to stop, so a
    request waiting on a replay ends at once (503) instead of holding the shutdown."""

    def __init__(self, config: uvicorn.Config, app: FastAPI) -> None:
        super().__init__(config)
        self._app = app

    def handle_exit(self, sig: int, frame: FrameType | None) -> None:
        self._app.state.pool.cancel_all()
        super().handle_exit(sig, frame)


def serve(host: str = "127.0.0.1", port: int = 8000, config: ServiceConfig | None = None) -> None:
    """Serve until SIGTERM/SIGINT; limits from ``config`` or the IMPACTBENCH_* environment."""
    app = create_app(config)
    settings = uvicorn.Config(
        app,
        host=host,
        port=port,
        access_log=False,
        log_level="warning",
        timeout_graceful_shutdown=int(GRACE_S),
        lifespan="on",
    )
    _Server(settings, app).run()
