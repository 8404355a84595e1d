"""``impactbench bench``: sampled impacts x engines x settings, into the store.

A run samples each chosen scenario family (:mod:`impactbench.sampling`, plus
the family's named fixture scenes), classifies every sample by Routh, picks
each engine's settings (named presets, its sweep ladder, ``--settings``),
runs every scene x engine x settings as one job (:mod:`impactbench.runner`)
and appends one row per job to ``DIR/results.sqlite`` (:mod:`impactbench.store`).
Failures are rows with their category. Ctrl-C keeps every row written so
far and marks the run ``interrupted``; ``--resume`` continues it. The 3-D
families and the rotation probe are :mod:`impactbench.bench3d`'s.
"""

from __future__ import annotations

import contextlib
import math
import resource
import signal
import sys
import threading
import time
from collections import Counter, defaultdict
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

from .sampling import Sample, classify, sample_family
from .store import STORE_NAME, ReplayRecord, RunRecord, Store, canonical_json, scene_hash, utc_now

if TYPE_CHECKING:
    from impactbench.engines import Settings

    from .bench3d import Spatial3DSettings
    from .metrics import Metric
    from .runner import Job, JobResult

__all__ = [
    "FULL_REPLAYS",
    "QUICK_N",
    "Plan",
    "Selection",
    "coverage",
    "format_coverage",
    "format_metrics",
    "format_summary",
    "metrics_legend",
    "plan",
    "run",
    "samples",
]

QUICK_N = 6
"""Samples per family in ``--quick`` (besides the named fixtures)."""
DEFAULT_N = 32
"""Samples per family when neither ``--n``, ``--quick`` nor ``--full`` is given."""
FULL_REPLAYS = 50_000
"""``--full`` draws enough samples per family for at least this many replays."""
FULL_MIN_N = 160
"""``--full`` draws at least this many samples per family."""
SHORT_SWEEP = 3
"""Rungs of each engine's ladder in a short sweep (``--quick``): first, middle, last."""


@dataclass(frozen=True, slots=True)
class Selection:
    """What a run replays: the parsed ``bench`` flags."""

    engines: tuple[str, ...] = ()
    """Empty: every available engine."""
    families: tuple[str, ...] = ()
    """Empty: every family."""
    tags: tuple[str, ...] = ()
    """A scene is kept when it carries every tag (its regime counts as a tag)."""
    presets: tuple[str, ...] = ("default", "accurate")
    sweep: str = "none"
    """``none``, ``short`` (a few rungs of each ladder) or ``full``."""
    settings: Mapping[str, Settings] = field(default_factory=lambda: MappingProxyType({}))
    """Extra settings per engine (``--settings``)."""
    n: int | None = None
    """Samples per family; None: the mode's default."""
    seed: int = 0
    mode: str = "default"
    """``quick``, ``full`` or ``default``."""
    repeats: int = 3
    """Replays per job, timed; the median is the time per impact."""
    fixtures: bool = True
    """Whether the families' named scenes join the samples."""


@dataclass(frozen=True, slots=True)
class Plan:
    """A run's work: the samples and, per engine, the settings to try."""

    samples: tuple[Sample, ...]
    settings: Mapping[str, tuple[Settings, ...]]
    """Engine -> settings, in order (empty for an engine that is not available)."""
    versions: Mapping[str, str]
    """Engine -> version ("unavailable: reason" for one that cannot load)."""
    n: int
    spatial: Spatial3DSettings | None = None
    """The 3-D families' settings per engine (None when the run has no 3-D family)."""
    probes: tuple[Any, ...] = ()
    """The 3-D families' probe scenes (:class:`~impactbench.sampling3d.Sample3D`)."""

    def ladders(self, dimension: int) -> Mapping[str, tuple[Settings, ...]]:
        """Engine -> settings for the families of ``dimension``."""
        return self.spatial.settings if dimension == 3 and self.spatial is not None else self.settings

    def version(self, engine: str, dimension: int) -> str:
        """The engine's version for the families of ``dimension``."""
        versions = self.spatial.versions if dimension == 3 and self.spatial is not None else self.versions
        return versions.get(engine, "unknown")

    def order(self) -> list[tuple[int, str, Settings | None]]:
        """(sample index, engine, settings) of every job: family by family, then engine, settings and
        sample, the samples grouped by their bodies' shapes and masses, so that consecutive jobs share
        an engine, its settings and the bodies (adapters reuse the world they built)."""
        families = list(dict.fromkeys(s.family for s in self.samples))
        out: list[tuple[int, str, Settings | None]] = []
        for family in families:
            mine = [i for i, s in enumerate(self.samples) if s.family == family and s.regime != "unsolved"]
            mine.sort(key=self._bodies_key)
            for engine, ladder in self.ladders(self.samples[mine[0]].dimension if mine else 2).items():
                for settings in ladder or (None,):
                    out.extend((i, engine, settings) for i in mine)
        return out

    def _bodies_key(self, index: int) -> str:
        return repr([(b.shape, b.mass, getattr(b, "k", None)) for b in self.samples[index].scene.bodies])

    def jobs(self, repeats: int) -> list[Job]:
        """Every sample x engine x settings, in :meth:`order`."""
        from .runner import Job
        from .store import scene_dict

        scenes = [scene_dict(s.scene) for s in self.samples]
        return [
            Job(index, scenes[i], engine, settings.to_dict() if settings is not None else {}, repeats, group=i)
            for index, (i, engine, settings) in enumerate(self.order())
        ]


def _unknown(kind: str, given: Sequence[str], known: Sequence[str]) -> None:
    bad = [g for g in given if g not in known]
    if bad:
        raise ValueError(f"unknown {kind} {', '.join(map(repr, bad))}; known: {', '.join(known)}")


def fixtures(family: str) -> tuple[Sample, ...]:
    """The family's named scenes as samples (index -1, no parameters)."""
    from .registry import default_registry

    return tuple(classify(family, -1, "fixture", {}, s) for s in default_registry().fixtures(family))


def samples(selection: Selection, n: int) -> tuple[Sample, ...]:
    """The chosen families' samples (and fixtures), filtered by tags; ValueError for unknown names."""
    from .registry import default_registry

    families = default_registry().families()
    chosen = selection.families or tuple(families)
    _unknown("family", chosen, tuple(families))
    picked: list[Sample] = []
    for name in chosen:
        if selection.fixtures:
            picked.extend(fixtures(name))
        picked.extend(sample_family(families[name], seed=selection.seed, n=n))
    if selection.tags:
        known = sorted({t for s in picked for t in _tags(s)})
        _unknown("tag", selection.tags, known)
        picked = [s for s in picked if set(selection.tags) <= _tags(s)]
    return tuple(picked)


def _tags(sample: Sample) -> set[str]:
    return {*sample.scene.tags, sample.regime, sample.family}


def _short(ladder: Sequence[Settings]) -> tuple[Settings, ...]:
    if len(ladder) <= SHORT_SWEEP:
        return tuple(ladder)
    picks = sorted({round(i * (len(ladder) - 1) / (SHORT_SWEEP - 1)) for i in range(SHORT_SWEEP)})
    return tuple(ladder[i] for i in picks)


def engine_settings(selection: Selection) -> tuple[dict[str, tuple[Settings, ...]], dict[str, str]]:
    """Per chosen engine, the settings to try and its version; ValueError for unknown names."""
    from impactbench.engines import EngineError, engine_names, get_engine

    known = engine_names()
    chosen = selection.engines or known
    _unknown("engine", chosen, known)
    _unknown("engine in --settings", tuple(selection.settings), chosen)
    settings: dict[str, tuple[Settings, ...]] = {}
    versions: dict[str, str] = {}
    preset_names: set[str] = set()
    for name in chosen:
        try:
            adapter = get_engine(name)
        except (EngineError, ImportError) as error:
            settings[name], versions[name] = (), f"unavailable: {error}"
            continue
        versions[name] = str(adapter.version)
        presets = adapter.presets()
        preset_names.update(presets)
        ladder = [presets[p] for p in selection.presets if p in presets]
        if selection.sweep != "none":
            rungs = tuple(adapter.sweep())
            ladder.extend(_short(rungs) if selection.sweep == "short" else rungs)
        if name in selection.settings:
            ladder.append(selection.settings[name])
        unique: dict[str, Settings] = {}
        for entry in ladder:
            unique.setdefault(canonical_json(entry.to_dict()), entry)
        settings[name] = tuple(unique.values())
    if preset_names:
        _unknown("preset", selection.presets, sorted(preset_names))
    return settings, versions


def plan(selection: Selection) -> Plan:
    """The run's samples and settings; ValueError for unknown names or a bad count."""

    settings, versions = engine_settings(selection)
    spatial = _spatial(selection, tuple(settings))
    n = selection.n
    if n is None:
        n = {"quick": QUICK_N, "default": DEFAULT_N}.get(selection.mode, 0)
    if n < 0:
        raise ValueError(f"--n must be >= 0, got {n}")
    if selection.mode == "full" and selection.n is None:
        per_scene = max(sum(max(len(s), 1) for s in settings.values()), 1)
        families = max(sum(f.dimension == 2 for f in _families(selection).values()), 1)
        n = max(FULL_MIN_N, math.ceil(FULL_REPLAYS / per_scene / families))  # the 3-D families come on top
    chosen = samples(selection, n)
    probes = _probes(selection) if spatial is not None else ()
    return Plan(chosen, MappingProxyType(settings), MappingProxyType(versions), n, spatial, probes)


def _families(selection: Selection) -> dict[str, Any]:
    from .registry import default_registry

    families = default_registry().families()
    return {name: families[name] for name in selection.families or families if name in families}


def _spatial(selection: Selection, engines: Sequence[str]) -> Spatial3DSettings | None:
    """The 3-D settings when the run has a 3-D family."""
    from .bench3d import spatial_settings

    if not any(f.dimension == 3 for f in _families(selection).values()):
        return None
    return spatial_settings(engines, selection.presets, selection.sweep, selection.settings)


def _probes(selection: Selection) -> tuple[Any, ...]:
    """The chosen 3-D families' probe scenes, filtered by tags."""
    from .sampling import probe_samples

    picked = [p for f in _families(selection).values() for p in probe_samples(f)]
    return tuple(p for p in picked if set(selection.tags) <= _tags(p))


class Executor(Protocol):
    """Where jobs run: :class:`~impactbench.runner.LocalPool` or :class:`~impactbench.runner.DaskPool`."""

    def run(self, jobs: Sequence[Job], on_result: Callable[[JobResult], None]) -> None: ...


def _record(run_id: int, sample: Sample, hash_: str, job: Job, result: JobResult, version: str) -> ReplayRecord:
    return ReplayRecord(
        run_id=run_id,
        family=sample.family,
        sample=sample.index,
        params=sample.params,
        scene_hash=hash_,
        scene_name=sample.scene.name,
        regime=sample.regime,
        diagram=sample.diagram,
        model_regime=sample.model_regime,
        engine=job.engine,
        engine_version=result.engine_version if result.engine_version != "unknown" else version,
        preset=str(job.settings.get("preset", "unavailable")),
        settings=canonical_json(dict(job.settings)),
        status=result.status,
        reason=result.reason,
        metrics=result.metrics,
        engine_regime=result.engine_regime,
        time_per_impact_s=result.time_per_impact_s,
        build_s=result.build_s,
        repeats=result.repeats,
        steps=result.steps,
        recorded_utc=utc_now(),
        dimension=sample.dimension,
        tier=sample.tier,
    )


class _Progress:
    """Rate and ETA on a terminal (tqdm); else one line per family as it completes."""

    def __init__(self, jobs: Sequence[Job], family_of: Mapping[int, str]) -> None:
        self._family_of = family_of
        self._left = Counter(family_of[j.index] for j in jobs)
        self._failed: Counter[str] = Counter()
        self._start = time.perf_counter()
        self._bar: Any = None
        if sys.stderr.isatty():
            from tqdm import tqdm

            self._bar = tqdm(total=len(jobs), unit="replay", file=sys.stderr, smoothing=0.05)

    def update(self, result: JobResult) -> None:
        family = self._family_of[result.index]
        self._left[family] -= 1
        if result.status != "ok":
            self._failed[family] += 1
        if self._bar is not None:
            self._bar.update(1)
        elif self._left[family] == 0:
            wall = time.perf_counter() - self._start
            print(f"  {family}: done, {self._failed[family]} failed, {wall:.1f} s into the run", file=sys.stderr)

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()


@dataclass
class _Sink:
    """Turns results into store rows, written in batches (one transaction each)."""

    store: Store
    run_id: int
    jobs: Sequence[Job]
    samples: Sequence[Sample]
    hashes: Sequence[str]
    """Scene hash per sample."""
    versions: Mapping[str, str]
    progress: _Progress
    job_sample: Mapping[int, int]
    buffer: list[ReplayRecord] = field(default_factory=list)
    last_flush: float = field(default_factory=time.monotonic)

    def __call__(self, result: JobResult) -> None:
        job = self.jobs[result.index]
        i = self.job_sample[result.index]
        version = self.versions.get(job.engine, "unknown")
        self.buffer.append(_record(self.run_id, self.samples[i], self.hashes[i], job, result, version))
        self.progress.update(result)
        if len(self.buffer) >= 500 or time.monotonic() - self.last_flush > 2.0:
            self.flush()

    def flush(self) -> None:
        self.store.add_replays(self.buffer)
        self.buffer = []
        self.last_flush = time.monotonic()


def _begin(
    store: Store, selection: Selection, the_plan: Plan, command: str, options: Mapping[str, Any], resume: bool
) -> int:
    from .context import calibrate, commit_info, impactbench_version, machine_info

    if resume and store.latest_run_id() is not None:
        run_id = store.latest_run_id()
        assert run_id is not None
        store.reopen_run(run_id)
        return run_id
    commit = commit_info()
    return store.begin_run(
        RunRecord(
            started_utc=utc_now(),
            commit=str(commit["id"]),
            commit_dirty=bool(commit["dirty"]),
            machine=machine_info(),
            impactbench_version=impactbench_version(),
            engine_versions=dict(the_plan.versions),
            command=command,
            options=dict(options),
            calibration_s=calibrate(),
        )
    )


def execute(
    store: Store,
    selection: Selection,
    executor: Executor,
    *,
    command: str = "",
    options: Mapping[str, Any] | None = None,
    resume: bool = False,
) -> int:
    """Plan the run, run its jobs into ``store``; returns the run id.

    With ``resume``, continue the store's latest run, skipping the jobs it
    already holds. KeyboardInterrupt: rows so far are kept, the run is marked
    ``interrupted`` and the interrupt is raised again.
    """
    the_plan = plan(selection)
    everything = the_plan.jobs(selection.repeats)
    store.add_scenes(s.scene for s in the_plan.samples)
    run_id = _begin(store, selection, the_plan, command, {**(options or {}), **_run_notes(the_plan)}, resume)
    sample_of = _job_samples(the_plan)
    hashes = [scene_hash(s.scene) for s in the_plan.samples]
    jobs = everything
    if resume:
        done = store.keys(run_id)
        jobs = [j for j in jobs if _key(j, hashes[sample_of[j.index]], the_plan) not in done]
    family_of = {j.index: the_plan.samples[sample_of[j.index]].family for j in jobs}
    progress = _Progress(jobs, family_of)
    sink = _Sink(store, run_id, everything, the_plan.samples, hashes, the_plan.versions, progress, sample_of)
    try:
        executor.run(jobs, sink)
        if the_plan.spatial is not None and the_plan.probes:
            from .bench3d import run_probes

            sink.flush()
            run_probes(store, run_id, the_plan.probes, the_plan.spatial, executor, resume=resume)
    except KeyboardInterrupt:
        sink.flush()
        store.finish_run(run_id, "interrupted")
        raise
    finally:
        progress.close()
    sink.flush()
    store.finish_run(run_id, "completed")
    return run_id


def _run_notes(the_plan: Plan) -> dict[str, Any]:
    """What the run's options record besides the selection: n, and for 3-D families the engines
    without 3-D replays and the samples the spatial solver could not solve (not replayed)."""
    notes: dict[str, Any] = {"n": the_plan.n}
    if the_plan.spatial is not None:
        notes["planar_only"] = dict(the_plan.spatial.planar_only)
        notes["unsolved"] = [s.scene.name for s in the_plan.samples if s.regime == "unsolved"]
    return notes


def _job_samples(the_plan: Plan) -> dict[int, int]:
    """Job index -> sample index, in :meth:`Plan.jobs` order."""
    return {index: i for index, (i, _, _) in enumerate(the_plan.order())}


def _key(job: Job, hash_: str, the_plan: Plan) -> tuple[str, str, str, str]:
    version = the_plan.version(job.engine, 3 if job.scene.get("dimension") == 3 else 2)
    return (hash_, job.engine, version, canonical_json(dict(job.settings)))


# ---------------------------------------------------------------------------
# Summaries
# ---------------------------------------------------------------------------


def coverage(records: Iterable[Any]) -> dict[str, dict[str, int]]:
    """Per family (and ``all``), samples per regime and per Fig. 4 type (``"4a"`` .. ``"4d"``).

    ``records`` are :class:`~impactbench.sampling.Sample` values, or anything
    else with ``family``, ``regime`` and ``diagram`` (one per scene).
    """
    table: dict[str, Counter[str]] = defaultdict(Counter)
    for r in records:
        for family in (r.family, "all"):
            table[family][r.regime] += 1
            if r.diagram:  # a 3-D sample solved by integration has no Fig. 4 type
                table[family][f"4{r.diagram}"] += 1
            table[family]["samples"] += 1
    order = sorted(f for f in table if f != "all") + ["all"] * ("all" in table)
    return {family: dict(table[family]) for family in order}


COVERAGE_COLUMNS = ("samples", "sliding", "sticking", "reversal", "4a", "4b", "4c", "4d")


def format_coverage(table: Mapping[str, Mapping[str, int]], columns: Sequence[str] = COVERAGE_COLUMNS) -> str:
    """The coverage as a text table (planar columns by default; ``bench3d.COVERAGE3D_COLUMNS`` for 3-D)."""
    head = f"{'family':<12}" + "".join(f"{c:>10}" for c in columns)
    lines = [head, "-" * len(head)]
    for family, counts in table.items():
        lines.append(f"{family:<12}" + "".join(f"{counts.get(c, 0):>10}" for c in columns))
    return "\n".join(lines) + "\n"


def format_summary(records: Sequence[ReplayRecord]) -> str:
    """Per engine, preset and regime (hard family apart; sweep rungs pooled): failures, p50/p90 errors, time."""
    groups: dict[tuple[str, str, str], list[ReplayRecord]] = defaultdict(list)
    for r in records:
        groups[(r.engine, r.preset, "hard" if r.family == "hard" else r.regime)].append(r)
    head = (
        f"{'engine':<10}{'preset':<10}{'regime':<10}{'n':>6}{'fail':>6}"
        f"{'phys p50':>10}{'p90':>10}{'model p50':>11}{'p90':>10}{'ms/impact':>11}"
    )
    lines = [head, "-" * len(head)]
    for (engine, preset, regime), group in sorted(groups.items()):
        ok = [r for r in group if r.status == "ok" and r.metrics.get("physics_velocity") is not None]
        cells = f"{engine:<10}{preset:<10}{regime:<10}{len(group):>6}{len(group) - len(ok):>6}"
        if ok:
            phys = np.array([r.metrics["physics_velocity"] for r in ok], dtype=float)
            model = np.array([r.metrics.get("model_velocity") or math.nan for r in ok], dtype=float)
            wall = np.median([r.time_per_impact_s or 0.0 for r in ok]) * 1e3
            cells += (
                f"{np.median(phys):>10.2e}{np.percentile(phys, 90):>10.2e}"
                f"{np.nanmedian(model):>11.2e}{np.nanpercentile(model, 90):>10.2e}{wall:>11.3f}"
            )
        lines.append(cells)
    return "\n".join(lines) + "\n"


def _metric_column(entry: Metric, reference: str) -> str:
    return f"{reference}_{entry.name}" if entry.scored is not None else entry.name


def _metric_cell(entry: Metric, values: Sequence[float]) -> float | None:
    """A group's figure for one metric: the share of 1s of a higher-is-better
    metric (regime match), else the p90 of the magnitudes (signed errors pooled)."""
    if not values:
        return None
    if entry.better == "higher":
        return float(np.mean(values))
    return float(np.percentile(np.abs(values), 90))


def format_metrics(records: Sequence[ReplayRecord], reference: str = "physics") -> str:
    """Per engine, preset and regime (as :func:`format_summary`), one figure per
    registry metric over the ok replays: the p90 of its magnitude, or for a
    higher-is-better metric its mean; metrics scored against ``reference``."""
    from .metrics import METRICS

    groups: dict[tuple[str, str, str], list[ReplayRecord]] = defaultdict(list)
    for r in records:
        if r.status == "ok":
            groups[(r.engine, r.preset, "hard" if r.family == "hard" else r.regime)].append(r)
    heads = [entry.name.split("_", 1) + [""] * (entry.name.count("_") == 0) for entry in METRICS]
    widths = [max(9, *(len(part) + 1 for part in head)) for head in heads]
    lead = f"{'':<10}{'':<10}{'':<10}{'':>6}"
    top = lead + "".join(f"{h[0]:>{w}}" for h, w in zip(heads, widths))
    head = f"{'engine':<10}{'preset':<10}{'regime':<10}{'ok':>6}" + "".join(
        f"{h[1]:>{w}}" for h, w in zip(heads, widths)
    )
    lines = [top, head, "-" * len(head)]
    for (engine, preset, regime), group in sorted(groups.items()):
        cells = f"{engine:<10}{preset:<10}{regime:<10}{len(group):>6}"
        for entry, width in zip(METRICS, widths):
            column = _metric_column(entry, reference)
            values = [v for r in group if (v := r.metrics.get(column)) is not None and math.isfinite(v)]
            value = _metric_cell(entry, values)
            cells += f"{'-' if value is None else f'{value:.2g}':>{width}}"
        lines.append(cells)
    return "\n".join(lines) + "\n"


def metrics_legend(reference: str = "physics") -> str:
    """One line saying what :func:`format_metrics` shows, from the metric registry."""
    from .metrics import METRICS

    against = {"physics": "Routh-Poisson", "model": "newton-lcp"}.get(reference, reference)
    p90 = ", ".join(f"{e.name} [{e.unit}]" for e in METRICS if e.better == "lower")
    share = ", ".join(e.name for e in METRICS if e.better == "higher")
    return f"every metric over the ok replays, against {against}: p90 of |value| of {p90}; share of replays for {share}"


def format_failures(records: Sequence[ReplayRecord]) -> str:
    """Failures per engine and category."""
    counts = Counter((r.engine, r.status) for r in records if r.status != "ok")
    if not counts:
        return "no failures\n"
    return "".join(f"  {engine:<10}{status:<15}{count:>7}\n" for (engine, status), count in sorted(counts.items()))


def _write_report(store_path: Path, out: Path, records: Sequence[ReplayRecord]) -> Path:
    """The dashboard of the store: ``report.write_report(store_path, out)``."""
    from .report import write_report

    return write_report(store_path, out)


def _spatial_text(store: Store, run_id: int, records: Sequence[ReplayRecord]) -> str:
    """The 3-D part of the printed summary (empty when the run has no 3-D rows)."""
    from .bench3d import COVERAGE3D_COLUMNS, coverage3d, format_probes, format_summary3d, unsolved_of

    spatial = [r for r in records if r.dimension == 3]
    probes = store.probes(run_id)
    if not spatial and not probes:
        return ""
    run = store.run(run_id)
    scenes = {(r.family, r.sample, r.scene_hash): r for r in spatial}
    skipped = ", ".join(f"{e} ({why})" for e, why in dict(run.options.get("planar_only", {})).items())
    return (
        "\n3-D samples per regime and solver tier (spatial solver, Poisson)\n"
        + format_coverage(coverage3d([*scenes.values(), *unsolved_of(run.options)]), COVERAGE3D_COLUMNS)
        + ("\n" + f"not replayed on 3-D families: {skipped}\n" if skipped else "")
        + "\n3-D velocity error over C0 vs the spatial solver\n"
        + format_summary3d(spatial)
        + "\nrotation probe: spread of the answers turned back (velocity error over C0)\n"
        + format_probes(probes)
        + "\n"
    )


def _children_cpu_s() -> float:
    """CPU seconds (user + system) of this process's finished children: the local workers."""
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


@contextlib.contextmanager
def _terminate_as_interrupt() -> Iterator[None]:
    """SIGTERM ends a run as Ctrl-C does (rows kept, run marked interrupted); only in the main thread."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def interrupt(signum: int, frame: object) -> None:
        raise KeyboardInterrupt

    previous = signal.signal(signal.SIGTERM, interrupt)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def run(
    *,
    out: Path,
    selection: Selection,
    executor: Executor,
    command: str = "",
    options: Mapping[str, Any] | None = None,
    resume: bool = False,
) -> int:
    """``impactbench bench``: run into ``out/results.sqlite``, print coverage and summary, write the dashboard.

    A :class:`~impactbench.runner.LocalPool` executor is closed once its jobs are done, so that
    its workers' CPU time (counted when they have ended) is printed.
    """
    from .runner import LocalPool

    out.mkdir(parents=True, exist_ok=True)
    start, children = time.perf_counter(), _children_cpu_s()
    with Store.open(out / STORE_NAME) as store, _terminate_as_interrupt():
        try:
            run_id = execute(store, selection, executor, command=command, options=options, resume=resume)
        except KeyboardInterrupt:
            print(f"\ninterrupted: the rows so far are in {store.path}; --resume continues the run", file=sys.stderr)
            return 130
        wall = time.perf_counter() - start
        workers = "workers elsewhere"
        if isinstance(executor, LocalPool):
            executor.close()  # its workers' CPU time counts once they have ended
            workers = f"local workers' CPU time {_children_cpu_s() - children:.1f} s"
        every = store.replays(run_id)
        spatial_text = _spatial_text(store, run_id, every)
    records = [r for r in every if r.dimension == 2]
    samples_of = {(r.family, r.sample, r.scene_hash): r for r in every}
    print(
        f"run {run_id}: {len(every)} replays of {len(samples_of)} scenes in {wall:.1f} s ({workers}) -> {out / STORE_NAME}"
    )
    if records:
        print("\nsamples per regime and Fig. 4 type (Routh-Poisson)")
        print(format_coverage(coverage(r for r in samples_of.values() if r.dimension == 2)))
        print("velocity error over C0: vs Routh-Poisson (physics) and vs newton-lcp (engine model)")
        print(format_summary(records))
        print(metrics_legend())
        print(format_metrics(records))
    print(spatial_text, end="")
    records = list(every)
    print("failures")
    print(format_failures(records))
    print(f"dashboard: {_write_report(out / STORE_NAME, out, records)}")
    print(f"fronts of time against error: impactbench pareto {out / STORE_NAME}")
    return 0
