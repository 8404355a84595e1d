"""Errors of a replay against the analytic answer, on replays made by hand."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from impactbench.engines.base import Replay, Settings
from impactbench.metrics import errors
from impactbench.registry import scenario
from impactbench.scene import BodyState, analytic


def replay_of(bodies: tuple[BodyState, ...], regime: str, impulses: tuple[float, float] | None = None) -> Replay:
    return Replay(
        engine="hand",
        version="0",
        settings=Settings(),
        bodies=bodies,
        impulse_normal=None if impulses is None else impulses[0],
        impulse_tangent=None if impulses is None else impulses[1],
        slip=np.zeros(1),
        regime=regime,
        max_penetration=0.0,
        steps=1,
        wall_s=0.0,
        build_s=0.0,
    )


@pytest.mark.parametrize("name", ["rod-drop-40deg", "disk-disk-oblique-stick", "box-corner-30deg"])
def test_the_truth_scores_zero(name: str) -> None:
    truth = analytic(scenario(name))
    out = truth.outcome
    err = errors(truth, replay_of(truth.bodies, out.regime, (out.I_N, out.I_F)))
    assert err.regime_match
    for field in ("velocity", "normal", "tangential", "energy", "impulse_normal", "impulse_tangent"):
        assert getattr(err, field) == pytest.approx(0.0, abs=1e-12)


def test_a_velocity_error_is_measured_over_the_approach_speed() -> None:
    """Adding du along the contact normal to body 1 changes C_end by -du (eq. 8)
    and leaves S_end alone; both errors are reported over C0 (eq. 10)."""
    truth = analytic(scenario("rod-drop-40deg"))
    where, out = truth.contact, truth.outcome
    du = 0.01
    moved = list(truth.bodies)
    b = moved[where.index1]
    n = where.normal
    moved[where.index1] = dataclasses.replace(b, u=b.u + du * n[0], v=b.v + du * n[1])
    err = errors(truth, replay_of(tuple(moved), "sliding"))
    assert err.normal == pytest.approx(-du / out.C0, rel=1e-9)
    assert err.tangential == pytest.approx(0.0, abs=1e-12)
    assert err.velocity == pytest.approx(du / out.C0, rel=1e-9)
    assert err.regime_match == (out.regime == "sliding")
    assert err.impulse_normal is None
