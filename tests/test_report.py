"""The dashboard: statistics, figures and the page written from a real store."""

from __future__ import annotations

import math
import re
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from impactbench import figures
from impactbench.cli import main
from impactbench.engines import Settings, get_engine
from impactbench.measured import CANDIDATES, Score, extract, study
from impactbench.report import TABLE_PAGE, summarise, write_report
from impactbench.store import ReplayRecord, Store

from .dashboard_data import replay_rows
from .storefill import fill, rod_drop, rod_family


def _record(
    engine: str, value: float | None, *, status: str = "ok", regime: str = "sliding", **kw: object
) -> ReplayRecord:
    fields: dict[str, object] = {
        "run_id": 1,
        "family": "rod-ground",
        "sample": 0,
        "params": {},
        "scene_hash": f"{hash((engine, value)) & 0xFFFF:016x}",
        "scene_name": f"s{value}",
        "regime": regime,
        "diagram": "a",
        "model_regime": regime,
        "engine": engine,
        "engine_version": "1",
        "preset": "default",
        "settings": "{}",
        "status": status,
        "metrics": {} if value is None else {"physics_velocity": value},
        "time_per_impact_s": 1e-3,
    }
    fields.update(kw)
    return ReplayRecord(**fields)  # type: ignore[arg-type]


def test_summary_statistics_follow_their_definitions() -> None:
    """Median and p90 are numpy's (linear interpolation) over |value| of the ok rows; the
    failure rate counts every row. Values 1..9 and -10: median 5.5, p90 = 9 + 0.1 * (10 - 9) = 9.1."""
    rows = [_record("x", float(v)) for v in range(1, 10)] + [_record("x", -10.0)]
    rows += [_record("x", None, status="crashed"), _record("x", None, status="timeout")]
    (s,) = summarise(rows)
    assert (s.engine, s.regime, s.preset, s.n, s.failed) == ("x", "sliding", "default", 12, 2)
    assert s.median == pytest.approx(5.5)
    assert s.p90 == pytest.approx(9.1)
    assert s.worst == 10.0 and s.worst_scene == "s-10.0"
    assert s.failure_rate == pytest.approx(2 / 12)


def test_summary_keeps_hard_scenes_apart_and_leaves_sweep_rungs_out() -> None:
    rows = [_record("x", 1.0), _record("x", 50.0, family="hard"), _record("x", 99.0, preset="sweep")]
    groups = {(s.regime, s.worst) for s in summarise(rows)}
    assert groups == {("sliding", 1.0), ("hard", 50.0)}


def test_pareto_front_keeps_only_undominated_settings() -> None:
    P = figures.ParetoPoint
    points = [
        P("e", "sweep", 1.0, 0.5),
        P("e", "sweep", 2.0, 0.6),
        P("e", "sweep", 3.0, 0.1),
        P("e", "default", 0.5, 0.9),
    ]
    front = figures.pareto_front(points)
    assert [(p.time_s, p.error) for p in front] == [(0.5, 0.9), (1.0, 0.5), (3.0, 0.1)]


def test_impulse_overlay_draws_the_engines_path_from_the_origin() -> None:
    """The engine's path is one line starting at (0, 0), then its points, in the engine's colour."""
    scene = rod_drop(math.radians(40), 0.3)
    replay = get_engine("pymunk").replay(scene, get_engine("pymunk").presets()["accurate"])
    from impactbench.scene import analytic

    fig = figures.impulse_overlay(analytic(scene).outcome, replay.impulse_path, engine="pymunk", title="t")
    lines = [ln for ln in fig.axes[0].get_lines() if ln.get_color() == figures.engine_colour("pymunk")]
    data = np.asarray(lines[0].get_xydata())
    assert len(replay.impulse_path) >= 1
    np.testing.assert_array_equal(data[0], [0.0, 0.0])
    np.testing.assert_array_equal(data[1:], replay.impulse_path)
    assert fig.legends and any("pymunk" in t.get_text() for t in fig.legends[0].get_texts())


@pytest.fixture(scope="module")
def store_path(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Two runs of real replays (pymunk and MuJoCo, default and accurate presets, a rod family over
    angle x mu plus sliding rods) and, in the second, a MuJoCo settings with a 3-step budget that
    fails with no-separation; the second run records another MuJoCo version."""
    path = tmp_path_factory.mktemp("report") / "results.sqlite"
    samples = rod_family(4, 3) + [replace(s, sample=s.sample + 100) for s in rod_family(2, 2, slide=1.0)]
    mujoco = get_engine("mujoco")
    starved = Settings(dt=1e-3, iterations=10, max_steps=3, preset="custom")
    with Store.open(path) as store:
        fill(store, samples, engines=("pymunk", "mujoco"), presets=("default", "accurate"))
        fill(
            store,
            samples,
            engines=("pymunk", "mujoco"),
            settings={"mujoco": [*mujoco.presets().values(), starved]},
            presets=("default", "accurate"),
            versions={"pymunk": get_engine("pymunk").version, "mujoco": "9.9.9"},
        )
    return path


@pytest.fixture(scope="module")
def page(store_path: Path, tmp_path_factory: pytest.TempPathFactory) -> str:
    """The dashboard of the newest run, written by ``impactbench report``."""
    out = tmp_path_factory.mktemp("dash")
    assert main(["report", str(store_path), "--out", str(out)]) == 0
    return (out / "index.html").read_text()


def test_report_json_names_the_page(store_path: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    import json

    assert main(["report", str(store_path), "--out", str(tmp_path), "--json"]) == 0
    printed = json.loads(capsys.readouterr().out)
    assert printed == {"page": str(tmp_path / "index.html")}
    assert (tmp_path / "index.html").read_text().startswith("<!DOCTYPE html")


def test_page_is_self_contained_with_every_section(store_path: Path, page: str) -> None:
    with Store.open(store_path) as store:
        run = store.runs()[-1]
        records = store.replays(run.id)
    # Header: date, commit, machine, versions, suite.
    for text in (run.started_utc, run.commit[:12], "9.9.9", "test, Linux", "presets default,accurate"):
        assert text in page
    for anchor in ("summary", "pareto", "where", "cases", "measured", "failures", "history", "scenes"):
        assert f"id='{anchor}'" in page
    # Nothing is fetched: every src/href is a data: URI or a link inside the page.
    assert re.findall(r"""(?:src|href)=["'](?!data:|#)""", page) == []
    assert "<script src" not in page and "@import" not in page
    # One table row per replay of the run (the first page of them also as HTML), the failed ones marked.
    rows = replay_rows(page)
    assert len(rows) == len(records) and {row[6] for row in rows} == {r.status for r in records}
    table = page[page.index("id='replays'") : page.index("id='replay-data'")]
    assert table.count("<tr>") == min(len(records), TABLE_PAGE) + 1
    assert "<b>no-separation</b>" in table
    # Every worst case linked from the table has its figure: one per engine x regime.
    linked = {row[10] for row in rows if row[10] is not None}
    assert all(f"id='{anchor}'" in page for anchor in linked)
    groups = {(r.engine, r.regime) for r in records if r.status == "ok" and r.preset != "sweep"}
    assert page.count("<article class='case'") == len(linked) == len(groups)


def test_history_marks_the_engine_version_change(store_path: Path, page: str, tmp_path: Path) -> None:
    history = page[page.index("id='history'") : page.index("id='scenes'")]
    assert history.count("<img") == 2 and "9.9.9" in history
    first = write_report(store_path, tmp_path, run_id=1, cases_per_group=0).read_text()
    assert "One run in the store" in first[first.index("id='history'") :]


def test_report_refuses_a_missing_store_an_empty_one_and_an_unknown_run(
    tmp_path: Path, store_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    with pytest.raises(FileNotFoundError):
        write_report(tmp_path / "none.sqlite", tmp_path)
    Store.open(tmp_path / "empty.sqlite").close()
    with pytest.raises(ValueError, match="no run"):
        write_report(tmp_path / "empty.sqlite", tmp_path)
    with pytest.raises(ValueError, match="no run 7"):
        write_report(store_path, tmp_path, run_id=7)
    assert main(["report", str(tmp_path / "missing"), "--out", str(tmp_path)]) == 2
    assert "no results store" in capsys.readouterr().err


def test_figures_render_without_data_for_a_regime() -> None:
    """A regime with no points is left out rather than drawn empty."""
    fig = figures.pareto({"sliding": [figures.ParetoPoint("e", "default", 1e-3, 0.1)], "sticking": []}, metric="m")
    assert [ax.get_title() for ax in fig.axes] == ["sliding"]


@pytest.fixture(scope="module")
def measured_score() -> Score:
    """A real measured-impacts score, kept small: the shipped drops' accepted first impacts, three
    of the study's candidates (5-fold cross-validated) and pymunk (both presets). The full
    ``measured_section()`` runs every candidate and engine the same way (about 15-30 s)."""
    extraction = extract()
    chosen = [c for c in CANDIDATES if c[0] in ("mirror", "newton-lcp", "poisson")]
    return study(extraction.impacts, engines=("pymunk",), candidates=chosen)


def _measured_rows(page: str) -> dict[str, list[str]]:
    """The measured table's rows: model key -> the data-v of each numeric cell."""
    section = page[page.index("id='measured'") : page.index("id='failures'")]
    rows = re.findall(r"<tr data-model='([^']+)'>(.*?)</tr>", section)
    return {key: re.findall(r"data-v='([^']*)'", cells) for key, cells in rows}


def test_page_without_the_measured_section_says_how_to_get_it(page: str) -> None:
    section = page[page.index("id='measured'") : page.index("id='failures'")]
    assert "--measured" in section and "<img" not in section


def test_measured_section_carries_the_scores_numbers_and_figures(
    store_path: Path, measured_score: Score, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """``report --measured`` (its score computation replaced by the small real one above) writes
    the figures and one table row per law and engine/preset whose impacts, mean, median, p90,
    omega part and failures are exactly ``score.to_dict()``'s."""
    monkeypatch.setattr("impactbench.cli_results._measured_score", lambda: measured_score)
    assert main(["report", str(store_path), "--out", str(tmp_path), "--run", "1", "--measured"]) == 0
    page = (tmp_path / "index.html").read_text()
    section = page[page.index("id='measured'") : page.index("id='failures'")]
    assert section.count('<img src="data:image/svg+xml;base64,') == 3
    assert "<figcaption>" in section and "bootstrap 95 %" in section
    expected = measured_score.to_dict()
    rows = _measured_rows(page)
    assert set(rows) == {f"laws:{n}" for n in expected["laws"]} | {f"engines:{n}" for n in expected["engines"]}
    for kind in ("laws", "engines"):
        for name, d in expected[kind].items():
            want = [d["impacts"], d["mean"], d["median"], d["p90"], d["components"]["omega"], d.get("failures", 0)]
            assert [float(v) for v in rows[f"{kind}:{name}"]] == want
            low, high = d["ci95"]
            assert f"{low:.3g} &ndash; {high:.3g}" in section
    assert f"{expected['impacts']} measured first impacts" in section


def test_measured_figures_name_every_series_in_their_legends(measured_score: Score) -> None:
    laws = [
        figures.MeasuredSeries(m.name, m.measured, m.predicted, m.errors.total) for m in measured_score.laws.values()
    ]
    scatter = figures.measured_scatter(laws, title="laws")
    names = {t.get_text() for t in scatter.legends[0].get_texts()}
    assert names == {*measured_score.laws, "predicted = measured"}
    engines = [
        figures.MeasuredSeries(m.name, m.measured, m.predicted, m.errors.total) for m in measured_score.engines.values()
    ]
    cdf = figures.measured_distributions({"laws": laws, "engines": engines})
    legends = [{t.get_text() for t in ax.get_legend().get_texts()} for ax in cdf.axes]
    assert legends == [set(measured_score.laws), set(measured_score.engines)]
    # Each step line ends at share 1 over its impacts' largest error.
    line = cdf.axes[1].get_lines()[0]
    assert line.get_ydata()[-1] == pytest.approx(1.0)
    assert line.get_xdata()[-1] == pytest.approx(np.max(engines[0].errors))


def test_bench_measured_writes_the_dashboard_with_the_section(
    measured_score: Score, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    """``bench --measured`` ends with the run's page carrying the measured table (the score is the
    small real one above in place of ``measured_section()``)."""
    monkeypatch.setattr("impactbench.measured.measured_section", lambda: measured_score)
    args = ["bench", "--engines", "pymunk", "--families", "rod-ground", "--n", "1", "--presets", "default"]
    assert main([*args, "--jobs", "1", "--out", str(tmp_path), "--measured"]) == 0
    assert "dashboard with measured impacts" in capsys.readouterr().out
    assert set(_measured_rows((tmp_path / "index.html").read_text())) == {
        *(f"laws:{n}" for n in measured_score.laws),
        *(f"engines:{n}" for n in measured_score.engines),
    }
