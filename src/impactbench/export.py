"""``impactbench export STORE --format csv|json``: the store as one file.

JSON: pytest-benchmark's envelope of the export itself (``machine_info``,
``commit_info``, ``datetime``, ``version``), the schema version, every run,
every replay (planar and 3-D, told apart by ``dimension``) and every
rotation-probe row. CSV: one line per replay, each carrying its run's context
(``run_started_utc``, ``run_commit``, ``run_machine``, ``run_impactbench_version``,
``run_engine_versions``, ``run_calibration_s``) beside the store's columns.
"""

from __future__ import annotations

import csv
import io
import json
from dataclasses import fields
from typing import Any

from .store import SCHEMA_VERSION, RunRecord, Store

__all__ = ["FORMATS", "export"]

FORMATS = ("csv", "json")


def _run_dict(run: RunRecord) -> dict[str, Any]:
    data = {f.name: getattr(run, f.name) for f in fields(run)}
    for key in ("machine", "engine_versions", "options"):
        data[key] = dict(data[key])
    return data


def _context(run: RunRecord) -> dict[str, Any]:
    return {
        "run_started_utc": run.started_utc,
        "run_commit": run.commit,
        "run_machine": run.machine.get("node", ""),
        "run_impactbench_version": run.impactbench_version,
        "run_engine_versions": json.dumps(dict(run.engine_versions), sort_keys=True),
        "run_calibration_s": run.calibration_s,
    }


def export(store: Store, fmt: str) -> str:
    """The whole store as CSV or JSON text."""
    from .context import envelope

    if fmt not in FORMATS:
        raise ValueError(f"--format must be one of {', '.join(FORMATS)}; got {fmt!r}")
    runs = {run.id: run for run in store.runs()}
    rows = [{**r.to_dict()} for r in store.iter_replays()]
    if fmt == "json":
        document = {
            **envelope(),
            "schema_version": SCHEMA_VERSION,
            "runs": [_run_dict(run) for run in runs.values()],
            "replays": rows,
            "probes": [p.to_dict() for p in store.probes()],
        }
        return json.dumps(document, indent=1, allow_nan=False) + "\n"
    buffer = io.StringIO()
    writer: csv.DictWriter[str] | None = None
    for row in rows:
        line = {**_context(runs[row["run_id"]]), **row, "params": json.dumps(row["params"], sort_keys=True)}
        if writer is None:
            writer = csv.DictWriter(buffer, fieldnames=list(line), lineterminator="\n")
            writer.writeheader()
        writer.writerow(line)
    return buffer.getvalue()
