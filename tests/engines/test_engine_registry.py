"""The engine registry: entry points plus IMPACTBENCH_ENGINES, and failure categories."""

from __future__ import annotations

import pickle

import pytest

from impactbench.engines import (
    ENGINE_NAMES,
    ENV_VAR,
    FAILURE_CATEGORIES,
    EngineError,
    engine_names,
    engine_status,
    get_engine,
)


def test_the_packaged_engines_are_registered_through_entry_points(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv(ENV_VAR, raising=False)
    assert {"pymunk", "pybullet", "mujoco"} <= set(engine_names())
    assert ENGINE_NAMES == engine_names()
    for name in ("pymunk", "pybullet", "mujoco"):
        assert engine_status()[name] is None
        assert get_engine(name).name == name


def test_the_environment_adds_engines(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv(ENV_VAR, "named=tests.engines.fake_engines:Named, missing=no_such_module_xyz:Engine")
    names = engine_names()
    assert names[-2:] == ("named", "missing")
    assert get_engine("named").name == "named"
    status = engine_status()
    assert status["named"] is None
    assert status["missing"] is not None and "no_such_module_xyz" in status["missing"]
    with pytest.raises(EngineError, match="not available") as info:
        get_engine("missing")
    assert info.value.category == "unsupported"


def test_an_unknown_engine_lists_the_known_ones() -> None:
    with pytest.raises(ValueError, match="pymunk") as info:
        get_engine("nonesuch")
    assert "nonesuch" in str(info.value)


def test_a_malformed_environment_entry_is_refused(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv(ENV_VAR, "broken")
    with pytest.raises(ValueError, match=ENV_VAR):
        engine_names()


def test_engine_error_carries_its_category_through_pickling() -> None:
    error = EngineError("went through the floor", category="tunnelled")
    again = pickle.loads(pickle.dumps(error))
    assert (str(again), again.category) == ("went through the floor", "tunnelled")
    assert EngineError("x").category == "diverged"
    assert set(FAILURE_CATEGORIES) >= {"timeout", "crashed", "unsupported", "no-contact"}
    with pytest.raises(ValueError, match="category"):
        EngineError("x", category="bad luck")


def test_an_adapter_on_the_harness_needs_only_its_primitives(monkeypatch: pytest.MonkeyPatch) -> None:
    """``fake_engines.Ideal`` (build, reset, run, presets, sweep: 40 lines) registered
    through the environment gets validation, limits, the cache, the rules and the
    record from the harness; its answer is the newton-lcp one it applies."""
    from impactbench.scene import Disk, Ground, Scene, SceneBody, analytic
    from tests.engines.fake_engines import Ideal

    monkeypatch.setenv(ENV_VAR, "ideal=tests.engines.fake_engines:Ideal")
    engine = get_engine("ideal")
    Ideal.clear_cache()
    Ideal.built = 0
    scene = Scene(
        "s", (SceneBody(Disk(0.1, "sphere"), 1.0, (0.0, 0.1), 0.0, (3.0, -1.0), 0.0), SceneBody(Ground())), 0.5, 0.3
    )
    truth = analytic(scene, law="newton-lcp")
    replay = engine.replay(scene)
    assert replay.bodies == truth.bodies
    assert (replay.impulse_normal, replay.impulse_tangent) == (truth.outcome.I_N, truth.outcome.I_F)
    assert replay.regime == truth.outcome.regime == "sliding"
    engine.replay(scene)
    assert Ideal.built == 1  # the second replay reused the world
    with pytest.raises(ValueError, match="'gian'"):
        engine.replay(scene, engine.presets()["default"].__class__(params={"gian": 0.5}))
    with pytest.raises(EngineError) as info:
        engine.replay(scene, engine.presets()["default"].__class__(max_steps=1))
    assert info.value.category == "no-separation"
    assert Ideal.cached_families() == ()  # the world the failed replay ran on was dropped
    engine.replay(scene)
    assert Ideal.built == 2
    tiny = Scene("t", (SceneBody(Disk(1e-4), 1.0, (0.0, 1e-4), 0.0, (0.0, -1.0), 0.0), SceneBody(Ground())), 0.5, 0.3)
    with pytest.raises(EngineError, match=r"scene\.bodies\[0\]\.shape\.radius"):
        engine.replay(tiny)
    half = engine.replay(scene, engine.presets()["default"].__class__(params={"gain": 0.5}))
    assert half.impulse_normal == pytest.approx(0.5 * truth.outcome.I_N, rel=1e-15)
