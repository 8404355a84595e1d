"""Speed of the benchmark itself: replays per second per core, the share of the
wall time spent inside the engines' own stepping, and the speed-up of
``--jobs 2`` over ``--jobs 1`` (goal >= 1.7x on 2 cores).

    .venv/bin/python benchmarks/bench_runner.py            # the quick suite, 3 rounds
    .venv/bin/python benchmarks/bench_runner.py --full     # and the full suite once (about 10 min)

Each round runs the suite into a fresh store in a temporary directory, as
``impactbench bench`` does (sampling, workers, store writes), and reads the
stepping time back from the store: sum over rows of ``time_per_impact_s x
repeats``. Replays per CPU-second (the workers' user + system time) is the
rate an idle core would give; the wall-clock figures depend on what else the
machine runs. Medians over the rounds are printed; the baseline of the speed-up
is ``--jobs 1`` measured in the same run.
"""

from __future__ import annotations

import argparse
import resource
import statistics
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

from impactbench.bench import QUICK_N, Selection, execute
from impactbench.runner import LocalPool
from impactbench.store import STORE_NAME, Store


@dataclass(frozen=True)
class Measurement:
    jobs: int
    replays: int
    wall_s: float
    stepping_s: float
    """Time inside the engines' stepping loops, summed over every timed replay, s."""
    cpu_s: float
    """CPU time (user + system) of the worker processes, s."""

    @property
    def per_core(self) -> float:
        """Replays (rows) per second per worker."""
        return self.replays / self.wall_s / self.jobs

    @property
    def per_cpu_second(self) -> float:
        """Replays per CPU-second of the workers: the rate of an idle core."""
        return self.replays / self.cpu_s

    @property
    def stepping_share(self) -> float:
        """Share of the workers' wall time spent stepping the engines."""
        return self.stepping_s / (self.wall_s * self.jobs)

    @property
    def stepping_cpu_share(self) -> float:
        """Share of the workers' CPU time spent stepping the engines."""
        return self.stepping_s / self.cpu_s


def measure(selection: Selection, jobs: int) -> Measurement:
    """One run of ``selection`` on ``jobs`` workers into a fresh store."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    with tempfile.TemporaryDirectory() as tmp, Store.open(Path(tmp) / STORE_NAME) as store:
        start = time.perf_counter()
        run_id = execute(store, selection, LocalPool(jobs, timeout=30.0))
        wall = time.perf_counter() - start
        rows = store.replays(run_id)
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime + after.ru_stime) - (before.ru_utime + before.ru_stime)
    stepping = sum((r.time_per_impact_s or 0.0) * r.repeats for r in rows)
    return Measurement(jobs, len(rows), wall, stepping, cpu)


def report(label: str, rounds: list[Measurement]) -> None:
    wall = statistics.median(m.wall_s for m in rounds)
    per_core = statistics.median(m.per_core for m in rounds)
    share = statistics.median(m.stepping_share for m in rounds)
    per_cpu = statistics.median(m.per_cpu_second for m in rounds)
    cpu_share = statistics.median(m.stepping_cpu_share for m in rounds)
    print(
        f"{label:<6} jobs {rounds[0].jobs}  replays {rounds[0].replays:>6}  wall {wall:7.1f} s  "
        f"{per_core:6.1f} replays/s/core (wall)  {per_cpu:6.1f} replays/CPU-s  "
        f"stepping {share:5.1%} of worker wall, {cpu_share:5.1%} of worker CPU  ({len(rounds)} rounds, medians)"
    )


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--full", action="store_true", help="also time the full suite once on 2 workers")
    args = parser.parse_args()
    quick = Selection(n=QUICK_N, mode="quick", sweep="short")
    one = [measure(quick, 1) for _ in range(args.rounds)]
    two = [measure(quick, 2) for _ in range(args.rounds)]
    report("quick", one)
    report("quick", two)
    speedup = statistics.median(a.wall_s for a in one) / statistics.median(b.wall_s for b in two)
    print(f"speed-up of --jobs 2 over --jobs 1 on the quick suite: {speedup:.2f}x wall (goal >= 1.7x)")
    efficiency = statistics.median(b.per_cpu_second for b in two) / statistics.median(a.per_cpu_second for a in one)
    print(
        f"replays per CPU-second, --jobs 2 over --jobs 1: {efficiency:.2f} "
        f"(on 2 otherwise idle cores the wall speed-up would be about {2 * efficiency:.2f}x)"
    )
    if args.full:
        full = measure(Selection(mode="full", sweep="full"), 2)
        report("full", [full])
        print(f"full suite: {full.replays} replays in {full.wall_s / 60:.1f} min (goal: >= 50,000 within 15 min)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
