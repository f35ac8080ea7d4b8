"""Posterior sampling: the emcee driver (:mod:`.emcee_driver`), the stopping rule and
convergence figures (:mod:`.stopping`), the ArviZ DataTree and its summary (:mod:`.results`)
and plots (:mod:`.plots`, imported on demand since it loads matplotlib).

:func:`sample_model` is the one-call path: model (+ priors) -> DataTree.
"""

from __future__ import annotations

from bayesmeteor.inference.sampling.emcee_driver import (
    SamplingResult,
    default_n_walkers,
    initial_walkers,
    make_moves,
    run_emcee,
)
from bayesmeteor.inference.sampling.results import (
    build_datatree,
    format_summary,
    from_netcdf,
    summary,
    to_netcdf,
)
from bayesmeteor.inference.sampling.stopping import (
    ConvergenceWarning,
    Diagnostics,
    StoppingRule,
    autocorr_time,
)

__all__ = [
    "ConvergenceWarning",
    "Diagnostics",
    "SamplingResult",
    "StoppingRule",
    "autocorr_time",
    "build_datatree",
    "default_n_walkers",
    "format_summary",
    "from_netcdf",
    "initial_walkers",
    "make_moves",
    "run_emcee",
    "sample_model",
    "summary",
    "to_netcdf",
]


def sample_model(model, priors=None, *, seed=None, derived: bool = True,
                 save_warmup: bool = False, attrs: dict | None = None, pointwise: bool = True,
                 **options):
    """Sample ``model``'s posterior (``priors`` or the model's defaults) and return the ArviZ
    DataTree. ``options`` go to :func:`run_emcee` (``n_walkers``, ``moves``, ``max_steps``,
    ``backend``, ``n_ensembles``, ...); ``derived``/``save_warmup``/``attrs``/``pointwise`` to
    :func:`build_datatree`."""
    result = run_emcee(model, priors=priors, seed=seed, **options)
    return build_datatree(result, derived=derived, save_warmup=save_warmup, attrs=attrs,
                          pointwise=pointwise)
