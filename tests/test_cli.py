"""The command line, run in-process through ``impactbench.cli.main``."""

from __future__ import annotations

import io
import json
import sys
from pathlib import Path

import pytest

from impactbench.cli import main
from impactbench.engines import engine_names

IMPACT = {
    "body1": {"mass": 2.0, "k": 0.3, "x": 0.1, "y": 0.5, "u": 1.0, "v": -2.0, "omega": 0.0},
    "body2": {"fixed": True},
    "e": 0.5,
    "mu": 0.3,
}


def test_solve_reads_a_file_and_prints_the_outcome(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "impact.json"
    path.write_text(json.dumps(IMPACT))
    assert main(["solve", str(path)]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["regime"] in ("sliding", "sticking", "reversal")
    assert out["path"][0] == [0.0, 0.0]
    # Poisson's definition (seed): I_N at the end is (1+e) x I_N at maximum compression.
    assert out["I_N"] == pytest.approx(1.5 * out["compression"][1], rel=1e-14)


def test_solve_reads_stdin_and_takes_a_law(monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.setattr(sys, "stdin", io.StringIO(json.dumps(IMPACT)))
    assert main(["solve", "-", "--law", "newton"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["law"] == "newton"
    assert out["C_end"] == pytest.approx(-0.5 * out["C0"], rel=1e-13)  # Newton: C_end = -e C0


def test_bad_input_exits_2_with_the_field_named(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "impact.json"
    path.write_text(json.dumps({**IMPACT, "e": 2.0}))
    assert main(["solve", str(path)]) == 2
    assert "e must be in [0, 1]" in capsys.readouterr().err
    path.write_text("{not json")
    assert main(["solve", str(path)]) == 2
    assert "not valid JSON" in capsys.readouterr().err
    assert main(["solve", str(tmp_path / "missing.json")]) == 2


def test_compare_json_from_the_console_command_is_pure_json() -> None:
    """The console command routes C libraries' stdout (PyBullet's build banner,
    written at exit) to stderr, so ``--json`` output parses whole; the object
    has the contract's shape."""
    import subprocess

    done = subprocess.run(
        [
            sys.executable,
            "-c",
            "import sys; from impactbench.cli import main; sys.exit(main())",
            "compare",
            "rod-40deg-reversal",
            "--json",
        ],
        capture_output=True,
        text=True,
        timeout=120,
        check=True,
    )
    result = json.loads(done.stdout)
    assert set(result) >= {"scene", "truth", "engines"}
    assert set(result["engines"]) == set(engine_names())
    for entry in result["engines"].values():
        if "error" not in entry:
            assert len(entry["bodies"]) == 2
            assert entry["bodies"][1] == {"u": 0.0, "v": 0.0, "omega": 0.0}  # the ground, at rest
            assert entry["steps"] >= 1 and entry["wall_s"] > 0


def test_compare_table_names_each_engine(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["compare", "disk-oblique-slide", "--engines", "pymunk", "--preset", "accurate"]) == 0
    text = capsys.readouterr().out
    assert "pymunk" in text and "Routh-Poisson sliding" in text


def test_compare_unknown_scenario_exits_2(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["compare", "rod-drop-41deg", "--engines", "pymunk"]) == 2
    assert "close names" in capsys.readouterr().err


def test_solve_draws_the_diagram(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "impact.json"
    path.write_text(json.dumps(IMPACT))
    svg = tmp_path / "out.svg"
    assert main(["solve", str(path), "--diagram", str(svg)]) == 0
    capsys.readouterr()
    text = svg.read_text()
    assert text.lstrip().startswith("<?xml") and "no-sliding-line" in text
    assert main(["solve", str(path), "--diagram", str(tmp_path / "out.gif")]) == 2
    assert ".gif" in capsys.readouterr().err


def test_solve_takes_a_scene_and_answers_in_world_velocities(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """A disk (k^2 = r^2/2) skidding at 1 m/s onto the ground at 1 m/s, mu = 0.5,
    e = 0.5: u/|v| = 1 < mu (1+e)(1 + r^2/k^2) = 2.25, so it ends rolling at
    u' = 2/3 u with v' = e|v| (the closed form of tests/test_routh.py)."""
    scene = {
        "name": "disk-skid",
        "bodies": [
            {"shape": {"type": "disk", "radius": 0.1}, "mass": 1.0, "position": [0.0, 0.1], "velocity": [1.0, -1.0]},
            {"shape": {"type": "ground"}},
        ],
        "e": 0.5,
        "mu": 0.5,
    }
    path = tmp_path / "scene.json"
    path.write_text(json.dumps(scene))
    assert main(["solve", str(path)]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["scene"] == "disk-skid" and out["truth"]["regime"] == "sticking"
    assert out["bodies"][0]["u"] == pytest.approx(2.0 / 3.0, rel=1e-14)
    assert out["bodies"][0]["v"] == pytest.approx(0.5, rel=1e-14)
    assert out["bodies"][1] == {"u": 0.0, "v": 0.0, "omega": 0.0}
