"""Predicted post-impact velocities of measured impacts, and their error.

Each impact is the block (body 1) on the immovable ground (body 2) in the
seed's contact frame, which for a horizontal ground is the world frame: +y up
into the block, +x along the ground. ``x1``, ``y1`` are the cg's offsets from
the contact point (eqs. 9-10 of Routh's impulse-diagram paper use them as
``x``, ``y``); the solver is :func:`impactbench.solve_batch`.

The error of one impact is ``|(du, dv, d(omega) * REACH)| / C0``: the
difference between predicted and measured post-impact cg velocity and angular
velocity (scaled by :data:`REACH`, half the side), over the pre-impact
approach speed of the contact corner ``C0`` (eq. 10).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
import numpy.typing as npt

from ..batch import solve_batch
from ..routh import LAWS, REGIMES
from .drops import SIDE, MeasuredImpact

__all__ = [
    "K_UNIFORM",
    "MIRROR",
    "REACH",
    "Errors",
    "ImpactArrays",
    "Params",
    "arrays",
    "errors",
    "predict",
]

REACH = 0.03
"""Lever that turns an angular velocity error into a velocity, m (half the side)."""
K_UNIFORM = SIDE / math.sqrt(6.0)
"""Radius of gyration of the uniform square, m (k**2 = side**2 / 6)."""
MIRROR = "mirror"
"""The baseline "law": vy flipped and scaled by e, u and omega kept."""


@dataclass(frozen=True, slots=True)
class Params:
    """One impact model: a law and its parameters."""

    law: str
    """One of :data:`impactbench.LAWS`, or :data:`MIRROR`."""
    e: float
    mu: float = 0.0
    mu_static: float | None = None
    """Static friction coefficient (None: mu)."""
    rounding: float = 0.0
    """Radius of the block's rounded corners, m: moves the contact point in and down."""
    k: float = K_UNIFORM
    """Radius of gyration, m."""
    tangential: float = 0.0
    """Tangential restitution beta in [0, 1]: when the slip stops during the impact (the
    sticking and reversal regimes), the contact's tangential compliance gives part of it
    back, and the final slip is the law's less beta times the initial slip S0."""

    def __post_init__(self) -> None:
        if self.law not in (*LAWS, MIRROR):
            raise ValueError(f"law must be one of {', '.join((*LAWS, MIRROR))}; got {self.law!r}")
        if not 0.0 <= self.e <= 1.0:
            raise ValueError(f"e must be in [0, 1], got {self.e!r}")
        if not self.mu >= 0.0:
            raise ValueError(f"mu must be >= 0, got {self.mu!r}")
        if self.mu_static is not None and not self.mu_static >= self.mu:
            raise ValueError(f"mu_static must be >= mu ({self.mu!r}), got {self.mu_static!r}")
        if not 0.0 <= self.rounding < SIDE / 2.0:
            raise ValueError(f"rounding must be in [0, {SIDE / 2}) m, got {self.rounding!r}")
        if not self.k > 0.0:
            raise ValueError(f"k must be positive, got {self.k!r}")
        if not 0.0 <= self.tangential <= 1.0:
            raise ValueError(f"tangential must be in [0, 1], got {self.tangential!r}")

    def to_dict(self) -> dict[str, Any]:
        """The PARAMS.json entry of this law (without its ``law`` key)."""
        return {
            "e": self.e,
            "mu": self.mu,
            "mu_static": self.mu_static,
            "rounding": self.rounding,
            "k": self.k,
            "tangential": self.tangential,
        }

    @classmethod
    def from_dict(cls, law: str, data: dict[str, Any]) -> Params:
        """Read a PARAMS.json entry; ``rounding``, ``k`` and ``tangential`` default to the sharp,
        uniform, tangentially rigid block."""
        if not isinstance(data, dict) or "e" not in data:
            raise ValueError(f"params.{law}: an object with at least 'e' is required")
        ms = data.get("mu_static")
        return cls(
            law=law,
            e=float(data["e"]),
            mu=float(data.get("mu", 0.0)),
            mu_static=None if ms is None else float(ms),
            rounding=float(data.get("rounding", 0.0)),
            k=float(data.get("k", K_UNIFORM)),
            tangential=float(data.get("tangential", 0.0)),
        )

    def with_values(self, **values: float | None) -> Params:
        """A copy with some fields replaced."""
        return replace(self, **values)  # type: ignore[arg-type]


@dataclass(frozen=True, slots=True)
class ImpactArrays:
    """The measured impacts as arrays of shape (n,): the configuration in the block's
    frame and world velocities before and after (m, rad, m/s, rad/s)."""

    drops: npt.NDArray[np.int64]
    angle: npt.NDArray[np.float64]
    corner: npt.NDArray[np.float64]
    """(n, 2) contact corner in the block's frame, m."""
    pre: npt.NDArray[np.float64]
    """(n, 3) u, v, omega before impact."""
    post: npt.NDArray[np.float64]
    """(n, 3) u, v, omega after impact."""

    def __len__(self) -> int:
        return len(self.drops)

    def take(self, index: npt.ArrayLike) -> ImpactArrays:
        """The impacts at ``index`` (an index or boolean array)."""
        i = np.asarray(index)
        return ImpactArrays(self.drops[i], self.angle[i], self.corner[i], self.pre[i], self.post[i])


def arrays(impacts: Sequence[MeasuredImpact]) -> ImpactArrays:
    """Column arrays of ``impacts``."""
    return ImpactArrays(
        drops=np.array([i.drop for i in impacts], dtype=np.int64),
        angle=np.array([i.angle for i in impacts], dtype=np.float64),
        corner=np.array([(i.corner_x, i.corner_y) for i in impacts], dtype=np.float64).reshape(-1, 2),
        pre=np.array([i.pre for i in impacts], dtype=np.float64).reshape(-1, 3),
        post=np.array([i.post for i in impacts], dtype=np.float64).reshape(-1, 3),
    )


def lever(data: ImpactArrays, rounding: float = 0.0) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    """``x1``, ``y1``: the cg from the contact point, m (the seed's x, y of body 1).

    A corner rounded with radius ``rounding`` touches at the lowest point of
    its arc: the arc's centre (the corner moved ``rounding`` inwards along
    both faces) less ``rounding`` straight down."""
    centre = data.corner - np.sign(data.corner) * rounding
    c, s = np.cos(data.angle), np.sin(data.angle)
    px = c * centre[:, 0] - s * centre[:, 1]
    py = s * centre[:, 0] + c * centre[:, 1] - rounding
    return -px, -py


def approach_speed(data: ImpactArrays, rounding: float = 0.0) -> npt.NDArray[np.float64]:
    """C0 = -v + omega * x1 (eq. 10 with the ground at rest), m/s; > 0 approaching."""
    x1, _ = lever(data, rounding)
    return -data.pre[:, 1] + data.pre[:, 2] * x1


@dataclass(frozen=True, slots=True)
class Prediction:
    """Predicted post-impact velocities (n, 3) and the solver's regime codes (n,)."""

    post: npt.NDArray[np.float64]
    regime: npt.NDArray[np.int8]
    """Index into :data:`impactbench.REGIMES`; -1 where the solver refused the row."""


def predict(data: ImpactArrays, params: Params) -> Prediction:
    """Post-impact (u, v, omega) of every impact under ``params``."""
    if params.law == MIRROR:
        post = data.pre * np.array([1.0, -params.e, 1.0])
        return Prediction(post, np.full(len(data), -1, dtype=np.int8))
    x1, y1 = lever(data, params.rounding)
    r = solve_batch(
        m1=1.0, k1=params.k, x1=x1, y1=y1, u1=data.pre[:, 0], v1=data.pre[:, 1], w1=data.pre[:, 2],
        m2=math.inf, k2=1.0, e=params.e, mu=params.mu, mu_static=params.mu_static, law=params.law,
    )  # fmt: skip
    post = np.column_stack([r["u1"], r["v1"], r["w1"]])
    if params.tangential:
        stopped = (r["regime"] == REGIMES.index("sticking")) | (r["regime"] == REGIMES.index("reversal"))
        post = post + np.where(stopped[:, None], tangential_kick(data, params, x1, y1), 0.0)
    return Prediction(post, r["regime"])


def tangential_kick(
    data: ImpactArrays, params: Params, x1: npt.NDArray[np.float64], y1: npt.NDArray[np.float64]
) -> npt.NDArray[np.float64]:
    """Change (n, 3) of (u, v, omega) by the tangential impulse that moves the contact's slip by
    ``-params.tangential * S0`` (m = 1 kg, so the impulse is du; omega by its moment about the cg).

    The slip of the contact point is S = u + omega * y1 (the cg at (x1, y1) from the contact);
    a tangential impulse P on the block changes it by P (1 + y1**2 / k**2)."""
    s0 = data.pre[:, 0] + data.pre[:, 2] * y1
    impulse = -params.tangential * s0 / (1.0 + (y1 / params.k) ** 2)
    return np.column_stack([impulse, np.zeros_like(impulse), impulse * y1 / params.k**2])


@dataclass(frozen=True, slots=True)
class Errors:
    """Per-impact errors (n,) over C0: the total and its three components."""

    total: npt.NDArray[np.float64]
    components: npt.NDArray[np.float64]
    """(n, 3) |du|, |dv|, |d(omega)| * REACH over C0."""

    def summary(self) -> dict[str, float]:
        """Mean, median and p90 of the total error."""
        return {
            "mean": float(np.mean(self.total)),
            "median": float(np.median(self.total)),
            "p90": float(np.percentile(self.total, 90)),
        }

    def dominant(self) -> str:
        """The component with the largest mean: "u", "v" or "omega"."""
        return ("u", "v", "omega")[int(np.argmax(np.mean(self.components, axis=0)))]


def errors(data: ImpactArrays, post: npt.ArrayLike) -> Errors:
    """Errors of predicted post-impact velocities ``post`` (n, 3) against the measured ones.

    NaN predictions (a row the solver refused) count as an error of 1 (no better than nothing)."""
    predicted = np.asarray(post, dtype=np.float64).reshape(-1, 3)
    scale = np.abs(approach_speed(data))[:, None]
    diff = np.abs(predicted - data.post) * np.array([1.0, 1.0, REACH]) / scale
    total = np.sqrt(np.sum(diff**2, axis=1))
    bad = ~np.isfinite(total)
    total[bad] = 1.0
    diff[bad] = 1.0 / math.sqrt(3.0)
    return Errors(total, diff)


def regime_names(codes: npt.ArrayLike) -> list[str]:
    """Regime names of solver codes (-1: "none", the mirror baseline or a refused row)."""
    return [REGIMES[c] if c >= 0 else "none" for c in np.asarray(codes).tolist()]
