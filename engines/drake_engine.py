"""Replay a Scene in Drake (pydrake): each free body on a PlanarJoint in the world's x-y plane.

Drake's contact model, read from the MultibodyPlant documentation and measured
with this adapter:

- contact is compliant point contact: a normal force ``f = k x (1 + d xdot)``
  from the overlap ``x`` (stiffness ``k``, N/m; Hunt-Crossley dissipation ``d``,
  s/m), or for the SAP approximation ``f = k x + tau k xdot`` (a relaxation
  time ``tau``, s); there is **no coefficient of restitution**: the bounce
  follows from ``d`` (or ``tau``), the approach speed and, for the discrete
  solvers, how many steps the contact lasts;
- a pair's stiffness is ``k1 k2 / (k1 + k2)``, its dissipation
  ``(k2 d1 + k1 d2) / (k1 + k2)``, its friction ``2 mu1 mu2 / (mu1 + mu2)``
  (``CalcContactFrictionFromSurfaceProperties``); the adapter gives both
  geometries ``2k``, ``d`` and ``mu``, so the pair has exactly ``k``, ``d`` and ``mu``;
- discrete solvers: TAMSI (regularised friction, stiction tolerance), SAP (a
  convex approximation), and the SAP-solved ``similar`` and ``lagged``
  (Drake's default) approximations of Hunt-Crossley; ``continuous`` is the
  plant without a time step, integrated with error control;
- one coefficient of friction is used (the dynamic one, for point contact).

A disk is a sphere (its in-plane contact is the cylinder's), a rod a capsule,
a box a box ``depth`` m deep along z, the ground a half-space.

**Calibrated restitution** (``restitution = "calibrated"``): the contact's
stiffness is chosen per scene so that an undamped contact would last
``contact_steps`` steps (``k = m_eff (pi / (contact_steps dt))**2`` with the
effective normal mass ``m_eff = 1/b`` of eq. 13), and the dissipation so that
a frictionless central impact bounces with the scene's ``e``. The normal
contact is then scale-free: the bounce depends only on ``d C0`` (or ``tau
omega``) and on the steps per contact, so :func:`calibration` finds the
dimensionless dissipation once per solver, ``contact_steps`` and ``e``, by
false position on a unit plant (mass 1 kg, stiffness 1 N/m, approach 1 m/s) run by
the same Drake solver, and the adapter scales it by the scene's ``C0`` (or
``omega``). ``restitution = "ignored"`` uses ``point_stiffness``,
``hunt_crossley_dissipation`` and ``relaxation_time`` as given (Drake's
defaults: 1e6 N/m, 50 s/m, 0.1 s).

Settings ``params`` (see :data:`PARAMS`): ``approximation``, ``restitution``,
``contact_steps``, ``point_stiffness``, ``hunt_crossley_dissipation``,
``relaxation_time``, ``sap_near_rigid_threshold``, ``stiction_tolerance``,
``accuracy`` (the continuous integrator's), ``depth`` and the loop's
``lead_in``, ``lead_in_depth``, ``separation_steps``.
"""

from __future__ import annotations

import functools
import logging
import math
import time
from collections.abc import Hashable, Mapping
from importlib.metadata import version as _package_version
from types import MappingProxyType
from typing import Any

import numpy as np
from pydrake.geometry import AddContactMaterial, Capsule, HalfSpace, ProximityProperties, RoleAssign, Sphere
from pydrake.geometry import Box as DrakeBox
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.plant import AddMultibodyPlant, CoulombFriction, MultibodyPlantConfig
from pydrake.multibody.tree import PlanarJoint, SpatialInertia, UnitInertia
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder

from impactbench.engine_api import (
    SWEEP_DTS,
    EngineBase,
    EngineError,
    Limits,
    Param,
    Settings,
    Trace,
    choice,
    contact_pair,
    number,
    sweep_rung,
)
from impactbench.routh import approach_velocities, impact_constants
from impactbench.scene import Box, Disk, Ground, Rod, Scene, SceneBody, contact, radius_of_gyration

from ._planar_loop import LOOP_PARAMS, ContactPoint, State, free_bodies, run_world, start_states

logging.getLogger("drake").addFilter(
    lambda record: "half spaces are not currently supported for deformable" not in record.getMessage()
)
"""The scenes hold no deformable bodies: Drake's warning that its ground half-space takes no
part in deformable contact says nothing about them."""

__all__ = [
    "APPROXIMATIONS",
    "PARAMS",
    "SCHEMA",
    "DrakeEngine",
    "calibrated_law",
    "calibration",
    "config",
    "contact_law",
    "ignored_law",
    "properties",
]

APPROXIMATIONS = ("tamsi", "sap", "similar", "lagged", "continuous")
"""Drake's discrete contact approximations, and ``continuous`` (no time step)."""

SCHEMA: Mapping[str, Param] = MappingProxyType(
    {
        "approximation": Param("lagged", *choice(*APPROXIMATIONS), "discrete contact approximation, or continuous"),
        "restitution": Param("ignored", *choice("ignored", "calibrated"), "how the scene's e is used"),
        "contact_steps": Param(20, *number(2, integer=True), "steps per undamped contact half-period (calibrated)"),
        "point_stiffness": Param(1e6, *number(0.0, open_lo=True), "pair stiffness when e is ignored, N/m"),
        "hunt_crossley_dissipation": Param(50.0, *number(0.0), "pair dissipation when e is ignored, s/m"),
        "relaxation_time": Param(0.1, *number(0.0), "SAP's relaxation time when e is ignored, s"),
        "sap_near_rigid_threshold": Param(1.0, *number(0.0), "SAP's near-rigid regime parameter"),
        "stiction_tolerance": Param(1e-4, *number(0.0, open_lo=True), "TAMSI's friction regularisation, m/s"),
        "accuracy": Param(1e-8, *number(0.0, open_lo=True), "the continuous integrator's target accuracy"),
        "depth": Param(0.1, *number(0.0, open_lo=True), "extent of boxes along z, m"),
        **LOOP_PARAMS,
    }
)
"""The settings schema: accepted ``Settings.params`` keys, Drake's own defaults
(the plant's and ``DefaultProximityProperties``), rules."""
PARAMS: Mapping[str, Any] = MappingProxyType({name: p.default for name, p in SCHEMA.items()})

_VERSION = f"Drake {_package_version('drake')} (pydrake)"


# ---------------------------------------------------------------------------
# Plants
# ---------------------------------------------------------------------------


def config(approximation: str, dt: float, params: Mapping[str, Any]) -> MultibodyPlantConfig:
    continuous = approximation == "continuous"
    return MultibodyPlantConfig(
        time_step=0.0 if continuous else dt,
        contact_model="point",
        discrete_contact_approximation="" if continuous else approximation,
        sap_near_rigid_threshold=float(params["sap_near_rigid_threshold"]),
        stiction_tolerance=float(params["stiction_tolerance"]),
        use_sampled_output_ports=False,
    )


def properties(k: float, d: float, tau: float, mu: float) -> ProximityProperties:
    """One geometry's properties: stiffness 2k and the pair's d, tau, mu (see the module docstring)."""
    props = ProximityProperties()
    AddContactMaterial(dissipation=d, point_stiffness=2.0 * k, friction=CoulombFriction(mu, mu), properties=props)
    props.AddProperty("material", "relaxation_time", tau)
    return props


def _geometries(shape: Any, depth: float) -> list[tuple[Any, RigidTransform]]:
    if isinstance(shape, Disk):
        return [(Sphere(shape.radius), RigidTransform())]
    if isinstance(shape, Rod):
        # Drake's capsule lies along its z axis: turn it onto the body's x axis.
        return [
            (Capsule(shape.thickness / 2.0, shape.length), RigidTransform(RotationMatrix.MakeYRotation(math.pi / 2)))
        ]
    if isinstance(shape, Box):
        return [(DrakeBox(shape.width, shape.height, depth), RigidTransform())]
    raise ValueError(f"scene body shape must be disk, rod, box or ground, got {shape!r}")


class _Plant:
    """A built diagram (plant and scene graph) for one scene family; each replay
    takes a fresh context, so a reused plant answers as a new one."""

    def __init__(
        self,
        scene: Scene,
        dt: float,
        params: Mapping[str, Any],
        law: tuple[float, float, float],
        friction: tuple[float, float] | None = None,
    ) -> None:
        """``law``: the pair's (k, d, tau); ``friction``: each scene body's own
        coefficient (default: both the scene's mu)."""
        k, d, tau = law
        mus = friction or (float(scene.mu), float(scene.mu))
        approximation = str(params["approximation"])
        builder = DiagramBuilder()
        plant, self.scene_graph = AddMultibodyPlant(config(approximation, dt, params), builder)
        plant.mutable_gravity_field().set_gravity_vector([0.0, -float(scene.gravity), 0.0])
        self.joints: list[Any] = []
        for i, sb in enumerate(scene.bodies):
            props = properties(k, d, tau, mus[i])
            if isinstance(sb.shape, Ground):
                pose = HalfSpace.MakePose(np.array([0.0, 1.0, 0.0]), np.zeros(3))  # type: ignore[arg-type]
                plant.RegisterCollisionGeometry(plant.world_body(), pose, HalfSpace(), "ground", props)
                continue
            kg = radius_of_gyration(sb)
            body = plant.AddRigidBody(
                f"body{i}",
                SpatialInertia(sb.mass, np.zeros(3), UnitInertia(kg * kg, kg * kg, kg * kg)),  # type: ignore[arg-type]
            )
            self.joints.append(plant.AddJoint(PlanarJoint(f"joint{i}", plant.world_frame(), body.body_frame())))
            for j, (shape, pose) in enumerate(_geometries(sb.shape, float(params["depth"]))):
                plant.RegisterCollisionGeometry(body, pose, shape, f"body{i}-{j}", props)
        plant.Finalize()
        self.plant = plant
        self.diagram = builder.Build()
        self.continuous = approximation == "continuous"
        self.accuracy = float(params["accuracy"])
        self.starts = [j.position_start() for j in self.joints]
        self.nq = plant.num_positions()
        self.world: _World | None = None
        """The context of the replay in progress."""


def advance(simulator: Any, root: Any, plant: Any, context: Any, dt: float) -> None:
    """One time step of ``dt`` s: the simulator's (continuous plant) or one discrete update.

    A solver that gives up (Drake raises ``RuntimeError``, "failed to converge")
    is an :class:`EngineError` of category ``diverged``, with Drake's first sentence.
    """
    try:
        if simulator is not None:
            simulator.AdvanceTo(root.get_time() + dt)
        else:
            plant.ExecuteForcedEvents(context, publish=False)
    except RuntimeError as error:
        first = str(error).split(". ")[0].strip()
        raise EngineError(f"Drake: {first}", category="diverged") from None


class _World:
    """One replay's context on a plant: place, step, read."""

    def __init__(self, plant: _Plant, dt: float, body1: int) -> None:
        self.p = plant
        self.dt = dt
        self.root = plant.diagram.CreateDefaultContext()
        self.context = plant.plant.GetMyMutableContextFromRoot(self.root)
        self.simulator: Simulator | None = None
        self.body1 = body1

    def place(self, states: list[State]) -> None:
        q = np.zeros(self.p.nq)
        v = np.zeros(self.p.nq)
        for start, (x, y, a, u, vy, w) in zip(self.p.starts, states):
            q[start : start + 3] = (x, y, a)
            v[start : start + 3] = (u, vy, w)
        self.p.plant.SetPositions(self.context, q)
        self.p.plant.SetVelocities(self.context, v)
        if self.p.continuous:
            self.simulator = Simulator(self.p.diagram, self.root)
            integrator = self.simulator.get_mutable_integrator()
            integrator.set_target_accuracy(self.p.accuracy)
            integrator.set_maximum_step_size(self.dt)
            integrator.request_initial_step_size_target(self.dt)
            self.simulator.Initialize()

    def step(self) -> None:
        advance(self.simulator, self.root, self.p.plant, self.context, self.dt)

    def states(self) -> list[State]:
        qv = self.p.plant.GetPositionsAndVelocities(self.context)
        nq = self.p.nq
        out: list[State] = []
        for s in self.p.starts:
            out.append(
                (
                    float(qv[s]),
                    float(qv[s + 1]),
                    float(qv[s + 2]),
                    float(qv[nq + s]),
                    float(qv[nq + s + 1]),
                    float(qv[nq + s + 2]),
                )
            )
        return out

    def contact(self) -> ContactPoint | None:
        """The deepest point pair of the scene graph's penetration query (geometry
        only: the plant's contact results would solve the contact again)."""
        query = self.p.plant.get_geometry_query_input_port().Eval(self.context)
        pairs = query.ComputePointPairPenetration()
        if not pairs:
            return None
        pair = max(pairs, key=lambda c: c.depth)
        px, py = 0.5 * (pair.p_WCa[0] + pair.p_WCb[0]), 0.5 * (pair.p_WCa[1] + pair.p_WCb[1])
        nx, ny, _ = pair.nhat_BA_W
        x1, y1 = self.states()[self.body1][:2]
        if nx * (x1 - px) + ny * (y1 - py) < 0.0:
            nx, ny = -nx, -ny
        return ContactPoint(float(px), float(py), float(nx), float(ny), float(pair.depth))


# ---------------------------------------------------------------------------
# Calibration of restitution
# ---------------------------------------------------------------------------


UNIT_RADIUS = 100.0
"""The unit plant's ball radius, m (large: its overlap stays a small part of it)."""


@functools.lru_cache(maxsize=32)
def _unit_plant(approximation: str, steps: int, near_rigid: float, accuracy: float) -> _Plant:
    """The unit plant (1 kg ball, stiffness 1 N/m, contact half-period ``steps`` time steps),
    built once per solver; each bounce sets the pair's dissipation in its own context."""
    params = {**PARAMS, "sap_near_rigid_threshold": near_rigid, "accuracy": accuracy}
    ball = Scene("unit-bounce", (_unit_ball(UNIT_RADIUS), _ground()), e=0.0, mu=0.0)
    return _Plant(ball, math.pi / steps, {**params, "approximation": approximation}, (1.0, 0.0, 0.0))


def _unit_bounce(approximation: str, steps: int, dissipation: float, near_rigid: float, accuracy: float) -> float:
    """Bounce ratio -v'/v of a frictionless central impact on the unit plant
    (1 kg, pair stiffness 1 N/m, 1 m/s approach, contact half-period ``steps``
    time steps): HC ``d`` or SAP ``tau`` equal to ``dissipation`` in units of
    1/C0 or 1/omega; 0 when the ball has not left after 50 half-periods.

    The pair's properties are replaced in a fresh context of the cached plant
    (``SceneGraph.AssignRole``): bit for bit the bounce of a plant built with
    them, without building one per bounce."""
    plant = _unit_plant(approximation, steps, near_rigid, accuracy)
    sap = approximation == "sap"
    props = properties(1.0, 0.0 if sap else dissipation, dissipation if sap else 0.0, 0.0)
    world = _World(plant, math.pi / steps, 0)
    graph = plant.scene_graph
    graph_context = graph.GetMyMutableContextFromRoot(world.root)
    for geometry in graph.model_inspector().GetAllGeometryIds():
        graph.AssignRole(graph_context, plant.plant.get_source_id(), geometry, props, RoleAssign.kReplace)
    return _bounce(world, steps)


def _bounce(world: _World, steps: int) -> float:
    """The unit ball's speed once it has left the ground, dropped touching at 1 m/s on ``world``;
    0 when it has not left after 50 half-periods (``steps`` time steps each)."""
    # Start touching: a discrete solver applies force in every step that starts
    # with the pair in contact, so the bounce depends on where in a step the
    # contact begins; both lead-ins of a replay start a step touching.
    world.place([(0.0, UNIT_RADIUS, 0.0, 0.0, -1.0, 0.0)])
    for _ in range(50 * steps):
        world.step()
        _x, y, _a, _u, v, _w = world.states()[0]
        if y > UNIT_RADIUS and v > 0.0:
            return v
    return 0.0


def _unit_ball(radius: float) -> SceneBody:
    return SceneBody(Disk(radius, "sphere"), 1.0, (0.0, radius), 0.0, (0.0, -1.0), 0.0, k=radius)


def _ground() -> SceneBody:
    return SceneBody(Ground())


CALIBRATION_TOLERANCE = 1e-6
"""How close the unit plant's bounce comes to e; below the replays' own errors
(a tolerance of 1e-4 showed up as errors of 1e-4 C0 in fine-step replays)."""


@functools.lru_cache(maxsize=256)
def _ladder_bounce(approximation: str, steps: int, dissipation: float, near_rigid: float, accuracy: float) -> float:
    """:func:`_unit_bounce` at the bracket's rungs (0, 1, 4, 16, ...), which every e of a plant shares."""
    return _unit_bounce(approximation, steps, dissipation, near_rigid, accuracy)


CALIBRATIONS_KEPT = 4096
"""Calibrations a process keeps (one per approximation and e, some 200 bytes each). A worker
replays a family's scenes once per ladder rung, the three approximations in turn at each time
step: the cache must hold three per scene of a family (the full suite's hold 160 samples and
their fixtures), else every rung calibrates again (6-8 ms a job, measured on rod-ground)."""


@functools.lru_cache(maxsize=CALIBRATIONS_KEPT)
def _calibrate(approximation: str, steps: int, e: float, near_rigid: float, accuracy: float) -> tuple[float, float]:
    """(dimensionless dissipation, the bounce it gives), to :data:`CALIBRATION_TOLERANCE` in e.

    The bounce falls as the dissipation grows. A bracket ``[lo, hi]`` is
    grown by fours from [0, 1]; then the Illinois form of false position
    (a secant step inside the bracket, halving the weight of an end that
    stays twice) closes it, in about half the bounces of bisection. The
    answer depends on the arguments alone.
    """
    hi_e = _ladder_bounce(approximation, steps, 0.0, near_rigid, accuracy)
    if e >= hi_e:
        return 0.0, hi_e
    lo, f_lo = 0.0, hi_e - e
    hi, f_hi = 1.0, _ladder_bounce(approximation, steps, 1.0, near_rigid, accuracy) - e
    while f_hi > 0.0:
        lo, f_lo = hi, f_hi
        hi *= 4.0
        f_hi = _ladder_bounce(approximation, steps, hi, near_rigid, accuracy) - e
    if abs(f_hi) < CALIBRATION_TOLERANCE:
        return hi, f_hi + e
    kept = 0  # +1 when lo stayed last time, -1 when hi did
    mid, bounce = hi, f_hi + e
    for _ in range(60):
        mid = hi - f_hi * (hi - lo) / (f_hi - f_lo)
        if not lo < mid < hi:
            mid = 0.5 * (lo + hi)
        bounce = _unit_bounce(approximation, steps, mid, near_rigid, accuracy)
        f = bounce - e
        if abs(f) < CALIBRATION_TOLERANCE:
            return mid, bounce
        if f > 0.0:
            lo, f_lo = mid, f
            f_hi = f_hi / 2 if kept == -1 else f_hi
            kept = -1
        else:
            hi, f_hi = mid, f
            f_lo = f_lo / 2 if kept == 1 else f_lo
            kept = 1
    return mid, bounce


def calibration(
    approximation: str, steps: int, e: float, params: Mapping[str, Any] | None = None
) -> tuple[float, float]:
    """The dimensionless dissipation (``d C0`` for Hunt-Crossley, ``tau omega``
    for SAP) that makes ``approximation`` bounce a frictionless central impact
    with ratio ``e`` when the contact's half-period lasts ``steps`` time steps,
    and the bounce it gives (less than ``e`` when even no dissipation cannot
    reach ``e``: a discrete solver's own damping)."""
    p = {**PARAMS, **(params or {})}
    return _calibrate(
        approximation, steps, round(float(e), 12), float(p["sap_near_rigid_threshold"]), float(p["accuracy"])
    )


def contact_law(scene: Scene, dt: float, params: Mapping[str, Any]) -> tuple[tuple[float, float, float], list[str]]:
    """The pair's (stiffness N/m, HC dissipation s/m, SAP relaxation time s) for
    the scene, and notes on it."""
    if params["restitution"] == "ignored":
        return ignored_law(scene.e, params)
    try:
        where = contact(scene)
    except ValueError as error:
        raise EngineError(
            f"calibrated restitution needs a scene that starts touching: {error}", category="unsupported"
        ) from error
    _, b, _, _ = impact_constants(where.body1, where.body2)
    _, c0 = approach_velocities(where.body1, where.body2)
    return calibrated_law(scene.e, b, c0, dt, params)


def ignored_law(e: float, params: Mapping[str, Any]) -> tuple[tuple[float, float, float], list[str]]:
    """The pair's (k, d, tau) as ``params`` give them, and the note that ``e`` is ignored."""
    law = (
        float(params["point_stiffness"]),
        float(params["hunt_crossley_dissipation"]),
        float(params["relaxation_time"]),
    )
    return law, [f"Drake has no coefficient of restitution: e = {e} ignored, Hunt-Crossley d = {law[1]:g} s/m"]


def calibrated_law(
    e: float, b: float, c0: float, dt: float, params: Mapping[str, Any]
) -> tuple[tuple[float, float, float], list[str]]:
    """The pair's (k, d, tau) calibrated for restitution ``e`` (module docstring), for
    an impact with effective normal inverse mass ``b`` (1/kg) and approach speed ``c0`` (m/s)."""
    steps = int(params["contact_steps"])
    omega = math.pi / (steps * dt)
    k = omega * omega / b
    approximation = str(params["approximation"])
    value, reached = calibration(approximation, steps, float(e), params)
    notes = [f"e calibrated for {approximation}, {steps} steps per contact: k = {k:.3g} N/m"]
    if reached < e - CALIBRATION_TOLERANCE:
        notes.append(
            f"{approximation} with {steps} steps per contact bounces at most {reached:.3g}: e = {e} not reached"
        )
    if approximation == "sap":
        return (k, 0.0, value / omega), notes
    return (k, value / c0 if c0 > 0 else 0.0, 0.0), notes


# ---------------------------------------------------------------------------
# The adapter
# ---------------------------------------------------------------------------


class DrakeEngine(EngineBase[_Plant]):
    """Drake adapter (see the module docstring for the contact model)."""

    name = "drake"
    PARAMS = SCHEMA
    SPATIAL = "impactbench.engines.drake3d_engine:Drake3DEngine"
    LIMITS = Limits(min_size=1e-2, max_speed=100.0)
    """Measured at the accurate preset on a sliding sphere: 5.9e-4 C0 at r = 1e-2 m
    (6.3e-2 at 1e-4 m, where the contact's overlap, about C0 x 1e-4 s / pi, is
    the radius), 1.9e-3 at 100 m/s, 2.0e-2 at 330 m/s."""
    ACCURACY = MappingProxyType(
        {
            "accurate": {"sliding": 2e-3, "sticking": 1e-2},  # measured 1.3e-3, 9.9e-3 (compliance)
            "default": {"sliding": 1.0, "sticking": 0.5},  # measured 0.59, 0.49: no restitution
        }
    )
    """Velocity error over C0 against newton-lcp on the single-mode registry scenes, per preset and regime."""

    @property
    def version(self) -> str:
        return _VERSION

    def presets(self) -> Mapping[str, Settings]:
        """``default``: Drake's own plant (1 ms steps, the lagged approximation,
        stiffness 1e6 N/m, Hunt-Crossley 50 s/m: no restitution) with the bodies
        started touching; ``accurate``: 1e-6 s steps, TAMSI, restitution
        calibrated for 100 steps per contact, first overlap at the scene pose."""
        accurate = {"approximation": "tamsi", "restitution": "calibrated", "contact_steps": 100, "lead_in": "exact"}
        return MappingProxyType(
            {
                "default": Settings(dt=1e-3, iterations=1, max_steps=5000, params=dict(PARAMS), preset="default"),
                "accurate": Settings(
                    dt=1e-6, iterations=1, max_steps=20000, params={**PARAMS, **accurate}, preset="accurate"
                ),
            }
        )

    def sweep(self) -> tuple[Settings, ...]:
        """Time step x (TAMSI, SAP, lagged), restitution calibrated for 20
        steps per contact, exact lead-in: 15 settings. The continuous plant
        is left to ``--settings``: integrated with error control, a replay
        costs 10-100x a discrete step's, and some cost far more (a hard-family
        sample took 19 s per replay at 1e-4 s and accuracy 1e-4, more CPU than
        the rest of the quick suite; ``benchmarks/bench_runner.py --project``)."""
        base = self.presets()["default"]
        return tuple(
            sweep_rung(base, dt=dt, approximation=a, restitution="calibrated", lead_in="exact")
            for dt in SWEEP_DTS
            for a in ("tamsi", "sap", "lagged")
        )

    def family(self, scene: Scene, settings: Settings, params: Mapping[str, Any]) -> Hashable:
        """The base's key and the contact law (per scene when e is calibrated)."""
        return (super().family(scene, settings, params), contact_law(scene, settings.dt, params)[0])

    def build(self, scene: Scene, settings: Settings, params: Mapping[str, Any]) -> _Plant:
        return _Plant(scene, settings.dt, params, contact_law(scene, settings.dt, params)[0])

    def reset(self, world: _Plant, scene: Scene, settings: Settings, params: Mapping[str, Any]) -> None:
        """A fresh context on the plant, posed for the lead-in."""
        world.world = _World(world, settings.dt, free_bodies(scene).index(contact_pair(scene)[0]))
        world.world.place(start_states(scene, params))

    def bare_loop(self, world: _Plant, settings: Settings, steps: int) -> float:
        context = world.world
        if context is None:
            raise EngineError("drake: bare_loop() without reset()", category="crashed")
        step = context.step
        t0 = time.perf_counter()
        for _ in range(steps):
            step()
        world.world = None
        return time.perf_counter() - t0

    def run(self, world: _Plant, scene: Scene, settings: Settings, params: Mapping[str, Any]) -> Trace:
        context = world.world
        if context is None:
            raise EngineError("drake: run() without reset()", category="crashed")
        trace = run_world(context, scene, settings, params)
        trace.notes += contact_law(scene, settings.dt, params)[1]
        world.world = None
        return trace
