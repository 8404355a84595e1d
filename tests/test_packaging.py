"""The install: requirements.lock pins every dependency of pyproject.toml within
its bounds, and the environment the tests run in was installed from it."""

from __future__ import annotations

import importlib.metadata
import tomllib
from pathlib import Path

from packaging.requirements import Requirement
from packaging.utils import canonicalize_name

ROOT = Path(__file__).resolve().parents[1]


def _locked() -> dict[str, str]:
    """Package -> exact version, for the lock lines whose marker holds here."""
    pins: dict[str, str] = {}
    for line in (ROOT / "requirements.lock").read_text().splitlines():
        if not line.strip() or line.startswith(("#", " ")):
            continue
        requirement = Requirement(line)
        if requirement.marker is None or requirement.marker.evaluate():
            (spec,) = requirement.specifier
            assert spec.operator == "==", f"{line!r}: the lock pins exact versions"
            pins[canonicalize_name(requirement.name)] = spec.version
    return pins


def _declared() -> list[Requirement]:
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    texts = list(project["dependencies"])
    for extra in project.get("optional-dependencies", {}).values():
        texts.extend(extra)
    wanted = [r for r in map(Requirement, texts) if r.marker is None or r.marker.evaluate({"extra": ""})]
    # An extra may gather others (``all = ["impactbench[a,b]"]``): the project itself is not locked.
    return [r for r in wanted if canonicalize_name(r.name) != canonicalize_name(project["name"])]


def test_the_lock_pins_every_declared_dependency_within_its_bounds() -> None:
    pins = _locked()
    for requirement in _declared():
        name = canonicalize_name(requirement.name)
        assert name in pins, f"{name} is declared in pyproject.toml but not locked: run `make lock`"
        assert requirement.specifier.contains(pins[name], prereleases=True), (
            f"{name}: locked {pins[name]} is outside {requirement.specifier}: run `make lock`"
        )


def test_the_declared_dependencies_are_installed_at_the_locked_versions() -> None:
    pins = _locked()
    for requirement in _declared():
        name = canonicalize_name(requirement.name)
        assert importlib.metadata.version(name) == pins[name], f"{name}: run `make install` (the lock changed)"
