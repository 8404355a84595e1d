"""The README's service table is the one the load benchmark rendered from its stored figures."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path
from types import ModuleType

ROOT = Path(__file__).resolve().parents[2]


def _bench() -> ModuleType:
    spec = importlib.util.spec_from_file_location("bench_service", ROOT / "benchmarks" / "bench_service.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_readme_table_is_rendered_from_the_stored_results() -> None:
    bench = _bench()
    results = json.loads(bench.RESULTS.read_text())
    readme = bench.README.read_text()
    block = readme.split(bench.START, 1)[1].split(bench.END, 1)[0]
    assert block.strip() == bench.render_table(results).strip()


def test_the_table_shows_both_compares_with_their_in_process_and_dispatch_figures() -> None:
    bench = _bench()
    results = json.loads(bench.RESULTS.read_text())
    figures = {"n": 8, "in_a_row_s": 0.4, "at_once_s": 0.21, "ratio": 0.525, "in_process_compare_s": 0.048,
               "server_cpu_per_compare_s": 0.0011}  # fmt: skip
    table = bench.render_table({**results, "compare": figures, "compare_representative": {**figures, "ratio": 0.51}})
    light, representative = table.splitlines()[6:8]
    assert "light compare" in light and "ratio 0.53" in light
    assert "representative compare" in representative and "ratio 0.51" in representative
    assert "in-process compare 48.0 ms" in representative and "server CPU 1.10 ms per compare" in representative
