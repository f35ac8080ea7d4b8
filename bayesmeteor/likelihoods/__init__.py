"""Likelihood models: the plug-in interface (:mod:`.base`) and shared noise kernels
(:mod:`.noise`). Concrete meteor likelihoods register themselves with
:func:`register_model` when their module is imported; look them up with
:func:`get_model_class`."""

from . import noise
from .base import (
    DERIVED_NAMES,
    GaussianToyModel,
    LogLikelihood,
    LogPosterior,
    Model,
    available_models,
    check_model,
    get_model_class,
    register_model,
)

__all__ = [
    "DERIVED_NAMES",
    "GaussianToyModel",
    "LogLikelihood",
    "LogPosterior",
    "Model",
    "available_models",
    "check_model",
    "get_model_class",
    "noise",
    "register_model",
]
