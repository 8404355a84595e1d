"""Where 3-D slip that starts out of plane stops and resumes (reversal): a parameter search.

Run ``python benchmarks/reversal3d_search.py [--corners N] [--seed S]``. Slip stops only
along an attracting converging ray of :func:`impactbench.spatial.slip_rays` (its
docstring has the argument), and it resumes rather than sticks where
|W_tt^-1 W_tn| > mu_static. The script counts, over random box corners (uniform
random orientation, edges 0.05-0.4 m, mu 0.05-0.6) and over capsules (0.6 m, radius
0.03 m) tilted in the x-z plane (tilt 2-60 deg, mu 0.05-0.6), the contacts that cannot
stick, those of them with an attracting converging ray, and, for those, how often
slip started 0.3 rad off that ray at 0.05 and 0.15 m/s (approach 1 m/s, e = 0.5,
mu_static = mu, Poisson) reverses. Nothing here runs in the test suite.
"""

from __future__ import annotations

import argparse
import math
from dataclasses import dataclass

import numpy as np

from impactbench import scene3d as s3
from impactbench import spatial as sp


@dataclass
class Tally:
    contacts: int = 0
    cannot_stick: int = 0
    attracting: int = 0
    runs: int = 0
    reversals: int = 0

    def line(self, name: str) -> str:
        return (
            f"{name:9} contacts {self.contacts:5}  cannot stick {self.cannot_stick:5}  "
            f"with an attracting converging ray {self.attracting:4}  out-of-plane runs {self.runs:4}  "
            f"reversals {self.reversals:4}"
        )


def contact_mobility(body: s3.Body3D) -> np.ndarray | None:
    """W (1/kg) of the body's lowest point on the ground in the contact frame (t1, t2, n),
    or None when it touches along a line or face."""
    try:
        scene = s3.Scene3D("search", (s3.placed_on_ground(body), s3.Body3D(s3.Ground())), e=0.5, mu=0.3)
        where = s3.contact(scene)
    except ValueError:
        return None
    basis = np.array([*s3.tangent_basis(where.normal), where.normal])
    W: np.ndarray = basis @ s3.inverse_inertia(scene, where) @ basis.T
    return W


def tally(t: Tally, W: np.ndarray, mu: float) -> None:
    t.contacts += 1
    if np.linalg.norm(np.linalg.solve(W[:2, :2], W[:2, 2])) <= mu:
        return
    t.cannot_stick += 1
    rays = [r.direction for r in sp.slip_rays(W, mu) if not r.diverging and r.attracting]
    if not rays:
        return
    t.attracting += 1
    phi = math.atan2(rays[0][1], rays[0][0])
    for speed in (0.05, 0.15):
        v0 = np.array([speed * math.cos(phi + 0.3), speed * math.sin(phi + 0.3), -1.0])
        if sp.classify(W, v0)[0] < 3:
            continue
        t.runs += 1
        t.reversals += sp.solve_contact(W, v0, e=0.5, mu=mu).regime == "reversal"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--corners", type=int, default=1000, help="random box corners (default 1000)")
    parser.add_argument("--seed", type=int, default=1)
    args = parser.parse_args()
    rng = np.random.default_rng(args.seed)
    corners, capsules = Tally(), Tally()
    for _ in range(args.corners):
        q = rng.normal(size=4)
        q /= np.linalg.norm(q)
        mu = float(rng.uniform(0.05, 0.6))
        box = s3.Body3D(
            s3.Box(tuple(map(float, rng.uniform(0.05, 0.4, size=3)))), 1.0, orientation=tuple(map(float, q))
        )
        W = contact_mobility(box)
        if W is not None:
            tally(corners, W, mu)
    for tilt in np.radians(np.arange(2.0, 61.0, 2.0)):
        for mu in np.arange(0.05, 0.61, 0.05):
            orientation = (math.cos(tilt / 2), 0.0, math.sin(tilt / 2), 0.0)
            W = contact_mobility(s3.Body3D(s3.Capsule(0.6, 0.03), 1.0, orientation=orientation))
            if W is not None:
                tally(capsules, W, float(mu))
    print(corners.line("corners"))
    print(capsules.line("capsules"))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
