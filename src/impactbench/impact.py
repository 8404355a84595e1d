"""An impact problem as one value: two bodies and the contact's material.

This is the JSON shape of ``impactbench solve`` and ``POST /solve``:
``{"body1": {...}, "body2": {...} | {"fixed": true}, "e": .., "mu": ..,
"mu_static": .., "law": ..}``, each body ``{"mass", "k", "x", "y", "u", "v",
"omega"}`` in the seed's contact frame (see :mod:`impactbench.body`).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from .body import Body
from .routh import Law, Outcome, solve

__all__ = ["Impact"]

_BODY_KEYS = ("mass", "k", "x", "y", "u", "v", "omega")
_IMPACT_KEYS = ("body1", "body2", "e", "mu", "mu_static", "law")


@dataclass(frozen=True, slots=True)
class Impact:
    """Body 1 (above) striking body 2 (below), with restitution and friction."""

    body1: Body
    body2: Body
    e: float
    mu: float
    mu_static: float | None = None
    law: Law = "poisson"

    def solve(self) -> Outcome:
        """The impact solved by :func:`impactbench.solve`."""
        return solve(self.body1, self.body2, e=self.e, mu=self.mu, mu_static=self.mu_static, law=self.law)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> Impact:
        """Build from the JSON shape; ValueError names the offending field."""
        if not isinstance(data, Mapping):
            raise ValueError(f"an impact must be a JSON object, got {type(data).__name__}")
        unknown = sorted(set(data) - set(_IMPACT_KEYS))
        if unknown:
            raise ValueError(f"unknown field(s) {', '.join(unknown)}; expected {', '.join(_IMPACT_KEYS)}")
        for name in ("body1", "body2", "e", "mu"):
            if name not in data:
                raise ValueError(f"{name} is required")
        return cls(
            body1=_body(data["body1"], "body1"),
            body2=_body(data["body2"], "body2"),
            e=_number(data["e"], "e"),
            mu=_number(data["mu"], "mu"),
            mu_static=None if data.get("mu_static") is None else _number(data["mu_static"], "mu_static"),
            law=data.get("law", "poisson"),
        )

    def to_dict(self) -> dict[str, Any]:
        """The JSON shape (an immovable body as ``{"fixed": true, ...}``)."""
        return {
            "body1": _body_dict(self.body1),
            "body2": _body_dict(self.body2),
            "e": self.e,
            "mu": self.mu,
            "mu_static": self.mu_static,
            "law": self.law,
        }


def _number(value: Any, name: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ValueError(f"{name} must be a number, got {value!r}")
    return float(value)


def _body(data: Any, name: str) -> Body:
    if not isinstance(data, Mapping):
        raise ValueError(f"{name} must be an object with {', '.join(_BODY_KEYS)} or fixed")
    unknown = sorted(set(data) - set(_BODY_KEYS) - {"fixed"})
    if unknown:
        raise ValueError(f"{name}: unknown field(s) {', '.join(unknown)}")
    values = {key: _number(data[key], f"{name}.{key}") for key in _BODY_KEYS if data.get(key) is not None}
    if data.get("fixed") or ("mass" in data and data["mass"] is None):
        velocity = {key: values[key] for key in ("u", "v", "omega") if key in values}
        return Body.fixed(**velocity)
    for key in ("mass", "k"):
        if key not in values:
            raise ValueError(f"{name}.{key} is required for a movable body")
    try:
        return Body(**values)
    except ValueError as error:
        raise ValueError(f"{name}: {error}") from None


def _body_dict(body: Body) -> dict[str, Any]:
    if body.is_fixed:
        return {"fixed": True, "u": body.u, "v": body.v, "omega": body.omega}
    return {key: getattr(body, key) for key in _BODY_KEYS}
