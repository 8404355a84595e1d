"""Speed of the Routh solver: ``solve`` and ``solve_batch`` against bare closed forms.

Run ``python benchmarks/bench_solver.py [--quick]``. Every time is the median
of repeated ``time.perf_counter`` measurements, and every ratio compares
numbers measured in the same run. See ``benchmarks/README.md``.
"""

from __future__ import annotations

import argparse
import datetime
import json
import math
import os
import platform
import statistics
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any, NamedTuple

import numba
import numpy as np
from solver_tables import RESULTS, text

import impactbench as ib
import impactbench.batch as batch_module
from impactbench.batch import solve_batch

INF = math.inf
SCHEMA = 1
KEEP_RUNS = 3
KEYS = ("m1", "k1", "x1", "y1", "u1", "v1", "w1", "m2", "k2", "x2", "y2", "u2", "v2", "w2")

# A mix of single impacts, two of each regime; one free body pair per regime.
# (label, body 1, body 2, e, mu); the regime is checked against solve() at start.
CASES: list[tuple[str, dict[str, float], dict[str, float], float, float]] = [
    ("sliding", {"mass": 2.0, "k": 0.177, "x": 0.0, "y": 0.25, "u": 20.0, "v": -3.0}, {}, 0.5, 0.4),
    ("sliding", {"mass": 1.0, "k": 0.3, "x": 0.2, "y": 0.4, "u": 3.0, "v": -1.0, "omega": 1.0},
     {"mass": 3.0, "k": 0.5, "x": -0.1, "y": 0.3, "u": -1.0, "v": 0.5}, 0.7, 0.2),
    ("sticking", {"mass": 2.0, "k": 0.177, "x": 0.0, "y": 0.25, "u": 0.5, "v": -3.0}, {}, 0.5, 0.4),
    ("sticking", {"mass": 1.0, "k": 0.3, "x": 0.1, "y": 0.4, "u": 0.3, "v": -2.0},
     {"mass": 2.0, "k": 0.4, "x": 0.0, "y": 0.3, "v": 0.5}, 0.3, 0.8),
    ("reversal", {"mass": 1.0, "k": 0.289, "x": 0.45, "y": 0.1, "u": 0.2, "v": -2.0}, {}, 0.8, 0.1),
    ("reversal", {"mass": 1.0, "k": 0.289, "x": 0.45, "y": 0.1, "u": 0.2, "v": -2.0},
     {"mass": 5.0, "k": 0.3, "x": -0.05, "y": 0.2, "v": 0.2}, 0.9, 0.05),
]  # fmt: skip


class Result(NamedTuple):
    """One measured line: ``value`` in ``unit`` ("s", "1/s", "B/s", "x" for a ratio, "" for a fraction)."""

    section: str
    key: str
    label: str
    value: float
    unit: str


def median_seconds(fn: Callable[[], Any], repeat: int) -> float:
    """Median wall time of ``fn()`` over ``repeat`` runs, s."""
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def interleaved_seconds(fns: dict[str, Callable[[], Any]], repeat: int) -> dict[str, list[float]]:
    """Wall times of each ``fns`` value, ``repeat`` rounds of one call each, s."""
    times: dict[str, list[float]] = {name: [] for name in fns}
    for _ in range(repeat):
        for name, fn in fns.items():
            t0 = time.perf_counter()
            fn()
            times[name].append(time.perf_counter() - t0)
    return times


# ------------------------------------------------------------------ closed forms


def bare_poisson(
    m1: float, k1: float, x1: float, y1: float, u1: float, v1: float, w1: float,
    m2: float, k2: float, x2: float, y2: float, u2: float, v2: float, w2: float,
    e: float, mu: float, mus: float,
) -> tuple[float, ...]:  # fmt: skip
    """The algebra of routh.impulse_path for the Poisson law, on plain floats.

    No validation, no objects, no path. Returns (I_N, I_F, u1, v1, w1, u2,
    v2, w2, S_end, C_end, energy_loss, regime).
    """
    im1 = 0.0 if m1 == INF else 1.0 / m1
    im2 = 0.0 if m2 == INF else 1.0 / m2
    p1 = im1 / (k1 * k1)
    p2 = im2 / (k2 * k2)
    base = im1 + im2
    ry = p1 * y1 * y1 + p2 * y2 * y2
    rx = p1 * x1 * x1 + p2 * x2 * x2
    a = base + ry
    b = base + rx
    c = p1 * x1 * y1 - p2 * x2 * y2
    cr = x1 * y2 + x2 * y1
    det = base * base + base * (rx + ry) + p1 * p2 * cr * cr
    S0 = u1 + w1 * y1 - u2 + w2 * y2
    C0 = v2 - w2 * x2 - v1 + w1 * x1
    if abs(c) <= mus * a:  # after S = 0: stick
        g1, dS1, dC1, kind1 = -c / a, 0.0, -det / a, 1
    else:  # after S = 0: slide the way c pushes
        g1 = -mu if c > 0 else mu
        dS1, dC1, kind1 = -(a * g1 + c), -(b + c * g1), 2
    I1 = F1 = C1 = INF
    if S0 != 0.0:
        s = 1.0 if S0 > 0 else -1.0
        g0 = s * mu
        dS0, dC0, kind0 = -(a * g0 + c), -(b + c * g0), 0
        rate = a * mu + s * c
        if rate > 0:
            I1 = abs(S0) / rate
            F1 = g0 * I1
            C1 = C0 + dC0 * I1
    else:
        g0, dS0, dC0, kind0 = g1, dS1, dC1, (1 if kind1 == 1 else 0)
    if dC0 < 0 and C0 / -dC0 <= I1:
        Ic = C0 / -dC0
    else:
        Ic = I1 + C1 / -dC1
    IN = (1.0 + e) * Ic
    if I1 < IN:
        d = IN - I1
        IF = F1 + g1 * d
        S = dS1 * d
        C = C1 + dC1 * d
        regime = kind1
        loss = S0 * F1 / 2 + (C0 + C1) * I1 / 2 + S * (IF - F1) / 2 + (C1 + C) * d / 2
    else:
        IF = g0 * IN
        S = S0 + dS0 * IN
        C = C0 + dC0 * IN
        regime = kind0
        loss = (S0 + S) * IF / 2 + (C0 + C) * IN / 2
    return (
        IN, IF,
        u1 - IF * im1, v1 + IN * im1, w1 + (-IF * y1 - IN * x1) * im1 / (k1 * k1),
        u2 + IF * im2, v2 - IN * im2, w2 + (IN * x2 - IF * y2) * im2 / (k2 * k2),
        S, C, loss, regime,
    )  # fmt: skip


def numpy_poisson(
    m1: Any, k1: Any, x1: Any, y1: Any, u1: Any, v1: Any, w1: Any,
    m2: Any, k2: Any, x2: Any, y2: Any, u2: Any, v2: Any, w2: Any,
    e: Any, mu: Any, mus: Any,
) -> dict[str, np.ndarray]:  # fmt: skip
    """The same closed form as plain numpy: every branch computed, picked by np.where."""
    with np.errstate(all="ignore"):
        im1 = np.where(np.isinf(m1), 0.0, 1.0 / m1)
        im2 = np.where(np.isinf(m2), 0.0, 1.0 / m2)
        p1 = im1 / (k1 * k1)
        p2 = im2 / (k2 * k2)
        base = im1 + im2
        ry = p1 * y1 * y1 + p2 * y2 * y2
        rx = p1 * x1 * x1 + p2 * x2 * x2
        a = base + ry
        b = base + rx
        c = p1 * x1 * y1 - p2 * x2 * y2
        cr = x1 * y2 + x2 * y1
        det = base * base + base * (rx + ry) + p1 * p2 * cr * cr
        S0 = u1 + w1 * y1 - u2 + w2 * y2
        C0 = v2 - w2 * x2 - v1 + w1 * x1
        stick = np.abs(c) <= mus * a
        g1 = np.where(stick, -c / a, np.where(c > 0, -mu, mu))
        dS1 = np.where(stick, 0.0, -(a * g1 + c))
        dC1 = np.where(stick, -det / a, -(b + c * g1))
        kind1 = np.where(stick, 1, 2)
        s = np.sign(S0)
        moving = s != 0
        g0 = np.where(moving, s * mu, g1)
        dS0 = np.where(moving, -(a * g0 + c), dS1)
        dC0 = np.where(moving, -(b + c * g0), dC1)
        kind0 = np.where(moving, 0, np.where(stick, 1, 0))
        rate = a * mu + s * c
        I1 = np.where(moving & (rate > 0), np.abs(S0) / rate, np.inf)
        F1 = g0 * I1
        C1 = C0 + dC0 * I1
        Ic0 = C0 / -dC0
        Ic = np.where((dC0 < 0) & (Ic0 <= I1), Ic0, I1 + C1 / -dC1)
        IN = (1.0 + e) * Ic
        late = I1 < IN
        d = IN - I1
        IF = np.where(late, F1 + g1 * d, g0 * IN)
        S = np.where(late, dS1 * d, S0 + dS0 * IN)
        C = np.where(late, C1 + dC1 * d, C0 + dC0 * IN)
        loss = np.where(
            late,
            S0 * F1 / 2 + (C0 + C1) * I1 / 2 + S * (IF - F1) / 2 + (C1 + C) * d / 2,
            (S0 + S) * IF / 2 + (C0 + C) * IN / 2,
        )
        return {
            "I_N": IN, "I_F": IF,
            "u1": u1 - IF * im1, "v1": v1 + IN * im1,
            "w1": w1 + (-IF * y1 - IN * x1) * im1 / (k1 * k1),
            "u2": u2 + IF * im2, "v2": v2 - IN * im2,
            "w2": w2 + (IN * x2 - IF * y2) * im2 / (k2 * k2),
            "S_end": S, "C_end": C, "energy_loss": loss,
            "regime": np.where(late, kind1, kind0),
        }  # fmt: skip


# ------------------------------------------------------------------ inputs


def batch_inputs(n: int, seed: int = 1) -> dict[str, np.ndarray]:
    """n random impacts (mass ratios 1e-2..1e2, a quarter on immovable ground), C0 > 0."""
    rng = np.random.default_rng(seed)
    kw: dict[str, np.ndarray] = {}
    for s in "12":
        kw["m" + s] = np.exp(rng.uniform(math.log(0.1), math.log(10.0), n))
        kw["k" + s] = rng.uniform(0.05, 1.0, n)
        kw["x" + s] = rng.uniform(-1.0, 1.0, n)
        kw["y" + s] = rng.uniform(0.0, 1.0, n)
        kw["u" + s] = rng.uniform(-2.0, 2.0, n)
        kw["w" + s] = rng.uniform(-2.0, 2.0, n)
        kw["v" + s] = rng.uniform(-1.0, 1.0, n)
    kw["m2"][::4] = np.inf
    C0 = rng.uniform(0.05, 3.0, n)
    kw["v1"] = kw["v2"] - kw["w2"] * kw["x2"] + kw["w1"] * kw["x1"] - C0
    kw["e"] = rng.uniform(0.0, 1.0, n)
    kw["mu"] = rng.uniform(0.0, 1.2, n)
    kw["mu_static"] = kw["mu"] * rng.choice([1.0, 1.5], n)
    return kw


def max_scaled_error(kw: dict[str, np.ndarray], ref: dict[str, np.ndarray], got: dict[str, Any]) -> float:
    """Largest |got - ref| over all outputs, each divided by max(|ref|, the row's scale)."""
    J = np.maximum(np.abs(ref["I_N"]), np.abs(ref["I_F"]))
    S0 = kw["u1"] + kw["w1"] * kw["y1"] - kw["u2"] + kw["w2"] * kw["y2"]
    V = np.maximum(np.abs(S0), kw["v2"] - kw["w2"] * kw["x2"] - kw["v1"] + kw["w1"] * kw["x1"])
    scales = {"I_N": J, "I_F": J, "S_end": V, "C_end": V, "energy_loss": J * V}
    for n in "12":
        im = np.where(np.isinf(kw["m" + n]), 0.0, 1.0 / kw["m" + n])
        lever = (np.abs(kw["x" + n]) + np.abs(kw["y" + n])) / kw["k" + n] ** 2
        for q in "uv":
            scales[q + n] = np.maximum(J * im, np.abs(kw[q + n]))
        scales["w" + n] = np.maximum(J * im * lever, np.abs(kw["w" + n]))
    worst = 0.0
    for name, scale in scales.items():
        err = np.abs(np.asarray(got[name]) - ref[name]) / np.maximum(np.abs(ref[name]), scale)
        worst = max(worst, float(np.max(err)))
    return worst


# ------------------------------------------------------------------ runs


def scalar_section(repeat: int, passes: int) -> list[Result]:
    cases = []
    for label, d1, d2, e, mu in CASES:
        b1 = ib.Body(**d1)
        b2 = ib.Body(**d2) if d2 else ib.Body.fixed()
        out = ib.solve(b1, b2, e=e, mu=mu)
        if out.regime != label:
            raise RuntimeError(f"benchmark case {label!r} solves as {out.regime!r}")
        args = tuple(float(v) for b in (b1, b2) for v in (b.mass, b.k, b.x, b.y, b.u, b.v, b.omega)) + (e, mu, mu)
        bare = bare_poisson(*args)
        want = (out.I_N, out.I_F, out.body1.u, out.body1.v, out.body1.omega,
                out.body2.u, out.body2.v, out.body2.omega, out.S_end, out.C_end, out.energy_loss)  # fmt: skip
        if ib.REGIMES[bare[-1]] != out.regime or not all(
            math.isclose(x, y, rel_tol=1e-12, abs_tol=1e-12) for x, y in zip(bare, want)
        ):
            raise RuntimeError(f"bare closed form disagrees with solve() on {label!r}")
        cases.append((b1, b2, e, mu, args))

    def run_solve() -> None:
        for _ in range(passes):
            for b1, b2, e, mu, _args in cases:
                ib.solve(b1, b2, e=e, mu=mu)

    def run_bare() -> None:
        for _ in range(passes):
            for *_, args in cases:
                bare_poisson(*args)

    calls = passes * len(cases)
    t_solve = median_seconds(run_solve, repeat) / calls
    t_bare = median_seconds(run_bare, repeat) / calls
    one = {k: v[0] for k, v in batch_inputs(1).items()}
    t_one = median_seconds(lambda: solve_batch(**one), repeat * 20)
    return [
        Result("scalar", "solve", "solve(), per call (6-case mix, poisson)", t_solve, "s"),
        Result("scalar", "bare", "bare-float closed form, per call", t_bare, "s"),
        Result("scalar", "solve_over_bare", "ratio solve / bare (target <= 10x)", t_solve / t_bare, "x"),
        Result("scalar", "batch_one_row", "solve_batch() on 1 row, per call", t_one, "s"),
    ]


def first_call() -> list[Result]:
    """Time of the first solve_batch call: numba import and kernel compile or cache load."""
    t0 = time.perf_counter()
    solve_batch(m1=1.0, k1=1.0, v1=-1.0, m2=INF, k2=1.0, e=0.5, mu=0.3)
    t = time.perf_counter() - t0
    return [Result("batch", "first_call", "first call: numba import + compile/cache load (excluded)", t, "s")]


def batch_section(n: int, repeat: int) -> list[Result]:
    kw = batch_inputs(n)
    args = [kw[k] for k in KEYS] + [kw["e"], kw["mu"], kw["mu_static"]]

    warm = solve_batch(**kw)  # warm-up: numba's threads start; not timed below
    ref = numpy_poisson(*args)
    if not warm["valid"].all() or not (warm["regime"] == ref["regime"]).all():
        raise RuntimeError("numpy closed form and solve_batch disagree on validity or regime")
    err = max_scaled_error(kw, ref, warm)
    if err > 1e-12:
        raise RuntimeError(f"numpy closed form and solve_batch disagree: {err:.3g}")
    mix = np.bincount(warm["regime"], minlength=3) / n

    # Interleaved: each repeat times all three, so load that comes and goes
    # falls on each alike; the ratios are medians of the per-repeat ratios.
    saved = batch_module.PARALLEL_MIN_ROWS

    def serial() -> None:
        batch_module.PARALLEL_MIN_ROWS = 2**62
        try:
            solve_batch(**kw)
        finally:
            batch_module.PARALLEL_MIN_ROWS = saved

    serial()
    buffers = solve_batch(**kw)  # reused by the out= line: written in place, no fresh pages
    times = interleaved_seconds({"batch": lambda: solve_batch(**kw), "numpy": lambda: numpy_poisson(*args),
                                 "serial": serial, "out": lambda: solve_batch(**kw, out=buffers)}, repeat)  # fmt: skip
    t_batch, t_numpy, t_serial, t_out = (statistics.median(times[k]) for k in ("batch", "numpy", "serial", "out"))
    ratio = statistics.median(tn / tb for tn, tb in zip(times["numpy"], times["batch"], strict=True))
    ratio_serial = statistics.median(tn / ts for tn, ts in zip(times["numpy"], times["serial"], strict=True))
    speedup = statistics.median(ts / tb for ts, tb in zip(times["serial"], times["batch"], strict=True))
    per_law = {
        law: median_seconds(lambda law=law: solve_batch(**kw, law=law), max(3, repeat // 2)) for law in ib.LAWS[1:]
    }

    # Bandwidth: copy as many bytes as the batch moves (read + write).
    moved = bytes_per_impact(kw, warm)
    src = np.ones(n * moved // 16)
    dst = np.empty_like(src)
    np.copyto(dst, src)
    t_copy = median_seconds(lambda: np.copyto(dst, src), repeat)
    bandwidth = 2 * src.nbytes / t_copy
    rate = n / t_batch
    threads = numba.get_num_threads()
    rows = [
        Result("batch", "rows", f"rows per call ({n:.0e}); fraction sliding", mix[0], ""),
        Result("batch", "sticking", "  fraction sticking", mix[1], ""),
        Result("batch", "reversal", "  fraction reversal", mix[2], ""),
        Result("batch", "batch", f"solve_batch poisson ({threads} threads), throughput", rate, "1/s"),
        Result("batch", "batch_out", f"solve_batch poisson into out= arrays ({threads} threads)", n / t_out, "1/s"),
        Result("batch", "batch_serial", "solve_batch poisson, 1 thread, throughput", n / t_serial, "1/s"),
        Result("batch", "parallel_speedup", "  parallel speed-up over 1 thread", speedup, "x"),
        Result("batch", "numpy", "plain numpy np.where closed form, throughput", n / t_numpy, "1/s"),
        Result("batch", "agreement", "  agreement numpy vs solve_batch (scaled)", err, ""),
        Result("batch", "batch_over_numpy", "ratio solve_batch / numpy (target >= 4x)", ratio, "x"),
        Result("batch", "serial_over_numpy", "  same, 1 thread", ratio_serial, "x"),
    ]
    for law, t in per_law.items():
        rows.append(Result("batch", f"batch_{law}", f"solve_batch {law}, throughput", n / t, "1/s"))
    rows += [
        Result("memory", "copy", f"numpy copy of {2 * src.nbytes / 1e6:.0f} MB (read + write)", bandwidth, "B/s"),
        Result("memory", "achieved", f"solve_batch at {moved} B/impact", rate * moved, "B/s"),
        Result("memory", "bandwidth_fraction", "fraction of the copy bandwidth (target >= 40 %)",
               rate * moved / bandwidth, ""),
        Result("memory", "out_fraction", "  the same into out= arrays", moved * n / t_out / bandwidth, ""),
    ]  # fmt: skip
    return rows


def bytes_per_impact(kw: dict[str, np.ndarray], out: dict[str, np.ndarray]) -> int:
    """Bytes solve_batch reads and writes per row: every input array, every output array."""
    n = len(kw["m1"])
    read = sum(a.nbytes for a in kw.values() if np.ndim(a) and a.strides != (0,))
    written = sum(a.nbytes for a in out.values())
    return round((read + written) / n)


def save(path: Path, results: list[Result], argv: list[str]) -> None:
    """Add this run to the results file (the last ``KEEP_RUNS`` runs are kept)."""
    runs = json.loads(path.read_text())["runs"] if path.exists() else []
    run = {
        "date": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
        "commit": _commit(),
        "machine": {"cpu": platform.processor() or platform.machine(), "cores": os.cpu_count()},
        "versions": {"python": platform.python_version(), "numpy": np.__version__, "numba": numba.__version__},
        "threads": numba.get_num_threads(),
        "load_average": round(os.getloadavg()[0], 1),
        "command": " ".join(["benchmarks/bench_solver.py", *argv]),
        "results": [r._asdict() for r in results],
    }
    runs = [*runs, run][-KEEP_RUNS:]
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps({"schema": SCHEMA, "runs": runs}, indent=1, allow_nan=False) + "\n")


def _commit() -> str:
    try:
        out = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True, check=True)
    except (OSError, subprocess.CalledProcessError):
        return "unknown"
    return out.stdout.strip()


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer rows and repeats (~5 s)")
    parser.add_argument(
        "--out", type=Path, default=None, help=f"add the run to this results file (e.g. {RESULTS}); default: print only"
    )
    opts = parser.parse_args(argv)
    n, repeat, passes = (200_000, 5, 100) if opts.quick else (1_000_000, 9, 300)

    print(
        f"impactbench {ib.__version__} solver speed: python {platform.python_version()}, "
        f"numpy {np.__version__}, numba {numba.__version__}, {numba.get_num_threads()} threads"
    )
    print(f"medians of {repeat} repeats (time.perf_counter); numba compile time excluded\n")
    results = first_call() + scalar_section(repeat, passes) + batch_section(n, repeat)
    width = max(len(r.label) for r in results)
    for r in results:
        print(f"{r.section:<7} {r.label:<{width}}  {text(r._asdict())}")
    if opts.out is not None:
        save(opts.out, results, sys.argv[1:] if argv is None else argv)
        print(f"\nadded to {opts.out}; render the tables with: python benchmarks/solver_tables.py --write")


if __name__ == "__main__":
    main()
