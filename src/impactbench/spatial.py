"""The exact single-point impact in 3-D with Coulomb friction (Keller's method).

The normal impulse ``p`` (N s) is the time-like variable. In the contact frame
(t1, t2, n) of :func:`impactbench.scene3d.tangent_basis`, the relative contact
velocity ``v`` (body 1 minus body 2, m/s) obeys ``dv/dp = W (n - mu s)`` while
the contact slides, ``s = v_t/|v_t|`` the unit slip direction and ``W`` the
3x3 inverse inertia at the contact point (1/kg). Slip may stop: it then
sticks when ``|W_tt^-1 W_tn| <= mu_static`` (the 3-D form of Routh's
condition) and otherwise resumes along the invariant ray, the one direction
``s`` with ``W_tn - mu W_tt s = lambda s``, ``lambda > 0``. After a stick,
and along that ray, ``dP/dp`` is constant and the rest is closed form.

Three tiers, chosen by :func:`classify`:

1. ``W_tn = 0`` and ``W_tt`` isotropic (a sphere on the ground, two uniform
   spheres): the slip direction cannot turn; Routh's planar solution along it.
2. A plane through the normal and the initial slip that ``W`` maps into
   itself (a symmetry plane): the planar problem in that plane.
3. Otherwise: an event-driven integration in ``p`` (SciPy's DOP853) with
   events for the end of compression, the law's end of restitution and slip
   approaching stick; near stick the variable becomes ``u = ln|v_t|``, in which
   the equations stay regular (``dp/du = |v_t| / (s . dv_t/dp)``).

Laws: ``poisson`` (restitution impulse = e x compression impulse), ``newton``
(final normal velocity = -e x initial), ``stronge`` (restitution work of the
normal impulse = e**2 x compression work). Regimes: ``sliding`` (slip never
stops), ``sticking`` (it stops and holds, or never starts), ``reversal`` (it
stops and resumes along the invariant ray). Slip that starts out of every
plane W maps into itself stops only on an attracting converging ray
(:func:`slip_rays` gives the argument): never when W_tt is isotropic, and
for some anisotropic contacts (a tilted capsule slipping across its plane, a
box corner), which then reverse in 3-D.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
import numpy.typing as npt
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

from . import scene3d as s3
from .body import Body
from .routh import Outcome
from .routh import solve as solve_planar

__all__ = [
    "LAWS_3D",
    "ContactSolution",
    "SlipRay",
    "SpatialOutcome",
    "classify",
    "invariant_ray",
    "slip_rays",
    "solve_contact",
    "solve_scene",
]

LAWS_3D = ("poisson", "newton", "stronge")
Law3D = Literal["poisson", "newton", "stronge"]
Array = npt.NDArray[np.float64]

_TIER_TOLERANCE = 1e-12
"""Relative size (of |W|) below which an entry of W counts as zero when choosing a tier."""
_RTOL = 1e-13
"""DOP853's relative tolerance in tier 3."""
_SWITCH = 1e-2
"""Slip speed, as a fraction of the approach speed |v0|, below which tier 3 integrates in ln|v_t|."""
_SLOWING = 1e-3
"""ln|v_t| is used while slip slows: s . dv_t/dp < -_SLOWING |dv_t/dp| (twice that to re-enter)."""
_MAX_PHASES = 200
"""Most integration phases (p, ln|v_t|, events) tier 3 runs before it gives up."""
_STICK_DEPTH = 60.0
"""How far down in ln|v_t| tier 3 follows the slip before calling it stuck (e**-60 ~ 1e-26)."""
_STOP_FLOOR = 1e-14
"""Slip below this fraction of |v0| between two phases counts as stopped: v_t = v0_t + (W P)_t
is rounded to a few 1e-16 |v0|, so below the floor its direction is rounding (slip that
creeps along a repelling ray, as near the edge of an attracting ray's basin, gets there)."""


@dataclass(frozen=True, slots=True)
class ContactSolution:
    """The impact in the contact frame (t1, t2, n); impulses on body 1, N s."""

    impulse: Array
    """Total impulse (P_t1, P_t2, p), shape (3,)."""
    velocity_end: Array
    """Relative contact velocity after the impact, (3,), m/s."""
    regime: str
    tier: int
    """1 closed form, 2 planar reduction, 3 integration."""
    p_compression: float
    """Normal impulse at the end of compression, N s."""
    p_stick: float | None
    """Normal impulse where slip stops (None if it never does, 0 if it never starts)."""
    path: Array
    """(n, 6) rows (p, P_t1, P_t2, v_t1, v_t2, v_n) along the impact: the impulse
    path and the slip path (hodograph) together, from p = 0 to the end."""
    evaluations: int
    """Right-hand-side evaluations of the integrator (0 for tiers 1 and 2)."""
    energy_loss: float
    """Kinetic energy lost, J: -(v0 . P + P . W P / 2)."""
    planar: Outcome | None = None
    """The planar solver's outcome, tiers 1 and 2."""


@dataclass(frozen=True, slots=True)
class SpatialOutcome:
    """The exact answer for a 3-D scene."""

    solution: ContactSolution
    contact: s3.Contact3D
    basis: Array
    """Rows t1, t2, n of the contact frame, world axes."""
    W: Array
    """Inverse inertia at the contact, contact frame, 1/kg."""
    law: str
    impulse: tuple[float, float, float]
    """Total impulse on body 1, world, N s."""
    bodies: tuple[s3.State3D, s3.State3D]
    """Velocities after the impact, scene order (the ground at rest)."""

    @property
    def regime(self) -> str:
        return self.solution.regime

    @property
    def energy_loss(self) -> float:
        return self.solution.energy_loss

    def to_dict(self) -> dict[str, Any]:
        """The contract's ``truth`` and ``bodies`` (JSON-ready)."""
        return {
            "truth": {
                "regime": self.regime,
                "impulse": list(self.impulse),
                "contact": list(self.contact.point),
                "law": self.law,
                "energy_loss": self.energy_loss,
                "tier": self.solution.tier,
            },
            "bodies": [{"velocity": list(b.velocity), "omega": list(b.omega)} for b in self.bodies],
        }


# ---------------------------------------------------------------------------
# Tiers
# ---------------------------------------------------------------------------


def _check(W: Array, v0: Array, e: float, mu: float, mu_static: float | None, law: str) -> float:
    if law not in LAWS_3D:
        raise ValueError(f"law must be one of {', '.join(LAWS_3D)}; got {law!r}")
    if not 0.0 <= e <= 1.0:
        raise ValueError(f"e must be in [0, 1], got {e!r}")
    if not mu >= 0.0 or not math.isfinite(mu):
        raise ValueError(f"mu must be finite and >= 0, got {mu!r}")
    mu_s = mu if mu_static is None else float(mu_static)
    if not mu_s >= mu:
        raise ValueError(f"mu_static must be >= mu ({mu!r}), got {mu_static!r}")
    if W.shape != (3, 3) or v0.shape != (3,) or not (np.all(np.isfinite(W)) and np.all(np.isfinite(v0))):
        raise ValueError("W must be a finite 3x3 matrix and v0 a finite 3-vector")
    if not np.all(np.linalg.eigvalsh(0.5 * (W + W.T)) > 0.0):
        raise ValueError("W must be symmetric positive definite")
    if not v0[2] < 0.0:
        raise ValueError(f"v_n = {v0[2]!r} m/s: the bodies are not approaching (the normal velocity must be < 0)")
    return mu_s


def classify(W: Array, v0: Array) -> tuple[int, Array]:
    """The tier (1, 2 or 3) of an impact and the in-plane tangent ``e`` (t1, t2) of tiers 1 and 2."""
    scale = float(np.abs(W).max())
    tol = _TIER_TOLERANCE * scale
    Wtt, Wtn, vt = W[:2, :2], W[:2, 2], v0[:2]
    speed = math.hypot(*vt)
    if speed > 0.0:
        e = vt / speed
    elif math.hypot(*Wtn) > tol:
        e = Wtn / math.hypot(*Wtn)
    else:
        e = np.linalg.eigh(Wtt)[1][:, 0]
    if math.hypot(*Wtn) <= tol and abs(Wtt[0, 0] - Wtt[1, 1]) <= tol and abs(Wtt[0, 1]) <= tol:
        return 1, e
    d = np.array([-e[1], e[0]])
    if abs(d @ Wtt @ e) <= tol and abs(d @ Wtn) <= tol:
        return 2, e
    return 3, e


def _planar_bodies(a: float, b: float, c: float, S0: float, C0: float) -> tuple[Body, Body]:
    """Two planar bodies whose constants of eq. (13) are (a, b, c), approaching at (S0, C0).

    With ``A = 1/M1 + 1/M2`` half the smaller eigenvalue of [[a, c], [c, b]] and
    ``1/(M k**2) = 1`` for both, eq. (13) asks [[a - A, c], [c, b - A]] = L L^T,
    a Cholesky factor, well conditioned by the margin: body 1 takes (y1, x1) =
    L's first column, body 2 (y2, x2) = (0, -L22). No square root of a rounding
    residue enters, as it would for one body on the ground."""
    lam_min = 0.5 * (a + b) - math.hypot(0.5 * (a - b), c)
    mass = 4.0 / lam_min
    k = math.sqrt(1.0 / mass)
    l11 = math.sqrt(a - 0.5 * lam_min)
    l21 = c / l11
    l22 = math.sqrt(b - 0.5 * lam_min - l21 * l21)
    return (
        Body(mass=mass, k=k, x=l21, y=l11, u=S0, v=-C0, omega=0.0),
        Body(mass=mass, k=k, x=-l22, y=0.0),
    )


def _solve_planar(
    W: Array, v0: Array, e_dir: Array, tier: int, e: float, mu: float, mu_s: float, law: str
) -> ContactSolution:
    """Tiers 1 and 2: the planar problem in the plane of n and ``e_dir`` (seed's eqs. 9-13)."""
    a = float(e_dir @ W[:2, :2] @ e_dir)
    b = float(W[2, 2])
    c = -float(e_dir @ W[:2, 2])
    S0, C0 = float(e_dir @ v0[:2]), -float(v0[2])
    out = solve_planar(*_planar_bodies(a, b, c, S0, C0), e=e, mu=mu, mu_static=mu_s, law=law)  # type: ignore[arg-type]
    I_F, I_N = out.path[:, 0], out.path[:, 1]
    S = S0 - a * I_F - c * I_N
    C = C0 - c * I_F - b * I_N
    path = np.column_stack([I_N, -I_F * e_dir[0], -I_F * e_dir[1], S * e_dir[0], S * e_dir[1], -C])
    impulse = np.array([-out.I_F * e_dir[0], -out.I_F * e_dir[1], out.I_N])
    stopped = [float(p) for p, s in zip(I_N, S) if abs(s) <= 1e-12 * (abs(S0) + C0)]
    p_stick = (stopped[0] if stopped else None) if out.regime != "sliding" else None
    if S0 == 0.0 and out.regime == "sticking":
        p_stick = 0.0
    return ContactSolution(
        impulse=impulse,
        velocity_end=v0 + W @ impulse,
        regime=out.regime,
        tier=tier,
        p_compression=float(out.compression[1]),
        p_stick=p_stick,
        path=path,
        evaluations=0,
        energy_loss=_loss(W, v0, impulse),
        planar=out,
    )


def _loss(W: Array, v0: Array, impulse: Array) -> float:
    """Kinetic energy lost by an impulse P at the contact: -(v0 . P + P . W P / 2), J."""
    return -float(v0 @ impulse + 0.5 * impulse @ W @ impulse)


@dataclass(frozen=True, slots=True)
class SlipRay:
    """A direction s (t1, t2) along which sliding slip keeps its direction: ``W_tn - mu W_tt s``
    parallel to s. Slip grows along a diverging ray and shrinks along a converging one."""

    direction: Array
    """Unit slip direction (t1, t2), shape (2,)."""
    diverging: bool
    """True where |v_t| grows along the ray (s . g > 0), False where it shrinks."""
    attracting: bool
    """True where nearby slip directions turn onto the ray: as |v_t| -> 0 for a
    converging ray (slip off it still stops along it), as |v_t| grows for a diverging one."""


def slip_rays(W: Array, mu: float) -> tuple[SlipRay, ...]:
    """Every invariant ray of sliding slip, ordered by angle from -pi.

    Why 3-D slip that starts out of plane can stop, and when it cannot. With
    v_t = r s(phi), s = (cos phi, sin phi), s_perp = (-sin phi, cos phi) and
    g(s) = W_tn - mu W_tt s, sliding gives dr/dp = a = s . g and
    r dphi/dp = h = s_perp . g, so dphi/d(ln r) = h / a. Rays are the zeros of h,
    and h' = dh/dphi = -s . g - mu s_perp . W_tt s_perp. Near a converging ray
    (a* < 0), delta = phi - phi* obeys d delta / d(ln r) = (h'/a*) delta, so
    delta ~ r**(h'/a*): as r -> 0 the slip direction settles on the ray iff
    h' < 0 (attracting), i.e. iff

        mu (s_perp . W_tt s_perp - s . W_tt s) > -s . W_tn;

    at a repelling ray (h' > 0) only slip exactly on it stops, and slip beside it
    turns past zero. Hence:

    - W_tn = 0 (tier 1): every direction is a converging ray, and slip that stops
      sticks (|W_tt^-1 W_tn| = 0 <= mu_static): there is no reversal at all.
    - W_tt isotropic (= lam I) and W_tn != 0: the one converging ray is
      s* = -W_tn/|W_tn|, where the criterion's left side is 0 and its right side
      |W_tn| > 0: it repels. Slip stops only when it starts exactly along -W_tn,
      in the plane of n and W_tn, which W then maps into itself (tier 2): reversal
      with out-of-plane slip cannot occur.
    - W_tt anisotropic: the criterion can hold. A capsule tilted in the x-z plane
      (in-plane mobility lam_x, across lam_y, W_tn = w x, w > 0) has at s* = -x
      h' = w - mu (lam_y - lam_x): slip across the plane converges onto s* when
      mu (lam_y - lam_x) > w, and it cannot stick there when mu_static < w / lam_x,
      so it stops and resumes along the invariant ray (3-D reversal) for
      w / (lam_y - lam_x) < mu <= mu_static < w / lam_x.
    """
    Wtt, Wtn = W[:2, :2], W[:2, 2]

    def across(phi: float) -> float:
        s = np.array([math.cos(phi), math.sin(phi)])
        g = Wtn - mu * Wtt @ s
        return float(s[0] * g[1] - s[1] * g[0])

    # One period, from an angle no symmetric contact puts a ray on, closed (last = first + 2 pi).
    grid = -math.pi + 1e-3 + np.linspace(0.0, 2.0 * math.pi, 721)
    values = [across(phi) for phi in grid]
    rays = []
    for lo, hi, f_lo, f_hi in zip(grid, grid[1:], values, values[1:]):
        if f_lo == 0.0 or f_lo * f_hi < 0.0:
            phi = lo if f_lo == 0.0 else brentq(across, lo, hi, xtol=1e-16, rtol=1e-15)
            s = np.array([math.cos(phi), math.sin(phi)])
            s_perp = np.array([-s[1], s[0]])
            g = Wtn - mu * Wtt @ s
            slope = -float(s @ g) - mu * float(s_perp @ Wtt @ s_perp)
            rays.append(SlipRay(s, diverging=float(s @ g) > 0.0, attracting=slope < 0.0))
    return tuple(rays)


def invariant_ray(W: Array, mu: float) -> Array:
    """The unit slip direction s (t1, t2) along which slip resumes after a stop:
    ``W_tn - mu W_tt s = lambda s`` with ``lambda > 0`` (unique when the contact cannot
    stick): the diverging one of :func:`slip_rays`."""
    rays = [ray.direction for ray in slip_rays(W, mu) if ray.diverging]
    if len(rays) != 1:
        raise RuntimeError(f"expected one invariant ray of slip, found {len(rays)}")
    return rays[0]


# ---------------------------------------------------------------------------
# Tier 3: event-driven integration in p, and in ln|v_t| near stick
# ---------------------------------------------------------------------------


class _Keller:
    """Keller's equations for one impact, contact frame; state kept along the impact."""

    def __init__(self, W: Array, v0: Array, e: float, mu: float, law: str, rtol: float) -> None:
        self.W, self.v0, self.e, self.mu, self.law, self.rtol = W, v0, e, mu, law, rtol
        self.Wtt, self.Wtn, self.Wnt, self.Wnn = W[:2, :2], W[:2, 2], W[2, :2], float(W[2, 2])
        self.Wtt_inv = np.linalg.inv(self.Wtt)
        self.rate_scale = float(np.linalg.norm(self.Wtn) + mu * np.linalg.norm(self.Wtt, 2))
        self.speed = float(np.linalg.norm(v0))
        self.p_scale = self.speed / float(np.linalg.eigvalsh(W)[0])
        self.p_c: float | None = None  # end of compression, N s
        self.work_c = 0.0  # work of the normal impulse in compression, J (< 0)
        self.evaluations = 0
        self.rows: list[Array] = []
        # Plain floats for the right-hand sides (numpy's small-array overhead dominates there):
        # dv_t/dp = b - mu A s, and v_n = n0 + n . v_t + n_p p (P_t eliminated through W_tt^-1).
        (self._a11, self._a12), (self._a21, self._a22) = self.Wtt.tolist()
        self._b1, self._b2 = self.Wtn.tolist()
        m = self.Wnt @ self.Wtt_inv
        self._n1, self._n2 = m.tolist()
        self._n0 = float(v0[2] - m @ v0[:2])
        self._np = float(self.Wnn - m @ self.Wtn)

    def _rate(self, s1: float, s2: float) -> tuple[float, float]:
        mu = self.mu
        return self._b1 - mu * (self._a11 * s1 + self._a12 * s2), self._b2 - mu * (self._a21 * s1 + self._a22 * s2)

    def _vn(self, vt1: float, vt2: float, p: float) -> float:
        return self._n0 + self._n1 * vt1 + self._n2 * vt2 + self._np * p

    def slip_rate(self, s: Array) -> Array:
        """dv_t/dp while sliding along the unit direction s."""
        return np.array(self._rate(float(s[0]), float(s[1])))

    def tangential_impulse(self, vt: Array, p: float) -> Array:
        return self.Wtt_inv @ (vt - self.v0[:2] - self.Wtn * p)

    def normal_velocity(self, vt: Array, p: float) -> float:
        return self._vn(float(vt[0]), float(vt[1]), p)

    def end_of_restitution(self, p: float, vn: float, work: float) -> float:
        """Zero (crossing upwards) where the law ends the impact; compression must be over."""
        assert self.p_c is not None
        if self.law == "poisson":
            return p - (1.0 + self.e) * self.p_c
        if self.law == "newton":
            return vn + self.e * self.v0[2]
        return work - (1.0 - self.e**2) * self.work_c

    def slowing(self, s: Array | tuple[float, float], margin: float) -> float:
        """s . dv_t/dp + margin G, G = |W_tn| + mu |W_tt| the scale of dv_t/dp: negative while
        slip slows by more than the margin (near the stick threshold dv_t/dp itself is small,
        slip creeps, and p is the better variable)."""
        s1, s2 = float(s[0]), float(s[1])
        g1, g2 = self._rate(s1, s2)
        return s1 * g1 + s2 * g2 + margin * self.rate_scale

    def record(self, p: float, vt: Array) -> None:
        self.rows.append(np.array([p, *self.tangential_impulse(vt, p), *vt, self.normal_velocity(vt, p)]))

    # -- the two forms of the sliding equations ---------------------------------

    def rhs_p(self, p: float, y: Array) -> Array:
        """y = (v_t1, v_t2, work); independent variable p."""
        self.evaluations += 1
        vt1, vt2 = float(y[0]), float(y[1])
        r = math.hypot(vt1, vt2)
        g1, g2 = self._rate(vt1 / r, vt2 / r)
        return np.array([g1, g2, self._vn(vt1, vt2, p)])

    def rhs_u(self, u: float, y: Array) -> Array:
        """y = (phi, p, work); independent variable u = ln|v_t|."""
        self.evaluations += 1
        phi, p = float(y[0]), float(y[1])
        s1, s2 = math.cos(phi), math.sin(phi)
        g1, g2 = self._rate(s1, s2)
        along = s1 * g1 + s2 * g2
        across = s1 * g2 - s2 * g1
        r = math.exp(u)
        dp = r / along
        return np.array([across / along, dp, self._vn(r * s1, r * s2, p) * dp])


def _event(function: Any, direction: float) -> Any:
    function.terminal = True
    function.direction = direction
    return function


def _law_events(k: _Keller, state: Any) -> list[Any]:
    """Compression's end, or the law's end of restitution; ``state(t, y) -> (p, vn, work)``."""
    if k.p_c is None:
        return [_event(lambda t, y: state(t, y)[1], 1.0)]
    return [_event(lambda t, y: k.end_of_restitution(*state(t, y)), 1.0)]


def _slide_in_p(k: _Keller, p: float, vt: Array, work: float) -> tuple[str, float, Array, float]:
    """Integrate in p until an event: ("law", ...), or ("slow", ...) when slip falls below the
    switch speed (or, already below it, starts slowing again by twice the margin)."""
    switch = _SWITCH * k.speed

    def state(t: float, y: Array) -> tuple[float, float, float]:
        return t, k.normal_velocity(y[:2], t), y[2]

    if math.hypot(*vt) > switch:
        slow = _event(lambda t, y: math.hypot(y[0], y[1]) - switch, -1.0)
    elif k.slowing(vt / math.hypot(*vt), 2.0 * _SLOWING) < 0.0:
        return "slow", p, vt, work
    else:
        slow = _event(lambda t, y: k.slowing(np.asarray(y[:2]) / math.hypot(y[0], y[1]), 2.0 * _SLOWING), -1.0)
    events = [*_law_events(k, state), slow]
    atol = np.array([1e-16 * k.speed, 1e-16 * k.speed, 1e-16 * k.speed * k.p_scale])
    sol = solve_ivp(
        k.rhs_p, (p, p + 1e3 * k.p_scale), [*vt, work], method="DOP853", rtol=k.rtol, atol=atol, events=events
    )
    for t, y in zip(sol.t, sol.y.T):
        k.record(float(t), y[:2])
    if sol.status != 1:
        raise RuntimeError(f"the impact did not end within {1e3 * k.p_scale:.3g} N s of normal impulse ({sol.message})")
    which = "law" if sol.t_events[0].size else "slow"
    y = (sol.y_events[0] if which == "law" else sol.y_events[1])[0]
    t = float((sol.t_events[0] if which == "law" else sol.t_events[1])[0])
    return which, t, y[:2], float(y[2])


def _slide_in_log_slip(k: _Keller, p: float, vt: Array, work: float) -> tuple[str, float, Array, float]:
    """Integrate in u = ln|v_t| downwards: ("law", ...), ("stick", ...) or ("fast", ...) if slip grows again."""
    u0 = math.log(math.hypot(*vt))

    def state(t: float, y: Array) -> tuple[float, float, float]:
        r = math.exp(t)
        return y[1], k._vn(r * math.cos(y[0]), r * math.sin(y[0]), y[1]), y[2]

    def slowing(t: float, y: Array) -> float:
        return k.slowing((math.cos(y[0]), math.sin(y[0])), _SLOWING)

    phi0 = math.atan2(vt[1], vt[0])
    if slowing(u0, np.array([phi0])) >= 0.0:
        return "fast", p, vt, work
    events = [*_law_events(k, state), _event(slowing, 1.0)]
    atol = np.array([1e-16, 1e-16 * k.p_scale, 1e-16 * k.speed * k.p_scale])
    sol = solve_ivp(
        k.rhs_u, (u0, u0 - _STICK_DEPTH), [phi0, p, work], method="DOP853", rtol=k.rtol, atol=atol, events=events
    )
    for t, y in zip(sol.t, sol.y.T):
        k.record(float(y[1]), math.exp(t) * np.array([math.cos(y[0]), math.sin(y[0])]))
    if sol.status == -1:
        raise RuntimeError(f"the integration in ln|v_t| failed near a stop of slip ({sol.message})")
    if sol.status == 1:
        which = "law" if sol.t_events[0].size else "fast"
        t, y = (
            (float(sol.t_events[0][0]), sol.y_events[0][0])
            if which == "law"
            else (float(sol.t_events[1][0]), sol.y_events[1][0])
        )
    else:
        which, t, y = "stick", float(sol.t[-1]), sol.y[:, -1]
    s = np.array([math.cos(y[0]), math.sin(y[0])])
    vt_end = math.exp(t) * s
    if which == "stick":  # the slip left, |v_t| ~ e**-60 |v0|, adds |v_t| / |s . g| to p
        p_end = float(y[1]) - math.exp(t) / float(s @ k.slip_rate(s))
        return which, p_end, np.zeros(2), float(y[2])
    return which, float(y[1]), vt_end, float(y[2])


def _straight(k: _Keller, p0: float, vt: Array, work: float, rate: Array) -> Array:
    """From p0 on, dP_t/dp = ``rate`` (stuck, or sliding along the invariant ray): closed form.

    v_n = vn0 + kappa (p - p0) with kappa = W_nn + W_nt . rate, and the work of
    the normal impulse grows by vn0 d + kappa d**2 / 2 (d = p - p0); returns the total impulse."""
    vn0 = k.normal_velocity(vt, p0)
    Pt0 = k.tangential_impulse(vt, p0)
    kappa = float(k.Wnn + k.Wnt @ rate)
    if not kappa > 0.0:
        raise RuntimeError("the normal velocity does not grow after the stop (kappa <= 0): no end of compression")
    if k.p_c is None:
        k.p_c = p0 - vn0 / kappa
        k.work_c = work - 0.5 * vn0 * vn0 / kappa
    if k.law == "poisson":
        p_end = (1.0 + k.e) * k.p_c
    elif k.law == "newton":
        p_end = p0 + (-k.e * k.v0[2] - vn0) / kappa
    else:  # the work reaches (1 - e**2) work_c, past the end of compression
        target = (1.0 - k.e**2) * k.work_c
        p_end = p0 + (-vn0 + math.sqrt(max(vn0 * vn0 + 2.0 * kappa * (target - work), 0.0))) / kappa
    p_end = max(p_end, p0)
    slip_rate = k.Wtt @ rate + k.Wtn
    for p in (p0, max(min(k.p_c, p_end), p0), p_end):
        d = p - p0
        k.rows.append(np.array([p, *(Pt0 + rate * d), *(vt + slip_rate * d), vn0 + kappa * d]))
    return np.array([*(Pt0 + rate * (p_end - p0)), p_end])


def _after_stop(k: _Keller, p: float, work: float, mu_s: float) -> tuple[str, Array]:
    """Slip is zero at p: stick if the friction cone allows it, else slide along the invariant ray."""
    hold = -k.Wtt_inv @ k.Wtn
    if math.hypot(*hold) <= mu_s:
        return "stick", _straight(k, p, np.zeros(2), work, hold)
    return "ray", _straight(k, p, np.zeros(2), work, -k.mu * invariant_ray(k.W, k.mu))


def _integrate(W: Array, v0: Array, e: float, mu: float, mu_s: float, law: str, rtol: float) -> ContactSolution:
    """Tier 3: slide (in p, and in ln|v_t| near a stop) until the impact ends or slip stops."""
    k = _Keller(W, v0, e, mu, law, rtol)
    p, vt, work, mode = 0.0, v0[:2].copy(), 0.0, "p"
    k.record(0.0, vt)
    stop: float | None = 0.0 if not np.any(vt) else None
    impulse: Array | None = None
    for _ in range(_MAX_PHASES):
        if impulse is not None or stop is not None:
            break
        if mode == "p":
            which, p, vt, work = _slide_in_p(k, p, vt, work)
        else:
            which, p, vt, work = _slide_in_log_slip(k, p, vt, work)
        if which in ("slow", "fast"):
            if math.hypot(*vt) <= _STOP_FLOOR * k.speed:
                stop = p
            mode = "u" if which == "slow" else "p"
        elif which == "stick":
            stop = p
        elif k.p_c is None:  # end of compression: note it, and carry on to the law's end
            k.p_c, k.work_c = p, work
            if k.end_of_restitution(p, k.normal_velocity(vt, p), work) >= 0.0:
                impulse = np.array([*k.tangential_impulse(vt, p), p])
        else:
            impulse = np.array([*k.tangential_impulse(vt, p), p])
    if impulse is None and stop is None:
        raise RuntimeError(f"slip switched between p and ln|v_t| more than {_MAX_PHASES} times")
    if impulse is None:
        assert stop is not None
        kind, impulse = _after_stop(k, stop, work, mu_s)
        regime = "sticking" if kind == "stick" else ("sliding" if stop == 0.0 else "reversal")
    else:
        regime = "sliding"
    assert k.p_c is not None
    return ContactSolution(
        impulse=impulse,
        velocity_end=v0 + W @ impulse,
        regime=regime,
        tier=3,
        p_compression=k.p_c,
        p_stick=stop,
        path=np.array(k.rows),
        evaluations=k.evaluations,
        energy_loss=_loss(W, v0, impulse),
    )


# ---------------------------------------------------------------------------
# Public entry points
# ---------------------------------------------------------------------------


def solve_contact(
    W: npt.ArrayLike,
    v0: npt.ArrayLike,
    *,
    e: float,
    mu: float,
    mu_static: float | None = None,
    law: Law3D = "poisson",
    tier: int | None = None,
    rtol: float = _RTOL,
) -> ContactSolution:
    """Solve one impact given in the contact frame (t1, t2, n).

    ``W``: 3x3 symmetric positive definite inverse inertia at the contact,
    1/kg; ``v0``: relative contact velocity before impact, m/s, with
    ``v0[2] < 0`` (approaching). ``tier``: None picks the cheapest exact
    method (:func:`classify`); 3 forces the integration (tiers 1 and 2 are
    refused where they do not apply); ``rtol`` is tier 3's relative tolerance.
    Raises ValueError naming the field.
    """
    W_ = np.array(W, dtype=np.float64)
    v0_ = np.array(v0, dtype=np.float64)
    mu_s = _check(W_, v0_, float(e), float(mu), mu_static, law)
    W_ = 0.5 * (W_ + W_.T)
    natural, e_dir = classify(W_, v0_)
    chosen = natural if tier is None else tier
    if chosen not in (1, 2, 3) or chosen < natural:
        raise ValueError(f"tier must be one of {natural}..3 for this impact (None: {natural}), got {tier!r}")
    if chosen == 3:
        return _integrate(W_, v0_, float(e), float(mu), mu_s, law, rtol)
    return _solve_planar(W_, v0_, e_dir, chosen, float(e), float(mu), mu_s, law)


def solve_scene(scene: s3.Scene3D, *, law: Law3D = "poisson", tier: int | None = None) -> SpatialOutcome:
    """The exact impact of a 3-D scene: its contact, W, and the post-impact velocities (world)."""
    where = s3.contact(scene)
    t1, t2 = s3.tangent_basis(where.normal)
    basis = np.array([t1, t2, where.normal])
    W = basis @ s3.inverse_inertia(scene, where) @ basis.T
    v0 = basis @ s3.contact_velocity(scene, where)
    if not v0[2] < 0.0:
        raise ValueError(f"bodies: the contact is not approaching (normal velocity {v0[2]!r} m/s must be < 0)")
    solution = solve_contact(W, v0, e=scene.e, mu=scene.mu, mu_static=scene.mu_static, law=law, tier=tier)
    impulse = basis.T @ solution.impulse
    return SpatialOutcome(
        solution=solution,
        contact=where,
        basis=basis,
        W=W,
        law=law,
        impulse=(float(impulse[0]), float(impulse[1]), float(impulse[2])),
        bodies=s3.apply_impulse(scene, where, impulse),
    )
