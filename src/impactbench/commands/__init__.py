"""The sub-commands of ``impactbench``, one module each, and what they share.

A sub-command module defines ``add_commands(commands)``, which adds one or
more parsers to the sub-parsers action ``commands``
(``commands.add_parser(name, help=...)``) and sets ``run`` on each: a
function of the parsed arguments returning the exit status.
:data:`impactbench.cli.COMMANDS` lists the modules, in the order of
``impactbench --help``. Every option has help text; its default is appended
by :class:`DefaultsFormatter`.

Exit statuses: :data:`EXIT_OK` (0) success, :data:`EXIT_FAILURE` (1) a
failure to report (raise :class:`CommandFailure`, or return 1), and
:data:`EXIT_USAGE` (2) bad input or usage (argparse's errors, and any
ValueError or OSError a command raises, whose message names the field).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Callable
from typing import Any

__all__ = [
    "EXIT_FAILURE",
    "EXIT_OK",
    "EXIT_USAGE",
    "CommandFailure",
    "DefaultsFormatter",
    "add_json_flag",
    "comma_list",
    "print_json",
]

EXIT_OK = 0
"""The command did what was asked."""
EXIT_FAILURE = 1
"""The command ran and has a failure to report (a regression, nothing qualifies, ...)."""
EXIT_USAGE = 2
"""Bad input or usage: the message names the argument or field."""


class CommandFailure(Exception):
    """A failure the command reports with exit status 1 (not bad input)."""


class DefaultsFormatter(argparse.HelpFormatter):
    """Appends ``(default: X)`` to the help of every option whose default is not
    None, False or suppressed, unless the help already says ``%(default)s``."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        default = action.default
        if "%(default)" in text or "(default:" in text or not action.option_strings:
            return text
        if default is None or default is False or default is argparse.SUPPRESS:
            return text
        return f"{text} (default: %(default)s)"


def comma_list(kind: str) -> Callable[[str], tuple[str, ...]]:
    """An argparse ``type`` for ``a,b,c``: the names as a tuple, refusing an empty
    list, an empty name (``a,,b``) and a repeated name, each by name."""

    def parse(text: str) -> tuple[str, ...]:
        names = [name.strip() for name in text.split(",")]
        if not text.strip():
            raise argparse.ArgumentTypeError(f"no {kind} given: list {kind} names separated by commas")
        for position, name in enumerate(names, start=1):
            if not name:
                raise argparse.ArgumentTypeError(f"empty {kind} name at position {position} of {text!r}")
        for name in names:
            if names.count(name) > 1:
                raise argparse.ArgumentTypeError(f"{kind} {name!r} is given twice in {text!r}")
        return tuple(names)

    parse.__name__ = f"{kind} list"  # argparse names the type in its messages
    return parse


def add_json_flag(parser: argparse.ArgumentParser, text: str = "print one JSON object instead of a table") -> None:
    """The ``--json`` option that every command printing results takes."""
    parser.add_argument("--json", action="store_true", help=text)


def _first_non_finite(value: Any, path: str) -> str | None:
    if isinstance(value, float) and not math.isfinite(value):
        return f"{path or 'the result'} = {value!r}"
    if isinstance(value, dict):
        items: Any = value.items()
    elif isinstance(value, (list, tuple)):
        items = enumerate(value)
    else:
        return None
    for key, item in items:
        where = f"{path}[{key}]" if isinstance(key, int) else (f"{path}.{key}" if path else str(key))
        found = _first_non_finite(item, where)
        if found:
            return found
    return None


def print_json(value: Any) -> None:
    """Print ``value`` as strict JSON (no NaN or Infinity tokens), indented.

    A non-finite number is a :class:`CommandFailure` naming where it is.
    """
    try:
        text = json.dumps(value, indent=2, allow_nan=False)
    except ValueError:
        raise CommandFailure(f"{_first_non_finite(value, '')}: not representable in JSON") from None
    sys.stdout.write(text + "\n")
