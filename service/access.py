"""Shared route dependencies: the app's config and the optional bearer token."""

from __future__ import annotations

import hmac
from typing import Annotated

from fastapi import Depends, Request
from fastapi.security import HTTPAuthorizationCredentials, HTTPBearer

from .config import ServiceConfig
from .errors import ApiError

__all__ = ["bearer_credentials", "check_token", "get_config", "require_token"]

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
    check_token(get_config(request), None if credentials is None else credentials.credentials)


def bearer_credentials(authorization: str | None) -> str | None:
    """The credentials of an ``Authorization: Bearer <credentials>`` header (HTTPBearer's reading), else None."""
    if not authorization:
        return None
    scheme, _, credentials = authorization.partition(" ")
    credentials = credentials.strip()
    return credentials if scheme.lower() == "bearer" and credentials else None


def check_token(config: ServiceConfig, credentials: str | None) -> None:
    """401 unless no token is configured or ``credentials`` equal it (constant-time comparison)."""
    token = config.token
    if token is None:
        return
    given = b"" if credentials is None else credentials.encode("utf-8", "surrogateescape")
    if not hmac.compare_digest(given, token.encode("utf-8", "surrogateescape")):
        raise ApiError(
            401,
            "a valid bearer token is required (Authorization: Bearer <token>)",
            headers={"WWW-Authenticate": "Bearer"},
        )
