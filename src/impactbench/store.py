"""The results store: one SQLite file (``DIR/results.sqlite``) holding every run.

Four tables (documented column by column in ``docs/store.md``):

- ``runs``: one row per ``bench`` run and its context (UTC times, project
  commit, machine, versions, calibration figure, command line);
- ``replays``: one row per scene x engine x settings of a run, with the
  sample it came from, the Routh regime and diagram, the status (``ok`` or
  a failure category), every metric of :data:`impactbench.metrics.METRICS`
  and the time per impact;
- ``scenes``: scene hash -> scene JSON (planar or 3-D), so any stored replay
  can be played again;
- ``probes``: one row per 3-D scene x engine x preset of a run's rotation
  probe, with the spread of the engine's answers turned back.

The schema version is ``PRAGMA user_version``, checked on open. An older
store is migrated, one version step at a time (:data:`MIGRATIONS`): in place
when opened to write, in a copy held in memory when opened ``readonly`` (the
file is left as it is). A newer store, or a file that is not a store, is
refused with a message saying which, never misread. A metric added to the
registry since the store was written is added as a column on open (NULL in
the older rows): the one change that needs no new version. A store only
grows: a run appends rows, never rewrites others.
"""

from __future__ import annotations

import hashlib
import json
import math
import sqlite3
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field, fields
from datetime import UTC, datetime
from pathlib import Path
from types import MappingProxyType
from typing import Any

from . import scene3d as s3
from .engine_api import FAILURE_CATEGORIES as ENGINE_FAILURES
from .metrics import metric_columns
from .scene import Scene, scene_from_dict, scene_to_dict
from .scene3d import Scene3D

__all__ = [
    "FAILURE_CATEGORIES",
    "MIGRATIONS",
    "RUN_STATES",
    "SCHEMA_VERSION",
    "STATUSES",
    "STORE_NAME",
    "ProbeRecord",
    "ReplayRecord",
    "RunRecord",
    "Store",
    "StoreVersionError",
    "canonical_json",
    "scene_hash",
    "utc_now",
]

SCHEMA_VERSION = 2
"""The layout this module reads and writes (``PRAGMA user_version``): 1 planar replays;
2 adds 3-D replays (``replays.dimension``, ``replays.tier``) and the ``probes`` table."""
STORE_NAME = "results.sqlite"
"""The store's file name inside a results directory."""
FAILURE_CATEGORIES: tuple[str, ...] = ENGINE_FAILURES
"""Why a replay has no trustworthy answer (``docs/store.md`` defines each): the engines' categories."""
STATUSES: tuple[str, ...] = ("ok", *FAILURE_CATEGORIES)
"""Every value of ``replays.status``."""
RUN_STATES: tuple[str, ...] = ("running", "completed", "interrupted")
"""Every value of ``runs.status``."""


class StoreVersionError(ValueError):
    """The file is not a store of :data:`SCHEMA_VERSION`."""


def utc_now() -> str:
    """The current UTC time, ISO 8601 with seconds (``2026-01-31T12:00:00Z``)."""
    return datetime.now(UTC).strftime("%Y-%m-%dT%H:%M:%SZ")


def canonical_json(value: Any) -> str:
    """JSON with sorted keys and no spaces: equal values give equal text."""
    return json.dumps(value, sort_keys=True, separators=(",", ":"), allow_nan=False)


def scene_dict(scene: Scene | Scene3D) -> dict[str, Any]:
    """The scene's JSON-ready form, planar or 3-D (``"dimension": 3``)."""
    return s3.scene_to_dict(scene) if isinstance(scene, Scene3D) else scene_to_dict(scene)


def scene_hash(scene: Scene | Scene3D) -> str:
    """16 hex digits of SHA-256 over the scene's canonical JSON."""
    return hashlib.sha256(canonical_json(scene_dict(scene)).encode()).hexdigest()[:16]


def _frozen(mapping: Mapping[str, Any]) -> Mapping[str, Any]:
    return MappingProxyType(dict(mapping))


@dataclass(frozen=True, slots=True)
class RunRecord:
    """One run of the benchmark and the context every one of its rows carries."""

    started_utc: str
    """When the run started, UTC ISO 8601."""
    commit: str
    """Project commit (``git rev-parse HEAD``), or "unknown"."""
    commit_dirty: bool
    """Whether the work tree had uncommitted changes."""
    machine: Mapping[str, Any]
    """pytest-benchmark's ``machine_info``: node, processor, system, release, python, cpu count."""
    impactbench_version: str
    engine_versions: Mapping[str, str]
    """Engine name -> version string, for every engine of the run."""
    command: str
    """The command line, as typed."""
    options: Mapping[str, Any] = field(default_factory=dict)
    """The selection: engines, families, seed, n, presets, sweep, jobs, timeout."""
    calibration_s: float | None = None
    """Seconds of a fixed pure-Python loop timed at the start of the run (machine speed)."""
    finished_utc: str | None = None
    status: str = "running"
    """One of :data:`RUN_STATES`."""
    id: int | None = None
    """Assigned by the store."""

    def __post_init__(self) -> None:
        if self.status not in RUN_STATES:
            raise ValueError(f"RunRecord.status must be one of {', '.join(RUN_STATES)}; got {self.status!r}")
        for name in ("machine", "engine_versions", "options"):
            object.__setattr__(self, name, _frozen(getattr(self, name)))


@dataclass(frozen=True, slots=True)
class ReplayRecord:
    """One scene replayed by one engine under one settings, as stored."""

    run_id: int
    family: str
    """Scenario family the scene came from."""
    sample: int
    """Index of the sample in its family's design (-1 for a named fixture scene)."""
    params: Mapping[str, float]
    """The sample's parameters (the family's declared names), SI units / rad."""
    scene_hash: str
    scene_name: str
    regime: str
    """Routh-Poisson regime: sliding, sticking or reversal."""
    diagram: str
    """The seed's Fig. 4 type of the Routh-Poisson solution: a, b, c or d."""
    model_regime: str
    """The newton-lcp one-step impulse's regime."""
    engine: str
    engine_version: str
    preset: str
    """The settings' preset name ("sweep", "custom" or a named preset)."""
    settings: str
    """The settings, canonical JSON (``dt``, ``iterations``, ``max_steps``, ``params``, ``preset``)."""
    status: str
    """``ok`` or one of :data:`FAILURE_CATEGORIES`."""
    reason: str = ""
    """Why a replay failed (a crashed worker's last stderr lines), or notes of a good one."""
    metrics: Mapping[str, float | None] = field(default_factory=dict)
    """Column -> value for every :func:`~impactbench.metrics.metric_columns` (None: not measured)."""
    engine_regime: str | None = None
    """The regime read from the engine's slip history."""
    time_per_impact_s: float | None = None
    """Median wall time of the stepping loop over ``repeats`` replays, build apart, s."""
    build_s: float | None = None
    """Median wall time to build the engine's world, s."""
    repeats: int = 0
    steps: int | None = None
    recorded_utc: str = ""
    dimension: int = 2
    """2 for a planar scene, 3 for a 3-D one (``scenes`` holds either shape)."""
    tier: int | None = None
    """The 3-D solver's tier (1 closed form, 2 planar reduction, 3 integration); None for planar rows."""

    def __post_init__(self) -> None:
        if self.status not in STATUSES:
            raise ValueError(f"ReplayRecord.status must be one of {', '.join(STATUSES)}; got {self.status!r}")
        if self.dimension not in (2, 3):
            raise ValueError(f"ReplayRecord.dimension must be 2 or 3; got {self.dimension!r}")
        object.__setattr__(self, "params", _frozen(self.params))
        object.__setattr__(self, "metrics", _frozen(self.metrics))

    @property
    def key(self) -> tuple[str, str, str, str]:
        """What makes a replay the same replay: scene hash, engine, engine version, settings."""
        return (self.scene_hash, self.engine, self.engine_version, self.settings)

    def to_dict(self) -> dict[str, Any]:
        """Flat JSON-ready form: the store row, metrics as their own columns."""
        row = {f.name: getattr(self, f.name) for f in fields(self) if f.name not in ("params", "metrics")}
        row["params"] = dict(self.params)
        row.update(self.metrics)
        return row


@dataclass(frozen=True, slots=True)
class ProbeRecord:
    """The rotation probe of one 3-D scene by one engine under one preset, as stored."""

    run_id: int
    family: str
    scene_hash: str
    """``scenes.hash`` of the probe's scene at angle 0."""
    scene_name: str
    regime: str
    """The spatial solver's regime of the scene."""
    engine: str
    engine_version: str
    preset: str
    settings: str
    """Canonical settings JSON."""
    status: str
    """``ok`` or the failure category of the first replay that failed."""
    reason: str = ""
    angles: tuple[float, ...] = ()
    """The turns about the contact normal, degrees."""
    per_angle: tuple[float, ...] = ()
    """Per angle, the answer turned back against the first angle's: velocity error over C0 (empty when failed)."""
    spread: float | None = None
    """The largest of ``per_angle`` (None when failed)."""
    truth_spread: float | None = None
    """The exact solver's own spread over the same angles (the rounding floor)."""
    time_per_impact_s: float | None = None
    """Median stepping-loop wall time over the angles, s."""
    recorded_utc: str = ""

    def __post_init__(self) -> None:
        if self.status not in STATUSES:
            raise ValueError(f"ProbeRecord.status must be one of {', '.join(STATUSES)}; got {self.status!r}")
        object.__setattr__(self, "angles", tuple(float(a) for a in self.angles))
        object.__setattr__(self, "per_angle", tuple(float(a) for a in self.per_angle))

    @property
    def key(self) -> tuple[str, str, str, str]:
        """Scene hash, engine, engine version, settings (as :attr:`ReplayRecord.key`)."""
        return (self.scene_hash, self.engine, self.engine_version, self.settings)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready form: the store row (a NaN deviation as None)."""
        row = {f.name: getattr(self, f.name) for f in fields(self)}
        row["angles"], row["per_angle"] = list(self.angles), [_number(v) for v in self.per_angle]
        return row


_STATUS_LIST = ", ".join(f"'{s}'" for s in STATUSES)
_RUN_STATE_LIST = ", ".join(f"'{s}'" for s in RUN_STATES)
_SCHEMA = f"""
CREATE TABLE runs (
    id INTEGER PRIMARY KEY,
    started_utc TEXT NOT NULL,
    finished_utc TEXT,
    status TEXT NOT NULL CHECK (status IN ({_RUN_STATE_LIST})),
    "commit" TEXT NOT NULL,
    commit_dirty INTEGER NOT NULL,
    machine TEXT NOT NULL,
    calibration_s REAL,
    impactbench_version TEXT NOT NULL,
    engine_versions TEXT NOT NULL,
    command TEXT NOT NULL,
    options TEXT NOT NULL
);
CREATE TABLE scenes (
    hash TEXT PRIMARY KEY,
    scene TEXT NOT NULL
);
CREATE TABLE replays (
    id INTEGER PRIMARY KEY,
    run_id INTEGER NOT NULL REFERENCES runs(id),
    family TEXT NOT NULL,
    sample INTEGER NOT NULL,
    params TEXT NOT NULL,
    scene_hash TEXT NOT NULL REFERENCES scenes(hash),
    scene_name TEXT NOT NULL,
    regime TEXT NOT NULL,
    diagram TEXT NOT NULL,
    model_regime TEXT NOT NULL,
    engine TEXT NOT NULL,
    engine_version TEXT NOT NULL,
    preset TEXT NOT NULL,
    settings TEXT NOT NULL,
    status TEXT NOT NULL CHECK (status IN ({_STATUS_LIST})),
    reason TEXT NOT NULL,
    engine_regime TEXT,
    time_per_impact_s REAL,
    build_s REAL,
    repeats INTEGER NOT NULL,
    steps INTEGER,
    recorded_utc TEXT NOT NULL
);
CREATE INDEX replays_by_run ON replays (run_id, engine, regime);
CREATE INDEX replays_by_key ON replays (scene_hash, engine, engine_version, settings);
"""
"""The layout of version 1; a new store is this plus every migration."""
MIGRATIONS: Mapping[int, str] = MappingProxyType(
    {
        2: f"""
ALTER TABLE replays ADD COLUMN dimension INTEGER NOT NULL DEFAULT 2 CHECK (dimension IN (2, 3));
ALTER TABLE replays ADD COLUMN tier INTEGER;
CREATE TABLE probes (
    id INTEGER PRIMARY KEY,
    run_id INTEGER NOT NULL REFERENCES runs(id),
    family TEXT NOT NULL,
    scene_hash TEXT NOT NULL REFERENCES scenes(hash),
    scene_name TEXT NOT NULL,
    regime TEXT NOT NULL,
    engine TEXT NOT NULL,
    engine_version TEXT NOT NULL,
    preset TEXT NOT NULL,
    settings TEXT NOT NULL,
    status TEXT NOT NULL CHECK (status IN ({_STATUS_LIST})),
    reason TEXT NOT NULL,
    angles TEXT NOT NULL,
    per_angle TEXT NOT NULL,
    spread REAL,
    truth_spread REAL,
    time_per_impact_s REAL,
    recorded_utc TEXT NOT NULL
);
CREATE INDEX probes_by_run ON probes (run_id, engine, preset);
""",
    }
)
"""Version -> the SQL that takes a store from the version before to it."""
_FIXED_COLUMNS = tuple(f.name for f in fields(ReplayRecord) if f.name not in ("metrics", "params")) + ("params",)
_PROBE_COLUMNS = tuple(f.name for f in fields(ProbeRecord))


def _number(value: float | None) -> float | None:
    """NaN and infinities are stored as NULL (SQLite has no NaN)."""
    if value is None or not math.isfinite(value):
        return None
    return float(value)


class Store:
    """An open results store. Use :meth:`open`; close it (or use ``with``)."""

    def __init__(self, connection: sqlite3.Connection, path: Path) -> None:
        self._db = connection
        self.path = path
        self._metric_columns = metric_columns()

    # -- opening -------------------------------------------------------------

    @classmethod
    def open(cls, path: str | Path, *, create: bool = True, readonly: bool = False) -> Store:
        """Open the store at ``path`` (a file, or a directory holding :data:`STORE_NAME`).

        A missing file is created when ``create`` (and not ``readonly``), else
        FileNotFoundError. An older store is migrated to :data:`SCHEMA_VERSION`:
        in place, or, when ``readonly``, in a copy in memory (the file is not
        written). StoreVersionError for a newer store or a file that is not one.
        """
        path = Path(path)
        if path.is_dir():
            path = path / STORE_NAME
        if not path.exists() and (readonly or not create):
            raise FileNotFoundError(f"no results store at {path}")
        if not path.exists():
            path.parent.mkdir(parents=True, exist_ok=True)
        try:
            db = sqlite3.connect(f"{path.resolve().as_uri()}?mode=ro" if readonly else path, timeout=30.0, uri=readonly)
            version = db.execute("PRAGMA user_version").fetchone()[0]
            tables = {row[0] for row in db.execute("SELECT name FROM sqlite_master WHERE type = 'table'")}
        except sqlite3.DatabaseError as error:
            raise StoreVersionError(f"{path}: not an impactbench results store ({error})") from None
        if version == 0 and not tables and not readonly:
            db.executescript(f"BEGIN; {_SCHEMA} PRAGMA user_version = 1; COMMIT;")
            version, tables = 1, {"runs", "replays", "scenes"}
        if not 1 <= version <= SCHEMA_VERSION or not {"runs", "replays", "scenes"} <= tables:
            db.close()
            raise StoreVersionError(_version_message(path, version, tables))
        if readonly and (version < SCHEMA_VERSION or not _has_metric_columns(db)):
            db = _in_memory(db)
        _migrate(db, version)
        db.execute("PRAGMA foreign_keys = ON")
        store = cls(db, path)
        store._add_metric_columns()
        return store

    def _add_metric_columns(self) -> None:
        have = {row[1] for row in self._db.execute("PRAGMA table_info(replays)")}
        with self._db:
            for column in self._metric_columns:
                if column not in have:
                    self._db.execute(f'ALTER TABLE replays ADD COLUMN "{column}" REAL')

    def close(self) -> None:
        """Close the connection (every write is already committed)."""
        self._db.close()

    def __enter__(self) -> Store:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- writing -------------------------------------------------------------

    def begin_run(self, run: RunRecord) -> int:
        """Add ``run`` (status ``running``); returns its id."""
        with self._db:
            cursor = self._db.execute(
                'INSERT INTO runs (started_utc, finished_utc, status, "commit", commit_dirty, machine, calibration_s,'
                " impactbench_version, engine_versions, command, options) VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)",
                (
                    run.started_utc,
                    run.finished_utc,
                    run.status,
                    run.commit,
                    int(run.commit_dirty),
                    canonical_json(dict(run.machine)),
                    run.calibration_s,
                    run.impactbench_version,
                    canonical_json(dict(run.engine_versions)),
                    run.command,
                    canonical_json(dict(run.options)),
                ),
            )
        assert cursor.lastrowid is not None
        return cursor.lastrowid

    def finish_run(self, run_id: int, status: str) -> None:
        """Mark run ``run_id`` ``completed`` or ``interrupted``, with the finishing time."""
        if status not in RUN_STATES:
            raise ValueError(f"run status must be one of {', '.join(RUN_STATES)}; got {status!r}")
        with self._db:
            self._db.execute("UPDATE runs SET status = ?, finished_utc = ? WHERE id = ?", (status, utc_now(), run_id))

    def reopen_run(self, run_id: int) -> None:
        """Mark run ``run_id`` running again (``--resume``)."""
        self.run(run_id)
        with self._db:
            self._db.execute("UPDATE runs SET status = 'running', finished_utc = NULL WHERE id = ?", (run_id,))

    def add_scenes(self, scenes: Iterable[Scene | Scene3D]) -> None:
        """Record scenes by hash (a scene already stored is kept as it is)."""
        rows = [(scene_hash(s), canonical_json(scene_dict(s))) for s in scenes]
        with self._db:
            self._db.executemany("INSERT OR IGNORE INTO scenes (hash, scene) VALUES (?, ?)", rows)

    def add_replays(self, records: Sequence[ReplayRecord]) -> None:
        """Append ``records`` in one transaction (their scenes must be stored)."""
        if not records:
            return
        columns = _FIXED_COLUMNS + self._metric_columns
        quoted = ", ".join(f'"{c}"' for c in columns)
        sql = f"INSERT INTO replays ({quoted}) VALUES ({', '.join('?' * len(columns))})"
        with self._db:
            self._db.executemany(sql, [self._row(r) for r in records])

    def _row(self, record: ReplayRecord) -> tuple[Any, ...]:
        unknown = set(record.metrics) - set(self._metric_columns)
        if unknown:
            raise ValueError(f"unknown metric columns {sorted(unknown)}; known: {', '.join(self._metric_columns)}")
        fixed = [getattr(record, name) for name in _FIXED_COLUMNS[:-1]]
        fixed[_FIXED_COLUMNS.index("time_per_impact_s")] = _number(record.time_per_impact_s)
        fixed[_FIXED_COLUMNS.index("build_s")] = _number(record.build_s)
        params = canonical_json({k: _number(v) for k, v in record.params.items()})
        return (*fixed, params, *(_number(record.metrics.get(c)) for c in self._metric_columns))

    # -- reading -------------------------------------------------------------

    def runs(self) -> tuple[RunRecord, ...]:
        """Every run, oldest first."""
        cursor = self._db.execute("SELECT * FROM runs ORDER BY id")
        names = [d[0] for d in cursor.description]
        return tuple(_run_record(dict(zip(names, row))) for row in cursor)

    def run(self, run_id: int) -> RunRecord:
        """Run ``run_id``; ValueError listing the known ids when there is none."""
        for run in self.runs():
            if run.id == run_id:
                return run
        known = ", ".join(str(r.id) for r in self.runs()) or "none"
        raise ValueError(f"{self.path}: no run {run_id}; runs: {known}")

    def latest_run_id(self) -> int | None:
        """The newest run's id (None for an empty store)."""
        row = self._db.execute("SELECT MAX(id) FROM runs").fetchone()
        return None if row[0] is None else int(row[0])

    def replays(self, run_id: int | None = None) -> tuple[ReplayRecord, ...]:
        """The replays of run ``run_id`` (every run's when None), in insertion order."""
        return tuple(self.iter_replays(run_id))

    def iter_replays(self, run_id: int | None = None) -> Iterator[ReplayRecord]:
        """As :meth:`replays`, one record at a time."""
        where, args = ("WHERE run_id = ?", (run_id,)) if run_id is not None else ("", ())
        cursor = self._db.execute(f"SELECT * FROM replays {where} ORDER BY id", args)
        read = _replay_reader([d[0] for d in cursor.description])
        for row in cursor:
            yield read(row)

    def keys(self, run_id: int) -> set[tuple[str, str, str, str]]:
        """The :attr:`ReplayRecord.key` of every replay of run ``run_id``."""
        cursor = self._db.execute(
            "SELECT scene_hash, engine, engine_version, settings FROM replays WHERE run_id = ?", (run_id,)
        )
        return {tuple(row) for row in cursor}  # type: ignore[misc]

    def scene(self, hash_: str) -> Scene | Scene3D:
        """The stored scene with hash ``hash_``, planar or 3-D (KeyError if none)."""
        row = self._db.execute("SELECT scene FROM scenes WHERE hash = ?", (hash_,)).fetchone()
        if row is None:
            raise KeyError(f"no scene with hash {hash_!r} in {self.path}")
        data = json.loads(row[0])
        return s3.scene_from_dict(data) if s3.is_scene3d(data) else scene_from_dict(data)

    def add_probes(self, records: Sequence[ProbeRecord]) -> None:
        """Append rotation-probe rows in one transaction (their scenes must be stored)."""
        if not records:
            return
        columns = ", ".join(f'"{c}"' for c in _PROBE_COLUMNS)
        sql = f"INSERT INTO probes ({columns}) VALUES ({', '.join('?' * len(_PROBE_COLUMNS))})"
        with self._db:
            self._db.executemany(sql, [_probe_row(r) for r in records])

    def probes(self, run_id: int | None = None) -> tuple[ProbeRecord, ...]:
        """The rotation-probe rows of run ``run_id`` (every run's when None), in insertion order."""
        where, args = ("WHERE run_id = ?", (run_id,)) if run_id is not None else ("", ())
        cursor = self._db.execute(f"SELECT * FROM probes {where} ORDER BY id", args)
        names = [d[0] for d in cursor.description]
        return tuple(_probe_record(dict(zip(names, row))) for row in cursor)

    def probe_keys(self, run_id: int) -> set[tuple[str, str, str, str]]:
        """The :attr:`ProbeRecord.key` of every probe row of run ``run_id``."""
        cursor = self._db.execute(
            "SELECT scene_hash, engine, engine_version, settings FROM probes WHERE run_id = ?", (run_id,)
        )
        return {tuple(row) for row in cursor}  # type: ignore[misc]

    def count(self, run_id: int | None = None) -> int:
        """Number of replays (of run ``run_id``, or in all)."""
        where, args = ("WHERE run_id = ?", (run_id,)) if run_id is not None else ("", ())
        return int(self._db.execute(f"SELECT COUNT(*) FROM replays {where}", args).fetchone()[0])


def _has_metric_columns(db: sqlite3.Connection) -> bool:
    have = {row[1] for row in db.execute("PRAGMA table_info(replays)")}
    return set(metric_columns()) <= have


def _in_memory(db: sqlite3.Connection) -> sqlite3.Connection:
    """A copy of the database in memory (the file's connection is closed)."""
    memory = sqlite3.connect(":memory:")
    db.backup(memory)
    db.close()
    return memory


def _migrate(db: sqlite3.Connection, version: int) -> None:
    """Apply :data:`MIGRATIONS` after ``version``, each step in one transaction with its version number."""
    for target in range(version + 1, SCHEMA_VERSION + 1):
        try:
            db.executescript(f"BEGIN; {MIGRATIONS[target]} PRAGMA user_version = {target}; COMMIT;")
        except sqlite3.Error:
            db.rollback()
            raise


def _version_message(path: Path, version: int, tables: set[str]) -> str:
    if version > SCHEMA_VERSION:
        return (
            f"{path}: results store of schema version {version}, newer than this impactbench reads "
            f"({SCHEMA_VERSION}); upgrade impactbench"
        )
    if version == 0:
        return f"{path}: not an impactbench results store (no schema version; tables: {', '.join(sorted(tables))})"
    return f"{path}: schema version {version} but the tables of a store are missing ({', '.join(sorted(tables))})"


def _run_record(row: dict[str, Any]) -> RunRecord:
    return RunRecord(
        id=row["id"],
        started_utc=row["started_utc"],
        finished_utc=row["finished_utc"],
        status=row["status"],
        commit=row["commit"],
        commit_dirty=bool(row["commit_dirty"]),
        machine=json.loads(row["machine"]),
        calibration_s=row["calibration_s"],
        impactbench_version=row["impactbench_version"],
        engine_versions=json.loads(row["engine_versions"]),
        command=row["command"],
        options=json.loads(row["options"]),
    )


def _replay_reader(names: Sequence[str]) -> Callable[[Sequence[Any]], ReplayRecord]:
    """A function from a row of ``SELECT * FROM replays`` (columns ``names``) to its record.

    Every column past the fixed ones is a metric (a store may hold metrics this version no
    longer lists). The columns are sorted out once per query, and each distinct ``params``
    text is parsed once (the replays of a scene share it).
    """
    fixed = [(i, name) for i, name in enumerate(names) if name in _FIXED_COLUMNS and name != "params"]
    metric = [(i, name) for i, name in enumerate(names) if name not in _FIXED_COLUMNS and name != "id"]
    at_params = names.index("params")
    parsed: dict[str, Any] = {}

    def read(row: Sequence[Any]) -> ReplayRecord:
        text = row[at_params]
        params = parsed.get(text)
        if params is None:
            params = parsed[text] = json.loads(text)
        return ReplayRecord(
            **{name: row[i] for i, name in fixed}, params=params, metrics={name: row[i] for i, name in metric}
        )

    return read


def _probe_row(record: ProbeRecord) -> tuple[Any, ...]:
    values = []
    for name in _PROBE_COLUMNS:
        value = getattr(record, name)
        if name in ("angles", "per_angle"):
            value = canonical_json([_number(v) for v in value])
        elif name in ("spread", "truth_spread", "time_per_impact_s"):
            value = _number(value)
        values.append(value)
    return tuple(values)


def _probe_record(row: dict[str, Any]) -> ProbeRecord:
    row.pop("id")
    row["angles"] = tuple(json.loads(row["angles"]))
    row["per_angle"] = tuple(math.nan if v is None else v for v in json.loads(row["per_angle"]))
    return ProbeRecord(**row)
