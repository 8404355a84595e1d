"""Scene validation and the JSON / TOML shape of a scene.

:func:`validate_scene` checks a :class:`~impactbench.scene_model.Scene` field
by field; :func:`scene_from_dict` / :func:`scene_to_dict` / :func:`load_scene`
read and write the shape documented in ``docs/scene-format.md``. Every error
is a ValueError naming the path of the field (``bodies[0].shape.radius``).
"""

from __future__ import annotations

import json
import math
import os
import tomllib
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any, TypeVar

from .scene_model import Box, Disk, Ground, Rod, Scene, SceneBody, Shape

T = TypeVar("T")

__all__ = ["load_scene", "scene_from_dict", "scene_to_dict", "validate_scene"]

_SCENE_KEYS = ("name", "bodies", "e", "mu", "mu_static", "gravity", "tags")
_BODY_KEYS = ("shape", "mass", "position", "angle", "velocity", "omega", "k")
_SHAPE_KEYS: dict[str, tuple[str, ...]] = {
    "disk": ("type", "radius", "solid"),
    "rod": ("type", "length", "thickness"),
    "box": ("type", "width", "height"),
    "ground": ("type",),
}
_SOLIDS = ("cylinder", "sphere")


def is_real(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def finite_number(value: Any, path: str) -> float:
    """``value`` as a float; ValueError naming ``path`` unless it is a finite real number."""
    if not is_real(value):
        raise ValueError(f"{path} must be a number, got {value!r}")
    if not math.isfinite(value):
        raise ValueError(f"{path} must be finite, got {value!r}")
    return float(value)


def positive_number(value: Any, path: str) -> float:
    number = finite_number(value, path)
    if not number > 0.0:
        raise ValueError(f"{path} must be positive, got {value!r}")
    return number


def free_mass(mass: Any, path: str) -> float:
    """A free body's mass, kg; ValueError naming ``path`` unless it is finite and positive."""
    if not is_real(mass) or not (0.0 < mass < math.inf):
        raise ValueError(f"{path}: a free body needs a finite positive mass, got {mass!r}")
    return float(mass)


def check_bare_ground(body: Any, rest: Any, names: Sequence[str], path: str, *, half_space: str) -> None:
    """ValueError naming the field when the ground ``body`` sets any of ``names`` other than as
    the bare ground ``rest`` does (the ground is the immovable ``half_space`` and takes none)."""
    for name in names:
        if getattr(body, name) != getattr(rest, name):
            raise ValueError(
                f"{path}.{name}: the ground is the immovable half-space {half_space} "
                f"and takes no {name}, got {getattr(body, name)!r}"
            )


def check_body_keys(data: Mapping[str, Any], keys: Sequence[str], path: str, *, ground: bool, half_space: str) -> None:
    """A body table's keys: the ground (the immovable ``half_space``) takes none of ``keys``
    but the shape, a free body needs mass, position and velocity; ValueError naming the key."""
    if ground:
        for key in keys:
            if key != "shape" and key in data:
                raise ValueError(
                    f"{path}.{key}: the ground is the immovable half-space {half_space} and takes no {key}"
                )
        return
    for key in ("mass", "position", "velocity"):
        if key not in data:
            raise ValueError(f"{path}.{key} is required for a free body")


def check_material(scene: Any, *, down: str) -> None:
    """The checks a planar and a 3-D scene share: ``e`` in [0, 1], ``0 <= mu <= mu_static``,
    ``gravity >= 0`` (its magnitude along ``down``) and the tags; ValueError naming the field."""
    if not is_real(scene.e) or not 0.0 <= scene.e <= 1.0:
        raise ValueError(f"e must be in [0, 1], got {scene.e!r}")
    mu = finite_number(scene.mu, "mu")
    if mu < 0.0:
        raise ValueError(f"mu must be >= 0, got {scene.mu!r}")
    if scene.mu_static is not None and finite_number(scene.mu_static, "mu_static") < mu:
        raise ValueError(f"mu_static must be >= mu ({scene.mu!r}), got {scene.mu_static!r}")
    if finite_number(scene.gravity, "gravity") < 0.0:
        raise ValueError(f"gravity must be >= 0 (its magnitude along {down}), got {scene.gravity!r}")
    if not isinstance(scene.tags, tuple):
        raise ValueError(f"tags must be a tuple of strings, got {scene.tags!r}")
    for i, tag in enumerate(scene.tags):
        if not isinstance(tag, str) or not tag.strip():
            raise ValueError(f"tags[{i}] must be a non-empty string, got {tag!r}")


def _pair(value: Any, path: str) -> tuple[float, float]:
    if isinstance(value, (str, bytes)) or not isinstance(value, Sequence) or len(value) != 2:
        raise ValueError(f"{path} must be a pair [x, y] of numbers, got {value!r}")
    return (finite_number(value[0], f"{path}[0]"), finite_number(value[1], f"{path}[1]"))


def _check_keys(data: Mapping[str, Any], allowed: Sequence[str], path: str) -> None:
    unknown = [key for key in data if key not in allowed]
    if unknown:
        where = f"{path}: " if path else ""
        raise ValueError(f"{where}unknown key {unknown[0]!r} (allowed: {', '.join(allowed)})")


def _check_shape(shape: Any, path: str) -> None:
    if isinstance(shape, Disk):
        positive_number(shape.radius, f"{path}.radius")
        if shape.solid not in _SOLIDS:
            raise ValueError(f"{path}.solid must be one of {', '.join(_SOLIDS)}, got {shape.solid!r}")
    elif isinstance(shape, Rod):
        positive_number(shape.length, f"{path}.length")
        positive_number(shape.thickness, f"{path}.thickness")
    elif isinstance(shape, Box):
        positive_number(shape.width, f"{path}.width")
        positive_number(shape.height, f"{path}.height")
    elif not isinstance(shape, Ground):
        raise ValueError(f"{path} must be a Disk, Rod, Box or Ground, got {shape!r}")


def validate_scene(scene: Scene) -> Scene:
    """Check every field of ``scene``; return it unchanged or raise ValueError naming the field.

    Rules: a non-empty name; exactly two bodies, at most one the ground; shape
    sizes positive and finite; a free body has a finite positive mass, finite
    pose and velocity and, if given, a positive finite ``k``; the ground keeps
    its defaults (no mass, pose or velocity of its own); ``e`` in [0, 1],
    ``mu`` >= 0, ``mu_static`` >= ``mu`` (or None), ``gravity`` >= 0 (m/s**2);
    tags are non-empty strings.
    """
    if not isinstance(scene, Scene):
        raise TypeError(f"scene must be an impactbench Scene, got {type(scene).__name__}")
    if not isinstance(scene.name, str) or not scene.name.strip():
        raise ValueError(f"name must be a non-empty string, got {scene.name!r}")
    if not isinstance(scene.bodies, tuple) or len(scene.bodies) != 2:
        count = len(scene.bodies) if isinstance(scene.bodies, Sequence) else scene.bodies
        raise ValueError(f"bodies must hold exactly two bodies, got {count!r}")
    grounds = 0
    for i, body in enumerate(scene.bodies):
        path = f"bodies[{i}]"
        if not isinstance(body, SceneBody):
            raise ValueError(f"{path} must be a SceneBody, got {body!r}")
        _check_shape(body.shape, f"{path}.shape")
        if isinstance(body.shape, Ground):
            grounds += 1
            fields = ("mass", "position", "angle", "velocity", "omega", "k")
            check_bare_ground(body, SceneBody(Ground()), fields, path, half_space="y <= 0")
            continue
        free_mass(body.mass, f"{path}.mass")
        _pair(body.position, f"{path}.position")
        finite_number(body.angle, f"{path}.angle")
        _pair(body.velocity, f"{path}.velocity")
        finite_number(body.omega, f"{path}.omega")
        if body.k is not None:
            positive_number(body.k, f"{path}.k")
    if grounds > 1:
        raise ValueError("bodies: at most one body may be the ground")
    check_material(scene, down="-y")
    return scene


def _shape_from_dict(data: Any, path: str) -> Shape:
    if not isinstance(data, Mapping):
        raise ValueError(f"{path} must be a table with a 'type', got {data!r}")
    kind = data.get("type")
    if kind not in _SHAPE_KEYS:
        raise ValueError(f"{path}.type must be one of {', '.join(_SHAPE_KEYS)}, got {kind!r}")
    _check_keys(data, _SHAPE_KEYS[kind], path)
    for key in _SHAPE_KEYS[kind][1:]:
        if key != "solid" and key not in data:
            raise ValueError(f"{path}.{key} is required for a {kind}")
    if kind == "disk":
        solid = data.get("solid", "cylinder")
        if solid not in _SOLIDS:
            raise ValueError(f"{path}.solid must be one of {', '.join(_SOLIDS)}, got {solid!r}")
        return Disk(radius=positive_number(data["radius"], f"{path}.radius"), solid=solid)
    if kind == "rod":
        return Rod(
            length=positive_number(data["length"], f"{path}.length"),
            thickness=positive_number(data["thickness"], f"{path}.thickness"),
        )
    if kind == "box":
        return Box(
            width=positive_number(data["width"], f"{path}.width"),
            height=positive_number(data["height"], f"{path}.height"),
        )
    return Ground()


def _body_from_dict(data: Any, path: str) -> SceneBody:
    if not isinstance(data, Mapping):
        raise ValueError(f"{path} must be a table, got {data!r}")
    _check_keys(data, _BODY_KEYS, path)
    if "shape" not in data:
        raise ValueError(f"{path}.shape is required")
    shape = _shape_from_dict(data["shape"], f"{path}.shape")
    check_body_keys(data, _BODY_KEYS, path, ground=isinstance(shape, Ground), half_space="y <= 0")
    if isinstance(shape, Ground):
        return SceneBody(shape)
    mass = free_mass(data["mass"], f"{path}.mass")
    k = data.get("k")
    return SceneBody(
        shape=shape,
        mass=mass,
        position=_pair(data["position"], f"{path}.position"),
        angle=finite_number(data.get("angle", 0.0), f"{path}.angle"),
        velocity=_pair(data["velocity"], f"{path}.velocity"),
        omega=finite_number(data.get("omega", 0.0), f"{path}.omega"),
        k=None if k is None else positive_number(k, f"{path}.k"),
    )


def scene_from_dict(data: Mapping[str, Any]) -> Scene:
    """A validated :class:`Scene` from the contract's JSON / TOML shape.

    Required: ``name``, ``bodies`` (two tables: ``shape`` {type: disk | rod |
    box | ground, sizes in m}, and for a free body ``mass`` kg, ``position``
    [x, y] m, ``velocity`` [vx, vy] m/s; optional ``angle`` rad and ``omega``
    rad/s, default 0, and ``k`` m), ``e``, ``mu``. Optional: ``mu_static``
    (null or absent: ``mu``), ``gravity`` (m/s**2 along -y, default 0),
    ``tags``. Unknown keys are rejected by name; every error names the path
    of the field (e.g. ``bodies[0].shape.radius``).
    """
    if not isinstance(data, Mapping):
        raise ValueError(f"a scene must be a table / object, got {type(data).__name__}")
    _check_keys(data, _SCENE_KEYS, "")
    for key in ("name", "bodies", "e", "mu"):
        if key not in data:
            raise ValueError(f"{key} is required")
    name = data["name"]
    if not isinstance(name, str) or not name.strip():
        raise ValueError(f"name must be a non-empty string, got {name!r}")
    raw_bodies = data["bodies"]
    if isinstance(raw_bodies, (str, bytes, Mapping)) or not isinstance(raw_bodies, Sequence):
        raise ValueError(f"bodies must be a list of two bodies, got {raw_bodies!r}")
    if len(raw_bodies) != 2:
        raise ValueError(f"bodies must hold exactly two bodies, got {len(raw_bodies)}")
    bodies = tuple(_body_from_dict(b, f"bodies[{i}]") for i, b in enumerate(raw_bodies))
    e = finite_number(data["e"], "e")
    mu = finite_number(data["mu"], "mu")
    mu_static = data.get("mu_static")
    gravity = data.get("gravity", 0.0)
    raw_tags = data.get("tags", ())
    if isinstance(raw_tags, (str, bytes)) or not isinstance(raw_tags, Sequence):
        raise ValueError(f"tags must be a list of strings, got {raw_tags!r}")
    scene = Scene(
        name=name,
        bodies=(bodies[0], bodies[1]),
        e=e,
        mu=mu,
        mu_static=None if mu_static is None else finite_number(mu_static, "mu_static"),
        gravity=finite_number(gravity, "gravity"),
        tags=tuple(raw_tags),
    )
    return validate_scene(scene)


def _shape_to_dict(shape: Shape) -> dict[str, Any]:
    if isinstance(shape, Disk):
        out: dict[str, Any] = {"type": "disk", "radius": shape.radius}
        if shape.solid != "cylinder":
            out["solid"] = shape.solid
        return out
    if isinstance(shape, Rod):
        return {"type": "rod", "length": shape.length, "thickness": shape.thickness}
    if isinstance(shape, Box):
        return {"type": "box", "width": shape.width, "height": shape.height}
    return {"type": "ground"}


def scene_to_dict(scene: Scene) -> dict[str, Any]:
    """The JSON-ready dictionary of ``scene``; :func:`scene_from_dict` reads it back equal."""
    bodies: list[dict[str, Any]] = []
    for body in scene.bodies:
        entry: dict[str, Any] = {"shape": _shape_to_dict(body.shape)}
        if not isinstance(body.shape, Ground):
            entry.update(
                mass=body.mass,
                position=list(body.position),
                angle=body.angle,
                velocity=list(body.velocity),
                omega=body.omega,
            )
            if body.k is not None:
                entry["k"] = body.k
        bodies.append(entry)
    return {
        "name": scene.name,
        "bodies": bodies,
        "e": scene.e,
        "mu": scene.mu,
        "mu_static": scene.mu_static,
        "gravity": scene.gravity,
        "tags": list(scene.tags),
    }


def load_scene(source: str | os.PathLike[str]) -> Scene:
    """Read one scene from a ``.toml`` or ``.json`` file (by suffix).

    Errors (unreadable file, syntax, invalid field) are ValueError starting
    with the file name. A TOML file holds the scene's keys at its top level.
    """
    return load_document(source, scene_from_dict)


def load_document(source: str | os.PathLike[str], parse: Callable[[Any], T]) -> T:
    """``parse`` of a ``.toml`` or ``.json`` file's content (by suffix), planar or 3-D.

    Every error (unreadable file, syntax, a ValueError of ``parse``) is a
    ValueError starting with the file name.
    """
    path = Path(source)
    suffix = path.suffix.lower()
    if suffix not in (".toml", ".json"):
        raise ValueError(f"{path}: a scene file must end in .toml or .json")
    try:
        if suffix == ".toml":
            with path.open("rb") as handle:
                data: Any = tomllib.load(handle)
        else:
            with path.open("r", encoding="utf-8") as handle:
                data = json.load(handle)
    except OSError as error:
        raise ValueError(f"{path}: cannot read the scene: {error.strerror or error}") from error
    except (tomllib.TOMLDecodeError, json.JSONDecodeError) as error:
        raise ValueError(f"{path}: not valid {suffix[1:].upper()}: {error}") from error
    try:
        return parse(data)
    except ValueError as error:
        raise ValueError(f"{path}: {error}") from error
