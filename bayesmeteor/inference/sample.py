"""Posteriors of meteor events: :func:`sample` (event -> ArviZ DataTree) and the ``"bayes-*"``
solver methods (event -> :class:`~bayesmeteor.results.solution.Solution` with the posterior
summary).

Steps of :func:`sample`:

1. The point solution of the matching classical method (``ip`` -> ``"ip"``, ``los`` ->
   ``"los"``, ``mpf-*`` -> the same MPF method) with the classical options given
   (``max_toffset``, ``gravity``, ...;
   :data:`~bayesmeteor.inference.likelihoods.geometric.POINT_DEFAULTS` lowers
   ``min_convergence_deg`` to 0 so that a narrow geometry widens the posterior instead of raising).
2. The likelihood model around it (:mod:`bayesmeteor.inference.likelihoods.geometric`,
   :mod:`bayesmeteor.inference.likelihoods.kinematic`) and its default priors, overridden by
   ``priors`` (a mapping ``{name or (names): Prior}`` or a complete PriorSet).
3. The Laplace start: the point solution and the inverse of (Fisher information + the priors'
   precisions), :meth:`RayModel.initial_covariance`.
4. :func:`bayesmeteor.inference.sampling.sample_model` (emcee, :data:`DEFAULT_ENSEMBLES`
   ensembles, until the derived ``ra_g``, ``dec_g``, ``vg`` have the bulk ESS ``target_ess``
   (default 1000) with R-hat <= 1.01 across the ensembles; options below), with the derived
   variables of every draw.

Options (keywords of :func:`sample`) go to: the model (``noise``, ``nu``, ``noise_scales``,
``sigma_arcsec``, ``sigma_log``, ``max_line_offset_m``, ``speed_part``, and the kinematic
models' ``v_bounds``, ``decel_max``; see each model's ``OPTIONS``), the sampler
(:data:`SAMPLER_OPTIONS`: ``n_walkers``, ``moves`` (default :data:`DEFAULT_MOVES`),
``target_ess``, ``stop_rule`` (``"ess"``, or ``"tau"`` for the former 50-tau rule),
``max_steps``, ``check_every`` (default 100 here), ``backend``, ``progress`` (default False
here), ``n_ensembles`` (default :data:`DEFAULT_ENSEMBLES` here), ``thin``, ...), the DataTree
(``derived``, ``save_warmup``), and everything else to the classical point solver.

Seeding: ``seed`` (int or None: fresh entropy, recorded in the DataTree) seeds the sampler
exactly as :func:`bayesmeteor.inference.sampling.run_emcee` does; the derived speed draws of the
geometric models use ``SeedSequence(entropy, spawn_key=(DERIVED_SPAWN_KEY,))``.
"""

from __future__ import annotations

import inspect
import json
import math
import warnings

import numpy as np

from bayesmeteor.errors import ValidationError
from bayesmeteor.inference.compare import (
    DEFAULT_MODELS,
    ModelComparison,
    compare_datatrees,
    format_comparison,
    selection_datatree,
)
from bayesmeteor.inference.priors import PriorSet, Uniform
from bayesmeteor.methods import EVENT_MODELS, get_model_class

__all__ = ["sample", "build_model", "posterior_summary", "posterior_warnings", "summary_text",
           "PosteriorWarning", "SAMPLER_OPTIONS", "RAY_MODELS", "solve_bayes",
           "compare_models"]

DERIVED_SPAWN_KEY = 0xBA7E5
AUTO = "auto"
"""The ``model`` of :func:`sample` that compares the kinematic models and picks one."""
DEFAULT_MOVES = "de"
"""emcee moves of :func:`sample`: differential evolution (``DEMove``). On the event posteriors
(near-Gaussian in these parametrisations) its integrated autocorrelation time is 3-4x shorter
than the stretch move's (moderate-FOV meteor: los 26 vs 85 steps, mpf-const 41 vs 150,
mpf-linear 53 vs 216, mpf-exp 50 vs 183); ``moves="stretch"`` or ``"de-snooker"`` select the
others."""
DEFAULT_ENSEMBLES = 2
"""Independent ensembles of :func:`sample`: two, so that the stopping rule and the DataTree
have the R-hat across ensembles (<= 1.01 asked); the ESS asked for is reached by the walkers of
both together, so the cost is about one ensemble's plus a second burn-in."""
RAY_MODELS = EVENT_MODELS
"""Likelihood models :func:`sample` accepts (the event models of :mod:`bayesmeteor.methods`)."""


def _run_emcee_keys() -> set[str]:
    from bayesmeteor.inference.sampling import run_emcee

    sig = inspect.signature(run_emcee)
    return {k for k, p in sig.parameters.items() if p.kind == p.KEYWORD_ONLY} - {"priors",
                                                                                  "seed"}


SAMPLER_OPTIONS = frozenset(_run_emcee_keys() | {"initial_point", "initial_cov"})
BUILD_OPTIONS = frozenset({"derived", "save_warmup", "pointwise"})

# derived name -> key of the uncertainty block (the Monte Carlo solver's names)
_BLOCK_KEYS = {"ra_g": "ra_geo_deg", "dec_g": "dec_geo_deg", "vg": "vg_km_s",
               "v_init": "v_init_km_s", "ra_app": "ra_app_deg", "dec_app": "dec_app_deg",
               "a": "a_au", "e": "e", "i": "i_deg", "q": "q_au", "omega": "omega_deg",
               "node": "node_deg"}


class PosteriorWarning(UserWarning):
    """A degenerate posterior: poorly constrained radiant, unresolved clock offsets, ..."""


def _model_class(model: str):
    cls = get_model_class(model)
    if not hasattr(cls, "compute_point"):
        raise ValidationError(f"model {model!r} is not an event likelihood; use one of "
                              f"{list(RAY_MODELS)}")
    return cls


def _split(cls, options: dict):
    model_opts = {k: v for k, v in options.items() if k in cls.OPTIONS}
    sampler = {k: v for k, v in options.items() if k in SAMPLER_OPTIONS}
    build = {k: v for k, v in options.items() if k in BUILD_OPTIONS}
    solver = {k: v for k, v in options.items()
              if k not in model_opts and k not in sampler and k not in build}
    return model_opts, sampler, build, solver


def build_model(event, model: str = "mpf-linear", *, point=None, solver_options=None,
                **model_options):
    """The likelihood model ``model`` of ``event`` around its point solution (computed with
    ``solver_options`` unless ``point`` is given)."""
    cls = _model_class(model)
    if point is None:
        point = cls.compute_point(event, solver_options or {})
    return cls(event, point=point, **model_options)


def _priors(m, priors):
    base = m.default_priors()
    if priors is None:
        return base
    if isinstance(priors, PriorSet):
        return PriorSet(dict(priors.items()), m.param_names)
    return base.update(dict(priors))


def sample(event, model: str = "mpf-linear", seed=None, *, priors=None, point=None,
           return_model: bool = False, **options):
    """Sample the posterior of ``event`` under the likelihood ``model``; returns the ArviZ
    :class:`xarray.DataTree` (``posterior`` with the parameters and the derived ``ra_g``,
    ``dec_g``, ``vg``, ``v_init``, ``ra_app``, ``dec_app``, ``a``, ``e``, ``i``, ``q``,
    ``omega``, ``node``; ``sample_stats``; ``log_likelihood`` (pointwise); ``observed_data``;
    ``constant_data``), or ``(datatree, model)`` with ``return_model``. See the module
    docstring for the steps, options and seeding; warnings about degenerate posteriors are
    issued as :class:`PosteriorWarning` and stored in the root attribute ``warnings`` (JSON
    list).

    ``model="auto"``: the posteriors of the candidate kinematic models (``auto_models``,
    default :data:`~bayesmeteor.inference.compare.DEFAULT_MODELS`: ``mpf-const``,
    ``mpf-linear``, ``mpf-exp``, ``flexible``; add ``"ablation"`` to it), compared by PSIS-LOO
    (:func:`compare_models`, weights ``auto_method``, default
    ``"stacking"``); returns the DataTree of the model with the largest weight with the
    comparison in its attributes (``model_selection``, ``selected_model``, ``model_weights``)
    and the model-averaged ``ra_g, dec_g, vg, v_init`` draws in its ``model_average`` group
    (:func:`~bayesmeteor.inference.compare.selection_datatree`). ``priors``, ``point`` and
    ``return_model`` apply to one model and are refused there."""
    from bayesmeteor.inference.sampling import sample_model

    if str(model).strip().lower() == AUTO:
        if priors is not None or point is not None or return_model:
            raise ValidationError("sample(model='auto'): priors=, point= and return_model= "
                                  "belong to one model; use compare_models(model_options=...)")
        models = options.pop("auto_models", None)
        method = options.pop("auto_method", "stacking")
        cmp = compare_models(event, models, seed, method=method, **options)
        return selection_datatree(cmp)
    cls = _model_class(model)
    model_opts, sampler, build, solver = _split(cls, options)
    ss = seed if isinstance(seed, np.random.SeedSequence) else np.random.SeedSequence(
        None if seed is None else int(seed))
    model_opts.setdefault("derived_seed", np.random.SeedSequence(
        ss.entropy, spawn_key=tuple(ss.spawn_key) + (DERIVED_SPAWN_KEY,)))
    if "derived_seed" not in cls.OPTIONS:
        model_opts.pop("derived_seed")
    m = build_model(event, model, point=point, solver_options=solver, **model_opts)
    pri = _priors(m, priors)
    sampler.setdefault("progress", False)
    sampler.setdefault("moves", DEFAULT_MOVES)
    sampler.setdefault("check_every", 100)
    sampler.setdefault("n_ensembles", DEFAULT_ENSEMBLES)
    sampler.setdefault("initial_cov", m.initial_covariance(pri))
    if getattr(m, "init_max_drop", None) is not None:   # the model's start screening
        sampler.setdefault("init_max_drop", m.init_max_drop)
    pre = m.warnings()
    attrs = {"point_method": cls.point_method_name(), "event": getattr(event, "name", "")}
    dt = sample_model(m, pri, seed=ss, attrs=attrs, **build, **sampler)
    warns = pre + posterior_warnings(dt, m, pri)
    dt.attrs["warnings"] = json.dumps(warns)
    for w in warns:
        warnings.warn(w, PosteriorWarning, stacklevel=2)
    return (dt, m) if return_model else dt


def _route(names, options):
    """Per model: the options meant for it (those only other compared models know go to
    them alone)."""
    known = {n: set(getattr(get_model_class(n), "OPTIONS", {})) for n in names}
    every = set().union(*known.values())
    out = {}
    for n in names:
        out[n] = {k: v for k, v in options.items()
                  if k in known[n] or k in SAMPLER_OPTIONS or k in BUILD_OPTIONS
                  or k not in every}
    return out


def compare_models(event, models=None, seed=None, *, method: str = "stacking",
                   model_options: dict | None = None, n_average: int | None = None,
                   **options) -> ModelComparison:
    """Sample ``event`` under every model of ``models`` (default
    :data:`~bayesmeteor.inference.compare.DEFAULT_MODELS`) and compare them
    (:func:`~bayesmeteor.inference.compare.compare_datatrees`; the module docstring of
    :mod:`bayesmeteor.inference.compare`).

    ``seed`` (int, SeedSequence or None) seeds everything: one child per model (in the order
    given) and one for the model average. ``options`` go to every model's
    :func:`bayesmeteor.sample` (a model option that only some of the models know goes to
    those); ``model_options`` ``{model: {option: value}}`` to one model. The point solution
    of a classical method shared by several models (``mpf-linear`` for ``mpf-linear`` and
    ``flexible``) is computed once."""
    names = list(models) if models is not None else list(DEFAULT_MODELS)
    names = [str(n).strip().lower() for n in names]
    if len(set(names)) != len(names):
        raise ValidationError(f"models {names}: each model once")
    for n in names:
        if n not in EVENT_MODELS:
            raise ValidationError(f"unknown event model {n!r}; registered: {EVENT_MODELS}")
    extra = dict(model_options or {})
    bad = sorted(set(extra) - set(names))
    if bad:
        raise ValidationError(f"model_options for models not compared: {bad}")
    ss = seed if isinstance(seed, np.random.SeedSequence) else np.random.SeedSequence(
        None if seed is None else int(seed))
    children = ss.spawn(len(names) + 1)
    routed = _route(names, options)
    points: dict = {}
    trees = {}
    for n, child in zip(names, children):
        cls = get_model_class(n)
        opts = routed[n] | dict(extra.get(n, {}))
        opts.setdefault("pointwise", True)
        if not opts["pointwise"]:
            raise ValidationError("compare_models needs the pointwise log-likelihood "
                                  "(pointwise=False given)")
        solver = _split(cls, opts)[3]
        key = (cls.point_method_name(), json.dumps(solver, sort_keys=True, default=str))
        if key not in points:
            points[key] = cls.compute_point(event, solver)
        trees[n] = sample(event, n, seed=child, point=points[key], **opts)
    return compare_datatrees(trees, method=method, seed=children[-1], n_average=n_average)



# --------------------------------------------------------------------------- summaries


def _var_stats(e: dict) -> dict:
    return {"median": e.get("median"), "sigma": e.get("sd"), "ci68": e.get("ci_68"),
            "ci95": e.get("ci_95"), "units": e.get("units", ""),
            "ess_bulk": e.get("ess_bulk")}


def posterior_warnings(dt, model=None, priors=None) -> list[str]:
    """Warnings read off a posterior: no convergence, a wide geocentric radiant, clock offsets
    whose posterior fills the prior (unresolved), draws without an orbit."""
    from bayesmeteor.inference.sampling import summary

    s = summary(dt, ess=False)
    out = []
    if not s.get("converged", True):
        out.append(f"the sampler did not meet its convergence rule "
                   f"({dt.attrs.get('convergence_reason', '')}); figures are provisional")
    rc = s.get("radiant_covariance")
    if rc:
        sig = max(rc["sigma_deg"])
        if sig > 1.0:
            out.append(f"the geocentric radiant is poorly constrained (posterior sigma "
                       f"{sig:.3g} deg)")
    vg = s["variables"].get("vg")
    if vg is not None and vg.get("valid_fraction", 1.0) < 0.99:
        out.append(f"{100 * (1 - vg['valid_fraction']):.1f} % of the draws are below the "
                   "escape speed (no orbit)")
    e = s["variables"].get("lag")
    if e and e.get("ci_95"):
        lo, hi = e["ci_95"]
        if lo < 0.05 * hi:
            out.append("the deceleration is not resolved (its lag is consistent with none): "
                       "the onset/shape term follows its prior; consider mpf-const")
    if priors is not None:
        for name in priors.param_names:
            p = priors[name]
            e = s["variables"].get(name)
            if not (name.startswith("dt_") and isinstance(p, Uniform) and e and e.get("ci_95")):
                continue
            lo, hi = e["ci_95"]
            if hi - lo > 0.5 * (p.hi - p.lo):
                out.append(f"clock offset {name[3:]!r} is not resolved by the data: its 95 % "
                           f"interval [{lo:+.3f}, {hi:+.3f}] s spans more than half the prior "
                           f"[{p.lo:+.3f}, {p.hi:+.3f}] s")
    return out


def posterior_summary(dt, probs=(0.68, 0.95)) -> dict:
    """The ``Solution.uncertainty`` block of a posterior: per quantity ``median``, ``sigma``
    (posterior sd; RA in degrees of RA), ``ci68``, ``ci95`` (equal-tailed), ``units``,
    ``ess_bulk``; keys as the Monte Carlo solver's (``ra_geo_deg``, ``dec_geo_deg``,
    ``vg_km_s``, ``v_init_km_s``, ``ra_app_deg``, ``dec_app_deg``, ``a_au``, ``e``, ``i_deg``,
    ``q_au``, ``omega_deg``, ``node_deg``), ``time_offsets_s`` and ``noise_sigma_arcsec`` per
    station, ``parameters`` (every sampled parameter), the ``covariance`` of the geocentric
    radiant and V_g (``ra_geo_cosdec_deg``, ``dec_geo_deg``, ``vg_km_s``; deg, km/s) and the
    radiant's on-sky covariance (``radiant_covariance``), diagnostics and warnings."""
    from bayesmeteor.inference.sampling import summary

    s = summary(dt, probs=probs)
    v = s["variables"]
    params = json.loads(dt.attrs["param_names"]) if isinstance(dt.attrs.get("param_names"),
                                                                str) else []
    block = {"method": "bayes", "model": dt.attrs.get("model", ""),
             "point_estimate": f"classical {dt.attrs.get('point_method', '')} solution (the "
                               "Laplace centre); posterior medians below",
             "n_draws": s["n_draws"], "converged": s["converged"],
             "n_steps": int(dt.attrs.get("n_steps", 0)), "burn_in": int(dt.attrs.get("burn_in",
                                                                                    0)),
             "tau_max": float(np.max(np.atleast_1d(dt.attrs.get("tau", np.nan)))),
             "note": "equal-tailed credible intervals of the posterior draws; RA sigmas are "
                     "in degrees of RA (multiply by cos(dec) for on-sky angles)"}
    for name, key in _BLOCK_KEYS.items():
        if name in v:
            block[key] = _var_stats(v[name])
    block["parameters"] = {n: _var_stats(v[n]) for n in params if n in v}
    offs = {n[3:]: _var_stats(v[n]) for n in params if n.startswith("dt_") and n in v}
    if offs:
        block["time_offsets_s"] = offs
    arcsec = 180.0 / math.pi * 3600.0
    sig = {}
    for n in params:
        if n.startswith("sigma_") and n in v:
            e = _var_stats(v[n])
            sig[n[6:]] = {k: (None if val is None else (np.multiply(val, arcsec).tolist()
                                                         if k in ("median", "sigma", "ci68",
                                                                  "ci95") else val))
                          for k, val in e.items()} | {"units": "arcsec"}
    if sig:
        block["noise_sigma_arcsec"] = sig
    post = dt["posterior"]
    if all(k in post for k in ("ra_g", "dec_g", "vg")):
        ra, dec, vg = (np.asarray(post[k].values, float).ravel() for k in ("ra_g", "dec_g", "vg"))
        ok = np.isfinite(ra) & np.isfinite(dec) & np.isfinite(vg)
        if ok.sum() >= 3:
            from bayesmeteor.inference.sampling.results import radiant_offsets

            dx, dy, (ra0, dec0) = radiant_offsets(ra[ok], dec[ok])
            cov = np.cov(np.vstack([dx, dy, vg[ok]]))
            block["covariance"] = {"names": ["ra_geo_cosdec_deg", "dec_geo_deg", "vg_km_s"],
                                   "center": [ra0, dec0, float(np.median(vg[ok]))],
                                   "matrix": cov.tolist()}
    if "radiant_covariance" in s:
        block["radiant_covariance"] = s["radiant_covariance"]
    block["warnings"] = json.loads(dt.attrs.get("warnings", "[]") or "[]")
    return block


def summary_text(dt) -> str:
    """Plain-text summary of a posterior (table, radiant covariance, warnings)."""
    from bayesmeteor.inference.sampling import format_summary, summary

    lines = [f"model {dt.attrs.get('model', '')}, event {dt.attrs.get('event', '')}: "
             f"{dt.attrs.get('n_steps', '?')} steps x {dt.attrs.get('n_walkers', '?')} walkers, "
             f"burn-in {dt.attrs.get('burn_in', '?')}, tau max "
             f"{np.max(np.atleast_1d(dt.attrs.get('tau', np.nan))):.1f}",
             format_summary(summary(dt))]
    for w in json.loads(dt.attrs.get("warnings", "[]") or "[]"):
        lines.append(f"WARNING: {w}")
    if dt.attrs.get("model_selection"):      # sample(model="auto")
        lines.append(format_comparison(json.loads(dt.attrs["model_selection"])))
    return "\n".join(lines)


# --------------------------------------------------------------------------- solver methods


def _radiant_covariance(dt) -> np.ndarray | None:
    post = dt["posterior"]
    if "ra_app" not in post:
        return None
    ra = np.radians(np.asarray(post["ra_app"].values, float).ravel())
    dec = np.radians(np.asarray(post["dec_app"].values, float).ravel())
    ok = np.isfinite(ra) & np.isfinite(dec)
    if ok.sum() < 3:
        return None
    u = np.stack([np.cos(dec) * np.cos(ra), np.cos(dec) * np.sin(ra), np.sin(dec)], axis=1)[ok]
    return np.cov(u.T)


def solve_bayes(event, model: str, seed=None, **options):
    """The ``"bayes-<model>"`` solver: the point solution of the matching classical method as a
    :class:`~bayesmeteor.results.solution.Solution` (method ``"bayes-<model>"``) whose
    ``uncertainty`` is :func:`posterior_summary` and whose ``radiant_covariance`` is the posterior
    covariance of the apparent radiant vector (rad^2); the DataTree is ``extra["posterior"]``.
    A model with an ``update_solution(solution, datatree)`` method (``ablation``) then puts its
    own posterior trajectory, speed and orbit into the Solution."""
    cls = _model_class(model)
    priors = options.pop("priors", None)          # sample()'s, not a solver option
    _, _, _, solver = _split(cls, options)
    point = cls.compute_point(event, solver)
    dt, m = sample(event, model, seed, priors=priors, point=point, return_model=True,
                   **options)
    sol = cls.solution_of_point(point)
    sol.method = f"bayes-{model}"
    sol.uncertainty = posterior_summary(dt)
    if hasattr(m, "update_solution"):
        # a model whose physics differs from its point solution's (ablation) reports its own
        # trajectory, speed and orbit
        m.update_solution(sol, dt)
    rc = _radiant_covariance(dt)
    if rc is not None:
        sol.radiant_covariance = rc
    # the posterior's own warnings (no convergence, unresolved offsets...) go to the report too
    sol.warnings = list(sol.warnings) + [w for w in json.loads(dt.attrs.get("warnings", "[]"))
                                         if w not in sol.warnings]
    sol.extra["posterior"] = dt
    return sol
