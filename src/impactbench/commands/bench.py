"""``impactbench bench``: the benchmark suite, its results and its dashboard."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

__all__ = ["add_commands", "run"]


def run(args: argparse.Namespace) -> int:
    from ..bench import run as run_bench

    return run_bench(out=Path(args.out), quick=args.quick)


def add_commands(commands: Any) -> None:
    parser = commands.add_parser("bench", help="run the benchmark suite, write the results and the dashboard")
    parser.add_argument("--quick", action="store_true", help="a short run: one scenario per family and regime")
    parser.add_argument("--out", default="results", metavar="DIR", help="folder for the results and the dashboard")
    parser.set_defaults(run=run)
