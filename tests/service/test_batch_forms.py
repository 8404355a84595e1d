"""``POST /solve/batch`` in its three forms, against ``impactbench.solve_batch`` in-process."""

from __future__ import annotations

import io
import math
from collections.abc import Iterator

import numpy as np
import pytest
from fastapi.testclient import TestClient

import impactbench as ib
from impactbench.service.app import create_app
from impactbench.service.config import ServiceConfig

from .conftest import REQUEST, assert_error_shape, strict_json

NPZ = {"Content-Type": "application/x-npz"}
ROWS = 50


def _columns() -> dict:
    """Random impacts on the ground (rows 3 and 7 not approaching, row 5 with e > 1)."""
    rng = np.random.default_rng(7)
    v1 = rng.uniform(-3, -0.5, ROWS)
    v1[[3, 7]] = 1.0
    e = rng.uniform(0, 1, ROWS)
    e[5] = 1.5
    return {"m1": 2.0, "k1": 0.3, "x1": 0.1, "y1": 0.5, "u1": rng.uniform(-2, 2, ROWS).tolist(),
            "v1": v1.tolist(), "w1": rng.uniform(-5, 5, ROWS).tolist(), "m2": None, "k2": 1.0,
            "e": e.tolist(), "mu": rng.uniform(0, 1, ROWS).tolist()}  # fmt: skip


def _direct(columns: dict) -> dict:
    arrays = {k: (math.inf if v is None else np.asarray(v, dtype=float)) for k, v in columns.items()}
    return ib.solve_batch(**arrays)


@pytest.fixture(scope="module")
def small() -> Iterator[TestClient]:
    """Row caps of 60 columns and 2 impacts."""
    config = ServiceConfig(workers=1, max_batch_rows=60, max_batch_impacts=2)
    with TestClient(create_app(config)) as client:
        yield client


def test_columns_agree_with_solve_batch_row_by_row(client: TestClient) -> None:
    columns = _columns()
    response = client.post("/solve/batch", json={"columns": columns, "outputs": "all"})
    assert response.status_code == 200
    body = strict_json(response.text)
    direct = _direct(columns)
    assert body["count"] == ROWS and body["invalid"] == int((~direct["valid"]).sum()) == 3
    out = body["columns"]
    for name in ("I_N", "I_F", "u1", "v1", "w1", "u2", "v2", "w2", "S_end", "C_end", "energy_loss"):
        expected = [None if math.isnan(x) else x for x in direct[name].tolist()]
        assert out[name] == expected, name  # orjson writes the shortest repr: exact round trip
    assert out["regime"] == [None if r < 0 else ib.REGIMES[r] for r in direct["regime"].tolist()]
    assert out["valid"] == direct["valid"].tolist()
    assert out["reason"][3] == out["reason"][7] == "not approaching"
    assert out["reason"][5] == "e outside [0, 1]"
    assert out["reason"][0] is None


def test_basic_outputs_by_default(client: TestClient) -> None:
    out = client.post("/solve/batch", json={"columns": _columns()}).json()["columns"]
    assert set(out) == {"I_N", "I_F", "u1", "v1", "w1", "u2", "v2", "w2", "regime", "valid", "reason"}


def test_every_spelling_of_an_immovable_body_gives_the_same_rows(client: TestClient) -> None:
    """m2 null (the fast path), "inf", and a list of null/"inf" (full validation) agree."""
    columns = _columns()
    answers = []
    for m2 in (None, "inf", ["inf"] * ROWS, [None] * ROWS):
        response = client.post("/solve/batch", json={"columns": {**columns, "m2": m2}})
        assert response.status_code == 200
        answers.append(response.json())
    assert all(answer == answers[0] for answer in answers)


def test_all_scalars_is_one_row(client: TestClient) -> None:
    columns = {"m1": 2.0, "k1": 0.3, "x1": 0.1, "y1": 0.5, "u1": 1.0, "v1": -2.0, "m2": None, "k2": 1.0,
               "e": 0.5, "mu": 0.3}  # fmt: skip
    body = client.post("/solve/batch", json={"columns": columns}).json()
    solved = ib.solve(ib.Body(mass=2.0, k=0.3, x=0.1, y=0.5, u=1.0, v=-2.0), ib.Body.fixed(), e=0.5, mu=0.3)
    assert body["count"] == 1 and body["columns"]["I_N"] == [solved.I_N]


@pytest.mark.parametrize(
    ("change", "field"),
    [
        ({"v1": [-1.0, True]}, "columns.v1[1]"),
        ({"v1": [-1.0, "2"]}, "columns.v1[1]"),
        ({"e": "0.5"}, "columns.e"),
        ({"k1": None}, "columns.k1"),
        ({"spin": 1.0}, "columns.spin"),
        ({"v1": [[-1.0]]}, "columns.v1[0]"),
    ],
)
def test_columns_are_strict(client: TestClient, change: dict, field: str) -> None:
    columns = {"m1": 2.0, "k1": 0.3, "m2": None, "k2": 1.0, "e": 0.5, "mu": 0.3, "v1": [-1.0, -2.0], **change}
    response = client.post("/solve/batch", json={"columns": columns})
    assert response.status_code == 422
    body = response.json()
    assert_error_shape(body)
    assert field in {item["field"] for item in body["errors"]}


def test_columns_of_different_lengths_are_refused(client: TestClient) -> None:
    columns = {"m1": 2.0, "k1": 0.3, "m2": None, "k2": 1.0, "e": [0.5, 0.5, 0.5], "mu": 0.3, "v1": [-1.0, -2.0]}
    response = client.post("/solve/batch", json={"columns": columns})
    assert response.status_code == 422 and "one length" in response.json()["detail"]


def test_row_caps(small: TestClient) -> None:
    columns = {"m1": 2.0, "k1": 0.3, "m2": None, "k2": 1.0, "e": 0.5, "mu": 0.3, "v1": [-1.0] * 61}
    response = small.post("/solve/batch", json={"columns": columns})
    assert response.status_code == 422
    assert "columns.v1" in response.json()["detail"] and "IMPACTBENCH_MAX_BATCH_ROWS" in response.json()["detail"]
    response = small.post("/solve/batch", json={"impacts": [REQUEST] * 3})
    assert response.status_code == 422 and "IMPACTBENCH_MAX_BATCH_IMPACTS" in response.json()["detail"]
    assert small.post("/solve/batch", json={"impacts": [REQUEST] * 2}).status_code == 200


def _npz(**arrays: object) -> bytes:
    out = io.BytesIO()
    np.savez(out, **arrays)
    return out.getvalue()


def test_npz_agrees_with_solve_batch(client: TestClient) -> None:
    columns = _columns()
    arrays = {k: (np.inf if v is None else np.asarray(v)) for k, v in columns.items()}
    response = client.post("/solve/batch", content=_npz(**arrays, law=np.array("newton")), headers=NPZ)
    assert response.status_code == 200 and response.headers["content-type"] == "application/x-npz"
    direct = ib.solve_batch(**arrays, law="newton")
    with np.load(io.BytesIO(response.content)) as answer:
        for name, values in direct.items():
            np.testing.assert_array_equal(answer[name], values)


@pytest.mark.parametrize(
    ("body", "words"),
    [
        (b"not a zip", "not an NPZ"),
        (_npz(m1=np.ones(2), k1=0.3, m2=np.inf, k2=1.0, e=0.5, mu=0.3, spin=1.0), "unknown column"),
        (_npz(m1=np.ones(2), k1=0.3, m2=np.inf, k2=1.0, e=np.array([True, False]), mu=0.3), "real numbers"),
        (_npz(m1=np.ones(2), k1=0.3, m2=np.inf, k2=1.0, e=0.5), "missing column"),
        (_npz(m1=np.ones(200), k1=0.3, m2=np.inf, k2=1.0, e=0.5, mu=0.3), "IMPACTBENCH_MAX_BATCH_ROWS"),
    ],
)
def test_npz_is_checked(small: TestClient, body: bytes, words: str) -> None:
    response = small.post("/solve/batch", content=body, headers=NPZ)
    assert response.status_code == 422
    assert_error_shape(response.json())
    assert words in response.json()["detail"]


def test_neither_form_is_422(client: TestClient) -> None:
    for body in ({}, {"rows": []}, [1, 2]):
        response = client.post("/solve/batch", json=body)
        assert response.status_code == 422
        assert_error_shape(response.json())


def test_a_batch_of_many_tiny_values_is_refused_before_it_is_parsed(small: TestClient) -> None:
    """60 rows allowed -> at most 20 * 60 + 1000 = 2200 values (commas) in the body."""
    body = b'{"impacts": [' + b",".join([b"{}"] * 2202) + b"]}"
    response = small.post("/solve/batch", content=body, headers={"Content-Type": "application/json"})
    assert response.status_code == 413
    assert_error_shape(response.json())
    assert "IMPACTBENCH_MAX_BATCH_ROWS" in response.json()["detail"]
    fewer = b'{"impacts": [' + b",".join([b"{}"] * 2000) + b"]}"
    assert small.post("/solve/batch", content=fewer, headers={"Content-Type": "application/json"}).status_code == 422
