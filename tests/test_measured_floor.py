"""Floors of the measured error: tracking noise, the best single impulse, a model-free regression."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from impactbench.measured import drops as D
from impactbench.measured.floor import _features, impulse_floor, noise_floor, regression_floor
from impactbench.measured.model import ImpactArrays, Params, approach_speed, predict

from .test_measured_extract import write_drop
from .test_measured_fit import synthetic


@pytest.mark.parametrize("law", ["poisson", "stronge", "newton-lcp"])
def test_a_law_answer_is_one_impulse_at_the_contact(law: str) -> None:
    """Every law's answer is an impulse at the contact point, so the best impulse matches it
    exactly; spin it does not explain (0.5 rad/s more) leaves 0.5 * 0.03 m / C0 at most."""
    params = Params(law, e=0.45, mu=0.12, rounding=4e-3, k=0.021)
    data = synthetic(params, noise=0.0)
    assert np.max(impulse_floor(data, params)) < 1e-12
    spun = ImpactArrays(data.drops, data.angle, data.corner, data.pre, data.post + [0.0, 0.0, 0.5])
    floor = impulse_floor(spun, params)
    assert np.all(floor > 0.0) and np.all(floor <= 0.5 * 0.03 / approach_speed(data) + 1e-12)


def test_the_regression_recovers_a_cubic_exactly() -> None:
    """Velocity changes over C0 that are a cubic of the regression's own features come back to 1e-9."""
    data = synthetic(Params("poisson", 0.45, 0.12), noise=0.0)
    coef = np.random.default_rng(2).normal(0.0, 0.1, (20, 3))
    change = _features(data, 3) @ coef * approach_speed(data)[:, None]
    cubic = ImpactArrays(data.drops, data.angle, data.corner, data.pre, data.pre + change)
    assert np.max(regression_floor(cubic, degree=3, ridge=0.0)) < 1e-9
    assert np.mean(regression_floor(cubic, degree=1, ridge=0.0)) > 1e-3


def _solver_drops(folder: Path, truth: Params) -> None:
    """Six drop files whose post-impact arcs are ``truth``'s answer, with the data's tracking noise."""
    for made in range(1, 7):
        tilt = 0.5 + 0.04 * made
        pre = (0.2, -2.3, 1.0)
        one = ImpactArrays(
            np.zeros(1, dtype=np.int64), np.array([tilt]), np.array([[-0.03, -0.03]]), np.array([pre]), np.zeros((1, 3))
        )
        post = tuple(float(v) for v in predict(one, truth).post[0])
        write_drop(
            folder / f"traj_{made}.csv", config=(0.0, 0.03 * (np.cos(tilt) + np.sin(tilt)), tilt), pre=pre,
            post=post, noise=(5e-5, 1e-3), seed=made,
        )  # fmt: skip


def test_the_noise_floor_scales_with_the_fit_residuals(tmp_path: Path) -> None:
    """Six drop files made by the solver with the data's tracking noise (5e-5 m, 1e-3 rad): a
    perfect model's floor is small and positive; read as fits with a chi-square of 100 (residuals
    10x the assumed noise) the same drops, perturbed 10x as much, give about 10x the floor (the arcs
    are linear in the rows at a given t*; t* itself moves a little)."""
    truth = Params("poisson", e=0.5, mu=0.15)
    _solver_drops(tmp_path, truth)
    impacts = D.extract(tmp_path).impacts
    assert len(impacts) == 6 and all(i.chi2 < 4.0 for i in impacts)
    quiet = np.mean(noise_floor(impacts, truth, folder=tmp_path, samples=8))
    loud = np.mean(noise_floor([replace(i, chi2=100.0) for i in impacts], truth, folder=tmp_path, samples=8))
    assert 0.0 < quiet < 0.02
    assert 8.0 < loud / quiet < 12.0


def test_measured_floor_command(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """``measured floor IMPACTS.json --dir DIR --json``: every floor, the impulse floor nil for drops
    the solver made (up to their noise), the noise floor positive."""
    from impactbench.cli import main

    _solver_drops(tmp_path, Params("poisson", e=0.5, mu=0.15))
    impacts = tmp_path / "impacts.json"
    assert main(["measured", "extract", str(tmp_path), "--out", str(impacts)]) == 0
    capsys.readouterr()
    assert main(["measured", "floor", str(impacts), "--dir", str(tmp_path), "--samples", "2", "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    assert result["impacts"] == 6 and result["noise"]["mean"] > 0.0
    assert set(result["regression"]) == {"degree 1", "degree 2", "degree 3"}
    assert result["impulse"]["sharp, uniform k"] < 0.01
