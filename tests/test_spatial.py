"""The 3-D impact solver: tiers 1 and 2 against the planar solver, tier 3 against them and
against 30-digit references, and the invariants of every impact."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import impactbench as ib
from impactbench import scene3d as s3
from impactbench import spatial as sp
from impactbench.scene import Box as PlanarBox
from impactbench.scene import Disk, Ground, Rod, Scene, SceneBody
from impactbench.scene3d import Body3D, Box, Capsule, Cylinder, Scene3D, Sphere

from .spatial_examples import CONTRACT_EXAMPLE

REFERENCE = json.loads((Path(__file__).parent / "data" / "spatial_reference.json").read_text())
GROUND = Body3D(s3.Ground())


def about_y(angle: float) -> tuple[float, float, float, float]:
    return (math.cos(angle / 2), 0.0, math.sin(angle / 2), 0.0)


def on_ground(shape: Any, orientation, velocity, omega, *, e=0.5, mu=0.3, mu_static=None, inertia=None) -> Scene3D:
    """The shape lifted so that its lowest point touches the ground z = 0, cg over the origin."""
    body = s3.placed_on_ground(
        Body3D(shape, 1.3, orientation=orientation, velocity=velocity, omega=omega, inertia=inertia)
    )
    return Scene3D("test", (body, GROUND), e=e, mu=mu, mu_static=mu_static)


def assert_close(actual, expected, tol: float, scale: float) -> None:
    np.testing.assert_allclose(
        np.asarray(actual, dtype=float), np.asarray(expected, dtype=float), rtol=0, atol=tol * scale
    )


# ---------------------------------------------------------------------------
# Tier 1: the sphere, whose slip cannot turn
# ---------------------------------------------------------------------------


def sphere_to_planar(scene: Scene3D) -> tuple[Scene3D, Scene]:
    """Turn the scene about the normal so that slip is along +x; the planar scene in the x-z
    plane (planar y = world z, planar counter-clockwise = world -y)."""
    where = s3.contact(scene)
    slip = s3.contact_velocity(scene, where)
    turned = s3.rotated_about_normal(scene, -math.atan2(slip[1], slip[0]))
    body = turned.bodies[0]
    planar = SceneBody(
        Disk(body.shape.radius, solid="sphere"),
        mass=body.mass,
        position=(body.position[0], body.position[2]),
        velocity=(body.velocity[0], body.velocity[2]),
        omega=-body.omega[1],
    )
    return turned, Scene("planar", (planar, SceneBody(Ground())), e=scene.e, mu=scene.mu, mu_static=scene.mu_static)


@pytest.mark.parametrize("law", sp.LAWS_3D)
@pytest.mark.parametrize("seed", range(4))
def test_tier1_sphere_with_any_spin_is_routh_along_the_slip(seed, law):
    rng = np.random.default_rng(seed)
    scene = on_ground(
        Sphere(0.1),
        (1.0, 0.0, 0.0, 0.0),
        (*rng.normal(size=2), -2.0),
        tuple(rng.normal(scale=20, size=3)),
        mu=float(rng.uniform(0.05, 0.6)),
    )
    turned, planar = sphere_to_planar(scene)
    out = sp.solve_scene(turned, law=law)
    truth = ib.analytic(planar, law=law)
    assert out.solution.tier == 1 and out.regime == truth.outcome.regime
    after = out.bodies[0]
    expected = truth.bodies[0]
    assert_close(
        [after.velocity[0], after.velocity[2], -after.omega[1]], [expected.u, expected.v, expected.omega], 1e-12, 20.0
    )
    # Nothing out of the plane moves: v_y, and spin about x and z.
    body = turned.bodies[0]
    assert_close(
        [after.velocity[1], after.omega[0], after.omega[2]],
        [body.velocity[1], body.omega[0], body.omega[2]],
        1e-12,
        20.0,
    )
    # And the unturned scene's answer is the turned one's, turned back.
    direct = sp.solve_scene(scene, law=law)
    assert math.hypot(*direct.solution.impulse[:2]) == pytest.approx(
        math.hypot(*out.solution.impulse[:2]), rel=1e-12, abs=1e-15
    )


def test_tier1_two_spheres_with_spin():
    """Two uniform spheres, centres on a vertical line: W = (1/m1 + 1/m2) + (r1**2/J1 + r2**2/J2)(I - nn),
    the planar pair of solid disks along the slip."""
    upper = Body3D(Sphere(0.1), mass=1.0, position=(0.0, 0.0, 0.3), velocity=(0.4, 0.0, -1.0), omega=(0.0, 5.0, 2.0))
    lower = Body3D(Sphere(0.2), mass=3.0, position=(0.0, 0.0, 0.0), velocity=(-0.2, 0.0, 0.5), omega=(0.0, -1.0, 7.0))
    scene = Scene3D("pair", (upper, lower), e=0.7, mu=0.2)
    out = sp.solve_scene(scene)
    assert out.solution.tier == 1
    planar = Scene(
        "pair",
        (
            SceneBody(Disk(0.1, "sphere"), 1.0, (0.0, 0.3), 0.0, (0.4, -1.0), -5.0),
            SceneBody(Disk(0.2, "sphere"), 3.0, (0.0, 0.0), 0.0, (-0.2, 0.5), 1.0),
        ),
        e=0.7,
        mu=0.2,
    )
    truth = ib.analytic(planar)
    assert out.regime == truth.outcome.regime
    for state, expected in zip(out.bodies, truth.bodies):
        assert_close(
            [state.velocity[0], state.velocity[2], -state.omega[1]],
            [expected.u, expected.v, expected.omega],
            1e-12,
            5.0,
        )


# ---------------------------------------------------------------------------
# Tier 2: a symmetry plane through the normal and the slip
# ---------------------------------------------------------------------------


def planar_rigid(shape3d: Any, body: Body3D) -> SceneBody:
    """The planar counterpart in the x-z plane (planar angle = -rotation about world y)."""
    angle = -2.0 * math.atan2(body.orientation[2], body.orientation[0])
    k = math.sqrt(s3.principal_inertia(body)[1] / body.mass)
    return SceneBody(
        shape3d,
        body.mass,
        (body.position[0], body.position[2]),
        angle,
        (body.velocity[0], body.velocity[2]),
        -body.omega[1],
        k,
    )


@pytest.mark.parametrize("law", sp.LAWS_3D)
@pytest.mark.parametrize(
    ("tilt", "velocity", "omega", "mu"),
    [
        (0.5, (0.3, 0.0, -1.0), (0.0, 2.0, 0.0), 0.3),  # sliding
        (0.5, (-0.1, 0.0, -1.0), (0.0, 0.0, 0.0), 0.3),  # reversal
        (1.2, (0.2, 0.0, -1.0), (0.0, -1.0, 0.0), 0.8),  # sticking
    ],
)
def test_tier2_capsule_tilted_in_a_vertical_plane(tilt, velocity, omega, mu, law):
    L, r = 0.6, 0.03
    scene = on_ground(Capsule(L, r), about_y(tilt), velocity, omega, mu=mu)
    out = sp.solve_scene(scene, law=law)
    assert out.solution.tier == 2
    body = scene.bodies[0]
    planar = Scene("rod", (planar_rigid(Rod(L, 2 * r), body), SceneBody(Ground())), e=scene.e, mu=mu)
    truth = ib.analytic(planar, law=law)
    assert out.regime == truth.outcome.regime
    after, expected = out.bodies[0], truth.bodies[0]
    assert_close(
        [after.velocity[0], after.velocity[2], -after.omega[1]], [expected.u, expected.v, expected.omega], 1e-12, 10.0
    )
    assert_close(out.impulse, [-truth.outcome.I_F, 0.0, truth.outcome.I_N], 1e-12, 1.0)


def test_tier2_cylinder_tilted_in_a_vertical_plane():
    """The section of a cylinder tilted about y by the x-z plane is a rectangle L x 2R."""
    scene = on_ground(Cylinder(0.3, 0.05), about_y(-0.7), (0.5, 0.0, -2.0), (0.0, 3.0, 0.0), mu=0.4)
    out = sp.solve_scene(scene, law="stronge")
    assert out.solution.tier == 2
    planar = Scene("box", (planar_rigid(PlanarBox(0.3, 0.1), scene.bodies[0]), SceneBody(Ground())), e=0.5, mu=0.4)
    truth = ib.analytic(planar, law="stronge")
    after, expected = out.bodies[0], truth.bodies[0]
    assert out.regime == truth.outcome.regime
    assert_close(
        [after.velocity[0], after.velocity[2], -after.omega[1]], [expected.u, expected.v, expected.omega], 1e-12, 10.0
    )


def cube_on_a_corner_in_the_xz_plane(tilt: float, velocity, omega, mu: float) -> Scene3D:
    """A cube turned 45 deg about z (a diagonal mirror plane becomes x-z), then tilted about y:
    its lowest corner lies in that plane, and the plane is a symmetry plane of the cube."""
    q = s3.quaternion_product(about_y(tilt), (math.cos(math.pi / 8), 0.0, 0.0, math.sin(math.pi / 8)))
    return on_ground(Box((0.1, 0.1, 0.1)), q, velocity, omega, mu=mu)


@pytest.mark.parametrize("mu", [0.1, 0.5, 1.0])
def test_tier2_cube_corner_hit_in_its_diagonal_plane(mu):
    scene = cube_on_a_corner_in_the_xz_plane(0.3, (0.4, 0.0, -1.5), (0.0, -2.0, 0.0), mu)
    out = sp.solve_scene(scene)
    assert out.solution.tier == 2
    where = out.contact
    body = scene.bodies[0]
    # The planar problem written down directly: cg from the corner (x, y) = -(arm_x, arm_z).
    k = math.sqrt(s3.principal_inertia(body)[1] / body.mass)
    planar = ib.Body(mass=body.mass, k=k, x=-where.arm1[0], y=-where.arm1[2], u=0.4, v=-1.5, omega=2.0)
    truth = ib.solve(planar, ib.Body.fixed(), e=0.5, mu=mu)
    assert out.regime == truth.regime
    after = out.bodies[0]
    assert_close(
        [after.velocity[0], after.velocity[2], -after.omega[1]],
        [truth.body1.u, truth.body1.v, truth.body1.omega],
        1e-12,
        10.0,
    )
    assert_close([after.velocity[1], after.omega[0], after.omega[2]], [0.0, 0.0, 0.0], 1e-12, 10.0)


# ---------------------------------------------------------------------------
# Tier 3: the integrator against tiers 1-2 and against 30-digit references
# ---------------------------------------------------------------------------

TIER3_AGAINST_CLOSED_FORM = 1e-13
"""Largest |P_tier3 - P_tier1,2| / |P| allowed; measured maximum over these 12 cases 6.7e-16."""


@pytest.mark.parametrize("law", sp.LAWS_3D)
@pytest.mark.parametrize(
    "scene",
    [
        on_ground(Sphere(0.1), (1.0, 0.0, 0.0, 0.0), (1.0, 0.5, -2.0), (3.0, -1.0, 5.0)),
        on_ground(Capsule(0.6, 0.03), about_y(0.5), (-0.1, 0.0, -1.0), (0.0, 0.0, 0.0)),
        on_ground(Capsule(0.6, 0.03), about_y(1.2), (0.2, 0.0, -1.0), (0.0, -1.0, 0.0), mu=0.8),
        cube_on_a_corner_in_the_xz_plane(0.3, (0.4, 0.0, -1.5), (0.0, -2.0, 0.0), 0.5),
    ],
    ids=["sphere-sticking", "capsule-reversal", "capsule-sticking", "cube-corner"],
)
def test_tier3_agrees_with_the_closed_forms(scene, law):
    exact = sp.solve_scene(scene, law=law)
    integrated = sp.solve_scene(scene, law=law, tier=3)
    assert exact.solution.tier < 3 and integrated.solution.tier == 3
    assert integrated.regime == exact.regime
    scale = float(np.linalg.norm(exact.solution.impulse))
    assert_close(integrated.solution.impulse, exact.solution.impulse, TIER3_AGAINST_CLOSED_FORM, scale)


TIER3_AGAINST_REFERENCE = 1e-13
"""Largest |P - P_ref| / |P_ref| allowed against the 30-digit values; measured maximum 2.1e-15
(p_stick: 9.6e-15) over the seven cases with DOP853 at rtol 1e-13."""


@pytest.mark.parametrize("case", REFERENCE["cases"], ids=[c["name"] for c in REFERENCE["cases"]])
def test_tier3_against_30_digit_references(case):
    W = np.array([[float(x) for x in row] for row in case["W"]])
    v0 = np.array([float(x) for x in case["v0"]])
    out = sp.solve_contact(W, v0, e=case["e"], mu=case["mu"], mu_static=case["mu_static"], law=case["law"])
    ref = case["reference"]
    expected = np.array([float(x) for x in ref["impulse"]])
    assert out.tier == 3 and out.regime == ref["regime"]
    scale = float(np.linalg.norm(expected))
    assert_close(out.impulse, expected, TIER3_AGAINST_REFERENCE, scale)
    assert out.p_compression == pytest.approx(float(ref["p_compression"]), rel=TIER3_AGAINST_REFERENCE)
    if ref["p_stick"] is not None:
        assert out.p_stick == pytest.approx(float(ref["p_stick"]), rel=TIER3_AGAINST_REFERENCE)
    assert out.energy_loss == pytest.approx(float(ref["energy_loss"]), rel=1e-12)


# ---------------------------------------------------------------------------
# Invariants over random box corners
# ---------------------------------------------------------------------------


def random_corner(seed: int) -> tuple[Scene3D, str]:
    rng = np.random.default_rng(seed)
    q = rng.normal(size=4)
    q /= np.linalg.norm(q)
    slow = seed % 3 == 1  # little slip and friction: slip stops and, past the threshold, reverses
    mu = float(rng.uniform(0.05, 0.3 if slow else 1.2))
    scene = on_ground(
        Box(tuple(rng.uniform(0.05, 0.3, size=3))),
        tuple(map(float, q)),
        (*rng.normal(scale=0.05 if slow else 0.7, size=2), -1.0),
        tuple(rng.normal(scale=0.1 if slow else 3.0, size=3)),
        e=float(rng.uniform(0.0, 1.0)),
        mu=mu,
        mu_static=mu * float(rng.uniform(1.0, 1.5)),
    )
    law = sp.LAWS_3D[(seed // 3) % 3]
    return scene, law


def reversing_capsule(tilt: float) -> Scene3D:
    """A capsule tilted in the x-z plane, slipping in it against the pull of the normal
    impulse: slip stops and resumes. (Slip across the plane stops too where the in-plane
    ray attracts, mu (lam_y - lam_x) > |W_tn|: spatial.slip_rays, tested below.)"""
    return on_ground(Capsule(0.6, 0.03), about_y(tilt), (-0.1, 0.0, -1.0), (0.0, 0.0, 0.0), e=0.6)


CORNERS = [random_corner(seed) for seed in range(24)] + [
    (reversing_capsule(tilt), law) for tilt, law in zip((0.3, 0.5, 0.9), sp.LAWS_3D)
]


def angular_momentum_about(body: Body3D, state: s3.State3D, point) -> np.ndarray:
    rotation = s3.rotation_matrix(body.orientation)
    J = rotation @ np.diag(s3.principal_inertia(body)) @ rotation.T
    arm = np.asarray(body.position) - np.asarray(point)
    return body.mass * np.cross(arm, state.velocity) + J @ np.asarray(state.omega)


@pytest.mark.parametrize("index", range(len(CORNERS)))
def test_invariants_of_a_corner_impact(index):
    scene, law = CORNERS[index]
    try:
        out = sp.solve_scene(scene, law=law, tier=3)
    except ValueError as error:  # some random corners move away from the ground
        assert "not approaching" in str(error)
        return
    body, where = scene.bodies[0], out.contact
    before = s3.State3D(body.velocity, body.omega)
    speed = float(np.linalg.norm(s3.contact_velocity(scene, where)))
    # Angular momentum about the contact point is conserved (the impulse acts there).
    L0 = angular_momentum_about(body, before, where.point)
    L1 = angular_momentum_about(body, out.bodies[0], where.point)
    assert_close(L1, L0, 1e-14, float(np.abs(L0).max() + body.mass * speed * 0.3))
    # The impulse lies in the friction cone, and so does every step of its path.
    P = out.solution.impulse
    mu_s = scene.mu if scene.mu_static is None else scene.mu_static
    assert math.hypot(P[0], P[1]) <= mu_s * P[2] * (1 + 1e-12)
    path = out.solution.path
    steps = np.diff(path[:, :3], axis=0)
    assert np.all(np.hypot(steps[:, 1], steps[:, 2]) <= mu_s * steps[:, 0] * (1 + 1e-9) + 1e-15)
    assert np.all(steps[:, 0] >= 0.0)
    # Energy: the W form of the loss is the bodies' kinetic energy lost; no gain under Poisson and Stronge.
    ke0 = s3.kinetic_energy(scene)
    ke1 = s3.kinetic_energy(scene, out.bodies)
    assert out.energy_loss == pytest.approx(ke0 - ke1, abs=1e-12 * ke0)
    if law in ("poisson", "stronge"):
        assert out.energy_loss >= -1e-12 * ke0
    # The contact separates (or, for e = 0, stops closing) at the end.
    vn_end = out.solution.velocity_end[2]
    assert vn_end >= -1e-12 * speed
    if law == "newton":
        assert vn_end == pytest.approx(-scene.e * s3.contact_velocity(scene, where) @ where.normal, abs=1e-12 * speed)


def test_the_invariant_cases_cover_every_regime():
    """The invariant test covers every regime (else it would test less than it says)."""
    regimes = set()
    for scene, law in CORNERS:
        try:
            regimes.add(sp.solve_scene(scene, law=law).regime)
        except ValueError:
            continue
    assert regimes == {"sliding", "sticking", "reversal"}


# ---------------------------------------------------------------------------
# Continuity across the stick and resume boundaries
# ---------------------------------------------------------------------------


def corner_contact(mu: float) -> tuple[np.ndarray, np.ndarray]:
    scene = on_ground(
        Box((0.2, 0.15, 0.1)),
        tuple(np.array([0.9, 0.3, 0.2, 0.1]) / np.linalg.norm([0.9, 0.3, 0.2, 0.1])),
        (0.5, 0.3, -1.0),
        (0.2, -0.4, 0.3),
        mu=mu,
    )
    out = sp.solve_scene(scene)
    return out.W, out.basis @ s3.contact_velocity(scene, out.contact)


def test_continuity_across_the_stick_boundary():
    """Where slip stops exactly at the end of the impact, the answer joins both sides (O(dmu))."""
    W, v0 = corner_contact(0.3)
    solve = lambda mu: sp.solve_contact(W, v0, e=0.5, mu=mu)  # noqa: E731
    lo, hi = 0.3, 1.0
    assert solve(lo).regime == "sliding" and solve(hi).regime == "sticking"
    for _ in range(40):  # bisect for the boundary
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if solve(mid).regime == "sliding" else (lo, mid)
    below, above = solve(lo), solve(hi)
    assert np.linalg.norm(below.impulse - above.impulse) <= 1e-9 * np.linalg.norm(above.impulse)
    step = 1e-4
    assert np.linalg.norm(solve(lo - step).impulse - solve(hi + step).impulse) <= 10 * step * np.linalg.norm(
        above.impulse
    )


def test_continuity_across_the_resume_boundary():
    """With mu_static = mu, at mu = |W_tt^-1 W_tn| the invariant ray's rate -mu s equals the stick
    rate -W_tt^-1 W_tn. A contact without initial slip slides along the ray just below that mu
    and sticks just above it, with the same impulse in between (to O(dmu))."""
    W = np.array([[3.0, 0.4, 1.2], [0.4, 2.5, -0.6], [1.2, -0.6, 2.0]])
    v0 = np.array([0.0, 0.0, -1.0])
    threshold = float(np.linalg.norm(np.linalg.solve(W[:2, :2], W[:2, 2])))
    for step in (1e-3, 1e-6, 1e-9):
        below = sp.solve_contact(W, v0, e=0.5, mu=threshold * (1 - step))
        above = sp.solve_contact(W, v0, e=0.5, mu=threshold * (1 + step))
        assert below.regime == "sliding" and above.regime == "sticking"
        assert np.linalg.norm(below.impulse - above.impulse) <= 2 * step * np.linalg.norm(above.impulse)


def test_slip_creeping_near_the_threshold_is_followed_in_p():
    """Slip opposite to W_tn slows to a creep where dv_t/dp ~ 0 near mu = |W_tt^-1 W_tn|: the
    integration keeps to p there, and both sides of the threshold agree."""
    W = np.array([[3.0, 0.4, 1.2], [0.4, 2.5, -0.6], [1.2, -0.6, 2.0]])
    toward = W[:2, 2] / np.linalg.norm(W[:2, 2])
    v0 = np.array([*(-0.5 * toward), -1.0])
    threshold = float(np.linalg.norm(np.linalg.solve(W[:2, :2], W[:2, 2])))
    below = sp.solve_contact(W, v0, e=0.5, mu=threshold * (1 - 1e-9))
    above = sp.solve_contact(W, v0, e=0.5, mu=threshold * (1 + 1e-9))
    assert np.linalg.norm(below.impulse - above.impulse) <= 1e-8 * np.linalg.norm(above.impulse)


def test_invariant_ray_is_a_ray():
    W = np.array([[3.0, 0.4, 1.2], [0.4, 2.5, -0.6], [1.2, -0.6, 2.0]])
    mu = 0.2
    s = sp.invariant_ray(W, mu)
    g = W[:2, 2] - mu * W[:2, :2] @ s
    assert abs(s[0] * g[1] - s[1] * g[0]) <= 1e-15 * np.linalg.norm(g) and s @ g > 0


def test_slip_starting_at_zero():
    W = np.array([[3.0, 0.4, 1.2], [0.4, 2.5, -0.6], [1.2, -0.6, 2.0]])
    held = sp.solve_contact(W, [0.0, 0.0, -1.0], e=0.5, mu=1.0)
    assert held.regime == "sticking" and held.p_stick == 0.0
    assert_close(held.velocity_end[:2], [0.0, 0.0], 1e-15, 1.0)
    slides = sp.solve_contact(W, [0.0, 0.0, -1.0], e=0.5, mu=0.1)
    assert slides.regime == "sliding"  # from the first instant, along the invariant ray
    ray = sp.invariant_ray(W, 0.1)
    end = slides.velocity_end[:2]
    assert abs(end[0] * ray[1] - end[1] * ray[0]) <= 1e-14 and end @ ray > 0


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"e": 1.5}, r"e must be in \[0, 1\]"),
        ({"mu": -0.1}, "mu must be"),
        ({"mu_static": 0.1}, "mu_static must be >= mu"),
        ({"law": "newton-lcp"}, "law must be one of"),
        ({"v0": [0.0, 0.0, 1.0]}, "not approaching"),
        ({"W": np.diag([1.0, -1.0, 1.0])}, "positive definite"),
        ({"tier": 1}, "tier must be one of 3..3"),
    ],
)
def test_bad_input_is_named(kwargs, message):
    args: dict[str, Any] = {
        "W": np.array([[3.0, 0.4, 1.2], [0.4, 2.5, -0.6], [1.2, -0.6, 2.0]]),
        "v0": [0.1, 0.0, -1.0],
        "e": 0.5,
        "mu": 0.3,
    } | kwargs
    with pytest.raises(ValueError, match=message):
        sp.solve_contact(args.pop("W"), args.pop("v0"), **args)


def test_to_dict_has_the_contract_fields():
    scene = s3.scene_from_dict(CONTRACT_EXAMPLE)
    data = sp.solve_scene(scene).to_dict()
    assert set(data["truth"]) >= {"regime", "impulse", "contact", "law", "energy_loss"}
    assert len(data["bodies"]) == 2 and data["bodies"][1] == {"velocity": [0.0, 0.0, 0.0], "omega": [0.0, 0.0, 0.0]}
    # Sphere on the ground, sticking: the 2/7 rule, P_t = -(2/7) m v_t0 with v_t0 = (1.1, 0.8) m/s.
    assert_close(data["truth"]["impulse"], [-2 / 7 * 1.1, -2 / 7 * 0.8, 3.0], 1e-15, 3.0)


@pytest.mark.parametrize("seed", [0, 4, 8])
def test_the_answer_turns_with_the_scene(seed):
    """Turning a scene about the contact normal turns the exact impulse and changes nothing else
    (the rotation probe's premise); tier 3 integrates the turned W, so this checks it too."""
    scene, law = random_corner(seed)
    angle = 0.9
    out, turned = sp.solve_scene(scene, law=law), sp.solve_scene(s3.rotated_about_normal(scene, angle), law=law)
    assert out.solution.tier == turned.solution.tier == 3 and out.regime == turned.regime
    c, s = math.cos(angle), math.sin(angle)
    Rz = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    assert_close(turned.impulse, Rz @ np.array(out.impulse), 1e-13, float(np.linalg.norm(out.impulse)))
    assert turned.energy_loss == pytest.approx(out.energy_loss, rel=1e-12)


def test_a_free_pair_keeps_its_momentum():
    """A sphere falling on a tilted free capsule, off any symmetry plane: linear momentum of the
    pair and the angular momentum of each body about the contact point are kept to rounding."""
    tilt = 0.4
    capsule = Body3D(
        Capsule(0.5, 0.04),
        mass=2.0,
        position=(0.0, 0.0, 0.0),
        orientation=about_y(tilt),
        velocity=(0.1, -0.2, 0.3),
        omega=(0.5, 1.0, -0.3),
    )
    # The sphere's centre 0.09 m above a point of the capsule's axis, along the axis's normal in x-z.
    axis_point = np.array([0.1 * math.cos(tilt), 0.0, -0.1 * math.sin(tilt)])
    up = np.array([math.sin(tilt), 0.0, math.cos(tilt)])
    sphere = Body3D(
        Sphere(0.05),
        mass=0.7,
        position=tuple(axis_point + 0.09 * up),
        velocity=(0.4, 0.6, -2.0),
        omega=(2.0, -3.0, 1.0),
    )
    scene = Scene3D("pair", (sphere, capsule), e=0.6, mu=0.4)
    out = sp.solve_scene(scene, law="stronge")
    assert out.solution.tier == 3
    point = out.contact.point
    momentum0 = sum(b.mass * np.asarray(b.velocity) for b in scene.bodies)
    momentum1 = sum(b.mass * np.asarray(s.velocity) for b, s in zip(scene.bodies, out.bodies))
    assert_close(momentum1, momentum0, 1e-14, 2.0)
    for body, state in zip(scene.bodies, out.bodies):
        before = angular_momentum_about(body, s3.State3D(body.velocity, body.omega), point)
        assert_close(angular_momentum_about(body, state, point), before, 1e-14, 1.0)
    assert out.solution.velocity_end[2] > 0.0 and out.energy_loss > 0.0


# ---------------------------------------------------------------------------
# Reversal with out-of-plane slip (the argument is spatial.slip_rays' docstring)
# ---------------------------------------------------------------------------

OUT_OF_PLANE = [c for c in REFERENCE["cases"] if c["name"].endswith("-out-of-plane")]


def reference_contact(name: str) -> tuple[np.ndarray, np.ndarray, dict[str, Any]]:
    """W and v0 of a stored reference case (benchmarks/precompute_spatial.py), and the case."""
    case = next(c for c in REFERENCE["cases"] if c["name"] == name)
    W = np.array([[float(x) for x in row] for row in case["W"]])
    return W, np.array([float(x) for x in case["v0"]]), case


def angle_between(a, b) -> float:
    return abs(math.atan2(a[0] * b[1] - a[1] * b[0], a[0] * b[0] + a[1] * b[1]))


@pytest.mark.parametrize("name", [c["name"] for c in OUT_OF_PLANE])
def test_out_of_plane_slip_stops_on_an_attracting_ray_and_resumes_on_the_invariant_ray(name):
    """Slip that starts out of every plane W maps into itself (tier 3) turns by more than
    0.5 rad onto an attracting converging ray, stops there (p_stick against 30 digits in
    the reference test above) and, unable to stick (|W_tt^-1 W_tn| > mu_static), slides
    on along the invariant ray. The direction settles as |v_t|**(-h'/a) (slip_rays), slowly
    on the corner's ray: 5e-4 rad off at |v_t| = 1e-28 m/s, measured."""
    W, v0, case = reference_contact(name)
    assert sp.classify(W, v0)[0] == 3
    out = sp.solve_contact(W, v0, e=case["e"], mu=case["mu"], mu_static=case["mu_static"], law=case["law"])
    assert out.regime == "reversal" and 0.0 < out.p_stick < out.p_compression
    assert np.linalg.norm(np.linalg.solve(W[:2, :2], W[:2, 2])) > case["mu_static"]
    attracting = [r.direction for r in sp.slip_rays(W, case["mu"]) if not r.diverging and r.attracting]
    assert len(attracting) == 1
    slip = out.path[:, 3:5]
    speed = np.hypot(slip[:, 0], slip[:, 1])
    last = int(np.flatnonzero(speed == 0.0)[0]) - 1  # the last row still sliding before the stop
    assert speed[last] < 1e-25 * np.linalg.norm(v0)
    assert angle_between(slip[0], attracting[0]) > 0.5
    assert angle_between(slip[last], attracting[0]) < 1e-3
    assert angle_between(slip[-1], sp.invariant_ray(W, case["mu"])) < 1e-12


def test_the_capsule_meets_the_docstring_criterion():
    """slip_rays' closed form for a capsule tilted in the x-z plane: the ray -x attracts
    iff mu (lam_y - lam_x) > w, and the contact cannot stick iff mu_static < w / lam_x;
    the stored capsule case (15 deg, mu = mu_static = 0.3) lies inside both."""
    W, _, case = reference_contact("capsule-reversal-out-of-plane")
    lam_x, lam_y, w, mu = W[0, 0], W[1, 1], W[0, 2], case["mu"]
    assert W[0, 1] == 0.0 and W[1, 2] == 0.0 and w > 0.0  # the x-z plane is a symmetry plane
    assert w / (lam_y - lam_x) < mu <= case["mu_static"] < w / lam_x
    for trial_mu in (0.5 * w / (lam_y - lam_x), mu, 0.99 * w / lam_x):
        ray = next(r for r in sp.slip_rays(W, trial_mu) if r.direction[0] < -0.999)
        assert not ray.diverging and ray.attracting == (trial_mu * (lam_y - lam_x) > w)


ISOTROPIC = np.array([[2.0, 0.0, 0.9], [0.0, 2.0, -0.5], [0.9, -0.5, 2.5]])
"""W_tt = 2 I, W_tn = (0.9, -0.5): |W_tt^-1 W_tn| = 0.51 > mu = 0.3, so slip cannot stick."""


def test_isotropic_tangent_mobility_stops_only_in_the_plane_of_w_tn():
    """With W_tt isotropic the one converging ray, -W_tn/|W_tn|, repels (slip_rays): slip
    exactly along it stops and reverses (tier 2); turned off it by delta it never stops.
    Near the ray delta ~ |v_t|**(-h'/a), h' = |W_tn| and a = -(|W_tn| + mu lam), so the
    closest approach scales as delta**((|W_tn| + mu lam) / |W_tn|) = delta**1.5828: a
    tenfold smaller delta, 10**1.5828 = 38.3 times closer (measured 38.26 and 38.2)."""
    mu, lam, w = 0.3, 2.0, float(np.linalg.norm(ISOTROPIC[:2, 2]))
    rays = sp.slip_rays(ISOTROPIC, mu)
    assert [(r.diverging, r.attracting) for r in rays] == [(True, True), (False, False)]
    back = math.atan2(-ISOTROPIC[1, 2], -ISOTROPIC[0, 2])
    closest = {}
    for delta in (0.0, 1e-3, 1e-2, 1e-1, 1.0):
        v0 = np.array([0.1 * math.cos(back + delta), 0.1 * math.sin(back + delta), -1.0])
        out = sp.solve_contact(ISOTROPIC, v0, e=0.5, mu=mu)
        closest[delta] = float(np.hypot(out.path[:, 3], out.path[:, 4]).min())
        assert (out.tier, out.regime) == ((2, "reversal") if delta == 0.0 else (3, "sliding"))
    exponent = (w + mu * lam) / w
    for small, large in ((1e-3, 1e-2), (1e-2, 1e-1)):
        assert math.log10(closest[large] / closest[small]) == pytest.approx(exponent, rel=0.01)


def test_continuity_across_the_resume_boundary_with_out_of_plane_slip():
    """The capsule's slip across its plane, with mu_static = mu around |W_tt^-1 W_tn| =
    0.678: just below it slip stops and resumes along the invariant ray, just above it
    sticks, with the same impulse in between (measured 0.66 dmu / mu)."""
    W, v0, case = reference_contact("capsule-reversal-out-of-plane")
    threshold = float(np.linalg.norm(np.linalg.solve(W[:2, :2], W[:2, 2])))
    for step in (1e-3, 1e-6, 1e-9):
        below = sp.solve_contact(W, v0, e=case["e"], mu=threshold * (1 - step))
        above = sp.solve_contact(W, v0, e=case["e"], mu=threshold * (1 + step))
        assert below.regime == "reversal" and above.regime == "sticking"
        assert np.linalg.norm(below.impulse - above.impulse) <= step * np.linalg.norm(above.impulse)


def test_continuity_across_the_edge_of_the_attracting_rays_basin():
    """The capsule's basin is bounded by the repelling rays at +-2.3488 rad: slip started
    just inside one stops (reversal), just outside it slides on, and the answer joins
    both sides (measured: 1.5e-14 apart at the bisected edge, 0.244 dphi on either side).
    Slip started within 1e-6 rad of that ray creeps down to |v_t| ~ 1e-16 m/s before it
    turns: the integrator counts slip below spatial._STOP_FLOOR as stopped."""
    W, v0, case = reference_contact("capsule-reversal-out-of-plane")
    speed = math.hypot(v0[0], v0[1])

    def solve(phi: float) -> sp.ContactSolution:
        return sp.solve_contact(W, [speed * math.cos(phi), speed * math.sin(phi), v0[2]], e=case["e"], mu=case["mu"])

    lo, hi = 2.0, 2.6
    assert solve(lo).regime == "sliding" and solve(hi).regime == "reversal"
    for _ in range(45):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if solve(mid).regime == "sliding" else (lo, mid)
    edge = next(r.direction for r in sp.slip_rays(W, case["mu"]) if not r.attracting and r.direction[1] > 0)
    assert hi == pytest.approx(math.atan2(edge[1], edge[0]), abs=1e-5)
    scale = np.linalg.norm(solve(hi).impulse)
    assert np.linalg.norm(solve(lo).impulse - solve(hi).impulse) <= 1e-12 * scale
    for step in (1e-2, 1e-4):
        assert np.linalg.norm(solve(lo - step).impulse - solve(hi + step).impulse) <= step * scale
