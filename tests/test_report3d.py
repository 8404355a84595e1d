"""The dashboard's section on three dimensions: the 3-D families beside the planar ones, and the
rotation probe, from a store holding both (real pymunk, MuJoCo replays)."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from impactbench.report import write_report
from impactbench.store import Store

from .dashboard_data import replay_rows
from .storefill import add_3d, fill, rod_family


@pytest.fixture(scope="module")
def mixed(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("mixed")
    with Store.open(out / "results.sqlite") as store:
        fill(store, rod_family(3, 2), engines=("pymunk", "mujoco"), presets=("default",))
        add_3d(store)
    return out / "results.sqlite"


def test_the_section_shows_coverage_summary_pareto_and_the_probe(mixed: Path, tmp_path: Path) -> None:
    page = write_report(mixed, tmp_path).read_text()
    with Store.open(mixed, readonly=True) as store:
        (run,) = store.runs()
        rows, probes = store.replays(run.id), store.probes(run.id)
    assert {r.dimension for r in rows} == {2, 3} and probes
    spatial = page[page.index("id='spatial'") : page.index("id='measured'")]
    for anchor in ("spatial-summary", "spatial-pareto", "probe"):
        assert f"id='{anchor}'" in spatial
    assert spatial.count("<img") >= 3  # Pareto, probe spreads, probe per angle
    assert "capsule-3d" in spatial and "sphere-3d" in spatial
    assert "<i>hard</i> family" not in spatial, "the planar hard-family note stays with the planar summary"
    probe_table = spatial[spatial.index('class="probe"') :]
    assert probe_table.count("<tr>") == len(probes) + 1
    # The planar summary holds planar rows only; every row (3-D too) is in the per-scene table.
    summary = page[page.index("id='summary'") : page.index("id='pareto'")]
    assert "default-elliptic" not in summary and "3-D" not in summary
    assert len(replay_rows(page)) == len(rows)
    assert {row[1] for row in replay_rows(page)} == {r.family for r in rows}


def test_a_planar_run_says_it_has_no_3d_family(tmp_path: Path) -> None:
    with Store.open(tmp_path / "results.sqlite") as store:
        fill(store, rod_family(2, 1), engines=("pymunk",), presets=("default",), repeats=1)
    page = write_report(tmp_path / "results.sqlite", tmp_path).read_text()
    assert re.search(r"id='spatial'><h2>Three dimensions</h2><p>This run has no 3-D family", page)
