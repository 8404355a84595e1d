"""The fast path: hot routes answered at the ASGI edge, ahead of FastAPI's routing.

``POST /solve`` costs the library a few microseconds, FastAPI's request
machinery (routing, dependency solving, exception middleware) some hundreds;
``POST /compare`` waits on a worker, and that machinery is the part of its
dispatch that runs in the server's one event loop. The edge hands such a
request straight to the same function the FastAPI route calls
(``solve_answer``, ``compare_answer``), so both give the same answers, errors
included (``tests/service/test_access.py`` compares them); every other
request, and any request that is not plain JSON, goes on to FastAPI.
"""

from __future__ import annotations

from collections.abc import Awaitable, Callable, Mapping

from fastapi.exceptions import RequestValidationError
from fastapi.responses import Response
from starlette.types import ASGIApp, Receive, Scope, Send

from .errors import ApiError, error_response, validation_response

__all__ = ["FastPath", "Handler", "header"]

Handler = Callable[[Scope, Receive, bytes], Awaitable[Response]]
"""A route's whole work once its body is read: ``(scope, receive, body) -> Response``."""


class FastPath:
    """Serve ``routes[(method, path)]`` directly; pass everything else to ``app``."""

    def __init__(self, app: ASGIApp, routes: Mapping[tuple[str, str], Handler]) -> None:
        self.app = app
        self.routes = dict(routes)

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        handler = self.routes.get((scope.get("method", ""), scope.get("path", ""))) if scope["type"] == "http" else None
        if handler is None or not _plain_json(scope):
            await self.app(scope, receive, send)
            return
        body = b""
        while True:
            message = await receive()
            if message["type"] != "http.request":
                return  # the client left
            body += message.get("body", b"")
            if not message.get("more_body", False):
                break
        response = await answer(handler, scope, receive, body)
        await response(scope, receive, send)


async def answer(handler: Handler, scope: Scope, receive: Receive, body: bytes) -> Response:
    """The handler's response, or its failure in the error shape."""
    try:
        return await handler(scope, receive, body)
    except RequestValidationError as error:
        return validation_response(error.errors())
    except ApiError as error:
        return error_response(error.status, error.detail, error.errors, error.headers)
    except Exception as error:  # a bug: still the documented shape
        return error_response(500, f"internal error: {type(error).__name__}: {error}")


def header(scope: Scope, name: bytes) -> str | None:
    """The first value of header ``name`` (lower case), decoded as Starlette does (latin-1)."""
    for key, value in scope["headers"]:
        if key == name:
            return str(value.decode("latin-1"))
    return None


def _plain_json(scope: Scope) -> bool:
    kind = header(scope, b"content-type")
    return kind is not None and kind.split(";")[0].strip().lower() == "application/json"
