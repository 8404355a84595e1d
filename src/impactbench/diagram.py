"""The impulse diagram of one impact, drawn as in the seed's Figs. 3 and 4.

Axes: ``I_F`` (friction impulse, horizontal) and ``I_N`` (normal impulse on
body 1, vertical), both N*s, as in *General Solution of the Rigid Body Impact Problem*. The
figure shows

- the no-sliding line ``S = 0`` (eq. 14; ``S = S0 - a*I_F - c*I_N``, eq. 11),
  drawn as ``I_F = (S0 - c*I_N)/a``, so ``c == 0`` gives the vertical line
  ``I_F = S0/a`` and nothing divides by ``c``;
- the line of maximum compression ``C = 0`` (eq. 15; eq. 12);
- the regions of forward (``/``) and backward (``\\``) sliding on either side
  of the no-sliding line, as in Fig. 3 (forward is the sense of ``S0``; when
  ``S0 == 0`` the sides are named by the sign of ``S``);
- the path of the representative point (``Outcome.path``) with its vertices
  labelled as in Fig. 4: ``0`` the start, ``1`` where sliding stops on the
  no-sliding line, ``2`` the end of the impact (a two-vertex path is ``0-2``);
- the point of maximum compression and the end point, a legend and a caption
  line with the regime, the Fig. 4 type, the law, ``e``, ``mu`` and the
  impulses (wrapped onto a second line in narrow figures).

The view holds the path, the point of maximum compression and a good stretch
of both lines, with a margin. Both axes share one scale, so a sliding path
makes the angle ``atan(mu)`` with the ``I_N`` axis as in the seed, unless that
would shrink the path below 30 % of the frame (a no-sliding line far away);
the figure then says that its axes have different scales.

Only :class:`matplotlib.figure.Figure` with an Agg canvas is used, never
pyplot or global rcParams, so drawing is safe in a server. Artists that tests
and callers may look up carry the ``GID_*`` ids below (they become element
ids in the SVG).
"""

from __future__ import annotations

import io
import itertools
import math
import os
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
from matplotlib import patheffects
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Polygon
from matplotlib.text import Text
from matplotlib.ticker import ScalarFormatter

from .routh import Outcome

__all__ = [
    "GID_BACKWARD",
    "GID_COMPRESSION",
    "GID_COMPRESSION_LABEL",
    "GID_COMPRESSION_POINT",
    "GID_END_POINT",
    "GID_FORWARD",
    "GID_NO_SLIDING",
    "GID_NO_SLIDING_LABEL",
    "GID_PATH",
    "GID_VERTEX_LABEL",
    "figure",
    "format_number",
    "save",
    "to_png",
    "to_svg",
    "vertex_labels",
]

GID_PATH = "impulse-path"
"""The path of the representative point (a Line2D with exactly ``Outcome.path``)."""
GID_NO_SLIDING = "no-sliding-line"
"""The line S = 0 (eq. 14), clipped to the view."""
GID_COMPRESSION = "compression-line"
"""The line C = 0 (eq. 15), clipped to the view."""
GID_NO_SLIDING_LABEL = "no-sliding-line-label"
"""Prefix of the ``S`` labels at the ends of the no-sliding line (suffix ``-0``, ``-1``)."""
GID_COMPRESSION_LABEL = "compression-line-label"
"""Prefix of the ``C`` labels at the ends of the compression line (suffix ``-0``, ``-1``)."""
GID_FORWARD = "region-forward"
"""Hatched region of forward sliding (S > 0 when S0 == 0)."""
GID_BACKWARD = "region-backward"
"""Hatched region of backward sliding (S < 0 when S0 == 0)."""
GID_COMPRESSION_POINT = "compression-point"
"""Marker at ``Outcome.compression``."""
GID_END_POINT = "end-point"
"""Marker at the end of the impact, (I_F, I_N)."""
GID_VERTEX_LABEL = "vertex-label"
"""Prefix of the vertex labels; the suffix is the label text (``vertex-label-1``)."""

_MARGIN = 0.08
"""Empty border around the drawn content, as a fraction of the view's span."""
_LABEL_REACH = 0.035
"""How far a vertex label sits from its vertex, in axes fractions (about 11 pt)."""
_CLEARANCE = 0.06
"""Least distance, in axes fractions, between a line's end label and other marks."""
_ARROW_SPOTS = (0.5, 0.35, 0.65, 0.25, 0.75)
"""Where along a path segment its arrow head may go, in order of preference."""
_PAD = 0.08
"""Padding between the figure's edge, title, axes, legend and caption, inches."""
_MIN_SHARE = 0.3
"""Below this share of the axes, the path is drawn with unequal axis scales."""

_DESCRIPTIONS = {
    "a": "sliding in the forward direction throughout",
    "b": "sliding stops, then friction prevents forward sliding",
    "c": "sliding stops, then friction prevents backward sliding",
    "d": "sliding stops and reverses",
}
_DESCRIPTIONS_FROM_REST = {
    "a": "sliding from the first instant",
    "b": "no sliding: friction holds the contact throughout",
}
_DESCRIPTIONS_LCP = {
    "sliding": "one impulse, sliding in the forward direction",
    "sticking": "one impulse, the contact sticks",
    "reversal": "one impulse, sliding reverses",
}

_INK = "#222222"
_S_COLOR = "#8c2d04"
_C_COLOR = "#08519c"
_FORWARD_COLOR = "#4a7ebb"
_BACKWARD_COLOR = "#d9822b"
_END_COLOR = "#cb181d"


_SUPERSCRIPT = str.maketrans("-0123456789", "\u207b\u2070\u00b9\u00b2\u00b3\u2074\u2075\u2076\u2077\u2078\u2079")


def format_number(x: float) -> str:
    """A short, readable form of ``x``: 4 significant digits, ``1.5\u00d710\u207b\u2079`` style powers."""
    if x == 0.0:
        return "0"
    if not math.isfinite(x):
        return str(x)
    text = f"{x:.4g}"
    if "e" in text:
        mantissa, exponent = text.split("e")
        power = "10" + str(int(exponent)).translate(_SUPERSCRIPT)
        text = power if mantissa in ("1", "-1") else f"{mantissa}\u00d7{power}"
        if mantissa == "-1":
            text = "-" + text
    return text.replace("-", "\u2212")


def vertex_labels(n: int) -> list[str]:
    """Labels of the ``n`` vertices of a path, as in Fig. 4: 0, (1,) 2."""
    if n == 2:
        return ["0", "2"]
    if n == 3:
        return ["0", "1", "2"]
    return [str(i) for i in range(n)]


@dataclass(frozen=True, slots=True)
class _View:
    """Axis limits (N*s) and the axes' box aspect (height / width)."""

    x0: float
    x1: float
    y0: float
    y1: float
    box_aspect: float
    equal_scale: bool


def _no_sliding_F(o: Outcome, N: npt.NDArray[np.float64] | float) -> Any:
    """I_F on the no-sliding line at normal impulse N (eq. 11 with S = 0); a > 0 always."""
    return (o.S0 - o.c * N) / o.a


def _content_box(o: Outcome) -> tuple[float, float, float, float]:
    """The box that must be seen: the path, the origin, max compression and the S = 0 line."""
    pts = np.vstack([o.path, [[0.0, 0.0]], [list(o.compression)]])
    x0, y0 = pts.min(axis=0)
    x1, y1 = pts.max(axis=0)
    # The no-sliding line across the path's band of I_N: if it misses the box, bring it
    # in up to the middle of the band (so a good length of it shows, not just a corner),
    # reaching at most one box size past its nearest end.
    ends = _no_sliding_F(o, np.array([y0, y1]))
    lo, hi = float(ends.min()), float(ends.max())
    reach = 0.5 * (hi - lo)
    size = max(x1 - x0, y1 - y0)
    if hi < x0:
        x0 = hi - min(reach, size)
    elif lo > x1:
        x1 = lo + min(reach, size)
    return float(x0), float(x1), float(y0), float(y1)


def _grow(lo: float, hi: float, span: float) -> tuple[float, float]:
    """Widen [lo, hi] about its centre to ``span`` if it is narrower."""
    if hi - lo >= span:
        return lo, hi
    mid = 0.5 * (lo + hi)
    return mid - 0.5 * span, mid + 0.5 * span


def _view(o: Outcome) -> _View:
    """Limits that fit path, lines and margin; equal scales unless the path would be lost."""
    x0, x1, y0, y1 = _content_box(o)
    w, h = x1 - x0, y1 - y0
    scale = max(w, h)  # > 0: I_N grows from 0 since C0 > 0
    # Equal scales, the seed's geometry: the path's slope against the I_N axis is mu.
    aspect = min(max(h / w if w > 0 else math.inf, 0.55), 1.3)
    ex0, ex1 = _grow(x0, x1, h / aspect)
    ey0, ey1 = _grow(y0, y1, (x1 - x0) * aspect)
    ex0, ex1 = _grow(ex0, ex1, (ey1 - ey0) / aspect)
    pts = np.vstack([o.path, [list(o.compression)]])
    pw = float(np.ptp(pts[:, 0]))
    ph = float(np.ptp(np.append(pts[:, 1], 0.0)))
    share = max(pw / (ex1 - ex0), ph / (ey1 - ey0))
    equal = share >= _MIN_SHARE
    if not equal:  # e.g. a no-sliding line far from a short path
        aspect = 0.75
        ex0, ex1 = _grow(x0, x1, 0.05 * scale)
        ey0, ey1 = _grow(y0, y1, 0.05 * scale)
    mx, my = _MARGIN * (ex1 - ex0), _MARGIN * (ey1 - ey0)
    return _View(ex0 - mx, ex1 + mx, ey0 - my, ey1 + my, aspect, equal)


def _clip_line(n: tuple[float, float], d: float, v: _View) -> npt.NDArray[np.float64] | None:
    """The part of the line ``n[0]*I_F + n[1]*I_N = d`` inside the view, (2, 2) or None.

    The line is solved for the coordinate with the larger coefficient, so
    there is no division by zero (and none by a small number) and each end
    point satisfies the equation to rounding.
    """
    nx, ny = n
    if abs(nx) >= abs(ny):  # steep: I_F = (d - ny*I_N)/nx over a range of I_N
        lo, hi = v.y0, v.y1
        if ny == 0.0:
            if not v.x0 <= d / nx <= v.x1:
                return None
        else:
            t0, t1 = sorted(((d - nx * v.x0) / ny, (d - nx * v.x1) / ny))
            lo, hi = max(lo, t0), min(hi, t1)
        if hi <= lo:
            return None
        N = np.array([lo, hi])
        return np.column_stack([(d - ny * N) / nx, N])
    lo, hi = v.x0, v.x1  # flat: I_N = (d - nx*I_F)/ny over a range of I_F
    if nx != 0.0:
        t0, t1 = sorted(((d - ny * v.y0) / nx, (d - ny * v.y1) / nx))
        lo, hi = max(lo, t0), min(hi, t1)
    elif not v.y0 <= d / ny <= v.y1:
        return None
    if hi <= lo:
        return None
    F = np.array([lo, hi])
    return np.column_stack([F, (d - nx * F) / ny])


def _half_view(
    n: tuple[float, float], d: float, v: _View, side: int, chord: npt.NDArray[np.float64] | None
) -> npt.NDArray[np.float64] | None:
    """The convex polygon of the view where ``side*(d - n.p) > 0``, or None if empty."""
    corners = np.array([[v.x0, v.y0], [v.x1, v.y0], [v.x1, v.y1], [v.x0, v.y1]])
    inside = side * (d - corners @ np.array(n)) > 0
    if not inside.any():
        return None
    pts = corners[inside]
    if chord is not None:
        pts = np.vstack([pts, chord])
    centre = pts.mean(axis=0)
    order = np.argsort(np.arctan2(pts[:, 1] - centre[1], pts[:, 0] - centre[0]))
    return pts[order]


def _title(o: Outcome) -> str:
    """The default title: the kind of diagram in words."""
    if o.law == "newton-lcp":
        words = _DESCRIPTIONS_LCP.get(o.regime, o.regime)
    elif o.S0 == 0.0:
        words = _DESCRIPTIONS_FROM_REST.get(o.diagram, _DESCRIPTIONS.get(o.diagram, ""))
    else:
        words = _DESCRIPTIONS.get(o.diagram, "")
    return f"Impulse diagram, Fig. 4{o.diagram}: {words}"


def _caption(o: Outcome) -> list[str]:
    """The caption's parts: regime, diagram type, law, e, mu, impulses, S0, C0."""
    mu = f"\u03bc = {format_number(o.mu)}"
    if o.mu_static != o.mu:
        mu += f" (static {format_number(o.mu_static)})"
    parts = [
        f"{o.regime}",
        f"type {o.diagram}",
        f"law {o.law}",
        f"e = {format_number(o.e)}",
        mu,
        f"I_N = {format_number(o.I_N)} N\u00b7s",
        f"I_F = {format_number(o.I_F)} N\u00b7s",
        f"S0 = {format_number(o.S0)} m/s",
        f"C0 = {format_number(o.C0)} m/s",
    ]
    return parts


def _unit(dx: float, dy: float) -> npt.NDArray[np.float64]:
    """Unit vector along (dx, dy), or zeros for a zero vector."""
    r = math.hypot(dx, dy)
    return np.array([dx / r, dy / r]) if r > 0 else np.zeros(2)


def _fraction(p: npt.NDArray[np.float64], v: _View) -> npt.NDArray[np.float64]:
    """Point ``p`` (N*s) in axes fractions of the view."""
    return np.array([(p[0] - v.x0) / (v.x1 - v.x0), (p[1] - v.y0) / (v.y1 - v.y0)])


def _free_spot(
    end: npt.NDArray[np.float64],
    other: npt.NDArray[np.float64],
    v: _View,
    busy: list[npt.NDArray[np.float64]],
) -> npt.NDArray[np.float64]:
    """A point near ``end`` of the segment to ``other``, clear of the ``busy`` spots."""
    length = float(np.hypot(*(_fraction(other, v) - _fraction(end, v))))
    first = None
    for reach in (0.04, 0.09, 0.14, 0.2, 0.27, 0.35):
        t = min(reach / length, 0.5) if length > 0 else 0.0
        at = end + t * (other - end)
        first = at if first is None else first
        if all(float(np.hypot(*(_fraction(at, v) - b))) >= _CLEARANCE for b in busy):
            return at
    return first  # type: ignore[return-value]


def _label_offsets(path: npt.NDArray[np.float64], v: _View) -> list[npt.NDArray[np.float64]]:
    """Unit directions (in axes fractions) that point each vertex label away from the path."""
    sx, sy = v.x1 - v.x0, v.y1 - v.y0
    q = np.column_stack([path[:, 0] / sx, path[:, 1] / sy])
    out = []
    n = len(q)
    for i in range(n):
        u_in = _unit(*(q[i] - q[i - 1])) if i > 0 else np.zeros(2)
        u_out = _unit(*(q[i + 1] - q[i])) if i < n - 1 else np.zeros(2)
        away = u_in - u_out
        if np.hypot(*away) < 1e-6:  # straight through, or a lone point: go sideways
            along = u_in if i > 0 else u_out
            away = np.array([along[1], -along[0]]) if np.hypot(*along) > 0 else np.array([-1, -1])
        out.append(_unit(*away))
    return out


def figure(
    outcome: Outcome,
    *,
    title: str | None = None,
    size: tuple[float, float] = (9.0, 7.0),
    dpi: float = 100.0,
) -> Figure:
    """The impulse diagram of ``outcome`` (Figs. 3-4 of the seed) as a Figure.

    ``size`` is (width, height) in inches, at least (4, 3), and ``dpi`` the
    resolution of the PNG form, so a PNG is ``size * dpi`` pixels. Figures
    narrower than 6.5 in or lower than 5 in get short labels. ``title``
    replaces the default title, which names the Fig. 4 type in words. The
    figure has an Agg canvas attached and never touches pyplot.
    """
    width, height = _checked_size(outcome, title, size, dpi)
    o = outcome
    v = _view(o)
    # Font scale for the figure size; small figures get short labels and a side legend.
    fs = min(max(min(width / 9.0, height / 7.0), 0.8), 1.5)
    compact = width < 6.5 or height < 5.0
    fig = Figure(figsize=(width, height), dpi=dpi)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    ax.set_xlim(v.x0, v.x1)
    ax.set_ylim(v.y0, v.y1)
    ax.set_autoscale_on(False)
    s_line = _draw_regions(ax, o, v, compact)
    ax.axhline(0.0, color="#999999", linewidth=0.8, zorder=1)
    ax.axvline(0.0, color="#999999", linewidth=0.8, zorder=1)
    path = np.asarray(o.path, dtype=np.float64)
    aways = _label_offsets(path, v)
    _draw_lines(ax, o, v, s_line, path, aways, fs, compact)
    _draw_path(ax, o, v, path, aways, fs, compact)
    _draw_points(ax, o, compact)
    _label_axes(ax, v, fs, compact)
    _add_texts(fig, ax, o, v, title, width, height, fs, compact)
    return fig


def _checked_size(outcome: Outcome, title: str | None, size: tuple[float, float], dpi: float) -> tuple[float, float]:
    """Validate the arguments of :func:`figure`; return (width, height) in inches."""
    if not isinstance(outcome, Outcome):
        raise TypeError(f"outcome must be an impactbench.Outcome, got {type(outcome).__name__}")
    if title is not None and not isinstance(title, str):
        raise TypeError(f"title must be a string or None, got {type(title).__name__}")
    try:
        width, height = (float(s) for s in size)
    except (TypeError, ValueError):
        raise ValueError(f"size must be (width, height) in inches, got {size!r}") from None
    if not (math.isfinite(width) and math.isfinite(height)) or width < 4.0 or height < 3.0:
        raise ValueError(f"size must be (width, height) in inches, at least (4, 3) and finite; got {size!r}")
    if not isinstance(dpi, (int, float)) or not (math.isfinite(dpi) and dpi > 0):
        raise ValueError(f"dpi must be positive and finite, got {dpi!r}")
    return width, height


def _draw_regions(ax: Any, o: Outcome, v: _View, compact: bool) -> npt.NDArray[np.float64] | None:
    """Shade the regions of forward and backward sliding; return the clipped S = 0 line."""
    # Regions of forward and backward sliding (Fig. 3): S > 0 left of S = 0 since a > 0.
    n_s, d_s = (o.a, o.c), o.S0
    s_line = _clip_line(n_s, d_s, v)
    forward = 1 if o.S0 >= 0.0 else -1
    if o.S0 != 0.0:
        names = {1: "forward sliding", -1: "backward sliding"}
        sign_text = {1: "S > 0", -1: "S < 0"}
        f_label = f"{names[1]} ({sign_text[forward]})"
        b_label = f"{names[-1]} ({sign_text[-forward]})"
    elif compact:
        f_label, b_label = "S > 0", "S < 0"
    else:
        f_label = "sliding toward +x (S > 0)"
        b_label = "sliding toward \u2212x (S < 0)"
    for side, gid, color, hatch, label in (
        (forward, GID_FORWARD, _FORWARD_COLOR, "//", f_label),
        (-forward, GID_BACKWARD, _BACKWARD_COLOR, "\\\\", b_label),
    ):
        poly = _half_view(n_s, d_s, v, side, s_line)
        patch = Polygon(
            poly if poly is not None else np.zeros((3, 2)),
            closed=True,
            facecolor=(*_rgb(color), 0.07),
            edgecolor="none",
            hatch=hatch,
            label=label,
            zorder=0,
            gid=gid,
            visible=poly is not None,
        )
        patch.set_hatchcolor((*_rgb(color), 0.45))
        patch.set_hatch_linewidth(0.8)
        ax.add_patch(patch)
    return s_line


def _draw_lines(
    ax: Any,
    o: Outcome,
    v: _View,
    s_line: npt.NDArray[np.float64] | None,
    path: npt.NDArray[np.float64],
    aways: list[npt.NDArray[np.float64]],
    fs: float,
    compact: bool,
) -> None:
    """The no-sliding and maximum-compression lines with their S...S and C...C end labels."""
    busy = [_fraction(p, v) for p in path]
    busy += [_fraction(p, v) + _LABEL_REACH * a for p, a in zip(path, aways)]
    busy.append(_fraction(np.array(o.compression), v))
    c_line = _clip_line((o.c, o.b), o.C0, v)
    for pts, gid, color, style, letter, label in (
        (
            s_line,
            GID_NO_SLIDING,
            _S_COLOR,
            "-",
            "S",
            "no sliding S = 0" if compact else "no-sliding line S = 0 (eq. 14)",
        ),
        (
            c_line,
            GID_COMPRESSION,
            _C_COLOR,
            "--",
            "C",
            "max compression C = 0" if compact else "max compression C = 0 (eq. 15)",
        ),
    ):
        if pts is None:  # cannot happen for views built by _view; kept for safety
            continue
        ax.plot(pts[:, 0], pts[:, 1], style, color=color, linewidth=1.6, label=label, gid=gid, zorder=3)
        label_gid = GID_NO_SLIDING_LABEL if letter == "S" else GID_COMPRESSION_LABEL
        for k, (end, other) in enumerate(((pts[0], pts[1]), (pts[1], pts[0]))):
            at = _free_spot(end, other, v, busy)
            busy.append(_fraction(at, v))
            ax.annotate(
                letter,
                xy=(float(at[0]), float(at[1])),
                color=color,
                fontsize=12 * fs,
                fontweight="bold",
                ha="center",
                va="center",
                zorder=6,
                gid=f"{label_gid}-{k}",
                bbox={
                    "boxstyle": "round,pad=0.15",
                    "facecolor": "white",
                    "edgecolor": "none",
                    "alpha": 0.85,
                },
            )


def _draw_path(
    ax: Any,
    o: Outcome,
    v: _View,
    path: npt.NDArray[np.float64],
    aways: list[npt.NDArray[np.float64]],
    fs: float,
    compact: bool,
) -> None:
    """The path of the representative point, with arrows and vertex labels."""
    ax.plot(
        path[:, 0],
        path[:, 1],
        "-o",
        color=_INK,
        linewidth=2.2,
        markersize=4.5,
        label="path" if compact else "path of the representative point",
        gid=GID_PATH,
        zorder=5,
    )
    marks = [_fraction(np.array(o.compression), v)] + [_fraction(p, v) for p in path]
    for p, q in itertools.pairwise(path):
        length = float(np.hypot(*(_fraction(q, v) - _fraction(p, v))))
        if length < 0.08:  # too short to carry an arrow head
            continue
        t = next(
            (
                t
                for t in _ARROW_SPOTS
                if all(float(np.hypot(*(_fraction(p + t * (q - p), v) - m))) >= _CLEARANCE for m in marks)
            ),
            _ARROW_SPOTS[0],
        )
        half = min(0.03 / length, 0.2)
        ax.annotate(
            "",
            xy=tuple(p + (t + half) * (q - p)),
            xytext=tuple(p + (t - half) * (q - p)),
            arrowprops={
                "arrowstyle": "-|>",
                "color": _INK,
                "linewidth": 0,
                "mutation_scale": 16,
                "shrinkA": 0,
                "shrinkB": 0,
            },
            zorder=5,
        )
    halo = [patheffects.withStroke(linewidth=3, foreground="white")]
    for text, p, away in zip(vertex_labels(len(path)), path, aways):
        ax.annotate(
            text,
            xy=(float(p[0]), float(p[1])),
            xytext=tuple(11.0 * away),
            textcoords="offset points",
            ha="center",
            va="center",
            fontsize=12 * fs,
            fontweight="bold",
            color=_INK,
            path_effects=halo,
            zorder=7,
            gid=f"{GID_VERTEX_LABEL}-{text}",
        )


def _draw_points(ax: Any, o: Outcome, compact: bool) -> None:
    """The points where compression ends and where the impact ends."""
    Fc, Nc = o.compression
    ax.plot(
        [Fc],
        [Nc],
        "D",
        color=_C_COLOR,
        markersize=7,
        markeredgecolor="white",
        label="max compression" if compact else f"max compression ({format_number(Fc)}, {format_number(Nc)})",
        gid=GID_COMPRESSION_POINT,
        zorder=6,
    )
    ax.plot(
        [o.I_F],
        [o.I_N],
        "*",
        color=_END_COLOR,
        markersize=14,
        markeredgecolor="white",
        label="end of impact" if compact else f"end of impact ({format_number(o.I_F)}, {format_number(o.I_N)})",
        gid=GID_END_POINT,
        zorder=6,
    )


class _PlainScientific(ScalarFormatter):
    """Tick labels in plain text, the axis's power of ten written ``\u00d710\u207b\u00b3`` (as
    matplotlib's mathtext would draw it, without parsing mathtext for every label: that
    parsing was a sixth of the dashboard's drawing time)."""

    def get_offset(self) -> str:
        plain = super().get_offset()  # e.g. "1e\u22126", "+1.5" or "1e\u22126+1.5"
        return re.sub(r"1e([\u2212-]?\d+)", lambda m: "\u00d7" + _power_of_ten(m.group(1)), plain)


def _power_of_ten(exponent: str) -> str:
    return format_number(10.0 ** int(exponent.replace("\u2212", "-")))


def _label_axes(ax: Any, v: _View, fs: float, compact: bool) -> None:
    """Axis labels, ticks, grid, and a note when the axes have different scales."""
    if compact:
        ax.set_xlabel("$I_F$ (N\u00b7s)", fontsize=10 * fs)
        ax.set_ylabel("$I_N$ (N\u00b7s)", fontsize=10 * fs)
    else:
        ax.set_xlabel("$I_F$, friction impulse (N\u00b7s)", fontsize=10 * fs)
        ax.set_ylabel("$I_N$, normal impulse on body 1 (N\u00b7s)", fontsize=10 * fs)
    ax.tick_params(labelsize=9 * fs)
    ax.xaxis.set_major_formatter(_PlainScientific())
    ax.yaxis.set_major_formatter(_PlainScientific())
    ax.ticklabel_format(style="sci", scilimits=(-3, 4), useMathText=False)
    ax.xaxis.get_offset_text().set_fontsize(9 * fs)
    ax.yaxis.get_offset_text().set_fontsize(9 * fs)
    ax.grid(True, color="#dddddd", linewidth=0.6, zorder=0)
    ax.set_axisbelow(True)
    if not v.equal_scale:
        ax.text(
            1.0,
            1.01,
            "axes to different scales" if compact else "I_F and I_N axes drawn to different scales",
            transform=ax.transAxes,
            fontsize=8 * fs,
            color="#666666",
            va="bottom",
            ha="right",
        )


def _add_texts(
    fig: Figure,
    ax: Any,
    o: Outcome,
    v: _View,
    title: str | None,
    width: float,
    height: float,
    fs: float,
    compact: bool,
) -> None:
    """Title, caption and legend, placed around the axes."""
    title_size = (10.5 if compact else 12) * fs
    caption_size = (8 if compact else 9) * fs
    heading = fig.suptitle(
        _wrap((_title(o) if title is None else title).split(" "), " ", width, title_size),
        fontsize=title_size,
        y=1.0 - _PAD / height,
        va="top",
    )
    caption = fig.supxlabel(
        _wrap(_caption(o), ",  ", width, caption_size),
        fontsize=caption_size,
        color="#333333",
        y=_PAD / height,
        va="bottom",
    )
    _arrange(
        fig,
        ax,
        v.box_aspect,
        heading,
        caption,
        (8.5 if compact else 9) * fs,
        prefer_below=height > 1.2 * width or (not compact and v.box_aspect < 0.9),
    )


def _arrange(
    fig: Figure,
    ax: Any,
    aspect: float,
    heading: Text,
    caption: Text,
    legend_size: float,
    *,
    prefer_below: bool,
) -> None:
    """Place the axes (box of height/width ``aspect``) and the legend by measuring the texts.

    A manual layout: matplotlib's layout engines do not keep a fixed-aspect
    axes and a legend outside it within a small figure. The legend goes to
    the right unless ``prefer_below`` or it would leave the axes too narrow.
    """
    renderer = fig.canvas.get_renderer()  # type: ignore[attr-defined]
    W, H = fig.bbox.width, fig.bbox.height
    pad = _PAD * fig.dpi
    top = H - pad - heading.get_window_extent(renderer).height - pad
    bottom = pad + caption.get_window_extent(renderer).height + pad
    handles, labels = ax.get_legend_handles_labels()

    def decorations(box: tuple[float, float, float, float]) -> tuple[float, ...]:
        """Room taken by tick labels, axis labels and notes around an axes at ``box`` (px)."""
        _set_box(ax, box, W, H)
        tight = ax.get_tightbbox(renderer)
        frame = ax.get_window_extent(renderer)
        return (
            max(frame.x0 - tight.x0, 0.0),
            max(frame.y0 - tight.y0, 0.0),
            max(tight.x1 - frame.x1, 0.0),
            max(tight.y1 - frame.y1, 0.0),
        )

    def place(below: bool) -> tuple[Any, tuple[float, float, float, float]]:
        legend = fig.legend(
            handles,
            labels,
            fontsize=legend_size,
            framealpha=1.0,
            ncols=2 if below else 1,
            loc="upper left",
            borderaxespad=0.0,
        )
        size = legend.get_window_extent(renderer)
        area = [
            pad,
            bottom + (size.height + pad if below else 0.0),
            W - pad - (0.0 if below else size.width + pad),
            top,
        ]
        box = _fit_box(area, (0.0, 0.0, 0.0, 0.0), aspect)
        for _ in range(2):  # measure, fit, measure again: tick labels follow the size
            dl, db, dr, dt = decorations(box)
            box = _fit_box(area, (dl, db, dr, dt), aspect)
        _set_box(ax, box, W, H)
        return legend, (box[0] - dl, box[1] - db, box[2] + dr, box[3] + dt)

    below = prefer_below
    legend, outer = place(below)
    if not below and outer[2] - outer[0] < 0.45 * W:  # a legend at the side would squeeze
        legend.remove()
        below = True
        legend, outer = place(below)
    if below:
        legend.set_loc("upper center")
        legend.set_bbox_to_anchor((0.5 * (outer[0] + outer[2]) / W, (outer[1] - pad) / H))
    else:
        legend.set_bbox_to_anchor(((outer[2] + pad) / W, outer[3] / H))


def _set_box(ax: Any, box: tuple[float, float, float, float], W: float, H: float) -> None:
    """Put the axes frame at ``box`` = (x0, y0, x1, y1) pixels of a W x H figure."""
    ax.set_position((box[0] / W, box[1] / H, (box[2] - box[0]) / W, (box[3] - box[1]) / H))


def _fit_box(
    area: list[float], deco: tuple[float, float, float, float], aspect: float
) -> tuple[float, float, float, float]:
    """The largest box of height/width ``aspect`` centred in ``area`` less ``deco`` (px)."""
    dl, db, dr, dt = deco
    x0, y0, x1, y1 = area[0] + dl, area[1] + db, area[2] - dr, area[3] - dt
    w, h = max(x1 - x0, 1.0), max(y1 - y0, 1.0)
    if h > w * aspect:
        y0 += 0.5 * (h - w * aspect)
        h = w * aspect
    else:
        x0 += 0.5 * (w - h / aspect)
        w = h / aspect
    return x0, y0, x0 + w, y0 + h


def _wrap(parts: list[str], sep: str, width: float, fontsize: float) -> str:
    """``parts`` joined by ``sep``, broken into lines no wider than the figure.

    ``width`` is the figure's width in inches; text is estimated at 0.52 em a
    character.
    """
    room = max(int(0.94 * width * 72.0 / (0.52 * fontsize)), 1)
    lines: list[str] = []
    for part in parts:
        if lines and len(lines[-1]) + len(sep) + len(part) <= room:
            lines[-1] += sep + part
        else:
            lines.append(part)
    return "\n".join(line.strip() for line in lines)


def _rgb(color: str) -> tuple[float, float, float]:
    """An ``#rrggbb`` colour as three floats in [0, 1]."""
    return tuple(int(color[i : i + 2], 16) / 255.0 for i in (1, 3, 5))  # type: ignore[return-value]


def _render(outcome: Outcome, fmt: str, **kw: Any) -> bytes:
    """The figure as ``fmt`` ("svg" or "png") bytes, without dates so output is reproducible."""
    fig = figure(outcome, **kw)
    buf = io.BytesIO()
    metadata: dict[str, Any] = {"Date": None} if fmt == "svg" else {"Software": None}
    fig.savefig(buf, format=fmt, dpi=fig.dpi, metadata=metadata)
    return buf.getvalue()


def to_svg(outcome: Outcome, **kw: Any) -> str:
    """The impulse diagram as an SVG document; ``kw`` as for :func:`figure`."""
    return _render(outcome, "svg", **kw).decode("utf-8")


def to_png(outcome: Outcome, **kw: Any) -> bytes:
    """The impulse diagram as PNG bytes, ``size * dpi`` pixels; ``kw`` as for :func:`figure`."""
    return _render(outcome, "png", **kw)


def save(outcome: Outcome, path: str | os.PathLike[str], **kw: Any) -> Path:
    """Write the impulse diagram to ``path`` as SVG or PNG, chosen by its suffix.

    Returns the path written. Raises ``ValueError`` naming the suffix for any
    other suffix (checked before drawing).
    """
    target = Path(path)
    suffix = target.suffix.lower()
    if suffix not in (".svg", ".png"):
        raise ValueError(f"path suffix must be .svg or .png, got {target.suffix or '(none)'!r} in {str(target)!r}")
    data = _render(outcome, suffix[1:], **kw)
    target.write_bytes(data)
    return target
