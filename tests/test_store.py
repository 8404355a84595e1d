"""The results store: round trip, schema version check, metric-column migration, append-only runs."""

from __future__ import annotations

import math
import sqlite3
from pathlib import Path

import pytest

from impactbench.metrics import metric_columns
from impactbench.registry import scenario
from impactbench.store import (
    SCHEMA_VERSION,
    STATUSES,
    STORE_NAME,
    ProbeRecord,
    ReplayRecord,
    RunRecord,
    Store,
    StoreVersionError,
    canonical_json,
    scene_hash,
    utc_now,
)


def _run() -> RunRecord:
    return RunRecord(
        started_utc=utc_now(),
        commit="abc123",
        commit_dirty=True,
        machine={"node": "test", "cpu": {"count": 2}},
        impactbench_version="0.1.0",
        engine_versions={"pymunk": "7.0"},
        command="impactbench bench --quick",
        options={"seed": 1, "n": 4},
        calibration_s=0.05,
    )


def _replay(run_id: int, hash_: str, **changes: object) -> ReplayRecord:
    metrics = dict.fromkeys(metric_columns(), 0.25)
    metrics["physics_impulse_normal"] = None
    fields: dict[str, object] = {
        "run_id": run_id,
        "family": "rod-ground",
        "sample": 3,
        "params": {"angle": 0.5, "mu": 0.3},
        "scene_hash": hash_,
        "scene_name": "rod-drop-40deg",
        "regime": "sliding",
        "diagram": "a",
        "model_regime": "sliding",
        "engine": "pymunk",
        "engine_version": "7.0",
        "preset": "default",
        "settings": canonical_json({"dt": 0.01}),
        "status": "ok",
        "metrics": metrics,
        "engine_regime": "sliding",
        "time_per_impact_s": 1e-3,
        "build_s": 2e-4,
        "repeats": 3,
        "steps": 12,
        "recorded_utc": utc_now(),
    }
    fields.update(changes)
    return ReplayRecord(**fields)  # type: ignore[arg-type]


def test_round_trip_keeps_every_field(tmp_path):
    scene = scenario("rod-drop-40deg")
    with Store.open(tmp_path) as store:
        run_id = store.begin_run(_run())
        store.add_scenes([scene])
        written = [_replay(run_id, scene_hash(scene)), _replay(run_id, scene_hash(scene), status="crashed", reason="x")]
        store.add_replays(written)
        store.finish_run(run_id, "completed")
    assert (tmp_path / STORE_NAME).exists()
    with Store.open(tmp_path / STORE_NAME, create=False) as store:
        assert store.replays(run_id) == tuple(written)
        (run,) = store.runs()
        assert run.status == "completed" and run.finished_utc is not None
        assert run.machine["cpu"]["count"] == 2 and run.engine_versions == {"pymunk": "7.0"}
        assert store.scene(scene_hash(scene)) == scene
        assert store.keys(run_id) == {written[0].key}


def test_nan_is_stored_as_null(tmp_path):
    scene = scenario("rod-drop-40deg")
    with Store.open(tmp_path) as store:
        run_id = store.begin_run(_run())
        store.add_scenes([scene])
        record = _replay(run_id, scene_hash(scene), metrics={"physics_velocity": math.nan})
        store.add_replays([record])
        (back,) = store.replays()
    assert back.metrics["physics_velocity"] is None


def test_a_second_run_appends(tmp_path):
    scene = scenario("rod-drop-40deg")
    for _ in range(2):
        with Store.open(tmp_path) as store:
            run_id = store.begin_run(_run())
            store.add_scenes([scene])
            store.add_replays([_replay(run_id, scene_hash(scene))])
    with Store.open(tmp_path) as store:
        assert [r.id for r in store.runs()] == [1, 2]
        assert store.count() == 2 and store.count(1) == 1 and store.latest_run_id() == 2


def test_statuses_are_checked_in_the_record_and_in_the_table(tmp_path):
    with pytest.raises(ValueError, match="status must be one of"):
        _replay(1, "h", status="exploded")
    with Store.open(tmp_path) as store:
        run_id = store.begin_run(_run())
    db = sqlite3.connect(tmp_path / STORE_NAME)
    with pytest.raises(sqlite3.IntegrityError):
        db.execute("UPDATE runs SET status = 'lost' WHERE id = ?", (run_id,))
    assert "timeout" in STATUSES and "crashed" in STATUSES


def test_a_newer_store_is_refused(tmp_path):
    Store.open(tmp_path).close()
    db = sqlite3.connect(tmp_path / STORE_NAME)
    db.execute(f"PRAGMA user_version = {SCHEMA_VERSION + 1}")
    db.close()
    with pytest.raises(StoreVersionError, match=f"schema version {SCHEMA_VERSION + 1}, newer"):
        Store.open(tmp_path)


def test_a_foreign_database_is_refused(tmp_path):
    path = tmp_path / "other.sqlite"
    db = sqlite3.connect(path)
    db.execute("CREATE TABLE results (x REAL)")
    db.close()
    with pytest.raises(StoreVersionError, match="not an impactbench results store"):
        Store.open(path)
    (tmp_path / "junk.sqlite").write_bytes(b"this is not sqlite at all" * 10)
    with pytest.raises(StoreVersionError, match="not an impactbench results store"):
        Store.open(tmp_path / "junk.sqlite")


def test_missing_store_without_create(tmp_path):
    with pytest.raises(FileNotFoundError, match="no results store"):
        Store.open(tmp_path / "none.sqlite", create=False)


def test_a_metric_column_missing_from_an_older_store_is_added(tmp_path):
    """A store written before a metric joined the registry gains its column, NULL in the old rows."""
    scene = scenario("rod-drop-40deg")
    with Store.open(tmp_path) as store:
        run_id = store.begin_run(_run())
        store.add_scenes([scene])
        store.add_replays([_replay(run_id, scene_hash(scene))])
    db = sqlite3.connect(tmp_path / STORE_NAME)
    db.execute('ALTER TABLE replays DROP COLUMN "contact_duration"')
    db.commit()
    db.close()
    with Store.open(tmp_path) as store:
        (old,) = store.replays()
    assert old.metrics["contact_duration"] is None
    assert old.metrics["physics_velocity"] == 0.25


def test_export_carries_the_run_context(tmp_path):
    import csv
    import io
    import json

    from impactbench.export import export

    scene = scenario("rod-drop-40deg")
    with Store.open(tmp_path) as store:
        run_id = store.begin_run(_run())
        store.add_scenes([scene])
        store.add_replays([_replay(run_id, scene_hash(scene)), _replay(run_id, scene_hash(scene), status="timeout")])
        document = json.loads(export(store, "json"))
        rows = list(csv.DictReader(io.StringIO(export(store, "csv"))))
        with pytest.raises(ValueError, match="csv, json"):
            export(store, "xml")
    assert {"machine_info", "commit_info", "datetime", "version"} <= set(document)
    assert document["schema_version"] == SCHEMA_VERSION and len(document["replays"]) == 2
    assert document["runs"][0]["commit"] == "abc123"
    assert [r["status"] for r in rows] == ["ok", "timeout"]
    assert rows[0]["run_commit"] == "abc123" and rows[0]["run_machine"] == "test"
    assert rows[0]["run_started_utc"] and rows[0]["physics_velocity"] == "0.25"


def test_statuses_are_the_engines_categories():
    from impactbench.engines import FAILURE_CATEGORIES

    assert STATUSES == ("ok", *FAILURE_CATEGORIES)


# -- schema version 2: 3-D rows, probes, and the migration of version-1 stores ----------

BASELINE_V1 = Path(__file__).resolve().parent / "data" / "store-v1.sqlite"
"""A real store of schema version 1: the gate's baseline as `bash benchmarks/baseline/gate.sh --refresh`
wrote it before the store had 3-D rows, kept here when the baseline moved on."""


def _layout(db: sqlite3.Connection) -> dict[str, list[tuple[object, ...]]]:
    """Every table's columns (name, type, not null, default; sorted: rows are read by column name,
    and a metric column added on open comes before or after the migration's) and the index names."""
    tables = [r[0] for r in db.execute("SELECT name FROM sqlite_master WHERE type = 'table' ORDER BY name")]
    layout = {t: sorted(tuple(row[1:5]) for row in db.execute(f"PRAGMA table_info({t})")) for t in tables}
    layout["indexes"] = [r[:1] for r in db.execute("SELECT name FROM sqlite_master WHERE type = 'index' ORDER BY name")]
    return layout


def test_the_baseline_is_a_version_1_store() -> None:
    db = sqlite3.connect(BASELINE_V1)
    assert db.execute("PRAGMA user_version").fetchone()[0] == 1
    assert "probes" not in {r[0] for r in db.execute("SELECT name FROM sqlite_master WHERE type = 'table'")}
    db.close()


def test_a_version_1_store_read_only_is_migrated_in_memory_and_left_as_it_is(tmp_path: Path) -> None:
    path = tmp_path / "old.sqlite"
    path.write_bytes(BASELINE_V1.read_bytes())
    with Store.open(path, readonly=True) as store:
        rows = store.replays()
        assert rows and {r.dimension for r in rows} == {2} and {r.tier for r in rows} == {None}
        assert store.probes() == ()
    assert path.read_bytes() == BASELINE_V1.read_bytes()


def test_a_version_1_store_opened_to_write_is_migrated_in_place_to_the_new_layout(tmp_path: Path) -> None:
    path = tmp_path / "old.sqlite"
    path.write_bytes(BASELINE_V1.read_bytes())
    with Store.open(path, readonly=True) as store:
        before = store.replays()
    with Store.open(path) as store:
        assert store.replays() == before
        store.begin_run(_run())
    Store.open(tmp_path / "new.sqlite").close()
    old, new = sqlite3.connect(path), sqlite3.connect(tmp_path / "new.sqlite")
    assert old.execute("PRAGMA user_version").fetchone()[0] == SCHEMA_VERSION == 2
    assert _layout(old) == _layout(new)
    old.close()
    new.close()


def test_a_failed_migration_leaves_the_store_at_its_version(tmp_path: Path) -> None:
    path = tmp_path / "old.sqlite"
    path.write_bytes(BASELINE_V1.read_bytes())
    db = sqlite3.connect(path)
    db.execute("CREATE TABLE probes (x REAL)")  # the migration's CREATE TABLE then fails
    db.commit()
    db.close()
    with pytest.raises(sqlite3.OperationalError, match="probes already exists"):
        Store.open(path)
    db = sqlite3.connect(path)
    assert db.execute("PRAGMA user_version").fetchone()[0] == 1
    assert "dimension" not in {row[1] for row in db.execute("PRAGMA table_info(replays)")}
    db.close()


def test_read_only_never_creates_a_store(tmp_path: Path) -> None:
    with pytest.raises(FileNotFoundError, match="no results store"):
        Store.open(tmp_path / "none.sqlite", readonly=True)


def test_probe_rows_round_trip(tmp_path: Path) -> None:
    scene = scenario("rod-drop-40deg")
    with Store.open(tmp_path) as store:
        run_id = store.begin_run(_run())
        store.add_scenes([scene])
        probe = ProbeRecord(
            run_id=run_id,
            family="sphere-3d",
            scene_hash=scene_hash(scene),
            scene_name="sphere-3d/probe-sliding",
            regime="sliding",
            engine="mujoco",
            engine_version="3.3",
            preset="default",
            settings=canonical_json({"dt": 0.002}),
            status="ok",
            angles=(0.0, 15.0, 30.0, 45.0),
            per_angle=(0.0, 0.1, math.nan, 0.3),
            spread=0.3,
            truth_spread=1e-16,
            time_per_impact_s=1e-4,
            recorded_utc=utc_now(),
        )
        store.add_probes([probe])
        (back,) = store.probes(run_id)
    assert back.key == probe.key and back.angles == probe.angles and back.spread == 0.3
    assert back.per_angle[:2] == (0.0, 0.1) and math.isnan(back.per_angle[2])
    with pytest.raises(ValueError, match="ProbeRecord.status"):
        ProbeRecord(**{**probe.to_dict(), "status": "fine"})


def test_export_json_flag_is_strict_json(tmp_path, capsys):
    """``export --json`` prints what ``--format json`` does, as strict JSON; ``--json --format csv`` is refused."""
    import json

    from impactbench.cli import main

    scene = scenario("rod-drop-40deg")
    with Store.open(tmp_path) as store:
        run_id = store.begin_run(_run())
        store.add_scenes([scene])
        store.add_replays([_replay(run_id, scene_hash(scene)), _replay(run_id, scene_hash(scene), status="timeout")])

    def refuse(token: str) -> None:
        raise ValueError(f"not strict JSON: {token}")

    def exported(*options: str) -> dict:
        """The export's document without its own time stamp (``datetime``, to the second)."""
        assert main(["export", str(tmp_path), *options]) == 0
        document = json.loads(capsys.readouterr().out, parse_constant=refuse)
        document.pop("datetime")
        return document

    document = exported("--json")
    assert exported("--format", "json") == document
    assert [r["status"] for r in document["replays"]] == ["ok", "timeout"]
    assert main(["export", str(tmp_path), "--json", "--format", "csv"]) == 2
    assert main(["export", str(tmp_path)]) == 2
    assert "--format" in capsys.readouterr().err
