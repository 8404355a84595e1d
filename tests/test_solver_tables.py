"""The solver speed tables of README.md and benchmarks/README.md are the results file, rendered.

``benchmarks/bench_solver.py --out benchmarks/solver_results.json`` records a
run; ``benchmarks/solver_tables.py --write`` renders the tables. Here the
committed documents must equal what the committed results file renders to.
"""

from __future__ import annotations

import importlib.util
import json
import sys
from pathlib import Path
from types import ModuleType

ROOT = Path(__file__).resolve().parent.parent


def _tables() -> ModuleType:
    spec = importlib.util.spec_from_file_location("solver_tables", ROOT / "benchmarks" / "solver_tables.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules.setdefault("solver_tables", module)
    spec.loader.exec_module(module)
    return module


def test_readme_tables_are_rendered_from_the_results_file() -> None:
    tables = _tables()
    runs = tables.load()
    assert runs, "benchmarks/solver_results.json holds no run"
    for path, document in tables.rendered(runs).items():
        assert path.read_text() == document, f"{path} is out of date: run benchmarks/solver_tables.py --write"


def test_results_file_is_strict_json_with_every_summary_line() -> None:
    tables = _tables()
    data = json.loads((ROOT / "benchmarks" / "solver_results.json").read_text(), parse_constant=_refuse)
    keys = {key for key, _, _ in tables.SUMMARY}
    for run in data["runs"]:
        assert keys <= {r["key"] for r in run["results"]}
        assert {"date", "commit", "machine", "versions", "command"} <= set(run)


def test_a_changed_value_changes_the_table(tmp_path: Path) -> None:
    """The check is not vacuous: another number gives another README table."""
    tables = _tables()
    runs = tables.load()
    before = tables.summary_table(runs)
    runs[-1]["results"] = [{**r, "value": r["value"] * 2} if r["key"] == "solve" else r for r in runs[-1]["results"]]
    assert tables.summary_table(runs) != before


def _refuse(token: str) -> float:
    raise ValueError(f"non-strict JSON token {token}")
