"""The ``impactbench`` command: solve, compare, scenarios, bench, serve.

Each sub-command is a module of :mod:`impactbench.commands` with a
``add_commands(commands)`` function; :data:`COMMANDS` lists them, one line each,
so adding a sub-command is adding its module and its line. Sub-commands only
translate their arguments into library calls and the answer into text.

Exit statuses (``docs/cli.md``): 0 success; 1 a failure to report (a
:class:`~impactbench.commands.CommandFailure`, or a command's own status);
2 bad input or usage, with a message naming the argument or field. Output
cut short by a closed pipe (``impactbench scenarios | head``) ends quietly.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys
from collections.abc import Sequence
from typing import Any

from . import __version__
from .commands import EXIT_FAILURE, EXIT_OK, EXIT_USAGE, CommandFailure, DefaultsFormatter

__all__ = ["COMMANDS", "main"]

COMMANDS: tuple[str, ...] = (
    "impactbench.commands.solve",
    "impactbench.commands.compare",
    "impactbench.commands.probe",
    "impactbench.commands.scenarios",
    "impactbench.bench_cli",
    "impactbench.cli_results",
    "impactbench.commands.serve",
    "impactbench.measured.cli",
)
"""The modules whose ``add_commands(commands)`` adds sub-commands, in the order of ``impactbench --help``."""


class _CommandParser(argparse.ArgumentParser):
    """Every sub-command's parser shows the defaults of its options."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        kwargs.setdefault("formatter_class", DefaultsFormatter)
        super().__init__(*args, **kwargs)


def _parser() -> argparse.ArgumentParser:
    parser = _CommandParser(
        prog="impactbench",
        description="Exact planar rigid-body impact with friction (Routh), and engine replays.",
        epilog="Exit status: 0 success, 1 a failure to report, 2 bad input or usage.",
    )
    parser.add_argument("--version", action="version", version=f"impactbench {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND", parser_class=_CommandParser)
    for name in COMMANDS:
        importlib.import_module(name).add_commands(sub)
    return parser


def _keep_stdout_for_python() -> None:
    """Point the process's C-level stdout at stderr and keep the real stdout for
    Python's own output: engines print banners from C (PyBullet writes its build
    time when the process exits), which must not corrupt ``--json`` output."""
    sys.stdout.flush()
    real = os.dup(1)
    os.dup2(2, 1)
    sys.stdout = open(real, "w", buffering=1, encoding="utf-8", closefd=True)  # noqa: SIM115


def _silence_closed_stdout() -> None:
    """After a broken pipe: send what is left of stdout to the null device, so
    that the final flush at exit raises nothing."""
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError):  # pragma: no cover - stdout already gone
        pass
    finally:
        os.close(devnull)


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit status. Given no ``argv`` (the
    console command), C libraries' writes to stdout are sent to stderr.
    Usage errors exit through argparse (``SystemExit(2)``)."""
    if argv is None:
        _keep_stdout_for_python()
    try:
        parser = _parser()
    except ValueError as error:  # a malformed environment variable read while building the options
        print(f"impactbench: error: {error}", file=sys.stderr)
        return EXIT_USAGE
    args = parser.parse_args(argv)
    try:
        status: int = args.run(args)
        sys.stdout.flush()
    except BrokenPipeError:
        _silence_closed_stdout()
        return EXIT_OK
    except CommandFailure as failure:
        print(f"impactbench {args.command}: {failure}", file=sys.stderr)
        return EXIT_FAILURE
    except (ValueError, OSError) as error:
        print(f"impactbench {args.command}: error: {error}", file=sys.stderr)
        return EXIT_USAGE
    return status


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
