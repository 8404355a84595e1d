"""What the world cache saves a 3-D replay: time per replay with and without it.

Run ``python benchmarks/bench_engines3d.py [--repeat N]``. For each 3-D adapter
and preset, the scenes of one family (a sphere, a box corner and a tilted capsule,
each turned about the normal through 12 angles: the rotation probe's use) are
replayed in turn, once with the cache cleared before every replay (each world
built afresh) and once with it warm (each world taken from the cache and reset).
Times are medians over the replays and repeats of ``time.perf_counter`` around
``replay3d`` (build, reset, loop and rules), and of the replay's own ``build_s``;
every ratio divides two medians of the same run. The answers of the two ways
are checked equal, bit for bit, before anything is printed.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import sys
import time
from pathlib import Path

from impactbench import scene3d as s3
from impactbench.engine3d import Spatial, spatial_engine
from impactbench.engines import engine_names, engine_status

SCENES = Path(__file__).resolve().parent.parent / "docs" / "spatial"
ANGLES = [math.radians(15.0 * k) for k in range(12)]


def family_scenes() -> dict[str, list[s3.Scene3D]]:
    """Each stored 3-D scene but the pair of spheres, turned through ANGLES."""
    names = ("sliding-sphere", "box-corner", "tilted-capsule")
    return {n: [s3.rotated_about_normal(s3.load_scene(SCENES / f"{n}.json"), a) for a in ANGLES] for n in names}


def measure(adapter: Spatial, scenes: list[s3.Scene3D], preset: str, cached: bool, repeat: int) -> dict[str, object]:
    """Median wall time per replay and median build_s, s, and the answers (last repeat)."""
    walls, builds, answers = [], [], []
    cls = type(adapter)
    cls.clear_cache()
    if cached:
        adapter.replay3d(scenes[0], preset)  # the family's world, built once
    for _ in range(repeat):
        answers = []
        for scene in scenes:
            if not cached:
                cls.clear_cache()
            t0 = time.perf_counter()
            replay = adapter.replay3d(scene, preset)
            walls.append(time.perf_counter() - t0)
            builds.append(replay.build_s)
            answer = replay.to_dict()
            answer.pop("wall_s")
            answers.append(answer)
    cls.clear_cache()
    return {"wall": statistics.median(walls), "build": statistics.median(builds), "answers": answers}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5, help="passes over each family (default 5)")
    parser.add_argument("--json", action="store_true", help="print the rows as JSON")
    args = parser.parse_args()
    rows = []
    for name in engine_names():
        if engine_status()[name] is not None or (adapter := spatial_engine(name)) is None:
            continue
        if type(adapter).reset is Spatial.reset:
            print(f"{name}: no reset, 3-D worlds are built afresh (nothing to measure)", file=sys.stderr)
            continue
        for preset in ("default", "accurate"):
            for family, scenes in family_scenes().items():
                fresh = measure(adapter, scenes, preset, cached=False, repeat=args.repeat)
                warm = measure(adapter, scenes, preset, cached=True, repeat=args.repeat)
                if fresh["answers"] != warm["answers"]:
                    raise SystemExit(f"{name}:{preset} {family}: a cached world answered otherwise than a fresh one")
                rows.append(
                    {
                        "engine": f"{name}:{preset}",
                        "family": family,
                        "fresh_ms": 1e3 * float(fresh["wall"]),  # type: ignore[arg-type]
                        "cached_ms": 1e3 * float(warm["wall"]),  # type: ignore[arg-type]
                        "fresh_build_ms": 1e3 * float(fresh["build"]),  # type: ignore[arg-type]
                        "cached_build_ms": 1e3 * float(warm["build"]),  # type: ignore[arg-type]
                    }
                )
    load = os.getloadavg()[0]
    if args.json:
        print(json.dumps({"load": load, "rows": rows}, indent=1))
        return 0
    print(f"3-D replays, medians over {len(ANGLES)} angles x {args.repeat} passes; load {load:.1f}")
    print(
        f"{'engine:preset':28} {'family':15} {'fresh ms':>9} {'cached ms':>9} {'ratio':>6} {'build fresh':>11} {'build cached':>12}"
    )
    for r in rows:
        ratio = r["cached_ms"] / r["fresh_ms"]
        print(
            f"{r['engine']:28} {r['family']:15} {r['fresh_ms']:9.3f} {r['cached_ms']:9.3f} {ratio:6.3f}"
            f" {r['fresh_build_ms']:11.3f} {r['cached_build_ms']:12.3f}"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
