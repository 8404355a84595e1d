"""``impactbench bench``: the benchmark suite, its results and its dashboard."""

from __future__ import annotations

import argparse
import contextlib
import json
import sys
from pathlib import Path
from typing import Any

from . import add_json_flag, print_json

__all__ = ["add_commands", "run"]


def run(args: argparse.Namespace) -> int:
    from ..bench import run as run_bench

    out = Path(args.out)
    if not args.json:
        return run_bench(out=out, quick=args.quick)
    with contextlib.redirect_stdout(sys.stderr):  # the summary tables, for a person watching
        status = run_bench(out=out, quick=args.quick)
    print_json(
        {
            "out": str(out),
            "dashboard": str(out / "index.html"),
            "solver": json.loads((out / "solver.json").read_text(encoding="utf-8")),
            "engines": json.loads((out / "engines.json").read_text(encoding="utf-8")),
        }
    )
    return status


def add_commands(commands: Any) -> None:
    parser = commands.add_parser("bench", help="run the benchmark suite, write the results and the dashboard")
    parser.add_argument("--quick", action="store_true", help="a short run: one scenario per family and regime")
    parser.add_argument("--out", default="results", metavar="DIR", help="folder for the results and the dashboard")
    add_json_flag(
        parser, 'print {"out", "dashboard", "solver": [rows], "engines": [rows]} (the summary goes to stderr)'
    )
    parser.set_defaults(run=run)
