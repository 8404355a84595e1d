"""Flat landings: drops whose lower face meets the ground nearly flat (a line contact).

A block landing within :data:`~impactbench.measured.drops.MIN_TILT` of flat
touches with one corner and, a fraction of a frame later, with the other
corner of its lower face: the frames around the impact are not two ballistic
arcs that meet, so :mod:`.drops` rejects these drops (reason ``flat``).
Here each side is fitted as its own ballistic arc: rows ``j-5 .. j-1``
before and ``j+2 .. j+6`` after (rows ``j`` and ``j+1`` hold the contact),
both evaluated at ``t*``, the moment the pre-impact arc's lowest corner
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
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import numpy.typing as npt

from .drops import (
    ARC_ROWS,
    CORNERS,
    FRAME_RATE,
    GRAVITY,
    MAX_CHI2,
    MIN_TILT,
    MeasuredImpact,
    Rejection,
    _drop_number,
    _tilt,
    corners,
    impact_row,
    read_drop,
    shipped_drops,
)
from .model import ImpactArrays, Params, Prediction, predict

__all__ = ["MAX_IMPACTS", "FlatExtraction", "extract_flat", "predict_sequence", "predict_single"]

MAX_IMPACTS = 12
"""Most corner impacts of one flat landing; rows still approaching after them are refused (NaN)."""
POST_GAP = 2
"""The post-impact arc starts this many rows after the impact row j."""
_NOISE = np.array([5e-5, 5e-5, 1e-3])


@dataclass(frozen=True, slots=True)
class FlatExtraction:
    """The flat landings whose two arcs fit, and the flat drops that do not, with reasons."""

    impacts: tuple[MeasuredImpact, ...]
    """As corner impacts: the configuration at ``t*``, the lowest corner, velocities either side."""
    rejected: tuple[Rejection, ...]

    def counts(self) -> dict[str, int]:
        """Rejections per rule (the reason's first word)."""
        from collections import Counter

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


def _flat_drop(drop: int, rows: npt.NDArray[np.float64], ground: float) -> MeasuredImpact | Rejection | None:
    """The flat landing of one drop, a rejection, or None when the drop does not land flat."""
    j = impact_row(rows[:, 4])
    if j is None or j < ARC_ROWS or j + POST_GAP + ARC_ROWS > len(rows):
        return None
    before = np.arange(j - ARC_ROWS, j)
    after = np.arange(j + POST_GAP, j + POST_GAP + ARC_ROWS)
    t_pre = (j - 1) / FRAME_RATE
    pre, chi_pre = _arc(before / FRAME_RATE, rows[before, :3], t_pre)
    t_star = _contact_time(pre, t_pre, ground, t_pre, (j + 1) / FRAME_RATE)
    s = (j / FRAME_RATE if t_star is None else t_star) - t_pre
    config = pre[0] + pre[1] * s - np.array([0.0, 0.5 * GRAVITY * s * s, 0.0])
    if _tilt(float(config[2])) >= MIN_TILT:
        return None
    if t_star is None:
        return Rejection(drop, "flat-no-contact: the pre-impact arc does not reach the ground by row j+1")
    if not chi_pre <= MAX_CHI2:
        return Rejection(drop, f"flat-fit-pre: chi-square per degree of freedom {chi_pre:.3g} > {MAX_CHI2:g} before")
    post, chi_post = _arc(after / FRAME_RATE, rows[after, :3], t_star)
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


def extract_flat(folder: str | Path | None = None, *, ground: float, drops: Iterable[int] | None = None) -> FlatExtraction:
    """The flat landings of the drop files of ``folder`` (default: the shipped drops), the ground
    at height ``ground`` (m, the file's frame: the median contact height of the corner impacts)."""
    root = shipped_drops() if folder is None else Path(folder)
    paths = sorted(root.glob("traj_*.csv"), key=_drop_number)
    if drops is not None:
        wanted = set(drops)
        paths = [p for p in paths if _drop_number(p) in wanted]
    judged = [_flat_drop(_drop_number(p), read_drop(p), ground) for p in paths]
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
