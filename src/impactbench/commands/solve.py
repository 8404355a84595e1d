"""``impactbench solve FILE|-``: one impact or one scene (JSON or TOML) in, its outcome as JSON out."""

from __future__ import annotations

import argparse
import json
import sys
import tomllib
from dataclasses import replace
from pathlib import Path
from typing import Any

from . import add_json_flag, print_json

__all__ = ["CONTACT_FRAME", "UNITS", "WORLD_FRAME", "add_commands", "read_document", "run"]

UNITS = {
    "mass": "kg",
    "k": "m",
    "x": "m",
    "y": "m",
    "u": "m/s",
    "v": "m/s",
    "omega": "rad/s, counter-clockwise",
    "I_N": "N s",
    "I_F": "N s",
    "path": "N s",
    "compression": "N s",
    "S0": "m/s",
    "C0": "m/s",
    "S_end": "m/s",
    "C_end": "m/s",
    "a": "1/kg",
    "b": "1/kg",
    "c": "1/kg",
    "energy_loss": "J",
    "work_compression": "J",
    "work_restitution": "J",
}
"""Units of the numbers in ``solve``'s output, by key."""

CONTACT_FRAME = (
    "contact frame: origin at the point of impact, +y the common normal into body 1, "
    "+x the tangent; x, y of each cg measured from the point of impact, y into that body"
)
WORLD_FRAME = "world frame: x to the right, y up; u, v the velocity of the cg"


def read_document(source: str) -> Any:
    """The JSON or TOML document in file ``source`` (``-``: standard input).

    ``.json`` and ``.toml`` files are read as such; other names and standard
    input are tried as JSON, then as TOML. ValueError names the source.
    """
    text = sys.stdin.read() if source == "-" else Path(source).read_text(encoding="utf-8")
    suffix = "" if source == "-" else Path(source).suffix.lower()
    formats = [fmt for fmt in _FORMATS if suffix not in (".json", ".toml") or fmt[0] == suffix[1:].upper()]
    problems = []
    for label, load, error_type in formats:
        try:
            return load(text)
        except error_type as error:
            problems.append(f"{label} ({error})")
    raise ValueError(f"{source}: not valid " + " nor ".join(problems))


_FORMATS: tuple[tuple[str, Any, type[ValueError]], ...] = (
    ("JSON", json.loads, json.JSONDecodeError),
    ("TOML", tomllib.loads, tomllib.TOMLDecodeError),
)


def _solve_scene(data: Any, law: str | None) -> tuple[dict[str, Any], Any]:
    from ..scene import analytic, scene_from_dict

    scene = scene_from_dict(data)
    truth = analytic(scene, law=law or "poisson")
    where = truth.contact
    result = {
        "scene": scene.name,
        "frames": {"truth": CONTACT_FRAME, "contact": WORLD_FRAME, "bodies": WORLD_FRAME},
        "units": {**UNITS, "point": "m", "gap": "m", "normal": "unit vector", "tangent": "unit vector"},
        "contact": {
            "point": list(where.point),
            "normal": list(where.normal),
            "tangent": list(where.tangent),
            "gap": where.gap,
            "body1": where.index1,
            "body2": where.index2,
        },
        "truth": truth.outcome.to_dict(),
        "bodies": [{"u": b.u, "v": b.v, "omega": b.omega} for b in truth.bodies],
    }
    return result, truth.outcome


def _solve_impact(data: Any, law: str | None) -> tuple[dict[str, Any], Any]:
    from ..impact import Impact

    impact = Impact.from_dict(data)
    if law:
        impact = replace(impact, law=law)  # type: ignore[arg-type]
    outcome = impact.solve()
    return {**outcome.to_dict(), "frame": CONTACT_FRAME, "units": UNITS}, outcome


def _solve_scene3d(data: Any, law: str | None, diagram: Path | None) -> dict[str, Any]:
    """A 3-D scene (``"dimension": 3``): the exact impact by :func:`impactbench.spatial.solve_scene`."""
    from ..scene3d import scene_from_dict
    from ..spatial import LAWS_3D, solve_scene

    if law is not None and law not in LAWS_3D:
        raise ValueError(f"--law: a 3-D scene is solved under {', '.join(LAWS_3D)}, got {law!r}")
    scene = scene_from_dict(data)
    outcome = solve_scene(scene, law=law or "poisson")  # type: ignore[arg-type]
    if diagram is not None:
        from ..spatial_diagram import save_spatial

        save_spatial(outcome.solution, diagram, mu=scene.mu, title=scene.name)
    return {"scene": scene.name, **outcome.to_dict()}


def _prepare_diagram(target: str) -> Path:
    """Check the diagram's suffix and make its folder, before anything is solved."""
    path = Path(target)
    if path.suffix.lower() not in (".svg", ".png"):
        raise ValueError(f"--diagram: the file must end in .svg or .png, got {target!r}")
    path.parent.mkdir(parents=True, exist_ok=True)
    return path


def run(args: argparse.Namespace) -> int:
    diagram = _prepare_diagram(args.diagram) if args.diagram else None
    data = read_document(args.file)
    from ..scene3d import is_scene3d

    if is_scene3d(data):
        print_json(_solve_scene3d(data, args.law, diagram))
        return 0
    is_scene = isinstance(data, dict) and "bodies" in data
    result, outcome = (_solve_scene if is_scene else _solve_impact)(data, args.law)
    if diagram is not None:
        from ..diagram import save

        save(outcome, diagram)
    print_json(result)
    return 0


def add_commands(commands: Any) -> None:
    from ..routh import LAWS

    parser = commands.add_parser(
        "solve",
        help="solve one impact or one scene (JSON or TOML) and print the outcome as JSON",
        description=(
            "Solve one impact (body1, body2 in the contact frame) or one scene (bodies in the world frame) "
            "by Routh's method and print the outcome as JSON. A scene's answer gives 'truth' in the "
            "contact frame and 'bodies' in the world frame; 'frames' and 'units' say so. A 3-D scene "
            "(\"dimension\": 3) is solved by Keller's method: 'truth' holds the world impulse on body 1, "
            "'bodies' each body's velocity and omega after the impact."
        ),
    )
    parser.add_argument("file", metavar="FILE|-", help="a .json or .toml file, or - for standard input")
    parser.add_argument("--law", choices=LAWS, default=None, help="restitution law (default: the file's, else poisson)")
    parser.add_argument(
        "--diagram", metavar="OUT.svg|OUT.png", help="also draw the impulse diagram there (folders are created)"
    )
    add_json_flag(parser, "print JSON (the output is JSON either way)")
    parser.set_defaults(run=run)
