"""Every registered engine against the one contract (as dm_control's
``domains_test.py`` runs every check on every task).

An engine registered but not available here (its library missing) is skipped
with the reason; every other check runs on every engine.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from impactbench.engine_api import SWEEP_DTS
from impactbench.engines import engine_names, engine_status, get_engine
from impactbench.scene import Disk, Ground, Scene, SceneBody

ENGINES = engine_names()


@pytest.fixture(params=ENGINES)
def engine(request: pytest.FixtureRequest):  # type: ignore[no-untyped-def]
    reason = engine_status()[request.param]
    if reason is not None:
        pytest.skip(f"{request.param} not available: {reason}")
    return get_engine(request.param)


def sliding_disk() -> Scene:
    """A disk dropped at 1 m/s while sliding at 3 m/s (mu = 0.3: sliding throughout, Routh-Poisson)."""
    return Scene(
        "sliding-disk",
        (SceneBody(Disk(0.1, "sphere"), 1.0, (0.0, 0.1), 0.0, (3.0, -1.0), 0.0), SceneBody(Ground())),
        e=0.5,
        mu=0.3,
    )


def test_presets_include_default_and_accurate(engine) -> None:  # type: ignore[no-untyped-def]
    presets = engine.presets()
    assert {"default", "accurate"} <= set(presets)
    for name, settings in presets.items():
        assert settings.preset == name


def test_the_sweep_is_a_ladder_of_distinct_settings(engine) -> None:  # type: ignore[no-untyped-def]
    """15-40 rungs, each marked ``sweep``, none twice, covering 1/60 s down to 1e-5 s."""
    rungs = engine.sweep()
    assert 15 <= len(rungs) <= 40
    assert all(s.preset == "sweep" for s in rungs)
    keys = {(s.dt, s.iterations, tuple(sorted((k, repr(v)) for k, v in s.params.items()))) for s in rungs}
    assert len(keys) == len(rungs)
    dts = {s.dt for s in rungs}
    assert set(SWEEP_DTS) <= dts
    for s in rungs:  # the budget covers at least 0.2 s of simulated time
        assert s.max_steps * s.dt >= 0.2 - 1e-12


def test_the_impulse_path_ends_at_the_reported_impulses(engine) -> None:  # type: ignore[no-untyped-def]
    replay = engine.replay(sliding_disk(), engine.presets()["accurate"])
    path = replay.impulse_path
    assert path.ndim == 2 and path.shape[1] == 2 and path.shape[0] >= 1
    assert path.dtype == np.float64
    np.testing.assert_allclose(path[-1], (replay.impulse_tangent, replay.impulse_normal), rtol=1e-12, atol=1e-15)
    assert np.all(np.diff(path[:, 1]) >= -1e-12 * abs(path[-1, 1]))  # normal impulse only pushes
    assert math.isfinite(float(path.sum()))
