"""``impactbench serve``: the HTTP service."""

from __future__ import annotations

import argparse
from typing import Any

__all__ = ["add_commands", "run"]


def run(args: argparse.Namespace) -> int:
    from impactbench.service.server import serve

    serve(args.host, args.port)  # limits from the IMPACTBENCH_* environment (docs/http.md)
    return 0


def add_commands(commands: Any) -> None:
    parser = commands.add_parser(
        "serve",
        help="run the HTTP service (OpenAPI at /openapi.json; limits from IMPACTBENCH_* variables, docs/http.md)",
    )
    parser.add_argument("--host", default="127.0.0.1", help="address to listen on")
    parser.add_argument("--port", type=int, default=8000, help="TCP port to listen on")
    parser.set_defaults(run=run)
