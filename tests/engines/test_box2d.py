"""Box2D facts the adapter relies on or reports, measured with the default preset
unless a test says otherwise (constants from Box2D 2.3's ``b2Settings.h``)."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import replace
from typing import Any

import pytest

pytest.importorskip("Box2D")

import Box2D

import impactbench as ib
from impactbench.engines import EngineError, Replay, Settings
from impactbench.engines.box2d_engine import PARAMS, Box2dEngine, Material, _World, material
from impactbench.registry import scenario
from impactbench.scene import Disk, Ground, Rod, Scene, SceneBody, analytic

ENGINE = Box2dEngine()
DEFAULT = ENGINE.presets()["default"]
ACCURATE = ENGINE.presets()["accurate"]
FLOAT32 = 2e-6
"""Box2D computes in single precision: velocities agree to about 1e-7 relative; 2e-6 m/s covers 2 m/s."""


def drop(c0: float, *, e: float = 0.5, mu: float = 0.0, u: float = 0.0, omega: float = 0.0) -> Scene:
    """A disk (r = 0.05 m, 0.2 kg) touching the ground, approaching at ``c0`` m/s."""
    disk = SceneBody(Disk(0.05), 0.2, (0.0, 0.05), 0.0, (u, -c0), omega)
    return Scene("drop", (disk, SceneBody(Ground())), e=e, mu=mu)


def replay_with(scene: Scene, settings: Settings, mat: Material) -> Replay:
    """Replay with chosen fixture coefficients (scene body order), on an adapter of its own."""

    class Chosen(Box2dEngine):
        def build(self, scene: Scene, settings: Settings, params: Mapping[str, Any]) -> _World:
            return _World(scene, settings, params, mat)

    return Chosen().replay(scene, settings)


def test_the_constants_are_box2ds() -> None:
    assert Box2D.b2_velocityThreshold == 1.0
    assert Box2D.b2_polygonRadius == pytest.approx(0.01)
    assert PARAMS["polygon_radius"] == Box2D.b2_polygonRadius


def test_material_gives_both_fixtures_e_and_mu() -> None:
    scene = drop(2.0, e=0.3, mu=0.4)
    assert material(scene) == Material(restitution=(0.3, 0.3), friction=(0.4, 0.4))


def test_restitution_combines_by_max() -> None:
    """Fixtures e = 0.2 and 0.6, frictionless central drop at 2 m/s: bounce 0.6 x 2 m/s (b2MixRestitution)."""
    replay = replay_with(drop(2.0), ACCURATE, Material(restitution=(0.2, 0.6), friction=(0.0, 0.0)))
    assert replay.bodies[0].v == pytest.approx(1.2, abs=FLOAT32)


def test_friction_combines_by_the_root_of_the_product() -> None:
    """Fixtures mu = 0.1 and 0.4, a disk sliding at 3 m/s throughout: I_F / I_N = sqrt(0.04) = 0.2 (b2MixFriction)."""
    replay = replay_with(drop(1.0, u=3.0), ACCURATE, Material(restitution=(0.5, 0.5), friction=(0.1, 0.4)))
    assert replay.regime == "sliding"
    assert replay.impulse_tangent / replay.impulse_normal == pytest.approx(0.2, rel=1e-6)


@pytest.mark.parametrize(("c0", "bounce"), [(0.99, 0.0), (1.01, 0.505)])
def test_no_bounce_below_the_velocity_threshold(c0: float, bounce: float) -> None:
    """Default preset: Newton's bounce e C0 only when C0 > b2_velocityThreshold = 1 m/s."""
    replay = ENGINE.replay(drop(c0), DEFAULT)
    assert replay.bodies[0].v == pytest.approx(bounce, abs=FLOAT32)


def test_scaling_time_lowers_the_threshold() -> None:
    """time_scale 100 runs Box2D at 100 C0: a 0.99 m/s drop bounces at e C0 (the adapter's workaround)."""
    settings = replace(DEFAULT, params={**DEFAULT.params, "time_scale": 100.0})
    replay = ENGINE.replay(drop(0.99), settings)
    assert replay.bodies[0].v == pytest.approx(0.495, abs=FLOAT32)


def test_the_skin_moves_the_contact_point() -> None:
    """Default preset, spinning disk dropped onto the ground (disk-spin-drop-stick).

    The ground polygon's skin s = 0.01 m stands above y = 0, and Box2D puts the
    contact point midway between the skin's surface and the disk's (at y = s/2
    when the disk starts at the scene pose): the impulse acts with the lever
    y1 = r - s/2 = 0.045 m instead of r. Reference: newton-lcp with that lever
    (omega' 7.6336 rad/s, against 6.6667 at the true point). With no skin the
    engine gives the true point's answer.
    """
    scene = scenario("disk-spin-drop-stick")
    s, r = float(Box2D.b2_polygonRadius), 0.05
    moved = ib.Body(mass=0.2, k=r / math.sqrt(2.0), x=0.0, y=r - s / 2, u=0.0, v=-2.0, omega=20.0)
    expected = ib.solve(moved, ib.Body.fixed(), e=0.5, mu=0.5, law="newton-lcp")
    replay = ENGINE.replay(scene, DEFAULT)
    assert replay.bodies[0].omega == pytest.approx(expected.body1.omega, abs=1e-4)
    assert abs(replay.bodies[0].omega - analytic(scene, law="newton-lcp").bodies[0].omega) > 0.9
    no_skin = ENGINE.replay(scene, replace(DEFAULT, params={**DEFAULT.params, "polygon_radius": 0.0}))
    assert no_skin.bodies[0].omega == pytest.approx(analytic(scene, law="newton-lcp").bodies[0].omega, abs=1e-4)


@pytest.mark.parametrize("name", ["rod-drop-40deg", "rod-drop-60deg", "hard-rod-reversal-edge"])
def test_the_composed_capsule_is_a_capsule(name: str) -> None:
    """Box2D has no capsule; the accurate preset composes one of two circles and a
    box: the replay is newton-lcp's for the rod (float32 and the 1e-6 m lead-in: < 1e-5 C0)."""
    scene = scenario(name)
    truth = analytic(replace(scene, mu_static=None), law="newton-lcp")
    replay = ENGINE.replay(scene, ACCURATE)
    for got, want in zip(replay.bodies, truth.bodies):
        assert got.u == pytest.approx(want.u, abs=2e-5)
        assert got.v == pytest.approx(want.v, abs=2e-5)
        assert got.omega == pytest.approx(want.omega, abs=2e-4)


def test_two_thin_rods_are_unsupported_with_the_skin() -> None:
    """A rod of radius 0.01 m is an edge at the default skin, and edges do not collide with edges."""
    rod = SceneBody(Rod(1.0, 0.02), 1.0, (0.0, 0.5), 0.3, (0.0, -1.0), 0.0)
    other = SceneBody(Rod(1.0, 0.02), 1.0, (0.0, -0.5), -0.3, (0.0, 0.0), 0.0)
    with pytest.raises(EngineError) as caught:
        ENGINE.replay(Scene("rods", (rod, other), e=0.5, mu=0.3), DEFAULT)
    assert caught.value.category == "unsupported"


def test_the_time_of_impact_catches_a_fast_body() -> None:
    """A 1 cm disk 5 cm above the ground at 100 m/s with 10 ms steps would pass
    the ground in one step (to 0.95 m deep); Box2D's continuous collision, on by
    default, stops it at the surface and the bounce is Newton's e C0 = 50 m/s.
    Without it the disk tunnels and the replay is an error."""
    fast = Scene(
        "fast", (SceneBody(Disk(0.01), 1.0, (0.0, 0.06), 0.0, (0.0, -100.0), 0.0), SceneBody(Ground())), 0.5, 0.3
    )
    settings = replace(DEFAULT, dt=1e-2, max_steps=200)
    assert ENGINE.replay(fast, settings).bodies[0].v == pytest.approx(50.0, abs=1e-4)
    with pytest.raises(EngineError) as caught:
        ENGINE.replay(fast, replace(settings, params={**DEFAULT.params, "continuous": False}))
    assert caught.value.category == "tunnelled"


def test_unknown_params_are_rejected_by_name() -> None:
    with pytest.raises(ValueError, match="velocity_threshold"):
        ENGINE.replay(drop(2.0), replace(DEFAULT, params={"velocity_threshold": 0.0}))
