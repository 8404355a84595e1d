"""The 3-D families: builders, classification by the spatial solver, coverage, probe scenes."""

from __future__ import annotations

import math

import numpy as np
import pytest

from impactbench import scene3d as s3
from impactbench.bench import FULL_MIN_N
from impactbench.bench3d import coverage3d
from impactbench.registry import default_registry
from impactbench.sampling import family_from_dict, probe_samples, sample_family
from impactbench.sampling3d import BUILDERS3D, UNSOLVED, build_sphere, classify3d, stick_value
from impactbench.spatial import solve_scene

FAMILIES = {name: f for name, f in default_registry().families().items() if f.dimension == 3}


def _slip_and_normal(scene: s3.Scene3D) -> tuple[np.ndarray, float]:
    where = s3.contact(scene)
    v = s3.contact_velocity(scene, where)
    return v[:2], float(v[2])


def test_the_three_families_are_3d_and_have_probe_scenes() -> None:
    assert set(FAMILIES) == {"sphere-3d", "capsule-3d", "box-3d"}
    for family in FAMILIES.values():
        probes = probe_samples(family)
        assert probes and all(p.index == -1 and p.scene.name.startswith(family.name) for p in probes)
        assert default_registry().fixtures(family.name) == ()


def test_the_sphere_builder_sets_the_contact_velocity_and_spin_axis() -> None:
    """slip 1.2 m/s at heading 30 deg, normal speed 2 m/s; spin 10 rad/s tilted 90 deg from +z at
    spin_heading 90 deg from the slip: the axis is (cos 120, sin 120, 0) deg."""
    p = {
        "slip": 1.2,
        "heading": math.radians(30),
        "normal_speed": 2.0,
        "spin": 10.0,
        "spin_tilt": math.pi / 2,
        "spin_heading": math.pi / 2,
        "mu": 0.3,
        "e": 0.5,
    }
    scene = build_sphere("s", (), p, {})
    slip, vn = _slip_and_normal(scene)
    np.testing.assert_allclose(slip, [1.2 * math.cos(math.radians(30)), 1.2 * math.sin(math.radians(30))], atol=1e-15)
    assert vn == pytest.approx(-2.0, abs=1e-15)
    axis = np.array([math.cos(math.radians(120)), math.sin(math.radians(120)), 0.0])
    np.testing.assert_allclose(scene.bodies[0].omega, 10.0 * axis, atol=1e-14)


def test_sphere_samples_stick_exactly_when_routh_says() -> None:
    """A solid sphere (m, r): W_tt = (1 + m r^2 / I)/m = 7/(2m), W_nn = 1/m, W_tn = 0. Slip stops at
    p = slip m / (7/2 mu) before the end of the impact p = (1 + e) m v_n: sticking iff
    slip < 7/2 mu (1 + e) v_n (tier 1)."""
    for sample in sample_family(FAMILIES["sphere-3d"], seed=4, n=40):
        p = sample.params
        assert sample.tier == 1
        sticks = p["slip"] < 3.5 * p["mu"] * (1 + p["e"]) * p["normal_speed"]
        assert sample.regime == ("sticking" if sticks else "sliding"), sample.scene.name


def test_every_3d_sample_is_classified_by_the_spatial_solver() -> None:
    for family in FAMILIES.values():
        for sample in sample_family(family, seed=2, n=8):
            solution = solve_scene(sample.scene).solution
            assert (sample.regime, sample.tier) == (solution.regime, solution.tier)
            assert sample.diagram == (solution.planar.diagram if solution.planar is not None else "")
            assert _slip_and_normal(sample.scene)[1] < 0, "every sample approaches"


def test_capsule_slip_in_its_plane_is_the_planar_reduction_and_across_it_is_integrated() -> None:
    tiers = {}
    for sample in sample_family(FAMILIES["capsule-3d"], seed=0, n=20):
        tiers.setdefault(sample.region, set()).add(sample.tier)
    assert tiers["in-plane"] == {2} and tiers["reversal-band-in-plane"] == {2}
    assert tiers["out-of-plane"] == {3}


def test_mu_ratio_and_the_3d_routh_condition() -> None:
    """mu = mu_ratio x |W_tt^-1 W_tn|; a stopped slip sticks only when mu >= that value and
    resumes (reversal) only when mu < it (the 3-D form of Routh's condition)."""
    seen = set()
    for name in ("capsule-3d", "box-3d"):
        for sample in sample_family(FAMILIES[name], seed=0, n=40):
            if sample.regime == UNSOLVED or "mu_ratio" not in sample.params:
                continue
            value = stick_value(sample.scene)
            assert sample.scene.mu == pytest.approx(sample.params["mu_ratio"] * value, rel=1e-12)
            stopped = solve_scene(sample.scene).solution.p_stick is not None
            if sample.regime == "reversal":
                assert sample.scene.mu < value
            if sample.regime == "sticking" and stopped:
                assert sample.scene.mu >= value * (1 - 1e-12)
            seen.add(sample.regime)
    assert {"sliding", "sticking", "reversal"} <= seen


def test_yaw_only_turns_the_impact() -> None:
    """The same parameters with and without yaw: the same regime, tier and normal impulse."""
    family = FAMILIES["box-3d"]
    region = family.regions[0]
    for sample in sample_family(family, seed=5, n=6):
        if sample.region != region.name:
            continue
        unturned = {**sample.params, "yaw": 0.0}
        scene = BUILDERS3D[region.builder]("x", (), unturned, region.options)
        a, b = solve_scene(sample.scene), solve_scene(scene)
        assert (a.regime, a.solution.tier) == (b.regime, b.solution.tier)
        assert a.solution.impulse[2] == pytest.approx(b.solution.impulse[2], rel=1e-9)


def test_an_unsolvable_sample_is_kept_as_unsolved(monkeypatch: pytest.MonkeyPatch) -> None:
    import impactbench.spatial

    def gives_up(scene: s3.Scene3D) -> None:
        raise RuntimeError("slip switched between p and ln|v_t| more than 200 times")

    monkeypatch.setattr(impactbench.spatial, "solve_scene", gives_up)
    scene = probe_samples(FAMILIES["box-3d"])[0].scene
    sample = classify3d("box-3d", 0, "corner", {}, scene)
    assert (sample.regime, sample.tier) == (UNSOLVED, 3) and "200 times" in sample.unsolved
    assert coverage3d([sample])["box-3d"] == {"unsolved": 1, "tier 3": 1, "samples": 1}


def test_the_full_suite_covers_the_3d_regimes() -> None:
    """At the full suite's smallest n per family, >= 100 sliding and sticking 3-D samples; reversal
    (only where slip can stop and resume: the capsule) >= 25 (measured: 34 for seed 0)."""
    samples = [s for f in FAMILIES.values() for s in sample_family(f, seed=0, n=FULL_MIN_N)]
    table = coverage3d(samples)
    assert table["all"]["samples"] == 3 * FULL_MIN_N
    assert table["all"]["sliding"] >= 100 and table["all"]["sticking"] >= 100
    assert table["all"]["reversal"] >= 25
    assert table["sphere-3d"].get("reversal", 0) == 0  # W_tn = 0: a sphere cannot reverse
    assert table["all"].get("unsolved", 0) <= 2


def test_bad_3d_family_tables_are_refused_by_name() -> None:
    region = [{"parameters": {"tilt": 0.5, "slip": 1.0, "normal_speed": 1.0, "e": 0.5}}]
    with pytest.raises(ValueError, match="dimension must be 2 or 3"):
        family_from_dict("x", {"dimension": 4, "builder": "capsule3d", "region": region})
    with pytest.raises(ValueError, match="builder must be one of sphere3d"):
        family_from_dict("x", {"dimension": 3, "builder": "ground", "region": region})
    with pytest.raises(ValueError, match="probe scenes belong to a family with dimension = 3"):
        family_from_dict("x", {"builder": "ground", "region": [{"parameters": {"e": 0.5}}], "probe": []})
    with pytest.raises(ValueError, match=r"probe\[0\]: needs a name and constant parameters"):
        family_from_dict(
            "x",
            {"dimension": 3, "builder": "capsule3d", "region": region, "probe": [{"parameters": {"tilt": [0.1, 0.2]}}]},
        )
