"""Measured impacts: the impact laws and the engines against real square drops.

The pipeline: :func:`extract` the first impacts of drop files (the 250 shipped
drops by default), :func:`fit` each law's parameters on a training set,
:func:`score` laws and engines on impacts the fit never saw, or
:func:`study` every candidate model by cross-validation.
:func:`measured_figure` draws a :class:`Score` (predicted against measured
post-impact velocities, and the error distributions). :func:`flat_study` scores
the drops that land nearly flat (one corner against two corners in sequence);
:mod:`.floor` estimates how low the error can go.
"""

from .drops import Extraction, MeasuredImpact, Rejection, extract, impact_scene, load_extraction, shipped_drops
from .figure import measured_figure, save_figure
from .fitting import CrossValidation, cross_validate, fit, fit_laws, split
from .flat import FlatExtraction, extract_flat, flat_study, predict_sequence
from .model import REACH, Errors, ImpactArrays, Params, arrays, errors, predict
from .scoring import CANDIDATES, ModelScore, Score, load_params, measured_section, score, study

__all__ = [
    "CANDIDATES",
    "REACH",
    "CrossValidation",
    "Errors",
    "Extraction",
    "FlatExtraction",
    "ImpactArrays",
    "MeasuredImpact",
    "ModelScore",
    "Params",
    "Rejection",
    "Score",
    "arrays",
    "cross_validate",
    "errors",
    "extract",
    "extract_flat",
    "fit",
    "fit_laws",
    "flat_study",
    "impact_scene",
    "load_extraction",
    "load_params",
    "measured_figure",
    "measured_section",
    "predict",
    "predict_sequence",
    "save_figure",
    "score",
    "shipped_drops",
    "split",
    "study",
]
