"""``impactbench serve``: the HTTP service."""

from __future__ import annotations

import argparse
from typing import Any

__all__ = ["add_commands", "run"]


def run(args: argparse.Namespace) -> int:
    import uvicorn

    from impactbench.service.app import create_app

    uvicorn.run(create_app(), host=args.host, port=args.port)
    return 0


def add_commands(commands: Any) -> None:
    parser = commands.add_parser("serve", help="run the HTTP service (OpenAPI at /openapi.json)")
    parser.add_argument("--host", default="127.0.0.1", help="address to listen on")
    parser.add_argument("--port", type=int, default=8000, help="TCP port to listen on")
    parser.set_defaults(run=run)
