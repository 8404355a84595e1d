"""Fitting impact laws to measured impacts, and testing them on impacts the fit never saw.

A fit minimises the mean error of :func:`impactbench.measured.model.errors`
over a training set: a coarse grid over (e, mu) first, then bounded
Nelder-Mead (SciPy) over every free parameter. Test errors come from
k-fold cross-validation (each impact predicted by the parameters fitted on
the other folds) or from a held-out split; intervals are bootstrap
percentiles over impacts.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from .model import K_UNIFORM, MIRROR, Errors, ImpactArrays, Params, Prediction, errors, predict

Predictor = Callable[[ImpactArrays, Params], Prediction]
"""A model's prediction of impacts: :func:`impactbench.measured.model.predict` or another."""

__all__ = [
    "FREE",
    "CrossValidation",
    "bootstrap_mean",
    "cross_validate",
    "fit",
    "split",
]

FREE: tuple[str, ...] = ("e", "mu", "mu_static", "rounding", "k", "tangential")
"""Parameters a fit may free; the others keep the start's values."""
_BOUNDS = {
    "e": (0.0, 1.0),
    "mu": (0.0, 1.5),
    "mu_static": (0.0, 1.5),
    "rounding": (0.0, 1.2e-2),
    "k": (0.4 * K_UNIFORM, 1.6 * K_UNIFORM),
    "tangential": (0.0, 1.0),
}
"""Search bounds; for ``mu_static`` the bound is on the excess mu_static - mu."""


def _params(start: Params, free: Sequence[str], vector: npt.NDArray[np.float64]) -> Params:
    values = dict(zip(free, (float(v) for v in vector)))
    if "mu_static" in values:
        values["mu_static"] = values.get("mu", start.mu) + values["mu_static"]
    return start.with_values(**values)


def _objective(
    data: ImpactArrays, start: Params, free: Sequence[str], predictor: Predictor = predict
) -> Callable[[npt.NDArray[np.float64]], float]:
    def mean_error(vector: npt.NDArray[np.float64]) -> float:
        return float(np.mean(errors(data, predictor(data, _params(start, free, vector)).post).total))

    return mean_error


def _grid_start(
    data: ImpactArrays, start: Params, free: Sequence[str], predictor: Predictor
) -> npt.NDArray[np.float64]:
    """The best (e, mu) of a coarse grid, the other free parameters at their start values."""
    x0 = np.array([_start_value(start, name) for name in free])
    objective = _objective(data, start, free, predictor)
    best, best_x = math.inf, x0
    es = np.linspace(0.05, 0.95, 19) if "e" in free else [None]
    mus = np.linspace(0.0, 0.6, 13) if "mu" in free else [None]
    for e in es:
        for mu in mus:
            x = x0.copy()
            if e is not None:
                x[list(free).index("e")] = e
            if mu is not None:
                x[list(free).index("mu")] = mu
            value = objective(x)
            if value < best:
                best, best_x = value, x
    return best_x


def _start_value(start: Params, name: str) -> float:
    if name == "mu_static":
        return 0.0 if start.mu_static is None else start.mu_static - start.mu
    return float(getattr(start, name))


def fit(data: ImpactArrays, start: Params, free: Sequence[str] = ("e", "mu"), predictor: Predictor = predict) -> Params:
    """The parameters of ``start.law`` that minimise the mean error over ``data`` of ``predictor``
    (default the corner impact), with the parameters named in ``free`` (see :data:`FREE`) fitted,
    the rest kept."""
    from scipy.optimize import minimize

    free = tuple(free)
    unknown = [name for name in free if name not in FREE]
    if unknown:
        raise ValueError(f"free parameters must be among {', '.join(FREE)}; got {unknown[0]!r}")
    if start.law == MIRROR:
        free = tuple(name for name in free if name == "e")
        start = start.with_values(mu=0.0, mu_static=None)
    if len(data) == 0:
        raise ValueError("impacts: a fit needs at least one impact")
    x0 = _grid_start(data, start, free, predictor)
    bounds = np.array([_BOUNDS[name] for name in free])
    width = bounds[:, 1] - bounds[:, 0]
    objective = _objective(data, start, free, predictor)
    best_x, best_value = x0, math.inf
    # Nelder-Mead in units of each bound's width, from the grid's best and from starts
    # with the extra parameters inside their range (the objective has kinks).
    for lift in (0.0, 0.2, 0.5):
        x = x0.copy()
        for i, name in enumerate(free):
            if name not in ("e", "mu") and lift:
                x[i] = bounds[i, 0] + lift * width[i]
        z0 = x / width
        simplex = np.vstack([z0] + [z0 + 0.1 * np.eye(len(free))[i] for i in range(len(free))])
        simplex = np.clip(simplex, bounds[:, 0] / width, bounds[:, 1] / width)
        result = minimize(
            lambda z: objective(z * width),
            z0,
            method="Nelder-Mead",
            bounds=list(zip(bounds[:, 0] / width, bounds[:, 1] / width)),
            options={"xatol": 1e-5, "fatol": 1e-7, "maxiter": 4000, "initial_simplex": simplex},
        )
        if result.fun < best_value:
            best_x, best_value = np.asarray(result.x) * width, float(result.fun)
    return _params(start, free, best_x)


def split(drops: npt.ArrayLike, *, train_fraction: float = 0.5, seed: int = 0) -> npt.NDArray[np.bool_]:
    """A reproducible training mask over impacts (by position), ``train_fraction`` of them."""
    drops = np.asarray(drops)
    if not 0.0 < train_fraction < 1.0:
        raise ValueError(f"train_fraction must be in (0, 1), got {train_fraction!r}")
    order = np.random.default_rng(seed).permutation(len(drops))
    mask = np.zeros(len(drops), dtype=bool)
    mask[order[: round(train_fraction * len(drops))]] = True
    return mask


def bootstrap_mean(values: npt.ArrayLike, *, samples: int = 4000, seed: int = 0) -> tuple[float, float]:
    """Bootstrap 95 % percentile interval of the mean of ``values``."""
    values = np.asarray(values, dtype=np.float64)
    rng = np.random.default_rng(seed)
    means = values[rng.integers(0, len(values), size=(samples, len(values)))].mean(axis=1)
    low, high = np.percentile(means, [2.5, 97.5])
    return float(low), float(high)


@dataclass(frozen=True, slots=True)
class CrossValidation:
    """Out-of-fold predictions of one model: every impact predicted by a fit that did not see it."""

    start: Params
    free: tuple[str, ...]
    post: npt.NDArray[np.float64]
    """(n, 3) out-of-fold predicted post-impact u, v, omega."""
    errors: Errors
    """Out-of-fold errors, one per impact."""
    regime: npt.NDArray[np.int8]
    """Out-of-fold predicted regime per impact."""
    folds: tuple[Params, ...]
    """The parameters fitted on each fold's complement."""
    whole: Params
    """The parameters fitted on every impact (for reporting only: never scored)."""

    def interval(self) -> tuple[float, float]:
        """Bootstrap 95 % interval of the mean test error."""
        return bootstrap_mean(self.errors.total)


def fold_of(n: int, folds: int, seed: int = 0) -> npt.NDArray[np.int64]:
    """A reproducible fold index in [0, folds) per impact."""
    order = np.random.default_rng(seed).permutation(n)
    index = np.empty(n, dtype=np.int64)
    index[order] = np.arange(n) % folds
    return index


def cross_validate(
    data: ImpactArrays,
    start: Params,
    free: Sequence[str] = ("e", "mu"),
    *,
    folds: int = 5,
    seed: int = 0,
    predictor: Predictor = predict,
) -> CrossValidation:
    """``folds``-fold cross-validation of fitting ``free`` parameters of ``start`` under ``predictor``."""
    which = fold_of(len(data), folds, seed)
    post = np.empty_like(data.post)
    regime = np.empty(len(data), dtype=np.int8)
    fitted = []
    for k in range(folds):
        test = which == k
        params = fit(data.take(~test), start, free, predictor)
        fitted.append(params)
        prediction = predictor(data.take(test), params)
        post[test] = prediction.post
        regime[test] = prediction.regime
    return CrossValidation(
        start=start,
        free=tuple(free),
        post=post,
        errors=errors(data, post),
        regime=regime,
        folds=tuple(fitted),
        whole=fit(data, start, free, predictor),
    )


def fit_laws(
    impacts: ImpactArrays,
    laws: Sequence[str],
    free: Sequence[str] = ("e", "mu"),
    *,
    train_fraction: float = 0.5,
    seed: int = 0,
    rounding: float = 0.0,
) -> dict[str, dict[str, object]]:
    """The PARAMS.json object: per law the parameters fitted on a reproducible
    training split, the drops of that split and its (training) mean error; the corners
    carry ``rounding`` (m) unless ``free`` fits it."""
    train = impacts.take(split(impacts.drops, train_fraction=train_fraction, seed=seed))
    result: dict[str, dict[str, object]] = {}
    for law in laws:
        params = fit(train, Params(law, 0.5, 0.3, rounding=rounding), free)
        result[law] = {
            **params.to_dict(),
            "free": [name for name in free if law != MIRROR or name == "e"],
            "train_drops": sorted(int(d) for d in train.drops),
            "train_error": float(np.mean(errors(train, predict(train, params).post).total)),
        }
    return result
