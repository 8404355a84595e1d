"""The figure of a 3-D impact: the impulse diagram beside the slip path (hodograph).

Left, the impulse diagram: the tangential impulse components P_t1, P_t2 and
their magnitude against the normal impulse p (N s), with the friction cone's
edge |P_t| = mu p; the end of compression and the stop of slip are marked.
Right, the hodograph: the slip velocity v_t = (v_t1, v_t2) in the contact
plane (m/s) from its initial value to the end; a stop is the origin, a
resumed slip leaves it along the invariant ray. Only a Matplotlib
:class:`~matplotlib.figure.Figure` with an Agg canvas is used (no pyplot).
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from .spatial import ContactSolution

__all__ = ["draw_spatial", "save_spatial"]


def draw_spatial(solution: ContactSolution, *, mu: float, title: str | None = None) -> Figure:
    """The two-panel figure of ``solution`` (friction coefficient ``mu`` for the cone's edge)."""
    path = solution.path
    p, Pt1, Pt2, vt1, vt2 = path[:, 0], path[:, 1], path[:, 2], path[:, 3], path[:, 4]
    figure = Figure(figsize=(10.0, 4.4), layout="constrained")
    FigureCanvasAgg(figure)
    left, right = figure.subplots(1, 2)
    left.plot(Pt1, p, label="$P_{t1}$", color="tab:blue")
    left.plot(Pt2, p, label="$P_{t2}$", color="tab:orange")
    left.plot(np.hypot(Pt1, Pt2), p, label="$|P_t|$", color="black")
    top = float(p[-1])
    left.plot([0.0, mu * top], [0.0, top], linestyle="--", color="grey", label=r"$|P_t| = \mu p$")
    left.axhline(solution.p_compression, color="tab:green", linewidth=0.8, label="end of compression")
    if solution.p_stick is not None:
        left.axhline(solution.p_stick, color="tab:red", linewidth=0.8, label="slip stops")
    left.set_xlabel("tangential impulse on body 1 (N s)")
    left.set_ylabel("normal impulse p (N s)")
    left.set_title("impulse diagram")
    left.legend(fontsize="small")
    right.plot(vt1, vt2, color="black", marker=".", markersize=2)
    right.plot([vt1[0]], [vt2[0]], marker="o", color="tab:blue", label="start")
    right.plot([vt1[-1]], [vt2[-1]], marker="s", color="tab:purple", label="end")
    right.plot([0.0], [0.0], marker="+", color="grey", markersize=12)
    right.set_aspect("equal", adjustable="datalim")
    right.set_xlabel("slip velocity $v_{t1}$ (m/s)")
    right.set_ylabel("slip velocity $v_{t2}$ (m/s)")
    right.set_title(f"slip path ({solution.regime}, tier {solution.tier})")
    right.legend(fontsize="small")
    if title:
        figure.suptitle(title)
    return figure


def save_spatial(
    solution: ContactSolution, target: str | os.PathLike[str], *, mu: float, title: str | None = None
) -> Path:
    """Draw ``solution`` and save it to ``target`` (format from the suffix: .svg, .png, .pdf)."""
    out = Path(target)
    draw_spatial(solution, mu=mu, title=title).savefig(out)
    return out
