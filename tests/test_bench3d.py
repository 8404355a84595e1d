"""3-D families in the benchmark: jobs, metrics, the rotation probe, the store, and the
commands that read it (pareto, advise, gate, export) on a store holding 3-D rows."""

from __future__ import annotations

import json
import math
import os
import sqlite3
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from types import MappingProxyType

import numpy as np
import pytest

from impactbench import scene3d as s3
from impactbench.bench import Selection, execute, plan
from impactbench.bench3d import metrics3d, probe_jobs
from impactbench.compare3d import velocity_error3d
from impactbench.engines import Settings
from impactbench.export import export
from impactbench.gate import gate, open_run
from impactbench.pareto import advise, fronts
from impactbench.registry import default_registry
from impactbench.runner import DaskPool, Job, JobResult, LocalPool, run_job
from impactbench.sampling import probe_samples
from impactbench.spatial import solve_scene
from impactbench.store import STORE_NAME, Store, scene_dict

FREE_PORT = "127.0.0.1:0"
"""The Dask scheduler's HTTP server on a free loopback port (its default, 8787, may be taken)."""

SPHERE = probe_samples(default_registry().families()["sphere-3d"])[0]
"""The sphere sliding at 30 degrees to +x (scenarios/sphere-3d.toml), mu 0.3, e 0.5."""
LAST_WORDS = "fatal: the 3-D engine lost its contact manifold"


class InProcess:
    """Runs jobs here, one by one."""

    def __init__(self) -> None:
        self.ran: list[int] = []

    def run(self, jobs: Sequence[Job], on_result: Callable[[JobResult], None]) -> None:
        for job in jobs:
            on_result(run_job(job))
            self.ran.append(job.index)


SELECTION = Selection(
    engines=("mujoco", "pymunk"), families=("sphere-3d", "capsule-3d"), presets=("default",), sweep="short", n=2
)


@pytest.fixture(scope="module")
def store_3d(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A store of one run of real MuJoCo replays of two 3-D families (and pymunk, planar only)."""
    path = tmp_path_factory.mktemp("bench3d") / STORE_NAME
    with Store.open(path) as store:
        execute(store, SELECTION, InProcess(), command="test")
    return path


def test_metrics_of_the_exact_answer_are_zero_and_follow_their_definitions() -> None:
    """The exact answer scores 0 on every metric; the exact states with the normal impulse 10 %
    too large and 0.02 x p_n of extra tangential impulse score 0.1 and 0.02."""
    scene = SPHERE.scene
    truth = solve_scene(scene)
    zero = metrics3d(scene, truth, truth.bodies, truth.impulse, 0.0)
    assert all(abs(v) < 1e-14 for v in zero.values() if v is not None), zero
    n = np.asarray(truth.contact.normal)
    pn = float(np.asarray(truth.impulse) @ n)
    off = np.asarray(truth.impulse) + 0.1 * pn * n + 0.02 * pn * np.array([0.0, 1.0, 0.0])
    scored = metrics3d(scene, truth, truth.bodies, tuple(off), 0.0)
    assert scored["physics_impulse_normal"] == pytest.approx(0.1, rel=1e-12)
    assert scored["physics_impulse_friction"] == pytest.approx(0.02, rel=1e-12)


def test_a_3d_job_runs_through_run_job_and_scores_as_compare3d() -> None:
    scene = SPHERE.scene
    settings = Settings(dt=1e-4, iterations=100, max_steps=5000, params={"cone": "elliptic"}, preset="custom")
    result = run_job(Job(0, scene_dict(scene), "mujoco", settings.to_dict(), 3))
    assert result.status == "ok" and result.repeats == 3 and result.time_per_impact_s and result.build_s is not None
    from impactbench.engine3d import spatial_engine

    replay = spatial_engine("mujoco").replay3d(scene, settings)  # type: ignore[union-attr]
    truth = solve_scene(scene)
    assert result.metrics["physics_velocity"] == pytest.approx(velocity_error3d(scene, replay.bodies, truth.bodies))
    assert not any(key.startswith("model_") for key in result.metrics), "no one-step model in 3-D"


def test_a_planar_engine_is_not_planned_on_3d_families(store_3d: Path) -> None:
    the_plan = plan(SELECTION)
    assert the_plan.spatial is not None and the_plan.spatial.planar_only == {"pymunk": "planar engine"}
    jobs = the_plan.jobs(1)
    assert {j.engine for j in jobs} == {"mujoco"}
    with Store.open(store_3d, readonly=True) as store:
        (run,) = store.runs()
        rows = store.replays(run.id)
        assert run.options["planar_only"] == {"pymunk": "planar engine"}
    assert len(rows) == len(jobs) and {r.engine for r in rows} == {"mujoco"}
    assert {r.dimension for r in rows} == {3} and {r.tier for r in rows} <= {1, 2, 3}
    assert {r.preset for r in rows} == {"default", "default-elliptic", "sweep"}
    # A planar engine handed a 3-D job anyway says so.
    result = run_job(Job(0, scene_dict(SPHERE.scene), "pymunk", Settings().to_dict(), 1))
    assert (result.status, result.reason) == ("unsupported", "planar engine")


def test_the_probe_separates_mujocos_pyramidal_and_elliptic_cones(store_3d: Path) -> None:
    """The sliding sphere turned 0, 15, 30, 45 degrees: the exact answer only turns (spread at
    rounding); MuJoCo's default pyramidal cone gives mu along its axes and less between them, so
    its answers differ (measured 0.28); the elliptic cone's do not (measured 8e-16)."""
    with Store.open(store_3d, readonly=True) as store:
        probes = {(p.scene_name, p.preset): p for p in store.probes()}
    sphere = {preset: p for (name, preset), p in probes.items() if name == SPHERE.scene.name}
    assert set(sphere) == {"default", "default-elliptic"}
    assert all(p.status == "ok" and p.truth_spread is not None and p.truth_spread < 1e-13 for p in sphere.values())
    assert sphere["default-elliptic"].spread is not None and sphere["default-elliptic"].spread < 1e-12
    assert sphere["default"].spread is not None and sphere["default"].spread > 1e-2
    assert sphere["default"].angles == (0.0, 15.0, 30.0, 45.0) and sphere["default"].per_angle[0] == 0.0


def test_resume_reruns_only_the_missing_replays_and_probes(tmp_path: Path, store_3d: Path) -> None:
    path = tmp_path / STORE_NAME
    path.write_bytes(store_3d.read_bytes())
    with Store.open(path) as store:
        complete, probes = {r.key for r in store.replays(1)}, {p.key for p in store.probes(1)}
    db = sqlite3.connect(path)
    db.execute("DELETE FROM replays WHERE id IN (SELECT id FROM replays ORDER BY id DESC LIMIT 2)")
    db.execute("DELETE FROM probes WHERE id IN (SELECT id FROM probes ORDER BY id DESC LIMIT 1)")
    db.commit()
    db.close()
    again = InProcess()
    with Store.open(path) as store:
        assert execute(store, SELECTION, again, resume=True) == 1
        assert len(again.ran) == 3  # two replays, one probe
        assert {r.key for r in store.replays(1)} == complete and store.count(1) == len(complete)
        assert {p.key for p in store.probes(1)} == probes


def test_pareto_advise_gate_and_export_on_a_store_with_3d_rows(tmp_path: Path, store_3d: Path) -> None:
    with Store.open(store_3d, readonly=True) as store:
        rows = store.replays()
        assert fronts(rows) == {}, "planar fronts never pool 3-D rows"
        spatial = fronts(rows, dimension=3)
        assert spatial and {engine for engine, _ in spatial} == {"mujoco"}
        regime = next(iter(spatial))[1]
        best = min(p.error_p90 for p in spatial[("mujoco", regime)])
        advice = advise(rows, engine="mujoco", regime=regime, error=best * 1.0001, dimension=3)
        assert advice.point is not None and advice.point.error_p90 <= best * 1.0001
        with pytest.raises(ValueError, match="no replays of engine 'mujoco'"):
            advise(rows, engine="mujoco", regime=regime, error=1.0)
        document = json.loads(export(store, "json"))
        assert {r["dimension"] for r in document["replays"]} == {3} and len(document["probes"]) == 4
        assert "dimension,tier" in export(store, "csv").splitlines()[0]
    clean = gate(open_run(str(store_3d)), open_run(str(store_3d)))
    assert clean.exit_status == 0 and {r for _, r, _ in clean.checked} <= {"3d-sliding", "3d-sticking", "3d-reversal"}
    worse = tmp_path / STORE_NAME
    worse.write_bytes(store_3d.read_bytes())
    db = sqlite3.connect(worse)
    db.execute("UPDATE replays SET physics_velocity = physics_velocity * 2 + 0.01 WHERE id = 1")
    db.commit()
    db.close()
    result = gate(open_run(str(store_3d)), open_run(str(worse)))
    assert result.exit_status == 1
    assert {(f.metric, f.regime.startswith("3d-")) for f in result.regressions} == {("physics_velocity", True)}


def test_the_commands_read_a_store_with_3d_rows(store_3d: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from impactbench.cli import main

    assert main(["pareto", str(store_3d), "--dimension", "3", "--json"]) == 0
    document = json.loads(capsys.readouterr().out)
    assert document["dimension"] == 3 and document["fronts"]
    assert main(["pareto", str(store_3d), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["fronts"] == []
    assert (
        main(
            [
                "advise",
                str(store_3d),
                "--dimension",
                "3",
                "--engine",
                "mujoco",
                "--regime",
                "sliding",
                "--error",
                "1e-30",
            ]
        )
        == 1
    )
    assert "no settings of mujoco tried reach" in capsys.readouterr().err


# -- the runner's guards on 3-D jobs ------------------------------------------------------


class _Planar:
    """A planar adapter stand-in whose 3-D side is the class named in SPATIAL."""

    version = "0.0-test"

    def presets(self) -> MappingProxyType[str, Settings]:
        return MappingProxyType({"default": Settings(preset="default")})

    def sweep(self) -> tuple[Settings, ...]:
        return ()


class Sleeper3D:
    name, version = "sleeper3d", "0.0-test"

    def replay3d(self, scene: object, settings: object = None) -> object:
        time.sleep(120)
        raise AssertionError("not reached")


class Aborter3D:
    name, version = "aborter3d", "0.0-test"

    def replay3d(self, scene: object, settings: object = None) -> object:
        sys.stderr.write(LAST_WORDS + "\n")
        sys.stderr.flush()
        os.abort()


class SleeperPlanar(_Planar):
    name = "sleeper3d"
    SPATIAL = "tests.test_bench3d:Sleeper3D"


class AborterPlanar(_Planar):
    name = "aborter3d"
    SPATIAL = "tests.test_bench3d:Aborter3D"


def _jobs(engines: list[str]) -> list[Job]:
    scene = scene_dict(SPHERE.scene)
    return [Job(i, scene, e, Settings(dt=1e-3, preset="custom").to_dict(), 2) for i, e in enumerate(engines)]


def _run(pool: LocalPool | DaskPool, jobs: Sequence[Job]) -> dict[int, JobResult]:
    results: dict[int, JobResult] = {}
    pool.run(jobs, lambda r: results.__setitem__(r.index, r))
    return results


def test_a_3d_replay_past_the_timeout_or_dying_is_recorded(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv(
        "IMPACTBENCH_ENGINES", "sleeper3d=tests.test_bench3d:SleeperPlanar,aborter3d=tests.test_bench3d:AborterPlanar"
    )
    start = time.monotonic()
    results = _run(LocalPool(2, timeout=10.0), _jobs(["mujoco", "sleeper3d", "aborter3d", "mujoco"]))
    assert time.monotonic() - start < 60
    assert [results[i].status for i in range(4)] == ["ok", "timeout", "crashed", "ok"]
    assert "SIGABRT" in results[2].reason and LAST_WORDS in results[2].reason


def test_dask_local_cluster_gives_the_3d_rows_and_probes_of_a_local_run() -> None:
    distributed = pytest.importorskip("distributed")
    capsule = probe_samples(default_registry().families()["capsule-3d"])[0]
    jobs = _jobs(["mujoco", "pybullet"])
    probes = [job for job, _ in probe_jobs([capsule], {"mujoco": [Settings(preset="default")]})]
    jobs += [Job(len(jobs) + i, p.scene, p.engine, p.settings, p.repeats) for i, p in enumerate(probes)]
    local = _run(LocalPool(2, timeout=60.0), jobs)
    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=FREE_PORT
    ) as cluster:
        remote = _run(DaskPool(cluster.scheduler_address, chunk=2), jobs)

    def timeless(r: JobResult) -> tuple[object, ...]:
        return (r.index, r.engine_version, r.status, r.reason, dict(r.metrics), r.repeats, r.steps)

    assert all(r.status == "ok" for r in local.values()) and "spread" in local[2].metrics
    assert [timeless(remote[i]) for i in sorted(remote)] == [timeless(local[i]) for i in sorted(local)]
    assert not math.isnan(local[2].metrics["spread"] or math.nan)


def test_a_3d_scene_round_trips_through_the_store(store_3d: Path) -> None:
    with Store.open(store_3d, readonly=True) as store:
        row = store.replays()[0]
        scene = store.scene(row.scene_hash)
    assert isinstance(scene, s3.Scene3D) and scene.name == row.scene_name


def test_the_3d_metrics_are_the_registry_entries_with_a_3d_definition() -> None:
    from impactbench.metrics import METRICS

    truth = solve_scene(SPHERE.scene)
    columns = set(metrics3d(SPHERE.scene, truth, truth.bodies, truth.impulse, 0.0))
    declared = {m.columns()[0] for m in METRICS if m.spatial}
    assert columns == declared


def test_explicit_presets_run_only_when_named() -> None:
    """Drake's continuous plant is not a variant of ``accurate`` in the benchmark; named, it runs."""
    from impactbench.bench3d import spatial_settings
    from impactbench.engine3d import spatial_engine

    adapter = spatial_engine("drake")
    if adapter is None:
        pytest.skip("drake has no 3-D adapter here")
    assert "accurate-continuous" in adapter.presets()
    chosen = spatial_settings(["drake"], ["accurate"], "none", {}).settings["drake"]
    assert [s.preset for s in chosen] == [
        name for name in adapter.presets() if name.startswith("accurate") and name != "accurate-continuous"
    ]
    named = spatial_settings(["drake"], ["accurate-continuous"], "none", {}).settings["drake"]
    assert [s.preset for s in named] == ["accurate-continuous"]
