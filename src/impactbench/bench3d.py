"""The 3-D side of ``impactbench bench``: 3-D families' replays, and the rotation probe.

A 3-D family (``dimension = 3``, :mod:`impactbench.sampling3d`) is replayed
by every engine with a 3-D adapter (:func:`impactbench.engine3d.spatial_engine`);
a planar-only engine is not planned on it at all (no rows: an engine is not
charged with failures for scenes it cannot hold; the run's ``options`` record
it under ``planar_only``). An engine that cannot be loaded is planned as the
planar side plans it, and its jobs are recorded ``unsupported``.

Settings: for each chosen preset ``P``, the 3-D adapter's ``P`` and its 3-D
variants ``P-*`` (MuJoCo's ``default-elliptic``, PyBullet's
``default-cone-friction``, ...), but not the adapter's
:attr:`~impactbench.engine3d.Spatial.EXPLICIT_PRESETS` (Drake's
``accurate-continuous``), which run only when named; with a sweep, the engine's settings ladder
(the planar adapter's: the same Settings schema); ``--settings`` as for the
planar families.

Jobs run through the same executors as planar ones (:func:`impactbench.runner.run_job`
hands a 3-D scene to :func:`run_job3d`). The metrics of a 3-D row, against the
spatial solver (Poisson), use the store's ``physics_*`` columns
(:func:`metrics3d`; ``docs/store.md``); the ``model_*`` columns stay NULL (no
one-step model is solved in 3-D).

The rotation probe (:mod:`impactbench.probe`) runs on the 3-D families'
probe scenes, per engine and preset (no sweep rungs): one job per scene x
engine x settings replays the scene turned through :data:`PROBE_ANGLES` and
gives the deviation per angle; its rows go to the store's ``probes`` table.
"""

from __future__ import annotations

import functools
import json
import math
import statistics
from collections import Counter, defaultdict
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Any

import numpy as np

from . import scene3d as s3
from .probe import DEFAULT_ANGLES
from .store import ProbeRecord, Store, canonical_json, scene_dict, scene_hash, utc_now

if TYPE_CHECKING:
    from impactbench.engines import Settings

    from .runner import Job, JobResult
    from .sampling3d import Sample3D

__all__ = [
    "PROBE_ANGLES",
    "Spatial3DSettings",
    "format_probes",
    "format_summary3d",
    "metrics3d",
    "probe_jobs",
    "run_job3d",
    "run_probes",
    "spatial_settings",
]

PROBE_ANGLES: tuple[float, ...] = DEFAULT_ANGLES
"""The probe's turns about the contact normal, degrees."""
TRUTH_CACHE = 1024
"""Exact answers kept per worker process (a 3-D scene is replayed under every settings; the full
suite has 480 3-D scenes, each answer tens of kB with its impulse path)."""


# ---------------------------------------------------------------------------
# Settings
# ---------------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class Spatial3DSettings:
    """Per engine, what the 3-D families are replayed with."""

    settings: Mapping[str, tuple[Settings, ...]]
    """Engine -> settings (empty for an engine that cannot be loaded)."""
    versions: Mapping[str, str]
    planar_only: Mapping[str, str] = field(default_factory=dict)
    """Engine -> why it has no 3-D rows (``planar engine``)."""

    def probe_settings(self) -> dict[str, tuple[Settings, ...]]:
        """Per engine, the named presets among its settings (the probe's)."""
        return {
            e: tuple(s for s in ladder if s.preset not in ("sweep", "custom")) for e, ladder in self.settings.items()
        }


def _variants(presets: Mapping[str, Settings], chosen: Sequence[str], explicit: Sequence[str] = ()) -> list[Settings]:
    """``P`` and its 3-D variants ``P-*`` for each chosen preset ``P``, in the adapter's order;
    a preset in ``explicit`` only when it is named itself."""
    picked = []
    for wanted in chosen:
        picked += [
            s
            for name, s in presets.items()
            if name == wanted or (name.startswith(f"{wanted}-") and name not in explicit)
        ]
    return picked


def spatial_settings(
    engines: Sequence[str], presets: Sequence[str], sweep: str, extra: Mapping[str, Settings]
) -> Spatial3DSettings:
    """The 3-D settings of each of ``engines`` (names already checked) for the chosen presets and sweep."""
    from impactbench.engines import EngineError, get_engine

    from .bench import _short
    from .engine3d import PLANAR, spatial_engine

    settings: dict[str, tuple[Settings, ...]] = {}
    versions: dict[str, str] = {}
    planar_only: dict[str, str] = {}
    for name in engines:
        try:
            adapter = spatial_engine(name)
        except (EngineError, ImportError) as error:
            settings[name], versions[name] = (), f"unavailable: {error}"
            continue
        if adapter is None:
            planar_only[name] = PLANAR
            continue
        versions[name] = str(adapter.version)
        ladder = _variants(adapter.presets(), presets, type(adapter).EXPLICIT_PRESETS)
        if sweep != "none":
            rungs = tuple(get_engine(name).sweep())
            ladder.extend(_short(rungs) if sweep == "short" else rungs)
        if name in extra:
            ladder.append(extra[name])
        unique: dict[str, Settings] = {}
        for entry in ladder:
            unique.setdefault(canonical_json(entry.to_dict()), entry)
        settings[name] = tuple(unique.values())
    return Spatial3DSettings(settings, versions, planar_only)


# ---------------------------------------------------------------------------
# Jobs (in the worker)
# ---------------------------------------------------------------------------


@functools.lru_cache(maxsize=TRUTH_CACHE)
def _truth(scene_json: str) -> tuple[s3.Scene3D, Any]:
    """A 3-D scene and its exact answer (Poisson), from its canonical JSON (cached per process)."""
    from .spatial import solve_scene

    scene = s3.scene_from_dict(json.loads(scene_json))
    return scene, solve_scene(scene)


def _moved(scene: s3.Scene3D, states: Sequence[s3.State3D]) -> s3.Scene3D:
    bodies = tuple(
        b if b.is_ground else replace(b, velocity=st.velocity, omega=st.omega) for b, st in zip(scene.bodies, states)
    )
    return replace(scene, bodies=bodies)  # type: ignore[arg-type]


def metrics3d(
    scene: s3.Scene3D, truth: Any, bodies: Sequence[s3.State3D], impulse: Sequence[float], penetration: float
) -> dict[str, float | None]:
    """The store's metric columns of one 3-D replay against the exact answer (``docs/store.md``)."""
    from .compare3d import approach_speed, velocity_error3d

    where = truth.contact
    n = np.asarray(where.normal)
    c0 = approach_speed(scene)
    after_engine = s3.contact_velocity(_moved(scene, bodies), where)
    after_truth = s3.contact_velocity(_moved(scene, truth.bodies), where)
    p_true, p_engine = np.asarray(truth.impulse), np.asarray(impulse, dtype=np.float64)
    pn = float(p_true @ n)
    ke0 = s3.kinetic_energy(scene)
    engine_loss = ke0 - s3.kinetic_energy(scene, bodies)
    dv = after_engine - after_truth
    dp = p_engine - p_true
    return {  # the columns of the metrics with a 3-D definition (Metric.spatial)
        "physics_velocity": velocity_error3d(scene, bodies, truth.bodies, c0),
        "physics_normal": -float(dv @ n) / c0,
        "physics_tangential": float(np.linalg.norm(dv - (dv @ n) * n)) / c0,
        "physics_energy": (engine_loss - truth.energy_loss) / ke0 if ke0 > 0 else None,
        "physics_impulse_normal": float(dp @ n) / pn if pn > 0 else None,
        "physics_impulse_friction": float(np.linalg.norm(dp - (dp @ n) * n)) / pn if pn > 0 else None,
        "penetration": penetration,
    }


def run_job3d(job: Job, tick: Callable[[], None] | None = None) -> JobResult:
    """A 3-D job: replay the scene ``job.repeats`` times (score the first, time them all), or,
    for a probe job (``job.scene`` = ``{"dimension": 3, "probe": angles, "scene": ...}``), the probe."""
    from impactbench.engines import EngineError

    from .engine3d import PLANAR
    from .runner import JobResult, _adapter, _attempt, _failure, _settings

    try:
        adapter = _adapter(job.engine, 3)
    except (EngineError, ImportError) as error:
        return _failure(job, "unavailable", error, getattr(error, "category", "unsupported"))
    if adapter is None:
        return JobResult(job.index, "unknown", "unsupported", reason=PLANAR)
    if tick is not None:
        tick()
    settings = _settings(canonical_json(dict(job.settings)))
    if "probe" in job.scene:
        return _probe_job(job, adapter, settings, tick)
    scene, truth = _truth(canonical_json(dict(job.scene)))
    replays = []
    for _ in range(max(job.repeats, 1)):
        outcome = _attempt(job, str(adapter.version), lambda: adapter.replay3d(scene, settings))
        if isinstance(outcome, JobResult):
            return outcome
        replays.append(outcome)
        if tick is not None:
            tick()
    first = replays[0]
    return JobResult(
        job.index,
        str(first.version),
        "ok",
        reason="; ".join(first.notes),
        metrics=metrics3d(scene, truth, first.bodies, first.impulse, first.max_penetration),
        time_per_impact_s=statistics.median(r.wall_s for r in replays),
        build_s=statistics.median(r.build_s for r in replays),
        repeats=len(replays),
        steps=first.steps,
    )


def _probe_job(job: Job, adapter: Any, settings: Settings, tick: Callable[[], None] | None) -> JobResult:
    """The probe of one scene: per angle, the answer turned back against the first angle's (``metrics``
    keys ``angle:<degrees>``, plus ``spread`` and ``truth_spread``)."""
    from .compare3d import exact
    from .probe import spread_of
    from .runner import JobResult, _attempt

    angles = [float(a) for a in job.scene["probe"]]
    scene = s3.scene_from_dict(job.scene["scene"])
    turned = [s3.rotated_about_normal(scene, math.radians(a)) for a in angles]
    answers, walls = [], []
    for each in turned:
        outcome = _attempt(job, str(adapter.version), functools.partial(adapter.replay3d, each, settings))
        if isinstance(outcome, JobResult):
            return outcome
        answers.append(outcome.bodies)
        walls.append(outcome.wall_s)
        if tick is not None:
            tick()
    per_angle = spread_of(scene, answers, angles)
    truth = spread_of(scene, [exact(each) for each in turned], angles)
    metrics: dict[str, float | None] = {f"angle:{a:g}": v for a, v in zip(angles, per_angle)}
    metrics.update(spread=max(per_angle), truth_spread=max(truth))
    return JobResult(
        job.index,
        str(adapter.version),
        "ok",
        metrics=metrics,
        time_per_impact_s=statistics.median(walls),
        repeats=len(angles),
    )


# ---------------------------------------------------------------------------
# The probe in a run
# ---------------------------------------------------------------------------


def probe_jobs(
    probes: Sequence[Sample3D], settings: Mapping[str, Sequence[Settings]], angles: Sequence[float] = PROBE_ANGLES
) -> list[tuple[Job, Sample3D]]:
    """One probe job per scene x engine x settings, with its sample."""
    from .runner import Job

    out: list[tuple[Job, Sample3D]] = []
    for engine, ladder in settings.items():
        for entry in ladder or (None,):
            for sample in probes:
                scene = {"dimension": 3, "probe": list(angles), "scene": scene_dict(sample.scene)}
                job = Job(len(out), scene, engine, entry.to_dict() if entry is not None else {}, 1)
                out.append((job, sample))
    return out


def _value(value: float | None) -> float:
    return math.nan if value is None else float(value)


def _probe_record(run_id: int, job: Job, sample: Sample3D, result: JobResult, version: str) -> ProbeRecord:
    angles = tuple(float(a) for a in job.scene["probe"])
    ok = result.status == "ok"
    return ProbeRecord(
        run_id=run_id,
        family=sample.family,
        scene_hash=scene_hash(sample.scene),
        scene_name=sample.scene.name,
        regime=sample.regime,
        engine=job.engine,
        engine_version=result.engine_version if result.engine_version not in ("unknown", "unavailable") else version,
        preset=str(job.settings.get("preset", "unavailable")),
        settings=canonical_json(dict(job.settings)),
        status=result.status,
        reason=result.reason,
        angles=angles,
        per_angle=tuple(_value(result.metrics.get(f"angle:{a:g}")) for a in angles) if ok else (),
        spread=result.metrics.get("spread") if ok else None,
        truth_spread=result.metrics.get("truth_spread") if ok else None,
        time_per_impact_s=result.time_per_impact_s,
        recorded_utc=utc_now(),
    )


def run_probes(
    store: Store,
    run_id: int,
    probes: Sequence[Sample3D],
    settings: Spatial3DSettings,
    executor: Any,
    *,
    resume: bool = False,
) -> int:
    """Run the probe jobs of ``probes`` through ``executor`` into ``store``; returns the rows written."""
    pairs = probe_jobs(probes, settings.probe_settings())
    if resume:
        done = store.probe_keys(run_id)
        pairs = [
            (j, s)
            for j, s in pairs
            if (
                scene_hash(s.scene),
                j.engine,
                settings.versions.get(j.engine, "unknown"),
                canonical_json(dict(j.settings)),
            )
            not in done
        ]
    by_index = {job.index: (job, sample) for job, sample in pairs}
    rows: list[ProbeRecord] = []

    def sink(result: JobResult) -> None:
        job, sample = by_index[result.index]
        rows.append(_probe_record(run_id, job, sample, result, settings.versions.get(job.engine, "unknown")))

    store.add_scenes(s.scene for s in probes)
    try:
        executor.run([job for job, _ in pairs], sink)
    finally:
        store.add_probes(rows)
    return len(rows)


# ---------------------------------------------------------------------------
# Text summaries
# ---------------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class Unsolved:
    """A 3-D sample the spatial solver could not solve (not replayed), for the coverage count."""

    family: str
    regime: str = "unsolved"
    tier: int = 3


def unsolved_of(options: Mapping[str, Any]) -> list[Unsolved]:
    """The unsolved samples a run's ``options`` name (``family/seed/index``)."""
    return [Unsolved(str(name).split("/")[0]) for name in options.get("unsolved", ())]


COVERAGE3D_COLUMNS = ("samples", "sliding", "sticking", "reversal", "unsolved", "tier 1", "tier 2", "tier 3")


def coverage3d(samples: Iterable[Any]) -> dict[str, dict[str, int]]:
    """Per 3-D family (and ``all``): samples per regime (``unsolved`` included) and per solver tier."""
    table: dict[str, Counter[str]] = defaultdict(Counter)
    for s in samples:
        for family in (s.family, "all"):
            table[family][s.regime] += 1
            table[family][f"tier {s.tier}"] += 1
            table[family]["samples"] += 1
    order = sorted(f for f in table if f != "all") + ["all"] * ("all" in table)
    return {family: dict(table[family]) for family in order}


def format_summary3d(records: Sequence[Any]) -> str:
    """Per engine, preset and regime of the 3-D rows (sweep rungs pooled): failures, p50/p90 velocity error, time."""
    groups: dict[tuple[str, str, str], list[Any]] = defaultdict(list)
    for r in records:
        groups[(r.engine, r.preset, r.regime)].append(r)
    head = f"{'engine':<10}{'preset':<24}{'regime':<10}{'n':>6}{'fail':>6}{'p50':>10}{'p90':>10}{'ms/impact':>11}"
    lines = [head, "-" * len(head)]
    for (engine, preset, regime), group in sorted(groups.items()):
        ok = [r for r in group if r.status == "ok" and r.metrics.get("physics_velocity") is not None]
        cells = f"{engine:<10}{preset:<24}{regime:<10}{len(group):>6}{len(group) - len(ok):>6}"
        if ok:
            errors = np.array([r.metrics["physics_velocity"] for r in ok], dtype=float)
            wall = np.median([r.time_per_impact_s or 0.0 for r in ok]) * 1e3
            cells += f"{np.median(errors):>10.2e}{np.percentile(errors, 90):>10.2e}{wall:>11.3f}"
        lines.append(cells)
    return "\n".join(lines) + "\n"


def format_probes(records: Sequence[ProbeRecord]) -> str:
    """The probe's spread per engine, preset and scene."""
    head = f"{'engine':<10}{'preset':<24}{'scene':<26}{'spread':>10}{'exact':>10}"
    lines = [head, "-" * len(head)]
    for r in sorted(records, key=lambda r: (r.engine, r.preset, r.scene_name)):
        spread = f"{r.spread:>10.2e}" if r.spread is not None else f"{r.status:>10}"
        exact = f"{r.truth_spread:>10.1e}" if r.truth_spread is not None else f"{'':>10}"
        lines.append(f"{r.engine:<10}{r.preset:<24}{r.scene_name:<26}{spread}{exact}")
    return "\n".join(lines) + "\n"
