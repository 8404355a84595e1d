"""Speed against error: per engine x regime, the Pareto front of the settings tried.

Each (engine, settings) of a run is one point per Routh regime: its time per
impact (the median of the rows' ``time_per_impact_s``, s) and its p90
velocity error over C0 (``physics_velocity`` against Routh-Poisson, or
``model_velocity`` against newton-lcp). A failed replay counts as an
infinite error, so settings that fail in more than a tenth of a regime's
impacts have an infinite p90 and never qualify. The front keeps the points
that no other point beats on both time and error.

Planar and 3-D replays are never pooled: every function takes ``dimension``
(2, the default, or 3) and reads only the rows of that dimension (a 3-D
row's ``physics_velocity`` is against the spatial solver; it has no
``model_velocity``).
"""

from __future__ import annotations

import json
import math
from collections import defaultdict
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from .store import ReplayRecord

__all__ = ["METRIC_COLUMNS", "REGIMES", "Advice", "Point", "advise", "front", "points"]

METRIC_COLUMNS: Mapping[str, str] = {"physics": "physics_velocity", "model": "model_velocity"}
"""``--metric`` -> the store column of the velocity error."""
REGIMES: tuple[str, ...] = ("sliding", "sticking", "reversal")


@dataclass(frozen=True, slots=True)
class Point:
    """One engine's settings in one regime: cost and error."""

    engine: str
    regime: str
    settings: str
    """Canonical settings JSON, as stored."""
    preset: str
    time_per_impact_s: float
    """Median over the regime's ok replays, s (inf when none succeeded)."""
    error_p90: float
    """90th percentile of the velocity error over C0, failures as inf."""
    replays: int
    failed: int

    def settings_json(self) -> dict[str, Any]:
        """The Settings JSON that ``compare --settings`` and the HTTP API take."""
        data = json.loads(self.settings)
        return {key: data[key] for key in ("dt", "iterations", "max_steps", "params") if key in data}

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready form (inf as null)."""
        return {
            "engine": self.engine,
            "regime": self.regime,
            "preset": self.preset,
            "settings": self.settings_json(),
            "time_per_impact_s": _finite(self.time_per_impact_s),
            "error_p90": _finite(self.error_p90),
            "replays": self.replays,
            "failed": self.failed,
        }


def _finite(value: float) -> float | None:
    return value if math.isfinite(value) else None


def _check(metric: str) -> str:
    if metric not in METRIC_COLUMNS:
        raise ValueError(f"metric must be one of {', '.join(METRIC_COLUMNS)}; got {metric!r}")
    return METRIC_COLUMNS[metric]


def points(records: Iterable[ReplayRecord], *, metric: str = "physics", dimension: int = 2) -> list[Point]:
    """Every (engine, regime, settings) point of the ``records`` of ``dimension``."""
    column = _check(metric)
    if dimension not in (2, 3):
        raise ValueError(f"dimension must be 2 or 3; got {dimension!r}")
    groups: dict[tuple[str, str, str], list[ReplayRecord]] = defaultdict(list)
    for record in records:
        if record.dimension != dimension:
            continue
        groups[(record.engine, record.regime, record.settings)].append(record)
    out = []
    for (engine, regime, settings), rows in groups.items():
        errors = [_error(r, column) for r in rows]
        times = [r.time_per_impact_s for r in rows if r.status == "ok" and r.time_per_impact_s is not None]
        out.append(
            Point(
                engine=engine,
                regime=regime,
                settings=settings,
                preset=rows[0].preset,
                time_per_impact_s=float(np.median(times)) if times else math.inf,
                error_p90=float(np.percentile(errors, 90, method="inverted_cdf")),
                replays=len(rows),
                failed=sum(r.status != "ok" for r in rows),
            )
        )
    return out


def _error(record: ReplayRecord, column: str) -> float:
    value = record.metrics.get(column)
    if record.status != "ok" or value is None or not math.isfinite(value):
        return math.inf
    return float(value)


def front(candidates: Sequence[Point]) -> list[Point]:
    """The Pareto front of one engine and regime: by time, each point more accurate than all cheaper ones."""
    front_points: list[Point] = []
    best = math.inf
    for point in sorted(candidates, key=lambda p: (p.time_per_impact_s, p.error_p90)):
        if math.isfinite(point.time_per_impact_s) and point.error_p90 < best:
            front_points.append(point)
            best = point.error_p90
    return front_points


def fronts(
    records: Iterable[ReplayRecord], *, metric: str = "physics", dimension: int = 2
) -> dict[tuple[str, str], list[Point]]:
    """Per (engine, regime), the front of every settings tried on scenes of ``dimension``."""
    grouped: dict[tuple[str, str], list[Point]] = defaultdict(list)
    for point in points(records, metric=metric, dimension=dimension):
        grouped[(point.engine, point.regime)].append(point)
    return {key: front(grouped[key]) for key in sorted(grouped)}


@dataclass(frozen=True, slots=True)
class Advice:
    """The answer of ``advise``: the cheapest qualifying point, or the best reachable."""

    engine: str
    regime: str
    metric: str
    target: float
    point: Point | None
    """The cheapest point with ``error_p90 <= target``; None when none qualifies."""
    best: Point | None
    """The most accurate point tried (None when the engine has no replays in the regime)."""

    @property
    def qualifies(self) -> bool:
        """Whether some settings reach the target."""
        return self.point is not None

    def to_dict(self) -> dict[str, Any]:
        """The ``advise --json`` object (CONTRACT.md); when none qualifies, the best reachable with ``qualifies: false``."""
        chosen = self.point or self.best
        out: dict[str, Any] = {"engine": self.engine, "regime": self.regime, "metric": self.metric}
        if chosen is not None:
            out.update(
                error_p90=_finite(chosen.error_p90),
                time_per_impact_s=_finite(chosen.time_per_impact_s),
                settings=chosen.settings_json(),
            )
        if not self.qualifies:
            out["qualifies"] = False
            out["target"] = self.target
        return out


def advise(
    records: Iterable[ReplayRecord],
    *,
    engine: str,
    regime: str,
    error: float,
    metric: str = "physics",
    dimension: int = 2,
) -> Advice:
    """The cheapest settings of ``engine`` whose p90 error in ``regime`` (scenes of ``dimension``) is <= ``error``.

    ValueError for an unknown regime or metric, or an engine without replays.
    """
    if regime not in REGIMES:
        raise ValueError(f"regime must be one of {', '.join(REGIMES)}; got {regime!r}")
    if not error > 0:
        raise ValueError(f"--error must be positive, got {error}")
    every = points(records, metric=metric, dimension=dimension)
    engines = sorted({p.engine for p in every})
    if engine not in engines:
        where = "" if dimension == 2 else " on 3-D scenes"
        raise ValueError(
            f"no replays of engine {engine!r}{where} in the store; engines: {', '.join(engines) or 'none'}"
        )
    mine = [p for p in every if p.engine == engine and p.regime == regime]
    on_front = front(mine)
    qualifying = [p for p in on_front if p.error_p90 <= error]
    best = min(mine, key=lambda p: (p.error_p90, p.time_per_impact_s), default=None)
    return Advice(engine, regime, metric, error, qualifying[0] if qualifying else None, best)


def format_fronts(table: Mapping[tuple[str, str], Sequence[Point]], metric: str) -> str:
    """The fronts as text: one block per engine and regime, cheapest first."""
    lines = [f"Pareto fronts: time per impact against p90 velocity error over C0 ({metric})"]
    for (engine, regime), pts in table.items():
        lines.append(f"\n{engine} / {regime}")
        lines.append(f"  {'ms/impact':>10}{'p90 error':>12}{'n':>6}{'fail':>6}  settings")
        for p in pts:
            settings = json.dumps(p.settings_json(), sort_keys=True)
            lines.append(
                f"  {p.time_per_impact_s * 1e3:>10.3f}{p.error_p90:>12.3e}{p.replays:>6}{p.failed:>6}  {p.preset}: {settings}"
            )
    return "\n".join(lines) + "\n"
