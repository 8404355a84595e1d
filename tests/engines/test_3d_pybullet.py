"""PyBullet's 3-D replays: free bases, friction with and without the cone, the harness's rules."""

from __future__ import annotations

import math
from dataclasses import replace

import pytest

from impactbench import scene3d as s3
from impactbench.engine3d import spatial_engine
from impactbench.engines import Settings

from .scenes3d import SPHERE_MASS, SPHERE_RADIUS, sliding_sphere

pytest.importorskip("pybullet")

W_TT = 3.5 / SPHERE_MASS
"""Tangential inverse inertia at a solid sphere's contact point, 1/m + r**2/I, 1/kg."""


@pytest.fixture(scope="module")
def bullet3d():
    adapter = spatial_engine("pybullet")
    assert adapter is not None
    return adapter


def _turned(degrees: float) -> s3.Scene3D:
    return s3.rotated_about_normal(sliding_sphere(), math.radians(degrees))


@pytest.mark.parametrize("degrees", [0.0, 22.5, 45.0])
@pytest.mark.parametrize("preset", ["accurate-cone-friction", "default", "default-cone-friction"])
def test_cone_friction_gives_the_closed_form_in_every_direction(bullet3d, preset, degrees):
    """With the cone (PyBullet's own default behaves so: ``default`` equals
    ``default-cone-friction``, measured) the sliding sphere gets friction mu at any
    slip direction: the accurate preset hits the closed form (tests/engines/scenes3d.py)
    I_N = 1.5 N s, |P_t| = 0.45 N s, |v_t'| = 1.55 m/s, spin 0.45 r / I = 11.25 rad/s,
    to rounding; the default presets' normal impulse is off (restitution threshold,
    damping) but the friction ratio is mu."""
    replay = bullet3d.replay3d(_turned(degrees), preset)
    px, py, pn = replay.impulse
    assert math.hypot(px, py) / pn == pytest.approx(0.3, rel=1e-9)
    if preset.startswith("accurate"):
        velocity, omega = replay.bodies[0].velocity, replay.bodies[0].omega
        assert pn == pytest.approx(1.5, rel=1e-12)
        assert math.hypot(velocity[0], velocity[1]) == pytest.approx(1.55, rel=1e-12)
        assert math.hypot(omega[0], omega[1]) == pytest.approx(
            0.45 * SPHERE_RADIUS / (0.4 * SPHERE_RADIUS**2), rel=1e-12
        )


def test_without_the_cone_friction_is_a_box_aligned_with_the_world_axes(bullet3d):
    """Without cone friction Bullet bounds each of its two friction directions by
    mu P_n separately. Along the x axis the sphere slides with mu (0.45 N s); turned by
    45 degrees the box allows sqrt(2) * 0.45 = 0.636 N s, more than the 2 / W_tt =
    0.571 N s that stops the slip, so the sphere leaves rolling: |v_t'| = S0 (1 - 1/3.5)
    = 1.4286 m/s, friction/normal = 0.571/1.5 = 0.381 > mu."""
    axis = bullet3d.replay3d(_turned(0.0), "accurate")
    assert math.hypot(*axis.impulse[:2]) == pytest.approx(0.45, rel=1e-12)
    diagonal = bullet3d.replay3d(_turned(45.0), "accurate")
    assert math.hypot(*diagonal.impulse[:2]) == pytest.approx(2.0 / W_TT, rel=1e-9)
    v = diagonal.bodies[0].velocity
    assert math.hypot(v[0], v[1]) == pytest.approx(2.0 * (1.0 - 1.0 / 3.5), rel=1e-9)


def test_capsule_along_local_x(bullet3d):
    """Bullet's capsule axis (local z) is turned onto the scene's local x: a capsule
    tilted 30 degrees about y touches with its lower end cap, where the scene puts the
    contact (the deepest overlap stays below 1e-3 of the radius at accurate settings)."""
    half = math.radians(30.0) / 2
    length, radius = 0.4, 0.05
    orientation = (math.cos(half), 0.0, math.sin(half), 0.0)
    cg_height = 0.5 * length * math.sin(math.radians(30.0)) + radius
    body = s3.Body3D(
        s3.Capsule(length, radius),
        mass=1.0,
        position=(0.0, 0.0, cg_height),
        orientation=orientation,
        velocity=(0.5, 0.2, -1.0),
    )
    scene = s3.Scene3D("capsule", (body, s3.Body3D(s3.Ground())), e=0.5, mu=0.3)
    replay = bullet3d.replay3d(scene, "accurate-cone-friction")
    assert replay.max_penetration < 1e-3 * radius
    assert replay.impulse[2] > 0.0


def test_presets_are_the_planar_adapters_plus_cone_friction(bullet3d):
    from impactbench.engines import get_engine

    planar = get_engine("pybullet").presets()
    presets = bullet3d.presets()
    assert {k: presets[k] for k in planar} == dict(planar)
    assert presets["accurate"].params["enableConeFriction"] == 0
    assert presets["accurate-cone-friction"].params["enableConeFriction"] == 1


def test_planar_engines_have_no_3d_replay():
    assert spatial_engine("pymunk") is None


ODD = Settings(
    dt=1e-3,
    iterations=7,
    max_steps=2000,
    params={"numSubSteps": 2, "contactSlop": 1e-3, "contactERP": 0.5, "frictionERP": 0.5, "enableConeFriction": 0},
)
"""A world unlike any preset's (sub-steps, slop, ERPs, friction without the cone)."""


@pytest.mark.parametrize("preset", ["default", "accurate-cone-friction"])
def test_a_spare_connection_replays_as_a_new_connection(bullet3d, preset):
    """A 3-D world built on a spare connection, which held a world with other parameters
    (:data:`ODD`), gives the replay a new connection gives, bit for bit."""
    from impactbench.engines import pybullet_engine

    def timeless(replay):
        return replace(replay, wall_s=0.0, build_s=0.0)

    def on_a_new_connection(settings):
        type(bullet3d).clear_cache()
        pybullet_engine.close_spares()
        return bullet3d.replay3d(scene, settings)

    scene = _turned(22.5)
    expected = on_a_new_connection(preset)
    on_a_new_connection(ODD)
    type(bullet3d).clear_cache()  # the ODD world's connection becomes the only spare
    (spare,) = pybullet_engine._spare
    again = bullet3d.replay3d(scene, preset)
    ((world, _),) = type(bullet3d)._worlds.values()
    assert world.client == spare, "the replay's world was built on the spare connection"
    assert timeless(again) == timeless(expected)
