"""``impactbench bench``: the benchmark suite, its results file and its figures.

Part one solves the seed's four impulse-diagram types (Fig. 4 a-d) under each
restitution law and draws their diagrams. Part two replays the registered
scenarios in every engine under both presets and summarises the errors per
engine, preset and regime, against Routh-Poisson (physics) and against the
one-step newton-lcp impulse (the engines' own model).
"""

from __future__ import annotations

import json
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from .examples import FIG4, fig4
from .routh import LAWS, REGIMES

__all__ = ["engine_rows", "run", "solver_table"]


def solver_table() -> list[dict[str, Any]]:
    """One row per Fig. 4 type and law: regime, impulses, e's, energy lost."""
    rows = []
    for kind in FIG4:
        impact = fig4(kind)
        for law in LAWS:
            start = time.perf_counter()
            out = replace(impact, law=law).solve()  # type: ignore[arg-type]
            rows.append(
                {
                    "fig4": kind,
                    "law": law,
                    "regime": out.regime,
                    "diagram": out.diagram,
                    "I_N": out.I_N,
                    "I_F": out.I_F,
                    "e_kinematic": out.e_kinematic,
                    "e_energetic": out.e_energetic,
                    "energy_loss": out.energy_loss,
                    "energy_gain_warning": out.energy_gain_warning,
                    "solve_us": (time.perf_counter() - start) * 1e6,
                }
            )
    return rows


def _format(rows: list[dict[str, Any]]) -> str:
    head = f"{'fig4':<5}{'law':<12}{'regime':<10}{'I_N':>10}{'I_F':>10}{'e_kin':>8}{'e_en':>8}{'loss J':>10}"
    lines = [head, "-" * len(head)]
    for r in rows:
        flag = "  energy gain!" if r["energy_gain_warning"] else ""
        lines.append(
            f"{r['fig4']:<5}{r['law']:<12}{r['regime']:<10}{r['I_N']:>10.4f}{r['I_F']:>10.4f}"
            f"{r['e_kinematic']:>8.3f}{r['e_energetic']:>8.3f}{r['energy_loss']:>10.4f}{flag}"
        )
    return "\n".join(lines) + "\n"


def engine_rows(*, quick: bool, progress: bool = True) -> list[dict[str, Any]]:
    """One row per scenario, engine and preset: errors, regime, steps and time.

    ``quick`` takes one scenario per family and regime instead of all.
    """
    from .compare import compare
    from .registry import default_registry

    registry = default_registry()
    scenes = list(registry.scenarios())
    if quick:
        seen: set[tuple[str, str]] = set()
        picked = []
        for scene in scenes:
            key = (registry.family(scene.name), next((t for t in scene.tags if t in REGIMES), ""))
            if key not in seen:
                seen.add(key)
                picked.append(scene)
        scenes = picked
    rows: list[dict[str, Any]] = []
    for i, scene in enumerate(scenes, 1):
        if progress:
            print(f"  [{i}/{len(scenes)}] {scene.name}", flush=True)
        for preset in ("default", "accurate"):
            result = compare(scene, preset=preset)
            for engine, entry in result["engines"].items():
                regime = result["truth"]["regime"]
                row = {
                    "scene": scene.name,
                    "regime": regime,
                    "group": "hard" if "hard" in scene.tags else regime,
                    "engine": engine,
                    "preset": preset,
                }
                if "error" in entry:
                    rows.append({**row, "error": entry["error"]})
                    continue
                rows.append(
                    {
                        **row,
                        "engine_regime": entry["regime"],
                        "physics": entry["errors"]["physics"]["velocity"],
                        "model": entry["errors"]["model"]["velocity"],
                        "steps": entry["steps"],
                        "wall_s": entry["wall_s"],
                        "version": entry["version"],
                    }
                )
    return rows


def _summary(rows: list[dict[str, Any]]) -> str:
    """Median and worst velocity error per engine, preset and regime (``hard`` scenes apart)."""
    groups: dict[tuple[str, str, str], list[dict[str, Any]]] = {}
    for row in rows:
        groups.setdefault((row["engine"], row["preset"], row["group"]), []).append(row)
    head = (
        f"{'engine':<10}{'preset':<10}{'regime':<10}{'n':>3}{'fail':>5}"
        f"{'physics med':>13}{'max':>10}{'model med':>11}{'max':>10}{'ms/impact':>11}"
    )
    lines = [head, "-" * len(head)]
    for (engine, preset, regime), group in sorted(groups.items()):
        ok = [r for r in group if "error" not in r]
        if not ok:
            lines.append(f"{engine:<10}{preset:<10}{regime:<10}{len(group):>3}{len(group):>5}")
            continue
        phys = np.array([r["physics"] for r in ok])
        model = np.array([r["model"] for r in ok])
        wall = np.median([r["wall_s"] for r in ok]) * 1e3
        lines.append(
            f"{engine:<10}{preset:<10}{regime:<10}{len(group):>3}{len(group) - len(ok):>5}"
            f"{np.median(phys):>13.2e}{phys.max():>10.2e}{np.median(model):>11.2e}{model.max():>10.2e}{wall:>11.3f}"
        )
    return "\n".join(lines) + "\n"


def run(*, out: Path, quick: bool = False) -> int:
    """Run the suite, write ``out/solver.json``, ``out/engines.json`` and the
    diagrams; print the summaries."""
    from .diagram import save

    out.mkdir(parents=True, exist_ok=True)
    rows = solver_table()
    (out / "solver.json").write_text(json.dumps(rows, indent=2))
    for kind in FIG4:
        save(fig4(kind).solve(), out / f"fig4{kind}.svg", title=f"Fig. 4{kind}")
    print("Routh impulse-diagram solver: the seed's Fig. 4 types under each law")
    print(_format(rows))
    print(f"wrote {out / 'solver.json'} and {len(FIG4)} diagrams (fig4a.svg .. fig4d.svg) to {out}/\n")

    print("Engine replays of the registered scenarios" + (" (quick: one per family and regime)" if quick else ""))
    replays = engine_rows(quick=quick)
    (out / "engines.json").write_text(json.dumps(replays, indent=2))
    print("velocity error over C0: vs Routh-Poisson (physics) and vs newton-lcp (engine model)")
    print(_summary(replays))
    from .report import write_dashboard

    page = write_dashboard(out, solver_rows=rows, engine_rows=replays, title="impactbench: engines against Routh")
    print(f"wrote {out / 'engines.json'} and the dashboard {page}")
    return 0
