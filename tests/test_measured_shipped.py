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
