"""Scores of impact laws and engines on measured impacts they were not fitted to.

:func:`score` is ``impactbench measured score``: the laws of a PARAMS file
and the engines (each preset, the scene's e and mu being the fitted
``newton-lcp`` parameters, which is the model the engines solve) predict the
post-impact velocities of every impact outside the fit's training set.
:func:`study` is the cross-validated comparison of the candidate models
(``impactbench measured study``): every impact is predicted by parameters
fitted on the other folds.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

from ..routh import LAWS
from .drops import MeasuredImpact, impact_scene
from .fitting import bootstrap_mean, cross_validate, fold_of
from .model import MIRROR, Errors, ImpactArrays, Params, arrays, errors, predict, regime_names

__all__ = [
    "CANDIDATES",
    "ENGINE_LAW",
    "ModelScore",
    "Score",
    "engine_posts",
    "load_params",
    "measured_section",
    "score",
    "study",
]

ENGINE_LAW = "newton-lcp"
"""The law whose fitted e and mu the engines' scenes carry."""
PRESETS = ("default", "accurate")

CANDIDATES: tuple[tuple[str, str, tuple[str, ...], bool], ...] = (
    ("mirror", MIRROR, ("e",), False),
    ("newton-lcp", "newton-lcp", ("e", "mu"), False),
    ("newton", "newton", ("e", "mu"), False),
    ("poisson", "poisson", ("e", "mu"), False),
    ("stronge", "stronge", ("e", "mu"), False),
    ("poisson + mu_static", "poisson", ("e", "mu", "mu_static"), False),
    ("poisson + rounding", "poisson", ("e", "mu", "rounding"), False),
    ("poisson + k", "poisson", ("e", "mu", "k"), False),
    ("stronge + k", "stronge", ("e", "mu", "k"), False),
    ("poisson + rounding + k", "poisson", ("e", "mu", "rounding", "k"), False),
    ("stronge + rounding + k", "stronge", ("e", "mu", "rounding", "k"), False),
    ("newton-lcp + rounding + k", "newton-lcp", ("e", "mu", "rounding", "k"), False),
    ("poisson + all", "poisson", ("e", "mu", "mu_static", "rounding", "k"), False),
    ("poisson + measured rounding", "poisson", ("e", "mu"), True),
    ("poisson + measured rounding + k", "poisson", ("e", "mu", "k"), True),
    ("poisson + measured rounding + k + mu_static", "poisson", ("e", "mu", "k", "mu_static"), True),
    ("newton-lcp + measured rounding + k", "newton-lcp", ("e", "mu", "k"), True),
    ("poisson + tangential", "poisson", ("e", "mu", "tangential"), False),
    ("poisson + k + tangential", "poisson", ("e", "mu", "k", "tangential"), False),
    ("poisson + rounding + k + tangential", "poisson", ("e", "mu", "rounding", "k", "tangential"), False),
    ("poisson + measured rounding + k + tangential", "poisson", ("e", "mu", "k", "tangential"), True),
    ("stronge + measured rounding + k + tangential", "stronge", ("e", "mu", "k", "tangential"), True),
    ("newton-lcp + measured rounding + k + tangential", "newton-lcp", ("e", "mu", "k", "tangential"), True),
)
"""The models :func:`study` compares: (label, law, free parameters, whether the corners
carry the rounding measured from geometry, :attr:`Extraction.corner_rounding`)."""


@dataclass(frozen=True, slots=True)
class ModelScore:
    """One model's predictions of a set of impacts and their errors."""

    name: str
    """A law (``poisson``, ...), ``mirror``, a candidate label, or ``engine/preset``."""
    drops: npt.NDArray[np.int64]
    measured: npt.NDArray[np.float64]
    """(n, 3) measured post-impact u, v (m/s), omega (rad/s)."""
    predicted: npt.NDArray[np.float64]
    """(n, 3) predicted post-impact u, v, omega (NaN where an engine failed)."""
    errors: Errors
    regimes: tuple[str, ...]
    """Predicted regime per impact ("none" for the mirror baseline and the engines)."""
    failures: int = 0
    """Engine replays that raised (each scored as an error of 1)."""
    params: Params | None = None

    def to_dict(self) -> dict[str, Any]:
        """Summary: mean, median, p90, bootstrap 95 % interval, components, regimes."""
        low, high = bootstrap_mean(self.errors.total)
        means = self.errors.components.mean(axis=0)
        result: dict[str, Any] = {
            **self.errors.summary(),
            "ci95": [low, high],
            "components": {"u": float(means[0]), "v": float(means[1]), "omega": float(means[2])},
            "dominant": self.errors.dominant(),
            "impacts": len(self.drops),
        }
        if self.failures:
            result["failures"] = self.failures
        per = {}
        for regime in sorted(set(self.regimes) - {"none"}):
            values = self.errors.total[np.array(self.regimes) == regime]
            per[regime] = {"n": len(values), "mean": float(values.mean()), "ci95": list(bootstrap_mean(values))}
        if per:
            result["regimes"] = per
        if self.params is not None:
            result["params"] = self.params.to_dict()
        return result


@dataclass(frozen=True, slots=True)
class Score:
    """The object of ``measured score --json`` (and the dashboard's data)."""

    impacts: int
    """Impacts scored (those outside the training set)."""
    trained_on: int
    laws: Mapping[str, ModelScore]
    engines: Mapping[str, ModelScore] = field(default_factory=dict)

    @property
    def best(self) -> str:
        """The law or candidate with the lowest mean error (out of fold in a study)."""
        return min(self.laws, key=lambda name: float(np.mean(self.laws[name].errors.total)))

    def figure_laws(self) -> tuple[str, ...]:
        """The models the dashboard draws: the mirror baseline, newton-lcp, Routh-Poisson and the best."""
        chosen = [name for name in (MIRROR, ENGINE_LAW, "poisson") if name in self.laws]
        return tuple(chosen + [self.best] if self.laws and self.best not in chosen else chosen)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready form: counts, the best model, and each law's and engine's summary."""
        return {
            "impacts": self.impacts,
            "trained_on": self.trained_on,
            "best": self.best if self.laws else None,
            "laws": {name: s.to_dict() for name, s in self.laws.items()},
            "engines": {name: s.to_dict() for name, s in self.engines.items()},
        }


def load_params(data: Mapping[str, Any]) -> tuple[dict[str, Params], set[int]]:
    """The models of a PARAMS file and the drops they were trained on."""
    if not isinstance(data, Mapping) or not data:
        raise ValueError("params: an object with one entry per law is required (the output of measured fit)")
    models = {law: Params.from_dict(law, dict(entry)) for law, entry in data.items()}
    trained: set[int] = set()
    for entry in data.values():
        trained.update(int(d) for d in entry.get("train_drops", []))
    return models, trained


def _model_score(name: str, data: ImpactArrays, params: Params) -> ModelScore:
    prediction = predict(data, params)
    return ModelScore(
        name=name,
        drops=data.drops,
        measured=data.post,
        predicted=prediction.post,
        errors=errors(data, prediction.post),
        regimes=tuple(regime_names(prediction.regime)),
        params=params,
    )


def engine_posts(
    impacts: Sequence[MeasuredImpact], params: Sequence[Params], engine: str, preset: str
) -> tuple[npt.NDArray[np.float64], int]:
    """Post-impact (u, v, omega) (n, 3) of each impact replayed in ``engine`` under ``preset``,
    impact i's scene carrying ``params[i]``'s e and mu, and its k when the model's corner is
    sharp (a scene's box has no rounding, and a k fitted with a rounded corner belongs to
    that corner); NaN rows and the count where it failed."""
    from impactbench.engines import EngineError, get_engine

    adapter = get_engine(engine)
    settings = adapter.presets()[preset]
    posts = np.full((len(impacts), 3), np.nan)
    failures = 0
    for i, (impact, p) in enumerate(zip(impacts, params)):
        try:
            k = p.k if p.rounding == 0.0 else None
            replay = adapter.replay(impact_scene(impact, e=p.e, mu=p.mu, k=k), settings)
        except (EngineError, ValueError):
            failures += 1
            continue
        body = replay.bodies[0]
        posts[i] = (body.u, body.v, body.omega)
    return posts, failures


def _engine_scores(
    impacts: Sequence[MeasuredImpact], params: Sequence[Params], engines: Sequence[str]
) -> dict[str, ModelScore]:
    data = arrays(impacts)
    scores = {}
    for engine in engines:
        for preset in PRESETS:
            posts, failures = engine_posts(impacts, params, engine, preset)
            name = f"{engine}/{preset}"
            scores[name] = ModelScore(
                name, data.drops, data.post, posts, errors(data, posts), ("none",) * len(data), failures
            )
    return scores


def score(
    impacts: Sequence[MeasuredImpact], models: Mapping[str, Params], trained: set[int], engines: Sequence[str] = ()
) -> Score:
    """Score every model and engine on the impacts whose drop is not in ``trained``."""
    test = [i for i in impacts if i.drop not in trained]
    if not test:
        raise ValueError("impacts: every impact was used in the fit; nothing is left to test on")
    data = arrays(test)
    laws = {name: _model_score(name, data, params) for name, params in models.items()}
    engine_law = models.get(ENGINE_LAW) or next(iter(models.values()))
    return Score(
        impacts=len(test),
        trained_on=len(impacts) - len(test),
        laws=laws,
        engines=_engine_scores(test, [engine_law] * len(test), engines),
    )


def study(
    impacts: Sequence[MeasuredImpact],
    *,
    engines: Sequence[str] = (),
    folds: int = 5,
    seed: int = 0,
    rounding: float = 0.0,
    candidates: Sequence[tuple[str, str, tuple[str, ...], bool]] = CANDIDATES,
) -> Score:
    """Cross-validated scores of every model of :data:`CANDIDATES` and, with the
    ``newton-lcp`` parameters of each impact's own fold, of the engines: every
    accepted impact, each predicted by a fit that did not see it. ``rounding`` (m) is the
    measured corner radius of the candidates that use it; ``candidates`` as :data:`CANDIDATES`
    (the engines need its ``newton-lcp`` entry)."""
    data = arrays(impacts)
    laws = {}
    per_impact: list[Params] = []
    for label, law, free, rounded in candidates:
        start = Params(law, 0.5, 0.3, rounding=rounding if rounded else 0.0)
        cv = cross_validate(data, start, free, folds=folds, seed=seed)
        laws[label] = ModelScore(
            label,
            data.drops,
            data.post,
            cv.post,
            cv.errors,
            tuple(regime_names(cv.regime)),
            params=cv.whole,
        )
        if label == ENGINE_LAW:
            which = fold_of(len(data), folds, seed)
            per_impact = [cv.folds[k] for k in which]
    if engines and not per_impact:
        raise ValueError(f"candidates: the engines take the {ENGINE_LAW!r} candidate's parameters; it is missing")
    return Score(impacts=len(impacts), trained_on=0, laws=laws, engines=_engine_scores(impacts, per_impact, engines))


def measured_section(
    folder: str | None = None, *, engines: Sequence[str] = ("pymunk", "pybullet", "mujoco"), folds: int = 5
) -> Score:
    """The dashboard's "measured" data: :func:`study` of the first impacts of ``folder``
    (default: the shipped drops), with the corner rounding measured from their geometry.
    Per model and engine, ``measured`` and ``predicted`` post-impact velocities (n, 3) and the
    error per impact; ``to_dict()`` the summaries. About 15 s of CPU for the shipped drops."""
    from .drops import extract

    extraction = extract(folder)
    rounding = extraction.corner_rounding
    return study(
        extraction.impacts, engines=engines, folds=folds, rounding=rounding if math.isfinite(rounding) else 0.0
    )


def laws_of(names: Sequence[str] | None) -> tuple[str, ...]:
    """The laws to fit: ``names`` checked (the four laws and ``mirror``, the baseline),
    or by default the four laws of :data:`impactbench.LAWS`."""
    allowed = (*LAWS, MIRROR)
    if not names:
        return LAWS
    bad = [n for n in names if n not in allowed]
    if bad:
        raise ValueError(f"law must be one of {', '.join(allowed)}; got {bad[0]!r}")
    return tuple(names)
