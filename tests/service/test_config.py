"""The service's IMPACTBENCH_* variables: a malformed one stops ``impactbench serve``
at start-up with exit status 2 and one line naming the variable and its form."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from impactbench.service.config import ConfigError, ServiceConfig

from .live import ROOT, free_port

BAD = [
    ("IMPACTBENCH_WORKERS", "two", "a whole number >= 1"),
    ("IMPACTBENCH_WORKERS", "0", "a whole number >= 1"),
    ("IMPACTBENCH_MAX_STEPS", "1.5", "a whole number >= 1"),
    ("IMPACTBENCH_MAX_BODY_BYTES", "1e6", "a whole number >= 1"),
    ("IMPACTBENCH_MAX_WAITING", "-1", "a whole number >= 0"),
    ("IMPACTBENCH_COMPARE_BUDGET_S", "nan", "a positive finite number of seconds"),
    ("IMPACTBENCH_MIN_DT", "0", "a positive finite number of seconds"),
    ("IMPACTBENCH_WORKER_WAIT_S", "inf", "a positive finite number of seconds"),
    ("IMPACTBENCH_TOKEN", "  ", "printable ASCII, not blank"),
    ("IMPACTBENCH_TOKEN", " padded", "printable ASCII, not blank"),
    ("IMPACTBENCH_CORS_ORIGINS", "example.org", "comma-separated origins scheme://host[:port]"),
    ("IMPACTBENCH_CORS_ORIGINS", "http://a.test,,", "comma-separated origins scheme://host[:port]"),
    ("IMPACTBENCH_MAX_PROBE_ANGLES", "many", "a whole number >= 1"),
]


@pytest.mark.parametrize(("variable", "value", "form"), BAD)
def test_from_env_names_the_variable_the_form_and_the_value(variable: str, value: str, form: str) -> None:
    with pytest.raises(ConfigError) as caught:
        ServiceConfig.from_env({variable: value})
    assert str(caught.value) == f"{variable} must be {str(caught.value).split(' must be ', 1)[1]}"
    assert form in str(caught.value) and repr(value) in str(caught.value)


def test_good_values_are_read_and_blank_ones_leave_the_default() -> None:
    config = ServiceConfig.from_env(
        {
            "IMPACTBENCH_WORKERS": " 3 ",
            "IMPACTBENCH_MIN_DT": "2e-5",
            "IMPACTBENCH_TOKEN": "correct horse",
            "IMPACTBENCH_CORS_ORIGINS": "http://127.0.0.1:3000, https://a.test",
            "IMPACTBENCH_MAX_STEPS": "",
        }
    )
    assert config.workers == 3 and config.min_dt == 2e-5 and config.token == "correct horse"
    assert config.cors_origins == ("http://127.0.0.1:3000", "https://a.test")
    assert config.max_steps == ServiceConfig().max_steps


def _serve(env: dict[str, str]) -> subprocess.CompletedProcess[str]:
    command = [sys.executable, "-m", "impactbench.cli", "serve", "--port", str(free_port())]
    environ = {**os.environ, "PYTHONPATH": str(ROOT), **env}
    return subprocess.run(command, cwd=ROOT, env=environ, capture_output=True, text=True, timeout=60)


@pytest.mark.parametrize(
    ("variable", "value", "form"),
    [BAD[0], BAD[5], BAD[8], BAD[10], ("IMPACTBENCH_ENGINES", "bogus", "name=module:Class")],
)
def test_the_real_server_exits_2_with_one_line_naming_the_variable(variable: str, value: str, form: str) -> None:
    done = _serve({variable: value})
    assert done.returncode == 2, done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1, done.stderr  # no traceback
    assert variable in lines[0] and form in lines[0] and lines[0].startswith("impactbench")
