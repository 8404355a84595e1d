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
from collections import OrderedDict
from collections.abc import Mapping
from dataclasses import dataclass, replace
from typing import Any

import mujoco
import numpy as np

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
}
ACCEPTED_PARAMS: tuple[str, ...] = tuple(sorted(_DEFAULT_PARAMS))
"""Names accepted in ``Settings.params``."""

_SOLVERS = {"PGS": mujoco.mjtSolver.mjSOL_PGS, "CG": mujoco.mjtSolver.mjSOL_CG,
            "Newton": mujoco.mjtSolver.mjSOL_NEWTON}
_CONES = {"pyramidal": mujoco.mjtCone.mjCONE_PYRAMIDAL, "elliptic": mujoco.mjtCone.mjCONE_ELLIPTIC}
_INTEGRATORS = {"Euler": mujoco.mjtIntegrator.mjINT_EULER, "RK4": mujoco.mjtIntegrator.mjINT_RK4,
                "implicit": mujoco.mjtIntegrator.mjINT_IMPLICIT,
                "implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST}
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
        solver=p["solver"], cone=p["cone"], impratio=float(p["impratio"]), integrator=p["integrator"],
        noslip_iterations=int(p["noslip_iterations"]), tolerance=float(p["tolerance"]),
        solref=(solref[0], solref[1]), solimp=solimp, solreffriction=srf, margin=float(p["margin"]),
        restitution=mode, timeconst=timeconst, invweight_scale=float(p["invweight_scale"]),
        solref_given=given,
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
        return (f'<geom name="{name}" type="capsule" size="{shape.thickness / 2.0!r}" '
                f'fromto="{-h!r} 0 0 {h!r} 0 0"/>')
    if isinstance(shape, Box):
        if not (shape.width > 0 and shape.height > 0):
            raise ValueError(f"Box.width and Box.height must be positive, got {shape!r}")
        return (f'<geom name="{name}" type="box" '
                f'size="{shape.width / 2.0!r} {DEPTH!r} {shape.height / 2.0!r}"/>')
    raise ValueError(f"shape must be Disk, Rod, Box or Ground, got {type(shape).__name__}")


def _order(scene: Scene) -> tuple[int, int]:
    """(index of body 1, index of body 2): the ground is body 2; else the higher cg is body 1."""
    b0, b1 = scene.bodies
    if isinstance(b1.shape, Ground):
        return 0, 1
    if isinstance(b0.shape, Ground):
        return 1, 0
    return (0, 1) if b0.position[1] >= b1.position[1] else (1, 0)


def mjcf(scene: Scene, settings: Settings) -> str:
    """The MJCF model of the scene: only the two geoms, their joints and one contact pair."""
    o = _options(scene, settings)
    i1, i2 = _order(scene)
    if all(isinstance(b.shape, Ground) for b in scene.bodies):
        raise ValueError("Scene.bodies: at most one body may be the ground")
    parts = [
        "<mujoco model=\"impactbench\">",
        '<compiler angle="radian" inertiafromgeom="false"/>',
        f'<option timestep="{settings.dt!r}" gravity="0 0 {-scene.gravity!r}" iterations="{settings.iterations}"'
        f' solver="{o.solver}" cone="{o.cone}" impratio="{o.impratio!r}" integrator="{o.integrator}"'
        f' noslip_iterations="{o.noslip_iterations}" tolerance="{o.tolerance!r}"/>',
        '<default><geom contype="0" conaffinity="0"/></default>',
        "<worldbody>",
    ]
    for index, body in enumerate(scene.bodies):
        name = f"g{index}"
        if isinstance(body.shape, Ground):
            parts.append(f'<geom name="{name}" type="plane" size="{GROUND_HALF!r} {GROUND_HALF!r} 1"/>')
            continue
        if not (body.mass > 0 and math.isfinite(body.mass)):
            raise ValueError(f"SceneBody.mass must be positive and finite for a {type(body.shape).__name__}, "
                             f"got {body.mass!r}")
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
    pair = (f'<pair geom1="g{i2}" geom2="g{i1}" condim="3" friction="{_fmt((scene.mu, scene.mu, 0.0, 0.0, 0.0))}"'
            f' solref="{_fmt(o.solref)}" solimp="{_fmt(o.solimp)}" margin="{o.margin!r}"')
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
        if data.efc_force.size == 0 or data.efc_force[0] <= 0.0:
            if data.qvel[0] > 0 or data.qpos[0] > 0.1:
                return max(float(data.qvel[0]), 0.0)
    raise EngineError(f"calibration: no rebound with dampratio {dampratio!r}")


@functools.lru_cache(maxsize=256)
def calibrated_dampratio(e: float, dt: float, timeconst: float, integrator: str = "Euler") -> float:
    """The solref dampratio that makes MuJoCo's compliant contact (solref
    ``(timeconst, dampratio)``, ``solimp`` ``dmin = dmax = 0.9999``) bounce a
    point mass with restitution e at time step dt (s); found by bisection on
    log(dampratio) against the engine itself, cached per (e, dt, timeconst)."""
    if not 0.0 < e < 1.0:
        raise ValueError(f"e must be in (0, 1) for the compliant mapping, got {e!r}")
    model = mujoco.MjModel.from_xml_string(
        _CAL_XML.format(dt=dt, integrator=integrator, tc=timeconst, imp=MAX_IMP))
    model.body_invweight0[1] *= 1e-6
    data = mujoco.MjData(model)
    # e falls as dampratio grows; below dt/timeconst the spring is stiffer than the step resolves
    lo, hi = math.log(max(1e-4, dt / timeconst)), math.log(5.0)
    if not _bounce(model, data, math.exp(hi)) <= e <= _bounce(model, data, math.exp(lo)):
        raise EngineError(f"calibration: e = {e!r} out of reach at dt = {dt!r}, timeconst = {timeconst!r}")
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if _bounce(model, data, math.exp(mid)) > e:
            lo = mid
        else:
            hi = mid
        if hi - lo < 1e-12:
            break
    return math.exp(0.5 * (lo + hi))


@dataclass(slots=True)
class _Built:
    """A compiled model with its data and the ids the replay loop needs."""

    model: mujoco.MjModel
    data: mujoco.MjData
    qadr: dict[int, int]
    """Scene body index -> first qpos/qvel address (x, z, hinge)."""
    build_s: float


def _family_key(scene: Scene, settings: Settings) -> tuple[Any, ...]:
    """What the compiled model depends on: not the pose, velocity or name of the scene."""
    bodies = tuple(replace(b, position=(0.0, 0.0), angle=0.0, velocity=(0.0, 0.0), omega=0.0)
                   for b in scene.bodies)
    order = _order(scene)
    params = tuple(sorted((k, tuple(v) if isinstance(v, (list, tuple)) else v)
                          for k, v in settings.params.items()))
    return (bodies, order, scene.e, scene.mu, scene.gravity, settings.dt, settings.iterations, params)


class MujocoEngine:
    """Replays a Scene in MuJoCo (``mujoco`` Python bindings)."""

    name = "mujoco"

    def __init__(self) -> None:
        self._cache: OrderedDict[tuple[Any, ...], _Built] = OrderedDict()

    @property
    def version(self) -> str:
        """The MuJoCo version string."""
        return str(mujoco.__version__)

    def presets(self) -> Mapping[str, Settings]:
        """``default``: MuJoCo out of the box (timestep 0.002 s, 100 Newton
        iterations, pyramidal cone, solref (0.02, 1), margin 0; the scene's e is
        not mapped). ``accurate``: the one-step recipe (Newton restitution in one
        step), elliptic cone, tolerance 1e-12, a 1e-6 m margin so that a contact
        at zero distance acts in the first step, and the regularisation scaled
        by 1e-3 (``body_invweight0``) so that ``solimp`` dmax = 0.9999 is not
        the accuracy floor. ``compliant``: spring-damper with dampratio
        calibrated to e."""
        return {
            "default": Settings(dt=0.002, iterations=100, max_steps=5000, params={}, preset="default"),
            "accurate": Settings(
                dt=1e-4, iterations=100, max_steps=5000, preset="accurate",
                params={"restitution": "one-step", "cone": "elliptic", "solver": "Newton",
                        "tolerance": 1e-12, "margin": 1e-6, "invweight_scale": 1e-3},
            ),
            "compliant": Settings(
                dt=1e-4, iterations=100, max_steps=20000, preset="compliant",
                params={"restitution": "compliant", "timeconst": 2e-3, "cone": "elliptic",
                        "tolerance": 1e-12, "invweight_scale": 1e-3},
            ),
        }

    def _build(self, scene: Scene, settings: Settings) -> _Built:
        key = _family_key(scene, settings)
        built = self._cache.get(key)
        if built is not None:
            self._cache.move_to_end(key)
            t0 = time.perf_counter()
            mujoco.mj_resetData(built.model, built.data)
            built.build_s = time.perf_counter() - t0
            return built
        t0 = time.perf_counter()
        o = _options(scene, settings)
        model = mujoco.MjModel.from_xml_string(mjcf(scene, settings))
        if o.invweight_scale != 1.0:
            model.body_invweight0[1:] *= o.invweight_scale
        data = mujoco.MjData(model)
        qadr = {}
        for index, body in enumerate(scene.bodies):
            if not isinstance(body.shape, Ground):
                jid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, f"x{index}")
                qadr[index] = int(model.jnt_qposadr[jid])
        built = _Built(model, data, qadr, time.perf_counter() - t0)
        self._cache[key] = built
        if len(self._cache) > _CACHE_SIZE:
            self._cache.popitem(last=False)
        return built

    def replay(self, scene: Scene, settings: Settings | None = None) -> Replay:
        """Play the scene's impact until the bodies separate.

        Raises EngineError on NaN, divergence, tunnelling, no contact or no
        separation within ``settings.max_steps``.
        """
        settings = settings or self.presets()["default"]
        o = _options(scene, settings)
        built = self._build(scene, settings)
        model, data = built.model, built.data
        for index, body in enumerate(scene.bodies):
            if index in built.qadr:
                a = built.qadr[index]
                data.qpos[a:a + 3] = (body.position[0], body.position[1], body.angle)
                data.qvel[a:a + 3] = (body.velocity[0], body.velocity[1], body.omega)
        i1, i2 = _order(scene)
        notes = self._static_notes(scene, o)
        dt = settings.dt
        force = np.zeros(6)
        impulse = np.zeros(3)  # world frame, on body 1, from mj_contactForce
        gen_impulse = np.zeros(2)  # world x, z impulse on body 1 from M*qacc - qfrc_smooth
        mqacc = np.zeros(model.nv)
        a1 = built.qadr.get(i1)
        a2 = built.qadr.get(i2)
        normal = tangent = None
        slip: list[float] = []
        max_pen = 0.0
        quiet = 0
        touched = False
        first_step: int | None = None
        steps = 0
        size = min(_size(b.shape) for b in scene.bodies if not isinstance(b.shape, Ground))
        t0 = time.perf_counter()
        for steps in range(1, settings.max_steps + 1):
            qpos_before = data.qpos.copy()
            mujoco.mj_step(model, data)
            ncon = data.ncon
            step_impulse = np.zeros(3)
            pos = np.zeros(3)
            for j in range(ncon):
                con = data.contact[j]
                mujoco.mj_contactForce(model, data, j, force)
                frame = con.frame.reshape(3, 3)
                step_impulse += frame.T @ force[:3] * dt
                pos += con.pos
                max_pen = max(max_pen, -float(con.dist))
            if not np.all(np.isfinite(data.qvel)) or not np.all(np.isfinite(data.qpos)):
                raise EngineError(f"MuJoCo diverged: NaN state at step {steps}")
            if data.warning[mujoco.mjtWarning.mjWARN_BADQACC].number > 0:
                raise EngineError(f"MuJoCo diverged: bad qacc at step {steps}")
            if max_pen > size:
                raise EngineError(f"tunnelling: penetration {max_pen:.3g} m exceeds the body half-thickness {size:.3g} m")
            mujoco.mj_mulM(model, data, mqacc, data.qacc)
            gen = (mqacc - data.qfrc_smooth) * dt
            if a1 is not None:
                step_gen = gen[a1:a1 + 2]
            else:  # body 1 is never the ground (see _order); kept for completeness
                step_gen = -gen[a2:a2 + 2] if a2 is not None else np.zeros(2)
            active = ncon > 0 and float(np.linalg.norm(step_gen)) > 0.0
            if active:
                if not touched:
                    first_step = steps
                    n3 = data.contact[0].frame[:3]
                    normal = np.array([n3[0], n3[2]])  # scene frame, into body 1
                    tangent = np.array([normal[1], -normal[0]])
                    slip.append(self._slip(scene, data, built, i1, i2, pos / ncon, normal, tangent, qpos_before, before=True))
                touched = True
                quiet = 0
                impulse += step_impulse
                gen_impulse += step_gen
                slip.append(self._slip(scene, data, built, i1, i2, pos / ncon, normal, tangent, qpos_before))
            elif touched:
                quiet += 1
                if quiet >= _SEPARATED_STEPS:
                    break
        else:
            wall = time.perf_counter() - t0
            if not touched:
                raise EngineError(f"no contact within {settings.max_steps} steps")
            raise EngineError(f"no separation within {settings.max_steps} steps ({wall:.3g} s)")
        wall = time.perf_counter() - t0
        if normal is None or tangent is None:  # pragma: no cover - set at the first contact
            raise EngineError("contact frame missing")
        i_n = float(gen_impulse @ normal)
        i_f = -float(gen_impulse @ tangent)
        cf_n = float(impulse[0] * normal[0] + impulse[2] * normal[1])
        cf_f = -float(impulse[0] * tangent[0] + impulse[2] * tangent[1])
        if math.hypot(cf_n - i_n, cf_f - i_f) > 1e-6 * max(abs(i_n), 1e-9):
            notes.append(f"mj_contactForce sums to (I_N, I_F) = ({cf_n:.6g}, {cf_f:.6g}) N*s, not the "
                         f"momentum change ({i_n:.6g}, {i_f:.6g}) N*s: redundant contacts or near-hard "
                         f"regularisation make the force split ill-posed; the momentum change is reported")
        bodies = []
        for index in range(2):
            if index in built.qadr:
                a = built.qadr[index]
                bodies.append(BodyState(float(data.qvel[a]), float(data.qvel[a + 1]), float(data.qvel[a + 2])))
            else:
                bodies.append(BodyState(0.0, 0.0, 0.0))
        history = np.array(slip, dtype=np.float64)
        scale = max(abs(history[0]), max(math.hypot(*b.velocity) for b in scene.bodies), 1e-9)
        regime = regime_from_slip(history, tolerance=1e-4 * scale)
        if first_step is not None and first_step > 1:
            notes.append(f"first contact constraint at step {first_step}: the impact acts on a pose moved by "
                         f"{first_step - 1} step(s) (contact at zero distance makes no constraint with margin 0)")
        if o.restitution == "one-step" and regime == "sliding" and scene.mu > 0:
            notes.append(f"floating while sliding: the convex contact model adds a normal velocity of about "
                         f"mu*|S_end| = {scene.mu * abs(history[-1]):.3g} m/s")
        return Replay(
            engine=self.name, version=self.version, settings=settings, bodies=tuple(bodies),
            impulse_normal=i_n, impulse_tangent=i_f, slip=history, regime=regime,
            max_penetration=max(max_pen, 0.0), steps=steps, wall_s=wall, build_s=built.build_s,
            notes=tuple(notes),
        )

    @staticmethod
    def _static_notes(scene: Scene, o: _Options) -> list[str]:
        notes = []
        if o.restitution == "engine" and not o.solref_given:
            notes.append(f"MuJoCo has no restitution coefficient: solref {o.solref} ignores e = {scene.e} "
                         f"(about 0.13 with the defaults)")
        if o.cone == "pyramidal" and o.solreffriction is not None:
            notes.append("pyramidal cone: solreffriction is ignored, friction uses solref")
        if scene.mu_static is not None and scene.mu_static != scene.mu:
            notes.append(f"MuJoCo has one friction coefficient: mu_static = {scene.mu_static} ignored, mu = {scene.mu}")
        return notes

    @staticmethod
    def _slip(scene: Scene, data: mujoco.MjData, built: _Built, i1: int, i2: int, point3: Any,
              normal: Any, tangent: Any, qpos_before: Any, before: bool = False) -> float:
        """S (eq. 11 sign): velocity of body 1's material point minus body 2's, along the
        tangent, at the contact point of the step (lever arms from the pose the contact was found at)."""
        px, py = float(point3[0]), float(point3[2])
        vel = []
        for index in (i1, i2):
            if index not in built.qadr:
                vel.append(np.zeros(2))
                continue
            a = built.qadr[index]
            if before:
                b = scene.bodies[index]
                u, v, w = b.velocity[0], b.velocity[1], b.omega
            else:
                u, v, w = data.qvel[a], data.qvel[a + 1], data.qvel[a + 2]
            cx, cy = qpos_before[a], qpos_before[a + 1]
            vel.append(np.array([u - w * (py - cy), v + w * (px - cx)]))
        return float((vel[0] - vel[1]) @ tangent)


def _size(shape: Any) -> float:
    """Half-thickness of a shape, m: the overlap beyond which a contact has tunnelled."""
    if isinstance(shape, Disk):
        return shape.radius
    if isinstance(shape, Rod):
        return shape.thickness / 2.0
    if isinstance(shape, Box):
        return min(shape.width, shape.height) / 2.0
    return math.inf
