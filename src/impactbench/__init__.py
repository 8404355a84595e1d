"""impactbench: exact planar rigid-body impact with friction, and how engines compare.

The ground truth is Routh's impulse-diagram method (:func:`solve`); the
frame and symbols are the seed's, described in :mod:`impactbench.body` and
:mod:`impactbench.routh`. Scenes (:mod:`impactbench.scene`) are what both the
solver and the engine adapters (:mod:`impactbench.engines`) consume.
"""

from .batch import solve_batch
from .body import Body
from .impact import Impact
from .routh import LAWS, REGIMES, Outcome, impact_constants, solve
from .scene import BodyState, Contact, Scene, SceneBody, Truth, analytic, contact, load_scene, scene_from_dict

__all__ = [
    "LAWS",
    "REGIMES",
    "Body",
    "BodyState",
    "Contact",
    "Impact",
    "Outcome",
    "Scene",
    "SceneBody",
    "Truth",
    "analytic",
    "contact",
    "impact_constants",
    "load_scene",
    "scene_from_dict",
    "solve",
    "solve_batch",
]
__version__ = "0.1.0"
