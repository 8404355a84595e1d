"""Reference values of tier 3 (general 3-D impacts), computed once at 30 digits with mpmath.

Run: ``.venv/bin/python benchmarks/precompute_spatial.py`` (about 6 minutes a case
that stops, the ln|v_t| integration most of it; ``--fresh`` recomputes every case,
else a case whose stored inputs are unchanged keeps its stored reference);
it writes ``tests/data/spatial_reference.json``, which the tests read. As in
SciPy's ``_precompute`` scripts, nothing here runs in the test suite.

Each case is an impact in the contact frame: W (1/kg) and v0 (m/s) are taken
from a 3-D scene by the double-precision geometry and stored as exact
decimal strings, so the test feeds the solver the very same numbers. The
solution is independent of :mod:`impactbench.spatial`'s integrator: Keller's
equations are integrated by mpmath's Taylor-series ``odefun`` at 30 digits,
in the normal impulse p while slip is fast and in tau = -ln|v_t| near a stop
(where the equations in p are singular), events located by ``findroot`` on
the dense solution; after a stop the rest is closed form: stuck, or sliding
along the invariant ray (found by ``findroot`` at 30 digits) for the two
reversal cases, whose slip starts out of every plane that W maps into itself.
"""

from __future__ import annotations

import json
import math
import sys
import time
from pathlib import Path
from typing import Any

import mpmath as mp
import numpy as np

from impactbench import scene3d as s3
from impactbench import spatial as sp
from impactbench.spatial import solve_scene

mp.mp.dps = 30
OUT = Path(__file__).resolve().parent.parent / "tests" / "data" / "spatial_reference.json"


def corner_scene(name: str, q: tuple[float, ...], velocity, omega, *, mu: float, e: float, size=(0.2, 0.15, 0.1)):
    """A box of 1.7 kg on one corner, lifted so that the corner touches the ground."""
    q_ = np.asarray(q) / np.linalg.norm(q)
    body = s3.Body3D(s3.Box(size), mass=1.7, orientation=tuple(map(float, q_)), velocity=velocity, omega=omega)
    body = s3.placed_on_ground(body)
    return s3.Scene3D(name, (body, s3.Body3D(s3.Ground())), e=e, mu=mu)


def tilted_capsule(name: str, tilt: float, velocity, *, mu: float, e: float):
    """A capsule of 1.3 kg (0.6 m between its end centres, radius 0.03 m) tilted by ``tilt``
    rad about world y, its lower end touching the ground, not spinning."""
    half = 0.5 * tilt
    body = s3.Body3D(
        s3.Capsule(0.6, 0.03), mass=1.3, orientation=(math.cos(half), 0.0, math.sin(half), 0.0), velocity=velocity
    )
    return s3.Scene3D(name, (s3.placed_on_ground(body), s3.Body3D(s3.Ground())), e=e, mu=mu)


CASES: list[tuple[str, Any, str]] = [
    (
        "corner-slide-poisson",
        corner_scene("c1", (0.9, 0.3, 0.2, 0.1), (0.5, 0.3, -1.0), (0.2, -0.4, 0.3), mu=0.3, e=0.5),
        "poisson",
    ),
    (
        "corner-slide-stronge",
        corner_scene("c1", (0.9, 0.3, 0.2, 0.1), (0.5, 0.3, -1.0), (0.2, -0.4, 0.3), mu=0.3, e=0.5),
        "stronge",
    ),
    (
        "corner-slide-newton",
        corner_scene("c1", (0.9, 0.3, 0.2, 0.1), (0.5, 0.3, -1.0), (0.2, -0.4, 0.3), mu=0.1, e=0.7),
        "newton",
    ),
    (
        "corner-stick-poisson",
        corner_scene("c1", (0.9, 0.3, 0.2, 0.1), (0.5, 0.3, -1.0), (0.2, -0.4, 0.3), mu=1.0, e=0.5),
        "poisson",
    ),
    (
        "corner-stick-stronge",
        corner_scene("c2", (0.8, -0.2, 0.4, 0.3), (-0.3, 0.4, -1.5), (1.0, 0.5, -0.2), mu=0.8, e=0.6),
        "stronge",
    ),
    (
        # slip across the symmetry plane (v_t2 = 0.06 m/s) converges onto the in-plane ray
        # opposite W_tn, stops, and resumes along the invariant ray: |W_tt^-1 W_tn| 0.678 > mu
        "capsule-reversal-out-of-plane",
        tilted_capsule("c3", math.radians(15.0), (-0.1, 0.06, -1.0), mu=0.3, e=0.5),
        "poisson",
    ),
    (
        # no symmetry plane: slip 0.75 rad off the attracting converging ray stops on it
        "corner-reversal-out-of-plane",
        corner_scene(
            "c4",
            (-0.178, -0.206, -0.273, 0.922),
            (0.08, 0.05, -1.0),
            (0.0, 0.0, 0.0),
            mu=0.588,
            e=0.5,
            size=(0.34, 0.064, 0.09),
        ),
        "poisson",
    ),
]


class Keller:
    """Keller's equations at 30 digits for one impact (contact frame)."""

    def __init__(self, W: list[list[str]], v0: list[str], e: float, mu: float, mu_s: float, law: str) -> None:
        self.W = mp.matrix([[mp.mpf(x) for x in row] for row in W])
        self.v0 = [mp.mpf(x) for x in v0]
        self.e, self.mu, self.mu_s, self.law = mp.mpf(e), mp.mpf(mu), mp.mpf(mu_s), law
        Wtt = mp.matrix([[self.W[0, 0], self.W[0, 1]], [self.W[1, 0], self.W[1, 1]]])
        self.Wtt_inv = Wtt**-1
        self.Wtn = [self.W[0, 2], self.W[1, 2]]

    def g(self, s):
        W, mu = self.W, self.mu
        return [self.Wtn[i] - mu * (W[i, 0] * s[0] + W[i, 1] * s[1]) for i in range(2)]

    def Pt(self, vt, p):
        d = [vt[i] - self.v0[i] - self.Wtn[i] * p for i in range(2)]
        return [self.Wtt_inv[i, 0] * d[0] + self.Wtt_inv[i, 1] * d[1] for i in range(2)]

    def vn(self, vt, p):
        P = self.Pt(vt, p)
        return self.v0[2] + self.W[2, 0] * P[0] + self.W[2, 1] * P[1] + self.W[2, 2] * p

    def rhs_p(self, p, y):
        r = mp.sqrt(y[0] ** 2 + y[1] ** 2)
        g = self.g([y[0] / r, y[1] / r])
        return [g[0], g[1], self.vn(y[:2], p)]

    def rhs_tau(self, tau, y):  # y = (phi, p, work); u = -tau = ln|v_t|
        s = [mp.cos(y[0]), mp.sin(y[0])]
        g = self.g(s)
        along, across = s[0] * g[0] + s[1] * g[1], s[0] * g[1] - s[1] * g[0]
        r = mp.exp(-tau)
        dp = -r / along  # dp/dtau = -dp/du
        return [-across / along, dp, self.vn([r * s[0], r * s[1]], y[1]) * dp]


def solve_reference(case: dict[str, Any]) -> dict[str, Any]:
    """Slide in p (then in tau near a stop) at 30 digits; the laws' end by findroot; a stop closed form."""
    k = Keller(case["W"], case["v0"], case["e"], case["mu"], case["mu_static"], case["law"])
    speed = mp.sqrt(sum(x * x for x in k.v0))
    sol = mp.odefun(k.rhs_p, 0, [k.v0[0], k.v0[1], mp.mpf(0)])

    def vn_at(p):
        y = sol(p)
        return k.vn(y[:2], p)

    def r_at(p):
        y = sol(p)
        return mp.sqrt(y[0] ** 2 + y[1] ** 2)

    # Bracket events on a grid of p (the problems are scaled to p ~ 1 N s).
    grid = [mp.mpf(i) / 200 for i in range(1, 2001)]
    p_c = p_switch = None
    last = mp.mpf(0)
    for p in grid:
        if r_at(p) < mp.mpf("0.05") * speed:
            p_switch = mp.findroot(lambda x: r_at(x) - mp.mpf("0.05") * speed, (last, p), solver="anderson")
            break
        if p_c is None and vn_at(p) > 0:
            p_c = mp.findroot(vn_at, (last, p), solver="anderson")
        if p_c is not None and _ended(k, sol, p, p_c):
            return _slid_to_end(k, sol, last, p, p_c)
        last = p
    assert p_switch is not None, "no end and no stop within p = 10 N s"
    assert p_c is None, "reference cases stop before compression ends"
    y = sol(p_switch)
    phi0 = mp.atan2(y[1], y[0])
    tau0 = -mp.log(mp.sqrt(y[0] ** 2 + y[1] ** 2))
    slow = mp.odefun(k.rhs_tau, tau0, [phi0, p_switch, y[2]])
    tau_end = tau0 + 75  # |v_t| down by e**-75 ~ 4e-33
    phi, p_stop, work = slow(tau_end)
    s = [mp.cos(phi), mp.sin(phi)]
    g = k.g(s)
    p_stop -= mp.exp(-tau_end) / (s[0] * g[0] + s[1] * g[1])
    assert vn_at(p_switch) < 0 and k.vn([0, 0], p_stop) < 0, "reference cases stop in compression"
    return _after_stop(k, p_stop, work)


def _ended(k: Keller, sol, p, p_c) -> bool:
    y = sol(p)
    vn = k.vn(y[:2], p)
    if k.law == "poisson":
        return p >= (1 + k.e) * p_c
    if k.law == "newton":
        return vn >= -k.e * k.v0[2]
    return y[2] >= (1 - k.e**2) * sol(p_c)[2]


def _slid_to_end(k: Keller, sol, lo, hi, p_c) -> dict[str, Any]:
    if k.law == "poisson":
        p_end = (1 + k.e) * p_c
    elif k.law == "newton":
        p_end = mp.findroot(lambda x: k.vn(sol(x)[:2], x) + k.e * k.v0[2], (lo, hi), solver="anderson")
    else:
        target = (1 - k.e**2) * sol(p_c)[2]
        p_end = mp.findroot(lambda x: sol(x)[2] - target, (lo, hi), solver="anderson")
    y = sol(p_end)
    return _result(k, [*k.Pt(y[:2], p_end), p_end], "sliding", p_c, None)


def _invariant_ray(k: Keller) -> list[Any]:
    """The unit s with W_tn - mu W_tt s = lambda s, lambda > 0, at 30 digits (from the float guess)."""
    W = np.array([[float(k.W[i, j]) for j in range(3)] for i in range(3)])
    guess = sp.invariant_ray(W, float(k.mu))

    def across(phi):
        s = [mp.cos(phi), mp.sin(phi)]
        g = k.g(s)
        return s[0] * g[1] - s[1] * g[0]

    phi = mp.findroot(across, mp.atan2(guess[1], guess[0]))
    s = [mp.cos(phi), mp.sin(phi)]
    g = k.g(s)
    assert s[0] * g[0] + s[1] * g[1] > 0, "the ray found is not a diverging one"
    return s


def _after_stop(k: Keller, p_stop, work) -> dict[str, Any]:
    rate = [-(k.Wtt_inv[i, 0] * k.Wtn[0] + k.Wtt_inv[i, 1] * k.Wtn[1]) for i in range(2)]
    regime = "sticking"
    if mp.sqrt(rate[0] ** 2 + rate[1] ** 2) > k.mu_s:  # cannot stick: slide along the invariant ray
        regime, rate = "reversal", [-k.mu * c for c in _invariant_ray(k)]
    P0 = k.Pt([0, 0], p_stop)
    vn0 = k.vn([0, 0], p_stop)
    kappa = k.W[2, 2] + k.W[2, 0] * rate[0] + k.W[2, 1] * rate[1]
    p_c = p_stop - vn0 / kappa
    work_c = work - vn0**2 / (2 * kappa)
    if k.law == "poisson":
        p_end = (1 + k.e) * p_c
    elif k.law == "newton":
        p_end = p_c - k.e * k.v0[2] / kappa
    else:
        p_end = p_c + mp.sqrt(2 * (-(k.e**2) * work_c) / kappa)
    impulse = [P0[i] + rate[i] * (p_end - p_stop) for i in range(2)] + [p_end]
    return _result(k, impulse, regime, p_c, p_stop)


def _result(k: Keller, impulse, regime: str, p_c, p_stop) -> dict[str, Any]:
    P = mp.matrix(impulse)
    v0 = mp.matrix(k.v0)
    loss = -((v0.T * P)[0] + (P.T * k.W * P)[0] / 2)
    return {
        "impulse": [mp.nstr(x, 30) for x in impulse],
        "regime": regime,
        "p_compression": mp.nstr(p_c, 30),
        "p_stick": None if p_stop is None else mp.nstr(p_stop, 30),
        "energy_loss": mp.nstr(loss, 30),
    }


def main() -> int:
    fresh = "--fresh" in sys.argv[1:]
    stored = {} if fresh or not OUT.exists() else {c["name"]: c for c in json.loads(OUT.read_text())["cases"]}
    cases = []
    for name, scene, law in CASES:
        float_answer = solve_scene(scene, law=law)  # only to take W and v0 in the contact frame
        case = {
            "name": name,
            "W": [[repr(float(x)) for x in row] for row in float_answer.W],
            "v0": [repr(float(x)) for x in float_answer.basis @ s3.contact_velocity(scene, float_answer.contact)],
            "e": scene.e,
            "mu": scene.mu,
            "mu_static": scene.mu if scene.mu_static is None else scene.mu_static,
            "law": law,
        }
        old = stored.get(name)
        if old is not None and {k: old[k] for k in case} == case:
            print(f"{name}: inputs unchanged, stored reference kept", file=sys.stderr)
            cases.append(old)
            continue
        start = time.perf_counter()
        case["reference"] = solve_reference(case)
        print(f"{name}: {case['reference']['regime']}, {time.perf_counter() - start:.1f} s", file=sys.stderr)
        cases.append(case)
    document = {
        "source": "benchmarks/precompute_spatial.py: Keller's equations by mpmath odefun (Taylor series) at 30 digits",
        "digits": 30,
        "cases": cases,
    }
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(json.dumps(document, indent=1) + "\n")
    print(f"wrote {OUT} ({len(cases)} cases)", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
