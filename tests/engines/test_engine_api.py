"""The harness's own rules, on synthetic traces and scenes (and one pickled pymunk replay)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from impactbench.engine_api import (
    BodyState,
    EngineError,
    Limits,
    Settings,
    Trace,
    check_params,
    check_trace,
    choice,
    contact_pair,
    extent_along,
    make_param,
    number,
    numbers,
    regime_from_slip,
    sweep_rung,
    tunnel_depth,
)
from impactbench.scene import Box, Disk, Ground, Rod, Scene, SceneBody

SPHERE = Scene(
    "s", (SceneBody(Disk(0.1, "sphere"), 2.0, (0.0, 0.1), 0.0, (3.0, -1.0), 0.0), SceneBody(Ground())), 0.5, 0.3
)
SETTINGS = Settings(dt=1e-3, max_steps=100)


def trace(**changes: object) -> Trace:
    """A clean trace of SPHERE: bounced at (2.55, 0.5) after 1 contact step, separated."""
    fields: dict[str, object] = {
        "bodies": (BodyState(2.55, 0.5, -11.25), BodyState(0.0, 0.0, 0.0)),
        "slip": np.array([3.0, 1.425]),
        "impulse_path": np.array([[0.9, 3.0]]),
        "max_penetration": 0.0,
        "steps": 3,
        "wall_s": 1e-6,
        "contact_steps": 1,
        "separated": True,
    }
    fields.update(changes)
    return Trace(**fields)  # type: ignore[arg-type]


@pytest.mark.parametrize(
    ("changes", "category"),
    [
        ({"bodies": (BodyState(math.nan, 0.5, 0.0), BodyState(0.0, 0.0, 0.0))}, "nan"),
        ({"passed_through": "the disk went below the ground"}, "tunnelled"),
        ({"max_penetration": 0.2000001}, "tunnelled"),  # the disk's width along +y is 0.2 m
        ({"contact_steps": 0}, "no-contact"),
        ({"separated": False}, "no-separation"),
        ({"bodies": (BodyState(3.0, 1.0001, 0.0), BodyState(0.0, 0.0, 0.0))}, "energy-gain"),
    ],
)
def test_each_rule_raises_its_category(changes: dict[str, object], category: str) -> None:
    with pytest.raises(EngineError) as info:
        check_trace(SPHERE, SETTINGS, trace(**changes))
    assert info.value.category == category


def test_a_clean_trace_passes_and_deep_but_not_through_is_no_error() -> None:
    check_trace(SPHERE, SETTINGS, trace())
    check_trace(SPHERE, SETTINGS, trace(max_penetration=0.2))


def test_energy_gain_is_not_judged_under_gravity() -> None:
    """Gravity does work during the contact steps: only impacts without it are judged."""
    heavy = Scene(SPHERE.name, SPHERE.bodies, SPHERE.e, SPHERE.mu, gravity=9.81)
    check_trace(heavy, SETTINGS, trace(bodies=(BodyState(3.0, 1.0001, 0.0), BodyState(0.0, 0.0, 0.0))))


def test_the_tunnel_depth_is_the_thinner_width_along_the_normal() -> None:
    """A rod of length 1 m and thickness 0.02 m at 0.7 rad on the ground: width
    along +y = L sin(0.7) + t (a capsule's support in y), derived by hand."""
    rod = SceneBody(Rod(1.0, 0.02), 1.0, (0.0, 1.0), 0.7, (0.0, -1.0), 0.0)
    scene = Scene("r", (rod, SceneBody(Ground())), 0.5, 0.3)
    assert tunnel_depth(scene) == pytest.approx(math.sin(0.7) + 0.02, rel=1e-15)
    box = SceneBody(Box(0.4, 0.2), 1.0, (0.0, 1.0), math.pi / 2, (0.0, -1.0), 0.0)
    assert extent_along(box, (0.0, 1.0)) == pytest.approx(0.4, rel=1e-12)  # turned upright
    assert extent_along(SceneBody(Ground()), (0.0, 1.0)) == math.inf


def test_body_one_is_the_free_body_on_the_ground() -> None:
    assert contact_pair(SPHERE) == (0, 1)
    flipped = Scene("f", (SPHERE.bodies[1], SPHERE.bodies[0]), 0.5, 0.3)
    assert contact_pair(flipped) == (1, 0)


def test_the_schema_names_the_key_and_its_rule() -> None:
    schema = {
        "slop": make_param(0.1, number(0.0), "m"),
        "mode": make_param("a", choice("a", "b")),
        "pair": make_param(None, numbers(2)),
        "n": make_param(3, number(1, integer=True)),
    }
    assert check_params("toy", schema, {}) == {"slop": 0.1, "mode": "a", "pair": None, "n": 3}
    assert check_params("toy", schema, {"pair": (1, 2)})["pair"] == (1, 2)
    for bad, match in (
        ({"slope": 1.0}, "unknown toy key.*'slope'.*accepted: slop, mode, pair, n"),
        ({"slop": -1.0}, r"params\.slop must be a finite number >= 0"),
        ({"slop": True}, r"params\.slop"),
        ({"slop": math.nan}, r"params\.slop"),
        ({"mode": "c"}, r"params\.mode must be one of 'a', 'b'"),
        ({"pair": (1.0,)}, r"params\.pair must be a sequence of 2"),
        ({"n": 2.5}, r"params\.n must be an integer >= 1"),
    ):
        with pytest.raises(ValueError, match=match):
            check_params("toy", schema, bad)


@pytest.mark.parametrize(
    ("body", "field"),
    [
        (SceneBody(Disk(1e-6), 1.0, (0.0, 1e-6), 0.0, (0.0, -1.0), 0.0), r"scene\.bodies\[0\]\.shape\.radius"),
        (SceneBody(Box(1.0, 2e3), 1.0, (0.0, 1e3), 0.0, (0.0, -1.0), 0.0), r"scene\.bodies\[0\]\.shape\.height"),
        (SceneBody(Disk(0.1), 1e-7, (0.0, 0.1), 0.0, (0.0, -1.0), 0.0), r"scene\.bodies\[0\]\.mass"),
        (SceneBody(Disk(0.1), 1.0, (0.0, 0.1), 0.0, (0.0, -2e3), 0.0), r"scene\.bodies\[0\]\.velocity"),
        (SceneBody(Disk(0.1), 1.0, (0.0, 0.1), 0.0, (0.0, -1.0), 2e4), r"scene\.bodies\[0\]\.omega"),
        (SceneBody(Disk(0.1), 1.0, (0.0, 0.1), 0.0, (0.0, -1.0), 0.0, k=1e-5), r"scene\.bodies\[0\]\.k"),
    ],
)
def test_limits_name_the_field(body: SceneBody, field: str) -> None:
    with pytest.raises(EngineError, match=field) as info:
        Limits().check(Scene("x", (body, SceneBody(Ground())), 0.5, 0.3))
    assert info.value.category == "unsupported"


def test_a_sweep_rung_covers_the_simulated_time() -> None:
    rung = sweep_rung(Settings(dt=1e-3, max_steps=10, params={"a": 1}), dt=1e-5, b=2)
    assert (rung.dt, rung.max_steps, dict(rung.params), rung.preset) == (1e-5, 20000, {"a": 1, "b": 2}, "sweep")


@given(st.lists(st.floats(-2.0, 2.0) | st.sampled_from([0.0, 1e-7, -1e-7]), min_size=1, max_size=12))
def test_the_regime_rule(slip: list[float]) -> None:
    """Reversal iff clear slips of both signs; else sticking iff the last slip is within tolerance."""
    tol = 1e-6
    clear = [s for s in slip if abs(s) > tol]
    both = any(s > 0 for s in clear) and any(s < 0 for s in clear)
    expected = "reversal" if both else ("sticking" if not clear or abs(slip[-1]) <= tol else "sliding")
    assert regime_from_slip(np.array(slip), tolerance=tol) == expected


def test_settings_and_replays_cross_process_boundaries() -> None:
    """Pickled (as process pools and Dask send them), a Replay comes back equal."""
    import pickle

    from impactbench.engines import get_engine

    settings = Settings(dt=1e-3, params={"collision_slop": 0.0})
    again = pickle.loads(pickle.dumps(settings))
    assert again == settings and dict(again.params) == {"collision_slop": 0.0}
    replay = get_engine("pymunk").replay(SPHERE, get_engine("pymunk").presets()["accurate"])
    back = pickle.loads(pickle.dumps(replay))
    assert (back.bodies, back.settings, back.notes) == (replay.bodies, replay.settings, replay.notes)
    np.testing.assert_array_equal(back.impulse_path, replay.impulse_path)
