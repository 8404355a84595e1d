"""``impactbench compare SCENE|SCENARIO``: one scene replayed in each engine, scored against Routh."""

from __future__ import annotations

import argparse
import sys
from typing import Any

from . import add_json_flag, comma_list, print_json

__all__ = ["add_commands", "run"]


def run(args: argparse.Namespace) -> int:
    from ..compare import compare, format_table, load_settings, load_target
    from .probe import run_compare3d, scene3d_target

    scene3d = scene3d_target(args.target)
    if scene3d is not None:
        return run_compare3d(args, scene3d)
    scene = load_target(args.target)
    settings = load_settings(args.settings) if args.settings else None
    result = compare(scene, engines=args.engines, preset=args.preset, settings=settings)
    if args.json:
        print_json(result.to_dict())
    else:
        sys.stdout.write(format_table(result))
    return 0


def add_commands(commands: Any) -> None:
    from ..engines import engine_names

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
        default=",".join(engine_names()),
        metavar="E,..",
        help="engines to replay in, comma-separated; every registered engine unless given",
    )
    parser.add_argument(
        "--preset",
        default="default",
        choices=("default", "accurate"),
        help="each engine's settings preset (a 3-D scene also takes engines as name:preset)",
    )
    parser.add_argument(
        "--settings",
        metavar="FILE|JSON",
        help='{"engine": {Settings fields}} replaces that engine\'s preset (a file, or the JSON itself)',
    )
    add_json_flag(parser, "print one JSON object (scene, truth, model, engines) instead of a table")
    parser.set_defaults(run=run)
