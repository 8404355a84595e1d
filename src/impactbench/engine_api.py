"""The engine contract and the harness every adapter is built on.

World frame: x to the right, y up (the scene's plane), angles and angular
velocities counter-clockwise. Engine objects never leave their adapter.
Contact-frame quantities use the seed's symbols (``S`` slip velocity, eq. 11;
``C`` compression velocity, eq. 12; ``I_N``, ``I_F`` normal and friction
impulse on body 1, eq. 1).

The split follows dm_control's ``Physics`` / ``Environment``: the base class
:class:`EngineBase` owns the procedure of a replay, the adapter the engine's
primitives. The procedure itself is :class:`Harness`, which the 3-D adapters'
base (:class:`impactbench.engine3d.Spatial`) shares: one set of termination
rules (:func:`apply_rules`), common notes (:func:`common_notes`) and one world
cache for planar and 3-D replays.

The base owns: the settings schema (one table of defaults and validators per
engine, :class:`Param`), scene checks including the sizes and speeds the
engine can represent (:class:`Limits`), the cache of built worlds per scene
family (a world is taken out of the cache while a replay uses it and is put
back only when the replay succeeded, so a failed replay leaves no cache), the
timing, the termination and tunnelling rules, the regime classification
with one slip tolerance, the notes every engine shares (``mu_static``, deep
overlap) and the :class:`Replay` record.

The adapter supplies: ``build`` (a world for a scene family), ``reset`` (pose
and velocities of a built world, as good as fresh), ``run`` (the stepping loop
with its per-step readout, returning a :class:`Trace`), ``presets``,
``sweep`` and ``version``. The hot loop stays in the adapter: a bare step
costs 1-10 us, so the loop binds engine calls to locals and keeps only what
the trace needs.

How to write an adapter::

    class MyEngine(EngineBase[MyWorld]):
        name = "my-engine"
        PARAMS = {"slop": make_param(0.0, number(0.0), "contact slop, m")}   # the schema
        LIMITS = Limits(min_size=1e-4, max_size=1e3, max_speed=1e3)          # measured
        ACCURACY = {"accurate": {"sliding": 1e-6, "sticking": 1e-6}}         # measured

        @property
        def version(self) -> str: ...
        def presets(self) -> Mapping[str, Settings]: ...   # at least default, accurate
        def sweep(self) -> tuple[Settings, ...]: ...       # sweep_rung(base, dt=...) per rung
        def build(self, scene, settings, params) -> MyWorld: ...     # shapes, masses, knobs
        def reset(self, world, scene, settings, params) -> None: ... # poses, velocities
        def run(self, world, scene, settings, params) -> Trace: ...  # the stepping loop

``params`` is ``settings.params`` merged over the schema's defaults and
checked. Optional primitives: ``family`` (what a world depends on; the
default names shapes, masses, k, material, gravity, dt, iterations and
params: narrow it when the world can be re-used across some of them, as
PyBullet's is across material and time step), ``check_scene`` (the engine's
own scene rules, e.g. a friction clamp), ``release`` (free a world's engine
resources: a static method), ``bare_loop`` (plain steps for the speed table).
``ONE_FRICTION = False`` for an engine with a static friction coefficient.

Rules for ``run``: step until the contact has carried no impulse for
:data:`SEPARATED_STEPS` steps after it carried some (``Trace.separated``) or
until ``settings.max_steps``; record the slip ``S`` before the impact and
after each step with impulse, the accumulated ``(I_F, I_N)`` after each such
step (or ``None`` if the engine hides them), the deepest overlap, the number
of steps with impulse and the final velocities in scene order; stop early
and set ``passed_through`` when the bodies are seen to pass through each
other; raise EngineError only for failures the engine itself reports (e.g.
MuJoCo's divergence warnings). Everything else (NaN, tunnelling, no
contact, no separation, energy gain, the regime, the common notes) is the
harness's. Body 1 of the contact is :func:`contact_pair`'s. Register the
class under the entry-point group ``impactbench.engines`` in
``pyproject.toml`` (``name = "module:Class"``; ``IMPACTBENCH_ENGINES`` for a
test), then run ``tests/engines/test_conformance.py``, which checks every
registered engine, and ``benchmarks/bench_engines.py --readme`` for its
speed table. ``Ideal`` in ``tests/engines/fake_engines.py`` is the smallest
adapter (one exact step, 40 lines); the pymunk adapter
(``engines/pymunk_engine.py``) is the smallest one around a real engine.
"""

from __future__ import annotations

import abc
import atexit
import math
import threading
import time
from collections import OrderedDict
from collections.abc import Callable, Hashable, Mapping
from dataclasses import dataclass, field, replace
from types import MappingProxyType
from typing import Any, ClassVar, Generic, Protocol, TypeVar, runtime_checkable

import numpy as np
import numpy.typing as npt

from impactbench.scene import (
    BodyState,
    Box,
    Disk,
    Ground,
    Rod,
    Scene,
    SceneBody,
    contact,
    radius_of_gyration,
    validate_scene,
)

__all__ = [
    "DEEP_OVERLAP",
    "ENERGY_GAIN",
    "FAILURE_CATEGORIES",
    "SEPARATED_STEPS",
    "SLIP_TOLERANCE",
    "SWEEP_DTS",
    "SWEEP_SIM_TIME",
    "BodyState",
    "EngineAdapter",
    "EngineBase",
    "EngineError",
    "Facts",
    "Harness",
    "Limits",
    "Param",
    "Replay",
    "Settings",
    "Trace",
    "apply_rules",
    "check_params",
    "check_trace",
    "choice",
    "common_notes",
    "contact_pair",
    "extent_along",
    "family_of_bodies",
    "flag",
    "half_thickness",
    "hashable",
    "kinetic_energy",
    "make_param",
    "mu_static_note",
    "number",
    "numbers",
    "regime_from_slip",
    "sweep_rung",
    "tunnel_depth",
    "world_family",
]

FAILURE_CATEGORIES: tuple[str, ...] = (
    "nan",
    "diverged",
    "tunnelled",
    "no-separation",
    "no-contact",
    "energy-gain",
    "timeout",
    "crashed",
    "unsupported",
)
"""Why a replay gave no answer. Adapters raise the first seven that apply to
them; ``timeout`` and ``crashed`` are set by runners that watch a replay from
outside (a time limit, a process that died)."""


class EngineError(RuntimeError):
    """An engine could not give a trustworthy answer: NaN, divergence, tunnelling,
    no contact or no separation within the step budget, or a scene it cannot
    represent (``category="unsupported"``).

    ``category`` is one of :data:`FAILURE_CATEGORIES`.
    """

    def __init__(self, message: str, *, category: str = "diverged") -> None:
        if category not in FAILURE_CATEGORIES:
            raise ValueError(f"EngineError.category must be one of {', '.join(FAILURE_CATEGORIES)}, got {category!r}")
        super().__init__(message)
        self.category = category

    def __reduce__(self) -> tuple[Any, ...]:
        # Keep the category through pickling (process pools, Dask workers).
        return (_engine_error, (str(self), self.category))


def _engine_error(message: str, category: str) -> EngineError:
    return EngineError(message, category=category)


@dataclass(frozen=True, slots=True)
class Settings:
    """How an engine is run for one replay.

    ``params`` holds the engine's own contact knobs under the engine's own
    names (e.g. PyBullet ``restitutionVelocityThreshold``, MuJoCo ``solref``);
    each adapter documents the names it accepts and rejects the others.
    """

    dt: float = 1e-3
    """Time step, s."""
    iterations: int = 10
    """Solver iterations per step."""
    max_steps: int = 5000
    """Step budget for one impact; exceeding it raises EngineError."""
    params: Mapping[str, Any] = field(default_factory=lambda: MappingProxyType({}))
    preset: str = "custom"
    """Name of the preset these settings came from, ``"sweep"`` for a rung of an
    engine's settings ladder, or ``"custom"``."""

    def __post_init__(self) -> None:
        if not self.dt > 0:
            raise ValueError(f"Settings.dt must be positive, got {self.dt!r}")
        if self.iterations < 1:
            raise ValueError(f"Settings.iterations must be >= 1, got {self.iterations!r}")
        if self.max_steps < 1:
            raise ValueError(f"Settings.max_steps must be >= 1, got {self.max_steps!r}")
        object.__setattr__(self, "params", MappingProxyType(dict(self.params)))

    def __reduce__(self) -> tuple[Any, ...]:
        # params is a read-only mapping proxy, which pickle refuses: send a dict
        # (process pools, Dask workers), made read-only again on arrival.
        return (Settings, (self.dt, self.iterations, self.max_steps, dict(self.params), self.preset))

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready form."""
        return {
            "dt": self.dt,
            "iterations": self.iterations,
            "max_steps": self.max_steps,
            "params": dict(self.params),
            "preset": self.preset,
        }


def _no_path() -> npt.NDArray[np.float64]:
    return np.zeros((0, 2))


@dataclass(frozen=True, slots=True)
class Replay:
    """One impact as an engine played it."""

    engine: str
    version: str
    settings: Settings
    bodies: tuple[BodyState, ...]
    """Post-impact velocities, world frame, in the scene's body order (ground at rest)."""
    impulse_normal: float | None
    """Accumulated normal contact impulse on the scene's body 1 of the contact, N*s (None if the engine hides it)."""
    impulse_tangent: float | None
    """Accumulated friction impulse in the seed's sign (acts on body 1 as -I_F along the tangent), N*s."""
    slip: npt.NDArray[np.float64] = field(repr=False)
    """Tangential slip velocity S at the contact, one value per step in contact, m/s."""
    regime: str | None
    """The engine's regime read from the slip history: sliding, sticking or reversal."""
    max_penetration: float
    """Deepest overlap seen, m (>= 0)."""
    steps: int
    """Steps taken until separation."""
    wall_s: float
    """Wall time of the stepping loop, s."""
    build_s: float
    """Wall time spent building the engine's world, s."""
    notes: tuple[str, ...] = ()
    """Distortions the adapter saw and could not switch off."""
    impulse_path: npt.NDArray[np.float64] = field(default_factory=_no_path, repr=False)
    """(n, 2) accumulated (I_F, I_N) after each step in contact, the seed's signs,
    N*s: the engine's own path through the impulse diagram (empty when the
    engine hides its impulses)."""


@runtime_checkable
class EngineAdapter(Protocol):
    """An engine that can replay a Scene."""

    name: str

    @property
    def version(self) -> str:
        """The engine's version string."""
        ...

    def presets(self) -> Mapping[str, Settings]:
        """Named settings: at least ``default`` (out of the box) and ``accurate``."""
        ...

    def sweep(self) -> tuple[Settings, ...]:
        """The settings ladder for the benchmark (each with ``preset="sweep"``)."""
        ...

    def replay(self, scene: Scene, settings: Settings | None = None) -> Replay:
        """Play the scene's impact and return the post-impact state."""
        ...


def regime_from_slip(slip: npt.ArrayLike, *, tolerance: float) -> str:
    """Classify a slip history (m/s, first value = slip before impact).

    ``reversal`` if the slip ever takes the sign opposite to its first clear
    sign, ``sticking`` if it falls within ``tolerance`` of zero (and stays
    there or never leaves it), else ``sliding``.
    """
    values = slip.tolist() if isinstance(slip, np.ndarray) else np.asarray(slip, dtype=np.float64).tolist()
    clear = [s for s in values if abs(s) > tolerance]  # NaN is never clear
    if not clear:
        return "sticking"
    positive = clear[0] > 0.0
    if any((s > 0.0) != positive for s in clear):
        return "reversal"
    if abs(values[-1]) <= tolerance:
        return "sticking"
    return "sliding"


SWEEP_DTS: tuple[float, ...] = (1.0 / 60.0, 1.0 / 240.0, 1e-3, 1e-4, 1e-5)
"""Time steps of every engine's settings ladder, s: from a game's frame to 1e-5 s."""
SWEEP_SIM_TIME = 0.2
"""Simulated time, s, that a rung's step budget covers at least (with at least 2000 steps)."""


def sweep_rung(base: Settings, *, dt: float | None = None, iterations: int | None = None, **params: Any) -> Settings:
    """One rung of a settings ladder: ``base`` with another time step, iteration
    count and some engine params, ``preset="sweep"``, and a step budget of at
    least :data:`SWEEP_SIM_TIME` s of simulated time (at least 2000 steps)."""
    step = base.dt if dt is None else dt
    return replace(
        base,
        dt=step,
        iterations=base.iterations if iterations is None else iterations,
        max_steps=max(2000, math.ceil(SWEEP_SIM_TIME / step)),
        params={**base.params, **params},
        preset="sweep",
    )


# ---------------------------------------------------------------------------
# The settings schema: one table of defaults and validators per engine
# ---------------------------------------------------------------------------

Check = Callable[[Any], bool]


@dataclass(frozen=True, slots=True)
class Param:
    """One engine knob of ``Settings.params``: its default and the rule a value must follow."""

    default: Any
    """Value when the key is not given (``None``: the engine's own, or derived)."""
    check: Check
    """True for an acceptable value (``None`` is always accepted when it is the default)."""
    rule: str
    """The rule in words, for error messages ("a finite number >= 0")."""
    doc: str = ""
    """What the knob does, with its unit."""


def number(
    lo: float = -math.inf, hi: float = math.inf, *, integer: bool = False, open_lo: bool = False
) -> tuple[Check, str]:
    """A finite real (or integer) in [lo, hi] ((lo, hi] with ``open_lo``); bools are refused."""

    def check(value: Any) -> bool:
        if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
            return False
        if integer and not float(value).is_integer():
            return False
        v = float(value)
        return math.isfinite(v) and (v > lo if open_lo else v >= lo) and v <= hi

    kind = "an integer" if integer else "a finite number"
    bounds = []
    if lo > -math.inf:
        bounds.append(f"{'>' if open_lo else '>='} {lo:g}")
    if hi < math.inf:
        bounds.append(f"<= {hi:g}")
    return check, " ".join([kind, " and ".join(bounds)]).strip()


def choice(*options: Any) -> tuple[Check, str]:
    """One of ``options``."""
    return (lambda value: any(value == o and type(value) is type(o) for o in options)), (
        f"one of {', '.join(map(repr, options))}"
    )


def flag() -> tuple[Check, str]:
    """A bool."""
    return (lambda value: isinstance(value, bool)), "a bool"


def numbers(n: int) -> tuple[Check, str]:
    """A sequence of ``n`` finite numbers."""

    def check(value: Any) -> bool:
        try:
            values = [float(v) for v in value]
        except (TypeError, ValueError):
            return False
        return len(values) == n and all(math.isfinite(v) for v in values)

    return check, f"a sequence of {n} finite numbers"


def make_param(default: Any, rule: tuple[Check, str], doc: str = "") -> Param:
    """A :class:`Param` from a default and one of the validators above."""
    return Param(default, rule[0], rule[1], doc)


def check_params(engine: str, schema: Mapping[str, Param], params: Mapping[str, Any]) -> dict[str, Any]:
    """``params`` merged over the schema's defaults; ValueError naming the key
    for an unknown key or a value that breaks its rule."""
    unknown = sorted(set(params) - set(schema))
    if unknown:
        raise ValueError(
            f"Settings.params: unknown {engine} key(s) {', '.join(map(repr, unknown))}; accepted: {', '.join(schema)}"
        )
    merged = {name: p.default for name, p in schema.items()}
    for name, value in params.items():
        param = schema[name]
        if not ((value is None and param.default is None) or param.check(value)):
            raise ValueError(f"Settings.params.{name} must be {param.rule}, got {value!r}")
        merged[name] = value
    return merged


# ---------------------------------------------------------------------------
# Scenes: the contact pair, sizes and the limits of an engine
# ---------------------------------------------------------------------------


def contact_pair(scene: Scene) -> tuple[int, int]:
    """Scene indices (body 1, body 2) of the contact, as
    :func:`impactbench.scene.contact` picks them: the free body is body 1 on the
    ground (the normal +y points into it), else ``scene.bodies[0]``."""
    return (1, 0) if isinstance(scene.bodies[0].shape, Ground) else (0, 1)


def half_thickness(body: SceneBody) -> float:
    """Half the thinnest size of a body's shape, m (inf for the ground): a disk's
    radius, half a rod's thickness, half a box's smaller side."""
    shape = body.shape
    if isinstance(shape, Disk):
        return shape.radius
    if isinstance(shape, Rod):
        return shape.thickness / 2.0
    if isinstance(shape, Box):
        return min(shape.width, shape.height) / 2.0
    return math.inf


def extent_along(body: SceneBody, normal: tuple[float, float]) -> float:
    """Width of a body's shape along the unit vector ``normal`` at its scene pose, m
    (inf for the ground): the overlap at which it lies wholly inside the other body."""
    shape = body.shape
    c, s = math.cos(body.angle), math.sin(body.angle)
    along_x = abs(c * normal[0] + s * normal[1])  # |local x . normal|
    along_y = abs(-s * normal[0] + c * normal[1])  # |local y . normal|
    if isinstance(shape, Disk):
        return 2.0 * shape.radius
    if isinstance(shape, Rod):
        return shape.length * along_x + shape.thickness
    if isinstance(shape, Box):
        return shape.width * along_x + shape.height * along_y
    return math.inf


def tunnel_depth(scene: Scene) -> float:
    """The overlap, m, beyond which a replay has tunnelled: the smaller of the two
    bodies' widths along the contact normal (the thinner body then lies wholly
    inside the other, and no engine can tell which side it came from). The
    normal is the scene's contact normal, or the line of centres for two free
    bodies that start apart."""
    if any(isinstance(b.shape, Ground) for b in scene.bodies):
        normal = (0.0, 1.0)
    else:
        try:
            normal = contact(scene).normal
        except ValueError:
            (x0, y0), (x1, y1) = scene.bodies[0].position, scene.bodies[1].position
            d = math.hypot(x1 - x0, y1 - y0) or 1.0
            normal = ((x1 - x0) / d, (y1 - y0) / d)
    return min(extent_along(b, normal) for b in scene.bodies)


def _sizes(body: SceneBody, path: str) -> list[tuple[str, float]]:
    """(field path, length in m) of every length of a free body."""
    shape = body.shape
    out: list[tuple[str, float]] = []
    if isinstance(shape, Disk):
        out.append((f"{path}.shape.radius", shape.radius))
    elif isinstance(shape, Rod):
        out += [(f"{path}.shape.length", shape.length), (f"{path}.shape.thickness", shape.thickness)]
    elif isinstance(shape, Box):
        out += [(f"{path}.shape.width", shape.width), (f"{path}.shape.height", shape.height)]
    if body.k is not None:
        out.append((f"{path}.k", body.k))
    return out


@dataclass(frozen=True, slots=True)
class Limits:
    """The sizes, masses and speeds an engine represents faithfully (SI units).

    Each bound is a measurement of the adapter at its ``accurate`` preset (see
    the engine's document); outside them a replay raises EngineError
    ``"unsupported"`` naming the scene field.
    """

    min_size: float = 1e-4
    """Smallest length of a shape (radius, thickness, side, k), m."""
    max_size: float = 1e3
    """Largest length of a shape, m."""
    min_mass: float = 1e-6
    """Smallest mass of a free body, kg."""
    max_mass: float = 1e6
    """Largest mass of a free body, kg."""
    max_speed: float = 1e3
    """Largest speed of a body's cg, and of its surface about the cg (|omega| x size), m/s."""
    min_speed: float = 0.0
    """Smallest approach speed of the contact that the engine resolves, m/s (0: any)."""

    def check(self, scene: Scene) -> None:
        """Raise EngineError ``"unsupported"`` naming the first field outside the limits."""
        for i, body in enumerate(scene.bodies):
            if isinstance(body.shape, Ground):
                continue
            path = f"scene.bodies[{i}]"
            for name, length in _sizes(body, path):
                self._within(name, length, self.min_size, self.max_size, "m")
            self._within(f"{path}.mass", body.mass, self.min_mass, self.max_mass, "kg")
            speed = math.hypot(*body.velocity)
            if speed > self.max_speed:
                self._outside(f"{path}.velocity", speed, 0.0, self.max_speed, "m/s")
            reach = max(length for _, length in _sizes(body, path))
            if abs(body.omega) * reach > self.max_speed:
                self._outside(f"{path}.omega", abs(body.omega) * reach, 0.0, self.max_speed, "m/s at the surface")

    def _within(self, name: str, value: float, lo: float, hi: float, unit: str) -> None:
        if not lo <= value <= hi:
            self._outside(name, value, lo, hi, unit)

    @staticmethod
    def _outside(name: str, value: float, lo: float, hi: float, unit: str) -> None:
        raise EngineError(
            f"{name} = {value:.3g} {unit} is outside what the engine represents: [{lo:g}, {hi:g}] {unit}",
            category="unsupported",
        )


# ---------------------------------------------------------------------------
# What the stepping loop reports, and the base that owns the procedure
# ---------------------------------------------------------------------------

SEPARATED_STEPS = 2
"""Steps without contact impulse, after some, that end an impact."""
SLIP_TOLERANCE = 1e-4
"""Slip below this fraction of the scene's speed scale counts as zero when
classifying the engine's regime (the speed scale: the largest of |S0| and the
bodies' speeds)."""
DEEP_OVERLAP = 1.0
"""Overlap, in half-thicknesses of the thinner body, above which a replay is noted as deep
(tunnelling is :func:`tunnel_depth`)."""
ENERGY_GAIN = 1e-6
"""Relative kinetic-energy gain of an impact without gravity above which the replay is rejected."""


@dataclass(slots=True)
class Trace:
    """What an adapter's stepping loop saw (SI units, world frame, scene body order)."""

    bodies: tuple[BodyState, ...]
    """Velocities when the loop stopped."""
    slip: npt.NDArray[np.float64]
    """Slip S before the impact, then after each step with contact impulse, m/s."""
    impulse_path: npt.NDArray[np.float64] | None
    """(n, 2) accumulated (I_F, I_N) after each step with impulse, N*s; None if hidden."""
    max_penetration: float
    """Deepest overlap seen, m."""
    steps: int
    """Steps taken."""
    wall_s: float
    """Wall time of the stepping loop alone, s."""
    contact_steps: int
    """Steps with contact impulse."""
    separated: bool
    """True if the loop ended on separation (not on the step budget)."""
    passed_through: str | None = None
    """How the bodies were seen to pass through each other, if they were."""
    notes: list[str] = field(default_factory=list)
    """The engine's own distortions seen in this replay."""


W = TypeVar("W")
SceneT = TypeVar("SceneT")
TraceT = TypeVar("TraceT")
ReplayT = TypeVar("ReplayT")


def mu_static_note(engine: str, scene: Any) -> str | None:
    """The note of an engine with one friction coefficient on a scene (planar or 3-D)
    whose ``mu_static`` differs from ``mu``; None when there is nothing to note."""
    if scene.mu_static is None or scene.mu_static == scene.mu:
        return None
    return (
        f"{engine} has one friction coefficient: mu_static {scene.mu_static:g} ignored, "
        f"mu {scene.mu:g} used for sticking and sliding"
    )


@dataclass(frozen=True, slots=True)
class Facts:
    """What the harness derives once per scene and settings (planar or 3-D)."""

    family: Hashable | None
    """The world's cache key (None: the world is not kept)."""
    tunnel_depth: float
    """Overlap beyond which the replay has tunnelled, m (:func:`tunnel_depth`)."""
    thinnest: float
    """Half-thickness of the thinner body, m."""
    energy: float
    """Kinetic energy before the impact, J."""
    speed: float
    """Largest speed of a body's cg, m/s."""
    mu_static_note: str | None
    inertia: tuple[tuple[float, float], ...] = ()
    """Planar: (mass kg, moment of inertia kg*m**2) per body, zeros for the ground."""


class Harness(abc.ABC, Generic[SceneT, TraceT, W, ReplayT]):
    """The procedure of a replay, planar or 3-D: the checked params, the scene's
    facts, the world cache (a world is taken out while a replay uses it and put
    back only when the replay succeeded), the build timed apart from the loop,
    and the one set of termination rules (:func:`apply_rules`) and common notes
    (:func:`common_notes`). Subclasses say how a scene is checked
    (``_facts``), how a world is made ready (``_ready``) and what record a
    trace becomes (``_finish``)."""

    name: ClassVar[str]
    PARAMS: ClassVar[Mapping[str, Param]] = MappingProxyType({})
    """The settings schema: accepted ``Settings.params`` keys, defaults and rules."""
    ONE_FRICTION: ClassVar[bool] = True
    """True if the engine has one friction coefficient (``mu_static`` is noted as ignored)."""
    CACHE_SIZE: ClassVar[int] = 8
    """Worlds kept per adapter class, least recently used dropped first."""

    _worlds: ClassVar[OrderedDict[Hashable, tuple[Any, Callable[[Any], None]]]]
    _lock: ClassVar[threading.Lock]

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        cls._worlds = OrderedDict()
        cls._lock = threading.Lock()
        # Release the cached worlds while the interpreter is whole: engines whose
        # objects call back into Python when freed (pymunk) complain when freed later.
        atexit.register(cls.clear_cache)

    _last: tuple[Any, Settings, Facts] | None = None
    """The last scene and settings objects and their facts (set per instance)."""

    # ---- what the adapter supplies
    @property
    @abc.abstractmethod
    def version(self) -> str:
        """The engine's version string."""

    @abc.abstractmethod
    def presets(self) -> Mapping[str, Settings]:
        """Named settings: at least ``default`` (out of the box) and ``accurate``."""

    @abc.abstractmethod
    def build(self, scene: SceneT, settings: Settings, params: Mapping[str, Any]) -> W:
        """A new world for the scene."""

    @abc.abstractmethod
    def run(self, world: W, scene: SceneT, settings: Settings, params: Mapping[str, Any]) -> TraceT:
        """The stepping loop with its readout."""

    def release(self, world: Any) -> None:
        """Free a world's engine resources (optional; nothing by default)."""

    # ---- what the dimension supplies
    @abc.abstractmethod
    def _facts(self, scene: SceneT, settings: Settings, params: Mapping[str, Any]) -> Facts:
        """Validate the scene (ValueError / EngineError naming the field) and derive the rules' facts."""

    @abc.abstractmethod
    def _ready(self, world: W, fresh: bool, scene: SceneT, settings: Settings, params: Mapping[str, Any]) -> None:
        """Make a world (``fresh`` from ``build``, else from the cache) ready to run the scene."""

    @abc.abstractmethod
    def _finish(self, scene: SceneT, settings: Settings, facts: Facts, trace: TraceT, build_s: float) -> ReplayT:
        """The rules (:func:`apply_rules`) and notes (:func:`common_notes`) on a trace, and the record."""

    # ---- the procedure
    def _play(self, scene: SceneT, settings: Settings) -> ReplayT:
        """Check, build or take a world, time, run, judge; the world goes back to the
        cache only after a replay that gave an answer."""
        params = self._params(settings)
        facts = self._remembered_facts(scene, settings, params)
        key = facts.family
        t0 = time.perf_counter()
        world = None if key is None else self._take(key)
        fresh = world is None
        if world is None:
            world = self.build(scene, settings, params)
        try:
            self._ready(world, fresh, scene, settings, params)
            build_s = time.perf_counter() - t0
            trace = self.run(world, scene, settings, params)
            replay = self._finish(scene, settings, facts, trace, build_s)
        except BaseException:
            self.release(world)
            raise
        if key is None:
            self.release(world)
        else:
            self._give_back(key, world)
        return replay

    @classmethod
    def clear_cache(cls) -> None:
        """Forget (and release) every cached world of this engine."""
        with cls._lock:
            worlds = list(cls._worlds.values())
            cls._worlds.clear()
        for world, release in worlds:
            release(world)

    @classmethod
    def cached_families(cls) -> tuple[Hashable, ...]:
        """Family keys of the worlds now in the cache, least recently used first."""
        with cls._lock:
            return tuple(cls._worlds)

    def _memo(self) -> OrderedDict[int, tuple[Any, Any]]:
        """Checked params per Settings object (made on first use: adapters need not call __init__)."""
        memo: OrderedDict[int, tuple[Any, Any]] | None = self.__dict__.get("_checked")
        if memo is None:
            memo = self.__dict__["_checked"] = OrderedDict()
        return memo

    def _remember(self, key: int, value: tuple[Any, Any]) -> None:
        memo = self._memo()
        memo[key] = value
        while len(memo) > 64:
            memo.popitem(last=False)

    def _params(self, settings: Settings) -> dict[str, Any]:
        """Checked params of ``settings`` (remembered per Settings object, which is immutable)."""
        entry = self._memo().get(id(settings))
        if entry is not None and entry[0] is settings:
            params: dict[str, Any] = entry[1]
            return params
        params = check_params(self.name, self.PARAMS, settings.params)
        self._remember(id(settings), (settings, params))
        return params

    def _remembered_facts(self, scene: SceneT, settings: Settings, params: Mapping[str, Any]) -> Facts:
        """:meth:`_facts`, remembered for the last scene and settings objects (both immutable)."""
        last = self._last
        if last is not None and last[0] is scene and last[1] is settings:
            return last[2]
        facts = self._facts(scene, settings, params)
        self._last = (scene, settings, facts)
        return facts

    def _take(self, key: Hashable) -> W | None:
        with self._lock:
            entry = self._worlds.pop(key, None)
        return None if entry is None else entry[0]

    def _give_back(self, key: Hashable, world: W) -> None:
        dropped: list[tuple[Any, Callable[[Any], None]]] = []
        with self._lock:
            if key in self._worlds:  # another replay of the family finished first
                dropped.append((world, self.release))
            else:
                self._worlds[key] = (world, self.release)
            while len(self._worlds) > self.CACHE_SIZE:
                dropped.append(self._worlds.popitem(last=False)[1])
        for old, release in dropped:
            release(old)


class EngineBase(Harness[Scene, Trace, W, Replay]):
    """The procedure of a planar replay; subclasses supply the engine's primitives
    (see the module docstring). ``W`` is the adapter's world type."""

    LIMITS: ClassVar[Limits] = Limits()
    """Sizes, masses and speeds the engine represents."""
    ACCURACY: ClassVar[Mapping[str, Mapping[str, float]]] = MappingProxyType({})
    """Recorded bound, per preset and regime (sliding, sticking), on the velocity
    error over C0 against newton-lcp on the registry's single-mode scenes (not
    tagged hard): a measurement, rounded up to 1, 2 or 5; the conformance suite
    holds the engine to it."""

    _default_settings: Settings | None = None

    # ---- what the adapter supplies besides build, run and release
    @abc.abstractmethod
    def sweep(self) -> tuple[Settings, ...]:
        """The settings ladder for the benchmark (:func:`sweep_rung` per rung)."""

    @abc.abstractmethod
    def reset(self, world: W, scene: Scene, settings: Settings, params: Mapping[str, Any]) -> None:
        """Pose the scene's bodies in a built world, which then behaves as a fresh one."""

    def bare_loop(self, world: W, settings: Settings, steps: int) -> float:
        """Wall time, s, of ``steps`` plain engine steps of a reset world with no
        readout (for the speed benchmark's loop/bare ratio; optional)."""
        raise NotImplementedError(f"{self.name}: no bare loop for the speed benchmark")

    def family(self, scene: Scene, settings: Settings, params: Mapping[str, Any]) -> Hashable:
        """What a built world depends on besides poses and velocities: replays
        with equal keys share a world. Default: shapes, masses, k, material,
        gravity, time step, iterations and params."""
        return world_family(family_of_bodies(scene), scene, settings, params)

    def check_scene(self, scene: Scene) -> None:
        """Engine-specific scene rules beyond :attr:`LIMITS` (raise ValueError or EngineError)."""

    @staticmethod
    def release(world: Any) -> None:
        """Free a world's engine resources (a world dropped from the cache, or of a
        failed replay); a static method, so that the class can clear its cache."""

    # ---- the procedure
    def replay(self, scene: Scene, settings: Settings | None = None) -> Replay:
        """Play the scene's impact: velocities world frame, impulses in the contact frame."""
        return self._play(scene, self._default() if settings is None else settings)

    def _default(self) -> Settings:
        """The ``default`` preset, made once per adapter (Settings are frozen)."""
        if self._default_settings is None:
            self._default_settings = self.presets()["default"]
        return self._default_settings

    def _facts(self, scene: Scene, settings: Settings, params: Mapping[str, Any]) -> Facts:
        """Validate the scene and its limits, and what the rules need of it."""
        validate_scene(scene)
        self.LIMITS.check(scene)
        self.check_scene(scene)
        inertia = tuple(
            (0.0, 0.0) if isinstance(b.shape, Ground) else (b.mass, b.mass * radius_of_gyration(b) ** 2)
            for b in scene.bodies
        )
        return Facts(
            family=self.family(scene, settings, params),
            tunnel_depth=tunnel_depth(scene),
            thinnest=min(half_thickness(b) for b in scene.bodies),
            energy=_energy(inertia, tuple(BodyState(*b.velocity, b.omega) for b in scene.bodies)),
            speed=max(math.hypot(*b.velocity) for b in scene.bodies),
            mu_static_note=mu_static_note(self.name, scene) if self.ONE_FRICTION else None,
            inertia=inertia,
        )

    def _ready(self, world: W, fresh: bool, scene: Scene, settings: Settings, params: Mapping[str, Any]) -> None:
        self.reset(world, scene, settings, params)

    def _finish(self, scene: Scene, settings: Settings, facts: Facts, trace: Trace, build_s: float) -> Replay:
        """The termination, tunnelling and energy rules, the regime, the common notes, the record."""
        check_trace(scene, settings, trace, facts)
        slip = trace.slip
        scale = max(abs(float(slip[0])) if slip.size else 0.0, facts.speed, 1e-300)
        path = trace.impulse_path
        total_f, total_n = (None, None) if path is None else (path[-1].tolist() if len(path) else (0.0, 0.0))
        return Replay(
            engine=self.name,
            version=self.version,
            settings=settings,
            bodies=trace.bodies,
            impulse_normal=total_n,
            impulse_tangent=total_f,
            slip=slip,
            regime=regime_from_slip(slip, tolerance=SLIP_TOLERANCE * scale),
            max_penetration=max(trace.max_penetration, 0.0),
            steps=trace.steps,
            wall_s=trace.wall_s,
            build_s=build_s,
            notes=common_notes(trace.notes, trace.max_penetration, facts),
            impulse_path=_no_path() if path is None else path,
        )


class _Readout(Protocol):
    """What the rules read of a trace, planar (:class:`Trace`) or 3-D."""

    max_penetration: float
    steps: int
    contact_steps: int
    separated: bool


def apply_rules(
    trace: _Readout,
    settings: Settings,
    *,
    finite: bool,
    depth: float,
    gravity: float,
    energies: Callable[[], tuple[float, float]],
    passed_through: str | None = None,
) -> None:
    """The harness's termination rules, planar and 3-D alike: raise EngineError, with
    its category, for non-finite velocities (``finite`` False), bodies seen to pass
    through each other, an overlap beyond ``depth`` m (the thinner body's width along
    the normal), no contact, no separation within the budget, or, without gravity,
    a kinetic-energy gain beyond :data:`ENERGY_GAIN` (``energies()`` = (before, after), J)."""
    if not finite:
        raise EngineError(f"non-finite velocities after {trace.steps} steps", category="nan")
    if passed_through is not None:
        raise EngineError(f"tunnelling: {passed_through}", category="tunnelled")
    if trace.max_penetration > depth:
        raise EngineError(
            f"tunnelling: overlap {trace.max_penetration:.3g} m exceeds the thinner body's width "
            f"{depth:.3g} m along the normal",
            category="tunnelled",
        )
    if trace.contact_steps == 0:
        raise EngineError(
            f"no contact within {trace.steps} steps of {settings.dt:g} s: the bodies missed", category="no-contact"
        )
    if not trace.separated:
        raise EngineError(
            f"no separation within max_steps {settings.max_steps} ({trace.contact_steps} steps with impulse)",
            category="no-separation",
        )
    if gravity == 0.0:
        before, after = energies()
        if after > before * (1.0 + ENERGY_GAIN):
            raise EngineError(
                f"energy gain: kinetic energy {before:.6g} J before the impact, {after:.6g} J after",
                category="energy-gain",
            )


def common_notes(notes: list[str], max_penetration: float, facts: Facts) -> tuple[str, ...]:
    """The adapter's notes, then those every engine shares (a deep overlap, an ignored
    ``mu_static``), each once."""
    notes = list(notes)
    if max_penetration > DEEP_OVERLAP * facts.thinnest:
        notes.append(
            f"deep overlap: {max_penetration:.3g} m, more than the thinner body's half-thickness {facts.thinnest:.3g} m"
        )
    if facts.mu_static_note is not None:
        notes.append(facts.mu_static_note)
    return tuple(dict.fromkeys(notes))


def check_trace(scene: Scene, settings: Settings, trace: Trace, facts: Facts | None = None) -> None:
    """Raise EngineError, with its category, when a planar trace is no answer
    (:func:`apply_rules`; the overlap limit is :func:`tunnel_depth`)."""

    def energies() -> tuple[float, float]:
        if facts is None:
            before = kinetic_energy(scene, tuple(BodyState(*b.velocity, b.omega) for b in scene.bodies))
            return before, kinetic_energy(scene, trace.bodies)
        return facts.energy, _energy(facts.inertia, trace.bodies)

    apply_rules(
        trace,
        settings,
        finite=math.isfinite(sum(q for b in trace.bodies for q in (b.u, b.v, b.omega))),
        depth=tunnel_depth(scene) if facts is None else facts.tunnel_depth,
        gravity=scene.gravity,
        energies=energies,
        passed_through=trace.passed_through,
    )


def _energy(inertia: tuple[tuple[float, float], ...], states: tuple[BodyState, ...]) -> float:
    """Kinetic energy, J, of bodies with (mass, moment of inertia) in the given states."""
    return 0.5 * sum(m * (b.u * b.u + b.v * b.v) + i * b.omega * b.omega for (m, i), b in zip(inertia, states))


def kinetic_energy(scene: Scene, states: tuple[BodyState, ...]) -> float:
    """Kinetic energy of the scene's free bodies in the given states, J."""
    total = 0.0
    for body, state in zip(scene.bodies, states):
        if isinstance(body.shape, Ground):
            continue
        k = radius_of_gyration(body)
        total += 0.5 * body.mass * (state.u**2 + state.v**2 + (k * state.omega) ** 2)
    return total


def family_of_bodies(scene: Scene) -> tuple[Any, ...]:
    """Shape, mass and radius of gyration of each body (what a world's bodies are made of)."""
    return tuple(
        (b.shape, None if isinstance(b.shape, Ground) else (float(b.mass), radius_of_gyration(b))) for b in scene.bodies
    )


def world_family(bodies: Hashable, scene: Any, settings: Settings, params: Mapping[str, Any]) -> tuple[Any, ...]:
    """The default family key of a world, planar or 3-D: what its ``bodies`` are made of,
    the material, gravity, time step, iterations and params."""
    return (bodies, scene.e, scene.mu, scene.gravity, settings.dt, settings.iterations, hashable(params))


def hashable(params: Mapping[str, Any]) -> tuple[tuple[str, Any], ...]:
    """Params as a sorted tuple, sequences made tuples: part of a family key."""
    return tuple(sorted((k, tuple(v) if isinstance(v, (list, tuple)) else v) for k, v in params.items()))
