"""The measured-impact figure: predicted against measured post-impact velocities,
and the distribution of the error, per model (matplotlib object API, no pyplot)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from .scoring import ModelScore, Score

__all__ = ["measured_figure", "save_figure"]

_COMPONENTS = (("u", "u after, m/s"), ("v", "v after, m/s"), ("omega", "omega after, rad/s"))


def _chosen(score: Score, models: Sequence[str] | None) -> list[ModelScore]:
    every = {**score.laws, **score.engines}
    if models is None:
        return list(every.values())
    unknown = [m for m in models if m not in every]
    if unknown:
        raise ValueError(f"models must be among {', '.join(every)}; got {unknown[0]!r}")
    return [every[m] for m in models]


def measured_figure(score: Score, models: Sequence[str] | None = None) -> Figure:
    """Three panels of predicted against measured u, v, omega after impact and one of
    the error's empirical distribution, one colour per model (default: every law and engine)."""
    chosen = _chosen(score, models)
    fig = Figure(figsize=(14, 3.8), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(1, 4)
    colours = [f"C{i % 10}" for i in range(len(chosen))]
    for j, (_, label) in enumerate(_COMPONENTS):
        ax = axes[j]
        for model, colour in zip(chosen, colours):
            ax.scatter(model.measured[:, j], model.predicted[:, j], s=8, color=colour, alpha=0.6, label=model.name)
        values = chosen[0].measured[:, j] if chosen else np.zeros(1)
        lo, hi = float(np.min(values)), float(np.max(values))
        ax.plot([lo, hi], [lo, hi], color="black", lw=0.8)
        ax.set_xlabel(f"measured {label}")
        ax.set_ylabel("predicted")
    ax = axes[3]
    for model, colour in zip(chosen, colours):
        total = np.sort(model.errors.total)
        ax.step(total, np.arange(1, len(total) + 1) / len(total), where="post", color=colour, label=model.name)
    ax.set_xscale("log")
    ax.set_xlabel("error over C0")
    ax.set_ylabel("fraction of impacts")
    ax.legend(fontsize=6, loc="lower right")
    return fig


def save_figure(score: Score, path: str | Path, models: Sequence[str] | None = None) -> None:
    """Write :func:`measured_figure` to ``path`` (format by suffix: .svg, .png)."""
    measured_figure(score, models).savefig(path)
