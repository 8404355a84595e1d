"""`impactbench solve SCENE3D` and the 3-D figure."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from impactbench import scene3d as s3
from impactbench import spatial as sp
from impactbench.cli import main
from impactbench.spatial_diagram import draw_spatial

from .spatial_examples import CONTRACT_EXAMPLE


def test_solve_prints_the_contract_json(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "sphere.json"
    path.write_text(json.dumps(CONTRACT_EXAMPLE))
    svg = tmp_path / "figures" / "sphere.svg"
    assert main(["solve", str(path), "--law", "stronge", "--diagram", str(svg)]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["scene"] == "sphere-spin"
    truth = out["truth"]
    assert truth["regime"] == "sticking" and truth["law"] == "stronge" and truth["contact"] == [0.0, 0.0, 0.0]
    expected = sp.solve_scene(s3.scene_from_dict(CONTRACT_EXAMPLE), law="stronge")
    assert truth["impulse"] == list(expected.impulse)
    assert out["bodies"][0] == {"velocity": list(expected.bodies[0].velocity), "omega": list(expected.bodies[0].omega)}
    assert out["bodies"][1] == {"velocity": [0.0, 0.0, 0.0], "omega": [0.0, 0.0, 0.0]}
    assert svg.read_text().lstrip().startswith("<?xml")


def test_solve_names_bad_3d_input(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bad = json.loads(json.dumps(CONTRACT_EXAMPLE))
    bad["bodies"][0]["orientation"] = [1.0, 0.1, 0.0, 0.0]
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(bad))
    assert main(["solve", str(path)]) == 2
    assert "bodies[0].orientation must be a unit quaternion" in capsys.readouterr().err
    path.write_text(json.dumps(CONTRACT_EXAMPLE))
    assert main(["solve", str(path), "--law", "newton-lcp"]) == 2
    assert "--law: a 3-D scene is solved under" in capsys.readouterr().err


def test_figure_draws_the_impulse_path_and_the_hodograph() -> None:
    out = sp.solve_scene(s3.scene_from_dict(CONTRACT_EXAMPLE))
    figure = draw_spatial(out.solution, mu=0.3)
    left, right = figure.axes
    hodograph = right.lines[0].get_xydata()
    np.testing.assert_array_equal(hodograph, out.solution.path[:, 3:5])
    normal = left.lines[0].get_xydata()[:, 1]
    np.testing.assert_array_equal(normal, out.solution.path[:, 0])
    assert "sticking" in right.get_title()
