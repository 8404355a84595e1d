"""Request and response models of the HTTP edge (pydantic lives only here).

Numbers are strict: JSON numbers only (no booleans, no strings), finite.
Every field carries a description, its unit (``x-unit`` in the OpenAPI
document, ``1`` for a pure number, ``none`` for text and flags) and an
example. Requests convert to the library's values (``impactbench.Body``,
``impactbench.impact.Impact``, ``impactbench.engines.Settings``) at the edge.
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, StrictBool, StrictInt, StrictStr

from impactbench.body import Body
from impactbench.impact import Impact

Law = Literal["poisson", "newton", "stronge", "newton-lcp"]
DiagramFormat = Literal["svg", "png"]

_STRICT = ConfigDict(extra="forbid", strict=True)


def doc(description: str, unit: str, example: Any, **kw: Any) -> Any:
    """A documented field: description (with its unit), ``x-unit`` and an example."""
    text = description if unit in ("1", "none") else f"{description}, {unit}"
    return Field(description=text, examples=[example], json_schema_extra={"x-unit": unit}, **kw)


Number = Annotated[float, Field(strict=True, allow_inf_nan=False)]
"""A finite JSON number (an integer is taken as its float value)."""


class BodyIn(BaseModel):
    """A body in the seed's contact frame: origin at the point of impact, +y the
    normal into body 1, +x the tangent; ``fixed`` (or ``mass`` null) for the ground."""

    model_config = _STRICT
    fixed: StrictBool = doc(
        "true for an immovable body (infinite mass); its mass, k, x, y are ignored", "none", False, default=False
    )
    mass: Number | None = doc("mass M; null (or fixed=true) for an immovable body", "kg", 2.0, default=None, gt=0)
    k: Number | None = doc("radius of gyration about the cg; required for a movable body", "m", 0.3, default=None, gt=0)
    x: Number = doc("tangential distance of the cg from the point of impact (default 0)", "m", 0.1, default=0.0)
    y: Number = doc(
        "normal distance of the cg from the point of impact, into the body (default 0)", "m", 0.5, default=0.0
    )
    u: Number = doc("velocity of the cg along the tangent +x (default 0)", "m/s", 1.0, default=0.0)
    v: Number = doc("velocity of the cg along the normal +y (default 0)", "m/s", -2.0, default=0.0)
    omega: Number = doc("angular velocity, counter-clockwise (default 0)", "rad/s", 0.0, default=0.0)

    def to_body(self, name: str) -> Body:
        """The library's Body; ValueError names the field (``body1.k``)."""
        if self.fixed or self.mass is None:
            return Body.fixed(u=self.u, v=self.v, omega=self.omega)
        if self.k is None:
            raise ValueError(f"{name}.k: required for a movable body")
        return Body(mass=self.mass, k=self.k, x=self.x, y=self.y, u=self.u, v=self.v, omega=self.omega)


_ROD: dict[str, Any] = {"mass": 2.0, "k": 0.3, "x": 0.1, "y": 0.5, "u": 1.0, "v": -2.0, "omega": 0.0}


class SolveRequest(BaseModel):
    """One impact: ``POST /solve`` and ``POST /diagram``."""

    model_config = ConfigDict(
        extra="forbid",
        strict=True,
        json_schema_extra={"examples": [{"body1": _ROD, "body2": {"fixed": True}, "e": 0.5, "mu": 0.3}]},
    )
    body1: BodyIn = doc("body 1, the upper body (the normal +y points into it)", "none", _ROD)
    body2: BodyIn = doc('body 2, the lower body; {"fixed": true} for the ground', "none", {"fixed": True})
    e: Number = doc("coefficient of restitution, in [0, 1] (its meaning set by law)", "1", 0.5, ge=0.0, le=1.0)
    mu: Number = doc("coefficient of sliding friction, >= 0", "1", 0.3, ge=0.0)
    mu_static: Number | None = doc("coefficient of static friction, >= mu; null: mu", "1", None, default=None)
    law: Law = doc(
        "restitution law: poisson (the seed's), newton, stronge or newton-lcp", "none", "poisson", default="poisson"
    )

    def to_impact(self) -> Impact:
        """The library's Impact; ValueError names the field."""
        return Impact(
            body1=self.body1.to_body("body1"),
            body2=self.body2.to_body("body2"),
            e=self.e,
            mu=self.mu,
            mu_static=self.mu_static,
            law=self.law,
        )


class BodyOut(BaseModel):
    """A body after the impact, contact frame."""

    mass: float | None = doc("mass; null for an immovable body", "kg", 2.0)
    k: float = doc("radius of gyration about the cg", "m", 0.3)
    x: float = doc("tangential distance of the cg from the point of impact", "m", 0.1)
    y: float = doc("normal distance of the cg from the point of impact, into the body", "m", 0.5)
    u: float = doc("post-impact velocity of the cg along +x", "m/s", 0.52)
    v: float = doc("post-impact velocity of the cg along +y", "m/s", 0.9)
    omega: float = doc("post-impact angular velocity, counter-clockwise", "rad/s", -3.1)


class Outcome(BaseModel):
    """Routh's solution of one impact (``impactbench.Outcome``)."""

    I_N: float = doc("normal impulse on body 1 (+y)", "N s", 5.7)
    I_F: float = doc("friction impulse (acts on body 1 as -I_F along x)", "N s", 0.96)
    regime: Literal["sliding", "sticking", "reversal"] = doc("how sliding evolves", "none", "sticking")
    diagram: Literal["a", "b", "c", "d"] = doc("the seed's Fig. 4 type", "none", "b")
    body1: BodyOut = doc("body 1 after the impact", "none", _ROD)
    body2: BodyOut = doc("body 2 after the impact", "none", {**_ROD, "mass": None})
    path: list[list[float]] = doc("vertices (I_F, I_N) of the impulse path from (0, 0)", "N s", [[0, 0], [0.96, 5.7]])
    energy_loss: float = doc("kinetic energy lost", "J", 3.1)
    energy_gain_warning: bool = doc("true if the law gained energy beyond rounding", "none", False)
    law: Law = doc("restitution law used", "none", "poisson")
    e: float = doc("coefficient of restitution", "1", 0.5)
    mu: float = doc("coefficient of sliding friction", "1", 0.3)
    mu_static: float = doc("coefficient of static friction used", "1", 0.3)
    S0: float = doc("initial sliding velocity (eq. 9)", "m/s", 1.0)
    C0: float = doc("initial compression velocity (eq. 10), > 0", "m/s", 2.0)
    a: float = doc("impact constant a (eq. 13)", "1/kg", 1.3)
    b: float = doc("impact constant b (eq. 13)", "1/kg", 0.5)
    c: float = doc("impact constant c (eq. 13)", "1/kg", 0.3)
    S_end: float = doc("sliding velocity after the impact (eq. 11)", "m/s", 0.0)
    C_end: float = doc("compression velocity after the impact (eq. 12), < 0 when separating", "m/s", -1.0)
    compression: list[float] = doc("(I_F, I_N) where compression ends", "N s", [0.5, 3.8])
    work_compression: float = doc("work absorbed by the normal impulse in compression", "J", 3.9)
    work_restitution: float = doc("work returned by the normal impulse in restitution", "J", 1.0)
    e_kinematic: float = doc("Newton's coefficient of the result, -C_end/C0", "1", 0.5)
    e_energetic: float = doc("Stronge's coefficient of the result", "1", 0.5)


class ErrorItem(BaseModel):
    """One offending field."""

    field: str | None = doc("the field, as a path (body1.k, impacts[3].e, settings.pymunk.dt)", "none", "body1.k")
    message: str = doc("what is wrong with it", "none", "Input should be greater than 0, got -1.0")


class ErrorResponse(BaseModel):
    """Every error, whatever its status."""

    detail: str = doc("the whole reason, in one line", "none", "body1.k: Input should be greater than 0, got -1.0")
    errors: list[ErrorItem] = doc("each offending field (empty when none is to blame)", "none", [])


# --- /solve/batch -----------------------------------------------------------------

Column = Number | list[Number]
MassColumn = Number | Literal["inf"] | None | list[Number | Literal["inf"] | None]

_COLUMN_DOCS: dict[str, tuple[str, str, Any]] = {
    "m1": ('mass of body 1; null or "inf" for an immovable body', "kg", [2.0, 1.0]),
    "k1": ("radius of gyration of body 1 (positive, also for an immovable body)", "m", 0.3),
    "x1": ("tangential cg offset of body 1 (default 0)", "m", 0.1),
    "y1": ("normal cg offset of body 1, into it (default 0)", "m", 0.5),
    "u1": ("velocity of body 1 along +x (default 0)", "m/s", [1.0, 0.5]),
    "v1": ("velocity of body 1 along +y (default 0)", "m/s", [-2.0, -1.0]),
    "w1": ("angular velocity of body 1, counter-clockwise (default 0)", "rad/s", 0.0),
    "m2": ('mass of body 2; null or "inf" for an immovable body', "kg", None),
    "k2": ("radius of gyration of body 2", "m", 1.0),
    "x2": ("tangential cg offset of body 2 (default 0)", "m", 0.0),
    "y2": ("normal cg offset of body 2, into it (default 0)", "m", 0.0),
    "u2": ("velocity of body 2 along +x (default 0)", "m/s", 0.0),
    "v2": ("velocity of body 2 along +y (default 0)", "m/s", 0.0),
    "w2": ("angular velocity of body 2 (default 0)", "rad/s", 0.0),
    "e": ("coefficient of restitution, in [0, 1]", "1", [0.5, 0.8]),
    "mu": ("coefficient of sliding friction", "1", 0.3),
    "mu_static": ("coefficient of static friction; null: mu", "1", None),
}
_REQUIRED_COLUMNS = ("m1", "k1", "m2", "k2", "e", "mu")


def _columns_in() -> type[BaseModel]:
    fields: dict[str, Any] = {}  # name -> (type, FieldInfo)
    for name, (text, unit, example) in _COLUMN_DOCS.items():
        kind: Any = MassColumn if name in ("m1", "m2") else Column
        if name == "mu_static":
            kind = Column | None
        extra = {} if name in _REQUIRED_COLUMNS else {"default": None if name in ("mu_static",) else 0.0}
        fields[name] = (kind, doc(f"{text}: a number or one per row", unit, example, **extra))
    from pydantic import create_model

    model: type[BaseModel] = create_model(  # type: ignore[call-overload]
        "BatchColumns",
        __config__=_STRICT,
        __doc__="The inputs of ``impactbench.solve_batch``, one list per quantity "
        "(all lists of one length) or a number for every row.",
        **fields,
    )
    return model


BatchColumns = _columns_in()


class BatchColumnsRequest(BaseModel):
    """Column-wise batch: the shape of ``impactbench.solve_batch``."""

    model_config = _STRICT
    columns: BatchColumns = doc(  # type: ignore[valid-type]
        "one list (or a number) per input",
        "none",
        {"m1": 2.0, "k1": 0.3, "m2": None, "k2": 1.0, "v1": [-2.0, -1.0], "e": 0.5, "mu": 0.3},
    )
    law: Law = doc("restitution law, one for the batch", "none", "poisson", default="poisson")
    outputs: Literal["basic", "all"] = doc(
        "basic: impulses, velocities, regime, valid, reason; all: also S_end, C_end, energy_loss, diagram, "
        "energy_gain_warning",
        "none",
        "basic",
        default="basic",
    )


class BatchImpactsRequest(BaseModel):
    """List-form batch: ``/solve`` requests, answered one by one."""

    model_config = _STRICT
    impacts: list[SolveRequest] = doc(
        "the impacts", "none", [{"body1": _ROD, "body2": {"fixed": True}, "e": 0.5, "mu": 0.3}], min_length=1
    )


class BatchColumnsOut(BaseModel):
    """Per-row results; an invalid row is null in every number, with its reason."""

    I_N: list[float | None] = doc("normal impulse on body 1", "N s", [5.7, None])
    I_F: list[float | None] = doc("friction impulse", "N s", [0.96, None])
    u1: list[float | None] = doc("body 1 velocity along +x after the impact", "m/s", [0.52, None])
    v1: list[float | None] = doc("body 1 velocity along +y after the impact", "m/s", [0.9, None])
    w1: list[float | None] = doc("body 1 angular velocity after the impact", "rad/s", [-3.1, None])
    u2: list[float | None] = doc("body 2 velocity along +x after the impact", "m/s", [0.0, None])
    v2: list[float | None] = doc("body 2 velocity along +y after the impact", "m/s", [0.0, None])
    w2: list[float | None] = doc("body 2 angular velocity after the impact", "rad/s", [0.0, None])
    S_end: list[float | None] | None = doc(
        "sliding velocity after the impact (eq. 11)", "m/s", [0.0, None], default=None
    )
    C_end: list[float | None] | None = doc(
        "compression velocity after the impact (eq. 12)", "m/s", [-1.0, None], default=None
    )
    energy_loss: list[float | None] | None = doc("kinetic energy lost", "J", [3.1, None], default=None)
    regime: list[Literal["sliding", "sticking", "reversal"] | None] = doc("regime", "none", ["sticking", None])
    diagram: list[Literal["a", "b", "c", "d"] | None] | None = doc(
        "the seed's Fig. 4 type (outputs all)", "none", ["b", None], default=None
    )
    energy_gain_warning: list[bool] | None = doc(
        "the law gained energy beyond rounding (outputs all)", "none", [False, False], default=None
    )
    valid: list[bool] = doc("false for a row the solver refused", "none", [True, False])
    reason: list[str | None] = doc("why a row was refused; null for a valid row", "none", [None, "not approaching"])


class BatchColumnsResponse(BaseModel):
    """The column-wise answer."""

    columns: BatchColumnsOut = doc("one list per output, in row order", "none", {})
    count: int = doc("number of rows", "1", 2)
    invalid: int = doc("number of refused rows", "1", 1)


class BatchImpactResult(BaseModel):
    """One list-form result: the outcome's fields, or ``error`` alone."""

    model_config = ConfigDict(extra="allow")
    error: str | None = doc(
        "why this impact was refused (the other fields are then absent)",
        "none",
        "impacts[1]: not approaching",
        default=None,
    )


class BatchImpactsResponse(BaseModel):
    """The list-form answer: one outcome (``/solve``'s fields) or error per impact."""

    results: list[BatchImpactResult] = doc("outcome or error, in request order", "none", [])
    count: int = doc("number of impacts", "1", 2)
    errors: int = doc("number of refused impacts", "1", 0)


# --- /compare ---------------------------------------------------------------------


class SettingsIn(BaseModel):
    """How one engine runs a replay (``impactbench.engines.Settings``)."""

    model_config = _STRICT
    dt: Number = doc("time step (bounded below by IMPACTBENCH_MIN_DT)", "s", 1e-3, default=1e-3, gt=0)
    iterations: StrictInt = doc("solver iterations per step (<= IMPACTBENCH_MAX_ITERATIONS)", "1", 10, default=10, ge=1)
    max_steps: StrictInt = doc("step budget of the replay (<= IMPACTBENCH_MAX_STEPS)", "1", 5000, default=5000, ge=1)
    params: dict[StrictStr, Any] = doc(
        "the engine's own contact knobs, by the engine's names", "none", {}, default_factory=dict
    )


class CompareRequest(BaseModel):
    """``POST /compare``: a scene object or a scenario name."""

    model_config = ConfigDict(
        extra="forbid",
        strict=True,
        json_schema_extra={"examples": [{"scenario": "rod-drop-40deg", "engines": ["pymunk"], "preset": "default"}]},
    )
    scene: dict[str, Any] | None = doc(
        "a scene (geometry, pose, velocity, material: the scene JSON)", "none", None, default=None
    )
    scenario: StrictStr | None = doc(
        "the name of a registered scenario (GET /scenarios)", "none", "rod-drop-40deg", default=None
    )
    engines: list[StrictStr] | None = doc(
        "engines to replay in (GET /engines); null: every available one", "none", ["pymunk"], default=None, min_length=1
    )
    preset: StrictStr = doc(
        "settings preset of each engine (default, accurate, ...)", "none", "default", default="default"
    )
    settings: dict[StrictStr, SettingsIn] | None = doc(
        "per engine: settings replacing the preset", "none", {"pymunk": {"dt": 1e-3, "iterations": 5}}, default=None
    )


class State(BaseModel):
    """A body's velocity after the impact, world frame."""

    u: float | None = doc("velocity of the cg along world x", "m/s", 0.4)
    v: float | None = doc("velocity of the cg along world y", "m/s", 0.9)
    omega: float | None = doc("angular velocity, counter-clockwise", "rad/s", -3.0)


class Solution(Outcome):
    """An analytic solution of the scene's impact, with the bodies in scene order."""

    bodies: list[State] = doc("each body after the impact, world frame, scene order", "none", [])


class EngineEntry(BaseModel):
    """One engine's replay, or why it failed (``error``)."""

    model_config = ConfigDict(extra="allow")
    version: str | None = doc("engine version", "none", "7.0.0", default=None)
    settings: dict[str, Any] | None = doc("settings used", "none", {"dt": 1e-3}, default=None)
    bodies: list[State] | None = doc("each body after the replay, world frame", "none", [], default=None)
    errors: dict[str, dict[str, Any]] | None = doc(
        "errors over C0 against the physics (Routh) and the engine model (newton-lcp)", "1", {}, default=None
    )
    regime: str | None = doc("the replay's regime read from its slip history", "none", "sticking", default=None)
    impulse_normal: float | None = doc("accumulated normal impulse", "N s", 5.7, default=None)
    impulse_tangent: float | None = doc("accumulated friction impulse", "N s", 0.9, default=None)
    max_penetration: float | None = doc("deepest overlap", "m", 1e-4, default=None)
    steps: int | None = doc("steps until separation", "1", 12, default=None)
    wall_s: float | None = doc("wall time of the stepping loop", "s", 0.001, default=None)
    build_s: float | None = doc("wall time to build the engine's world", "s", 0.002, default=None)
    notes: list[str] | None = doc("distortions the adapter saw", "none", [], default=None)
    error: str | None = doc("why the engine gave no answer", "none", None, default=None)


class CompareResponse(BaseModel):
    """The object of ``impactbench compare --json``."""

    model_config = ConfigDict(extra="allow")
    scene: dict[str, Any] = doc("the scene replayed", "none", {})
    truth: Solution = doc("Routh's solution (law poisson)", "none", {})
    model: Solution = doc("the one-step newton-lcp impulse the engines model", "none", {})
    engines: dict[str, EngineEntry] = doc("per engine: its replay and errors", "none", {})


# --- listings ---------------------------------------------------------------------


class EngineInfo(BaseModel):
    """An engine adapter, or why it cannot load."""

    name: str = doc("engine name", "none", "pymunk")
    version: str | None = doc("engine version", "none", "7.0.0", default=None)
    presets: dict[str, dict[str, Any]] | None = doc("named settings", "none", {}, default=None)
    error: str | None = doc("why the engine is not available", "none", None, default=None)


class Health(BaseModel):
    """Liveness."""

    status: Literal["ok"] = doc("always ok when the server answers", "none", "ok")
    version: str = doc("impactbench version", "none", "0.1.0")
    workers: int = doc("replay worker processes ready now", "1", 2)


# --- 3-D scenes: /solve, /compare and /probe ------------------------------------------

SPHERE_SPIN: dict[str, Any] = {
    "name": "sphere-spin",
    "dimension": 3,
    "bodies": [
        {"shape": {"type": "sphere", "radius": 0.1}, "mass": 1.0, "position": [0.0, 0.0, 0.1],
         "orientation": [1.0, 0.0, 0.0, 0.0], "velocity": [1.0, 0.5, -2.0], "omega": [3.0, -1.0, 5.0]},
        {"shape": {"type": "ground"}},
    ],
    "e": 0.5,
    "mu": 0.3,
    "mu_static": None,
}  # fmt: skip
"""The 3-D contract scene: the example of every 3-D request."""

Law3D = Literal["poisson", "newton", "stronge"]


class SolveSceneRequest(BaseModel):
    """``POST /solve`` of a 3-D scene (``"dimension": 3``): the exact spatial impact."""

    model_config = ConfigDict(extra="forbid", strict=True, json_schema_extra={"examples": [{"scene": SPHERE_SPIN}]})
    scene: dict[str, Any] = doc(
        'a 3-D scene ("dimension": 3, z up, the ground z <= 0; the scene JSON of the 3-D impacts)', "none", SPHERE_SPIN
    )
    law: Law3D = doc("restitution law: poisson, newton or stronge", "none", "poisson", default="poisson")


class State3DOut(BaseModel):
    """A body's velocity and spin, world frame (z up)."""

    velocity: list[float | None] = doc("velocity of the cg [vx, vy, vz]", "m/s", [0.6, 0.3, 1.0])
    omega: list[float | None] = doc("angular velocity [wx, wy, wz], right-handed", "rad/s", [1.0, -2.0, 5.0])


class Truth3DOut(BaseModel):
    """The spatial solver's answer (``impactbench.spatial.solve_scene``)."""

    model_config = ConfigDict(extra="allow")
    regime: Literal["sliding", "sticking", "reversal"] = doc("how slip evolves", "none", "sticking")
    impulse: list[float] = doc("total impulse on body 1 [Px, Py, Pz], world", "N s", [-0.3, -0.2, 3.0])
    contact: list[float] = doc("contact point [x, y, z], world", "m", [0.0, 0.0, 0.0])
    law: Law3D = doc("restitution law used", "none", "poisson")
    energy_loss: float = doc("kinetic energy lost", "J", 1.5)
    tier: int = doc("1 closed form, 2 planar reduction, 3 integration in the normal impulse", "1", 1)


class Solve3DResponse(BaseModel):
    """The object of ``impactbench solve SCENE3D``."""

    scene: str = doc("the scene's name", "none", "sphere-spin")
    truth: Truth3DOut = doc("the exact impact", "none", {})
    bodies: list[State3DOut] = doc("each body after the impact, world frame, scene order", "none", [])


class Solution3D(Truth3DOut):
    """The exact answer of a 3-D compare, with the bodies after the impact."""

    bodies: list[State3DOut] = doc("each body after the impact, world frame, scene order", "none", [])


class Engine3DEntry(BaseModel):
    """One engine's 3-D replay, or why there is none (``error``: ``planar engine`` for pymunk and Box2D)."""

    model_config = ConfigDict(extra="allow")
    bodies: list[State3DOut] | None = doc("each body after the replay, world frame", "none", [], default=None)
    impulse: list[float | None] | None = doc(
        "accumulated contact impulse on body 1, world", "N s", [0, 0, 3], default=None
    )
    steps: int | None = doc("steps until separation", "1", 12, default=None)
    wall_s: float | None = doc("wall time of the stepping loop", "s", 0.001, default=None)
    max_penetration: float | None = doc("deepest overlap", "m", 1e-4, default=None)
    settings: dict[str, Any] | None = doc("settings used", "none", {"dt": 1e-3}, default=None)
    notes: list[str] | None = doc("distortions the adapter saw", "none", [], default=None)
    errors: dict[str, float | None] | None = doc(
        "velocity: largest cg-velocity or spin-as-speed error over C0", "1", {"velocity": 0.01}, default=None
    )
    error: str | None = doc("why the engine gave no answer", "none", None, default=None)
    category: str | None = doc("failure category (unsupported, nan, diverged, ...)", "none", None, default=None)


class Compare3DResponse(BaseModel):
    """The object of ``impactbench compare SCENE3D --json``."""

    scene: dict[str, Any] = doc("the 3-D scene replayed", "none", SPHERE_SPIN)
    truth: Solution3D = doc("the spatial solver's answer (law poisson)", "none", {})
    engines: dict[str, Engine3DEntry] = doc("per engine (name or name:preset): its replay and error", "none", {})


DEFAULT_ANGLES_DEG = [0.0, 15.0, 30.0, 45.0]
_PROBE_EXAMPLE: dict[str, Any] = {
    "scene": SPHERE_SPIN,
    "angles": DEFAULT_ANGLES_DEG,
    "engines": ["mujoco", "mujoco:default-elliptic"],
}


class ProbeRequest(BaseModel):
    """``POST /probe``: the rotation probe of a 3-D scene (``impactbench probe --json``)."""

    model_config = ConfigDict(extra="forbid", strict=True, json_schema_extra={"examples": [_PROBE_EXAMPLE]})
    scene: dict[str, Any] = doc('a 3-D scene ("dimension": 3)', "none", SPHERE_SPIN)
    angles: list[Number] = doc(
        "angles about the contact normal, degrees (at least two; at most IMPACTBENCH_MAX_PROBE_ANGLES)",
        "deg", DEFAULT_ANGLES_DEG, default_factory=lambda: list(DEFAULT_ANGLES_DEG), min_length=2,
    )  # fmt: skip
    engines: list[StrictStr] | None = doc(
        "engines, each name or name:preset (at most IMPACTBENCH_MAX_PROBE_ENGINES); null: every registered one",
        "none", ["mujoco", "pybullet:accurate-cone-friction"], default=None, min_length=1,
    )  # fmt: skip
    preset: StrictStr = doc("settings preset of engines named without one", "none", "default", default="default")


class ProbeEngineOut(BaseModel):
    """One engine's probe: its spread, or why there is none."""

    spread: float | None = doc(
        "largest deviation over the angles of the answer turned back, velocity error over C0", "1", 0.17, default=None
    )
    per_angle: list[float | None] | None = doc("deviation at each angle from the first angle's answer", "1",
                                               [0.0, 0.08, 0.14, 0.17], default=None)  # fmt: skip
    error: str | None = doc(
        "why the engine gave no answer (planar engine, unsupported, ...)", "none", None, default=None
    )
    category: str | None = doc("failure category", "none", None, default=None)


class ProbeResponse(BaseModel):
    """The object of ``impactbench probe SCENE3D --json``."""

    scene: str = doc("the scene's name", "none", "sphere-spin")
    angles: list[float] = doc("angles about the contact normal", "deg", DEFAULT_ANGLES_DEG)
    truth_spread: float = doc("the exact solver's own spread (the rounding floor of the probe)", "1", 1e-16)
    truth_per_angle: list[float] = doc("the exact solver's deviation at each angle", "1", [0.0, 1e-16, 0.0, 1e-16])
    engines: dict[str, ProbeEngineOut] = doc("per engine (name or name:preset): its spread", "none", {})
