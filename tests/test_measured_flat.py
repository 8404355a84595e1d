"""Flat landings: their extraction, and the single-corner and two-corner (sequence) models."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from impactbench.measured import drops as D
from impactbench.measured.fitting import fit
from impactbench.measured.flat import MAX_IMPACTS, _approaching, _second_corner, extract_flat, predict_sequence
from impactbench.measured.model import ImpactArrays, Params, arrays, predict

from .test_measured_extract import write_drop

FLAT_TILT = 0.05
"""Tilt of the synthetic flat landings, rad (the shipped flat drops: median 0.052)."""


def flat_landings(n: int = 16, seed: int = 3) -> ImpactArrays:
    """``n`` landings tilted +-FLAT_TILT, the lowest corner the contact, random pre-impact states."""
    rng = np.random.default_rng(seed)
    tilt = FLAT_TILT * rng.choice([-1.0, 1.0], n)
    corner = np.where(tilt[:, None] > 0, [-1.0, -1.0], [1.0, -1.0]) * D.SIDE / 2
    pre = np.column_stack([rng.uniform(-0.5, 0.5, n), rng.uniform(-2.6, -2.0, n), rng.uniform(-3.0, 3.0, n)])
    return ImpactArrays(np.arange(n), tilt, corner, pre, np.zeros((n, 3)))


def energy(state: np.ndarray, k: float) -> np.ndarray:
    """Kinetic energy per kg, J/kg."""
    return 0.5 * (state[:, 0] ** 2 + state[:, 1] ** 2 + (k * state[:, 2]) ** 2)


def test_the_second_corner_is_the_other_corner_of_the_lower_face() -> None:
    data = flat_landings()
    other = _second_corner(data)
    assert np.all(other[:, 1] == -D.SIDE / 2) and np.all(other[:, 0] == -data.corner[:, 0])


@pytest.mark.parametrize("law", ["poisson", "newton-lcp"])
def test_a_sequence_ends_with_both_corners_leaving_and_loses_energy(law: str) -> None:
    data = flat_landings()
    params = Params(law, e=0.5, mu=0.2)
    post = predict_sequence(data, params).post
    assert np.all(np.isfinite(post))
    for corner in (data.corner, _second_corner(data)):
        assert not _approaching(ImpactArrays(data.drops, data.angle, corner, post, post), post).any()
    assert np.all(energy(post, params.k) < energy(data.pre, params.k))


def test_a_sequence_differs_from_the_single_corner_impact_only_by_later_impacts() -> None:
    """The first impact is the single-corner prediction; where the other corner then still
    approaches (every flat landing here), the sequence goes on and the answers differ."""
    data = flat_landings()
    params = Params("poisson", e=0.5, mu=0.2)
    single = predict(data, params).post
    after_one = ImpactArrays(data.drops, data.angle, _second_corner(data), single, single)
    assert _approaching(after_one, single).all()
    assert np.all(np.abs(predict_sequence(data, params).post - single).max(axis=1) > 0.1)


def test_sequences_are_mirror_symmetric() -> None:
    data = flat_landings()
    flip = np.array([-1.0, 1.0, -1.0])
    image = ImpactArrays(data.drops, -data.angle, data.corner * [-1.0, 1.0], data.pre * flip, data.post)
    params = Params("poisson", e=0.5, mu=0.2)
    np.testing.assert_allclose(
        predict_sequence(image, params).post, predict_sequence(data, params).post * flip, rtol=1e-9, atol=1e-12
    )


def test_a_landing_not_settled_within_the_impact_limit_is_refused(monkeypatch: pytest.MonkeyPatch) -> None:
    """With the limit at one impact, every flat landing here still has its other corner approaching
    (previous test): each row comes back NaN, which the error counts as 1."""
    import impactbench.measured.flat as F

    monkeypatch.setattr(F, "MAX_IMPACTS", 1)
    assert np.all(np.isnan(predict_sequence(flat_landings(), Params("poisson", e=0.5, mu=0.2)).post))
    assert MAX_IMPACTS > 1


def test_extract_flat_then_fit_recovers_e_and_mu_of_sequence_made_drop_files(tmp_path: Path) -> None:
    """End to end: 20 drop files landing 0.05 rad from flat whose post-impact arcs are the sequence
    model's answer (Poisson, e 0.5, mu 0.2), with the data's tracking noise (5e-5 m, 1e-3 rad);
    the corner extraction rejects them as flat, the flat extraction keeps them, and the fit of the
    sequence model gives e and mu back."""
    truth = Params("poisson", e=0.5, mu=0.2)
    landings = flat_landings(20, seed=5)
    posts = predict_sequence(landings, truth).post
    for n in range(20):
        tilt = float(landings.angle[n])
        y = 0.03 * (np.cos(tilt) + np.sin(abs(tilt)))  # the lowest corner on y = 0
        write_drop(
            tmp_path / f"traj_{n + 1}.csv", config=(0.0, y, tilt), pre=tuple(landings.pre[n]), post=tuple(posts[n]),
            noise=(5e-5, 1e-3), seed=n,
        )  # fmt: skip
    corners_found = D.extract(tmp_path)
    assert corners_found.counts() == {"flat": 20}
    flat = extract_flat(replace(corners_found, median_height=0.0), tmp_path)
    assert len(flat.impacts) == 20, flat.rejected
    data = arrays(flat.impacts)
    # Five rows of one arc, 4 ms apart, with 1e-3 rad of noise fix omega to about
    # 1e-3 / sqrt(10 * 0.004**2) = 0.08 rad/s (x, z: 0.004 m/s): within 4 sigma.
    assert np.all(np.abs(data.pre - landings.pre) < [0.016, 0.016, 0.32])
    got = fit(data, Params("poisson", 0.3, 0.5), predictor=predict_sequence)
    assert got.e == pytest.approx(truth.e, abs=0.02)
    assert got.mu == pytest.approx(truth.mu, abs=0.02)


def test_shipped_flat_drop_is_extracted_with_its_tilt() -> None:
    """traj_1 lands 0.018 rad from flat (``measured extract`` rejects it as flat); traj_2 lands on a corner."""
    corner = D.extract(drops=(1, 2))
    assert [i.drop for i in corner.impacts] == [2] and corner.rejected[0].reason.startswith("flat")
    flat = extract_flat(corner)
    assert [i.drop for i in flat.impacts] == [1]
    assert D._tilt(flat.impacts[0].angle) < D.MIN_TILT


def test_measured_flat_command_prints_every_candidate(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """``measured flat DIR --json`` on eight sequence-made flat landings: every candidate scored on
    all eight, and the two-corner model (the one that made them, noise-free here) beats one corner."""
    from impactbench.cli import main
    from impactbench.measured.flat import FLAT_CANDIDATES

    landings = flat_landings(8, seed=9)
    posts = predict_sequence(landings, Params("poisson", e=0.5, mu=0.2)).post
    for n in range(8):
        tilt = float(landings.angle[n])
        y = 0.03 * (np.cos(tilt) + np.sin(abs(tilt))) - 1e-3  # the ground 1 mm below the file's zero
        write_drop(
            tmp_path / f"traj_{n + 1}.csv", config=(0.0, y, tilt), pre=tuple(landings.pre[n]), post=tuple(posts[n])
        )
    write_drop(tmp_path / "traj_9.csv", config=(0.0, 0.03 * (np.cos(0.6) + np.sin(0.6)) - 1e-3, 0.6),
               pre=(0.3, -2.0, 1.0), post=(0.1, 0.9, -6.0))  # fmt: skip
    assert main(["measured", "flat", str(tmp_path), "--folds", "2", "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    assert result["impacts"] == 8 and result["rejected_counts"] == {}
    assert list(result["laws"]) == [c[0] for c in FLAT_CANDIDATES]
    assert result["laws"]["poisson, two corners"]["mean"] < 0.01 < result["laws"]["poisson, one corner"]["mean"]
