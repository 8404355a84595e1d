"""Speed of the pymunk adapter: build, step, replay, and the harness's overhead.

Run: ``.venv/bin/python benchmarks/bench_pymunk.py [--repeat N]``. For each
scene and preset it prints medians over N replays of

- build: building the Space (and, for ``lead_in = "exact"``, the probe for the
  first overlap), s;
- step: the adapter's stepping loop time / steps, s;
- replay: the whole ``replay()`` call, s;
- bare: the same Space, placed the same way, stepped the same number of times
  with plain ``space.step`` (no callback, no reads), s;
- loop/bare and replay/bare: the harness's overhead ratios, measured in this run.
"""

from __future__ import annotations

import argparse
import math
import statistics
import time

from impactbench.engines.pymunk_engine import (
    PymunkEngine,
    _check_params,
    _time_of_first_overlap,
    _World,
)
from impactbench.scene import Box, Disk, Ground, Rod, Scene, SceneBody


def scenes() -> list[Scene]:
    th = math.radians(40.0)
    rod = SceneBody(Rod(1.0, 0.02), 1.0, (0.5 * math.cos(th), 0.01 + 0.5 * math.sin(th)), th, (1.0, -2.0), 0.0)
    tb = math.radians(30.0)
    corner = (-0.2 * math.cos(tb) + 0.1 * math.sin(tb), -0.2 * math.sin(tb) - 0.1 * math.cos(tb))
    box = SceneBody(Box(0.4, 0.2), 1.0, (-corner[0], -corner[1]), tb, (0.3, -1.5), 0.0)
    disk = SceneBody(Disk(0.1), 2.0, (0.0, 0.1), 0.0, (0.5, -1.0), 4.0)
    return [
        Scene("disk", (disk, SceneBody(Ground())), 0.5, 0.5),
        Scene("rod", (rod, SceneBody(Ground())), 0.5, 1.0),
        Scene("box", (box, SceneBody(Ground())), 0.4, 0.5),
    ]


def bare(scene: Scene, engine: PymunkEngine, preset: str, steps: int) -> float:
    """Plain stepping of the same world for ``steps`` steps, s."""
    settings = engine.presets()[preset]
    params = _check_params(settings.params)
    world = _World(scene, settings, params)
    if params["lead_in"] == "exact":
        world.place(
            scene,
            _time_of_first_overlap(world, scene, float(params["lead_in_depth"]), settings.dt) - settings.dt,
        )
    else:
        world.place(scene, 0.0)
    world.space.on_collision(post_solve=None)
    space, dt = world.space, settings.dt
    t0 = time.perf_counter()
    for _ in range(steps):
        space.step(dt)
    return time.perf_counter() - t0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=200)
    args = parser.parse_args()
    engine = PymunkEngine()
    print(engine.version)
    print(
        f"{'scene':6} {'preset':8} {'steps':>5} {'build us':>9} {'step us':>8} {'replay us':>10} "
        f"{'bare us':>8} {'loop/bare':>9} {'replay/bare':>11}"
    )
    for scene in scenes():
        for preset in ("default", "accurate"):
            settings = engine.presets()[preset]
            build, step, total, plain, loops = [], [], [], [], []
            for _ in range(args.repeat):
                t0 = time.perf_counter()
                r = engine.replay(scene, settings)
                total.append(time.perf_counter() - t0)
                build.append(r.build_s)
                step.append(r.wall_s / r.steps)
                loops.append(r.wall_s)
                plain.append(bare(scene, engine, preset, r.steps))
            b = statistics.median(plain)
            t, loop = statistics.median(total), statistics.median(loops)
            print(
                f"{scene.name:6} {preset:8} {r.steps:5d} {statistics.median(build) * 1e6:9.1f} "
                f"{statistics.median(step) * 1e6:8.2f} {t * 1e6:10.1f} "
                f"{b * 1e6:8.2f} {loop / b:9.2f} {t / b:11.1f}"
            )


if __name__ == "__main__":
    main()
