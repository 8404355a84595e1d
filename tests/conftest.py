"""Test-wide settings: on CI (``CI`` set), hypothesis draws the same examples every run."""

from __future__ import annotations

import os

from hypothesis import settings

settings.register_profile("ci", derandomize=True, print_blob=True)
if os.environ.get("CI"):
    settings.load_profile("ci")


def pytest_sessionstart(session: object) -> None:
    """Compile (or load from numba's disk cache) both ``solve_batch`` kernels once,
    before any test: servers and workers that tests start then load them from the
    cache instead of compiling inside a request's time budget."""
    import numpy as np

    from impactbench.batch import PARALLEL_MIN_ROWS, solve_batch

    for rows in (1, PARALLEL_MIN_ROWS):
        solve_batch(m1=1.0, k1=0.1, x1=0.0, y1=0.1, u1=np.zeros(rows), v1=-1.0, m2=np.inf, k2=1.0, e=0.5, mu=0.3)
