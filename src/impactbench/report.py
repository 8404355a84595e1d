"""The HTML dashboard of a results store: ``impactbench report STORE --out DIR``.

``write_report`` writes ``DIR/index.html``, one self-contained page (inline
CSS, figures as ``data:`` URIs, a few lines of plain JavaScript for the
per-scene table, nothing from the network) about the newest run of the
store (or a chosen one), with the history of every run before it:

- the header: run date, commit, machine, impactbench and engine versions, suite;
- a summary per engine x regime x preset: median, p90, worst, failure rate,
  time per impact;
- speed against error (Pareto fronts), error distributions, the regime
  confusion matrix, heat maps over a family's parameters;
- the worst cases, replayed again from the stored scene and settings so the
  engine's own impulse path can be drawn over the analytic diagram;
- the laws and the engines against measured impacts, when given a score;
- failures by category and engine; history across runs; the per-scene table;
- three dimensions: the 3-D families' coverage, summary, speed against error
  and heat maps, and the rotation probe (spread per engine and preset, and
  the deviation per angle).

The error shown is the store column ``physics_velocity`` unless told
otherwise (velocity error over the approach speed C0, against Routh-Poisson).
"""

from __future__ import annotations

import html
import json
import math
from collections import Counter
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from . import figures
from .store import FAILURE_CATEGORIES, ProbeRecord, ReplayRecord, RunRecord, Store

if TYPE_CHECKING:
    from .measured import ModelScore, Score

__all__ = ["DEFAULT_METRIC", "GroupSummary", "summarise", "write_report"]

DEFAULT_METRIC = "physics_velocity"
"""The store column the dashboard ranks and plots by."""
_HARD_NOTE = (
    "Scenes of the <i>hard</i> family (grazing incidence, extreme mass ratios, regime edges) sit where an "
    "engine's contact model changes character: a small error in the contact normal or a one-step impulse "
    "there moves the answer across a regime boundary, so their errors are the largest and are kept apart."
)


@dataclass(frozen=True, slots=True)
class GroupSummary:
    """One engine x regime x preset of a run: the error statistics of its replays."""

    engine: str
    regime: str
    preset: str
    n: int
    """Replays in the group, failed ones included."""
    failed: int
    """Replays whose status is not ``ok``."""
    median: float | None
    p90: float | None
    worst: float | None
    """Largest error over the group's ok replays (dimensionless; None when none has a value)."""
    worst_scene: str
    worst_family: str
    time_s: float | None
    """Median time per impact over the ok replays, s."""

    @property
    def failure_rate(self) -> float:
        return self.failed / self.n if self.n else 0.0


def _values(records: Iterable[ReplayRecord], metric: str) -> list[tuple[float, ReplayRecord]]:
    """(|value|, record) of each ok record with a finite ``metric``."""
    out = []
    for record in records:
        value = record.metrics.get(metric)
        if record.status == "ok" and value is not None and math.isfinite(value):
            out.append((abs(value), record))
    return out


def summarise(records: Sequence[ReplayRecord], metric: str = DEFAULT_METRIC) -> list[GroupSummary]:
    """One :class:`GroupSummary` per engine x regime x named preset (``sweep`` rungs left out)."""
    groups: dict[tuple[str, str, str], list[ReplayRecord]] = {}
    for record in records:
        if record.preset != "sweep":
            regime = "hard" if record.family == "hard" else record.regime
            groups.setdefault((record.engine, regime, record.preset), []).append(record)
    order = {r: i for i, r in enumerate((*figures.REGIMES, "hard"))}
    summaries = []
    for (engine, regime, preset), group in sorted(groups.items(), key=lambda kv: (order[kv[0][1]], kv[0])):
        scored = _values(group, metric)
        times = [r.time_per_impact_s for r in group if r.status == "ok" and r.time_per_impact_s is not None]
        values = np.array([v for v, _ in scored])
        worst = max(scored, key=lambda item: item[0]) if scored else None
        summaries.append(
            GroupSummary(
                engine=engine,
                regime=regime,
                preset=preset,
                n=len(group),
                failed=sum(r.status != "ok" for r in group),
                median=float(np.median(values)) if scored else None,
                p90=float(np.quantile(values, 0.9)) if scored else None,
                worst=worst[0] if worst else None,
                worst_scene=worst[1].scene_name if worst else "",
                worst_family=worst[1].family if worst else "",
                time_s=float(np.median(times)) if times else None,
            )
        )
    return summaries


# -- small HTML pieces ------------------------------------------------------------------


def _e(text: object) -> str:
    return html.escape(str(text))


def _num(value: float | None, digits: int = 3) -> str:
    return "&ndash;" if value is None or not math.isfinite(value) else f"{value:.{digits}g}"


def _table(headers: Sequence[str], rows: Sequence[Sequence[str]], *, css: str = "") -> str:
    """An HTML table; cells are given as HTML already escaped."""
    head = "".join(f"<th>{_e(h)}</th>" for h in headers)
    body = "".join("<tr>" + "".join(f"<td>{c}</td>" for c in row) + "</tr>" for row in rows)
    return f'<table class="{css}"><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>'


def _figure(fig: figures.Figure, caption: str, *, alt: str, fmt: str = "svg") -> str:
    """A figure shown at its natural size (inches x dpi; narrower on a narrow screen), captioned."""
    width = round(fig.get_figwidth() * fig.dpi)
    uri = figures.data_uri(fig, fmt)
    return (
        f'<figure><img src="{uri}" alt="{_e(alt)}" style="width:min({width}px,100%)">'
        f"<figcaption>{caption}</figcaption></figure>"
    )


# -- sections ---------------------------------------------------------------------------


def _header(run: RunRecord, store: Store, runs: int) -> str:
    machine = run.machine
    machine_text = ", ".join(
        str(machine[k]) for k in ("node", "processor", "system", "release", "python_version") if machine.get(k)
    )
    cpu = machine.get("cpu")
    if isinstance(cpu, Mapping) and cpu.get("count"):
        machine_text += f", {cpu['count']} CPUs"
    options = run.options
    suite = ", ".join(f"{k} {_json_short(v)}" for k, v in sorted(options.items()) if v not in (None, [], ""))
    items = [
        ("run", f"{run.id} of {runs} in {_e(store.path.name)} ({_e(run.status)})"),
        ("date", f"{_e(run.started_utc)} &rarr; {_e(run.finished_utc or 'not finished')}"),
        ("commit", f"<code>{_e(run.commit[:12])}</code>" + (" (uncommitted changes)" if run.commit_dirty else "")),
        ("machine", _e(machine_text or "unknown")),
        ("impactbench", _e(run.impactbench_version)),
        ("engines", ", ".join(f"{_e(k)} {_e(v)}" for k, v in sorted(run.engine_versions.items()))),
        ("suite", _e(suite or "(no options recorded)")),
        ("command", f"<code>{_e(run.command)}</code>"),
    ]
    rows = "".join(f"<dt>{k}</dt><dd>{v}</dd>" for k, v in items)
    return f'<header><h1>impactbench: engines against Routh</h1><dl class="meta">{rows}</dl></header>'


def _json_short(value: object) -> str:
    if isinstance(value, list | tuple):
        return ",".join(str(v) for v in value)
    return str(value)


def _summary(summaries: Sequence[GroupSummary], metric: str, *, section: str = "summary") -> str:
    rows = [
        (
            f'<span class="sw" style="background:{figures.engine_colour(s.engine)}"></span>{_e(s.engine)}',
            _e(s.regime),
            _e(s.preset),
            str(s.n),
            _num(s.median),
            _num(s.p90),
            _num(s.worst) + (f' <span class="small">{_e(s.worst_scene)}</span>' if s.worst_scene else ""),
            f"{100 * s.failure_rate:.0f} %" if s.failed else "0",
            _num(None if s.time_s is None else s.time_s * 1e3),
        )
        for s in summaries
    ]
    table = _table(
        ("engine", "regime", "preset", "n", "median", "p90", "worst (scene)", "failed", "ms / impact"),
        rows,
        css="summary",
    )
    note = (
        f"<p class='note'>Error: <code>{_e(metric)}</code>, dimensionless; statistics over the replays that "
        "finished. Time per impact: the median over the replays of the stepping loop's wall time, world "
        "building apart.</p>"
    )
    if section != "summary":
        return f"<h3 id='{section}'>Summary</h3>{note}{table}"
    return f"<section id='summary'><h2>Summary</h2>{note}{table}<p class='note'>{_HARD_NOTE}</p></section>"


def _pareto(records: Sequence[ReplayRecord], metric: str, section: str = "pareto") -> str:
    points: dict[str, list[figures.ParetoPoint]] = {}
    groups: dict[tuple[str, str, str], list[ReplayRecord]] = {}
    for record in records:
        groups.setdefault((record.regime, record.engine, record.settings), []).append(record)
    for (regime, engine, _), group in sorted(groups.items()):
        scored = _values(group, metric)
        times = [r.time_per_impact_s for _, r in scored if r.time_per_impact_s]
        if not scored or not times:
            continue
        preset = group[0].preset
        points.setdefault(regime, []).append(
            figures.ParetoPoint(
                engine=engine,
                preset=preset,
                time_s=float(np.median(times)),
                error=float(np.quantile([v for v, _ in scored], 0.9)),
            )
        )
    ordered = {r: points[r] for r in figures.REGIMES if r in points}
    if not ordered:
        return ""
    fig = figures.pareto(ordered, metric=metric)
    caption = (
        "Speed against error per Routh regime: each marker is one settings of one engine (its median time per "
        f"impact, its p90 <code>{_e(metric)}</code>); the line joins the settings no other settings of the same "
        "engine beats in both. Named presets are outlined; small dots are rungs of the engine's settings ladder."
    )
    if section != "pareto":
        return f"<h3 id='{section}'>Speed against error</h3>{_figure(fig, caption, alt=section)}"
    return f"<section id='pareto'><h2>Speed against error</h2>{_figure(fig, caption, alt='Pareto')}</section>"


def _named(records: Sequence[ReplayRecord]) -> list[ReplayRecord]:
    return [r for r in records if r.preset != "sweep"]


def _distributions(records: Sequence[ReplayRecord], metric: str) -> str:
    errors: dict[str, dict[str, list[float]]] = {}
    for value, record in _values(_named(records), metric):
        errors.setdefault(record.regime, {}).setdefault(f"{record.engine} {record.preset}", []).append(value)
    ordered = {r: errors[r] for r in figures.REGIMES if r in errors}
    if not ordered:
        return ""
    fig = figures.error_distributions(ordered, metric=metric)
    caption = (
        f"Distribution of <code>{_e(metric)}</code> per Routh regime: the share of an engine's replays whose "
        f"error is at most x. Errors below {figures.FLOOR:g} (rounding) are drawn at {figures.FLOOR:g}."
    )
    return _figure(fig, caption, alt="error distributions")


def _confusion(records: Sequence[ReplayRecord]) -> str:
    presets = Counter(r.preset for r in _named(records))
    if not presets:
        return ""
    preset = "default" if "default" in presets else presets.most_common(1)[0][0]
    columns = (*figures.REGIMES, "none", "failed")
    counts: dict[str, np.ndarray] = {}
    for record in records:
        if record.preset != preset or record.regime not in figures.REGIMES:
            continue
        table = counts.setdefault(record.engine, np.zeros((len(figures.REGIMES), len(columns))))
        seen = "failed" if record.status != "ok" else (record.engine_regime or "none")
        table[figures.REGIMES.index(record.regime), columns.index(seen if seen in columns else "none")] += 1
    fig = figures.confusion_matrices(counts, columns)
    caption = (
        f"Regime confusion, preset <i>{_e(preset)}</i>: rows are Routh's regime for the scene, columns the regime "
        "read from the engine's slip history (<i>none</i>: no slip history to read); the shade is the row's share."
    )
    return _figure(fig, caption, alt="regime confusion matrices")


def _ranked_params(group: Sequence[tuple[float, ReplayRecord]]) -> list[str]:
    """Sample parameters that vary, by how strongly the log error follows their rank."""
    names = sorted({k for _, r in group for k, v in r.params.items() if v is not None})
    logs = np.log10(np.maximum([v for v, _ in group], figures.FLOOR))
    scores = []
    for name in names:
        xs = np.array([r.params.get(name, np.nan) for _, r in group], dtype=np.float64)
        if np.isnan(xs).any() or np.ptp(xs) == 0 or np.ptp(logs) == 0:
            continue
        rank = np.argsort(np.argsort(xs))
        scores.append((abs(float(np.corrcoef(rank, logs)[0, 1])), name))
    return [name for _, name in sorted(scores, reverse=True)]


def _heat_maps(records: Sequence[ReplayRecord], metric: str) -> str:
    parts = []
    by_family: dict[tuple[str, str], list[tuple[float, ReplayRecord]]] = {}
    for value, record in _values(records, metric):
        if record.preset == "default" and record.sample >= 0:
            by_family.setdefault((record.family, record.engine), []).append((value, record))
    for (family, engine), group in sorted(by_family.items()):
        names = _ranked_params(group)
        if len(group) < 8 or len(names) < 2:
            continue
        x, y = sorted(names[:2])
        fig = figures.heat_map(
            [r.params[x] for _, r in group],
            [r.params[y] for _, r in group],
            [v for v, _ in group],
            names=(x, y),
            title=f"{engine}, {family}",
            metric=metric,
            bins=max(3, min(8, math.isqrt(len(group) // 2))),
        )
        caption = f"{_e(engine)} on <i>{_e(family)}</i> (preset default): the two parameters the error follows most."
        parts.append(_figure(fig, caption, alt=f"heat map {engine} {family}"))
    if not parts:
        return ""
    return "<h3>Error over the family's parameters</h3><div class='grid'>" + "".join(parts) + "</div>"


def _failures(records: Sequence[ReplayRecord]) -> str:
    failed = [r for r in records if r.status != "ok"]
    if not failed:
        return "<section id='failures'><h2>Failures</h2><p>Every replay finished.</p></section>"
    counts: dict[str, dict[str, int]] = {}
    for record in failed:
        per = counts.setdefault(record.engine, {})
        per[record.status] = per.get(record.status, 0) + 1
    categories = [c for c in FAILURE_CATEGORIES if any(c in per for per in counts.values())]
    rows = [(_e(engine), *(str(counts[engine].get(c, 0)) for c in categories)) for engine in sorted(counts)]
    table = _table(("engine", *categories), rows)
    reasons = _table(
        ("scene", "engine", "preset", "status", "reason"),
        [(_e(r.scene_name), _e(r.engine), _e(r.preset), _e(r.status), _e(r.reason[:300])) for r in failed[:30]],
        css="left",
    )
    more = f"<p class='note'>{len(failed) - 30} more in the per-scene table.</p>" if len(failed) > 30 else ""
    fig = _figure(figures.failure_bars(counts), "Failed replays per engine by category.", alt="failures")
    return f"<section id='failures'><h2>Failures</h2>{fig}{table}{reasons}{more}</section>"


# -- the worst cases, replayed -----------------------------------------------------------


@dataclass(frozen=True, slots=True)
class _Case:
    """A stored replay chosen for a figure: where it links from and what to draw."""

    record: ReplayRecord
    value: float
    anchor: str


def _anchor(record: ReplayRecord) -> str:
    return f"case-{record.scene_hash}-{record.engine}-{record.preset}"


def _worst_cases(records: Sequence[ReplayRecord], metric: str, per_group: int) -> list[_Case]:
    """The ``per_group`` worst ok replays of each engine x regime (named presets)."""
    groups: dict[tuple[str, str], list[tuple[float, ReplayRecord]]] = {}
    for value, record in _values(_named(records), metric):
        groups.setdefault((record.engine, record.regime), []).append((value, record))
    cases: dict[str, _Case] = {}
    for _, group in sorted(groups.items()):
        for value, record in sorted(group, key=lambda item: -item[0])[:per_group]:
            cases.setdefault(_anchor(record), _Case(record, value, _anchor(record)))
    return list(cases.values())


def _replay_path(store: Store, record: ReplayRecord) -> tuple[object, np.ndarray | None, str]:
    """Replay ``record`` again: (Routh outcome, the engine's impulse path or None, a note)."""
    from .engines import EngineError, Settings, get_engine
    from .scene import Scene, analytic

    scene = store.scene(record.scene_hash)
    if not isinstance(scene, Scene):
        raise TypeError(f"{record.scene_name}: the impulse diagram is drawn for planar scenes only")
    outcome = analytic(scene).outcome
    try:
        adapter = get_engine(record.engine)
        replay = adapter.replay(scene, Settings(**json.loads(record.settings)))
    except (EngineError, ImportError, ValueError, TypeError) as error:
        return outcome, None, f"replayed again for the figure: {type(error).__name__}: {error}"
    note = ""
    if replay.version != record.engine_version:
        note = f"drawn with {record.engine} {replay.version}; stored with {record.engine_version}"
    path = getattr(replay, "impulse_path", None)
    return outcome, None if path is None else np.asarray(path), note


def _case_html(store: Store, case: _Case, metric: str) -> str:
    record = case.record
    outcome, path, note = _replay_path(store, record)
    title = f"{record.engine} ({record.preset}) on {record.scene_name}: {metric} {case.value:.3g}"
    fig = figures.impulse_overlay(
        outcome,  # type: ignore[arg-type]
        path if path is not None else np.zeros((0, 2)),
        engine=record.engine,
        title=title,
    )
    numbers = _table(
        ("quantity", "value"),
        [
            ("family / sample", f"{_e(record.family)} / {record.sample}"),
            ("Routh regime, Fig. 4 type", f"{_e(record.regime)}, {_e(record.diagram)}"),
            ("engine's regime", _e(record.engine_regime or "none")),
            *(
                (_e(k), _num(v, 4))
                for k, v in record.metrics.items()
                if v is not None and (k.startswith("physics_") or k in ("penetration", "contact_duration"))
            ),
            ("time per impact", f"{_num((record.time_per_impact_s or math.nan) * 1e3)} ms"),
            ("settings", f"<code>{_e(record.settings)}</code>"),
            ("parameters", f"<code>{_e(json.dumps(dict(record.params)))}</code>"),
        ],
        css="left",
    )
    scene = html.escape(json.dumps(json.loads(json.dumps(_scene_json(store, record))), indent=1))
    caption = (
        "The analytic impulse diagram (Routh-Poisson) with the engine's accumulated (I_F, I_N) after each step "
        "in contact drawn over it, replayed again from the stored scene and settings."
        + (f" <b>{_e(note)}</b>" if note else "")
    )
    return (
        f"<article class='case' id='{case.anchor}'>{_figure(fig, caption, alt=title)}"
        f"<div class='numbers'>{numbers}<details><summary>scene JSON</summary><pre>{scene}</pre></details></div></article>"
    )


def _scene_json(store: Store, record: ReplayRecord) -> object:
    from .store import scene_dict

    return scene_dict(store.scene(record.scene_hash))


# -- history ----------------------------------------------------------------------------


def _history(store: Store, runs: Sequence[RunRecord], metric: str) -> str:
    if len(runs) < 2:
        return (
            "<section id='history'><h2>History</h2><p>One run in the store: the trends appear from the "
            "second run on.</p></section>"
        )
    errors: dict[str, dict[str, list[figures.HistoryPoint]]] = {}
    times: dict[str, dict[str, list[figures.HistoryPoint]]] = {}
    for run in runs:
        assert run.id is not None
        records = [r for r in store.replays(run.id) if r.preset == "default" and r.dimension == 2]
        for s in summarise(records, metric):
            if s.regime not in figures.REGIMES:
                continue
            version = run.engine_versions.get(s.engine, "?")
            if s.median is not None:
                point = figures.HistoryPoint(run.id, run.started_utc, s.median, version)
                errors.setdefault(s.regime, {}).setdefault(s.engine, []).append(point)
            if s.time_s is not None:
                point = figures.HistoryPoint(run.id, run.started_utc, s.time_s * 1e3, version)
                times.setdefault(s.regime, {}).setdefault(s.engine, []).append(point)
    parts = [
        _figure(
            figures.history(errors, ylabel=f"median {metric}", title="error, preset default"),
            "Median error per engine and regime in each run; a dotted line marks a new engine version.",
            alt="error history",
        ),
        _figure(
            figures.history(times, ylabel="ms per impact", title="time per impact, preset default"),
            "Median time per impact per engine and regime in each run (machines differ: see each run's header).",
            alt="time history",
        ),
    ]
    dates = _table(
        ("run", "date", "commit", "engines"),
        [
            (
                str(r.id),
                _e(r.started_utc),
                f"<code>{_e(r.commit[:12])}</code>",
                _e(", ".join(f"{k} {v}" for k, v in sorted(r.engine_versions.items()))),
            )
            for r in runs
        ],
        css="left",
    )
    return f"<section id='history'><h2>History</h2>{''.join(parts)}{dates}</section>"


# -- the per-scene table ----------------------------------------------------------------


TABLE_PAGE = 500
"""Rows of the every-replay table in the page at a time ("show more" adds as many)."""
_SCENE_COLUMNS = (
    "scene", "family", "regime", "Fig. 4", "engine", "preset", "status", None, "engine regime", "ms / impact", "figure",
)  # fmt: skip
"""The every-replay table's headings (None: the metric's name); columns 7 and 9 are numbers."""


def _scene_table(records: Sequence[ReplayRecord], metric: str, linked: set[str]) -> str:
    """Every replay of the run, as data the page's script filters, sorts and shows a page at a time.

    The rows travel as JSON (each text once, in a table of strings), so that a run of 10**5
    replays makes a page a browser opens at once; the first :data:`TABLE_PAGE` rows are also
    written as HTML, for a reader without scripts.
    """
    strings: dict[str, int] = {}

    def ref(text: str) -> int:
        return strings.setdefault(text, len(strings))

    rows = []
    for r in records:
        value = r.metrics.get(metric)
        time_ms = None if r.time_per_impact_s is None else r.time_per_impact_s * 1e3
        anchor = _anchor(r)
        rows.append(
            [
                *(ref(text) for text in (r.scene_name, r.family, r.regime, r.diagram, r.engine, r.preset, r.status)),
                _finite(value),
                ref(r.engine_regime or ""),
                _finite(time_ms),
                ref(anchor) if anchor in linked else -1,
            ]
        )
    table = list(strings)
    data = json.dumps({"strings": table, "rows": rows}, separators=(",", ":"), allow_nan=False)
    data = data.replace("</", "<\\/")  # no "</script>" inside the script element
    head = "".join(f"<th>{_e(h or metric)}</th>" for h in _SCENE_COLUMNS)
    first = "".join(_scene_row(row, table) for row in rows[:TABLE_PAGE])
    shown = f"{len(rows)} rows" + (f", the first {TABLE_PAGE} shown" if len(rows) > TABLE_PAGE else "")
    more = "" if len(rows) > TABLE_PAGE else " hidden"
    return (
        "<section id='scenes'><h2>Every replay</h2><p class='note'>Click a column heading to sort; type to "
        "filter (every word must appear in the row). A view can be linked as "
        "<code>index.html#filter=mujoco%20sticking&amp;sort=7</code> (sort by the column counted from 0).</p>"
        "<input id='filter' type='search' placeholder='filter, e.g. mujoco sticking' size='40'> "
        f"<span id='shown'>{shown}</span>"
        f"<table id='replays' class='sortable' data-page='{TABLE_PAGE}'><thead><tr>{head}</tr></thead>"
        f"<tbody>{first}</tbody></table><button id='more' type='button'{more}>show more</button>"
        f"<script type='application/json' id='replay-data'>{data}</script></section>"
    )


def _finite(value: float | None) -> float | None:
    return value if value is not None and math.isfinite(value) else None


def _scene_row(row: Sequence[Any], strings: Sequence[str]) -> str:
    """One row of the every-replay table as HTML, as the page's script renders it."""
    cells = []
    for i, item in enumerate(row):
        if i in (7, 9):
            key, text = _sort_key(item), _num(item)
        elif i == 10:
            key, text = "", (f"<a href='#{_e(strings[item])}'>figure</a>" if item >= 0 else "")
        else:
            key, text = _sort_key(strings[item]), _e(strings[item])
            if i == 6 and strings[item] != "ok":
                text = f"<b>{text}</b>"
        cells.append(f"<td data-v='{key}'>{text}</td>")
    return f"<tr>{''.join(cells)}</tr>"


def _sort_key(value: object) -> str:
    if isinstance(value, int | float) and not isinstance(value, bool):
        return f"{value:.17g}" if math.isfinite(value) else ""
    return html.escape(str(value or ""), quote=True)


# -- three dimensions -------------------------------------------------------------

_PROBE_FLOOR = 1e-13
"""Probe spreads below this are rounding (the exact solver's own spread is below it)."""


def _spatial(store: Store, run: RunRecord, records: Sequence[ReplayRecord], metric: str) -> str:
    """The 3-D families and the rotation probe, or a note that the run has neither."""
    assert run.id is not None
    probes = store.probes(run.id)
    if not records and not probes:
        return (
            "<section id='spatial'><h2>Three dimensions</h2><p>This run has no 3-D family: "
            "<code>impactbench bench --families sphere-3d,capsule-3d,box-3d</code>.</p></section>"
        )
    from .bench3d import coverage3d, unsolved_of

    scenes = {(r.family, r.sample, r.scene_hash): r for r in records}
    table = coverage3d([*scenes.values(), *unsolved_of(run.options)])
    columns = ("samples", "sliding", "sticking", "reversal", "unsolved", "tier 1", "tier 2", "tier 3")
    coverage = _table(("family", *columns), [(_e(f), *(str(c.get(k, 0)) for k in columns)) for f, c in table.items()])
    skipped = dict(run.options.get("planar_only", {}))
    note = (
        "<p class='note'>3-D scenes (z up, the ground z &le; 0) scored against the spatial solver (Keller's "
        "method, Poisson's law): <code>physics_velocity</code> is the largest cg-velocity or spin-as-speed "
        "error of a free body over C0 (docs/store.md). Tier 1 is the closed form, tier 2 the planar reduction, "
        "tier 3 the integration; <i>unsolved</i> samples (the integrator gave up) are counted, not replayed."
        + (f" Not replayed on 3-D families (planar engines): {_e(', '.join(sorted(skipped)))}." if skipped else "")
        + "</p>"
    )
    parts = [
        f"<section id='spatial'><h2>Three dimensions</h2>{note}{coverage}",
        _summary(summarise(records, metric), metric, section="spatial-summary") if records else "",
        _pareto(records, metric, section="spatial-pareto"),
        _heat_maps(records, metric),
        _probe_section(probes),
        "</section>",
    ]
    return "".join(parts)


def _probe_section(probes: Sequence[ProbeRecord]) -> str:
    if not probes:
        return "<h3 id='probe'>Rotation probe</h3><p>No probe in this run.</p>"
    spreads: dict[str, dict[str, float]] = {}
    curves: dict[str, dict[str, tuple[Sequence[float], Sequence[float]]]] = {}
    for p in probes:
        label = f"{p.engine}:{p.preset}"
        if p.spread is not None:
            spreads.setdefault(label, {})[p.scene_name] = p.spread
            curves.setdefault(p.scene_name, {})[label] = (p.angles, p.per_angle)
    rows = [
        (
            f'<span class="sw" style="background:{figures.engine_colour(p.engine)}"></span>{_e(p.engine)}',
            _e(p.preset),
            _e(p.scene_name),
            _e(p.regime),
            _spread(p.spread) if p.status == "ok" else f"<b>{_e(p.status)}</b>",
            _num(p.truth_spread),
            _num(None if p.time_per_impact_s is None else p.time_per_impact_s * 1e3),
        )
        for p in sorted(probes, key=lambda p: (p.engine, p.preset, p.scene_name))
    ]
    table = _table(("engine", "preset", "scene", "regime", "spread", "exact solver", "ms / impact"), rows, css="probe")
    figs = ""
    if spreads:
        figs = _figure(
            figures.probe_spreads(spreads, floor=_PROBE_FLOOR),
            f"The probe's spread per engine and preset, one bar per scene (values below {_PROBE_FLOOR:g} are "
            "rounding and drawn at the dotted line).",
            alt="probe spreads",
        ) + _figure(
            figures.probe_angles(curves, floor=_PROBE_FLOOR),
            "Per scene, each engine and preset's deviation from its answer at 0 degrees against the turn angle.",
            alt="probe per angle",
        )
    note = (
        "<p class='note'>Each scene is turned about its contact normal through "
        f"{_e(', '.join(f'{a:g}' for a in probes[0].angles))} degrees; the exact answer only turns with it. "
        "An engine's answers are turned back and compared with its answer at the first angle (velocity error "
        "over C0); the spread, the largest deviation, measures the anisotropy of its friction cone: a "
        "pyramidal or boxed cone depends on the direction of slip, an elliptic one does not.</p>"
    )
    return f"<h3 id='probe'>Rotation probe</h3>{note}{figs}{table}"


def _spread(value: float | None) -> str:
    if value is None:
        return "&ndash;"
    return f"&lt; {_PROBE_FLOOR:g}" if value < _PROBE_FLOOR else f"{value:.3g}"


# -- measured impacts -------------------------------------------------------------------

_MEASURED_ABSENT = (
    "<section id='measured'><h2>Measured impacts</h2><p>Not on this page: the laws and the engines "
    "against the shipped square drops take about 15 s of CPU, so the page has them only when asked: "
    "<code>impactbench report STORE --out DIR --measured</code> (or <code>impactbench bench --measured</code>). "
    "The same numbers: <code>impactbench measured study</code> (docs/measured.md).</p></section>"
)


def _series(model: ModelScore) -> figures.MeasuredSeries:
    return figures.MeasuredSeries(model.name, model.measured, model.predicted, model.errors.total)


def _params_text(name: str, params: Mapping[str, float | None]) -> str:
    """e, mu (mu_static when fitted), the corner rounding and k in mm: a fitted model's parameters."""
    if not params:
        return "each impact's own fold's newton-lcp e and mu"
    parts = [f"e {_num(params.get('e'))}"]
    if name != "mirror":
        parts.append(f"mu {_num(params.get('mu'))}")
    if params.get("mu_static") is not None:
        parts.append(f"mu_static {_num(params['mu_static'])}")
    for key in ("rounding", "k"):
        value = params.get(key)
        if value:
            parts.append(f"{key} {_num(1e3 * value)} mm")
    if params.get("tangential"):
        parts.append(f"tangential restitution {_num(params['tangential'])}")
    return _e(", ".join(parts))


def _measured_table(score: Score) -> str:
    """Mean (with its bootstrap 95 % interval when the score has one), median, p90 per model."""
    summaries = score.to_dict()
    rows = []
    for kind in ("laws", "engines"):
        for name, d in summaries[kind].items():
            ci = d.get("ci95")
            params = d.get("params") or {}
            cells = [
                (None, _e(name)),
                (None, "law" if kind == "laws" else "engine/preset"),
                (d["impacts"], str(d["impacts"])),
                (d["mean"], _num(d["mean"])),
                (None, f"{_num(ci[0])} &ndash; {_num(ci[1])}" if ci else "&ndash;"),
                (d["median"], _num(d["median"])),
                (d["p90"], _num(d["p90"])),
                (d["components"]["omega"], _num(d["components"]["omega"])),
                (d.get("failures", 0), str(d.get("failures", 0))),
                (None, _params_text(name, params)),
            ]
            tds = "".join(
                f"<td>{text}</td>" if key is None else f"<td data-v='{key!r}'>{text}</td>" for key, text in cells
            )
            rows.append(f"<tr data-model='{_e(f'{kind}:{name}')}'>{tds}</tr>")
    headers = (
        "model",
        "kind",
        "impacts",
        "mean",
        "95 % interval of the mean",
        "median",
        "p90",
        "omega part",
        "failed",
        "parameters (fitted on all impacts, or fixed)",
    )
    head = "".join(f"<th>{_e(h)}</th>" for h in headers)
    return f"<table id='measured-table'><thead><tr>{head}</tr></thead><tbody>{''.join(rows)}</tbody></table>"


def _measured(score: Score | None) -> str:
    """The laws and the engines against measured square drops (docs/measured.md), or how to get them."""
    if score is None:
        return _MEASURED_ABSENT
    laws = [_series(score.laws[n]) for n in score.figure_laws()] or [_series(m) for m in list(score.laws.values())[:4]]
    engines = [_series(m) for m in score.engines.values()]
    parts = [
        _figure(
            figures.measured_scatter(laws, title="impact laws (cross-validated)"),
            "Predicted against measured post-impact velocities of the cg (u along the ground, v normal to it, "
            "omega the angular velocity) of the accepted first impacts, each predicted by parameters fitted on the other "
            "folds; points on the grey line are predicted exactly.",
            alt="laws: predicted against measured",
        )
    ]
    if engines:
        parts.append(
            _figure(
                figures.measured_scatter(engines, title="engines (each impact's own fold's newton-lcp e and mu)"),
                "The engines replaying each impact as its scene (a sharp box corner): colour per engine, circles "
                "the default preset, squares the accurate one; where presets agree their markers overlap.",
                alt="engines: predicted against measured",
            )
        )
    groups = {"laws": laws, **({"engines": engines} if engines else {})}
    parts.append(
        _figure(
            figures.measured_distributions(groups),
            "The share of impacts whose error (|(du, dv, d(omega) x 0.03 m)| over the approach speed C0 of "
            "the contact corner) is at most x.",
            alt="measured error distributions",
        )
    )
    note = (
        f"<p class='note'>{score.impacts} measured first impacts of a square block dropped onto a flat surface "
        "(the planar impact experiments of Fazeli et al., shipped with impactbench; docs/measured.md). Every "
        "number is out of fold: an impact is predicted by a fit that never saw it. Error: |(du, dv, d(omega) "
        "x 0.03 m)| / C0, dimensionless; the interval is the bootstrap 95 % interval of the mean (4000 "
        "resamples over impacts); <i>omega part</i> is the angular component's mean.</p>"
    )
    return f"<section id='measured'><h2>Measured impacts</h2>{note}{''.join(parts)}{_measured_table(score)}</section>"


# -- the page ---------------------------------------------------------------------------


def write_report(
    store_path: str | Path,
    out: str | Path,
    *,
    run_id: int | None = None,
    metric: str = DEFAULT_METRIC,
    cases_per_group: int = 1,
    measured: Score | None = None,
) -> Path:
    """Write ``out/index.html`` for run ``run_id`` (the newest when None) of the store at ``store_path``.

    ``measured``, a :func:`impactbench.measured.measured_section` score, adds the measured-impacts
    section (without it the page says how to get it). Raises FileNotFoundError for a missing store, ValueError for an empty
    store or an unknown run. Returns the page's path.
    """
    out = Path(out)
    with Store.open(store_path, create=False, readonly=True) as store:
        runs = store.runs()
        if not runs:
            raise ValueError(f"{store.path}: the store holds no run")
        run = store.run(run_id) if run_id is not None else runs[-1]
        assert run.id is not None
        every = store.replays(run.id)
        records = [r for r in every if r.dimension == 2]
        cases = _worst_cases(records, metric, cases_per_group)
        body = [
            _header(run, store, len(runs)),
            _nav(),
            _summary(summarise(records, metric), metric),
            _pareto(records, metric),
            "<section id='where'><h2>Where the engines fail</h2>",
            _distributions(records, metric),
            _confusion(records),
            _heat_maps(records, metric),
            "</section>",
            "<section id='cases'><h2>The worst cases</h2><p class='note'>The worst replay of each engine and "
            "regime.</p>" + "".join(_case_html(store, c, metric) for c in cases) + "</section>",
            _spatial(store, run, [r for r in every if r.dimension == 3], metric),
            _measured(measured),
            _failures(every),
            _history(store, runs[: runs.index(run) + 1], metric),
            _scene_table(every, metric, {c.anchor for c in cases}),
        ]
    out.mkdir(parents=True, exist_ok=True)
    page = (
        "<!DOCTYPE html>\n<html lang='en'><head><meta charset='utf-8'>"
        f"<title>impactbench run {run.id}: {_e(run.started_utc)}</title><style>{_CSS}</style></head><body>"
        + "\n".join(body)
        + f"<script>{_JS}</script></body></html>\n"
    )
    path = out / "index.html"
    path.write_text(page, encoding="utf-8")
    return path


def _nav() -> str:
    links = (
        ("summary", "Summary"),
        ("pareto", "Speed vs error"),
        ("where", "Where engines fail"),
        ("cases", "Worst cases"),
        ("spatial", "Three dimensions"),
        ("measured", "Measured impacts"),
        ("failures", "Failures"),
        ("history", "History"),
        ("scenes", "Every replay"),
    )
    return "<nav>" + " &middot; ".join(f"<a href='#{a}'>{t}</a>" for a, t in links) + "</nav>"


_CSS = """
body { font-family: system-ui, sans-serif; margin: 1.5em auto; max-width: 1140px; padding: 0 1em; color: #222; }
h1 { font-size: 1.6em; margin-bottom: 0.3em; } h2 { margin-top: 1.8em; border-bottom: 1px solid #ddd; }
dl.meta { display: grid; grid-template-columns: max-content 1fr; gap: 0.15em 1em; font-size: 0.92em; }
dl.meta dt { font-weight: 600; color: #555; } dl.meta dd { margin: 0; }
nav { margin: 1em 0; font-size: 0.95em; }
table { border-collapse: collapse; margin: 0.8em 0; font-size: 0.88em; }
th, td { border: 1px solid #ccc; padding: 0.2em 0.55em; text-align: right; }
th { background: #f3f3f3; position: sticky; top: 0; } table.left td { text-align: left; }
table.sortable th { cursor: pointer; } table.sortable th.asc::after { content: " \\25b2"; }
table.sortable th.desc::after { content: " \\25bc"; }
figure { margin: 0.8em 0; } figcaption { font-size: 0.9em; color: #444; max-width: 1100px; }
.note { color: #555; max-width: 62em; font-size: 0.93em; } .small { color: #666; font-size: 0.85em; }
.sw { display: inline-block; width: 0.8em; height: 0.8em; margin-right: 0.35em; border-radius: 2px; }
.grid { display: flex; flex-wrap: wrap; gap: 0 1em; } .grid figure { width: 540px; }
article.case { display: flex; gap: 1em; align-items: flex-start; border-top: 1px solid #eee; }
article.case figure { flex: 0 0 800px; } .numbers { font-size: 0.85em; min-width: 0; }
.numbers table { font-size: 0.95em; } .numbers code { word-break: break-all; }
article.case pre { max-height: 20em; overflow: auto; font-size: 0.8em; background: #f8f8f8; }
#replays td:first-child { text-align: left; }
#measured-table :is(td, th):is(:first-child, :nth-child(2), :last-child) { text-align: left; }
"""

_JS = """
(function () {
  var table = document.getElementById('replays');
  if (!table) { return; }
  var data = JSON.parse(document.getElementById('replay-data').textContent);
  var S = data.strings, rows = data.rows, page = +table.getAttribute('data-page');
  var body = table.tBodies[0], heads = table.tHead.rows[0].cells;
  var filter = document.getElementById('filter'), shown = document.getElementById('shown');
  var more = document.getElementById('more');
  var view = rows, limit = page, column = -1, asc = true, texts = null;
  function number(v) { return v === null || v === undefined; }
  function g3(v) {  // Python's '%.3g'
    if (number(v)) { return '\\u2013'; }
    if (v === 0) { return '0'; }
    var e = +v.toExponential(2).split('e')[1];
    var strip = function (t) { return t.indexOf('.') < 0 ? t : t.replace(/0+$/, '').replace(/\\.$/, ''); };
    if (e < -4 || e >= 3) {
      return strip(v.toExponential(2).split('e')[0]) + 'e' + (e < 0 ? '-' : '+') + (Math.abs(e) < 10 ? '0' : '') + Math.abs(e);
    }
    return strip(v.toFixed(2 - e));
  }
  function text(r, i) { return (i === 7 || i === 9) ? g3(r[i]) : i === 10 ? (r[10] < 0 ? '' : 'figure') : S[r[i]]; }
  function key(r, i) { return (i === 7 || i === 9) ? (number(r[i]) ? '' : String(r[i])) : i === 10 ? '' : S[r[i]]; }
  function cell(r, i) {
    var td = document.createElement('td'), t = text(r, i);
    td.setAttribute('data-v', key(r, i));
    if (i === 10 && r[10] >= 0) {
      var a = document.createElement('a'); a.href = '#' + S[r[10]]; a.textContent = t; td.appendChild(a);
    } else if (i === 6 && t !== 'ok') {
      var b = document.createElement('b'); b.textContent = t; td.appendChild(b);
    } else { td.textContent = t; }
    return td;
  }
  function render() {
    var out = document.createDocumentFragment();
    view.slice(0, limit).forEach(function (r) {
      var tr = document.createElement('tr');
      for (var i = 0; i < heads.length; i++) { tr.appendChild(cell(r, i)); }
      out.appendChild(tr);
    });
    body.textContent = '';
    body.appendChild(out);
    shown.textContent = view.length + ' rows' + (view.length > limit ? ', the first ' + limit + ' shown' : '');
    more.hidden = view.length <= limit;
  }
  function compare(a, b) {
    var c;
    if (column === 7 || column === 9) {
      c = number(a[column]) ? (number(b[column]) ? 0 : 1) : number(b[column]) ? -1 : a[column] - b[column];
      if (number(a[column]) || number(b[column])) { return c; }  // empty cells last either way
    } else { c = text(a, column).localeCompare(text(b, column)); }
    return asc ? c : -c;
  }
  Array.prototype.forEach.call(heads, function (th, i) {
    th.addEventListener('click', function () {
      asc = !th.classList.contains('asc');
      column = i;
      Array.prototype.forEach.call(heads, function (h) { h.classList.remove('asc', 'desc'); });
      th.classList.add(asc ? 'asc' : 'desc');
      view = view.slice().sort(compare);
      limit = page;
      render();
    });
  });
  filter.addEventListener('input', function () {
    var words = filter.value.toLowerCase().split(/\\s+/).filter(Boolean);
    if (texts === null) {
      texts = rows.map(function (r) { return r.map(function (_, i) { return text(r, i); }).join(' ').toLowerCase(); });
    }
    view = rows.filter(function (r, n) { return words.every(function (w) { return texts[n].indexOf(w) >= 0; }); });
    if (column >= 0) { view.sort(compare); }
    limit = page;
    render();
  });
  more.addEventListener('click', function () { limit += page; render(); });
  render();
  // A view can be linked: index.html#filter=mujoco%20sticking&sort=7 (the column's index, from 0).
  var wanted = new URLSearchParams(window.location.hash.slice(1));
  if (wanted.get('sort') !== null && heads[+wanted.get('sort')]) { heads[+wanted.get('sort')].click(); }
  if (wanted.get('filter')) { filter.value = wanted.get('filter'); filter.dispatchEvent(new Event('input')); }
})();
"""
