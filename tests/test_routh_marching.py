"""An independent check of the solver's event logic: march the impulse diagram.

The closed form decides, event by event, whether sliding stops, sticks or
reverses. Here the same impact is marched in small steps of I_N with nothing
but the seed's rules written as a Coulomb sign law:
``dI_F = mu * sign(S) * dI_N`` (eqs. 1-6 through eqs. 11, 12), where a slip
that would change sign within a step is held at zero when the friction cone
allows it (``|c| <= mu a``: the step then follows the no-sliding line) and
otherwise turns at the zero it crosses within the step. Compression ends
where C crosses zero; Poisson's law ends the march at (1 + e) times that I_N.
S and C are linear within a step, so each step is exact, and the march
carries only the rounding of its ~20 000 steps. No event of the closed form
is used: agreement checks the event logic itself, not only its rounding
(which ``test_routh.py`` checks in exact arithmetic).
"""

from __future__ import annotations

import math

import pytest
from hypothesis import assume, example, given, settings
from hypothesis import strategies as st

import impactbench as ib


def march(S0: float, C0: float, a: float, b: float, c: float, e: float, mu: float, steps: int, I_hint: float):
    """(I_F, I_N) at the end of a Poisson impact, marched in ``steps`` pieces of about I_hint.

    A step that would carry the slip through zero ends there (or follows the
    no-sliding line when the cone allows sticking); a step that carries C
    through zero ends there and fixes I_c.
    """
    h = I_hint / steps
    F = N = 0.0
    S, C = S0, C0
    I_c = None
    while True:
        end = math.inf if I_c is None else (1 + e) * I_c
        h_step = min(h, end - N)
        if h_step <= 1e-15 * I_hint:
            return F, N
        sense = math.copysign(1.0, S) if S != 0 else -math.copysign(1.0, c)
        dF = sense * mu * h_step
        S_next = S - a * dF - c * h_step
        # Opposite signs, compared without multiplying: S * S_next of a subnormal slip underflows to -0.0.
        if S == 0 or S < 0 < S_next or S_next < 0 < S:
            if abs(c) <= mu * a:  # the cone holds: follow the no-sliding line
                dF = (S - c * h_step) / a
                S_next = 0.0
            elif S != 0:  # slide to S = 0; the next step slides the other way
                f = S / (S - S_next)
                h_step, dF, S_next = h_step * f, dF * f, 0.0
        C_next = C - c * dF - b * h_step
        if I_c is None and C_next <= 0 < C:  # compression ends within the step
            g = C / (C - C_next)
            h_step, dF, S_next, C_next = h_step * g, dF * g, S + (S_next - S) * g, 0.0
            I_c = N + h_step
        F, N, S, C = F + dF, N + h_step, S_next, C_next


@settings(max_examples=400, deadline=None)
@example(mass=1.0, k=0.5, x=-1.0, y=0.5, u=-5e-324, v=-1.0, omega=0.0, e=0.0, mu=1.0)  # |c| = mu*a, subnormal S0
@given(
    mass=st.floats(0.1, 10.0),
    k=st.floats(0.02, 1.0),
    x=st.floats(-1.0, 1.0),
    y=st.floats(0.0, 1.0),
    u=st.floats(-2.0, 2.0),
    v=st.floats(-2.0, -0.05),
    omega=st.floats(-5.0, 5.0),
    e=st.floats(0.0, 1.0),
    mu=st.floats(0.0, 1.5),
)
def test_marching_the_diagram_gives_the_closed_form(
    mass: float, k: float, x: float, y: float, u: float, v: float, omega: float, e: float, mu: float
) -> None:
    body = ib.Body(mass=mass, k=k, x=x, y=y, u=u, v=v, omega=omega)
    _, C0 = ib.routh.approach_velocities(body, ib.Body.fixed())
    assume(C0 > 0.05)
    out = ib.solve(body, ib.Body.fixed(), e=e, mu=mu)
    scale = out.I_N + abs(out.I_F)
    F, N = march(out.S0, out.C0, out.a, out.b, out.c, e, mu, 20_000, out.I_N)
    # Rounding of 20 000 steps, each ~1e-16 of the scale.
    assert N == pytest.approx(out.I_N, abs=1e-10 * scale)
    assert F == pytest.approx(out.I_F, abs=1e-10 * scale)


@pytest.mark.parametrize("kind", ["a", "b", "c", "d"])
def test_marching_reproduces_each_fig4_example(kind: str) -> None:
    from impactbench.examples import fig4

    out = fig4(kind).solve()
    F, N = march(out.S0, out.C0, out.a, out.b, out.c, out.e, out.mu, 50_000, out.I_N)
    scale = out.I_N + abs(out.I_F)
    assert N == pytest.approx(out.I_N, abs=1e-10 * scale)
    assert F == pytest.approx(out.I_F, abs=1e-10 * scale)
