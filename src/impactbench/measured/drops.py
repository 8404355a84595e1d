"""First impacts of measured square drops: two ballistic arcs that meet at the impact.

A drop file ``traj_N.csv`` holds one row per frame (250 Hz) with columns
``x, z, th, vx, vz, vth``: the cg in the vertical plane (m; z up), the block's
angle (rad, unwrapped, counter-clockwise in x-z) and backward-difference
velocities. The velocities are only used to find the impact row; right at an
impact they are far off, so the states come from positions alone.

The first impact is at row ``j``, the first row with ``vz < 0`` whose next row
has ``vz > 0``. Rows ``j-5 .. j-1`` and ``j+1 .. j+5`` (row ``j`` is left out:
it is often already in or past the contact) are fitted as two ballistic arcs,
free flight under gravity, that share one configuration (x, z, theta) at the
impact time ``t*``. When a frame is missing at the impact the rows after it
are one frame later than their index says; both timings are fitted and the
better one kept (:attr:`MeasuredImpact.shift`).

World frame of a scene: the file's x is x, its z is y (up), angles and
angular velocities counter-clockwise, as in :mod:`impactbench.scene`.
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Iterable, Mapping
from dataclasses import asdict, dataclass, fields
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from ..scene import Box, Ground, Scene, SceneBody

__all__ = [
    "ARC_ROWS",
    "FRAME_RATE",
    "GRAVITY",
    "SIDE",
    "THETA_OFFSET",
    "Extraction",
    "MeasuredImpact",
    "Rejection",
    "corners",
    "extract",
    "extract_drop",
    "impact_scene",
    "load_extraction",
    "shipped_drops",
]

FRAME_RATE = 250.0
"""Frames per second of the drop files (free flights then give g of about 9.8 m/s**2)."""
GRAVITY = 9.81
"""Gravity of the ballistic arcs, m/s**2."""
SIDE = 0.06
"""Side of the square block, m."""
THETA_OFFSET = 0.0334
"""Added to the files' theta, rad: blocks at rest read theta mod pi/2 = -0.0334."""
ARC_ROWS = 5
"""Rows fitted on each side of the impact row."""
POSITION_NOISE = 5e-5
"""Tracking noise of x and z, m (rms residual of free flights is 2-4e-5 m)."""
ANGLE_NOISE = 1e-3
"""Tracking noise of theta, rad."""
MAX_CHI2 = 4.0
"""Largest chi-square per degree of freedom of an accepted two-arc fit."""
MIN_TILT = 0.39
"""Smallest angle between the block's lower faces and the ground at impact, rad:
flatter drops slap onto a face, a line contact."""
SECOND_CORNER_CLEARANCE = 5e-3
"""The second-lowest corner must be at least this much higher at impact, m."""
AFTER_CLEARANCE = 1e-3
"""No other corner may come within this of the contact height after impact, m."""
HEIGHT_TOLERANCE = 1.5e-3
"""Contact height within this of the median of all fitted drops, m."""


@dataclass(frozen=True, slots=True)
class MeasuredImpact:
    """One accepted first impact: the configuration at ``t*`` and the velocities
    either side of it (world frame: x right, y up; omega counter-clockwise)."""

    drop: int
    """N of the file ``traj_N.csv``."""
    row: int
    """Impact row j (0-based, first data row 0)."""
    shift: int
    """Frames missing at the impact (0 or 1): post-impact row i is at time (i + shift) / FRAME_RATE."""
    t_star: float
    """Impact time from the first row, s."""
    x: float
    """cg x at impact, m."""
    y: float
    """cg height at impact, m (the file's z)."""
    angle: float
    """Block angle at impact, rad, with :data:`THETA_OFFSET` added."""
    u_pre: float
    """cg velocity along x before impact, m/s."""
    v_pre: float
    """cg velocity along y before impact, m/s."""
    omega_pre: float
    """Angular velocity before impact, rad/s."""
    u_post: float
    v_post: float
    omega_post: float
    corner_x: float
    """Contact corner in the block's frame (+-SIDE/2), m."""
    corner_y: float
    contact_height: float
    """Height of the contact corner at impact, m (the ground's height in the file's frame)."""
    chi2: float
    """Chi-square per degree of freedom of the two-arc fit."""

    @property
    def pre(self) -> tuple[float, float, float]:
        """(u, v, omega) before impact."""
        return (self.u_pre, self.v_pre, self.omega_pre)

    @property
    def post(self) -> tuple[float, float, float]:
        """(u, v, omega) after impact."""
        return (self.u_post, self.v_post, self.omega_post)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready form."""
        return asdict(self)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> MeasuredImpact:
        """Read back :meth:`to_dict`'s form; ValueError naming a missing field."""
        names = [f.name for f in fields(cls)]
        missing = [n for n in names if n not in data]
        if missing:
            raise ValueError(f"impact: field {missing[0]!r} is required")
        values: dict[str, Any] = {n: int(data[n]) if n in ("drop", "row", "shift") else float(data[n]) for n in names}
        return cls(**values)


@dataclass(frozen=True, slots=True)
class Rejection:
    """A drop whose first impact was not accepted, and why."""

    drop: int
    reason: str
    """The rule it broke (the first word names the rule: fit, flat, second-corner, ...)."""


@dataclass(frozen=True, slots=True)
class Extraction:
    """The impacts accepted from a folder of drops and the drops rejected."""

    impacts: tuple[MeasuredImpact, ...]
    rejected: tuple[Rejection, ...]
    median_height: float
    """Median contact height over the drops that land on a corner with a good fit, m."""
    rest_height: float = math.nan
    """Median cg height of the drops that end at rest on a face, m: the ground is SIDE/2 below."""

    @property
    def corner_rounding(self) -> float:
        """Radius of the block's corners, m, measured from geometry alone (no velocities).

        A corner rounded with radius r, tilted phi from flat, touches
        r * (cos(phi) + sin(phi) - 1) higher than the sharp corner the contact
        heights are computed for; the ground is ``rest_height - SIDE / 2``.
        Least squares over the accepted impacts (NaN without impacts or rest)."""
        if not self.impacts or not math.isfinite(self.rest_height):
            return math.nan
        ground = self.rest_height - SIDE / 2.0
        tilt = np.array([_tilt(i.angle) for i in self.impacts])
        lift = np.cos(tilt) + np.sin(tilt) - 1.0
        depth = ground - np.array([i.contact_height for i in self.impacts])
        return float(np.dot(lift, depth) / np.dot(lift, lift))

    def counts(self) -> dict[str, int]:
        """Rejections per rule (the reason's first word)."""
        return dict(Counter(r.reason.split(":")[0] for r in self.rejected))

    def to_dict(self) -> dict[str, Any]:
        """The JSON form of ``measured extract --out``."""
        return {
            "frame_rate": FRAME_RATE,
            "side": SIDE,
            "theta_offset": THETA_OFFSET,
            "gravity": GRAVITY,
            "median_height": self.median_height,
            "rest_height": self.rest_height,
            "corner_rounding": self.corner_rounding,
            "accepted": len(self.impacts),
            "rejected_counts": self.counts(),
            "impacts": [i.to_dict() for i in self.impacts],
            "rejected": [asdict(r) for r in self.rejected],
        }


def load_extraction(data: Mapping[str, Any]) -> Extraction:
    """An :class:`Extraction` from its JSON form; ValueError naming what is wrong."""
    if not isinstance(data, Mapping) or not isinstance(data.get("impacts"), list):
        raise ValueError("impacts: a list of measured impacts is required (the output of measured extract)")
    impacts = tuple(MeasuredImpact.from_dict(i) for i in data["impacts"])
    rejected = tuple(Rejection(int(r["drop"]), str(r["reason"])) for r in data.get("rejected", []))
    return Extraction(
        impacts, rejected, float(data.get("median_height", math.nan)), float(data.get("rest_height", math.nan))
    )


def shipped_drops() -> Path:
    """The folder of the 250 square drops shipped with the package."""
    return Path(str(resources.files("impactbench") / "data" / "square-drops"))


def _rotation(angle: float) -> npt.NDArray[np.float64]:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s], [s, c]])


CORNERS = np.array([[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]]) * SIDE / 2.0
"""The block's corners in its own frame, m."""


def corners(x: float, y: float, angle: float) -> npt.NDArray[np.float64]:
    """World positions (4, 2) of the block's corners, m."""
    return np.array([x, y]) + CORNERS @ _rotation(angle).T


@dataclass(frozen=True, slots=True)
class _Arcs:
    t_star: float
    config: tuple[float, float, float]
    pre: tuple[float, float, float]
    post: tuple[float, float, float]
    chi2: float
    shift: int


_NOISE = np.array([POSITION_NOISE, POSITION_NOISE, ANGLE_NOISE])


def _fit_at(
    t_star: float, t: npt.NDArray[np.float64], after: npt.NDArray[np.bool_], q: npt.NDArray[np.float64]
) -> tuple[float, npt.NDArray[np.float64]]:
    """Chi-square and (3, 3) solution [q*, rate before, rate after] per coordinate of
    arcs meeting at ``t_star``; ``q`` (n, 3) has gravity's term already removed."""
    dt = t - t_star
    design = np.column_stack([np.ones_like(t), np.where(after, 0.0, dt), np.where(after, dt, 0.0)])
    solution, *_ = np.linalg.lstsq(design, q / _NOISE, rcond=None)
    residual = design @ solution - q / _NOISE
    return float(np.sum(residual**2)), solution * _NOISE


def _fit_arcs(rows: npt.NDArray[np.float64], j: int, shift: int) -> _Arcs:
    """The two-arc fit of rows j-5..j-1 and j+1..j+5 (columns x, z, theta) with the
    post-impact rows ``shift`` frames late; t* searched between rows j-1 and j+1+shift."""
    index = np.r_[j - ARC_ROWS : j, j + 1 : j + 1 + ARC_ROWS]
    after = index > j
    t = (index + np.where(after, shift, 0)) / FRAME_RATE
    q = rows[index][:, :3].copy()

    def chi2_at(t_star: float) -> tuple[float, npt.NDArray[np.float64]]:
        lifted = q.copy()
        lifted[:, 1] += 0.5 * GRAVITY * (t - t_star) ** 2
        return _fit_at(t_star, t, after, lifted)

    lo, hi = (j - 1) / FRAME_RATE, (j + 1 + shift) / FRAME_RATE
    grid = np.linspace(lo, hi, 81)
    values = [chi2_at(ts)[0] for ts in grid]
    k = int(np.argmin(values))
    from scipy.optimize import minimize_scalar

    best = minimize_scalar(
        lambda ts: chi2_at(ts)[0],
        bounds=(grid[max(k - 1, 0)], grid[min(k + 1, len(grid) - 1)]),
        method="bounded",
        options={"xatol": 1e-9},
    )
    t_star = float(best.x)
    chi2, solution = chi2_at(t_star)
    dof = q.size - 11  # t*, the configuration (3) and two rates per coordinate (6)
    return _Arcs(
        t_star=t_star,
        config=(float(solution[0, 0]), float(solution[0, 1]), float(solution[0, 2])),
        pre=(float(solution[1, 0]), float(solution[1, 1]), float(solution[1, 2])),
        post=(float(solution[2, 0]), float(solution[2, 1]), float(solution[2, 2])),
        chi2=chi2 / dof,
        shift=shift,
    )


def impact_row(vz: npt.NDArray[np.float64]) -> int | None:
    """First row j with vz[j] < 0 and vz[j + 1] > 0, or None."""
    hits = np.flatnonzero((vz[:-1] < 0.0) & (vz[1:] > 0.0))
    return int(hits[0]) if hits.size else None


def read_drop(path: Path) -> npt.NDArray[np.float64]:
    """Rows (n, 6) of a drop file: x, z, th (offset added), vx, vz, vth."""
    rows = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    if rows.shape[1] != 6:
        raise ValueError(f"{path}: expected 6 columns x, z, th, vx, vz, vth, got {rows.shape[1]}")
    rows[:, 2] += THETA_OFFSET
    return rows


REST_ROWS = 20
"""Final rows that must be still (theta within 2e-3 rad, z within 0.5 mm) for a drop to end at rest."""


def rest_height(rows: npt.NDArray[np.float64]) -> float | None:
    """cg height of a drop that ends at rest (its last :data:`REST_ROWS` rows still), m, else None."""
    tail = rows[-REST_ROWS:]
    if len(tail) < REST_ROWS or np.ptp(tail[:, 2]) > 2e-3 or np.ptp(tail[:, 1]) > 5e-4:
        return None
    return float(np.mean(tail[:, 1]))


def _tilt(angle: float) -> float:
    """Angle between the block's nearest face and the ground, rad (0 flat, pi/4 on a corner)."""
    folded = math.remainder(angle, math.pi / 2.0)
    return abs(folded)


@dataclass(frozen=True, slots=True)
class _Candidate:
    drop: int
    row: int
    arcs: _Arcs
    corner: int
    height: float


def _fit_drop(drop: int, rows: npt.NDArray[np.float64]) -> _Candidate | Rejection:
    """The better-timed two-arc fit of a drop's first impact, or why there is none."""
    j = impact_row(rows[:, 4])
    if j is None:
        return Rejection(drop, "no-impact: vz never turns from negative to positive")
    if j < ARC_ROWS or j + 1 + ARC_ROWS > len(rows):
        return Rejection(drop, f"edge: impact row {j} leaves fewer than {ARC_ROWS} rows on a side")
    arcs = min((_fit_arcs(rows, j, shift) for shift in (0, 1)), key=lambda a: a.chi2)
    points = corners(*arcs.config)
    corner = int(np.argmin(points[:, 1]))
    return _Candidate(drop, j, arcs, corner, float(points[corner, 1]))


def _corner_heights_after(c: _Candidate, rows: int) -> npt.NDArray[np.float64]:
    """Heights (rows, 4) of the corners along the post-impact arc, one row per frame."""
    x, y, angle = c.arcs.config
    u, v, w = c.arcs.post
    heights = []
    for n in range(1, rows + 1):
        s = n / FRAME_RATE
        heights.append(corners(x + u * s, y + v * s - 0.5 * GRAVITY * s * s, angle + w * s)[:, 1])
    return np.array(heights)


def _first_rules(c: _Candidate) -> Rejection | None:
    """The rules that need no other drop: not flat, and a good fit."""
    tilt = _tilt(c.arcs.config[2])
    if tilt < MIN_TILT:
        return Rejection(c.drop, f"flat: lands {tilt:.3f} rad from flat (< {MIN_TILT} rad), a face slap")
    if not c.arcs.chi2 <= MAX_CHI2:
        return Rejection(c.drop, f"fit: chi-square per degree of freedom {c.arcs.chi2:.3g} > {MAX_CHI2:g}")
    return None


def _judge(c: _Candidate, median_height: float) -> MeasuredImpact | Rejection:
    """Apply the acceptance rules to a fitted drop, in the order of the module's constants."""
    first = _first_rules(c)
    if first is not None:
        return first
    arcs = c.arcs
    x, y, angle = arcs.config
    heights = np.sort(corners(x, y, angle)[:, 1])
    if heights[1] - heights[0] < SECOND_CORNER_CLEARANCE:
        return Rejection(
            c.drop, f"second-corner: next corner {1e3 * (heights[1] - heights[0]):.2f} mm above the contact (< 5 mm)"
        )
    if abs(c.height - median_height) > HEIGHT_TOLERANCE:
        return Rejection(
            c.drop, f"height: contact {1e3 * (c.height - median_height):+.2f} mm from the median (> 1.5 mm)"
        )
    after = _corner_heights_after(c, ARC_ROWS)
    others = np.delete(after, c.corner, axis=1)
    if np.min(others) < c.height + AFTER_CLEARANCE:
        return Rejection(c.drop, "other-corner: another corner comes within 1 mm of the ground after impact")
    corner = CORNERS[c.corner]
    r = _rotation(angle) @ corner
    u, v, w = arcs.post
    if not v + w * r[0] > 0.0:
        return Rejection(c.drop, "no-separation: the contact corner does not leave the ground after impact")
    up, vp, wp = arcs.pre
    if not vp + wp * r[0] < 0.0:
        return Rejection(c.drop, "not-approaching: the contact corner is not moving down before impact")
    return MeasuredImpact(
        drop=c.drop, row=c.row, shift=arcs.shift, t_star=arcs.t_star, x=x, y=y, angle=angle,
        u_pre=up, v_pre=vp, omega_pre=wp, u_post=u, v_post=v, omega_post=w,
        corner_x=float(corner[0]), corner_y=float(corner[1]), contact_height=c.height, chi2=arcs.chi2,
    )  # fmt: skip


def _drop_number(path: Path) -> int:
    stem = path.stem
    if not stem.startswith("traj_") or not stem[5:].isdigit():
        raise ValueError(f"{path}: drop files are named traj_N.csv")
    return int(stem[5:])


def extract_drop(path: str | Path, *, median_height: float = 0.0) -> MeasuredImpact | Rejection:
    """The first impact of one drop file, judged against ``median_height`` (m)."""
    path = Path(path)
    candidate = _fit_drop(_drop_number(path), read_drop(path))
    return candidate if isinstance(candidate, Rejection) else _judge(candidate, median_height)


def extract(folder: str | Path | None = None, *, drops: Iterable[int] | None = None) -> Extraction:
    """Every drop file ``traj_N.csv`` of ``folder`` (default: the shipped drops), or only
    the numbers in ``drops``: the accepted first impacts, by drop number, and the rejections."""
    root = shipped_drops() if folder is None else Path(folder)
    paths = sorted(root.glob("traj_*.csv"), key=_drop_number)
    if drops is not None:
        wanted = set(drops)
        paths = [p for p in paths if _drop_number(p) in wanted]
    if not paths:
        raise ValueError(f"{root}: no drop files traj_N.csv")
    tables = [read_drop(p) for p in paths]
    fitted = [_fit_drop(_drop_number(p), rows) for p, rows in zip(paths, tables)]
    rests = [h for h in map(rest_height, tables) if h is not None]
    good = [c.height for c in fitted if isinstance(c, _Candidate) and _first_rules(c) is None]
    median = float(np.median(good)) if good else math.nan
    judged = [c if isinstance(c, Rejection) else _judge(c, median) for c in fitted]
    return Extraction(
        impacts=tuple(i for i in judged if isinstance(i, MeasuredImpact)),
        rejected=tuple(r for r in judged if isinstance(r, Rejection)),
        median_height=median,
        rest_height=float(np.median(rests)) if rests else math.nan,
    )


def impact_scene(
    impact: MeasuredImpact, *, e: float, mu: float, mu_static: float | None = None, k: float | None = None
) -> Scene:
    """The impact as a scene: the block (radius of gyration ``k``, default the uniform
    square's, k**2 = SIDE**2 / 6; 1 kg: mass cancels out of the velocities) with its
    sharp contact corner on the ground y = 0, no gravity."""
    lowered = impact.y - impact.contact_height
    return Scene(
        name=f"square-drop-{impact.drop}",
        bodies=(
            SceneBody(
                Box(SIDE, SIDE),
                mass=1.0,
                position=(impact.x, lowered),
                angle=impact.angle,
                velocity=(impact.u_pre, impact.v_pre),
                omega=impact.omega_pre,
                k=SIDE / math.sqrt(6.0) if k is None else k,
            ),
            SceneBody(Ground()),
        ),
        e=e,
        mu=mu,
        mu_static=mu_static,
        tags=("measured",),
    )
