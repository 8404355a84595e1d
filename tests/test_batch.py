"""solve_batch against the scalar solver, row by row, and its handling of bad rows.

The reference is :func:`impactbench.solve` itself. Both run the functions of
:mod:`impactbench.algebra` (the batch compiled by numba with IEEE arithmetic),
so agreement is asked bit for bit, for every law and every output.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import impactbench as ib
import impactbench.batch as batch_module
from impactbench.batch import DIAGRAMS, REASONS, solve_batch

INPUTS = batch_module._INPUTS
FLOATS = ("I_N", "I_F", "u1", "v1", "w1", "u2", "v2", "w2", "S_end", "C_end", "energy_loss")


@pytest.fixture(scope="module", autouse=True)
def _compiled() -> None:
    """Compile (or load) the numba kernels once, outside any hypothesis deadline."""
    solve_batch(m1=1.0, k1=1.0, v1=-1.0, m2=math.inf, k2=1.0, e=0.5, mu=0.3)


def _bodies(kw: dict[str, Any], i: int) -> tuple[ib.Body, ib.Body]:
    def body(n: str) -> ib.Body:
        return ib.Body(
            mass=float(kw["m" + n][i]),
            k=float(kw["k" + n][i]),
            x=float(kw["x" + n][i]),
            y=float(kw["y" + n][i]),
            u=float(kw["u" + n][i]),
            v=float(kw["v" + n][i]),
            omega=float(kw["w" + n][i]),
        )

    return body("1"), body("2")


def _reference(kw: dict[str, Any], i: int, law: str) -> ib.Outcome:
    b1, b2 = _bodies(kw, i)
    mu_s = None if kw.get("mu_static") is None else float(kw["mu_static"][i])
    return ib.solve(b1, b2, e=float(kw["e"][i]), mu=float(kw["mu"][i]), mu_static=mu_s, law=law)


def _check_row(r: dict[str, np.ndarray], kw: dict[str, Any], i: int, o: ib.Outcome) -> None:
    """Row i of a batch result r (inputs kw) equals the scalar outcome o bit for bit."""
    assert r["valid"][i] and r["reason"][i] == 0
    assert ib.REGIMES[r["regime"][i]] == o.regime
    assert DIAGRAMS[r["diagram"][i]] == o.diagram
    assert bool(r["energy_gain_warning"][i]) == o.energy_gain_warning
    b1, b2 = o.body1, o.body2
    J = max(abs(o.I_N), abs(o.I_F))
    V = max(abs(o.S0), o.C0)
    E = 0.5 * (o.S0**2 / o.a + o.C0**2 / o.b)

    def dv(b: ib.Body) -> tuple[float, float]:
        im = 0.0 if b.is_fixed else 1.0 / b.mass
        return J * im, J * (abs(b.x) + abs(b.y)) * im / b.k**2

    (du1, dw1), (du2, dw2) = dv(b1), dv(b2)
    before = {name: abs(float(kw[name][i])) for name in ("u1", "v1", "w1", "u2", "v2", "w2")}
    expected = {
        "I_N": (o.I_N, J),
        "I_F": (o.I_F, J),
        "u1": (b1.u, max(du1, before["u1"])),
        "v1": (b1.v, max(du1, before["v1"])),
        "w1": (b1.omega, max(dw1, before["w1"])),
        "u2": (b2.u, max(du2, before["u2"])),
        "v2": (b2.v, max(du2, before["v2"])),
        "w2": (b2.omega, max(dw2, before["w2"])),
        "S_end": (o.S_end, V),
        "C_end": (o.C_end, V),
        "energy_loss": (o.energy_loss, E),
    }
    for name, (ref, scale) in expected.items():
        got = float(r[name][i])
        assert math.isfinite(got), name
        assert got == ref, (name, got, ref, scale)


def _compare_all(kw: dict[str, Any], law: str) -> dict[str, np.ndarray]:
    """Solve kw in one batch, then check every row against solve()."""
    r = solve_batch(**kw, law=law)
    n = len(kw["m1"])
    for i in range(n):
        _check_row(r, kw, i, _reference(kw, i, law))
    return r


# ---------------------------------------------------------------- hypothesis


def _log(lo: float, hi: float) -> st.SearchStrategy[float]:
    return st.floats(math.log10(lo), math.log10(hi)).map(lambda t: 10.0**t)


_coord = st.floats(-2.0, 2.0)
_speed = st.floats(-5.0, 5.0)


@st.composite
def _row(draw: st.DrawFn) -> dict[str, float]:
    fixed = draw(st.sampled_from([0, 0, 1, 2]))
    row = {}
    for n in "12":
        row["m" + n] = math.inf if fixed == int(n) else draw(_log(1e-3, 1e3))
        row["k" + n] = draw(_log(1e-3, 10.0))
        row["x" + n] = draw(_coord)
        row["y" + n] = draw(st.floats(0.0, 2.0))
        row["u" + n] = draw(_speed)
        row["w" + n] = draw(_speed)
        row["v" + n] = draw(_speed)
    if draw(st.booleans()):  # c == 0 exactly: both cg on the normal
        row["x1"] = row["x2"] = 0.0
    if draw(st.booleans()):  # S0 == 0 exactly (eq. 9 with w = 0, u1 = u2)
        row["w1"] = row["w2"] = 0.0
        row["u1"] = row["u2"]
    # choose v1 so that C0 (eq. 10) is positive
    C0 = draw(_log(1e-3, 10.0))
    row["v1"] = row["v2"] - row["w2"] * row["x2"] + row["w1"] * row["x1"] - C0
    row["e"] = draw(st.floats(0.0, 1.0))
    row["mu"] = draw(st.floats(0.0, 2.0))
    row["mu_static"] = row["mu"] * (1.0 + draw(st.sampled_from([0.0, 0.0, 0.5, 2.0])))
    return row


@pytest.mark.parametrize("law", ib.LAWS)
@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(rows=st.lists(_row(), min_size=1, max_size=12), use_static=st.booleans())
def test_matches_solve_row_by_row(law: str, rows: list[dict[str, float]], use_static: bool) -> None:
    kw: dict[str, Any] = {k: np.array([row[k] for row in rows]) for k in rows[0]}
    if not use_static:
        kw["mu_static"] = None
    _compare_all(kw, law)


# ------------------------------------------------------- deterministic grids


def _random_rows(n: int, seed: int, *, ratio: float = 1e3, grazing: bool = False) -> dict[str, Any]:
    """n impacts with masses, k and geometry spread wide; C0 > 0 by construction."""
    rng = np.random.default_rng(seed)

    def log(lo: float, hi: float) -> np.ndarray:
        return np.exp(rng.uniform(math.log(lo), math.log(hi), n))

    kw: dict[str, Any] = {}
    for s in "12":
        kw["m" + s] = log(1.0 / ratio, ratio)
        kw["k" + s] = log(1e-3, 10.0)
        kw["x" + s] = rng.uniform(-1.5, 1.5, n)
        kw["y" + s] = rng.uniform(0.0, 1.5, n)
        kw["u" + s] = rng.uniform(-3.0, 3.0, n)
        kw["w" + s] = rng.uniform(-3.0, 3.0, n)
        kw["v" + s] = rng.uniform(-1.0, 1.0, n)
    kw["m2"][::4] = np.inf
    kw["m1"][1::8] = np.inf  # never where m2 is inf
    kw["x1"][::5] = 0.0
    kw["x2"][::5] = 0.0
    still = slice(2, None, 6)  # S0 == 0 exactly
    kw["w1"][still] = 0.0
    kw["w2"][still] = 0.0
    kw["u1"][still] = kw["u2"][still]
    S0 = kw["u1"] + kw["w1"] * kw["y1"] - kw["u2"] + kw["w2"] * kw["y2"]
    C0 = 1e-9 * np.maximum(np.abs(S0), 1.0) if grazing else log(1e-2, 5.0)
    kw["v1"] = kw["v2"] - kw["w2"] * kw["x2"] + kw["w1"] * kw["x1"] - C0
    kw["e"] = rng.uniform(0.0, 1.0, n)
    kw["mu"] = rng.uniform(0.0, 1.5, n)
    kw["mu_static"] = kw["mu"] * rng.choice([1.0, 1.0, 1.3, 3.0], n)
    return kw


@pytest.mark.parametrize("law", ib.LAWS)
def test_grid_matches_solve_and_covers_every_regime(law: str) -> None:
    kw = _random_rows(600, seed=7)
    r = _compare_all(kw, law)
    # the grid must exercise every branch the comparison is meant to cover
    assert set(np.unique(r["regime"])) == {0, 1, 2}
    assert set(np.unique(r["diagram"])) == {0, 1, 2, 3}


@pytest.mark.parametrize("law", ib.LAWS)
@pytest.mark.parametrize("grazing", [False, True], ids=["ratio1e6", "grazing"])
def test_stress_rows_are_finite_and_match(law: str, grazing: bool) -> None:
    """Mass ratios 1e-6..1e6, k 1e-3..10 and grazing incidence C0 = 1e-9 |S0|."""
    kw = _random_rows(400, seed=11, ratio=1e6, grazing=grazing)
    r = solve_batch(**kw, law=law)
    assert r["valid"].all()
    for name in FLOATS:
        assert np.isfinite(r[name]).all(), name
    _compare_all(kw, law)


# ------------------------------------------------------------- closed forms


def test_disk_on_ground_closed_form() -> None:
    """A uniform disk (k**2 = r**2/2, cg at x = 0, y = r) dropped on the ground with slip u.

    From eqs. (11)-(13) with M2 = inf: a = 3/M, b = 1/M, c = 0, S0 = u, C0 = V.
    Sliding stops at I_N = M u / (3 mu) (eq. 14). If that is before the end
    of a Poisson impact, I_N = (1 + e) M V, the disk then rolls (c = 0 sticks):
    I_F = M u / 3, so u' = 2u/3 and omega' = -2u/(3r) (the rolling rule), and
    it leaves with v' = e V. If not, it slides throughout:
    I_F = mu (1 + e) M V and u' = u - mu (1 + e) V.
    """
    M, r, V, e, mu = 2.0, 0.25, 3.0, 0.5, 0.4
    u = np.array([0.5, 20.0])  # 0.5: stops at I_N = 0.83 < 9; 20: 33 > 9
    out = solve_batch(
        m1=M, k1=r / math.sqrt(2.0), x1=0.0, y1=r, u1=u, v1=-V, w1=0.0,
        m2=math.inf, k2=1.0, e=e, mu=mu,
    )  # fmt: skip
    assert list(out["regime"]) == [1, 0]
    assert [DIAGRAMS[d] for d in out["diagram"]] == ["b", "a"]
    np.testing.assert_allclose(out["I_N"], (1 + e) * M * V, rtol=1e-14)
    np.testing.assert_allclose(out["I_F"], [M * u[0] / 3, mu * (1 + e) * M * V], rtol=1e-14)
    np.testing.assert_allclose(out["u1"], [2 * u[0] / 3, u[1] - mu * (1 + e) * V], rtol=1e-14)
    np.testing.assert_allclose(out["w1"][0], -2 * u[0] / (3 * r), rtol=1e-14)
    np.testing.assert_allclose(out["v1"], e * V, rtol=1e-14)
    np.testing.assert_allclose(out["S_end"][0], 0.0, atol=1e-15)
    assert (out["u2"] == 0).all() and (out["v2"] == 0).all() and (out["w2"] == 0).all()


# --------------------------------------------------------------- bad rows


def _good_row() -> dict[str, float]:
    return {
        "m1": 1.5, "k1": 0.2, "x1": 0.1, "y1": 0.3, "u1": 0.8, "v1": -2.0, "w1": 0.5,
        "m2": 3.0, "k2": 0.4, "x2": -0.2, "y2": 0.1, "u2": 0.0, "v2": 0.1, "w2": -0.3,
        "e": 0.6, "mu": 0.3, "mu_static": 0.4,
    }  # fmt: skip


BAD_ROWS = [
    ({"m1": 0.0}, "mass not positive"),
    ({"m2": -1.0}, "mass not positive"),
    ({"m1": math.nan}, "mass not positive"),
    ({"k1": 0.0}, "k not positive"),
    ({"k2": math.nan}, "k not positive"),
    ({"k1": math.inf}, "non-finite input"),
    ({"x2": math.nan}, "non-finite input"),
    ({"w1": math.inf}, "non-finite input"),
    ({"mu": math.inf}, "non-finite input"),
    ({"e": 1.5}, "e outside [0, 1]"),
    ({"e": -0.1}, "e outside [0, 1]"),
    ({"mu": -0.1, "mu_static": 0.0}, "mu < 0"),
    ({"mu_static": 0.2}, "mu_static < mu"),
    ({"m1": math.inf, "m2": math.inf}, "both immovable"),
    ({"v1": 2.0}, "not approaching"),
    ({"v1": 0.0, "v2": 0.0, "w1": 0.0, "w2": 0.0}, "not approaching"),  # C0 == 0
    ({"m1": 0.0, "e": 2.0}, "mass not positive"),  # the first rule broken is named
    ({"e": 2.0, "v1": 5.0}, "e outside [0, 1]"),
    ({"v1": -1e200, "k1": 1e-3}, "result beyond the float range"),  # energies overflow
]


@pytest.mark.parametrize("law", ib.LAWS)
def test_invalid_rows_are_flagged_and_do_not_poison_neighbours(law: str) -> None:
    good = _good_row()
    rows = []
    for change, _ in BAD_ROWS:
        rows += [good, {**good, **change}]
    rows.append({**good, "u1": -0.8})
    kw = {k: np.array([row[k] for row in rows]) for k in good}
    r = solve_batch(**kw, law=law)

    for j, (change, reason) in enumerate(BAD_ROWS):
        i = 2 * j + 1
        assert not r["valid"][i], change
        assert REASONS[r["reason"][i]] == reason, change
        for name in FLOATS:
            assert math.isnan(r[name][i]), (change, name)
        assert r["regime"][i] == batch_module.INVALID_REGIME
        assert r["diagram"][i] == batch_module.INVALID_DIAGRAM
        assert not r["energy_gain_warning"][i]
        if True:  # solve() rejects the same rows
            with pytest.raises(ValueError):
                _reference(kw, i, law)

    good_rows = [i for i in range(len(rows)) if i % 2 == 0 or i == len(rows) - 1]
    for i in good_rows:
        _check_row(r, kw, i, _reference(kw, i, law))


def test_invalid_rows_only_cost_their_own_row() -> None:
    """A valid row gives bit-identical results alone and beside invalid rows."""
    good = _good_row()
    alone = solve_batch(**good)
    mixed = solve_batch(**{k: np.array([v, math.nan, v]) for k, v in good.items()})
    for name in FLOATS:
        assert mixed[name][0] == mixed[name][2] == alone[name]
    assert list(mixed["reason"]) == [0, REASONS.index("mass not positive"), 0]


@pytest.mark.parametrize("law", ["Poisson", "lcp", "", None, 3])
def test_unknown_law_raises(law: Any) -> None:
    with pytest.raises(ValueError, match="law"):
        solve_batch(**_good_row(), law=law)


def test_non_numeric_and_unbroadcastable_inputs_raise() -> None:
    with pytest.raises(ValueError, match="mu"):
        solve_batch(**{**_good_row(), "mu": "rough"})
    with pytest.raises(ValueError, match="k2"):
        solve_batch(**{**_good_row(), "k2": np.array([1.0 + 2.0j])})
    with pytest.raises(ValueError, match="e"):
        solve_batch(**{**_good_row(), "e": [0.5, None]})
    with pytest.raises(ValueError, match="broadcast"):
        solve_batch(**{**_good_row(), "m1": np.ones(3), "e": np.full(4, 0.5)})


# ------------------------------------------------------------ broadcasting


def test_broadcasting_of_scalars_and_shapes() -> None:
    """(3, 1) masses with (4,) friction give (3, 4); each cell equals the fully spelt-out row."""
    good = _good_row()
    m1 = np.array([[0.5], [1.0], [4.0]])
    mu = np.array([0.0, 0.1, 0.5, 2.0])
    r = solve_batch(**{**good, "m1": m1, "mu": mu, "mu_static": None})
    for key in ("I_N", "I_F", "regime", "diagram", "valid", "reason", "u1", "energy_gain_warning"):
        assert r[key].shape == (3, 4), key
    for i in range(3):
        for j in range(4):
            one = solve_batch(**{**good, "m1": m1[i, 0], "mu": mu[j], "mu_static": None})
            for name in FLOATS:
                assert r[name][i, j] == one[name], (name, i, j)
    assert len(np.unique(r["regime"])) >= 2  # the sweep crosses a regime boundary

    scalar = solve_batch(**good)
    assert all(np.ndim(v) == 0 for v in scalar.values())
    empty = solve_batch(**{**good, "e": np.empty((0, 2))})
    assert empty["I_N"].shape == (0, 2) and empty["valid"].dtype == np.bool_


def test_strided_and_read_only_inputs() -> None:
    good = _good_row()
    base = np.linspace(0.5, 3.0, 20)
    strided = base[::2]  # not contiguous
    ro = np.array(strided)
    ro.flags.writeable = False
    r1 = solve_batch(**{**good, "m1": strided, "u1": ro})
    r2 = solve_batch(**{**good, "m1": np.ascontiguousarray(strided), "u1": np.array(ro)})
    for name in FLOATS:
        np.testing.assert_array_equal(r1[name], r2[name])


def test_parallel_and_serial_kernels_agree(monkeypatch: pytest.MonkeyPatch) -> None:
    kw = _random_rows(3000, seed=3)
    monkeypatch.setattr(batch_module, "PARALLEL_MIN_ROWS", 10**12)
    serial = solve_batch(**kw, law="stronge")
    monkeypatch.setattr(batch_module, "PARALLEL_MIN_ROWS", 0)
    parallel = solve_batch(**kw, law="stronge")
    for name, value in serial.items():
        np.testing.assert_array_equal(value, parallel[name], err_msg=name)


def test_details_match_outcome_fields() -> None:
    kw = _random_rows(200, seed=5)
    for law in ib.LAWS:
        r = solve_batch(**kw, law=law, details=True)
        for i in range(0, 200, 7):
            o = _reference(kw, i, law)
            J = max(abs(o.I_N), abs(o.I_F))
            E = 0.5 * (o.S0**2 / o.a + o.C0**2 / o.b)
            for name, ref, scale in [
                ("S0", o.S0, o.C0),
                ("C0", o.C0, o.C0),
                ("a", o.a, o.a),
                ("b", o.b, o.b),
                ("c", o.c, math.sqrt(o.a * o.b)),
                ("compression_I_F", o.compression[0], J),
                ("compression_I_N", o.compression[1], J),
                ("work_compression", o.work_compression, E),
                ("work_restitution", o.work_restitution, E),
            ]:
                assert r[name][i] == ref, (law, name, scale)
    assert "S0" not in solve_batch(**_good_row())


# ------------------------------------------------------------ out= arrays


def test_out_arrays_are_filled_and_returned(monkeypatch: pytest.MonkeyPatch) -> None:
    """Outputs written into given arrays equal fresh ones bit for bit, serial and parallel, and are those arrays."""
    kw = _random_rows(3000, seed=11)
    fresh = solve_batch(**kw, law="newton", details=True)
    for threshold in (10**12, 0):  # the serial and the parallel kernel
        monkeypatch.setattr(batch_module, "PARALLEL_MIN_ROWS", threshold)
        out = {name: np.full_like(value, 7) for name, value in fresh.items()}
        got = solve_batch(**kw, law="newton", details=True, out=out)
        assert got.keys() == fresh.keys()
        for name, value in fresh.items():
            assert got[name] is out[name], name
            np.testing.assert_array_equal(value, got[name], err_msg=name)
    partial = {"I_N": np.empty(3000)}
    got = solve_batch(**kw, out=partial)
    assert got["I_N"] is partial["I_N"]
    np.testing.assert_array_equal(got["I_N"], solve_batch(**kw)["I_N"])


def test_out_array_may_be_its_own_input() -> None:
    """Each row is read before it is written: ``u1`` fed from ``out["u1"]`` gives the fresh answer."""
    kw = _random_rows(500, seed=12)
    fresh = solve_batch(**kw)
    buffer = np.array(kw["u1"])
    got = solve_batch(**{**kw, "u1": buffer}, out={"u1": buffer})
    np.testing.assert_array_equal(got["u1"], fresh["u1"])
    np.testing.assert_array_equal(got["I_N"], fresh["I_N"])


@pytest.mark.parametrize(
    ("out", "words"),
    [
        ({"bogus": np.empty(40)}, "not an output of this call"),
        ({"S0": np.empty(40)}, "not an output of this call"),  # details=False
        ({"I_N": [0.0] * 40}, "must be a numpy array"),
        ({"I_N": np.empty(41)}, "of shape (40,)"),
        ({"I_N": np.empty(40, dtype=np.float32)}, "float64"),
        ({"regime": np.empty(40)}, "int8"),
        ({"I_N": np.empty(80)[::2]}, "C-contiguous"),
    ],
)
def test_unfit_out_arrays_are_refused(out: dict[str, Any], words: str) -> None:
    kw = _random_rows(40, seed=13)
    with pytest.raises(ValueError, match="out") as info:
        solve_batch(**kw, out=out)
    assert words in str(info.value)


def test_out_arrays_overlapping_an_input_are_refused() -> None:
    kw = _random_rows(40, seed=14)
    block = np.empty(41)
    block[:40] = kw["u1"]
    read_only = np.empty(40)
    read_only.flags.writeable = False
    with pytest.raises(ValueError, match="overlaps an input"):
        solve_batch(**{**kw, "u1": block[:40]}, out={"I_N": block[1:]})
    with pytest.raises(ValueError, match="writeable"):
        solve_batch(**kw, out={"I_N": read_only})
