"""3-D scenes: loading, validation, contact geometry, W at the contact, rotation about the normal."""

from __future__ import annotations

import copy
import itertools
import json
import math
from typing import Any

import numpy as np
import pytest

from impactbench import scene3d as s3
from impactbench.scene3d import Body3D, Box, Capsule, Cylinder, Ground, Scene3D, Sphere

from .spatial_examples import CONTRACT_EXAMPLE


def about_y(angle: float) -> tuple[float, float, float, float]:
    """The quaternion of a rotation by ``angle`` rad about world y."""
    return (math.cos(angle / 2), 0.0, math.sin(angle / 2), 0.0)


def on_ground(shape: Any, height: float, orientation=(1.0, 0.0, 0.0, 0.0), **kw: Any) -> Scene3D:
    body = Body3D(
        shape,
        mass=2.0,
        position=(0.3, -0.2, height),
        orientation=orientation,
        velocity=kw.pop("velocity", (0.4, -0.3, -1.5)),
        omega=kw.pop("omega", (1.0, 2.0, -0.5)),
        **kw,
    )
    return Scene3D("test", (body, Body3D(Ground())), e=0.5, mu=0.3)


# ---------------------------------------------------------------------------
# Loading and validation
# ---------------------------------------------------------------------------


def test_contract_example_loads_and_round_trips(tmp_path):
    scene = s3.scene_from_dict(CONTRACT_EXAMPLE)
    assert scene.bodies[0].shape == Sphere(0.1)
    assert scene.bodies[0].omega == (3.0, -1.0, 5.0)
    assert s3.scene_from_dict(json.loads(json.dumps(s3.scene_to_dict(scene)))) == scene
    path = tmp_path / "scene.json"
    path.write_text(json.dumps(CONTRACT_EXAMPLE))
    assert s3.load_scene(path) == scene
    assert s3.is_scene3d(CONTRACT_EXAMPLE)
    assert not s3.is_scene3d({"dimension": True})


def test_toml_scene_loads(tmp_path):
    path = tmp_path / "capsule.toml"
    path.write_text(
        'name = "capsule"\ndimension = 3\ne = 0.4\nmu = 0.2\n'
        '[[bodies]]\nshape = {type = "capsule", length = 0.4, radius = 0.05}\nmass = 1.5\n'
        "position = [0.0, 0.0, 0.15]\norientation = [0.9238795325112867, 0.0, 0.3826834323650898, 0.0]\n"
        "velocity = [1.0, 0.0, -1.0]\ninertia = [0.002, 0.02, 0.02]\n"
        '[[bodies]]\nshape = {type = "ground"}\n'
    )
    scene = s3.load_scene(path)
    assert scene.bodies[0].shape == Capsule(0.4, 0.05)
    assert s3.principal_inertia(scene.bodies[0]) == (0.002, 0.02, 0.02)


def mutated(path: tuple[Any, ...], value: Any) -> dict[str, Any]:
    data = copy.deepcopy(CONTRACT_EXAMPLE)
    target: Any = data
    for key in path[:-1]:
        target = target[key]
    if value is KeyError:
        del target[path[-1]]
    else:
        target[path[-1]] = value
    return data


@pytest.mark.parametrize(
    ("path", "value", "message"),
    [
        (("bodies", 0, "orientation"), [1.0, 0.0, 0.01, 0.0], r"bodies\[0\]\.orientation must be a unit quaternion"),
        (("bodies", 0, "orientation"), [1.0, 0.0, 0.0], r"bodies\[0\]\.orientation must be a list of 4"),
        (("bodies", 0, "position"), [0.0, 0.0], r"bodies\[0\]\.position must be a list of 3"),
        (("bodies", 0, "velocity", 2), math.nan, r"bodies\[0\]\.velocity\[2\] must be finite"),
        (("bodies", 0, "omega", 1), "1", r"bodies\[0\]\.omega\[1\] must be a number"),
        (("bodies", 0, "shape", "radius"), -0.1, r"bodies\[0\]\.shape\.radius must be positive"),
        (("bodies", 0, "shape", "size"), [1, 1, 1], r"bodies\[0\]\.shape: unknown key 'size' for a sphere"),
        (("bodies", 0, "mass"), 0.0, r"bodies\[0\]\.mass: a free body needs a finite positive mass"),
        (("bodies", 0, "inertia"), [1.0, 1.0, 3.0], r"bodies\[0\]\.inertia: principal moments must satisfy"),
        (("bodies", 0, "inertia"), [1.0, 0.0, 1.0], r"bodies\[0\]\.inertia\[1\] must be positive"),
        (("bodies", 0, "angle"), 0.0, r"bodies\[0\]: unknown key 'angle'"),
        (("bodies", 1, "mass"), 1.0, r"bodies\[1\]\.mass: the ground .* takes no mass"),
        (("bodies", 0, "shape", "type"), "disk", r"bodies\[0\]\.shape\.type must be one of"),
        (("dimension",), 2, r"dimension must be 3"),
        (("dimension",), KeyError, r"dimension is required"),
        (("e",), 1.5, r"e must be in \[0, 1\]"),
        (("mu_static",), 0.1, r"mu_static must be >= mu"),
        (("bodies",), [CONTRACT_EXAMPLE["bodies"][1]] * 2, r"at most one body may be the ground"),
        (("spin",), 1.0, r"unknown key 'spin'"),
    ],
)
def test_invalid_fields_are_named(path, value, message):
    with pytest.raises(ValueError, match=message):
        s3.scene_from_dict(mutated(path, value))


def test_quaternion_within_tolerance_is_accepted_and_normalised():
    q = (1.0 + 0.5 * s3.QUATERNION_TOLERANCE, 0.0, 0.0, 0.0)
    scene = on_ground(Sphere(0.1), 0.1, orientation=q)
    assert s3.validate_scene(scene) is scene
    np.testing.assert_allclose(s3.rotation_matrix(q), np.eye(3), rtol=0, atol=1e-15)


def test_validate_rejects_a_non_tuple_box_size():
    with pytest.raises(ValueError, match=r"bodies\[0\]\.shape\.size\[1\] must be positive"):
        s3.validate_scene(on_ground(Box((1.0, -1.0, 1.0)), 0.5))


def test_load_scene_names_the_file(tmp_path):
    path = tmp_path / "bad.json"
    path.write_text("{")
    with pytest.raises(ValueError, match=r"bad\.json: not valid JSON"):
        s3.load_scene(path)
    with pytest.raises(ValueError, match=r"must end in \.toml or \.json"):
        s3.load_scene(tmp_path / "scene.yaml")


# ---------------------------------------------------------------------------
# Contact geometry (closed forms derived in each test)
# ---------------------------------------------------------------------------


def test_sphere_on_ground_contact():
    where = s3.contact(s3.scene_from_dict(CONTRACT_EXAMPLE))
    assert (where.index1, where.index2) == (0, 1)
    assert where.point == (0.0, 0.0, 0.0) and where.normal == (0.0, 0.0, 1.0)
    assert where.arm1 == (0.0, 0.0, -0.1) and where.gap == 0.0


def test_cube_on_its_corner():
    """A cube of half side a with its body diagonal vertical touches with the corner
    straight below its centre, sqrt(3) a below it."""
    a = 0.05
    # Turn the body diagonal (-1, -1, -1)/sqrt(3) onto -z: axis (-1, 1, 0)/sqrt(2), angle acos(1/sqrt(3)).
    angle = math.acos(1 / math.sqrt(3))
    s = math.sin(angle / 2) / math.sqrt(2)
    where = s3.contact(
        on_ground(Box((2 * a, 2 * a, 2 * a)), math.sqrt(3) * a, orientation=(math.cos(angle / 2), -s, s, 0.0))
    )
    np.testing.assert_allclose(where.point, (0.3, -0.2, 0.0), rtol=0, atol=1e-15)
    np.testing.assert_allclose(where.arm1, (0.0, 0.0, -math.sqrt(3) * a), rtol=0, atol=1e-15)


@pytest.mark.parametrize("theta", [0.2, 0.7, -1.1])
def test_tilted_cylinder_touches_at_its_lowest_rim_point(theta):
    """Local x turned by theta about y is a = (cos t, 0, -sin t); the lower end's centre
    is c - sign(a_z) L/2 a and its lowest rim point R (sin t, 0, cos t) below it,
    at height c_z - L/2 |sin t| - R cos t."""
    L, R = 0.4, 0.06
    height = L / 2 * abs(math.sin(theta)) + R * math.cos(theta)
    where = s3.contact(on_ground(Cylinder(L, R), height, orientation=about_y(theta)))
    sign = math.copysign(1.0, theta)
    expected_arm = (sign * L / 2 * math.cos(theta) - R * math.sin(theta), 0.0, -height)
    np.testing.assert_allclose(where.arm1, expected_arm, rtol=0, atol=1e-15)
    assert abs(where.gap) < 1e-15


def test_tilted_capsule_touches_below_its_lower_end():
    L, r, theta = 0.4, 0.05, 0.5
    where = s3.contact(on_ground(Capsule(L, r), L / 2 * math.sin(theta) + r, orientation=about_y(theta)))
    np.testing.assert_allclose(where.arm1, (L / 2 * math.cos(theta), 0.0, -(L / 2 * math.sin(theta) + r)), atol=1e-15)


@pytest.mark.parametrize(
    ("shape", "orientation", "message"),
    [
        (Box((0.2, 0.1, 0.1)), (1.0, 0.0, 0.0, 0.0), "box rests on an edge or face"),
        (Box((0.2, 0.1, 0.1)), about_y(0.3), "box rests on an edge or face"),
        (Capsule(0.3, 0.05), (1.0, 0.0, 0.0, 0.0), "capsule lies flat"),
        (Cylinder(0.3, 0.05), (1.0, 0.0, 0.0, 0.0), "cylinder lies on its side"),
        (Cylinder(0.3, 0.05), about_y(math.pi / 2), "cylinder stands on an end face"),
    ],
)
def test_line_and_face_contacts_are_rejected(shape, orientation, message):
    scene = on_ground(shape, 1.0, orientation=orientation)
    with pytest.raises(ValueError, match=rf"bodies\[0\]: the {message}"):
        s3.contact(scene)


def test_gap_and_overlap_limits():
    with pytest.raises(ValueError, match=r"are 0\.001 m apart; they must touch"):
        s3.contact(on_ground(Sphere(0.1), 0.101))
    with pytest.raises(ValueError, match="overlap by 0.001 m"):
        s3.contact(on_ground(Sphere(0.1), 0.099))
    assert s3.contact(on_ground(Sphere(0.1), 0.1 + 0.5 * s3.GAP_TOLERANCE)).gap == pytest.approx(0.5 * s3.GAP_TOLERANCE)


def free(shape: Any, position, orientation=(1.0, 0.0, 0.0, 0.0)) -> Body3D:
    return Body3D(shape, mass=1.0, position=position, orientation=orientation, velocity=(0.0, 0.0, -1.0))


def test_two_spheres_touch_on_the_line_of_centres():
    """Centres 0.3 m apart along (0.6, 0, 0.8), radii 0.1 and 0.2: the point is 0.2 m from the lower centre."""
    scene = Scene3D("pair", (free(Sphere(0.1), (0.18, 0.0, 0.24)), free(Sphere(0.2), (0.0, 0.0, 0.0))), e=0.5, mu=0.3)
    where = s3.contact(scene)
    np.testing.assert_allclose(where.normal, (0.6, 0.0, 0.8), atol=1e-15)
    np.testing.assert_allclose(where.point, (0.12, 0.0, 0.16), atol=1e-15)
    np.testing.assert_allclose(where.arm1, (-0.06, 0.0, -0.08), atol=1e-15)
    assert abs(where.gap) < 1e-15
    apart = Scene3D("pair", (free(Sphere(0.1), (0.3, 0.0, 0.4)), free(Sphere(0.2), (0.0, 0.0, 0.0))), e=0.5, mu=0.3)
    with pytest.raises(ValueError, match=r"are 0\.2 m apart; they must touch"):
        s3.contact(apart)


def test_free_pairs():
    # Crossed capsules, one above the other: the common normal is z; the point midway.
    crossed = Scene3D(
        "x",
        (
            free(Capsule(0.4, 0.05), (0.0, 0.0, 0.1)),
            free(Capsule(0.4, 0.05), (0.0, 0.0, 0.0), (math.sqrt(0.5), 0, 0, math.sqrt(0.5))),
        ),
        0.5,
        0.3,
    )
    where = s3.contact(crossed)
    assert where.normal == (0.0, 0.0, 1.0)
    np.testing.assert_allclose(where.point, (0.0, 0.0, 0.05), atol=1e-15)
    # A sphere over a box face.
    on_box = Scene3D(
        "b", (free(Sphere(0.1), (0.01, 0.02, 0.15)), free(Box((0.2, 0.2, 0.1)), (0.0, 0.0, 0.0))), 0.5, 0.3
    )
    where = s3.contact(on_box)
    np.testing.assert_allclose(where.point, (0.01, 0.02, 0.05), atol=1e-15)
    np.testing.assert_allclose(where.arm2, (0.01, 0.02, 0.05), atol=1e-15)
    parallel = Scene3D(
        "p", (free(Capsule(0.4, 0.05), (0.0, 0.0, 0.1)), free(Capsule(0.4, 0.05), (0.1, 0.0, 0.0))), 0.5, 0.3
    )
    with pytest.raises(ValueError, match="line contact"):
        s3.contact(parallel)
    boxes = Scene3D(
        "bb", (free(Box((0.1, 0.1, 0.1)), (0.0, 0.0, 0.1)), free(Box((0.1, 0.1, 0.1)), (0.0, 0.0, 0.0))), 0.5, 0.3
    )
    with pytest.raises(ValueError, match="a box and a box is not supported"):
        s3.contact(boxes)


# ---------------------------------------------------------------------------
# Inertia, W and impulses
# ---------------------------------------------------------------------------


def test_sphere_on_ground_W_is_the_two_sevenths_rule():
    """a = (0, 0, -r), J = 2/5 m r**2: W = 1/m + (r**2/J) (I - zz) = diag(7/2, 7/2, 1)/m."""
    scene = on_ground(Sphere(0.1), 0.1)
    W = s3.inverse_inertia(scene, s3.contact(scene))
    np.testing.assert_allclose(W, np.diag([3.5, 3.5, 1.0]) / 2.0, rtol=1e-15, atol=1e-15)


def test_capsule_inertia_against_slice_integration():
    """I_yy of a solid capsule = sum over slices along x of dm (x**2 + rho(x)**2/4), rho the slice radius."""
    from scipy.integrate import quad

    L, r, m = 0.4, 0.07, 1.3

    def rho(x: float) -> float:
        return r if abs(x) <= L / 2 else math.sqrt(max(r * r - (abs(x) - L / 2) ** 2, 0.0))

    volume = math.pi * r * r * L + 4 / 3 * math.pi * r**3
    density = m / volume
    ends = (-L / 2 - r, -L / 2, L / 2, L / 2 + r)
    across = sum(
        quad(lambda x: density * math.pi * rho(x) ** 2 * (x * x + rho(x) ** 2 / 4), a, b, epsabs=0, epsrel=1e-13)[0]
        for a, b in itertools.pairwise(ends)
    )
    axial = sum(
        quad(lambda x: density * math.pi * rho(x) ** 4 / 2, a, b, epsabs=0, epsrel=1e-13)[0]
        for a, b in itertools.pairwise(ends)
    )
    ixx, iyy, izz = s3.principal_inertia(Body3D(Capsule(L, r), mass=m))
    assert ixx == pytest.approx(axial, rel=1e-12) and iyy == izz == pytest.approx(across, rel=1e-12)


def random_scene(rng: np.random.Generator) -> Scene3D:
    q = rng.normal(size=4)
    q /= np.linalg.norm(q)
    body = Body3D(
        Box((0.2, 0.15, 0.1)),
        mass=1.7,
        position=(0.0, 0.0, 0.0),
        orientation=tuple(q),
        velocity=tuple(rng.normal(size=3)),
        omega=tuple(rng.normal(size=3)),
        inertia=(0.01, 0.013, 0.016),
    )
    return Scene3D("random", (Body3D(Ground()), s3.placed_on_ground(body, 0.1, 0.2)), e=0.5, mu=0.3)


def test_placed_on_ground_touches_at_one_point():
    """The cube on its corner (above): the centre ends sqrt(3) a over the given (x, y)."""
    a, angle = 0.05, math.acos(1 / math.sqrt(3))
    s = math.sin(angle / 2) / math.sqrt(2)
    cube = Body3D(Box((2 * a, 2 * a, 2 * a)), mass=1.0, orientation=(math.cos(angle / 2), -s, s, 0.0))
    placed = s3.placed_on_ground(cube, 0.3, -0.4)
    np.testing.assert_allclose(placed.position, (0.3, -0.4, math.sqrt(3) * a), rtol=0, atol=1e-15)
    with pytest.raises(ValueError, match="rests on an edge or face"):
        s3.placed_on_ground(Body3D(Box((0.1, 0.1, 0.1)), mass=1.0))
    with pytest.raises(ValueError, match="the ground cannot be placed"):
        s3.placed_on_ground(Body3D(Ground()))


@pytest.mark.parametrize("seed", range(5))
def test_W_predicts_the_velocity_change_of_apply_impulse(seed):
    rng = np.random.default_rng(seed)
    scene = random_scene(rng)
    where = s3.contact(scene)
    assert (where.index1, where.index2) == (1, 0)
    W = s3.inverse_inertia(scene, where)
    assert np.all(np.linalg.eigvalsh(W) > 0) and np.array_equal(W, W.T)
    impulse = rng.normal(size=3)
    states = s3.apply_impulse(scene, where, impulse)
    after = replace_states(scene, states)
    change = s3.contact_velocity(after, where) - s3.contact_velocity(scene, where)
    np.testing.assert_allclose(change, W @ impulse, rtol=0, atol=1e-13 * np.abs(W).max() * np.abs(impulse).max())


def replace_states(scene: Scene3D, states) -> Scene3D:
    bodies = tuple(
        body
        if body.is_ground
        else Body3D(body.shape, body.mass, body.position, body.orientation, s.velocity, s.omega, body.inertia)
        for body, s in zip(scene.bodies, states)
    )
    return Scene3D(scene.name, bodies, scene.e, scene.mu)  # type: ignore[arg-type]


def test_kinetic_energy_of_a_spinning_sphere():
    """1/2 m |v|**2 + 1/2 (2/5 m r**2) |w|**2 with m = 1, r = 0.1."""
    scene = s3.scene_from_dict(CONTRACT_EXAMPLE)
    expected = 0.5 * (1 + 0.25 + 4) + 0.5 * 0.004 * (9 + 1 + 25)
    assert s3.kinetic_energy(scene) == pytest.approx(expected, rel=1e-15)


# ---------------------------------------------------------------------------
# Rotation about the contact normal
# ---------------------------------------------------------------------------


@pytest.mark.parametrize("seed", range(3))
def test_rotation_about_the_normal_turns_everything_with_it(seed):
    rng = np.random.default_rng(seed)
    scene = random_scene(rng)
    angle = float(rng.uniform(-math.pi, math.pi))
    turned = s3.rotated_about_normal(scene, angle)
    before, after = s3.contact(scene), s3.contact(turned)
    c, s = math.cos(angle), math.sin(angle)
    Rz = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])  # the ground's normal is +z
    np.testing.assert_allclose(after.point, before.point, atol=1e-15)
    assert after.normal == before.normal
    np.testing.assert_allclose(after.arm1, Rz @ before.arm1, atol=1e-15)
    W0, W1 = s3.inverse_inertia(scene, before), s3.inverse_inertia(turned, after)
    np.testing.assert_allclose(W1, Rz @ W0 @ Rz.T, rtol=0, atol=1e-13 * np.abs(W0).max())
    np.testing.assert_allclose(s3.contact_velocity(turned, after), Rz @ s3.contact_velocity(scene, before), atol=1e-14)
    assert s3.kinetic_energy(turned) == pytest.approx(s3.kinetic_energy(scene), rel=1e-14)


def test_rotation_back_and_forth_and_of_a_free_pair():
    rng = np.random.default_rng(7)
    base = random_scene(rng)
    back = s3.rotated_about_normal(s3.rotated_about_normal(base, 1.0), -1.0)
    for a, b in zip(base.bodies[1:], back.bodies[1:]):
        np.testing.assert_allclose(a.position, b.position, atol=1e-15)
        np.testing.assert_allclose(abs(np.dot(a.orientation, b.orientation)), 1.0, atol=1e-15)
        np.testing.assert_allclose(a.velocity, b.velocity, atol=1e-14)
    pair = Scene3D("pair", (free(Sphere(0.1), (0.18, 0.0, 0.24)), free(Sphere(0.2), (0.0, 0.0, 0.0))), e=0.5, mu=0.3)
    turned = s3.rotated_about_normal(pair, 0.8)
    np.testing.assert_allclose(s3.contact(turned).point, s3.contact(pair).point, atol=1e-15)
    n = np.array([0.6, 0.0, 0.8])
    assert np.dot(turned.bodies[0].velocity, n) == pytest.approx(np.dot(pair.bodies[0].velocity, n), abs=1e-15)
    assert not np.allclose(turned.bodies[0].velocity, pair.bodies[0].velocity)  # the tangential part turned
    with pytest.raises(ValueError, match="apart; they must touch"):
        s3.rotated_about_normal(on_ground(Sphere(0.1), 0.2), 0.5)


def test_tangent_basis_is_right_handed():
    for normal in ((0.0, 0.0, 1.0), (0.6, 0.0, 0.8), (1.0, 0.0, 0.0)):
        t1, t2 = s3.tangent_basis(normal)
        np.testing.assert_allclose(np.cross(t1, t2), normal, atol=1e-15)
    t1, t2 = s3.tangent_basis((0.0, 0.0, 1.0))
    assert tuple(t1) == (1.0, 0.0, 0.0) and tuple(t2) == (0.0, 1.0, 0.0)
