"""How far an engine's replay is from an analytic answer.

Every error is scale-free: velocities are divided by the approach speed
``C0`` (eq. 10) and energies by the kinetic energy before impact, so rows of
different scenes can be pooled per regime.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import TYPE_CHECKING, Any

from .body import Body
from .scene import Truth, contact_velocity

if TYPE_CHECKING:
    from impactbench.engines.base import Replay

__all__ = ["Errors", "errors"]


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
