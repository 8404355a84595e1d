"""The PyBullet adapter against the analytic solver, and each PyBullet distortion.

Truth: ``impactbench.solve`` with the contact frame computed here from the
scene's pose (body 1 = the free body above, seed's Fig. 1 signs). Every
replay is scored twice: against Routh-Poisson (the physics) and against
``newton-lcp`` (the single velocity-level impulse Bullet's solver targets).
Error = largest of |du|, |dv|, |k*domega| over the free bodies, divided by
the approach speed C0 (dimensionless).
"""

from __future__ import annotations

import math
from collections.abc import Iterator

import pybullet
import pytest

import impactbench as ib
from impactbench.engine_api import check_params
from impactbench.engines import EngineError, Settings, get_engine, pybullet_engine
from impactbench.engines.pybullet_engine import (
    PYBULLET_DEFAULTS,
    SCHEMA,
    PybulletEngine,
    _build_body,
    close_spares,
    set_mass_and_inertia,
)
from impactbench.scene import Box, Disk, Ground, Rod, Scene, SceneBody, radius_of_gyration

# Tolerances per engine x preset x regime x reference law, on the error above.
# Measured with pybullet 3.2.7 (max over the scenes below):
#   accurate vs newton-lcp        9.3e-16 (all regimes; 1.9e-15 over the scenario registry):
#                                 the solver converges to the LCP answer;
#   accurate vs poisson           1.0e-15 on single-mode impacts and impacts with c = 0;
#   default vs newton-lcp         2.2e-3 sliding, 1.9e-3 sticking, 3.7e-3 reversal
#                                 (slop/dt, the 0.04 damping and the 1e-7 residual threshold).
TOLERANCES: dict[tuple[str, str, str, str], float] = {
    ("pybullet", "accurate", "sliding", "newton-lcp"): 1e-12,
    ("pybullet", "accurate", "sticking", "newton-lcp"): 1e-12,
    ("pybullet", "accurate", "reversal", "newton-lcp"): 1e-12,
    ("pybullet", "accurate", "sliding", "poisson"): 1e-12,
    ("pybullet", "accurate", "sticking", "poisson"): 1e-12,
    ("pybullet", "default", "sliding", "newton-lcp"): 3e-3,
    ("pybullet", "default", "sticking", "newton-lcp"): 3e-3,
    ("pybullet", "default", "reversal", "newton-lcp"): 5e-3,
}
MODEL_GAP = (0.01, 0.25)
"""Accurate replay vs Routh-Poisson when the mode changes and c != 0 (model,
not solver, error): measured 0.018 (box-stick) to 0.167 (rod-spin)."""


@pytest.fixture(scope="module")
def engine() -> Iterator[PybulletEngine]:
    eng = get_engine("pybullet")
    assert isinstance(eng, PybulletEngine)
    yield eng
    eng.close()


def built(engine: PybulletEngine, scene: Scene):  # type: ignore[no-untyped-def]
    """A new world for the scene with PyBullet's own parameters (closed by the fixture's close)."""
    world = engine.build(scene, engine.presets()["default"], check_params("pybullet", SCHEMA, {}))
    PybulletEngine._worlds[("test", id(world))] = (world, PybulletEngine.release)
    return world


# ---------------------------------------------------------------- scenes
def ground_scene(body: SceneBody, e: float, mu: float, name: str = "s") -> Scene:
    return Scene(name, (body, SceneBody(Ground())), e, mu)


def ball(
    u: float,
    v: float,
    w: float,
    *,
    r: float = 0.1,
    solid: str = "sphere",
    gap: float = 0.0,
    e: float = 0.5,
    mu: float = 0.3,
) -> Scene:
    """A disk resting its lowest point on the ground (plus ``gap``)."""
    return ground_scene(SceneBody(Disk(r, solid), 1.0, (0.0, r + gap), 0.0, (u, v), w), e, mu, "ball")  # type: ignore[arg-type]


def rod(theta: float, u: float, v: float, w: float, e: float, mu: float, L: float = 1.0, t: float = 0.02) -> Scene:
    """A capsule whose left cap (theta > 0) touches the ground."""
    yc = t / 2 + L / 2 * math.sin(theta)
    return ground_scene(SceneBody(Rod(L, t), 1.0, (0.0, yc), theta, (u, v), w), e, mu, "rod")


def box(theta: float, u: float, v: float, w: float, e: float, mu: float, W: float = 0.4, H: float = 0.2) -> Scene:
    """A box standing on its corner (-W/2, -H/2), turned by theta > 0."""
    py = -W / 2 * math.sin(theta) - H / 2 * math.cos(theta)
    return ground_scene(SceneBody(Box(W, H), 1.0, (0.0, -py), theta, (u, v), w), e, mu, "box")


def two_disks(solid: str) -> Scene:
    """Disk 1 (r 0.1, 1 kg) on top of disk 2 (r 0.15, 3 kg), touching at the origin."""
    b1 = SceneBody(Disk(0.1, solid), 1.0, (0.0, 0.1), 0.0, (0.5, -1.0), 2.0)  # type: ignore[arg-type]
    b2 = SceneBody(Disk(0.15, solid), 3.0, (0.0, -0.15), 0.0, (-0.2, 0.5), -1.0)  # type: ignore[arg-type]
    return Scene("two", (b1, b2), 0.8, 0.3)


def contact_bodies(scene: Scene) -> tuple[ib.Body, ib.Body]:
    """The seed's Body pair for the scenes above (contact at the lowest point
    of body 1; for the ground scenes the contact point is below the lowest
    cap centre / corner, for two disks the origin)."""
    b = scene.bodies[0]
    k = radius_of_gyration(b)
    shape = b.shape
    (x, y), (u, v), w = b.position, b.velocity, b.omega
    if isinstance(shape, Disk):
        px = x
    elif isinstance(shape, Rod):
        px = x - shape.length / 2 * math.cos(b.angle)
    elif isinstance(shape, Box):
        px = x - shape.width / 2 * math.cos(b.angle) + shape.height / 2 * math.sin(b.angle)
    else:  # pragma: no cover
        raise TypeError(shape)
    py = 0.0  # every contact point of these scenes lies on y = 0
    body1 = ib.Body(b.mass, k, x - px, y - py, u, v, w)
    other = scene.bodies[1]
    if isinstance(other.shape, Ground):
        return body1, ib.Body.fixed()
    k2 = radius_of_gyration(other)
    body2 = ib.Body(
        other.mass,
        k2,
        other.position[0] - px,
        py - other.position[1],
        other.velocity[0],
        other.velocity[1],
        other.omega,
    )
    return body1, body2


def truth(scene: Scene, law: str) -> ib.Outcome:
    b1, b2 = contact_bodies(scene)
    return ib.solve(b1, b2, e=scene.e, mu=scene.mu, law=law)  # type: ignore[arg-type]


def error(scene: Scene, replay, out: ib.Outcome) -> float:  # type: ignore[no-untyped-def]
    """Largest velocity error over the free bodies / C0."""
    errs = []
    refs = [out.body1, out.body2]
    for index, (sb, got) in enumerate(zip(scene.bodies, replay.bodies)):
        if isinstance(sb.shape, Ground):
            continue
        ref = refs[index]
        k = radius_of_gyration(sb)
        errs += [abs(got.u - ref.u), abs(got.v - ref.v), k * abs(got.omega - ref.omega)]
    return max(errs) / out.C0


SCENES: dict[str, Scene] = {
    "ball-slide": ball(1.0, -2.0, 0.0, mu=0.05),
    "cylinder-slide": ball(1.0, -2.0, 0.0, solid="cylinder", mu=0.05),
    "ball-stick": ball(0.5, -2.0, 0.0, mu=0.3),
    "rod-slide-back": rod(0.7, -1.0, -2.0, 0.0, 0.5, 0.2),
    "rod-slide-reverse": rod(0.7, 1.0, -2.0, 0.0, 0.5, 0.1),
    "rod-stick-after-slide": rod(0.7, 0.3, -2.0, 0.0, 0.5, 0.8),
    "rod-stick-from-start": rod(0.7, -1.0 * (0.01 + 0.5 * math.sin(0.7)), -2.0, 1.0, 0.5, 0.9),
    "rod-spin": rod(0.7, 0.0, -1.0, 3.0, 0.5, 0.3),
    "box-slide": box(0.3, 1.0, -2.0, 0.0, 0.5, 0.1),
    "box-stick": box(0.3, 0.2, -2.0, 1.0, 0.3, 0.9),
    "two-spheres": two_disks("sphere"),
    "two-cylinders": two_disks("cylinder"),
}


def single_mode(out: ib.Outcome) -> bool:
    """One mode throughout: the path is one straight segment (sliding one way, or sticking from S0 = 0)."""
    return len(out.path) == 2


# ---------------------------------------------------------------- accuracy
@pytest.mark.parametrize("name", sorted(SCENES))
def test_accurate_matches_newton_lcp(engine: PybulletEngine, name: str) -> None:
    scene = SCENES[name]
    out = truth(scene, "newton-lcp")
    replay = engine.replay(scene, engine.presets()["accurate"])
    tol = TOLERANCES[("pybullet", "accurate", out.regime, "newton-lcp")]
    assert error(scene, replay, out) <= tol
    assert replay.regime == out.regime
    assert replay.impulse_normal == pytest.approx(out.I_N, abs=tol * out.C0)
    assert replay.impulse_tangent == pytest.approx(out.I_F, abs=tol * out.C0)
    assert replay.slip[0] == pytest.approx(out.S0, abs=1e-12)
    assert replay.max_penetration < 1e-9
    assert replay.notes == ()


@pytest.mark.parametrize("name", sorted(SCENES))
def test_accurate_against_poisson(engine: PybulletEngine, name: str) -> None:
    """Single-mode impacts agree with Routh-Poisson, and so do impacts with
    c = 0 (eqs. 11-12 decouple: I_N = (1+e)*C0/b whatever friction does);
    mode-changing ones with c != 0 differ by the model gap."""
    scene = SCENES[name]
    poisson = truth(scene, "poisson")
    replay = engine.replay(scene, engine.presets()["accurate"])
    err = error(scene, replay, poisson)
    if single_mode(poisson) or poisson.c == 0.0:
        assert err <= TOLERANCES[("pybullet", "accurate", poisson.regime, "poisson")]
    else:
        assert MODEL_GAP[0] <= err <= MODEL_GAP[1]


@pytest.mark.parametrize("name", sorted(SCENES))
def test_default_matches_newton_lcp_within_recorded_tolerance(engine: PybulletEngine, name: str) -> None:
    scene = SCENES[name]
    out = truth(scene, "newton-lcp")
    replay = engine.replay(scene)
    assert replay.settings.preset == "default"
    err = error(scene, replay, out)
    assert err <= TOLERANCES[("pybullet", "default", out.regime, "newton-lcp")]
    assert err > 1e-6  # the default preset is not the rigid model


def test_scenes_cover_every_regime() -> None:
    regimes = {truth(s, "newton-lcp").regime for s in SCENES.values()}
    assert regimes == {"sliding", "sticking", "reversal"}
    assert any(single_mode(truth(s, "poisson")) and truth(s, "poisson").regime == "sticking" for s in SCENES.values())


# ---------------------------------------------------------------- frames
def test_angle_maps_to_rotation_about_minus_y(engine: PybulletEngine) -> None:
    """A rod at +0.7 rad (CCW) has its left cap lowest: the closest point to
    the ground is at x = -L/2*cos(0.7), z = 0 (scene geometry)."""
    scene = rod(0.7, 0.0, -1.0, 0.0, 0.5, 0.3)
    world = built(engine, scene)
    engine._set_states(world, [(0.0, scene.bodies[0].position[1], 0.7, 0.0, -1.0, 0.0), (0.0,) * 6])
    gap, normal, point = engine._closest(world, 0, 1)
    assert gap == pytest.approx(0.0, abs=1e-12)
    assert normal == pytest.approx((0.0, 1.0), abs=1e-12)
    assert point[0] == pytest.approx(-0.5 * math.cos(0.7), abs=1e-9)


def test_positive_omega_is_counter_clockwise(engine: PybulletEngine) -> None:
    """Seed eq. (3): a vertical impulse I_N at a contact left of the cg
    (x1 > 0) gives domega = -I_N*x1/(M k**2) < 0; the replay's sign agrees."""
    scene = rod(0.7, 0.0, -2.0, 0.0, 0.5, 0.0)
    replay = engine.replay(scene, engine.presets()["accurate"])
    b1, _ = contact_bodies(scene)
    expected = -replay.impulse_normal * b1.x / (b1.mass * b1.k**2)
    assert replay.bodies[0].omega < 0
    assert replay.bodies[0].omega == pytest.approx(expected, rel=1e-12)


# ---------------------------------------------------------------- material
def _raw_bounce(r_body: float, r_ground: float, f_body: float, f_ground: float) -> tuple[float, float, float]:
    """A sphere (1 kg, r 0.1) hitting a plane at v = -2, u = 1 with no bias, slop, threshold or damping;
    returns (v after, normal impulse, friction impulse) from Bullet itself."""
    cid = pybullet.connect(pybullet.DIRECT)
    try:
        pybullet.setPhysicsEngineParameter(
            fixedTimeStep=1e-3,
            numSolverIterations=100,
            restitutionVelocityThreshold=0.0,
            contactSlop=0.0,
            contactERP=0.0,
            erp=0.0,
            frictionERP=0.0,
            solverResidualThreshold=0.0,
            physicsClientId=cid,
        )
        plane = _build_body(cid, SceneBody(Ground()))
        sphere = _build_body(cid, SceneBody(Disk(0.1, "sphere"), 1.0))
        pybullet.changeDynamics(plane, -1, restitution=r_ground, lateralFriction=f_ground, physicsClientId=cid)
        pybullet.changeDynamics(sphere, 2, restitution=r_body, lateralFriction=f_body, physicsClientId=cid)
        pybullet.changeDynamics(sphere, -1, linearDamping=0.0, angularDamping=0.0, physicsClientId=cid)
        pybullet.resetJointStatesMultiDof(
            sphere, [0, 1, 2], [[0.0], [0.1], [0.0]], [[1.0], [-2.0], [0.0]], physicsClientId=cid
        )
        pybullet.stepSimulation(physicsClientId=cid)
        cp = pybullet.getContactPoints(sphere, plane, physicsClientId=cid)[0]
        v = pybullet.getJointState(sphere, 1, physicsClientId=cid)[1]
        friction = math.hypot(cp[10], cp[12]) * 1e-3
        return v, cp[9] * 1e-3, friction
    finally:
        pybullet.disconnect(cid)


def test_bullet_multiplies_restitution_and_friction() -> None:
    """Combined e = e1*e2 and mu = mu1*mu2 (btManifoldResult): 0.8 x 0.5 = 0.4
    gives v' = 0.4*2 = 0.8; mu 0.5 x 0.2 = 0.1 while sliding gives
    I_F = 0.1*I_N (the sphere, c = 0, slides through: a*mu*I_N = 3.5*0.1*2.8 < 1)."""
    v, normal, friction = _raw_bounce(0.8, 0.5, 0.5, 0.2)
    assert v == pytest.approx(0.8, abs=1e-12)
    assert normal == pytest.approx(2.8, abs=1e-12)
    assert friction == pytest.approx(0.1 * normal, abs=1e-12)


def test_scene_material_reaches_the_solver(engine: PybulletEngine) -> None:
    """The adapter's mapping (body 1 gets e and mu, the other body 1 and 1):
    a sliding sphere ends with v = e*C0 and I_F = mu*I_N."""
    scene = ball(1.0, -2.0, 0.0, e=0.35, mu=0.05)
    replay = engine.replay(scene, engine.presets()["accurate"])
    assert replay.bodies[0].v == pytest.approx(0.35 * 2.0, abs=1e-12)
    assert replay.impulse_tangent == pytest.approx(0.05 * replay.impulse_normal, abs=1e-12)


def test_friction_above_bullet_clamp_is_rejected(engine: PybulletEngine) -> None:
    with pytest.raises(ValueError, match="scene.mu"):
        engine.replay(ball(1.0, -2.0, 0.0, mu=12.0))


# ---------------------------------------------------------------- distortions
NO_DAMPING = {"linearDamping": 0.0, "angularDamping": 0.0}


def default_without(**params: float) -> Settings:
    d = PybulletEngine().presets()["default"]
    return Settings(dt=d.dt, iterations=d.iterations, max_steps=d.max_steps, params=params, preset="custom")


def test_restitution_velocity_threshold(engine: PybulletEngine) -> None:
    """Approach 0.1 m/s < 0.2 m/s (btContactSolverInfo default): Bullet's
    restitutionCurve returns 0, the ball stops; with threshold 0 it leaves at e*0.1."""
    scene = ball(0.0, -0.1, 0.0, e=0.5)
    default = engine.replay(scene)
    assert abs(default.bodies[0].v) < 1e-6
    assert any("restitutionVelocityThreshold 0.2" in n for n in default.notes)
    accurate = engine.replay(scene, engine.presets()["accurate"])
    assert accurate.bodies[0].v == pytest.approx(0.05, abs=1e-12)


def test_contact_slop_lowers_the_bounce(engine: PybulletEngine) -> None:
    """btMultiBodyConstraintSolver: distance = d + slop > 0 adds -(d + slop)/dt
    to the target velocity, so v' = e*C0 - slop/dt = 1 - 1e-5*240 = 0.9976."""
    scene = ball(0.0, -2.0, 0.0, e=0.5)
    default = engine.replay(scene, default_without(**NO_DAMPING))
    assert default.bodies[0].v == pytest.approx(1.0 - PYBULLET_DEFAULTS["contactSlop"] * 240.0, abs=1e-12)
    assert engine.replay(scene, engine.presets()["accurate"]).bodies[0].v == pytest.approx(1.0, abs=1e-12)


def test_early_contact_gap_lowers_the_bounce(engine: PybulletEngine) -> None:
    """A contact seen at a gap d = 1 mm (< contactBreakingThreshold 0.02) gives
    v' = e*C0 - (d + slop)/dt = 1 - 1.001e-3*240 = 0.75976; advancing to contact removes it."""
    scene = ball(0.0, -2.0, 0.0, e=0.5, gap=1e-3)
    default = engine.replay(scene, default_without(**NO_DAMPING))
    assert default.bodies[0].v == pytest.approx(1.0 - (1e-3 + 1e-5) * 240.0, abs=1e-12)
    assert any("gap of 0.001" in n for n in default.notes)
    accurate = engine.replay(scene, engine.presets()["accurate"])
    assert accurate.bodies[0].v == pytest.approx(1.0, abs=1e-12)
    # The same accurate settings without the free-flight advance: v' = 1 - d/dt = 1 - 1 = 0.
    acc = engine.presets()["accurate"]
    no_advance = Settings(dt=acc.dt, iterations=acc.iterations, params={**acc.params, "advanceToContact": False})
    assert engine.replay(scene, no_advance).bodies[0].v == pytest.approx(0.0, abs=1e-12)


@pytest.mark.parametrize("overlap", [1e-4, 1e-3])
def test_overlap_is_pushed_out_with_energy(engine: PybulletEngine, overlap: float) -> None:
    """Distance -p + slop < 0: the position error p - slop is fed into the
    velocity with contactERP 0.08 (PyBullet's erp2): with e = 0 the ball
    leaves at 0.08*(p - slop)/dt instead of 0; with contactERP 0 it stays."""
    scene = ball(0.0, -2.0, 0.0, e=0.0, gap=-overlap)
    default = engine.replay(scene, default_without(**NO_DAMPING))
    expected = 0.08 * (overlap - 1e-5) * 240.0
    assert default.bodies[0].v == pytest.approx(expected, rel=1e-9)
    assert any("overlapping" in n for n in default.notes)
    assert engine.replay(scene, engine.presets()["accurate"]).bodies[0].v == pytest.approx(0.0, abs=1e-12)


def test_multibody_damping(engine: PybulletEngine) -> None:
    """btMultiBody adds a force -m*v*(k + k*|v|) (and -I*w*(k + k*|w|)), k = 0.04,
    every step (explicit Euler): f(v) = v*(1 - dt*k*(1 + |v|)). The impact step
    damps the approach, then e flips it, then each further step damps again.
    Measured agreement 3e-11 (linear) and 4e-10 (angular)."""
    dt, k = 1 / 240, 0.04

    def f(x: float) -> float:
        return x * (1 - dt * k * (1 + abs(x)))

    scene = ball(0.0, -2.0, 0.0, e=0.5)
    default = engine.replay(scene, default_without(contactSlop=0.0))
    v = -0.5 * f(-2.0)
    for _ in range(default.steps - 1):
        v = f(v)
    assert default.bodies[0].v == pytest.approx(v, abs=1e-9)
    assert abs(default.bodies[0].v - 1.0) > 1e-4
    spin = ball(0.0, -2.0, 5.0, e=0.5, mu=0.0)
    spun = engine.replay(spin, default_without(contactSlop=0.0))
    w = 5.0
    for _ in range(spun.steps):
        w = f(w)
    assert spun.bodies[0].omega == pytest.approx(w, abs=1e-8)
    accurate = engine.replay(spin, engine.presets()["accurate"])
    assert accurate.bodies[0].omega == pytest.approx(5.0, abs=1e-12)
    assert accurate.bodies[0].v == pytest.approx(1.0, abs=1e-12)


def test_inertia_without_mass_gives_mass_zero() -> None:
    """A maximal-coordinate body given localInertiaDiagonal without mass= ends
    with mass 0 (immovable); set_mass_and_inertia sets both and checks them."""
    cid = pybullet.connect(pybullet.DIRECT)
    try:
        col = pybullet.createCollisionShape(pybullet.GEOM_SPHERE, radius=0.1, physicsClientId=cid)
        body = pybullet.createMultiBody(
            baseMass=2.0, baseCollisionShapeIndex=col, useMaximalCoordinates=True, physicsClientId=cid
        )
        pybullet.changeDynamics(body, -1, localInertiaDiagonal=[0.1, 0.1, 0.1], physicsClientId=cid)
        assert pybullet.getDynamicsInfo(body, -1, physicsClientId=cid)[0] == 0.0
        set_mass_and_inertia(cid, body, -1, 2.0, (0.1, 0.1, 0.1))
        info = pybullet.getDynamicsInfo(body, -1, physicsClientId=cid)
        assert info[0] == 2.0
        assert info[2] == pytest.approx((0.1, 0.1, 0.1), abs=1e-15)
    finally:
        pybullet.disconnect(cid)


@pytest.mark.parametrize("preset", ["default", "accurate"])
def test_adapter_bodies_have_their_mass(engine: PybulletEngine, preset: str) -> None:
    """Momentum balance of the accurate replay, seed eq. (2): M*(v' - v) = I_N."""
    scene = SCENES["rod-stick-after-slide"]
    replay = engine.replay(scene, engine.presets()[preset])
    b = scene.bodies[0]
    dv = replay.bodies[0].v - b.velocity[1]
    tol = 1e-12 if preset == "accurate" else 0.01  # default: damping acts outside the contact impulse
    assert b.mass * dv == pytest.approx(replay.impulse_normal, rel=tol)


# ---------------------------------------------------------------- settings and failures
def test_bad_param_values_are_rejected(engine: PybulletEngine) -> None:
    with pytest.raises(ValueError, match="contactERP"):
        engine.replay(SCENES["ball-slide"], Settings(params={"contactERP": "high"}))


def test_substeps_hide_impulses(engine: PybulletEngine) -> None:
    replay = engine.replay(SCENES["ball-slide"], default_without(numSubSteps=4))
    assert replay.impulse_normal is None and replay.impulse_tangent is None
    assert any("numSubSteps" in n for n in replay.notes)


def test_version_and_presets(engine: PybulletEngine) -> None:
    assert engine.version.startswith(pybullet_version())
    presets = engine.presets()
    assert {"default", "accurate"} <= set(presets)
    assert presets["default"].dt == pytest.approx(1 / 240)
    assert presets["default"].iterations == 50


def pybullet_version() -> str:
    import importlib.metadata

    return importlib.metadata.version("pybullet")


def test_gravity_acts_along_minus_scene_y(engine: PybulletEngine) -> None:
    """With scene gravity g the multibody integrates v -= g*dt before each
    contact solve (semi-implicit Euler): the impact step sees C0 + g*dt and
    returns e*(C0 + g*dt); each later step removes g*dt."""
    base = ball(0.0, -2.0, 0.0, e=0.5)
    scene = Scene("drop", base.bodies, 0.5, 0.3, gravity=9.81)
    acc = engine.presets()["accurate"]
    replay = engine.replay(scene, acc)
    g_dt = 9.81 * acc.dt
    expected = 0.5 * (2.0 + g_dt) - (replay.steps - 1) * g_dt
    assert replay.bodies[0].v == pytest.approx(expected, abs=1e-12)


def test_split_impulse_does_not_stop_the_push_out(engine: PybulletEngine) -> None:
    """btMultiBodyConstraintSolver always folds the position error into the
    velocity row (its split-impulse branch is disabled), so useSplitImpulse
    leaves the push-out of test_overlap_is_pushed_out_with_energy unchanged;
    only contactERP = 0 removes it."""
    scene = ball(0.0, -2.0, 0.0, e=0.0, gap=-1e-3)
    split = engine.replay(scene, default_without(useSplitImpulse=1, **NO_DAMPING))
    assert split.bodies[0].v == pytest.approx(0.08 * (1e-3 - 1e-5) * 240.0, rel=1e-9)
    no_erp = engine.replay(scene, default_without(contactERP=0.0, **NO_DAMPING))
    assert no_erp.bodies[0].v == pytest.approx(0.0, abs=1e-12)


def test_few_iterations_leave_a_solver_error(engine: PybulletEngine) -> None:
    """Projected Gauss-Seidel on the coupled (c != 0) sticking contact: the
    accurate preset with 5 iterations instead of 200 misses the LCP answer by
    a measured 3.9e-3 of C0 (10 iterations: 2.2e-5); the time step does not matter
    (1/100 s gives the same 3e-16)."""
    scene = SCENES["rod-stick-after-slide"]
    out = truth(scene, "newton-lcp")
    acc = engine.presets()["accurate"]
    few = engine.replay(scene, Settings(dt=acc.dt, iterations=5, params=acc.params))
    assert 1e-3 < error(scene, few, out) < 1e-2
    coarse = engine.replay(scene, Settings(dt=1e-2, iterations=acc.iterations, params=acc.params))
    assert error(scene, coarse, out) <= TOLERANCES[("pybullet", "accurate", "sticking", "newton-lcp")]


def test_default_joint_motors_brake_and_are_switched_off() -> None:
    """createMultiBody gives each prismatic/revolute joint a velocity motor
    (target 0): re-enabled with PyBullet's own force limit it stops a 1 m/s
    joint in one free step; the adapter's bodies keep the velocity exactly."""
    cid = pybullet.connect(pybullet.DIRECT)
    try:
        body = _build_body(cid, SceneBody(Disk(0.1, "sphere"), 1.0))
        pybullet.changeDynamics(body, -1, linearDamping=0.0, angularDamping=0.0, physicsClientId=cid)
        pybullet.resetJointState(body, 0, 0.0, 1.0, physicsClientId=cid)
        pybullet.stepSimulation(physicsClientId=cid)
        assert pybullet.getJointState(body, 0, physicsClientId=cid)[1] == 1.0
        raw = pybullet.createMultiBody(
            baseMass=0.0,
            linkMasses=[1.0],
            linkCollisionShapeIndices=[-1],
            linkVisualShapeIndices=[-1],
            linkPositions=[[0, 0, 0]],
            linkOrientations=[[0, 0, 0, 1]],
            linkInertialFramePositions=[[0, 0, 0]],
            linkInertialFrameOrientations=[[0, 0, 0, 1]],
            linkParentIndices=[0],
            linkJointTypes=[pybullet.JOINT_PRISMATIC],
            linkJointAxis=[[1, 0, 0]],
            physicsClientId=cid,
        )
        pybullet.changeDynamics(raw, -1, linearDamping=0.0, angularDamping=0.0, physicsClientId=cid)
        pybullet.resetJointState(raw, 0, 0.0, 1.0, physicsClientId=cid)
        pybullet.stepSimulation(physicsClientId=cid)
        assert abs(pybullet.getJointState(raw, 0, physicsClientId=cid)[1]) < 1e-9
    finally:
        pybullet.disconnect(cid)


# ---------------------------------------------------------------- the scenario registry
from dataclasses import replace as _replace  # noqa: E402

from impactbench.metrics import errors  # noqa: E402
from impactbench.registry import default_registry  # noqa: E402
from impactbench.scene import analytic  # noqa: E402

REGISTRY = default_registry()


@pytest.mark.parametrize("name", REGISTRY.names())
def test_registry_accurate_matches_bullets_model(engine: PybulletEngine, name: str) -> None:
    """Every scenario: the accurate replay against newton-lcp with Bullet's one
    friction coefficient (mu_static = mu), through the project's metrics."""
    scene = REGISTRY.scenario(name)
    model = analytic(_replace(scene, mu_static=None), law="newton-lcp")
    replay = engine.replay(scene, engine.presets()["accurate"])
    err = errors(model, replay)
    assert err.velocity <= TOLERANCES[("pybullet", "accurate", model.outcome.regime, "newton-lcp")]
    assert err.regime_match
    assert err.impulse_normal is not None and abs(err.impulse_normal) <= 1e-12
    if scene.mu_static is not None and scene.mu_static != scene.mu:
        assert any("mu_static" in n for n in replay.notes)


def test_cone_friction_loses_cylinder_pair_friction(engine: PybulletEngine) -> None:
    """Measured: two cylinders meeting obliquely (normal 30 deg from vertical,
    GJK/EPA contact) with enableConeFriction = 1 (PyBullet's default) report the
    whole friction mu*I_N along the out-of-plane direction, which no joint can
    take: the in-plane friction impulse is ~1e-6 instead of mu*I_N = 0.026 N*s.
    Pyramid friction (0) restores it up to the GJK normal error; spheres
    (diskAsSphere) make it exact."""
    scene = REGISTRY.scenario("disk-disk-oblique-slide")
    model = analytic(scene, law="newton-lcp")
    d = engine.presets()["default"]
    cone = engine.replay(scene, Settings(dt=d.dt, iterations=d.iterations, params={**NO_DAMPING, "contactSlop": 0.0}))
    assert abs(cone.impulse_tangent) < 1e-3 * model.outcome.I_F
    assert any("line of centres" in n for n in cone.notes)
    pyramid = engine.replay(
        scene,
        Settings(dt=d.dt, iterations=d.iterations, params={**NO_DAMPING, "contactSlop": 0.0, "enableConeFriction": 0}),
    )
    assert pyramid.impulse_tangent == pytest.approx(model.outcome.I_F, rel=5e-3)
    accurate = engine.replay(scene, engine.presets()["accurate"])
    assert accurate.impulse_tangent == pytest.approx(model.outcome.I_F, rel=1e-12)


def test_second_contact_is_noted(engine: PybulletEngine) -> None:
    """A small fast-spinning box (registry 'box-corner-measured-like', omega
    after impact 53 rad/s) turns its next corner onto the ground within the
    default 1/240 s steps: the replay includes a second impact and says so."""
    scene = REGISTRY.scenario("box-corner-measured-like")
    replay = engine.replay(scene)
    assert any("second contact" in n for n in replay.notes)
    accurate = engine.replay(scene, engine.presets()["accurate"])
    assert not any("second contact" in n for n in accurate.notes)


def test_tunnelling_raises(engine: PybulletEngine) -> None:
    """A 1 cm sphere 5 cm above a 2 mm rod (beyond contactBreakingThreshold
    0.02 m, so no speculative contact) at 100 m/s moves 0.42 m per 1/240 s
    step: it passes through the rod without a contact (no CCD)."""
    sphere = SceneBody(Disk(0.01, "sphere"), 0.1, (0.0, 0.001 + 0.01 + 0.05), 0.0, (0.0, -100.0), 0.0)
    thin = SceneBody(Rod(1.0, 0.002), 1.0, (0.0, 0.0), 0.0, (0.0, 0.0), 0.0)
    with pytest.raises(EngineError, match="tunnelling"):
        engine.replay(Scene("through", (sphere, thin), 0.5, 0.3))


def test_invalid_scene_is_rejected(engine: PybulletEngine) -> None:
    with pytest.raises(ValueError, match="e must be in"):
        engine.replay(Scene("bad", ball(0.0, -2.0, 0.0).bodies, 1.5, 0.3))


def test_max_joint_velocity_clamps(engine: PybulletEngine) -> None:
    """btMultiBody clamps joint velocities at maxJointVelocity (100 by
    default): a frictionless sphere spinning at 150 rad/s leaves at 100."""
    scene = ball(0.0, -2.0, 150.0, e=0.5, mu=0.0)
    default = engine.replay(scene, default_without(**NO_DAMPING))
    assert default.bodies[0].omega == pytest.approx(100.0, abs=1e-9)
    assert any("maxJointVelocity 100" in n for n in default.notes)
    accurate = engine.replay(scene, engine.presets()["accurate"])
    assert accurate.bodies[0].omega == pytest.approx(150.0, abs=1e-9)


# ---------------------------------------------------------------- harness reuse and deferred checks
def _replay_fields(replay) -> tuple:  # type: ignore[no-untyped-def]
    """Everything a replay reports except the wall times."""
    return (
        replay.bodies,
        replay.impulse_normal,
        replay.impulse_tangent,
        tuple(replay.slip),
        replay.regime,
        replay.max_penetration,
        replay.steps,
        replay.notes,
    )


def test_changed_settings_and_scenes_are_not_taken_from_the_cache(engine: PybulletEngine) -> None:
    """The caches are keyed by object, and equal values give equal answers:
    a bad Settings object keeps raising; an equal, new Settings object and
    a scene with other material give their own answers (e = 0.8 bounces
    higher than e = 0.2 in the same world)."""
    bad = Settings(params={"contactSlop": math.nan})
    for _ in range(2):
        with pytest.raises(ValueError, match="contactSlop"):
            engine.replay(SCENES["ball-slide"], bad)
    d = engine.presets()["default"]
    again = Settings(dt=d.dt, iterations=d.iterations, max_steps=d.max_steps, params={}, preset="default")
    assert _replay_fields(engine.replay(SCENES["ball-slide"], again)) == _replay_fields(
        engine.replay(SCENES["ball-slide"], d)
    )
    low = engine.replay(ball(0.0, -2.0, 0.0, e=0.2), d).bodies[0].v
    high = engine.replay(ball(0.0, -2.0, 0.0, e=0.8), d).bodies[0].v
    assert high > low > 0


def test_tunnelling_names_the_first_step(engine: PybulletEngine) -> None:
    """The check runs on every step, so the error names the first step that
    fails it. The sphere of test_tunnelling_raises starts at a gap of 0.05 m above a rod
    whose surface reaches 0.501 m from its cg; the adapter calls it tunnelling
    once body 1 moved more than gap + 0.01 + 0.501 = 0.561 m along the normal.
    At 100 m/s a 1/240 s step moves it 0.417 m (gravity adds 7e-4 m per
    step), so step 2 (0.834 m) is the first: the message says so."""
    sphere = SceneBody(Disk(0.01, "sphere"), 0.1, (0.0, 0.001 + 0.01 + 0.05), 0.0, (0.0, -100.0), 0.0)
    thin = SceneBody(Rod(1.0, 0.002), 1.0, (0.0, 0.0), 0.0, (0.0, 0.0), 0.0)
    with pytest.raises(EngineError, match="tunnelling: body 0 passed through body 1 after 2 steps"):
        engine.replay(Scene("through", (sphere, thin), 0.5, 0.3))


def test_long_replay_keeps_the_clamp_note(engine: PybulletEngine) -> None:
    """The clamp check runs on every step of a long replay, too. A
    frictionless sphere spinning at 150 rad/s 5 cm above the ground with
    dt = 1e-4 s falls for 0.05/2/1e-4 = 250 steps; btMultiBody clamps its
    spin at maxJointVelocity 100 from the first step, and the replay says so."""
    d = engine.presets()["default"]
    fine = Settings(dt=1e-4, iterations=d.iterations, max_steps=5000, params=d.params)
    body = SceneBody(Disk(0.1, "sphere"), 1.0, (0.0, 0.15), 0.0, (0.0, -2.0), 150.0)
    replay = engine.replay(ground_scene(body, 0.5, 0.0), fine)
    assert replay.steps >= 250
    assert any("maxJointVelocity 100" in n for n in replay.notes)
    assert replay.bodies[0].omega <= 100.0


def test_set_states_read_back_exactly(engine: PybulletEngine) -> None:
    """The stepping loop starts from the states it just set instead of reading
    them: PyBullet keeps joint positions and velocities in double precision,
    so arbitrary values come back bit for bit."""
    scene = SCENES["two-cylinders"]
    world = built(engine, scene)
    states = [
        (0.1234567890123, 1.0 / 3.0, math.pi * 1e-7, -2.0 / 7.0, 1e-300, 5.0 / 3.0),
        (-1.0 / 9.0, 2.5e-9, -0.7, 0.3, -1.0 / 11.0, 7.0),
    ]
    engine._set_states(world, states)
    assert [engine._read(world, k) for k in range(2)] == states


# ---------------------------------------------------------------- spare connections
ODD = Settings(
    dt=1e-2,
    iterations=7,
    max_steps=400,
    params={
        "numSubSteps": 3,
        "contactSlop": 1e-3,
        "erp": 0.5,
        "contactERP": 0.5,
        "frictionERP": 0.5,
        "globalCFM": 1e-3,
        "enableConeFriction": 0,
        "restitutionVelocityThreshold": 2.0,
        "useSplitImpulse": 0,
        "solverResidualThreshold": 1e-3,
        "linearDamping": 0.5,
        "diskAsSphere": True,
    },
)
"""A world unlike any preset's: every engine parameter the adapter passes that a run may set."""


def _on_a_new_connection(engine: PybulletEngine, scene: Scene, settings: Settings):  # type: ignore[no-untyped-def]
    PybulletEngine.clear_cache()
    close_spares()
    return engine.replay(scene, settings)


@pytest.mark.parametrize("name", ["ball-slide", "rod-slide-reverse", "box-stick", "two-cylinders"])
@pytest.mark.parametrize("preset", ["default", "accurate"])
def test_a_spare_connection_replays_as_a_new_connection(engine: PybulletEngine, name: str, preset: str) -> None:
    """A world built on a spare connection (the world before it released, with other parameters:
    :data:`ODD`) gives the replay a new connection gives, bit for bit, and reports the same
    engine parameters as a new connection."""
    settings = engine.presets()[preset]
    expected = _on_a_new_connection(engine, SCENES[name], settings)
    new = pybullet.connect(pybullet.DIRECT)
    fresh_parameters = pybullet.getPhysicsEngineParameters(physicsClientId=new)
    pybullet.disconnect(new)

    _on_a_new_connection(engine, SCENES["rod-spin"], ODD)
    PybulletEngine.clear_cache()  # the ODD world's connection becomes the only spare
    (spare,) = pybullet_engine._spare
    assert pybullet.getPhysicsEngineParameters(physicsClientId=spare) == fresh_parameters
    again = engine.replay(SCENES[name], settings)
    ((world, _),) = PybulletEngine._worlds.values()
    assert world.client == spare, "the replay's world was built on the spare connection"
    assert _replay_fields(again) == _replay_fields(expected)


def test_spare_connections_are_kept_up_to_the_limit_and_closed() -> None:
    """Released connections beyond :data:`SPARE_CONNECTIONS` are disconnected; ``close``
    disconnects the spares."""
    close_spares()
    clients = [pybullet_engine.connect() for _ in range(pybullet_engine.SPARE_CONNECTIONS + 1)]
    for client in clients:
        pybullet_engine.disconnect(client)
    assert pybullet_engine._spare == clients[: pybullet_engine.SPARE_CONNECTIONS]
    assert not pybullet.isConnected(clients[-1])
    PybulletEngine.close()
    assert not pybullet_engine._spare and not any(pybullet.isConnected(c) for c in clients)
