"""The HTML dashboard of a benchmark run: tables, the Fig. 4 diagrams and plots.

Plots are drawn with matplotlib's object API (no global pyplot state) and
saved as SVG beside ``index.html``, so the folder is self-contained.
"""

from __future__ import annotations

import html
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

__all__ = ["write_dashboard"]

_REGIMES = ("sliding", "sticking", "reversal", "hard")
_ENGINE_COLOURS = {"pymunk": "#1b9e77", "pybullet": "#d95f02", "mujoco": "#7570b3"}


def _groups(rows: Sequence[dict[str, Any]]) -> dict[tuple[str, str, str], list[dict[str, Any]]]:
    groups: dict[tuple[str, str, str], list[dict[str, Any]]] = {}
    for row in rows:
        if "error" not in row:
            groups.setdefault((row["engine"], row["preset"], row["group"]), []).append(row)
    return groups


def _error_plot(rows: Sequence[dict[str, Any]], path: Path) -> None:
    """Median velocity error per regime, one bar per engine and preset (log scale)."""
    groups = _groups(rows)
    engines = sorted({key[0] for key in groups})
    presets = ("default", "accurate")
    fig = Figure(figsize=(10, 4.2))
    FigureCanvasAgg(fig)
    axes = fig.subplots(1, 2, sharey=True)
    width = 0.8 / max(len(engines), 1)
    for ax, reference in zip(axes, ("physics", "model"), strict=True):
        for i, engine in enumerate(engines):
            for j, preset in enumerate(presets):
                values = [
                    float(np.median([r[reference] for r in groups.get((engine, preset, regime), [])] or [np.nan]))
                    for regime in _REGIMES
                ]
                xs = np.arange(len(_REGIMES)) + (i - (len(engines) - 1) / 2) * width
                ax.bar(
                    xs + (j - 0.5) * width / 2,
                    np.maximum(values, 1e-17),
                    width / 2,
                    color=_ENGINE_COLOURS.get(engine, "grey"),
                    alpha=1.0 if preset == "accurate" else 0.45,
                    label=f"{engine} {preset}",
                )
        ax.set_yscale("log")
        ax.set_xticks(np.arange(len(_REGIMES)), _REGIMES)
        ax.set_title("against Routh-Poisson (physics)" if reference == "physics" else "against newton-lcp (model)")
        ax.grid(axis="y", alpha=0.3)
    axes[0].set_ylabel("median velocity error / C0")
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, fontsize=8, ncol=6, loc="lower center", frameon=False)
    fig.tight_layout(rect=(0, 0.08, 1, 1))
    fig.savefig(path)


def _cost_plot(rows: Sequence[dict[str, Any]], path: Path) -> None:
    """Wall time per impact against error, one point per replay."""
    fig = Figure(figsize=(6.5, 4.2))
    FigureCanvasAgg(fig)
    ax = fig.subplots()
    for (engine, preset, _), group in sorted(_groups(rows).items()):
        ax.scatter(
            [r["wall_s"] * 1e3 for r in group],
            [max(r["physics"], 1e-17) for r in group],
            s=18,
            color=_ENGINE_COLOURS.get(engine, "grey"),
            marker="o" if preset == "accurate" else "x",
        )
    for engine, colour in _ENGINE_COLOURS.items():
        ax.scatter([], [], color=colour, label=engine)
    ax.scatter([], [], color="black", marker="o", label="accurate")
    ax.scatter([], [], color="black", marker="x", label="default")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("stepping wall time per impact (ms)")
    ax.set_ylabel("velocity error / C0 vs Routh-Poisson")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path)


def _table(headers: Sequence[str], body: Sequence[Sequence[Any]]) -> str:
    head = "".join(f"<th>{html.escape(h)}</th>" for h in headers)
    rows = "".join("<tr>" + "".join(f"<td>{html.escape(str(c))}</td>" for c in row) + "</tr>" for row in body)
    return f"<table><thead><tr>{head}</tr></thead><tbody>{rows}</tbody></table>"


def write_dashboard(
    out: Path, *, solver_rows: Sequence[dict[str, Any]], engine_rows: Sequence[dict[str, Any]], title: str
) -> Path:
    """Write ``out/index.html`` with its plots; returns the page's path."""
    _error_plot(engine_rows, out / "errors-by-regime.svg")
    _cost_plot(engine_rows, out / "cost-vs-error.svg")
    solver = _table(
        ("Fig. 4", "law", "regime", "I_N (N s)", "I_F (N s)", "e kinematic", "e energetic", "energy lost (J)"),
        [
            (
                r["fig4"],
                r["law"],
                r["regime"] + (" (energy gain!)" if r["energy_gain_warning"] else ""),
                f"{r['I_N']:.6g}",
                f"{r['I_F']:.6g}",
                f"{r['e_kinematic']:.4f}",
                f"{r['e_energetic']:.4f}",
                f"{r['energy_loss']:.6g}",
            )
            for r in solver_rows
        ],
    )
    summary = []
    for (engine, preset, regime), group in sorted(_groups(engine_rows).items()):
        phys = [r["physics"] for r in group]
        model = [r["model"] for r in group]
        summary.append(
            (
                engine,
                preset,
                regime,
                len(group),
                f"{np.median(phys):.2e}",
                f"{max(phys):.2e}",
                f"{np.median(model):.2e}",
                f"{max(model):.2e}",
                f"{np.median([r['wall_s'] for r in group]) * 1e3:.3f}",
            )
        )
    failures = [(r["scene"], r["engine"], r["preset"], r["error"]) for r in engine_rows if "error" in r]
    engines = _table(
        ("engine", "preset", "regime", "n", "physics median", "physics max", "model median", "model max", "ms/impact"),
        summary,
    )
    diagrams = "".join(
        f'<figure><img src="fig4{k}.svg" alt="impulse diagram, Fig. 4{k}" width="420">'
        f"<figcaption>Fig. 4{k}</figcaption></figure>"
        for k in "abcd"
    )
    page = f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>{html.escape(title)}</title>
<style>
body {{ font-family: system-ui, sans-serif; margin: 2em auto; max-width: 1100px; color: #222; }}
table {{ border-collapse: collapse; margin: 1em 0; font-size: 0.9em; }}
th, td {{ border: 1px solid #ccc; padding: 0.25em 0.6em; text-align: right; }}
th {{ background: #f3f3f3; }}
figure {{ display: inline-block; margin: 0.5em; }}
.note {{ color: #555; max-width: 60em; }}
</style></head><body>
<h1>{html.escape(title)}</h1>
<h2>Engines against the ground truth</h2>
<p class="note">Velocity error: the largest error in u, v or k&middot;omega of a free body, over the approach
speed C0; scenarios tagged <i>hard</i> (grazing incidence, extreme mass ratio, regime edges) form their own group. <b>physics</b>: against Routh-Poisson, the rigid-body answer. <b>model</b>: against the one-step
newton-lcp impulse, the model these engines solve: what remains there is the engine's numerics.</p>
<img src="errors-by-regime.svg" alt="median error per regime, engine and preset" width="1000">
{engines}
{_table(("scene", "engine", "preset", "error"), failures) if failures else "<p>Every replay finished.</p>"}
<h2>Cost against error</h2>
<img src="cost-vs-error.svg" alt="wall time per impact against error" width="620">
<h2>The solver: the seed's impulse-diagram types under each law</h2>
{solver}
{diagrams}
</body></html>
"""
    path = out / "index.html"
    path.write_text(page, encoding="utf-8")
    return path
