"""Request and response models of the HTTP edge (pydantic lives only here).

Each model converts to the library's values (``impactbench.Body``,
``impactbench.impact.Impact``) at the edge; the library does the validation
that needs physics (e.g. "not approaching") and its ValueError becomes a 422.
"""

from __future__ import annotations

from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field

from impactbench.body import Body
from impactbench.engines import engine_names
from impactbench.impact import Impact

EngineName = Literal.__getitem__(engine_names())  # type: ignore[attr-defined]
"""The registered engines (entry points and IMPACTBENCH_ENGINES) when the app is built."""
Law = Literal["poisson", "newton", "stronge", "newton-lcp"]


class BodyIn(BaseModel):
    """A body in the seed's contact frame (m, m/s, rad/s); ``fixed`` for the ground."""

    model_config = ConfigDict(extra="forbid")
    fixed: bool = False
    mass: float | None = Field(default=None, description="kg; null or fixed=true for an immovable body")
    k: float | None = Field(default=None, description="radius of gyration about the cg, m")
    x: float = 0.0
    y: float = 0.0
    u: float = 0.0
    v: float = 0.0
    omega: float = 0.0

    def to_body(self, name: str) -> Body:
        if self.fixed or self.mass is None:
            return Body.fixed(u=self.u, v=self.v, omega=self.omega)
        if self.k is None:
            raise ValueError(f"{name}.k is required for a movable body")
        try:
            return Body(mass=self.mass, k=self.k, x=self.x, y=self.y, u=self.u, v=self.v, omega=self.omega)
        except ValueError as error:
            raise ValueError(f"{name}: {error}") from None


class SolveRequest(BaseModel):
    """One impact: ``POST /solve`` and ``POST /diagram``."""

    model_config = ConfigDict(extra="forbid")
    body1: BodyIn
    body2: BodyIn
    e: float = Field(ge=0.0, le=1.0)
    mu: float = Field(ge=0.0)
    mu_static: float | None = None
    law: Law = "poisson"

    def to_impact(self) -> Impact:
        return Impact(
            body1=self.body1.to_body("body1"),
            body2=self.body2.to_body("body2"),
            e=self.e,
            mu=self.mu,
            mu_static=self.mu_static,
            law=self.law,
        )


class BatchRequest(BaseModel):
    """Many impacts in one request: ``POST /solve/batch``."""

    model_config = ConfigDict(extra="forbid")
    impacts: list[SolveRequest] = Field(min_length=1, max_length=100_000)


class CompareRequest(BaseModel):
    """``POST /compare``: a scene object or a scenario name."""

    model_config = ConfigDict(extra="forbid")
    scene: dict[str, Any] | None = None
    scenario: str | None = None
    engines: list[EngineName] = list(engine_names())  # type: ignore[valid-type]
    preset: Literal["default", "accurate"] = "default"
    settings: dict[str, dict[str, Any]] | None = Field(
        default=None, description="per engine: Settings fields (dt, iterations, max_steps, params)"
    )
