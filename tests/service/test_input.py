"""Strict input, one error shape, strict JSON out, and bounded compare settings."""

from __future__ import annotations

import math

import pytest
from fastapi.testclient import TestClient

from .conftest import REQUEST, ROD, assert_error_shape, strict_json


def _field_errors(body: dict) -> set[str | None]:
    return {item["field"] for item in body["errors"]}


@pytest.mark.parametrize(
    ("change", "field"),
    [
        ({"e": True}, "e"),
        ({"e": "0.5"}, "e"),
        ({"mu": None}, "mu"),
        ({"body1": {**ROD, "mass": True}}, "body1.mass"),
        ({"body1": {**ROD, "mass": "2"}}, "body1.mass"),
        ({"body1": {**ROD, "v": "-2"}}, "body1.v"),
        ({"body1": {**ROD, "k": -0.3}}, "body1.k"),
        ({"body1": {**ROD, "k": None}}, "body1.k"),
        ({"body2": {"fixed": "yes"}}, "body2.fixed"),
        ({"law": "hertz"}, "law"),
        ({"e": 1.5}, "e"),
    ],
)
def test_numbers_are_numbers_and_the_field_is_named(client: TestClient, change: dict, field: str) -> None:
    response = client.post("/solve", json={**REQUEST, **change})
    assert response.status_code == 422
    body = strict_json(response.text)
    assert_error_shape(body)
    assert field in _field_errors(body)


@pytest.mark.parametrize("token", [b"NaN", b"Infinity", b"-Infinity", b"1e999"])
def test_non_standard_json_numbers_are_refused(client: TestClient, token: bytes) -> None:
    body = b'{"body1": {"mass": 2, "k": 0.3, "v": -1}, "body2": {"fixed": true}, "e": ' + token + b', "mu": 0.3}'
    response = client.post("/solve", content=body, headers={"Content-Type": "application/json"})
    assert response.status_code == 422
    assert_error_shape(response.json())


def test_deep_nesting_and_garbage_are_422_not_500(client: TestClient) -> None:
    for body in (b"[" * 100_000, b"{", b"\xff\xfe", b""):
        for path in ("/solve", "/diagram", "/compare", "/solve/batch"):
            response = client.post(path, content=body, headers={"Content-Type": "application/json"})
            assert response.status_code == 422, (path, body[:10], response.text)
            assert_error_shape(response.json())


def test_not_approaching_names_the_inputs_of_c0_and_which_were_defaulted(client: TestClient) -> None:
    """C0 = v2 - omega2*x2 - v1 + omega1*x1 (eq. 10); body 1 given without v."""
    body1 = {"mass": 2.0, "k": 0.3, "x": 0.1, "y": 0.5, "u": 1.0}
    response = client.post("/solve", json={**REQUEST, "body1": body1})
    assert response.status_code == 422
    detail = response.json()["detail"]
    assert "not approaching" in detail and "C0 = v2 - omega2*x2 - v1 + omega1*x1 = 0.0 m/s" in detail
    assert "body1.v = 0.0 (not given: default 0)" in detail
    assert "body1.x = 0.1," in detail or detail.endswith("body1.x = 0.1")  # given: no default note


@pytest.mark.parametrize(
    "body1",
    [
        {**ROD, "k": 1e-200},
        {**ROD, "k": 1e-160},
        {**ROD, "k": 1e-160, "x": 0.1},
        {**ROD, "mass": 1e-300},
        {**ROD, "u": 1e300, "v": -1e300},
        {**ROD, "u": 1e300, "v": -1e300, "omega": 1e300},
        {**ROD, "k": 1e150, "x": 1e150, "y": 1e150},
    ],
)
@pytest.mark.parametrize("path", ["/solve", "/diagram"])
def test_extreme_floats_give_finite_answers_or_a_clear_422(client: TestClient, body1: dict, path: str) -> None:
    """The inputs of the first report of broken answers: 200 with every number
    finite, or 422 in the error shape; never a 500 or a NaN/Infinity token."""
    response = client.post(path, json={**REQUEST, "body1": body1})
    assert response.status_code in (200, 422), response.text
    if response.status_code == 422:
        assert_error_shape(response.json())
    elif path == "/solve":
        body = strict_json(response.text)
        assert all(value is not None for key, value in body.items() if key not in ("mu_static",))


def test_one_extreme_row_does_not_spoil_a_list_batch(client: TestClient) -> None:
    bad = {**REQUEST, "body1": {**ROD, "k": 1e-200}}
    response = client.post("/solve/batch", json={"impacts": [REQUEST, bad, REQUEST]})
    assert response.status_code == 200
    results = strict_json(response.text)["results"]
    assert results[0] == results[2] and "I_N" in results[0]
    assert "I_N" in results[1] or results[1]["error"].startswith("impacts[1]: ")


def test_a_tiny_disk_in_compare_is_422_or_answered(client: TestClient) -> None:
    scene = {
        "name": "tiny",
        "bodies": [
            {"shape": {"type": "disk", "radius": 1e-160}, "mass": 1.0, "position": [0.0, 1e-160],
             "angle": 0.0, "velocity": [1.0, -2.0], "omega": 0.0},
            {"shape": {"type": "ground"}},
        ],
        "e": 0.5, "mu": 0.3,
    }  # fmt: skip
    response = client.post("/compare", json={"scene": scene, "engines": ["pymunk"]})
    assert response.status_code in (200, 422), response.text
    body = strict_json(response.text)
    if response.status_code == 422:
        assert_error_shape(body)
        assert "scene" in _field_errors(body)
    else:
        assert all(math.isfinite(v) for v in body["truth"]["body1"].values() if v is not None)


@pytest.mark.parametrize(
    ("settings", "field", "words"),
    [
        ({"pymunk": {"dt": "0.001"}}, "settings.pymunk.dt", "valid number"),
        ({"pymunk": {"dt": 1e-3, "bogus": 1}}, "settings.pymunk.bogus", "Extra inputs"),
        ({"pymunk": {"dt": 1e-9}}, "settings.pymunk.dt", "IMPACTBENCH_MIN_DT"),
        ({"pymunk": {"max_steps": 100_000_000}}, "settings.pymunk.max_steps", "IMPACTBENCH_MAX_STEPS"),
        ({"pymunk": {"max_steps": 1e8}}, "settings.pymunk.max_steps", "valid integer"),
        ({"pymunk": {"iterations": 100_000_000}}, "settings.pymunk.iterations", "IMPACTBENCH_MAX_ITERATIONS"),
        ({"pymunk": {"iterations": True}}, "settings.pymunk.iterations", "valid integer"),
        ({"pybullet": {"params": {"numSolverIterations": 10**8}}}, "settings.pybullet.params.numSolverIterations",
         "IMPACTBENCH_MAX_ITERATIONS"),
        ({"mujoco": {"dt": 1e-3}}, "settings.mujoco", "not in this compare"),
    ],
)  # fmt: skip
def test_compare_settings_are_bounded_and_named(client: TestClient, settings: dict, field: str, words: str) -> None:
    engines = ["pybullet"] if "pybullet" in settings else ["pymunk"]
    response = client.post("/compare", json={"scenario": "rod-drop-40deg", "engines": engines, "settings": settings})
    assert response.status_code == 422
    body = response.json()
    assert_error_shape(body)
    assert field in _field_errors(body)
    assert words in body["detail"]


def test_compare_names_an_unknown_engine_and_refuses_two_targets(client: TestClient) -> None:
    response = client.post("/compare", json={"scenario": "rod-drop-40deg", "engines": ["pymunk", "ode"]})
    assert response.status_code == 422 and "engines[1]" in _field_errors(response.json())
    both = client.post("/compare", json={"scenario": "rod-drop-40deg", "scene": {}})
    assert both.status_code == 422 and "exactly one" in both.json()["detail"]


def test_unknown_routes_and_methods_use_the_error_shape(client: TestClient) -> None:
    for response in (client.get("/nowhere"), client.get("/solve")):
        assert response.status_code in (404, 405)
        assert_error_shape(response.json())


def test_a_body_over_the_limit_is_413(client: TestClient) -> None:
    response = client.post("/solve", content=b" " * (2 * 1024 * 1024), headers={"Content-Type": "application/json"})
    assert response.status_code == 413
    assert_error_shape(response.json())
    assert "IMPACTBENCH_MAX_BODY_BYTES" in response.json()["detail"]


@pytest.mark.parametrize(
    ("change", "field", "words"),
    [
        ({"mu_static": 0.1}, "mu_static", ">= mu"),
        ({"body2": {"mass": 1.0}}, "body2.k", "required for a movable body"),
        ({"body1": {"fixed": True}}, None, "at most one body may be immovable"),
    ],
)
def test_the_library_refusals_name_their_field(client: TestClient, change: dict, field: str | None, words: str) -> None:
    response = client.post("/solve", json={**REQUEST, **change})
    assert response.status_code == 422
    body = response.json()
    assert_error_shape(body)
    assert [item["field"] for item in body["errors"]] == [field]
    assert words in body["detail"]
