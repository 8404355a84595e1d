"""The scalar solver against closed forms, the seed's geometry, and invariants.

Closed forms are derived in the docstrings; the frame and symbols are the
seed's (*General Solution of the Rigid Body Impact Problem*, eqs. 1-15).
"""

from __future__ import annotations

import math
from fractions import Fraction

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

import impactbench as ib
from impactbench.routh import impulse_path

GROUND = ib.Body.fixed()


def ball(*, radius: float, k2_over_r2: float, u: float, v: float, omega: float = 0.0) -> ib.Body:
    """A round body of unit mass resting its lowest point on the contact: x = 0, y = r."""
    return ib.Body(mass=1.0, k=radius * math.sqrt(k2_over_r2), x=0.0, y=radius, u=u, v=v, omega=omega)


def rod_end(theta: float, *, length: float = 1.0, u: float = 0.0, v: float = -1.0, omega: float = 0.0) -> ib.Body:
    """A thin rod (k^2 = L^2/12) touching with its lower end, inclined theta to the ground.

    The cg is half a length up the rod from the contact: x = (L/2) cos(theta),
    y = (L/2) sin(theta).
    """
    return ib.Body(
        mass=1.0,
        k=length / math.sqrt(12.0),
        x=0.5 * length * math.cos(theta),
        y=0.5 * length * math.sin(theta),
        u=u,
        v=v,
        omega=omega,
    )


# ---------------------------------------------------------------- closed forms


@pytest.mark.parametrize(
    ("shape", "k2_over_r2", "rolling_ratio"),
    [("sphere", 0.4, 5.0 / 7.0), ("disk", 0.5, 2.0 / 3.0)],
)
@pytest.mark.parametrize("e", [0.0, 0.5, 1.0])
def test_ball_ends_rolling_below_threshold_and_slides_above(
    shape: str, k2_over_r2: float, rolling_ratio: float, e: float
) -> None:
    """A ball with no spin, u along the ground and v < 0 into it.

    With x1 = 0, y1 = r: a = (1 + r^2/k^2)/M, b = 1/M, c = 0 (eq. 13). Sliding
    stops at I_N = u/(a mu); compression ends at I_N = M|v| (eq. 15); Poisson's
    termination is (1+e) M |v|. So the ball slides throughout iff
    u/|v| >= mu (1+e)(1 + r^2/k^2), and then u' = u - mu(1+e)|v|. Otherwise it
    ends rolling, S' = u' + w' r = 0 with I_F = u/a, giving
    u' = u r^2/(r^2 + k^2): 5/7 u for a sphere, 2/3 u for a disk.
    Either way v' = e|v|.
    """
    mu, v, radius = 0.3, -2.0, 0.1
    threshold = mu * (1 + e) * (1 + 1 / k2_over_r2)
    below = ib.solve(ball(radius=radius, k2_over_r2=k2_over_r2, u=0.9 * threshold * 2.0, v=v), GROUND, e=e, mu=mu)
    assert below.regime == "sticking"
    assert below.diagram == "b"  # c = 0: I_F stays constant along the no-sliding line
    assert below.body1.u == pytest.approx(rolling_ratio * 0.9 * threshold * 2.0, rel=1e-14)
    assert below.body1.v == pytest.approx(e * 2.0, rel=1e-14, abs=1e-15)
    assert below.S_end == pytest.approx(0.0, abs=1e-15)

    u = 1.1 * threshold * 2.0
    above = ib.solve(ball(radius=radius, k2_over_r2=k2_over_r2, u=u, v=v), GROUND, e=e, mu=mu)
    assert above.regime == "sliding"
    assert above.diagram == "a"
    assert above.body1.u == pytest.approx(u - mu * (1 + e) * 2.0, rel=1e-14)
    assert above.body1.v == pytest.approx(e * 2.0, rel=1e-14, abs=1e-15)


@pytest.mark.parametrize("theta_deg", [10.0, 26.565051177077990, 45.0, 70.0])
def test_rod_end_sticks_iff_mu_reaches_the_thin_rod_bound(theta_deg: float) -> None:
    """A thin rod dropped on one end with no spin has S0 = 0 (eq. 9).

    a = (1 + 3 sin^2 t)/M, c = 3 sin t cos t / M (eq. 13 with k^2 = L^2/12),
    so it sticks iff |c| <= mu a, i.e. mu >= 3 sin t cos t / (1 + 3 sin^2 t);
    the bound peaks at 0.75 for tan t = 1/2 (t = 26.57 deg).
    """
    theta = math.radians(theta_deg)
    bound = 3 * math.sin(theta) * math.cos(theta) / (1 + 3 * math.sin(theta) ** 2)
    assert bound <= 0.75 + 1e-15
    stuck = ib.solve(rod_end(theta), GROUND, e=0.5, mu=bound * 1.01)
    assert stuck.regime == "sticking"
    assert stuck.S_end == pytest.approx(0.0, abs=1e-14)
    slid = ib.solve(rod_end(theta), GROUND, e=0.5, mu=bound * 0.99)
    assert slid.regime == "sliding"  # slides from the first instant
    assert slid.diagram == "a"
    # Static friction decides sticking: mu below the bound, mu_static above it.
    held = ib.solve(rod_end(theta), GROUND, e=0.5, mu=bound * 0.5, mu_static=bound * 1.01)
    assert held.regime == "sticking"


def test_thin_rod_bound_peaks_at_three_quarters() -> None:
    """At tan t = 1/2: sin t = 1/sqrt5, cos t = 2/sqrt5, so 3 sc/(1 + 3 s^2) = (6/5)/(8/5) = 0.75."""
    theta = math.atan(0.5)
    assert ib.solve(rod_end(theta), GROUND, e=0.3, mu=0.7501).regime == "sticking"
    assert ib.solve(rod_end(theta), GROUND, e=0.3, mu=0.7499).regime == "sliding"


@pytest.mark.parametrize("law", ib.LAWS)
def test_single_mode_impacts_agree_across_laws(law: str) -> None:
    """With one phase only (sliding throughout, or sticking from S0 = 0), C falls
    linearly in I_N, so Poisson's (1+e) I_c, Newton's C = -e C0, Stronge's
    work ratio e^2 and the one-step newton-lcp impulse all end at the same point."""
    sliding = ball(radius=0.1, k2_over_r2=0.4, u=5.0, v=-1.0)
    sticking = rod_end(math.radians(30.0))
    for body, mu in ((sliding, 0.2), (sticking, 0.9)):
        ref = ib.solve(body, GROUND, e=0.6, mu=mu)
        out = ib.solve(body, GROUND, e=0.6, mu=mu, law=law)  # type: ignore[arg-type]
        assert out.regime == ref.regime
        assert out.I_N == pytest.approx(ref.I_N, rel=1e-13)
        assert out.I_F == pytest.approx(ref.I_F, rel=1e-13)
        assert out.C_end == pytest.approx(-0.6 * ref.C0, rel=1e-13)


# ---------------------------------------------------------------- Fig. 4 geometry


def fig4_case(kind: str) -> tuple[ib.Body, float]:
    """A body on the ground for each of the seed's Fig. 4 types, with mu.

    a: a fast sliding ball. b: a sphere that ends rolling (c = 0, I_F constant;
    with c < 0 it would keep growing). c and d: a rod end sliding forward
    (S0 > 0) with c = 3 sin t cos t/M > 0, which pushes S negative after the
    stop: it sticks when |c| <= mu a (c), else it slides back (d).
    """
    if kind == "a":
        return ball(radius=0.1, k2_over_r2=0.4, u=5.0, v=-1.0), 0.2
    if kind == "b":
        return ball(radius=0.1, k2_over_r2=0.4, u=0.5, v=-1.0), 0.3
    theta = math.radians(30.0)
    bound = 3 * math.sin(theta) * math.cos(theta) / (1 + 3 * math.sin(theta) ** 2)
    return rod_end(theta, u=0.3), bound * (1.2 if kind == "c" else 0.6)


@pytest.mark.parametrize("kind", ["a", "b", "c", "d"])
def test_fig4_paths_follow_the_seed_geometry(kind: str) -> None:
    """Vertex 1 lies on the no-sliding line (eq. 14), the first segment has slope
    +-mu, the second -c/a when sticking or opposite-signed mu when reversing,
    and the max-compression point lies on eq. (15)."""
    body, mu = fig4_case(kind)
    out = ib.solve(body, GROUND, e=0.5, mu=mu)
    assert out.diagram == kind
    path = out.path
    assert path[0].tolist() == [0.0, 0.0]
    assert path[-1].tolist() == [out.I_F, out.I_N]
    assert np.all(np.diff(path[:, 1]) > 0)  # I_N only grows
    s = math.copysign(1.0, out.S0)
    (F1, N1) = path[1]
    assert F1 / N1 == pytest.approx(s * mu, rel=1e-14)
    if kind == "a":
        assert len(path) == 2
        return
    assert len(path) == 3
    assert out.S0 - out.a * F1 - out.c * N1 == pytest.approx(0.0, abs=1e-14)
    slope = (path[2, 0] - F1) / (path[2, 1] - N1)
    if kind in "bc":
        assert slope == pytest.approx(-out.c / out.a, rel=1e-12, abs=1e-15)
        assert (slope * s >= 0) == (kind == "b")
    else:
        assert slope == pytest.approx(-s * mu, rel=1e-14)
    F_c, N_c = out.compression
    assert out.C0 - out.c * F_c - out.b * N_c == pytest.approx(0.0, abs=1e-13)
    assert out.I_N == pytest.approx(1.5 * N_c, rel=1e-14)  # Poisson: (1+e) x I_N at max compression


def test_compression_growing_while_sliding_ends_in_phase_two() -> None:
    """When b + s c mu < 0, C grows along the first segment (eq. 12), so the
    max-compression line is not crossed before sliding stops; the seed's
    constants then guarantee sliding stops (|c| < sqrt(ab) <= max(a mu, b/mu))."""
    body = ib.Body(mass=1.0, k=0.05, x=-0.3, y=0.3, u=1.0, v=-1.0)
    out = ib.solve(body, GROUND, e=0.5, mu=1.5)  # b = 37, c = -36 (eq. 13): b - 1.5*36 < 0
    s = 1.0
    assert out.b + s * out.c * 1.5 < 0
    assert len(out.path) == 3
    assert out.compression[1] > out.path[1, 1]
    assert out.C0 - out.c * out.compression[0] - out.b * out.compression[1] == pytest.approx(0, abs=1e-12)


def test_sliding_that_stops_exactly_at_the_end_is_continuous() -> None:
    """At u/|v| = mu (1+e)(1 + r^2/k^2) the ball's slip reaches zero exactly at
    termination: the answer on either side of that point must meet."""
    threshold = 0.3 * 1.5 * 3.5
    outs = [
        ib.solve(ball(radius=0.1, k2_over_r2=0.4, u=threshold * f, v=-1.0), GROUND, e=0.5, mu=0.3)
        for f in (1 - 1e-12, 1.0, 1 + 1e-12)
    ]
    assert {o.regime for o in (outs[0], outs[2])} == {"sticking", "sliding"}
    for o in outs:
        assert o.body1.u == pytest.approx(threshold / 1.4, rel=1e-9)
        assert o.S_end == pytest.approx(0.0, abs=1e-9)


@pytest.mark.parametrize("kind", ["boundary-stick-reversal", "boundary-stick-slide-from-start"])
def test_regime_boundaries_are_continuous(kind: str) -> None:
    """At |c| = mu a (mu_static = mu) the sticking slope -c/a equals the
    reversal slope -mu sign(c), so impulses are continuous across it."""
    theta = math.radians(40.0)
    bound = 3 * math.sin(theta) * math.cos(theta) / (1 + 3 * math.sin(theta) ** 2)
    u = 0.3 if kind == "boundary-stick-reversal" else 0.0
    lo = ib.solve(rod_end(theta, u=u), GROUND, e=0.5, mu=bound * (1 - 1e-10))
    hi = ib.solve(rod_end(theta, u=u), GROUND, e=0.5, mu=bound * (1 + 1e-10))
    assert lo.regime != hi.regime
    assert hi.regime == "sticking"
    for name in ("I_N", "I_F"):
        assert getattr(lo, name) == pytest.approx(getattr(hi, name), rel=1e-8, abs=1e-12)


def test_frictionless_impact_has_no_tangential_impulse() -> None:
    """mu = 0: the path runs up the I_N axis; I_N = (1+e) C0/b (eq. 12 with I_F = 0)."""
    body = rod_end(math.radians(35.0), u=0.4, omega=1.0)
    out = ib.solve(body, GROUND, e=0.7, mu=0.0)
    assert out.I_F == 0.0
    assert out.I_N == pytest.approx(1.7 * out.C0 / out.b, rel=1e-14)
    assert out.body1.u == body.u


def test_huge_mu_sticks_almost_at_once() -> None:
    """mu = 1e12: sliding stops at I_N = |S0|/(a mu + s c) ~ 1e-12, then sticks."""
    out = ib.solve(ball(radius=0.1, k2_over_r2=0.4, u=1.0, v=-1.0), GROUND, e=0.5, mu=1e12)
    assert out.regime == "sticking"
    assert out.path[1, 1] < 1e-11
    assert out.body1.u == pytest.approx(5.0 / 7.0, rel=1e-12)


def test_newton_law_can_gain_energy_and_says_so() -> None:
    """The Kane-Levinson paradox: with Newton's law applied to a contact whose
    slip stops, C_end = -e C0 can need more impulse than the energy allows.

    A slender body (k = 0.02 m, cg at (0.5, 0.4) m from the contact) spinning
    into a rough ground sticks in Fig. 4c; Poisson's and Stronge's laws lose
    energy there, Newton's gains it, and the outcome flags it.
    """
    body = ib.Body(mass=1.0, k=0.02, x=0.5, y=0.4, u=0.0, v=-0.3, omega=4.0)
    before = body.kinetic_energy
    newton = ib.solve(body, GROUND, e=0.9, mu=2.0, law="newton")
    assert newton.body1.kinetic_energy > before
    assert newton.energy_loss < 0 and newton.energy_gain_warning
    for law in ("poisson", "stronge"):
        out = ib.solve(body, GROUND, e=0.9, mu=2.0, law=law)
        assert out.body1.kinetic_energy <= before
        assert not out.energy_gain_warning


# ---------------------------------------------------------------- invariants

finite = st.floats(-3.0, 3.0, allow_nan=False)
positive = st.floats(0.01, 10.0)


movable_bodies = st.builds(
    ib.Body,
    mass=positive,
    k=st.floats(0.01, 2.0),
    x=finite,
    y=st.floats(0.0, 3.0),
    u=finite,
    v=finite,
    omega=finite,
)


@st.composite
def impacts(draw: st.DrawFn, *, fixed_ground: bool | None = None) -> tuple[ib.Body, ib.Body, float, float, float]:
    """Two bodies that approach (C0 > 0), with e, mu and mu_static."""
    b1 = draw(movable_bodies)
    ground = draw(st.booleans()) if fixed_ground is None else fixed_ground
    b2 = ib.Body.fixed() if ground else draw(movable_bodies)
    _, C0 = ib.routh.approach_velocities(b1, b2)
    assume(C0 > 1e-3)
    e = draw(st.sampled_from([0.0, 1.0]) | st.floats(0.0, 1.0))
    mu = draw(st.sampled_from([0.0]) | st.floats(0.0, 3.0))
    mu_static = mu + draw(st.sampled_from([0.0]) | st.floats(0.0, 1.0))
    return b1, b2, e, mu, mu_static


def momenta(b1: ib.Body, b2: ib.Body) -> list[tuple[float, float]]:
    """Linear momentum (x, y) of both, and each body's angular momentum about
    the contact point, each as (value, sum of the magnitudes of its terms).

    Body 1's cg is at (x1, y1) from the contact, body 2's at (x2, -y2); the
    contact impulse has no moment about the contact point, so each body's
    L = M (k^2 w + r x v) is conserved there. The sum of magnitudes bounds
    the rounding of the value: a heavy body's momentum cannot be balanced
    more finely than eps times itself.
    """

    def finite_mass(b: ib.Body) -> float:
        return 0.0 if b.is_fixed else b.mass

    m1, m2 = finite_mass(b1), finite_mass(b2)
    terms = [
        (m1 * b1.u, m2 * b2.u),
        (m1 * b1.v, m2 * b2.v),
        (m1 * b1.k**2 * b1.omega, m1 * b1.x * b1.v, -m1 * b1.y * b1.u),
        (m2 * b2.k**2 * b2.omega, m2 * b2.x * b2.v, m2 * b2.y * b2.u),
    ]
    return [(sum(t), sum(abs(x) for x in t)) for t in terms]


def assert_momentum_kept(before: list, after: list, impulse_scale: float) -> None:
    """Conservation to rounding: 1e-12 of the impulses plus 1e-15 of the momenta."""
    for (p, p_mag), (q, q_mag) in zip(before, after, strict=True):
        assert q == pytest.approx(p, abs=1e-12 * impulse_scale + 1e-15 * (p_mag + q_mag) + 1e-300)


@settings(max_examples=300, deadline=None)
@given(impacts(fixed_ground=False), st.sampled_from(ib.LAWS))
def test_momentum_is_conserved(case: tuple, law: str) -> None:
    b1, b2, e, mu, mu_s = case
    out = ib.solve(b1, b2, e=e, mu=mu, mu_static=mu_s, law=law)  # type: ignore[arg-type]
    scale = (out.I_N + abs(out.I_F)) * (1 + max(abs(b1.x), b1.y, abs(b2.x), b2.y))
    assert_momentum_kept(momenta(b1, b2), momenta(out.body1, out.body2), scale)


@settings(max_examples=400, deadline=None)
@given(impacts(), st.sampled_from(ib.LAWS))
def test_outcome_is_consistent(case: tuple, law: str) -> None:
    """Post-impact velocities give back S_end, C_end (eqs. 7, 8); the friction
    impulse stays in the static cone; the regime matches the final slip; the
    energy loss equals the drop in kinetic energy."""
    b1, b2, e, mu, mu_s = case
    out = ib.solve(b1, b2, e=e, mu=mu, mu_static=mu_s, law=law)  # type: ignore[arg-type]
    p1, p2 = out.body1, out.body2
    S = p1.u + p1.omega * p1.y - p2.u + p2.omega * p2.y
    C = p2.v - p2.omega * p2.x - p1.v + p1.omega * p1.x
    v_scale = abs(out.S0) + out.C0 + abs(out.S_end) + abs(out.C_end)
    # Rounding bound of eqs. (1-8): every term's magnitude, the moments of
    # impulse of eqs. (3, 6) included (they cancel when k is small).
    terms = 0.0
    for before, after in ((b1, p1), (b2, p2)):
        if after.is_fixed:
            continue
        spin = abs(before.omega) + (abs(out.I_F * after.y) + abs(out.I_N * after.x)) / (after.mass * after.k**2)
        terms += (
            abs(after.u) + abs(after.v) + spin * (abs(after.x) + abs(after.y)) + (abs(out.I_F) + out.I_N) / after.mass
        )
    if law == "newton-lcp":
        # Its impulse solves the 2x2 system [[a, c], [c, b]] at once: rounding
        # grows with that matrix's condition, about a*b/det (1e3 for k = 0.03 m
        # with a 3 m lever).
        terms *= out.a * out.b / ib.impact_constants(b1, b2)[3]
    assert S == pytest.approx(out.S_end, abs=1e-14 * v_scale + 1e-15 * terms)
    assert C == pytest.approx(out.C_end, abs=1e-14 * v_scale + 1e-15 * terms)
    assert out.C_end <= 1e-12 * v_scale  # separating or at rest
    assert abs(out.I_F) <= mu_s * out.I_N * (1 + 1e-12) + 1e-15
    if out.regime == "sticking":
        assert out.S_end == pytest.approx(0.0, abs=1e-12 * v_scale)
    elif out.regime == "sliding" and out.S0 != 0 and out.S_end != 0:
        assert math.copysign(1, out.S_end) == math.copysign(1, out.S0)
    elif out.regime == "reversal":
        assert math.copysign(1, out.S_end) == -math.copysign(1, out.S0)
    ke0 = b1.kinetic_energy + b2.kinetic_energy
    ke1 = p1.kinetic_energy + p2.kinetic_energy
    assert ke0 - ke1 == pytest.approx(out.energy_loss, abs=1e-11 * (ke0 + ke1) + 1e-14)
    if law in ("poisson", "stronge"):
        assert out.energy_loss >= -1e-12 * ke0
        assert not out.energy_gain_warning
    if law == "poisson":
        assert out.I_N == pytest.approx((1 + e) * out.compression[1], rel=1e-13)
    if law in ("newton", "newton-lcp"):
        assert out.C_end == pytest.approx(-e * out.C0, abs=1e-12 * v_scale)
    if law == "stronge":
        assert out.work_restitution == pytest.approx(e * e * out.work_compression, abs=1e-12 * out.work_compression)


def mirrored(b: ib.Body) -> ib.Body:
    """The body reflected in the normal axis: x -> -x, u -> -u, omega -> -omega."""
    if b.is_fixed:
        return b
    return ib.Body(mass=b.mass, k=b.k, x=-b.x, y=b.y, u=-b.u, v=b.v, omega=-b.omega)


@settings(max_examples=200, deadline=None)
@given(impacts(), st.sampled_from(ib.LAWS))
def test_mirror_symmetry(case: tuple, law: str) -> None:
    """x -> -x flips S0, c and I_F; I_N, the regime and the Fig. 4 type stay."""
    b1, b2, e, mu, mu_s = case
    out = ib.solve(b1, b2, e=e, mu=mu, mu_static=mu_s, law=law)  # type: ignore[arg-type]
    mir = ib.solve(mirrored(b1), mirrored(b2), e=e, mu=mu, mu_static=mu_s, law=law)  # type: ignore[arg-type]
    assert mir.S0 == -out.S0
    assert mir.regime == out.regime and mir.diagram == out.diagram
    assert mir.I_N == pytest.approx(out.I_N, rel=1e-12)
    assert mir.I_F == pytest.approx(-out.I_F, rel=1e-12, abs=1e-12 * out.I_N)


@settings(max_examples=200, deadline=None)
@given(impacts(fixed_ground=False), st.sampled_from(ib.LAWS))
def test_swapping_the_bodies_gives_the_same_impulses(case: tuple, law: str) -> None:
    """Turning the picture half a turn about the contact makes body 2 the upper
    body: (x, y) -> (-x, -y) and (u, v) -> (-u, -v), omega kept. In the seed's
    convention the new body 1 has x = -x2, y = y2, and S0, C0, I_N, I_F are
    unchanged."""
    b1, b2, e, mu, mu_s = case

    def turned(b: ib.Body) -> ib.Body:
        return ib.Body(mass=b.mass, k=b.k, x=-b.x, y=b.y, u=-b.u, v=-b.v, omega=b.omega)

    out = ib.solve(b1, b2, e=e, mu=mu, mu_static=mu_s, law=law)  # type: ignore[arg-type]
    swp = ib.solve(turned(b2), turned(b1), e=e, mu=mu, mu_static=mu_s, law=law)  # type: ignore[arg-type]
    # Eq. (9) sums the same terms in another order: a slip of a few ulps may
    # round to exactly 0 one way only (with mu_static > mu the answer jumps at
    # S0 = 0), or lose a tiny term to cancellation one way only
    # (1 + 5e-324 - 1 + 1.7e-199 against -1 + 1.7e-199 + 1 + 5e-324), and a
    # slip that small decides whether sliding stops before the impact ends.
    assume(math.isclose(out.S0, swp.S0, rel_tol=1e-9))
    assert swp.regime == out.regime
    assert swp.I_N == pytest.approx(out.I_N, rel=1e-12)
    assert swp.I_F == pytest.approx(out.I_F, rel=1e-12, abs=1e-12 * out.I_N)


@settings(max_examples=100, deadline=None)
@given(impacts(), st.floats(1e-3, 1e3), st.sampled_from(ib.LAWS))
def test_scaling_all_masses_leaves_velocities(case: tuple, factor: float, law: str) -> None:
    """Eqs. (1-13): a, b, c scale as 1/lambda, impulses as lambda, velocities not at all."""
    b1, b2, e, mu, mu_s = case

    def heavier(b: ib.Body) -> ib.Body:
        return b if b.is_fixed else ib.Body(mass=b.mass * factor, k=b.k, x=b.x, y=b.y, u=b.u, v=b.v, omega=b.omega)

    out = ib.solve(b1, b2, e=e, mu=mu, mu_static=mu_s, law=law)  # type: ignore[arg-type]
    big = ib.solve(heavier(b1), heavier(b2), e=e, mu=mu, mu_static=mu_s, law=law)  # type: ignore[arg-type]
    v_scale = abs(out.S0) + out.C0
    for name in ("u", "v", "omega"):
        assert getattr(big.body1, name) == pytest.approx(getattr(out.body1, name), abs=1e-11 * v_scale / min(b1.k, 1))
    assert big.I_N == pytest.approx(out.I_N * factor, rel=1e-11)


# ---------------------------------------------------------------- exact arithmetic


@settings(max_examples=200, deadline=None)
@given(impacts(), st.sampled_from(["poisson", "newton", "newton-lcp"]))
def test_float_path_matches_exact_rational_path(case: tuple, law: str) -> None:
    """The same event sequence run in fractions.Fraction arithmetic, from the
    exact binary values of the float inputs, agrees with the float solver to
    1e-12 of the impulse scale: the float answer carries only rounding."""
    b1, b2, e, mu, mu_s = case
    out = ib.solve(b1, b2, e=e, mu=mu, mu_static=mu_s, law=law)  # type: ignore[arg-type]

    def inverse_mass(b: ib.Body) -> tuple[Fraction, Fraction]:
        if b.is_fixed:
            return Fraction(0), Fraction(0)
        im = 1 / Fraction(b.mass)
        return im, im / Fraction(b.k) ** 2

    (im1, p1), (im2, p2) = inverse_mass(b1), inverse_mass(b2)
    x1, y1, x2, y2 = (Fraction(v) for v in (b1.x, b1.y, b2.x, b2.y))
    a = im1 + im2 + p1 * y1 * y1 + p2 * y2 * y2  # eq. (13)
    b = im1 + im2 + p1 * x1 * x1 + p2 * x2 * x2
    c = p1 * x1 * y1 - p2 * x2 * y2
    S0 = Fraction(b1.u) + Fraction(b1.omega) * y1 - Fraction(b2.u) + Fraction(b2.omega) * y2  # eq. (9)
    C0 = Fraction(b2.v) - Fraction(b2.omega) * x2 - Fraction(b1.v) + Fraction(b1.omega) * x1  # eq. (10)
    exact = impulse_path(S0, C0, a, b, c, a * b - c * c, Fraction(e), Fraction(mu), Fraction(mu_s), law)
    F, N = exact[0][-1]
    scale = float(N) + abs(float(F))
    assert exact[1] == ib.REGIMES.index(out.regime) or abs(float(exact[3])) < 1e-9 * float(abs(S0) + C0)
    assert out.I_N == pytest.approx(float(N), abs=1e-12 * scale)
    assert out.I_F == pytest.approx(float(F), abs=1e-12 * scale)


# ---------------------------------------------------------------- hard cases


@pytest.mark.parametrize("ratio", [1e-6, 1e-3, 1.0, 1e3, 1e6])
@pytest.mark.parametrize("k", [1e-3, 1e-1, 10.0])
@pytest.mark.parametrize("law", ib.LAWS)
def test_hard_cases_stay_finite_and_balanced(ratio: float, k: float, law: str) -> None:
    """Mass ratios 1e-6..1e6 and radii of gyration 1e-3..10 m: finite values,
    momentum balanced (see :func:`momenta`), energy not created by Poisson/Stronge."""
    b1 = ib.Body(mass=1.0, k=k, x=0.3, y=0.2, u=0.7, v=-1.0, omega=0.5)
    b2 = ib.Body(mass=ratio, k=k, x=-0.1, y=0.4, u=-0.2, v=0.3, omega=-0.4)
    out = ib.solve(b1, b2, e=0.5, mu=0.4, law=law)  # type: ignore[arg-type]
    values = [out.I_N, out.I_F, out.energy_loss, *out.path.ravel()]
    values += [getattr(b, f) for b in (out.body1, out.body2) for f in ("u", "v", "omega")]
    assert all(math.isfinite(v) for v in values)
    assert_momentum_kept(momenta(b1, b2), momenta(out.body1, out.body2), (out.I_N + abs(out.I_F)) * 2)
    if law in ("poisson", "stronge"):
        assert out.energy_loss >= -1e-12 * (b1.kinetic_energy + b2.kinetic_energy)


@pytest.mark.parametrize("grazing", [1e-3, 1e-6, 1e-9, 1e-12])
def test_grazing_incidence(grazing: float) -> None:
    """C0 = grazing x |S0|: the ball slides throughout with I_N = (1+e) M C0 and
    I_F = mu I_N (the ball case of the closed form above, with u >> |v|)."""
    out = ib.solve(ball(radius=0.1, k2_over_r2=0.4, u=2.0, v=-2.0 * grazing), GROUND, e=0.5, mu=0.3)
    assert out.regime == "sliding"
    assert out.I_N == pytest.approx(1.5 * 2.0 * grazing, rel=1e-14)
    assert out.I_F == pytest.approx(0.3 * out.I_N, rel=1e-14)
    assert out.body1.v == pytest.approx(0.5 * 2.0 * grazing, rel=1e-13)


def test_small_radius_of_gyration_sticking_keeps_precision() -> None:
    """k = 1e-4 with a lever of ~0.5 m: det = ab - c^2 is 1e-8 of ab. The
    cancellation-free det keeps C_end = -e C0 for a contact that sticks from
    S0 = 0 (one phase: every law gives C_end = -e C0 there)."""
    theta = math.radians(30.0)
    body = ib.Body(mass=1.0, k=1e-4, x=0.5 * math.cos(theta), y=0.5 * math.sin(theta), v=-1.0)
    out = ib.solve(body, GROUND, e=0.5, mu=5.0)
    assert out.regime == "sticking"
    assert out.C_end == pytest.approx(-0.5 * out.C0, rel=1e-12)


# ---------------------------------------------------------------- bad input


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"mass": 0.0}, "mass"),
        ({"mass": -1.0}, "mass"),
        ({"mass": math.nan}, "mass"),
        ({"k": 0.0}, "k"),
        ({"k": math.nan}, "k"),
        ({"x": math.inf}, "x"),
        ({"u": math.nan}, "u"),
        ({"omega": -math.inf}, "omega"),
    ],
)
def test_bad_body_names_the_field(kwargs: dict, field: str) -> None:
    base = {"mass": 1.0, "k": 0.1, "x": 0.0, "y": 0.1, "u": 0.0, "v": -1.0, "omega": 0.0}
    with pytest.raises(ValueError, match=rf"Body\.{field}"):
        ib.Body(**{**base, **kwargs})


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"e": 1.5}, "e must be in"),
        ({"e": -0.1}, "e must be in"),
        ({"e": math.nan}, "e must be in"),
        ({"mu": -0.1}, "mu must be"),
        ({"mu": math.nan}, "mu must be"),
        ({"mu": 0.5, "mu_static": 0.4}, "mu_static must be"),
        ({"law": "hertz"}, "law must be one of"),
    ],
)
def test_bad_coefficients_name_the_field(kwargs: dict, message: str) -> None:
    body = ball(radius=0.1, k2_over_r2=0.4, u=0.0, v=-1.0)
    args = {"e": 0.5, "mu": 0.3, **kwargs}
    with pytest.raises(ValueError, match=message):
        ib.solve(body, GROUND, **args)


def test_not_approaching_and_two_fixed_bodies_are_refused() -> None:
    with pytest.raises(ValueError, match="not approaching"):
        ib.solve(ball(radius=0.1, k2_over_r2=0.4, u=1.0, v=+1.0), GROUND, e=0.5, mu=0.3)
    with pytest.raises(ValueError, match="not approaching"):
        ib.solve(ball(radius=0.1, k2_over_r2=0.4, u=1.0, v=0.0), GROUND, e=0.5, mu=0.3)
    with pytest.raises(ValueError, match="immovable"):
        ib.solve(ib.Body.fixed(v=-1.0), GROUND, e=0.5, mu=0.3)


def test_outcome_is_immutable_and_serialisable() -> None:
    import json

    out = ib.solve(*fig4_case("d")[:1], GROUND, e=0.5, mu=fig4_case("d")[1])
    with pytest.raises(AttributeError):
        out.I_N = 0.0  # type: ignore[misc]
    with pytest.raises(ValueError):
        out.path[0, 0] = 1.0
    data = json.loads(json.dumps(out.to_dict()))
    assert data["regime"] == "reversal" and data["diagram"] == "d"
    assert data["body2"]["mass"] is None
