"""Draw the figures of docs/spatial.md: ``.venv/bin/python docs/spatial/draw.py``."""

from __future__ import annotations

import math
from pathlib import Path

from impactbench import scene3d as s3
from impactbench.spatial import solve_scene
from impactbench.spatial_diagram import save_spatial

HERE = Path(__file__).resolve().parent


def corner() -> s3.Scene3D:
    """A 0.2 x 0.15 x 0.1 m box of 1.7 kg on one corner, slipping out of any symmetry plane."""
    q = (0.9, 0.3, 0.2, 0.1)
    norm = math.sqrt(sum(c * c for c in q))
    body = s3.Body3D(
        s3.Box((0.2, 0.15, 0.1)),
        1.7,
        orientation=tuple(c / norm for c in q),
        velocity=(0.5, 0.3, -1.0),
        omega=(0.2, -0.4, 0.3),
    )
    return s3.Scene3D("box corner", (s3.placed_on_ground(body), s3.Body3D(s3.Ground())), e=0.5, mu=0.6)


def main() -> None:
    sticking = corner()
    sliding = s3.Scene3D("box corner", sticking.bodies, e=0.5, mu=0.3)
    for name, scene in (("corner-sticking", sticking), ("corner-sliding", sliding)):
        out = solve_scene(scene)
        save_spatial(out.solution, HERE / f"{name}.png", mu=scene.mu, title=f"{scene.name}: mu = {scene.mu}")


if __name__ == "__main__":
    main()
