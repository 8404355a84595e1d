"""The arithmetic of one impact, written once for :func:`impactbench.solve` and :func:`impactbench.solve_batch`.

Symbols are those of :mod:`impactbench.routh` (the seed's eqs. 9-15). The
functions here use only ``+ - * /``, comparisons, ``abs``, ``math.sqrt``
(Stronge's law) and ``math.frexp`` / ``math.ldexp`` (scaling), on plain
numbers, so that the scalar solver runs them in CPython, the batch solver
compiles the very same functions with numba (IEEE arithmetic, no
reassociation, no fused multiply-add), and both give the same bits.
:func:`path` also runs on :class:`fractions.Fraction` for exact cross-checks.

Scaling. The problem is homogeneous in mass, length and time. :func:`solve_contact`
divides masses, lengths and velocities by powers of two (exact) taken from
the smallest movable mass, the largest movable length and ``max(|S0|, C0)``,
solves the problem of size one, and multiplies the answers back. A scale
between 2**-20 and 2**20 (kg, m, m/s) is left as it is: there nothing can
overflow, and scaling would give the same bits but for quantities in the
subnormal range. A problem whose answer is
beyond the float range, or whose radius of gyration is below
``K_RATIO_MIN`` times its largest lever arm, comes back with a reason code
instead of an Infinity or NaN.
"""

from __future__ import annotations

import math
from typing import Any

SLIDING, STICKING, REVERSAL = 0, 1, 2
"""Regime codes: indices into :data:`impactbench.REGIMES`."""
POISSON, NEWTON, STRONGE, NEWTON_LCP = 0, 1, 2, 3
"""Law codes: indices into :data:`impactbench.LAWS`."""

OK = 0
COMPRESSION_NEVER_ENDS = 9
NO_SLIDING_IMPULSE = 10
OUT_OF_RANGE = 11
K_OUT_OF_RANGE = 12
VELOCITY_OUT_OF_RANGE = 13
"""Status codes of :func:`solve_contact` (indices into :data:`impactbench.batch.REASONS`)."""

ENERGY_GAIN_TOLERANCE = 1e-9
"""Energy gains below this fraction of the impact's energy scale are rounding."""
K_RATIO_MIN = 2.0**-240
"""Smallest radius of gyration of a movable body, as a fraction of the largest
``k``, ``|x|``, ``|y|`` of the movable bodies (about 5.7e-73): below it the
rotational terms of eq. (13) would overflow after scaling."""
_K_RATIO_INV = 2.0**240
_UNIT_LO, _UNIT_HI = 2.0**-20, 2.0**20
"""Scales (kg, m, m/s) between which the unscaled arithmetic cannot overflow."""
_TINY = 5e-324
"""The smallest subnormal: a non-zero S0 or C0 never scales to zero."""


def after_stop(a: Any, b: Any, c: Any, det: Any, mu: Any, mus: Any) -> tuple[Any, Any, Any, int]:
    """Slope dI_F/dI_N, dS/dI_N, dC/dI_N and regime of the phase that follows S = 0.

    Sticking along the no-sliding line (eq. 14) when ``|c| <= mu_static*a``,
    else sliding the way ``c`` pushes (reversal).
    """
    if abs(c) <= mus * a:
        return -c / a, c - c, -det / a, STICKING
    sig = -mu if c > 0 else mu
    return sig, -(a * sig + c), -(b + c * sig), REVERSAL


def diagram_code(regime: int, s: int, last_sigma: Any) -> int:
    """The seed's Fig. 4 type as an index into "abcd": a sliding, b/c sticking, d reversal.

    Sticking is b if friction keeps acting in the forward sense of sliding,
    c if it turns to hold back a backward slip; a contact that sticks from
    S0 = 0 has no forward sense: b.
    """
    if regime == SLIDING:
        return 0
    if regime == REVERSAL:
        return 3
    return 2 if s != 0 and s * last_sigma < 0 else 1


def path(S0: Any, C0: Any, a: Any, b: Any, c: Any, det: Any, e: Any, mu: Any, mus: Any, law: int) -> tuple[Any, ...]:
    """The impulse diagram of one impact, from the seed's constants alone.

    ``C0 > 0`` and valid coefficients are the caller's duty. The path has at
    most two straight phases: phase 1 from I_N = 0, phase 2 from ``I1`` where
    phase 1 reaches the no-sliding line (eq. 14).

    Returns ``(status, regime, diagram, corner, F1, I1, F_c, I_c, I_F, I_N,
    S_end, C_end, energy_loss, work_compression, work_restitution, slope1,
    slope2, jump)``: ``corner`` says whether (F1, I1) is a vertex of the path;
    ``(F_c, I_c)`` is where compression ends (eq. 15); status is :data:`OK`
    or a failure. ``slope1``, ``slope2`` are dI_F/dI_N of the two phases (the
    last phase sticks when the regime is sticking) and ``jump`` a friction
    impulse taken at I_N = 0 (only the one-step impulse of newton-lcp has one):
    :func:`torques` needs them.
    """
    if law == NEWTON_LCP:
        return _newton_lcp(S0, C0, a, b, c, det, e, mu, mus)
    zero = S0 - S0
    sig2, dS2, dC2, kind2 = after_stop(a, b, c, det, mu, mus)
    s, sig1, dS1, dC1, kind1, has1, I1 = _first_phase(S0, a, b, c, mu, sig2, dS2, dC2, kind2)
    F1, C1 = (sig1 * I1, C0 + dC1 * I1) if has1 else (zero, C0)
    found, in1, I_c, F_c, work_c = _compression(C0, has1, I1, F1, C1, sig1, dC1, sig2, dC2)
    if not found:  # a mass matrix that is not positive definite to rounding
        return _failed(COMPRESSION_NEVER_ENDS, zero)
    I_end = _end_of_impact(law, e, C0, I_c, work_c, in1, has1, I1, C1, dC1, dC2)
    corner, F_end, S_end, C_end, loss, normal_work = _end_values(
        S0, C0, I_end, has1, I1, F1, C1, sig1, dS1, dC1, sig2, dS2, dC2
    )
    regime = kind2 if corner else kind1
    diagram = diagram_code(regime, s, sig2)
    return (
        OK, regime, diagram, corner, F1, I1, F_c, I_c, F_end, I_end, S_end, C_end,
        loss, work_c, work_c - normal_work, sig1, sig2, zero,
    )  # fmt: skip


def _first_phase(
    S0: Any, a: Any, b: Any, c: Any, mu: Any, sig2: Any, dS2: Any, dC2: Any, kind2: int
) -> tuple[int, Any, Any, Any, int, bool, Any]:
    """Phase 1 from I_N = 0: ``(s, slope, dS/dI_N, dC/dI_N, kind, stops, I1)``.

    ``s`` is the sense of sliding (0 for S0 = 0, when there is no phase 1 of
    its own: the contact sticks at once or slides from the first instant, as
    :func:`after_stop` says); ``stops`` whether sliding reaches S = 0, at
    I_N = ``I1`` (0 when it does not).
    """
    zero = S0 - S0
    if S0 == 0:
        return 0, sig2, dS2, dC2, (STICKING if kind2 == STICKING else SLIDING), False, zero
    s = 1 if S0 > 0 else -1
    sig1 = s * mu
    stop_rate = a * mu + s * c  # -dS/dI_N along the sense of sliding
    stops = stop_rate > 0
    I1 = abs(S0) / stop_rate if stops else zero
    return s, sig1, -(a * sig1 + c), -(b + c * sig1), SLIDING, stops, I1


def _compression(
    C0: Any, has1: bool, I1: Any, F1: Any, C1: Any, sig1: Any, dC1: Any, sig2: Any, dC2: Any
) -> tuple[bool, bool, Any, Any, Any]:
    """Maximum compression, C = 0 (eq. 15): ``(found, in phase 1, I_c, F_c, work of compression)``.

    In phase 1 if C falls there and reaches zero first, else in phase 2,
    where C always falls; not found when neither holds.
    """
    if dC1 < 0 and (not has1 or C0 / (-dC1) <= I1):
        I_c = C0 / (-dC1)
        return True, True, I_c, sig1 * I_c, C0 * I_c / 2
    if has1 and dC2 < 0:
        I_c = I1 + C1 / (-dC2)
        return True, False, I_c, F1 + sig2 * (I_c - I1), (C0 + C1) * I1 / 2 + C1 * (I_c - I1) / 2
    zero = C0 - C0
    return False, False, zero, zero, zero


def _end_values(
    S0: Any, C0: Any, I_end: Any, has1: bool, I1: Any, F1: Any, C1: Any,
    sig1: Any, dS1: Any, dC1: Any, sig2: Any, dS2: Any, dC2: Any,
) -> tuple[bool, Any, Any, Any, Any, Any]:  # fmt: skip
    """The path's end at I_N = ``I_end``: ``(corner, I_F, S_end, C_end, energy_loss, normal work)``.

    The energy lost is the integral of S dI_F + C dI_N, exact by trapezoids
    because S and C are linear along each straight piece.
    """
    if has1 and I1 < I_end:
        d = I_end - I1
        F_end, S_end, C_end = F1 + sig2 * d, dS2 * d, C1 + dC2 * d
        normal_work = (C0 + C1) * I1 / 2 + (C1 + C_end) * d / 2
        return True, F_end, S_end, C_end, S0 * F1 / 2 + S_end * sig2 * d / 2 + normal_work, normal_work
    F_end, S_end, C_end = sig1 * I_end, S0 + dS1 * I_end, C0 + dC1 * I_end
    normal_work = (C0 + C_end) * I_end / 2
    return False, F_end, S_end, C_end, (S0 + S_end) * F_end / 2 + normal_work, normal_work


def _end_of_impact(
    law: int, e: Any, C0: Any, I_c: Any, work_c: Any, in1: bool, has1: bool, I1: Any, C1: Any, dC1: Any, dC2: Any
) -> Any:
    """I_N at the end of the impact under the restitution law (C falls linearly after I_c)."""
    if law == POISSON:
        return (1 + e) * I_c
    if law == NEWTON:  # C = -e*C0
        I_end = I_c + e * C0 / (-(dC1 if in1 else dC2))
        if in1 and has1 and I_end > I1:
            I_end = I1 + (C1 + e * C0) / (-dC2)
        return I_end
    # Stronge: the work returned since I_c is e**2 times the work of compression.
    work = e * e * work_c
    span = I1 - I_c
    if in1 and has1 and work > -dC1 * span * span / 2:
        work = work - -dC1 * span * span / 2
        # -C1*d + beta*d**2/2 = work with C1 <= 0, solved without cancellation.
        beta = -dC2
        return I1 + 2 * work / (-C1 + math.sqrt(C1 * C1 + 2 * beta * work))
    beta = -(dC1 if in1 else dC2)
    return I_c + math.sqrt(2 * work / beta)


def _failed(status: int, zero: Any) -> tuple[Any, ...]:
    """A failed path: the status and zeros, typed like a solved one."""
    z = zero
    return (status, -1, 255, False, z, z, z, z, z, z, z, z, z, z, z, z, z, z)


def _lcp_slide(S0: Any, target_N: Any, a: Any, b: Any, c: Any, sigma: Any) -> tuple[Any, Any]:
    """Normal impulse and final slip of a velocity-level impulse sliding with I_F = sigma*I_N."""
    N = target_N / (b + c * sigma)
    return N, S0 - (a * sigma + c) * N


def _newton_lcp(S0: Any, C0: Any, a: Any, b: Any, c: Any, det: Any, e: Any, mu: Any, mus: Any) -> tuple[Any, ...]:
    """One velocity-level impulse with Newton restitution and a Coulomb cone.

    Stick if the impulse that makes ``S = 0`` and ``C = -e*C0`` lies inside the
    cone ``|I_F| <= mu_static*I_N``; otherwise slide at ``mu`` in the sense
    that leaves the final slip and the friction consistent.
    """
    zero = S0 - S0
    target_N = (1 + e) * C0
    F = (b * S0 - c * target_N) / det
    N = (a * target_N - c * S0) / det
    s = 1 if S0 > 0 else (-1 if S0 < 0 else 0)
    if N >= 0 and abs(F) <= mus * N:
        regime, S_end, slope, jump = STICKING, zero, zero, S0 / a  # F = S0/a - (c/a)*N
        diagram = diagram_code(STICKING, s, F)
    else:
        first = s if s != 0 else (1 if c < 0 else -1)
        sign = first
        N, S_end = _lcp_slide(S0, target_N, a, b, c, sign * mu)
        if not (N > 0 and sign * S_end >= 0):
            sign = -first
            N, S_end = _lcp_slide(S0, target_N, a, b, c, sign * mu)
            if not (N > 0 and sign * S_end >= 0):  # the cone problem has a solution here
                return _failed(NO_SLIDING_IMPULSE, zero)
        slope, jump = sign * mu, zero
        F = slope * N
        regime = REVERSAL if s != 0 and sign * S0 < 0 else SLIDING
        diagram = 3 if regime == REVERSAL else 0
    C_end = -e * C0
    loss = (S0 + S_end) * F / 2 + (C0 + C_end) * N / 2
    # The impulse is instantaneous: split its normal work at C = 0 for reporting.
    I_c = N / (1 + e)
    work_c = C0 * I_c / 2
    work_r = e * C0 * (N - I_c) / 2
    return (
        OK, regime, diagram, False, zero, zero, F / (1 + e), I_c, F, N, S_end, C_end,
        loss, work_c, work_r, slope, zero, jump,
    )  # fmt: skip


def constants(
    im1: float, k1: float, x1: float, y1: float, im2: float, k2: float, x2: float, y2: float
) -> tuple[float, float, float, float]:
    """The constants ``a``, ``b``, ``c`` of eq. (13) and ``det = a*b - c**2``, 1/kg.

    ``im`` is the inverse mass (0 for an immovable body). ``det`` is expanded
    as ``A**2 + A*(X + Y) + p1*p2*(x1*y2 + x2*y1)**2`` with ``A = im1 + im2``,
    ``p = im/k**2``, ``X = p1 x1**2 + p2 x2**2``, ``Y = p1 y1**2 + p2 y2**2``:
    every term is non-negative, so it carries no cancellation.
    """
    p1 = im1 / (k1 * k1)
    p2 = im2 / (k2 * k2)
    base = im1 + im2
    rot_y = p1 * y1 * y1 + p2 * y2 * y2
    rot_x = p1 * x1 * x1 + p2 * x2 * x2
    cross = x1 * y2 + x2 * y1
    det = base * base + base * (rot_x + rot_y) + p1 * p2 * cross * cross
    return base + rot_y, base + rot_x, p1 * x1 * y1 - p2 * x2 * y2, det


NOT_APPROACHING = 8
_NAN = math.nan


def check_inputs(
    m1: float, k1: float, x1: float, y1: float, u1: float, v1: float, w1: float,
    m2: float, k2: float, x2: float, y2: float, u2: float, v2: float, w2: float,
    e: float, mu: float, mus: float,
) -> int:  # fmt: skip
    """The first rule of :data:`impactbench.batch.REASONS` (1-7) the inputs break, or 0.

    The rules of :class:`impactbench.Body` and :func:`impactbench.solve`:
    mass NaN or <= 0 (``inf`` is an immovable body); k NaN or <= 0; a
    non-finite k, coordinate, velocity or coefficient; e outside [0, 1];
    mu < 0; mu_static < mu; both bodies immovable.
    """
    if not (m1 > 0.0 and m2 > 0.0):
        return 1
    if not (k1 > 0.0 and k2 > 0.0):
        return 2
    # x - x is 0 for a finite x and NaN for an infinite or NaN one: one sum of
    # such terms, added pairwise, tests all inputs without a branch apiece.
    zeros = (
        (((k1 - k1) + (x1 - x1)) + ((y1 - y1) + (u1 - u1)))
        + (((v1 - v1) + (w1 - w1)) + ((k2 - k2) + (x2 - x2)))
        + ((((y2 - y2) + (u2 - u2)) + ((v2 - v2) + (w2 - w2))) + (((e - e) + (mu - mu)) + (mus - mus)))
    )  # fmt: skip
    if zeros != 0.0:  # NaN compares unequal
        return 3
    if not (0.0 <= e <= 1.0):
        return 4
    if not mu >= 0.0:
        return 5
    if not mus >= mu:
        return 6
    if math.isinf(m1) and math.isinf(m2):
        return 7
    return 0


def failed_contact(status: int) -> tuple[Any, ...]:
    """The result of :func:`solve_contact` for a row that could not be solved."""
    n = _NAN
    return (status, -1, 255, False, False, n, n, n, n, n, n, n, n, n, n, n, n, n, n, n, n, n, n, n, n, n, n)


def solve_contact(
    m1: float, k1: float, x1: float, y1: float, u1: float, v1: float, w1: float,
    m2: float, k2: float, x2: float, y2: float, u2: float, v2: float, w2: float,
    e: float, mu: float, mus: float, law: int,
) -> tuple[Any, ...]:  # fmt: skip
    """One impact of valid inputs (see :func:`check_inputs`), scaled to size one and back.

    Returns ``(status, regime, diagram, gain, corner, I_N, I_F, u1, v1, w1,
    u2, v2, w2, S_end, C_end, energy_loss, S0, C0, a, b, c, F_c, I_c,
    work_compression, work_restitution, F1, I1)`` in SI units, velocities
    after the impact; ``status`` is :data:`OK`, :data:`NOT_APPROACHING`,
    :data:`VELOCITY_OUT_OF_RANGE` (S0 or C0 beyond the float range),
    :data:`K_OUT_OF_RANGE` (a movable k below ``K_RATIO_MIN`` of the largest
    lever arm), :data:`OUT_OF_RANGE` (an answer beyond the float range) or a
    failure of :func:`path`. Only an ``OK`` row is finite throughout.
    """
    S0 = u1 + w1 * y1 - u2 + w2 * y2  # eq. (9)
    C0 = v2 - w2 * x2 - v1 + w1 * x1  # eq. (10)
    if not (math.isfinite(S0) and math.isfinite(C0)):
        return failed_contact(VELOCITY_OUT_OF_RANGE)
    if not C0 > 0.0:
        return failed_contact(NOT_APPROACHING)
    fixed1, fixed2 = m1 == math.inf, m2 == math.inf
    # The scales as selects, which numba compiles without branches (their
    # outcomes vary from row to row, so branches would often be mispredicted).
    L1 = 0.0 if fixed1 else lever(k1, x1, y1)
    L2 = 0.0 if fixed2 else lever(k2, x2, y2)
    L = L1 if L1 >= L2 else L2  # the movable bodies' largest length
    if (not fixed1 and k1 * _K_RATIO_INV < L) or (not fixed2 and k2 * _K_RATIO_INV < L):
        return failed_contact(K_OUT_OF_RANGE)
    M = m1 if m1 <= m2 else m2  # the smaller mass is movable: not both are infinite
    aS0 = S0 if S0 >= 0.0 else -S0
    V = C0 if C0 >= aS0 else aS0
    # Only a scale outside the unit range is divided out: fewer lengths rounded in the subnormal range.
    eM = 0 if _UNIT_LO <= M <= _UNIT_HI else math.frexp(M)[1]
    eL = 0 if _UNIT_LO <= L <= _UNIT_HI else math.frexp(L)[1]
    eV = 0 if _UNIT_LO <= V <= _UNIT_HI else math.frexp(V)[1]
    unit = eM == 0 and eL == 0 and eV == 0
    if not unit:  # one call of _solve_unit below, so that numba inlines it once
        S0s, C0s = _scaled_velocity(S0, eV), _scaled_velocity(C0, eV)
        m1, k1, x1, y1 = ldexp(m1, -eM), ldexp(k1, -eL), ldexp(x1, -eL), ldexp(y1, -eL)
        m2, k2, x2, y2 = ldexp(m2, -eM), ldexp(k2, -eL), ldexp(x2, -eL), ldexp(y2, -eL)
    else:
        S0s, C0s = S0, C0
    r = _solve_unit(S0s, C0s, m1, k1, x1, y1, m2, k2, x2, y2, fixed1, fixed2, e, mu, mus, law)
    if not unit:
        r = _unscale(r, eM, eL, eV)
    return _assemble(r, S0, C0, u1, v1, w1, u2, v2, w2, fixed1, fixed2)


def ldexp(x: float, n: int) -> float:
    """``x * 2**n``, infinite on overflow (CPython's ``math.ldexp`` raises there, numba's does not)."""
    while n > 1000:
        x *= _TWO_1000
        n -= 1000
    while n < -1000:
        x *= _TWO_M1000
        n += 1000
    return x * math.ldexp(1.0, n)


_TWO_1000, _TWO_M1000 = 2.0**1000, 2.0**-1000


def lever(k: float, x: float, y: float) -> float:
    """The largest of k > 0, |x| and |y|: a body's length scale, m.

    Written as selects, which numba compiles without branches (the signs of
    x and y vary from row to row, so branches would often be mispredicted).
    """
    ax = x if x >= 0.0 else -x
    ay = y if y >= 0.0 else -y
    L = ax if ax > k else k
    return ay if ay > L else L


def _scaled_velocity(v: float, eV: int) -> float:
    """v / 2**eV, never rounded to zero when v is not zero."""
    scaled = ldexp(v, -eV)
    if scaled == 0.0 and v != 0.0:
        return math.copysign(_TINY, v)
    return scaled


def _solve_unit(
    S0: float, C0: float, m1: float, k1: float, x1: float, y1: float,
    m2: float, k2: float, x2: float, y2: float, fixed1: bool, fixed2: bool,
    e: float, mu: float, mus: float, law: int,
) -> tuple[Any, ...]:  # fmt: skip
    """Path, constants and velocity changes in whatever units the inputs are in.

    Returns the 15 values of :func:`path`, then ``a, b, c``, the changes
    ``du1, dv1, dw1, du2, dv2, dw2`` (eqs. 1-6), the energy-gain flag and
    ``det`` (left in these units: only its finiteness is checked).
    """
    im1 = 0.0 if fixed1 else 1.0 / m1
    im2 = 0.0 if fixed2 else 1.0 / m2
    if fixed1:  # an immovable body's geometry does not enter eq. (13)
        k1, x1, y1 = 1.0, 0.0, 0.0
    if fixed2:
        k2, x2, y2 = 1.0, 0.0, 0.0
    a, b, c, det = constants(im1, k1, x1, y1, im2, k2, x2, y2)
    p = path(S0, C0, a, b, c, det, e, mu, mus, law)
    I_F, I_N, loss = p[8], p[9], p[12]
    gain = False
    if loss < 0:  # the energy scale (two divisions) only matters when energy was gained
        gain = -loss > ENERGY_GAIN_TOLERANCE * (0.5 * (S0 * S0 / a + C0 * C0 / b))
    p1, p2 = im1 / (k1 * k1), im2 / (k2 * k2)  # 1/(M k**2), as in eq. (13)
    T1, T2 = torques(p, a, im1 + im2, p1, p2, x1, y1, x2, y2)
    return p[:15] + (
        a, b, c,
        -I_F * im1, I_N * im1, T1 * p1,  # multiplied, not divided, at the end of the path
        I_F * im2, -I_N * im2, T2 * p2,
        gain, det,
    )  # fmt: skip


def torques(
    p: tuple[Any, ...], a: Any, base: Any, p1: Any, p2: Any, x1: Any, y1: Any, x2: Any, y2: Any
) -> tuple[Any, Any]:
    """The angular impulses about the cgs of bodies 1 and 2, N*m*s, phase by phase along the path ``p``.

    ``T1 = -(I_F*y1 + I_N*x1)`` and ``T2 = I_N*x2 - I_F*y2`` (eqs. 3, 6 times
    ``M k**2``), summed over the phases of :func:`path` (and its friction
    ``jump``) with :func:`stick_levers`; ``base`` is ``1/M1 + 1/M2`` and ``p`` the
    ``1/(M k**2)`` of eq. (13).
    """
    regime, corner, I1, I_N, slope1, slope2, jump = p[1], p[3], p[5], p[9], p[15], p[16], p[17]
    sticks = regime == STICKING
    N1 = I1 if corner else I_N
    if sticks and not corner:
        q1, q2 = stick_levers(a, base, p1, p2, x1, y1, x2, y2)
    else:  # sliding: dI_F = slope dI_N
        q1, q2 = slope1 * y1 + x1, x2 - slope1 * y2
    T1, T2 = -(jump * y1 + N1 * q1), N1 * q2 - jump * y2
    if corner:
        if sticks:
            r1, r2 = stick_levers(a, base, p1, p2, x1, y1, x2, y2)
        else:
            r1, r2 = slope2 * y1 + x1, x2 - slope2 * y2
        d = I_N - I1
        T1, T2 = T1 - d * r1, T2 + d * r2
    return T1, T2


def stick_levers(a: Any, base: Any, p1: Any, p2: Any, x1: Any, y1: Any, x2: Any, y2: Any) -> tuple[Any, Any]:
    """Torques per unit normal impulse along a sticking phase: ``(q1, q2)``, m.

    A phase adds ``-q1 dI_N`` to T1 and ``q2 dI_N`` to T2. Sliding
    (dI_F = slope dI_N) gives ``q1 = slope*y1 + x1``, ``q2 = x2 - slope*y2``;
    sticking (slope = -c/a, eq. 14) ``q1 = (a*x1 - c*y1)/a``,
    ``q2 = (a*x2 + c*y2)/a``, in which the ``p1`` terms of the first and the
    ``p2`` terms of the second cancel exactly. They are written without them,
    as ``(base*x1 + p2*y2*cross)/a`` and ``(base*x2 + p1*y1*cross)/a`` with
    ``cross = x1*y2 + x2*y1``: formed as ``-I_F*y1 - I_N*x1``, the torque of a
    body with a small k would be the difference of two nearly equal numbers
    (at k = 1e-8 of the lever arm omega was off by 30 %).
    """
    cross = x1 * y2 + x2 * y1
    return (base * x1 + p2 * y2 * cross) / a, (base * x2 + p1 * y1 * cross) / a


def _unscale(r: tuple[Any, ...], eM: int, eL: int, eV: int) -> tuple[Any, ...]:
    """Results of :func:`_solve_unit` for the problem of size one, back in SI units."""
    eJ, eE = eM + eV, eM + 2 * eV  # impulse, energy
    ld = ldexp
    return (
        r[0], r[1], r[2], r[3],
        ld(r[4], eJ), ld(r[5], eJ), ld(r[6], eJ), ld(r[7], eJ), ld(r[8], eJ), ld(r[9], eJ),
        ld(r[10], eV), ld(r[11], eV),
        ld(r[12], eE), ld(r[13], eE), ld(r[14], eE),
        ld(r[15], -eM), ld(r[16], -eM), ld(r[17], -eM),
        ld(r[18], eV), ld(r[19], eV), ld(r[20], eV - eL),
        ld(r[21], eV), ld(r[22], eV), ld(r[23], eV - eL),
        r[24], r[25],
    )  # fmt: skip


def _assemble(
    r: tuple[Any, ...], S0: float, C0: float, u1: float, v1: float, w1: float,
    u2: float, v2: float, w2: float, fixed1: bool, fixed2: bool,
) -> tuple[Any, ...]:  # fmt: skip
    """The tuple of :func:`solve_contact` from the results of :func:`_solve_unit` in SI units."""
    (status, regime, diagram, corner, F1, I1, F_c, I_c, I_F, I_N, S_end, C_end, loss, work_c, work_r,
     a, b, c, du1, dv1, dw1, du2, dv2, dw2, gain, det) = r  # fmt: skip
    if status != OK:
        return failed_contact(status)
    u1p, v1p, w1p = (u1, v1, w1) if fixed1 else (u1 + du1, v1 + dv1, w1 + dw1)
    u2p, v2p, w2p = (u2, v2, w2) if fixed2 else (u2 + du2, v2 + dv2, w2 + dw2)
    vertex = ((F1 - F1) + (I1 - I1)) if corner else 0.0  # (F1, I1) is a vertex only at a corner
    zeros = (  # 0 when every value is finite, else NaN (see check_inputs)
        ((((I_N - I_N) + (I_F - I_F)) + ((u1p - u1p) + (v1p - v1p)))
         + (((w1p - w1p) + (u2p - u2p)) + ((v2p - v2p) + (w2p - w2p))))
        + ((((S_end - S_end) + (C_end - C_end)) + ((loss - loss) + (a - a)))
           + (((b - b) + (c - c)) + ((det - det) + (work_c - work_c))))
        + (((work_r - work_r) + (F_c - F_c)) + ((I_c - I_c) + vertex))
    )  # fmt: skip
    finite = zeros == 0.0
    return (
        OK if finite else OUT_OF_RANGE, regime, diagram, gain, corner,
        I_N, I_F, u1p, v1p, w1p, u2p, v2p, w2p, S_end, C_end, loss,
        S0, C0, a, b, c, F_c, I_c, work_c, work_r, F1, I1,
    )  # fmt: skip


def solve_row(
    m1: float, k1: float, x1: float, y1: float, u1: float, v1: float, w1: float,
    m2: float, k2: float, x2: float, y2: float, u2: float, v2: float, w2: float,
    e: float, mu: float, mus: float, law: int,
) -> tuple[Any, ...]:  # fmt: skip
    """:func:`check_inputs` then :func:`solve_contact`: one row of a batch, NaN unless solved."""
    bad = check_inputs(m1, k1, x1, y1, u1, v1, w1, m2, k2, x2, y2, u2, v2, w2, e, mu, mus)
    if bad != 0:
        return failed_contact(bad)
    r = solve_contact(m1, k1, x1, y1, u1, v1, w1, m2, k2, x2, y2, u2, v2, w2, e, mu, mus, law)
    if r[0] != OK:
        return failed_contact(r[0])
    return r
