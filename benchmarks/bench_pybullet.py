"""Speed of the PyBullet adapter: build, step, replay, and the harness's overhead.

For each scene and preset, measured in the same run (medians over --repeat,
the replays and the bare stepping interleaved):
- build: a fresh world for the scene family (connect, shapes, bodies), ms
  (``Replay.build_s`` of the first replay in a new adapter); first: that whole
  first replay, ms; spare: the same world built on a spare connection (the
  first world released, its connection emptied and kept), ms;
- bare step: ``stepSimulation`` alone from the scene's initial state, for the
  same number of steps as the replay, per step (us) and in all (us);
- loop: the adapter's stepping loop with its per-step readout
  (``Replay.wall_s``), us;
- replay: one whole ``replay`` call on the cached world with the same Scene
  object (checks and derived values cached), us;
- reuse: one whole ``replay`` call on the cached world with an equal, new
  Scene object (the scene is checked again), us;
- loop/bare, replay/bare and reuse/bare. The target (the harness adds under
  20 % to the engine's bare stepping) is replay/bare < 1.2; loop/bare is the
  per-step part of it.

The ``small-dt`` rows replay a scene that starts 5 cm from contact with
dt = 1e-4 s and the default parameters (free flight, then the impact; the
rod rocks on the ground for some thousand steps with contact), where the
per-step cost dominates the per-replay cost; they use a tenth of --repeat
(at least 5).
Every scene starts in contact or without ``advanceToContact``, so bare
stepping starts from the replay's own initial state.

Run: ``.venv/bin/python benchmarks/bench_pybullet.py [--repeat N]``.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import statistics
import time

import pybullet

from impactbench.engines.base import Settings
from impactbench.engines.pybullet_engine import PybulletEngine
from impactbench.scene import Box, Disk, Ground, Rod, Scene, SceneBody

SMALL_DT = Settings(dt=1e-4, iterations=50, max_steps=20000, params={}, preset="small-dt")
"""The default parameters with a 1e-4 s step (for the long replays)."""


def scenes() -> dict[str, Scene]:
    """A disk, a rod, a box on the ground and two free disks (see tests/engines/test_pybullet.py)."""
    ground = SceneBody(Ground())
    yc = 0.01 + 0.5 * math.sin(0.7)
    py = 0.2 * math.sin(0.3) + 0.1 * math.cos(0.3)
    return {
        "sphere-ground": Scene(
            "sphere", (SceneBody(Disk(0.1, "sphere"), 1.0, (0.0, 0.1), 0.0, (0.5, -2.0), 0.0), ground), 0.5, 0.3
        ),
        "rod-ground": Scene(
            "rod", (SceneBody(Rod(1.0, 0.02), 1.0, (0.0, yc), 0.7, (0.3, -2.0), 0.0), ground), 0.5, 0.8
        ),
        "box-ground": Scene("box", (SceneBody(Box(0.4, 0.2), 1.0, (0.0, py), 0.3, (1.0, -2.0), 0.0), ground), 0.5, 0.1),
        "two-cylinders": Scene(
            "two",
            (
                SceneBody(Disk(0.1), 1.0, (0.0, 0.1), 0.0, (0.5, -1.0), 2.0),
                SceneBody(Disk(0.15), 3.0, (0.0, -0.15), 0.0, (-0.2, 0.5), -1.0),
            ),
            0.8,
            0.3,
        ),
    }


def long_scenes() -> dict[str, Scene]:
    """The sphere, the rod and two spheres of ``scenes``, 5 cm from contact."""
    ground = SceneBody(Ground())
    yc = 0.06 + 0.5 * math.sin(0.7)
    return {
        "sphere-gap": Scene(
            "sphere-gap",
            (SceneBody(Disk(0.1, "sphere"), 1.0, (0.0, 0.15), 0.0, (0.5, -2.0), 0.0), ground),
            0.5,
            0.3,
        ),
        "rod-gap": Scene(
            "rod-gap", (SceneBody(Rod(1.0, 0.02), 1.0, (0.0, yc), 0.7, (0.3, -2.0), 0.0), ground), 0.5, 0.8
        ),
        "spheres-gap": Scene(
            "spheres-gap",
            (
                SceneBody(Disk(0.1, "sphere"), 1.0, (0.0, 0.15), 0.0, (0.5, -1.0), 2.0),
                SceneBody(Disk(0.15, "sphere"), 3.0, (0.0, -0.15), 0.0, (-0.2, 0.5), -1.0),
            ),
            0.8,
            0.3,
        ),
    }


def _copy(scene: Scene) -> Scene:
    """An equal Scene that is a new object."""
    return dataclasses.replace(scene, bodies=tuple(dataclasses.replace(b) for b in scene.bodies))


def bench(scene: Scene, settings: Settings, repeat: int) -> dict[str, float]:
    """Medians for one scene and settings (see the module docstring)."""
    builds, firsts, spares = [], [], []
    for _ in range(max(3, min(repeat // 20, 10))):
        fresh = PybulletEngine()
        start = time.perf_counter()
        replay = fresh.replay(scene, settings)
        firsts.append(time.perf_counter() - start)
        builds.append(replay.build_s)
        PybulletEngine.clear_cache()  # the world's connection becomes a spare
        spares.append(fresh.replay(scene, settings).build_s)
        fresh.close()

    engine = PybulletEngine()
    first = engine.replay(scene, settings)
    steps = first.steps
    world = engine.build(scene, settings, engine._params(settings))  # a twin of the cached world, for bare steps
    engine.reset(world, scene, settings, engine._params(settings))
    states = [(b.position[0], b.position[1], b.angle, b.velocity[0], b.velocity[1], b.omega) for b in scene.bodies]
    copies = [_copy(scene) for _ in range(repeat)]
    replays, reuses, loops, bare = [], [], [], []
    cid = world.client
    step = pybullet.stepSimulation
    for k in range(repeat):
        start = time.perf_counter()
        replay = engine.replay(scene, settings)
        replays.append(time.perf_counter() - start)
        loops.append(replay.wall_s)
        start = time.perf_counter()
        engine.replay(copies[k], settings)
        reuses.append(time.perf_counter() - start)
        # Bare stepping from the same state, for the same steps, after the same flush.
        for index, body_id in enumerate(world.body_ids):
            if world.free[index]:
                pybullet.resetJointState(body_id, 1, 1e3 * (index + 1), 0.0, physicsClientId=cid)
        pybullet.performCollisionDetection(physicsClientId=cid)
        engine._set_states(world, states)
        start = time.perf_counter()
        for _ in range(steps):
            step(physicsClientId=cid)
        bare.append(time.perf_counter() - start)
    PybulletEngine.release(world)
    engine.close()
    b = statistics.median(bare)
    r, u, lp = statistics.median(replays), statistics.median(reuses), statistics.median(loops)
    return {
        "steps": steps,
        "build_ms": 1e3 * statistics.median(builds),
        "first_ms": 1e3 * statistics.median(firsts),
        "spare_ms": 1e3 * statistics.median(spares),
        "step_us": 1e6 * b / steps,
        "bare_us": 1e6 * b,
        "loop_us": 1e6 * lp,
        "replay_us": 1e6 * r,
        "reuse_us": 1e6 * u,
        "loop_bare": lp / b,
        "replay_bare": r / b,
        "reuse_bare": u / b,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=200, help="replays per scene and preset (default 200)")
    args = parser.parse_args()
    engine = PybulletEngine()
    presets = engine.presets()
    print(f"pybullet {engine.version}; medians of {args.repeat} runs; target: replay/bare < 1.2")
    engine.close()
    header = (
        f"{'scene':15s} {'preset':9s} {'steps':>5s} {'build ms':>8s} {'first ms':>8s} {'spare ms':>8s} {'step us':>7s} "
        f"{'bare us':>8s} {'loop us':>8s} {'replay us':>9s} {'reuse us':>8s} "
        f"{'loop/bare':>9s} {'replay/bare':>11s} {'reuse/bare':>10s}"
    )
    print(header)
    runs = [(name, scene, presets[p], args.repeat) for name, scene in scenes().items() for p in ("default", "accurate")]
    runs += [(name, scene, SMALL_DT, max(5, args.repeat // 10)) for name, scene in long_scenes().items()]
    for name, scene, settings, repeat in runs:
        m = bench(scene, settings, repeat)
        print(
            f"{name:15s} {settings.preset:9s} {m['steps']:5d} {m['build_ms']:8.2f} {m['first_ms']:8.2f} {m['spare_ms']:8.2f} "
            f"{m['step_us']:7.2f} {m['bare_us']:8.1f} {m['loop_us']:8.1f} {m['replay_us']:9.1f} "
            f"{m['reuse_us']:8.1f} {m['loop_bare']:9.2f} {m['replay_bare']:11.2f} {m['reuse_bare']:10.2f}"
        )


if __name__ == "__main__":
    main()
