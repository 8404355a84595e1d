"""impactbench: exact planar rigid-body impact with friction, and how engines compare.

The ground truth is Routh's impulse-diagram method (:func:`solve`); the
frame and symbols are the seed's, described in :mod:`impactbench.body` and
:mod:`impactbench.routh`.
"""

from .body import Body
from .routh import LAWS, REGIMES, Outcome, impact_constants, solve

__all__ = ["LAWS", "REGIMES", "Body", "Outcome", "impact_constants", "solve"]
__version__ = "0.1.0"
