"""The solver over the whole float range: finite answers, or a ValueError that names the range.

The impact problem is homogeneous in mass, length and time (eqs. 1-13): with
masses times ``M``, lengths times ``L`` and velocities times ``V`` (angular
velocities times ``V/L``), impulses scale by ``M V``, energies by ``M V**2``,
``a, b, c`` by ``1/M`` and the regime stays. ``solve`` scales every problem to
size one by powers of two, so a problem scaled by powers of two must give
the scaled answers, here asked to 1e-12 of each output's own scale (a
relative bound, since a scaled problem may take the unscaled arithmetic
while its base does not); an answer beyond the float range (an energy of
1e400 J) must be a ValueError saying so.
"""

from __future__ import annotations

import json
import math
from fractions import Fraction
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, example, given, settings
from hypothesis import strategies as st

import impactbench as ib
from impactbench.batch import REASONS, solve_batch
from impactbench.routh import impulse_path

from .test_routh import impacts

EXPONENT = 498  # 2**498 = 1.6e150: masses, lengths and velocities from 1e-150 to 1e150


def _scaled(b: ib.Body, eM: int, eL: int, eV: int) -> ib.Body:
    if b.is_fixed:
        return ib.Body.fixed(u=math.ldexp(b.u, eV), v=math.ldexp(b.v, eV), omega=math.ldexp(b.omega, eV - eL))
    return ib.Body(
        mass=math.ldexp(b.mass, eM),
        k=math.ldexp(b.k, eL),
        x=math.ldexp(b.x, eL),
        y=math.ldexp(b.y, eL),
        u=math.ldexp(b.u, eV),
        v=math.ldexp(b.v, eV),
        omega=math.ldexp(b.omega, eV - eL),
    )


def _fields(out: ib.Outcome) -> dict[str, tuple[float, str]]:
    """Every float of an outcome with its dimension: J impulse, V velocity, W angular, E energy, A 1/mass."""
    fields = {
        "I_N": (out.I_N, "J"),
        "I_F": (out.I_F, "J"),
        "compression_F": (out.compression[0], "J"),
        "compression_N": (out.compression[1], "J"),
        "S0": (out.S0, "V"),
        "C0": (out.C0, "V"),
        "S_end": (out.S_end, "V"),
        "C_end": (out.C_end, "V"),
        "energy_loss": (out.energy_loss, "E"),
        "work_compression": (out.work_compression, "E"),
        "work_restitution": (out.work_restitution, "E"),
        "a": (out.a, "A"),
        "b": (out.b, "A"),
        "c": (out.c, "A"),
    }
    for n, body in (("1", out.body1), ("2", out.body2)):
        fields.update({"u" + n: (body.u, "V"), "v" + n: (body.v, "V"), "w" + n: (body.omega, "W" + n)})
    for i, (F, N) in enumerate(out.path.tolist()):
        fields.update({f"path{i}F": (F, "J"), f"path{i}N": (N, "J")})
    return fields


def _scales(out: ib.Outcome) -> dict[str, float]:
    """The natural size of each dimension in an outcome, to measure rounding against."""
    J = max(abs(out.I_N), abs(out.I_F))
    V = max(abs(out.S0), out.C0, *(abs(getattr(b, f)) for b in (out.body1, out.body2) for f in ("u", "v")))
    W1, W2 = _spin_scales(out, V)
    E = 0.5 * (out.S0**2 / out.a + out.C0**2 / out.b)
    return {"J": J, "V": V, "W1": W1, "W2": W2, "E": max(E, abs(out.work_compression)), "A": max(out.a, out.b)}


def _spin_scales(out: ib.Outcome, V: float) -> tuple[float, float]:
    """omega's own scale for each body: its size, or V over the body's largest length."""
    return tuple(  # type: ignore[return-value]
        max(abs(b.omega), 0.0 if b.is_fixed else V / max(b.k, abs(b.x), abs(b.y))) for b in (out.body1, out.body2)
    )


def _assert_strict_json(out: ib.Outcome) -> None:
    text = json.dumps(out.to_dict(), allow_nan=False)
    assert "Infinity" not in text and "NaN" not in text


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.filter_too_much])
@given(
    impacts(),
    st.sampled_from(ib.LAWS),
    st.integers(-EXPONENT, EXPONENT),
    st.integers(-EXPONENT, EXPONENT),
    st.integers(-EXPONENT, EXPONENT),
)
@example(
    (ib.Body(mass=2.0, k=0.3, x=0.1, y=0.5, u=1.0, v=-2.0), ib.Body.fixed(), 0.5, 0.3, 0.3), "poisson", 498, 0, 498
)
@example(
    (ib.Body(mass=2.0, k=0.3, x=0.1, y=0.5, u=1.0, v=-2.0), ib.Body.fixed(), 0.5, 0.3, 0.3), "stronge", -498, 0, -498
)
@example(  # energies near 1.8e308 J: the energy scale S0**2/2a + C0**2/2b overflows, the answers do not
    (ib.Body(mass=1.0, k=2.0, x=1.0, y=1.0, u=3.0, omega=3.0), ib.Body.fixed(), 0.0, 0.0, 0.0), "poisson", 24, 0, 498
)
def test_scaled_problem_gives_the_scaled_answer(case: tuple, law: str, eM: int, eL: int, eV: int) -> None:
    b1, b2 = case[:2]
    # A lever arm of 5e-324 m on a body of 1 m is rounded when the solver divides
    # out a length scale; the sign of a slope of -5e-324 (Fig. 4 b or c) then may not
    # survive. Relative sizes below the normal range are pinned below instead.
    assume(all(v == 0 or abs(v) >= 2.0**-900 for b in (b1, b2) for v in (b.x, b.y, b.u, b.v, b.omega)))
    assume(check_scaled(case, law, eM, eL, eV))


@pytest.mark.parametrize(
    ("case", "eM", "eL", "eV"),
    [
        # subnormal lever arms and slips (S0 = 5e-324), scaled where they stay exact
        ((ib.Body(mass=1.0, k=2.0, x=1.0, y=5e-324, omega=1.0), ib.Body.fixed(), 0.0, 0.0, 0.0), 0, 0, 1),
        ((ib.Body(mass=1.0, k=1.0, x=1.0, y=5e-324, omega=1.0), ib.Body(mass=1.0, k=1.0), 0.0, 1.0, 1.0), 0, 0, 3),
        # a lever arm of 5e-324 m: velocities scaled, lengths left as they are (Fig. 4c kept)
        ((ib.Body(mass=1.0, k=0.5, x=5e-324, y=1.0, v=-0.5, omega=0.5), ib.Body.fixed(), 0.0, 1.0, 1.0), 0, 0, -20),
    ],
)
def test_subnormal_levers_and_slips_scale(case: tuple, eM: int, eL: int, eV: int) -> None:
    """Edges found with 10x the examples: the problem scaled where its inputs stay exact."""
    assert check_scaled(case, "poisson", eM, eL, eV)


def check_scaled(case: tuple, law: str, eM: int, eL: int, eV: int) -> bool:
    """The problem scaled by 2**eM kg, 2**eL m, 2**eV m/s gives the base answers scaled.

    False (nothing checked) when the scaled inputs do not represent the scaled
    problem exactly.
    """
    b1, b2, e, mu, mu_s = case
    base = ib.solve(b1, b2, e=e, mu=mu, mu_static=mu_s, law=law)  # type: ignore[arg-type]
    dims = {"J": eM + eV, "V": eV, "W1": eV - eL, "W2": eV - eL, "E": eM + 2 * eV, "A": -eM}
    expected: dict[str, float] = {}
    beyond = []
    for name, (value, dim) in _fields(base).items():
        try:
            expected[name] = math.ldexp(value, dims[dim])
        except OverflowError:
            beyond.append(name)
    s1, s2 = _scaled(b1, eM, eL, eV), _scaled(b2, eM, eL, eV)
    # The scaled bodies must be the scaled problem: no input and no term of
    # eqs. (9, 10) rounded in the subnormal range (omega*y = 0.5*5e-324 is 0).
    if not (_scaled(s1, -eM, -eL, -eV) == b1 and _scaled(s2, -eM, -eL, -eV) == b2):
        return False
    if ib.routh.approach_velocities(s1, s2) != (expected["S0"], expected["C0"]):
        return False
    if beyond:
        with pytest.raises(ValueError, match="beyond the float range"):
            ib.solve(s1, s2, e=e, mu=mu, mu_static=mu_s, law=law)  # type: ignore[arg-type]
        return True
    out = ib.solve(s1, s2, e=e, mu=mu, mu_static=mu_s, law=law)  # type: ignore[arg-type]
    _assert_strict_json(out)
    assert out.regime == base.regime and out.diagram == base.diagram
    tiny = 2.0**-1022  # below the normal range the scaled answer carries absolute rounding only
    scales = _scales(base)
    for name, (got, dim) in _fields(out).items():
        try:
            scale = math.ldexp(scales[dim], dims[dim])
        except OverflowError:  # the energy scale may pass 1.8e308 J while this energy does not
            scale = abs(expected[name])
        assert math.isfinite(got), name
        assert abs(got - expected[name]) <= 1e-12 * max(abs(expected[name]), scale) + 4 * tiny, name
    return True


def _log_magnitude() -> st.SearchStrategy[float]:
    """A float of either sign from 1e-150 to 1e150 in magnitude, or zero."""
    magnitude = st.floats(-150.0, 150.0).map(lambda t: 10.0**t)
    return st.just(0.0) | st.tuples(st.sampled_from([-1.0, 1.0]), magnitude).map(lambda sm: sm[0] * sm[1])


@st.composite
def extreme_bodies(draw: st.DrawFn) -> ib.Body:
    positive = st.floats(-150.0, 150.0).map(lambda t: 10.0**t)
    return ib.Body(
        mass=draw(positive),
        k=draw(positive),
        x=draw(_log_magnitude()),
        y=abs(draw(_log_magnitude())),
        u=draw(_log_magnitude()),
        v=draw(_log_magnitude()),
        omega=draw(_log_magnitude()),
    )


@settings(max_examples=300, deadline=None)
@given(
    extreme_bodies(),
    extreme_bodies() | st.just(ib.Body.fixed()),
    st.floats(0.0, 1.0),
    st.floats(0.0, 1e3),
    st.sampled_from(ib.LAWS),
)
@example(ib.Body(mass=1.0, k=1e-200, x=0.5, y=0.5, v=-1.0), ib.Body.fixed(), 0.5, 0.3, "poisson")
@example(ib.Body(mass=1.0, k=1e-70, x=0.1, y=0.5, u=0.3, v=-1.0), ib.Body.fixed(), 0.5, 0.9, "poisson")  # sticks
@example(ib.Body(mass=1.0, k=1e-157, x=0.5, y=0.5, v=-1.0), ib.Body.fixed(), 0.5, 0.3, "poisson")
@example(ib.Body(mass=1e-300, k=0.3, x=0.1, y=0.5, v=-1.0), ib.Body.fixed(), 0.5, 0.3, "poisson")
@example(ib.Body(mass=1.0, k=0.3, x=0.1, y=0.5, u=1e300, v=-1e300), ib.Body.fixed(), 0.5, 0.3, "stronge")
def test_every_valid_input_is_finite_or_names_the_range(
    body1: ib.Body, body2: ib.Body, e: float, mu: float, law: str
) -> None:
    """Masses, lengths and velocities drawn apart, each from 1e-150 to 1e150:
    a finite outcome with strict JSON, or a ValueError; ``solve_batch`` gives
    the same bits, or marks the row invalid with a reason and NaN, never inf."""
    columns: dict[str, Any] = {}
    for n, b in (("1", body1), ("2", body2)):
        columns.update({"m" + n: b.mass, "k" + n: b.k, "x" + n: b.x, "y" + n: b.y})
        columns.update({"u" + n: b.u, "v" + n: b.v, "w" + n: b.omega})
    row = solve_batch(**columns, e=e, mu=mu, law=law)
    try:
        out = ib.solve(body1, body2, e=e, mu=mu, law=law)  # type: ignore[arg-type]
    except ValueError as error:
        assert "range" in str(error) or "not approaching" in str(error)
        assert not row["valid"] and REASONS[int(row["reason"])] != "ok"
        assert math.isnan(float(row["I_N"])) and math.isnan(float(row["energy_loss"]))
        return
    _assert_strict_json(out)
    if law != "stronge":  # Stronge's law takes a square root: no exact rational answer
        assert_spins_exact(out, body1, body2, e, mu, law)
    assert row["valid"]
    got = {name: float(row[name]) for name in ("I_N", "I_F", "u1", "v1", "w1", "energy_loss")}
    assert got == {
        "I_N": out.I_N,
        "I_F": out.I_F,
        "u1": out.body1.u,
        "v1": out.body1.v,
        "w1": out.body1.omega,
        "energy_loss": out.energy_loss,
    }


OMEGA_BOUND = 1e-12
"""omega after the impact, within this fraction of its own scale (its size, or V over the
body's largest length) of the exact rational answer."""


def exact_spins(body1: ib.Body, body2: ib.Body, e: float, mu: float, law: str) -> tuple[Fraction, Fraction]:
    """omega of both bodies after the impact, in exact rational arithmetic (eqs. 3, 6, 9-15)."""

    def geometry(b: ib.Body) -> tuple[Fraction, Fraction, Fraction, Fraction]:
        return (Fraction(0), Fraction(1), Fraction(0), Fraction(0)) if b.is_fixed else (
            1 / Fraction(b.mass), Fraction(b.k), Fraction(b.x), Fraction(b.y))  # fmt: skip

    (im1, k1, x1, y1), (im2, k2, x2, y2) = geometry(body1), geometry(body2)
    p1, p2, base = im1 / k1**2, im2 / k2**2, im1 + im2
    a, b = base + p1 * y1**2 + p2 * y2**2, base + p1 * x1**2 + p2 * x2**2
    c = p1 * x1 * y1 - p2 * x2 * y2
    w1, w2 = Fraction(body1.omega), Fraction(body2.omega)
    S0 = Fraction(body1.u) + w1 * y1 - Fraction(body2.u) + w2 * y2
    C0 = Fraction(body2.v) - w2 * x2 - Fraction(body1.v) + w1 * x1
    mu_q = Fraction(mu)
    vertices, *_ = impulse_path(S0, C0, a, b, c, a * b - c * c, Fraction(e), mu_q, mu_q, law)
    F, N = vertices[-1]
    return w1 + (-F * y1 - N * x1) * p1, w2 + (N * x2 - F * y2) * p2


def assert_spins_exact(out: ib.Outcome, body1: ib.Body, body2: ib.Body, e: float, mu: float, law: str) -> None:
    """Both omegas of ``out`` within :data:`OMEGA_BOUND` of the exact answer, on omega's own scale."""
    V = max(abs(out.S0), out.C0, *(abs(getattr(b, f)) for b in (out.body1, out.body2) for f in ("u", "v")))
    scales = _spin_scales(out, V)
    for body, scale, exact in zip((out.body1, out.body2), scales, exact_spins(body1, body2, e, mu, law), strict=True):
        if body.is_fixed:
            continue
        error = abs(Fraction(body.omega) - exact)
        assert error <= OMEGA_BOUND * max(abs(exact), Fraction(scale)), (body.omega, float(exact), scale)


@pytest.mark.parametrize("law", ["poisson", "newton", "newton-lcp"])
@pytest.mark.parametrize("k", [1e-3, 1e-8, 1e-40, 1e-70])
@pytest.mark.parametrize("second", ["ground", "body"])
def test_omega_of_a_sticking_body_with_a_small_k_is_exact(k: float, second: str, law: str) -> None:
    """A body that sticks with k far below its lever arms: the torque -I_F*y - I_N*x is a
    small difference of large terms (omega was 30 % off at k = 1e-8, 1e63 rad/s at 1e-40);
    formed phase by phase without the cancelling terms, omega is exact to rounding."""
    body1 = ib.Body(mass=1.0, k=k, x=0.1, y=0.5, u=0.3, v=-1.0)
    body2 = ib.Body.fixed() if second == "ground" else ib.Body(mass=2.0, k=0.4, x=-0.2, y=0.3)
    out = ib.solve(body1, body2, e=0.5, mu=0.9, law=law)  # type: ignore[arg-type]
    assert out.regime == "sticking"
    assert_spins_exact(out, body1, body2, 0.5, 0.9, law)
    w1, _ = exact_spins(body1, body2, 0.5, 0.9, law)
    assert out.body1.omega == pytest.approx(float(w1), rel=1e-14)


def test_the_issue_examples_give_answers_or_name_the_range() -> None:
    """k = 1e-200 (k**2 underflows) and k = 1e-157 name body1.k and its range; a mass of
    1e-300 kg and velocities of 1e300 m/s are solved (a, b, c near 1e300 1/kg) or
    named (an energy of ~1e600 J)."""
    body = {"mass": 2.0, "k": 0.3, "x": 0.1, "y": 0.5, "u": 1.0, "v": -2.0}
    for k in (1e-200, 1e-157):
        with pytest.raises(ValueError, match=r"body1\.k = .* representable range"):
            ib.solve(ib.Body(**{**body, "k": k}), ib.Body.fixed(), e=0.5, mu=0.3)
    light = ib.solve(ib.Body(**{**body, "mass": 1e-300}), ib.Body.fixed(), e=0.5, mu=0.3)
    _assert_strict_json(light)
    assert light.a == pytest.approx(ib.solve(ib.Body(**body), ib.Body.fixed(), e=0.5, mu=0.3).a * 2e300, rel=1e-15)
    with pytest.raises(ValueError, match="energy_loss.*beyond the float range"):
        ib.solve(ib.Body(**{**body, "u": 1e300, "v": -1e300}), ib.Body.fixed(), e=0.5, mu=0.3)


def test_numpy_scalars_are_numbers() -> None:
    """np.int64 and np.float32 inputs become floats of the same value."""
    b = ib.Body(mass=np.int64(2), k=np.float32(0.5), x=np.float64(0.1), y=1, v=np.float32(-1.0))
    assert b.mass == 2.0 and type(b.mass) is float and b.k == 0.5 and type(b.k) is float
    out = ib.solve(b, ib.Body.fixed(), e=np.float32(0.5), mu=np.int64(0))
    ref = ib.solve(ib.Body(mass=2.0, k=0.5, x=0.1, y=1.0, v=-1.0), ib.Body.fixed(), e=0.5, mu=0.0)
    assert out.to_dict() == ref.to_dict()
    with pytest.raises(TypeError, match="Body.mass"):
        ib.Body(mass=np.bool_(True), k=1.0)
