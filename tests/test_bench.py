"""``impactbench bench --quick``: files written and summaries printed."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from impactbench.cli import main
from impactbench.engines import engine_names


def test_quick_bench_writes_results_and_diagrams(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["bench", "--quick", "--out", str(tmp_path)]) == 0
    text = capsys.readouterr().out
    solver = json.loads((tmp_path / "solver.json").read_text())
    # Each Fig. 4 example is solved under every law, and its Poisson type is its own.
    assert {(r["fig4"], r["diagram"]) for r in solver if r["law"] == "poisson"} == {(k, k) for k in "abcd"}
    for kind in "abcd":
        assert (tmp_path / f"fig4{kind}.svg").read_text().lstrip().startswith("<?xml")
    engines = json.loads((tmp_path / "engines.json").read_text())
    assert {r["engine"] for r in engines} == set(engine_names())
    assert {r["preset"] for r in engines} == {"default", "accurate"}
    assert {r["regime"] for r in engines} == {"sliding", "sticking", "reversal"}
    assert {r["group"] for r in engines} == {"sliding", "sticking", "reversal", "hard"}
    assert "vs Routh-Poisson (physics)" in text and "pybullet" in text
    page = (tmp_path / "index.html").read_text()
    for name in ("errors-by-regime.svg", "cost-vs-error.svg", "fig4a.svg"):
        assert name in page and (tmp_path / name).exists()
    assert page.count("<tr>") >= len(solver) + 1
