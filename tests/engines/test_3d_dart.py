"""DART's 3-D replays: FreeJoints, the box of Dantzig's LCP and DART's Coulomb solvers, the harness's rules."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from impactbench import scene3d as s3
from impactbench.engine3d import spatial_engine
from impactbench.engine_api import EngineError
from impactbench.probe import probe

from .scenes3d import (
    SPHERE_MASS,
    SPHERE_RADIUS,
    angular_momentum_about_contact,
    box_corner,
    sliding_sphere,
    tilted,
    two_spheres,
)

pytest.importorskip("dartpy")

CFM = 1e-5
"""DART_CFM: each LCP row's diagonal is raised by this fraction of itself, so a
single-row answer x = b / A becomes b / (A (1 + CFM)) (engines/dart_engine.py)."""
W_TT = 3.5 / SPHERE_MASS
"""Tangential inverse inertia at a solid sphere's contact point, 1/m + r**2/I, 1/kg."""
INERTIA = 0.4 * SPHERE_MASS * SPHERE_RADIUS**2
BOX_PRESETS = ("default", "accurate")
COULOMB_PRESETS = ("default-coulomb", "accurate-coulomb", "accurate-fbf")


@pytest.fixture(scope="module")
def dart3d():
    adapter = spatial_engine("dart")
    assert adapter is not None
    return adapter


def _turned(degrees: float, **kw: float) -> s3.Scene3D:
    return s3.rotated_about_normal(sliding_sphere(**kw), math.radians(degrees))


def _friction_ratio(replay) -> float:
    px, py, pn = replay.impulse
    return math.hypot(px, py) / pn


@pytest.mark.parametrize("preset", [*BOX_PRESETS, *COULOMB_PRESETS])
def test_sliding_sphere_is_the_closed_form_to_the_cfm(dart3d, preset):
    """Tier 1 (tests/engines/scenes3d.py): I_N = (1 + e) m |vz| = 1.5 N s, friction
    mu I_N = 0.45 N s, the spin mu I_N r / I; every DART solver (the slip along the
    box's axis) gives the impulses divided by 1 + CFM (each row's own CFM), to 1e-8
    (FBF stops at its tolerance 1e-5: measured 1.0e-6 on P_n)."""
    replay = dart3d.replay3d(sliding_sphere(), preset)
    px, py, pn = replay.impulse
    tol = 2e-6 if preset == "accurate-fbf" else 1e-8
    assert pn == pytest.approx(1.5 / (1 + CFM), rel=tol)
    assert -px == pytest.approx(0.3 * pn, rel=tol) and py == 0.0
    velocity, omega = replay.bodies[0].velocity, replay.bodies[0].omega
    assert velocity[0] == pytest.approx(2.0 + px / SPHERE_MASS, rel=1e-12)
    assert velocity[2] == pytest.approx(-1.0 + pn / SPHERE_MASS, rel=1e-12)
    # the lever: r, less the exact lead-in's 1e-9 m overlap (measured 5.0e-9 relative)
    assert omega[1] == pytest.approx(-px * SPHERE_RADIUS / INERTIA, rel=1e-7)


def test_the_box_gives_root_two_mu_on_its_diagonal(dart3d):
    """Dantzig's box bounds the friction rows along -x and y by mu P_n each. A sphere
    sliding at 4 m/s along the diagonal keeps slipping in both rows (each would need
    4 cos 45 / W_tt = 0.81 N s > mu P_n = 0.45 to stop), so it gets sqrt(2) mu; at
    22.5 degrees the y row (4 sin 22.5 / W_tt = 0.437 N s) stops first:
    |P_t| = hypot(0.45, 0.437)/(1 + CFM). Measured: 0.424264068712, 0.418344464."""
    for preset in BOX_PRESETS:
        assert _friction_ratio(dart3d.replay3d(_turned(0.0, vx=4.0), preset)) == pytest.approx(0.3, rel=1e-12)
        diagonal = dart3d.replay3d(_turned(45.0, vx=4.0), preset)
        assert _friction_ratio(diagonal) == pytest.approx(math.sqrt(2.0) * 0.3, rel=1e-9)
        between = dart3d.replay3d(_turned(22.5, vx=4.0), preset)
        expected = math.hypot(0.45, 4.0 * math.sin(math.radians(22.5)) / W_TT) / 1.5
        assert _friction_ratio(between) == pytest.approx(expected, rel=2e-5)


@pytest.mark.parametrize("preset", COULOMB_PRESETS)
@pytest.mark.parametrize("degrees", [22.5, 45.0])
def test_coulomb_solvers_give_mu_in_every_direction(dart3d, preset, degrees):
    """NSGS with the Coulomb law and FBF solve the exact cone: mu at any slip direction
    (to FBF's tolerance: measured 0.299999992688)."""
    replay = dart3d.replay3d(_turned(degrees, vx=4.0), preset)
    assert _friction_ratio(replay) == pytest.approx(0.3, rel=1e-7)


@pytest.mark.parametrize("vx", [2.0, 4.0])
def test_the_associated_law_pushes_the_sliding_sphere_off(dart3d, vx):
    """The associated law makes the velocity normal to the cone: the sphere leaves with
    v_n' = e |v_n| + mu |v_t'| instead of e |v_n|. With v_t' = vx - W_tt mu P_n and
    v_n' = -1 + P_n/m: P_n (1/m + mu**2 W_tt) = (1 + e) |v_n| + mu vx, i.e. 1.5970 N s
    at 2 m/s and 2.0532 N s at 4 m/s (the Coulomb law's 1.5 at both), to the CFM."""
    replay = dart3d.replay3d(sliding_sphere(vx=vx), "accurate-associated")
    expected = (1.5 + 0.3 * vx) / (1.0 / SPHERE_MASS + 0.3**2 * W_TT)
    assert replay.impulse[2] == pytest.approx(expected, rel=3e-5)
    assert _friction_ratio(replay) == pytest.approx(0.3, rel=1e-9)


def test_the_associated_law_is_mujocos_elliptic_cone(dart3d):
    """MuJoCo's convex model with the elliptic cone (its ``accurate`` preset) solves the
    same associated law: the sliding sphere and the box corner get the same impulse to
    2e-5 of its size (DART's CFM 1e-5; measured 1.0e-5)."""
    pytest.importorskip("mujoco")
    mujoco3d = spatial_engine("mujoco")
    assert mujoco3d is not None
    for scene in (sliding_sphere(), box_corner()):
        dart = np.asarray(dart3d.replay3d(scene, "accurate-associated").impulse)
        mujoco = np.asarray(mujoco3d.replay3d(scene, "accurate").impulse)
        assert np.abs(dart - mujoco).max() < 2e-5 * np.linalg.norm(mujoco)


def test_probe_spread_of_the_box_is_the_stopped_slip(dart3d):
    """The probe (0, 15, 30, 45 degrees) on the sliding sphere at 2 m/s: with the box the
    sphere leaves rolling at 45 degrees (friction 2/W_tt = 0.5714 N s instead of 0.45),
    so the spread is the spin error as a speed, (2/W_tt - 0.45) r / sqrt(I m) / C0 =
    0.19198 (C0 = 1 m/s), to the CFM; the Coulomb solvers spread by rounding only."""
    labels = [f"dart:{p}" for p in (*BOX_PRESETS, *COULOMB_PRESETS)]
    result = probe(sliding_sphere(), labels)
    expected = (2.0 / W_TT - 0.45) * SPHERE_RADIUS / math.sqrt(INERTIA * SPHERE_MASS)
    for preset in BOX_PRESETS:
        assert result.engines[f"dart:{preset}"].spread == pytest.approx(expected, rel=1e-4)
    for preset in COULOMB_PRESETS:
        assert result.engines[f"dart:{preset}"].spread < 1e-7


@pytest.mark.parametrize("preset", [*BOX_PRESETS, *COULOMB_PRESETS, "accurate-associated"])
def test_momentum_and_energy(dart3d, preset):
    """Two free spheres: linear momentum conserved to 1e-13 N s (measured 3.6e-14);
    the sliding sphere's angular momentum about the contact point conserved to 1e-9
    (measured 2.3e-10: the exact lead-in starts 1e-9 m deep, a lever of 1e-9 m for
    1.57 N s); no energy gain on the box corner (0.854 J before)."""
    spheres = two_spheres()
    replay = dart3d.replay3d(spheres, preset)
    change = sum(b.mass * np.subtract(s.velocity, b.velocity) for b, s in zip(spheres.bodies, replay.bodies))
    assert np.abs(change).max() < 1e-13
    sphere = sliding_sphere()
    before = angular_momentum_about_contact(sphere, [s3.State3D(b.velocity, b.omega) for b in sphere.bodies])
    after = angular_momentum_about_contact(sphere, dart3d.replay3d(sphere, preset).bodies)
    assert np.abs(after - before).max() < 1e-9
    corner = box_corner()
    assert s3.kinetic_energy(corner, dart3d.replay3d(corner, preset).bodies) < s3.kinetic_energy(corner)


def test_dantzig_answers_in_3d(dart3d):
    """In the planar replays Dantzig fails on every contact and PGS answers; in 3-D there
    is no singular row: the box corner's answer does not depend on the fallback PGS's
    sweeps (1 or 200), bit for bit."""
    base = dart3d.presets()["default"]
    answers = {dart3d.replay3d(box_corner(), replace(base, iterations=n)).impulse for n in (1, 200)}
    assert len(answers) == 1


@pytest.mark.parametrize("shape", [s3.Capsule(0.4, 0.05), s3.Cylinder(0.4, 0.05)])
def test_capsule_and_cylinder_along_local_x(dart3d, shape):
    """A capsule or cylinder tilted 30 degrees about y lands on its lower end (cap or rim
    point): the contact carries an upward impulse and the overlap stays below 1e-3 of
    the radius at the accurate preset with ODE's detector (FCL's cylinder is a mesh:
    measured 1e-4 m deep when first seen)."""
    accurate = dart3d.presets()["accurate"]
    settings = replace(accurate, params={**accurate.params, "collision_detector": "ode"})
    replay = dart3d.replay3d(tilted(shape), settings)
    assert replay.max_penetration < 1e-3 * shape.radius
    assert replay.impulse[2] > 0.0


@pytest.mark.parametrize("detector", ["dart", "bullet"])
def test_a_cylinder_the_detector_cannot_collide_is_unsupported(dart3d, detector):
    base = dart3d.presets()["accurate"]
    settings = replace(base, params={**base.params, "collision_detector": detector})
    with pytest.raises(EngineError, match=r"bodies\[0\]\.shape") as refused:
        dart3d.replay3d(tilted(s3.Cylinder(0.4, 0.05)), settings)
    assert refused.value.category == "unsupported"


def test_below_the_bounce_threshold_is_noted(dart3d):
    """DART's bounce threshold 0.1 m/s (engines/dart_engine.py): e C0 = 0.05 m/s does not bounce."""
    replay = dart3d.replay3d(sliding_sphere(vz=-0.1), "default")
    assert any("below DART's bounce threshold" in note for note in replay.notes)
    assert replay.bodies[0].velocity[2] < 1.01e-3  # only the overlap correction's velocity


def test_presets_are_the_planar_adapters_plus_the_friction_solvers(dart3d):
    from impactbench.engines import get_engine

    planar = get_engine("dart").presets()
    presets = dart3d.presets()
    assert {k: presets[k] for k in planar} == dict(planar)
    assert "lcp_solver" not in presets["default"].params
    assert presets["accurate-coulomb"].params["lcp_solver"] == "nsgs-coulomb"
    with pytest.raises(ValueError, match="lcp_solver"):
        dart3d.replay3d(sliding_sphere(), replace(planar["default"], params={"lcp_solver": "lemke"}))
