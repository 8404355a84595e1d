"""MuJoCo adapter against the analytic solver, and each MuJoCo distortion made visible.

Truth: ``impactbench.solve`` for a free body on the ground (body 1 = the free
body, x1/y1 from the pose of its lowest point). Errors are
``max(|du|, |dv|, k*|domega|) / C0``: velocity errors as a fraction of the
approach speed (k = radius of gyration).
"""

from __future__ import annotations

import itertools
import math
from dataclasses import replace

import mujoco
import numpy as np
import pytest

import impactbench as ib
from impactbench.engines import EngineError, Settings, get_engine
from impactbench.engines.mujoco_engine import (
    MujocoEngine,
    calibrated_dampratio,
    continuous_dampratio,
    mjcf,
)
from impactbench.metrics import errors
from impactbench.registry import scenarios
from impactbench.scene import (
    Box,
    Disk,
    Ground,
    Rod,
    Scene,
    SceneBody,
    analytic,
    contact,
    contact_velocity,
    radius_of_gyration,
)

# Tolerance table (same numbers in docs/engines/mujoco.md): (preset, regime) ->
# largest error / C0 against newton-lcp (the engine's own model) and against
# Routh-Poisson (physics). "convex" is the convex-contact closed form of
# test_floating_while_sliding. Measured sizes are in the doc.
TOLERANCES: dict[tuple[str, str], dict[str, float]] = {
    # one-step recipe, elliptic cone, margin 1e-6, regularisation x1e-3: measured <= 1.1e-7
    ("accurate", "sticking"): {"newton-lcp": 1e-6, "poisson": 1e-6},
    # Routh-Poisson reverses mid-impact where newton-lcp sticks: measured 0.0126 (rod 0.7 rad)
    ("accurate", "sticking-vs-reversal"): {"newton-lcp": 1e-6, "poisson": 0.02},
    # sliding: the convex model's floating; against its closed form measured <= 1e-7,
    # against newton-lcp measured 0.325 (sphere S0 = 3 C0) and 0.10 (rod)
    ("accurate", "sliding"): {"convex": 1e-6, "newton-lcp": 0.35},
    # two free cylinders: MuJoCo's convex collider (not an analytic pair) leaves the
    # normal ~2e-6 rad off even at ccd_tolerance 1e-12: measured 2.5e-6 and 4.7e-6
    ("accurate", "sliding-convex-collider"): {"convex": 1e-5},
    # default: e is ignored; the head-on bounce has e_eff in this band (measured 0.136)
    # and the error against newton-lcp is |e - e_eff| of C0
    ("default", "head-on"): {"e_min": 0.10, "e_max": 0.16, "newton-lcp-minus-e-gap": 1e-9},
}

ENGINE = MujocoEngine()
ACCURATE = ENGINE.presets()["accurate"]
DEFAULT = ENGINE.presets()["default"]


def with_params(settings: Settings, **params: object) -> Settings:
    return Settings(
        dt=settings.dt,
        iterations=settings.iterations,
        max_steps=settings.max_steps,
        params={**settings.params, **params},
    )


def disk(
    u: float,
    v: float,
    w: float,
    *,
    e: float = 0.5,
    mu: float = 0.3,
    solid: str = "sphere",
    r: float = 0.1,
) -> Scene:
    return Scene(
        "disk",
        (SceneBody(Disk(r, solid), 1.0, (0.0, r), 0.0, (u, v), w), SceneBody(Ground())),
        e,
        mu,
    )  # type: ignore[arg-type]


def rod(
    theta: float,
    u: float,
    v: float,
    w: float,
    *,
    e: float = 0.5,
    mu: float = 0.3,
    L: float = 1.0,
    t: float = 0.02,
) -> Scene:
    """A rod whose lower cap touches the ground at x = 0 (cap centre at (0, t/2))."""
    c = (L / 2 * math.cos(theta), L / 2 * math.sin(theta) + t / 2)
    return Scene("rod", (SceneBody(Rod(L, t), 1.0, c, theta, (u, v), w), SceneBody(Ground())), e, mu)


def box(
    theta: float,
    u: float,
    v: float,
    w: float,
    *,
    e: float = 0.5,
    mu: float = 1.0,
    W: float = 0.4,
    H: float = 0.2,
) -> Scene:
    """A box standing on its lowest corner at the origin."""
    corners = [(sx * W / 2, sy * H / 2) for sx in (-1, 1) for sy in (-1, 1)]
    rot = [(x * math.cos(theta) - y * math.sin(theta), x * math.sin(theta) + y * math.cos(theta)) for x, y in corners]
    low = min(rot, key=lambda p: p[1])
    c = (-low[0], -low[1])
    return Scene("box", (SceneBody(Box(W, H), 2.0, c, theta, (u, v), w), SceneBody(Ground())), e, mu)


def contact_point(body: SceneBody) -> tuple[float, float]:
    """Lowest point of the free body (the scenes above put it on y = 0)."""
    cx, cy = body.position
    th = body.angle
    shape = body.shape
    if isinstance(shape, Disk):
        return cx, cy - shape.radius
    if isinstance(shape, Rod):
        ends = [(cx + s * shape.length / 2 * math.cos(th), cy + s * shape.length / 2 * math.sin(th)) for s in (-1, 1)]
        x, y = min(ends, key=lambda p: p[1])
        return x, y - shape.thickness / 2
    if isinstance(shape, Box):
        pts = [
            (cx + x * math.cos(th) - y * math.sin(th), cy + x * math.sin(th) + y * math.cos(th))
            for x in (-shape.width / 2, shape.width / 2)
            for y in (-shape.height / 2, shape.height / 2)
        ]
        return min(pts, key=lambda p: p[1])
    raise TypeError(shape)


def truth_body(scene: Scene) -> ib.Body:
    b = scene.bodies[0]
    px, py = contact_point(b)
    return ib.Body(
        b.mass,
        radius_of_gyration(b),
        b.position[0] - px,
        b.position[1] - py,
        b.velocity[0],
        b.velocity[1],
        b.omega,
    )


def truth(scene: Scene, law: str) -> ib.Outcome:
    return ib.solve(truth_body(scene), ib.Body.fixed(), e=scene.e, mu=scene.mu, law=law)  # type: ignore[arg-type]


def error(scene: Scene, replay: object, u: float, v: float, w: float) -> float:
    b = replay.bodies[0]  # type: ignore[attr-defined]
    k = radius_of_gyration(scene.bodies[0])
    C0 = truth(scene, "newton-lcp").C0
    return max(abs(b.u - u), abs(b.v - v), k * abs(b.omega - w)) / C0


def error_vs(scene: Scene, replay: object, law: str) -> float:
    o = truth(scene, law)
    return error(scene, replay, o.body1.u, o.body1.v, o.body1.omega)


STICKING = {
    "sphere-head-on": disk(0.0, -1.0, 0.0),
    "sphere-spin-stick": disk(1.0, -1.0, 0.0),
    "cylinder-stick": disk(1.0, -1.0, 0.0, solid="cylinder"),
    "rod-40deg-stick": rod(0.7, 0.0, -1.0, 0.0, mu=0.8),
    "box-corner-stick": box(0.5, 0.0, -1.0, 0.0, mu=1.0),
}
SLIDING = {
    "sphere-slide": disk(3.0, -1.0, 0.0),
    "sphere-backspin-slide": disk(1.0, -1.0, -30.0),
    "rod-17deg-slide": rod(0.3, 0.5, -1.0, 0.0),
    "rod-40deg-slide": rod(0.7, -1.0, -1.0, 0.0),
}


def test_engine_protocol_and_presets() -> None:
    engine = get_engine("mujoco")
    assert engine.name == "mujoco"
    assert engine.version == mujoco.__version__
    presets = engine.presets()
    assert {"default", "accurate"} <= set(presets)
    assert presets["default"].dt == 0.002  # MuJoCo's default timestep (mjOption.timestep)
    assert presets["default"].params == {}


def test_a_bad_param_value_is_rejected_naming_it() -> None:
    with pytest.raises(ValueError, match="cone"):
        ENGINE.replay(disk(0.0, -1.0, 0.0), with_params(DEFAULT, cone="round"))


def test_mjcf_has_planar_joints_no_gravity_and_one_pair() -> None:
    model = mujoco.MjModel.from_xml_string(mjcf(rod(0.7, 0.0, -1.0, 0.0), DEFAULT))
    assert model.nv == 3 and model.njnt == 3  # slide x, slide z, hinge: not a free joint
    assert list(model.jnt_type) == [
        mujoco.mjtJoint.mjJNT_SLIDE,
        mujoco.mjtJoint.mjJNT_SLIDE,
        mujoco.mjtJoint.mjJNT_HINGE,
    ]
    assert np.all(model.opt.gravity == 0.0)
    assert model.npair == 1 and model.nexclude == 0
    assert np.all(model.geom_contype == 0) and np.all(model.geom_conaffinity == 0)
    # inertia about the hinge axis is m k**2 (explicit diaginertia)
    k = radius_of_gyration(rod(0.7, 0.0, -1.0, 0.0).bodies[0])
    assert model.body_inertia[1, 1] == pytest.approx(1.0 * k * k, rel=1e-12)
    g = mujoco.MjModel.from_xml_string(mjcf(Scene("g", rod(0.7, 0, -1, 0).bodies, 0.5, 0.3, gravity=9.81), DEFAULT))
    assert g.opt.gravity[2] == -9.81


def test_rotation_sign_scene_ccw_is_hinge_positive() -> None:
    """Scene angle theta puts the rod's +x end at (L/2 cos, L/2 sin) in (x, y) = world (x, z);
    a positive (CCW) omega moves that end towards +z at speed omega*L/2*cos(theta)."""
    scene = rod(0.7, 0.0, 0.0, 2.0)
    model = mujoco.MjModel.from_xml_string(mjcf(scene, DEFAULT))
    data = mujoco.MjData(model)
    b = scene.bodies[0]
    data.qpos[:] = (*b.position, b.angle)
    data.qvel[:] = (0.0, 0.0, b.omega)
    mujoco.mj_forward(model, data)
    gid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "g0")
    axis = data.geom_xmat[gid].reshape(3, 3)[:, 2]  # capsule axis (fromto along local x)
    assert abs(axis[1]) < 1e-12
    assert abs(abs(axis[0]) - math.cos(0.7)) < 1e-12 and abs(abs(axis[2]) - math.sin(0.7)) < 1e-12
    assert np.sign(axis[0]) == np.sign(axis[2])  # tilted up to the right: CCW
    vel = np.zeros(6)
    mujoco.mj_objectVelocity(model, data, mujoco.mjtObj.mjOBJ_BODY, 1, vel, 0)
    omega_world = vel[0:3]
    assert omega_world == pytest.approx([0.0, -2.0, 0.0], abs=1e-12)  # CCW in x-z is about -y
    end = np.array([b.position[0] + 0.5 * math.cos(0.7), 0.0, b.position[1] + 0.5 * math.sin(0.7)])
    v_end = np.cross(omega_world, end - data.xipos[1])
    assert v_end[2] == pytest.approx(2.0 * 0.5 * math.cos(0.7), rel=1e-12)
    assert v_end[0] == pytest.approx(-2.0 * 0.5 * math.sin(0.7), rel=1e-12)


@pytest.mark.parametrize("name", sorted(STICKING))
def test_accurate_sticking_matches_newton_lcp_and_poisson(name: str) -> None:
    scene = STICKING[name]
    rep = ENGINE.replay(scene, ACCURATE)
    tol = TOLERANCES[("accurate", "sticking")]
    assert truth(scene, "newton-lcp").regime == "sticking"
    assert rep.regime == "sticking"
    assert error_vs(scene, rep, "newton-lcp") < tol["newton-lcp"]
    assert error_vs(scene, rep, "poisson") < tol["poisson"]
    o = truth(scene, "newton-lcp")
    assert abs(rep.impulse_normal - o.I_N) < tol["newton-lcp"] * o.C0 * scene.bodies[0].mass
    assert abs(rep.impulse_tangent - o.I_F) < tol["newton-lcp"] * o.C0 * scene.bodies[0].mass
    assert rep.slip[0] == pytest.approx(o.S0, abs=1e-12)
    if isinstance(scene.bodies[0].shape, Box) or scene.bodies[0].shape == Disk(0.1, "cylinder"):
        # cylinder-plane and box-corner-plane give several contacts along the depth:
        # their force split is ill-posed (mj_contactForce summed: I_N 2.466 vs 1.5)
        assert len(rep.notes) == 1 and "coincident contacts" in rep.notes[0]
    else:
        assert rep.notes == ()


def test_accurate_reversal_scene_is_the_engines_model_not_routh() -> None:
    """Rod at 0.7 rad, u = 1: Routh-Poisson slides, stops and reverses; the
    one-step engine sticks. Model error (vs Poisson) recorded, solver error tiny."""
    scene = rod(0.7, 1.0, -1.0, 0.0)
    assert truth(scene, "poisson").regime == "reversal"
    rep = ENGINE.replay(scene, ACCURATE)
    tol = TOLERANCES[("accurate", "sticking-vs-reversal")]
    assert error_vs(scene, rep, "newton-lcp") < tol["newton-lcp"]
    err = error_vs(scene, rep, "poisson")
    assert 1e-3 < err < tol["poisson"]


def convex_sliding(scene: Scene) -> tuple[float, float, float]:
    """Post-impact velocities of MuJoCo's convex contact when the contact slides.

    MuJoCo's soft convex model (no complementarity between normal velocity and
    force) gives, for a sliding contact at the cone boundary, a separating
    normal velocity increased by mu*|S_end| on top of the Newton target:
    C_end = -(e*C0 + mu*|S_end|), with I_F = sigma*I_N, sigma = mu*sign(S).
    With eqs. 11-12: S_end = S0 - (a*sigma + c)*I_N and
    C_end = C0 - (c*sigma + b)*I_N; for S_end of the sign of S0 this is
    linear in I_N: C0 - (c*sigma + b)*I_N = -e*C0 - mu*s*(S0 - (a*sigma + c)*I_N).
    """
    b1 = truth_body(scene)
    o = ib.solve(b1, ib.Body.fixed(), e=scene.e, mu=scene.mu, law="newton-lcp")
    s = math.copysign(1.0, o.S0)
    sigma = scene.mu * s
    a, b, c, S0, C0, mu = o.a, o.b, o.c, o.S0, o.C0, scene.mu
    I_N = ((1 + scene.e) * C0 + mu * s * S0) / ((c * sigma + b) + mu * s * (a * sigma + c))
    I_F = sigma * I_N
    k2 = b1.k**2
    u = b1.u - I_F / b1.mass
    v = b1.v + I_N / b1.mass
    w = b1.omega + (-I_F * b1.y - I_N * b1.x) / (b1.mass * k2)
    return u, v, w


@pytest.mark.parametrize("name", sorted(SLIDING))
def test_floating_while_sliding(name: str) -> None:
    """One-step recipe on a sliding contact: the normal velocity exceeds the
    Newton value e*C0 by mu*|S_end| (the convex model's floating); the closed
    form above matches, newton-lcp does not."""
    scene = SLIDING[name]
    rep = ENGINE.replay(scene, ACCURATE)
    tol = TOLERANCES[("accurate", "sliding")]
    assert rep.regime == "sliding"
    u, v, w = convex_sliding(scene)
    assert error(scene, rep, u, v, w) < tol["convex"]
    o = truth(scene, "newton-lcp")
    lcp_err = error_vs(scene, rep, "newton-lcp")
    assert 1e-3 < lcp_err < tol["newton-lcp"]
    # normal separation speed of the contact point: v - omega*x1 (eq. 10 sign)
    b = rep.bodies[0]
    x1 = truth_body(scene).x
    extra = (b.v - b.omega * x1) - scene.e * o.C0
    assert extra == pytest.approx(scene.mu * abs(rep.slip[-1]), rel=1e-5)
    assert any("floats while sliding" in n for n in rep.notes)


@pytest.mark.parametrize(
    ("cone", "solver", "impratio"),
    list(itertools.product(("elliptic", "pyramidal"), ("Newton", "CG", "PGS"), (1.0, 100.0))),
)
def test_floating_survives_every_cone_solver_impratio(cone: str, solver: str, impratio: float) -> None:
    """No cone, solver or impratio removes the spurious normal velocity (measured:
    elliptic +0.325 m/s = mu*|S_end|, pyramidal +0.667 m/s, for C0 = 1 m/s).
    PGS runs with MuJoCo's own body weights (it refuses the scaled ones)."""
    scene = SLIDING["sphere-slide"]
    weights = {"invweight_scale": 1.0} if solver == "PGS" else {}
    rep = ENGINE.replay(scene, with_params(ACCURATE, cone=cone, solver=solver, impratio=impratio, **weights))
    extra = rep.bodies[0].v - scene.e * 1.0
    assert extra > 0.9 * scene.mu * abs(rep.slip[-1])
    assert extra > 0.3


def test_pgs_refuses_scaled_body_weights() -> None:
    """Scaled ``body_invweight0`` with PGS, an elliptic cone and impratio 100
    applied no friction at all to the sliding sphere (u' = 3.000000, measured
    with MuJoCo 4.0.1); with MuJoCo's own weights the same settings give
    u' = 2.4525, the value of Newton and CG. The adapter refuses the scaling
    with PGS, naming the key."""
    scene = SLIDING["sphere-slide"]
    with pytest.raises(ValueError, match="invweight_scale"):
        ENGINE.replay(scene, with_params(ACCURATE, solver="PGS", impratio=100.0))
    own = ENGINE.replay(scene, with_params(ACCURATE, solver="PGS", impratio=100.0, invweight_scale=1.0))
    newton = ENGINE.replay(scene, ACCURATE)
    assert own.bodies[0].u == pytest.approx(2.4525, abs=1e-4)
    assert own.bodies[0].u == pytest.approx(newton.bodies[0].u, abs=1e-4)


@pytest.mark.parametrize("e", [0.2, 0.9])
def test_default_preset_ignores_e(e: float) -> None:
    """Out of the box (solref 0.02 1, solimp 0.9 0.95 ...) a head-on bounce has
    e of about 0.13 whatever e the scene asks (brief: 'about 0.13')."""
    rep = ENGINE.replay(disk(0.0, -1.0, 0.0, e=e), DEFAULT)
    e_eff = rep.bodies[0].v / 1.0
    tol = TOLERANCES[("default", "head-on")]
    assert tol["e_min"] < e_eff < tol["e_max"]
    assert abs(e_eff - e) > 0.05
    assert any("no restitution coefficient" in n for n in rep.notes)
    other = ENGINE.replay(disk(0.0, -1.0, 0.0, e=0.5), DEFAULT)
    assert other.bodies[0].v == pytest.approx(e_eff, abs=1e-12)
    accurate = ENGINE.replay(disk(0.0, -1.0, 0.0, e=e), ACCURATE)
    assert accurate.bodies[0].v == pytest.approx(e, abs=1e-6)
    gap = error_vs(disk(0.0, -1.0, 0.0, e=e), rep, "newton-lcp") - abs(e - e_eff)
    assert abs(gap) < tol["newton-lcp-minus-e-gap"]


def test_pyramidal_cone_ignores_solreffriction() -> None:
    """Sphere u = 1 (sticks under newton-lcp). With the one-step solreffriction
    (damping dmax/dt) an elliptic cone stops the slip; a pyramidal cone uses the
    normal solref damping (1 + e)*dmax/dt on its edges, so the slip reverses to
    -e*S0, and changing solreffriction changes nothing."""
    scene = STICKING["sphere-spin-stick"]
    ell = ENGINE.replay(scene, ACCURATE)
    pyr = ENGINE.replay(scene, with_params(ACCURATE, cone="pyramidal"))
    pyr2 = ENGINE.replay(scene, with_params(ACCURATE, cone="pyramidal", solreffriction=(-1e-9, -123.0)))
    assert abs(ell.slip[-1]) < 1e-6
    assert pyr.slip[-1] == pytest.approx(-scene.e * pyr.slip[0], abs=1e-3)
    assert pyr.regime == "reversal"
    assert pyr2.bodies[0] == pyr.bodies[0]
    assert any("pyramidal cone" in n for n in pyr.notes)


def test_solreffriction_exists_only_on_pairs() -> None:
    """MJCF schema: solreffriction is an attribute of contact/pair, not of geom."""
    with pytest.raises(ValueError, match="solreffriction"):
        mujoco.MjModel.from_xml_string(
            '<mujoco><worldbody><geom type="sphere" size="1" solreffriction="0.01 1"/></worldbody></mujoco>'
        )
    model = mujoco.MjModel.from_xml_string(mjcf(disk(1.0, -1.0, 0.0), ACCURATE))
    assert model.pair_solreffriction[0, 1] < 0  # the one-step damping, direct form


def test_geom_friction_combines_by_max_and_pair_overrides() -> None:
    """MuJoCo docs (Contact parameters): with equal priority the contact friction
    is the element-wise max of the two geoms'; an explicit pair sets its own."""
    xml = """<mujoco><worldbody><geom type="plane" size="1 1 1" friction="0.2 0.005 0.0001"/>
    <body pos="0 0 0.099"><freejoint/><geom type="sphere" size="0.1" friction="0.5 0.005 0.0001"/></body>
    </worldbody></mujoco>"""
    model = mujoco.MjModel.from_xml_string(xml)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    assert data.ncon == 1 and data.contact[0].friction[0] == pytest.approx(0.5)
    pair = mujoco.MjModel.from_xml_string(mjcf(disk(1.0, -1.0, 0.0, mu=0.37), DEFAULT))
    assert pair.pair_friction[0, 0] == pytest.approx(0.37)


def test_zero_distance_contact_acts_one_step_late() -> None:
    """Touching at exactly zero distance with margin 0: no constraint in step 1,
    the impulse acts on a pose moved by one step, an error O(dt) (halves with dt);
    the accurate preset's 1e-6 m margin removes it."""
    scene = rod(0.7, 0.0, -1.0, 1.0, mu=0.8)
    errs = []
    for dt in (5e-4, 2.5e-4):
        rep = ENGINE.replay(scene, Settings(dt=dt, iterations=100, params={**ACCURATE.params, "margin": 0.0}))
        assert any("first contact constraint at step 2" in n for n in rep.notes)
        errs.append(error_vs(scene, rep, "newton-lcp"))
    assert errs[0] > 1e-5
    assert errs[1] / errs[0] == pytest.approx(0.5, abs=0.05)
    rep = ENGINE.replay(scene, ACCURATE)
    assert not rep.notes
    assert error_vs(scene, rep, "newton-lcp") < TOLERANCES[("accurate", "sticking")]["newton-lcp"]


def test_continuous_dampratio_inverts_the_closed_form() -> None:
    """e = exp(-zeta*pi/sqrt(1 - zeta**2)) (linear spring-damper, continuous time)."""
    for e in (0.1, 0.5, 0.9):
        z = continuous_dampratio(e)
        assert math.exp(-z * math.pi / math.sqrt(1 - z * z)) == pytest.approx(e, rel=1e-12)


@pytest.mark.parametrize("dt", [1e-4, 5e-4])
def test_compliant_calibration_reproduces_e(dt: float) -> None:
    """Calibrated per time step, the compliant contact bounces a sphere with the
    asked e; the calibration differs from the continuous formula and between time steps."""
    e, tc = 0.5, 2e-3
    scene = disk(0.0, -1.0, 0.0, e=e)
    settings = Settings(
        dt=dt,
        iterations=100,
        max_steps=20000,
        params={
            "restitution": "compliant",
            "timeconst": tc,
            "cone": "elliptic",
            "tolerance": 1e-12,
            "invweight_scale": 1e-3,
        },
    )
    rep = ENGINE.replay(scene, settings)
    assert rep.bodies[0].v == pytest.approx(e, abs=1e-6)
    assert len(rep.slip) - 1 >= 2  # steps in contact: spread over several, unlike the one-step recipe
    zeta = calibrated_dampratio(e, dt, tc)
    assert abs(zeta - continuous_dampratio(e)) > 1e-3
    # the continuous-limit damping ratio gives another e at this time step
    raw = ENGINE.replay(scene, with_params(settings, solref=(tc, continuous_dampratio(e))))
    assert abs(raw.bodies[0].v - e) > 1e-3


def test_compliant_calibration_depends_on_dt() -> None:
    assert abs(calibrated_dampratio(0.5, 1e-4, 2e-3) - calibrated_dampratio(0.5, 5e-4, 2e-3)) > 1e-3


def test_two_free_spheres_body_one_is_listed_first() -> None:
    """Two free spheres, centres on a vertical line, the lower listed first: as in
    impactbench.scene.contact, body 1 is bodies[0] and the normal points into it
    (-y here), so the seed's frame is the world turned by pi. Truth: solve with
    x1 = x2 = 0, y1 = r2 (lower sphere), y2 = r1, velocities rotated by pi."""
    r_low, r_up = 0.15, 0.1
    lower = SceneBody(Disk(r_low, "sphere"), 3.0, (0.0, 0.0), 0.0, (0.0, 0.5), 4.0)
    upper = SceneBody(Disk(r_up, "sphere"), 1.0, (0.0, r_low + r_up), 0.0, (0.5, -1.0), 0.0)
    scene = Scene("two", (lower, upper), 0.6, 0.5)
    rep = ENGINE.replay(scene, ACCURATE)
    b1 = ib.Body(3.0, radius_of_gyration(lower), 0.0, r_low, -0.0, -0.5, 4.0)
    b2 = ib.Body(1.0, radius_of_gyration(upper), 0.0, r_up, -0.5, 1.0, 0.0)
    o = ib.solve(b1, b2, e=0.6, mu=0.5, law="newton-lcp")
    assert o.regime == "sticking"
    tol = TOLERANCES[("accurate", "sticking")]["newton-lcp"] * o.C0
    for got, want in ((rep.bodies[0], o.body1), (rep.bodies[1], o.body2)):
        assert abs(got.u + want.u) < tol and abs(got.v + want.v) < tol  # frame turned by pi
        assert abs(got.omega - want.omega) * 0.15 < tol
    assert rep.impulse_normal == pytest.approx(o.I_N, abs=tol)
    assert rep.impulse_tangent == pytest.approx(o.I_F, abs=tol)


def contact_force_impulse(scene: Scene, settings: Settings, steps: int) -> float:
    """Sum over steps of mj_contactForce (contact frame, normal first) times dt, normal part."""
    model = mujoco.MjModel.from_xml_string(mjcf(scene, settings))
    scale = settings.params.get("invweight_scale", 1.0)
    model.body_invweight0[1:] *= scale
    data = mujoco.MjData(model)
    b = scene.bodies[0]
    data.qpos[:] = (*b.position, b.angle)
    data.qvel[:] = (*b.velocity, b.omega)
    force = np.zeros(6)
    total = 0.0
    for _ in range(steps):
        mujoco.mj_step(model, data)
        for j in range(data.ncon):
            mujoco.mj_contactForce(model, data, j, force)
            total += force[0] * settings.dt
    return total


def test_contact_force_agrees_with_momentum_for_one_contact() -> None:
    """Sphere, default contact softness: summed mj_contactForce*dt equals the reported
    I_N (the momentum change) to the solver tolerance. With MuJoCo's default
    tolerance 1e-8 the Newton solver stops early and efc_force, computed from that
    qacc, differs by a measured 1.5e-6 relative; at tolerance 1e-12 by < 1e-9."""
    scene = disk(1.0, -1.0, 0.0)
    rep = ENGINE.replay(scene, DEFAULT)
    assert contact_force_impulse(scene, DEFAULT, rep.steps) == pytest.approx(rep.impulse_normal, rel=1e-5)
    tight = with_params(DEFAULT, tolerance=1e-12)
    rep = ENGINE.replay(scene, tight)
    assert contact_force_impulse(scene, tight, rep.steps) == pytest.approx(rep.impulse_normal, rel=1e-9)


def test_contact_force_split_is_ill_posed_for_coincident_contacts() -> None:
    """Cylinder (several contacts along its depth), near-hard accurate preset: the
    adapter reports the momentum change (I_N = 1.5 = (1 + e)*m*C0 exactly for this
    sticking impact) whatever the split of the contact forces. The summed
    mj_contactForce disagrees with it in MuJoCo 4.0.1 (measured: off by more than
    0.1 N s, 2.466 vs 1.5); MuJoCo 3.3.5's cylinder-plane collider makes two
    contacts whose forces sum to 1.49999995 (measured), so the split is checked
    only from 4.0 on."""
    scene = STICKING["cylinder-stick"]
    rep = ENGINE.replay(scene, ACCURATE)
    assert rep.impulse_normal == pytest.approx(1.5, abs=1e-6)
    if int(mujoco.__version__.split(".")[0]) >= 4:
        assert abs(contact_force_impulse(scene, ACCURATE, rep.steps) - 1.5) > 0.1


def convex_outcome(b1: ib.Body, b2: ib.Body, e: float, mu: float) -> tuple[ib.Body, ib.Body]:
    """Post-impact bodies (contact frame) of the one-step recipe in MuJoCo's convex
    model: newton-lcp when it sticks; else sliding at I_F = mu*s*I_N, s the sign of
    the final slip, with C_end = -(e*C0 + mu*|S_end|) (the closed form of
    :func:`convex_sliding`, s tried as sign(S0) first, then reversed)."""
    o = ib.solve(b1, b2, e=e, mu=mu, law="newton-lcp")
    if o.regime == "sticking":
        return o.body1, o.body2
    a, b, c, S0, C0 = o.a, o.b, o.c, o.S0, o.C0
    first = math.copysign(1.0, S0) if S0 != 0 else 1.0
    for s in (first, -first):
        sigma = mu * s
        N = ((1 + e) * C0 + mu * s * S0) / ((c * sigma + b) + mu * s * (a * sigma + c))
        if N > 0 and s * (S0 - (a * sigma + c) * N) >= 0:
            break
    F = sigma * N

    def after(body: ib.Body, fx: float, fy: float, moment: float) -> ib.Body:
        if body.is_fixed:
            return body
        return body.with_velocity(
            body.u + fx / body.mass,
            body.v + fy / body.mass,
            body.omega + moment / (body.mass * body.k**2),
        )

    return (
        after(b1, -F, N, -F * b1.y - N * b1.x),
        after(b2, F, -N, N * b2.x - F * b2.y),
    )


REGISTRY = {scene.name: scene for scene in scenarios()}


@pytest.mark.parametrize("name", sorted(REGISTRY))
def test_registry_accurate_is_the_convex_one_step_model(name: str) -> None:
    """Every registered scenario, accurate preset: newton-lcp where it sticks
    (TOLERANCES accurate/sticking, error over C0), the convex closed form where
    it slides or reverses (TOLERANCES accurate/sliding, error over max(C0, |S0|),
    since a grazing scene has C0 = 2e-6 m/s)."""
    scene = REGISTRY[name]
    rep = ENGINE.replay(scene, ACCURATE)
    where = contact(scene)
    # MuJoCo has one friction coefficient: the engine's own model uses mu_static = mu
    truth_lcp = analytic(replace(scene, mu_static=None), law="newton-lcp")
    if truth_lcp.outcome.regime == "sticking":
        err = errors(truth_lcp, rep).velocity
        assert err < TOLERANCES[("accurate", "sticking")]["newton-lcp"]
        return
    want1, want2 = convex_outcome(where.body1, where.body2, scene.e, scene.mu)
    scale = max(truth_lcp.outcome.C0, abs(truth_lcp.outcome.S0))
    worst = 0.0
    for index, want in ((where.index1, want1), (where.index2, want2)):
        if want.is_fixed:
            continue
        u, v, w = contact_velocity(rep.bodies[index], where)
        worst = max(worst, abs(u - want.u), abs(v - want.v), want.k * abs(w - want.omega))
    pair = not any(isinstance(b.shape, Ground) for b in scene.bodies)
    key = ("accurate", "sliding-convex-collider") if pair else ("accurate", "sliding")
    assert worst / scale < TOLERANCES[key]["convex"]
    assert any("floats while sliding" in n for n in rep.notes)


def test_gravity_impulse_is_not_counted_as_contact() -> None:
    """Sphere at 1 m/s onto the ground under g = 9.81, accurate preset (one step in
    contact). In that step the constraint sets v' = e*|v| from v = -C0, so the
    body's momentum changes by m*(1 + e)*C0 and the contact also cancels gravity
    over the step: I_N = m*((1 + e)*C0 + g*dt)."""
    base = disk(0.0, -1.0, 0.0)
    scene = Scene("g", base.bodies, 0.5, 0.3, gravity=9.81)
    rep = ENGINE.replay(scene, ACCURATE)
    contact_steps = len(rep.slip) - 1
    assert contact_steps == 1
    assert rep.impulse_normal == pytest.approx(1.0 * (1.5 * 1.0 + 9.81 * ACCURATE.dt), abs=1e-6)
    # the post-impact state is read when the contact lets go: v' = e*C0, as in the
    # instantaneous impact (gravity then acts for the two quiet steps, not reported)
    assert rep.bodies[0].v == pytest.approx(0.5, abs=1e-6)


def outcome(rep: object) -> tuple[object, ...]:
    """Everything a replay reports except its wall times."""
    return (
        rep.bodies,  # type: ignore[attr-defined]
        rep.impulse_normal,  # type: ignore[attr-defined]
        rep.impulse_tangent,  # type: ignore[attr-defined]
        rep.slip.tolist(),  # type: ignore[attr-defined]
        rep.regime,  # type: ignore[attr-defined]
        rep.max_penetration,  # type: ignore[attr-defined]
        rep.steps,  # type: ignore[attr-defined]
        rep.notes,  # type: ignore[attr-defined]
    )


REUSE_CASES = {
    "sphere-accurate": (disk(3.0, -1.0, 0.0), ACCURATE),
    "sphere-default": (disk(3.0, -1.0, 0.0), DEFAULT),
    "rod-default": (rod(0.7, 0.0, -1.0, 0.0), DEFAULT),
    "box-several-contacts": (box(0.02, 1.0, -1.0, 0.0), DEFAULT),
    "cylinder-compliant": (disk(0.3, -1.0, 8.0, solid="cylinder"), ENGINE.presets()["compliant"]),
    # few PGS iterations under gravity: the case most exposed to a leaked warm start
    # (MuJoCo keeps qacc_warmstart only where it beats the smooth acceleration)
    "rod-pgs-warm-start": (
        replace(rod(0.7, 0.0, -1.0, 0.0), gravity=9.81),
        Settings(dt=0.002, iterations=3, max_steps=5000, params={"solver": "PGS"}),
    ),
}


@pytest.mark.parametrize("name", sorted(REUSE_CASES))
def test_reused_model_answers_like_a_fresh_one(name: str) -> None:
    """A cached model replayed after other initial states and another family gives
    exactly the answer of a freshly compiled one: no warm start, contact, sensor or
    step count leaks from one replay into the next."""
    scene, settings = REUSE_CASES[name]
    MujocoEngine.clear_cache()
    fresh = ENGINE.replay(scene, settings)
    moved = replace(scene, bodies=(replace(scene.bodies[0], velocity=(0.5, -1.5), omega=0.5), scene.bodies[1]))
    ENGINE.replay(moved, settings)
    ENGINE.replay(disk(1.0, -1.0, 0.0, mu=0.9), settings)
    again = ENGINE.replay(scene, settings)
    twice = ENGINE.replay(scene, settings)
    assert outcome(again) == outcome(fresh)
    assert outcome(twice) == outcome(fresh)
    assert len(MujocoEngine.cached_families()) == 2  # the scene's family and the other material's: reused


def test_failed_and_diverged_replays_leave_nothing_behind() -> None:
    """A replay stopped mid-contact by its step budget (it leaves a contact
    acceleration as warm start), and one refused for a velocity beyond the
    engine's limits, leave the cached model answering like a fresh one."""
    scene, settings = REUSE_CASES["rod-pgs-warm-start"]
    MujocoEngine.clear_cache()
    fresh = ENGINE.replay(scene, settings)
    with pytest.raises(EngineError, match="no separation"):  # same family: max_steps is not compiled in
        ENGINE.replay(scene, replace(settings, max_steps=fresh.steps - 3))
    assert outcome(ENGINE.replay(scene, settings)) == outcome(fresh)
    with pytest.raises(EngineError, match=r"scene.bodies\[0\].velocity") as info:  # beyond what MuJoCo represents
        ENGINE.replay(
            replace(scene, bodies=(replace(scene.bodies[0], velocity=(0.0, -1e300)), scene.bodies[1])), settings
        )
    assert info.value.category == "unsupported"
    assert outcome(ENGINE.replay(scene, settings)) == outcome(fresh)
    assert len(MujocoEngine.cached_families()) == 1


def test_penetration_is_the_deepest_of_several_contacts() -> None:
    """A slightly tilted box lands on a long edge: four contacts per step, the first of
    which is not the deepest. Reference: the plain model stepped by hand, the deepest
    ``data.contact.dist`` over the steps whose momentum change shows the contact acted."""
    scene = box(0.02, 1.0, -1.0, 0.0)
    rep = ENGINE.replay(scene, DEFAULT)
    model = mujoco.MjModel.from_xml_string(mjcf(scene, DEFAULT))
    data = mujoco.MjData(model)
    b = scene.bodies[0]
    data.qpos[:] = (*b.position, b.angle)
    data.qvel[:] = (*b.velocity, b.omega)
    deepest, first_contact = 0.0, 0.0
    for _ in range(rep.steps):
        before = data.qvel.copy()
        mujoco.mj_step(model, data)
        if data.ncon and np.abs(data.qvel[:2] - before[:2]).max() > 1e-12 * math.hypot(*b.velocity):
            deepest = max(deepest, -float(data.contact.dist[: data.ncon].min()))
            first_contact = max(first_contact, -float(data.contact.dist[0]))
    assert deepest > 1.2 * first_contact  # the case is the one it claims to be
    assert rep.max_penetration == pytest.approx(deepest, rel=1e-12)
    assert any("4 coincident contacts" in n for n in rep.notes)


def test_a_contact_normal_out_of_the_plane_is_tunnelling_not_a_crash() -> None:
    """Two thin rods (capsules in MuJoCo) whose axes cross within one step of 1/60 s: the
    collider's normal is then along y, out of the x-z plane, where the planar joints take no
    impulse: the bodies tunnel. The scene is the quick suite's ``disk-disk/0/4`` (a rod-rod
    sample), whose note once divided by the zero approach speed along that normal."""
    rod = Rod(length=1.0, thickness=0.02)
    scene = Scene(
        name="crossing thin rods",
        bodies=(
            SceneBody(rod, 0.1, (0.01956443321221804, 0.5083630884164585), 1.5226933635805282,
                      (2.1474868494630193, -2.137576154231965)),
            SceneBody(rod, 1.0, (-0.1242303830574052, -0.07339699219609173), 0.46427806479612277),
        ),
        e=0.41179256548548165, mu=0.3718384584893585, gravity=0.0,
    )  # fmt: skip
    with pytest.raises(EngineError, match="leaves the x-z plane") as info:
        get_engine("mujoco").replay(scene, Settings(dt=1 / 60, iterations=100, max_steps=2000, preset="sweep"))
    assert info.value.category == "tunnelled"
    finer = get_engine("mujoco").replay(scene, Settings(dt=1e-4, iterations=100, max_steps=20000, preset="sweep"))
    assert finer.impulse_normal is not None and finer.impulse_normal > 0, "a finer step finds the in-plane contact"


def test_the_dampratios_of_a_large_family_stay_cached_across_its_rungs() -> None:
    """The ladder runs a family's scenes once per rung: the calibrations of 300 scenes' e at
    one time step (more than the first cache held, 256) are all still cached when the next rung
    asks for them again."""
    es = [0.05 + 0.003 * i for i in range(300)]
    calibrated_dampratio.cache_clear()
    for _ in range(2):
        for e in es:
            calibrated_dampratio(e, 2e-3, 4e-3)
    info = calibrated_dampratio.cache_info()
    assert (info.misses, info.hits) == (300, 300), info
