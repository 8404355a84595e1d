"""The service's limits and switches, read once from the environment.

Every knob is an environment variable (documented in ``docs/http.md``); a
value that does not parse stops the server at start-up with a message that
names the variable, never at the first request.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping
from dataclasses import dataclass, fields

__all__ = ["ServiceConfig"]

_PREFIX = "IMPACTBENCH_"


@dataclass(frozen=True, slots=True)
class ServiceConfig:
    """Limits of the HTTP service; ``from_env`` reads ``IMPACTBENCH_<FIELD>`` for each field."""

    max_body_bytes: int = 1024 * 1024
    """Largest request body of every route but ``/solve/batch``, bytes (413 beyond)."""
    max_batch_body_bytes: int = 48 * 1024 * 1024
    """Largest ``/solve/batch`` body, bytes (413 beyond); admits 100,000 rows of all 17 columns."""
    max_batch_rows: int = 100_000
    """Most rows of a column-wise or NPZ ``/solve/batch``."""
    max_batch_impacts: int = 10_000
    """Most items of a list-form ``/solve/batch`` (``{"impacts": [...]}``)."""
    min_dt: float = 1e-5
    """Smallest compare time step, s (the engines' settings ladders stop there)."""
    max_steps: int = 200_000
    """Largest compare step budget ``max_steps``."""
    max_iterations: int = 1_000
    """Largest compare solver ``iterations`` (and any ``params`` knob named ``*iterations*`` or ``*substeps*``)."""
    compare_budget_s: float = 10.0
    """Wall-clock budget of one ``/compare`` in its worker process, s (504 beyond)."""
    workers: int = max(1, os.cpu_count() or 1)
    """Replay worker processes."""
    max_waiting: int = 64
    """Compare requests allowed to wait for a free worker (429 beyond)."""
    worker_wait_s: float = 60.0
    """Longest wait for a free (or newly started) worker, s (503 beyond)."""
    token: str | None = None
    """Bearer token required by ``/compare`` and ``/solve/batch``; None: open."""
    cors_origins: tuple[str, ...] = ()
    """Origins allowed by CORS (comma-separated in the variable); empty: CORS off."""

    def __post_init__(self) -> None:
        for name in (
            "max_body_bytes",
            "max_batch_body_bytes",
            "max_batch_rows",
            "max_batch_impacts",
            "max_steps",
            "max_iterations",
            "workers",
        ):
            if getattr(self, name) < 1:
                raise ValueError(f"{_PREFIX}{name.upper()} must be >= 1, got {getattr(self, name)!r}")
        for name in ("min_dt", "compare_budget_s", "worker_wait_s"):
            if not 0 < getattr(self, name) < math.inf:
                raise ValueError(f"{_PREFIX}{name.upper()} must be positive and finite, got {getattr(self, name)!r}")
        if self.max_waiting < 0:
            raise ValueError(f"{_PREFIX}MAX_WAITING must be >= 0, got {self.max_waiting!r}")

    @classmethod
    def from_env(cls, environ: Mapping[str, str] | None = None) -> ServiceConfig:
        """The defaults, overridden by ``IMPACTBENCH_<FIELD>`` variables that are set and not empty."""
        env = os.environ if environ is None else environ
        values: dict[str, object] = {}
        for field in fields(cls):
            raw = env.get(_PREFIX + field.name.upper(), "").strip()
            if not raw:
                continue
            values[field.name] = _parse(field.name, raw, field.type)
        return cls(**values)  # type: ignore[arg-type]


def _parse(name: str, raw: str, kind: object) -> object:
    variable = _PREFIX + name.upper()
    if name == "cors_origins":
        return tuple(origin.strip() for origin in raw.split(",") if origin.strip())
    if kind in ("str", "str | None"):
        return raw
    try:
        return int(raw) if kind == "int" else float(raw)
    except ValueError:
        raise ValueError(f"{variable} must be a number, got {raw!r}") from None
