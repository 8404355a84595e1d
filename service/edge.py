"""The fast path: hot routes answered at the ASGI edge, ahead of FastAPI's routing.

``POST /solve`` costs the library a few microseconds, FastAPI's request
machinery (routing, dependency solving, exception middleware) some hundreds.
The edge hands such a request straight to the same function the FastAPI
route calls (``solve_body``), so both give the same answers, errors
included (``tests/service/test_edge.py`` compares them); every other request,
and any request that is not plain JSON, goes on to FastAPI.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping

from fastapi.exceptions import RequestValidationError
from fastapi.responses import Response
from starlette.types import ASGIApp, Receive, Scope, Send

from .errors import ApiError, error_response, validation_response

__all__ = ["FastPath"]

Handler = Callable[[bytes], Response]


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
        await answer(handler, body)(scope, receive, send)


def answer(handler: Handler, body: bytes) -> Response:
    """The handler's response, or its failure in the error shape."""
    try:
        return handler(body)
    except RequestValidationError as error:
        return validation_response(error.errors())
    except ApiError as error:
        return error_response(error.status, error.detail, error.errors, error.headers)
    except Exception as error:  # a bug: still the documented shape
        return error_response(500, f"internal error: {type(error).__name__}: {error}")


def _plain_json(scope: Scope) -> bool:
    for key, value in scope["headers"]:
        if key == b"content-type":
            return value.split(b";")[0].strip().lower() == b"application/json"
    return False
