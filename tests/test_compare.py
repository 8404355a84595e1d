"""compare(): a typed Comparison whose to_dict() is the ``compare --json`` object; ``--settings``."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from impactbench.cli import main
from impactbench.compare import Comparison, EngineResult, compare, load_settings
from impactbench.engines import Settings
from impactbench.registry import scenario


def test_compare_returns_typed_results() -> None:
    result = compare(scenario("rod-drop-60deg"), engines=["pymunk"], preset="accurate")
    assert isinstance(result, Comparison)
    entry = result.engines["pymunk"]
    assert isinstance(entry, EngineResult) and entry.ok and entry.settings is not None
    assert entry.settings.preset == "accurate"
    assert entry.physics is not None and entry.model is not None
    assert entry.model.velocity < 1e-6  # pymunk's accurate preset matches its own one-step model
    assert entry.metrics()["model_velocity"] == entry.model.velocity


def test_to_dict_is_the_contract_object() -> None:
    data = compare(scenario("disk-disk-oblique-stick"), engines=["pymunk"]).to_dict()
    assert set(data) == {"scene", "truth", "model", "engines"}
    assert data["scene"]["name"] == "disk-disk-oblique-stick"
    entry = data["engines"]["pymunk"]
    assert {"bodies", "errors", "regime", "steps", "wall_s", "version", "settings"} <= set(entry)
    assert set(entry["errors"]) == {"physics", "model"} and len(entry["bodies"]) == 2
    json.dumps(data)  # JSON-ready as it is


def test_an_engine_that_fails_has_an_error_entry(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("IMPACTBENCH_ENGINES", "ghost=no_such_module_anywhere:Engine")
    result = compare(scenario("rod-drop-60deg"), engines=["ghost"])
    assert result.engines["ghost"].category == "unsupported"
    assert "error" in result.to_dict()["engines"]["ghost"]


def test_load_settings_from_json_or_file(tmp_path: Path) -> None:
    text = '{"pymunk": {"dt": 0.0005, "iterations": 20, "params": {"collision_slop": 0.0}}}'
    from_text = load_settings(text)
    path = tmp_path / "settings.json"
    path.write_text(text)
    assert load_settings(str(path)) == from_text
    assert from_text["pymunk"] == Settings(dt=5e-4, iterations=20, params={"collision_slop": 0.0}, preset="custom")
    with pytest.raises(ValueError, match=r"--settings.pymunk"):
        load_settings('{"pymunk": {"step": 1}}')


def test_compare_cli_takes_settings(capsys: pytest.CaptureFixture[str]) -> None:
    settings = '{"pymunk": {"dt": 0.0005, "iterations": 20}}'
    assert main(["compare", "rod-drop-60deg", "--engines", "pymunk", "--settings", settings, "--json"]) == 0
    entry = json.loads(capsys.readouterr().out)["engines"]["pymunk"]
    assert entry["settings"]["dt"] == 5e-4 and entry["settings"]["iterations"] == 20
    assert entry["settings"]["preset"] == "custom"


@pytest.mark.parametrize("speed", [1e-30, 1e30])
def test_the_table_reads_well_at_any_speed(speed: float) -> None:
    """Velocities of 1e-30 and 1e30 m/s print in six significant digits, not as fixed-point strings."""
    from dataclasses import replace

    from impactbench.compare import format_table

    base = scenario("rod-drop-60deg")
    bodies = tuple(
        replace(b, velocity=(b.velocity[0] * speed, b.velocity[1] * speed), omega=b.omega * speed) for b in base.bodies
    )
    result = compare(replace(base, bodies=bodies), engines=[])
    table = format_table(result)
    routh = next(line for line in table.splitlines() if line.startswith("Routh"))
    numbers = [float(n) for n in routh[len("Routh") :].replace("(", " ").replace(")", " ").replace(",", " ").split()]
    expected = [q for b in result.truth.bodies for q in (b.u, b.v, b.omega)]
    assert numbers == pytest.approx(expected, rel=1e-5)  # six significant digits
    assert max(len(n) for n in routh.replace("(", " ").replace(")", " ").replace(",", " ").split()[1:]) <= 13
    assert any(abs(n) > 0.1 * speed for n in numbers)  # the scaled velocities are shown, not rounded to 0
