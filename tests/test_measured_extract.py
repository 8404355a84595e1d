"""Extraction of first impacts: synthetic two-arc drops with known answers, and shipped drops."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from impactbench.measured import drops as X
from impactbench.scene import contact

FRAMES = 40


def write_drop(
    path: Path,
    *,
    config: tuple[float, float, float],
    pre: tuple[float, float, float],
    post: tuple[float, float, float],
    j: int = 20,
    shift: int = 0,
    t_frac: float = 0.4,
    noise: tuple[float, float] = (0.0, 0.0),
    seed: int = 0,
) -> float:
    """A drop file made of two ballistic arcs meeting at t* = (j - 1 + t_frac) / 250 s,
    row j at the impact configuration, post-impact rows ``shift`` frames late, with
    Gaussian tracking noise of ``noise`` = (m on x and z, rad on theta); returns t*."""
    t_star = (j - 1 + t_frac) / X.FRAME_RATE
    rows = []
    for i in range(FRAMES):
        t = (i + (shift if i > j else 0)) / X.FRAME_RATE
        s = 0.0 if i == j else t - t_star
        u, v, w = pre if i < j else post
        x0, y0, a0 = config
        rows.append([x0 + u * s, y0 + v * s - 0.5 * X.GRAVITY * s * s, a0 + w * s - X.THETA_OFFSET])
    q = np.array(rows)
    rng = np.random.default_rng(seed)
    q += rng.normal(0.0, 1.0, q.shape) * [noise[0], noise[0], noise[1]]
    velocity = np.vstack([q[:1] * 0, np.diff(q, axis=0) * X.FRAME_RATE])  # backward differences
    table = np.hstack([q, velocity])
    header = "x,z,th,vx,vz,vth"
    np.savetxt(path, table, delimiter=",", header=header, comments="")
    return t_star


CONFIG = (0.1, 0.0, 0.6)
"""cg at (0.1, 0.0) m, tilted 0.6 rad: the lowest corner is below the cg by 0.03*(cos + sin) of the tilt."""
PRE = (0.3, -2.0, 1.0)
POST = (0.1, 0.9, -6.0)


def _lowest_height() -> float:
    return float(np.min(X.corners(*CONFIG)[:, 1]))


@pytest.mark.parametrize("shift", [0, 1])
def test_two_exact_arcs_are_recovered_with_their_missing_frame(tmp_path: Path, shift: int) -> None:
    """Exact arcs (no noise): the fit recovers t*, the configuration, both velocities and the shift."""
    t_star = write_drop(tmp_path / "traj_7.csv", config=CONFIG, pre=PRE, post=POST, shift=shift)
    result = X.extract(tmp_path)
    assert not result.rejected, result.rejected
    (impact,) = result.impacts
    assert impact.drop == 7 and impact.row == 20 and impact.shift == shift
    assert impact.t_star == pytest.approx(t_star, abs=1e-7)
    assert (impact.x, impact.y, impact.angle) == pytest.approx(CONFIG, abs=1e-6)
    assert impact.pre == pytest.approx(PRE, abs=1e-4)
    assert impact.post == pytest.approx(POST, abs=1e-4)
    assert impact.chi2 == pytest.approx(0.0, abs=1e-6)
    # The contact corner is the lowest corner of the configuration (closed form in CONFIG's note).
    expected = CONFIG[1] - 0.03 * (math.cos(0.6) + math.sin(0.6))
    assert impact.contact_height == pytest.approx(expected, abs=1e-6) == pytest.approx(_lowest_height())


def test_a_flat_landing_is_rejected_with_its_reason(tmp_path: Path) -> None:
    write_drop(tmp_path / "traj_3.csv", config=(0.0, 0.0, 0.2), pre=PRE, post=POST)
    result = X.extract(tmp_path)
    assert not result.impacts
    assert result.rejected[0].drop == 3
    assert result.rejected[0].reason.startswith("flat: lands 0.200 rad from flat")


def test_a_corner_that_does_not_leave_the_ground_is_rejected(tmp_path: Path) -> None:
    """The cg rises at 0.05 m/s but the spin carries the contact corner down at 0.05 m/s:
    its upward speed is v + omega * r_x (r the corner from the cg)."""
    points = X.corners(*CONFIG)
    r_x = points[np.argmin(points[:, 1]), 0] - CONFIG[0]
    write_drop(tmp_path / "traj_4.csv", config=CONFIG, pre=PRE, post=(0.1, 0.05, -0.1 / r_x))
    (rejection,) = X.extract(tmp_path).rejected
    assert rejection.reason.startswith("no-separation")


def test_the_scene_puts_the_contact_corner_on_the_ground(tmp_path: Path) -> None:
    write_drop(tmp_path / "traj_7.csv", config=CONFIG, pre=PRE, post=POST)
    (impact,) = X.extract(tmp_path).impacts
    scene = X.impact_scene(impact, e=0.5, mu=0.1)
    where = contact(scene)
    assert where.gap == pytest.approx(0.0, abs=1e-12)
    assert scene.bodies[0].k == pytest.approx(X.SIDE / math.sqrt(6.0))
    assert where.point[0] == pytest.approx(X.corners(*CONFIG)[np.argmin(X.corners(*CONFIG)[:, 1]), 0])


def test_the_shipped_drops_and_their_licence_are_installed() -> None:
    folder = X.shipped_drops()
    assert len(list(folder.glob("traj_*.csv"))) == 250
    assert "BSD 3-Clause" in (folder / "LICENSE").read_text()
    assert (folder / "README.md").exists()


SHIPPED = (1, 2, 4, 6, 7, 8, 11, 14)


def test_shipped_drops_known_rows_and_rejections() -> None:
    """References read off the files: traj_1's vz column turns positive between rows 13
    (vz -2.1154) and 14 (vz +0.96783), and its theta near the impact, about -0.13 rad
    (+0.0334), is 0.1 rad from flat: a face slap."""
    result = X.extract(drops=SHIPPED)
    rejected = {r.drop: r.reason for r in result.rejected}
    assert rejected[1].startswith("flat")
    rows = X.read_drop(X.shipped_drops() / "traj_1.csv")
    assert X.impact_row(rows[:, 4]) == 13


def test_shipped_accepted_drops_agree_with_straight_line_fits_of_each_side() -> None:
    """An independent estimate of the velocities: least-squares lines through x and theta of
    rows j-5..j-1 and j+1..j+5 (their slopes do not depend on t* or the missing frame), and
    parabolas with g fixed through z; agreement to the tracking noise over 16 ms."""
    result = X.extract(drops=SHIPPED)
    assert len(result.impacts) >= 3
    for impact in result.impacts:
        rows = X.read_drop(X.shipped_drops() / f"traj_{impact.drop}.csv")
        j = impact.row
        for side, index, offset in (("pre", np.arange(j - 5, j), 0), ("post", np.arange(j + 1, j + 6), impact.shift)):
            t = (index + offset) / X.FRAME_RATE
            u = np.polyfit(t, rows[index, 0], 1)[0]
            w = np.polyfit(t, rows[index, 2], 1)[0]
            z = rows[index, 1] + 0.5 * X.GRAVITY * (t - impact.t_star) ** 2
            v = np.polyfit(t - impact.t_star, z, 1)[0]
            got = impact.pre if side == "pre" else impact.post
            assert got[0] == pytest.approx(u, abs=0.02), (impact.drop, side)
            assert got[1] == pytest.approx(v, abs=0.02), (impact.drop, side)
            assert got[2] == pytest.approx(w, abs=0.5), (impact.drop, side)
        assert abs(impact.contact_height - result.median_height) <= X.HEIGHT_TOLERANCE


def test_corner_rounding_is_measured_from_rest_and_contact_heights(tmp_path: Path) -> None:
    """Closed form: a corner rounded with radius r touches r * (cos(phi) + sin(phi) - 1) above
    the sharp corner. Drops whose sharp-corner contact sits that far below a ground 1 mm
    below (rest height - SIDE / 2), at two tilts, give back r = 8 mm."""
    r, ground = 8e-3, -1e-3
    for n, tilt in ((1, 0.5), (2, 0.7)):
        lift = r * (math.cos(tilt) + math.sin(tilt) - 1.0)
        drop_y = ground - lift + 0.03 * (math.cos(tilt) + math.sin(tilt))  # cg above the sharp corner
        write_drop(tmp_path / f"traj_{n}.csv", config=(0.0, drop_y, tilt), pre=PRE, post=POST)
    rest = np.zeros((X.REST_ROWS + 5, 6))
    rest[:, 1] = ground + X.SIDE / 2
    rest[:, 2] = -X.THETA_OFFSET
    rest[:5, 4] = [-1.0, 1.0, -1.0, 1.0, -1.0]
    np.savetxt(tmp_path / "traj_3.csv", rest, delimiter=",", header="x,z,th,vx,vz,vth", comments="")
    result = X.extract(tmp_path)
    assert len(result.impacts) == 2
    assert result.rest_height == pytest.approx(ground + X.SIDE / 2, abs=1e-12)
    assert result.corner_rounding == pytest.approx(r, rel=1e-6)
    again = X.load_extraction(result.to_dict())
    assert again.corner_rounding == pytest.approx(r, rel=1e-6)
