"""Measure the rotation probe's spreads and the 3-D replays' errors into ``docs/spatial-engines.md``.

Run ``make spreads`` (or ``python docs/spatial/spreads.py [--check]``) after a
change to an engine, a preset or the probe. Every ``*.json`` scene of this
folder is probed at :data:`~impactbench.probe.DEFAULT_ANGLES` and compared
with the spatial solver in every registered engine under every preset of its
3-D adapter; the tables between the markers of the document are replaced.
``--check`` exits 1 when the document differs from a fresh measurement.
"""

from __future__ import annotations

import sys
from pathlib import Path

from impactbench import scene3d as s3
from impactbench.compare3d import compare3d
from impactbench.engine3d import PLANAR, spatial_engine
from impactbench.engines import engine_names, engine_status
from impactbench.probe import DEFAULT_ANGLES, probe

HERE = Path(__file__).resolve().parent
DOCUMENT = HERE.parent / "spatial-engines.md"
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


def _scenes() -> list[s3.Scene3D]:
    return [s3.load_scene(path) for path in sorted(HERE.glob("*.json"))]


def spreads_table(scenes: list[s3.Scene3D], engines: list[str]) -> str:
    """The probe's spreads: one row per engine and preset, one column per scene."""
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


def errors_table(scenes: list[s3.Scene3D], engines: list[str]) -> str:
    """Each replay's velocity error over C0 against the spatial solver (Poisson)."""
    results = [compare3d(scene, engines).to_dict() for scene in scenes]
    lines = [
        "| engine:preset | "
        + " | ".join(f"`{scene.name}` ({r['truth']['regime']})" for scene, r in zip(scenes, results))
        + " |",
        "|---" * (len(scenes) + 1) + "|",
    ]
    for label in engines:
        cells = []
        for result in results:
            entry = result["engines"][label]
            cells.append(_cell(entry["errors"]["velocity"] if "errors" in entry else None, entry.get("error")))
        lines.append(f"| `{label}` | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def _replace(text: str, marker: str, block: str) -> str:
    begin, end = f"<!-- {marker}: begin -->", f"<!-- {marker}: end -->"
    head, rest = text.split(begin, 1)
    _, tail = rest.split(end, 1)
    return f"{head}{begin}\n{block}\n{end}{tail}"


def main(argv: list[str]) -> int:
    text = DOCUMENT.read_text(encoding="utf-8")
    scenes, engines = _scenes(), labels()
    fresh = text
    for marker, table in (("spreads", spreads_table), ("errors", errors_table)):
        fresh = _replace(fresh, marker, table(scenes, engines))
    if "--check" in argv:
        if fresh != text:
            sys.stderr.write(f"{DOCUMENT.name}: the spreads differ from a fresh measurement; run make spreads\n")
            return 1
        return 0
    DOCUMENT.write_text(fresh, encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
