"""The Impact value and its JSON shape (CONTRACT.md, POST /solve)."""

from __future__ import annotations

import math

import pytest

import impactbench as ib
from impactbench.impact import Impact

BALL = {"mass": 1.0, "k": 0.05, "x": 0.0, "y": 0.1, "u": 1.0, "v": -1.0, "omega": 0.0}


def test_round_trip_and_solve_match_the_direct_call() -> None:
    data = {"body1": BALL, "body2": {"fixed": True}, "e": 0.5, "mu": 0.3, "law": "stronge"}
    impact = Impact.from_dict(data)
    assert impact.body2.is_fixed
    assert Impact.from_dict(impact.to_dict()) == impact
    direct = ib.solve(ib.Body(**BALL), ib.Body.fixed(), e=0.5, mu=0.3, law="stronge")
    assert impact.solve().I_N == direct.I_N


def test_null_mass_is_an_immovable_body() -> None:
    impact = Impact.from_dict({"body1": BALL, "body2": {"mass": None, "v": 0.5}, "e": 0.5, "mu": 0.3})
    assert impact.body2.is_fixed and impact.body2.v == 0.5
    assert math.isinf(impact.body2.mass)


@pytest.mark.parametrize(
    ("data", "message"),
    [
        ({"body1": BALL, "e": 0.5, "mu": 0.3}, "body2 is required"),
        ({"body1": BALL, "body2": {"fixed": True}, "e": 0.5, "mu": 0.3, "color": 1}, "unknown field.*color"),
        ({"body1": {**BALL, "mass": -1}, "body2": {"fixed": True}, "e": 0.5, "mu": 0.3}, "body1: Body.mass"),
        ({"body1": {"x": 0.0}, "body2": {"fixed": True}, "e": 0.5, "mu": 0.3}, r"body1\.mass is required"),
        ({"body1": {**BALL, "u": "fast"}, "body2": {"fixed": True}, "e": 0.5, "mu": 0.3}, r"body1\.u must be a number"),
        ({"body1": BALL, "body2": {"fixed": True}, "e": True, "mu": 0.3}, "e must be a number"),
        ([1, 2], "JSON object"),
    ],
)
def test_bad_json_names_the_field(data: object, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        Impact.from_dict(data)  # type: ignore[arg-type]
