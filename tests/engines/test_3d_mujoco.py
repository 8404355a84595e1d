"""MuJoCo's 3-D replays: free joints, the two friction cones, the harness's rules."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from impactbench import scene3d as s3
from impactbench.engine3d import spatial_engine

from .scenes3d import sliding_sphere

pytest.importorskip("mujoco")


@pytest.fixture(scope="module")
def mujoco3d():
    adapter = spatial_engine("mujoco")
    assert adapter is not None
    return adapter


def _friction_ratio(adapter, degrees: float, preset: str) -> float:
    replay = adapter.replay3d(s3.rotated_about_normal(sliding_sphere(), math.radians(degrees)), preset)
    px, py, pn = replay.impulse
    return math.hypot(px, py) / pn


@pytest.mark.parametrize("preset", ["default", "accurate-pyramidal"])
def test_pyramidal_cone_gives_mu_along_its_axes_and_mu_over_root_two_on_the_diagonal(mujoco3d, preset):
    """A sphere sliding throughout (tests/engines/scenes3d.py: friction 0.45 N s is below
    the 0.571 N s that would stop the slip): the friction impulse over the normal impulse
    is the cone's strength in the slip direction. MuJoCo's pyramid (condim 3) has its
    edges at n +- mu t1 and n +- mu t2, so sliding along t1 gets mu and along
    (t1 + t2)/sqrt(2) gets mu/sqrt(2) (the edges' mean). Measured: 0.3 and
    0.21213203435596 (mu = 0.3), to rounding."""
    assert _friction_ratio(mujoco3d, 0.0, preset) == pytest.approx(0.3, rel=1e-9)
    assert _friction_ratio(mujoco3d, 45.0, preset) == pytest.approx(0.3 / math.sqrt(2.0), rel=1e-9)


@pytest.mark.parametrize("preset", ["default-elliptic", "accurate"])
@pytest.mark.parametrize("degrees", [0.0, 22.5, 45.0])
def test_elliptic_cone_gives_mu_in_every_direction(mujoco3d, preset, degrees):
    """The elliptic cone |P_t| <= mu P_n is round: the sliding sphere gets mu at any angle."""
    assert _friction_ratio(mujoco3d, degrees, preset) == pytest.approx(0.3, rel=1e-9)


def test_spin_about_the_normal_survives_in_world_axes(mujoco3d):
    """A free joint's qvel holds the spin in body axes: a tilted sphere spinning about
    the normal (no torsional friction with condim 3) and falling straight keeps its
    world spin (0, 0, 5) rad/s, and its other components stay zero."""
    half = math.radians(35.0) / 2
    scene = sliding_sphere(vx=0.0)
    body = replace(scene.bodies[0], orientation=(math.cos(half), math.sin(half), 0.0, 0.0), omega=(0.0, 0.0, 5.0))
    replay = mujoco3d.replay3d(replace(scene, bodies=(body, scene.bodies[1])), "accurate")
    assert replay.bodies[0].omega == pytest.approx((0.0, 0.0, 5.0), abs=1e-9)
    assert replay.bodies[0].velocity[:2] == pytest.approx((0.0, 0.0), abs=1e-12)
    assert replay.bodies[1] == s3.State3D((0.0, 0.0, 0.0), (0.0, 0.0, 0.0))


def test_momentum_change_is_the_reported_impulse(mujoco3d):
    """The impulse is body 1's momentum change (no gravity): m (v' - v) to rounding."""
    scene = s3.rotated_about_normal(sliding_sphere(), math.radians(30.0))
    replay = mujoco3d.replay3d(scene, "default")
    change = np.subtract(replay.bodies[0].velocity, scene.bodies[0].velocity) * scene.bodies[0].mass
    assert replay.impulse == pytest.approx(tuple(change), abs=1e-12)


def test_presets_are_the_planar_adapters_plus_the_cone_variants(mujoco3d):
    from impactbench.engines import get_engine

    planar = get_engine("mujoco").presets()
    presets = mujoco3d.presets()
    assert {k: presets[k] for k in planar} == dict(planar)
    assert presets["default-elliptic"].params["cone"] == "elliptic"
    assert presets["accurate-pyramidal"].params["cone"] == "pyramidal"
    with pytest.raises(ValueError, match="preset must be one of"):
        mujoco3d.replay3d(sliding_sphere(), "no-such-preset")
    with pytest.raises(ValueError, match="cone"):
        mujoco3d.replay3d(sliding_sphere(), replace(planar["default"], params={"cone": "round"}))
