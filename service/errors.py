"""One error shape for every failure, and strict JSON for every answer.

Every error is ``{"detail": "...", "errors": [{"field": "body1.k", "message":
"..."}]}`` (``errors`` may be empty when no single field is to blame). JSON
goes out through orjson, which never writes ``NaN`` or ``Infinity`` tokens (a
non-finite float becomes ``null``); the routes refuse non-finite physics
before it gets that far.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from typing import Any

import orjson
from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import Response
from starlette.exceptions import HTTPException as StarletteHTTPException

__all__ = [
    "ApiError",
    "error_response",
    "field_name",
    "install_handlers",
    "json_response",
    "validation_response",
]

_JSON_OPTIONS = orjson.OPT_SERIALIZE_NUMPY


class ApiError(Exception):
    """An answer other than 200, raised in a route and turned into the error shape."""

    def __init__(
        self,
        status: int,
        detail: str,
        errors: Iterable[tuple[str | None, str]] = (),
        *,
        headers: Mapping[str, str] | None = None,
    ) -> None:
        super().__init__(detail)
        self.status = status
        self.detail = detail
        self.errors = tuple(errors)
        self.headers = dict(headers or {})

    @classmethod
    def invalid(cls, field: str | None, message: str) -> ApiError:
        """A 422 for one field (``None``: the request as a whole)."""
        detail = f"{field}: {message}" if field else message
        return cls(422, detail, [(field, message)])


def json_response(data: Any, status: int = 200, headers: Mapping[str, str] | None = None) -> Response:
    """Strict JSON (numpy arrays allowed, NaN and infinities written as null)."""
    return Response(orjson.dumps(data, option=_JSON_OPTIONS), status, headers, media_type="application/json")


def error_response(
    status: int,
    detail: str,
    errors: Iterable[tuple[str | None, str]] = (),
    headers: Mapping[str, str] | None = None,
) -> Response:
    """The documented error shape."""
    body = {"detail": detail, "errors": [{"field": field, "message": message} for field, message in errors]}
    return json_response(body, status, headers)


_TYPE_TAGS = frozenset({"float", "int", "str", "bool", "none", "list", "dict", "literal", "function-after"})


def _is_tag(part: str) -> bool:
    """A union member's tag in a pydantic location (``float``, ``list[float]``, ``literal['inf']``)."""
    return part in _TYPE_TAGS or "[" in part or "'" in part


def field_name(loc: Sequence[Any]) -> str:
    """``("body", "impacts", 3, "body1", "k")`` -> ``"impacts[3].body1.k"`` (union tags dropped)."""
    name = ""
    for i, part in enumerate(loc):
        if i == 0 and part in ("body", "query", "path", "header"):
            continue
        if isinstance(part, str) and _is_tag(part):
            continue
        if isinstance(part, int):
            name += f"[{part}]"
        else:
            name += f".{part}" if name else str(part)
    return name


def _message(item: Mapping[str, Any]) -> str:
    message = str(item["msg"])
    value = item.get("input")
    if item.get("type") in ("missing", "extra_forbidden", "json_invalid") or isinstance(value, (dict, list)):
        if item.get("type") == "json_invalid" and item.get("ctx"):
            message += f": {item['ctx'].get('error')}"
        return message
    shown = repr(value)
    return f"{message}, got {shown if len(shown) <= 60 else shown[:57] + '...'}"


def validation_response(items: Iterable[Mapping[str, Any]]) -> Response:
    """422 for pydantic's errors: one entry per field (a union's alternatives joined by "or")."""
    merged: dict[str | None, list[str]] = {}
    for item in items:
        messages = merged.setdefault(field_name(item["loc"]) or None, [])
        message = _message(item)
        if message not in messages:
            messages.append(message)
    # A union that failed deeper down (columns.v1[3]) says more than its other branches (columns.v1).
    deeper = [field for field in merged if field]
    problems = [
        (field, " or ".join(messages))
        for field, messages in merged.items()
        if not field or not any(other.startswith((f"{field}[", f"{field}.")) for other in deeper)
    ]
    detail = "; ".join(f"{field}: {message}" if field else message for field, message in problems)
    return error_response(422, detail or "invalid request", problems)


def install_handlers(app: FastAPI) -> None:
    """Route every failure, expected or not, through the one error shape."""

    @app.exception_handler(ApiError)
    async def api_error(_: Request, error: ApiError) -> Response:
        return error_response(error.status, error.detail, error.errors, error.headers)

    @app.exception_handler(RequestValidationError)
    async def validation_error(_: Request, error: RequestValidationError) -> Response:
        return validation_response(error.errors())

    @app.exception_handler(StarletteHTTPException)
    async def http_error(_: Request, error: StarletteHTTPException) -> Response:
        return error_response(error.status_code, str(error.detail), (), error.headers)

    @app.exception_handler(Exception)
    async def unexpected(_: Request, error: Exception) -> Response:  # a bug: still the documented shape
        return error_response(500, f"internal error: {type(error).__name__}: {error}")
