"""Measure the rotation probe's spreads and write them into ``docs/spatial-engines.md``.

Run ``make spreads`` (or ``python docs/spatial/spreads.py [--check]``) after a
change to an engine, a preset or the probe. Every ``*.json`` scene of this
folder is probed at :data:`~impactbench.probe.DEFAULT_ANGLES` in every
registered engine under every preset of its 3-D adapter; the table between
the markers of the document is replaced. ``--check`` exits 1 when the table
in the document differs from a fresh measurement.
"""

from __future__ import annotations

import sys
from pathlib import Path

from impactbench import scene3d as s3
from impactbench.engine3d import PLANAR, spatial_engine
from impactbench.engines import engine_names, engine_status
from impactbench.probe import DEFAULT_ANGLES, probe

HERE = Path(__file__).resolve().parent
DOCUMENT = HERE.parent / "spatial-engines.md"
BEGIN, END = "<!-- spreads: begin -->", "<!-- spreads: end -->"
ROUNDING = 1e-13
"""Spreads below this are shown as rounding (the exact solver's own spread is below it)."""


def _cell(value: float | None, error: str | None) -> str:
    if error is not None:
        return error if error == PLANAR else f"failed: {error.split(':')[0]}"
    assert value is not None
    return f"< {ROUNDING:g}" if value < ROUNDING else f"{value:.3g}"


def labels() -> list[str]:
    """Every registered engine under every preset of its 3-D adapter (planar engines once)."""
    out = []
    for name in engine_names():
        if engine_status()[name] is not None:
            out.append(name)
            continue
        adapter = spatial_engine(name)
        out += [name] if adapter is None else [f"{name}:{preset}" for preset in adapter.presets()]
    return out


def table() -> str:
    """The Markdown table: one row per engine and preset, one column per scene."""
    scenes = [s3.load_scene(path) for path in sorted(HERE.glob("*.json"))]
    engines = labels()
    results = [probe(scene, engines) for scene in scenes]
    lines = [
        "| engine:preset | " + " | ".join(f"`{scene.name}`" for scene in scenes) + " |",
        "|---" * (len(scenes) + 1) + "|",
        "| exact (spatial solver) | " + " | ".join(_cell(r.truth_spread, None) for r in results) + " |",
    ]
    for label in engines:
        cells = []
        for result in results:
            spread = result.engines[label]
            cells.append(_cell(spread.spread, spread.error))
        lines.append(f"| `{label}` | " + " | ".join(cells) + " |")
    angles = ", ".join(f"{a:g}" for a in DEFAULT_ANGLES)
    return "\n".join([f"Angles {angles} degrees; spread = largest velocity error over C0.", "", *lines])


def main(argv: list[str]) -> int:
    text = DOCUMENT.read_text(encoding="utf-8")
    head, rest = text.split(BEGIN, 1)
    _, tail = rest.split(END, 1)
    fresh = f"{head}{BEGIN}\n{table()}\n{END}{tail}"
    if "--check" in argv:
        if fresh != text:
            sys.stderr.write(f"{DOCUMENT.name}: the spreads differ from a fresh measurement; run make spreads\n")
            return 1
        return 0
    DOCUMENT.write_text(fresh, encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
