"""``impactbench compare SCENE|SCENARIO``: one scene replayed in each engine, scored against Routh."""

from __future__ import annotations

import argparse
import sys
from typing import Any

from . import add_json_flag, comma_list, print_json

__all__ = ["DEFAULT_ENGINES", "add_commands", "run"]

DEFAULT_ENGINES = "pymunk,pybullet,mujoco"


def run(args: argparse.Namespace) -> int:
    from ..compare import compare, format_table, load_target
    from .probe import run_compare3d, scene3d_target

    scene3d = scene3d_target(args.target)
    if scene3d is not None:
        return run_compare3d(args, scene3d)
    scene = load_target(args.target)
    result = compare(scene, engines=args.engines, preset=args.preset)
    if args.json:
        print_json(result)
    else:
        sys.stdout.write(format_table(result))
    return 0


def add_commands(commands: Any) -> None:
    parser = commands.add_parser(
        "compare",
        help="replay one scene in each engine against the analytic answer",
        description=(
            "Replay one scene in each engine and print each engine's velocity errors against "
            "Routh-Poisson (physics) and against the one-step newton-lcp impulse (model)."
        ),
    )
    parser.add_argument("target", metavar="SCENE|SCENARIO", help="a scene file (.json or .toml) or a scenario name")
    parser.add_argument(
        "--engines",
        type=comma_list("engine"),
        default=DEFAULT_ENGINES,
        metavar="E,..",
        help="engines to replay in, comma-separated",
    )
    parser.add_argument(
        "--preset",
        default="default",
        choices=("default", "accurate"),
        help="each engine's settings preset (a 3-D scene also takes engines as name:preset)",
    )
    add_json_flag(parser, "print one JSON object (scene, truth, model, engines) instead of a table")
    parser.set_defaults(run=run)
