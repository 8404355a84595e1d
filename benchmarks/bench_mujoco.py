"""Speed of the MuJoCo adapter: build, reuse, step, replay, and its overhead over bare stepping.

Run: ``.venv/bin/python benchmarks/bench_mujoco.py [--repeats N]``. Prints, per
scene and settings, medians over N repeats measured in the same run (replays
and bare loops alternate, so that both see the same machine load):

- ``first``: a whole ``replay()`` with an empty model cache (the first replay
  of a scene family: MJCF text, compile, replay); ``compile``: its build part;
- ``reuse``: the build part of a later replay of the family (reset of the
  cached model's integration state);
- ``step``: one bare ``mj_step`` of the same physics model without the
  adapter's readout sensors;
- ``bare``: a Python loop of ``steps`` bare ``mj_step`` calls from the scene's
  initial state; ``loop``: the replay's stepping loop with its per-step readout
  (``Replay.wall_s``); ``replay``: the whole ``replay()`` call on a cached model;
- ``loop/bare`` (the tracker's target: under 1.2) and ``replay/bare``.

The last rows are long replays (a small time step, so that many steps are in
contact), where the per-step cost dominates the fixed cost of a replay.
"""

from __future__ import annotations

import argparse
import math
import statistics
import time

import mujoco

from impactbench.engines.base import Settings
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


def cases(engine: MujocoEngine) -> list[tuple[str, str, Settings]]:
    """(scene, label, settings): both presets per scene, then the long replays."""
    presets = engine.presets()
    out = [(name, p, presets[p]) for name in SCENES for p in ("default", "accurate")]
    d = presets["default"]
    long_default = Settings(dt=1e-4, iterations=d.iterations, max_steps=20000, params=d.params, preset="custom")
    out += [(name, "dt=1e-4", long_default) for name in SCENES]
    return out


def bare_loop(model: mujoco.MjModel, data: mujoco.MjData, scene: Scene, steps: int) -> float:
    """Wall time of ``steps`` plain mj_step calls from the scene's initial state, s."""
    mujoco.mj_resetData(model, data)
    b = scene.bodies[0]
    data.qpos[:3] = (*b.position, b.angle)
    data.qvel[:3] = (*b.velocity, b.omega)
    step = mujoco.mj_step
    t0 = time.perf_counter()
    for _ in range(steps):
        step(model, data)
    return time.perf_counter() - t0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=100)
    args = parser.parse_args()
    engine = MujocoEngine()
    print(f"MuJoCo {engine.version}; medians over {args.repeats} repeats; times in us unless marked")
    print(
        f"{'scene':13s} {'settings':9s} {'steps':>5s} {'first':>7s} {'compile':>7s} {'reuse':>6s} "
        f"{'step':>5s} {'bare':>7s} {'loop':>7s} {'replay':>7s} {'loop/bare':>9s} {'replay/bare':>11s}"
    )
    for name, label, settings in cases(engine):
        scene = SCENES[name]
        model = mujoco.MjModel.from_xml_string(mjcf(scene, settings))
        if settings.params.get("invweight_scale", 1.0) != 1.0:
            model.body_invweight0[1:] *= settings.params["invweight_scale"]
        data = mujoco.MjData(model)
        firsts, compiles = [], []
        for _ in range(max(args.repeats // 10, 3)):  # first replay of the family: compiles
            MujocoEngine.clear_cache()
            t0 = time.perf_counter()
            rep = engine.replay(scene, settings)
            firsts.append(time.perf_counter() - t0)
            compiles.append(rep.build_s)
        steps = rep.steps
        reuses, replays, loops, bares = [], [], [], []
        for _ in range(args.repeats):
            t0 = time.perf_counter()
            rep = engine.replay(scene, settings)
            replays.append(time.perf_counter() - t0)
            reuses.append(rep.build_s)
            loops.append(rep.wall_s)
            bares.append(bare_loop(model, data, scene, steps))
        first, compile_, reuse = (statistics.median(v) for v in (firsts, compiles, reuses))
        replay, loop, bare = (statistics.median(v) for v in (replays, loops, bares))
        print(
            f"{name:13s} {label:9s} {steps:5d} {first * 1e6:7.0f} {compile_ * 1e6:7.0f} {reuse * 1e6:6.1f} "
            f"{bare / steps * 1e6:5.2f} {bare * 1e6:7.1f} {loop * 1e6:7.1f} {replay * 1e6:7.1f} "
            f"{loop / bare:9.2f} {replay / bare:11.2f}"
        )
    print("target: loop/bare < 1.2 (the harness's per-step readout over bare mj_step for the same steps);")
    print("replay/bare also counts the fixed cost of a replay (reset, validation, post-processing, Replay record).")


if __name__ == "__main__":
    main()
