"""Draw the impulse diagrams of ``docs/equations.md`` with :mod:`impactbench.diagram`.

Run ``make figures`` (or ``python docs/figures/draw.py [FOLDER]``) after a
change to the solver or the figure; it writes ``fig4a.svg`` .. ``fig4d.svg``,
the example impacts of :mod:`impactbench.examples` (one per Fig. 4 type of
Routh's method), and ``newton-lcp-4d.svg``, the one-step impulse of the
engines for the impact of Fig. 4d. SVG element ids are derived from a fixed
salt, so redrawing unchanged figures gives the same bytes.
"""

from __future__ import annotations

import sys
from dataclasses import replace
from pathlib import Path

import matplotlib

from impactbench.diagram import save
from impactbench.examples import FIG4, fig4

FIGURES: dict[str, tuple[str, str]] = {
    **{f"fig4{kind}.svg": (kind, f"Fig. 4{kind}") for kind in FIG4},
    "newton-lcp-4d.svg": ("d", "Fig. 4d impact, one-step newton-lcp impulse"),
}
"""File name -> (Fig. 4 example, title)."""


def draw(folder: Path) -> list[Path]:
    """Write every figure of :data:`FIGURES` into ``folder``; the paths written."""
    folder.mkdir(parents=True, exist_ok=True)
    written = []
    with matplotlib.rc_context({"svg.hashsalt": "impactbench-docs"}):
        for name, (kind, title) in FIGURES.items():
            impact = fig4(kind)
            if name.startswith("newton-lcp"):
                impact = replace(impact, law="newton-lcp")
            written.append(save(impact.solve(), folder / name, title=title, size=(7.0, 5.5)))
    return written


if __name__ == "__main__":
    target = Path(sys.argv[1]) if len(sys.argv) > 1 else Path(__file__).resolve().parent
    for path in draw(target):
        print(path)
