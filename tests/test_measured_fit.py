"""Fitting: e and mu recovered from synthetic drops made by the solver, with noise."""

from __future__ import annotations

import numpy as np
import pytest

from impactbench.measured.drops import SIDE
from impactbench.measured.fitting import bootstrap_mean, cross_validate, fit, fold_of, split
from impactbench.measured.model import ImpactArrays, Params, errors, predict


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
