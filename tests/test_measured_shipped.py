"""The pipeline on all 250 shipped drops against an earlier measurement of the same experiment.

Reference: an earlier extraction of this experiment's drops (170 clean first impacts of
500 drops) gave Routh-Poisson e = 0.466, mu = 0.079 and a test error of 0.075 with a
bootstrap 95 % interval of 0.067-0.085; newton-lcp 0.102; a mirror baseline (vy flipped
by e) 0.42, angular velocity the largest part of the error; about a third of the drops
accepted, about 60 % of them with a frame missing at the impact.
"""

from __future__ import annotations

import numpy as np
import pytest

from impactbench.measured.drops import Extraction, extract
from impactbench.measured.fitting import cross_validate
from impactbench.measured.model import Params, arrays


@pytest.fixture(scope="module")
def shipped() -> Extraction:
    return extract()


def test_about_a_third_of_the_drops_are_accepted(shipped: Extraction) -> None:
    accepted = len(shipped.impacts)
    assert accepted + len(shipped.rejected) == 250
    assert 0.28 <= accepted / 250 <= 0.40
    shifted = np.mean([i.shift for i in shipped.impacts])
    assert 0.5 <= shifted <= 0.7
    assert all(r.reason.split(":")[0] for r in shipped.rejected)


def test_cross_validated_figures_reproduce_the_earlier_measurement(shipped: Extraction) -> None:
    data = arrays(shipped.impacts)
    poisson = cross_validate(data, Params("poisson", 0.5, 0.3))
    assert poisson.whole.e == pytest.approx(0.466, abs=0.01)
    assert poisson.whole.mu == pytest.approx(0.079, abs=0.005)
    assert 0.067 <= np.mean(poisson.errors.total) <= 0.085
    assert poisson.errors.dominant() == "omega"
    lcp = cross_validate(data, Params("newton-lcp", 0.5, 0.3))
    assert np.mean(lcp.errors.total) == pytest.approx(0.102, abs=0.01)
    low, high = cross_validate(data, Params("mirror", 0.5), ("e",)).interval()
    assert low <= 0.42 <= high


def test_the_best_model_meets_the_goal_on_impacts_it_never_saw(shipped: Extraction) -> None:
    """The goal: a mean test error <= 0.06 on unseen impacts. Routh-Poisson with the corner
    rounding measured from the rest heights, a fitted k and tangential restitution reaches 0.059
    (``impactbench measured study``, docs/measured.md); the tangential term is what takes it below
    0.06 (0.065 without it), and it beats plain Routh-Poisson by more than its interval's half-width."""
    data = arrays(shipped.impacts)
    start = Params("poisson", 0.5, 0.3, rounding=shipped.corner_rounding)
    best = cross_validate(data, start, ("e", "mu", "k", "tangential"))
    without = cross_validate(data, start, ("e", "mu", "k"))
    assert np.mean(best.errors.total) <= 0.06 < np.mean(without.errors.total)
    assert 0.1 < best.whole.tangential < 0.5
    low, high = best.interval()
    plain = np.mean(cross_validate(data, Params("poisson", 0.5, 0.3)).errors.total)
    assert plain - np.mean(best.errors.total) > (high - low) / 2


def test_flat_landings_need_two_corners(shipped: Extraction) -> None:
    """On the drops rejected as flat, one corner with the corner impacts' parameters is far off
    (0.98), and two corners in sequence fitted out of fold beat the mirror baseline (0.16 against 0.24)."""
    from impactbench.measured.flat import extract_flat, predict_sequence
    from impactbench.measured.model import errors, predict

    flat = extract_flat(shipped)
    assert len(flat.impacts) + len(flat.rejected) == shipped.counts()["flat"]
    data = arrays(flat.impacts)
    corner_fit = cross_validate(arrays(shipped.impacts), Params("poisson", 0.5, 0.3)).whole
    assert np.mean(errors(data, predict(data, corner_fit).post).total) > 0.5
    two = cross_validate(data, Params("poisson", 0.5, 0.3), predictor=predict_sequence)
    mirror = cross_validate(data, Params("mirror", 0.5), ("e",))
    assert np.mean(two.errors.total) < np.mean(mirror.errors.total)
