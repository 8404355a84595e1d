"""``impactbench measured extract | fit | score | study``: the measured-impact pipeline.

:func:`add_commands` adds the ``measured`` sub-command to the main parser;
each action returns the exit status (2 on bad input, raised as ValueError).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import Any

__all__ = ["add_commands"]


def _read(path: str) -> Any:
    try:
        return json.loads(Path(path).read_text())
    except json.JSONDecodeError as error:
        raise ValueError(f"{path}: not valid JSON ({error})") from None


def _impacts(path: str) -> Any:
    from .drops import load_extraction

    return load_extraction(_read(path)).impacts


def _write(data: Any, path: str) -> None:
    Path(path).write_text(json.dumps(data, indent=2) + "\n")


def _names(text: str | None) -> list[str]:
    return [n.strip() for n in (text or "").split(",") if n.strip()]


def _extract(args: argparse.Namespace) -> int:
    from .drops import SIDE, extract

    result = extract(args.dir)
    _write(result.to_dict(), args.out)
    total = len(result.impacts) + len(result.rejected)
    counts = ", ".join(f"{n} {reason}" for reason, n in sorted(result.counts().items(), key=lambda c: -c[1]))
    print(f"accepted {len(result.impacts)} of {total} drops; rejected: {counts or 'none'}")
    print(
        f"ground {1e3 * (result.rest_height - SIDE / 2):.2f} mm (blocks at rest), median contact height of sharp corners "
        f"{1e3 * result.median_height:.2f} mm: corners rounded {1e3 * result.corner_rounding:.1f} mm"
    )
    for rejection in result.rejected:
        print(f"  traj_{rejection.drop}: {rejection.reason}")
    return 0


def _fit(args: argparse.Namespace) -> int:
    from .drops import load_extraction
    from .fitting import fit_laws
    from .model import arrays
    from .scoring import laws_of

    extraction = load_extraction(_read(args.impacts))
    rounding = extraction.corner_rounding if args.rounding == "measured" else float(args.rounding)
    if not (math.isfinite(rounding) and rounding >= 0.0):
        raise ValueError(f"--rounding: needs a corner radius >= 0 m (or 'measured'), got {rounding!r}")
    params = fit_laws(
        arrays(extraction.impacts),
        laws_of(_names(args.law)),
        _names(args.free),
        train_fraction=args.train_fraction,
        seed=args.seed,
        rounding=rounding,
    )
    _write(params, args.out)
    for law, entry in params.items():
        ms = entry["mu_static"]
        print(
            f"{law:<11} e {entry['e']:.4f}  mu {entry['mu']:.4f}  mu_static {'-' if ms is None else f'{ms:.4f}'}  "
            f"rounding {1e3 * float(entry['rounding']):.2f} mm  k {1e3 * float(entry['k']):.2f} mm  "  # type: ignore[arg-type]
            f"tangential {float(entry['tangential']):.3f}  "  # type: ignore[arg-type]
            f"training error {entry['train_error']:.4f} ({len(entry['train_drops'])} impacts)"  # type: ignore[arg-type]
        )
    return 0


def _table(result: dict[str, Any]) -> str:
    lines = [f"{'model':<44}{'mean':>8}{'95% CI':>17}{'median':>8}{'p90':>8}{'u':>7}{'v':>7}{'omega':>7}"]
    for group in ("laws", "engines"):
        for name, s in result[group].items():
            c = s["components"]
            lines.append(
                f"{name:<44}{s['mean']:>8.4f}   ({s['ci95'][0]:.4f}-{s['ci95'][1]:.4f}){s['median']:>8.4f}{s['p90']:>8.4f}"
                f"{c['u']:>7.3f}{c['v']:>7.3f}{c['omega']:>7.3f}"
                + (f"  {s['failures']} failed" if s.get("failures") else "")
            )
    return "\n".join(lines) + "\n"


def _print(result: dict[str, Any], as_json: bool, header: str) -> None:
    if as_json:
        json.dump(result, sys.stdout, indent=2)
        sys.stdout.write("\n")
    else:
        sys.stdout.write(header + "\n" + _table(result))


def _score(args: argparse.Namespace) -> int:
    from .scoring import load_params, score

    models, trained = load_params(_read(args.params))
    result = score(_impacts(args.impacts), models, trained, _names(args.engines)).to_dict()
    header = f"{result['impacts']} impacts not used in the fit ({result['trained_on']} trained on); error over C0"
    _print(result, args.json, header)
    return 0


def _study(args: argparse.Namespace) -> int:
    from .drops import load_extraction
    from .scoring import study

    extraction = load_extraction(_read(args.impacts))
    rounding = extraction.corner_rounding
    outcome = study(
        extraction.impacts,
        engines=_names(args.engines),
        folds=args.folds,
        rounding=rounding if math.isfinite(rounding) else 0.0,
    )
    result = outcome.to_dict()
    header = f"{result['impacts']} impacts, {args.folds}-fold cross-validation; error over C0; best: {result['best']}"
    _print(result, args.json, header)
    if args.figure:
        from .figure import save_figure

        save_figure(outcome, args.figure, _names(args.models) or None)
    return 0


def _flat(args: argparse.Namespace) -> int:
    from .flat import flat_study

    flat, outcome = flat_study(args.dir, folds=args.folds)
    result = {**outcome.to_dict(), "rejected_counts": flat.counts()}
    counts = ", ".join(f"{n} {reason}" for reason, n in sorted(flat.counts().items())) or "none"
    header = (
        f"{result['impacts']} flat landings (rejected: {counts}), {args.folds}-fold cross-validation; "
        "error over C0 of the lowest corner"
    )
    _print(result, args.json, header)
    return 0


def _floor(args: argparse.Namespace) -> int:
    import numpy as np

    from .drops import load_extraction
    from .fitting import fit
    from .floor import impulse_floor, noise_floor, regression_floor
    from .model import Params, arrays

    extraction = load_extraction(_read(args.impacts))
    data = arrays(extraction.impacts)
    rounding = extraction.corner_rounding if math.isfinite(extraction.corner_rounding) else 0.0
    model = fit(data, Params("poisson", 0.5, 0.3, rounding=rounding), ("e", "mu", "k", "tangential"))
    noise = noise_floor(extraction.impacts, model, folder=args.dir, samples=args.samples)
    impulse = {
        "sharp, uniform k": float(np.mean(impulse_floor(data, Params("poisson", 0.5)))),
        "model's contact and k": float(np.mean(impulse_floor(data, model))),
    }
    regression = {f"degree {d}": float(np.mean(regression_floor(data, degree=d))) for d in (1, 2, 3)}
    result = {
        "impacts": len(data),
        "model": model.to_dict(),
        "noise": {"mean": float(noise.mean()), "std": float(noise.std())},
        "impulse": impulse,
        "regression": regression,
    }
    if args.json:
        json.dump(result, sys.stdout, indent=2)
        sys.stdout.write("\n")
        return 0
    print(f"{len(data)} impacts; floors of the mean error over C0")
    print(f"tracking noise alone (a perfect model, {args.samples} samples)  {noise.mean():.4f} +- {noise.std():.4f}")
    for name, value in impulse.items():
        print(f"best single impulse per impact, {name:<22}  {value:.4f}")
    for name, value in regression.items():
        print(f"polynomial regression, cross-validated, {name:<12}  {value:.4f}")
    return 0


def add_commands(subparsers: Any) -> None:
    """Add ``measured`` and its actions to the main parser's ``subparsers``."""
    measured = subparsers.add_parser("measured", help="the impact laws and the engines against measured square drops")
    actions = measured.add_subparsers(dest="action", required=True, help="the step of the pipeline to run")

    extract = actions.add_parser("extract", help="first impacts of the drop files traj_N.csv in DIR")
    extract.add_argument(
        "dir", metavar="DIR", nargs="?", default=None, help="default: the drops shipped with impactbench"
    )
    extract.add_argument("--out", required=True, metavar="IMPACTS.json")
    extract.set_defaults(run=_extract)

    fit = actions.add_parser("fit", help="fit each law's parameters on a training split of the impacts")
    fit.add_argument("impacts", metavar="IMPACTS.json")
    fit.add_argument(
        "--law",
        default=None,
        metavar="L[,L..]",
        help="poisson, newton, stronge, newton-lcp (default: these four), mirror (the baseline)",
    )
    fit.add_argument(
        "--free",
        default="e,mu",
        help="parameters to fit, from e, mu, mu_static, rounding, k, tangential (default e,mu)",
    )
    fit.add_argument(
        "--rounding",
        default="0",
        metavar="R|measured",
        help="corner radius, m, kept fixed unless freed; 'measured': the one extract measured from geometry",
    )
    fit.add_argument("--train-fraction", type=float, default=0.5)
    fit.add_argument("--seed", type=int, default=0)
    fit.add_argument("--out", required=True, metavar="PARAMS.json")
    fit.set_defaults(run=_fit)

    score = actions.add_parser("score", help="errors of the laws and engines on impacts the fit did not use")
    score.add_argument("impacts", metavar="IMPACTS.json")
    score.add_argument("--params", required=True, metavar="PARAMS.json")
    score.add_argument("--engines", default="pymunk,pybullet,mujoco", help="comma-separated; empty for none")
    score.add_argument("--json", action="store_true", help="print one JSON object")
    score.set_defaults(run=_score)

    study = actions.add_parser("study", help="cross-validated comparison of the candidate models and the engines")
    study.add_argument("impacts", metavar="IMPACTS.json")
    study.add_argument("--engines", default="pymunk,pybullet,mujoco", help="comma-separated; empty for none")
    study.add_argument("--folds", type=int, default=5, help="cross-validation folds (default: 5)")
    study.add_argument("--figure", default=None, metavar="OUT.svg", help="draw predicted against measured velocities")
    study.add_argument("--models", default=None, metavar="M,..", help="models and engine/preset names the figure draws")
    study.add_argument("--json", action="store_true", help="print one JSON object")
    study.set_defaults(run=_study)

    flat = actions.add_parser(
        "flat", help="drops landing nearly flat: single-corner and two-corner models, cross-validated"
    )
    flat.add_argument("dir", metavar="DIR", nargs="?", default=None, help="default: the drops shipped with impactbench")
    flat.add_argument("--folds", type=int, default=5, help="cross-validation folds (default: 5)")
    flat.add_argument("--json", action="store_true", help="print one JSON object")
    flat.set_defaults(run=_flat)

    floor = actions.add_parser("floor", help="how low the error can go: tracking noise, best impulse, regression")
    floor.add_argument("impacts", metavar="IMPACTS.json")
    floor.add_argument("--dir", default=None, metavar="DIR", help="the drop files (default: the shipped drops)")
    floor.add_argument("--samples", type=int, default=20, help="noise samples per drop")
    floor.add_argument("--json", action="store_true", help="print one JSON object")
    floor.set_defaults(run=_floor)
