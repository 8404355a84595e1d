"""Speed of the PyBullet adapter: build, step, replay, and the harness's overhead.

For each scene and preset, measured in the same run (medians over --repeat):
- build: a fresh world for the scene family (connect, shapes, bodies), ms;
- bare step: ``stepSimulation`` alone from the scene's initial state, for the
  same number of steps as the replay, per step, us;
- replay: one ``replay`` on the cached world (reset, flush, stepping,
  contact read-out, result), us; loop: the stepping loop alone (Replay.wall_s);
- overhead: replay / bare stepping - 1, and loop / bare stepping - 1.

Run: ``.venv/bin/python benchmarks/bench_pybullet.py [--repeat N]``.
"""

from __future__ import annotations

import argparse
import math
import statistics
import time

import pybullet

from impactbench.engines.pybullet_engine import PybulletEngine
from impactbench.scene import Box, Disk, Ground, Rod, Scene, SceneBody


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


def bench(name: str, scene: Scene, preset: str, repeat: int) -> dict[str, float]:
    """Medians for one scene and preset (see the module docstring)."""
    builds = []
    for _ in range(max(3, repeat // 20)):
        fresh = PybulletEngine()
        builds.append(fresh.replay(scene, fresh.presets()[preset]).build_s)
        fresh.close()

    engine = PybulletEngine()
    settings = engine.presets()[preset]
    first = engine.replay(scene, settings)
    steps = first.steps
    world = engine._world(scene, dict(settings.params))
    states = [(b.position[0], b.position[1], b.angle, b.velocity[0], b.velocity[1], b.omega) for b in scene.bodies]
    replays, loops, bare = [], [], []
    cid = world.client
    step = pybullet.stepSimulation
    for _ in range(repeat):
        start = time.perf_counter()
        replay = engine.replay(scene, settings)
        replays.append(time.perf_counter() - start)
        loops.append(replay.wall_s)
        # Bare stepping from the same state, for the same steps.
        for index, body_id in enumerate(world.body_ids):
            if world.free[index]:
                pybullet.resetJointState(body_id, 1, 1e3 * (index + 1), 0.0, physicsClientId=cid)
        pybullet.performCollisionDetection(physicsClientId=cid)
        engine._set_states(world, states)
        start = time.perf_counter()
        for _ in range(steps):
            step(physicsClientId=cid)
        bare.append(time.perf_counter() - start)
    engine.close()
    b, r, lp = statistics.median(bare), statistics.median(replays), statistics.median(loops)
    return {
        "steps": steps,
        "build_ms": 1e3 * statistics.median(builds),
        "step_us": 1e6 * b / steps,
        "bare_us": 1e6 * b,
        "loop_us": 1e6 * lp,
        "replay_us": 1e6 * r,
        "loop_overhead": lp / b - 1.0,
        "replay_overhead": r / b - 1.0,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=200, help="replays per scene and preset (default 200)")
    args = parser.parse_args()
    engine = PybulletEngine()
    print(f"pybullet {engine.version}; medians of {args.repeat} runs")
    engine.close()
    header = (
        f"{'scene':15s} {'preset':9s} {'steps':>5s} {'build ms':>9s} {'step us':>8s} {'bare us':>8s} "
        f"{'loop us':>8s} {'replay us':>9s} {'loop/bare':>9s} {'replay/bare':>11s}"
    )
    print(header)
    for name, scene in scenes().items():
        for preset in ("default", "accurate"):
            m = bench(name, scene, preset, args.repeat)
            print(
                f"{name:15s} {preset:9s} {m['steps']:5d} {m['build_ms']:9.2f} {m['step_us']:8.2f} "
                f"{m['bare_us']:8.1f} {m['loop_us']:8.1f} {m['replay_us']:9.1f} "
                f"{1 + m['loop_overhead']:9.2f} {1 + m['replay_overhead']:11.2f}"
            )


if __name__ == "__main__":
    main()
