"""Shared route dependencies: the app's config and the optional bearer token."""

from __future__ import annotations

import hmac
from typing import Annotated

from fastapi import Depends, Request
from fastapi.security import HTTPAuthorizationCredentials, HTTPBearer

from .config import ServiceConfig
from .errors import ApiError

__all__ = ["get_config", "require_token"]

_bearer = HTTPBearer(
    auto_error=False,
    description="Needed by /compare and /solve/batch only when the server has IMPACTBENCH_TOKEN set.",
)


def get_config(request: Request) -> ServiceConfig:
    """The app's ServiceConfig."""
    config: ServiceConfig = request.app.state.config
    return config


async def require_token(
    request: Request, credentials: Annotated[HTTPAuthorizationCredentials | None, Depends(_bearer)]
) -> None:
    """When IMPACTBENCH_TOKEN is set, the bearer token must equal it (constant-time comparison); else 401."""
    token = get_config(request).token
    if token is None:
        return
    given = b"" if credentials is None else credentials.credentials.encode("utf-8", "surrogateescape")
    if not hmac.compare_digest(given, token.encode("utf-8", "surrogateescape")):
        raise ApiError(
            401,
            "a valid bearer token is required (Authorization: Bearer <token>)",
            headers={"WWW-Authenticate": "Bearer"},
        )
