"""Every registered engine against the one contract (as dm_control's
``domains_test.py`` runs every check on every task).

An engine registered but not available here (its library missing) is skipped
with the reason; every other check runs on every engine. Checks of the
harness's cache apply to adapters built on :class:`EngineBase`.

Reference values: the single-mode registry check compares each engine with
the one-step ``newton-lcp`` impulse (``ib.solve(..., law="newton-lcp")``),
the model these engines solve, within the bound the adapter records in
``ACCURACY`` (a measurement over the registry, see the engine's document).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from impactbench.engine_api import SWEEP_DTS, EngineBase, Replay, Settings
from impactbench.engines import EngineError, engine_names, engine_status, get_engine
from impactbench.metrics import errors
from impactbench.registry import scenarios
from impactbench.scene import Disk, Ground, Rod, Scene, SceneBody, analytic

ENGINES = engine_names()


@pytest.fixture(params=ENGINES)
def engine(request: pytest.FixtureRequest):  # type: ignore[no-untyped-def]
    reason = engine_status()[request.param]
    if reason is not None:
        pytest.skip(f"{request.param} not available: {reason}")
    return get_engine(request.param)


def harness(engine) -> type[EngineBase]:  # type: ignore[no-untyped-def,type-arg]
    """The adapter's class, for the cache checks (skipped for adapters not on the harness)."""
    if not isinstance(engine, EngineBase):
        pytest.skip(f"{engine.name} is not built on EngineBase")
    return type(engine)


def sliding_sphere(**changes: object) -> Scene:
    """A sphere dropped at 1 m/s while sliding at 3 m/s (mu = 0.3: sliding throughout)."""
    scene = Scene(
        "sliding-sphere",
        (SceneBody(Disk(0.1, "sphere"), 1.0, (0.0, 0.1), 0.0, (3.0, -1.0), 0.0), SceneBody(Ground())),
        e=0.5,
        mu=0.3,
    )
    return dataclasses.replace(scene, **changes)  # type: ignore[arg-type]


def tilted_rod() -> Scene:
    """A rod at 40 degrees dropped at 1 m/s, mu = 0.8 (sticking in newton-lcp)."""
    a = 0.7
    body = SceneBody(Rod(1.0, 0.02), 1.0, (0.5 * math.cos(a), 0.5 * math.sin(a) + 0.01), a, (0.0, -1.0), 0.0)
    return Scene("tilted-rod", (body, SceneBody(Ground())), 0.5, 0.8)


def fields(r: Replay) -> tuple[object, ...]:
    """Everything a replay reports except the wall times."""
    return (
        r.bodies,
        r.impulse_normal,
        r.impulse_tangent,
        tuple(r.slip.tolist()),
        tuple(map(tuple, r.impulse_path.tolist())),
        r.regime,
        r.max_penetration,
        r.steps,
        r.notes,
    )


# ---------------------------------------------------------------- presets, params, sweep
def test_presets_include_default_and_accurate(engine) -> None:  # type: ignore[no-untyped-def]
    presets = engine.presets()
    assert {"default", "accurate"} <= set(presets)
    for name, settings in presets.items():
        assert settings.preset == name


def test_unknown_params_are_rejected_naming_the_key(engine) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(ValueError, match="no_such_knob"):
        engine.replay(sliding_sphere(), Settings(params={"no_such_knob": 1.0}))


def test_the_sweep_is_a_ladder_of_distinct_settings(engine) -> None:  # type: ignore[no-untyped-def]
    """15-40 rungs, each marked ``sweep``, none twice, covering 1/60 s down to 1e-5 s."""
    rungs = engine.sweep()
    assert 15 <= len(rungs) <= 40
    assert all(s.preset == "sweep" for s in rungs)
    keys = {(s.dt, s.iterations, tuple(sorted((k, repr(v)) for k, v in s.params.items()))) for s in rungs}
    assert len(keys) == len(rungs)
    assert set(SWEEP_DTS) <= {s.dt for s in rungs}
    for s in rungs:  # the budget covers at least 0.2 s of simulated time
        assert s.max_steps * s.dt >= 0.2 - 1e-12


def test_every_sweep_rung_is_accepted(engine) -> None:  # type: ignore[no-untyped-def]
    """Each rung's params pass the engine's schema (the replay may still fail as data)."""
    for rung in engine.sweep():
        try:
            engine.replay(sliding_sphere(), dataclasses.replace(rung, max_steps=min(rung.max_steps, 20000)))
        except EngineError:
            pass


# ---------------------------------------------------------------- the record
def test_the_impulse_path_ends_at_the_reported_impulses(engine) -> None:  # type: ignore[no-untyped-def]
    replay = engine.replay(sliding_sphere(), engine.presets()["accurate"])
    path = replay.impulse_path
    assert path.ndim == 2 and path.shape[1] == 2 and path.shape[0] >= 1
    assert path.dtype == np.float64
    np.testing.assert_allclose(path[-1], (replay.impulse_tangent, replay.impulse_normal), rtol=1e-12, atol=1e-15)
    assert np.all(np.diff(path[:, 1]) >= -1e-12 * abs(path[-1, 1]))  # the normal impulse only pushes
    assert path[-1, 1] > 0


def test_mu_static_is_noted(engine) -> None:  # type: ignore[no-untyped-def]
    replay = engine.replay(sliding_sphere(mu_static=0.6), engine.presets()["accurate"])
    assert any("mu_static" in note for note in replay.notes)


# ---------------------------------------------------------------- the cache
@pytest.mark.parametrize("preset", ["default", "accurate"])
@pytest.mark.parametrize("make", [sliding_sphere, tilted_rod], ids=["sphere", "rod"])
def test_a_reused_world_answers_bit_for_bit_like_a_fresh_one(engine, preset: str, make) -> None:  # type: ignore[no-untyped-def]
    """Replay in a fresh world; then other initial states of the same family and
    another family; then the first scene again, twice: the same numbers, exactly."""
    cls = harness(engine)
    settings = engine.presets()[preset]
    scene = make()
    cls.clear_cache()
    fresh = fields(engine.replay(scene, settings))
    body = scene.bodies[0]
    moved = dataclasses.replace(body, velocity=(body.velocity[0] + 0.5, body.velocity[1] - 0.5), omega=2.0)
    engine.replay(dataclasses.replace(scene, bodies=(moved, scene.bodies[1])), settings)
    engine.replay(dataclasses.replace(scene, mu=scene.mu + 0.1), settings)
    assert fields(engine.replay(scene, settings)) == fresh
    assert fields(engine.replay(dataclasses.replace(scene, name="copy"), settings)) == fresh
    assert len(cls.cached_families()) >= 1


def test_a_failed_replay_leaves_no_cache(engine) -> None:  # type: ignore[no-untyped-def]
    cls = harness(engine)
    cls.clear_cache()
    short = dataclasses.replace(engine.presets()["accurate"], max_steps=1)
    with pytest.raises(EngineError):
        engine.replay(sliding_sphere(), short)
    assert cls.cached_families() == ()
    engine.replay(sliding_sphere(), engine.presets()["accurate"])
    assert len(cls.cached_families()) == 1


# ---------------------------------------------------------------- failures and their categories
def test_no_contact_is_an_engine_error(engine) -> None:  # type: ignore[no-untyped-def]
    """The sphere moves away from the ground: nothing to replay."""
    away = sliding_sphere(bodies=(SceneBody(Disk(0.1, "sphere"), 1.0, (0.0, 0.1), 0.0, (0.0, 1.0), 0.0), Ground_()))
    with pytest.raises(EngineError) as info:
        engine.replay(away, dataclasses.replace(engine.presets()["default"], max_steps=200))
    assert info.value.category == "no-contact"


def test_no_separation_within_the_budget_is_an_engine_error(engine) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(EngineError) as info:
        engine.replay(sliding_sphere(), dataclasses.replace(engine.presets()["accurate"], max_steps=1))
    assert info.value.category == "no-separation"


def test_tunnelling_is_an_engine_error(engine) -> None:  # type: ignore[no-untyped-def]
    """A 1 cm disk 5 cm above the ground (beyond any engine's contact margin) at
    100 m/s with a 10 ms step moves 1 m per step: it is first seen 0.95 m deep,
    47 times its own width past the surface."""
    fast = sliding_sphere(
        bodies=(SceneBody(Disk(0.01, "sphere"), 1.0, (0.0, 0.06), 0.0, (0.0, -100.0), 0.0), Ground_())
    )
    with pytest.raises(EngineError) as info:
        engine.replay(fast, dataclasses.replace(engine.presets()["default"], dt=1e-2, max_steps=200))
    assert info.value.category == "tunnelled"


@pytest.mark.parametrize(
    ("body", "field"),
    [
        (SceneBody(Disk(1e-12, "sphere"), 1.0, (0.0, 1e-12), 0.0, (0.0, -1.0), 0.0), "radius"),
        (SceneBody(Rod(1.0, 1e-12), 1.0, (0.0, 5e-13), 0.0, (0.0, -1.0), 0.0), "thickness"),
        (SceneBody(Disk(0.1, "sphere"), 1e-30, (0.0, 0.1), 0.0, (0.0, -1.0), 0.0), "mass"),
        (SceneBody(Disk(0.1, "sphere"), 1.0, (0.0, 0.1), 0.0, (0.0, -1e12), 0.0), "velocity"),
    ],
    ids=["tiny-disk", "thin-rod", "light", "fast"],
)
def test_sizes_and_speeds_outside_the_engine_raise_naming_the_field(engine, body: SceneBody, field: str) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(EngineError, match=rf"scene\.bodies\[0\]\.\w*\.?{field}") as info:
        engine.replay(sliding_sphere(bodies=(body, Ground_())), engine.presets()["accurate"])
    assert info.value.category == "unsupported"


def Ground_() -> SceneBody:
    return SceneBody(Ground())


# ---------------------------------------------------------------- against the model
SINGLE_MODE = [
    s
    for s in scenarios()
    if "hard" not in s.tags and analytic(s, law="newton-lcp").outcome.regime == analytic(s).outcome.regime != "reversal"
]
"""Registry scenes where Routh-Poisson and newton-lcp agree on one regime throughout (no mode change)."""


@pytest.mark.parametrize("preset", ["default", "accurate"])
@pytest.mark.parametrize("scene", SINGLE_MODE, ids=lambda s: s.name)
def test_single_mode_registry_scenes_match_newton_lcp(engine, scene: Scene, preset: str) -> None:  # type: ignore[no-untyped-def]
    """Within the engine's recorded ``ACCURACY[preset][regime]`` (velocity error over C0)."""
    model = analytic(dataclasses.replace(scene, mu_static=None), law="newton-lcp")
    bound = getattr(type(engine), "ACCURACY", {}).get(preset, {}).get(model.outcome.regime)
    if bound is None:
        pytest.skip(f"{engine.name} records no accuracy for {preset} / {model.outcome.regime}")
    replay = engine.replay(scene, engine.presets()[preset])
    assert errors(model, replay).velocity <= bound
