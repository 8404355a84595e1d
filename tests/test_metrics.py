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


def test_the_registry_names_unit_definition_and_direction_of_every_metric() -> None:
    from impactbench.metrics import METRICS, metric, metric_columns

    names = [m.name for m in METRICS]
    assert len(set(names)) == len(names)
    for entry in METRICS:
        assert entry.unit and entry.definition and entry.better in ("lower", "higher")
        assert (entry.scored is None) != (entry.measured is None), entry.name
    assert {"impulse_normal", "impulse_friction", "energy", "regime_match", "penetration", "contact_duration"} <= set(
        names
    )
    columns = metric_columns()
    assert "physics_velocity" in columns and "model_impulse_friction" in columns and "penetration" in columns
    assert len(set(columns)) == len(columns)
    with pytest.raises(ValueError, match="unknown metric 'speed'; known: velocity"):
        metric("speed")


def test_replay_metrics_fill_every_column() -> None:
    """The truth replayed scores 0 against itself; contact duration is (contact steps) x dt.

    ``slip`` holds the slip before impact and then one value per step in contact:
    5 values at dt = 1e-3 s are 4 steps, 4e-3 s.
    """
    from impactbench.compare import model_truth
    from impactbench.metrics import metric_columns, replay_metrics

    scene = scenario("rod-drop-60deg")
    truth = analytic(scene)
    out = truth.outcome
    replay = dataclasses.replace(
        replay_of(truth.bodies, out.regime, (out.I_N, out.I_F)), slip=np.zeros(5), max_penetration=2e-4
    )
    values = replay_metrics(replay, {"physics": errors(truth, replay), "model": errors(model_truth(scene), replay)})
    assert set(values) == set(metric_columns())
    assert values["physics_velocity"] == pytest.approx(0.0, abs=1e-12)
    assert values["physics_regime_match"] == 1.0
    assert values["contact_duration"] == pytest.approx(4e-3)
    assert values["penetration"] == 2e-4
