"""A rigid body at the instant of impact, in the seed's contact frame.

Frame (*General Solution of the Rigid Body Impact Problem*, Fig. 1): the origin is the point of
impact, +y is the common normal pointing into body 1 (the upper body), +x the
tangent. For either body, ``x`` and ``y`` are the components of the distance of
its centre of gravity from the point of impact: ``x`` along +x for both bodies,
``y`` along the normal *into that body*, so body 2's cg sits at (x2, -y2).
``omega`` is counter-clockwise for both bodies.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass

import numpy as np

__all__ = ["Body"]


@dataclass(frozen=True, slots=True)
class Body:
    """One body of a planar impact; immutable and validated on construction.

    A body with ``mass=math.inf`` is immovable (the ground): its ``k``, ``x``
    and ``y`` do not matter and its velocity is kept by the impact.
    """

    mass: float
    """Mass M, kg; ``math.inf`` for an immovable body."""
    k: float
    """Radius of gyration about the cg, m."""
    x: float = 0.0
    """Tangential distance of the cg from the point of impact, m."""
    y: float = 0.0
    """Normal distance of the cg from the point of impact, into the body, m."""
    u: float = 0.0
    """Velocity of the cg along the tangent +x, m/s."""
    v: float = 0.0
    """Velocity of the cg along the normal +y, m/s."""
    omega: float = 0.0
    """Angular velocity, counter-clockwise, rad/s."""

    def __post_init__(self) -> None:
        for name in ("mass", "k", "x", "y", "u", "v", "omega"):
            value = getattr(self, name)
            if type(value) is not float:  # ints and numpy scalars (np.int64, np.float32) are numbers too
                if not isinstance(value, numbers.Real) or isinstance(value, (bool, np.bool_)):
                    raise TypeError(f"Body.{name} must be a real number, got {value!r}")
                object.__setattr__(self, name, float(value))
        for name in ("mass", "k"):
            value = getattr(self, name)
            if not value > 0:  # also catches NaN
                raise ValueError(f"Body.{name} must be positive, got {value!r}")
        if math.isinf(self.k):
            raise ValueError(f"Body.k must be finite, got {self.k!r}")
        for name in ("x", "y", "u", "v", "omega"):
            value = getattr(self, name)
            if not math.isfinite(value):
                raise ValueError(f"Body.{name} must be finite, got {value!r}")

    @classmethod
    def fixed(cls, *, u: float = 0.0, v: float = 0.0, omega: float = 0.0) -> Body:
        """An immovable body (infinite mass), at rest unless told otherwise."""
        return cls(mass=math.inf, k=1.0, u=u, v=v, omega=omega)

    @property
    def is_fixed(self) -> bool:
        """True for a body of infinite mass."""
        return math.isinf(self.mass)

    @property
    def kinetic_energy(self) -> float:
        """Kinetic energy, J; 0 for an immovable body."""
        if self.is_fixed:
            return 0.0
        return 0.5 * self.mass * (self.u**2 + self.v**2 + (self.k * self.omega) ** 2)

    def with_velocity(self, u: float, v: float, omega: float) -> Body:
        """The same body moving with another velocity (m/s, m/s, rad/s).

        Only the new velocity is checked (finite); the rest was checked when
        this body was made.
        """
        if not (math.isfinite(u) and math.isfinite(v) and math.isfinite(omega)):
            raise ValueError(f"Body velocity must be finite, got u={u!r}, v={v!r}, omega={omega!r}")
        return self._moving(u, v, omega)

    def _moving(self, u: float, v: float, omega: float) -> Body:
        """:meth:`with_velocity` for velocities the caller knows to be finite floats (the solver's)."""
        body = object.__new__(Body)
        setattr_ = object.__setattr__
        setattr_(body, "mass", self.mass)
        setattr_(body, "k", self.k)
        setattr_(body, "x", self.x)
        setattr_(body, "y", self.y)
        setattr_(body, "u", u)
        setattr_(body, "v", v)
        setattr_(body, "omega", omega)
        return body
