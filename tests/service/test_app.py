"""The HTTP service: in-process through TestClient, and once as a real server."""

from __future__ import annotations

import json
import socket
import subprocess
import sys
import time
import urllib.request

import pytest
from fastapi.testclient import TestClient

import impactbench as ib
from impactbench.engines import engine_names

from .conftest import REQUEST, ROD


def test_solve_returns_the_python_outcome(client: TestClient) -> None:
    response = client.post("/solve", json=REQUEST)
    assert response.status_code == 200
    body = response.json()
    direct = ib.solve(ib.Body(**ROD), ib.Body.fixed(), e=0.5, mu=0.3)
    assert body["I_N"] == direct.I_N and body["I_F"] == direct.I_F
    assert body["regime"] == direct.regime and body["diagram"] == direct.diagram
    assert body["path"] == direct.path.tolist()
    assert body["body1"]["u"] == direct.body1.u


@pytest.mark.parametrize(
    ("change", "field"),
    [
        ({"e": 1.5}, "e"),
        ({"mu": -1}, "mu"),
        ({"law": "hertz"}, "law"),
        ({"body1": {**ROD, "mass": -1.0}}, "body1"),
        ({"body1": {**ROD, "v": 2.0}}, "not approaching"),
        ({"body1": {**ROD, "spin": 2.0}}, "body1.spin"),
    ],
)
def test_bad_input_is_422_naming_the_field(client: TestClient, change: dict, field: str) -> None:
    response = client.post("/solve", json={**REQUEST, **change})
    assert response.status_code == 422
    assert field in json.dumps(response.json())
    assert client.get("/healthz").status_code == 200  # still up


def test_batch_keeps_good_rows_beside_bad_ones(client: TestClient) -> None:
    bad = {**REQUEST, "body1": {**ROD, "v": 1.0}}
    response = client.post("/solve/batch", json={"impacts": [REQUEST, bad, REQUEST]})
    assert response.status_code == 200
    results = response.json()["results"]
    assert results[0]["I_N"] == results[2]["I_N"]
    assert "not approaching" in results[1]["error"] and "impacts[1]" in results[1]["error"]
    assert response.json()["errors"] == 1


def test_openapi_lists_the_contract_routes(client: TestClient) -> None:
    paths = client.get("/openapi.json").json()["paths"]
    for path in ("/solve", "/solve/batch", "/compare", "/scenarios", "/engines", "/healthz", "/diagram"):
        assert path in paths


def _free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return int(sock.getsockname()[1])


def test_serve_answers_on_loopback() -> None:
    """``impactbench serve`` as a real process on 127.0.0.1, stopped by the test."""
    port = _free_port()
    server = subprocess.Popen(
        [sys.executable, "-m", "impactbench.cli", "serve", "--host", "127.0.0.1", "--port", str(port)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        deadline = time.monotonic() + 30
        while True:
            try:
                with urllib.request.urlopen(f"http://127.0.0.1:{port}/healthz", timeout=2) as reply:
                    assert json.loads(reply.read())["status"] == "ok"
                break
            except OSError:
                if time.monotonic() > deadline or server.poll() is not None:
                    raise
                time.sleep(0.2)
        data = json.dumps(REQUEST).encode()
        request = urllib.request.Request(
            f"http://127.0.0.1:{port}/solve", data=data, headers={"Content-Type": "application/json"}
        )
        with urllib.request.urlopen(request, timeout=5) as reply:
            assert json.loads(reply.read())["regime"] == "sticking"
    finally:
        server.terminate()
        server.wait(timeout=10)


def test_diagram_is_svg(client: TestClient) -> None:
    response = client.post("/diagram", json=REQUEST)
    assert response.status_code == 200
    assert response.headers["content-type"].startswith("image/svg+xml")
    assert "no-sliding-line" in response.text


def test_compare_a_scenario_matches_the_library(client: TestClient) -> None:
    """Same object as ``compare --json``; pymunk's accurate preset solves its own
    model (newton-lcp) to rounding (tests/engines/test_registry_replays.py)."""
    response = client.post("/compare", json={"scenario": "rod-drop-40deg", "engines": ["pymunk"], "preset": "accurate"})
    assert response.status_code == 200
    body = response.json()
    assert body["scene"]["name"] == "rod-drop-40deg"
    entry = body["engines"]["pymunk"]
    assert entry["errors"]["model"]["velocity"] < 1e-11
    assert len(entry["bodies"]) == 2


def test_compare_with_settings_and_bad_requests(client: TestClient) -> None:
    settings = {"pymunk": {"dt": 1e-3, "iterations": 5}}
    response = client.post("/compare", json={"scenario": "rod-drop-40deg", "engines": ["pymunk"], "settings": settings})
    assert response.status_code == 200
    assert response.json()["engines"]["pymunk"]["settings"]["iterations"] == 5
    assert client.post("/compare", json={}).status_code == 422
    unknown = client.post("/compare", json={"scenario": "no-such-scene"})
    assert unknown.status_code == 422 and "unknown scenario" in unknown.json()["detail"]
    bad_scene = client.post("/compare", json={"scene": {"name": "x", "bodies": [], "e": 0.5, "mu": 0.3}})
    assert bad_scene.status_code == 422 and "bodies" in bad_scene.json()["detail"]
    bad_engine = client.post("/compare", json={"scenario": "rod-drop-40deg", "engines": ["ode"]})
    assert bad_engine.status_code == 422 and "engines" in bad_engine.json()["detail"]


def test_scenarios_and_engines_listings(client: TestClient) -> None:
    names = {s["name"] for s in client.get("/scenarios").json()}
    assert {"rod-drop-40deg", "hard-grazing-disk"} <= names
    engines = {e["name"]: e for e in client.get("/engines").json()}
    assert set(engines) == set(engine_names())
    for entry in engines.values():
        assert {"default", "accurate"} <= set(entry["presets"])
