"""``impactbench probe SCENE3D``: the friction cone's anisotropy, and ``compare``'s 3-D branch.

Engines are named ``name`` (under ``--preset``) or ``name:preset``
(``mujoco:default-elliptic``, ``pybullet:accurate-cone-friction``).
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path
from typing import Any

from . import add_json_flag, comma_list, print_json

__all__ = ["add_commands", "angle_list", "run", "run_compare3d", "scene3d_target"]

DEFAULT_ENGINES = "pymunk,pybullet,mujoco"


def scene3d_target(target: str) -> Any:
    """The Scene3D in file ``target`` if it declares ``"dimension": 3``, else None."""
    path = Path(target)
    if path.suffix.lower() not in (".json", ".toml") or not path.is_file():
        return None
    from ..scene3d import is_scene3d, scene_from_dict
    from .solve import read_document

    data = read_document(target)
    return scene_from_dict(data) if is_scene3d(data) else None


def _fmt(value: float | None) -> str:
    return "-" if value is None else f"{value:.3g}"


def run_compare3d(args: argparse.Namespace, scene: Any) -> int:
    """``compare SCENE3D``: each engine's bodies and velocity error against the spatial solver."""
    from ..compare3d import compare3d

    result = compare3d(scene, args.engines, args.preset).to_dict()
    if args.json:
        print_json(result)
        return 0
    lines = [f"{scene.name}: {result['truth']['regime']}", f"{'engine':32} {'velocity error / C0':>20}  steps"]
    for label, entry in result["engines"].items():
        if "error" in entry:
            lines.append(f"{label:32} {entry['error']}")
        else:
            lines.append(f"{label:32} {_fmt(entry['errors']['velocity']):>20}  {entry['steps']}")
    sys.stdout.write("\n".join(lines) + "\n")
    return 0


def angle_list(text: str) -> tuple[float, ...]:
    """An argparse ``type`` for ``0,15,30,45`` (degrees, at least two, finite)."""
    try:
        angles = tuple(float(a) for a in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"angles must be numbers in degrees separated by commas, got {text!r}"
        ) from None
    if len(angles) < 2 or not all(math.isfinite(a) for a in angles):
        raise argparse.ArgumentTypeError(f"at least two finite angles are needed, got {text!r}")
    return angles


def run(args: argparse.Namespace) -> int:
    from ..probe import probe

    scene = scene3d_target(args.target)
    if scene is None:
        raise ValueError(f'{args.target}: not a 3-D scene file (a .json or .toml scene with "dimension": 3)')
    result = probe(scene, args.engines, args.angles, args.preset)
    if args.json:
        print_json(result.to_dict())
        return 0
    lines = [
        f"{scene.name}: angles {', '.join(f'{a:g}' for a in result.angles)} deg; truth spread {result.truth_spread:.2g}",
        f"{'engine':32} {'spread / C0':>12}",
    ]
    for label, spread in result.engines.items():
        lines.append(f"{label:32} {spread.error if spread.error else _fmt(spread.spread):>12}")
    sys.stdout.write("\n".join(lines) + "\n")
    return 0


def add_commands(commands: Any) -> None:
    parser = commands.add_parser(
        "probe",
        help="measure each engine's friction anisotropy by turning a 3-D scene about its contact normal",
        description=(
            "Turn a 3-D scene about its contact normal through the angles, replay it in each engine, "
            "turn the answers back and print their largest deviation (velocity error over C0): "
            "zero for an isotropic friction cone. Engines as name or name:preset."
        ),
    )
    parser.add_argument("target", metavar="SCENE3D", help="a 3-D scene file (.json or .toml)")
    parser.add_argument(
        "--angles", type=angle_list, default="0,15,30,45", metavar="A,..", help="angles about the normal, degrees"
    )
    parser.add_argument(
        "--engines", type=comma_list("engine"), default=DEFAULT_ENGINES, metavar="E,..", help="engines, comma-separated"
    )
    parser.add_argument("--preset", default="default", help="each engine's settings preset (name:preset overrides)")
    add_json_flag(parser, "print one JSON object (angles, truth_spread, engines)")
    parser.set_defaults(run=run)
