"""DART facts the adapter relies on or reports, measured with the default preset
unless a test says otherwise (constants from DART's ``ContactConstraint.cpp``)."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import replace
from typing import Any

import pytest

pytest.importorskip("dartpy")

from impactbench.engines import Replay, Settings
from impactbench.engines.dart_engine import BOUNCE_THRESHOLD, DartEngine, Material, _World, material
from impactbench.registry import scenario
from impactbench.scene import Disk, Ground, Scene, SceneBody, analytic

ENGINE = DartEngine()
DEFAULT = ENGINE.presets()["default"]
ACCURATE = ENGINE.presets()["accurate"]
CFM = 1e-5
"""DART_CFM: each LCP row's diagonal is raised by this fraction, so about this
fraction of a velocity change is lost (measured: 1.5e-5 of C0 on the registry disks)."""
ERV = 1e-3
"""DART_MAX_ERV, m/s: the most separation velocity the overlap correction adds."""


def drop(c0: float, *, e: float = 0.5, mu: float = 0.0, u: float = 0.0) -> Scene:
    """A disk (r = 0.05 m, 0.2 kg) touching the ground, approaching at ``c0`` m/s."""
    disk = SceneBody(Disk(0.05), 0.2, (0.0, 0.05), 0.0, (u, -c0), 0.0)
    return Scene("drop", (disk, SceneBody(Ground())), e=e, mu=mu)


def replay_with(scene: Scene, settings: Settings, mat: Material) -> Replay:
    """Replay with chosen shape coefficients (scene body order), on an adapter of its own."""

    class Chosen(DartEngine):
        def build(self, scene: Scene, settings: Settings, params: Mapping[str, Any]) -> _World:
            return _World(scene, settings, params, mat)

    return Chosen().replay(scene, settings)


def test_material_puts_e_on_the_free_body_and_mu_on_both() -> None:
    assert material(drop(1.0, e=0.3, mu=0.4)) == Material(restitution=(0.3, 1.0), friction=(0.4, 0.4))


def test_restitution_combines_by_product() -> None:
    """Shapes e = 0.5 and 0.8, frictionless drop at 2 m/s: bounce 0.4 x 2 m/s, less
    the CFM's share of the 2.8 m/s velocity change (measured 2.8e-5 m/s)."""
    replay = replay_with(drop(2.0), ACCURATE, Material(restitution=(0.5, 0.8), friction=(0.0, 0.0)))
    assert 0.0 < 0.8 - replay.bodies[0].v < 1.5 * CFM * 2.8


def test_friction_combines_by_min() -> None:
    """Shapes mu = 0.1 and 0.4, a disk sliding at 3 m/s throughout: I_F / I_N = 0.1."""
    replay = replay_with(drop(1.0, u=3.0), ACCURATE, Material(restitution=(0.5, 1.0), friction=(0.1, 0.4)))
    assert replay.regime == "sliding"
    assert replay.impulse_tangent / replay.impulse_normal == pytest.approx(0.1, rel=1e-9)


@pytest.mark.parametrize(("c0", "bounce"), [(0.19, 0.0), (0.21, 0.105)])
def test_no_bounce_when_e_v_is_below_the_threshold(c0: float, bounce: float) -> None:
    """Default preset, e = 0.5: the bounce e C0 is dropped unless it exceeds
    0.1 m/s (DART_BOUNCING_VELOCITY_THRESHOLD); what is left of a dropped bounce
    is the overlap correction, at most 1e-3 m/s (DART_MAX_ERV)."""
    assert BOUNCE_THRESHOLD == 0.1
    replay = ENGINE.replay(drop(c0), DEFAULT)
    assert replay.bodies[0].v == pytest.approx(bounce, abs=ERV + 2 * CFM)
    if bounce == 0.0:
        assert replay.bodies[0].v > 0.0  # the correction is there: real velocity out of overlap


def test_scaling_time_lowers_the_threshold() -> None:
    """time_scale 20 runs DART at 20 C0: a drop with e C0 = 0.095 m/s bounces."""
    settings = replace(
        DEFAULT, params={**DEFAULT.params, "time_scale": 20.0, "split_impulse": True, "lead_in": "exact"}
    )
    replay = ENGINE.replay(drop(0.19), settings)
    assert replay.bodies[0].v == pytest.approx(0.095, abs=1.5 * CFM * 0.285)


def test_the_constraint_force_mixing_loses_a_little_bounce() -> None:
    """Accurate preset, frictionless drop at 2 m/s with e = 0.5: v' falls short of
    1 m/s by about CFM x the velocity change (3 m/s): measured 3.0e-5 m/s."""
    replay = ENGINE.replay(drop(2.0), ACCURATE)
    shortfall = 1.0 - replay.bodies[0].v
    assert 0.5 * CFM * 3.0 < shortfall < 1.5 * CFM * 3.0


@pytest.mark.parametrize("name", ["disk-oblique-roll", "box-corner-30deg", "rod-drop-40deg"])
def test_accurate_replays_are_newton_lcp_to_the_cfm(name: str) -> None:
    """Accurate preset against newton-lcp: within 3e-4 C0 (the CFM on the rod's coupled rows; measured 8.6e-5)."""
    scene = scenario(name)
    truth = analytic(replace(scene, mu_static=None), law="newton-lcp")
    replay = ENGINE.replay(scene, ACCURATE)
    c0 = truth.outcome.C0
    for got, want in zip(replay.bodies, truth.bodies):
        assert abs(got.u - want.u) < 3e-4 * c0
        assert abs(got.v - want.v) < 3e-4 * c0
    assert replay.regime == truth.outcome.regime


def test_unknown_params_are_rejected_by_name() -> None:
    with pytest.raises(ValueError, match="erp"):
        ENGINE.replay(drop(2.0), replace(DEFAULT, params={"erp": 0.0}))
