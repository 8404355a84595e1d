"""The analytic answer for a scene: Routh's solution, rotated back to the world frame.

:func:`analytic` solves a scene's impact in its contact frame
(:func:`impactbench.geometry.contact`) and gives the post-impact velocities in
the world frame; :func:`world_state` and :func:`contact_velocity` turn one
velocity between the two frames.
"""

from __future__ import annotations

from dataclasses import dataclass

from .body import Body
from .geometry import Contact, contact
from .routh import LAWS, Outcome, solve
from .scene_model import BodyState, Scene

__all__ = ["Truth", "analytic", "contact_velocity", "world_state"]


def world_state(body: Body, contact: Contact) -> BodyState:
    """The world-frame velocity of ``body``, whose u, v, omega are in ``contact``'s frame."""
    t, n = contact.tangent, contact.normal
    return BodyState(
        u=body.u * t[0] + body.v * n[0],
        v=body.u * t[1] + body.v * n[1],
        omega=body.omega,
    )


def contact_velocity(state: BodyState, contact: Contact) -> tuple[float, float, float]:
    """``(u, v, omega)`` of a world-frame velocity in ``contact``'s frame (m/s, m/s, rad/s)."""
    (tx, ty), (nx, ny) = contact.tangent, contact.normal
    return state.u * tx + state.v * ty, state.u * nx + state.v * ny, state.omega


@dataclass(frozen=True, slots=True)
class Truth:
    """The analytic answer for a scene: the solver's outcome and world velocities."""

    outcome: Outcome
    """Routh's solution in the contact frame (:func:`impactbench.solve`)."""
    contact: Contact
    """The contact the solution was computed for."""
    bodies: tuple[BodyState, ...]
    """Post-impact velocities, world frame, in ``scene.bodies`` order (ground at rest)."""


def analytic(scene: Scene, *, law: str = "poisson") -> Truth:
    """Solve ``scene``'s impact by Routh's method (``law`` as in :func:`impactbench.solve`).

    Gravity plays no part: the impact is instantaneous. Raises ValueError for
    an invalid scene, a contact :func:`contact` rejects, or bodies that are
    not approaching.
    """
    if law not in LAWS:
        raise ValueError(f"law must be one of {', '.join(LAWS)}; got {law!r}")
    where = contact(scene)
    outcome = solve(
        where.body1,
        where.body2,
        e=scene.e,
        mu=scene.mu,
        mu_static=scene.mu_static,
        law=law,  # type: ignore[arg-type]
    )
    states = [BodyState(0.0, 0.0, 0.0), BodyState(0.0, 0.0, 0.0)]
    states[where.index1] = world_state(outcome.body1, where)
    if not outcome.body2.is_fixed:
        states[where.index2] = world_state(outcome.body2, where)
    return Truth(outcome=outcome, contact=where, bodies=tuple(states))
