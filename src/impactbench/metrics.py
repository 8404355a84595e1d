"""How far an engine's replay is from an analytic answer, and the one registry
of metrics that drives the store's columns and every summary.

Every error is scale-free: velocities are divided by the approach speed
``C0`` (eq. 10), energies by the kinetic energy before impact and impulses
by the true normal impulse ``I_N``, so rows of different scenes can be
pooled per regime. A metric scored against an analytic answer is stored
twice, against Routh-Poisson (``physics_<name>``) and against the one-step
newton-lcp impulse (``model_<name>``); a metric of the replay alone
(penetration, contact duration) is stored once under its own name.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import asdict, dataclass
from typing import TYPE_CHECKING, Any, Literal

from .body import Body
from .scene import Truth, contact_velocity

if TYPE_CHECKING:
    from impactbench.engines import Replay

__all__ = [
    "METRICS",
    "REFERENCES",
    "Errors",
    "Metric",
    "errors",
    "metric",
    "metric_columns",
    "replay_metrics",
]

REFERENCES: tuple[str, ...] = ("physics", "model")
"""The two analytic answers a replay is scored against: Routh-Poisson, newton-lcp."""


@dataclass(frozen=True, slots=True)
class Errors:
    """An engine's post-impact state against one analytic answer (dimensionless)."""

    velocity: float
    """Largest error in u, v or k*omega of a free body, over C0."""
    normal: float
    """Error in the separation velocity C_end (eq. 12), over C0; signed (> 0: too little bounce)."""
    tangential: float
    """Error in the final slip S_end (eq. 11), over C0; signed."""
    energy: float
    """Error in the energy lost, over the kinetic energy before impact; signed."""
    impulse_normal: float | None
    """Relative error of the normal impulse I_N (None if the engine hides it)."""
    impulse_tangent: float | None
    """Error of the friction impulse I_F, over the true I_N (None if hidden)."""
    regime_match: bool
    """Whether the engine's slip history shows the analytic regime."""

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready form."""
        return asdict(self)


@dataclass(frozen=True, slots=True)
class Metric:
    """One number recorded for every replay: a store column and a summary entry."""

    name: str
    """Short name; the store column is ``<reference>_<name>`` or ``name`` alone."""
    unit: str
    """Unit of the value ("1" for a dimensionless ratio)."""
    definition: str
    """What is measured, in one sentence."""
    better: Literal["lower", "higher"]
    """Which way is better; for a ``signed`` metric, its magnitude."""
    signed: bool
    """Whether the value carries a sign (summaries then pool its magnitude)."""
    scored: Callable[[Errors], float | None] | None = None
    """The value from the scored errors, for a metric against an analytic answer."""
    measured: Callable[[Replay], float | None] | None = None
    """The value from the replay alone, for a metric of the engine's run itself."""
    spatial: str = ""
    """Its definition in a 3-D row (against the spatial solver, ``physics_`` column only;
    :func:`impactbench.bench3d.metrics3d`); empty: NULL in 3-D rows."""

    def columns(self) -> tuple[str, ...]:
        """The store columns of this metric."""
        if self.scored is not None:
            return tuple(f"{reference}_{self.name}" for reference in REFERENCES)
        return (self.name,)


def _contact_duration(replay: Replay) -> float:
    # ``slip`` holds the slip before impact, then one value per step in contact.
    return max(len(replay.slip) - 1, 0) * replay.settings.dt


METRICS: tuple[Metric, ...] = (
    Metric(
        "velocity",
        "1",
        "largest error in u, v or k*omega of a free body after impact, over the approach speed C0 (eq. 10)",
        "lower",
        False,
        scored=lambda e: e.velocity,
        spatial="largest of the cg velocity error |dv| and the spin error as a speed sqrt(dw . J dw / m) of a free body, over C0",
    ),
    Metric(
        "normal",
        "1",
        "error in the separation velocity C_end (eq. 12) over C0; > 0: too little bounce",
        "lower",
        True,
        scored=lambda e: e.normal,
        spatial="minus the error in the contact's normal separation velocity, over C0",
    ),
    Metric(
        "tangential",
        "1",
        "error in the final slip velocity S_end (eq. 11) over C0",
        "lower",
        True,
        scored=lambda e: e.tangential,
        spatial="magnitude of the error in the contact's final slip velocity, over C0",
    ),
    Metric(
        "energy",
        "1",
        "error in the kinetic energy lost, over the kinetic energy before impact",
        "lower",
        True,
        scored=lambda e: e.energy,
        spatial="error in the kinetic energy lost, over the kinetic energy before impact",
    ),
    Metric(
        "impulse_normal",
        "1",
        "relative error of the normal impulse I_N (null when the engine hides its impulses)",
        "lower",
        True,
        scored=lambda e: e.impulse_normal,
        spatial="error of the normal component of the contact impulse, over the true normal impulse",
    ),
    Metric(
        "impulse_friction",
        "1",
        "error of the friction impulse I_F over the true I_N (null when the engine hides it)",
        "lower",
        True,
        scored=lambda e: e.impulse_tangent,
        spatial="magnitude of the error of the tangential contact impulse, over the true normal impulse",
    ),
    Metric(
        "regime_match",
        "1",
        "1 when the engine's slip history shows the analytic regime, else 0",
        "higher",
        False,
        scored=lambda e: float(e.regime_match),
    ),
    Metric(
        "penetration",
        "m",
        "deepest overlap of the two bodies seen during the replay",
        "lower",
        False,
        measured=lambda r: r.max_penetration,
        spatial="deepest overlap of the two bodies seen during the replay",
    ),
    Metric(
        "contact_duration",
        "s",
        "time in contact: steps in contact times the time step (0 for a rigid impact)",
        "lower",
        False,
        measured=_contact_duration,
    ),
)
"""Every metric, in column order. A new metric is one entry here."""


def metric(name: str) -> Metric:
    """The metric called ``name``; ValueError listing the known ones."""
    for entry in METRICS:
        if entry.name == name:
            return entry
    raise ValueError(f"unknown metric {name!r}; known: {', '.join(m.name for m in METRICS)}")


def metric_columns() -> tuple[str, ...]:
    """Every metric column of the store, in order."""
    return tuple(column for entry in METRICS for column in entry.columns())


def replay_metrics(replay: Replay, scored: dict[str, Errors]) -> dict[str, float | None]:
    """Every metric column's value for one replay; ``scored`` maps each of
    :data:`REFERENCES` to the replay's :class:`Errors` against that answer."""
    values: dict[str, float | None] = {}
    for entry in METRICS:
        if entry.scored is not None:
            for reference in REFERENCES:
                values[f"{reference}_{entry.name}"] = entry.scored(scored[reference])
        elif entry.measured is not None:
            values[entry.name] = entry.measured(replay)
    return values


def _moved(body: Body, state_u: float, state_v: float, omega: float) -> Body:
    return body if body.is_fixed else body.with_velocity(state_u, state_v, omega)


def errors(truth: Truth, replay: Replay) -> Errors:
    """Score ``replay`` against ``truth`` (both for the same scene)."""
    where, out = truth.contact, truth.outcome
    before1, before2 = where.body1, where.body2
    after1 = _moved(before1, *contact_velocity(replay.bodies[where.index1], where))
    after2 = _moved(before2, *contact_velocity(replay.bodies[where.index2], where))
    S = after1.u + after1.omega * after1.y - after2.u + after2.omega * after2.y  # eq. (7)
    C = after2.v - after2.omega * after2.x - after1.v + after1.omega * after1.x  # eq. (8)
    C0 = out.C0
    worst = 0.0
    for engine_body, true_body in ((after1, out.body1), (after2, out.body2)):
        if true_body.is_fixed:
            continue
        worst = max(
            worst,
            abs(engine_body.u - true_body.u),
            abs(engine_body.v - true_body.v),
            abs(engine_body.omega - true_body.omega) * true_body.k,
        )
    ke0 = before1.kinetic_energy + before2.kinetic_energy
    engine_loss = ke0 - after1.kinetic_energy - after2.kinetic_energy
    impulse_normal = impulse_tangent = None
    if replay.impulse_normal is not None and out.I_N > 0:
        impulse_normal = (replay.impulse_normal - out.I_N) / out.I_N
    if replay.impulse_tangent is not None and out.I_N > 0:
        impulse_tangent = (replay.impulse_tangent - out.I_F) / out.I_N
    return Errors(
        velocity=worst / C0,
        normal=(C - out.C_end) / C0,
        tangential=(S - out.S_end) / C0,
        energy=(engine_loss - out.energy_loss) / ke0 if ke0 > 0 else math.nan,
        impulse_normal=impulse_normal,
        impulse_tangent=impulse_tangent,
        regime_match=replay.regime == out.regime,
    )
