"""The OpenAPI document: schema-driven fuzzing of every operation (schemathesis,
against a real server), every field documented, docs pages served offline."""

from __future__ import annotations

import re
from collections.abc import Iterator
from typing import Any

import pytest
import schemathesis
from fastapi.testclient import TestClient
from hypothesis import HealthCheck, given, settings
from schemathesis.checks import not_a_server_error
from schemathesis.specs.openapi.checks import (
    content_type_conformance,
    response_headers_conformance,
    response_schema_conformance,
    status_code_conformance,
)

from .live import Live, live_server

CHECKS = [
    not_a_server_error,
    status_code_conformance,
    content_type_conformance,
    response_schema_conformance,
    response_headers_conformance,
]


@pytest.fixture(scope="module")
def live() -> Iterator[Live]:
    with live_server({"IMPACTBENCH_WORKERS": "1", "IMPACTBENCH_COMPARE_BUDGET_S": "5"}) as server:
        yield server


def _schema(live: Live) -> Any:
    return schemathesis.openapi.from_url(f"http://127.0.0.1:{live.port}/openapi.json")


def _operations(live: Live) -> list[Any]:
    return [result.ok() for result in _schema(live).get_all_operations()]


def test_every_operation_is_fuzzed_without_a_server_error_and_matches_its_schema(live: Live) -> None:
    """Each operation gets schema-valid and schema-invalid examples; every answer must be
    documented (status, content type, headers) and match its response model."""
    operations = _operations(live)
    paths = {operation.path for operation in operations}
    assert {"/solve", "/solve/batch", "/diagram", "/compare", "/probe", "/scenarios", "/engines", "/healthz"} <= paths
    for operation in operations:
        modes = (
            list(schemathesis.GenerationMode)
            if operation.method.upper() == "POST"
            else [schemathesis.GenerationMode.POSITIVE]
        )
        for mode in modes:  # a GET without parameters has no invalid form

            @settings(max_examples=30, deadline=None, database=None, suppress_health_check=list(HealthCheck))
            @given(operation.as_strategy(generation_mode=mode))
            def check(case: Any) -> None:
                case.call_and_validate(base_url=f"http://127.0.0.1:{live.port}", checks=CHECKS)

            check()


def _walk_properties(schema: dict[str, Any], where: str) -> Iterator[tuple[str, dict[str, Any]]]:
    for name, prop in schema.get("properties", {}).items():
        yield f"{where}.{name}", prop


def test_every_field_has_a_description_a_unit_and_an_example(client: TestClient) -> None:
    document = client.get("/openapi.json").json()
    checked = 0
    for name in document["components"]["schemas"]:
        for where, prop in _walk_properties(document["components"]["schemas"][name], name):
            assert prop.get("description"), where
            assert prop.get("x-unit"), where
            assert "examples" in prop or "example" in prop, where
            checked += 1
    assert checked > 100
    body1 = document["components"]["schemas"]["BodyIn"]["properties"]
    assert body1["v"]["x-unit"] == "m/s" and "default 0" in body1["v"]["description"]
    (fmt,) = [p for p in document["paths"]["/diagram"]["post"]["parameters"] if p["name"] == "format"]
    assert fmt["schema"]["enum"] == ["svg", "png"]
    assert document["paths"]["/compare"]["post"]["security"] == [{"HTTPBearer": []}, {}]  # optional


def test_every_route_declares_its_response_model(client: TestClient) -> None:
    document = client.get("/openapi.json").json()
    for path, methods in document["paths"].items():
        for method, operation in methods.items():
            ok = operation["responses"]["200"]["content"]
            schema = next(iter(ok.values())).get("schema", {})
            assert schema or path == "/diagram", f"{method} {path}"
            if method == "post":
                assert "422" in operation["responses"] and "413" in operation["responses"], f"{method} {path}"


def test_docs_pages_load_their_assets_from_the_server_itself(client: TestClient) -> None:
    for page, assets in (("/docs", ("swagger-ui-bundle.js", "swagger-ui.css")), ("/redoc", ("redoc.standalone.js",))):
        html = client.get(page)
        assert html.status_code == 200
        sources = re.findall(r'(?:src|href)="([^"]+)"', html.text)
        assert sources and all(source.startswith("/") for source in sources), sources  # nothing from another host
        for asset in assets:
            (url,) = [s for s in sources if s.endswith(asset)]
            fetched = client.get(url)
            assert fetched.status_code == 200 and len(fetched.content) > 10_000, url


def test_diagram_in_both_formats(client: TestClient) -> None:
    from .conftest import REQUEST

    svg = client.post("/diagram?format=svg", json=REQUEST)
    assert svg.headers["content-type"].startswith("image/svg+xml") and "<svg" in svg.text
    png = client.post("/diagram?format=png", json=REQUEST)
    assert png.headers["content-type"] == "image/png" and png.content.startswith(b"\x89PNG\r\n\x1a\n")
    assert client.post("/diagram?format=gif", json=REQUEST).status_code == 422
