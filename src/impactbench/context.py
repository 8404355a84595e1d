"""Where and with what a result was made: machine, commit, versions, date.

The shape is pytest-benchmark's envelope (``machine_info``, ``commit_info``,
``datetime``, ``version``), so results files and store rows from different
machines and commits can be set side by side.
"""

from __future__ import annotations

import os
import platform
import statistics
import subprocess
import time
from importlib import metadata
from pathlib import Path
from typing import Any

__all__ = ["calibrate", "commit_info", "envelope", "impactbench_version", "machine_info"]

_ROOT = Path(__file__).resolve().parents[2]
"""The source checkout (when installed in editable mode), where ``git`` is asked."""


def impactbench_version() -> str:
    """The installed package's version."""
    try:
        return metadata.version("impactbench")
    except metadata.PackageNotFoundError:  # pragma: no cover - running from a bare checkout
        return "unknown"


def machine_info() -> dict[str, Any]:
    """pytest-benchmark's ``machine_info``: node, processor, machine, system, release, python, cpus."""
    return {
        "node": platform.node(),
        "processor": platform.processor(),
        "machine": platform.machine(),
        "python_implementation": platform.python_implementation(),
        "python_version": platform.python_version(),
        "release": platform.release(),
        "system": platform.system(),
        "cpu": {"count": os.cpu_count()},
    }


def _git(*args: str) -> str | None:
    try:
        done = subprocess.run(["git", "-C", str(_ROOT), *args], capture_output=True, text=True, timeout=10, check=False)
    except (OSError, subprocess.TimeoutExpired):
        return None
    return done.stdout.strip() if done.returncode == 0 else None


def commit_info() -> dict[str, Any]:
    """``{"id", "dirty", "branch"}`` of the source checkout; id ``unknown`` outside git."""
    commit = _git("rev-parse", "HEAD")
    if commit is None:
        return {"id": "unknown", "dirty": False, "branch": None}
    status = _git("status", "--porcelain", "--untracked-files=no") or ""
    return {"id": commit, "dirty": bool(status), "branch": _git("rev-parse", "--abbrev-ref", "HEAD")}


def envelope() -> dict[str, Any]:
    """The context of a results file: ``machine_info``, ``commit_info``, ``datetime``, ``version``."""
    from .store import utc_now

    return {
        "machine_info": machine_info(),
        "commit_info": commit_info(),
        "datetime": utc_now(),
        "version": impactbench_version(),
    }


def _loop() -> float:
    total = 0.0
    for i in range(200_000):
        total += (i % 7) * 0.5
    return total


def calibrate(repeats: int = 5) -> float:
    """Seconds taken by a fixed pure-Python loop (median of ``repeats``): the machine's speed figure."""
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        _loop()
        times.append(time.perf_counter() - start)
    return statistics.median(times)
