"""``impactbench scenarios``: the registered scenarios with their tags and Routh regimes."""

from __future__ import annotations

import argparse
import sys
from typing import Any

from . import add_json_flag, comma_list, print_json

__all__ = ["add_commands", "rows", "run", "table"]


def rows(tags: tuple[str, ...] = ()) -> list[dict[str, Any]]:
    """One row per scenario having all ``tags``: name, family file, tags, and the
    regime and Fig. 4 type of its Routh-Poisson solution."""
    from ..registry import default_registry
    from ..scene import analytic

    registry = default_registry()
    listing = []
    for scene in registry.scenarios(*tags):
        outcome = analytic(scene).outcome
        shapes = [type(body.shape).__name__.lower() for body in scene.bodies]
        listing.append(
            {
                "name": scene.name,
                "family": registry.family(scene.name),
                "shapes": shapes,
                "regime": outcome.regime,
                "diagram": outcome.diagram,
                "tags": list(scene.tags),
            }
        )
    return listing


def table(listing: list[dict[str, Any]]) -> str:
    """The rows as an aligned text table."""
    width = max([len("name")] + [len(row["name"]) for row in listing])
    lines = [f"{'name':<{width}}  {'regime':<9} fig.4  {'shapes':<12} tags"]
    for row in listing:
        shapes = "-".join(row["shapes"])
        lines.append(
            f"{row['name']:<{width}}  {row['regime']:<9} {row['diagram']:<6} {shapes:<12} {', '.join(row['tags'])}"
        )
    return "\n".join(lines) + "\n"


def run(args: argparse.Namespace) -> int:
    listing = rows(args.tags)
    if args.json:
        print_json({"scenarios": listing, "count": len(listing)})
    else:
        sys.stdout.write(table(listing))
    return 0


def add_commands(commands: Any) -> None:
    parser = commands.add_parser(
        "scenarios",
        help="list the registered scenarios with their tags and Routh regimes",
        description=(
            "List the registered scenarios: name, the regime and Fig. 4 type of the Routh-Poisson "
            "solution, the shapes, and the tags."
        ),
    )
    parser.add_argument(
        "--tags",
        type=comma_list("tag"),
        default=(),
        metavar="T,..",
        help="only the scenarios carrying all these tags, comma-separated (default: all scenarios)",
    )
    add_json_flag(parser, 'print {"scenarios": [...], "count": n} instead of a table')
    parser.set_defaults(run=run)
