"""Fill a results store with real engine replays, for the report and gate tests.

A small stand-in for the benchmark runner: each scene is replayed in-process
``repeats`` times per engine and settings, scored with the metric registry
and written through :mod:`impactbench.store`, so the tests see the same
records a ``bench`` run writes, with real times and real errors.
"""

from __future__ import annotations

import math
import statistics
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, replace

from impactbench.engines import EngineAdapter, EngineError, Replay, Settings, get_engine
from impactbench.metrics import errors, replay_metrics
from impactbench.scene import Scene, analytic, scene_from_dict
from impactbench.store import ReplayRecord, RunRecord, Store, canonical_json, scene_hash, utc_now

ROD_LENGTH = 1.0
ROD_THICKNESS = 0.02


@dataclass(frozen=True, slots=True)
class Sample:
    family: str
    sample: int
    params: Mapping[str, float]
    scene: Scene


def rod_drop(angle: float, mu: float, *, slide: float = 0.0, e: float = 0.5) -> Scene:
    """A 1 m x 0.02 m, 1 kg rod touching the ground with its lower end at angle ``angle`` (rad),
    cg at ((L/2) cos t, (L/2) sin t + thickness/2) as in ``scenarios/rod-ground.toml``, falling at 2 m/s."""
    half = ROD_LENGTH / 2
    return scene_from_dict(
        {
            "name": f"rod/{math.degrees(angle):.0f}deg/mu{mu:.2f}/u{slide:.1f}",
            "bodies": [
                {
                    "shape": {"type": "rod", "length": ROD_LENGTH, "thickness": ROD_THICKNESS},
                    "mass": 1.0,
                    "position": [half * math.cos(angle), half * math.sin(angle) + ROD_THICKNESS / 2],
                    "angle": angle,
                    "velocity": [slide, -2.0],
                    "omega": 0.0,
                },
                {"shape": {"type": "ground"}},
            ],
            "e": e,
            "mu": mu,
            "mu_static": None,
        }
    )


def rod_family(n_angles: int = 4, n_mu: int = 3, *, slide: float = 0.0) -> list[Sample]:
    """Rods at angles 15..75 deg x mu 0.1..0.8, a grid (the ``rod-ground`` parameters t and mu)."""
    samples = []
    for i in range(n_angles):
        for j in range(n_mu):
            angle = math.radians(15 + 60 * i / max(n_angles - 1, 1))
            mu = 0.1 + 0.7 * j / max(n_mu - 1, 1)
            samples.append(
                Sample(
                    "rod-ground", len(samples), {"angle": angle, "mu": mu, "u": slide}, rod_drop(angle, mu, slide=slide)
                )
            )
    return samples


AdapterFactory = Callable[[str], EngineAdapter]


def _attempt(adapter: EngineAdapter, sample: Sample, settings: Settings) -> Replay | tuple[str, str]:
    """One replay, or (status, reason) of its failure."""
    try:
        return adapter.replay(sample.scene, settings)
    except EngineError as error:
        return getattr(error, "category", "diverged"), str(error)
    except Exception as error:  # the in-process stand-in for a worker that died
        return "crashed", f"{type(error).__name__}: {error}"


def replay_records(
    adapter: EngineAdapter, samples: Sequence[Sample], settings: Settings, *, run_id: int, repeats: int
) -> list[ReplayRecord]:
    """One stored row per sample: ``repeats`` passes over every sample (so each row's repeats are
    spread over the run), the median stepping time, every metric of the last replay."""
    results: list[list[Replay | tuple[str, str]]] = [[] for _ in samples]
    for _ in range(repeats):
        for sample, done in zip(samples, results):
            if not done or isinstance(done[-1], Replay):
                done.append(_attempt(adapter, sample, settings))
    return [_record(adapter, s, settings, done, run_id) for s, done in zip(samples, results)]


def _record(
    adapter: EngineAdapter, sample: Sample, settings: Settings, done: list[Replay | tuple[str, str]], run_id: int
) -> ReplayRecord:
    truth = analytic(sample.scene)
    model = analytic(replace(sample.scene, mu_static=None), law="newton-lcp")
    common = {
        "run_id": run_id,
        "family": sample.family,
        "sample": sample.sample,
        "params": sample.params,
        "scene_hash": scene_hash(sample.scene),
        "scene_name": sample.scene.name,
        "regime": truth.outcome.regime,
        "diagram": truth.outcome.diagram,
        "model_regime": model.outcome.regime,
        "engine": adapter.name,
        "engine_version": adapter.version,
        "preset": settings.preset,
        "settings": canonical_json(settings.to_dict()),
        "recorded_utc": utc_now(),
    }
    last = done[-1]
    if not isinstance(last, Replay):
        return ReplayRecord(**common, status=last[0], reason=last[1])
    replays = [r for r in done if isinstance(r, Replay)]
    scored = {"physics": errors(truth, last), "model": errors(model, last)}
    return ReplayRecord(
        **common,
        status="ok",
        metrics=replay_metrics(last, scored),
        engine_regime=last.regime,
        time_per_impact_s=statistics.median(r.wall_s for r in replays),
        build_s=statistics.median(r.build_s for r in replays),
        repeats=len(replays),
        steps=last.steps,
    )


def fill(
    store: Store,
    samples: Sequence[Sample],
    *,
    engines: Sequence[str] = ("pymunk", "mujoco"),
    presets: Sequence[str] = ("default",),
    settings: Mapping[str, Sequence[Settings]] | None = None,
    adapters: AdapterFactory = get_engine,
    repeats: int = 3,
    commit: str = "0" * 40,
    versions: Mapping[str, str] | None = None,
) -> int:
    """Append one completed run; ``settings[engine]`` replaces that engine's presets. Returns the run id.

    ``versions`` overrides the engine versions recorded for the run (the rows keep the adapters').
    """
    chosen = {name: adapters(name) for name in engines}
    run = RunRecord(
        started_utc=utc_now(),
        commit=commit,
        commit_dirty=False,
        machine={"node": "test", "system": "Linux", "cpu": {"count": 2}},
        impactbench_version="0.1.0",
        engine_versions=dict(versions or {n: a.version for n, a in chosen.items()}),
        command="storefill",
        options={"engines": list(engines), "presets": list(presets), "repeats": repeats},
    )
    run_id = store.begin_run(run)
    store.add_scenes(s.scene for s in samples)
    records = []
    for name, adapter in chosen.items():
        ladder = list(settings[name]) if settings and name in settings else [adapter.presets()[p] for p in presets]
        for rung in ladder:
            records += replay_records(adapter, samples, rung, run_id=run_id, repeats=repeats)
    store.add_replays(records)
    store.finish_run(run_id, "completed")
    return run_id


class _InProcess:
    """Runs benchmark jobs here, one by one (the runner's executors, without processes)."""

    def run(self, jobs: Sequence[object], on_result: Callable[[object], None]) -> None:
        from impactbench.runner import run_job

        for job in jobs:
            on_result(run_job(job))  # type: ignore[arg-type]


def add_3d(store: Store, *, families: Sequence[str] = ("sphere-3d", "capsule-3d"), n: int = 2) -> int:
    """Add real MuJoCo replays of ``n`` samples of 3-D ``families`` (presets default, default-elliptic,
    a short sweep) and their rotation probes to the store's latest run, through the benchmark itself."""
    from impactbench.bench import Selection, execute

    selection = Selection(engines=("mujoco",), families=tuple(families), presets=("default",), sweep="short", n=n)
    return execute(store, selection, _InProcess(), command="storefill 3-D", resume=True)
