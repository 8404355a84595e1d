"""Scenes the 3-D tests share."""

from __future__ import annotations

from typing import Any

CONTRACT_EXAMPLE: dict[str, Any] = {
    "name": "sphere-spin",
    "dimension": 3,
    "bodies": [
        {
            "shape": {"type": "sphere", "radius": 0.1},
            "mass": 1.0,
            "position": [0.0, 0.0, 0.1],
            "orientation": [1.0, 0.0, 0.0, 0.0],
            "velocity": [1.0, 0.5, -2.0],
            "omega": [3.0, -1.0, 5.0],
        },
        {"shape": {"type": "ground"}},
    ],
    "e": 0.5,
    "mu": 0.3,
    "mu_static": None,
}
"""The 3-D scene of the interface contract: a spinning sphere on the ground."""
