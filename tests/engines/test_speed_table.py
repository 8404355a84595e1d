"""The README's engine speed tables are generated for every registered engine."""

from __future__ import annotations

import re
from pathlib import Path

from impactbench.engines import engine_names

README = Path(__file__).resolve().parents[2] / "README.md"


def test_the_readme_has_a_generated_speed_table_per_registered_engine() -> None:
    """Regenerate with ``benchmarks/bench_engines.py --readme`` when an engine is added."""
    text = README.read_text()
    block = re.search(r"<!-- engine-speed:begin -->(.*?)<!-- engine-speed:end -->", text, flags=re.S)
    assert block is not None, "README.md lacks the engine-speed markers"
    assert "generated; do not edit by hand" in block.group(1)
    for name in engine_names():
        assert f"**{name}**" in block.group(1) or f"- {name}:" in block.group(1), name
