"""``impactbench bench``: the store it writes, appending runs, resume, Ctrl-C, selection errors."""

from __future__ import annotations

import re
import sqlite3
from collections.abc import Callable, Sequence
from pathlib import Path

import pytest

import impactbench.metrics as metrics_module
from impactbench.bench import Selection, execute, format_metrics, metrics_legend, plan
from impactbench.cli import main
from impactbench.metrics import METRICS, Metric
from impactbench.runner import Job, JobResult, run_job
from impactbench.store import STORE_NAME, ReplayRecord, Store

SMALL = ["--engines", "pymunk", "--families", "disk-disk", "--n", "2", "--jobs", "2"]


class InProcess:
    """Runs jobs here, one by one; stops with KeyboardInterrupt after ``stop_after`` results."""

    def __init__(self, stop_after: int | None = None) -> None:
        self.stop_after = stop_after
        self.ran: list[int] = []

    def run(self, jobs: Sequence[Job], on_result: Callable[[JobResult], None]) -> None:
        for job in jobs:
            if self.stop_after is not None and len(self.ran) == self.stop_after:
                raise KeyboardInterrupt
            on_result(run_job(job))
            self.ran.append(job.index)


def test_bench_writes_the_store_and_a_second_run_appends(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    args = ["bench", *SMALL, "--sweep", "--out", str(tmp_path)]
    assert main(args) == 0
    text = capsys.readouterr().out
    assert "samples per regime and Fig. 4 type" in text and "pymunk" in text
    (cpu,) = re.findall(r"local workers' CPU time ([0-9.]+) s", text)
    assert float(cpu) > 0, "the workers have ended when their CPU time is printed"
    assert metrics_legend() in text and "impulse" in text and "penetration" in text
    assert (tmp_path / "index.html").exists()
    with Store.open(tmp_path, create=False) as store:
        (run,) = store.runs()
        rows = store.replays(run.id)
        the_plan = plan(Selection(engines=("pymunk",), families=("disk-disk",), n=2, sweep="full"))
        ladder = the_plan.settings["pymunk"]
        # Every scene (2 samples + the named fixtures per family) x every setting, once.
        assert len(rows) == len(the_plan.samples) * len(ladder)
        assert {r.preset for r in rows} == {"default", "accurate", "sweep"}
        assert run.status == "completed" and run.calibration_s is not None and run.calibration_s > 0
        assert run.engine_versions["pymunk"] == rows[0].engine_version
        assert run.commit and run.machine["cpu"]["count"]
        assert all(r.status in ("ok", "tunnelled", "no-separation") for r in rows)
    assert main(["bench", *SMALL, "--presets", "default", "--out", str(tmp_path)]) == 0
    with Store.open(tmp_path) as store:
        assert [r.id for r in store.runs()] == [1, 2]
        assert store.count(1) == len(rows), "the first run is untouched"
        assert store.count(2) == len(the_plan.samples)


def test_resume_runs_only_the_missing_replays(tmp_path: Path) -> None:
    selection = Selection(engines=("pymunk",), families=("box-ground",), n=3)
    with Store.open(tmp_path / STORE_NAME) as store:
        run_id = execute(store, selection, InProcess())
        complete = {r.key for r in store.replays(run_id)}
    db = sqlite3.connect(tmp_path / STORE_NAME)
    db.execute("DELETE FROM replays WHERE id IN (SELECT id FROM replays ORDER BY id DESC LIMIT 3)")
    db.execute("UPDATE runs SET status = 'interrupted'")
    db.commit()
    db.close()
    again = InProcess()
    with Store.open(tmp_path / STORE_NAME) as store:
        assert execute(store, selection, again, resume=True) == run_id
        assert len(again.ran) == 3
        assert [r.key for r in store.replays(run_id)].__len__() == len(complete)
        assert {r.key for r in store.replays(run_id)} == complete
        assert store.run(run_id).status == "completed"


def test_ctrl_c_leaves_a_consistent_store(tmp_path: Path) -> None:
    selection = Selection(engines=("pymunk",), families=("disk-ground",), n=4)
    executor = InProcess(stop_after=5)
    with Store.open(tmp_path / STORE_NAME) as store, pytest.raises(KeyboardInterrupt):
        execute(store, selection, executor)
    with Store.open(tmp_path / STORE_NAME) as store:
        (run,) = store.runs()
        assert run.status == "interrupted"
        rows = store.replays(run.id)
        assert len(rows) == 5 and all(store.scene(r.scene_hash) for r in rows)
        finish = InProcess()
        execute(store, selection, finish, resume=True)
        assert store.count(run.id) == len(plan(selection).samples) * 2


@pytest.mark.parametrize(
    ("flags", "message"),
    [
        (["--engines", "pymunk,havok"], "unknown engine 'havok'; known: "),
        (["--families", "rod-ground,cannon"], "unknown family 'cannon'; known: box-3d, box-ground"),
        (["--tags", "stiky"], "unknown tag 'stiky'; known: "),
        (["--presets", "fastest"], "unknown preset 'fastest'; known: accurate"),
        (["--settings", '{"pymunk": {"dt": -1}}'], "dt must be positive"),
        (["--n", "-1"], "--n must be >= 0"),
    ],
)
def test_bad_usage_exits_2_naming_the_known_choices(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], flags: list[str], message: str
) -> None:
    assert main(["bench", "--engines", "pymunk", "--n", "1", *flags, "--out", str(tmp_path)]) == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / STORE_NAME).exists() or Store.open(tmp_path).count() == 0


def test_tags_select_by_regime(tmp_path: Path) -> None:
    chosen = plan(Selection(engines=("pymunk",), families=("rod-ground",), tags=("reversal",), n=10))
    assert chosen.samples and {s.regime for s in chosen.samples} == {"reversal"}


def _row(engine: str, regime: str, status: str = "ok", **metrics: float | None) -> ReplayRecord:
    return ReplayRecord(
        run_id=1,
        family="disk-ground",
        sample=0,
        params={},
        scene_hash="h",
        scene_name="s",
        regime=regime,
        diagram="a",
        model_regime=regime,
        engine=engine,
        engine_version="1",
        preset="default",
        settings="{}",
        status=status,
        metrics=metrics,
    )


def test_the_metric_summary_shows_every_registry_metric() -> None:
    """p90 of magnitudes (numpy's linear percentile), the share for regime match; failures left out."""
    rows = [
        _row(
            "pymunk",
            "sliding",
            physics_velocity=0.01 * (i + 1),  # 0.01 .. 0.10: p90 = 0.091
            physics_normal=(-1) ** i * 0.1 * (i + 1),  # magnitudes 0.1 .. 1.0: p90 = 0.91
            physics_regime_match=float(i < 7),  # 7 of 10 match
            penetration=1e-3,
            contact_duration=None,  # not measured: shown as '-'
        )
        for i in range(10)
    ]
    rows.append(_row("pymunk", "sliding", status="nan", physics_velocity=99.0))
    lines = format_metrics(rows).splitlines()
    assert all(part in lines[0] + lines[1] for m in METRICS for part in m.name.split("_"))
    cells = lines[3].split()
    assert cells[:4] == ["pymunk", "default", "sliding", "10"]
    by_name = dict(zip((m.name for m in METRICS), cells[4:]))
    assert by_name["velocity"] == "0.091" and by_name["normal"] == "0.91"
    assert by_name["regime_match"] == "0.7" and by_name["penetration"] == "0.001"
    assert by_name["contact_duration"] == "-" and by_name["energy"] == "-"
    assert all(m.name in metrics_legend() for m in METRICS)


def test_a_new_registry_metric_joins_the_summary(monkeypatch: pytest.MonkeyPatch) -> None:
    extra = Metric("spin", "rad/s", "spin after impact", "lower", False, measured=lambda r: 0.0)
    monkeypatch.setattr(metrics_module, "METRICS", (*METRICS, extra))
    text = format_metrics([_row("pymunk", "sticking", spin=2.0)])
    assert text.splitlines()[0].split()[-1] == "spin" and text.splitlines()[3].split()[-1] == "2"
    assert "spin [rad/s]" in metrics_legend()
