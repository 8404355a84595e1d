"""The runner: a replay past the timeout and a dying worker are recorded and the run goes on;
a Dask LocalCluster gives the rows of a local run."""

from __future__ import annotations

import json
import os
import sys
import time
from dataclasses import replace
from types import MappingProxyType

import pytest

from impactbench.bench import Selection
from impactbench.engines import Settings
from impactbench.registry import scenario
from impactbench.runner import DaskPool, Job, JobResult, LocalPool, run_job
from impactbench.scene import scene_to_dict

FREE_PORT = "127.0.0.1:0"
"""The Dask scheduler's HTTP server on a free loopback port (its default, 8787, may be taken)."""

LAST_WORDS = "fatal: the engine lost its contact manifold"


class _Fake:
    """An adapter with one preset and a one-rung sweep; ``replay`` is what each fake does."""

    name = "fake"
    version = "0.0-test"

    def presets(self) -> MappingProxyType[str, Settings]:
        return MappingProxyType(
            {"default": Settings(preset="default"), "accurate": Settings(dt=1e-4, preset="accurate")}
        )

    def sweep(self) -> tuple[Settings, ...]:
        return (Settings(dt=1e-2, preset="sweep"),)


class Sleeper(_Fake):
    """Never answers in time."""

    name = "sleeper"

    def replay(self, scene: object, settings: object = None) -> object:
        time.sleep(120)
        raise AssertionError("not reached")


class Aborter(_Fake):
    """Dies inside the engine, as a segfault or a failed C assertion would, after a last word on stderr."""

    name = "aborter"

    def replay(self, scene: object, settings: object = None) -> object:
        sys.stderr.write(LAST_WORDS + "\n")
        sys.stderr.flush()
        os.abort()


FAKES = "sleeper=tests.test_runner:Sleeper,aborter=tests.test_runner:Aborter"


@pytest.fixture
def fake_engines(monkeypatch: pytest.MonkeyPatch) -> None:
    """Register the fakes for this process and the workers it spawns."""
    monkeypatch.setenv("IMPACTBENCH_ENGINES", FAKES)


def _jobs(engines: list[str]) -> list[Job]:
    scene = scene_to_dict(scenario("rod-drop-60deg"))
    return [Job(i, scene, engine, Settings(dt=1e-3, preset="custom").to_dict(), 3) for i, engine in enumerate(engines)]


def _run(pool: LocalPool | DaskPool, jobs: list[Job]) -> dict[int, JobResult]:
    results: dict[int, JobResult] = {}
    pool.run(jobs, lambda r: results.__setitem__(r.index, r))
    return results


def test_timeout_and_crash_are_recorded_and_the_run_carries_on(fake_engines: None) -> None:
    jobs = _jobs(["pymunk", "sleeper", "aborter", "pymunk", "pymunk"])
    start = time.monotonic()
    results = _run(LocalPool(2, timeout=10.0), jobs)
    assert time.monotonic() - start < 60, "the sleeper's 120 s must be cut at the timeout"
    assert sorted(results) == list(range(5))
    assert [results[i].status for i in range(5)] == ["ok", "timeout", "crashed", "ok", "ok"]
    assert "killed after 10 s" in results[1].reason
    crash = results[2].reason
    assert "SIGABRT" in crash and LAST_WORDS in crash, crash
    assert results[3].repeats == 3 and results[3].time_per_impact_s is not None and results[3].time_per_impact_s > 0


def test_run_job_times_repeats_and_scores_the_first() -> None:
    (job,) = _jobs(["pymunk"])
    result = run_job(job)
    assert result.status == "ok" and result.repeats == 3
    assert result.build_s is not None and result.build_s >= 0
    # rod-drop-60deg sticks (mu 0.5 > 0.39); pymunk at 1 ms resolves it closely against newton-lcp.
    assert result.metrics["model_velocity"] is not None and result.metrics["model_velocity"] < 1e-2
    assert set(result.metrics) >= {"physics_velocity", "penetration", "contact_duration"}


def test_an_unavailable_engine_is_a_row_not_a_stop(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("IMPACTBENCH_ENGINES", "ghost=no_such_module_anywhere:Engine")
    (job,) = _jobs(["ghost"])
    result = run_job(job)
    assert result.status == "unsupported" and "no_such_module_anywhere" in result.reason


def test_dask_local_cluster_gives_the_rows_of_a_local_run() -> None:
    distributed = pytest.importorskip("distributed")
    scene = scene_to_dict(scenario("box-corner-20deg-reversal"))
    other = scene_to_dict(scenario("disk-disk-oblique-stick"))
    jobs = [
        Job(i, s, engine, Settings(dt=dt, preset="custom").to_dict(), 3)
        for i, (s, engine, dt) in enumerate(
            (s, e, dt) for s in (scene, other) for e in ("pymunk", "mujoco") for dt in (1e-3, 1e-4)
        )
    ]
    local = _run(LocalPool(2, timeout=60.0), jobs)
    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=FREE_PORT
    ) as cluster:
        remote = _run(DaskPool(cluster.scheduler_address, chunk=3), jobs)

    def timeless(r: JobResult) -> tuple[object, ...]:
        return (r.index, r.engine_version, r.status, r.reason, dict(r.metrics), r.engine_regime, r.repeats, r.steps)

    assert sorted(remote) == sorted(local) == list(range(len(jobs)))
    assert all(local[i].status == "ok" for i in local)
    assert [timeless(remote[i]) for i in sorted(remote)] == [timeless(local[i]) for i in sorted(local)]


def test_dask_enforces_the_timeout_and_records_a_crash(fake_engines: None) -> None:
    """On a LocalCluster a sleeping replay is cut at --timeout and an aborting one is recorded with its
    last words; the chunks' other replays are answered."""
    distributed = pytest.importorskip("distributed")
    jobs = _jobs(["pymunk", "sleeper", "pymunk", "aborter", "pymunk"])
    start = time.monotonic()
    with distributed.LocalCluster(
        n_workers=1, threads_per_worker=1, processes=True, dashboard_address=FREE_PORT
    ) as cluster:
        results = _run(DaskPool(cluster.scheduler_address, chunk=5, timeout=5.0), jobs)
    assert time.monotonic() - start < 90, "the sleeper's 120 s must be cut at the timeout"
    assert [results[i].status for i in range(5)] == ["ok", "timeout", "ok", "crashed", "ok"]
    assert "killed after 5 s" in results[1].reason
    assert "SIGABRT" in results[3].reason and LAST_WORDS in results[3].reason, results[3].reason


class Whoami(_Fake):
    """Refuses every scene, naming its worker's process after a short wait (a row of status unsupported)."""

    name = "whoami"

    def replay(self, scene: object, settings: object = None) -> object:
        time.sleep(1.0)  # six of these outlast a second worker's start (engine imports, 1-3 s)
        raise ValueError(f"pid {os.getpid()}")


def test_a_group_shares_one_queue_and_ungrouped_jobs_take_turns() -> None:
    from dataclasses import replace

    from impactbench.runner import share

    jobs = [replace(job, group=g) for job, g in zip(_jobs(["pymunk"] * 7), (4, 1, None, 7, 2, None, 4), strict=True)]
    queues = share(jobs, 3)
    # groups 4, 1, 7 -> queues 1, 1, 1; 2 -> 2; ungrouped jobs 2 and 5 by position -> 2, 2
    assert [[job.index for job in q] for q in queues] == [[], [0, 1, 3, 6], [2, 4, 5]]


def test_an_idle_worker_takes_jobs_from_another_queue(monkeypatch: pytest.MonkeyPatch) -> None:
    """Six jobs of one group on two workers: the second worker, its own queue empty, runs some of them."""
    from dataclasses import replace

    monkeypatch.setenv("IMPACTBENCH_ENGINES", "whoami=tests.test_runner:Whoami")
    jobs = [replace(job, group=0) for job in _jobs(["whoami"] * 6)]
    results = _run(LocalPool(2, timeout=30.0), jobs)
    assert sorted(results) == list(range(6)) and {r.status for r in results.values()} == {"unsupported"}
    assert len({r.reason for r in results.values()}) == 2, "both workers ran jobs"


class Raiser(_Fake):
    """An adapter's bug: an exception that is not an EngineError."""

    name = "raiser"

    def replay(self, scene: object, settings: object = None) -> object:
        raise KeyError("a bug in the adapter")


def test_an_adapters_exception_is_crashed_and_its_worker_carries_on(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("IMPACTBENCH_ENGINES", "whoami=tests.test_runner:Whoami,raiser=tests.test_runner:Raiser")
    results = _run(LocalPool(1, timeout=30.0), _jobs(["whoami", "raiser", "whoami"]))
    assert results[1].status == "crashed" and "a bug in the adapter" in results[1].reason
    assert results[0].reason == results[2].reason, "the same worker ran the jobs before and after"


class Stamp(_Fake):
    """Says when it was made and when it replayed (the wall clock of its worker, s)."""

    name = "stamp"

    def __init__(self) -> None:
        self.made = time.time()

    def replay(self, scene: object, settings: object = None) -> object:
        raise ValueError(f"made {self.made!r} replayed {time.time()!r}")


def _stamps(result: JobResult) -> tuple[float, float]:
    _, made, _, replayed = result.reason.split(": ", 1)[1].split()
    return float(made), float(replayed)


@pytest.mark.parametrize("preload", [True, False])
def test_preloaded_engines_are_made_before_the_first_job(monkeypatch: pytest.MonkeyPatch, preload: bool) -> None:
    """With ``preload``, a worker makes the adapters before it says it is ready (an unknown name is
    skipped): the second engine exists before the first engine's job ran; without, only at its own job."""
    monkeypatch.setenv("IMPACTBENCH_ENGINES", "first=tests.test_runner:Stamp,second=tests.test_runner:Stamp")
    names = ("second", "no-such-engine", "first") if preload else ()
    results = _run(LocalPool(1, timeout=30.0, preload=names), _jobs(["first", "second"]))
    assert {r.status for r in results.values()} == {"unsupported"}
    (_, first_replayed), (second_made, _) = _stamps(results[0]), _stamps(results[1])
    assert (second_made < first_replayed) is preload


class Origin(_Fake):
    """Names where it was made (by the preload) and, from its job, the worker that replays it."""

    name = "origin"

    def __init__(self) -> None:
        self.made = [time.time(), os.getpid()]

    def replay(self, scene: object, settings: object = None) -> object:
        time.sleep(0.5)  # outlasts the second worker's start, so that it runs its own job, not the first one's
        here = [os.getpid(), os.getppid(), os.environ.get("MUJOCO_GL"), os.environ.get("IMPACTBENCH_PROBE")]
        raise ValueError(json.dumps([self.made, here]))


def test_the_workers_are_forked_from_one_loading_with_the_parents_environment(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """Two workers start from one loader: the adapter each replays with was made once, in the
    loader, which is the parent of both; each has the environment the pool was started in, and
    does not render (MuJoCo's OpenGL loading is off)."""
    monkeypatch.setenv("IMPACTBENCH_ENGINES", "origin=tests.test_runner:Origin")
    monkeypatch.setenv("MUJOCO_GL", "egl")
    monkeypatch.setenv("IMPACTBENCH_PROBE", "seen")
    jobs = [replace(job, group=job.index) for job in _jobs(["origin", "origin"])]  # one to each worker
    results = _run(LocalPool(2, timeout=30.0, preload=("origin",)), jobs)
    reports = [json.loads(r.reason.split(": ", 1)[1]) for r in results.values()]
    (_, loader), *others = {tuple(made) for made, _ in reports}
    assert not others, "each worker made its own adapter"
    workers = {pid for _, (pid, _, _, _) in reports}
    assert len(workers) == 2 and loader not in workers and os.getpid() not in workers | {loader}
    assert all(here[1:] == [loader, "disable", "seen"] for _, here in reports), reports


class Hanger(_Fake):
    """An engine whose loading never ends (an import that hangs), after a word on stderr."""

    name = "hanger"

    def __init__(self) -> None:
        sys.stderr.write("loading the hanging engine\n")
        sys.stderr.flush()
        time.sleep(120)


def test_a_worker_that_never_starts_stops_the_run_with_a_clear_error(monkeypatch: pytest.MonkeyPatch) -> None:
    import impactbench.runner as runner

    monkeypatch.setenv("IMPACTBENCH_ENGINES", "hanger=tests.test_runner:Hanger")
    monkeypatch.setattr(runner, "START_TIMEOUT_S", 5.0)  # the worker reaches the engine within it
    start = time.monotonic()
    with pytest.raises(RuntimeError, match=r"did not start within 5 s \(loading hanger\).*hanging engine"):
        _run(LocalPool(1, timeout=30.0, preload=("hanger",)), _jobs(["hanger"]))
    assert time.monotonic() - start < 30.0, "the run stopped at the start timeout, not the job timeout"


def test_a_worker_that_dies_while_idle_is_replaced_and_no_job_is_lost(monkeypatch: pytest.MonkeyPatch) -> None:
    """A worker killed between two runs of a pool (nothing sent to it) is replaced when the next
    run reaches it: every job of that run is answered, by the new worker, and none is recorded as
    crashed."""
    import signal

    monkeypatch.setenv("IMPACTBENCH_ENGINES", "whoami=tests.test_runner:Whoami")
    with LocalPool(1, timeout=30.0) as pool:
        (first,) = _run(pool, _jobs(["whoami"])).values()
        os.kill(int(first.reason.rsplit(" ", 1)[1]), signal.SIGKILL)
        time.sleep(0.5)  # dead, and reaped by the loader, before the next run sends it a job
        results = _run(pool, _jobs(["whoami", "whoami"]))
    assert sorted(results) == [0, 1] and {r.status for r in results.values()} == {"unsupported"}, results
    assert first.reason not in {r.reason for r in results.values()}, "the new worker ran them"


def test_a_worker_keeps_the_answers_of_a_whole_family_across_settings_rungs() -> None:
    """The jobs of a family come rung by rung, each rung over the family's scenes in the same
    order; the second rung finds every scene's answers cached, for a family of more scenes
    than the first cache (64) held."""
    from impactbench.bench import plan
    from impactbench.runner import _answers

    the_plan = plan(Selection(engines=("pymunk",), families=("disk-ground",), n=100, fixtures=False))
    jobs = the_plan.jobs(1)
    rungs = {json.dumps(dict(job.settings), sort_keys=True) for job in jobs}
    assert len(rungs) == 2 and len(jobs) == 200, "two presets over the 100 scenes"
    _answers.cache_clear()
    for job in jobs:
        run_job(job)
    info = _answers.cache_info()
    assert (info.misses, info.hits) == (100, 100), info
