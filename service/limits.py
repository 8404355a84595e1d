"""The request-body limit, enforced before anything parses the body.

A pure ASGI middleware: a ``Content-Length`` over the limit is refused at
once (nothing is read); otherwise the body is read chunk by chunk and
refused as soon as the count passes the limit (a chunked upload with no
length, or a lying header). Either way the answer is 413 in the error shape
and the connection is closed. The body that passes is handed on whole.
"""

from __future__ import annotations

from typing import Any

from starlette.types import ASGIApp, Message, Receive, Scope, Send

from .errors import error_response

__all__ = ["BodyLimit"]


class BodyLimit:
    """Refuse request bodies longer than ``max_bytes`` (``max_batch_bytes`` for ``/solve/batch``) with 413."""

    def __init__(self, app: ASGIApp, max_bytes: int, max_batch_bytes: int) -> None:
        self.app = app
        self.max_bytes = max_bytes
        self.max_batch_bytes = max_batch_bytes

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        batch = scope["path"] == "/solve/batch"
        limit = self.max_batch_bytes if batch else self.max_bytes
        variable = "IMPACTBENCH_MAX_BATCH_BODY_BYTES" if batch else "IMPACTBENCH_MAX_BODY_BYTES"
        declared = _content_length(scope)
        if declared is not None and declared > limit:
            await _refuse(scope, receive, send, f"Content-Length {declared} bytes", limit, variable)
            return
        chunks: list[bytes] = []
        size = 0
        while True:
            message = await receive()
            if message["type"] != "http.request":  # the client left
                return
            chunk = message.get("body", b"")
            size += len(chunk)
            if size > limit:
                await _refuse(scope, receive, send, f"more than {limit} bytes received", limit, variable)
                return
            chunks.append(chunk)
            if not message.get("more_body", False):
                break
        await self.app(scope, _replay(b"".join(chunks), receive), send)


async def _refuse(scope: Scope, receive: Receive, send: Send, what: str, limit: int, variable: str) -> None:
    detail = f"request body too large: {what}; the limit is {limit} bytes ({variable})"
    response = error_response(413, detail, headers={"Connection": "close"})
    await response(scope, receive, send)


def _content_length(scope: Scope) -> int | None:
    for key, value in scope["headers"]:
        if key == b"content-length":
            try:
                return int(value)
            except ValueError:
                return None
    return None


def _replay(body: bytes, receive: Receive) -> Receive:
    """A ``receive`` that gives the buffered body once, then listens to the client again."""
    sent = False

    async def replay() -> Message:
        nonlocal sent
        if not sent:
            sent = True
            message: dict[str, Any] = {"type": "http.request", "body": body, "more_body": False}
            return message
        return await receive()

    return replay
