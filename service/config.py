"""The service's limits and switches, read once from the environment.

Every knob is an environment variable (documented in ``docs/http.md``); a
value that does not parse stops the server at start-up with a message that
names the variable, never at the first request.
"""

from __future__ import annotations

import math
import os
import re
from collections.abc import Mapping
from dataclasses import dataclass, fields

__all__ = ["ConfigError", "ServiceConfig"]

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
    max_probe_angles: int = 24
    """Most angles of one ``/probe``."""
    max_probe_engines: int = 8
    """Most engines (``name`` or ``name:preset``) of one ``/probe``."""

    def __post_init__(self) -> None:
        for field in fields(self):
            problem = _problem(field.name, getattr(self, field.name))
            if problem:
                raise ConfigError(f"{_variable(field.name)} must be {problem}, got {getattr(self, field.name)!r}")

    @classmethod
    def from_env(cls, environ: Mapping[str, str] | None = None) -> ServiceConfig:
        """The defaults, overridden by ``IMPACTBENCH_<FIELD>`` variables that are set and not blank.

        ConfigError names the variable, the expected form and the value given."""
        env = os.environ if environ is None else environ
        values: dict[str, object] = {}
        for field in fields(cls):
            raw = env.get(_variable(field.name))
            if raw is None or (not raw.strip() and field.name != "token"):
                continue
            value = _parse(field.name, raw, field.type)
            problem = _problem(field.name, value)
            if problem:
                raise ConfigError(f"{_variable(field.name)} must be {problem}, got {raw!r}")
            values[field.name] = value
        return cls(**values)  # type: ignore[arg-type]


class ConfigError(ValueError):
    """An ``IMPACTBENCH_*`` variable that does not parse or is out of range; the message names it."""


_WHOLE = ("max_body_bytes", "max_batch_body_bytes", "max_batch_rows", "max_batch_impacts", "max_steps",
          "max_iterations", "workers", "max_probe_angles", "max_probe_engines")  # fmt: skip
_SECONDS = ("min_dt", "compare_budget_s", "worker_wait_s")


def _variable(name: str) -> str:
    return _PREFIX + name.upper()


def _form(name: str) -> str:
    """The expected form of a field's variable, as the error message says it."""
    example = _DEFAULTS.get(name)
    if name in _WHOLE:
        return f"a whole number >= 1 (e.g. {example})"
    if name == "max_waiting":
        return f"a whole number >= 0 (e.g. {example})"
    if name in _SECONDS:
        return f"a positive finite number of seconds (e.g. {example:g})"
    if name == "token":
        return "printable ASCII, not blank, without leading or trailing spaces"
    return "comma-separated origins scheme://host[:port] (e.g. http://127.0.0.1:3000), or *"


def _problem(name: str, value: object) -> str | None:
    """The expected form if ``value`` breaks the field's rule, else None."""
    if name in _WHOLE or name == "max_waiting":
        low = 0 if name == "max_waiting" else 1
        ok = isinstance(value, int) and not isinstance(value, bool) and value >= low
    elif name in _SECONDS:
        ok = isinstance(value, (int, float)) and not isinstance(value, bool) and 0 < value < math.inf
    elif name == "token":
        ok = value is None or (isinstance(value, str) and _TOKEN.fullmatch(value) is not None)
    else:
        ok = isinstance(value, tuple) and all(isinstance(o, str) and _ORIGIN.fullmatch(o) for o in value)
    return None if ok else _form(name)


_DEFAULTS: dict[str, object] = {field.name: field.default for field in fields(ServiceConfig)}
_TOKEN = re.compile(r"[!-~](?:[ -~]*[!-~])?")
_ORIGIN = re.compile(r"\*|[a-z][a-z0-9+.-]*://[^\s/,]+")


def _parse(name: str, raw: str, kind: object) -> object:
    """The value of a variable's text; ConfigError with the expected form if it does not parse."""
    if name == "cors_origins":
        return tuple(origin.strip() for origin in raw.split(","))
    if kind in ("str", "str | None"):
        return raw
    text = raw.strip()
    try:
        return int(text) if kind == "int" else float(text)
    except ValueError:
        raise ConfigError(f"{_variable(name)} must be {_form(name)}, got {raw!r}") from None
