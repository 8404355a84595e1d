"""3-D scenes over HTTP: ``/solve`` and ``/compare`` of a ``"dimension": 3`` scene, and the
rotation probe ``/probe``, each the same object as its command (``solve SCENE3D``,
``compare SCENE3D --json``, ``probe --json``), with strict input and the one error shape."""

from __future__ import annotations

from typing import Any

import pytest
from fastapi.testclient import TestClient

from impactbench import scene3d as s3
from impactbench.compare3d import compare3d
from impactbench.probe import probe
from impactbench.service.app import create_app
from impactbench.service.config import ServiceConfig
from impactbench.service.schemas import SPHERE_SPIN
from impactbench.spatial import solve_scene

from .conftest import assert_error_shape, strict_json

SLIDING = {
    **SPHERE_SPIN,
    "name": "sphere-sliding",
    "bodies": [{**SPHERE_SPIN["bodies"][0], "velocity": [3.0, 1.0, -1.0], "omega": [0.0, 0.0, 0.0]},
               SPHERE_SPIN["bodies"][1]],
    "mu": 0.1,
}  # fmt: skip
"""The contract's sphere with a fast slip and low friction: it slides throughout, so a cone
that depends on the slip direction shows (u_t = 3.16 m/s > mu (1 + e) (1 + 5/2) |v_n| = 0.53 m/s)."""


def _without_wall_times(data: Any) -> Any:
    """``data`` without the replays' wall times (the only fields that differ between two runs)."""
    if isinstance(data, dict):
        return {k: _without_wall_times(v) for k, v in data.items() if k not in ("wall_s", "build_s")}
    if isinstance(data, list):
        return [_without_wall_times(v) for v in data]
    return data


def _errors(response: Any) -> dict[str | None, str]:
    body = strict_json(response.text)
    assert_error_shape(body)
    return {item["field"]: item["message"] for item in body["errors"]}


def test_solve_of_a_3d_scene_is_the_spatial_solvers_answer(client: TestClient) -> None:
    response = client.post("/solve", json={"scene": SLIDING, "law": "stronge"})
    assert response.status_code == 200, response.text
    outcome = solve_scene(s3.scene_from_dict(SLIDING), law="stronge")
    assert strict_json(response.text) == {"scene": "sphere-sliding", **outcome.to_dict()}
    assert response.json()["truth"]["regime"] == "sliding"


@pytest.mark.parametrize(
    ("body", "field", "words"),
    [
        ({"scene": {**SPHERE_SPIN, "e": 1.5}}, "scene", "e must be in [0, 1]"),
        ({"scene": {**SPHERE_SPIN, "dimension": 2}}, "scene", "must be a 3-D scene"),
        ({"scene": SPHERE_SPIN, "law": "newton-lcp"}, "law", "'poisson', 'newton' or 'stronge'"),
        ({"scene": SPHERE_SPIN, "e": 0.5}, "e", "Extra inputs are not permitted"),
        ({"scene": {**SPHERE_SPIN, "bodies": [{**SPHERE_SPIN["bodies"][0], "velocity": [1.0, 0.0, 2.0]},
                                              SPHERE_SPIN["bodies"][1]]}}, "scene", "not approaching"),
    ],
)  # fmt: skip
def test_solve_of_a_bad_3d_scene_is_422_naming_the_field(client: TestClient, body: Any, field: str, words: str) -> None:
    response = client.post("/solve", json=body)
    assert response.status_code == 422, response.text
    assert words in _errors(response)[field]


def test_compare_of_a_3d_scene_is_the_object_of_compare_scene3d(client: TestClient) -> None:
    engines = ["pymunk", "mujoco", "mujoco:default-elliptic"]
    response = client.post("/compare", json={"scene": SLIDING, "engines": engines})
    assert response.status_code == 200, response.text
    want = compare3d(s3.scene_from_dict(SLIDING), engines).to_dict()
    assert _without_wall_times(strict_json(response.text)) == _without_wall_times(want)
    assert response.json()["engines"]["pymunk"] == {"error": "planar engine"}


def test_compare_of_a_3d_scene_refuses_settings_and_unknown_engines(client: TestClient) -> None:
    settings = client.post("/compare", json={"scene": SPHERE_SPIN, "engines": ["mujoco"], "settings": {"mujoco": {}}})
    assert settings.status_code == 422 and "name:preset" in _errors(settings)["settings"]
    unknown = client.post("/compare", json={"scene": SPHERE_SPIN, "engines": ["mujoco", "ode:fast"]})
    assert unknown.status_code == 422 and "unknown engine 'ode:fast'" in _errors(unknown)["engines[1]"]
    preset = client.post("/compare", json={"scene": SPHERE_SPIN, "engines": ["mujoco:no-such-preset"]})
    assert preset.status_code == 422 and "no-such-preset" in preset.json()["detail"]


def test_probe_is_the_object_of_probe_json(client: TestClient) -> None:
    """MuJoCo's pyramidal cone spreads with the slip direction, its elliptic cone does not."""
    engines, angles = ["mujoco", "mujoco:default-elliptic", "pymunk"], [0.0, 22.5, 45.0]
    response = client.post("/probe", json={"scene": SLIDING, "engines": engines, "angles": angles})
    assert response.status_code == 200, response.text
    want = probe(s3.scene_from_dict(SLIDING), engines, tuple(angles)).to_dict()
    got = strict_json(response.text)
    assert got == want
    assert got["engines"]["mujoco:default-elliptic"]["spread"] < 1e-12
    assert got["engines"]["mujoco"]["spread"] > 1e-3
    assert got["engines"]["pymunk"] == {"error": "planar engine"}


@pytest.mark.parametrize(
    ("body", "field", "words"),
    [
        ({"scene": SPHERE_SPIN, "angles": [0.0]}, "angles", "at least 2"),
        ({"scene": SPHERE_SPIN, "angles": [float(a) for a in range(25)]}, "angles", "IMPACTBENCH_MAX_PROBE_ANGLES"),
        ({"scene": SPHERE_SPIN, "angles": [0.0, True]}, "angles[1]", "valid number"),
        ({"scene": SPHERE_SPIN, "engines": [f"mujoco:{p}" for p in "abcdefghi"]}, "engines",
         "IMPACTBENCH_MAX_PROBE_ENGINES"),
        ({"scene": SPHERE_SPIN, "engines": ["ode"]}, "engines[0]", "unknown engine"),
        ({"scene": {**SPHERE_SPIN, "dimension": 2}}, "scene", "must be a 3-D scene"),
        ({"scene": {**SPHERE_SPIN, "mu": -1.0}}, "scene", "mu"),
        ({"scenario": "rod-drop-40deg"}, "scenario", "Extra inputs are not permitted"),
    ],
)  # fmt: skip
def test_probe_input_is_strict_and_bounded(client: TestClient, body: Any, field: str, words: str) -> None:
    response = client.post("/probe", json=body)
    assert response.status_code == 422, response.text
    assert words in _errors(response)[field]


def test_probe_needs_the_token_when_one_is_set() -> None:
    with TestClient(create_app(ServiceConfig(workers=1, token="t0ken"))) as guarded:
        assert guarded.post("/probe", json={"scene": SPHERE_SPIN}).status_code == 401
        ok = guarded.post(
            "/probe", json={"scene": SPHERE_SPIN, "engines": ["pymunk"]}, headers={"Authorization": "Bearer t0ken"}
        )
        assert ok.status_code == 200, ok.text


def test_the_3d_routes_are_documented_with_units(client: TestClient) -> None:
    document = client.get("/openapi.json").json()
    schemas = document["components"]["schemas"]
    assert schemas["ProbeRequest"]["properties"]["angles"]["x-unit"] == "deg"
    assert schemas["ProbeResponse"]["properties"]["truth_spread"]["x-unit"] == "1"
    assert schemas["State3DOut"]["properties"]["omega"]["x-unit"] == "rad/s"
    probe_ok = document["paths"]["/probe"]["post"]["responses"]["200"]["content"]["application/json"]["schema"]
    assert probe_ok == {"$ref": "#/components/schemas/ProbeResponse"}
    for code in ("401", "422", "502", "504"):
        assert code in document["paths"]["/probe"]["post"]["responses"], code
    solve_in = document["paths"]["/solve"]["post"]["requestBody"]["content"]["application/json"]["schema"]
    assert {"$ref": "#/components/schemas/SolveSceneRequest"} in solve_in["anyOf"]
