"""Vectorised Routh solver: many planar impacts in one call.

:func:`solve_batch` is :func:`impactbench.solve` for arrays. Every row goes
through the functions of :mod:`impactbench.algebra` that :func:`impactbench.solve`
runs, compiled once with numba (``fastmath=False`` keeps IEEE semantics and
no fused multiply-add, so the bits are those of the scalar solver;
``error_model="numpy"`` drops Python's zero-division checks, which valid
rows never need). Frame and symbols are the seed's (``S0``, ``C0``: eqs. 9,
10; ``a``, ``b``, ``c``: eq. 13; ``I_N``, ``I_F``: eqs. 1-6), as described in
:mod:`impactbench.routh`.

Each row is validated on its own. A row that :func:`impactbench.solve` would
reject comes back NaN (``regime`` -1, ``diagram`` 255) with ``valid`` False
and ``reason`` the index in :data:`REASONS` of the first rule it breaks, in
the order of that tuple; the other rows are unaffected.
"""

from __future__ import annotations

import functools
import hashlib
import math
import threading
import types
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from . import algebra
from .routh import LAWS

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
    "result beyond the float range",
    "k below the representable range",
    "contact velocity beyond the float range",
)
"""Reason codes of ``solve_batch(...)["reason"]``: the index is the code.

0 for a valid row. Otherwise the first broken rule, checked in this order:
mass NaN or <= 0 (``inf`` is allowed: an immovable body); k NaN or <= 0;
k infinite, or x, y, u, v, w, e, mu or mu_static NaN or infinite; e outside
[0, 1]; mu < 0; mu_static < mu; both masses infinite (these as
:class:`impactbench.Body` and :func:`impactbench.solve` check them); then
S0 or C0 (eqs. 9, 10) beyond the float range (13); C0 <= 0 (8); a movable
body's k below :data:`impactbench.algebra.K_RATIO_MIN` times the largest k,
|x|, |y| of the movable bodies (12); failures of the path (9, 10: a mass
matrix that is not positive definite to rounding); an answer beyond the
float range even after scaling (11). :func:`impactbench.solve` raises
``ValueError`` for every one of them but 9 and 10 (``ArithmeticError``).
"""

DIAGRAMS: tuple[str, ...] = ("a", "b", "c", "d")
"""The seed's Fig. 4 types; the index is the code of ``solve_batch(...)["diagram"]``."""

INVALID_REGIME = -1
"""``regime`` code of an invalid row."""
INVALID_DIAGRAM = 255
"""``diagram`` code of an invalid row."""

_LAW_CODES = {name: code for code, name in enumerate(LAWS)}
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

_CODES = (
    ("reason", np.int8), ("regime", np.int8), ("diagram", np.uint8), ("energy_gain_warning", np.bool_), ("valid", np.bool_),
)  # fmt: skip
"""The integer and boolean outputs, in the kernels' order."""

_SMALL_ROWS = 4096
"""Up to this many rows a broadcast scalar input is copied out, beyond it viewed with stride 0."""


def _loops(stamp: int) -> tuple[Any, Any]:
    """The serial and the parallel kernel, as closures over ``stamp``.

    ``rows(lo, hi, inputs, law, codes, out, details)`` solves rows ``lo`` to
    ``hi - 1``: ``inputs`` is the tuple of the 17 (n,) float64 inputs in the
    order of ``_INPUTS`` (stride 0 when broadcast), ``codes`` the (n,)
    arrays ``reason``, ``regime``, ``diagram``, ``energy_gain_warning`` and
    ``valid``, ``out`` the 11 (n,) float64 outputs in the order of
    ``_OUTPUTS``, ``details`` the 9 of ``_DETAILS``, each (n,) or, when they
    are not wanted, (0,). ``parallel(inputs, law, codes, out, details)``
    hands chunks of rows to ``rows`` on numba's threads. Arrays cross a call
    once per chunk, not once per row (each crossing costs two atomic
    reference-count updates per array).

    numba's on-disk cache checks the source file of the function it caches
    (this one), not that of the functions compiled into it; a closure's
    variables are part of its cache key, so ``stamp``, a hash of the source
    of :mod:`impactbench.algebra`, makes an edit there recompile the kernels.
    """

    def rows(lo, hi, inputs, law, codes, out, details):  # type: ignore[no-untyped-def]
        """Rows lo..hi-1 by :func:`impactbench.algebra.solve_row`, each output written once."""
        if stamp < 0:  # never: the stamp only keys the cache
            return
        m1, k1, x1, y1, u1, v1, w1, m2, k2, x2, y2, u2, v2, w2, e, mu, mus = inputs
        reason, regime, diagram, gain, valid = codes
        with_details = details[0].shape[0] > 0
        for i in range(lo, hi):
            r = _row(
                m1[i], k1[i], x1[i], y1[i], u1[i], v1[i], w1[i],
                m2[i], k2[i], x2[i], y2[i], u2[i], v2[i], w2[i],
                e[i], mu[i], mus[i], law,
            )  # fmt: skip
            reason[i] = r[0]
            regime[i] = r[1]
            diagram[i] = r[2]
            gain[i] = r[3]
            valid[i] = r[0] == 0
            out[0][i] = r[5]
            out[1][i] = r[6]
            out[2][i] = r[7]
            out[3][i] = r[8]
            out[4][i] = r[9]
            out[5][i] = r[10]
            out[6][i] = r[11]
            out[7][i] = r[12]
            out[8][i] = r[13]
            out[9][i] = r[14]
            out[10][i] = r[15]
            if with_details:
                details[0][i] = r[16]
                details[1][i] = r[17]
                details[2][i] = r[18]
                details[3][i] = r[19]
                details[4][i] = r[20]
                details[5][i] = r[21]
                details[6][i] = r[22]
                details[7][i] = r[23]
                details[8][i] = r[24]

    def parallel(inputs, law, codes, out, details):  # type: ignore[no-untyped-def]
        """All rows, in chunks of ``PARALLEL_CHUNK_ROWS`` split over numba's threads."""
        if stamp < 0:  # never: the stamp only keys the cache
            return
        n = codes[0].shape[0]
        chunks = (n + PARALLEL_CHUNK_ROWS - 1) // PARALLEL_CHUNK_ROWS
        for c in prange(chunks):
            lo = c * PARALLEL_CHUNK_ROWS
            _serial(lo, min(n, lo + PARALLEL_CHUNK_ROWS), inputs, law, codes, out, details)

    return rows, parallel


def _algebra_stamp() -> int:
    """A hash of the source of :mod:`impactbench.algebra` (a non-negative int)."""
    return int(hashlib.sha256(Path(algebra.__file__).read_bytes()).hexdigest()[:15], 16)


# Globals the kernels resolve when numba compiles them (set by _kernel()).
prange = range
_row: Any = algebra.solve_row
_serial: Any = None

PARALLEL_MIN_ROWS = 20_000
"""Calls with at least this many rows run on numba's threads (``numba.set_num_threads`` caps them).

Measured on 2 cores: 1.9x over one thread at 1e4 rows when the second core
is free; below ~1e3 rows thread start-up eats the gain.
"""
PARALLEL_CHUNK_ROWS = 8192
"""Rows per work item of the parallel kernel, handed out as threads free up."""


def _signature(ranged: bool) -> Any:
    """The kernels' numba signature: ``(lo, hi,)? inputs, law, codes, out, details``."""
    from numba import types

    def vec(dtype: Any, readonly: bool = False) -> Any:
        return types.Array(dtype, 1, "A" if readonly else "C", readonly=readonly)

    codes = types.Tuple([vec(types.int8), vec(types.int8), vec(types.uint8), vec(types.boolean), vec(types.boolean)])
    return types.void(
        *([types.uint64] * (2 if ranged else 0)),  # unsigned: no wraparound of negative indices
        types.UniTuple(vec(types.float64, readonly=True), len(_INPUTS)),
        types.int64,
        codes,
        types.UniTuple(vec(types.float64), len(_OUTPUTS)),
        types.UniTuple(vec(types.float64), len(_DETAILS)),
    )


_COMPILE_LOCK = threading.Lock()


@functools.cache
def _kernel(parallel: bool) -> Any:
    """The serial kernel (rows lo..hi-1) or the parallel one (all rows), compiled or loaded once.

    numba is imported here, not at module import, so that ``import impactbench``
    stays light; the parallel kernel is only built for calls that need it.
    """
    global prange, _row, _serial
    import numba

    options: Any = {"cache": True, "fastmath": False, "error_model": "numpy"}
    with _COMPILE_LOCK:
        if _serial is None:
            prange = numba.prange
            _row = _compiled_algebra(lambda fn, inline: numba.njit(inline=inline, **options)(fn)).solve_row
            rows, _ = _loops(_algebra_stamp())
            _serial = numba.njit(_signature(True), **options)(rows)
        if not parallel:
            return _serial
        _, parallel_loop = _loops(_algebra_stamp())
        return numba.njit(_signature(False), parallel=True, **options)(parallel_loop)


def _compiled_algebra(jit: Any) -> Any:
    """The functions of :mod:`impactbench.algebra`, compiled by numba in a namespace of their own.

    Each function is rebuilt from its code object with globals in which the
    other algebra functions are their compiled versions, so the module the
    scalar solver runs stays plain Python.
    """
    namespace = dict(vars(algebra))
    for name, fn in vars(algebra).items():
        if isinstance(fn, types.FunctionType) and fn.__module__ == algebra.__name__:
            clone = types.FunctionType(fn.__code__, namespace, name, fn.__defaults__, fn.__closure__)
            clone.__qualname__ = fn.__qualname__
            # Everything is inlined, solve_row too, into the serial kernel: its 27
            # results then stay in registers rather than going through memory (about
            # 5 % of a row's time on one thread, for a cold compile some seconds longer).
            namespace[name] = jit(clone, inline="always")
    return types.SimpleNamespace(**namespace)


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
    out: Mapping[str, npt.NDArray[Any]] | None = None,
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

    ``out`` (optional) gives arrays to write outputs into instead of fresh
    ones, by name (any of the keys above; the dict of an earlier call of the
    same shape will do): C-contiguous, writeable, of the broadcast shape and
    the output's dtype. Fresh outputs cost the page faults of new memory
    (about a quarter of the call at 1e6 rows); reused ones do not. An
    ``out`` array may be one of the inputs itself (each row is read before
    it is written), but must not otherwise overlap an input.

    Raises ``ValueError`` for an unknown ``law``, inputs that are not real
    numbers, shapes that do not broadcast, or an unfit ``out`` array.
    """
    if not isinstance(law, str) or law not in _LAW_CODES:
        raise ValueError(f"law must be one of {', '.join(LAWS)}; got {law!r}")
    values: dict[str, npt.ArrayLike | None] = {
        "m1": m1, "k1": k1, "x1": x1, "y1": y1, "u1": u1, "v1": v1, "w1": w1,
        "m2": m2, "k2": k2, "x2": x2, "y2": y2, "u2": u2, "v2": v2, "w2": w2,
        "e": e, "mu": mu, "mu_static": mu if mu_static is None else mu_static,
    }  # fmt: skip
    shape, flat = _rows(values)
    given = _given_outputs(out or {}, shape, details, flat)
    columns = _solve_rows(flat, _LAW_CODES[law], details, given)
    return {name: given[name] if name in given else column.reshape(shape) for name, column in columns.items()}


def _output_dtypes(details: bool) -> dict[str, np.dtype[Any]]:
    """Every output of a call and its dtype."""
    floats = _OUTPUTS + (_DETAILS if details else ())
    return {**{name: np.dtype(np.float64) for name in floats}, **{name: np.dtype(dt) for name, dt in _CODES}}


def _given_outputs(
    out: Mapping[str, npt.NDArray[Any]], shape: tuple[int, ...], details: bool, inputs: list[npt.NDArray[np.float64]]
) -> dict[str, npt.NDArray[Any]]:
    """The ``out`` arrays of :func:`solve_batch`, checked: ``ValueError`` naming the first unfit one."""
    dtypes = _output_dtypes(details)
    for name, array in out.items():
        if name not in dtypes:
            raise ValueError(f"out[{name!r}]: not an output of this call; they are {', '.join(dtypes)}")
        where = f"out[{name!r}]"
        if not isinstance(array, np.ndarray):
            raise ValueError(f"{where} must be a numpy array, got {type(array).__name__}")
        if array.shape != shape or array.dtype != dtypes[name]:
            raise ValueError(
                f"{where} must be {dtypes[name]} of shape {shape}, got {array.dtype} of shape {array.shape}"
            )
        if not (array.flags.c_contiguous and array.flags.writeable):
            raise ValueError(f"{where} must be C-contiguous and writeable")
        flat = array.reshape(-1)
        for source in inputs:
            if not np.may_share_memory(source, flat):  # disjoint address ranges: the cheap test
                continue
            same = source.ctypes.data == flat.ctypes.data and source.strides == flat.strides
            if not same and np.shares_memory(source, flat):
                raise ValueError(f"{where} overlaps an input without being that input")
    return dict(out)


def _solve_rows(
    flat: list[npt.NDArray[np.float64]], law: int, details: bool, given: Mapping[str, npt.NDArray[Any]]
) -> dict[str, npt.NDArray[Any]]:
    """Run the kernel on (n,) inputs; every output once, each in an (n,) array of its own (or ``given``'s).

    One array per output, not one (11, n) block, so that each is freed on its own.
    """
    n = len(flat[0])

    def column(name: str, dtype: Any, size: int) -> npt.NDArray[Any]:
        return given[name].reshape(-1) if name in given else np.empty(size, dtype=dtype)

    codes = {name: column(name, dtype, n) for name, dtype in _CODES}
    out = {name: column(name, np.float64, n) for name in _OUTPUTS}
    extra = {name: column(name, np.float64, n if details else 0) for name in _DETAILS}
    args = (tuple(flat), law, tuple(codes.values()), tuple(out.values()), tuple(extra.values()))
    if n >= PARALLEL_MIN_ROWS:
        import numba

        # Chunks handed out one at a time as threads free up, not one fixed
        # half per thread: a thread slowed down by another process then costs little.
        with numba.parallel_chunksize(1):
            _kernel(True)(*args)
    else:
        _kernel(False)(0, n, *args)
    ordered = ("regime", "diagram", "energy_gain_warning", "valid", "reason")  # the order of the docs
    return {**out, **(extra if details else {}), **{name: codes[name] for name in ordered}}
