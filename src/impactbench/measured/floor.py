"""How low the error of measured impacts can go: three floors estimated from the data.

- :func:`noise_floor`: the error a perfect model would still show, from tracking
  noise alone. Each accepted drop's rows are perturbed by Gaussian noise of the
  assumed tracking noise times the square root of its fit's chi-square per
  degree of freedom (at least 1), the two arcs fitted again, and the model's
  prediction from the perturbed pre-impact state scored against the perturbed
  post-impact state, relative to the unperturbed pair.
- :func:`impulse_floor`: the error of the best single impulse at the model's
  contact point, impact by impact (a least-squares impulse that knows the
  answer): what the rigid-body geometry (contact point, k) allows any impact law.
- :func:`regression_floor`: the cross-validated error of a model-free polynomial
  regression of the velocity change over C0 on the dimensionless pre-impact
  state (x1 / 0.03 m, S0 / C0, omega * 0.03 m / C0), ridge-regularised.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import numpy.typing as npt

from . import drops as D
from .fitting import fold_of
from .model import REACH, ImpactArrays, Params, approach_speed, arrays, errors, lever, predict

__all__ = ["impulse_floor", "noise_floor", "regression_floor"]


def noise_floor(
    impacts: Sequence[D.MeasuredImpact],
    params: Params,
    *,
    folder: str | Path | None = None,
    samples: int = 20,
    seed: int = 0,
) -> npt.NDArray[np.float64]:
    """Mean error (one per noise sample) of a perfect ``params`` model against re-fitted noisy drops."""
    root = D.shipped_drops() if folder is None else Path(folder)
    rng = np.random.default_rng(seed)
    data = arrays(impacts)
    pre, post = np.zeros((samples, len(data), 3)), np.zeros((samples, len(data), 3))
    for n, impact in enumerate(impacts):
        rows = D.read_drop(root / f"traj_{impact.drop}.csv")
        base = D._fit_arcs(rows, impact.row, impact.shift)
        sigma = D._NOISE * np.sqrt(max(impact.chi2, 1.0))
        for s in range(samples):
            noisy = rows.copy()
            noisy[:, :3] += rng.normal(0.0, 1.0, (len(rows), 3)) * sigma
            arcs = D._fit_arcs(noisy, impact.row, impact.shift)
            pre[s, n] = np.subtract(arcs.pre, base.pre)
            post[s, n] = np.subtract(arcs.post, base.post)
    exact = predict(data, params).post
    means = []
    for s in range(samples):
        moved = ImpactArrays(data.drops, data.angle, data.corner, data.pre + pre[s], data.post)
        drift = predict(moved, params).post - exact
        # the error's norm of (prediction from the noisy state) - (noisy measurement), over C0
        target = ImpactArrays(data.drops, data.angle, data.corner, data.pre, data.post + post[s] - drift)
        means.append(float(np.mean(errors(target, data.post).total)))
    return np.array(means)


def impulse_floor(data: ImpactArrays, params: Params) -> npt.NDArray[np.float64]:
    """Per impact, the error of the least-squares impulse (Px, Py) at ``params``' contact point
    (its rounding, radius of gyration k; m = 1 kg): du = Px, dv = Py, d(omega) = (x1 Py - y1 Px) / k**2,
    the cg at (x1, y1) from the contact, so that (du, dv, d(omega) * REACH) best matches the measured change."""
    x1, y1 = lever(data, params.rounding)
    k2 = params.k**2
    change = (data.post - data.pre) * np.array([1.0, 1.0, REACH])
    result = np.empty(len(data))
    for i in range(len(data)):
        design = np.array([[1.0, 0.0], [0.0, 1.0], [y1[i] * REACH / k2, -x1[i] * REACH / k2]])
        impulse, *_ = np.linalg.lstsq(design, change[i], rcond=None)
        result[i] = np.linalg.norm(design @ impulse - change[i])
    return result / np.abs(approach_speed(data))


def _features(data: ImpactArrays, degree: int) -> npt.NDArray[np.float64]:
    x1, y1 = lever(data)
    c0 = approach_speed(data)
    base = np.column_stack([x1 / REACH, (data.pre[:, 0] + data.pre[:, 2] * y1) / c0, data.pre[:, 2] * REACH / c0])
    columns = [np.ones(len(data))]
    for order in range(1, degree + 1):
        for combo in itertools.combinations_with_replacement(range(base.shape[1]), order):
            columns.append(np.prod(base[:, combo], axis=1))
    return np.column_stack(columns)


def regression_floor(
    data: ImpactArrays, *, degree: int = 3, ridge: float = 1e-3, folds: int = 5, seed: int = 0
) -> npt.NDArray[np.float64]:
    """Out-of-fold error per impact of the polynomial regression of (post - pre) / C0 (module doc)."""
    features = _features(data, degree)
    c0 = approach_speed(data)[:, None]
    target = (data.post - data.pre) / c0
    which = fold_of(len(data), folds, seed)
    change = np.empty_like(target)
    for k in range(folds):
        test = which == k
        a = features[~test]
        coef = np.linalg.solve(a.T @ a + ridge * len(a) * np.eye(a.shape[1]), a.T @ target[~test])
        change[test] = features[test] @ coef
    return errors(data, data.pre + change * c0).total
