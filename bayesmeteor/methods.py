"""The one registry of estimation methods: solver names and likelihood-model names, and where
each lives.

:func:`solve` (``bayesmeteor.solve``) and :func:`bayesmeteor.sample` look names up here, the
command line lists its choices from here, campaigns validate their specs against it. Entries are
``"module:attribute"`` strings, imported on first use, so listing the methods costs nothing and
this module sits at the bottom of the package (it imports only :mod:`bayesmeteor.errors`).

* **Solvers** (:data:`SOLVERS`): ``fn(event, seed=None, **options) -> Solution``. The classical
  point estimators of :mod:`bayesmeteor.solvers`.
* **Likelihood models** (:data:`MODELS`): subclasses of
  :class:`bayesmeteor.inference.likelihoods.base.Model` that :func:`bayesmeteor.sample` turns
  into a posterior. Every event model (:data:`EVENT_MODELS`) is also a solver method
  ``"bayes-<model>"`` (:func:`bayesmeteor.inference.sample.solve_bayes`: the point solution
  with the posterior summary as its uncertainty).

Adding a method is one line in a table here (or, from user code, :func:`register_solver` /
:func:`register_model` with a callable, a class or a ``"module:attribute"`` string). Names are
case-insensitive.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable

from bayesmeteor.errors import ValidationError

__all__ = ["SOLVERS", "MODELS", "EVENT_MODELS", "solve", "get_solver", "get_model_class",
           "register_solver", "register_model", "available_methods", "available_models"]

SOLVERS: dict[str, str | Callable] = {
    "ip": "bayesmeteor.solvers.pipeline:solve_ip",
    "los": "bayesmeteor.solvers.pipeline:solve_los",
    "los-fhav": "bayesmeteor.solvers.pipeline:solve_los_fhav",
    "mc": "bayesmeteor.solvers.montecarlo:solve_mc",
    "mpf-const": "bayesmeteor.solvers.mpf:solve_mpf_const",
    "mpf-const-fhav": "bayesmeteor.solvers.mpf:solve_mpf_const_fhav",
    "mpf-linear": "bayesmeteor.solvers.mpf:solve_mpf_linear",
    "mpf-exp": "bayesmeteor.solvers.mpf:solve_mpf_exp",
    "auto": "bayesmeteor.solvers.auto:solve_auto",
}
"""Classical solvers: name -> ``fn(event, seed=None, **options) -> Solution``."""

MODELS: dict[str, str | type] = {
    "ip": "bayesmeteor.inference.likelihoods.geometric:IPModel",
    "los": "bayesmeteor.inference.likelihoods.geometric:LOSModel",
    "mpf-const": "bayesmeteor.inference.likelihoods.kinematic:MPFConstModel",
    "mpf-linear": "bayesmeteor.inference.likelihoods.kinematic:MPFLinearModel",
    "mpf-exp": "bayesmeteor.inference.likelihoods.kinematic:MPFExpModel",
    "flexible": "bayesmeteor.inference.likelihoods.flexible:FlexibleModel",
    "ablation": "bayesmeteor.inference.likelihoods.ablation:AblationModel",
    "toy-gaussian": "bayesmeteor.inference.likelihoods.base:GaussianToyModel",
}
"""Likelihood models: name -> Model subclass."""

EVENT_MODELS: list[str] = ["ip", "los", "mpf-const", "mpf-linear", "mpf-exp", "flexible",
                           "ablation"]
"""The models of meteor events (a ``"bayes-<model>"`` solver each); the others (toy models)
take no event."""

BAYES_PREFIX = "bayes-"
_SOLVE_BAYES = "bayesmeteor.inference.sample:solve_bayes"
_CHECK = "bayesmeteor.results.plausibility:check_solution"
_PREATMOSPHERE = "bayesmeteor.results.preatmosphere.apply:apply_option"
_NOT_CORRECTED = "bayesmeteor.results.preatmosphere.apply:NOT_CORRECTED"
_POSTERIOR_SUMMARY = "bayesmeteor.inference.sample:posterior_summary"


def _key(name) -> str:
    return str(name).strip().lower()


def _resolve(target):
    """A callable or class, or the object a ``"module:attribute"`` string names."""
    if not isinstance(target, str):
        return target
    module, _, attr = target.partition(":")
    return getattr(importlib.import_module(module), attr)


def register_solver(name: str, target, *, replace: bool = False) -> None:
    """Register a solver ``fn(event, seed=None, **options) -> Solution`` (or its
    ``"module:attribute"`` path) as ``name``. A taken name needs ``replace=True``."""
    key = _key(name)
    if key.startswith(BAYES_PREFIX):
        raise ValidationError(f"solver name {name!r}: names starting with {BAYES_PREFIX!r} are "
                              "the posteriors of registered models (register_model)")
    if key in SOLVERS and SOLVERS[key] is not target and not replace:
        raise ValidationError(f"solver method {key!r} is already registered ({SOLVERS[key]!r})")
    SOLVERS[key] = target


def register_model(name: str, target, *, event: bool = True, replace: bool = False) -> None:
    """Register a likelihood model class (or its ``"module:attribute"`` path) as ``name``;
    ``event=True`` (a model of meteor events) also makes ``"bayes-<name>"`` a solver."""
    key = _key(name)
    if not isinstance(target, str) and not callable(getattr(target, "log_likelihood", None)):
        raise TypeError(f"register_model({name!r}): {target!r} is not a likelihood Model "
                        "subclass (it has no log_likelihood)")
    if key in MODELS and MODELS[key] is not target and not replace:
        raise ValidationError(f"model name {key!r} is already registered ({MODELS[key]!r})")
    MODELS[key] = target
    if event and key not in EVENT_MODELS:
        EVENT_MODELS.append(key)


def available_methods() -> list[str]:
    """Every solver method: the classical ones and ``"bayes-<model>"`` per event model."""
    return sorted(set(SOLVERS) | {BAYES_PREFIX + m for m in EVENT_MODELS})


def available_models(events_only: bool = False) -> list[str]:
    """Names of the likelihood models (``events_only``: the meteor-event models)."""
    return sorted(EVENT_MODELS if events_only else MODELS)


def get_solver(method: str) -> Callable:
    """The solver function of ``method`` (ValidationError naming the choices if unknown)."""
    key = _key(method)
    if key.startswith(BAYES_PREFIX) and key[len(BAYES_PREFIX):] in EVENT_MODELS:
        model = key[len(BAYES_PREFIX):]
        solve_bayes = _resolve(_SOLVE_BAYES)

        def fn(event, seed=None, **options):
            return solve_bayes(event, model, seed=seed, **options)

        fn.__name__ = f"solve_bayes_{model.replace('-', '_')}"
        fn.__doc__ = f"Posterior of the {model!r} likelihood (inference.sample.solve_bayes)."
        return fn
    if key not in SOLVERS:
        raise ValidationError(f"unknown solver method {method!r}; available: "
                              f"{', '.join(available_methods())}")
    target = SOLVERS[key]
    fn = _resolve(target)
    SOLVERS[key] = fn
    return fn


def get_model_class(name: str) -> type:
    """The likelihood model class registered as ``name`` (case-insensitive)."""
    key = _key(name)
    if key not in MODELS:
        raise ValidationError(f"unknown likelihood model {name!r}; registered models: "
                              f"{available_models()}")
    cls = _resolve(MODELS[key])
    MODELS[key] = cls
    return cls


def solve(event, method: str = "los", seed=None, *, preatmosphere="off", **options):
    """Solve ``event`` (:class:`bayesmeteor.Event`) with ``method`` and return a
    :class:`bayesmeteor.results.solution.Solution`.

    ``seed`` seeds the random generator of stochastic methods (``numpy.random.default_rng``;
    ignored by the deterministic ones); ``options`` are listed in :mod:`bayesmeteor.solvers`
    (and in each method's own documentation). :func:`available_methods` lists the names.
    The answer's implausibilities (:func:`bayesmeteor.results.plausibility.check_solution`)
    are added to ``Solution.warnings``.

    ``preatmosphere``: the calibrated correction for the deceleration before the first
    detected point (:mod:`bayesmeteor.results.preatmosphere`): ``"off"`` (default: the
    classical methods as published, v_init at the first point), ``"auto"`` (the shipped table,
    system chosen from the event), a table path, or a dict ``table=, system=,
    meteoroid_class=, use_magnitude=``. It adds the predicted ``v_inf - v_init`` to v_init,
    recomputes the orbit and widens the uncertainties; ``extra["preatmosphere"]`` keeps the
    uncorrected values. For ``bayes-*`` methods every posterior draw is corrected.
    """
    correct = not (preatmosphere is None or preatmosphere is False or (
        isinstance(preatmosphere, str) and preatmosphere.strip().lower() == "off"))
    if correct and _key(method) in _resolve(_NOT_CORRECTED):
        raise ValidationError(
            f"method {method!r}: preatmosphere={preatmosphere!r} does not apply: the physical "
            "ablation posterior models the drag above the first point itself (its v_inf); "
            "use preatmosphere='off'")
    sol = get_solver(method)(event, seed=seed, **options)
    if correct:
        summarize = (_resolve(_POSTERIOR_SUMMARY) if _key(method).startswith(BAYES_PREFIX)
                     else None)
        sol = _resolve(_PREATMOSPHERE)(sol, event, preatmosphere, seed=seed,
                                       summarize=summarize)
    warnings = getattr(sol, "warnings", None)
    if isinstance(warnings, list):
        for w in _resolve(_CHECK)(sol, event):
            if w not in warnings:
                warnings.append(w)
    return sol
