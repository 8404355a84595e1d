"""Fitting: e and mu recovered from synthetic drops made by the solver, with noise."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from impactbench.measured.drops import SIDE, extract
from impactbench.measured.fitting import bootstrap_mean, cross_validate, fit, fold_of, split
from impactbench.measured.model import ImpactArrays, Params, arrays, errors, predict

from .test_measured_extract import write_drop


def synthetic(params: Params, n: int = 60, noise: float = 0.02, seed: int = 1) -> ImpactArrays:
    """``n`` corner impacts at tilts 0.4-0.78 rad with random pre-impact states; the post-impact
    velocities are the solver's under ``params`` plus Gaussian noise of ``noise`` x the
    pre-impact speed (u, v) and x speed / 0.03 m (omega)."""
    rng = np.random.default_rng(seed)
    tilt = rng.uniform(0.4, 0.78, n) * rng.choice([-1.0, 1.0], n)
    corner = np.where(tilt[:, None] > 0, [-1.0, -1.0], [1.0, -1.0]) * SIDE / 2
    pre = np.column_stack([rng.uniform(-0.6, 0.6, n), rng.uniform(-2.6, -1.8, n), rng.uniform(-3.0, 3.0, n)])
    data = ImpactArrays(np.arange(n), tilt, corner, pre, np.zeros((n, 3)))
    post = predict(data, params).post
    speed = np.abs(pre[:, 1:2])
    post = post + rng.normal(0.0, noise, (n, 3)) * speed * np.array([1.0, 1.0, 1.0 / 0.03])
    return ImpactArrays(data.drops, tilt, corner, pre, post)


@pytest.mark.parametrize("law", ["poisson", "newton", "stronge", "newton-lcp"])
def test_fit_recovers_e_and_mu_from_noisy_synthetic_drops(law: str) -> None:
    truth = Params(law, e=0.45, mu=0.12)
    data = synthetic(truth)
    assert np.all(np.abs(data.corner) == SIDE / 2)
    got = fit(data, Params(law, 0.5, 0.3))
    assert got.e == pytest.approx(truth.e, abs=0.03)
    assert got.mu == pytest.approx(truth.mu, abs=0.03)
    # The fitted model does at least as well as the truth on its own training data.
    fitted = np.mean(errors(data, predict(data, got).post).total)
    assert fitted <= np.mean(errors(data, predict(data, truth).post).total) + 1e-9


def test_fit_recovers_k_and_keeps_the_others() -> None:
    truth = Params("poisson", e=0.45, mu=0.12, k=0.02)
    got = fit(synthetic(truth, noise=0.005), Params("poisson", 0.5, 0.3), ("e", "mu", "k"))
    assert got.k == pytest.approx(0.02, abs=1e-3)
    assert got.rounding == 0.0 and got.mu_static is None


def test_cross_validation_never_scores_the_training_set() -> None:
    """Out-of-fold errors exceed (or equal) the errors of a fit that saw every impact."""
    data = synthetic(Params("poisson", 0.45, 0.12))
    cv = cross_validate(data, Params("poisson", 0.5, 0.3), folds=4)
    assert len(cv.folds) == 4
    whole = np.mean(errors(data, predict(data, cv.whole).post).total)
    assert np.mean(cv.errors.total) >= whole
    which = fold_of(len(data), 4)
    assert sorted(np.bincount(which)) == [15, 15, 15, 15]


def test_split_and_bootstrap() -> None:
    mask = split(np.arange(91), train_fraction=0.5, seed=0)
    assert mask.sum() == 46 and np.array_equal(mask, split(np.arange(91), train_fraction=0.5, seed=0))
    low, high = bootstrap_mean(np.r_[np.zeros(50), np.ones(50)])
    assert low < 0.5 < high and high - low < 0.25


def test_extract_then_fit_recovers_e_and_mu_from_solver_made_drop_files(tmp_path: Path) -> None:
    """End to end: 24 drop files whose post-impact arcs are the solver's answer (Poisson,
    e 0.5, mu 0.15) to random corner impacts, with the tracking noise of the data (5e-5 m,
    1e-3 rad) and a frame missing in every other file; extraction then the fit give e and mu back."""
    truth = Params("poisson", e=0.5, mu=0.15)
    rng = np.random.default_rng(7)
    for made in range(1, 25):
        tilt = float(rng.uniform(0.45, 0.75) * rng.choice([-1.0, 1.0]))
        pre = (float(rng.uniform(-0.5, 0.5)), float(rng.uniform(-2.6, -2.0)), float(rng.uniform(-4.0, 4.0)))
        y = 0.03 * (np.cos(tilt) + np.sin(abs(tilt)))  # the lowest corner on y = 0
        corner = np.array([[-1.0, -1.0]]) * SIDE / 2 if tilt > 0 else np.array([[1.0, -1.0]]) * SIDE / 2
        one = ImpactArrays(np.zeros(1, dtype=np.int64), np.array([tilt]), corner, np.array([pre]), np.zeros((1, 3)))
        post = tuple(float(v) for v in predict(one, truth).post[0])
        write_drop(
            tmp_path / f"traj_{made}.csv", config=(0.0, y, tilt), pre=pre, post=post,
            shift=made % 2, noise=(5e-5, 1e-3), seed=made,
        )  # fmt: skip
    extraction = extract(tmp_path)
    assert len(extraction.impacts) == 24, extraction.rejected
    assert [i.shift for i in extraction.impacts] == [n % 2 for n in range(1, 25)]
    got = fit(arrays(extraction.impacts), Params("poisson", 0.3, 0.5))
    assert got.e == pytest.approx(truth.e, abs=0.01)
    assert got.mu == pytest.approx(truth.mu, abs=0.01)


def test_fit_recovers_the_tangential_restitution() -> None:
    """Synthetic impacts with tangential restitution 0.3; enough of them stop slipping (sticking
    or reversal, where the term acts) for the fit to find it back with e and mu."""
    truth = Params("poisson", e=0.45, mu=0.12, tangential=0.3)
    data = synthetic(truth, n=80, noise=0.005)
    stopped = np.isin(predict(data, truth).regime, [1, 2])
    assert stopped.sum() >= 20
    got = fit(data, Params("poisson", 0.5, 0.3), ("e", "mu", "tangential"))
    assert got.tangential == pytest.approx(0.3, abs=0.03)
    assert got.e == pytest.approx(0.45, abs=0.02) and got.mu == pytest.approx(0.12, abs=0.02)
