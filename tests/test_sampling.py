"""Sampled families: reproducible designs, declared ranges, Routh classification, coverage."""

from __future__ import annotations

import math

import pytest

from impactbench.bench import FULL_MIN_N, coverage
from impactbench.registry import default_registry
from impactbench.routh import impact_constants
from impactbench.sampling import Parameter, family_from_dict, sample_family
from impactbench.scene import analytic, contact

EVERY = default_registry().families()
FAMILIES = {name: f for name, f in EVERY.items() if f.dimension == 2}
"""The planar families (the 3-D ones: tests/test_sampling3d.py)."""


def test_the_five_families_are_declared_as_data() -> None:
    assert set(FAMILIES) == {"rod-ground", "disk-ground", "box-ground", "disk-disk", "hard"}
    assert set(EVERY) - set(FAMILIES) == {"sphere-3d", "capsule-3d", "box-3d"}
    for family in FAMILIES.values():
        assert family.regimes and family.regions
        assert default_registry().fixtures(family.name), f"{family.name} lost its named scenes"


@pytest.mark.parametrize("name", sorted(EVERY))
def test_samples_are_a_function_of_family_seed_and_n(name: str) -> None:
    family = EVERY[name]
    first = sample_family(family, seed=7, n=12)
    again = sample_family(family, seed=7, n=12)
    other = sample_family(family, seed=8, n=12)
    assert [s.scene for s in first] == [s.scene for s in again]
    assert [s.params for s in first] != [s.params for s in other]
    assert len(first) == 12 and [s.index for s in first] == list(range(12))


def test_a_region_keeps_its_first_points_when_n_grows() -> None:
    """Halton is a sequence: a region's first k points do not depend on how many are drawn."""
    family = FAMILIES["disk-ground"]
    small = [s.params for s in sample_family(family, seed=3, n=10) if s.region == "disk"]
    large = [s.params for s in sample_family(family, seed=3, n=40) if s.region == "disk"]
    assert large[: len(small)] == small


@pytest.mark.parametrize("name", sorted(EVERY))
def test_parameters_stay_in_their_declared_ranges(name: str) -> None:
    family = EVERY[name]
    regions = {r.name: r for r in family.regions}
    for sample in sample_family(family, seed=1, n=40):
        for parameter in regions[sample.region].parameters:
            value = sample.params[parameter.name]
            assert parameter.low <= value <= parameter.high, (sample.scene.name, parameter.name, value)
            assert not parameter.values or value in parameter.values


def test_every_sample_is_classified_by_routh() -> None:
    for family in FAMILIES.values():
        for sample in sample_family(family, seed=2, n=10):
            truth = analytic(sample.scene).outcome
            assert (sample.regime, sample.diagram) == (truth.regime, truth.diagram)
            assert truth.C0 > 0, "every sample approaches"


def test_mu_ratio_puts_mu_at_the_stick_value_multiple() -> None:
    """mu_ratio x |c|/a (eq. 13): at ratio 1 +- 1e-2 the rod sits on each side of the stick value."""
    hard = FAMILIES["hard"]
    for sample in sample_family(hard, seed=0, n=100):
        if sample.region.startswith("stick-edge"):
            where = contact(sample.scene)
            a, _, c, _ = impact_constants(where.body1, where.body2)
            assert math.isclose(sample.scene.mu, sample.params["mu_ratio"] * abs(c) / a, rel_tol=1e-12)
            expected = "reversal" if sample.region == "stick-edge-below" else "sticking"
            assert sample.regime == expected, sample.scene.name


def test_region_shares_split_n() -> None:
    family = FAMILIES["rod-ground"]  # shares 0.4, 0.4, 0.2
    regions = [s.region for s in sample_family(family, seed=0, n=10)]
    assert (regions.count("broad"), regions.count("reversal-band"), regions.count("jam")) == (4, 4, 2)


def test_coverage_counts_per_family_regime_and_diagram() -> None:
    samples = [s for f in ("rod-ground", "disk-ground") for s in sample_family(FAMILIES[f], seed=0, n=30)]
    table = coverage(samples)
    for family in ("rod-ground", "disk-ground"):
        mine = [s for s in samples if s.family == family]
        assert table[family]["samples"] == len(mine) == 30
        for regime in ("sliding", "sticking", "reversal"):
            assert table[family].get(regime, 0) == sum(s.regime == regime for s in mine)
        assert sum(table[family].get(f"4{d}", 0) for d in "abcd") == 30
    assert table["all"]["samples"] == 60
    assert table["disk-ground"].get("reversal", 0) == 0  # c = 0 for a disk: it cannot reverse


def test_the_full_suite_holds_100_of_each_regime_and_diagram_type() -> None:
    """At the full suite's smallest n per family, every regime and Fig. 4 type has >= 100 samples."""
    samples = [s for f in FAMILIES.values() for s in sample_family(f, seed=0, n=FULL_MIN_N)]
    table = coverage(samples)["all"]
    for column in ("sliding", "sticking", "reversal", "4a", "4b", "4c", "4d"):
        assert table[column] >= 100, (column, table)


def test_bad_family_tables_are_refused_by_name() -> None:
    with pytest.raises(ValueError, match=r"builder must be one of"):
        family_from_dict("x", {"builder": "cannon", "region": [{"parameters": {"e": 0.5}}]})
    with pytest.raises(ValueError, match="unknown key 'colour'"):
        family_from_dict("x", {"builder": "ground", "region": [{"colour": "red"}]})
    with pytest.raises(ValueError, match=r"parameters.mu"):
        family_from_dict("x", {"builder": "ground", "region": [{"parameters": {"mu": "lots"}}]})
    with pytest.raises(ValueError, match="log range needs low > 0"):
        Parameter("mu", 0.0, 1.0, "log")
    with pytest.raises(ValueError, match="at least one"):
        family_from_dict("x", {"builder": "ground"})
