"""The 3-D replays on the planar harness: its rules on a 3-D trace (the planar failure
categories), its notes, and its world cache (a cached world answers as a fresh one,
a failed replay leaves no cache)."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import replace
from typing import Any, ClassVar

import pytest

from impactbench import scene3d as s3
from impactbench.engine3d import (
    Spatial,
    Trace3D,
    check_trace3d,
    extent_along3d,
    half_thickness3d,
    spatial_engine,
    tunnel_depth3d,
)
from impactbench.engine_api import EngineError, Settings
from impactbench.engines import engine_names, engine_status

from .scenes3d import SPHERE_RADIUS, box_corner, sliding_sphere, two_spheres

REST = s3.State3D((0.0, 0.0, 0.0), (0.0, 0.0, 0.0))


def _trace(velocity=(1.0, 0.0, 0.5), *, penetration=0.0, contact_steps=3, separated=True) -> Trace3D:
    return Trace3D(
        bodies=(s3.State3D(velocity, (0.0, 0.0, 0.0)), REST),
        impulse=(0.0, 0.0, 1.5),
        max_penetration=penetration,
        steps=10,
        contact_steps=contact_steps,
        separated=separated,
    )


@pytest.mark.parametrize(
    ("trace", "category"),
    [
        (_trace((math.nan, 0.0, 0.5)), "nan"),
        # the sphere's width along the normal is its diameter
        (_trace(penetration=2.01 * SPHERE_RADIUS), "tunnelled"),
        (_trace(contact_steps=0), "no-contact"),
        (_trace(separated=False), "no-separation"),
        # 2.5 J before (1 kg at |v| = sqrt(5) m/s), 3.125 J after: a gain
        (_trace((2.0, 0.0, 1.5)), "energy-gain"),
    ],
)
def test_a_trace_that_is_no_answer_gets_its_category(trace, category):
    with pytest.raises(EngineError) as failure:
        check_trace3d(sliding_sphere(), Settings(), trace)
    assert failure.value.category == category


def test_an_answer_passes():
    check_trace3d(sliding_sphere(), Settings(), _trace(penetration=1.99 * SPHERE_RADIUS))


def test_gravity_lifts_the_energy_rule():
    """With gravity the kinetic energy may grow (the fall): the gain of the last case above passes."""
    check_trace3d(replace(sliding_sphere(), gravity=9.81), Settings(), _trace((2.0, 0.0, 1.5)))


def _about_y(angle: float) -> tuple[float, float, float, float]:
    return (math.cos(angle / 2), 0.0, math.sin(angle / 2), 0.0)


@pytest.mark.parametrize("tilt", [0.3, 0.9])
def test_widths_along_the_normal_in_closed_form(tilt):
    """Turned by ``tilt`` about y, a shape's height along z is: a box a sin + c cos (edges a
    along x, c along z); a capsule L sin + 2r; a cylinder L sin + 2r cos. Half thicknesses:
    the smallest half edge, the radius, the smaller of radius and half length."""
    sin, cos, z = math.sin(tilt), math.cos(tilt), (0.0, 0.0, 1.0)
    box = s3.Body3D(s3.Box((0.3, 0.2, 0.1)), 1.0, orientation=_about_y(tilt))
    capsule = s3.Body3D(s3.Capsule(0.6, 0.03), 1.0, orientation=_about_y(tilt))
    cylinder = s3.Body3D(s3.Cylinder(0.04, 0.1), 1.0, orientation=_about_y(tilt))
    assert extent_along3d(box, z) == pytest.approx(0.3 * sin + 0.1 * cos, rel=1e-14)
    assert extent_along3d(capsule, z) == pytest.approx(0.6 * sin + 0.06, rel=1e-14)
    assert extent_along3d(cylinder, z) == pytest.approx(0.04 * sin + 0.2 * cos, rel=1e-14)
    assert extent_along3d(s3.Body3D(s3.Ground()), z) == math.inf
    assert [half_thickness3d(b) for b in (box, capsule, cylinder)] == [0.05, 0.03, 0.02]


def test_tunnel_depth_is_the_thinner_width_along_the_normal():
    """Two spheres of radius 0.1 m one above the other: 0.2 m; a sphere on the ground: 0.2 m."""
    assert tunnel_depth3d(two_spheres()) == pytest.approx(0.2, rel=1e-15)
    assert tunnel_depth3d(sliding_sphere()) == 2 * SPHERE_RADIUS


# ---------------------------------------------------------------- the procedure on a fake adapter


class _Exact(Spatial):
    """One exact step of the spatial solver; counts builds and releases."""

    name = "exact-3d"
    PARAMS: ClassVar[Mapping[str, Any]] = {}
    builds = 0
    released: ClassVar[list[Any]] = []
    overlap = 0.0

    @property
    def version(self) -> str:
        return "1"

    def presets(self) -> Mapping[str, Settings]:
        return {"default": Settings(preset="default"), "accurate": Settings(preset="accurate")}

    def build(self, scene: s3.Scene3D, settings: Settings, params: Mapping[str, Any]) -> dict[str, Any]:
        type(self).builds += 1
        return {"scene": scene}

    def run(self, world: Any, scene: s3.Scene3D, settings: Settings, params: Mapping[str, Any]) -> Trace3D:
        from impactbench.spatial import solve_scene

        truth = solve_scene(world["scene"])
        return Trace3D(truth.bodies, truth.impulse, self.overlap, 3, 1, True, notes=["one exact step"])

    def release(self, world: Any) -> None:
        type(self).released.append(world)


class _ExactReused(_Exact):
    """The same, with ``reset``: its worlds are cached."""

    name = "exact-3d-reused"

    def reset(self, world: Any, scene: s3.Scene3D, settings: Settings, params: Mapping[str, Any]) -> None:
        world["scene"] = scene


def test_an_adapter_without_reset_builds_and_releases_every_world():
    _Exact.builds, _Exact.released = 0, []
    adapter = _Exact()
    for _ in range(3):
        adapter.replay3d(sliding_sphere())
    assert _Exact.builds == 3 and len(_Exact.released) == 3 and _Exact.cached_families() == ()


def test_an_adapter_with_reset_reuses_its_world_and_a_failure_leaves_none():
    _ExactReused.clear_cache()
    _ExactReused.builds, _ExactReused.released = 0, []
    adapter = _ExactReused()
    first = adapter.replay3d(sliding_sphere(vx=1.0))
    again = adapter.replay3d(sliding_sphere(vx=2.0))  # same family: velocities are not part of it
    assert _ExactReused.builds == 1 and len(_ExactReused.cached_families()) == 1
    assert first.bodies != again.bodies  # the reset world plays the new scene
    adapter.replay3d(sliding_sphere(mu=0.6))  # another material: another world
    assert _ExactReused.builds == 2 and len(_ExactReused.cached_families()) == 2
    _ExactReused.overlap = 1.0  # beyond the sphere's width: tunnelled
    try:
        with pytest.raises(EngineError, match="tunnelling") as failure:
            adapter.replay3d(sliding_sphere(vx=1.0))
    finally:
        _ExactReused.overlap = 0.0
    assert failure.value.category == "tunnelled"
    assert len(_ExactReused.cached_families()) == 1  # the failed replay's world was released, not kept
    assert len(_ExactReused.released) == 1
    _ExactReused.clear_cache()
    assert _ExactReused.cached_families() == () and len(_ExactReused.released) == 2


def test_the_common_notes_follow_the_adapters_own():
    """The planar harness's notes: the adapter's, then a deep overlap (beyond the thinner
    body's half-thickness), then the ignored mu_static, each once."""
    _ExactReused.overlap = 1.5 * SPHERE_RADIUS
    try:
        replay = _ExactReused().replay3d(replace(sliding_sphere(), mu_static=0.5))
    finally:
        _ExactReused.overlap = 0.0
    assert replay.notes[0] == "one exact step"
    assert replay.notes[1].startswith("deep overlap: 0.15 m")
    assert "mu_static 0.5 ignored" in replay.notes[2] and len(replay.notes) == 3


# ---------------------------------------------------------------- every registered 3-D adapter

SPATIAL = [n for n in engine_names() if engine_status()[n] is None and spatial_engine(n) is not None]


def _scenes() -> list[s3.Scene3D]:
    base = [sliding_sphere(), box_corner(), two_spheres()]
    return base + [s3.rotated_about_normal(s, math.radians(30.0)) for s in base]


def _fields(adapter: Spatial, scene: s3.Scene3D, preset: str) -> dict[str, Any] | str:
    try:
        answer = adapter.replay3d(scene, preset).to_dict()
    except EngineError as error:
        return f"{error.category}: {error}"
    answer.pop("wall_s")
    return answer


@pytest.mark.parametrize("name", SPATIAL)
def test_a_cached_world_answers_as_a_fresh_one(name):
    """Bit for bit: each scene replayed in a fresh world, then again in a world that has
    played the other scenes of its family (the sphere, corner and pair turned by 30 deg)."""
    adapter = spatial_engine(name)
    assert adapter is not None
    if type(adapter).reset is Spatial.reset:
        pytest.skip(f"{name} builds a fresh 3-D world for every replay")
    for preset in ("default", "accurate"):
        fresh = []
        for scene in _scenes():
            type(adapter).clear_cache()
            fresh.append(_fields(adapter, scene, preset))
        type(adapter).clear_cache()
        for _ in range(2):
            assert [_fields(adapter, scene, preset) for scene in _scenes()] == fresh
        assert len(type(adapter).cached_families()) == 3  # the sphere's, the corner's, the pair's
    type(adapter).clear_cache()


@pytest.mark.parametrize("name", SPATIAL)
def test_a_failed_3d_replay_leaves_no_cache(name):
    adapter = spatial_engine(name)
    assert adapter is not None
    if type(adapter).reset is Spatial.reset:
        pytest.skip(f"{name} builds a fresh 3-D world for every replay")
    type(adapter).clear_cache()
    with pytest.raises(EngineError) as failure:
        adapter.replay3d(sliding_sphere(vz=1.0))  # moving away: the harness's no-contact
    assert failure.value.category == "no-contact"
    assert type(adapter).cached_families() == ()
    adapter.replay3d(sliding_sphere())
    assert len(type(adapter).cached_families()) == 1


FAILING = {
    # engine: (preset of the sphere moving away, preset cut to the budget, the budget in steps)
    "mujoco": ("default", "accurate", 1),
    "pybullet": ("accurate", "default", 1),
    "dart": ("accurate", "default", 1),
    "drake": ("accurate", "accurate", 5),
}


@pytest.mark.parametrize("name", SPATIAL)
def test_failure_categories_are_the_harness_ones(name):
    """A sphere moving away never loads the contact (no-contact); a budget of a step or a few
    ends in contact (no-separation)."""
    adapter = spatial_engine(name)
    assert adapter is not None and name in FAILING, f"{name}: add its case to FAILING"
    moving, cut, steps = FAILING[name]
    with pytest.raises(EngineError) as missed:
        adapter.replay3d(sliding_sphere(vz=1.0), moving)
    assert missed.value.category == "no-contact"
    budget = replace(adapter.presets()[cut], max_steps=steps)
    with pytest.raises(EngineError) as stuck:
        adapter.replay3d(sliding_sphere(), budget)
    assert stuck.value.category == "no-separation"
