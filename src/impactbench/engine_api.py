"""The engine contract: settings in, a replayed impact out.

World frame: x to the right, y up (the scene's plane), angles and angular
velocities counter-clockwise. Engine objects never leave their adapter.
Contact-frame quantities use the seed's symbols (``S`` slip velocity, eq. 11;
``I_N``, ``I_F`` normal and friction impulse on body 1, eq. 1).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from types import MappingProxyType
from typing import TYPE_CHECKING, Any, Protocol, runtime_checkable

import numpy as np
import numpy.typing as npt

from impactbench.scene import BodyState

if TYPE_CHECKING:
    from impactbench.scene import Scene

__all__ = [
    "FAILURE_CATEGORIES",
    "SWEEP_DTS",
    "BodyState",
    "EngineAdapter",
    "EngineError",
    "Replay",
    "Settings",
    "regime_from_slip",
    "sweep_rung",
]

FAILURE_CATEGORIES: tuple[str, ...] = (
    "nan",
    "diverged",
    "tunnelled",
    "no-separation",
    "no-contact",
    "energy-gain",
    "timeout",
    "crashed",
    "unsupported",
)
"""Why a replay gave no answer. Adapters raise the first seven that apply to
them; ``timeout`` and ``crashed`` are set by runners that watch a replay from
outside (a time limit, a process that died)."""


class EngineError(RuntimeError):
    """An engine could not give a trustworthy answer: NaN, divergence, tunnelling,
    no contact or no separation within the step budget, or a scene it cannot
    represent (``category="unsupported"``).

    ``category`` is one of :data:`FAILURE_CATEGORIES`.
    """

    def __init__(self, message: str, *, category: str = "diverged") -> None:
        if category not in FAILURE_CATEGORIES:
            raise ValueError(f"EngineError.category must be one of {', '.join(FAILURE_CATEGORIES)}, got {category!r}")
        super().__init__(message)
        self.category = category

    def __reduce__(self) -> tuple[Any, ...]:
        # Keep the category through pickling (process pools, Dask workers).
        return (_engine_error, (str(self), self.category))


def _engine_error(message: str, category: str) -> EngineError:
    return EngineError(message, category=category)


@dataclass(frozen=True, slots=True)
class Settings:
    """How an engine is run for one replay.

    ``params`` holds the engine's own contact knobs under the engine's own
    names (e.g. PyBullet ``restitutionVelocityThreshold``, MuJoCo ``solref``);
    each adapter documents the names it accepts and rejects the others.
    """

    dt: float = 1e-3
    """Time step, s."""
    iterations: int = 10
    """Solver iterations per step."""
    max_steps: int = 5000
    """Step budget for one impact; exceeding it raises EngineError."""
    params: Mapping[str, Any] = field(default_factory=lambda: MappingProxyType({}))
    preset: str = "custom"
    """Name of the preset these settings came from, ``"sweep"`` for a rung of an
    engine's settings ladder, or ``"custom"``."""

    def __post_init__(self) -> None:
        if not self.dt > 0:
            raise ValueError(f"Settings.dt must be positive, got {self.dt!r}")
        if self.iterations < 1:
            raise ValueError(f"Settings.iterations must be >= 1, got {self.iterations!r}")
        if self.max_steps < 1:
            raise ValueError(f"Settings.max_steps must be >= 1, got {self.max_steps!r}")
        object.__setattr__(self, "params", MappingProxyType(dict(self.params)))

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready form."""
        return {
            "dt": self.dt,
            "iterations": self.iterations,
            "max_steps": self.max_steps,
            "params": dict(self.params),
            "preset": self.preset,
        }


def _no_path() -> npt.NDArray[np.float64]:
    return np.zeros((0, 2))


@dataclass(frozen=True, slots=True)
class Replay:
    """One impact as an engine played it."""

    engine: str
    version: str
    settings: Settings
    bodies: tuple[BodyState, ...]
    """Post-impact velocities, world frame, in the scene's body order (ground at rest)."""
    impulse_normal: float | None
    """Accumulated normal contact impulse on the scene's body 1 of the contact, N*s (None if the engine hides it)."""
    impulse_tangent: float | None
    """Accumulated friction impulse in the seed's sign (acts on body 1 as -I_F along the tangent), N*s."""
    slip: npt.NDArray[np.float64] = field(repr=False)
    """Tangential slip velocity S at the contact, one value per step in contact, m/s."""
    regime: str | None
    """The engine's regime read from the slip history: sliding, sticking or reversal."""
    max_penetration: float
    """Deepest overlap seen, m (>= 0)."""
    steps: int
    """Steps taken until separation."""
    wall_s: float
    """Wall time of the stepping loop, s."""
    build_s: float
    """Wall time spent building the engine's world, s."""
    notes: tuple[str, ...] = ()
    """Distortions the adapter saw and could not switch off."""
    impulse_path: npt.NDArray[np.float64] = field(default_factory=_no_path, repr=False)
    """(n, 2) accumulated (I_F, I_N) after each step in contact, the seed's signs,
    N*s: the engine's own path through the impulse diagram (empty when the
    engine hides its impulses)."""


@runtime_checkable
class EngineAdapter(Protocol):
    """An engine that can replay a Scene."""

    name: str

    @property
    def version(self) -> str:
        """The engine's version string."""
        ...

    def presets(self) -> Mapping[str, Settings]:
        """Named settings: at least ``default`` (out of the box) and ``accurate``."""
        ...

    def sweep(self) -> tuple[Settings, ...]:
        """The settings ladder for the benchmark (each with ``preset="sweep"``)."""
        ...

    def replay(self, scene: Scene, settings: Settings | None = None) -> Replay:
        """Play the scene's impact and return the post-impact state."""
        ...


def regime_from_slip(slip: npt.ArrayLike, *, tolerance: float) -> str:
    """Classify a slip history (m/s, first value = slip before impact).

    ``reversal`` if the slip ever takes the sign opposite to its first clear
    sign, ``sticking`` if it falls within ``tolerance`` of zero (and stays
    there or never leaves it), else ``sliding``.
    """
    values = np.asarray(slip, dtype=np.float64)
    clear = values[np.abs(values) > tolerance]
    if clear.size == 0:
        return "sticking"
    first = np.sign(clear[0])
    if np.any(np.sign(clear) == -first):
        return "reversal"
    if abs(values[-1]) <= tolerance:
        return "sticking"
    return "sliding"


SWEEP_DTS: tuple[float, ...] = (1.0 / 60.0, 1.0 / 240.0, 1e-3, 1e-4, 1e-5)
"""Time steps of every engine's settings ladder, s: from a game's frame to 1e-5 s."""
SWEEP_SIM_TIME = 0.2
"""Simulated time, s, that a rung's step budget covers at least (with at least 2000 steps)."""


def sweep_rung(base: Settings, *, dt: float | None = None, iterations: int | None = None, **params: Any) -> Settings:
    """One rung of a settings ladder: ``base`` with another time step, iteration
    count and some engine params, ``preset="sweep"``, and a step budget of at
    least :data:`SWEEP_SIM_TIME` s of simulated time (at least 2000 steps)."""
    step = base.dt if dt is None else dt
    return replace(
        base,
        dt=step,
        iterations=base.iterations if iterations is None else iterations,
        max_steps=max(2000, math.ceil(SWEEP_SIM_TIME / step)),
        params={**base.params, **params},
        preset="sweep",
    )
