"""A tagged registry of scenario families: the TOML files of ``impactbench.scenarios``.

Each file is one family and holds ``[[scene]]`` tables in the scene shape of
:func:`impactbench.scene.scene_from_dict`, with ``tags`` (regime ``sliding``,
``sticking`` or ``reversal``, ``hard`` for the difficult cases, and the shape
family, e.g. ``rod``), and optionally a ``[family]`` table: the family's
sampled parameter space (:mod:`impactbench.sampling`); a 3-D family
(``dimension = 3``) has its sampled space and probe scenes only. Scenario names are
unique across all files; a duplicate is an error raised when the registry is
loaded. A family's name is its file's name without ``.toml``.
"""

from __future__ import annotations

import difflib
import functools
import tomllib
from collections.abc import Iterable, Mapping
from importlib import resources
from importlib.resources.abc import Traversable
from pathlib import Path

from .sampling import Family, family_from_dict
from .scene import Scene, scene_from_dict

__all__ = ["Registry", "default_registry", "families", "load_registry", "scenario", "scenarios", "tags"]

PACKAGE = "impactbench.scenarios"
"""The package-data package that holds the scenario files."""


class Registry:
    """Scenes by name and by tag, in file order; immutable once built."""

    __slots__ = ("_family", "_sampled", "_scenes")

    def __init__(self, entries: Iterable[tuple[str, Scene]], sampled: Iterable[Family] = ()) -> None:
        """Build from ``(family, scene)`` pairs and the sampled families; ValueError on a duplicate name."""
        scenes: dict[str, Scene] = {}
        family: dict[str, str] = {}
        for source, scene in entries:
            if scene.name in scenes:
                raise ValueError(f"duplicate scenario name {scene.name!r}: in {family[scene.name]} and in {source}")
            scenes[scene.name] = scene
            family[scene.name] = source
        self._scenes = scenes
        self._family = family
        self._sampled: dict[str, Family] = {}
        for spec in sampled:
            if spec.name in self._sampled:
                raise ValueError(f"duplicate family name {spec.name!r}")
            self._sampled[spec.name] = spec

    def families(self) -> dict[str, Family]:
        """The sampled families by name, in file order."""
        return dict(self._sampled)

    def family_spec(self, name: str) -> Family:
        """The sampled family called ``name``; ValueError listing the known ones."""
        if name not in self._sampled:
            raise ValueError(f"unknown family {name!r}; known: {', '.join(self._sampled)}")
        return self._sampled[name]

    def fixtures(self, family: str) -> tuple[Scene, ...]:
        """The named scenes of family ``family`` (its file's ``[[scene]]`` tables)."""
        self.family_spec(family)
        return tuple(s for n, s in self._scenes.items() if self._family[n] == f"{family}.toml")

    def names(self) -> tuple[str, ...]:
        """Every scenario name, in file order."""
        return tuple(self._scenes)

    def scenario(self, name: str) -> Scene:
        """The scene called ``name``; ValueError listing close names when unknown."""
        try:
            return self._scenes[name]
        except (KeyError, TypeError):
            pass
        close = difflib.get_close_matches(str(name), self._scenes, n=5, cutoff=0.5)
        hint = f"close names: {', '.join(close)}" if close else f"known: {', '.join(self._scenes)}"
        raise ValueError(f"unknown scenario {name!r}; {hint}")

    def scenarios(self, *tags: str) -> tuple[Scene, ...]:
        """Every scene that has all of ``tags`` (all scenes when none are given).

        ValueError for a tag that no scene carries (a typo would otherwise
        select nothing silently).
        """
        known = self.tags()
        for tag in tags:
            if tag not in known:
                raise ValueError(f"unknown tag {tag!r}; known tags: {', '.join(sorted(known))}")
        wanted = set(tags)
        return tuple(s for s in self._scenes.values() if wanted.issubset(s.tags))

    def tags(self) -> set[str]:
        """Every tag used by at least one scene."""
        return {tag for scene in self._scenes.values() for tag in scene.tags}

    def family(self, name: str) -> str:
        """The file (family) that defines scenario ``name``."""
        self.scenario(name)
        return self._family[name]

    def __len__(self) -> int:
        return len(self._scenes)

    def __contains__(self, name: object) -> bool:
        return name in self._scenes


def _family_scenes(text: str, label: str) -> tuple[list[Scene], Family | None]:
    """The scenes and the sampled family of one family file; ValueError prefixed with ``label``."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as error:
        raise ValueError(f"{label}: not valid TOML: {error}") from error
    unknown = [key for key in data if key not in ("scene", "family")]
    if unknown:
        raise ValueError(f"{label}: unknown top-level key {unknown[0]!r} (a family holds [[scene]] tables)")
    spec = None
    if "family" in data:
        try:
            spec = family_from_dict(label.removesuffix(".toml"), data["family"])
        except (ValueError, TypeError) as error:
            raise ValueError(f"{label}: {error}") from error
    tables = data.get("scene", [] if spec is not None and spec.dimension == 3 else None)
    if not isinstance(tables, list) or (not tables and (spec is None or spec.dimension != 3)):
        raise ValueError(f"{label}: a family needs at least one [[scene]] table (a 3-D family may have none)")
    scenes = []
    for i, table in enumerate(tables):
        name = table.get("name") if isinstance(table, Mapping) else None
        where = f"{label}: scene[{i}]" + (f" ({name})" if isinstance(name, str) else "")
        try:
            scenes.append(scene_from_dict(table))
        except ValueError as error:
            raise ValueError(f"{where}: {error}") from error
    return scenes, spec


def load_registry(files: Iterable[Traversable | Path]) -> Registry:
    """A registry of the scenario files ``files`` (TOML, one family each), in order."""
    entries: list[tuple[str, Scene]] = []
    sampled: list[Family] = []
    for file in files:
        label = file.name
        try:
            text = file.read_text(encoding="utf-8")
        except OSError as error:
            raise ValueError(f"{label}: cannot read the scenario file: {error}") from error
        scenes, spec = _family_scenes(text, label)
        entries.extend((label, scene) for scene in scenes)
        if spec is not None:
            sampled.append(spec)
    return Registry(entries, sampled)


@functools.cache
def default_registry() -> Registry:
    """The registry of the installed scenario files (``impactbench.scenarios/*.toml``), sorted by name."""
    root = resources.files(PACKAGE)
    files = sorted((f for f in root.iterdir() if f.name.endswith(".toml")), key=lambda f: f.name)
    return load_registry(files)


def scenario(name: str) -> Scene:
    """The installed scenario called ``name``; ValueError listing close names when unknown."""
    return default_registry().scenario(name)


def scenarios(*tags: str) -> tuple[Scene, ...]:
    """Every installed scenario having all of ``tags`` (all of them when none are given)."""
    return default_registry().scenarios(*tags)


def families() -> dict[str, Family]:
    """The installed sampled families by name."""
    return default_registry().families()


def tags() -> set[str]:
    """Every tag of the installed scenarios."""
    return default_registry().tags()
