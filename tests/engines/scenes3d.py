"""3-D scenes shared by the 3-D engine and probe tests."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from impactbench import scene3d as s3

SPHERE_MASS = 1.0
SPHERE_RADIUS = 0.1


def sliding_sphere(*, vx: float = 2.0, vz: float = -1.0, e: float = 0.5, mu: float = 0.3) -> s3.Scene3D:
    """A solid sphere (1 kg, r 0.1 m) hitting the ground at (vx, 0, vz) m/s, no spin.

    Closed form (Poisson = Newton here, W_tn = 0): I_N = (1 + e) m |vz|; the slip
    S0 = vx stops when the friction impulse reaches S0 / W_tt with
    W_tt = 1/m + r**2/I = 3.5/m; with the defaults (1.5 N s normal, 0.45 N s of
    friction < 2/3.5 = 0.571 N s) the sphere slides throughout.
    """
    return s3.Scene3D(
        name="sliding-sphere",
        bodies=(
            s3.Body3D(
                s3.Sphere(SPHERE_RADIUS),
                mass=SPHERE_MASS,
                position=(0.0, 0.0, SPHERE_RADIUS),
                velocity=(vx, 0.0, vz),
            ),
            s3.Body3D(s3.Ground()),
        ),
        e=e,
        mu=mu,
    )


def box_corner() -> s3.Scene3D:
    """A box (1 kg, 0.2 x 0.1 x 0.05 m) tilted onto one corner, slipping out of every
    symmetry plane: the general (tier 3) impact."""
    half = math.radians(20.0) / 2
    tilt = (math.cos(half), math.sin(half) * 0.6, math.sin(half) * 0.8, 0.0)
    body = s3.Body3D(
        s3.Box((0.2, 0.1, 0.05)), mass=1.0, orientation=tilt, velocity=(0.7, 0.4, -1.0), omega=(1.0, -2.0, 3.0)
    )
    lowest = min(
        (s3.rotation_matrix(tilt) @ [sx * 0.1, sy * 0.05, sz * 0.025])[2]
        for sx in (-1, 1)
        for sy in (-1, 1)
        for sz in (-1, 1)
    )
    from dataclasses import replace

    return s3.Scene3D(
        name="box-corner",
        bodies=(replace(body, position=(0.0, 0.0, -float(lowest))), s3.Body3D(s3.Ground())),
        e=0.5,
        mu=0.3,
    )


def two_spheres() -> s3.Scene3D:
    """Two free spheres (1 kg and 2 kg, r 0.1 m), spinning, one above the other;
    the contact sticks (the spatial solver's tier 1)."""
    upper = s3.Body3D(
        s3.Sphere(0.1), mass=1.0, position=(0.0, 0.0, 0.2), velocity=(0.5, 0.2, -1.0), omega=(1.0, 2.0, 0.0)
    )
    lower = s3.Body3D(
        s3.Sphere(0.1), mass=2.0, position=(0.0, 0.0, 0.0), velocity=(0.0, 0.0, 0.5), omega=(0.0, 0.0, 3.0)
    )
    return s3.Scene3D(name="two-spheres", bodies=(upper, lower), e=0.5, mu=0.3)


def tilted(shape: s3.Shape3D) -> s3.Scene3D:
    """``shape`` (1 kg) tilted 30 degrees about y, resting on the ground and moving at (0.5, 0.2, -1) m/s."""
    half = math.radians(30.0) / 2
    body = s3.Body3D(shape, mass=1.0, orientation=(math.cos(half), 0.0, math.sin(half), 0.0), velocity=(0.5, 0.2, -1.0))
    return s3.Scene3D("tilted", (s3.placed_on_ground(body), s3.Body3D(s3.Ground())), e=0.5, mu=0.3)


def angular_momentum_about_contact(scene: s3.Scene3D, states: Sequence[s3.State3D]) -> np.ndarray:
    """The free bodies' angular momentum about the scene's contact point (world frame, N m s), at the scene's poses."""
    point = np.asarray(s3.contact(scene).point)
    total = np.zeros(3)
    for body, state in zip(scene.bodies, states):
        if body.is_ground:
            continue
        rotation = s3.rotation_matrix(body.orientation)
        inertia = (rotation * np.asarray(s3.principal_inertia(body))) @ rotation.T
        total += inertia @ np.asarray(state.omega)
        total += np.cross(np.asarray(body.position) - point, body.mass * np.asarray(state.velocity))
    return total
