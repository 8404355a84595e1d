"""Vectorised Routh solver: many planar impacts in one call.

:func:`solve_batch` is :func:`impactbench.solve` for arrays. Every row goes
through the same algebra as :func:`impactbench.routh.impulse_path` and
:func:`impactbench.routh.impact_constants`, in the same order of floating
point operations, compiled once with numba (``fastmath=False`` keeps IEEE
semantics; ``error_model="numpy"`` drops Python's zero-division checks, which
valid rows never need). Frame and symbols are the seed's (``S0``, ``C0``: eqs. 9,
10; ``a``, ``b``, ``c``: eq. 13; ``I_N``, ``I_F``: eqs. 1-6), as described in
:mod:`impactbench.routh`.

Each row is validated on its own. A row that :func:`impactbench.solve` would
reject comes back NaN (``regime`` -1, ``diagram`` 255) with ``valid`` False
and ``reason`` the index in :data:`REASONS` of the first rule it breaks, in
the order of that tuple; the other rows are unaffected.
"""

from __future__ import annotations

import functools
import math
import threading
from typing import Any

import numpy as np
import numpy.typing as npt

from .routh import _ENERGY_GAIN_TOLERANCE, LAWS, REVERSAL, SLIDING, STICKING

__all__ = ["DIAGRAMS", "REASONS", "solve_batch"]

REASONS: tuple[str, ...] = (
    "ok",
    "mass not positive",
    "k not positive",
    "non-finite input",
    "e outside [0, 1]",
    "mu < 0",
    "mu_static < mu",
    "both immovable",
    "not approaching",
    "compression never ends",
    "no consistent sliding impulse",
    "non-finite result",
)
"""Reason codes of ``solve_batch(...)["reason"]``: the index is the code.

0 for a valid row. Otherwise the first broken rule, checked in this order:
mass NaN or <= 0 (``inf`` is allowed: an immovable body); k NaN or <= 0;
k infinite, or x, y, u, v, w, e, mu or mu_static NaN or infinite; e outside
[0, 1]; mu < 0; mu_static < mu; both masses infinite; C0 <= 0 (eq. 10).
The last three are failures of the solver that :func:`impactbench.solve`
raises as ``ArithmeticError`` (they need a mass matrix that is not positive
definite to rounding), or a result that overflowed.
"""

DIAGRAMS: tuple[str, ...] = ("a", "b", "c", "d")
"""The seed's Fig. 4 types; the index is the code of ``solve_batch(...)["diagram"]``."""

INVALID_REGIME = -1
"""``regime`` code of an invalid row."""
INVALID_DIAGRAM = 255
"""``diagram`` code of an invalid row."""

_LAW_CODES = {name: code for code, name in enumerate(LAWS)}
_POISSON, _NEWTON, _STRONGE, _NEWTON_LCP = (_LAW_CODES[n] for n in LAWS)
_SLIDING, _STICKING, _REVERSAL = SLIDING, STICKING, REVERSAL  # indices into REGIMES
_INPUTS = (
    "m1", "k1", "x1", "y1", "u1", "v1", "w1",
    "m2", "k2", "x2", "y2", "u2", "v2", "w2",
    "e", "mu", "mu_static",
)  # fmt: skip
_OUTPUTS = (
    "I_N", "I_F", "u1", "v1", "w1", "u2", "v2", "w2", "S_end", "C_end", "energy_loss",
)  # fmt: skip
_DETAILS = (
    "S0", "C0", "a", "b", "c",
    "compression_I_F", "compression_I_N", "work_compression", "work_restitution",
)  # fmt: skip

_NANS = (math.nan,) * 20
_SMALL_ROWS = 4096
"""Up to this many rows a broadcast scalar input is copied out, beyond it viewed with stride 0."""


def _solve_row(
    m1: float, k1: float, x1: float, y1: float, u1: float, v1: float, w1: float,
    m2: float, k2: float, x2: float, y2: float, u2: float, v2: float, w2: float,
    e: float, mu: float, mus: float, law: int,
) -> tuple[Any, ...]:  # fmt: skip
    """One impact. Returns ``(reason, regime, diagram, gain, 11 outputs, 9 details)``.

    Mirrors ``routh.solve`` / ``impulse_path`` operation by operation; the
    comments name the scalar code each block follows.
    """
    # --- validation (Body.__post_init__, routh._check_coefficients, solve) ---
    reason = 0
    if not (m1 > 0.0 and m2 > 0.0):
        reason = 1
    elif not (k1 > 0.0 and k2 > 0.0):
        reason = 2
    elif not (
        math.isfinite(k1) and math.isfinite(x1) and math.isfinite(y1) and math.isfinite(u1)
        and math.isfinite(v1) and math.isfinite(w1) and math.isfinite(k2) and math.isfinite(x2)
        and math.isfinite(y2) and math.isfinite(u2) and math.isfinite(v2) and math.isfinite(w2)
        and math.isfinite(e) and math.isfinite(mu) and math.isfinite(mus)
    ):  # fmt: skip
        reason = 3
    elif not (0.0 <= e <= 1.0):
        reason = 4
    elif not mu >= 0.0:
        reason = 5
    elif not mus >= mu:
        reason = 6
    elif math.isinf(m1) and math.isinf(m2):
        reason = 7
    S0 = u1 + w1 * y1 - u2 + w2 * y2
    C0 = v2 - w2 * x2 - v1 + w1 * x1
    if reason == 0 and not C0 > 0.0:
        reason = 8
    if reason != 0:
        return (reason, -1, 255, False) + _NANS

    # --- impact_constants ---
    im1 = 0.0 if math.isinf(m1) else 1.0 / m1
    im2 = 0.0 if math.isinf(m2) else 1.0 / m2
    p1 = im1 / (k1 * k1)
    p2 = im2 / (k2 * k2)
    base = im1 + im2
    rot_y = p1 * y1 * y1 + p2 * y2 * y2
    rot_x = p1 * x1 * x1 + p2 * x2 * x2
    a = base + rot_y
    b = base + rot_x
    c = p1 * x1 * y1 - p2 * x2 * y2
    cross = x1 * y2 + x2 * y1
    det = base * base + base * (rot_x + rot_y) + p1 * p2 * cross * cross

    zero = S0 - S0
    if law == _NEWTON_LCP:  # newton-lcp: routh._newton_lcp
        target_N = (1.0 + e) * C0
        F = (b * S0 - c * target_N) / det
        N = (a * target_N - c * S0) / det
        s = 1.0 if S0 > 0 else (-1.0 if S0 < 0 else 0.0)
        if N >= 0 and abs(F) <= mus * N:
            regime = _STICKING
            S_end = zero
            diagram = 2 if s != 0 and s * F < 0 else 1
        else:
            first = s if s != 0 else (1.0 if c < 0 else -1.0)
            sigma_sign = first
            sigma = sigma_sign * mu
            N = target_N / (b + c * sigma)
            S_end = S0 - (a * sigma + c) * N
            if not (N > 0 and sigma_sign * S_end >= 0):
                sigma_sign = -first
                sigma = sigma_sign * mu
                N = target_N / (b + c * sigma)
                S_end = S0 - (a * sigma + c) * N
                if not (N > 0 and sigma_sign * S_end >= 0):
                    return (10, -1, 255, False) + _NANS
            F = sigma * N
            regime = _REVERSAL if S0 != 0 and sigma_sign * S0 < 0 else _SLIDING
            diagram = 3 if regime == _REVERSAL else 0
        C_end = -e * C0
        loss = (S0 + S_end) * F / 2 + (C0 + C_end) * N / 2
        I_c = N / (1.0 + e)
        F_c = F / (1.0 + e)
        work_c = C0 * I_c / 2
        work_r = e * C0 * (N - I_c) / 2
        I_F, I_N = F, N
    else:
        # --- impulse_path: at most two phases of constant slope ---
        # phase 0 starts at (I_N, I_F) = (0, 0) with values (S0, C0).
        has1 = False
        I1 = zero
        if S0 != 0:
            s = 1.0 if S0 > 0 else -1.0
            sg0 = s * mu
            dS0 = -(a * sg0 + c)
            dC0 = -(b + c * sg0)
            kind0 = _SLIDING
            stop_rate = a * mu + s * c
            if stop_rate > 0:
                has1 = True
                I1 = abs(S0) / stop_rate
        else:
            s = 0.0
            if abs(c) <= mus * a:  # _after_stop: sticking
                sg0, dS0, dC0, kind0 = -c / a, c - c, -det / a, _STICKING
            else:  # _after_stop: sliding the way c pushes
                sg0 = -mu if c > 0 else mu
                dS0, dC0, kind0 = -(a * sg0 + c), -(b + c * sg0), _REVERSAL
        sg1 = dS1 = dC1 = zero
        kind1 = _SLIDING
        if has1:
            if abs(c) <= mus * a:
                sg1, dS1, dC1, kind1 = -c / a, c - c, -det / a, _STICKING
            else:
                sg1 = -mu if c > 0 else mu
                dS1, dC1, kind1 = -(a * sg1 + c), -(b + c * sg1), _REVERSAL
        # values at the start of phase 1 (S = 0 on the no-sliding line, eq. 14)
        dI = I1 - zero
        F1 = zero + sg0 * dI
        C1 = C0 + dC0 * dI

        # maximum compression (eq. 15)
        kc = -1
        I_c = zero
        if dC0 < 0:
            I_c = zero + C0 / (-dC0)
            if not has1 or I_c <= I1:
                kc = 0
        if kc < 0:
            if has1 and dC1 < 0:
                kc = 1
                I_c = I1 + C1 / (-dC1)
            else:
                return (9, -1, 255, False) + _NANS
        if kc == 0:
            F_c = zero + sg0 * (I_c - zero)
            work_c = zero + (C0 + zero) * (I_c - zero) / 2
        else:
            F_c = F1 + sg1 * (I_c - I1)
            work_c = zero + (C0 + C1) * (I1 - zero) / 2
            work_c += (C1 + zero) * (I_c - I1) / 2

        # end of the impact, by the restitution law
        if law == _POISSON:
            I_end = (1.0 + e) * I_c
        elif law == _NEWTON:  # _walk_newton
            target = e * C0
            I_from, C_from = I_c, I_c - I_c
            beta = -dC0 if kc == 0 else -dC1
            I_end = I_from + (C_from + target) / beta
            if kc == 0 and has1 and not I_end <= I1:
                I_from, C_from = I1, C1
                beta = -dC1
                I_end = I_from + (C_from + target) / beta
        else:  # _walk_stronge
            work = e * e * work_c
            I_from, C_from = I_c, I_c - I_c
            beta = -dC0 if kc == 0 else -dC1
            if kc == 0 and has1:
                span = I1 - I_from
                available = -C_from * span + beta * span * span / 2
                if work > available:
                    work -= available
                    I_from, C_from = I1, C1
                    beta = -dC1
            if work > 0:
                # routh writes ``** 0.5``; CPython's pow() can be 1 ulp off the
                # correctly rounded sqrt that LLVM makes of it in any case.
                root = math.sqrt(C_from * C_from + 2 * beta * work)
                I_end = I_from + 2 * work / (-C_from + root)
            else:
                I_end = I_from

        # the path up to I_end and the values there
        k_end = 1 if has1 and I1 < I_end else 0
        if k_end == 0:
            dI = I_end - zero
            I_F = zero + sg0 * dI
            S_end = S0 + dS0 * dI
            C_end = C0 + dC0 * dI
            kind = kind0
        else:
            dI = I_end - I1
            I_F = F1 + sg1 * dI
            S_end = zero + dS1 * dI
            C_end = C1 + dC1 * dI
            kind = kind1
        I_N = I_end
        if s == 0:
            regime = _STICKING if kind == _STICKING else _SLIDING
        else:
            regime = kind if k_end > 0 else _SLIDING
        if regime == _SLIDING:  # routh._diagram; codes index DIAGRAMS ("a".."d")
            diagram = 0
        elif regime == _REVERSAL:
            diagram = 3
        else:
            last_sigma = sg1 if has1 else sg0
            diagram = 2 if s != 0 and s * last_sigma < 0 else 1

        # energy lost: integral of S dI_F + C dI_N (exact on linear pieces)
        loss = zero
        if k_end == 0:
            dN = I_N - zero
            dF = I_F - zero
            loss += (S0 + S_end) * dF / 2 + (C0 + C_end) * dN / 2
            normal_work = 0.0 + (C0 + C_end) * dN / 2
        else:
            dN = I1 - zero
            dF = F1 - zero
            loss += (S0 + zero) * dF / 2 + (C0 + C1) * dN / 2
            normal_work = 0.0 + (C0 + C1) * dN / 2
            dN = I_N - I1
            dF = I_F - F1
            loss += (zero + S_end) * dF / 2 + (C1 + C_end) * dN / 2
            normal_work += (C1 + C_end) * dN / 2
        work_r = work_c - normal_work

    # --- post-impact velocities, eqs. 1-6 (routh._after) ---
    if math.isinf(m1):
        u1p, v1p, w1p = u1, v1, w1
    else:
        u1p = u1 + -I_F * im1  # im1 == 1.0 / m1, bit for bit
        v1p = v1 + I_N * im1
        w1p = w1 + (-I_F * y1 - I_N * x1) * im1 / (k1 * k1)
    if math.isinf(m2):
        u2p, v2p, w2p = u2, v2, w2
    else:
        u2p = u2 + I_F * im2
        v2p = v2 + -I_N * im2
        w2p = w2 + (I_N * x2 - I_F * y2) * im2 / (k2 * k2)
    # solve(): gain = -loss > tol * scale with scale >= 0; the scale (two
    # divisions) is only needed when energy was gained at all.
    gain = False
    if loss < 0:
        scale = 0.5 * (S0 * S0 / a + C0 * C0 / b)
        gain = -loss > _ENERGY_GAIN_TOLERANCE * scale
    if not (
        math.isfinite(I_N) and math.isfinite(I_F) and math.isfinite(u1p) and math.isfinite(v1p)
        and math.isfinite(w1p) and math.isfinite(u2p) and math.isfinite(v2p)
        and math.isfinite(w2p) and math.isfinite(S_end) and math.isfinite(C_end)
        and math.isfinite(loss)
    ):  # fmt: skip
        return (11, -1, 255, False) + _NANS
    return (
        0, regime, diagram, gain,
        I_N, I_F, u1p, v1p, w1p, u2p, v2p, w2p, S_end, C_end, loss,
        S0, C0, a, b, c, F_c, I_c, work_c, work_r,
    )  # fmt: skip


def _row_into(
    i, m1, k1, x1, y1, u1, v1, w1, m2, k2, x2, y2, u2, v2, w2, e, mu, mus, law,
    reason, regime, diagram, gain, out, details,
):  # type: ignore[no-untyped-def]  # fmt: skip
    """Solve row ``i`` and store it: inputs are (n,) float64 (stride 0 when broadcast).

    ``out`` is (11, n) in the order of ``_OUTPUTS``; ``details`` is (9, n) in
    the order of ``_DETAILS``, or (9, 0) when they are not wanted.
    """
    r = _row(
        m1[i], k1[i], x1[i], y1[i], u1[i], v1[i], w1[i],
        m2[i], k2[i], x2[i], y2[i], u2[i], v2[i], w2[i],
        e[i], mu[i], mus[i], law,
    )  # fmt: skip
    reason[i] = r[0]
    regime[i] = r[1]
    diagram[i] = r[2]
    gain[i] = r[3]
    out[0, i] = r[4]
    out[1, i] = r[5]
    out[2, i] = r[6]
    out[3, i] = r[7]
    out[4, i] = r[8]
    out[5, i] = r[9]
    out[6, i] = r[10]
    out[7, i] = r[11]
    out[8, i] = r[12]
    out[9, i] = r[13]
    out[10, i] = r[14]
    if details.shape[1] > i:
        details[0, i] = r[15]
        details[1, i] = r[16]
        details[2, i] = r[17]
        details[3, i] = r[18]
        details[4, i] = r[19]
        details[5, i] = r[20]
        details[6, i] = r[21]
        details[7, i] = r[22]
        details[8, i] = r[23]


def _loop_serial(
    m1, k1, x1, y1, u1, v1, w1, m2, k2, x2, y2, u2, v2, w2, e, mu, mus, law,
    reason, regime, diagram, gain, out, details,
):  # type: ignore[no-untyped-def]  # fmt: skip
    """All rows, one thread."""
    for i in range(reason.shape[0]):
        _into(
            i, m1, k1, x1, y1, u1, v1, w1, m2, k2, x2, y2, u2, v2, w2, e, mu, mus, law,
            reason, regime, diagram, gain, out, details,
        )  # fmt: skip


def _loop_parallel(
    m1, k1, x1, y1, u1, v1, w1, m2, k2, x2, y2, u2, v2, w2, e, mu, mus, law,
    reason, regime, diagram, gain, out, details,
):  # type: ignore[no-untyped-def]  # fmt: skip
    """All rows, split over numba's threads."""
    for i in prange(reason.shape[0]):
        _into(
            i, m1, k1, x1, y1, u1, v1, w1, m2, k2, x2, y2, u2, v2, w2, e, mu, mus, law,
            reason, regime, diagram, gain, out, details,
        )  # fmt: skip


# Globals the kernels resolve when numba compiles them (set by _kernel()).
prange = range
_row: Any = _solve_row
_into: Any = _row_into

PARALLEL_MIN_ROWS = 20_000
"""Calls with at least this many rows run on numba's threads (``numba.set_num_threads`` caps them).

Measured on 2 cores: 1.9x over one thread at 1e4 rows when the second core
is free; below ~1e3 rows thread start-up eats the gain.
"""
PARALLEL_CHUNK_ROWS = 8192
"""Rows per work item of the parallel kernel (``numba.parallel_chunksize``)."""


def _signature() -> Any:
    from numba import types

    vec = types.Array(types.float64, 1, "A", readonly=True)
    return types.void(
        *([vec] * 17),
        types.int64,
        types.Array(types.int8, 1, "C"),
        types.Array(types.int8, 1, "C"),
        types.Array(types.uint8, 1, "C"),
        types.Array(types.boolean, 1, "C"),
        types.Array(types.float64, 2, "C"),
        types.Array(types.float64, 2, "C"),
    )


_COMPILE_LOCK = threading.Lock()


@functools.cache
def _kernel(parallel: bool) -> Any:
    """The serial or parallel row loop, compiled (or loaded from numba's on-disk cache) once.

    numba is imported here, not at module import, so that ``import impactbench``
    stays light; the parallel kernel is only built for calls that need it.
    """
    global prange, _row, _into
    import numba

    def jit(fn: Any, sig: Any = None, *, parallel: bool = False, inline: Any = "never") -> Any:
        options: Any = {"cache": True, "fastmath": False, "error_model": "numpy"}
        if sig is None:
            return numba.njit(inline=inline, **options)(fn)
        return numba.njit(sig, parallel=parallel, **options)(fn)

    with _COMPILE_LOCK:
        if _into is _row_into:
            prange = numba.prange
            _row = jit(_solve_row, inline="always")
            _into = jit(_row_into, inline="always")
        if parallel:
            return jit(_loop_parallel, _signature(), parallel=True)
        return jit(_loop_serial, _signature())


def _rows(
    values: dict[str, npt.ArrayLike | None],
) -> tuple[tuple[int, ...], list[npt.NDArray[np.float64]]]:
    """Broadcast the inputs; return the shape and one (n,) float64 view per input."""
    arrays = {}
    for name, value in values.items():
        try:
            raw = np.asarray(value)
        except (TypeError, ValueError) as err:  # ragged lists
            raise ValueError(f"{name} must be an array of real numbers: {err}") from None
        if raw.dtype.kind not in "biuf":
            raise ValueError(f"{name} must be real numbers, got dtype {raw.dtype}")
        arrays[name] = raw.astype(np.float64, copy=False)
    distinct = {a.shape for a in arrays.values()}
    try:
        shape = distinct.pop() if len(distinct) == 1 else np.broadcast_shapes(*distinct)
    except ValueError:
        shapes = ", ".join(f"{k} {a.shape}" for k, a in arrays.items() if a.shape)
        raise ValueError(f"inputs could not be broadcast together: {shapes}") from None
    n = math.prod(shape)
    flat = []
    for a in arrays.values():
        if a.shape == shape:
            flat.append(a.reshape(-1))  # a view when contiguous
        elif a.size == 1 and n <= _SMALL_ROWS:
            flat.append(np.full(n, a.reshape(())))  # cheaper than broadcast_to when small
        elif a.size == 1:
            flat.append(np.broadcast_to(a.reshape(-1), (n,)))  # stride 0, no copy
        else:
            flat.append(np.broadcast_to(a, shape).reshape(-1))  # partial broadcast: a copy
    return shape, flat


def solve_batch(
    *,
    m1: npt.ArrayLike, k1: npt.ArrayLike,
    x1: npt.ArrayLike = 0.0, y1: npt.ArrayLike = 0.0,
    u1: npt.ArrayLike = 0.0, v1: npt.ArrayLike = 0.0, w1: npt.ArrayLike = 0.0,
    m2: npt.ArrayLike, k2: npt.ArrayLike,
    x2: npt.ArrayLike = 0.0, y2: npt.ArrayLike = 0.0,
    u2: npt.ArrayLike = 0.0, v2: npt.ArrayLike = 0.0, w2: npt.ArrayLike = 0.0,
    e: npt.ArrayLike, mu: npt.ArrayLike, mu_static: npt.ArrayLike | None = None,
    law: str = "poisson",
    details: bool = False,
) -> dict[str, npt.NDArray[Any]]:  # fmt: skip
    """Solve many impacts at once; row by row the same answers as :func:`impactbench.solve`.

    Inputs broadcast together (scalars allowed), one entry per body quantity
    in the contact frame of the seed: mass ``m`` (kg, ``inf`` for an
    immovable body), radius of gyration ``k`` (m), cg offset ``x``, ``y`` (m),
    velocity ``u``, ``v`` (m/s) and ``w`` = omega (rad/s, counter-clockwise).
    ``e``, ``mu``, ``mu_static`` (default ``mu``) are per row too; ``law``
    (one per call) is one of :data:`impactbench.LAWS`. Every input is
    validated per row as :class:`impactbench.Body` and ``solve`` would, so
    an immovable body still needs a positive, finite ``k``.

    Returns a dict of arrays of the broadcast shape:

    - ``I_N``, ``I_F`` (N*s), ``u1 v1 w1 u2 v2 w2`` (post-impact, contact frame),
      ``S_end``, ``C_end`` (m/s, eqs. 11-12), ``energy_loss`` (J): float64;
    - ``regime``: int8 index into :data:`impactbench.REGIMES` (0 sliding,
      1 sticking, 2 reversal), -1 for an invalid row;
    - ``diagram``: uint8 index into :data:`DIAGRAMS` (``"a"`` .. ``"d"``), 255 invalid;
    - ``energy_gain_warning``, ``valid``: bool; ``reason``: int8 index into :data:`REASONS`.

    With ``details=True`` also ``S0``, ``C0`` (m/s), ``a``, ``b``, ``c`` (1/kg),
    ``compression_I_F``, ``compression_I_N`` (N*s) and ``work_compression``,
    ``work_restitution`` (J), as in :class:`impactbench.Outcome`.
    Invalid rows are NaN in every float output.

    Raises ``ValueError`` for an unknown ``law``, inputs that are not real
    numbers, or shapes that do not broadcast.
    """
    if not isinstance(law, str) or law not in _LAW_CODES:
        raise ValueError(f"law must be one of {', '.join(LAWS)}; got {law!r}")
    values: dict[str, npt.ArrayLike | None] = {
        "m1": m1, "k1": k1, "x1": x1, "y1": y1, "u1": u1, "v1": v1, "w1": w1,
        "m2": m2, "k2": k2, "x2": x2, "y2": y2, "u2": u2, "v2": v2, "w2": w2,
        "e": e, "mu": mu, "mu_static": mu if mu_static is None else mu_static,
    }  # fmt: skip
    shape, flat = _rows(values)
    n = len(flat[0])
    reason = np.empty(n, dtype=np.int8)
    regime = np.empty(n, dtype=np.int8)
    diagram = np.empty(n, dtype=np.uint8)
    gain = np.empty(n, dtype=np.bool_)
    out = np.empty((len(_OUTPUTS), n), dtype=np.float64)
    extra = np.empty((len(_DETAILS), n if details else 0), dtype=np.float64)
    args = (*flat, _LAW_CODES[law], reason, regime, diagram, gain, out, extra)
    if n >= PARALLEL_MIN_ROWS:
        import numba

        # Chunks handed out as threads free up, not one fixed half per thread:
        # a thread slowed down by another process then costs little.
        with numba.parallel_chunksize(PARALLEL_CHUNK_ROWS):
            _kernel(True)(*args)
    else:
        _kernel(False)(*args)
    result: dict[str, npt.NDArray[Any]] = {name: out[j].reshape(shape) for j, name in enumerate(_OUTPUTS)}
    if details:
        result.update({name: extra[j].reshape(shape) for j, name in enumerate(_DETAILS)})
    result["regime"] = regime.reshape(shape)
    result["diagram"] = diagram.reshape(shape)
    result["energy_gain_warning"] = gain.reshape(shape)
    result["valid"] = (reason == 0).reshape(shape)
    result["reason"] = reason.reshape(shape)
    return result
