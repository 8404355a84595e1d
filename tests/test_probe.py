"""The rotation probe: the exact answer only turns, an anisotropic friction cone does not."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from impactbench import scene3d as s3
from impactbench.cli import main
from impactbench.compare3d import compare3d, replay_named
from impactbench.engine3d import PLANAR
from impactbench.probe import probe, turned_back

from .engines.scenes3d import SPHERE_MASS, box_corner, sliding_sphere, two_spheres

ROUNDING = 1e-13
"""Bound on the exact solver's spread, over C0: the closed form and the turn cost a
few ulps (measured 2.3e-16 for the sphere); the box corner is integrated with DOP853
at rtol 1e-13 (measured 1.2e-14)."""


@pytest.mark.parametrize("scene", [sliding_sphere(), box_corner()], ids=["sphere", "box-corner"])
def test_the_exact_answer_only_turns(scene):
    result = probe(scene, [], angles=(0.0, 15.0, 30.0, 45.0, 90.0, -60.0))
    assert result.truth_per_angle[0] == 0.0
    assert result.truth_spread < ROUNDING


def test_turning_back_undoes_the_turn():
    scene = box_corner()
    turned = s3.rotated_about_normal(scene, math.radians(37.0))
    back = turned_back([s3.State3D(b.velocity, b.omega) for b in turned.bodies], (0.0, 0.0, 1.0), 37.0)
    for original, state in zip(scene.bodies, back):
        assert state.velocity == pytest.approx(original.velocity, abs=1e-15)
        assert state.omega == pytest.approx(original.omega, abs=1e-15)


def test_box_friction_shows_its_spread():
    """PyBullet without cone friction (preset ``accurate``) on the sliding sphere
    (tests/engines/scenes3d.py): at 0 degrees the sphere slides with friction
    mu I_N = 0.45 N s; at 45 degrees the box allows sqrt(2) * 0.45 > 2/3.5 N s, so
    friction stops the slip at 2/3.5 = 0.5714 N s. The turned-back answers differ
    by dP = 0.1214 N s along the slip: |dv| = dP/m and the spin error as a speed
    sqrt(I/m) dP r / I = dP / (sqrt(0.4) m) = 0.19200 (C0 = 1 m/s), the larger.
    Threshold: that closed form, to 1e-6 (the engine's iterative solve)."""
    dP = 2.0 / 3.5 - 0.45
    expected = dP / (math.sqrt(0.4) * SPHERE_MASS)
    result = probe(sliding_sphere(), ["pybullet:accurate", "pybullet:accurate-cone-friction"])
    box, cone = result.engines["pybullet:accurate"], result.engines["pybullet:accurate-cone-friction"]
    assert box.spread == pytest.approx(expected, rel=1e-6)
    assert box.per_angle[-1] == box.spread  # the diagonal is the worst
    assert cone.spread < ROUNDING


def test_elliptic_cone_spreads_less_than_the_pyramid():
    """MuJoCo's pyramid gives mu/sqrt(2) on its diagonals (tests/engines/test_3d_mujoco.py):
    the friction impulse falls by at least mu I_N (1 - 1/sqrt(2)) between 0 and 45
    degrees, a spin error of 1.58 times that over C0, 0.2 with the exact I_N = 1.5 N s.
    The threshold takes half of it (the soft contact's I_N is 1.26-1.85 N s,
    measured); the elliptic cone stays at rounding."""
    threshold = 0.5 * 0.3 * 1.5 * (1.0 - 1.0 / math.sqrt(2.0)) / math.sqrt(0.4)
    labels = ["mujoco:default", "mujoco:default-elliptic", "mujoco:accurate-pyramidal", "mujoco:accurate"]
    result = probe(sliding_sphere(), labels)
    spreads = {label: result.engines[label].spread for label in labels}
    assert spreads["mujoco:default"] > threshold
    assert spreads["mujoco:accurate-pyramidal"] > threshold
    assert spreads["mujoco:default-elliptic"] < ROUNDING
    assert spreads["mujoco:accurate"] < ROUNDING


def test_the_pyramid_spreads_on_a_box_corner_too():
    """On the general impact (a box corner, slip out of every symmetry plane) the
    elliptic cone keeps the spread at rounding (measured 3e-16) and the pyramid does
    not (measured 0.075, default preset)."""
    result = probe(box_corner(), ["mujoco:default", "mujoco:default-elliptic"])
    assert result.engines["mujoco:default-elliptic"].spread < ROUNDING
    assert result.engines["mujoco:default"].spread > 100 * result.engines["mujoco:default-elliptic"].spread


def test_planar_engines_answer_planar_engine():
    assert replay_named("pymunk", sliding_sphere()).error == PLANAR
    result = probe(sliding_sphere(), ["pymunk"])
    assert result.to_dict()["engines"]["pymunk"] == {"error": PLANAR}
    comparison = compare3d(sliding_sphere(), ["pymunk", "mujoco"]).to_dict()
    assert comparison["engines"]["pymunk"] == {"error": PLANAR}
    assert set(comparison["engines"]["mujoco"]["bodies"][0]) == {"velocity", "omega"}


def test_angles_must_be_two_or_more():
    with pytest.raises(ValueError, match="angles"):
        probe(sliding_sphere(), ["mujoco"], angles=(0.0,))


def _scene_file(tmp_path: Path) -> Path:
    path = tmp_path / "sphere.json"
    path.write_text(json.dumps(s3.scene_to_dict(sliding_sphere())))
    return path


def test_probe_command_prints_the_contract_object(tmp_path, capsys):
    path = _scene_file(tmp_path)
    assert main(["probe", str(path), "--angles", "0,45", "--engines", "pymunk,pybullet:accurate", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["angles"] == [0.0, 45.0]
    assert out["truth_spread"] < ROUNDING
    assert out["engines"]["pymunk"] == {"error": PLANAR}
    assert set(out["engines"]["pybullet:accurate"]) == {"spread", "per_angle"}
    assert len(out["engines"]["pybullet:accurate"]["per_angle"]) == 2


def test_probe_command_refuses_a_planar_scene_and_bad_angles(tmp_path, capsys):
    planar = tmp_path / "planar.json"
    planar.write_text(json.dumps({"name": "x", "bodies": [], "e": 0.5, "mu": 0.3}))
    assert main(["probe", str(planar), "--json"]) == 2
    assert "not a 3-D scene" in capsys.readouterr().err
    with pytest.raises(SystemExit) as usage:
        main(["probe", str(_scene_file(tmp_path)), "--angles", "0"])
    assert usage.value.code == 2


def test_compare_takes_a_3d_scene(tmp_path, capsys):
    path = _scene_file(tmp_path)
    assert main(["compare", str(path), "--engines", "pymunk,mujoco,pybullet", "--preset", "accurate", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["truth"]["regime"] == "sliding"
    assert out["engines"]["pymunk"] == {"error": PLANAR}
    assert out["engines"]["pybullet"]["errors"]["velocity"] < 1e-9  # the closed form, tests/engines/test_3d_pybullet.py
    assert out["engines"]["mujoco"]["bodies"][1] == {"velocity": [0.0, 0.0, 0.0], "omega": [0.0, 0.0, 0.0]}


def test_the_documented_spreads_are_a_fresh_measurement():
    """docs/spatial-engines.md's table is what ``make spreads`` measures now."""
    import importlib.util

    path = Path(__file__).resolve().parents[1] / "docs" / "spatial" / "spreads.py"
    spec = importlib.util.spec_from_file_location("spreads", path)
    assert spec is not None and spec.loader is not None
    spreads = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(spreads)
    assert spreads.main(["--check"]) == 0, "run `make spreads` and commit docs/spatial-engines.md"


@pytest.mark.parametrize(("label", "bound"), [("pybullet:accurate-cone-friction", 1e-12), ("mujoco:accurate", 5e-7)])
def test_two_free_spheres_replay_to_the_exact_answer(label, bound):
    """Two free spinning spheres whose contact sticks (tests/engines/scenes3d.py): the
    accurate presets land on the spatial solver's answer, both bodies moving. Bounds:
    PyBullet's exact one-step solve (measured 1.5e-16, bound at 1e-12 for rounding
    across platforms); MuJoCo's recorded planar sticking bound 5e-7 (the adapter's
    ACCURACY, measured 1.0e-7 here)."""
    comparison = compare3d(two_spheres(), [label]).to_dict()
    assert comparison["truth"]["regime"] == "sticking"
    assert comparison["engines"][label]["errors"]["velocity"] < bound
