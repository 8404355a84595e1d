"""The command line, run in-process through ``impactbench.cli.main``."""

from __future__ import annotations

import argparse
import importlib.metadata
import io
import json
import math
import os
import subprocess
import sys
import types
from pathlib import Path
from typing import Any

import pytest

from impactbench import cli
from impactbench.cli import _parser, main
from impactbench.commands import print_json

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
    assert set(result["engines"]) == {"pymunk", "pybullet", "mujoco"}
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


# ---------------------------------------------------------------------------
# Input formats, frames and units
# ---------------------------------------------------------------------------

IMPACT_TOML = """
e = 0.5
mu = 0.3
[body1]
mass = 2.0
k = 0.3
x = 0.1
y = 0.5
u = 1.0
v = -2.0
omega = 0.0
[body2]
fixed = true
"""

SCENE_TOML = """
name = "rod-on-ground"
e = 0.5
mu = 0.3
[[bodies]]
shape = { type = "rod", length = 1.0, thickness = 0.02 }
mass = 1.0
position = [0.383022221559489, 0.33139380484326963]
angle = 0.6981317007977318
velocity = [0.5, -2.0]
omega = 1.0
[[bodies]]
shape = { type = "ground" }
"""


def test_solve_takes_toml_like_json(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    """The same impact as TOML file, as TOML on stdin and as JSON gives the same outcome."""
    (tmp_path / "impact.toml").write_text(IMPACT_TOML)
    (tmp_path / "impact.json").write_text(json.dumps(IMPACT))
    assert main(["solve", str(tmp_path / "impact.toml")]) == 0
    from_toml = json.loads(capsys.readouterr().out)
    monkeypatch.setattr(sys, "stdin", io.StringIO(IMPACT_TOML))
    assert main(["solve", "-", "--json"]) == 0
    from_stdin = json.loads(capsys.readouterr().out)
    assert main(["solve", str(tmp_path / "impact.json")]) == 0
    from_json = json.loads(capsys.readouterr().out)
    assert from_toml == from_json == from_stdin
    (tmp_path / "bad.toml").write_text("e = ")
    assert main(["solve", str(tmp_path / "bad.toml")]) == 2
    assert "not valid TOML" in capsys.readouterr().err
    monkeypatch.setattr(sys, "stdin", io.StringIO("e = "))
    assert main(["solve", "-"]) == 2
    assert "not valid JSON" in (err := capsys.readouterr().err) and "nor TOML" in err


def test_scene_answer_names_its_frames_and_units(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """``truth.body1`` is in the contact frame, ``bodies[]`` in the world frame: the
    world velocity is the contact one rotated by the printed tangent and normal
    (u_w = u t + v n), and the contact normal of a rod on the ground is +y."""
    (tmp_path / "scene.toml").write_text(SCENE_TOML)
    assert main(["solve", str(tmp_path / "scene.toml")]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["frames"]["truth"].startswith("contact frame")
    assert out["frames"]["bodies"].startswith("world frame")
    assert out["units"]["u"] == "m/s" and out["units"]["I_N"] == "N s" and out["units"]["energy_loss"] == "J"
    assert out["contact"]["normal"] == [0.0, 1.0] and out["contact"]["body1"] == 0
    (tx, ty), (nx, ny) = out["contact"]["tangent"], out["contact"]["normal"]
    c = out["truth"]["body1"]
    w = out["bodies"][0]
    assert w["u"] == pytest.approx(c["u"] * tx + c["v"] * nx, rel=1e-15, abs=1e-15)
    assert w["v"] == pytest.approx(c["u"] * ty + c["v"] * ny, rel=1e-15, abs=1e-15)
    assert w["omega"] == c["omega"]


def test_impact_answer_says_it_is_in_the_contact_frame(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    (tmp_path / "impact.json").write_text(json.dumps(IMPACT))
    assert main(["solve", str(tmp_path / "impact.json")]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["frame"].startswith("contact frame") and out["units"]["omega"].startswith("rad/s")


# ---------------------------------------------------------------------------
# Options, help, version, exit codes
# ---------------------------------------------------------------------------


def _subparsers() -> dict[str, argparse.ArgumentParser]:
    parser = _parser()
    (action,) = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    return dict(action.choices)


def test_every_option_has_help_with_its_default() -> None:
    """Every argument of every sub-command has help text; an option with a default
    (not None or False) shows it in ``--help``."""
    problems = []
    for name, sub in _subparsers().items():
        text = " ".join(sub.format_help().split())
        for action in sub._actions:
            if isinstance(action, argparse._HelpAction):
                continue
            if not action.help:
                problems.append(f"impactbench {name} {action.dest}: no help text")
            elif (
                action.option_strings
                and action.default not in (None, False, ())
                and (f"default: {action.default}" not in text)
            ):
                problems.append(f"impactbench {name} {action.dest}: help does not show the default")
    assert not problems, "\n".join(problems)


def test_serve_help_says_where_it_listens(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as done:
        main(["serve", "--help"])
    assert done.value.code == 0
    text = " ".join(capsys.readouterr().out.split())
    assert "(default: 127.0.0.1)" in text and "(default: 8000)" in text


def test_version_is_the_installed_one(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as done:
        main(["--version"])
    assert done.value.code == 0
    assert capsys.readouterr().out.strip() == f"impactbench {importlib.metadata.version('impactbench')}"


@pytest.mark.parametrize(
    ("engines", "message"),
    [
        ("", "no engine given"),
        (" ", "no engine given"),
        ("pymunk,,mujoco", "empty engine name at position 2 of 'pymunk,,mujoco'"),
        ("pymunk,", "empty engine name at position 2"),
        ("pymunk,pymunk", "engine 'pymunk' is given twice"),
    ],
)
def test_bad_engine_lists_are_refused_by_name(engines: str, message: str, capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as done:
        main(["compare", "disk-oblique-slide", "--engines", engines])
    assert done.value.code == 2
    assert f"argument --engines: {message}" in capsys.readouterr().err


def test_unknown_engine_exits_2_naming_it(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["compare", "disk-oblique-slide", "--engines", "pymunk-x"]) == 2
    assert "pymunk-x" in capsys.readouterr().err


def test_diagram_folder_is_made_and_a_bad_suffix_fails_before_solving(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "impact.json"
    path.write_text(json.dumps(IMPACT))
    target = tmp_path / "new" / "folder" / "fig.svg"
    assert main(["solve", str(path), "--diagram", str(target)]) == 0
    capsys.readouterr()
    assert "impulse-path" in target.read_text()
    # The input does not exist: the suffix is reported, so it was checked first.
    assert main(["solve", str(tmp_path / "missing.json"), "--diagram", str(tmp_path / "fig.pdf")]) == 2
    err = capsys.readouterr().err
    assert "--diagram" in err and ".svg or .png" in err and "missing" not in err


def test_a_registered_command_module_runs_and_reports_failure_with_1(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    """A sub-command is a module with ``add_commands``, listed in ``COMMANDS``; a
    CommandFailure is exit 1, a non-finite number in JSON output is one."""
    module = types.ModuleType("fake_command")

    def run(args: argparse.Namespace) -> int:
        print_json({"rows": [{"x": 1.0}, {"x": math.nan}]})
        return 0

    def add_commands(commands: Any) -> None:
        parser = commands.add_parser("fake", help="a command of the test")
        parser.add_argument("--n", type=int, default=3, help="a number")
        parser.set_defaults(run=run)

    module.add_commands = add_commands  # type: ignore[attr-defined]
    monkeypatch.setitem(sys.modules, "fake_command", module)
    monkeypatch.setattr(cli, "COMMANDS", (*cli.COMMANDS, "fake_command"))
    assert "(default: 3)" in _subparsers()["fake"].format_help()
    assert main(["fake"]) == 1
    assert "rows[1].x = nan: not representable in JSON" in capsys.readouterr().err


def test_piping_into_head_ends_quietly() -> None:
    """A reader that has gone (``| head``) ends the command with status 0 and
    nothing on stderr; before, Python printed a BrokenPipeError."""
    read, write = os.pipe()
    os.close(read)
    try:
        done = subprocess.run(
            [sys.executable, "-c", "import sys; from impactbench.cli import main; sys.exit(main())", "scenarios"],
            stdout=write,
            stderr=subprocess.PIPE,
            text=True,
            timeout=120,
        )
    finally:
        os.close(write)
    assert (done.returncode, done.stderr) == (0, "")


# ---------------------------------------------------------------------------
# impactbench scenarios
# ---------------------------------------------------------------------------


def test_scenarios_lists_every_scenario_with_its_routh_regime(capsys: pytest.CaptureFixture[str]) -> None:
    from impactbench.registry import default_registry
    from impactbench.scene import analytic

    assert main(["scenarios", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    registry = default_registry()
    assert [row["name"] for row in out["scenarios"]] == list(registry.names())
    assert out["count"] == len(registry)
    for row in out["scenarios"]:
        scene = registry.scenario(row["name"])
        outcome = analytic(scene).outcome
        assert (row["regime"], row["diagram"], row["tags"]) == (outcome.regime, outcome.diagram, list(scene.tags))
        assert row["family"] == registry.family(row["name"])
    assert main(["scenarios"]) == 0
    table = capsys.readouterr().out.splitlines()
    assert len(table) == 1 + len(registry)
    assert table[0].split()[:2] == ["name", "regime"]


def test_scenarios_filters_by_tags(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["scenarios", "--tags", "reversal,rod", "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)["scenarios"]
    assert rows and all({"reversal", "rod"} <= set(row["tags"]) for row in rows)
    assert main(["scenarios", "--tags", "revresal"]) == 2
    assert "unknown tag 'revresal'" in capsys.readouterr().err


def test_bench_json_prints_the_rows_it_wrote(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """``bench --json``: one JSON object on stdout holding the rows of the files
    written, the human summary on stderr."""
    assert main(["bench", "--quick", "--json", "--out", str(tmp_path)]) == 0
    captured = capsys.readouterr()
    out = json.loads(captured.out)
    assert out["solver"] == json.loads((tmp_path / "solver.json").read_text())
    assert out["engines"] == json.loads((tmp_path / "engines.json").read_text())
    assert Path(out["dashboard"]).exists()
    assert "vs Routh-Poisson (physics)" in captured.err
