"""Pareto fronts and advice on a store built by hand, with known times and errors."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from impactbench.cli import main
from impactbench.pareto import advise, front, points
from impactbench.registry import scenario
from impactbench.store import ReplayRecord, RunRecord, Store, canonical_json, scene_hash, utc_now

SCENE = scenario("rod-drop-60deg")


def _settings(dt: float, preset: str = "sweep") -> str:
    return canonical_json({"dt": dt, "iterations": 10, "max_steps": 100, "params": {"k": 1}, "preset": preset})


# name -> (settings, time per impact s, errors of its ten sticking replays; None = failed)
TRIED = {
    "coarse": (_settings(1e-2), 1e-3, [0.01 * i for i in range(1, 11)]),  # p90 (9th of 10) = 0.09
    "fine": (_settings(1e-4), 4e-3, [0.001 * i for i in range(1, 11)]),  # p90 = 0.009
    "wasteful": (_settings(1e-3), 6e-3, [0.005 * i for i in range(1, 11)]),  # p90 = 0.045: dominated by fine
    "flaky": (_settings(1e-5, "default"), 5e-4, [1e-6] * 8 + [None, None]),  # 2 of 10 failed: p90 infinite
    "one-off": (_settings(2e-5), 8e-3, [1e-4] * 9 + [None]),  # 1 of 10 failed: p90 = 1e-4
}


def _record(run_id: int, settings: str, time_s: float, error: float | None, i: int) -> ReplayRecord:
    return ReplayRecord(
        run_id=run_id,
        family="rod-ground",
        sample=i,
        params={},
        scene_hash=scene_hash(SCENE),
        scene_name=SCENE.name,
        regime="sticking",
        diagram="b",
        model_regime="sticking",
        engine="toy",
        engine_version="1",
        preset=json.loads(settings)["preset"],
        settings=settings,
        status="ok" if error is not None else "diverged",
        metrics={"physics_velocity": error, "model_velocity": None if error is None else error / 10},
        time_per_impact_s=time_s if error is not None else None,
        repeats=3,
        recorded_utc=utc_now(),
    )


@pytest.fixture
def store_path(tmp_path: Path) -> Path:
    with Store.open(tmp_path) as store:
        run_id = store.begin_run(
            RunRecord(utc_now(), "c0ffee", False, {"node": "x"}, "0", {"toy": "1"}, "test", calibration_s=0.01)
        )
        store.add_scenes([SCENE])
        store.add_replays(
            [
                _record(run_id, settings, time_s, error, i)
                for settings, time_s, errors in TRIED.values()
                for i, error in enumerate(errors)
            ]
        )
        return store.path


def _records(path: Path) -> list[ReplayRecord]:
    with Store.open(path) as store:
        return list(store.replays())


def test_points_pool_each_settings_with_failures_as_infinite_error(store_path: Path) -> None:
    by_settings = {p.settings: p for p in points(_records(store_path))}
    for name, (settings, time_s, _) in TRIED.items():
        assert by_settings[settings].time_per_impact_s == pytest.approx(time_s), name
    assert by_settings[TRIED["coarse"][0]].error_p90 == pytest.approx(0.09)
    assert by_settings[TRIED["fine"][0]].error_p90 == pytest.approx(0.009)
    assert math.isinf(by_settings[TRIED["flaky"][0]].error_p90)
    assert by_settings[TRIED["one-off"][0]].error_p90 == pytest.approx(1e-4)
    assert by_settings[TRIED["flaky"][0]].failed == 2


def test_the_front_drops_dominated_and_failing_settings(store_path: Path) -> None:
    on_front = [p.settings for p in front(points(_records(store_path)))]
    assert on_front == [TRIED["coarse"][0], TRIED["fine"][0], TRIED["one-off"][0]]


def test_advise_picks_the_cheapest_settings_that_qualify(store_path: Path) -> None:
    records = _records(store_path)
    assert advise(records, engine="toy", regime="sticking", error=0.1).point.settings == TRIED["coarse"][0]  # type: ignore[union-attr]
    assert advise(records, engine="toy", regime="sticking", error=0.01).point.settings == TRIED["fine"][0]  # type: ignore[union-attr]
    # Against the model the errors are ten times smaller: coarse already reaches 0.01.
    model = advise(records, engine="toy", regime="sticking", error=0.01, metric="model")
    assert model.point is not None and model.point.settings == TRIED["coarse"][0]


def test_advise_cli_prints_settings_json_that_compare_takes(
    store_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    argv = ["advise", str(store_path), "--engine", "toy", "--regime", "sticking", "--error", "0.01", "--json"]
    assert main(argv) == 0
    answer = json.loads(capsys.readouterr().out)
    assert answer == {
        "engine": "toy",
        "regime": "sticking",
        "metric": "physics",
        "error_p90": pytest.approx(0.009),
        "time_per_impact_s": pytest.approx(4e-3),
        "settings": {"dt": 1e-4, "iterations": 10, "max_steps": 100, "params": {"k": 1}},
    }


def test_advise_says_so_when_none_qualifies(store_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    argv = ["advise", str(store_path), "--engine", "toy", "--regime", "sticking", "--error", "1e-5"]
    assert main(argv) == 1
    err = capsys.readouterr().err
    assert "no settings of toy tried reach p90 error 1e-05" in err and "best reachable: 0.0001" in err
    assert main([*argv, "--json"]) == 1
    answer = json.loads(capsys.readouterr().out)
    assert answer["qualifies"] is False and answer["error_p90"] == pytest.approx(1e-4)


def test_advise_bad_usage(store_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["advise", str(store_path), "--engine", "havok", "--regime", "sticking", "--error", "0.1"]) == 2
    assert "engines: toy" in capsys.readouterr().err
    assert main(["advise", str(store_path), "--engine", "toy", "--regime", "stuck", "--error", "0.1"]) == 2
    assert "regime must be one of sliding, sticking, reversal" in capsys.readouterr().err


def test_pareto_cli_json(store_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["pareto", str(store_path), "--json"]) == 0
    document = json.loads(capsys.readouterr().out)
    (only,) = document["fronts"]
    assert (only["engine"], only["regime"]) == ("toy", "sticking")
    assert [p["error_p90"] for p in only["points"]] == pytest.approx([0.09, 0.009, 1e-4])
    assert main(["pareto", str(store_path)]) == 0
    assert "toy / sticking" in capsys.readouterr().out
