"""The ``impactbench`` command: solve, compare, bench, serve.

Each sub-command only translates its arguments into library calls and the
answer into text; errors in the input end with exit status 2 and a message
naming the field.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

__all__ = ["main"]


def _read_json(source: str) -> Any:
    text = sys.stdin.read() if source == "-" else Path(source).read_text()
    try:
        return json.loads(text)
    except json.JSONDecodeError as error:
        raise ValueError(f"{source}: not valid JSON ({error})") from None


def _solve(args: argparse.Namespace) -> int:
    from .impact import Impact

    data = _read_json(args.file)
    if isinstance(data, dict) and "bodies" in data:
        from .scene import analytic, scene_from_dict

        scene = scene_from_dict(data)
        truth = analytic(scene, law=args.law or "poisson")
        outcome = truth.outcome
        result: dict[str, Any] = {
            "scene": scene.name,
            "truth": outcome.to_dict(),
            "bodies": [{"u": b.u, "v": b.v, "omega": b.omega} for b in truth.bodies],
        }
    else:
        impact = Impact.from_dict(data)
        if args.law:
            impact = replace(impact, law=args.law)
        outcome = impact.solve()
        result = outcome.to_dict()
    if args.diagram:
        from .diagram import save

        save(outcome, args.diagram)
    json.dump(result, sys.stdout, indent=2)
    sys.stdout.write("\n")
    return 0


def _compare(args: argparse.Namespace) -> int:
    from .compare import compare, format_table, load_target

    scene = load_target(args.target)
    engines = tuple(name.strip() for name in args.engines.split(",") if name.strip())
    result = compare(scene, engines=engines, preset=args.preset)
    if args.json:
        json.dump(result, sys.stdout, indent=2)
        sys.stdout.write("\n")
    else:
        sys.stdout.write(format_table(result))
    return 0


def _bench(args: argparse.Namespace) -> int:
    from .bench import run

    return run(out=Path(args.out), quick=args.quick)


def _serve(args: argparse.Namespace) -> int:
    from impactbench.service.server import serve

    serve(args.host, args.port)  # limits from the IMPACTBENCH_* environment (docs/http.md)
    return 0


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="impactbench",
        description="Exact planar rigid-body impact with friction (Routh), and engine replays.",
    )
    sub = parser.add_subparsers(dest="command", required=True)

    solve = sub.add_parser("solve", help="solve an impact or a scene given as JSON (FILE or - for stdin)")
    solve.add_argument("file", metavar="FILE|-")
    solve.add_argument("--law", choices=("poisson", "newton", "stronge", "newton-lcp"), default=None)
    solve.add_argument("--diagram", metavar="OUT.svg|OUT.png", help="draw the impulse diagram")
    solve.set_defaults(run=_solve)

    from impactbench.engines import engine_names

    compare = sub.add_parser("compare", help="replay one scene in each engine against the analytic answer")
    compare.add_argument("target", metavar="SCENE|SCENARIO", help="a scene file (.json/.toml) or a scenario name")
    compare.add_argument("--engines", default=",".join(engine_names()), help="comma-separated registered engines")
    compare.add_argument("--preset", default="default", choices=("default", "accurate"))
    compare.add_argument("--json", action="store_true", help="print one JSON object")
    compare.set_defaults(run=_compare)

    bench = sub.add_parser("bench", help="run the benchmark suite, write the results and the dashboard")
    bench.add_argument("--quick", action="store_true", help="a short run")
    bench.add_argument("--out", default="results", metavar="DIR")
    bench.set_defaults(run=_bench)

    serve = sub.add_parser("serve", help="the HTTP service")
    serve.add_argument("--host", default="127.0.0.1")
    serve.add_argument("--port", type=int, default=8000)
    serve.set_defaults(run=_serve)
    return parser


def _keep_stdout_for_python() -> None:
    """Point the process's C-level stdout at stderr and keep the real stdout for
    Python's own output: engines print banners from C (PyBullet writes its build
    time when the process exits), which must not corrupt ``--json`` output."""
    sys.stdout.flush()
    real = os.dup(1)
    os.dup2(2, 1)
    sys.stdout = open(real, "w", buffering=1, encoding="utf-8", closefd=True)  # noqa: SIM115


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit status. Given no ``argv`` (the
    console command), C libraries' writes to stdout are sent to stderr."""
    if argv is None:
        _keep_stdout_for_python()
    args = _parser().parse_args(argv)
    try:
        status: int = args.run(args)
    except (ValueError, OSError) as error:
        print(f"impactbench {args.command}: error: {error}", file=sys.stderr)
        return 2
    return status


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
