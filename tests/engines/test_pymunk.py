"""pymunk adapter against the analytic solver, and each pymunk distortion made visible.

Truth: ``impactbench.solve`` for a free body on the ground, with the contact
frame built here from the pose (seed Fig. 1: x1, y1 = distance of the cg from
the contact point along +x and +y). Errors are ``max(|du|, |dv|, k*|domega|)``
divided by the approach speed C0 (dimensionless).

Reference behaviour of Chipmunk quoted below is from its ``cpArbiter.c``
(``cpArbiterUpdate``: ``arb->e = a->e * b->e``, ``arb->u = a->u * b->u``;
``cpArbiterPreStep``: ``bounce = vrn * e``; ``cpArbiterApplyImpulse``:
``jtMax = friction * jnAcc`` and bias impulses applied to ``v_bias`` only) and
from pymunk's ``Space`` docstrings (damping: "A value of 0.9 means that each
body will lose 10% of its velocity per second"; defaults iterations 10,
collision_slop 0.1, collision_bias pow(1 - 0.1, 60), damping 1).
"""

from __future__ import annotations

import dataclasses
import math

import pymunk
import pytest

import impactbench as ib
from impactbench.engine_api import check_params
from impactbench.engines import EngineError, Settings, get_engine
from impactbench.engines.pymunk_engine import PARAMS, PymunkEngine, material
from impactbench.scene import Box, Disk, Ground, Rod, Scene, SceneBody, radius_of_gyration

# Tolerance table (same numbers in docs/engines/pymunk.md). Keys: (preset,
# reference law, case); value: largest allowed error / C0. "single-mode":
# sliding one way throughout, or sticking from S0 = 0 (Newton and Poisson
# restitution coincide there). Measured values are in the doc.
TOLERANCES: dict[tuple[str, str, str], float] = {
    ("accurate", "newton-lcp", "sliding"): 1e-9,
    ("accurate", "newton-lcp", "sticking"): 1e-9,
    ("accurate", "newton-lcp", "reversal"): 1e-9,
    ("accurate", "poisson", "single-mode"): 1e-9,
    ("default", "newton-lcp", "disk"): 1e-12,
    ("default", "newton-lcp", "translating rod/box, sliding"): 1e-6,
}
"""Bounds on errors; the default preset's larger errors are pinned in DISTORTIONS."""

DISTORTIONS: dict[str, tuple[float, float]] = {
    # name: (lower, upper) bound of the measured error / C0 under the default preset
    "iterations=10, coupled sticking (box corner, mu=0.5)": (2e-3, 6e-3),
    "touching lead-in, spinning rod, dt=1/60": (2e-2, 1e-1),
}

ENGINE = get_engine("pymunk")
PRESETS = ENGINE.presets()


# ---------------------------------------------------------------- scenes
def disk_scene(
    u: float = 0.5,
    v: float = -1.0,
    w: float = 0.0,
    e: float = 0.5,
    mu: float = 0.3,
    radius: float = 0.1,
    solid: str = "cylinder",
) -> Scene:
    shape = Disk(radius, solid)  # type: ignore[arg-type]
    body = SceneBody(shape, 2.0, (0.0, radius), 0.0, (u, v), w)
    return Scene("disk", (body, SceneBody(Ground())), e, mu)


def rod_scene(
    u: float = 0.0,
    v: float = -2.0,
    w: float = 0.0,
    e: float = 0.5,
    mu: float = 0.3,
    theta_deg: float = 40.0,
    length: float = 1.0,
    thickness: float = 0.02,
) -> Scene:
    """Rod whose lower cap touches y = 0 at the origin; cg L/2 up the axis."""
    th, r = math.radians(theta_deg), thickness / 2.0
    pos = (0.5 * length * math.cos(th), r + 0.5 * length * math.sin(th))
    body = SceneBody(Rod(length, thickness), 1.0, pos, th, (u, v), w)
    return Scene("rod", (body, SceneBody(Ground())), e, mu)


def box_scene(
    u: float = 0.3,
    v: float = -1.5,
    w: float = 0.0,
    e: float = 0.4,
    mu: float = 0.5,
    theta_deg: float = 30.0,
    width: float = 0.4,
    height: float = 0.2,
) -> Scene:
    """Box standing on its corner (-w/2, -h/2) at the origin."""
    th = math.radians(theta_deg)
    cx, cy = -width / 2.0, -height / 2.0
    corner = (cx * math.cos(th) - cy * math.sin(th), cx * math.sin(th) + cy * math.cos(th))
    body = SceneBody(Box(width, height), 1.0, (-corner[0], -corner[1]), th, (u, v), w)
    return Scene("box", (body, SceneBody(Ground())), e, mu)


def contact_point(scene: Scene) -> tuple[float, float]:
    """Lowest point of the free body (on y = 0) from its pose."""
    b = scene.bodies[0]
    s, (px, py), th = b.shape, b.position, b.angle
    if isinstance(s, Disk):
        return px, 0.0
    if isinstance(s, Rod):
        ends = [(px + sg * s.length / 2 * math.cos(th), py + sg * s.length / 2 * math.sin(th)) for sg in (-1, 1)]
        return min(ends, key=lambda q: q[1])[0], 0.0
    assert isinstance(s, Box)
    corners = []
    for sx in (-1, 1):
        for sy in (-1, 1):
            lx, ly = sx * s.width / 2, sy * s.height / 2
            corners.append(
                (
                    px + lx * math.cos(th) - ly * math.sin(th),
                    py + lx * math.sin(th) + ly * math.cos(th),
                )
            )
    return min(corners, key=lambda q: q[1])[0], 0.0


def truth(scene: Scene, law: str) -> ib.Outcome:
    b = scene.bodies[0]
    cx, cy = contact_point(scene)
    body1 = ib.Body(
        mass=b.mass,
        k=radius_of_gyration(b),
        x=b.position[0] - cx,
        y=b.position[1] - cy,
        u=b.velocity[0],
        v=b.velocity[1],
        omega=b.omega,
    )
    return ib.solve(body1, ib.Body.fixed(), e=scene.e, mu=scene.mu, mu_static=scene.mu_static, law=law)  # type: ignore[arg-type]


def error(scene: Scene, replay: ib.Outcome | object, out: ib.Outcome) -> float:
    got = replay.bodies[0]  # type: ignore[attr-defined]
    k = radius_of_gyration(scene.bodies[0])
    return max(abs(got.u - out.body1.u), abs(got.v - out.body1.v), k * abs(got.omega - out.body1.omega)) / out.C0


# Single-step impacts, regime by the newton-lcp solution (checked in the test).
LCP_CASES = [
    ("disk sliding", disk_scene(u=2.0, mu=0.1), "sliding"),
    ("disk sticking", disk_scene(u=0.5, w=4.0, mu=0.5), "sticking"),
    ("sphere sticking", disk_scene(u=0.5, mu=0.5, solid="sphere"), "sticking"),
    ("rod sliding S0=0", rod_scene(mu=0.3), "sliding"),
    ("rod sliding", rod_scene(u=-1.0, mu=0.3), "sliding"),
    ("rod sticking S0=0", rod_scene(mu=1.0), "sticking"),
    ("rod sticking", rod_scene(u=1.0, mu=1.0), "sticking"),
    ("rod reversal", rod_scene(u=1.0, mu=0.3), "reversal"),
    ("rod spinning sliding", rod_scene(w=-3.0, mu=0.3), "sliding"),
    ("box sticking", box_scene(mu=0.5), "sticking"),
    ("box reversal", box_scene(mu=0.1), "reversal"),
]


@pytest.mark.parametrize(("name", "scene", "regime"), LCP_CASES, ids=[c[0] for c in LCP_CASES])
def test_accurate_matches_newton_lcp(name: str, scene: Scene, regime: str) -> None:
    """The engine's own model: one velocity-level impulse, Newton e, Coulomb box."""
    out = truth(scene, "newton-lcp")
    assert out.regime == regime
    r = ENGINE.replay(scene, PRESETS["accurate"])
    tol = TOLERANCES[("accurate", "newton-lcp", regime)]
    assert error(scene, r, out) <= tol
    assert r.impulse_normal == pytest.approx(out.I_N, abs=tol * out.C0 * scene.bodies[0].mass)
    assert r.impulse_tangent == pytest.approx(out.I_F, abs=tol * out.C0 * scene.bodies[0].mass)
    assert r.regime == regime
    assert r.slip[0] == pytest.approx(out.S0, abs=1e-9)
    # One impact step, then `separation_steps` steps without impulse.
    assert r.steps == 1 + PRESETS["accurate"].params["separation_steps"]
    assert r.notes == ()


SINGLE_MODE = [
    c
    for c in LCP_CASES
    if c[0]
    in (
        "disk sliding",
        "sphere sticking",
        "rod sliding S0=0",
        "rod sliding",
        "rod sticking S0=0",
        "rod spinning sliding",
    )
]


@pytest.mark.parametrize(("name", "scene", "regime"), SINGLE_MODE, ids=[c[0] for c in SINGLE_MODE])
def test_accurate_matches_routh_poisson_single_mode(name: str, scene: Scene, regime: str) -> None:
    """With one mode throughout, Newton and Poisson restitution give the same impulse
    (C is linear in I_N along a single straight path), so the engine matches physics."""
    out = truth(scene, "poisson")
    assert out.regime == regime
    assert (
        error(scene, ENGINE.replay(scene, PRESETS["accurate"]), out)
        <= TOLERANCES[("accurate", "poisson", "single-mode")]
    )


MODE_CHANGE = [
    ("rod stops mid-impact", rod_scene(u=1.0, mu=1.0)),
    ("rod reverses", rod_scene(u=1.0, mu=0.3)),
    ("box stops mid-impact", box_scene(mu=0.5)),
    ("box reverses", box_scene(mu=0.1)),
]


@pytest.mark.parametrize(("name", "scene"), MODE_CHANGE, ids=[c[0] for c in MODE_CHANGE])
def test_mode_change_error_is_the_model_not_the_solver(name: str, scene: Scene) -> None:
    """When sliding stops or reverses mid-impact the engine differs from Routh-Poisson by
    what newton-lcp differs by (the model), while it matches newton-lcp (the solver)."""
    r = ENGINE.replay(scene, PRESETS["accurate"])
    physics, model = truth(scene, "poisson"), truth(scene, "newton-lcp")
    model_gap = error(scene, type("R", (), {"bodies": (model.body1,)})(), physics)
    assert model_gap > 1e-3  # the two laws really differ here
    assert error(scene, r, physics) == pytest.approx(model_gap, rel=1e-6)


# ---------------------------------------------------------------- restitution and material
@pytest.mark.parametrize("preset", ["default", "accurate"])
@pytest.mark.parametrize("e", [0.0, 0.3, 0.7, 1.0])
def test_restitution_is_newton_and_exact_for_a_disk(preset: str, e: float) -> None:
    """Frictionless disk straight down: v' = -e v (Newton), since bounce = e*vrn."""
    scene = disk_scene(u=0.0, v=-1.5, e=e, mu=0.0)
    r = ENGINE.replay(scene, PRESETS[preset])
    assert r.bodies[0].v == pytest.approx(1.5 * e, abs=1e-12)
    assert r.impulse_normal == pytest.approx(2.0 * 1.5 * (1 + e), rel=1e-12)


def test_chipmunk_multiplies_shape_elasticity_and_friction() -> None:
    """cpArbiterUpdate: e = e_a * e_b, u = u_a * u_b; read back from the arbiter."""
    space = pymunk.Space()
    ground = pymunk.Poly(space.static_body, [(-1, -1), (1, -1), (1, 0), (-1, 0)], radius=0)
    body = pymunk.Body(1.0, 1.0)
    body.position = (0.0, 0.099)
    circle = pymunk.Circle(body, 0.1)
    circle.elasticity, ground.elasticity = 0.5, 0.8
    circle.friction, ground.friction = 0.6, 0.5
    space.add(body, circle, ground)
    seen: list[tuple[float, float]] = []
    space.on_collision(pre_solve=lambda arb, sp, data: seen.append((arb.restitution, arb.friction)))
    space.step(1e-3)
    assert seen and seen[0] == pytest.approx((0.4, 0.3), rel=1e-12)


def test_material_mapping_puts_e_and_mu_on_the_free_body() -> None:
    scene = rod_scene(e=0.35, mu=0.45)
    m = material(scene)
    assert m.elasticity == (0.35, 1.0) and m.friction == (0.45, 1.0)
    flipped = dataclasses.replace(scene, bodies=(scene.bodies[1], scene.bodies[0]))
    assert material(flipped).elasticity == (1.0, 0.35)


def test_mu_static_is_not_supported_and_says_so() -> None:
    """Chipmunk has one friction coefficient (jtMax = friction*jnAcc): a scene whose
    mu_static would let it stick slides at mu instead, and the replay notes it."""
    scene = dataclasses.replace(rod_scene(u=1.0, mu=0.3), mu_static=1.0)
    r = ENGINE.replay(scene, PRESETS["accurate"])
    assert any("mu_static" in n for n in r.notes)
    # The engine result is the mu_static = mu answer, not the mu_static = 1 one.
    assert error(scene, r, truth(dataclasses.replace(scene, mu_static=None), "newton-lcp")) < 1e-9
    assert error(scene, r, truth(scene, "newton-lcp")) > 1e-2


# ---------------------------------------------------------------- two free bodies
def test_two_free_disks_match_newton_lcp() -> None:
    """Disk 1 (above) on disk 2 (below) along the y axis: contact frame = world frame,
    x1 = x2 = 0, y1 = r1, y2 = r2."""
    top = SceneBody(Disk(0.1), 1.0, (0.0, 0.1), 0.0, (0.2, -1.0), 0.0)
    bottom = SceneBody(Disk(0.2), 3.0, (0.0, -0.2), 0.0, (0.0, 0.5), 1.0)
    scene = Scene("two disks", (top, bottom), 0.6, 0.4)
    k1, k2 = radius_of_gyration(top), radius_of_gyration(bottom)
    out = ib.solve(
        ib.Body(mass=1.0, k=k1, x=0.0, y=0.1, u=0.2, v=-1.0, omega=0.0),
        ib.Body(mass=3.0, k=k2, x=0.0, y=0.2, u=0.0, v=0.5, omega=1.0),
        e=0.6,
        mu=0.4,
        law="newton-lcp",
    )
    r = ENGINE.replay(scene, PRESETS["accurate"])
    for got, want, k in ((r.bodies[0], out.body1, k1), (r.bodies[1], out.body2, k2)):
        assert max(abs(got.u - want.u), abs(got.v - want.v), k * abs(got.omega - want.omega)) < 1e-9 * out.C0
    assert r.impulse_normal == pytest.approx(out.I_N, rel=1e-9)
    assert r.impulse_tangent == pytest.approx(out.I_F, rel=1e-9)


def test_ground_first_in_scene_order() -> None:
    scene = disk_scene(u=0.5, w=4.0, mu=0.5)
    flipped = dataclasses.replace(scene, bodies=(scene.bodies[1], scene.bodies[0]))
    a, b = ENGINE.replay(scene, PRESETS["accurate"]), ENGINE.replay(flipped, PRESETS["accurate"])
    assert b.bodies[0] == ib.engines.BodyState(0.0, 0.0, 0.0)
    assert b.bodies[1].u == pytest.approx(a.bodies[0].u, abs=1e-12)
    assert b.impulse_tangent == pytest.approx(a.impulse_tangent, abs=1e-12)


# ---------------------------------------------------------------- the default preset's distortions
def test_default_preset_is_pymunks_own_space() -> None:
    space = pymunk.Space()
    p = PRESETS["default"]
    assert p.iterations == space.iterations
    assert p.params["collision_slop"] == pytest.approx(space.collision_slop, rel=1e-7)
    assert p.params["collision_bias"] == pytest.approx(space.collision_bias, rel=1e-12)
    assert p.params["collision_bias"] == pytest.approx((1 - 0.1) ** 60, rel=1e-5)  # the documented pow(1-0.1, 60)
    assert p.params["collision_persistence"] == space.collision_persistence
    assert p.params["damping"] == space.damping == 1.0
    assert math.isinf(space.sleep_time_threshold)  # sleeping is off out of the box


def test_default_disk_is_exact_despite_deep_first_contact() -> None:
    """A disk's contact geometry does not change as it sinks, so the one-step-late
    contact (overlap C0*dt) costs nothing."""
    scene = disk_scene(u=0.5, w=4.0, mu=0.5)
    r = ENGINE.replay(scene, PRESETS["default"])
    assert error(scene, r, truth(scene, "newton-lcp")) <= TOLERANCES[("default", "newton-lcp", "disk")]
    assert r.max_penetration == pytest.approx(1.0 / 60.0, rel=1e-9)  # C0 * dt, left in place by slop 0.1
    assert any("deep" in n for n in r.notes)


def test_default_iterations_leave_coupled_sticking_unconverged() -> None:
    """Chipmunk solves jn and jt of a contact from the same velocities; with the
    normal-tangent coupling c of a box corner, 10 iterations do not converge."""
    scene = box_scene(mu=0.5)
    out = truth(scene, "newton-lcp")
    err_default = error(scene, ENGINE.replay(scene, PRESETS["default"]), out)
    low, high = DISTORTIONS["iterations=10, coupled sticking (box corner, mu=0.5)"]
    assert low <= err_default <= high
    assert any("not converged in 10 iterations" in n for n in ENGINE.replay(scene, PRESETS["default"]).notes)
    more = dataclasses.replace(PRESETS["default"], iterations=1000)
    assert error(scene, ENGINE.replay(scene, more), out) < 1e-9  # same dt, same deep contact


@pytest.mark.parametrize("scene", [rod_scene(u=-1.0, mu=0.3), rod_scene(mu=0.3)], ids=["sliding", "S0=0"])
def test_default_translating_rod_sliding_is_accurate(scene: Scene) -> None:
    """Pure translation keeps a capsule's contact point fixed on the body, and sliding
    needs few iterations: the default preset is right here."""
    err = error(scene, ENGINE.replay(scene, PRESETS["default"]), truth(scene, "newton-lcp"))
    assert err <= TOLERANCES[("default", "newton-lcp", "translating rod/box, sliding")]


def test_touching_lead_in_shifts_a_spinning_rods_contact_by_one_step() -> None:
    """Started touching, the rod turns by omega*dt before Chipmunk sees the contact;
    the lever arm, hence the answer, is off by O(dt)."""
    scene = rod_scene(w=-3.0, mu=0.3)
    out = truth(scene, "newton-lcp")
    low, high = DISTORTIONS["touching lead-in, spinning rod, dt=1/60"]
    assert low <= error(scene, ENGINE.replay(scene, PRESETS["default"]), out) <= high
    touching = dict(PRESETS["accurate"].params, lead_in="touching")
    errs = [
        error(
            scene,
            ENGINE.replay(scene, dataclasses.replace(PRESETS["accurate"], dt=dt, params=touching)),
            out,
        )
        for dt in (1e-3, 1e-4)
    ]
    assert errs[0] / errs[1] == pytest.approx(10.0, rel=0.05)  # first order in dt
    assert error(scene, ENGINE.replay(scene, PRESETS["accurate"]), out) < 1e-9


def test_collision_bias_moves_positions_but_adds_no_velocity() -> None:
    """Penetration recovery uses bias velocities (v_bias) that only move positions."""
    space = pymunk.Space()
    space.collision_slop = 0.0
    pymunk_ground = pymunk.Poly(space.static_body, [(-1, -1), (1, -1), (1, 0), (-1, 0)], radius=0)
    body = pymunk.Body(1.0, 0.005)
    body.position = (0.0, 0.09)  # 1 cm deep
    space.add(body, pymunk.Circle(body, 0.1), pymunk_ground)
    for _ in range(30):
        space.step(1e-2)
    assert body.position.y > 0.095  # pushed out
    assert tuple(body.velocity) == (0.0, 0.0) and body.angular_velocity == 0.0


def test_damping_is_velocity_kept_per_second() -> None:
    """Default damping 1 keeps free flight unchanged; damping d scales v by d**t."""
    scene = disk_scene(u=1.0, v=-1.0, mu=0.0)
    free = dataclasses.replace(
        scene, bodies=(dataclasses.replace(scene.bodies[0], position=(0.0, 0.6)), scene.bodies[1])
    )
    settings = dataclasses.replace(PRESETS["accurate"], dt=1e-2, max_steps=200)
    r = ENGINE.replay(free, settings)
    assert r.bodies[0].u == 1.0  # 50 free steps, then the impact (frictionless: u kept)
    assert r.bodies[0].v == pytest.approx(0.5 * 1.0, rel=1e-12)  # no gravity: arrives at 1 m/s, leaves at e*1
    damped = dataclasses.replace(settings, params=dict(settings.params, damping=0.5))
    r = ENGINE.replay(free, damped)
    assert r.bodies[0].u == pytest.approx(0.5 ** (r.steps * 1e-2), rel=1e-9)


def test_separation_detection_with_e_zero() -> None:
    """e = 0 leaves the disk resting in the overlap with zero impulse: separation is
    'no impulse for separation_steps steps', not 'no overlap'."""
    scene = disk_scene(u=0.3, e=0.0, mu=0.0)
    r = ENGINE.replay(
        scene,
        dataclasses.replace(PRESETS["accurate"], params=dict(PRESETS["accurate"].params, separation_steps=5)),
    )
    assert r.steps == 6
    assert r.bodies[0].v == pytest.approx(0.0, abs=1e-15)


# ---------------------------------------------------------------- failure modes and settings
@pytest.mark.parametrize(("speed", "reason"), [(-80.0, "first contact normal"), (-150.0, "passed below")])
def test_tunnelling_raises(speed: float, reason: str) -> None:
    """A 1 cm disk moving speed*dt per step: at 0.8 m it is first seen deep in the
    1 m ground box, nearer its bottom face (normal points down); at 1.5 m it is past
    the box without any contact."""
    scene = disk_scene(v=speed, radius=0.01, mu=0.0)
    with pytest.raises(EngineError, match=f"tunnelling: .*{reason}"):
        ENGINE.replay(scene, dataclasses.replace(PRESETS["default"], dt=1e-2))


def test_bad_params_raise() -> None:
    with pytest.raises(ValueError, match="lead_in"):
        ENGINE.replay(disk_scene(), Settings(params={"lead_in": "early"}))
    with pytest.raises(ValueError, match="damping"):
        ENGINE.replay(disk_scene(), Settings(params={"damping": 1.5}))


def test_version_and_presets() -> None:
    assert ENGINE.name == "pymunk"
    assert pymunk.version in ENGINE.version
    assert {"default", "accurate"} <= set(PRESETS)
    assert set(PRESETS["accurate"].params) == set(PARAMS)
    r = ENGINE.replay(disk_scene())
    assert r.settings.preset == "default" and r.engine == "pymunk"
    assert r.wall_s > 0 and r.build_s > 0


def test_counter_clockwise_spin_maps_to_pymunk() -> None:
    """pymunk's plane is the scene's (y up): a CCW-spinning disk's contact point moves
    +x (S0 = omega*r > 0), so friction pushes the disk towards -x."""
    scene = disk_scene(u=0.0, w=5.0, mu=0.2)
    r = ENGINE.replay(scene, PRESETS["accurate"])
    assert r.slip[0] == pytest.approx(0.5, rel=1e-12)
    assert r.bodies[0].u < 0.0 and r.bodies[0].omega < 5.0


def test_two_free_disks_oblique_contact_frame() -> None:
    """Disk 1 touches disk 2 along n = (sin 30deg, cos 30deg) (into disk 1). In the
    contact frame (t = (n_y, -n_x), n; right-handed, so omega is unchanged)
    x1 = x2 = 0, y1 = r1, y2 = r2; velocities are the world ones projected on t, n."""
    a = math.radians(30.0)
    n = (math.sin(a), math.cos(a))
    t = (n[1], -n[0])
    r1, r2 = 0.1, 0.2
    c2 = (0.3, -0.1)
    c1 = (c2[0] + (r1 + r2) * n[0], c2[1] + (r1 + r2) * n[1])
    v1, v2, w1, w2 = (0.4, -1.2), (-0.1, 0.3), 2.0, -1.0
    top = SceneBody(Disk(r1), 1.0, c1, 0.0, v1, w1)
    bottom = SceneBody(Disk(r2), 2.5, c2, 0.0, v2, w2)
    scene = Scene("oblique disks", (top, bottom), 0.8, 0.25)

    def frame(v: tuple[float, float]) -> tuple[float, float]:
        return v[0] * t[0] + v[1] * t[1], v[0] * n[0] + v[1] * n[1]

    k1, k2 = radius_of_gyration(top), radius_of_gyration(bottom)
    (u1, vn1), (u2, vn2) = frame(v1), frame(v2)
    out = ib.solve(
        ib.Body(mass=1.0, k=k1, x=0.0, y=r1, u=u1, v=vn1, omega=w1),
        ib.Body(mass=2.5, k=k2, x=0.0, y=r2, u=u2, v=vn2, omega=w2),
        e=0.8,
        mu=0.25,
        law="newton-lcp",
    )
    r = ENGINE.replay(scene, PRESETS["accurate"])
    assert r.impulse_normal == pytest.approx(out.I_N, rel=1e-9)
    assert r.impulse_tangent == pytest.approx(out.I_F, rel=1e-9)
    assert r.slip[0] == pytest.approx(out.S0, abs=1e-9)
    for got, want in ((r.bodies[0], out.body1), (r.bodies[1], out.body2)):
        gu, gv = frame((got.u, got.v))
        assert gu == pytest.approx(want.u, abs=1e-9 * out.C0)
        assert gv == pytest.approx(want.v, abs=1e-9 * out.C0)
        assert got.omega == pytest.approx(want.omega, abs=1e-8 * out.C0)


# ---------------------------------------------------------------- the scenario registry
def _registry() -> list[Scene]:
    from impactbench.registry import scenarios

    return list(scenarios())


def world_error(scene: Scene, replay: object, truth_bodies: tuple[object, ...], C0: float) -> float:
    """max(|du|, |dv|, k|domega|) over the free bodies, world frame, / C0."""
    worst = 0.0
    got_bodies = replay.bodies  # type: ignore[attr-defined]
    for body, got, want in zip(scene.bodies, got_bodies, truth_bodies):
        if isinstance(body.shape, Ground):
            continue
        k = radius_of_gyration(body)
        worst = max(
            worst,
            abs(got.u - want.u),  # type: ignore[attr-defined]
            abs(got.v - want.v),  # type: ignore[attr-defined]
            k * abs(got.omega - want.omega),  # type: ignore[attr-defined]
        )
    return worst / C0


REGISTRY = _registry()


@pytest.mark.parametrize("scene", REGISTRY, ids=[s.name for s in REGISTRY])
def test_registry_accurate_matches_newton_lcp(scene: Scene) -> None:
    """Every registered scenario: the accurate replay is the engine's own model solved
    exactly. A scene with mu_static > mu is compared with its mu_static = mu twin,
    since Chipmunk has one coefficient (and the replay says so)."""
    from impactbench.scene import analytic

    r = ENGINE.replay(scene, PRESETS["accurate"])
    single = scene.mu_static is not None and scene.mu_static != scene.mu
    reference = dataclasses.replace(scene, mu_static=None) if single else scene
    t = analytic(reference, law="newton-lcp")
    tol = TOLERANCES[("accurate", "newton-lcp", t.outcome.regime)]
    assert world_error(scene, r, t.bodies, t.outcome.C0) <= tol
    assert r.impulse_normal == pytest.approx(t.outcome.I_N, rel=tol)
    assert r.impulse_tangent == pytest.approx(t.outcome.I_F, rel=tol, abs=tol * t.outcome.I_N)
    assert r.regime == t.outcome.regime
    assert any("mu_static" in n for n in r.notes) == single


@pytest.mark.parametrize("scene", REGISTRY, ids=[s.name for s in REGISTRY])
def test_registry_accurate_against_routh_poisson(scene: Scene) -> None:
    """Single mode (Poisson sliding throughout, or sticking from S0 = 0): the engine is
    right. Otherwise its error against Poisson is newton-lcp's (the model)."""
    from impactbench.scene import analytic

    if scene.mu_static is not None and scene.mu_static != scene.mu:
        scene = dataclasses.replace(scene, mu_static=None)
    r = ENGINE.replay(scene, PRESETS["accurate"])
    physics, model = analytic(scene, law="poisson"), analytic(scene, law="newton-lcp")
    err = world_error(scene, r, physics.bodies, physics.outcome.C0)
    out = physics.outcome
    if out.regime == "sliding" or (out.regime == "sticking" and out.S0 == 0.0):
        assert err <= TOLERANCES[("accurate", "poisson", "single-mode")]
    else:
        gap = world_error(scene, type("R", (), {"bodies": model.bodies})(), physics.bodies, out.C0)
        assert err == pytest.approx(gap, rel=1e-6, abs=1e-9)


DISKS_ON_GROUND = [s for s in REGISTRY if "disk" in s.tags and "disk-disk" not in s.tags and s.mu_static is None]


@pytest.mark.parametrize("scene", DISKS_ON_GROUND, ids=[s.name for s in DISKS_ON_GROUND])
def test_registry_default_disks_on_ground_are_exact(scene: Scene) -> None:
    from impactbench.scene import analytic

    t = analytic(scene, law="newton-lcp")
    r = ENGINE.replay(scene, PRESETS["default"])
    err = world_error(scene, r, t.bodies, t.outcome.C0)
    assert err <= TOLERANCES[("default", "newton-lcp", "disk")]


# ---------------------------------------------------------------- Space reuse and the batch readout
def replay_fields(r: object) -> tuple[object, ...]:
    """Everything a replay reports except the wall times."""
    return (
        r.bodies,  # type: ignore[attr-defined]
        r.impulse_normal,  # type: ignore[attr-defined]
        r.impulse_tangent,  # type: ignore[attr-defined]
        tuple(r.slip.tolist()),  # type: ignore[attr-defined]
        r.regime,  # type: ignore[attr-defined]
        r.max_penetration,  # type: ignore[attr-defined]
        r.steps,  # type: ignore[attr-defined]
        r.notes,  # type: ignore[attr-defined]
    )


def two_disks_scene() -> Scene:
    top = SceneBody(Disk(0.1), 1.0, (0.0, 0.1), 0.0, (0.2, -1.0), 0.0)
    bottom = SceneBody(Disk(0.2), 3.0, (0.0, -0.2), 0.0, (0.0, 0.5), 1.0)
    return Scene("two disks", (top, bottom), 0.6, 0.4)


# Recovery with slop 0 on a 1/60 s step leaves bias velocities in the bodies at
# the end of a replay; the default preset ends with the arbiter still touching.
RECOVERING = dataclasses.replace(
    PRESETS["default"], params=dict(PRESETS["default"].params, collision_slop=0.0, collision_bias=0.1)
)
RECOVERY_SCENES = (
    disk_scene(u=0.5, w=4.0, mu=0.5),
    rod_scene(u=1.0, mu=0.3),
    box_scene(mu=0.5),
    two_disks_scene(),
)


@pytest.mark.parametrize("scene", RECOVERY_SCENES, ids=lambda s: s.name)
def test_a_space_reused_after_position_recovery_answers_as_a_fresh_one(scene: Scene) -> None:
    """Bias velocities left by position recovery do not reach the next replay of
    the family (the conformance suite checks reuse with the presets)."""
    PymunkEngine.clear_cache()
    fresh = replay_fields(ENGINE.replay(scene, RECOVERING))
    assert replay_fields(ENGINE.replay(scene, RECOVERING)) == fresh


def test_reset_drops_the_cached_arbiter() -> None:
    """After the default preset's disk impact the arbiter is still cached (the disk
    overlaps for more than the two quiet steps): Chipmunk would hand its impulses
    to the next contact of the pair. reset() leaves no arbiter in the Space."""
    PymunkEngine.clear_cache()
    get_engine("pymunk").replay(disk_scene(), PRESETS["default"])
    ((world, _),) = PymunkEngine._worlds.values()
    fields = pymunk.batch.ArbiterFields.BODY_A_ID | pymunk.batch.ArbiterFields.TOTAL_IMPULSE
    cached = pymunk.batch.Buffer()
    pymunk.batch.get_space_arbiters(world.space, fields, cached)
    assert len(memoryview(cached.int_buf()).cast("P")) == 1
    world.reset()
    cleared = pymunk.batch.Buffer()
    pymunk.batch.get_space_arbiters(world.space, fields, cleared)
    assert len(memoryview(cleared.int_buf()).cast("P")) == 0


@pytest.mark.parametrize(
    "scene",
    [
        disk_scene(u=0.5, w=4.0),
        rod_scene(u=1.0),
        box_scene(),
        box_scene(theta_deg=0.0),  # flat: two contact points
        two_disks_scene(),
        dataclasses.replace(disk_scene(), bodies=(SceneBody(Ground()), disk_scene().bodies[0])),
    ],
)
def test_batch_records_match_pymunks_arbiter(scene: Scene) -> None:
    """The batch readout (pymunk's pmSpaceArbiterIteratorFuncBatched record over
    the Space's cached arbiters, the distance recomputed from the points) gives
    exactly what pymunk's own Arbiter reports in a post-solve handler; in
    particular the arbiter is not swapped (points and normal in one order)."""
    from impactbench.engines import pymunk_engine as pe

    settings = PRESETS["default"]
    world = pe._World(scene, settings, check_params("pymunk", pe.SCHEMA, settings.params))
    seen: list[tuple[object, ...]] = []

    def post_solve(arbiter: pymunk.Arbiter, space: pymunk.Space, data: object) -> None:
        cps = arbiter.contact_point_set
        points = tuple((*p.point_a, *p.point_b, p.distance) for p in cps.points)
        seen.append((arbiter.bodies[0].id, *arbiter.total_impulse, *cps.normal, points))

    world.space.on_collision(post_solve=post_solve)
    world.place(scene, 0.0)
    world.space.step(settings.dt)
    assert len(seen) == 1
    pe._cp.cpSpaceEachCachedArbiter(world.space_ptr, pe._ARBITER_READER, world.arb.data)
    f = world.arb.values()
    ints = pe._ffi.unpack(world.arb.ints.arr, world.arb.ints.num)
    assert len(f) == pe._ARB_STRIDE  # one arbiter
    nx, ny = f[pe._N], f[pe._N + 1]
    points = []
    for i in range(ints[pe._COUNT]):
        a, b = pe._PA[i], pe._PB[i]
        points.append((f[a], f[a + 1], f[b], f[b + 1], (f[b] - f[a]) * nx + (f[b + 1] - f[a + 1]) * ny))
    got = (ints[pe._BODY_A], f[pe._J], f[pe._J + 1], nx, ny, tuple(points))
    assert got == seen[0]
