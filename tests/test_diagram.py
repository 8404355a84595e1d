"""Tests of the impulse-diagram figure (seed Figs. 3-4), ``impactbench.diagram``.

The cases come from the solver. Their Fig. 4 types follow from the seed's
"Types of impulse diagrams" with the constants of eq. (13):

- a sphere (k**2 = 2/5 r**2) on fixed ground, cg above the contact
  (x = 0, y = r): a = 1/M + r**2/(M k**2) = 3.5/M, b = 1/M, c = 0. With
  S0 = u it slides until a*mu*I_N = S0 (eq. 11), I_N = S0/(3.5 mu); the impact
  ends at I_N = (1 + e) times its value at C = 0 (Poisson's e). For
  M = 1, e = 0.5, C0 = 2: C = C0 - b*I_N (eq. 12, c = 0) vanishes at I_N = 2,
  the impact ends at I_N = 3, so mu = 0.3 slides throughout when S0 > 3.15
  (type a, S0 = 5) and stops first when S0 < 3.15 (type b, S0 = 0.5);
- a uniform rod of length 1 striking with one end, cg at (cos th, sin th)/2:
  c = x*y/(M k**2) > 0, so with S0 > 0 friction reverses its sense after
  sliding stops; it holds (type c) when |c| <= mu*a, else sliding reverses
  (type d). th = 0.5: a = 1.690, c = 1.262, so mu = 0.8 gives c and mu = 0.3 d.
  With S0 < 0 (u = -3, mu = 0.1) it slides throughout (type a) and its
  slanted no-sliding line passes beside the path, not through its box.
"""

from __future__ import annotations

import functools
import math
import struct
import subprocess
import sys
import warnings
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Polygon
from matplotlib.text import Text

import impactbench as ib
from impactbench import diagram as dg

R = 0.1
GROUND = ib.Body.fixed()


def sphere(u: float, *, mass: float = 1.0, v: float = -2.0) -> ib.Body:
    """A solid sphere of radius R resting its lowest point on the contact."""
    return ib.Body(mass=mass, k=math.sqrt(0.4) * R, x=0.0, y=R, u=u, v=v)


def rod(theta: float, u: float) -> ib.Body:
    """A uniform rod of length 1 touching with one end, at angle theta to the ground."""
    return ib.Body(
        mass=1.0,
        k=1.0 / math.sqrt(12.0),
        x=0.5 * math.cos(theta),
        y=0.5 * math.sin(theta),
        u=u,
        v=-2.0,
    )


CASES: dict[str, tuple[ib.Outcome, str]] = {
    "a-sphere": (ib.solve(sphere(5.0), GROUND, e=0.5, mu=0.3), "a"),
    "b-sphere": (ib.solve(sphere(0.5), GROUND, e=0.5, mu=0.3), "b"),
    "c-rod": (ib.solve(rod(0.5, 0.3), GROUND, e=0.5, mu=0.8), "c"),
    "d-rod": (ib.solve(rod(0.5, 0.3), GROUND, e=0.5, mu=0.3), "d"),
    "d-lcp": (ib.solve(rod(0.5, 0.3), GROUND, e=0.5, mu=0.3, law="newton-lcp"), "d"),
    "b-S0-zero-c-zero": (ib.solve(sphere(0.0), GROUND, e=0.5, mu=0.3), "b"),
    "a-S0-zero": (ib.solve(rod(0.5, 0.0), GROUND, e=0.5, mu=0.3), "a"),
    # |c| > a: a no-sliding line flatter than 45 degrees (x*y > k**2 + y**2).
    "d-flat-line": (
        ib.solve(ib.Body(mass=1.0, k=0.1, x=1.0, y=0.2, u=0.5, v=-2.0), GROUND, e=0.5, mu=0.3),
        "d",
    ),
    "b-tiny": (ib.solve(sphere(1e-3, mass=1e-6, v=-2e-3), GROUND, e=0.5, mu=0.3), "b"),
    "c-huge": (
        ib.solve(
            ib.Body(mass=1e4, k=math.sqrt(0.4) * R, x=0.03, y=R, u=300.0, v=-200.0),
            GROUND,
            e=0.5,
            mu=0.3,
        ),
        "c",
    ),
    # A slanted no-sliding line that misses the path's box (c > 0, S0 < 0).
    "a-slanted-line-aside": (ib.solve(rod(0.5, -3.0), GROUND, e=0.5, mu=0.1), "a"),
    "a-far-line": (ib.solve(sphere(100.0), GROUND, e=0.5, mu=0.3), "a"),
    "c-two-bodies-stronge": (
        ib.solve(
            ib.Body(mass=2.0, k=0.3, x=0.1, y=0.5, u=1.0, v=-2.0),
            ib.Body(mass=3.0, k=0.2, x=-0.2, y=0.3, u=-0.5, v=0.5, omega=1.0),
            e=0.8,
            mu=0.2,
            mu_static=0.3,
            law="stronge",
        ),
        "c",
    ),
}


@functools.cache
def drawn(name: str) -> Figure:
    """The default figure of a case, built once (tests only read it)."""
    return dg.figure(CASES[name][0])


def by_gid(fig: Figure, gid: str) -> list:
    """Every artist of the figure with this gid."""
    return fig.findobj(lambda artist: artist.get_gid() == gid)


def line(fig: Figure, gid: str) -> np.ndarray:
    """The (n, 2) data of the one Line2D with this gid."""
    (artist,) = [a for a in by_gid(fig, gid) if isinstance(a, Line2D)]
    return np.asarray(artist.get_xydata(), dtype=np.float64)


def text_of(fig: Figure, content: str) -> Text:
    """The one Text artist of the figure showing ``content``."""
    (text,) = [t for t in fig.findobj(Text) if t.get_text() == content]
    return text


def legend_texts(fig: Figure) -> list[str]:
    (legend,) = fig.legends
    return [t.get_text() for t in legend.get_texts()]


def test_cases_have_the_intended_types() -> None:
    """The fixtures above are the Fig. 4 types their docstring derives."""
    for name, (outcome, kind) in CASES.items():
        assert outcome.diagram == kind, name
    assert CASES["b-S0-zero-c-zero"][0].c == 0.0 and CASES["b-S0-zero-c-zero"][0].S0 == 0.0
    assert abs(CASES["d-flat-line"][0].c) > CASES["d-flat-line"][0].a


@pytest.mark.parametrize("name", sorted(CASES))
def test_plotted_path_is_the_outcome_path(name: str) -> None:
    outcome, _ = CASES[name]
    fig = drawn(name)
    np.testing.assert_array_equal(line(fig, dg.GID_PATH), outcome.path)
    np.testing.assert_array_equal(line(fig, dg.GID_END_POINT), [[outcome.I_F, outcome.I_N]])
    np.testing.assert_array_equal(line(fig, dg.GID_COMPRESSION_POINT), [list(outcome.compression)])


@pytest.mark.parametrize("name", sorted(CASES))
def test_lines_satisfy_eqs_11_and_12_and_are_clipped_to_the_view(name: str) -> None:
    """S = S0 - a I_F - c I_N = 0 (eq. 11) and C = C0 - c I_F - b I_N = 0 (eq. 12)."""
    o, _ = CASES[name]
    fig = drawn(name)
    ax = fig.axes[0]
    (x0, x1), (y0, y1) = ax.get_xlim(), ax.get_ylim()
    for gid, d, p, q in ((dg.GID_NO_SLIDING, o.S0, o.a, o.c), (dg.GID_COMPRESSION, o.C0, o.c, o.b)):
        pts = line(fig, gid)
        assert pts.shape == (2, 2), gid
        F, N = pts[:, 0], pts[:, 1]
        residual = d - p * F - q * N
        scale = abs(d) + abs(p * F) + abs(q * N)
        assert np.all(np.abs(residual) <= 1e-12 * scale), (gid, residual, scale)
        # Clipped to the view, and a visible piece of it: the ends lie on the frame.
        span_x, span_y = x1 - x0, y1 - y0
        assert np.all((x0 - 1e-12 * span_x <= F) & (F <= x1 + 1e-12 * span_x)), gid
        assert np.all((y0 - 1e-12 * span_y <= N) & (N <= y1 + 1e-12 * span_y)), gid
        length = math.hypot((F[1] - F[0]) / span_x, (N[1] - N[0]) / span_y)
        assert length > 0.35, (gid, length)
        on_frame = (
            np.isclose(F, x0, rtol=0, atol=1e-9 * span_x)
            | np.isclose(F, x1, rtol=0, atol=1e-9 * span_x)
            | np.isclose(N, y0, rtol=0, atol=1e-9 * span_y)
            | (np.isclose(N, y1, rtol=0, atol=1e-9 * span_y))
        )
        assert on_frame.all(), gid


@pytest.mark.parametrize("name", sorted(CASES))
def test_view_holds_the_path_with_a_margin(name: str) -> None:
    o, _ = CASES[name]
    ax = drawn(name).axes[0]
    (x0, x1), (y0, y1) = ax.get_xlim(), ax.get_ylim()
    pts = np.vstack([o.path, [list(o.compression)]])
    assert x0 < pts[:, 0].min() and pts[:, 0].max() < x1
    assert y0 < pts[:, 1].min() and pts[:, 1].max() < y1
    # A margin: no point within 3 % of the frame.
    fx = (pts[:, 0] - x0) / (x1 - x0)
    fy = (pts[:, 1] - y0) / (y1 - y0)
    assert np.all((fx > 0.03) & (fx < 0.97) & (fy > 0.03) & (fy < 0.97))


def test_c_zero_no_sliding_line_is_vertical_at_S0_over_a() -> None:
    """c == 0: eq. (14) degenerates to I_F = S0/a (no division by c)."""
    o, _ = CASES["b-sphere"]
    assert o.c == 0.0
    pts = line(drawn("b-sphere"), dg.GID_NO_SLIDING)
    assert np.all(pts[:, 0] == o.S0 / o.a)
    assert pts[0, 1] != pts[1, 1]


def test_regions_lie_on_the_right_side_of_the_no_sliding_line() -> None:
    """Forward (hatch /) is where S has the sign of S0, backward (hatch \\) the other side."""
    for name in ("a-sphere", "d-rod", "a-far-line", "d-flat-line"):
        o, _ = CASES[name]
        fig = drawn(name)
        for gid, hatch, sign in ((dg.GID_FORWARD, "//", 1.0), (dg.GID_BACKWARD, "\\\\", -1.0)):
            (patch,) = [a for a in by_gid(fig, gid) if isinstance(a, Polygon)]
            assert patch.get_hatch() == hatch
            xy = patch.get_xy()
            S = o.S0 - o.a * xy[:, 0] - o.c * xy[:, 1]
            # Vertices on the line have S ~ 0; every other vertex is on the stated side.
            tol = 1e-9 * (abs(o.S0) + o.a * np.abs(xy[:, 0]).max() + abs(o.c) * np.abs(xy[:, 1]).max())
            assert np.all(sign * math.copysign(1.0, o.S0) * S >= -tol), (name, gid)
            assert np.any(sign * math.copysign(1.0, o.S0) * S > tol), (name, gid)
        texts = legend_texts(fig)
        assert any(t.startswith("forward sliding") for t in texts)
        assert any(t.startswith("backward sliding") for t in texts)


def test_S0_zero_names_the_sides_by_the_sign_of_S() -> None:
    o, _ = CASES["a-S0-zero"]
    fig = drawn("a-S0-zero")
    texts = legend_texts(fig)
    assert any("S > 0" in t for t in texts) and any("S < 0" in t for t in texts)
    assert not any("forward" in t or "backward" in t for t in texts)
    (patch,) = [a for a in by_gid(fig, dg.GID_FORWARD) if isinstance(a, Polygon)]
    xy = patch.get_xy()
    S = -o.a * xy[:, 0] - o.c * xy[:, 1]
    assert np.all(S >= -1e-12) and np.any(S > 1e-6)


@pytest.mark.parametrize(
    ("name", "fmt"),
    [
        ("b-S0-zero-c-zero", "svg"),
        ("b-S0-zero-c-zero", "png"),
        ("a-S0-zero", "svg"),
        ("b-tiny", "png"),
        ("c-huge", "png"),
    ],
)
def test_degenerate_and_extreme_cases_draw_without_warnings(name: str, fmt: str) -> None:
    o, _ = CASES[name]
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        if fmt == "svg":
            assert dg.to_svg(o, size=(6.0, 5.0)).lstrip().startswith("<?xml")
        else:
            assert dg.to_png(o, size=(6.0, 5.0), dpi=40).startswith(b"\x89PNG\r\n\x1a\n")
    assert caught == [], [str(w.message) for w in caught]


def test_svg_is_xml_with_vertex_and_line_labels() -> None:
    o, _ = CASES["d-rod"]
    assert len(o.path) == 3
    svg = dg.to_svg(o)
    parser = ET.XMLParser(target=ET.TreeBuilder(insert_comments=True))
    root = ET.fromstring(svg, parser=parser)
    assert root.tag == "{http://www.w3.org/2000/svg}svg"
    ids = {el.get("id") for el in root.iter() if el.get("id")}
    for wanted in (
        "vertex-label-0",
        "vertex-label-1",
        "vertex-label-2",
        dg.GID_PATH,
        dg.GID_NO_SLIDING,
        dg.GID_COMPRESSION,
        f"{dg.GID_NO_SLIDING_LABEL}-0",
        f"{dg.GID_NO_SLIDING_LABEL}-1",
        f"{dg.GID_COMPRESSION_LABEL}-0",
        f"{dg.GID_COMPRESSION_LABEL}-1",
        dg.GID_FORWARD,
        dg.GID_BACKWARD,
        dg.GID_COMPRESSION_POINT,
        dg.GID_END_POINT,
    ):
        assert wanted in ids, wanted
    # Matplotlib draws glyphs as paths and keeps each string as a comment.
    comments = [el.text.strip() for el in root.iter() if el.tag is ET.Comment and el.text]
    assert any(c.startswith("no-sliding line S = 0") for c in comments)
    assert any(c.startswith("max compression C = 0") for c in comments)
    assert comments.count("S") == 2 and comments.count("C") == 2


def test_vertex_labels_follow_fig_4() -> None:
    """0, 1, 2 as in Fig. 4; a one-segment path is 0-2 (Fig. 4a's '0-2 path')."""
    for name, expected in (
        ("d-rod", ["0", "1", "2"]),
        ("a-sphere", ["0", "2"]),
        ("d-lcp", ["0", "2"]),
    ):
        o, _ = CASES[name]
        fig = drawn(name)
        labels = [t for t in fig.findobj(Text) if (t.get_gid() or "").startswith(dg.GID_VERTEX_LABEL + "-")]
        assert [t.get_text() for t in labels] == expected, name
        # Each label is anchored at its vertex.
        for t, vertex in zip(labels, o.path):
            np.testing.assert_array_equal(t.xy, vertex)


def test_newton_lcp_path_is_one_straight_segment() -> None:
    o, _ = CASES["d-lcp"]
    np.testing.assert_array_equal(line(drawn("d-lcp"), dg.GID_PATH), [[0.0, 0.0], [o.I_F, o.I_N]])


def test_caption_names_regime_type_law_coefficients_and_impulses() -> None:
    o, _ = CASES["c-two-bodies-stronge"]
    fig = dg.figure(o, title="Two free bodies")
    assert fig.get_suptitle() == "Two free bodies"
    caption = fig.get_supxlabel()
    for part in (
        "sticking",
        "type c",
        "law stronge",
        "e = 0.8",
        "\u03bc = 0.2",
        "static 0.3",
        f"I_N = {dg.format_number(o.I_N)} N\u00b7s",
        f"I_F = {dg.format_number(o.I_F)} N\u00b7s",
    ):
        assert part in caption, part
    assert "Fig. 4c" in dg.figure(o).get_suptitle()


def test_format_number() -> None:
    """4 significant digits; powers of ten outside [1e-4, 1e4) as x10 with superscripts."""
    assert dg.format_number(0.0) == "0"
    assert dg.format_number(-0.0) == "0"
    assert dg.format_number(0.5) == "0.5"
    assert dg.format_number(-0.30697) == "\u22120.307"
    assert dg.format_number(2.857142e-10) == "2.857\u00d710\u207b\u00b9\u2070"
    assert dg.format_number(4.1379e5) == "4.138\u00d710\u2075"
    assert dg.format_number(1e6) == "10\u2076"


def test_png_signature_and_requested_size() -> None:
    png = dg.to_png(CASES["c-rod"][0], size=(6.0, 4.0), dpi=50)
    assert png[:8] == b"\x89PNG\r\n\x1a\n"
    assert png[12:16] == b"IHDR"
    width, height = struct.unpack(">II", png[16:24])
    assert (width, height) == (300, 200)


def test_save_by_suffix(tmp_path: Path) -> None:
    o, _ = CASES["b-sphere"]
    svg_path = dg.save(o, tmp_path / "fig.svg")
    png_path = dg.save(o, str(tmp_path / "fig.PNG"), size=(4.0, 3.0), dpi=50)
    assert svg_path == tmp_path / "fig.svg" and isinstance(svg_path, Path)
    ET.fromstring(svg_path.read_bytes())
    data = png_path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    assert struct.unpack(">II", data[16:24]) == (200, 150)


@pytest.mark.parametrize("filename", ["fig.pdf", "fig", "fig.svg.gz"])
def test_bad_suffix_raises_value_error_naming_it(tmp_path: Path, filename: str) -> None:
    target = tmp_path / filename
    suffix = target.suffix or "(none)"
    with pytest.raises(ValueError, match=f"suffix.*{suffix.replace('.', '[.]')}"):
        dg.save(CASES["a-sphere"][0], target)
    assert not target.exists()


def test_bad_arguments() -> None:
    o, _ = CASES["a-sphere"]
    with pytest.raises(ValueError, match="size"):
        dg.figure(o, size=(0.0, 4.0))
    with pytest.raises(ValueError, match="size"):
        dg.figure(o, size=(3.5, 3.0))  # below the smallest legible figure, 4 x 3 in
    with pytest.raises(ValueError, match="dpi"):
        dg.figure(o, dpi=-1.0)
    with pytest.raises(ValueError, match="size"):
        dg.figure(o, size=(5.0, 4.0, 1.0))  # type: ignore[arg-type]
    with pytest.raises(TypeError, match="outcome"):
        dg.figure(o.to_dict())  # type: ignore[arg-type]
    with pytest.raises(TypeError, match="title"):
        dg.figure(o, title=3)  # type: ignore[arg-type]


def test_figure_is_agg_and_never_imports_pyplot() -> None:
    """Safe in a server: an Agg canvas of its own, pyplot never imported (fresh interpreter)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    assert isinstance(dg.figure(CASES["a-sphere"][0]).canvas, FigureCanvasAgg)
    script = (
        "import sys, impactbench as ib, impactbench.diagram as dg\n"
        "o = ib.solve(ib.Body(mass=1.0, k=0.1, y=0.1, u=1.0, v=-1.0), ib.Body.fixed(), e=0.5, mu=0.3)\n"
        "dg.to_png(o, size=(4.0, 3.0), dpi=30)\n"
        "print('matplotlib.pyplot' in sys.modules)\n"
    )
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=60, check=True)
    assert done.stdout.strip() == "False"


@pytest.mark.parametrize(
    ("name", "size"),
    [
        ("d-rod", (4.0, 3.0)),
        ("d-rod", (5.0, 5.0)),
        ("d-rod", (4.0, 6.0)),
        ("d-rod", (12.0, 4.0)),
        ("a-far-line", (4.0, 3.0)),
        ("a-far-line", (9.0, 7.0)),
    ],
)
def test_title_legend_axes_and_caption_fit_inside_the_figure(name: str, size: tuple[float, float]) -> None:
    fig = dg.figure(CASES[name][0], size=size, dpi=50)
    renderer = fig.canvas.get_renderer()
    frame = fig.bbox
    (legend,) = fig.legends
    boxes = {
        "title": text_of(fig, fig.get_suptitle()).get_window_extent(renderer),
        "caption": text_of(fig, fig.get_supxlabel()).get_window_extent(renderer),
        "legend": legend.get_window_extent(renderer),
        "axes": fig.axes[0].get_tightbbox(renderer),
    }
    for what, box in boxes.items():
        assert frame.x0 - 0.5 <= box.x0 and box.x1 <= frame.x1 + 0.5, (what, box, frame)
        assert frame.y0 - 0.5 <= box.y0 and box.y1 <= frame.y1 + 0.5, (what, box, frame)
    # The legend does not cover the axes' frame.
    assert not legend.get_window_extent(renderer).overlaps(fig.axes[0].get_window_extent(renderer))


def test_equal_scales_show_the_seed_geometry() -> None:
    """One N*s is as long on both axes, so the sliding path makes the angle atan(mu)."""
    fig = dg.figure(CASES["d-rod"][0])
    ax = fig.axes[0]
    box = ax.get_window_extent(fig.canvas.get_renderer())
    (x0, x1), (y0, y1) = ax.get_xlim(), ax.get_ylim()
    assert (x1 - x0) / box.width == pytest.approx((y1 - y0) / box.height, rel=1e-6)
    # A no-sliding line 30 box sizes away cannot keep equal scales and says so.
    far = dg.figure(CASES["a-far-line"][0])
    assert any("different scales" in t.get_text() for t in far.axes[0].texts)


def test_tick_labels_are_plain_text_with_the_power_of_ten_as_superscripts() -> None:
    """A micro-scale impact (impulses of a few 1e-6 N*s): the axes carry their power of ten as
    ``\u00d710\u207b\u2076`` and no tick label is mathtext (whose parsing, label by label, was a sixth
    of the dashboard's drawing)."""
    out = ib.solve(ib.Body(mass=1e-3, k=0.01, y=0.01, u=0.001, v=-0.002), ib.Body.fixed(), e=0.5, mu=0.3)
    fig = dg.figure(out)
    fig.canvas.draw()
    ax = fig.axes[0]
    assert ax.xaxis.get_offset_text().get_text() == ax.yaxis.get_offset_text().get_text() == "\u00d710\u207b\u2076"
    labels = [t.get_text() for t in (*ax.get_xticklabels(), *ax.get_yticklabels())]
    assert labels and not any("$" in t for t in labels)
    assert "\u22121.0" in labels, "negative ticks keep the minus sign"
