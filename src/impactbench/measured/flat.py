"""Flat landings: drops whose lower face meets the ground nearly flat (a line contact).

A block landing within :data:`~impactbench.measured.drops.MIN_TILT` of flat
touches with one corner and, a fraction of a frame later, with the other
corner of its lower face: the frames around the impact are not two ballistic
arcs that meet, so :mod:`.drops` rejects these drops (reason ``flat``).
Here each side is fitted as its own ballistic arc of five rows: before, the
latest arc ending at row ``j-1``, ``j-2`` or ``j-3`` that fits (in a flat
landing the first corner often touches a frame or two before ``vz`` turns);
after, the earliest starting at row ``j+2``, ``j+3`` or ``j+4`` (the second
corner's contact takes a frame or more). Both are evaluated at ``t*``, the moment the pre-impact arc's lowest corner
reaches the ground (the median contact height of the corner impacts). The
post-impact velocities are those of the post arc carried back to ``t*``, as
if the contact were instantaneous.

Two models predict a flat landing from its pre-impact state:

- ``single``: one impact at the lowest corner (the corner-impact model of
  :mod:`.model`);
- ``sequence``: impacts at the two corners of the lower face in turn, each
  one the law's impact at that corner with the configuration held (impulsive
  contact), the first at the lowest corner, repeated while either corner
  still approaches the ground (at most :data:`MAX_IMPACTS`).
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import numpy.typing as npt

from .drops import (
    _NOISE,
    ARC_ROWS,
    CORNERS,
    FRAME_RATE,
    GRAVITY,
    MAX_CHI2,
    MIN_TILT,
    Extraction,
    MeasuredImpact,
    Rejection,
    _tilt,
    corners,
    impact_row,
    read_drop,
    shipped_drops,
)
from .model import ImpactArrays, Params, Prediction, predict
from .scoring import Score

__all__ = [
    "FLAT_CANDIDATES",
    "MAX_IMPACTS",
    "FlatExtraction",
    "extract_flat",
    "flat_study",
    "predict_sequence",
    "predict_single",
]

MAX_IMPACTS = 12
"""Most corner impacts of one flat landing; rows still approaching after them are refused (NaN)."""
POST_GAP = 2
"""The post-impact arc starts at least this many rows after the impact row j (and at most
twice as many); the pre-impact arc may end up to this many rows earlier than row j-1."""


@dataclass(frozen=True, slots=True)
class FlatExtraction:
    """The flat landings whose two arcs fit, and the flat drops that do not, with reasons."""

    impacts: tuple[MeasuredImpact, ...]
    """As corner impacts: the configuration at ``t*``, the lowest corner, velocities either side."""
    rejected: tuple[Rejection, ...]

    def counts(self) -> dict[str, int]:
        """Rejections per rule (the reason's first word)."""
        return dict(Counter(r.reason.split(":")[0] for r in self.rejected))


def _arc(t: npt.NDArray[np.float64], q: npt.NDArray[np.float64], t_ref: float) -> tuple[np.ndarray, float]:
    """One ballistic arc through rows (t, q): [[q(t_ref)], [rate(t_ref)]] (2, 3) and chi-square per dof."""
    lifted = q.copy()
    lifted[:, 1] += 0.5 * GRAVITY * (t - t_ref) ** 2
    design = np.column_stack([np.ones_like(t), t - t_ref])
    solution, *_ = np.linalg.lstsq(design, lifted / _NOISE, rcond=None)
    residual = design @ solution - lifted / _NOISE
    return solution * _NOISE, float(np.sum(residual**2)) / (q.size - 6)


def _contact_time(pre: np.ndarray, t_ref: float, ground: float, lo: float, hi: float) -> float | None:
    """First time in [lo, hi] at which the pre-impact arc's lowest corner reaches ``ground``, s."""
    for t in np.linspace(lo, hi, 401):
        s = t - t_ref
        x, y, a = pre[0] + pre[1] * s - np.array([0.0, 0.5 * GRAVITY * s * s, 0.0])
        if np.min(corners(x, y, a)[:, 1]) <= ground:
            return float(t)
    return None


def _first_arc(
    rows: npt.NDArray[np.float64], firsts: Iterable[int], t_ref: float | None
) -> tuple[np.ndarray, float, int]:
    """The first of the arcs through rows ``first .. first+4`` (``first`` from ``firsts``) whose
    chi-square per dof is within :data:`MAX_CHI2`, else the first arc tried: (arc, chi2, first).
    ``t_ref`` None: the arc's own last row."""
    tried = []
    for first in firsts:
        index = np.arange(first, first + ARC_ROWS)
        ref = index[-1] / FRAME_RATE if t_ref is None else t_ref
        arc, chi2 = _arc(index / FRAME_RATE, rows[index, :3], ref)
        if chi2 <= MAX_CHI2:
            return arc, chi2, first
        tried.append((arc, chi2, first))
    return tried[0]


def _flat_drop(drop: int, rows: npt.NDArray[np.float64], ground: float) -> MeasuredImpact | Rejection:
    """The flat landing of one drop, or why it is not scored."""
    j = impact_row(rows[:, 4])
    if j is None or j < ARC_ROWS + POST_GAP or j + 2 * POST_GAP + ARC_ROWS > len(rows):
        return Rejection(drop, "flat-edge: too few rows either side of the impact for the flat arcs")
    pre, chi_pre, first = _first_arc(rows, range(j - ARC_ROWS, j - ARC_ROWS - POST_GAP - 1, -1), None)
    t_pre = (first + ARC_ROWS - 1) / FRAME_RATE
    t_star = _contact_time(pre, t_pre, ground, t_pre, (j + 1) / FRAME_RATE)
    s = (j / FRAME_RATE if t_star is None else t_star) - t_pre
    config = pre[0] + pre[1] * s - np.array([0.0, 0.5 * GRAVITY * s * s, 0.0])
    if _tilt(float(config[2])) >= MIN_TILT:
        return Rejection(drop, f"flat-tilt: the pre-impact arc alone lands {_tilt(float(config[2])):.3f} rad from flat")
    if t_star is None:
        return Rejection(drop, "flat-no-contact: the pre-impact arc does not reach the ground by row j+1")
    if not chi_pre <= MAX_CHI2:
        return Rejection(drop, f"flat-fit-pre: chi-square per degree of freedom {chi_pre:.3g} > {MAX_CHI2:g} before")
    post, chi_post, _ = _first_arc(rows, range(j + POST_GAP, j + 2 * POST_GAP + 1), t_star)
    if not chi_post <= MAX_CHI2:
        return Rejection(drop, f"flat-fit-post: chi-square per degree of freedom {chi_post:.3g} > {MAX_CHI2:g} after")
    v_pre = pre[1] - np.array([0.0, GRAVITY * s, 0.0])
    points = corners(*config)
    corner = CORNERS[int(np.argmin(points[:, 1]))]
    return MeasuredImpact(
        drop=drop, row=j, shift=0, t_star=t_star, x=float(config[0]), y=float(config[1]), angle=float(config[2]),
        u_pre=float(v_pre[0]), v_pre=float(v_pre[1]), omega_pre=float(v_pre[2]),
        u_post=float(post[1, 0]), v_post=float(post[1, 1]), omega_post=float(post[1, 2]),
        corner_x=float(corner[0]), corner_y=float(corner[1]), contact_height=float(np.min(points[:, 1])),
        chi2=max(chi_pre, chi_post),
    )  # fmt: skip


def extract_flat(corners_found: Extraction, folder: str | Path | None = None) -> FlatExtraction:
    """The flat landings among the drops of ``folder`` (default: the shipped drops) that
    ``corners_found`` (their corner extraction) rejected as ``flat``, the ground at its median
    contact height; every one of them either scored or rejected with its reason."""
    root = shipped_drops() if folder is None else Path(folder)
    wanted = [r.drop for r in corners_found.rejected if r.reason.startswith("flat")]
    ground = corners_found.median_height
    judged = [_flat_drop(n, read_drop(root / f"traj_{n}.csv"), ground) for n in wanted]
    return FlatExtraction(
        impacts=tuple(i for i in judged if isinstance(i, MeasuredImpact)),
        rejected=tuple(r for r in judged if isinstance(r, Rejection)),
    )


def predict_single(data: ImpactArrays, params: Params) -> Prediction:
    """One impact at the lowest corner: :func:`impactbench.measured.model.predict`."""
    return predict(data, params)


def _second_corner(data: ImpactArrays) -> npt.NDArray[np.float64]:
    """(n, 2) the other corner of the lower face, in the block's frame: the second lowest."""
    c, s = np.cos(data.angle), np.sin(data.angle)
    heights = s[:, None] * CORNERS[None, :, 0] + c[:, None] * CORNERS[None, :, 1]
    return CORNERS[np.argsort(heights, axis=1)[:, 1]]


def _approaching(data: ImpactArrays, state: npt.NDArray[np.float64]) -> npt.NDArray[np.bool_]:
    """Rows whose contact corner (``data.corner``) moves down in ``state`` (n, 3)."""
    c, s = np.cos(data.angle), np.sin(data.angle)
    px = c * data.corner[:, 0] - s * data.corner[:, 1]
    return state[:, 1] + state[:, 2] * px < 0.0


def predict_sequence(data: ImpactArrays, params: Params) -> Prediction:
    """Impacts at the two corners of the lower face in turn, the configuration held, while
    either approaches; the regime is the first impact's. Rows not done after
    :data:`MAX_IMPACTS` impacts are NaN (scored as an error of 1)."""
    pair = (data.corner, _second_corner(data))

    def at(corner: npt.NDArray[np.float64]) -> ImpactArrays:
        return ImpactArrays(data.drops, data.angle, corner, state, data.post)

    state = data.pre.copy()
    regime = np.full(len(data), -1, dtype=np.int8)
    for n in range(MAX_IMPACTS):
        hit = _approaching(at(pair[n % 2]), state)
        if hit.any():
            step = predict(at(pair[n % 2]).take(hit), params)
            state[hit] = step.post
            if n == 0:
                regime[hit] = step.regime
        pending = _approaching(at(pair[0]), state) | _approaching(at(pair[1]), state)
        if not pending.any():
            break
    else:
        state[pending] = math.nan
    return Prediction(state, regime)


FLAT_CANDIDATES: tuple[tuple[str, str, tuple[str, ...], str], ...] = (
    ("mirror", "mirror", ("e",), "single"),
    ("poisson, one corner", "poisson", ("e", "mu"), "single"),
    ("poisson, one corner (corner fit)", "poisson", (), "single"),
    ("poisson, two corners", "poisson", ("e", "mu"), "sequence"),
    ("newton-lcp, two corners", "newton-lcp", ("e", "mu"), "sequence"),
    ("poisson + k, two corners", "poisson", ("e", "mu", "k"), "sequence"),
    ("poisson + k + tangential, two corners", "poisson", ("e", "mu", "k", "tangential"), "sequence"),
)
"""The flat-landing models :func:`flat_study` compares: (label, law, free parameters, ``single``
or ``sequence``). No free parameters: the corner impacts' Routh-Poisson fit, applied unchanged."""

_PREDICTORS = {"single": predict_single, "sequence": predict_sequence}


def flat_study(folder: str | Path | None = None, *, folds: int = 5, seed: int = 0) -> tuple[FlatExtraction, Score]:
    """The flat landings of ``folder`` (default: the shipped drops) and the cross-validated scores
    of :data:`FLAT_CANDIDATES` on them (every landing predicted by a fit that did not see it)."""
    from .drops import extract
    from .fitting import cross_validate, fit
    from .model import arrays, errors, regime_names
    from .scoring import ModelScore

    corner = extract(folder)
    flat = extract_flat(corner, folder)
    if len(flat.impacts) < folds:
        raise ValueError(f"{len(flat.impacts)} flat landings: too few for {folds}-fold cross-validation")
    data, laws = arrays(flat.impacts), {}
    for label, law, free, kind in FLAT_CANDIDATES:
        predictor = _PREDICTORS[kind]
        if free:
            cv = cross_validate(data, Params(law, 0.5, 0.3), free, folds=folds, seed=seed, predictor=predictor)
            post, regime, params = cv.post, cv.regime, cv.whole
        else:  # fitted on the corner impacts, which the flat landings are not among
            params = fit(arrays(corner.impacts), Params(law, 0.5, 0.3))
            prediction = predictor(data, params)
            post, regime = prediction.post, prediction.regime
        laws[label] = ModelScore(
            label, data.drops, data.post, post, errors(data, post), tuple(regime_names(regime)), params=params
        )
    return flat, Score(impacts=len(data), trained_on=0, laws=laws)
