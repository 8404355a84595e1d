"""The dashboard's figures, drawn from plain numbers (no store, no engines).

Every function returns a :class:`matplotlib.figure.Figure` with an Agg
canvas (never pyplot or global rcParams, so drawing is safe in a server);
:func:`data_uri` turns one into an inline ``data:`` URI for a page that opens
from a file. Sizes are in inches at 100 dpi and chosen so that tick labels,
legends and captions read at the page's width (1100 px).

Errors are the store's dimensionless metrics (velocity error over ``C0``,
eq. 10); a value of exactly 0 is drawn at :data:`FLOOR` on log axes.
"""

from __future__ import annotations

import base64
import io
import itertools
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.colors import LogNorm
from matplotlib.figure import Figure
from matplotlib.ticker import FuncFormatter, LogLocator, NullFormatter

from .diagram import format_number
from .routh import Outcome

__all__ = [
    "FLOOR",
    "REGIMES",
    "HistoryPoint",
    "MeasuredSeries",
    "ParetoPoint",
    "confusion_matrices",
    "data_uri",
    "engine_colour",
    "error_distributions",
    "failure_bars",
    "heat_map",
    "history",
    "impulse_overlay",
    "measured_distributions",
    "measured_scatter",
    "pareto",
    "pareto_front",
    "probe_angles",
    "probe_spreads",
]

FLOOR = 1e-16
"""Errors below this (rounding-level, or exactly 0) are drawn at this value on log axes."""
REGIMES: tuple[str, ...] = ("sliding", "sticking", "reversal")
"""The Routh regimes, in the order figures show them."""
_KNOWN_COLOURS = {"pymunk": "#1b9e77", "pybullet": "#d95f02", "mujoco": "#7570b3"}
_SPARE_COLOURS = ("#e7298a", "#66a61e", "#e6ab02", "#a6761d", "#1f78b4", "#666666")
_PRESET_MARKERS = {"default": "o", "accurate": "s", "custom": "D", "sweep": "."}


def engine_colour(engine: str) -> str:
    """A fixed colour per engine name (unknown names get a stable spare colour)."""
    if engine in _KNOWN_COLOURS:
        return _KNOWN_COLOURS[engine]
    return _SPARE_COLOURS[sum(engine.encode()) % len(_SPARE_COLOURS)]


def _new(width: float, height: float) -> Figure:
    fig = Figure(figsize=(width, height), dpi=100)
    FigureCanvasAgg(fig)
    return fig


def _floor(values: npt.ArrayLike) -> npt.NDArray[np.float64]:
    return np.maximum(np.abs(np.asarray(values, dtype=np.float64)), FLOOR)


def _readable_log_ticks(axis: Any, limits: tuple[float, float]) -> None:
    """Log ticks labelled once each: powers of ten over a wide range, 1-2-5 steps in plain
    numbers over less than three decades (never crowded minor labels)."""
    lo, hi = sorted(max(v, FLOOR) for v in limits)
    axis.set_minor_formatter(NullFormatter())
    if math.log10(hi / lo) >= 3.0:
        axis.set_major_locator(LogLocator(base=10.0, numticks=7))
        axis.set_major_formatter(FuncFormatter(lambda v, _: format_number(v)))
    else:
        axis.set_major_locator(LogLocator(base=10.0, subs=(1.0, 2.0, 5.0), numticks=12))
        axis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:.3g}"))


def data_uri(fig: Figure, fmt: str = "svg") -> str:
    """``fig`` as a ``data:image/svg+xml`` (or ``image/png``) base64 URI, without dates."""
    buf = io.BytesIO()
    metadata: dict[str, None] = {"Date": None} if fmt == "svg" else {"Software": None}
    fig.savefig(buf, format=fmt, metadata=metadata)
    mime = "image/svg+xml" if fmt == "svg" else "image/png"
    return f"data:{mime};base64,{base64.b64encode(buf.getvalue()).decode('ascii')}"


# -- speed against error ----------------------------------------------------------


@dataclass(frozen=True, slots=True)
class ParetoPoint:
    """One settings of one engine in one regime: its cost and its error."""

    engine: str
    preset: str
    """The settings' preset name (``sweep`` for a rung of the ladder)."""
    time_s: float
    """Median time per impact, s."""
    error: float
    """p90 error over the regime's replays (dimensionless)."""


def pareto_front(points: Sequence[ParetoPoint]) -> list[ParetoPoint]:
    """The points no other point beats in both time and error, by increasing time."""
    ordered = sorted(points, key=lambda p: (p.time_s, p.error))
    front: list[ParetoPoint] = []
    for point in ordered:
        if not front or point.error < front[-1].error:
            front.append(point)
    return front


def pareto(points_by_regime: Mapping[str, Sequence[ParetoPoint]], *, metric: str) -> Figure:
    """Time per impact against p90 error, one panel per regime, one front per engine."""
    regimes = [r for r in points_by_regime if points_by_regime[r]]
    fig = _new(11.0, 4.4)
    axes = fig.subplots(1, max(len(regimes), 1), squeeze=False)[0]
    for ax, regime in zip(axes, regimes):
        points = points_by_regime[regime]
        for engine in sorted({p.engine for p in points}):
            mine = [p for p in points if p.engine == engine]
            colour = engine_colour(engine)
            front = pareto_front(mine)
            ax.plot(
                [p.time_s * 1e3 for p in front],
                _floor([p.error for p in front]),
                "-",
                color=colour,
                lw=1.6,
                label=engine,
            )
            for p in mine:
                named = p.preset not in ("sweep",)
                ax.plot(
                    p.time_s * 1e3,
                    max(p.error, FLOOR),
                    _PRESET_MARKERS.get(p.preset, "^"),
                    color=colour,
                    ms=8 if named else 5,
                    mec="black" if named else colour,
                    alpha=1.0 if named else 0.6,
                )
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_title(regime, fontsize=12)
        ax.set_xlabel("time per impact (ms)", fontsize=10)
        _readable_log_ticks(ax.xaxis, ax.get_xlim())
        _readable_log_ticks(ax.yaxis, ax.get_ylim())
        ax.grid(alpha=0.3, which="both", lw=0.5)
    axes[0].set_ylabel(f"p90 {metric}", fontsize=10)
    for preset, marker in _PRESET_MARKERS.items():
        axes[0].plot([], [], marker, color="grey", mec="black" if preset != "sweep" else "grey", ls="", label=preset)
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncols=min(len(labels), 8), fontsize=10, frameon=False)
    fig.tight_layout(rect=(0, 0.1, 1, 1))
    return fig


# -- where the engines fail -------------------------------------------------------


def error_distributions(errors: Mapping[str, Mapping[str, npt.ArrayLike]], *, metric: str) -> Figure:
    """Cumulative distribution of the error per regime: ``errors[regime][series] = values``.

    A series is ``"engine preset"``; its colour is the engine's, the line
    style its preset's. The share of replays with error <= x is on the y axis.
    """
    regimes = [r for r in errors if errors[r]]
    fig = _new(11.0, 4.4)
    axes = fig.subplots(1, max(len(regimes), 1), squeeze=False, sharey=True)[0]
    styles = {"default": "-", "accurate": "--"}
    for ax, regime in zip(axes, regimes):
        for series, values in sorted(errors[regime].items()):
            data = np.sort(_floor(values))
            if data.size == 0:
                continue
            engine, _, preset = series.partition(" ")
            share = np.arange(1, data.size + 1) / data.size
            ax.step(
                data, share, where="post", color=engine_colour(engine), ls=styles.get(preset, ":"), lw=1.6, label=series
            )
        ax.set_xscale("log")
        _readable_log_ticks(ax.xaxis, ax.get_xlim())
        ax.set_title(f"{regime}", fontsize=12)
        ax.set_xlabel(metric, fontsize=10)
        ax.grid(alpha=0.3, lw=0.5)
    axes[0].set_ylabel("share of replays with error \u2264 x", fontsize=10)
    axes[0].set_ylim(0, 1.02)
    handles, labels = axes[0].get_legend_handles_labels()
    seen = dict(zip(labels, handles))
    for ax in axes[1:]:
        for handle, label in zip(*ax.get_legend_handles_labels()):
            seen.setdefault(label, handle)
    fig.legend(list(seen.values()), list(seen), loc="lower center", ncols=min(len(seen), 6), fontsize=10, frameon=False)
    fig.tight_layout(rect=(0, 0.12, 1, 1))
    return fig


def confusion_matrices(counts: Mapping[str, npt.ArrayLike], columns: Sequence[str]) -> Figure:
    """Engine's regime (columns) against Routh's (rows :data:`REGIMES`), one panel per engine.

    ``counts[engine]`` is a (3, len(columns)) array of replay counts; each
    row is shaded by its share so regimes of different sizes compare.
    """
    engines = sorted(counts)
    fig = _new(min(3.6 * max(len(engines), 1) + 0.8, 11.0), 3.8)
    axes = fig.subplots(1, max(len(engines), 1), squeeze=False)[0]
    for ax, engine in zip(axes, engines):
        table = np.asarray(counts[engine], dtype=np.float64)
        share = table / np.maximum(table.sum(axis=1, keepdims=True), 1.0)
        ax.imshow(share, cmap="Blues", vmin=0.0, vmax=1.0, aspect="auto")
        for (i, j), n in np.ndenumerate(table):
            ax.text(
                j,
                i,
                f"{int(n)}",
                ha="center",
                va="center",
                fontsize=11,
                color="white" if share[i, j] > 0.6 else "black",
            )
        ax.set_xticks(range(len(columns)), columns, fontsize=9, rotation=20)
        ax.set_yticks(range(len(REGIMES)), REGIMES, fontsize=9)
        ax.set_title(engine, fontsize=12, color=engine_colour(engine))
        ax.set_xlabel("engine's regime", fontsize=10)
    axes[0].set_ylabel("Routh's regime", fontsize=10)
    fig.tight_layout()
    return fig


def heat_map(
    x: npt.ArrayLike,
    y: npt.ArrayLike,
    error: npt.ArrayLike,
    *,
    names: tuple[str, str],
    title: str,
    metric: str,
    bins: int = 8,
) -> Figure:
    """Median error over a grid of two sample parameters (log colour scale).

    Cells without a replay are left blank; each cell shows its replay count.
    """
    xs, ys, zs = (np.asarray(a, dtype=np.float64) for a in (x, y, error))
    x_edges, y_edges = _edges(xs, bins), _edges(ys, bins)
    ix = np.clip(np.searchsorted(x_edges, xs, side="right") - 1, 0, len(x_edges) - 2)
    iy = np.clip(np.searchsorted(y_edges, ys, side="right") - 1, 0, len(y_edges) - 2)
    grid = np.full((len(y_edges) - 1, len(x_edges) - 1), np.nan)
    count = np.zeros_like(grid)
    for j, i in set(zip(iy.tolist(), ix.tolist())):
        cell = zs[(iy == j) & (ix == i)]
        grid[j, i] = float(np.median(_floor(cell)))
        count[j, i] = cell.size
    fig = _new(5.4, 4.4)
    ax = fig.subplots()
    finite = grid[np.isfinite(grid)]
    norm = LogNorm(vmin=0.5 * max(float(finite.min()), FLOOR), vmax=max(float(finite.max()), 2 * FLOOR))
    mesh = ax.pcolormesh(x_edges, y_edges, np.ma.masked_invalid(grid), cmap="magma_r", norm=norm)
    for (j, i), n in np.ndenumerate(count):
        if n:
            ax.text(
                0.5 * (x_edges[i] + x_edges[i + 1]),
                0.5 * (y_edges[j] + y_edges[j + 1]),
                f"{int(n)}",
                ha="center",
                va="center",
                fontsize=8,
                color="white" if norm(grid[j, i]) > 0.45 else "#333333",
            )
    bar = fig.colorbar(mesh, ax=ax)
    bar.set_label(f"median {metric}", fontsize=9)
    _readable_log_ticks(bar.ax.yaxis, (float(norm.vmin or FLOOR), float(norm.vmax or 1.0)))
    ax.set_xlabel(names[0], fontsize=10)
    ax.set_ylabel(names[1], fontsize=10)
    ax.set_title(title, fontsize=11)
    fig.tight_layout()
    return fig


def _edges(values: npt.NDArray[np.float64], bins: int) -> npt.NDArray[np.float64]:
    """Bin edges: midway between the distinct values when there are at most ``bins`` of them
    (a grid design), else ``bins`` equal bins over the range."""
    distinct = np.unique(values)
    if distinct.size == 1:
        return np.array([distinct[0] - 0.5, distinct[0] + 0.5])
    if distinct.size <= bins:
        mids = 0.5 * (distinct[1:] + distinct[:-1])
        return np.concatenate([[2 * distinct[0] - mids[0]], mids, [2 * distinct[-1] - mids[-1]]])
    return np.linspace(values.min(), values.max(), bins + 1)


def failure_bars(counts: Mapping[str, Mapping[str, int]]) -> Figure:
    """Failed replays per engine, stacked by failure category: ``counts[engine][category]``."""
    engines = sorted(counts)
    categories = sorted({c for per in counts.values() for c in per})
    fig = _new(7.0, 0.6 * max(len(engines), 1) + 1.6)
    ax = fig.subplots()
    left = np.zeros(len(engines))
    palette = ("#e41a1c", "#377eb8", "#4daf4a", "#984ea3", "#ff7f00", "#a65628", "#f781bf", "#999999", "#222222")
    for k, category in enumerate(categories):
        widths = np.array([counts[e].get(category, 0) for e in engines], dtype=np.float64)
        ax.barh(engines, widths, left=left, color=palette[k % len(palette)], label=category)
        left += widths
    ax.set_xlabel("failed replays", fontsize=10)
    ax.legend(fontsize=9, loc="lower right")
    ax.grid(axis="x", alpha=0.3)
    fig.tight_layout()
    return fig


# -- the rotation probe -----------------------------------------------------------


def probe_spreads(spreads: Mapping[str, Mapping[str, float]], *, floor: float) -> Figure:
    """The probe's spread per engine:preset (rows) and scene (bars), log scale:
    ``spreads[label][scene]``; values below ``floor`` (the exact solver's rounding) drawn at it."""
    labels = list(spreads)
    scenes = sorted({scene for per in spreads.values() for scene in per})
    fig = _new(9.0, 0.32 * max(len(labels), 1) * max(len(scenes), 1) ** 0.5 + 1.8)
    ax = fig.subplots()
    height = 0.8 / max(len(scenes), 1)
    hatches = ("", "//", "..", "xx", "\\\\")
    for k, scene in enumerate(scenes):
        values = [max(spreads[label].get(scene, math.nan), floor) for label in labels]
        rows = np.arange(len(labels)) + (k - (len(scenes) - 1) / 2) * height
        colours = [engine_colour(label.split(":")[0]) for label in labels]
        ax.barh(
            rows, values, height=height, color=colours, hatch=hatches[k % len(hatches)], edgecolor="white", label=scene
        )
    ax.set_yticks(np.arange(len(labels)), labels, fontsize=9)
    ax.invert_yaxis()
    ax.set_xscale("log")
    ax.set_xlim(left=floor / 2)
    ax.axvline(floor, color="#888888", lw=0.8, ls=":")
    ax.set_xlabel("spread: largest deviation of the answers turned back, over C0", fontsize=10)
    ax.grid(axis="x", alpha=0.3)
    ax.legend(fontsize=8, loc="lower right", title="scene (hatch)", title_fontsize=8)
    fig.tight_layout()
    return fig


def probe_angles(
    curves: Mapping[str, Mapping[str, tuple[Sequence[float], Sequence[float]]]], *, floor: float
) -> Figure:
    """Per scene (a panel), each engine:preset's deviation against the turn angle (degrees):
    ``curves[scene][label] = (angles, deviations)``; log scale, values below ``floor`` drawn at it."""
    scenes = sorted(curves)
    fig = _new(11.0, 3.8)
    fig.set_layout_engine("constrained")
    axes = fig.subplots(1, max(len(scenes), 1), squeeze=False)[0]
    styles = itertools.cycle(("-", "--", ":", "-."))
    style_of: dict[str, str] = {}
    for ax, scene in zip(axes, scenes):
        for label, (angles, values) in sorted(curves[scene].items()):
            style = style_of.setdefault(label, next(styles))
            ax.plot(
                angles,
                np.maximum(np.asarray(values, dtype=np.float64), floor),
                style,
                marker="o",
                ms=3,
                color=engine_colour(label.split(":")[0]),
                label=label,
            )
        ax.set_yscale("log")
        ax.set_title(scene, fontsize=10)
        ax.set_xlabel("turn about the normal, degrees", fontsize=9)
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("deviation from 0 degrees, over C0", fontsize=9)
    handles, names = axes[0].get_legend_handles_labels()
    if handles:
        fig.legend(handles, names, fontsize=7, loc="outside right center")
    return fig


# -- history ----------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class HistoryPoint:
    """One run's value of one engine x regime series."""

    run_id: int
    started_utc: str
    value: float
    engine_version: str


def history(series: Mapping[str, Mapping[str, Sequence[HistoryPoint]]], *, ylabel: str, title: str) -> Figure:
    """A trend per engine across runs, one panel per regime: ``series[regime][engine]``.

    A change of engine version between two runs is marked with a dotted line
    and the new version's name.
    """
    regimes = [r for r in series if series[r]]
    fig = _new(11.0, 3.9)
    axes = fig.subplots(1, max(len(regimes), 1), squeeze=False, sharex=True)[0]
    for ax, regime in zip(axes, regimes):
        for engine, points in sorted(series[regime].items()):
            colour = engine_colour(engine)
            ax.plot(
                [p.run_id for p in points], _floor([p.value for p in points]), "-o", color=colour, ms=4, label=engine
            )
            for before, after in itertools.pairwise(points):
                if after.engine_version != before.engine_version:
                    ax.axvline(after.run_id - 0.5, color=colour, ls=":", lw=1.2)
                    ax.annotate(
                        f"{engine} {after.engine_version}",
                        (after.run_id - 0.5, 0.98),
                        xycoords=("data", "axes fraction"),
                        rotation=90,
                        va="top",
                        ha="right",
                        fontsize=8,
                        color=colour,
                    )
        ax.set_yscale("log")
        lo, hi = ax.get_ylim()
        if hi < 2.0 * lo:  # a flat trend: show it flat in a x/÷1.5 window, not its rounding magnified
            mid = math.sqrt(lo * hi)
            ax.set_ylim(mid / 1.5, mid * 1.5)
        _readable_log_ticks(ax.yaxis, ax.get_ylim())
        ax.set_title(regime, fontsize=12)
        ax.set_xlabel("run", fontsize=10)
        ax.grid(alpha=0.3, lw=0.5)
        ax.xaxis.get_major_locator().set_params(integer=True)
    axes[0].set_ylabel(ylabel, fontsize=10)
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncols=max(len(labels), 1), fontsize=10, frameon=False)
    fig.suptitle(title, fontsize=12)
    fig.tight_layout(rect=(0, 0.1, 1, 1))
    return fig


# -- one impact -------------------------------------------------------------------


def impulse_overlay(outcome: Outcome, engine_path: npt.ArrayLike, *, engine: str, title: str) -> Figure:
    """The analytic impulse diagram (``impactbench.diagram``) with an engine's own path over it.

    ``engine_path`` is the engine's accumulated (I_F, I_N) after each step
    in contact (``Replay.impulse_path``), N s, the seed's signs; the path
    starts at the origin. The view grows to hold the engine's path when it
    strays outside, which may draw the axes to different scales (then said
    on the figure).
    """
    from .diagram import figure

    fig = figure(outcome, title=title, size=(8.0, 6.4))
    ax = fig.axes[0]
    path = np.asarray(engine_path, dtype=np.float64).reshape(-1, 2)
    colour = engine_colour(engine)
    if path.size == 0:
        ax.text(
            0.02,
            0.98,
            f"{engine} reports no impulses",
            transform=ax.transAxes,
            ha="left",
            va="top",
            fontsize=10,
            color=colour,
            zorder=10,
            bbox={"facecolor": "white", "edgecolor": colour},
        )
        return fig
    path = np.vstack([[0.0, 0.0], path])
    (x0, x1), (y0, y1) = ax.get_xlim(), ax.get_ylim()
    lo, hi = path.min(axis=0), path.max(axis=0)
    if lo[0] < x0 or hi[0] > x1 or lo[1] < y0 or hi[1] > y1:
        pad_x, pad_y = 0.05 * (max(hi[0], x1) - min(lo[0], x0)), 0.05 * (max(hi[1], y1) - min(lo[1], y0))
        ax.set_xlim(min(lo[0] - pad_x, x0), max(hi[0] + pad_x, x1))
        ax.set_ylim(min(lo[1] - pad_y, y0), max(hi[1] + pad_y, y1))
    steps = len(path) - 1
    ax.plot(
        path[:, 0],
        path[:, 1],
        "-",
        color=colour,
        lw=2.0,
        alpha=0.9,
        zorder=8,
        marker="." if steps <= 60 else None,
        ms=4,
        label=f"{engine}: {steps} step{'s' * (steps != 1)}",
    )
    ax.plot([path[-1, 0]], [path[-1, 1]], "X", color=colour, ms=10, mec="white", zorder=9, label=f"{engine} end")
    # Redraw the diagram's legend at its place with the engine's entries added.
    old: Any = fig.legends[0]
    anchor = old.get_bbox_to_anchor()
    x, y = fig.transFigure.inverted().transform((anchor.x0, anchor.y0))
    loc = old._loc  # the diagram's own placement (upper left, or upper center below the axes)
    old.remove()
    handles, labels = ax.get_legend_handles_labels()
    fig.legend(
        handles,
        labels,
        fontsize=8.5,
        framealpha=1.0,
        loc=loc,
        bbox_to_anchor=(x, y),
        ncols=old._ncols,
        borderaxespad=0.0,
    )
    if not math.isfinite(float(path[-1, 1])):
        raise ValueError(f"{engine}: impulse path is not finite")
    return fig


# -- measured impacts -------------------------------------------------------------

_MEASURED_COMPONENTS = (("u", "m/s"), ("v", "m/s"), ("omega", "rad/s"))


@dataclass(frozen=True, slots=True)
class MeasuredSeries:
    """One model's predictions of measured impacts, as the measured figures draw them."""

    name: str
    """A law or candidate label (``poisson``), or ``engine/preset``."""
    measured: npt.NDArray[np.float64]
    """(n, 3) measured post-impact u, v (m/s), omega (rad/s) of the cg, ground frame."""
    predicted: npt.NDArray[np.float64]
    """(n, 3) the model's post-impact u, v, omega (NaN where it failed)."""
    errors: npt.NDArray[np.float64]
    """(n,) error per impact: |(du, dv, d(omega) x reach)| over the approach speed C0."""


def _measured_style(names: Sequence[str]) -> dict[str, tuple[str, str, str]]:
    """(colour, marker, line style) per series: an engine's colour and a preset's marker and
    line, or one of the spare colours in order for a law."""
    styles, spare = {}, itertools.cycle(("#000000", "#1f78b4", "#e7298a", "#66a61e", "#a6761d", "#e6ab02"))
    for name in names:
        engine, slash, preset = name.partition("/")
        if slash:
            dash = {"default": "-", "accurate": "--"}.get(preset, ":")
            styles[name] = (engine_colour(engine), _PRESET_MARKERS.get(preset, "^"), dash)
        else:
            styles[name] = (next(spare), "o", "-")
    return styles


def measured_scatter(series: Sequence[MeasuredSeries], *, title: str) -> Figure:
    """Predicted against measured u, v and omega after impact, one panel each, the line
    predicted = measured drawn; one colour (and marker) per series, the legend below."""
    fig = _new(11.0, 4.2)
    axes = fig.subplots(1, 3)
    styles = _measured_style([s.name for s in series])
    for j, (ax, (component, unit)) in enumerate(zip(axes, _MEASURED_COMPONENTS)):
        for s in series:
            colour, marker, _ = styles[s.name]
            ax.scatter(s.measured[:, j], s.predicted[:, j], s=14, marker=marker, color=colour, alpha=0.55, label=s.name)
        if series:
            values = series[0].measured[:, j]
            lo, hi = float(np.min(values)), float(np.max(values))
            ax.plot([lo, hi], [lo, hi], color="#888888", lw=1.0, zorder=0, label="predicted = measured")
        ax.set_xlabel(f"measured {component} after impact, {unit}", fontsize=10)
        ax.set_ylabel(f"predicted {component}, {unit}", fontsize=10)
        ax.grid(alpha=0.3, lw=0.5)
    fig.suptitle(title, fontsize=12)
    handles, labels = axes[0].get_legend_handles_labels()
    columns = 5 if len(labels) <= 5 else 4
    fig.legend(
        handles,
        labels,
        loc="lower center",
        ncols=min(len(labels), columns),
        fontsize=10,
        markerscale=1.5,
        frameon=False,
    )
    rows = math.ceil(len(labels) / columns)
    fig.tight_layout(rect=(0, 0.07 + 0.055 * rows, 1, 1))
    return fig


def measured_distributions(groups: Mapping[str, Sequence[MeasuredSeries]]) -> Figure:
    """The share of impacts with error <= x, one panel per group (laws, engines), log x."""
    names = [g for g in groups if groups[g]]
    fig = _new(11.0, 4.6)
    axes = fig.subplots(1, max(len(names), 1), squeeze=False, sharey=True)[0]
    for ax, group in zip(axes, names):
        styles = _measured_style([s.name for s in groups[group]])
        for s in groups[group]:
            data = np.sort(_floor(s.errors))
            colour, _, dash = styles[s.name]
            ax.step(
                data, np.arange(1, data.size + 1) / data.size, where="post", color=colour, ls=dash, lw=1.6, label=s.name
            )
        ax.set_xscale("log")
        _readable_log_ticks(ax.xaxis, ax.get_xlim())
        ax.set_title(group, fontsize=12)
        ax.set_xlabel("error over C0 (velocity after impact)", fontsize=10)
        ax.grid(alpha=0.3, lw=0.5)
        ax.legend(fontsize=9, loc="upper left", frameon=True, framealpha=0.85)
    axes[0].set_ylabel("share of impacts with error \u2264 x", fontsize=10)
    axes[0].set_ylim(0, 1.02)
    fig.tight_layout()
    return fig
