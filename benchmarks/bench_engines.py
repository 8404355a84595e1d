"""Speed of every registered engine, one table per engine: the README's "Engine speed" tables.

Run: ``.venv/bin/python benchmarks/bench_engines.py [--repeats N] [--readme]``.
For each available engine, scene (a sliding sphere and a rod at 40 degrees
dropped on the ground) and preset (``default``, ``accurate``), medians over
N repeats measured in the same run, replays and bare loops alternating:

- ``build``: making a new world for the scene family (``EngineBase.build``
  plus the first reset), ms;
- ``bare step``: one plain engine step of that world with no readout
  (``EngineBase.bare_loop``; MuJoCo's readout sensors are part of its model), us;
- ``replay``: one whole ``replay()`` call on a cached world, us per impact;
- ``loop/bare``: the replay's stepping loop with its readout
  (``Replay.wall_s``) over the bare loop of the same number of steps.

``--readme`` writes the tables into README.md between the markers
``<!-- engine-speed:begin -->`` and ``<!-- engine-speed:end -->``.
"""

from __future__ import annotations

import argparse
import math
import platform
import re
import statistics
import time
from pathlib import Path

from impactbench.engine_api import EngineBase, Settings
from impactbench.engines import engine_names, engine_status, get_engine
from impactbench.scene import Disk, Ground, Rod, Scene, SceneBody

SCENES = {
    "sphere sliding": Scene(
        "sphere",
        (SceneBody(Disk(0.1, "sphere"), 1.0, (0.0, 0.1), 0.0, (3.0, -1.0), 0.0), SceneBody(Ground())),
        0.5,
        0.3,
    ),
    "rod 40 deg": Scene(
        "rod",
        (
            SceneBody(Rod(1.0, 0.02), 1.0, (0.5 * math.cos(0.7), 0.5 * math.sin(0.7) + 0.01), 0.7, (0.0, -1.0), 0.0),
            SceneBody(Ground()),
        ),
        0.5,
        0.8,
    ),
}
BEGIN, END = "<!-- engine-speed:begin -->", "<!-- engine-speed:end -->"


def measure(engine: EngineBase, scene: Scene, settings: Settings, repeats: int) -> dict[str, float]:
    """Medians for one engine, scene and settings (see the module docstring)."""
    params = engine._params(settings)
    builds = []
    for _ in range(max(3, repeats // 20)):
        t0 = time.perf_counter()
        world = engine.build(scene, settings, params)
        engine.reset(world, scene, settings, params)
        builds.append(time.perf_counter() - t0)
        engine.release(world)
    twin = engine.build(scene, settings, params)  # a world of the family for the bare loops
    first = engine.replay(scene, settings)
    steps = first.steps
    replays, loops, bares = [], [], []
    for _ in range(repeats):
        t0 = time.perf_counter()
        replay = engine.replay(scene, settings)
        replays.append(time.perf_counter() - t0)
        loops.append(replay.wall_s)
        engine.reset(twin, scene, settings, params)
        bares.append(engine.bare_loop(twin, settings, steps))
    engine.release(twin)
    bare = statistics.median(bares)
    return {
        "steps": steps,
        "build_ms": 1e3 * statistics.median(builds),
        "step_us": 1e6 * bare / steps,
        "replay_us": 1e6 * statistics.median(replays),
        "loop_bare": statistics.median(loops) / bare,
    }


def tables(repeats: int) -> str:
    """Markdown: one table per available engine, then the engines not available."""
    out = [
        f"Medians of {repeats} repeats, `benchmarks/bench_engines.py` on {platform.machine()} "
        f"with Python {platform.python_version()} (generated; do not edit by hand).",
        "",
    ]
    missing = []
    for name in engine_names():
        reason = engine_status()[name]
        if reason is not None:
            missing.append(f"- {name}: not available ({reason})")
            continue
        engine = get_engine(name)
        if not isinstance(engine, EngineBase):
            missing.append(f"- {name}: not built on EngineBase, no bare loop")
            continue
        out += [
            f"**{name}** ({engine.version})",
            "",
            "| scene | preset | steps | build | bare step | replay per impact | loop/bare |",
            "|---|---|---|---|---|---|---|",
        ]
        for label, scene in SCENES.items():
            for preset in ("default", "accurate"):
                m = measure(engine, scene, engine.presets()[preset], repeats)
                out.append(
                    f"| {label} | {preset} | {m['steps']:.0f} | {m['build_ms']:.2f} ms | {m['step_us']:.2f} us "
                    f"| {m['replay_us']:.1f} us | {m['loop_bare']:.2f} |"
                )
        out.append("")
    return "\n".join(out + missing).rstrip() + "\n"


def write_readme(text: str, path: Path) -> None:
    """Replace the block between the markers of README.md with ``text``."""
    readme = path.read_text()
    if BEGIN not in readme or END not in readme:
        raise SystemExit(f"{path}: markers {BEGIN} / {END} not found")
    block = f"{BEGIN}\n{text}{END}"
    path.write_text(re.sub(re.escape(BEGIN) + ".*?" + re.escape(END), lambda _: block, readme, flags=re.S))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=200)
    parser.add_argument("--readme", action="store_true", help="write the tables into README.md")
    args = parser.parse_args()
    text = tables(args.repeats)
    print(text, end="")
    if args.readme:
        write_readme(text, Path(__file__).resolve().parent.parent / "README.md")


if __name__ == "__main__":
    main()
