"""The post-impact spin mapped back to the impact orientation through the conserved
angular momentum (:func:`impactbench.scene3d.spin_at_scene_orientation`, the harness's
:func:`impactbench.engine3d.spins_at_impact`), on torque-free motion integrated here."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.spatial.transform import Rotation

from impactbench import scene3d as s3
from impactbench.engine3d import Trace3D, check_trace3d, spins_at_impact
from impactbench.engine_api import EngineError, Settings

REST = s3.State3D((0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
TILT = (math.cos(0.35), math.sin(0.35) * 0.6, math.sin(0.35) * 0.8, 0.0)


def _box(omega=(1.0, -7.0, 3.0)) -> s3.Body3D:
    """1 kg, 0.2 x 0.1 x 0.05 m: principal moments 1.04e-3, 3.54e-3, 4.17e-3 kg m**2."""
    return s3.Body3D(s3.Box((0.2, 0.1, 0.05)), mass=1.0, orientation=TILT, velocity=(0.0, 0.0, 1.0), omega=omega)


def free_motion(body: s3.Body3D, seconds: float) -> tuple[s3.Quaternion, s3.Vec3]:
    """Orientation and world spin of ``body`` after ``seconds`` of torque-free motion from
    its scene state: Euler's equations I dw_b/dt = (I w_b) x w_b in body axes and
    dq/dt = q (0, w_b) / 2, integrated by scipy's DOP853 at rtol 1e-13."""
    moments = np.asarray(s3.principal_inertia(body))

    def rates(_t: float, y: np.ndarray) -> np.ndarray:
        w, x, yq, z = y[:4]
        wb = y[4:]
        dq = 0.5 * np.array(
            [
                -x * wb[0] - yq * wb[1] - z * wb[2],
                w * wb[0] + yq * wb[2] - z * wb[1],
                w * wb[1] + z * wb[0] - x * wb[2],
                w * wb[2] + x * wb[1] - yq * wb[0],
            ]
        )
        return np.concatenate([dq, np.cross(moments * wb, wb) / moments])

    start = s3.rotation_matrix(body.orientation)
    y0 = np.concatenate([body.orientation, start.T @ np.asarray(body.omega)])
    end = solve_ivp(rates, (0.0, seconds), y0, method="DOP853", rtol=1e-13, atol=1e-15).y[:, -1]
    q = end[:4] / np.linalg.norm(end[:4])
    omega = s3.rotation_matrix(q) @ end[4:]
    return (float(q[0]), float(q[1]), float(q[2]), float(q[3])), (float(omega[0]), float(omega[1]), float(omega[2]))


def test_quaternion_of_inverts_rotation_matrix():
    """Every branch of Shepperd's method: 500 random rotations and the half turns about the axes."""
    turns = [*Rotation.random(500, random_state=1).as_quat(scalar_first=True), *np.eye(4)]
    for q in turns:
        back = s3.quaternion_of(s3.rotation_matrix(q))
        assert back[0] >= 0.0
        assert abs(float(np.dot(back, q))) == pytest.approx(1.0, abs=1e-14)


def test_the_map_gives_the_initial_spin_back_after_free_precession():
    """A box spun mostly about its intermediate axis tumbles (the world spin turns by
    far more than 1e-9): the map of the end state returns the initial spin to 1e-9 rad/s."""
    body = _box()
    orientation, omega = free_motion(body, 0.5)
    assert np.linalg.norm(np.subtract(omega, body.omega)) > 1.0
    back = s3.spin_at_scene_orientation(body, omega, orientation)
    assert np.allclose(back, body.omega, rtol=0.0, atol=1e-9)


def test_a_sphere_keeps_its_spin_bit_for_bit():
    """Isotropic: L = i omega at every orientation, and the spin is returned as read."""
    ball = s3.Body3D(s3.Sphere(0.1), mass=1.0, orientation=TILT, omega=(0.3, -4.0, 2.0))
    omega = (0.1234567890123, -7.654321, 3.3)
    assert s3.spin_at_scene_orientation(ball, omega, (0.0, 0.6, 0.0, 0.8)) == omega


def _scene(body: s3.Body3D) -> s3.Scene3D:
    return s3.Scene3D(name="free", bodies=(s3.placed_on_ground(body), s3.Body3D(s3.Ground())), e=0.5, mu=0.3)


def _trace(scene: s3.Scene3D, state: s3.State3D, orientation: s3.Quaternion | None) -> Trace3D:
    turns = None if orientation is None else (orientation, scene.bodies[1].orientation)
    return Trace3D((state, REST), (0.0, 0.0, 1.0), 0.0, 30, 3, True, orientations=turns)


def test_the_harness_maps_the_end_state_and_rates_its_energy_at_the_end_orientation():
    """An end state 0.5 s of free motion after the scene state: the replay's spin is the
    scene's (1e-9), the kinetic energy after equals the energy before (conserved by the
    free motion; 1e-12 relative), so the energy rule passes; without orientations the
    end spin is taken at the scene orientation, which here reads as a gain."""
    scene = _scene(_box(omega=(2.0, -7.0, 1.0)))
    body = scene.bodies[0]
    orientation, omega = free_motion(body, 0.5)
    end = s3.State3D(body.velocity, omega)
    trace = _trace(scene, end, orientation)
    mapped = spins_at_impact(scene, trace)
    assert np.allclose(mapped[0].omega, body.omega, rtol=0.0, atol=1e-9)
    assert mapped[0].velocity == body.velocity and mapped[1] == REST
    after = s3.kinetic_energy(scene, trace.bodies, trace.orientations)
    assert after == pytest.approx(s3.kinetic_energy(scene), rel=1e-12)
    check_trace3d(scene, Settings(), trace)
    assert spins_at_impact(scene, _trace(scene, end, None)) == (end, REST)
    with pytest.raises(EngineError) as failure:
        check_trace3d(scene, Settings(), _trace(scene, end, None))
    assert failure.value.category == "energy-gain"


def test_gravity_leaves_the_cg_velocity_as_read():
    """Uniform gravity exerts no torque about the cg: the spin is mapped, v is not."""
    scene = replace(_scene(_box()), gravity=9.81)
    orientation, omega = free_motion(scene.bodies[0], 0.2)
    falling = s3.State3D((0.0, 0.0, 1.0 - 9.81 * 0.2), omega)
    mapped = spins_at_impact(scene, _trace(scene, falling, orientation))
    assert mapped[0].velocity == falling.velocity
    assert np.allclose(mapped[0].omega, scene.bodies[0].omega, rtol=0.0, atol=1e-9)
