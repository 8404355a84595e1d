"""The optional bearer token on the costly routes, CORS only when configured, and the
edge's fast path answering exactly as FastAPI's route does."""

from __future__ import annotations

from collections.abc import Iterator

import pytest
from fastapi.testclient import TestClient

from impactbench.service.app import create_app
from impactbench.service.config import ServiceConfig

from .conftest import REQUEST, ROD, assert_error_shape

TOKEN = "correct horse battery staple"
ORIGIN = "http://localhost:5173"


@pytest.fixture(scope="module")
def guarded() -> Iterator[TestClient]:
    with TestClient(create_app(ServiceConfig(workers=1, token=TOKEN, cors_origins=(ORIGIN,)))) as client:
        yield client


@pytest.mark.parametrize("path", ["/compare", "/solve/batch"])
def test_costly_routes_need_the_bearer_token_when_one_is_set(guarded: TestClient, path: str) -> None:
    for headers in ({}, {"Authorization": "Bearer wrong"}, {"Authorization": f"Basic {TOKEN}"}):
        response = guarded.post(path, json={}, headers=headers)
        assert response.status_code == 401, headers
        assert response.headers["www-authenticate"] == "Bearer"
        assert_error_shape(response.json())
    # With the token the request reaches validation ({} is not a valid body).
    assert guarded.post(path, json={}, headers={"Authorization": f"Bearer {TOKEN}"}).status_code == 422


def test_cheap_routes_stay_open(guarded: TestClient) -> None:
    assert guarded.post("/solve", json=REQUEST).status_code == 200
    assert guarded.get("/healthz").status_code == 200


def test_without_a_token_the_costly_routes_are_open(client: TestClient) -> None:
    assert client.post("/solve/batch", json={"impacts": [REQUEST]}).status_code == 200


def test_cors_answers_only_the_configured_origin(guarded: TestClient, client: TestClient) -> None:
    preflight = {"Origin": ORIGIN, "Access-Control-Request-Method": "POST"}
    allowed = guarded.options("/solve", headers=preflight)
    assert allowed.headers.get("access-control-allow-origin") == ORIGIN
    simple = guarded.post("/solve", json=REQUEST, headers={"Origin": ORIGIN})
    assert simple.headers.get("access-control-allow-origin") == ORIGIN
    other = guarded.post("/solve", json=REQUEST, headers={"Origin": "http://elsewhere.test"})
    assert "access-control-allow-origin" not in other.headers
    # Off by default.
    assert "access-control-allow-origin" not in client.post("/solve", json=REQUEST, headers={"Origin": ORIGIN}).headers


@pytest.mark.parametrize(
    "body",
    [
        REQUEST,
        {**REQUEST, "e": True},
        {**REQUEST, "body1": {**ROD, "v": 2.0}},
        {**REQUEST, "body1": {**ROD, "k": 1e-200}},
        {**REQUEST, "law": "newton", "mu_static": 0.5},
        {"body1": ROD},
        [1, 2],
    ],
)
def test_the_fast_path_answers_as_the_fastapi_route(client: TestClient, guarded: TestClient, body: object) -> None:
    """``guarded`` has CORS on, which turns the edge's fast path off: its /solve is FastAPI's route."""
    fast, routed = client.post("/solve", json=body), guarded.post("/solve", json=body)
    assert (fast.status_code, fast.json()) == (routed.status_code, routed.json())


def test_the_edge_serves_solve_itself_unless_cors_is_on(client: TestClient, guarded: TestClient) -> None:
    from impactbench.service.edge import FastPath

    for app_client, routes in ((client, {("POST", "/solve"), ("POST", "/compare")}), (guarded, set())):
        app_client.get("/healthz")  # builds the middleware stack
        stack = app_client.app.middleware_stack  # type: ignore[attr-defined]
        assert isinstance(stack.app, FastPath) and set(stack.app.routes) == routes


@pytest.mark.parametrize(
    "body",
    [
        {"scenario": "rod-drop-40deg", "engines": ["pymunk"]},
        {"scenario": "rod-drop-40deg", "engines": ["ode"]},
        {"scenario": "rod-drop-40deg", "engines": ["pymunk"], "settings": {"pymunk": {"dt": 1e-9}}},
        {"scenario": "no-such-scene"},
        {"scene": {"name": "x", "bodies": [], "e": 0.5, "mu": 0.3}},
        {"scenario": "rod-drop-40deg", "engines": "pymunk"},
        [1, 2],
    ],
)
def test_the_fast_compare_answers_as_the_fastapi_route(client: TestClient, guarded: TestClient, body: object) -> None:
    bearer = {"Authorization": f"Bearer {TOKEN}"}
    fast, routed = (
        client.post("/compare", json=body, headers=bearer),
        guarded.post("/compare", json=body, headers=bearer),
    )
    assert fast.status_code == routed.status_code
    got, want = fast.json(), routed.json()
    if fast.status_code == 200:  # the replay's own wall times differ from run to run
        for answer in (got, want):
            answer["engines"]["pymunk"].pop("wall_s")
            answer["engines"]["pymunk"].pop("build_s", None)
    assert got == want
