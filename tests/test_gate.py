"""The CI gate: injected regressions (a worse setting, a slowed adapter, a crashing replay) are
caught, unchanged reruns are not, and the exit status, JUnit XML and Markdown say so."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import replace
from pathlib import Path
from typing import Any
from xml.etree import ElementTree as ET

import pytest

from impactbench.cli import main
from impactbench.engines import Replay, Settings, get_engine
from impactbench.gate import (
    DEFAULT_TOLERANCES,
    Tolerance,
    gate,
    junit_xml,
    load_tolerances,
    markdown,
    open_run,
)
from impactbench.scene import Scene
from impactbench.store import Store

from .storefill import fill, rod_family

ENGINES = ("pymunk", "mujoco")
SAMPLES = rod_family(4, 3) + [replace(s, sample=s.sample + 100) for s in rod_family(3, 2, slide=1.0)]
"""18 rods: 12 dropped (sliding and sticking), 6 sliding along (sliding and reversal)."""
REPEATS = 5


class Slowed:
    """An adapter doing its stepping four times per replay: the same answer in four times the
    time, a slow-down well clear of a loaded machine's noise."""

    def __init__(self, inner: Any) -> None:
        self.inner, self.name, self.version = inner, inner.name, inner.version

    def presets(self) -> Mapping[str, Settings]:
        return self.inner.presets()  # type: ignore[no-any-return]

    def replay(self, scene: Scene, settings: Settings | None = None) -> Replay:
        replays = [self.inner.replay(scene, settings) for _ in range(4)]
        return replace(replays[-1], wall_s=sum(r.wall_s for r in replays))  # type: ignore[no-any-return]


class Crashing:
    """An adapter that dies inside the engine on the scenes named in ``victims``."""

    def __init__(self, inner: Any, victims: set[str]) -> None:
        self.inner, self.name, self.version, self.victims = inner, inner.name, inner.version, victims

    def presets(self) -> Mapping[str, Settings]:
        return self.inner.presets()  # type: ignore[no-any-return]

    def replay(self, scene: Scene, settings: Settings | None = None) -> Replay:
        if scene.name in self.victims:
            raise RuntimeError("segmentation fault in the contact solver")
        return self.inner.replay(scene, settings)  # type: ignore[no-any-return]


@pytest.fixture(scope="module")
def store(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Run 1: the baseline (pymunk and MuJoCo, preset default, 5 timed repeats per replay)."""
    path = tmp_path_factory.mktemp("gate") / "results.sqlite"
    with Store.open(path) as s:
        fill(s, SAMPLES, engines=ENGINES, repeats=REPEATS)
    return path


def _run(path: Path, **kw: Any) -> str:
    with Store.open(path) as s:
        run_id = fill(s, SAMPLES, engines=ENGINES, repeats=REPEATS, **kw)
    return f"{path}:{run_id}"


def test_tolerance_is_absolute_plus_relative_on_magnitudes() -> None:
    tol = Tolerance(abs=0.01, rel=0.1)
    # Allowed: |current| <= |baseline| + 0.01 + 0.1 |baseline| = 0.5 + 0.06 = 0.56 for baseline 0.5.
    assert tol.allows(0.5, 0.56, higher_is_better=False)
    assert not tol.allows(0.5, 0.561, higher_is_better=False)
    assert tol.allows(-0.5, 0.55, higher_is_better=False)  # signed metrics compare magnitudes
    assert not tol.allows(1.0, 0.0, higher_is_better=True)  # regime_match 1 -> 0
    assert tol.allows(1.0, 0.89, higher_is_better=True)  # within 1 - (0.01 + 0.1)


def test_five_reruns_of_unchanged_code_raise_no_alarm(store: Path) -> None:
    """Five more runs of the same code, each gated against the baseline: the engines answer
    alike, so no error or failure check fires. (Their times are those of whatever else the
    machine does meanwhile: the time rule is tested on stated noise below.)"""
    baseline = open_run(f"{store}:1")
    for _ in range(5):
        result = gate(baseline, open_run(_run(store)), time=False)
        assert result.matched == len(SAMPLES) * len(ENGINES)
        assert result.regressions == (), [f.line() for f in result.regressions]
        assert result.exit_status == 0


def _retimed(path: Path, factor: Any) -> str:
    """A copy of run 1 as a new run, each replay's time multiplied by ``factor(record)``."""
    with Store.open(path) as s:
        run = s.run(1)
        run_id = s.begin_run(replace(run, id=None))
        s.add_replays(
            [
                replace(r, run_id=run_id, time_per_impact_s=r.time_per_impact_s * factor(r))
                for r in s.replays(1)
                if r.time_per_impact_s is not None
            ]
        )
        s.finish_run(run_id, "completed")
    return f"{path}:{run_id}"


def test_the_time_rule_tolerates_machine_noise_and_catches_a_slowdown(store: Path) -> None:
    """Five reruns whose times carry noise a loaded shared machine shows (each replay's time
    off by a log-normal factor of sigma 0.15, the whole run by up to +-15 %, seeded) raise no
    alarm; the same noise on top of pymunk taking 2x as long is caught, for pymunk only."""
    import random

    baseline = open_run(f"{store}:1")
    rng = random.Random(7)
    for _ in range(5):
        common = rng.uniform(0.85, 1.15)
        noisy = _retimed(store, lambda r, c=common: c * rng.lognormvariate(0.0, 0.15))
        result = gate(baseline, open_run(noisy))
        assert result.regressions == (), [f.line() for f in result.regressions]
    slower = _retimed(store, lambda r: (2.0 if r.engine == "pymunk" else 1.0) * rng.lognormvariate(0.0, 0.15))
    found = gate(baseline, open_run(slower)).regressions
    assert {(f.engine, f.metric) for f in found} == {("pymunk", "time_per_impact")}


def test_a_worse_setting_under_the_same_preset_name_is_caught(store: Path) -> None:
    """MuJoCo's ``default`` preset with a 5x larger step (0.01 s), matched by preset name: the
    rods' slip and friction errors grow, replay by replay and in the p90."""
    default = get_engine("mujoco").presets()["default"]
    coarse = replace(default, dt=5 * default.dt)
    result = gate(open_run(f"{store}:1"), open_run(_run(store, settings={"mujoco": [coarse]})), time=False)
    assert result.exit_status == 1
    assert {f.engine for f in result.regressions} == {"mujoco"}
    errors = [f for f in result.regressions if f.metric not in ("status", "time_per_impact")]
    assert any(f.scene.startswith("(p90") for f in errors)
    named = [f for f in errors if f.scene.startswith("rod/")]
    assert named and all(abs(float(f.current)) > abs(float(f.baseline)) for f in named)


def test_a_slowed_adapter_is_caught_by_the_time_check_only(store: Path) -> None:
    current = open_run(
        _run(store, adapters=lambda name: Slowed(get_engine(name)) if name == "pymunk" else get_engine(name))
    )
    baseline = open_run(f"{store}:1")
    result = gate(baseline, current)
    # The unslowed engine's times are left to the machine (its noise is tested on stated
    # noise above); the slowed one is caught, by the time check alone.
    assert {f.metric for f in result.regressions} == {"time_per_impact"}
    slowed = [f for f in result.regressions if f.engine == "pymunk"]
    assert slowed
    for finding in slowed:
        ratio = float(finding.detail.split("median ratio ")[1].split(",")[0])
        assert ratio > 1.5  # four replays in the time of one: well past the 1.25 threshold
    assert gate(baseline, current, time=False).regressions == ()


def test_a_crashing_replay_is_a_new_failure(store: Path) -> None:
    victim = SAMPLES[4].scene.name
    crashing = open_run(
        _run(
            store, adapters=lambda name: Crashing(get_engine(name), {victim}) if name == "mujoco" else get_engine(name)
        )
    )
    result = gate(open_run(f"{store}:1"), crashing, time=False)
    failures = [f for f in result.regressions if f.metric == "status"]
    assert [(f.engine, f.scene, f.baseline, f.current) for f in failures] == [("mujoco", victim, "ok", "crashed")]
    assert "segmentation fault" in failures[0].detail
    # The way back is reported, not failed.
    fixed = gate(crashing, open_run(f"{store}:1"), time=False)
    assert fixed.exit_status == 0 and any(n.detail == "fixed" for n in fixed.notes)


def test_replays_missing_from_the_current_run_fail_the_gate(store: Path) -> None:
    """The current run lacks the last 3 rods: a suite that shrank (or a run cut short) is caught."""
    with Store.open(store) as s:
        run_id = fill(s, SAMPLES[:-3], engines=("pymunk",), repeats=1)
    result = gate(open_run(f"{store}:1"), open_run(f"{store}:{run_id}"), time=False)
    missing = [f for f in result.regressions if f.current == "missing"]
    assert {f.engine for f in missing} == {"pymunk", "mujoco"}
    assert sum(int(f.scene.split()[0][1:]) for f in missing) == 3 + len(SAMPLES)
    assert all(f.metric == "status" for f in result.regressions)


def test_a_changed_engine_version_is_reported(store: Path) -> None:
    result = gate(open_run(f"{store}:1"), open_run(_run(store, versions={"pymunk": "99.0", "mujoco": "3.0"})))
    notes = {(n.engine, n.current) for n in result.notes if n.metric == "engine_version"}
    assert notes == {("pymunk", "99.0"), ("mujoco", "3.0")}


def test_junit_has_one_testcase_per_engine_regime_metric(store: Path) -> None:
    default = get_engine("mujoco").presets()["default"]
    result = gate(
        open_run(f"{store}:1"),
        open_run(_run(store, settings={"mujoco": [replace(default, dt=5 * default.dt)]})),
        time=False,
    )
    suite = ET.fromstring(junit_xml(result)).find("testsuite")
    assert suite is not None
    cases = suite.findall("testcase")
    keys = [(c.get("classname"), c.get("name")) for c in cases]
    assert len(keys) == len(set(keys)) == int(suite.get("tests", "0")) == len(result.checked)
    failed = {(c.get("classname"), c.get("name")) for c in cases if c.find("failure") is not None}
    assert failed == {(f"{f.engine}.{f.regime}", f.metric) for f in result.regressions}
    assert int(suite.get("failures", "0")) == len(failed)
    text = markdown(result)
    assert "regression(s)" in text and "| mujoco |" in text
    assert all(f.line() in text for f in result.regressions), "every reason is in the summary"


def test_tolerances_file(tmp_path: Path) -> None:
    path = tmp_path / "tol.toml"
    path.write_text(
        "[default]\nabs = 1e-9\nrel = 0.05\n[metrics.physics_velocity]\nrel = 2.0\n[time]\nthreshold = 0.5\n"
    )
    tol = load_tolerances(path)
    assert tol.of("physics_velocity") == Tolerance(abs=DEFAULT_TOLERANCES.default.abs, rel=2.0)
    assert tol.of("model_velocity") == Tolerance(abs=1e-9, rel=0.05)
    assert math.isclose(tol.time_threshold, 0.5)
    path.write_text("[metrics.no_such_metric]\nrel = 1\n")
    with pytest.raises(ValueError, match="no_such_metric"):
        load_tolerances(path)


def test_gate_command_exit_status_and_files(store: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["gate", f"{store}:1", f"{store}:1", "--no-time"]) == 0
    default = get_engine("mujoco").presets()["default"]
    worse = _run(store, settings={"mujoco": [replace(default, dt=5 * default.dt)]})
    junit, md = tmp_path / "gate.xml", tmp_path / "gate.md"
    capsys.readouterr()
    assert main(["gate", f"{store}:1", worse, "--no-time", "--junit", str(junit), "--markdown", str(md)]) == 1
    out = capsys.readouterr().out
    assert "REGRESSION mujoco" in out and " rod/" in out and " -> " in out
    assert junit.read_text().startswith("<?xml") and md.read_text().startswith("## impactbench gate")
    # Bad usage: a missing store, an unknown run, a bad tolerance file.
    assert main(["gate", str(tmp_path / "missing.sqlite"), worse]) == 2
    assert main(["gate", f"{store}:99", worse]) == 2
    (tmp_path / "bad.toml").write_text("[time]\nthreshold = -1\n")
    assert main(["gate", f"{store}:1", worse, "--tolerances", str(tmp_path / "bad.toml")]) == 2
    assert "no run 99" in capsys.readouterr().err


def test_gate_json_is_the_verdict(store: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """``gate --json`` prints the verdict the text gives, as strict JSON, with the same exit status."""
    import json

    def refuse(token: str) -> None:
        raise ValueError(f"not strict JSON: {token}")

    assert main(["gate", f"{store}:1", f"{store}:1", "--no-time", "--json"]) == 0
    clean = json.loads(capsys.readouterr().out, parse_constant=refuse)
    assert clean["passed"] and clean["exit_status"] == 0 and clean["regressions"] == []
    assert clean["matched"] > 0 and clean["checked"]
    default = get_engine("mujoco").presets()["default"]
    worse = _run(store, settings={"mujoco": [replace(default, dt=5 * default.dt)]})
    capsys.readouterr()
    assert main(["gate", f"{store}:1", worse, "--no-time"]) == 1
    text = capsys.readouterr().out
    assert main(["gate", f"{store}:1", worse, "--no-time", "--json"]) == 1
    verdict = json.loads(capsys.readouterr().out, parse_constant=refuse)
    assert not verdict["passed"] and verdict["exit_status"] == 1
    assert len(verdict["regressions"]) == text.count("REGRESSION ")
    first = verdict["regressions"][0]
    assert first["engine"] == "mujoco" and f"{first['baseline']} -> {first['current']}" in text
