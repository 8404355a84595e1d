"""An independent check of the solver's event logic: march the impulse diagram.

The closed form decides, event by event, whether sliding stops, sticks or
reverses. Here the same impact is marched in small steps of I_N with nothing
but the seed's rules written as a Coulomb sign law:
``dI_F = mu * sign(S) * dI_N`` (eqs. 1-6 through eqs. 11, 12), where a slip
that would change sign within a step is held at zero when the friction cone
allows it (``|c| <= mu a``: the step then follows the no-sliding line) and
otherwise turns. Compression ends where C crosses zero; Poisson's law ends the
march at (1 + e) times that I_N. No event of the closed form is used, so
agreement to the marching step checks the event logic itself, not only its
rounding (which ``test_routh.py`` checks in exact arithmetic).
"""

from __future__ import annotations

import math

import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

import impactbench as ib


def march(S0: float, C0: float, a: float, b: float, c: float, e: float, mu: float, steps: int, I_hint: float):
    """(I_F, I_N) at the end of a Poisson impact, marched in ``steps`` pieces of about I_hint."""
    h = I_hint / steps
    F = N = 0.0
    S, C = S0, C0
    I_c = None
    while I_c is None or N < (1 + e) * I_c:
        if I_c is not None:
            h_step = min(h, (1 + e) * I_c - N)
        else:
            h_step = h
        sense = math.copysign(1.0, S) if S != 0 else -math.copysign(1.0, c)
        dF = sense * mu * h_step
        S_next = S - a * dF - c * h_step
        if S == 0 or S_next * S < 0:
            # The slip would change sign within the step: stick if the cone allows it.
            if abs(c) <= mu * a:
                dF = (S - c * h_step) / a  # lands exactly on the no-sliding line
                S_next = 0.0
            elif S != 0:
                dF = sense * mu * h_step  # passes through zero and slides on
        C_next = C - c * dF - b * h_step
        if I_c is None and C_next <= 0 < C:
            I_c = N + h_step * C / (C - C_next)
        F, N, S, C = F + dF, N + h_step, S_next, C_next
    return F, N


@settings(max_examples=40, deadline=None)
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
    # Each step is exact except the one where the slip crosses zero or C does:
    # a few steps' worth of impulse, scale / 20 000 each.
    assert N == pytest.approx(out.I_N, abs=5e-4 * scale)
    assert F == pytest.approx(out.I_F, abs=5e-4 * scale)


@pytest.mark.parametrize("kind", ["a", "b", "c", "d"])
def test_marching_reproduces_each_fig4_example(kind: str) -> None:
    from impactbench.examples import fig4

    out = fig4(kind).solve()
    F, N = march(out.S0, out.C0, out.a, out.b, out.c, out.e, out.mu, 50_000, out.I_N)
    scale = out.I_N + abs(out.I_F)
    assert N == pytest.approx(out.I_N, abs=2e-4 * scale)
    assert F == pytest.approx(out.I_F, abs=2e-4 * scale)
