"""Figures of docs/engine-versions.md from a store holding run 1 (MuJoCo 3.3.7) and run 2 (4.0.1).

Usage: python benchmarks/engine_versions.py STORE docs/engine-versions
"""

import sys
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from impactbench import figures
from impactbench.gate import match_key
from impactbench.report import summarise
from impactbench.store import Store

store_path, out = sys.argv[1], Path(sys.argv[2])
with Store.open(store_path, create=False) as store:
    runs = store.runs()
    rows = {r.id: store.replays(r.id) for r in runs}
# 1. Per replay: 4.0.1's error against 3.3.7's, both presets.
base = {match_key(r): r for r in rows[1]}
fig = Figure(figsize=(11, 4.6), dpi=100)
FigureCanvasAgg(fig)
axes = fig.subplots(1, 2)
for ax, preset in zip(axes, ("default", "accurate")):
    for family, marker in (
        ("disk-disk", "o"),
        ("box-ground", "s"),
        ("rod-ground", "^"),
        ("disk-ground", "v"),
        ("hard", "D"),
    ):
        pts = [
            (base[match_key(c)].metrics["physics_velocity"], c.metrics["physics_velocity"])
            for c in rows[2]
            if c.preset == preset and c.family == family and c.status == "ok" and base[match_key(c)].status == "ok"
        ]
        x, y = np.maximum(np.array(pts).T, figures.FLOOR)
        ax.semilogx(x, np.clip(y / x, 0.8, 1.25), marker, ms=6, alpha=0.8, label=family, mfc="none")
    ax.axhline(1.0, color="grey", lw=0.8)
    ax.axhline(1.1, color="grey", lw=0.8, ls=":", label="+10 % (the gate's default rel)")
    ax.set_ylim(0.8, 1.25)
    ax.set_title(f"MuJoCo, preset {preset}: 4.0.1 against 3.3.7, replay by replay", fontsize=11)
    ax.set_xlabel("physics_velocity under MuJoCo 3.3.7", fontsize=10)
    ax.set_ylabel("error ratio 4.0.1 / 3.3.7 (clipped to 0.8-1.25)", fontsize=10)
    ax.grid(alpha=0.3, lw=0.5)
axes[0].legend(fontsize=9)
fig.tight_layout()
fig.savefig(out / "mujoco-3.3.7-vs-4.0.1.png")
# 2. The dashboard's history figure of the two runs.
errors = {}
for run in runs:
    for s in summarise([r for r in rows[run.id] if r.preset == "default"]):
        if s.regime in figures.REGIMES and s.median is not None:
            errors.setdefault(s.regime, {}).setdefault(s.engine, []).append(
                figures.HistoryPoint(run.id, run.started_utc, s.median, run.engine_versions[s.engine])
            )
figures.history(errors, ylabel="median physics_velocity", title="error, preset default").savefig(out / "history.png")
