"""``impactbench bench``: the benchmark suite, its results file and its figures.

Part one solves the seed's four impulse-diagram types (Fig. 4 a-d) under each
restitution law and draws their diagrams.
"""

from __future__ import annotations

import json
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

from .examples import FIG4, fig4
from .routh import LAWS

__all__ = ["run", "solver_table"]


def solver_table() -> list[dict[str, Any]]:
    """One row per Fig. 4 type and law: regime, impulses, e's, energy lost."""
    rows = []
    for kind in FIG4:
        impact = fig4(kind)
        for law in LAWS:
            start = time.perf_counter()
            out = replace(impact, law=law).solve()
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


def run(*, out: Path, quick: bool = False) -> int:
    """Run the suite, write ``out/solver.json`` and the diagrams; print a summary."""
    from .diagram import save

    out.mkdir(parents=True, exist_ok=True)
    rows = solver_table()
    (out / "solver.json").write_text(json.dumps(rows, indent=2))
    for kind in FIG4:
        save(fig4(kind).solve(), out / f"fig4{kind}.svg", title=f"Fig. 4{kind}")
    print("Routh impulse-diagram solver: the seed's Fig. 4 types under each law")
    print(_format(rows))
    print(f"wrote {out / 'solver.json'} and {len(FIG4)} diagrams (fig4a.svg .. fig4d.svg) to {out}/")
    return 0
