"""Speed of the benchmark itself: replays per second per core, the share of the
wall time spent inside the engines' stepping loops, the speed-up of
``--jobs 2`` over ``--jobs 1`` (goal >= 1.7x on 2 cores), and the full suite's
projected time (goal: within 15 minutes on 2 cores).

    .venv/bin/python benchmarks/bench_runner.py                 # the quick suite, 5 rounds of each
    .venv/bin/python benchmarks/bench_runner.py --suite default --rounds 3   # plain ``impactbench bench``
    .venv/bin/python benchmarks/bench_runner.py --project 25    # + the full suite projected from every 25th scene
    .venv/bin/python benchmarks/bench_runner.py --full          # + the full suite timed once on 2 workers

Each round runs the quick suite (``make bench``; ``--suite default``: the
suite of a plain ``impactbench bench``, ``--suite full``: ``bench --full``)
into a fresh store in a temporary directory as ``impactbench bench`` does, in
a fresh interpreter whose clock starts before impactbench is imported (so the
imports and the planning count, as they do for a user's command; the workers'
loader loads the engines meanwhile), rounds of ``--jobs 1`` and ``--jobs 2``
taking turns so that a changing load weighs on both alike. Printed: medians
over the rounds of the wall time, replays per second per worker, the stepping
share (the stored ``time_per_impact_s x repeats`` summed over rows, over the
workers' wall or CPU time), the CPU seconds per replay of workers and parent
together, a figure other load on the machine hardly moves, and when the
planning ended (from the start, and the parent's CPU time by then: the serial
part of a run). Their ratio gives the speed-up two idle cores would show; the
wall ratio is the one this machine gave, with the load averages printed beside
it. Before each round and after the last, a fixed pure-Python loop runs alone
and then in two processes at once: their ratio is the machine's own
two-process speed-up at that time (two vCPUs on one physical core, or other
work on the host, keep it below 2), the ceiling against which the runner's is
printed.

``--project K`` replays every K-th scene of the full suite (every engine,
every settings rung) here in this process, times each job's CPU, and scales
the CPU per job of each (family, engine, rung) by its number of jobs in the
full suite: the projected CPU time, over 2 cores, is the wall time of the
full suite on an idle 2-core machine (plus the parent's share, measured on
the rounds).
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from collections import defaultdict
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import impactbench.bench as bench
from impactbench.bench import QUICK_N, Plan, Selection, _record, execute, plan
from impactbench.engines import engine_names
from impactbench.pareto import fronts
from impactbench.runner import JobResult, LocalPool, run_job
from impactbench.store import STORE_NAME, ReplayRecord, Store, canonical_json

CORES = 2
"""The machine the goals are stated for."""
GOAL_S = 15 * 60
"""The full suite's goal on it, s."""


@dataclass(frozen=True)
class Measurement:
    jobs: int
    replays: int
    wall_s: float
    stepping_s: float
    """Time inside the engines' stepping loops, summed over every timed replay, s."""
    cpu_s: float
    """CPU time (user + system) of the worker processes, s."""
    parent_cpu_s: float
    """CPU time of this process during the run (planning, dispatch, store writes), s."""
    planned_s: float
    """Wall time from the start (before impactbench was imported) to the end of the planning, s."""
    planned_cpu_s: float
    """The parent's CPU time by then (imports, sampling, classification), s."""
    load: tuple[float, float]
    """One-minute load average before and after the round."""

    @property
    def per_core(self) -> float:
        """Replays (rows) per second per worker."""
        return self.replays / self.wall_s / self.jobs

    @property
    def cpu_per_replay_ms(self) -> float:
        """Workers' and parent's CPU time per replay, ms."""
        return 1e3 * (self.cpu_s + self.parent_cpu_s) / self.replays

    @property
    def stepping_share(self) -> float:
        """Share of the workers' wall time spent stepping the engines."""
        return self.stepping_s / (self.wall_s * self.jobs)

    @property
    def stepping_cpu_share(self) -> float:
        """Stepping time over the workers' CPU time (above 1 when the loops waited for a busy CPU)."""
        return self.stepping_s / self.cpu_s


def _cpu(who: int) -> float:
    usage = resource.getrusage(who)
    return usage.ru_utime + usage.ru_stime


SUITES = {
    "quick": Selection(n=QUICK_N, mode="quick", sweep="short"),
    "default": Selection(),
    "full": Selection(mode="full", sweep="full"),
}
"""The suites measured: ``make bench``'s, a plain ``bench``'s and ``bench --full``'s."""

ROUND = (
    "import time; started = time.perf_counter(); import sys; sys.path.insert(0, sys.argv[1]); "
    "from bench_runner import one_round; one_round(sys.argv[2], int(sys.argv[3]), started)"
)
"""A round's program: its clock starts before impactbench is imported, as a user's command's would."""


def measure(mode: str, jobs: int) -> Measurement:
    """One run of the ``mode`` suite (a name in :data:`SUITES`) on ``jobs`` workers into a fresh store, in a
    fresh interpreter: its imports, the planning's included, count as they do for ``bench``."""
    load = os.getloadavg()[0]
    here = str(Path(__file__).resolve().parent)
    out = subprocess.run(
        [sys.executable, "-c", ROUND, here, mode, str(jobs)], check=True, capture_output=True, text=True
    ).stdout
    fields = json.loads(out.splitlines()[-1])
    return Measurement(**fields, load=(load, os.getloadavg()[0]))


def one_round(mode: str, jobs: int, started: float) -> None:
    """The run behind :func:`measure`, in this fresh process; prints its figures as JSON (wall time
    from ``started``, a perf_counter reading taken before impactbench was imported)."""
    selection = SUITES[mode]
    planned: dict[str, float] = {}

    def timed_plan(selection: Selection) -> Plan:
        the_plan = plan(selection)
        planned.update(planned_s=time.perf_counter() - started, planned_cpu_s=time.process_time())
        return the_plan

    bench.plan = timed_plan  # execute() plans through the module's name
    with tempfile.TemporaryDirectory() as tmp, Store.open(Path(tmp) / STORE_NAME) as store:
        with LocalPool(jobs, timeout=30.0, preload=engine_names()) as pool:
            run_id = execute(store, selection, pool)
        wall = time.perf_counter() - started
        rows = store.replays(run_id)
    stepping = sum((r.time_per_impact_s or 0.0) * r.repeats for r in rows)
    figures = {"jobs": jobs, "replays": len(rows), "wall_s": wall, "stepping_s": stepping, **planned}
    figures |= {"cpu_s": _cpu(resource.RUSAGE_CHILDREN), "parent_cpu_s": _cpu(resource.RUSAGE_SELF)}
    print(json.dumps(figures))


FIXED_LOOP = "from impactbench.context import calibrate; calibrate(repeats=100)"
"""About 1 s of one core in a pure-Python loop, in a process of its own."""


def machine_scaling() -> float:
    """The machine's own speed-up of two processes over one, now: the fixed loop alone, then two
    copies at once (2 x one's wall over both's wall). Two vCPUs that share a physical core, or
    work elsewhere on the host, keep it below 2; the runner cannot beat it."""

    def wall(copies: int) -> float:
        start = time.perf_counter()
        running = [subprocess.Popen([sys.executable, "-c", FIXED_LOOP]) for _ in range(copies)]
        for process in running:
            process.wait()
        return time.perf_counter() - start

    return 2 * wall(1) / wall(2)


def report(label: str, rounds: Sequence[Measurement]) -> None:
    def med(values: object) -> float:
        return statistics.median(values)  # type: ignore[arg-type]

    loads = ", ".join(f"{m.load[0]:.1f}-{m.load[1]:.1f}" for m in rounds)
    print(
        f"{label:<7} jobs {rounds[0].jobs}  replays {rounds[0].replays:>6}  wall {med(m.wall_s for m in rounds):7.1f} s  "
        f"{med(m.per_core for m in rounds):6.1f} replays/s/core  "
        f"CPU {med(m.cpu_per_replay_ms for m in rounds):6.2f} ms/replay "
        f"(parent {med(1e3 * m.parent_cpu_s / m.replays for m in rounds):.2f})  "
        f"stepping {med(m.stepping_share for m in rounds):5.1%} of worker wall, "
        f"{med(m.stepping_cpu_share for m in rounds):5.1%} of worker CPU  "
        f"planned after {med(m.planned_s for m in rounds):.2f} s ({med(m.planned_cpu_s for m in rounds):.2f} s of CPU)  "
        f"({len(rounds)} rounds, medians; load {loads})"
    )


def rounds_of(suite: str, rounds: int) -> tuple[list[Measurement], list[Measurement]]:
    """Rounds of ``--jobs 1`` and ``--jobs 2`` of ``suite`` in turn; prints the figures and the speed-up."""
    one: list[Measurement] = []
    two: list[Measurement] = []
    ceiling: list[float] = []
    for _ in range(rounds):
        ceiling.append(machine_scaling())
        one.append(measure(suite, 1))
        two.append(measure(suite, 2))
    ceiling.append(machine_scaling())
    report(suite, one)
    report(suite, two)
    wall = statistics.median(a.wall_s for a in one) / statistics.median(b.wall_s for b in two)
    per_round = statistics.median(a.wall_s / b.wall_s for a, b in zip(one, two))
    print(
        f"speed-up of --jobs 2 over --jobs 1 on the {suite} suite: {wall:.2f}x wall (round by round {per_round:.2f}x; goal >= 1.7x)"
    )
    machine = statistics.median(ceiling)
    print(
        f"the machine's own speed-up of two processes over one (a fixed loop, before and after each round): "
        f"{machine:.2f}x (rounds: {', '.join(f'{c:.2f}' for c in ceiling)}); the runner reaches {wall / machine:.0%} of it"
    )
    cpu = statistics.median(a.cpu_per_replay_ms for a in one) / statistics.median(b.cpu_per_replay_ms for b in two)
    print(
        f"CPU per replay, --jobs 1 over --jobs 2: {cpu:.2f} (1.00: two workers cost each other nothing; "
        f"on 2 idle cores the wall speed-up is about 2x this, less the serial planning)"
    )
    return one, two


def project(every: int, parent_ms: float) -> None:
    """The full suite's CPU time from every ``every``-th scene, per engine and per rung."""
    full = plan(SUITES["full"])
    chosen = set(range(0, len(full.samples), every))
    rung_of = {  # (dimension, engine) -> settings JSON -> rung: the planar and the 3-D ladders
        (d, e): {canonical_json(s.to_dict()): i for i, s in enumerate(ladder)}
        for d in (2, 3)
        for e, ladder in full.ladders(d).items()
    }
    counts: dict[str, int] = defaultdict(int)
    for s in full.samples:
        counts[s.family] += 1
    sampled: dict[str, int] = defaultdict(int)
    for i in chosen:
        sampled[full.samples[i].family] += 1
    cpu: dict[tuple[str, int, str, int], float] = defaultdict(float)
    records: list[ReplayRecord] = []
    jobs = full.jobs(3)
    order = full.order()
    per_engine: dict[str, int] = defaultdict(int)  # the full suite's jobs of each engine
    for _, engine, _ in order:
        per_engine[engine] += 1
    start = time.process_time()
    for job, (i, engine, _) in zip(jobs, order):
        if i not in chosen:
            continue
        t0 = time.process_time()
        try:
            result = run_job(job)
        except Exception as error:  # a worker records these as crashed; the time still counts
            result = JobResult(job.index, "unknown", "crashed", reason=str(error))
        sample = full.samples[i]
        rung = rung_of[(sample.dimension, engine)][canonical_json(dict(job.settings))]
        cpu[(sample.family, sample.dimension, engine, rung)] += time.process_time() - t0
        records.append(_record(0, sample, "", job, result, result.engine_version))  # the rows the fronts read
    spent = time.process_time() - start
    scale = {f: counts[f] / sampled[f] for f in sampled}
    per_rung: dict[tuple[int, str, int], float] = defaultdict(float)
    for (family, dimension, engine, rung), seconds in cpu.items():
        per_rung[(dimension, engine, rung)] += seconds * scale[family]
    replays = len(jobs)
    total = sum(per_rung.values()) + parent_ms * 1e-3 * replays
    print(
        f"\nfull suite projected from {len(chosen)} of its {len(full.samples)} scenes ({spent:.0f} CPU-s spent here): "
        f"{replays} replays, {total:.0f} CPU-s (parent {parent_ms:.2f} ms/replay included), "
        f"{total / CORES / 60:.1f} min on {CORES} idle cores (goal {GOAL_S / 60:.0f} min)"
    )
    engines: dict[str, float] = defaultdict(float)
    for (_, engine, _), seconds in per_rung.items():
        engines[engine] += seconds
    for engine, seconds in sorted(engines.items(), key=lambda kv: -kv[1]):
        rungs = sum(len(full.ladders(d).get(engine, ())) for d in (2, 3))
        print(
            f"  {engine:<10} {seconds:8.0f} CPU-s  {1e3 * seconds / per_engine[engine]:8.2f} ms/replay  "
            f"({rungs} settings, planar and 3-D ladders together)"
        )
    on_front = _on_fronts(records)
    print("  the costliest settings (projected CPU-s, ms per replay, on a Pareto front of the sample, settings):")
    for (dimension, engine, rung), seconds in sorted(per_rung.items(), key=lambda kv: -kv[1])[:16]:
        settings = full.ladders(dimension)[engine][rung]
        scenes = sum(1 for s in full.samples if s.dimension == dimension)
        fronts_of = ",".join(sorted(on_front.get(canonical_json(settings.to_dict()), ()))) or "none"
        print(
            f"  {seconds:8.0f} {1e3 * seconds / scenes:8.2f}  {fronts_of:<40} {engine} {dimension}-D #{rung} "
            f"{settings.preset} dt {settings.dt:.3g} {canonical_json(dict(settings.params))[:80]}"
        )


def _on_fronts(records: Sequence[ReplayRecord]) -> dict[str, set[str]]:
    """Settings JSON -> the fronts (``metric:regime``) it is on, in the sample's records."""
    out: dict[str, set[str]] = defaultdict(set)
    for metric in ("physics", "model"):
        for (_, regime), points in fronts(records, metric=metric).items():
            for point in points:
                out[point.settings].add(f"{metric[:4]}:{regime[:5]}")
    return out


def main() -> int:
    parser = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    parser.add_argument("--rounds", type=int, default=5, help="rounds of each --jobs (0: none)")
    parser.add_argument(
        "--suite", choices=tuple(SUITES), default="quick", help="the suite of the rounds (default quick)"
    )
    parser.add_argument("--project", type=int, metavar="K", help="project the full suite from every K-th scene")
    parser.add_argument("--full", action="store_true", help="also time the full suite once on 2 workers")
    args = parser.parse_args()
    print(f"load average at the start: {' '.join(f'{x:.2f}' for x in os.getloadavg())} ({os.cpu_count()} CPUs)")
    parent_ms = 0.0
    if args.rounds > 0:
        _, two = rounds_of(args.suite, args.rounds)
        parent_ms = statistics.median(1e3 * m.parent_cpu_s / m.replays for m in two)
    if args.project:
        project(args.project, parent_ms)
    if args.full:
        full = measure("full", CORES)
        report("full", [full])
        print(
            f"full suite: {full.replays} replays in {full.wall_s / 60:.1f} min, "
            f"{full.cpu_per_replay_ms * full.replays / 1e3 / CORES / 60:.1f} min of CPU over {CORES} cores "
            f"(goal: >= 50,000 within {GOAL_S / 60:.0f} min)"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
