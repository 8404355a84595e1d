"""Speed of the pymunk adapter: build, reuse, step, replay, and the harness's overhead.

Run: ``.venv/bin/python benchmarks/bench_pymunk.py [--repeat N]``. For each
scene and preset it prints medians over N replays (every ratio divides two
medians measured in the same run) of

- build: the first replay of a scene family (a new adapter: the Space is
  built), time to a placed Space, us (``Replay.build_s``);
- reuse: the same for a later replay of the family (the cached Space is reset
  and placed), us;
- bare: one plain ``space.step(dt)`` of pymunk's public API on a Space of the
  same family, used, reset and placed the same way, with no collision handler
  and no reads, us per step;
- C step: the same with ``cpSpaceStep`` called directly (what the adapter's
  loop calls; pymunk's ``Space.step`` adds its Python bookkeeping), us per step;
- loop: the adapter's stepping loop with its per-step readout
  (``Replay.wall_s / steps``), us per step;
- replay: the whole ``replay()`` call of a reused family, us;
- loop/bare: **the target's ratio** (the harness's overhead over the engine's
  bare stepping for the same steps; target < 1.2), also loop/C step;
- replay/bare: the whole replay over the same number of bare steps;
- 1st loop: the stepping loop of a family's first replay, us per step (a
  Space that has never stepped is slower: Chipmunk allocates its arbiter and
  contact buffers at the first contact).

The ``gap`` rows start the body 5 cm above the ground with dt = 1e-4 s, so
the replay runs several hundred steps and the per-step cost dominates.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import statistics
import time

import pymunk
from pymunk._chipmunk_cffi import lib as _cp

from impactbench.engine_api import Settings, check_params
from impactbench.engines.pymunk_engine import (
    SCHEMA,
    PymunkEngine,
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


def gap_scenes() -> list[Scene]:
    """Long replays: 5 cm of free flight at 1 m/s before the contact."""
    disk = SceneBody(Disk(0.1), 2.0, (0.0, 0.15), 0.0, (0.5, -1.0), 4.0)
    th = math.radians(40.0)
    rod = SceneBody(Rod(1.0, 0.02), 1.0, (0.5 * math.cos(th), 0.06 + 0.5 * math.sin(th)), th, (1.0, -1.0), 0.0)
    return [
        Scene("disk-gap", (disk, SceneBody(Ground())), 0.5, 0.5),
        Scene("rod-gap", (rod, SceneBody(Ground())), 0.5, 1.0),
    ]


def bare_world(scene: Scene, settings: Settings) -> _World:
    """The adapter's Space for the scene with its collision handlers switched
    back to Chipmunk's defaults (no Python is called during a step)."""
    world = _World(scene, settings, check_params("pymunk", SCHEMA, settings.params))
    world.space.on_collision(begin=pymunk.empty_callback, separate=pymunk.empty_callback)
    return world


def bare(world: _World, scene: Scene, settings: Settings, steps: int, direct: bool) -> float:
    """Plain stepping for ``steps`` steps, s, of a used Space reset and placed as
    the adapter resets and places its cached Space for a replay."""
    params = check_params("pymunk", SCHEMA, settings.params)
    world.reset()
    if params["lead_in"] == "exact":
        t_hit = _time_of_first_overlap(world, scene, float(params["lead_in_depth"]), settings.dt)
        world.place(scene, t_hit - settings.dt)
    else:
        world.place(scene, 0.0)
    space, dt = world.space, settings.dt
    if direct:
        ptr, step = space._space, _cp.cpSpaceStep
        t0 = time.perf_counter()
        for _ in range(steps):
            step(ptr, dt)
        return time.perf_counter() - t0
    t0 = time.perf_counter()
    for _ in range(steps):
        space.step(dt)
    return time.perf_counter() - t0


def measure(scene: Scene, settings: Settings, label: str, repeat: int) -> None:
    engine = PymunkEngine()
    first, first_loop = [], []
    for _ in range(max(5, repeat // 4)):
        r = PymunkEngine().replay(scene, settings)
        first.append(r.build_s)
        first_loop.append(r.wall_s / r.steps)
    engine.replay(scene, settings)  # the family's Space is now cached
    reuse, loop, total, plain, direct = [], [], [], [], []
    world = bare_world(scene, settings)
    steps = 0
    for _ in range(repeat):
        t0 = time.perf_counter()
        r = engine.replay(scene, settings)
        total.append(time.perf_counter() - t0)
        steps = r.steps
        reuse.append(r.build_s)
        loop.append(r.wall_s)
        plain.append(bare(world, scene, settings, r.steps, direct=False))
        direct.append(bare(world, scene, settings, r.steps, direct=True))
    b, c = statistics.median(plain), statistics.median(direct)
    lp, t = statistics.median(loop), statistics.median(total)
    print(
        f"{scene.name:8} {label:8} {steps:5d} {statistics.median(first) * 1e6:8.1f} "
        f"{statistics.median(reuse) * 1e6:8.1f} {b / steps * 1e6:8.2f} {c / steps * 1e6:8.2f} "
        f"{lp / steps * 1e6:8.2f} {t * 1e6:9.1f} {lp / b:9.2f} {lp / c:8.2f} {t / b:11.2f} "
        f"{statistics.median(first_loop) * 1e6:9.2f}"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=200)
    args = parser.parse_args()
    engine = PymunkEngine()
    presets = engine.presets()
    print(engine.version, f"(medians of {args.repeat} replays)")
    print(
        f"{'scene':8} {'preset':8} {'steps':>5} {'build us':>8} {'reuse us':>8} {'bare us':>8} "
        f"{'C step':>8} {'loop us':>8} {'replay us':>9} {'loop/bare':>9} {'loop/C':>8} {'replay/bare':>11} "
        f"{'1st loop':>9}"
    )
    for scene in scenes():
        for preset in ("default", "accurate"):
            measure(scene, presets[preset], preset, args.repeat)
    long_settings = dataclasses.replace(presets["default"], dt=1e-4, max_steps=20000)
    for scene in gap_scenes():
        measure(scene, long_settings, "dt=1e-4", max(10, args.repeat // 10))
    print("loop/bare is the target's ratio (harness over bare space.step, same steps; target < 1.2)")


if __name__ == "__main__":
    main()
