"""The scrambled Halton design equals SciPy's, bit for bit, without importing scipy.stats."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
from scipy.stats import qmc

from impactbench.halton import scrambled_halton


@pytest.mark.parametrize("d", [1, 2, 3, 5, 8, 13])
def test_the_points_are_scipys_bit_for_bit(d: int) -> None:
    """Reference: ``scipy.stats.qmc.Halton(d, scramble=True, rng=...)``, the design the samples
    were drawn from before; over seeds and sizes, including bases past the first few primes."""
    for seed in range(40):
        n = [0, 1, 2, 7, 64, 129][seed % 6]
        ours = scrambled_halton(d, n, np.random.default_rng([seed, d]))
        theirs = qmc.Halton(d=d, scramble=True, rng=np.random.default_rng([seed, d])).random(n)
        assert ours.shape == (n, d)
        assert np.array_equal(ours, theirs), (d, seed, n)


def test_the_generator_given_is_not_advanced() -> None:
    rng = np.random.default_rng(3)
    scrambled_halton(4, 10, rng)
    assert rng.random() == np.random.default_rng(3).random()


def test_a_design_is_low_discrepancy_and_inside_the_unit_cube() -> None:
    """Each coordinate of 2**k points in base 2 fills the 2**k equal cells once (a (0,1)-sequence)."""
    points = scrambled_halton(3, 256, np.random.default_rng(0))
    assert points.min() >= 0.0 and points.max() < 1.0
    assert sorted(np.floor(points[:, 0] * 256).astype(int)) == list(range(256))


def test_bad_sizes_are_refused() -> None:
    with pytest.raises(ValueError, match="d >= 1"):
        scrambled_halton(0, 3, np.random.default_rng(0))
    with pytest.raises(ValueError, match="n >= 0"):
        scrambled_halton(2, -1, np.random.default_rng(0))


def test_planning_a_run_does_not_import_scipy_stats() -> None:
    """What the module is for: the samples without the half-second import."""
    code = (
        "import sys; from impactbench.bench import Selection, plan; "
        "plan(Selection(n=4, mode='quick', families=('disk-ground', 'rod-ground'), engines=('pymunk',))); "
        "print('scipy.stats' in sys.modules)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"
