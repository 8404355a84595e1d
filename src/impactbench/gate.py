"""The CI regression gate: ``impactbench gate BASELINE CURRENT``.

Two runs (each the newest run of a store, or ``STORE:RUN_ID``) are compared
replay by replay. Replays are matched by scene hash, engine and preset name
(or, for ``custom`` settings and ``sweep`` rungs, the settings JSON itself),
so a preset whose settings got worse, or an engine version that answers
differently, shows up as a regression of the same replay. The gate finds

- **error regressions**: a metric worse than the baseline by more than its
  tolerance, ``|current| > |baseline| + abs + rel * |baseline|`` (magnitudes
  for signed metrics; the mirror image for a metric where higher is better),
  on any matched replay, or in the p90 over an engine x regime;
- **speed regressions** (unless ``--no-time``): per engine x regime, the
  median of ``log(t_current / t_baseline)`` over matched replays must stay
  below ``log(1 + time.threshold)`` or within ``time.z`` standard errors of
  zero, the standard error measured from the scatter of those log ratios
  (which comes from the repeat noise of both runs);
- **new failures**: a replay ``ok`` in the baseline and failed now, or a
  baseline replay missing from the current run.

Changed engine versions, fixed failures and replays found in the current
run only are reported, not failed. 3-D replays are grouped apart from planar
ones (regimes ``3d-sliding``, ``3d-sticking``, ``3d-reversal``); a baseline
store of an older schema is read through a migrated copy in memory. Tolerances come from a TOML file (``--tolerances``;
defaults in :data:`DEFAULT_TOLERANCES`, documented in ``docs/ci.md``).
Exit status: 0 clean, 1 regression, 2 bad usage.
"""

from __future__ import annotations

import math
import tomllib
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Any
from xml.etree import ElementTree as ET

import numpy as np

from .metrics import METRICS
from .store import ReplayRecord, RunRecord, Store

__all__ = [
    "DEFAULT_TOLERANCES",
    "Finding",
    "GateResult",
    "Tolerance",
    "Tolerances",
    "gate",
    "junit_xml",
    "load_tolerances",
    "markdown",
    "open_run",
]

REGIMES = ("sliding", "sticking", "reversal")
TIME = "time_per_impact"
"""The pseudo-metric name of the speed check in reports and JUnit."""
FAILURES = "status"
"""The pseudo-metric name of the new-failure check."""


@dataclass(frozen=True, slots=True)
class Tolerance:
    """How much worse a metric may get: ``abs`` (the metric's unit) plus ``rel`` (fraction of the baseline)."""

    abs: float
    rel: float

    def allows(self, baseline: float, current: float, *, higher_is_better: bool) -> bool:
        """Whether ``current`` is within tolerance of ``baseline`` (magnitudes compared)."""
        slack = self.abs + self.rel * abs(baseline)
        if higher_is_better:
            return current >= baseline - slack
        return abs(current) <= abs(baseline) + slack


@dataclass(frozen=True, slots=True)
class Tolerances:
    """Per-metric tolerances, the aggregate quantile and the speed check's settings."""

    default: Tolerance = Tolerance(abs=1e-6, rel=0.10)
    """For every metric without its own entry."""
    metrics: Mapping[str, Tolerance] = field(default_factory=dict)
    """Store column -> tolerance."""
    quantile: float = 0.9
    """The aggregate per engine x regime compared besides each replay."""
    time_threshold: float = 0.25
    """Largest relative slowdown of the median time per impact that is never an alarm."""
    time_z: float = 3.0
    """A slowdown past the threshold must also be this many standard errors from zero."""
    time_min_replays: int = 5
    """Fewer matched timings than this in an engine x regime: no speed verdict."""
    gated: tuple[str, ...] = ()
    """Store columns checked; empty means every metric column of the registry."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "metrics", MappingProxyType(dict(self.metrics)))
        if not 0.0 < self.quantile <= 1.0:
            raise ValueError(f"aggregate quantile must be in (0, 1]; got {self.quantile!r}")
        if self.time_threshold < 0 or self.time_z < 0:
            raise ValueError("time threshold and z must be >= 0")

    def of(self, column: str) -> Tolerance:
        return self.metrics.get(column, self.default)

    def columns(self) -> tuple[str, ...]:
        return self.gated or tuple(c for m in METRICS for c in m.columns())


DEFAULT_TOLERANCES = Tolerances()
"""abs 1e-6 and rel 10 % on every metric, p90 aggregate, 25 % and 3 standard errors for time."""


def load_tolerances(path: str | Path | None) -> Tolerances:
    """Tolerances from a TOML file (see ``docs/ci.md``); the defaults when ``path`` is None.

    ValueError naming the key for an unknown key or a bad value.
    """
    if path is None:
        return DEFAULT_TOLERANCES
    try:
        data = tomllib.loads(Path(path).read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as error:
        raise ValueError(f"{path}: not valid TOML ({error})") from None
    unknown = set(data) - {"default", "metrics", "aggregate", "time", "gated"}
    if unknown:
        raise ValueError(f"{path}: unknown keys {sorted(unknown)}; known: default, metrics, aggregate, time, gated")
    known = {c for m in METRICS for c in m.columns()}
    metrics = {}
    for column, entry in data.get("metrics", {}).items():
        if column not in known:
            raise ValueError(f"{path}: metrics.{column} is not a metric column; known: {', '.join(sorted(known))}")
        metrics[column] = _tolerance(entry, f"metrics.{column}", DEFAULT_TOLERANCES.default)
    time = data.get("time", {})
    gated = tuple(data.get("gated", ()))
    if set(gated) - known:
        raise ValueError(f"{path}: gated lists unknown columns {sorted(set(gated) - known)}")
    try:
        return Tolerances(
            default=_tolerance(data.get("default", {}), "default", DEFAULT_TOLERANCES.default),
            metrics=metrics,
            quantile=float(data.get("aggregate", {}).get("quantile", DEFAULT_TOLERANCES.quantile)),
            time_threshold=float(time.get("threshold", DEFAULT_TOLERANCES.time_threshold)),
            time_z=float(time.get("z", DEFAULT_TOLERANCES.time_z)),
            time_min_replays=int(time.get("min_replays", DEFAULT_TOLERANCES.time_min_replays)),
            gated=gated,
        )
    except (TypeError, ValueError) as error:
        raise ValueError(f"{path}: {error}") from None


def _tolerance(entry: Any, where: str, fallback: Tolerance) -> Tolerance:
    if not isinstance(entry, Mapping) or set(entry) - {"abs", "rel"}:
        raise ValueError(f"{where} must be a table with keys abs and rel; got {entry!r}")
    values = {k: entry.get(k, getattr(fallback, k)) for k in ("abs", "rel")}
    for key, value in values.items():
        if not isinstance(value, int | float) or not math.isfinite(value) or value < 0:
            raise ValueError(f"{where}.{key} must be a finite number >= 0; got {value!r}")
    return Tolerance(abs=float(values["abs"]), rel=float(values["rel"]))


# -- opening the two runs ---------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class RunData:
    """One side of the comparison: its run and its replays."""

    label: str
    run: RunRecord
    replays: tuple[ReplayRecord, ...]


def open_run(spec: str) -> RunData:
    """``STORE`` (its newest run) or ``STORE:RUN_ID``.

    FileNotFoundError for a missing store, ValueError for an empty store or
    an unknown run id.
    """
    path, run_id = spec, None
    head, sep, tail = spec.rpartition(":")
    if sep and tail.isdigit() and head:
        path, run_id = head, int(tail)
    with Store.open(path, create=False, readonly=True) as store:
        if run_id is None:
            run_id = store.latest_run_id()
            if run_id is None:
                raise ValueError(f"{store.path}: the store holds no run")
        run = store.run(run_id)
        return RunData(label=f"{store.path}:{run_id}", run=run, replays=store.replays(run_id))


# -- the comparison ---------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class Finding:
    """One line of the gate's verdict."""

    kind: str
    """``regression`` (fails the gate) or ``note`` (reported only)."""
    engine: str
    regime: str
    metric: str
    """A store metric column, ``time_per_impact`` or ``status``."""
    scene: str
    """Scene name, or ``(p90 of n)`` / ``(median of n)`` for an aggregate, empty for a run-level note."""
    baseline: str
    current: str
    detail: str = ""

    def line(self) -> str:
        where = " ".join(part for part in (self.engine, self.regime, self.metric, self.scene) if part)
        text = f"{where}: {self.baseline} -> {self.current}"
        return text + (f" ({self.detail})" if self.detail else "")


@dataclass(frozen=True, slots=True)
class GateResult:
    """The verdict: every finding and what was checked."""

    baseline: str
    current: str
    matched: int
    findings: tuple[Finding, ...]
    checked: tuple[tuple[str, str, str], ...]
    """Every (engine, regime, metric) checked: the JUnit test cases."""

    @property
    def regressions(self) -> tuple[Finding, ...]:
        return tuple(f for f in self.findings if f.kind == "regression")

    @property
    def notes(self) -> tuple[Finding, ...]:
        return tuple(f for f in self.findings if f.kind == "note")

    @property
    def exit_status(self) -> int:
        return 1 if self.regressions else 0

    def to_dict(self) -> dict[str, Any]:
        """The verdict as JSON-ready data (``gate --json``): every finding and every check."""

        def finding(f: Finding) -> dict[str, str]:
            return {
                "engine": f.engine, "regime": f.regime, "metric": f.metric, "scene": f.scene,
                "baseline": f.baseline, "current": f.current, "detail": f.detail,
            }  # fmt: skip

        return {
            "baseline": self.baseline,
            "current": self.current,
            "matched": self.matched,
            "passed": not self.regressions,
            "exit_status": self.exit_status,
            "regressions": [finding(f) for f in self.regressions],
            "notes": [finding(f) for f in self.notes],
            "checked": [{"engine": e, "regime": r, "metric": m} for e, r, m in self.checked],
        }


def _regime(record: ReplayRecord) -> str:
    """The regime a finding is grouped under: ``sliding`` .. for planar rows, ``3d-sliding`` .. for 3-D ones
    (planar and 3-D replays are never pooled in an aggregate)."""
    return record.regime if record.dimension == 2 else f"3d-{record.regime}"


def match_key(record: ReplayRecord) -> tuple[str, str, str]:
    """Scene hash, engine and the preset name (or the settings, for custom and sweep settings)."""
    named = record.preset not in ("custom", "sweep")
    return (record.scene_hash, record.engine, f"preset:{record.preset}" if named else record.settings)


def _index(replays: Iterable[ReplayRecord]) -> dict[tuple[str, str, str], ReplayRecord]:
    index: dict[tuple[str, str, str], ReplayRecord] = {}
    for record in replays:
        index.setdefault(match_key(record), record)
    return index


def _fmt(value: float | None) -> str:
    return "null" if value is None else f"{value:.4g}"


def _higher_is_better(column: str) -> bool:
    return any(column in m.columns() and m.better == "higher" for m in METRICS)


def gate(
    baseline: RunData, current: RunData, tolerances: Tolerances = DEFAULT_TOLERANCES, *, time: bool = True
) -> GateResult:
    """Compare ``current`` against ``baseline``; ValueError when no replay matches."""
    base, cur = _index(baseline.replays), _index(current.replays)
    pairs = [(base[k], cur[k]) for k in base if k in cur]
    if not pairs:
        raise ValueError(
            f"no replay of {current.label} matches one of {baseline.label} (by scene hash, engine and preset): "
            "is it the same suite?"
        )
    findings = [*_version_notes(baseline.run, current.run), *_unmatched(base, cur)]
    findings += _status_findings(pairs)
    checked: set[tuple[str, str, str]] = set()
    ok_pairs = [(b, c) for b, c in pairs if b.status == "ok" and c.status == "ok"]
    for column in tolerances.columns():
        findings += _metric_findings(ok_pairs, column, tolerances)
    groups: dict[tuple[str, str], list[tuple[ReplayRecord, ReplayRecord]]] = {}
    for b, c in pairs:
        groups.setdefault((b.engine, _regime(b)), []).append((b, c))
    for (engine, regime), group in sorted(groups.items()):
        checked.add((engine, regime, FAILURES))
        checked.update((engine, regime, column) for column in tolerances.columns())
        if time:
            checked.add((engine, regime, TIME))
            findings += _time_findings(engine, regime, group, tolerances)
    checked.update((f.engine, f.regime, f.metric) for f in findings if f.kind == "regression")
    return GateResult(
        baseline=baseline.label,
        current=current.label,
        matched=len(pairs),
        findings=tuple(findings),
        checked=tuple(sorted(checked)),
    )


def _version_notes(baseline: RunRecord, current: RunRecord) -> list[Finding]:
    notes = []
    for engine in sorted(set(baseline.engine_versions) | set(current.engine_versions)):
        before, after = baseline.engine_versions.get(engine), current.engine_versions.get(engine)
        if before != after:
            notes.append(
                Finding("note", engine, "", "engine_version", "", str(before), str(after), "engine version changed")
            )
    return notes


def _unmatched(base: Mapping[Any, ReplayRecord], cur: Mapping[Any, ReplayRecord]) -> list[Finding]:
    """A baseline replay missing from the current run is a regression (it may hide a crash the
    runner did not record, or a suite that silently shrank); a new replay is a note."""
    findings = []
    for kind, only, source in (
        ("regression", set(base) - set(cur), base),
        ("note", set(cur) - set(base), cur),
    ):
        counts: dict[tuple[str, str], int] = {}
        for key in only:
            group = (source[key].engine, _regime(source[key]))
            counts[group] = counts.get(group, 0) + 1
        for (engine, regime), n in sorted(counts.items()):
            before, after = ("present", "missing") if kind == "regression" else ("absent", "new")
            detail = "in the baseline only" if kind == "regression" else "in the current run only, not compared"
            findings.append(Finding(kind, engine, regime, FAILURES, f"({n} replays)", before, after, detail))
    return findings


def _status_findings(pairs: Sequence[tuple[ReplayRecord, ReplayRecord]]) -> list[Finding]:
    findings = []
    for b, c in pairs:
        if b.status == c.status:
            continue
        if b.status == "ok":
            findings.append(
                Finding(
                    "regression",
                    c.engine,
                    _regime(c),
                    FAILURES,
                    c.scene_name,
                    "ok",
                    c.status,
                    f"new failure: {c.reason[:200]}" if c.reason else "new failure",
                )
            )
        else:
            kind = "fixed" if c.status == "ok" else "failure category changed"
            findings.append(Finding("note", c.engine, _regime(c), FAILURES, c.scene_name, b.status, c.status, kind))
    return findings


def _metric_findings(
    pairs: Sequence[tuple[ReplayRecord, ReplayRecord]], column: str, tolerances: Tolerances
) -> list[Finding]:
    tol, higher = tolerances.of(column), _higher_is_better(column)
    findings = []
    groups: dict[tuple[str, str], list[tuple[float, float]]] = {}
    for b, c in pairs:
        before, after = b.metrics.get(column), c.metrics.get(column)
        if before is None or after is None:
            if before is not None:
                findings.append(
                    Finding(
                        "note", c.engine, _regime(c), column, c.scene_name, _fmt(before), "null", "no longer measured"
                    )
                )
            continue
        groups.setdefault((c.engine, _regime(c)), []).append((before, after))
        if not tol.allows(before, after, higher_is_better=higher):
            findings.append(
                Finding(
                    "regression",
                    c.engine,
                    _regime(c),
                    column,
                    c.scene_name,
                    _fmt(before),
                    _fmt(after),
                    f"tolerance abs {tol.abs:g} + rel {tol.rel:g}",
                )
            )
    q = tolerances.quantile
    for (engine, regime), values in sorted(groups.items()):
        arr = np.abs(np.array(values))
        before, after = (float(np.quantile(arr[:, i], 1.0 - q if higher else q)) for i in (0, 1))
        if not tol.allows(before, after, higher_is_better=higher):
            findings.append(
                Finding(
                    "regression",
                    engine,
                    regime,
                    column,
                    f"(p{100 * q:.0f} of {len(values)})",
                    _fmt(before),
                    _fmt(after),
                    f"tolerance abs {tol.abs:g} + rel {tol.rel:g}",
                )
            )
    return findings


def _time_findings(
    engine: str, regime: str, group: Sequence[tuple[ReplayRecord, ReplayRecord]], tolerances: Tolerances
) -> list[Finding]:
    ratios = np.array(
        [
            math.log(c.time_per_impact_s / b.time_per_impact_s)
            for b, c in group
            if b.status == c.status == "ok" and b.time_per_impact_s and c.time_per_impact_s
        ]
    )
    if ratios.size < tolerances.time_min_replays:
        return []
    shift = float(np.median(ratios))
    floor = float(np.quantile(ratios, 0.25))  # a real slowdown shows in (nearly) every replay
    spread = 1.4826 * float(np.median(np.abs(ratios - shift)))  # robust standard deviation
    stderr = 1.2533 * spread / math.sqrt(ratios.size)  # of the median
    detail = (
        f"median ratio {math.exp(shift):.3f}, lower quartile {math.exp(floor):.3f}, "
        f"noise {stderr:.3f} in log, n {ratios.size}"
    )
    if floor > math.log1p(tolerances.time_threshold) and shift > tolerances.time_z * stderr:
        base = float(np.median([b.time_per_impact_s for b, _ in group if b.time_per_impact_s]))
        cur = float(np.median([c.time_per_impact_s for _, c in group if c.time_per_impact_s]))
        return [
            Finding(
                "regression",
                engine,
                regime,
                TIME,
                f"(median of {ratios.size})",
                f"{base * 1e3:.4g} ms",
                f"{cur * 1e3:.4g} ms",
                f"{100 * math.expm1(shift):+.0f} %, {detail}",
            )
        ]
    return []


# -- reports ----------------------------------------------------------------------------


def text_report(result: GateResult) -> str:
    """The lines printed by the command: every regression, then the notes, then the verdict."""
    lines = [f"gate: {result.current} against {result.baseline}, {result.matched} replays matched"]
    lines += [f"REGRESSION {f.line()}" for f in result.regressions]
    lines += [f"note {f.line()}" for f in result.notes]
    verdict = f"{len(result.regressions)} regression(s)" if result.regressions else "no regression"
    lines.append(f"gate: {verdict} in {len(result.checked)} checks")
    return "\n".join(lines) + "\n"


def junit_xml(result: GateResult) -> str:
    """JUnit XML: one testcase per engine x regime x metric, failed with its reasons."""
    by_case: dict[tuple[str, str, str], list[Finding]] = {}
    for finding in result.regressions:
        by_case.setdefault((finding.engine, finding.regime, finding.metric), []).append(finding)
    root = ET.Element("testsuites")
    suite = ET.SubElement(
        root,
        "testsuite",
        name="impactbench gate",
        tests=str(len(result.checked)),
        failures=str(sum(1 for case in result.checked if case in by_case)),
        errors="0",
    )
    for engine, regime, metric in result.checked:
        case = ET.SubElement(suite, "testcase", classname=f"{engine}.{regime}", name=metric)
        found = by_case.get((engine, regime, metric))
        if found:
            failure = ET.SubElement(case, "failure", message=f"{len(found)} regression(s)", type="regression")
            failure.text = "\n".join(f.line() for f in found)
    notes = ET.SubElement(suite, "system-out")
    notes.text = "\n".join(f.line() for f in result.notes)
    return '<?xml version="1.0" encoding="utf-8"?>\n' + ET.tostring(root, encoding="unicode") + "\n"


def markdown(result: GateResult, *, limit: int = 50) -> str:
    """A Markdown summary for a CI step summary or a pull-request comment."""
    verdict = "**no regression**" if not result.regressions else f"**{len(result.regressions)} regression(s)**"
    lines = [
        "## impactbench gate",
        "",
        f"{verdict}: `{result.current}` against `{result.baseline}`, {result.matched} replays matched, "
        f"{len(result.checked)} checks.",
        "",
    ]
    failing = sorted({(f.engine, f.regime, f.metric) for f in result.regressions})
    if failing:
        counts = {
            case: sum(1 for f in result.regressions if (f.engine, f.regime, f.metric) == case) for case in failing
        }
        lines += ["| engine | regime | metric | regressions |", "|---|---|---|---|"]
        lines += [f"| {e} | {r} | {m} | {counts[(e, r, m)]} |" for e, r, m in failing]
        lines += ["", "<details><summary>every regression</summary>", ""]
        lines += [f"- {_md(f.line())}" for f in result.regressions[:limit]]
        if len(result.regressions) > limit:
            lines.append(f"- ... and {len(result.regressions) - limit} more")
        lines += ["", "</details>", ""]
    if result.notes:
        lines += ["Notes:", ""] + [f"- {_md(f.line())}" for f in result.notes[:limit]] + [""]
    return "\n".join(lines).rstrip("\n") + "\n"


def _md(text: str) -> str:
    return text.replace("|", "\\|").replace("<", "&lt;")
