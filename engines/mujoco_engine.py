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
import time
from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any

import mujoco
import numpy as np

from impactbench.engine_api import (
    SEPARATED_STEPS,
    SWEEP_DTS,
    BodyState,
    EngineBase,
    EngineError,
    Limits,
    Param,
    Settings,
    Trace,
    check_params,
    choice,
    contact_pair,
    make_param,
    number,
    numbers,
    sweep_rung,
)
from impactbench.scene import Box, Disk, Ground, Rod, Scene, radius_of_gyration

__all__ = [
    "ACCEPTED_PARAMS",
    "SCHEMA",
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
_OPTIONAL = "None, or "


def _optional(rule: tuple[Any, str]) -> tuple[Any, str]:
    check, text = rule
    return (lambda value: value is None or check(value)), _OPTIONAL + text


SCHEMA: Mapping[str, Param] = MappingProxyType(
    {
        "solver": make_param("Newton", choice(*_SOLVERS), "constraint solver"),
        "cone": make_param("pyramidal", choice(*_CONES), "friction cone"),
        "impratio": make_param(1.0, number(1.0), "frictional-to-normal impedance ratio (elliptic cone)"),
        "integrator": make_param("Euler", choice(*_INTEGRATORS), "time integrator"),
        "noslip_iterations": make_param(0, number(0, integer=True), "iterations of the noslip post-solver"),
        "tolerance": make_param(1e-8, number(0.0), "solver tolerance"),
        "solref": make_param(None, _optional(numbers(2)), "contact solref (None: from the restitution recipe)"),
        "solimp": make_param(None, _optional(numbers(5)), "contact solimp (None: from the restitution recipe)"),
        "solreffriction": make_param(None, _optional(numbers(2)), "friction solref, (0, 0) = follow solref"),
        "margin": make_param(0.0, number(0.0), "contact margin, m"),
        "restitution": make_param("engine", choice(*_RESTITUTION), "restitution recipe (module docstring)"),
        "timeconst": make_param(None, _optional(number(0.0, open_lo=True)), "compliant recipe's time constant, s"),
        "invweight_scale": make_param(1.0, number(0.0, 1.0, open_lo=True), "factor on body_invweight0"),
        "ccd_tolerance": make_param(1e-6, number(0.0, open_lo=True), "convex collider tolerance"),
        "ccd_iterations": make_param(35, number(1, integer=True), "convex collider iterations"),
    }
)
"""The settings schema: MuJoCo's own defaults for its options, the adapter's recipes."""
ACCEPTED_PARAMS: tuple[str, ...] = tuple(sorted(SCHEMA))
"""Names accepted in ``Settings.params``."""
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


def _floats(value: Any) -> tuple[float, ...]:
    return tuple(float(v) for v in value)


def _options(scene: Scene, settings: Settings, p: Mapping[str, Any] | None = None) -> _Options:
    """Checked ``settings.params`` (``p`` if already checked) with solref/solimp derived from the scene's e."""
    if p is None:
        p = check_params("mujoco", SCHEMA, settings.params)
    dt, e = settings.dt, scene.e
    solimp = _floats(p["solimp"]) if p["solimp"] is not None else None
    srf = _floats(p["solreffriction"]) if p["solreffriction"] is not None else None
    given = p["solref"] is not None
    solref = _floats(p["solref"]) if given else None
    timeconst = None if p["timeconst"] is None else float(p["timeconst"])
    mode = p["restitution"]
    if float(p["invweight_scale"]) != 1.0 and p["solver"] == "PGS":
        raise ValueError(
            "Settings.params.invweight_scale must be 1 with the PGS solver: with scaled body weights, "
            "an elliptic cone and impratio 100 PGS applies no friction to a sliding sphere "
            "(u' = 3.000000 instead of 2.4525 with MuJoCo's own weights)"
        )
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


def mjcf_head(model: str, gravity: float, settings: Settings, o: _Options) -> list[str]:
    """The MJCF lines up to ``<worldbody>``: the compiler and the solver options (gravity
    along -z, m/s^2), no collisions by default (the scene's one contact pair is explicit)."""
    return [
        f'<mujoco model="{model}">',
        '<compiler angle="radian" inertiafromgeom="false"/>',
        (
            f'<option timestep="{settings.dt!r}" gravity="0 0 {-gravity!r}"'
            f' iterations="{settings.iterations}" solver="{o.solver}" cone="{o.cone}"'
            f' impratio="{o.impratio!r}" integrator="{o.integrator}"'
            f' noslip_iterations="{o.noslip_iterations}" tolerance="{o.tolerance!r}"'
            f' ccd_tolerance="{o.ccd_tolerance!r}" ccd_iterations="{o.ccd_iterations}"/>'
        ),
        '<default><geom contype="0" conaffinity="0"/></default>',
        "<worldbody>",
    ]


def mjcf(scene: Scene, settings: Settings) -> str:
    """The MJCF model of the scene: only the two geoms, their joints and one contact pair."""
    o = _options(scene, settings)
    i1, i2 = contact_pair(scene)
    parts = mjcf_head("impactbench", scene.gravity, settings, o)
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


DAMPRATIOS_KEPT = 4096
"""Calibrated dampratios a process keeps (one per e, time step, time constant and integrator).
A worker replays a family's scenes once per ladder rung: the cache must hold every e of a
family at each calibrated time step, else every rung calibrates again (2 ms each); 256 held a
full-suite family (160 samples) but not one of 400 (802 calibrations for 408 scenes)."""


@functools.lru_cache(maxsize=DAMPRATIOS_KEPT)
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
    gid1: int
    """Geom id of body 1."""
    closest: int
    """Column of the smallest contact distance (contact 0's if there is only one contact)."""
    initial: Any
    """The integration state right after compilation (mjSTATE_INTEGRATION)."""
    buffer: Any = None
    """Flat buffer of per-step sensordata rows, grown on demand."""

    def rows(self, steps: int) -> Any:
        """A (steps, nsensordata) view of the row buffer (contents undefined)."""
        width = self.model.nsensordata
        need = steps * width
        if self.buffer is None or self.buffer.size < need:
            self.buffer = np.empty(need)
        return self.buffer[:need].reshape(steps, width)


_VERSION = str(mujoco.__version__)
_MINVAL = 1e-15
"""MuJoCo's mjMINVAL: the smallest mass and moment of inertia of a moving body."""
_COMPLIANT: Mapping[str, Any] = MappingProxyType(
    {
        "restitution": "compliant",
        "timeconst": 2e-3,
        "cone": "elliptic",
        "tolerance": 1e-12,
        "invweight_scale": 1e-3,
        "ccd_tolerance": 1e-12,
        "ccd_iterations": 1000,
    }
)
"""The compliant recipe's params (the presets ``compliant`` and ``compliant-soft-friction``)."""


class MujocoEngine(EngineBase[_Built]):
    """Replays a Scene in MuJoCo (``mujoco`` Python bindings).

    Compiled models are cached per scene family (everything but pose and
    velocity) by the harness, shared by all instances of a process, so
    ``get_engine("mujoco")`` called per request still reuses them.
    """

    name = "mujoco"
    SPATIAL = "impactbench.engines.mujoco3d_engine:Mujoco3DEngine"
    """The 3-D replay (:mod:`impactbench.engine3d`)."""
    PARAMS = SCHEMA
    LIMITS = Limits(min_size=1e-5, max_size=1e4, min_mass=1e-12, max_mass=1e12, max_speed=1e4)
    """Measured with the accurate preset (docs/engines/mujoco.md): a sliding sphere of
    radius 1e-5..1e5 m, 1e-12..1e12 kg and 1e-6..1e4 m/s gives the same answer
    (its floating, 0.325 C0 from newton-lcp) at every scale; radius 1e-6 m and
    1e5 m/s diverge; a rod 2e-6 m thick is off by 0.65, one 2e-5 m thick by 5e-8.
    A moment of inertia below mjMINVAL is refused too (:meth:`check_scene`)."""
    ACCURACY = MappingProxyType(
        {
            "accurate": {"sliding": 0.2, "sticking": 5e-7},  # measured 0.10 (floating), 2.9e-7
            "default": {"sliding": 0.5, "sticking": 0.5},  # measured 0.46, 0.43
        }
    )

    def check_scene(self, scene: Scene) -> None:
        """MuJoCo refuses a moving body whose mass or moment of inertia is below
        mjMINVAL (1e-15) with an error that names no scene field: name it here."""
        for i, body in enumerate(scene.bodies):
            if isinstance(body.shape, Ground):
                continue
            inertia = body.mass * radius_of_gyration(body) ** 2
            if inertia < _MINVAL:
                raise EngineError(
                    f"scene.bodies[{i}].mass x k**2 = {inertia:.3g} kg m**2 (its size and mass) is below "
                    f"MuJoCo's smallest moment of inertia mjMINVAL = {_MINVAL:g}",
                    category="unsupported",
                )

    CACHE_SIZE = 32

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
        the accuracy floor (with the Newton solver; PGS refuses the scaling),
        and the convex collider's tolerance 1e-12. ``compliant``: spring-damper
        with dampratio calibrated to e, friction driven to zero slip in one step
        (``solreffriction`` -dmax/dt); ``compliant-soft-friction``: the same with
        friction following the contact's own solref (``solreffriction`` (0, 0))."""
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
            "compliant": Settings(dt=1e-4, iterations=100, max_steps=20000, preset="compliant", params=_COMPLIANT),
            "compliant-soft-friction": Settings(
                dt=1e-4,
                iterations=100,
                max_steps=20000,
                preset="compliant-soft-friction",
                params={**_COMPLIANT, "solreffriction": (0.0, 0.0)},
            ),
        }

    def sweep(self) -> tuple[Settings, ...]:
        """The settings ladder: MuJoCo's defaults over the time steps of
        :data:`~impactbench.engine_api.SWEEP_DTS` down to 1e-4 s (at 1e-5 s they
        cost the most and were on no Pareto front: ``benchmarks/bench_runner.py
        --project``) and with 1 and 10 iterations,
        solref time constants 5 and 10 ms, a harder solimp and noslip; the
        one-step recipe (``accurate``) over the time steps, with a pyramidal
        cone, the PGS and CG solvers, impratio 10 and 100 and noslip; and the
        compliant recipe with one-step friction and with friction on the
        contact's own solref (``solreffriction`` (0, 0)) (23 settings)."""
        presets = self.presets()
        base, accurate, compliant = presets["default"], presets["accurate"], presets["compliant"]
        return (
            *(sweep_rung(base, dt=dt) for dt in SWEEP_DTS if dt >= 1e-4),
            *(sweep_rung(base, iterations=n) for n in (1, 10)),
            *(sweep_rung(base, solref=(tc, 1.0)) for tc in (0.005, 0.01)),
            sweep_rung(base, solimp=(0.99, 0.999, 0.001, 0.5, 2.0)),
            sweep_rung(base, noslip_iterations=10),
            *(sweep_rung(accurate, dt=dt) for dt in SWEEP_DTS),
            sweep_rung(accurate, cone="pyramidal"),
            sweep_rung(accurate, solver="PGS", invweight_scale=1.0),
            sweep_rung(accurate, solver="CG"),
            *(sweep_rung(accurate, impratio=ratio) for ratio in (10.0, 100.0)),
            sweep_rung(accurate, noslip_iterations=10),
            sweep_rung(compliant),
            sweep_rung(presets["compliant-soft-friction"]),
        )

    def build(self, scene: Scene, settings: Settings, params: Mapping[str, Any]) -> _Built:
        """Compile the scene's MJCF with the readout sensors."""
        o = _options(scene, settings, params)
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
        gid1 = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, f"g{contact_pair(scene)[0]}")
        initial = np.empty(mujoco.mj_stateSize(model, _STATE))
        mujoco.mj_getState(model, data, initial, _STATE)
        return _Built(model, data, o, qadr, sadr, gid1, closest, initial)

    def bare_loop(self, world: _Built, settings: Settings, steps: int) -> float:
        """``steps`` bare ``mj_step`` calls, s (the readout sensors are part of the model)."""
        step, model, data = mujoco.mj_step, world.model, world.data
        t0 = time.perf_counter()
        for _ in range(steps):
            step(model, data)
        return time.perf_counter() - t0

    def reset(self, world: _Built, scene: Scene, settings: Settings, params: Mapping[str, Any]) -> None:
        """Everything mj_step reads back to the compiled model's initial state (the
        divergence counters too), then the scene's poses and velocities."""
        model, data = world.model, world.data
        mujoco.mj_setState(model, data, world.initial, _STATE)
        data.warning.number[:] = 0
        for index, a in world.qadr.items():
            body = scene.bodies[index]
            data.qpos[a : a + 3] = (body.position[0], body.position[1], body.angle)
            data.qvel[a : a + 3] = (body.velocity[0], body.velocity[1], body.omega)

    def run(self, world: _Built, scene: Scene, settings: Settings, params: Mapping[str, Any]) -> Trace:
        """Step until separation. The loop only steps and copies one row of
        sensor readings per step (contacts, pose and velocity at the start of
        the step); impulses are computed afterwards as the momentum change of
        body 1 minus the gravity impulse (exact for any integrator, since
        contact and gravity are the only forces), the slip from the post-step
        velocities at each step's contact point, and the penetration from the
        recorded distances. Raises EngineError when MuJoCo reports divergence."""
        model, data = world.model, world.data
        i1 = contact_pair(scene)[0]
        a1 = world.qadr[i1]
        c1 = world.sadr[i1]
        cu, cv = c1 + 2, c1 + 3  # body 1's velocity before the step
        g_dv = -scene.gravity * settings.dt  # gravity's velocity change per step along z
        speed = max(max(math.hypot(*b.velocity) for b in scene.bodies), abs(g_dv), 1e-12)
        quiet_tol = 1e-12 * speed
        max_steps = settings.max_steps
        rows = world.rows(max_steps + 2)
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
                    sign = 1.0 if int(con.geom[1]) == world.gid1 else -1.0
                    normal = _in_plane(sign * float(frame[0]), sign * float(frame[2]), step)  # into body 1
                append(step)
                last = step
            elif last and step - last >= SEPARATED_STEPS:
                separated = True
                break
        wall = time.perf_counter() - t0
        if not separated:  # the row after the last step: the sensors at the state the budget ended in
            mujoco.mj_forward(model, data)
            rows[step + 1] = sd
        warned = data.warning.number
        for warning, what in _DIVERGED:
            if warned[warning] > 0:  # MuJoCo reset the data to the model's initial state
                raise EngineError(f"MuJoCo diverged: bad {what} (NaN, Inf or huge) within {step} steps")
        trace = _read_rows(world, scene, rows, contact_steps, normal or (0.0, 1.0), g_dv)
        trace.steps, trace.wall_s, trace.separated = step, wall, separated
        trace.notes += self._notes(scene, world.options, trace, contact_steps)
        return trace

    @staticmethod
    def _notes(scene: Scene, o: _Options, trace: Trace, contact_steps: list[int]) -> list[str]:
        """MuJoCo's distortions in this replay, from its options and the trace."""
        notes = []
        if o.cone == "pyramidal" and o.solreffriction is not None:
            notes.append("pyramidal cone: solreffriction is ignored, friction uses solref")
        if contact_steps and contact_steps[0] > 1:
            notes.append(
                f"first contact constraint at step {contact_steps[0]}: the impact acts on a pose moved by "
                f"{contact_steps[0] - 1} step(s) (contact at zero distance makes no constraint with margin 0)"
            )
        return notes


def _in_plane(nx: float, nz: float, step: int) -> tuple[float, float]:
    """The first contact's normal (x, z) as a unit vector; EngineError ``tunnelled`` when it leaves
    the x-z plane: the bodies' cores (a capsule's axis) crossed within one step, where the
    collider's normal is out of the plane and the planar joints take no impulse."""
    norm = math.hypot(nx, nz)
    if not norm > 0.5:
        raise EngineError(
            f"the bodies' cores crossed within one step: MuJoCo's contact normal at step {step} leaves "
            f"the x-z plane (in-plane part {norm:.3g} of 1), so no planar contact impulse acts",
            category="tunnelled",
        )
    return nx / norm, nz / norm


def _restitution_note(world: _Built, scene: Scene, now: Any, after: Any, n: tuple[float, float]) -> list[str]:
    """The replay's miss of Newton's C_end = -e*C0, measured at the first and last
    contact steps' contact points: MuJoCo's own restitution (solref ignores e),
    or the recipes' floating while sliding."""
    o = world.options
    i1, i2 = contact_pair(scene)
    first, last, final = now[0].tolist(), now[-1].tolist(), after[-1].tolist()
    closing = []
    for row, velocities in ((first, None), (last, final)):
        c = 0.0
        for index, sign in ((i1, 1.0), (i2, -1.0)):
            col = world.sadr.get(index)
            if col is None:
                continue
            rx, rz = row[_PX] - row[col], row[_PZ] - row[col + 1]
            b = scene.bodies[index]
            u, v, w = (b.velocity[0], b.velocity[1], b.omega) if velocities is None else velocities[col + 2 : col + 5]
            c -= sign * ((u - w * rz) * n[0] + (v + w * rx) * n[1])
        closing.append(c)
    c0, c_end = closing
    if o.restitution == "engine" and not o.solref_given:
        return [
            f"MuJoCo has no restitution coefficient: solref {o.solref} ignores e = {scene.e:g}; "
            f"the contact separated at {_separation(c0, c_end)}"
        ]
    scale = max(abs(c0), *(math.hypot(*b.velocity) for b in scene.bodies), 1e-12)
    if abs(c_end + scene.e * c0) <= 1e-4 * scale:
        return []
    return [
        f"the contact separates at {-c_end:.4g} m/s where Newton's e*C0 is {scene.e * c0:.4g} m/s "
        "(the convex soft contact floats while sliding)"
    ]


def _separation(c0: float, c_end: float) -> str:
    """The contact's separating speed, as a fraction of C0 when C0 (the approach) is positive."""
    return f"-C_end/C0 = {-c_end / c0:.3g}" if c0 > 0 else f"C_end = {c_end:.3g} m/s after C0 = {c0:.3g} m/s"


def _read_rows(
    world: _Built, scene: Scene, rows: Any, contact_steps: list[int], normal: tuple[float, float], g_dv: float
) -> Trace:
    """The trace from the sensor rows of the contact steps (steps, timing and
    separation are filled in by the caller)."""
    i1, i2 = contact_pair(scene)
    c1 = world.sadr[i1]
    cu, cv = c1 + 2, c1 + 3
    idx = np.array(contact_steps, dtype=np.intp)
    now = rows[idx] if contact_steps else rows[:0]  # readings of each contact step
    after = rows[idx + 1] if contact_steps else rows[:0]  # velocities after each contact step
    if not contact_steps:  # the harness reports the missing contact
        bodies = tuple(
            BodyState(*b.velocity, b.omega) if c is not None else BodyState(0.0, 0.0, 0.0)
            for b, c in ((b, world.sadr.get(k)) for k, b in enumerate(scene.bodies))
        )
        return Trace(bodies, np.zeros(1), np.zeros((0, 2)), 0.0, 0, 0.0, 0, False)
    max_pen = float((-now[:, world.closest]).max())
    n = np.array(normal)
    t = np.array([n[1], -n[0]])
    dv = after[:, cu : cv + 1] - now[:, cu : cv + 1]
    dv[:, 1] -= g_dv
    impulse = scene.bodies[i1].mass * dv.sum(axis=0)  # world (x, z) on body 1
    accumulated = scene.bodies[i1].mass * np.cumsum(dv, axis=0)  # the same after each contact step
    path = np.column_stack((-(accumulated @ t), accumulated @ n))
    path[-1] = (-float(impulse @ t), float(impulse @ n))
    before = 0.0
    slip = np.zeros(len(contact_steps) + 1)
    for index, sign in ((i1, 1.0), (i2, -1.0)):
        c = world.sadr.get(index)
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
    notes = _restitution_note(world, scene, now, after, normal)
    final = after[-1]  # the state when the contact let go (before gravity acts on)
    states: list[BodyState] = []
    for index in range(2):
        c = world.sadr.get(index)
        if c is None:
            states.append(BodyState(0.0, 0.0, 0.0))
        else:
            states.append(BodyState(float(final[c + 2]), float(final[c + 3]), float(final[c + 4])))
    max_ncon = int(now[:, _FOUND].max())
    if max_ncon > 1:
        notes.append(
            f"{max_ncon} coincident contacts: their force split (mj_contactForce) is ill-posed; "
            f"impulses are the momentum change"
        )
    return Trace(tuple(states), slip, path, max_pen, 0, 0.0, len(contact_steps), False, notes=notes)
