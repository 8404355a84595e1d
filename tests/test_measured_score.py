"""Scoring invariants, the engines on a handful of measured impacts, and the command line."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from impactbench.cli import main
from impactbench.measured import drops as D
from impactbench.measured.figure import measured_figure
from impactbench.measured.model import REACH, ImpactArrays, Params, approach_speed, arrays, errors, predict
from impactbench.measured.scoring import CANDIDATES, engine_posts, load_params, score, study

ACCEPTED = (2, 4, 6, 7)
"""Shipped drops whose first impact is accepted (``impactbench measured extract``)."""


@pytest.fixture(scope="module")
def impacts() -> tuple[D.MeasuredImpact, ...]:
    result = D.extract(drops=ACCEPTED)
    assert [i.drop for i in result.impacts] == list(ACCEPTED)
    return result.impacts


def mirrored(data: ImpactArrays) -> ImpactArrays:
    """The same impacts seen in a mirror x -> -x: angles, x velocities and spins change sign."""
    flip = np.array([-1.0, 1.0, -1.0])
    return ImpactArrays(data.drops, -data.angle, data.corner * [-1.0, 1.0], data.pre * flip, data.post * flip)


def test_a_perfect_prediction_scores_zero(impacts: tuple[D.MeasuredImpact, ...]) -> None:
    data = arrays(impacts)
    assert np.all(errors(data, data.post).total == 0.0)


def test_error_is_the_documented_norm(impacts: tuple[D.MeasuredImpact, ...]) -> None:
    """|(du, dv, d(omega) * 0.03 m)| / C0 for a prediction off by (0.01, -0.02, 1.0)."""
    data = arrays(impacts)
    off = errors(data, data.post + [0.01, -0.02, 1.0]).total
    expected = np.sqrt(0.01**2 + 0.02**2 + (1.0 * REACH) ** 2) / approach_speed(data)
    np.testing.assert_allclose(off, expected, rtol=1e-12)


@pytest.mark.parametrize("law", ["poisson", "newton", "stronge", "newton-lcp", "mirror"])
def test_errors_are_mirror_symmetric(impacts: tuple[D.MeasuredImpact, ...], law: str) -> None:
    data = arrays(impacts)
    params = Params(law, e=0.46, mu=0.08, rounding=1e-3)
    direct = errors(data, predict(data, params).post).total
    image = mirrored(data)
    np.testing.assert_allclose(errors(image, predict(image, params).post).total, direct, rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("k", [None, 0.02])
def test_pymunk_accurate_replays_agree_with_newton_lcp(impacts: tuple[D.MeasuredImpact, ...], k: float | None) -> None:
    """The engines' scenes carry the fitted e, mu (and k); pymunk's accurate preset solves the
    one-step impulse, so it lands on the newton-lcp prediction (to 1 % of C0)."""
    params = Params("newton-lcp", e=0.46, mu=0.08) if k is None else Params("newton-lcp", e=0.46, mu=0.08, k=k)
    posts, failures = engine_posts(impacts, [params] * len(impacts), "pymunk", "accurate")
    data = arrays(impacts)
    assert failures == 0
    gap = errors(data, posts).total - errors(data, predict(data, params).post).total
    assert np.max(np.abs(gap)) < 0.01


def test_score_tests_only_impacts_outside_the_training_set(impacts: tuple[D.MeasuredImpact, ...]) -> None:
    models, trained = load_params({"poisson": {"e": 0.46, "mu": 0.08, "mu_static": None, "train_drops": [2]}})
    result = score(impacts, models, trained, engines=("pymunk",))
    assert result.impacts == 3 and result.trained_on == 1
    assert set(result.engines) == {"pymunk/default", "pymunk/accurate"}
    assert 2 not in result.laws["poisson"].drops
    fig = measured_figure(result)
    assert len(fig.axes) == 4


def test_command_line_extract_fit_score(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    folder = tmp_path / "drops"
    folder.mkdir()
    for n in (1, 2, 4, 6, 7, 8, 11, 14):
        shutil.copy(D.shipped_drops() / f"traj_{n}.csv", folder)
    out = tmp_path / "impacts.json"
    assert main(["measured", "extract", str(folder), "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    extraction = json.loads(out.read_text())
    assert printed.startswith(f"accepted {extraction['accepted']} of 8 drops")
    assert "traj_1: flat" in printed
    params = tmp_path / "params.json"
    assert main(["measured", "fit", str(out), "--law", "poisson,newton-lcp", "--out", str(params)]) == 0
    fitted = json.loads(params.read_text())
    assert set(fitted) == {"poisson", "newton-lcp"}
    assert {"e", "mu", "mu_static"} <= set(fitted["poisson"])
    capsys.readouterr()
    assert main(["measured", "score", str(out), "--params", str(params), "--engines", "pymunk", "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    assert result["impacts"] + result["trained_on"] == extraction["accepted"]
    for group in ("laws", "engines"):
        for entry in result[group].values():
            assert {"mean", "median", "p90"} <= set(entry)
    assert set(result["engines"]) == {"pymunk/default", "pymunk/accurate"}


def test_command_line_rejects_a_file_that_is_not_an_extraction(tmp_path: Path) -> None:
    bad = tmp_path / "bad.json"
    bad.write_text("{}")
    assert main(["measured", "fit", str(bad), "--out", str(tmp_path / "p.json")]) == 2


def test_study_predicts_every_impact_out_of_fold(impacts: tuple[D.MeasuredImpact, ...]) -> None:
    """Two folds over eight impacts: every impact is predicted by the other fold's fit,
    and the engines replay every impact with its own fold's newton-lcp parameters."""
    more = D.extract(drops=range(1, 30)).impacts
    assert len(more) >= 8
    chosen = (("poisson", "poisson", ("e", "mu"), False), ("newton-lcp", "newton-lcp", ("e", "mu"), False))
    result = study(more[:8], engines=("pymunk",), folds=2, candidates=chosen)
    assert set(result.laws) == {"poisson", "newton-lcp"}
    assert result.impacts == 8 and result.laws["poisson"].errors.total.shape == (8,)
    accurate = result.engines["pymunk/accurate"]
    assert accurate.failures == 0
    # pymunk's accurate preset solves newton-lcp: the same predictions to 1 % of C0.
    assert np.max(np.abs(accurate.errors.total - result.laws["newton-lcp"].errors.total)) < 0.01
    summary = result.to_dict()
    assert {"mean", "median", "p90", "ci95", "regimes"} <= set(summary["laws"]["poisson"])


def _slip(data: ImpactArrays, state: np.ndarray) -> np.ndarray:
    """Slip of the contact corner, u + omega * y1 (the cg at (x1, y1) from the contact), m/s."""
    from impactbench.measured.model import lever

    _, y1 = lever(data)
    return state[:, 0] + state[:, 2] * y1


def test_tangential_restitution_gives_back_beta_of_the_slip_of_a_sticking_impact(
    impacts: tuple[D.MeasuredImpact, ...],
) -> None:
    """A sticking impact ends with no slip; with tangential restitution beta it ends with
    -beta * S0, by a tangential impulse at the contact (v unchanged; omega changed by the
    impulse's moment du * y1 / k**2 about the cg, m = 1 kg); a sliding impact is left as it was."""
    from impactbench.measured.model import lever

    data = arrays(impacts)
    sticky, sliding = Params("poisson", e=0.46, mu=1.0), Params("poisson", e=0.46, mu=0.0)
    rigid = predict(data, sticky)
    assert np.all(rigid.regime == 1)
    kicked = predict(data, sticky.with_values(tangential=0.3))
    np.testing.assert_allclose(_slip(data, kicked.post), -0.3 * _slip(data, data.pre), atol=1e-12)
    kick = kicked.post - rigid.post
    _, y1 = lever(data)
    np.testing.assert_allclose(kick[:, 1], 0.0, atol=1e-15)
    np.testing.assert_allclose(kick[:, 2], kick[:, 0] * y1 / sticky.k**2, rtol=1e-12)
    np.testing.assert_array_equal(predict(data, sliding.with_values(tangential=0.3)).post, predict(data, sliding).post)


def test_tangential_restitution_is_mirror_symmetric(impacts: tuple[D.MeasuredImpact, ...]) -> None:
    data = arrays(impacts)
    params = Params("poisson", e=0.46, mu=0.3, tangential=0.4)
    flip = np.array([-1.0, 1.0, -1.0])
    np.testing.assert_allclose(predict(mirrored(data), params).post, predict(data, params).post * flip, atol=1e-12)


def test_study_names_its_best_model_and_the_dashboard_draws_it(impacts: tuple[D.MeasuredImpact, ...]) -> None:
    chosen = [c for c in CANDIDATES if c[0] in ("mirror", "newton-lcp", "poisson", "poisson + tangential")]
    result = study(impacts, candidates=chosen, folds=2)
    means = {name: float(np.mean(s.errors.total)) for name, s in result.laws.items()}
    assert result.best == min(means, key=means.__getitem__) and result.to_dict()["best"] == result.best
    assert result.figure_laws()[:3] == ("mirror", "newton-lcp", "poisson") and result.best in result.figure_laws()
