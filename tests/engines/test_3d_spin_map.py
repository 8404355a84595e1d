"""Each 3-D adapter's end orientations, as the harness maps the end spin back to the
impact orientation (:func:`impactbench.engine3d.spins_at_impact`) and rates the end
energy at them."""

from __future__ import annotations

import importlib
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from impactbench import scene3d as s3
from impactbench.engine3d import spatial_engine
from impactbench.engine_api import EngineError
from impactbench.engines import engine_names, engine_status

SPATIAL = [n for n in engine_names() if engine_status()[n] is None and spatial_engine(n) is not None]
BOX24 = Path(__file__).with_name("box-3d-0-24.json")
"""Sample ``box-3d/0/24`` of the 3-D benchmark: a box on its corner, e = 0.993, no gravity."""


def sphere_on_box() -> s3.Scene3D:
    """A ball (0.5 kg, r = 0.05 m) striking the top face of a free, tumbling box
    (1 kg, 0.2 x 0.1 x 0.05 m, spin (1, -2, 3) rad/s) off its centre, no gravity:
    the two part for good, and the box precesses torque-free after the impact."""
    half = math.radians(20.0) / 2
    tilt = (math.cos(half), math.sin(half) * 0.6, math.sin(half) * 0.8, 0.0)
    rotation = s3.rotation_matrix(tilt)
    centre = rotation @ np.array([0.06, 0.02, 0.025 + 0.05])
    velocity = -1.5 * rotation[:, 2] + np.array([0.3, 0.2, 0.0])
    box = s3.Body3D(s3.Box((0.2, 0.1, 0.05)), mass=1.0, orientation=tilt, omega=(1.0, -2.0, 3.0))
    ball = s3.Body3D(
        s3.Sphere(0.05),
        mass=0.5,
        position=(float(centre[0]), float(centre[1]), float(centre[2])),
        velocity=(float(velocity[0]), float(velocity[1]), float(velocity[2])),
    )
    return s3.Scene3D(name="sphere-on-box", bodies=(box, ball), e=0.5, mu=0.3)


def _box_spins(name: str, quiet: int, monkeypatch: pytest.MonkeyPatch) -> tuple[np.ndarray, np.ndarray]:
    """The box's end spin as the loop read it and as the replay reports it, with the loop
    ending ``quiet`` steps after the contact's last impulse."""
    adapter = spatial_engine(name)
    assert adapter is not None
    settings = adapter.presets()["default"]
    if "separation_steps" in adapter.PARAMS:
        settings = replace(settings, params={**settings.params, "separation_steps": quiet})
    else:
        monkeypatch.setattr(importlib.import_module(type(adapter).__module__), "SEPARATED_STEPS", quiet)
    scene = sphere_on_box()
    params = adapter._params(settings)
    world = adapter.build(scene, settings, params)
    try:
        read = adapter.run(world, scene, settings, params).bodies[0].omega
    finally:
        adapter.release(world)
    type(adapter).clear_cache()
    return np.asarray(read), np.asarray(adapter.replay3d(scene, settings).bodies[0].omega)


@pytest.mark.parametrize("name", SPATIAL)
def test_the_mapped_spin_does_not_drift_with_the_steps_after_separation(name, monkeypatch):
    """58 more steps of free flight turn the box's world spin by 3-11 rad/s (of about
    10); the mapped spin moves by under a quarter of that: what is left is each engine's
    integration of the free motion (measured at the default presets: MuJoCo 0.28,
    PyBullet 1.16, DART 0.05, Drake 0.67 rad/s, against 7.3, 10.8, 3.3, 3.4 raw). A wrong
    quaternion convention or body-frame offset would leave the mapped spin as far off."""
    short_read, short_mapped = _box_spins(name, 2, monkeypatch)
    long_read, long_mapped = _box_spins(name, 60, monkeypatch)
    raw = float(np.linalg.norm(long_read - short_read))
    assert raw > 1.0
    assert float(np.linalg.norm(long_mapped - short_mapped)) < 0.25 * raw


@pytest.mark.parametrize("name", [n for n in ("mujoco", "pybullet") if n in SPATIAL])
def test_box24_energy_is_rated_at_the_end_orientation(name):
    """The benchmark sample that failed energy-gain: 0.207015 J before. The end-orientation
    energy differs from the one at the scene orientation by under 0.1 % (the box turns by
    0.1-0.17 rad before the loop ends), so it is not what decides the rule: MuJoCo's
    default ends with 0.16980 J (passes), PyBullet's with 0.23169 J, a 12 % gain of its
    own (its velocity-level restitution; Newton's law itself gives 0.2115 J here)."""
    adapter = spatial_engine(name)
    assert adapter is not None
    scene = s3.load_scene(BOX24)
    settings = adapter.presets()["default"]
    params = adapter._params(settings)
    world = adapter.build(scene, settings, params)
    try:
        trace = adapter.run(world, scene, settings, params)
    finally:
        adapter.release(world)
    at_end = s3.kinetic_energy(scene, trace.bodies, trace.orientations)
    assert at_end == pytest.approx(s3.kinetic_energy(scene, trace.bodies), rel=1e-3)
    before = s3.kinetic_energy(scene)
    type(adapter).clear_cache()
    if name == "mujoco":
        adapter.replay3d(scene, settings)
        assert at_end <= before
    else:
        with pytest.raises(EngineError, match="energy gain") as failure:
            adapter.replay3d(scene, settings)
        assert failure.value.category == "energy-gain"
        assert at_end > 1.1 * before
