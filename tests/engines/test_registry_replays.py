"""Every registered scenario replayed in every engine under both presets.

One table holds the bound on the velocity error (largest error in u, v or
k*omega of a free body, over the approach speed C0; :mod:`impactbench.metrics`)
per engine x preset x regime, against two references:

- ``model``: the one-step ``newton-lcp`` impulse with mu for sticking, the
  model these engines solve: what is left is the engine's numerics;
- ``physics``: Routh-Poisson, the seed's rigid-body answer.

Scenarios tagged ``hard`` form their own row. The bounds are the largest
errors measured on the registry (pymunk 7.4, PyBullet 3.2.7, MuJoCo 4.0),
rounded up to the next 1, 2 or 5; README.md carries the same table. Where
sliding stops or reverses during the impact the single-step model differs
from Routh-Poisson by up to ~0.11 C0 whatever the settings: that is the
``physics`` column of ``accurate``.
"""

from __future__ import annotations

import pytest

from impactbench.compare import compare
from impactbench.registry import scenarios

# (engine, preset, regime): (bound vs newton-lcp, bound vs Routh-Poisson); measured maxima in comments.
TOLERANCES: dict[tuple[str, str, str], tuple[float, float]] = {
    ("pymunk", "accurate", "sliding"): (1e-11, 1e-11),  # 4.6e-12, 4.6e-12
    ("pymunk", "accurate", "sticking"): (1e-11, 0.02),  # 3.4e-12, 1.8e-2
    ("pymunk", "accurate", "reversal"): (1e-12, 0.2),  # 4.2e-13, 1.1e-1
    ("pymunk", "accurate", "hard"): (1e-11, 0.02),  # 3.2e-12, 1.8e-2
    ("pymunk", "default", "sliding"): (0.5, 0.5),  # 0.39, 0.39
    ("pymunk", "default", "sticking"): (0.5, 0.5),  # 0.30, 0.30
    ("pymunk", "default", "reversal"): (1.0, 1.0),  # 0.59, 0.67
    ("pymunk", "default", "hard"): (0.2, 0.2),  # 0.15, 0.15
    ("pybullet", "accurate", "sliding"): (1e-15, 1e-15),  # 4.4e-16, 5.6e-16
    ("pybullet", "accurate", "sticking"): (1e-15, 0.02),  # 6.7e-16, 1.8e-2
    ("pybullet", "accurate", "reversal"): (2e-15, 0.2),  # 1.9e-15, 1.1e-1
    ("pybullet", "accurate", "hard"): (1e-15, 0.02),  # 4.4e-16, 1.8e-2
    ("pybullet", "default", "sliding"): (0.2, 0.2),  # 0.10, 0.10
    ("pybullet", "default", "sticking"): (0.2, 0.2),  # 0.13, 0.13
    ("pybullet", "default", "reversal"): (1.0, 1.0),  # 0.61, 0.68
    ("pybullet", "default", "hard"): (0.01, 0.02),  # 4.2e-3, 1.7e-2
    ("mujoco", "accurate", "sliding"): (0.2, 0.2),  # 0.10, 0.10: floating while sliding
    ("mujoco", "accurate", "sticking"): (5e-7, 0.02),  # 2.9e-7, 1.8e-2
    ("mujoco", "accurate", "reversal"): (0.1, 0.2),  # 5.8e-2, 1.4e-1: floating while sliding
    ("mujoco", "accurate", "hard"): (1e-6, 0.02),  # 5.5e-7, 1.8e-2
    ("mujoco", "default", "sliding"): (0.5, 0.5),  # 0.46, 0.46
    ("mujoco", "default", "sticking"): (0.5, 0.5),  # 0.43, 0.43
    ("mujoco", "default", "reversal"): (1.0, 1.0),  # 0.57, 0.60
    ("mujoco", "default", "hard"): (0.5, 0.5),  # 0.39, 0.39
}

ARTEFACTS: dict[tuple[str, str, str], str] = {
    ("pybullet", "default", "hard-grazing-disk"): (
        "C0 = 1e-6 |S0| is below restitutionVelocityThreshold: e is forced to 0 and the disk"
        " keeps sliding on the ground for ~1700 steps"
    ),
    ("mujoco", "default", "hard-grazing-disk"): "floating while sliding lifts the disk off at ~5e4 C0",
    ("mujoco", "accurate", "hard-grazing-disk"): "floating while sliding lifts the disk off at ~2e5 C0",
}
"""Scenes where an engine's known distortion dwarfs C0: asserted to show, not bounded."""

ENGINES = ("pymunk", "pybullet", "mujoco")
SCENES = scenarios()


@pytest.fixture(scope="module")
def results() -> dict[str, dict[str, dict]]:
    """preset -> scenario name -> the ``compare`` object, computed once."""
    return {
        preset: {scene.name: compare(scene, engines=ENGINES, preset=preset).to_dict() for scene in SCENES}
        for preset in ("default", "accurate")
    }


def _row(scene_name: str, result: dict) -> str:
    scene = next(s for s in SCENES if s.name == scene_name)
    return "hard" if "hard" in scene.tags else str(result["truth"]["regime"])


@pytest.mark.parametrize("preset", ("default", "accurate"))
@pytest.mark.parametrize("engine", ENGINES)
def test_every_scenario_within_the_table(results: dict[str, dict[str, dict]], engine: str, preset: str) -> None:
    failures = []
    for name, result in results[preset].items():
        entry = result["engines"][engine]
        assert entry["settings"]["preset"] == preset
        assert "error" not in entry, f"{engine} failed on {name}: {entry.get('error')}"
        errors = entry["errors"]
        artefact = ARTEFACTS.get((engine, preset, name))
        if artefact is not None:
            assert errors["model"]["velocity"] > 1e3, f"{name}: expected the artefact: {artefact}"
            continue
        model_bound, physics_bound = TOLERANCES[(engine, preset, _row(name, result))]
        if errors["model"]["velocity"] > model_bound:
            failures.append(f"{name}: vs newton-lcp {errors['model']['velocity']:.3g} > {model_bound:g}")
        if errors["physics"]["velocity"] > physics_bound:
            failures.append(f"{name}: vs Routh-Poisson {errors['physics']['velocity']:.3g} > {physics_bound:g}")
    assert not failures, "\n".join(failures)


@pytest.mark.parametrize("engine", ("pymunk", "pybullet"))
def test_accurate_engines_report_the_model_regime(results: dict[str, dict[str, dict]], engine: str) -> None:
    """With the accurate preset the engine's slip history shows newton-lcp's regime."""
    for name, result in results["accurate"].items():
        assert result["engines"][engine]["regime"] == result["model"]["regime"], name
