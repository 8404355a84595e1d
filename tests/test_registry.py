"""The tagged scenario registry and the installed scenario families."""

from __future__ import annotations

import math
from importlib import resources
from pathlib import Path

import pytest

from impactbench import registry
from impactbench.registry import Registry, load_registry
from impactbench.routh import impact_constants
from impactbench.scene import (
    Box,
    Disk,
    Ground,
    Rod,
    Scene,
    Shape,
    analytic,
    contact,
    scene_from_dict,
    scene_to_dict,
)

FAMILY = """
[[scene]]
name = "{name}"
tags = ["sticking", "disk"]
e = 0.5
mu = 0.6
[[scene.bodies]]
shape = {{ type = "disk", radius = 0.05 }}
mass = 0.2
position = [0.0, 0.05]
velocity = [1.5, -1.0]
[[scene.bodies]]
shape = {{ type = "ground" }}
"""

NAMES = registry.default_registry().names()
REGIMES = ("sliding", "sticking", "reversal")


def write(path: Path, *names: str) -> Path:
    path.write_text("\n".join(FAMILY.format(name=n) for n in names))
    return path


def test_load_from_files(tmp_path: Path) -> None:
    reg = load_registry([write(tmp_path / "a.toml", "one", "two"), write(tmp_path / "b.toml", "three")])
    assert reg.names() == ("one", "two", "three") and len(reg) == 3 and "two" in reg
    assert reg.family("three") == "b.toml"
    assert reg.scenario("two").name == "two"
    assert reg.tags() == {"sticking", "disk"}


def test_duplicate_across_files_is_an_error(tmp_path: Path) -> None:
    files = [write(tmp_path / "a.toml", "one"), write(tmp_path / "b.toml", "two", "one")]
    with pytest.raises(ValueError, match=r"duplicate scenario name 'one': in a\.toml and in b\.toml"):
        load_registry(files)


def test_duplicate_within_a_file_is_an_error(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="duplicate scenario name 'one'"):
        load_registry([write(tmp_path / "a.toml", "one", "one")])


def test_bad_family_files_are_named(tmp_path: Path) -> None:
    bad = tmp_path / "bad.toml"
    bad.write_text(FAMILY.format(name="x").replace("mu = 0.6", "mu = -0.6"))
    with pytest.raises(ValueError, match=r"^bad\.toml: scene\[0\] \(x\): mu must be >= 0"):
        load_registry([bad])
    bad.write_text('title = "x"\n' + FAMILY.format(name="x"))
    with pytest.raises(ValueError, match=r"^bad\.toml: unknown top-level key 'title'"):
        load_registry([bad])
    bad.write_text("[[scene]\n")
    with pytest.raises(ValueError, match=r"^bad\.toml: not valid TOML"):
        load_registry([bad])
    bad.write_text("")
    with pytest.raises(ValueError, match=r"^bad\.toml: a family needs at least one \[\[scene\]\]"):
        load_registry([bad])


def test_unknown_name_lists_close_names() -> None:
    with pytest.raises(ValueError, match=r"unknown scenario 'rod-drop-45deg'; close names: .*rod-drop-40deg"):
        registry.scenario("rod-drop-45deg")


def test_tag_filter() -> None:
    everything = registry.scenarios()
    assert len(everything) == len(NAMES) and 18 <= len(everything) <= 30
    rods = registry.scenarios("rod")
    hard_rods = registry.scenarios("rod", "hard")
    assert rods and all("rod" in s.tags for s in rods)
    assert hard_rods and set(hard_rods) < set(rods)
    assert all({"rod", "hard"} <= set(s.tags) for s in hard_rods)
    assert set(hard_rods) == {s for s in everything if {"rod", "hard"} <= set(s.tags)}
    assert registry.scenarios("box", "hard") == ()
    with pytest.raises(ValueError, match="unknown tag 'hardd'; known tags: "):
        registry.scenarios("hardd")
    assert {
        "sliding",
        "sticking",
        "reversal",
        "hard",
        "disk",
        "rod",
        "box",
        "disk-disk",
    } <= registry.tags()


def test_files_are_package_data() -> None:
    root = resources.files("impactbench.scenarios")
    families = sorted(f.name for f in root.iterdir() if f.name.endswith(".toml"))
    assert len(families) >= 4
    spatial = {f"{name}.toml" for name, f in registry.default_registry().families().items() if f.dimension == 3}
    # Every planar file holds named scenes; a 3-D family holds its sampled space and probe scenes only.
    assert {registry.default_registry().family(n) for n in NAMES} | spatial == set(families)
    assert spatial == {"sphere-3d.toml", "capsule-3d.toml", "box-3d.toml"}


@pytest.mark.parametrize("name", NAMES)
def test_tags_contain_the_solver_regime(name: str) -> None:
    """Each scenario's regime tag is the one Routh's method gives it (Poisson law),
    and it carries exactly one regime tag."""
    scene = registry.scenario(name)
    outcome = analytic(scene).outcome
    assert outcome.regime in scene.tags
    assert sum(tag in REGIMES for tag in scene.tags) == 1


def _sizes(shape: Shape) -> list[float]:
    """Overall sizes of a shape, m (none for the ground)."""
    if isinstance(shape, Disk):
        return [2 * shape.radius]
    if isinstance(shape, Rod):
        return [shape.length + shape.thickness]
    if isinstance(shape, Box):
        return [shape.width, shape.height]
    return []


@pytest.mark.parametrize("name", NAMES)
def test_scenarios_are_replayable(name: str) -> None:
    """Bodies start touching (|gap| <= 1e-9 m), speeds are moderate (0.5..3 m/s
    for the moving body), sizes between 1 cm and 1 m, and the scene survives
    its own round trip through the dict shape."""
    scene = registry.scenario(name)
    assert abs(contact(scene).gap) <= 1e-9
    speeds = [math.hypot(*b.velocity) for b in scene.bodies if not isinstance(b.shape, Ground)]
    assert 0.5 <= max(speeds) <= 3.0
    for body in scene.bodies:
        assert all(0.01 <= size <= 1.05 for size in _sizes(body.shape)), (name, body.shape)
    assert scene_from_dict(scene_to_dict(scene)) == scene


def test_all_four_diagram_types_and_regimes() -> None:
    """The families cover the seed's Fig. 4 a, b, c, d and all three regimes,
    the hard cases included."""
    outcomes = [analytic(s).outcome for s in registry.scenarios()]
    assert {o.diagram for o in outcomes} == {"a", "b", "c", "d"}
    assert {o.regime for o in outcomes} == set(REGIMES)
    for regime in REGIMES:
        assert len(registry.scenarios(regime)) >= 4
    assert len(registry.scenarios("hard")) >= 3


def _rod_drops() -> list[Scene]:
    return [
        s
        for s in registry.scenarios("rod")
        if s.bodies[0].velocity[0] == 0.0 and s.bodies[0].omega == 0.0 and isinstance(s.bodies[1].shape, Ground)
    ]


def test_rod_drops_follow_the_thin_rod_stick_condition() -> None:
    """A thin rod (k^2 = L^2/12) dropped at angle t with no slip (S0 = 0) has
    x1 = (L/2) cos t, y1 = (L/2) sin t on the ground, so eq. (13) gives
    a = (1 + 3 sin^2 t)/M, c = 3 sin t cos t/M, and it sticks iff
    |c| <= mu a: mu >= 3 sin t cos t / (1 + 3 sin^2 t). Otherwise it slides
    from the first instant ("sliding"). The scenes' rods are 2 % thick, so only
    scenes more than 10 % from that value are judged by it."""
    drops = _rod_drops()
    assert len(drops) >= 3
    judged = 0
    for scene in drops:
        t = abs(scene.bodies[0].angle)
        threshold = 3 * math.sin(t) * math.cos(t) / (1 + 3 * math.sin(t) ** 2)
        if abs(scene.mu - threshold) < 0.1 * threshold:
            continue
        judged += 1
        expected = "sticking" if scene.mu >= threshold else "sliding"
        assert analytic(scene).outcome.regime == expected, scene.name
    assert judged >= 3


def test_hard_cases_are_hard() -> None:
    """Grazing incidence C0 ~ 1e-6 |S0|; a mass ratio of 1e4; regime boundaries
    within 1 %: mu within 1 % of the stick value |c|/a (eq. 14, the no-sliding
    line, with eq. 13's constants), on both sides."""
    hard = registry.scenarios("hard")
    ratios = []
    boundary = []
    for scene in hard:
        truth = analytic(scene)
        o = truth.outcome
        ratios.append(o.C0 / abs(o.S0))
        masses = [b.mass for b in scene.bodies if not isinstance(b.shape, Ground)]
        if len(masses) == 2:
            assert max(masses) / min(masses) == pytest.approx(1e4)
        a, _, c, _ = impact_constants(truth.contact.body1, truth.contact.body2)
        if c != 0.0:
            boundary.append((scene.mu / (abs(c) / a), o.regime))
    assert min(ratios) == pytest.approx(1e-6, rel=0.01)
    assert any(0.99 <= r < 1.0 and regime == "reversal" for r, regime in boundary)
    assert any(1.0 < r <= 1.01 and regime == "sticking" for r, regime in boundary)
    assert any(len([b for b in s.bodies if not isinstance(b.shape, Ground)]) == 2 for s in hard)


def test_registry_from_entries_rejects_duplicates() -> None:
    scene = registry.scenario(NAMES[0])
    with pytest.raises(ValueError, match="duplicate scenario name"):
        Registry([("x.toml", scene), ("y.toml", scene)])
