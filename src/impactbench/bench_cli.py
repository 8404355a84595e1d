"""The benchmark's sub-commands: ``bench``, ``pareto``, ``advise`` and ``export``. :func:`add_commands` adds them to the
``impactbench`` parser; each only translates arguments into library calls.
Bad usage (an unknown name, a bad value) raises ValueError, which the
command line turns into exit status 2.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import shlex
import sys
from pathlib import Path
from typing import Any

from .commands import add_json_flag, comma_list, print_json

__all__ = ["add_commands"]


def _names(text: str | None) -> tuple[str, ...]:
    return tuple(part.strip() for part in (text or "").split(",") if part.strip())


def _selection(args: argparse.Namespace) -> Any:
    from .bench import Selection
    from .compare import load_settings

    if args.quick and args.full:
        raise ValueError("--quick and --full exclude each other")
    mode = "quick" if args.quick else "full" if args.full else "default"
    sweep = "full" if args.sweep or mode == "full" else "short" if mode == "quick" else "none"
    return Selection(
        engines=args.engines or (),
        families=args.families or (),
        tags=args.tags or (),
        presets=_names(args.presets) if args.presets is not None else ("default", "accurate"),
        sweep=sweep,
        settings=load_settings(args.settings) if args.settings else {},
        n=args.n,
        seed=args.seed,
        mode=mode,
        repeats=args.repeats,
    )


def _bench(args: argparse.Namespace) -> int:
    from impactbench.engines import engine_names

    from .bench import run
    from .runner import DaskPool, LocalPool

    selection = _selection(args)
    preload = selection.engines or engine_names()
    local = None if args.dask else LocalPool(args.jobs, timeout=args.timeout, preload=preload)
    executor = local or DaskPool(args.dask, timeout=args.timeout)
    # Local workers start now and load the chosen engines while the run is planned.
    started = local or contextlib.nullcontext()
    options = {
        "engines": list(selection.engines),
        "families": list(selection.families),
        "tags": list(selection.tags),
        "presets": list(selection.presets),
        "sweep": selection.sweep,
        "seed": selection.seed,
        "mode": selection.mode,
        "repeats": selection.repeats,
        "jobs": local.jobs if local else None,
        "timeout": args.timeout,
        "executor": f"dask {args.dask}" if args.dask else "local",
    }
    command = shlex.join(["impactbench", *sys.argv[1:]]) if sys.argv[1:2] == ["bench"] else "impactbench bench"
    out = Path(args.out)
    with contextlib.redirect_stdout(sys.stderr) if args.json else contextlib.nullcontext():
        with started:
            status = run(
                out=out, selection=selection, executor=executor, command=command, options=options, resume=args.resume
            )
        if status == 0 and args.measured:
            print(f"dashboard with measured impacts: {_measured_report(out)}")
    if args.json:
        print_json(_run_summary(out))
    return status


def _measured_report(out: Path) -> Path:
    """The run's dashboard again, with the measured-impacts section (about 15 s more)."""
    from .measured import measured_section
    from .report import write_report
    from .store import STORE_NAME

    return write_report(out / STORE_NAME, out, measured=measured_section())


def _run_summary(out: Path) -> dict[str, Any]:
    """What ``bench --json`` prints: where the results are, and the run's counts."""
    from collections import Counter

    from .bench import coverage
    from .store import STORE_NAME, Store

    with Store.open(out / STORE_NAME, create=False, readonly=True) as store:
        run_id = store.latest_run_id()
        records = store.replays(run_id) if run_id is not None else []
    scenes = {(r.family, r.sample, r.scene_hash): r for r in records}
    return {
        "store": str(out / STORE_NAME),
        "dashboard": str(out / "index.html"),
        "run": run_id,
        "replays": len(records),
        "status": dict(Counter(r.status for r in records)),
        "coverage": coverage(scenes.values()),
    }


def _records(store_arg: str, run: str) -> list[Any]:
    from .store import Store

    with Store.open(store_arg, create=False, readonly=True) as store:
        if run == "all":
            return list(store.replays())
        run_id = store.latest_run_id() if run == "latest" else int(run)
        if run_id is None:
            raise ValueError(f"{store.path}: the store holds no runs")
        store.run(run_id)
        return list(store.replays(run_id))


def _pareto(args: argparse.Namespace) -> int:
    from .pareto import REGIMES, format_fronts, fronts

    records = _records(args.store, args.run_id)
    if args.regime is not None and args.regime not in REGIMES:
        raise ValueError(f"regime must be one of {', '.join(REGIMES)}; got {args.regime!r}")
    engines = sorted({r.engine for r in records if r.dimension == args.dimension})
    if args.engine is not None and args.engine not in engines:
        raise ValueError(f"no replays of engine {args.engine!r}; engines: {', '.join(engines)}")
    table = {
        key: pts
        for key, pts in fronts(records, metric=args.metric, dimension=args.dimension).items()
        if args.engine in (None, key[0]) and args.regime in (None, key[1])
    }
    if args.json:
        document = {
            "metric": args.metric,
            "dimension": args.dimension,
            "fronts": [
                {"engine": e, "regime": r, "points": [p.to_dict() for p in pts]} for (e, r), pts in table.items()
            ],
        }
        print_json(document)
    else:
        sys.stdout.write(format_fronts(table, args.metric))
    return 0


def _advise(args: argparse.Namespace) -> int:
    from .pareto import advise

    advice = advise(
        _records(args.store, args.run_id),
        engine=args.engine,
        regime=args.regime,
        error=args.error,
        metric=args.metric,
        dimension=args.dimension,
    )
    if args.json:
        print_json(advice.to_dict())
    elif advice.point is not None:
        p = advice.point
        print(
            f"{p.engine} in {p.regime} impacts: p90 velocity error {p.error_p90:.3g} <= {args.error:g} "
            f"at {p.time_per_impact_s * 1e3:.3f} ms per impact with settings ({p.preset}):"
        )
        print(json.dumps(p.settings_json(), sort_keys=True))
    if advice.point is None:
        best = advice.best
        reach = (
            f"{best.error_p90:.3g} ({best.preset}: {json.dumps(best.settings_json(), sort_keys=True)})"
            if best
            else "none"
        )
        print(
            f"no settings of {args.engine} tried reach p90 error {args.error:g} in {args.regime} impacts; best reachable: {reach}",
            file=sys.stderr,
        )
        return 1
    return 0


def _export(args: argparse.Namespace) -> int:
    from .export import export
    from .store import Store

    if args.json and args.format == "csv":
        raise ValueError("export: --json and --format csv ask for different formats; give one")
    if not args.json and args.format is None:
        raise ValueError("export: give --format csv or --format json (or --json)")
    with Store.open(args.store, create=False, readonly=True) as store:
        text = export(store, "json" if args.json else args.format)
    if args.out:
        Path(args.out).write_text(text)
    else:
        sys.stdout.write(text)
    return 0


def _add_bench(sub: Any) -> None:
    bench = sub.add_parser(
        "bench", help="sampled impacts x engines x settings into DIR/results.sqlite, then the dashboard"
    )
    mode = bench.add_mutually_exclusive_group()
    mode.add_argument(
        "--quick", action="store_true", help="every engine and family, few samples, presets and a short sweep"
    )
    mode.add_argument("--full", action="store_true", help="the full suite: >= 50,000 replays, every sweep rung")
    bench.add_argument(
        "--engines", type=comma_list("engine"), metavar="E,..", help="engines (default: every registered one)"
    )
    bench.add_argument("--families", type=comma_list("family"), metavar="F,..", help="scenario families (default: all)")
    bench.add_argument(
        "--tags", type=comma_list("tag"), metavar="T,..", help="keep scenes carrying every tag (regimes count as tags)"
    )
    bench.add_argument("--presets", metavar="P,..", help="named presets (default: default,accurate; empty: none)")
    bench.add_argument("--sweep", action="store_true", help="each engine's settings ladder too")
    bench.add_argument(
        "--settings", metavar="FILE|JSON", help='extra settings per engine: {"engine": {Settings fields}}'
    )
    bench.add_argument("--n", type=int, default=None, help="samples per family")
    bench.add_argument("--seed", type=int, default=0, help="seed of the sampling designs")
    bench.add_argument("--repeats", type=int, default=3, help="timed replays per job (the median is kept)")
    bench.add_argument(
        "--jobs", type=int, default=None, help=f"worker processes (default: the cores, {os.cpu_count()})"
    )
    bench.add_argument("--dask", metavar="ADDRESS", help="run on the Dask distributed scheduler at ADDRESS")
    bench.add_argument("--timeout", type=float, default=30.0, help="seconds before a replay's worker is killed")
    bench.add_argument("--resume", action="store_true", help="continue the store's latest run")
    bench.add_argument(
        "--measured", action="store_true", help="the dashboard with laws and engines against measured drops (~15 s)"
    )
    bench.add_argument("--out", default="results", metavar="DIR", help="folder of the store and the dashboard")
    add_json_flag(
        bench, 'print {"store", "dashboard", "run", "replays", "status", "coverage"} (the summary goes to stderr)'
    )
    bench.set_defaults(run=_bench)


def _add_analysis(sub: Any) -> None:
    metric = {
        "choices": ("physics", "model"),
        "default": "physics",
        "help": "error against Routh-Poisson or newton-lcp",
    }
    run = {"dest": "run_id", "default": "latest", "help": "run id, latest (default) or all"}
    dimension = {"type": int, "choices": (2, 3), "default": 2, "help": "planar (2, default) or 3-D (3) scenes"}
    pareto = sub.add_parser("pareto", help="per engine x regime, the front of time per impact against p90 error")
    pareto.add_argument("store", metavar="STORE", help="a results store (DIR or DIR/results.sqlite)")
    pareto.add_argument("--engine", help="only this engine (default: every engine in the store)")
    pareto.add_argument("--regime", help="only this Routh regime: sliding, sticking or reversal (default: all)")
    pareto.add_argument("--metric", **metric)
    pareto.add_argument("--run", **run)
    pareto.add_argument("--dimension", **dimension)
    add_json_flag(pareto, "print the fronts as one JSON object")
    pareto.set_defaults(run=_pareto)

    advise = sub.add_parser("advise", help="the cheapest settings tried reaching a p90 error in a regime")
    advise.add_argument("store", metavar="STORE", help="a results store (DIR or DIR/results.sqlite)")
    advise.add_argument("--engine", required=True, help="the engine to advise on")
    advise.add_argument("--regime", required=True, help="the Routh regime: sliding, sticking or reversal")
    advise.add_argument("--error", type=float, required=True, help="p90 velocity error over C0 to reach, e.g. 0.01")
    advise.add_argument("--metric", **metric)
    advise.add_argument("--run", **run)
    advise.add_argument("--dimension", **dimension)
    add_json_flag(advise, 'print {"engine", "regime", "metric", "error_p90", "time_per_impact_s", "settings"}')
    advise.set_defaults(run=_advise)

    export = sub.add_parser("export", help="the store as CSV or JSON")
    export.add_argument("store", metavar="STORE", help="a results store (DIR or DIR/results.sqlite)")
    export.add_argument(
        "--format", choices=("csv", "json"), help="one row per replay, with its run (required unless --json)"
    )
    export.add_argument("--out", metavar="FILE", help="write here instead of standard output")
    add_json_flag(export, "the same as --format json")
    export.set_defaults(run=_export)


def add_commands(sub: Any) -> None:
    """Add ``bench``, ``pareto``, ``advise`` and ``export`` to the sub-parsers ``sub``."""
    _add_bench(sub)
    _add_analysis(sub)
