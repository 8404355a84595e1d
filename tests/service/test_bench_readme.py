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
