"""An in-process app (TestClient) with small limits, shared by the service tests."""

from __future__ import annotations

import json
from collections.abc import Iterator
from typing import Any

import pytest
from fastapi.testclient import TestClient

from impactbench.service.app import create_app
from impactbench.service.config import ServiceConfig

ROD = {"mass": 2.0, "k": 0.3, "x": 0.1, "y": 0.5, "u": 1.0, "v": -2.0, "omega": 0.0}
REQUEST = {"body1": ROD, "body2": {"fixed": True}, "e": 0.5, "mu": 0.3}


@pytest.fixture(scope="module")
def client() -> Iterator[TestClient]:
    """One app per test module; one worker, so compares stay cheap; the lifespan runs (the pool lives in it)."""
    with TestClient(create_app(ServiceConfig(workers=1)), raise_server_exceptions=False) as client:
        yield client


def strict_json(text: str) -> Any:
    """Parse as RFC 8259 JSON: NaN and Infinity tokens fail the test."""

    def refuse(token: str) -> Any:
        raise AssertionError(f"non-standard JSON token {token} in the response")

    return json.loads(text, parse_constant=refuse)


def assert_error_shape(body: Any) -> None:
    """The one documented error shape."""
    assert set(body) == {"detail", "errors"}
    assert isinstance(body["detail"], str) and body["detail"]
    for item in body["errors"]:
        assert set(item) == {"field", "message"}
        assert item["field"] is None or isinstance(item["field"], str)
        assert isinstance(item["message"], str)
