"""Speed of the benchmark's 3-D side, against its planar side measured in the same run.

For each engine with a 3-D adapter, the wall time of whole benchmark jobs
(``runner.run_job``: the exact answer, ``--repeats`` replays, the metrics)
on the quick suite's samples of the 3-D families and, as the baseline, of
``disk-ground``, under the preset ``default``; the rotation probe's job (4
turned replays and the exact spreads); and the spatial solver's time per
scene by tier (the classification every sample pays). Medians over
``--rounds``; ratios are 3-D over planar in this run.

    .venv/bin/python benchmarks/bench_3d.py [--rounds 3] [--n 6]
"""

from __future__ import annotations

import argparse
import statistics
import time
from collections import defaultdict

from impactbench.bench3d import probe_jobs
from impactbench.engine3d import spatial_engine
from impactbench.engines import engine_names, get_engine
from impactbench.registry import default_registry
from impactbench.runner import Job, run_job
from impactbench.sampling import probe_samples, sample_family
from impactbench.spatial import solve_scene
from impactbench.store import scene_dict

FAMILIES_3D = ("sphere-3d", "capsule-3d", "box-3d")


def _job_times(scenes: list[dict], engine: str, settings: dict, rounds: int) -> float:
    """Median over rounds of the mean wall time of one job per scene, s (the first pass warms the caches)."""
    jobs = [Job(i, s, engine, settings, 3) for i, s in enumerate(scenes)]
    for job in jobs:
        run_job(job)
    times = []
    for _ in range(rounds):
        start = time.perf_counter()
        for job in jobs:
            run_job(job)
        times.append((time.perf_counter() - start) / len(jobs))
    return statistics.median(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--n", type=int, default=6, help="samples per family (the quick suite's 6)")
    args = parser.parse_args()
    families = default_registry().families()
    planar = [scene_dict(s.scene) for s in sample_family(families["disk-ground"], seed=0, n=args.n)]
    spatial = [s for name in FAMILIES_3D for s in sample_family(families[name], seed=0, n=args.n)]
    solvable = [scene_dict(s.scene) for s in spatial if s.regime != "unsolved"]
    print(f"{args.n} samples per family, {args.rounds} rounds; times per job (3 repeats inside)")
    print(f"{'engine':<10}{'planar ms':>11}{'3-D ms':>9}{'ratio':>7}{'probe ms':>10}")
    for engine in engine_names():
        try:
            adapter = spatial_engine(engine)
        except Exception:  # an engine that cannot load has nothing to time
            continue
        if adapter is None:
            continue
        default = get_engine(engine).presets()["default"].to_dict()
        flat = _job_times(planar, engine, default, args.rounds)
        deep = _job_times(solvable, engine, adapter.presets()["default"].to_dict(), args.rounds)
        probes = [p for name in FAMILIES_3D for p in probe_samples(families[name])]
        jobs = [job for job, _ in probe_jobs(probes, {engine: [adapter.presets()["default"]]})]
        probe = statistics.median(_job_times([j.scene], engine, j.settings, args.rounds) for j in jobs)
        print(f"{engine:<10}{flat * 1e3:>11.2f}{deep * 1e3:>9.2f}{deep / flat:>7.2f}{probe * 1e3:>10.2f}")
    by_tier: dict[int, list[float]] = defaultdict(list)
    for sample in spatial:
        if sample.regime == "unsolved":
            continue
        runs = []
        for _ in range(args.rounds):
            start = time.perf_counter()
            solve_scene(sample.scene)
            runs.append(time.perf_counter() - start)
        by_tier[sample.tier].append(statistics.median(runs))
    print("spatial solver per scene (the classification of a sample), median over the samples")
    for tier in sorted(by_tier):
        print(f"  tier {tier}: {statistics.median(by_tier[tier]) * 1e3:8.3f} ms ({len(by_tier[tier])} scenes)")


if __name__ == "__main__":
    main()
