"""Routh's impulse-diagram solution of a planar rigid-body impact with friction.

The symbols follow the paper *General Solution of the Rigid Body Impact Problem* (``docs/equations.md``) so that a reader can
keep the paper open beside the code:

- ``S0``, ``C0``: sliding and compression velocities before impact (eqs. 9, 10);
- ``a``, ``b``, ``c``: the constants of eq. (13), so that along the impact
  ``S = S0 - a*I_F - c*I_N`` (eq. 11) and ``C = C0 - c*I_F - b*I_N`` (eq. 12);
- ``I_N``: the normal impulse on body 1 (+y), ``I_F``: the friction impulse,
  acting on body 1 as ``-I_F`` along x (eq. 1).

The representative point leaves (0, 0) with slope ``dI_F/dI_N = mu*sign(S0)``
(sliding). If it reaches the no-sliding line (eq. 14) it either sticks along
it (``dI_F/dI_N = -c/a``, when ``|c| <= mu_static*a``) or slides back
(reversal, slope ``-mu*sign(c)``). Compression ends on the line of maximum
compression (eq. 15, ``C = 0``); the impact ends where the restitution law
says. Every segment is a straight line, so each event is found in closed
form: there is no time stepping and no iteration.

``det = a*b - c**2`` is formed as a sum of non-negative terms (see
:func:`impact_constants`), which keeps sticking with a nearly singular mass
matrix (small radius of gyration) accurate.
"""

from __future__ import annotations

import math
from typing import Any, Literal, NamedTuple

import numpy as np
import numpy.typing as npt

from .body import Body

__all__ = [
    "LAWS",
    "REGIMES",
    "Outcome",
    "impact_constants",
    "solve",
]

Law = Literal["poisson", "newton", "stronge", "newton-lcp"]
LAWS: tuple[str, ...] = ("poisson", "newton", "stronge", "newton-lcp")
REGIMES: tuple[str, ...] = ("sliding", "sticking", "reversal")
"""Regime names; their index is the integer code of :func:`impactbench.solve_batch`."""

SLIDING, STICKING, REVERSAL = 0, 1, 2
_ENERGY_GAIN_TOLERANCE = 1e-9
"""Energy gains below this fraction of the impact's energy scale are rounding."""


class Outcome(NamedTuple):
    """The result of one impact: impulses, regime, path and post-impact bodies.

    Impulses are in N*s, velocities in m/s, energies in J. ``path`` is the
    (n, 2) array of (I_F, I_N) vertices of the representative point, from
    (0, 0) to (I_F, I_N); ``compression`` is the point where compression ends.
    An immutable record (a NamedTuple, like pymunk's query results: cheap to
    make, which the scalar solver's speed needs).
    """

    I_N: float
    I_F: float
    regime: str
    diagram: str
    body1: Body
    body2: Body
    path: npt.NDArray[np.float64]
    energy_loss: float
    energy_gain_warning: bool
    law: str
    e: float
    mu: float
    mu_static: float
    S0: float
    C0: float
    a: float
    b: float
    c: float
    S_end: float
    """Sliding velocity after impact (eq. 11), m/s."""
    C_end: float
    """Compression velocity after impact (eq. 12), m/s; negative when separating."""
    compression: tuple[float, float]
    """(I_F, I_N) where compression ends (C = 0), N*s."""
    work_compression: float
    """Work absorbed by the normal impulse during compression, J (>= 0)."""
    work_restitution: float
    """Work returned by the normal impulse during restitution, J (>= 0)."""

    @property
    def e_kinematic(self) -> float:
        """Newton's coefficient of the result, ``-C_end / C0``."""
        return -self.C_end / self.C0

    @property
    def e_energetic(self) -> float:
        """Stronge's coefficient of the result, sqrt(restitution / compression work)."""
        if self.work_compression <= 0.0:
            return 0.0
        return math.sqrt(max(self.work_restitution, 0.0) / self.work_compression)

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready dictionary of every field."""

        def body(b: Body) -> dict[str, float | None]:
            return {
                "mass": None if b.is_fixed else b.mass,
                "k": b.k,
                "x": b.x,
                "y": b.y,
                "u": b.u,
                "v": b.v,
                "omega": b.omega,
            }

        return {
            "I_N": self.I_N,
            "I_F": self.I_F,
            "regime": self.regime,
            "diagram": self.diagram,
            "body1": body(self.body1),
            "body2": body(self.body2),
            "path": self.path.tolist(),
            "energy_loss": self.energy_loss,
            "energy_gain_warning": self.energy_gain_warning,
            "law": self.law,
            "e": self.e,
            "mu": self.mu,
            "mu_static": self.mu_static,
            "S0": self.S0,
            "C0": self.C0,
            "a": self.a,
            "b": self.b,
            "c": self.c,
            "S_end": self.S_end,
            "C_end": self.C_end,
            "compression": list(self.compression),
            "work_compression": self.work_compression,
            "work_restitution": self.work_restitution,
            "e_kinematic": self.e_kinematic,
            "e_energetic": self.e_energetic,
        }


def impact_constants(body1: Body, body2: Body) -> tuple[float, float, float, float]:
    """The constants ``a``, ``b``, ``c`` of eq. (13) and ``det = a*b - c**2``.

    Units 1/kg. ``det`` is expanded as
    ``A**2 + A*(X + Y) + p1*p2*(x1*y2 + x2*y1)**2`` with ``A = 1/M1 + 1/M2``,
    ``p = 1/(M k**2)``, ``X = p1 x1**2 + p2 x2**2``, ``Y = p1 y1**2 + p2 y2**2``:
    every term is non-negative, so it carries no cancellation.
    """
    im1 = 0.0 if body1.is_fixed else 1.0 / body1.mass
    im2 = 0.0 if body2.is_fixed else 1.0 / body2.mass
    p1 = im1 / (body1.k * body1.k)
    p2 = im2 / (body2.k * body2.k)
    x1, y1, x2, y2 = body1.x, body1.y, body2.x, body2.y
    base = im1 + im2
    rot_y = p1 * y1 * y1 + p2 * y2 * y2
    rot_x = p1 * x1 * x1 + p2 * x2 * x2
    a = base + rot_y
    b = base + rot_x
    c = p1 * x1 * y1 - p2 * x2 * y2
    cross = x1 * y2 + x2 * y1
    det = base * base + base * (rot_x + rot_y) + p1 * p2 * cross * cross
    return a, b, c, det


def impulse_path(
    S0: Any, C0: Any, a: Any, b: Any, c: Any, det: Any, e: Any, mu: Any, mu_static: Any, law: str
) -> tuple[list[tuple[Any, Any]], int, str, Any, Any, tuple[Any, Any], Any, Any, Any]:
    """The impulse diagram of one impact, from the seed's constants alone.

    Written with ``+ - * /`` and comparisons only (``math.sqrt`` for the
    Stronge law), so that it runs unchanged on :class:`fractions.Fraction` for exact
    cross-checks. ``C0 > 0`` and valid coefficients are the caller's duty.

    The path has at most two straight phases: phase 1 from I_N = 0, and phase
    2 from ``I1`` where phase 1 reaches the no-sliding line (eq. 14). Each
    phase is given by its slope dI_F/dI_N (``sig``) and the rates dS/dI_N,
    dC/dI_N that follow from eqs. (11, 12).

    Returns ``(vertices, regime, diagram, S_end, C_end, compression,
    energy_loss, work_compression, work_restitution)``; vertices are
    (I_F, I_N) pairs, regime an index into :data:`REGIMES`.
    """
    if law == "newton-lcp":
        return _newton_lcp(S0, C0, a, b, c, det, e, mu, mu_static)
    zero = S0 - S0
    # The phase that follows S = 0: sticking along eq. (14), or sliding the way c pushes.
    if abs(c) <= mu_static * a:
        sig2, dS2, dC2, kind2 = -c / a, zero, -det / a, STICKING
    else:
        sig2 = -mu if c > 0 else mu
        dS2, dC2, kind2 = -(a * sig2 + c), -(b + c * sig2), REVERSAL
    I1 = None  # I_N where phase 1 reaches the no-sliding line, if it does
    if S0 != 0:
        s = 1 if S0 > 0 else -1
        sig1 = s * mu
        dS1, dC1, kind1 = -(a * sig1 + c), -(b + c * sig1), SLIDING
        stop_rate = a * mu + s * c  # -dS/dI_N along the sense of sliding
        if stop_rate > 0:
            I1 = abs(S0) / stop_rate
            F1, C1 = sig1 * I1, C0 + dC1 * I1
    else:  # no phase 1: the contact sticks at once or slides from the first instant
        s = 0
        sig1, dS1, dC1 = sig2, dS2, dC2
        kind1 = STICKING if kind2 == STICKING else SLIDING

    # Maximum compression, C = 0 (eq. 15). C falls in phase 2 always; in phase 1
    # it may grow (b + c*sig1 < 0), and then phase 2 exists (a*b > c**2).
    Ic1 = C0 / (-dC1) if dC1 < 0 else None
    if Ic1 is not None and (I1 is None or Ic1 <= I1):
        in_phase1 = True
        I_c, F_c = Ic1, sig1 * Ic1
        work_c = C0 * I_c / 2
    elif I1 is not None:
        in_phase1 = False
        I_c = I1 + C1 / (-dC2)
        F_c = F1 + sig2 * (I_c - I1)
        work_c = (C0 + C1) * I1 / 2 + C1 * (I_c - I1) / 2
    else:  # cannot happen for a positive definite mass matrix
        raise ArithmeticError("compression never ends: the mass matrix is not positive definite")

    # End of the impact, by the restitution law.
    if law == "poisson":
        I_end = (1 + e) * I_c
    elif law == "newton":  # C = -e*C0, C falling linearly in each phase after I_c
        I_end = I_c + e * C0 / (-(dC1 if in_phase1 else dC2))
        if in_phase1 and I1 is not None and I_end > I1:
            I_end = I1 + (C1 + e * C0) / (-dC2)
    elif law == "stronge":  # work returned since I_c = e**2 * work_c
        work = e * e * work_c
        span = I1 - I_c if in_phase1 and I1 is not None else None
        if span is not None and work > -dC1 * span * span / 2:
            work -= -dC1 * span * span / 2
            # -C1*d + beta*d**2/2 = work with C1 <= 0, solved without cancellation.
            beta = -dC2
            I_end = I1 + 2 * work / (-C1 + math.sqrt(C1 * C1 + 2 * beta * work))
        else:
            beta = -(dC1 if in_phase1 else dC2)
            I_end = I_c + math.sqrt(2 * work / beta)
    else:
        raise ValueError(f"law must be one of {', '.join(LAWS)}; got {law!r}")

    # Vertices, end values and the energy lost: the integral of S dI_F + C dI_N,
    # exact by trapezoids because S and C are linear along each straight piece.
    if I1 is not None and I1 < I_end:
        d = I_end - I1
        F_end, S_end, C_end = F1 + sig2 * d, dS2 * d, C1 + dC2 * d
        vertices = [(zero, zero), (F1, I1), (F_end, I_end)]
        normal_work = (C0 + C1) * I1 / 2 + (C1 + C_end) * d / 2
        energy_loss = S0 * F1 / 2 + S_end * sig2 * d / 2 + normal_work
        regime = kind2
    else:
        F_end, S_end, C_end = sig1 * I_end, S0 + dS1 * I_end, C0 + dC1 * I_end
        vertices = [(zero, zero), (F_end, I_end)]
        normal_work = (C0 + C_end) * I_end / 2
        energy_loss = (S0 + S_end) * F_end / 2 + normal_work
        regime = kind1
    diagram = _diagram(regime, s, sig2)
    return (
        vertices,
        regime,
        diagram,
        S_end,
        C_end,
        (F_c, I_c),
        energy_loss,
        work_c,
        work_c - normal_work,
    )


def _diagram(regime: int, s: int, last_sigma: Any) -> str:
    """The seed's Fig. 4 type: a (sliding), b/c (sticking), d (reversal)."""
    if regime == SLIDING:
        return "a"
    if regime == REVERSAL:
        return "d"
    # Sticking: b if friction keeps acting in the forward sense of sliding
    # (I_F keeps growing, or stays), c if it turns to hold back a backward slip.
    # A contact that sticks from S0 = 0 has no forward sense: b.
    return "c" if s != 0 and s * last_sigma < 0 else "b"


def _newton_lcp(
    S0: Any, C0: Any, a: Any, b: Any, c: Any, det: Any, e: Any, mu: Any, mu_static: Any
) -> tuple[list[tuple[Any, Any]], int, str, Any, Any, tuple[Any, Any], Any, Any, Any]:
    """One velocity-level impulse with Newton restitution and a Coulomb cone.

    Stick if the impulse that makes ``S = 0`` and ``C = -e*C0`` lies inside the
    cone ``|I_F| <= mu_static*I_N``; otherwise slide at ``mu`` in the sense
    that leaves the final slip and the friction consistent.
    """
    target_N = (1 + e) * C0
    F = (b * S0 - c * target_N) / det
    N = (a * target_N - c * S0) / det
    zero = S0 - S0
    if N >= 0 and abs(F) <= mu_static * N:
        vertices = [(zero, zero), (F, N)]
        s = 1 if S0 > 0 else (-1 if S0 < 0 else 0)
        regime = STICKING
        S_end = zero
        diagram = _diagram(regime, s, F)
    else:
        first = 1 if S0 > 0 else (-1 if S0 < 0 else (1 if c < 0 else -1))
        for sigma_sign in (first, -first):
            sigma = sigma_sign * mu
            N = target_N / (b + c * sigma)
            S_end = S0 - (a * sigma + c) * N
            if N > 0 and sigma_sign * S_end >= 0:
                break
        else:  # pragma: no cover - the cone problem always has a solution here
            raise ArithmeticError("no consistent sliding impulse")
        F = sigma * N
        vertices = [(zero, zero), (F, N)]
        regime = REVERSAL if S0 != 0 and sigma_sign * S0 < 0 else SLIDING
        diagram = "d" if regime == REVERSAL else "a"
    C_end = -e * C0
    energy_loss = (S0 + S_end) * F / 2 + (C0 + C_end) * N / 2
    # The impulse is instantaneous: split its normal work at C = 0 for reporting.
    I_c = N / (1 + e)
    work_c = C0 * I_c / 2
    work_r = e * C0 * (N - I_c) / 2
    return vertices, regime, diagram, S_end, C_end, (F / (1 + e), I_c), energy_loss, work_c, work_r


def _check_coefficients(e: float, mu: float, mu_static: float | None, law: str) -> float:
    """Validate e, mu, mu_static and law; return mu_static (defaulting to mu)."""
    if not isinstance(e, (int, float)) or not 0.0 <= e <= 1.0:
        raise ValueError(f"e must be in [0, 1], got {e!r}")
    if not isinstance(mu, (int, float)) or not mu >= 0.0 or math.isinf(mu):
        raise ValueError(f"mu must be finite and >= 0, got {mu!r}")
    if mu_static is None:
        mu_static = mu
    elif not isinstance(mu_static, (int, float)) or not mu_static >= mu or math.isinf(mu_static):
        raise ValueError(f"mu_static must be finite and >= mu ({mu!r}), got {mu_static!r}")
    if law not in LAWS:
        raise ValueError(f"law must be one of {', '.join(LAWS)}; got {law!r}")
    return float(mu_static)


def approach_velocities(body1: Body, body2: Body) -> tuple[float, float]:
    """Sliding and compression velocities before impact, ``S0`` (eq. 9) and ``C0`` (eq. 10), m/s."""
    S0 = body1.u + body1.omega * body1.y - body2.u + body2.omega * body2.y
    C0 = body2.v - body2.omega * body2.x - body1.v + body1.omega * body1.x
    return S0, C0


def solve(
    body1: Body,
    body2: Body,
    *,
    e: float,
    mu: float,
    mu_static: float | None = None,
    law: Law = "poisson",
) -> Outcome:
    """Solve the impact of body 1 (above) on body 2 (below) by Routh's method.

    ``e`` is the coefficient of restitution under ``law`` ("poisson": the
    seed's ratio of restitution to compression impulse; "newton":
    ``C_end = -e*C0``; "stronge": restitution work = ``e**2`` x compression
    work; "newton-lcp": one velocity-level impulse, as most engines solve).
    ``mu`` is the sliding friction coefficient, ``mu_static`` (default ``mu``)
    decides whether the contact sticks once sliding stops.

    Raises ``ValueError`` naming the field for invalid input, including bodies
    that are not approaching (``C0 <= 0``) and two immovable bodies.
    """
    if not isinstance(body1, Body) or not isinstance(body2, Body):
        raise TypeError("body1 and body2 must be impactbench.Body instances")
    mu_s = _check_coefficients(e, mu, mu_static, law)
    if body1.is_fixed and body2.is_fixed:
        raise ValueError("body1, body2: at most one body may be immovable (infinite mass)")
    S0, C0 = approach_velocities(body1, body2)
    if not C0 > 0.0:
        raise ValueError(f"C0 = {C0!r} m/s: the bodies are not approaching (eq. 10 needs C0 > 0)")
    a, b, c, det = impact_constants(body1, body2)
    (vertices, regime, diagram, S_end, C_end, compression, loss, work_c, work_r) = impulse_path(
        S0, C0, a, b, c, det, float(e), float(mu), mu_s, law
    )
    I_F, I_N = vertices[-1]
    path = np.array(vertices, dtype=np.float64)
    path.flags.writeable = False
    scale = 0.5 * (S0 * S0 / a + C0 * C0 / b)
    gain = -loss > _ENERGY_GAIN_TOLERANCE * scale
    return Outcome(
        I_N,
        I_F,
        REGIMES[regime],
        diagram,
        _after(body1, -I_F, I_N, -I_F * body1.y - I_N * body1.x),
        _after(body2, I_F, -I_N, I_N * body2.x - I_F * body2.y),
        path,
        loss,
        gain,
        law,
        float(e),
        float(mu),
        mu_s,
        S0,
        C0,
        a,
        b,
        c,
        S_end,
        C_end,
        compression,
        work_c,
        work_r,
    )


def _after(body: Body, impulse_x: float, impulse_y: float, moment: float) -> Body:
    """The body after the impulse (N*s along x, y) and moment of impulse (N*m*s): eqs. 1-6."""
    if body.is_fixed:
        return body
    inv_m = 1.0 / body.mass
    return body.with_velocity(
        body.u + impulse_x * inv_m,
        body.v + impulse_y * inv_m,
        body.omega + moment * inv_m / (body.k * body.k),
    )
