"""Drake facts the adapter relies on or reports: combination rules, the
calibration of restitution (Drake has none: Hunt-Crossley dissipation or SAP's
relaxation time), and SAP's normal velocity while sliding.

Plants are cached by the one adapter of this module, and the calibrations by
the process, so each is built once.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import replace
from typing import Any

import pytest

pytest.importorskip("pydrake")

from impactbench.engines import Replay, Settings
from impactbench.engines.drake_engine import DrakeEngine, _Plant, calibration
from impactbench.scene import Disk, Ground, Scene, SceneBody

ENGINE = DrakeEngine()
DEFAULT = ENGINE.presets()["default"]


def drop(c0: float, *, mass: float = 0.2, e: float = 0.5, mu: float = 0.0, u: float = 0.0) -> Scene:
    """A sphere (r = 0.05 m) touching the ground, approaching at ``c0`` m/s."""
    ball = SceneBody(Disk(0.05, "sphere"), mass, (0.0, 0.05), 0.0, (u, -c0), 0.0)
    return Scene("drop", (ball, SceneBody(Ground())), e=e, mu=mu)


def calibrated(approximation: str, dt: float = 1e-4, steps: int = 20) -> Settings:
    params = {"approximation": approximation, "restitution": "calibrated", "contact_steps": steps, "lead_in": "exact"}
    return Settings(dt=dt, iterations=1, max_steps=20000, params=params)


def test_friction_combines_harmonically() -> None:
    """Geometries mu = 0.1 and 0.4, a sphere sliding at 3 m/s throughout:
    I_F / I_N = 2 (0.1)(0.4) / 0.5 = 0.16 (CoulombFriction's combination law),
    to the regularisation of TAMSI's friction (stiction tolerance 1e-4 m/s)."""
    scene = drop(1.0, u=3.0)

    class Chosen(DrakeEngine):
        def build(self, scene: Scene, settings: Settings, params: Mapping[str, Any]) -> _Plant:
            return _Plant(scene, settings.dt, params, (1e6, 0.0, 0.0), friction=(0.1, 0.4))

    replay: Replay = Chosen().replay(scene, calibrated("tamsi"))
    assert replay.regime == "sliding"
    assert replay.impulse_tangent / replay.impulse_normal == pytest.approx(0.16, rel=1e-6)


def test_the_pair_gets_the_stiffness_the_adapter_sets() -> None:
    """Each geometry gets 2k so that the pair's k1 k2 / (k1 + k2) is k: an
    undamped contact (d = 0) of a 0.2 kg sphere with k = 1e6 N/m lasts half a
    period, pi sqrt(m / k) = 1.405 ms = 140.5 steps of 1e-5 s."""
    settings = Settings(
        dt=1e-5,
        iterations=1,
        max_steps=20000,
        params={"approximation": "tamsi", "point_stiffness": 1e6, "hunt_crossley_dissipation": 0.0, "lead_in": "exact"},
    )
    replay = ENGINE.replay(drop(1.0), settings)
    half_period = math.pi * math.sqrt(0.2 / 1e6) / 1e-5
    assert abs(len(replay.impulse_path) - half_period) <= 2


@pytest.mark.parametrize("approximation", ["tamsi", "sap", "lagged", "continuous"])
def test_the_calibration_gives_the_scene_e(approximation: str) -> None:
    """Frictionless central drops of two spheres of different mass and speed
    (0.2 kg at 2 m/s, 3 kg at 0.5 m/s), e = 0.7, 1e-4 s steps, 20 steps per
    contact: each bounces at e C0 to 1e-3 (the calibration stops within 1e-6 of e
    on the unit plant; the rest is the lead-in's 1e-9 m)."""
    for mass, c0 in ((0.2, 2.0), (3.0, 0.5)):
        replay = ENGINE.replay(drop(c0, mass=mass, e=0.7), calibrated(approximation))
        assert replay.bodies[0].v / c0 == pytest.approx(0.7, abs=1e-3)


@pytest.mark.parametrize("approximation", ["tamsi", "sap"])
def test_the_calibration_reaches_e_within_its_tolerance(approximation: str) -> None:
    """On the unit plant the bounce found is within CALIBRATION_TOLERANCE of e, from e = 0.02
    (a bracket grown to 64) to near the solver's ceiling, and more dissipation gives less bounce."""
    from impactbench.engines.drake_engine import CALIBRATION_TOLERANCE

    ceiling = calibration(approximation, 20, 1.0)[1]
    targets = [0.02, 0.2, 0.45, 0.7 * ceiling, ceiling - 0.01]
    found = [calibration(approximation, 20, e) for e in targets]
    for e, (_, bounce) in zip(targets, found, strict=True):
        assert abs(bounce - e) < CALIBRATION_TOLERANCE, (e, bounce)
    dissipations = [d for d, _ in found]
    assert dissipations == sorted(dissipations, reverse=True)


@pytest.mark.parametrize("approximation", ["tamsi", "sap", "lagged", "continuous"])
def test_a_bounce_on_the_cached_unit_plant_is_that_of_a_plant_built_for_it(approximation: str) -> None:
    """The unit plant is built once per solver; each bounce replaces the pair's dissipation in a
    context of its own. Bit for bit, that gives what a plant built with that dissipation gives,
    whatever bounces the cached plant ran before."""
    from impactbench.engines.drake_engine import PARAMS, UNIT_RADIUS, _bounce, _ground, _unit_ball, _unit_bounce, _World

    near_rigid, accuracy = PARAMS["sap_near_rigid_threshold"], PARAMS["accuracy"]
    sap = approximation == "sap"
    ball = Scene("unit", (_unit_ball(UNIT_RADIUS), _ground()), e=0.0, mu=0.0)
    for dissipation in (2.0, 0.0, 0.3, 16.0):
        law = (1.0, 0.0 if sap else dissipation, dissipation if sap else 0.0)
        built = _Plant(ball, math.pi / 20, {**PARAMS, "approximation": approximation}, law)
        expected = _bounce(_World(built, math.pi / 20, 0), 20)
        assert _unit_bounce(approximation, 20, dissipation, near_rigid, accuracy) == expected, dissipation
        assert 0.0 < expected or dissipation == 16.0


def test_the_calibration_depends_on_solver_and_steps() -> None:
    """The dissipation that gives e = 0.5 differs between solvers and steps per
    contact (measured: d C0 = 0.98 for TAMSI at 20 steps, 1.35 at 100, 1.43 for
    the continuous plant)."""
    tamsi_20, _ = calibration("tamsi", 20, 0.5)
    tamsi_100, _ = calibration("tamsi", 100, 0.5)
    continuous, _ = calibration("continuous", 20, 0.5)
    assert continuous > 1.2 * tamsi_20
    assert tamsi_100 > 1.2 * tamsi_20


def test_a_discrete_solver_cannot_reach_every_e() -> None:
    """TAMSI's implicit step damps even an undamped contact: implicit Euler
    shrinks an oscillator's amplitude by 1/sqrt(1 + h**2) per step (h = omega dt
    = pi / N), so over the N = 20 steps of the half-period the bounce is at most
    (1 + (pi/20)**2)**-10 = 0.7837 (measured 0.7834), and e = 0.9 is out of
    reach; the replay says so."""
    dissipation, reached = calibration("tamsi", 20, 0.9)
    assert dissipation == 0.0
    assert reached == pytest.approx((1.0 + (math.pi / 20) ** 2) ** -10, abs=2e-3)
    replay = ENGINE.replay(drop(2.0, e=0.9), calibrated("tamsi"))
    assert any("not reached" in note for note in replay.notes)


def test_sap_adds_normal_velocity_while_sliding_and_tamsi_does_not() -> None:
    """Drake's defaults at 1 ms (stiffness 1e6 N/m; Hunt-Crossley 50 s/m,
    relaxation time 0.1 s): a sphere landing at 1 m/s while sliding at 3 m/s
    (mu = 0.3) leaves with more normal velocity than the same landing without
    friction, by 0.41 C0 with SAP (measured 0.4116; its convex model's floating)
    and by nothing with TAMSI or the lagged approximation. With restitution
    calibrated for 20 steps per contact SAP's excess is small (measured 0.0032 C0)."""
    excess = {}
    for approximation in ("sap", "tamsi", "lagged"):
        settings = replace(DEFAULT, params={**DEFAULT.params, "approximation": approximation})
        frictionless = ENGINE.replay(drop(1.0, u=3.0, mu=0.0), settings).bodies[0].v
        sliding = ENGINE.replay(drop(1.0, u=3.0, mu=0.3), settings)
        assert sliding.regime == "sliding"
        excess[approximation] = sliding.bodies[0].v - frictionless
    assert excess["sap"] > 0.3
    assert abs(excess["tamsi"]) < 1e-3
    assert abs(excess["lagged"]) < 1e-3
    calibrated_sap = calibrated("sap", dt=1e-3)
    small = ENGINE.replay(drop(1.0, u=3.0, mu=0.3), calibrated_sap).bodies[0].v
    assert 0.0 < small - ENGINE.replay(drop(1.0, u=3.0), calibrated_sap).bodies[0].v < 0.01


def test_the_default_preset_ignores_e() -> None:
    """Without calibration the bounce comes from Hunt-Crossley d = 50 s/m alone: e has no effect, and a note says so."""
    low = ENGINE.replay(drop(2.0, e=0.2), DEFAULT)
    high = ENGINE.replay(drop(2.0, e=0.8), DEFAULT)
    assert low.bodies == high.bodies
    assert any("no coefficient of restitution" in note for note in high.notes)


def test_unknown_params_are_rejected_by_name() -> None:
    with pytest.raises(ValueError, match="restitution_coefficient"):
        ENGINE.replay(drop(2.0), replace(DEFAULT, params={"restitution_coefficient": 0.5}))


def test_a_solver_that_gives_up_is_diverged_not_a_crash() -> None:
    """TAMSI at 1/60 s fails to converge on a sampled box corner of the quick suite (box-ground/0/5, found
    by replaying the suite): a row of status ``diverged`` naming Drake's words, not an exception."""
    from impactbench.bench import QUICK_N, Selection, plan
    from impactbench.runner import run_job

    chosen = plan(Selection(engines=("drake",), families=("box-ground",), n=QUICK_N, mode="quick", sweep="short"))
    jobs = [
        job
        for job in chosen.jobs(1)
        if job.scene["name"] == "box-ground/0/5"
        and job.settings["dt"] == 1 / 60
        and job.settings["params"]["approximation"] == "tamsi"
    ]
    assert jobs, "the quick suite still holds the scene and the rung"
    result = run_job(jobs[0])
    assert result.status == "diverged", result
    assert "failed to converge" in result.reason


def test_the_calibrations_of_a_family_stay_cached_across_its_time_steps() -> None:
    """The ladder runs the three approximations in turn at each time step, each over a family's
    scenes: the calibrations of 100 scenes (300, more than the first cache held, 256) are all
    still cached when the next time step asks for them again."""
    from impactbench.engines.drake_engine import _calibrate

    es = [0.05 + 0.009 * i for i in range(100)]
    _calibrate.cache_clear()
    for _ in range(2):
        for approximation in ("tamsi", "sap", "lagged"):
            for e in es:
                calibration(approximation, 20, e)
    info = _calibrate.cache_info()
    assert (info.misses, info.hits) == (300, 300), info
