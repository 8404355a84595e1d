"""MuJoCo replay of a planar impact.

Frames: the scene's plane x-y is MuJoCo's x-z plane (scene y = world z). Each
free body gets three joints, slide x, slide z and a hinge about -y, so that the
hinge angle and rate are the scene's counter-clockwise ``angle`` and ``omega``
(a rotation about +y would turn +x towards -z, i.e. clockwise in the scene).
The ground is a plane at z = 0 in the world body. Contacts come only from one
explicit ``<contact><pair>`` between the two geoms (all geoms have
``contype = conaffinity = 0``), so that ``solreffriction`` applies.

Material mapping (see docs/engines/mujoco.md):

- friction: the pair's ``friction`` is the scene's ``mu`` (a pair overrides
  the geoms; without a pair MuJoCo takes the larger of the two geoms' values);
  MuJoCo has one friction coefficient, so ``mu_static`` is not representable.
- restitution (``params["restitution"]``):
  ``"engine"``: MuJoCo's own solref (e is ignored, about 0.13 with defaults);
  ``"one-step"``: direct solref ``(-stiffness, -damping)`` with the damping
  ``(1 + e) * dmax / dt`` and ``solimp`` ``dmin = dmax``, so the normal
  constraint reaches ``C = -e*C0`` in one step (Newton restitution), with
  ``solreffriction`` damping ``dmax / dt`` (tangential velocity to zero);
  ``"compliant"``: solref ``(timeconst, dampratio)`` with ``dampratio``
  calibrated per time step so that a point mass bounces with e.
"""

from __future__ import annotations

import functools
import math
import threading
import time
from collections import OrderedDict
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np

from impactbench.engine_api import SWEEP_DTS, sweep_rung
from impactbench.scene import Box, Disk, Ground, Rod, Scene, radius_of_gyration

from .base import BodyState, EngineError, Replay, Settings, regime_from_slip

__all__ = [
    "ACCEPTED_PARAMS",
    "MujocoEngine",
    "calibrated_dampratio",
    "continuous_dampratio",
    "mjcf",
]

DEPTH = 0.05
"""Half-depth along world y of cylinders and boxes, m (the plane's normal direction)."""
GROUND_HALF = 1000.0
"""Nominal half-size of the ground plane, m (infinite for collisions)."""
MAX_IMP = 0.9999
"""MuJoCo's largest constraint impedance (mjMAXIMP)."""
_TINY_STIFFNESS = 1e-9
"""Stiffness of the one-step recipe's direct solref, 1/s**2 (mass-normalised, ~0)."""
_SEPARATED_STEPS = 2
"""Steps with zero contact impulse that count as separation."""
_CACHE_SIZE = 32

_DEFAULT_PARAMS: dict[str, Any] = {
    "solver": "Newton",
    "cone": "pyramidal",
    "impratio": 1.0,
    "integrator": "Euler",
    "noslip_iterations": 0,
    "tolerance": 1e-8,
    "solref": None,
    "solimp": None,
    "solreffriction": None,
    "margin": 0.0,
    "restitution": "engine",
    "timeconst": None,
    "invweight_scale": 1.0,
    "ccd_tolerance": 1e-6,
    "ccd_iterations": 35,
}
ACCEPTED_PARAMS: tuple[str, ...] = tuple(sorted(_DEFAULT_PARAMS))
"""Names accepted in ``Settings.params``."""

_SOLVERS = {
    "PGS": mujoco.mjtSolver.mjSOL_PGS,
    "CG": mujoco.mjtSolver.mjSOL_CG,
    "Newton": mujoco.mjtSolver.mjSOL_NEWTON,
}
_CONES = {"pyramidal": mujoco.mjtCone.mjCONE_PYRAMIDAL, "elliptic": mujoco.mjtCone.mjCONE_ELLIPTIC}
_INTEGRATORS = {
    "Euler": mujoco.mjtIntegrator.mjINT_EULER,
    "RK4": mujoco.mjtIntegrator.mjINT_RK4,
    "implicit": mujoco.mjtIntegrator.mjINT_IMPLICIT,
    "implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST,
}
_RESTITUTION = ("engine", "one-step", "compliant")
_ENGINE_SOLREF = (0.02, 1.0)
_ENGINE_SOLIMP = (0.9, 0.95, 0.001, 0.5, 2.0)


@dataclass(frozen=True, slots=True)
class _Options:
    """Validated MuJoCo knobs of one replay (units: s, m, dimensionless)."""

    solver: str
    cone: str
    impratio: float
    integrator: str
    noslip_iterations: int
    tolerance: float
    solref: tuple[float, float]
    solimp: tuple[float, ...]
    solreffriction: tuple[float, float] | None
    margin: float
    restitution: str
    timeconst: float | None
    invweight_scale: float
    solref_given: bool
    ccd_tolerance: float
    ccd_iterations: int


def _floats(name: str, value: Any, n: int) -> tuple[float, ...]:
    try:
        out = tuple(float(v) for v in value)
    except TypeError as exc:
        raise ValueError(f"params[{name!r}] must be a sequence of {n} numbers, got {value!r}") from exc
    if len(out) != n or not all(math.isfinite(v) for v in out):
        raise ValueError(f"params[{name!r}] must be {n} finite numbers, got {value!r}")
    return out


def _options(scene: Scene, settings: Settings) -> _Options:
    """Check ``settings.params`` and derive solref/solimp from the scene's e."""
    unknown = sorted(set(settings.params) - set(_DEFAULT_PARAMS))
    if unknown:
        raise ValueError(
            f"Settings.params: unknown key(s) {', '.join(unknown)}; accepted: {', '.join(ACCEPTED_PARAMS)}"
        )
    p = {**_DEFAULT_PARAMS, **settings.params}
    for name, table in (("solver", _SOLVERS), ("cone", _CONES), ("integrator", _INTEGRATORS)):
        if p[name] not in table:
            raise ValueError(f"params[{name!r}] must be one of {', '.join(table)}, got {p[name]!r}")
    if p["restitution"] not in _RESTITUTION:
        raise ValueError(f"params['restitution'] must be one of {', '.join(_RESTITUTION)}, got {p['restitution']!r}")
    if not float(p["impratio"]) >= 1.0:
        raise ValueError(f"params['impratio'] must be >= 1, got {p['impratio']!r}")
    if int(p["noslip_iterations"]) < 0:
        raise ValueError(f"params['noslip_iterations'] must be >= 0, got {p['noslip_iterations']!r}")
    if not float(p["margin"]) >= 0.0:
        raise ValueError(f"params['margin'] must be >= 0 m, got {p['margin']!r}")
    if not float(p["tolerance"]) >= 0.0:
        raise ValueError(f"params['tolerance'] must be >= 0, got {p['tolerance']!r}")
    if not float(p["ccd_tolerance"]) > 0.0:
        raise ValueError(f"params['ccd_tolerance'] must be > 0, got {p['ccd_tolerance']!r}")
    if int(p["ccd_iterations"]) < 1:
        raise ValueError(f"params['ccd_iterations'] must be >= 1, got {p['ccd_iterations']!r}")
    if not 0.0 < float(p["invweight_scale"]) <= 1.0:
        raise ValueError(f"params['invweight_scale'] must be in (0, 1], got {p['invweight_scale']!r}")
    dt, e = settings.dt, scene.e
    solimp = _floats("solimp", p["solimp"], 5) if p["solimp"] is not None else None
    srf = _floats("solreffriction", p["solreffriction"], 2) if p["solreffriction"] is not None else None
    given = p["solref"] is not None
    solref = _floats("solref", p["solref"], 2) if given else None
    timeconst = None if p["timeconst"] is None else float(p["timeconst"])
    mode = p["restitution"]
    if mode == "engine":
        solref = solref or _ENGINE_SOLREF
        solimp = solimp or _ENGINE_SOLIMP
    elif mode == "one-step":
        solimp = solimp or (MAX_IMP, MAX_IMP, 0.001, 0.5, 2.0)
        dmax = solimp[1]
        solref = solref or (-_TINY_STIFFNESS, -(1.0 + e) * dmax / dt)
        srf = srf or (-_TINY_STIFFNESS, -dmax / dt)
    else:
        solimp = solimp or (MAX_IMP, MAX_IMP, 0.001, 0.5, 2.0)
        tc = timeconst if timeconst is not None else 20.0 * dt
        if not tc >= 2.0 * dt:
            raise ValueError(f"params['timeconst'] must be >= 2*dt = {2 * dt!r} s, got {tc!r}")
        timeconst = tc
        if solref is None:
            solref = (tc, calibrated_dampratio(e, dt, tc, p["integrator"]))
        srf = srf or (-_TINY_STIFFNESS, -solimp[1] / dt)
    if solref is None or solimp is None:  # pragma: no cover - every branch above sets both
        raise ValueError("params: solref and solimp could not be derived")
    return _Options(
        solver=p["solver"],
        cone=p["cone"],
        impratio=float(p["impratio"]),
        integrator=p["integrator"],
        noslip_iterations=int(p["noslip_iterations"]),
        tolerance=float(p["tolerance"]),
        solref=(solref[0], solref[1]),
        solimp=solimp,
        solreffriction=None if srf is None else (srf[0], srf[1]),
        margin=float(p["margin"]),
        restitution=mode,
        timeconst=timeconst,
        invweight_scale=float(p["invweight_scale"]),
        solref_given=given,
        ccd_tolerance=float(p["ccd_tolerance"]),
        ccd_iterations=int(p["ccd_iterations"]),
    )


def _fmt(values: tuple[float, ...]) -> str:
    return " ".join(repr(float(v)) for v in values)


def _geom(shape: Any, name: str) -> str:
    """MJCF geom of a scene shape in its body's frame (local x = world x, local y = world z)."""
    if isinstance(shape, Disk):
        if not shape.radius > 0:
            raise ValueError(f"Disk.radius must be positive, got {shape.radius!r}")
        if shape.solid == "sphere":
            return f'<geom name="{name}" type="sphere" size="{shape.radius!r}"/>'
        return f'<geom name="{name}" type="cylinder" size="{shape.radius!r} {DEPTH!r}" zaxis="0 1 0"/>'
    if isinstance(shape, Rod):
        if not (shape.length > 0 and shape.thickness > 0):
            raise ValueError(f"Rod.length and Rod.thickness must be positive, got {shape!r}")
        h = shape.length / 2.0
        return f'<geom name="{name}" type="capsule" size="{shape.thickness / 2.0!r}" fromto="{-h!r} 0 0 {h!r} 0 0"/>'
    if isinstance(shape, Box):
        if not (shape.width > 0 and shape.height > 0):
            raise ValueError(f"Box.width and Box.height must be positive, got {shape!r}")
        return f'<geom name="{name}" type="box" size="{shape.width / 2.0!r} {DEPTH!r} {shape.height / 2.0!r}"/>'
    raise ValueError(f"shape must be Disk, Rod, Box or Ground, got {type(shape).__name__}")


def _order(scene: Scene) -> tuple[int, int]:
    """(index of body 1, index of body 2) as :func:`impactbench.scene.contact` picks
    them: the free body is body 1 on the ground, else ``scene.bodies[0]``."""
    if isinstance(scene.bodies[0].shape, Ground):
        return 1, 0
    return 0, 1


def mjcf(scene: Scene, settings: Settings) -> str:
    """The MJCF model of the scene: only the two geoms, their joints and one contact pair."""
    o = _options(scene, settings)
    i1, i2 = _order(scene)
    if all(isinstance(b.shape, Ground) for b in scene.bodies):
        raise ValueError("Scene.bodies: at most one body may be the ground")
    parts = [
        '<mujoco model="impactbench">',
        '<compiler angle="radian" inertiafromgeom="false"/>',
        (
            f'<option timestep="{settings.dt!r}" gravity="0 0 {-scene.gravity!r}"'
            f' iterations="{settings.iterations}" solver="{o.solver}" cone="{o.cone}"'
            f' impratio="{o.impratio!r}" integrator="{o.integrator}"'
            f' noslip_iterations="{o.noslip_iterations}" tolerance="{o.tolerance!r}"'
            f' ccd_tolerance="{o.ccd_tolerance!r}" ccd_iterations="{o.ccd_iterations}"/>'
        ),
        '<default><geom contype="0" conaffinity="0"/></default>',
        "<worldbody>",
    ]
    for index, body in enumerate(scene.bodies):
        name = f"g{index}"
        if isinstance(body.shape, Ground):
            parts.append(f'<geom name="{name}" type="plane" size="{GROUND_HALF!r} {GROUND_HALF!r} 1"/>')
            continue
        if not (body.mass > 0 and math.isfinite(body.mass)):
            raise ValueError(
                f"SceneBody.mass must be positive and finite for a {type(body.shape).__name__}, got {body.mass!r}"
            )
        inertia = body.mass * radius_of_gyration(body) ** 2
        parts += [
            f'<body name="b{index}">',
            f'<inertial pos="0 0 0" mass="{body.mass!r}" diaginertia="{_fmt((inertia,) * 3)}"/>',
            f'<joint name="x{index}" type="slide" axis="1 0 0" limited="false" damping="0" armature="0"/>',
            f'<joint name="z{index}" type="slide" axis="0 0 1" limited="false" damping="0" armature="0"/>',
            f'<joint name="w{index}" type="hinge" axis="0 -1 0" limited="false" damping="0" armature="0"/>',
            _geom(body.shape, name),
            "</body>",
        ]
    parts.append("</worldbody>")
    pair = (
        f'<pair geom1="g{i2}" geom2="g{i1}" condim="3" friction="{_fmt((scene.mu, scene.mu, 0.0, 0.0, 0.0))}"'
        f' solref="{_fmt(o.solref)}" solimp="{_fmt(o.solimp)}" margin="{o.margin!r}"'
    )
    if o.solreffriction is not None:
        pair += f' solreffriction="{_fmt(o.solreffriction)}"'
    parts += ["<contact>", pair + "/>", "</contact>", "</mujoco>"]
    return "\n".join(parts)


def continuous_dampratio(e: float) -> float:
    """Damping ratio of a linear spring-damper whose continuous-time bounce has
    restitution e: the inverse of ``e = exp(-zeta*pi/sqrt(1 - zeta**2))``."""
    if not 0.0 < e <= 1.0:
        raise ValueError(f"e must be in (0, 1] for a spring-damper, got {e!r}")
    log_e = math.log(e)
    return -log_e / math.sqrt(math.pi**2 + log_e**2)


_CAL_XML = """<mujoco><option timestep="{dt!r}" gravity="0 0 0" integrator="{integrator}" solver="Newton"
 tolerance="1e-12" iterations="50"/><default><geom contype="0" conaffinity="0"/></default>
<worldbody><geom name="p" type="plane" size="1 1 1"/><body><inertial pos="0 0 0" mass="1" diaginertia="1 1 1"/>
<joint type="slide" axis="0 0 1"/><geom name="s" type="sphere" size="0.1"/></body></worldbody>
<contact><pair geom1="p" geom2="s" condim="1" solref="{tc!r} 1" solimp="{imp!r} {imp!r} 0.001 0.5 2"/></contact>
</mujoco>"""


def _bounce(model: mujoco.MjModel, data: mujoco.MjData, dampratio: float) -> float:
    """Restitution of a unit-speed point-mass drop with the given dampratio."""
    model.pair_solref[0, 1] = dampratio
    mujoco.mj_resetData(model, data)
    data.qpos[0] = 0.1
    data.qvel[0] = -1.0
    for _ in range(100000):
        mujoco.mj_step(model, data)
        if data.warning[mujoco.mjtWarning.mjWARN_BADQACC].number > 0 or not math.isfinite(data.qvel[0]):
            return math.inf  # unstable at this dampratio: counts as too little damping
        released = data.efc_force.size == 0 or data.efc_force[0] <= 0.0
        if released and (data.qvel[0] > 0 or data.qpos[0] > 0.1):
            return max(float(data.qvel[0]), 0.0)
    raise EngineError(f"calibration: no rebound with dampratio {dampratio!r}", category="no-separation")


@functools.lru_cache(maxsize=256)
def calibrated_dampratio(e: float, dt: float, timeconst: float, integrator: str = "Euler") -> float:
    """The solref dampratio that makes MuJoCo's compliant contact (solref
    ``(timeconst, dampratio)``, ``solimp`` ``dmin = dmax = 0.9999``) bounce a
    point mass with restitution e at time step dt (s); found by bisection on
    log(dampratio) against the engine itself, cached per (e, dt, timeconst)."""
    if not 0.0 < e < 1.0:
        raise ValueError(f"e must be in (0, 1) for the compliant mapping, got {e!r}")
    model = mujoco.MjModel.from_xml_string(_CAL_XML.format(dt=dt, integrator=integrator, tc=timeconst, imp=MAX_IMP))
    model.body_invweight0[1] *= 1e-6
    data = mujoco.MjData(model)
    # e falls as dampratio grows; below dt/timeconst the spring is stiffer than the step resolves
    lo, hi = math.log(max(1e-4, dt / timeconst)), math.log(5.0)
    if not _bounce(model, data, math.exp(hi)) <= e <= _bounce(model, data, math.exp(lo)):
        raise EngineError(
            f"calibration: e = {e!r} out of reach at dt = {dt!r}, timeconst = {timeconst!r}", category="unsupported"
        )
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if _bounce(model, data, math.exp(mid)) > e:
            lo = mid
        else:
            hi = mid
        if hi - lo < 1e-12:
            break
    return math.exp(0.5 * (lo + hi))


# Layout of the readout sensors (sensordata columns), see _sensors().
_FOUND, _DIST, _PX, _PZ = 0, 1, 2, 4
"""Columns: contacts found, contact 0's distance (m) and position (world x, z)."""
_BODY0 = 5
"""First column of the free bodies' (x, z, u, v, omega) blocks, in scene body order; the
smallest distance of all contacts follows them when the pair can make more than one contact."""
_DIVERGED = (
    (int(mujoco.mjtWarning.mjWARN_BADQACC), "qacc"),
    (int(mujoco.mjtWarning.mjWARN_BADQVEL), "qvel"),
    (int(mujoco.mjtWarning.mjWARN_BADQPOS), "qpos"),
)
"""Warnings on which MuJoCo resets the simulation (mj_checkAcc, mj_checkVel, mj_checkPos)."""
_STATE = mujoco.mjtState.mjSTATE_INTEGRATION
"""Everything mj_step reads (time, qpos, qvel, warm start, controls, ...)."""


def _single_contact(scene: Scene) -> bool:
    """True if the pair makes at most one contact (sphere on plane or sphere on sphere)."""
    return all(
        isinstance(b.shape, Ground) or (isinstance(b.shape, Disk) and b.shape.solid == "sphere") for b in scene.bodies
    )


def _sensors(scene: Scene, closest: bool) -> str:
    """MJCF ``<sensor>`` block the replay reads each step in one copy of ``sensordata``.

    Sensors are evaluated inside mj_step before integration, so a step's row holds
    the contacts found at the start of the step, the pose they were found at and the
    velocity before the step (MuJoCo documentation, "Sensors": contact sensors
    report ``found`` as the number of matching contacts, slot 0 the first of them,
    ``reduce="mindist"`` the closest one, added if ``closest``).
    """
    parts = ["<sensor>", '<contact geom1="g0" geom2="g1" data="found dist pos" num="1"/>']
    for index, body in enumerate(scene.bodies):
        if isinstance(body.shape, Ground):
            continue
        parts += [
            f'<jointpos joint="x{index}"/>',
            f'<jointpos joint="z{index}"/>',
            f'<jointvel joint="x{index}"/>',
            f'<jointvel joint="z{index}"/>',
            f'<jointvel joint="w{index}"/>',
        ]
    if closest:
        parts.append('<contact geom1="g0" geom2="g1" data="dist" num="1" reduce="mindist"/>')
    parts.append("</sensor>")
    return "\n".join(parts)


@dataclass(slots=True)
class _Built:
    """A compiled model with its data and everything of the family the replay loop needs."""

    model: mujoco.MjModel
    data: mujoco.MjData
    options: _Options
    qadr: dict[int, int]
    """Scene body index -> first qpos/qvel address (x, z, hinge)."""
    sadr: dict[int, int]
    """Scene body index -> first sensordata column of its (x, z, u, v, omega) block."""
    order: tuple[int, int]
    """Scene indices of body 1 and body 2 of the contact."""
    gid1: int
    """Geom id of body 1."""
    closest: int
    """Column of the smallest contact distance (contact 0's if there is only one contact)."""
    initial: Any
    """The integration state right after compilation (mjSTATE_INTEGRATION)."""
    size: float
    """Smallest half-thickness of the free bodies, m."""
    build_s: float


_ROWS: list[Any] = [np.empty(0)]
"""Flat buffer of per-step sensordata rows, grown on demand, shared under _MODELS_LOCK."""


def _rows(steps: int, width: int) -> Any:
    """A (steps, width) view of the shared row buffer (contents undefined)."""
    need = steps * width
    if _ROWS[0].size < need:
        _ROWS[0] = np.empty(need)
    return _ROWS[0][:need].reshape(steps, width)


@functools.cache
def _default_settings() -> Settings:
    """The ``default`` preset, made once (Settings are frozen)."""
    return MujocoEngine().presets()["default"]


_PARAMS_KEYS: dict[int, tuple[Settings, tuple[Any, ...]]] = {}
"""Hashable form of a Settings' params, by id (the Settings is kept alive with it)."""


def _params_key(settings: Settings) -> tuple[Any, ...]:
    hit = _PARAMS_KEYS.get(id(settings))
    if hit is not None and hit[0] is settings:
        return hit[1]
    key = tuple(sorted((k, tuple(v) if isinstance(v, (list, tuple)) else v) for k, v in settings.params.items()))
    if len(_PARAMS_KEYS) > 256:
        _PARAMS_KEYS.clear()
    _PARAMS_KEYS[id(settings)] = (settings, key)
    return key


def _family_key(scene: Scene, settings: Settings) -> tuple[Any, ...]:
    """What the compiled model depends on: not the pose, velocity or name of the scene."""
    b0, b1 = scene.bodies
    return (
        b0.shape,
        b0.mass,
        b0.k,
        b1.shape,
        b1.mass,
        b1.k,
        scene.e,
        scene.mu,
        scene.gravity,
        settings.dt,
        settings.iterations,
        _params_key(settings),
    )


_VERSION = str(mujoco.__version__)

_MODELS: OrderedDict[tuple[Any, ...], _Built] = OrderedDict()
"""Compiled models by scene family, shared by all MujocoEngine instances of a process."""
_MODELS_LOCK = threading.Lock()
"""Held for a whole replay: a cached MjData serves one replay at a time."""


class MujocoEngine:
    """Replays a Scene in MuJoCo (``mujoco`` Python bindings).

    Compiled models are cached per scene family (everything but pose and
    velocity) in the process, so ``get_engine("mujoco")`` called per request
    still reuses them; replays are serialised by a lock.
    """

    name = "mujoco"

    def __init__(self) -> None:
        self._cache = _MODELS

    @staticmethod
    def clear_cache() -> None:
        """Forget every compiled model."""
        with _MODELS_LOCK:
            _MODELS.clear()

    @property
    def version(self) -> str:
        """The MuJoCo version string."""
        return _VERSION

    def presets(self) -> Mapping[str, Settings]:
        """``default``: MuJoCo out of the box (timestep 0.002 s, 100 Newton
        iterations, pyramidal cone, solref (0.02, 1), margin 0; the scene's e is
        not mapped). ``accurate``: the one-step recipe (Newton restitution in one
        step), elliptic cone, tolerance 1e-12, a 1e-6 m margin so that a contact
        at zero distance acts in the first step, and the regularisation scaled
        by 1e-3 (``body_invweight0``) so that ``solimp`` dmax = 0.9999 is not
        the accuracy floor, and the convex collider's tolerance 1e-12. ``compliant``: spring-damper with dampratio
        calibrated to e."""
        return {
            "default": Settings(dt=0.002, iterations=100, max_steps=5000, params={}, preset="default"),
            "accurate": Settings(
                dt=1e-4,
                iterations=100,
                max_steps=5000,
                preset="accurate",
                params={
                    "restitution": "one-step",
                    "cone": "elliptic",
                    "solver": "Newton",
                    "tolerance": 1e-12,
                    "margin": 1e-6,
                    "invweight_scale": 1e-3,
                    "ccd_tolerance": 1e-12,
                    "ccd_iterations": 1000,
                },
            ),
            "compliant": Settings(
                dt=1e-4,
                iterations=100,
                max_steps=20000,
                preset="compliant",
                params={
                    "restitution": "compliant",
                    "timeconst": 2e-3,
                    "cone": "elliptic",
                    "tolerance": 1e-12,
                    "invweight_scale": 1e-3,
                    "ccd_tolerance": 1e-12,
                    "ccd_iterations": 1000,
                },
            ),
        }

    def sweep(self) -> tuple[Settings, ...]:
        """The settings ladder: MuJoCo's defaults over the time steps of
        :data:`~impactbench.engine_api.SWEEP_DTS` and with 1 and 10 iterations,
        solref time constants 5 and 10 ms, a harder solimp and noslip; the
        one-step recipe (``accurate``) over the time steps, with a pyramidal
        cone, the PGS and CG solvers, impratio 10 and 100 and noslip; and the
        compliant recipe with one-step friction and with friction on the
        contact's own solref (``solreffriction`` (0, 0)) (24 settings)."""
        presets = self.presets()
        base, accurate, compliant = presets["default"], presets["accurate"], presets["compliant"]
        return (
            *(sweep_rung(base, dt=dt) for dt in SWEEP_DTS),
            *(sweep_rung(base, iterations=n) for n in (1, 10)),
            *(sweep_rung(base, solref=(tc, 1.0)) for tc in (0.005, 0.01)),
            sweep_rung(base, solimp=(0.99, 0.999, 0.001, 0.5, 2.0)),
            sweep_rung(base, noslip_iterations=10),
            *(sweep_rung(accurate, dt=dt) for dt in SWEEP_DTS),
            sweep_rung(accurate, cone="pyramidal"),
            *(sweep_rung(accurate, solver=solver) for solver in ("PGS", "CG")),
            *(sweep_rung(accurate, impratio=ratio) for ratio in (10.0, 100.0)),
            sweep_rung(accurate, noslip_iterations=10),
            sweep_rung(compliant),
            sweep_rung(compliant, solreffriction=(0.0, 0.0)),
        )

    def _build(self, scene: Scene, settings: Settings) -> _Built:
        try:
            key = _family_key(scene, settings)
            built = self._cache.get(key)
        except TypeError:
            _options(scene, settings)  # names the bad parameter if there is one
            raise
        if built is not None:
            self._cache.move_to_end(key)
            t0 = time.perf_counter()
            # everything mj_step reads, back to the compiled model's initial state; the
            # divergence counters too (contacts and sensors are recomputed by every step)
            mujoco.mj_setState(built.model, built.data, built.initial, _STATE)
            built.data.warning.number[:] = 0
            built.build_s = time.perf_counter() - t0
            return built
        t0 = time.perf_counter()
        o = _options(scene, settings)
        xml = mjcf(scene, settings)
        multi = not _single_contact(scene)
        model = mujoco.MjModel.from_xml_string(xml.replace("</mujoco>", _sensors(scene, multi) + "\n</mujoco>"))
        if o.invweight_scale != 1.0:
            model.body_invweight0[1:] *= o.invweight_scale
        data = mujoco.MjData(model)
        qadr, sadr = {}, {}
        column = _BODY0
        for index, body in enumerate(scene.bodies):
            if not isinstance(body.shape, Ground):
                jid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, f"x{index}")
                qadr[index] = int(model.jnt_qposadr[jid])
                sadr[index] = column
                column += 5
        closest = column if multi else _DIST
        if model.nsensordata != column + multi:  # pragma: no cover - fixed by _sensors()
            raise EngineError(f"sensor layout: {model.nsensordata} values, expected {column}", category="unsupported")
        order = _order(scene)
        gid1 = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, f"g{order[0]}")
        size = min(_size(b.shape) for b in scene.bodies if not isinstance(b.shape, Ground))
        initial = np.empty(mujoco.mj_stateSize(model, _STATE))
        mujoco.mj_getState(model, data, initial, _STATE)
        built = _Built(model, data, o, qadr, sadr, order, gid1, closest, initial, size, time.perf_counter() - t0)
        self._cache[key] = built
        if len(self._cache) > _CACHE_SIZE:
            self._cache.popitem(last=False)
        return built

    def replay(self, scene: Scene, settings: Settings | None = None) -> Replay:
        """Play the scene's impact until the bodies separate.

        The loop only steps and copies one row of sensor readings per step
        (contacts, pose and velocity at the start of the step); impulses are
        computed afterwards as the momentum change of body 1 minus the gravity
        impulse (exact for any integrator, since contact and gravity are the
        only forces), the slip from the post-step velocities at each step's
        contact point, and the penetration from the recorded distances.
        Raises EngineError on NaN, divergence, tunnelling, no contact or no
        separation within ``settings.max_steps``.
        """
        settings = settings or _default_settings()
        with _MODELS_LOCK:
            return self._replay(scene, settings)

    def _replay(self, scene: Scene, settings: Settings) -> Replay:
        built = self._build(scene, settings)
        model, data, o = built.model, built.data, built.options
        for index, a in built.qadr.items():
            body = scene.bodies[index]
            data.qpos[a : a + 3] = (body.position[0], body.position[1], body.angle)
            data.qvel[a : a + 3] = (body.velocity[0], body.velocity[1], body.omega)
        i1, i2 = built.order
        a1 = built.qadr[i1]
        c1 = built.sadr[i1]
        cu, cv = c1 + 2, c1 + 3  # body 1's velocity before the step
        dt = settings.dt
        g_dv = -scene.gravity * dt  # gravity's velocity change per step along z
        speed = max(max(math.hypot(*b.velocity) for b in scene.bodies), abs(g_dv), 1e-12)
        quiet_tol = 1e-12 * speed
        max_steps = settings.max_steps
        size = built.size
        rows = _rows(max_steps + 1, model.nsensordata)
        sd = data.sensordata
        qv = data.qvel
        contact_steps: list[int] = []
        append = contact_steps.append
        normal: tuple[float, float] | None = None
        last = 0
        step = 0
        separated = False
        step_fn = mujoco.mj_step
        t0 = time.perf_counter()
        for step in range(1, max_steps + 1):
            step_fn(model, data)
            rows[step] = sd
            if sd[_FOUND] and (abs(qv[a1] - sd[cu]) > quiet_tol or abs(qv[a1 + 1] - sd[cv] - g_dv) > quiet_tol):
                if not last:
                    # the frame's normal points from con.geom[0] into con.geom[1]
                    con = data.contact[0]
                    frame = con.frame
                    sign = 1.0 if int(con.geom[1]) == built.gid1 else -1.0
                    normal = (sign * float(frame[0]), sign * float(frame[2]))  # into body 1
                append(step)
                last = step
            elif last and step - last >= _SEPARATED_STEPS:
                separated = True
                break
        wall = time.perf_counter() - t0
        warned = data.warning.number
        for warning, what in _DIVERGED:
            if warned[warning] > 0:  # MuJoCo reset the data to the model's initial state
                raise EngineError(f"MuJoCo diverged: bad {what} (NaN, Inf or huge) within {step} steps")
        idx = np.array(contact_steps, dtype=np.intp)
        now = rows[idx] if contact_steps else rows[:0]  # readings of each contact step
        pen = -now[:, built.closest]
        max_pen = float(pen.max()) if contact_steps else 0.0
        if max_pen > 2.0 * size:
            deep = np.flatnonzero(pen > 2.0 * size)
            raise EngineError(
                f"tunnelling: penetration {pen[deep[0]]:.3g} m exceeds the body "
                f"thickness {2.0 * size:.3g} m at step {contact_steps[deep[0]]}",
                category="tunnelled",
            )
        if not math.isfinite(sum(data.qvel.tolist()) + sum(data.qpos.tolist())):  # NaN and Inf persist
            raise EngineError(f"MuJoCo diverged: NaN state within {step} steps", category="nan")
        if not contact_steps or normal is None:
            raise EngineError(f"no contact within {max_steps} steps", category="no-contact")
        if not separated:
            raise EngineError(f"no separation within {max_steps} steps ({wall:.3g} s)", category="no-separation")
        after = rows[idx + 1]  # velocities after each contact step (last + 2 <= step)
        max_ncon = int(now[:, _FOUND].max())
        n = np.array(normal)
        t = np.array([n[1], -n[0]])
        dv = after[:, cu : cv + 1] - now[:, cu : cv + 1]
        dv[:, 1] -= g_dv
        impulse = scene.bodies[i1].mass * dv.sum(axis=0)  # world (x, z) on body 1
        accumulated = scene.bodies[i1].mass * np.cumsum(dv, axis=0)  # the same after each contact step
        path = np.column_stack((-(accumulated @ t), accumulated @ n))
        i_n = float(impulse @ n)
        i_f = -float(impulse @ t)
        before = 0.0
        slip = np.zeros(len(contact_steps) + 1)
        for index, sign in ((i1, 1.0), (i2, -1.0)):
            c = built.sadr.get(index)
            if c is None:
                continue
            # S (eq. 11 sign): body 1's material point minus body 2's along the tangent, at the
            # step's contact point, lever arms from the pose the contact was found at
            rx = now[:, _PX] - now[:, c]
            rz = now[:, _PZ] - now[:, c + 1]
            u, v, w = after[:, c + 2], after[:, c + 3], after[:, c + 4]
            slip[1:] += sign * ((u - w * rz) * t[0] + (v + w * rx) * t[1])
            b = scene.bodies[index]
            before += sign * ((b.velocity[0] - b.omega * rz[0]) * t[0] + (b.velocity[1] + b.omega * rx[0]) * t[1])
        slip[0] = before
        history = slip
        final = after[-1]  # the state when the contact let go (before gravity acts on)
        bodies = []
        for index in range(2):
            c = built.sadr.get(index)
            if c is None:
                bodies.append(BodyState(0.0, 0.0, 0.0))
            else:
                bodies.append(BodyState(float(final[c + 2]), float(final[c + 3]), float(final[c + 4])))
        scale = max(abs(history[0]), speed)
        regime = regime_from_slip(history, tolerance=1e-4 * scale)
        notes = self._static_notes(scene, o)
        if contact_steps[0] > 1:
            notes.append(
                f"first contact constraint at step {contact_steps[0]}: the impact acts on a pose moved by "
                f"{contact_steps[0] - 1} step(s) (contact at zero distance makes no constraint with margin 0)"
            )
        if o.restitution == "one-step" and abs(history[-1]) > 1e-4 * scale and scene.mu > 0:
            notes.append(
                f"floating while sliding: the convex contact model adds a normal velocity of about "
                f"mu*|S_end| = {scene.mu * abs(history[-1]):.3g} m/s"
            )
        if max_pen > size:
            notes.append(f"deep penetration: {max_pen:.3g} m, more than the body half-thickness {size:.3g} m")
        if max_ncon > 1:
            notes.append(
                f"{max_ncon} coincident contacts: their force split (mj_contactForce) is ill-posed; "
                f"impulses are the momentum change"
            )
        return Replay(
            engine=self.name,
            version=self.version,
            settings=settings,
            bodies=tuple(bodies),
            impulse_normal=i_n,
            impulse_tangent=i_f,
            slip=history,
            regime=regime,
            max_penetration=max(max_pen, 0.0),
            steps=step,
            wall_s=wall,
            build_s=built.build_s,
            notes=tuple(notes),
            impulse_path=path,
        )

    @staticmethod
    def _static_notes(scene: Scene, o: _Options) -> list[str]:
        notes = []
        if o.restitution == "engine" and not o.solref_given:
            notes.append(
                f"MuJoCo has no restitution coefficient: solref {o.solref} ignores e = {scene.e} "
                f"(about 0.13 with the defaults)"
            )
        if o.cone == "pyramidal" and o.solreffriction is not None:
            notes.append("pyramidal cone: solreffriction is ignored, friction uses solref")
        if scene.mu_static is not None and scene.mu_static != scene.mu:
            notes.append(f"MuJoCo has one friction coefficient: mu_static = {scene.mu_static} ignored, mu = {scene.mu}")
        return notes


def _size(shape: Any) -> float:
    """Half-thickness of a shape, m: the overlap beyond which a contact has tunnelled."""
    if isinstance(shape, Disk):
        return shape.radius
    if isinstance(shape, Rod):
        return shape.thickness / 2.0
    if isinstance(shape, Box):
        return min(shape.width, shape.height) / 2.0
    return math.inf
