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
import numbers
import sys
from typing import Any, Literal, NamedTuple

import numpy as np
import numpy.typing as npt

from . import algebra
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

SLIDING, STICKING, REVERSAL = algebra.SLIDING, algebra.STICKING, algebra.REVERSAL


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
    geometry = [(0.0, 1.0, 0.0, 0.0) if b.is_fixed else (1.0 / b.mass, b.k, b.x, b.y) for b in (body1, body2)]
    return algebra.constants(*geometry[0], *geometry[1])


def impulse_path(
    S0: Any, C0: Any, a: Any, b: Any, c: Any, det: Any, e: Any, mu: Any, mu_static: Any, law: str
) -> tuple[list[tuple[Any, Any]], int, str, Any, Any, tuple[Any, Any], Any, Any, Any]:
    """The impulse diagram of one impact, from the seed's constants alone.

    :func:`impactbench.algebra.path` with the vertices as a list: it runs
    unchanged on :class:`fractions.Fraction` for exact cross-checks (but for
    the ``math.sqrt`` of the Stronge law). ``C0 > 0`` and valid coefficients
    are the caller's duty.

    Returns ``(vertices, regime, diagram, S_end, C_end, compression,
    energy_loss, work_compression, work_restitution)``; vertices are
    (I_F, I_N) pairs, regime an index into :data:`REGIMES`.
    """
    if law not in LAWS:
        raise ValueError(f"law must be one of {', '.join(LAWS)}; got {law!r}")
    (status, regime, diagram, corner, F1, I1, F_c, I_c, F, N, S_end, C_end, loss, work_c, work_r, *_) = algebra.path(
        S0, C0, a, b, c, det, e, mu, mu_static, LAWS.index(law)
    )
    if status != algebra.OK:
        raise ArithmeticError(_FAILURES[status])
    zero = S0 - S0
    vertices = [(zero, zero), (F1, I1), (F, N)] if corner else [(zero, zero), (F, N)]
    return vertices, regime, "abcd"[diagram], S_end, C_end, (F_c, I_c), loss, work_c, work_r


_FAILURES = {
    algebra.COMPRESSION_NEVER_ENDS: "compression never ends: the mass matrix is not positive definite",
    algebra.NO_SLIDING_IMPULSE: "no consistent sliding impulse",
}


def _check_coefficients(e: float, mu: float, mu_static: float | None, law: str) -> float:
    """Validate e, mu, mu_static and law; return mu_static (defaulting to mu)."""
    if (type(e) is not float and not isinstance(e, numbers.Real)) or not 0.0 <= e <= 1.0:
        raise ValueError(f"e must be in [0, 1], got {e!r}")
    if (type(mu) is not float and not isinstance(mu, numbers.Real)) or not mu >= 0.0 or math.isinf(mu):
        raise ValueError(f"mu must be finite and >= 0, got {mu!r}")
    if mu_static is None:
        mu_static = mu
    elif (
        (type(mu_static) is not float and not isinstance(mu_static, numbers.Real))
        or not mu_static >= mu
        or math.isinf(mu_static)
    ):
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

    Any finite, valid input is solved after scaling to size one
    (:func:`impactbench.algebra.solve_contact`), so every field of the
    outcome is finite. Raises ``ValueError`` naming the field for invalid
    input, including bodies that are not approaching (``C0 <= 0``), two
    immovable bodies, and inputs whose answer is beyond the float range.
    """
    if not isinstance(body1, Body) or not isinstance(body2, Body):
        raise TypeError("body1 and body2 must be impactbench.Body instances")
    mu_s = _check_coefficients(e, mu, mu_static, law)
    if body1.is_fixed and body2.is_fixed:
        raise ValueError("body1, body2: at most one body may be immovable (infinite mass)")
    b1, b2 = body1, body2
    r = algebra.solve_contact(
        b1.mass, b1.k, b1.x, b1.y, b1.u, b1.v, b1.omega,
        b2.mass, b2.k, b2.x, b2.y, b2.u, b2.v, b2.omega,
        float(e), float(mu), mu_s, _LAW_CODES[law],
    )  # fmt: skip
    if r[0] != algebra.OK:
        raise _failure(r[0], r, body1, body2, float(mu))
    return _outcome(r, body1, body2, law, float(e), float(mu), mu_s)


def _outcome(r: tuple[Any, ...], body1: Body, body2: Body, law: str, e: float, mu: float, mu_s: float) -> Outcome:
    """The :class:`Outcome` of a solved :func:`impactbench.algebra.solve_contact` tuple ``r``."""
    (_, regime, diagram, gain, corner, I_N, I_F, u1, v1, w1, u2, v2, w2,
     S_end, C_end, loss, S0, C0, a, b, c, F_c, I_c, work_c, work_r, F1, I1) = r  # fmt: skip
    vertices = [(0.0, 0.0), (F1, I1), (I_F, I_N)] if corner else [(0.0, 0.0), (I_F, I_N)]
    path = np.array(vertices, dtype=np.float64)
    path.flags.writeable = False
    return Outcome(
        I_N,
        I_F,
        REGIMES[regime],
        "abcd"[diagram],
        body1 if body1.is_fixed else body1._moving(u1, v1, w1),
        body2 if body2.is_fixed else body2._moving(u2, v2, w2),
        path,
        loss,
        gain,
        law,
        e,
        mu,
        mu_s,
        S0,
        C0,
        a,
        b,
        c,
        S_end,
        C_end,
        (F_c, I_c),
        work_c,
        work_r,
    )


_LAW_CODES = {name: code for code, name in enumerate(LAWS)}
_OUTPUT_NAMES = (
    "I_N", "I_F", "body1.u", "body1.v", "body1.omega", "body2.u", "body2.v", "body2.omega",
    "S_end", "C_end", "energy_loss", "S0", "C0", "a", "b", "c",
    "compression I_F", "compression I_N", "work_compression", "work_restitution",
)  # fmt: skip


def _failure(status: int, r: tuple[Any, ...], body1: Body, body2: Body, mu: float) -> Exception:
    """The error of an impact that :func:`impactbench.algebra.solve_contact` could not solve."""
    S0, C0 = approach_velocities(body1, body2)
    if status == algebra.NOT_APPROACHING:
        return ValueError(f"C0 = {C0!r} m/s: the bodies are not approaching (eq. 10 needs C0 > 0)")
    if status == algebra.VELOCITY_OUT_OF_RANGE:
        return ValueError(
            f"S0 = {S0!r} m/s, C0 = {C0!r} m/s: the contact velocities (eqs. 9, 10) of body1 and body2 "
            f"(u, v, and omega times x, y) must lie within the float range, |S0|, |C0| <= {_FLOAT_MAX:.3g} m/s"
        )
    if status == algebra.K_OUT_OF_RANGE:
        movable = [(n, b) for n, b in (("body1", body1), ("body2", body2)) if not b.is_fixed]
        lever = max(max(b.k, abs(b.x), abs(b.y)) for _, b in movable)
        name, body = min(movable, key=lambda nb: nb[1].k)
        return ValueError(
            f"{name}.k = {body.k!r} m is outside the representable range: a movable body's radius of "
            f"gyration must be at least {algebra.K_RATIO_MIN:.3g} times the largest k, |x|, |y| of the "
            f"movable bodies ({lever!r} m)"
        )
    if status == algebra.OUT_OF_RANGE:
        values = r[5:16] + r[16:25]
        beyond = [n for n, v in zip(_OUTPUT_NAMES, values, strict=True) if not math.isfinite(v)] or ["the path"]
        masses = f"body1.mass = {body1.mass!r} kg, body2.mass = {body2.mass!r} kg"
        return ValueError(
            f"{', '.join(beyond)} beyond the float range (|x| <= {_FLOAT_MAX:.3g}): impulses scale as "
            f"mass x velocity, energies as mass x velocity**2, a, b, c as 1/mass and friction impulses "
            f"as mu; {masses}, max(|S0|, C0) = {max(abs(S0), C0)!r} m/s, mu = {mu!r}"
        )
    return ArithmeticError(_FAILURES[status])


_FLOAT_MAX = sys.float_info.max
