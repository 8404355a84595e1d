"""Speed of the MuJoCo adapter: build, step, replay, and its overhead over bare stepping.

Run: ``.venv/bin/python benchmarks/bench_mujoco.py [--repeats N]``. Prints
medians (over N repeats) measured in the same run, and the ratio

    overhead = (replay wall time - bare mj_step loop for the same steps) / bare loop

for the whole ``replay()`` call and for its stepping loop alone (``loop``),

where the bare loop steps the same compiled model from the same state for the
same number of steps with no readout.
"""

from __future__ import annotations

import argparse
import math
import statistics
import time

import mujoco

from impactbench.engines.mujoco_engine import MujocoEngine, mjcf
from impactbench.scene import Disk, Ground, Rod, Scene, SceneBody

SCENES = {
    "sphere-slide": Scene(
        "sphere-slide",
        (
            SceneBody(Disk(0.1, "sphere"), 1.0, (0.0, 0.1), 0.0, (3.0, -1.0), 0.0),
            SceneBody(Ground()),
        ),
        0.5,
        0.3,
    ),
    "rod-40deg": Scene(
        "rod-40deg",
        (
            SceneBody(
                Rod(1.0, 0.02),
                1.0,
                (0.5 * math.cos(0.7), 0.5 * math.sin(0.7) + 0.01),
                0.7,
                (0.0, -1.0),
                0.0,
            ),
            SceneBody(Ground()),
        ),
        0.5,
        0.8,
    ),
}


def bare_loop(model: mujoco.MjModel, data: mujoco.MjData, scene: Scene, steps: int) -> float:
    """Wall time of ``steps`` plain mj_step calls from the scene's initial state, s."""
    mujoco.mj_resetData(model, data)
    b = scene.bodies[0]
    data.qpos[:3] = (*b.position, b.angle)
    data.qvel[:3] = (*b.velocity, b.omega)
    t0 = time.perf_counter()
    for _ in range(steps):
        mujoco.mj_step(model, data)
    return time.perf_counter() - t0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=50)
    args = parser.parse_args()
    engine = MujocoEngine()
    print(f"MuJoCo {engine.version}; medians over {args.repeats} repeats")
    header = (
        f"{'scene':14s} {'preset':9s} {'steps':>5s} {'build ms':>9s} {'reuse ms':>9s} "
        f"{'step us':>8s} {'replay ms':>10s} {'loop ms':>8s} {'bare ms':>8s} {'overhead':>9s} {'loop ovh':>9s}"
    )
    print(header)
    for name, scene in SCENES.items():
        for preset in ("default", "accurate"):
            settings = engine.presets()[preset]
            builds, reuses, replays, loops, bares = [], [], [], [], []
            for _ in range(args.repeats):  # build: MJCF text + compile, as on a family's first replay
                t0 = time.perf_counter()
                model = mujoco.MjModel.from_xml_string(mjcf(scene, settings))
                builds.append(time.perf_counter() - t0)
            rep = engine.replay(scene, settings)  # compiles once; later replays reuse the model
            steps = rep.steps
            for _ in range(args.repeats):
                t0 = time.perf_counter()
                rep = engine.replay(scene, settings)
                replays.append(time.perf_counter() - t0)
                reuses.append(rep.build_s)
                loops.append(rep.wall_s)
            if settings.params.get("invweight_scale", 1.0) != 1.0:
                model.body_invweight0[1:] *= settings.params["invweight_scale"]
            data = mujoco.MjData(model)
            for _ in range(args.repeats):
                bares.append(bare_loop(model, data, scene, steps))
            build, reuse = statistics.median(builds), statistics.median(reuses)
            replay, loop, bare = (
                statistics.median(replays),
                statistics.median(loops),
                statistics.median(bares),
            )
            print(
                f"{name:14s} {preset:9s} {steps:5d} {build * 1e3:9.3f} {reuse * 1e3:9.4f} "
                f"{bare / steps * 1e6:8.2f} {replay * 1e3:10.3f} {loop * 1e3:8.3f} {bare * 1e3:8.3f} "
                f"{(replay - bare) / bare:9.1%} {(loop - bare) / bare:9.1%}"
            )
    print("build: MJCF generation + compile (first replay of a family); reuse: reset of the cached model;")
    print("step: bare mj_step; replay: whole replay() call; loop: its stepping loop with readout.")


if __name__ == "__main__":
    main()
