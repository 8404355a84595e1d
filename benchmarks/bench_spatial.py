"""Speed of the 3-D impact solver: time per impact per tier, and the integrator's cost per digit.

Run ``python benchmarks/bench_spatial.py [--quick]``. Times are medians of
repeated ``time.perf_counter`` measurements; every ratio is against the
planar Routh solver (``impactbench.solve``) measured in the same run. The
accuracy of tier 3 is measured against the 30-digit references of
``tests/data/spatial_reference.json`` (``benchmarks/precompute_spatial.py``).
"""

from __future__ import annotations

import argparse
import json
import math
import platform
import statistics
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

import impactbench as ib
from impactbench import scene3d as s3
from impactbench import spatial as sp

REFERENCE = Path(__file__).resolve().parent.parent / "tests" / "data" / "spatial_reference.json"


def median_seconds(fn: Callable[[], Any], repeat: int) -> float:
    """Median wall time of ``fn()`` over ``repeat`` runs, s."""
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def contact_problem(scene: s3.Scene3D) -> tuple[np.ndarray, np.ndarray]:
    """W and v0 of a scene in its contact frame."""
    out = sp.solve_scene(scene)
    return out.W, out.basis @ s3.contact_velocity(scene, out.contact)


def sphere() -> s3.Scene3D:
    body = s3.Body3D(s3.Sphere(0.1), 1.0, (0.0, 0.0, 0.1), velocity=(1.0, 0.5, -2.0), omega=(3.0, -1.0, 5.0))
    return s3.Scene3D("sphere", (body, s3.Body3D(s3.Ground())), e=0.5, mu=0.3)


def capsule() -> s3.Scene3D:
    tilt = 0.5
    q = (math.cos(tilt / 2), 0.0, math.sin(tilt / 2), 0.0)
    body = s3.Body3D(s3.Capsule(0.6, 0.03), 1.0, (0.0, 0.0, 0.3 * math.sin(tilt) + 0.03), q, (-0.1, 0.0, -1.0))
    return s3.Scene3D("capsule", (body, s3.Body3D(s3.Ground())), e=0.5, mu=0.3)


def reference_cases() -> list[dict[str, Any]]:
    return json.loads(REFERENCE.read_text())["cases"]


def case_problem(case: dict[str, Any]) -> tuple[np.ndarray, np.ndarray]:
    return np.array([[float(x) for x in row] for row in case["W"]]), np.array([float(x) for x in case["v0"]])


def time_per_tier(repeat: int) -> None:
    planar = ib.Body(mass=1.0, k=math.sqrt(0.4) * 0.1, x=0.0, y=0.1, u=math.hypot(1.1, 0.8), v=-2.0)
    baseline = median_seconds(lambda: ib.solve(planar, ib.Body.fixed(), e=0.5, mu=0.3), repeat)
    rows = [("planar ib.solve (baseline)", baseline, "")]
    for label, scene in (("tier 1: sphere, sticking", sphere()), ("tier 2: capsule, reversal", capsule())):
        W, v0 = contact_problem(scene)
        rows.append((label, median_seconds(lambda W=W, v0=v0: sp.solve_contact(W, v0, e=0.5, mu=0.3), repeat), ""))
    rows.append(
        ("tier 1 via solve_scene (with geometry)", median_seconds(lambda: sp.solve_scene(sphere()), repeat), "")
    )
    for case in reference_cases():
        W, v0 = case_problem(case)
        kwargs = {k: case[k] for k in ("e", "mu", "mu_static", "law")}
        evaluations = sp.solve_contact(W, v0, **kwargs).evaluations
        seconds = median_seconds(lambda W=W, v0=v0, kw=kwargs: sp.solve_contact(W, v0, **kw), max(3, repeat // 20))
        rows.append((f"tier 3: {case['name']}", seconds, f"{evaluations} evaluations"))
    print(f"{'impact':44s} {'median':>12s} {'x planar':>10s}")
    for label, seconds, note in rows:
        print(f"{label:44s} {seconds * 1e6:10.1f} us {seconds / baseline:10.1f}  {note}")


def cost_per_digit(repeat: int) -> None:
    print("\ntier 3 accuracy against the 30-digit references, by DOP853 rtol")
    print(
        f"{'case':30s} {'rtol':>7s} {'rel. error':>11s} {'digits':>7s} {'evals':>7s} {'evals/digit':>11s} {'ms':>8s} {'ms/digit':>9s}"
    )
    for case in reference_cases():
        W, v0 = case_problem(case)
        kwargs = {k: case[k] for k in ("e", "mu", "mu_static", "law")}
        expected = np.array([float(x) for x in case["reference"]["impulse"]])
        for rtol in (1e-6, 1e-8, 1e-10, 1e-12, 1e-13):
            out = sp.solve_contact(W, v0, rtol=rtol, **kwargs)
            error = float(np.linalg.norm(out.impulse - expected) / np.linalg.norm(expected))
            digits = -math.log10(max(error, 1e-17))
            seconds = median_seconds(
                lambda W=W, v0=v0, kw=kwargs, r=rtol: sp.solve_contact(W, v0, rtol=r, **kw), repeat
            )
            print(
                f"{case['name']:30s} {rtol:7.0e} {error:11.2e} {digits:7.1f} {out.evaluations:7d} "
                f"{out.evaluations / digits:11.0f} {seconds * 1e3:8.2f} {seconds * 1e3 / digits:9.3f}"
            )


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer repeats")
    args = parser.parse_args()
    repeat = 20 if args.quick else 200
    print(f"# impactbench {ib.__version__}, Python {platform.python_version()}, {platform.machine()}")
    time_per_tier(repeat)
    cost_per_digit(3 if args.quick else 7)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
