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
    low = s3._lowest_point(body, "bodies[0]")
    body = s3.Body3D(body.shape, 1.7, (0.0, 0.0, -float(low[2])), body.orientation, body.velocity, body.omega)
    return s3.Scene3D("box corner", (body, s3.Body3D(s3.Ground())), e=0.5, mu=0.6)


def main() -> None:
    for name, scene in (("corner-sticking", corner()),):
        out = solve_scene(scene)
        save_spatial(out.solution, HERE / f"{name}.png", mu=scene.mu, title=f"{scene.name}: mu = {scene.mu}")
    sliding = s3.Scene3D("box corner", corner().bodies, e=0.5, mu=0.3)
    save_spatial(solve_scene(sliding).solution, HERE / "corner-sliding.png", mu=0.3, title="box corner: mu = 0.3")


if __name__ == "__main__":
    main()
