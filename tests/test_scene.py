"""Scenes: loading and validation, contact geometry, and the analytic truth.

Geometry is checked against closed forms derived in each test's docstring,
in the seed's convention (*General Solution of the Rigid Body Impact Problem*, Fig. 1): the
contact frame has +y along the normal into body 1 and +x along the tangent;
x, y are the components of a body's cg *from* the point of impact, y
measured into that body, so body 2's cg sits at (x2, -y2).
"""

from __future__ import annotations

import copy
import json
import math
from typing import Any

import pytest

import impactbench as ib
from impactbench.scene import (
    FLAT_TOLERANCE,
    GAP_TOLERANCE,
    OVERLAP_TOLERANCE,
    BodyState,
    Box,
    Contact,
    Disk,
    Ground,
    Rod,
    Scene,
    SceneBody,
    analytic,
    contact,
    contact_velocity,
    load_scene,
    radius_of_gyration,
    scene_from_dict,
    scene_to_dict,
    validate_scene,
    world_state,
)

ROD_DROP: dict[str, Any] = {
    "name": "rod-drop-40deg",
    "bodies": [
        {
            "shape": {"type": "rod", "length": 1.0, "thickness": 0.02},
            "mass": 1.0,
            "position": [0.3830, 0.3314],
            "angle": 0.6981,
            "velocity": [0.0, -2.0],
            "omega": 0.0,
        },
        {"shape": {"type": "ground"}},
    ],
    "e": 0.5,
    "mu": 0.3,
    "mu_static": None,
}
"""The contract's example scene, verbatim."""


def free(
    shape: Any,
    position: tuple[float, float],
    *,
    angle: float = 0.0,
    velocity: tuple[float, float] = (0.0, 0.0),
    omega: float = 0.0,
    mass: float = 1.0,
) -> SceneBody:
    return SceneBody(shape, mass=mass, position=position, angle=angle, velocity=velocity, omega=omega)


def pair(a: SceneBody, b: SceneBody, *, e: float = 0.5, mu: float = 0.3) -> Scene:
    return Scene(name="test", bodies=(a, b), e=e, mu=mu)


def on_ground(body: SceneBody, **kw: float) -> Scene:
    return pair(body, SceneBody(Ground()), **kw)


# --------------------------------------------------------------------------- loading


def test_contract_example_loads() -> None:
    scene = scene_from_dict(ROD_DROP)
    rod = scene.bodies[0]
    assert isinstance(rod.shape, Rod) and rod.shape.length == 1.0 and rod.shape.thickness == 0.02
    assert rod.position == (0.3830, 0.3314) and rod.velocity == (0.0, -2.0)
    assert isinstance(scene.bodies[1].shape, Ground) and math.isinf(scene.bodies[1].mass)
    assert scene.mu_static is None and scene.gravity == 0.0 and scene.tags == ()


def _set(path: str, value: Any) -> dict[str, Any]:
    """A copy of ROD_DROP with the field at ``path`` (dots, [i]) set; ``...`` deletes it."""
    data = copy.deepcopy(ROD_DROP)
    parts = path.replace("[", ".").replace("]", "").split(".")
    node: Any = data
    for part in parts[:-1]:
        node = node[int(part)] if part.isdigit() else node[part]
    last: Any = int(parts[-1]) if parts[-1].isdigit() else parts[-1]
    if value is ...:
        del node[last]
    else:
        node[last] = value
    return data


BAD_FIELDS = [
    ("name", "", "name must be a non-empty string"),
    ("name", ..., "name is required"),
    ("e", 1.5, "e must be in [0, 1]"),
    ("e", -0.1, "e must be in [0, 1]"),
    ("e", True, "e must be a number"),
    ("mu", -0.1, "mu must be >= 0"),
    ("mu", math.nan, "mu must be finite"),
    ("mu_static", 0.2, "mu_static must be >= mu"),
    ("gravity", -9.81, "gravity must be >= 0"),
    ("tags", "sliding", "tags must be a list"),
    ("tags", ["sliding", ""], "tags[1] must be a non-empty string"),
    ("friction", 0.3, "unknown key 'friction'"),
    ("bodies[0].shape.thickness", 0.0, "bodies[0].shape.thickness must be positive"),
    ("bodies[0].shape.length", -1.0, "bodies[0].shape.length must be positive"),
    ("bodies[0].shape.length", ..., "bodies[0].shape.length is required"),
    ("bodies[0].shape.width", 0.1, "bodies[0].shape: unknown key 'width'"),
    ("bodies[0].shape.type", "sphere", "bodies[0].shape.type must be one of"),
    ("bodies[0].mass", 0.0, "bodies[0].mass: a free body needs a finite positive mass"),
    ("bodies[0].mass", math.inf, "bodies[0].mass: a free body needs a finite positive mass"),
    ("bodies[0].mass", "1", "bodies[0].mass: a free body needs a finite positive mass"),
    ("bodies[0].mass", ..., "bodies[0].mass is required for a free body"),
    ("bodies[0].position", [0.0], "bodies[0].position must be a pair"),
    ("bodies[0].position[1]", math.inf, "bodies[0].position[1] must be finite"),
    ("bodies[0].velocity", ..., "bodies[0].velocity is required"),
    ("bodies[0].angle", math.nan, "bodies[0].angle must be finite"),
    ("bodies[0].omega", None, "bodies[0].omega must be a number"),
    ("bodies[0].k", 0.0, "bodies[0].k must be positive"),
    ("bodies[0].spin", 1.0, "bodies[0]: unknown key 'spin'"),
    ("bodies[1].mass", 1.0, "bodies[1].mass: the ground"),
    ("bodies[1].position", [0.0, 0.0], "bodies[1].position: the ground"),
    ("bodies[1].velocity", [0.0, 0.0], "bodies[1].velocity: the ground"),
]


@pytest.mark.parametrize(("path", "value", "message"), BAD_FIELDS)
def test_bad_field_is_named(path: str, value: Any, message: str) -> None:
    with pytest.raises(ValueError, match="^" + _escape(message)):
        scene_from_dict(_set(path, value))


def _escape(text: str) -> str:
    import re

    return re.escape(text)


def test_disk_shape_rules() -> None:
    disk = {
        "shape": {"type": "disk", "radius": 0.05},
        "mass": 1.0,
        "position": [0, 0.05],
        "velocity": [0, -1],
    }
    good = dict(ROD_DROP, bodies=[disk, {"shape": {"type": "ground"}}])
    scene = scene_from_dict(good)
    assert scene.bodies[0].shape == Disk(0.05) and scene.bodies[0].angle == 0.0
    for radius, message in (
        (0.0, "must be positive"),
        (-0.05, "must be positive"),
        (math.nan, "must be finite"),
    ):
        bad = copy.deepcopy(good)
        bad["bodies"][0]["shape"]["radius"] = radius
        with pytest.raises(ValueError, match=r"^bodies\[0\]\.shape\.radius " + message):
            scene_from_dict(bad)
    bad = copy.deepcopy(good)
    bad["bodies"][0]["shape"]["solid"] = "ball"
    with pytest.raises(ValueError, match=r"^bodies\[0\]\.shape\.solid must be one of cylinder, sphere"):
        scene_from_dict(bad)


def test_body_count_and_grounds() -> None:
    rod, ground = ROD_DROP["bodies"]
    with pytest.raises(ValueError, match="^bodies must hold exactly two bodies, got 1"):
        scene_from_dict(dict(ROD_DROP, bodies=[rod]))
    with pytest.raises(ValueError, match="^bodies must hold exactly two bodies, got 3"):
        scene_from_dict(dict(ROD_DROP, bodies=[rod, rod, ground]))
    with pytest.raises(ValueError, match="^bodies: at most one body may be the ground"):
        scene_from_dict(dict(ROD_DROP, bodies=[ground, ground]))
    # The ground may come first; the free body stays body 1 of the contact.
    scene = scene_from_dict(dict(ROD_DROP, bodies=[ground, rod]))
    where = contact(scene)
    assert (where.index1, where.index2) == (1, 0) and where.body2.is_fixed


def test_validate_scene_objects() -> None:
    """Scenes built in code obey the same rules, with the same field names."""
    ground_with_mass = SceneBody(Ground(), mass=2.0)
    rod = free(Rod(1.0, 0.02), (0.0, 0.01))
    with pytest.raises(ValueError, match=r"^bodies\[1\]\.mass: the ground"):
        validate_scene(pair(rod, ground_with_mass))
    with pytest.raises(ValueError, match=r"^bodies\[0\]\.shape\.radius must be positive"):
        validate_scene(on_ground(free(Disk(0.0), (0.0, 0.0))))
    with pytest.raises(ValueError, match=r"^bodies\[0\]\.mass: a free body needs a finite positive mass"):
        validate_scene(on_ground(free(Disk(0.1), (0.0, 0.1), mass=math.inf)))
    with pytest.raises(ValueError, match=r"^e must be in \[0, 1\]"):
        validate_scene(on_ground(free(Disk(0.1), (0.0, 0.1)), e=2.0))


def test_round_trip_dict_and_json() -> None:
    scene = Scene(
        name="round-trip",
        bodies=(
            SceneBody(
                Disk(0.03, solid="sphere"),
                mass=0.1,
                position=(0.1, 0.2),
                angle=0.3,
                velocity=(1.0, -2.0),
                omega=4.0,
                k=0.02,
            ),
            SceneBody(
                Box(0.06, 0.04),
                mass=0.5,
                position=(0.1, 0.15),
                angle=0.0,
                velocity=(0.0, 0.5),
                omega=-1.0,
            ),
        ),
        e=0.4,
        mu=0.2,
        mu_static=0.25,
        gravity=9.81,
        tags=("hard", "box"),
    )
    data = scene_to_dict(scene)
    assert scene_from_dict(data) == scene
    assert scene_from_dict(json.loads(json.dumps(data))) == scene
    assert data["bodies"][0]["shape"] == {"type": "disk", "radius": 0.03, "solid": "sphere"}
    again = scene_from_dict(ROD_DROP)
    assert scene_from_dict(scene_to_dict(again)) == again
    assert scene_to_dict(again)["bodies"][1] == {"shape": {"type": "ground"}}


TOML_ROD_DROP = """
name = "rod-drop-40deg"
e = 0.5
mu = 0.3
[[bodies]]
shape = { type = "rod", length = 1.0, thickness = 0.02 }
mass = 1.0
position = [0.3830, 0.3314]
angle = 0.6981
velocity = [0.0, -2.0]
omega = 0.0
[[bodies]]
shape = { type = "ground" }
"""


def test_toml_and_json_files_agree(tmp_path: Any) -> None:
    (tmp_path / "drop.json").write_text(json.dumps(ROD_DROP))
    (tmp_path / "drop.toml").write_text(TOML_ROD_DROP)
    from_json = load_scene(tmp_path / "drop.json")
    from_toml = load_scene(str(tmp_path / "drop.toml"))
    assert from_json == from_toml == scene_from_dict(ROD_DROP)


def test_file_errors_name_the_file(tmp_path: Any) -> None:
    bad = tmp_path / "bad.toml"
    bad.write_text(TOML_ROD_DROP.replace("mu = 0.3", "mu = -1.0"))
    with pytest.raises(ValueError, match=r"bad\.toml: mu must be >= 0"):
        load_scene(bad)
    broken = tmp_path / "broken.json"
    broken.write_text("{ not json")
    with pytest.raises(ValueError, match=r"broken\.json: not valid JSON"):
        load_scene(broken)
    with pytest.raises(ValueError, match=r"missing\.toml: cannot read"):
        load_scene(tmp_path / "missing.toml")
    with pytest.raises(ValueError, match=r"scene\.yaml: a scene file must end in \.toml or \.json"):
        load_scene(tmp_path / "scene.yaml")


# --------------------------------------------------------------------------- contact geometry


@pytest.mark.parametrize("degrees", [20.0, 40.0, 75.0, -30.0, -60.0])
def test_rod_on_ground_closed_form(degrees: float) -> None:
    """Rod (capsule) of length L, radius r at angle t on the ground.

    The end cap centres are at cg +- (L/2)(cos t, sin t); for t > 0 the end at
    -L/2 is lower, for t < 0 the end at +L/2. With the lower cap touching y = 0
    the cg is at height (L/2)|sin t| + r and the contact is at the lower cap's
    bottom, (cg_x - sign(t) (L/2) cos t, 0). On the ground the contact frame
    is the world frame (n = +y, tangent = (n_y, -n_x) = +x), so
    x1 = cg_x - contact_x = sign(t) (L/2) cos t (t = -30 deg: x1 = -(L/2) cos t,
    the cg left of the contact) and y1 = (L/2)|sin t| + r.
    """
    L, r, t = 0.8, 0.01, math.radians(degrees)
    cg = (0.25, L / 2 * abs(math.sin(t)) + r)
    scene = on_ground(free(Rod(L, 2 * r), cg, angle=t, velocity=(0.3, -2.0), omega=1.5, mass=0.7))
    where = contact(scene)
    sign = math.copysign(1.0, t)
    assert where.normal == (0.0, 1.0) and where.tangent == (1.0, 0.0)
    assert where.point[0] == pytest.approx(cg[0] - sign * L / 2 * math.cos(t), abs=1e-15)
    assert where.point[1] == pytest.approx(0.0, abs=1e-15)
    assert where.gap == pytest.approx(0.0, abs=1e-15)
    assert where.body1.x == pytest.approx(sign * L / 2 * math.cos(t), rel=1e-14)
    assert where.body1.y == pytest.approx(L / 2 * abs(math.sin(t)) + r, rel=1e-14)
    assert (where.body1.u, where.body1.v, where.body1.omega) == (0.3, -2.0, 1.5)
    assert where.body1.mass == 0.7 and where.body1.k == radius_of_gyration(scene.bodies[0])
    assert where.body2 == ib.Body.fixed() and (where.index1, where.index2) == (0, 1)


def test_rod_sign_agrees_with_physics() -> None:
    """A frictionless rod dropped with its lower end on the left (t > 0, cg to
    the right of the contact) must start turning clockwise: the ground pushes
    the left end up while the right part keeps falling (omega' < 0), and the
    mirror image turns counter-clockwise."""
    for t, turns in ((math.radians(30), -1.0), (math.radians(-30), 1.0)):
        cg = (0.0, 0.5 * abs(math.sin(t)) + 0.01)
        scene = on_ground(free(Rod(1.0, 0.02), cg, angle=t, velocity=(0.0, -1.0)), mu=0.0)
        after = analytic(scene).bodies[0]
        assert math.copysign(1.0, after.omega) == turns and abs(after.omega) > 0.1


def test_disk_on_ground_and_gap() -> None:
    """A disk of radius R at height R + g touches the ground below its centre:
    point (cx, g/2) midway between the surfaces, x1 = 0, y1 = R + g/2."""
    g = 0.4 * GAP_TOLERANCE
    where = contact(on_ground(free(Disk(0.05), (0.3, 0.05 + g), velocity=(1.0, -1.0))))
    assert where.point == pytest.approx((0.3, g / 2), abs=1e-15)
    assert where.gap == pytest.approx(g, rel=1e-9)
    assert where.body1.x == 0.0 and where.body1.y == pytest.approx(0.05 + g / 2, rel=1e-12)


def test_box_corner_on_ground_closed_form() -> None:
    """Box w x h at angle th in (0, 90 deg): the corner at local (-w/2, -h/2) is
    the lowest, at world offset (-(w/2) cos th + (h/2) sin th, -(w/2) sin th - (h/2) cos th)
    from the cg. So x1 = (w/2) cos th - (h/2) sin th and y1 = (w/2) sin th + (h/2) cos th."""
    w, h, th = 0.06, 0.04, math.radians(25)
    x1 = w / 2 * math.cos(th) - h / 2 * math.sin(th)
    y1 = w / 2 * math.sin(th) + h / 2 * math.cos(th)
    where = contact(on_ground(free(Box(w, h), (0.1, y1), angle=th, velocity=(0.0, -2.0))))
    assert where.point == pytest.approx((0.1 - x1, 0.0), abs=1e-15)
    assert where.body1.x == pytest.approx(x1, rel=1e-13)
    assert where.body1.y == pytest.approx(y1, rel=1e-13)


def test_disk_disk_closed_form() -> None:
    """Disks r1 (body 0) and r2 with centres d = r1 + r2 + g apart along the unit
    n = (c1 - c2)/d: the normal is n (into body 1 = scene body 0), the tangent
    (n_y, -n_x), the point c2 + (r2 + g/2) n, x1 = x2 = 0, y1 = r1 + g/2, y2 = r2 + g/2."""
    r1, r2, g, phi = 0.05, 0.08, 2e-5, math.radians(130)
    n = (math.cos(phi), math.sin(phi))
    d = r1 + r2 + g
    c2 = (0.2, -0.1)
    c1 = (c2[0] + d * n[0], c2[1] + d * n[1])
    where = contact(pair(free(Disk(r1), c1, velocity=(0.0, -1.0)), free(Disk(r2), c2)))
    assert where.normal == pytest.approx(n, abs=1e-14)
    assert where.tangent == pytest.approx((n[1], -n[0]), abs=1e-14)
    assert where.point == pytest.approx((c2[0] + (r2 + g / 2) * n[0], c2[1] + (r2 + g / 2) * n[1]), abs=1e-14)
    assert where.gap == pytest.approx(g, rel=1e-6)
    assert where.body1.x == 0.0 and where.body2.x == 0.0
    assert where.body1.y == pytest.approx(r1 + g / 2, rel=1e-12)
    assert where.body2.y == pytest.approx(r2 + g / 2, rel=1e-12)


def test_disk_on_rod_side_and_end() -> None:
    """A disk R resting on a horizontal rod (radius r, cg at the origin) at
    x = s: normal +y, point (s, r), disk x1 = 0, y1 = R; rod x2 = 0 - s = -s,
    y2 = r (its cg lies r below the point, y2 measured into body 2).
    On the rod's right end cap (centre (L/2, 0)) at direction phi the normal
    is (cos phi, sin phi) and the rod's cg is (-L/2, 0) from the cap centre:
    x2 = (-L/2) t_x, y2 = -(-(L/2) n_x - r) = r + (L/2) cos phi."""
    R, r, L = 0.04, 0.01, 0.6
    rod = free(Rod(L, 2 * r), (0.0, 0.0))
    where = contact(pair(free(Disk(R), (0.15, r + R)), rod))
    assert where.normal == pytest.approx((0.0, 1.0), abs=1e-15)
    assert where.point == pytest.approx((0.15, r), abs=1e-15)
    assert (where.body1.x, where.body1.y) == pytest.approx((0.0, R), abs=1e-15)
    assert (where.body2.x, where.body2.y) == pytest.approx((-0.15, r), abs=1e-15)
    phi = math.radians(35)
    n = (math.cos(phi), math.sin(phi))
    centre = (L / 2 + (R + r) * n[0], (R + r) * n[1])
    where = contact(pair(free(Disk(R), centre), rod))
    assert where.normal == pytest.approx(n, abs=1e-14)
    assert where.body2.x == pytest.approx(-L / 2 * n[1], abs=1e-14)
    assert where.body2.y == pytest.approx(r + L / 2 * n[0], abs=1e-14)


def test_disk_on_box_face_and_corner() -> None:
    """A disk R above a box (w x h, cg at the origin) at x = s < w/2: normal +y,
    point (s, h/2), box x2 = -s, y2 = h/2. Off the box's top-right corner
    (w/2, h/2) at direction phi: the normal is (cos phi, sin phi), through the corner."""
    R, w, h = 0.03, 0.2, 0.1
    box = free(Box(w, h), (0.0, 0.0))
    where = contact(pair(free(Disk(R), (0.04, h / 2 + R)), box))
    assert where.normal == pytest.approx((0.0, 1.0), abs=1e-15)
    assert (where.body2.x, where.body2.y) == pytest.approx((-0.04, h / 2), abs=1e-15)
    phi = math.radians(60)
    n = (math.cos(phi), math.sin(phi))
    where = contact(pair(free(Disk(R), (w / 2 + R * n[0], h / 2 + R * n[1])), box))
    assert where.normal == pytest.approx(n, abs=1e-13)
    assert where.point == pytest.approx((w / 2, h / 2), abs=1e-13)


def test_rod_on_rod_crossing() -> None:
    """Rod A (horizontal, cg (s, ra + rb)) lying across the upper end of rod B
    (vertical, cg (0, -L/2)): the closest points are B's end cap centre (0, 0)
    and (0, ra + rb) on A's axis; normal +y, point (0, rb), x1 = s, y1 = ra,
    x2 = 0, y2 = L/2 + rb."""
    ra, rb, L, s = 0.01, 0.015, 0.5, 0.2
    a = free(Rod(0.8, 2 * ra), (s, ra + rb))
    b = free(Rod(L, 2 * rb), (0.0, -L / 2), angle=math.pi / 2)
    where = contact(pair(a, b))
    assert where.normal == pytest.approx((0.0, 1.0), abs=1e-14)
    assert where.point == pytest.approx((0.0, rb), abs=1e-14)
    assert (where.body1.x, where.body1.y) == pytest.approx((s, ra), abs=1e-14)
    assert (where.body2.x, where.body2.y) == pytest.approx((0.0, L / 2 + rb), abs=1e-14)


def test_box_corner_on_box_and_on_rod() -> None:
    """Box A (w x h at angle th) on its lowest corner on the top face y = H/2 of an
    axis-aligned box B (cg at the origin): as on the ground, x1 = (w/2) cos th -
    (h/2) sin th, y1 = (w/2) sin th + (h/2) cos th above the face; the normal
    is B's face normal +y and B's cg is H/2 below the face (y2 = H/2).
    On a horizontal rod of radius r the face is the rod's surface y = r."""
    w, h, th, H = 0.06, 0.06, math.radians(20), 0.1
    x1 = w / 2 * math.cos(th) - h / 2 * math.sin(th)
    y1 = w / 2 * math.sin(th) + h / 2 * math.cos(th)
    corner_x = 0.05
    a = free(Box(w, h), (corner_x + x1, H / 2 + y1), angle=th)
    where = contact(pair(a, free(Box(0.5, H), (0.0, 0.0))))
    assert where.normal == pytest.approx((0.0, 1.0), abs=1e-14)
    assert where.point == pytest.approx((corner_x, H / 2), abs=1e-14)
    assert (where.body1.x, where.body1.y) == pytest.approx((x1, y1), abs=1e-14)
    assert (where.body2.x, where.body2.y) == pytest.approx((-corner_x, H / 2), abs=1e-14)
    r = 0.01
    a = free(Box(w, h), (corner_x + x1, r + y1), angle=th)
    where = contact(pair(a, free(Rod(0.6, 2 * r), (0.0, 0.0))))
    assert where.normal == pytest.approx((0.0, 1.0), abs=1e-14)
    assert (where.body2.x, where.body2.y) == pytest.approx((-corner_x, r), abs=1e-14)


REJECTED = [
    (
        "box flat on the ground",
        on_ground(free(Box(0.06, 0.06), (0.0, 0.03))),
        "lies flat on the ground",
    ),
    (
        "rod flat on the ground",
        on_ground(free(Rod(1.0, 0.02), (0.0, 0.01))),
        "lies flat on the ground",
    ),
    (
        "rod nearly flat",
        on_ground(free(Rod(1.0, 0.02), (0.0, 0.01), angle=0.1 * FLAT_TOLERANCE)),
        "lies flat on the ground",
    ),
    (
        "box face on box face",
        pair(free(Box(0.06, 0.06), (0.0, 0.08)), free(Box(0.1, 0.1), (0.0, 0.0))),
        "touch along a line",
    ),
    (
        "parallel rods side by side",
        pair(free(Rod(0.5, 0.02), (0.1, 0.02)), free(Rod(0.5, 0.02), (0.0, 0.0))),
        "touch along a line",
    ),
    (
        "rod flat on a box",
        pair(free(Rod(0.05, 0.02), (0.0, 0.06)), free(Box(0.1, 0.1), (0.0, 0.0))),
        "touch along a line",
    ),
    (
        "gap too large",
        on_ground(free(Disk(0.05), (0.0, 0.05 + 2 * GAP_TOLERANCE))),
        "apart; they must touch",
    ),
    ("overlap", on_ground(free(Disk(0.05), (0.0, 0.05 - 2 * OVERLAP_TOLERANCE))), "overlap by"),
    (
        "disk inside a box",
        pair(free(Disk(0.01), (0.0, 0.0)), free(Box(0.1, 0.1), (0.0, 0.0))),
        "overlap by",
    ),
    (
        "crossed rods",
        pair(free(Rod(0.5, 0.02), (0.0, 0.0)), free(Rod(0.5, 0.02), (0.0, 0.0), angle=1.0)),
        "overlap|cross",
    ),
    (
        "crossed thin boxes",
        pair(free(Box(0.5, 0.02), (0.0, 0.0)), free(Box(0.02, 0.5), (0.0, 0.0))),
        "cross each other",
    ),
    (
        "corner on corner",
        pair(
            free(Box(0.1, 0.1), (0.05, 0.05 + 0.05 * math.sqrt(2)), angle=math.pi / 4),
            free(Box(0.1, 0.1), (0.0, 0.0)),
        ),
        "vertex on vertex|touch along a line",
    ),
]


@pytest.mark.parametrize(("label", "scene", "message"), REJECTED, ids=[r[0] for r in REJECTED])
def test_contacts_rejected(label: str, scene: Scene, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        contact(scene)


def test_small_overlap_accepted_as_negative_gap() -> None:
    depth = 0.5 * OVERLAP_TOLERANCE
    where = contact(on_ground(free(Disk(0.05), (0.0, 0.05 - depth))))
    assert where.gap == pytest.approx(-depth, rel=1e-9)
    th = math.pi / 5
    x1, y1 = 0.03 * (math.cos(th) - math.sin(th)), 0.03 * (math.sin(th) + math.cos(th))
    box_a = free(Box(0.06, 0.06), (0.01 + x1, 0.05 + y1 - depth), angle=th)
    where = contact(pair(box_a, free(Box(0.1, 0.1), (0.0, 0.0))))
    assert -OVERLAP_TOLERANCE < where.gap < 0.0
    assert where.normal == pytest.approx((0.0, 1.0), abs=1e-12)


# --------------------------------------------------------------------------- frames


def _contact_point_velocity(body: SceneBody, point: tuple[float, float]) -> tuple[float, float]:
    """World velocity of the material point of ``body`` at ``point``: v + omega x (p - c)."""
    rx, ry = point[0] - body.position[0], point[1] - body.position[1]
    return body.velocity[0] - body.omega * ry, body.velocity[1] + body.omega * rx


POSED_PAIRS = [
    pair(
        free(
            Disk(0.04),
            (0.3 + 0.05 * math.cos(1.0), 0.05 * math.sin(1.0)),
            velocity=(-0.4, -1.2),
            omega=7.0,
        ),
        free(Rod(0.6, 0.02), (0.0, 0.0), velocity=(0.3, 0.4), omega=-2.0),
    ),
    pair(
        free(
            Box(0.06, 0.04),
            (
                0.05 + 0.06 / 2 * math.cos(0.4) - 0.02 * math.sin(0.4),
                0.05 + 0.03 * math.sin(0.4) + 0.02 * math.cos(0.4),
            ),
            angle=0.4,
            velocity=(0.5, -1.5),
            omega=3.0,
        ),
        free(Box(0.3, 0.1), (0.0, 0.0), velocity=(-0.2, 0.1), omega=0.5),
    ),
    pair(
        free(Rod(0.8, 0.02), (0.2, 0.025), velocity=(0.7, -0.9), omega=-4.0),
        free(Rod(0.5, 0.03), (0.0, -0.25), angle=math.pi / 2, velocity=(0.0, 0.6), omega=2.5),
    ),
    on_ground(
        free(
            Rod(1.0, 0.02),
            (0.0, 0.5 * math.sin(0.7) + 0.01),
            angle=0.7,
            velocity=(0.5, -2.0),
            omega=1.0,
        )
    ),
]


@pytest.mark.parametrize("scene", POSED_PAIRS, ids=["disk-rod", "box-box", "rod-rod", "rod-ground"])
def test_contact_frame_matches_world_velocities(scene: Scene) -> None:
    """The seed's S0 (eq. 9) and C0 (eq. 10) from the contact-frame bodies equal
    the world relative velocity of the two material points at the contact:
    S0 = (v_p1 - v_p2) . t and C0 = -(v_p1 - v_p2) . n. This checks x, y and
    the signs of both bodies, body 2's included, independently of the mapping."""
    where = contact(scene)
    b1, b2 = scene.bodies[where.index1], scene.bodies[where.index2]
    v1 = _contact_point_velocity(b1, where.point)
    v2 = (0.0, 0.0) if isinstance(b2.shape, Ground) else _contact_point_velocity(b2, where.point)
    rel = (v1[0] - v2[0], v1[1] - v2[1])
    S0 = where.body1.u + where.body1.omega * where.body1.y - where.body2.u + where.body2.omega * where.body2.y
    C0 = where.body2.v - where.body2.omega * where.body2.x - where.body1.v + where.body1.omega * where.body1.x
    t, n = where.tangent, where.normal
    assert S0 == pytest.approx(rel[0] * t[0] + rel[1] * t[1], abs=1e-12)
    assert C0 == pytest.approx(-(rel[0] * n[0] + rel[1] * n[1]), abs=1e-12)
    # The cgs: body 1's at point + x1 t + y1 n, body 2's at point + x2 t - y2 n.
    for body, cb, sign in ((b1, where.body1, 1.0), (b2, where.body2, -1.0)):
        if isinstance(body.shape, Ground):
            continue
        expected = (
            where.point[0] + cb.x * t[0] + sign * cb.y * n[0],
            where.point[1] + cb.x * t[1] + sign * cb.y * n[1],
        )
        assert expected == pytest.approx(body.position, abs=1e-12)


@pytest.mark.parametrize("phi", [0.0, 0.7, 2.0, -2.9, math.pi / 2])
def test_world_contact_round_trip(phi: float) -> None:
    """contact_velocity and world_state are inverse rotations; tangent x normal = +z."""
    n = (math.cos(phi), math.sin(phi))
    where = Contact(
        body1=ib.Body(1.0, 0.1),
        body2=ib.Body.fixed(),
        index1=0,
        index2=1,
        point=(0.0, 0.0),
        normal=n,
        tangent=(n[1], -n[0]),
        gap=0.0,
    )
    assert where.tangent[0] * n[1] - where.tangent[1] * n[0] == pytest.approx(1.0)
    state = BodyState(u=0.7, v=-1.3, omega=2.5)
    u, v, omega = contact_velocity(state, where)
    assert math.hypot(u, v) == pytest.approx(math.hypot(0.7, -1.3), rel=1e-14) and omega == 2.5
    back = world_state(ib.Body(1.0, 0.1, u=u, v=v, omega=omega), where)
    assert (back.u, back.v, back.omega) == pytest.approx((0.7, -1.3, 2.5), abs=1e-14)


# --------------------------------------------------------------------------- analytic


def test_sphere_rolling_rule_five_sevenths() -> None:
    """A solid sphere (k^2 = 2/5 R^2) landing with speed u, no spin, on rough
    ground: the impulse acts at the contact point, so the angular momentum about
    it is conserved, M k^2 w - M R u = M k^2 w' - M R u' (cg R above the point,
    w counter-clockwise). If it leaves rolling, w' = -u'/R, hence
    u' = R^2 / (k^2 + R^2) u = 5/7 u and w' = -5/7 u / R. With x1 = 0 (c = 0)
    the normal impulse ignores friction: v' = e * |v| (Poisson = Newton here)."""
    R, u, e = 0.03, 1.2, 0.4
    scene = on_ground(
        SceneBody(Disk(R, solid="sphere"), mass=0.2, position=(0.0, R), velocity=(u, -1.0)),
        e=e,
        mu=0.9,
    )
    truth = analytic(scene)
    after = truth.bodies[0]
    assert truth.outcome.regime == "sticking"
    assert after.u == pytest.approx(5.0 / 7.0 * u, rel=1e-12)
    assert after.omega == pytest.approx(-5.0 / 7.0 * u / R, rel=1e-12)
    assert after.v == pytest.approx(e * 1.0, rel=1e-12)
    assert truth.bodies[1] == BodyState(0.0, 0.0, 0.0)


def _momenta(scene: Scene, states: tuple[BodyState, ...]) -> tuple[float, float, float]:
    """Total linear momentum (x, y) and angular momentum about the world origin."""
    px = py = L = 0.0
    for body, s in zip(scene.bodies, states):
        k = radius_of_gyration(body)
        px += body.mass * s.u
        py += body.mass * s.v
        L += body.mass * (body.position[0] * s.v - body.position[1] * s.u) + body.mass * k * k * s.omega
    return px, py, L


@pytest.mark.parametrize("law", ["poisson", "newton", "stronge", "newton-lcp"])
def test_momentum_conserved_disk_disk(law: str) -> None:
    """Two free disks: the impulses on them are equal and opposite at one point,
    so linear momentum and angular momentum about any fixed point are kept."""
    phi = math.radians(110)
    c1 = (0.13 * math.cos(phi), 0.13 * math.sin(phi))
    scene = pair(
        free(Disk(0.05), c1, velocity=(0.8, -1.5), omega=12.0, mass=0.3),
        free(Disk(0.08), (0.0, 0.0), velocity=(-0.2, 0.4), omega=-3.0, mass=0.9),
        mu=0.25,
    )
    before = tuple(BodyState(b.velocity[0], b.velocity[1], b.omega) for b in scene.bodies)
    truth = analytic(scene, law=law)
    for b4, after in zip(_momenta(scene, before), _momenta(scene, truth.bodies)):
        assert after == pytest.approx(b4, abs=1e-12)
    # Something happened: the impulse is not zero.
    assert truth.outcome.I_N > 0.01


def test_momentum_conserved_box_rod() -> None:
    scene = POSED_PAIRS[1]
    before = tuple(BodyState(b.velocity[0], b.velocity[1], b.omega) for b in scene.bodies)
    truth = analytic(scene)
    for b4, after in zip(_momenta(scene, before), _momenta(scene, truth.bodies)):
        assert after == pytest.approx(b4, abs=1e-12)


def test_analytic_rejects_receding_and_bad_law() -> None:
    receding = on_ground(free(Disk(0.05), (0.0, 0.05), velocity=(0.0, 1.0)))
    with pytest.raises(ValueError, match="not approaching"):
        analytic(receding)
    with pytest.raises(ValueError, match="law must be one of"):
        analytic(on_ground(free(Disk(0.05), (0.0, 0.05), velocity=(0.0, -1.0))), law="hooke")


def test_rod_end_on_box_face() -> None:
    """A rod at angle t whose lower end cap rests on the top face y = H/2 of a
    box (cg at the origin) behaves as on the ground, lifted by H/2: contact
    at (end_x, H/2), x1 = (L/2) cos t, y1 = (L/2) sin t + r, and the box's cg
    H/2 below the face, x2 = -end_x."""
    L, r, t, H, end_x = 0.4, 0.01, math.radians(50), 0.1, -0.05
    cg = (end_x + L / 2 * math.cos(t), H / 2 + L / 2 * math.sin(t) + r)
    where = contact(pair(free(Rod(L, 2 * r), cg, angle=t), free(Box(0.3, H), (0.0, 0.0))))
    assert where.normal == pytest.approx((0.0, 1.0), abs=1e-14)
    assert where.point == pytest.approx((end_x, H / 2), abs=1e-14)
    assert (where.body1.x, where.body1.y) == pytest.approx((L / 2 * math.cos(t), L / 2 * math.sin(t) + r), abs=1e-14)
    assert (where.body2.x, where.body2.y) == pytest.approx((-end_x, H / 2), abs=1e-14)


def test_scene_module_keeps_every_public_name_of_its_parts() -> None:
    """``impactbench.scene`` gathers the public names of the modules it was split
    into (model, validation and I/O, contact geometry, truth): each is importable
    from it and is the very object of its home module."""
    import importlib

    import impactbench.scene as scene_module

    homes = ("scene_model", "scene_io", "geometry", "truth")
    gathered = set()
    for home in homes:
        module = importlib.import_module(f"impactbench.{home}")
        for name in module.__all__:
            assert getattr(scene_module, name) is getattr(module, name), f"{home}.{name}"
            gathered.add(name)
    assert gathered == set(scene_module.__all__)
