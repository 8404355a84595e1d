"""One impact for each of the seed's impulse-diagram types (Fig. 4 a-d).

All strike a fixed ground with e = 0.5; the bodies have unit mass.

- a: a sphere (r = 0.1 m, k^2 = 2/5 r^2) skidding fast: slides throughout.
- b: the same sphere skidding slowly: sliding stops and it rolls (c = 0, so
  I_F stays constant along the no-sliding line).
- c: a thin rod (L = 1 m, k^2 = L^2/12) at 30 deg, its lower end sliding
  forward with c > 0; friction then holds back a backward slip (|c| <= mu a).
- d: the same rod with less friction (|c| > mu a): the slip reverses.
"""

from __future__ import annotations

import math

from .body import Body
from .impact import Impact

__all__ = ["FIG4", "fig4"]


def _sphere(u: float) -> Body:
    r = 0.1
    return Body(mass=1.0, k=r * math.sqrt(0.4), x=0.0, y=r, u=u, v=-1.0)


def _rod(theta_deg: float) -> tuple[Body, float]:
    """The rod at theta and its thin-rod sticking bound 3 sin cos / (1 + 3 sin^2)."""
    t = math.radians(theta_deg)
    body = Body(mass=1.0, k=1.0 / math.sqrt(12.0), x=0.5 * math.cos(t), y=0.5 * math.sin(t), u=0.3, v=-1.0)
    return body, 3 * math.sin(t) * math.cos(t) / (1 + 3 * math.sin(t) ** 2)


def fig4(kind: str) -> Impact:
    """The example impact of Fig. 4 type ``kind`` ("a", "b", "c" or "d")."""
    ground = Body.fixed()
    if kind == "a":
        return Impact(_sphere(5.0), ground, e=0.5, mu=0.2)
    if kind == "b":
        return Impact(_sphere(0.5), ground, e=0.5, mu=0.3)
    if kind in ("c", "d"):
        rod, bound = _rod(30.0)
        return Impact(rod, ground, e=0.5, mu=bound * (1.2 if kind == "c" else 0.6))
    raise ValueError(f"kind must be one of a, b, c, d; got {kind!r}")


FIG4: tuple[str, ...] = ("a", "b", "c", "d")
