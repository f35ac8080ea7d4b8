"""Likelihood models: the plug-in interface (:mod:`.base`), the shared noise kernels
(:mod:`.noise`), the geometric models ip/los (:mod:`.geometric`), the kinematic MPF models
(:mod:`.kinematic`), their derived quantities (:mod:`.derived`), and the physical single-body
ablation model (:mod:`.ablation`, with its kernels :mod:`.ablation_kernel` and starting fit
:mod:`.ablation_start`). Models are listed by name in
:mod:`bayesmeteor.methods` (``get_model_class``)."""

from .base import (
    DERIVED_NAMES,
    GaussianToyModel,
    LogLikelihood,
    LogPosterior,
    Model,
    check_model,
)

__all__ = [
    "DERIVED_NAMES",
    "GaussianToyModel",
    "LogLikelihood",
    "LogPosterior",
    "Model",
    "check_model",
]
