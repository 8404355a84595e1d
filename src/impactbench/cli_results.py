"""The ``report`` and ``gate`` sub-commands (parsers and their translation into library calls).

``cli.py`` calls :func:`add_commands` with its sub-parsers. Errors in the
input (a missing store, an unknown run, a bad tolerance file) end with exit
status 2 and a message naming the file.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from .commands import add_json_flag, print_json

__all__ = ["add_commands"]


def _report(args: argparse.Namespace) -> int:
    from .report import write_report

    measured = _measured_score() if args.measured else None
    page = write_report(args.store, args.out, run_id=args.run_id, metric=args.metric, measured=measured)
    if args.json:
        print_json({"page": str(page)})
    else:
        print(f"wrote {page}")
    return 0


def _measured_score() -> Any:
    """The dashboard's measured-impacts section: the shipped drops, every engine (about 15 s)."""
    from .measured import measured_section

    return measured_section()


def _gate(args: argparse.Namespace) -> int:
    from .gate import gate, junit_xml, load_tolerances, markdown, open_run, text_report

    tolerances = load_tolerances(args.tolerances)
    baseline, current = open_run(args.baseline), open_run(args.current)
    result = gate(baseline, current, tolerances, time=not args.no_time)
    if args.json:
        print_json(result.to_dict())
    else:
        sys.stdout.write(text_report(result))
    if args.junit:
        Path(args.junit).write_text(junit_xml(result), encoding="utf-8")
    if args.markdown:
        Path(args.markdown).write_text(markdown(result), encoding="utf-8")
    return result.exit_status


def add_commands(sub: Any) -> None:
    """Add ``report`` and ``gate`` to ``sub`` (an argparse sub-parsers object)."""
    report = sub.add_parser("report", help="write the HTML dashboard of a results store")
    report.add_argument("store", metavar="STORE", help="a results store (DIR or DIR/results.sqlite)")
    report.add_argument("--out", required=True, metavar="DIR", help="where index.html goes")
    report.add_argument(
        "--run", dest="run_id", type=int, default=None, metavar="RUN_ID", help="the run shown (default: newest)"
    )
    report.add_argument("--metric", default="physics_velocity", help="store column ranked and plotted")
    report.add_argument(
        "--measured", action="store_true", help="add the laws and engines against measured drops (about 15 s)"
    )
    add_json_flag(report, 'print {"page": path of index.html} instead of a line of text')
    report.set_defaults(run=_report)

    gate = sub.add_parser("gate", help="fail on regressions of CURRENT against BASELINE (exit 1)")
    gate.add_argument("baseline", metavar="BASELINE", help="STORE (its newest run) or STORE:RUN_ID")
    gate.add_argument("current", metavar="CURRENT", help="STORE (its newest run) or STORE:RUN_ID")
    gate.add_argument("--junit", metavar="FILE", help="write JUnit XML, one testcase per engine x regime x metric")
    gate.add_argument("--markdown", metavar="FILE", help="write a Markdown summary")
    gate.add_argument("--no-time", action="store_true", help="check errors and failures only, not speed")
    gate.add_argument("--tolerances", metavar="FILE", help="TOML tolerances (docs/ci.md); default: built in")
    add_json_flag(gate, "print the verdict as one JSON object (regressions, notes, checks) instead of text")
    gate.set_defaults(run=_gate)
