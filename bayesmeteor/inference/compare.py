"""Model comparison of an event's posteriors by PSIS-LOO, and the model-averaged radiant and V_g.

:func:`bayesmeteor.inference.sample.compare_models` samples the posterior of every model asked
for (``bayesmeteor.sample``; by default :data:`DEFAULT_MODELS`: ``mpf-const``, ``mpf-linear``,
``mpf-exp``, ``flexible``; the ``ablation`` model, ~10x slower, only when asked for;
:func:`comparable_models` lists every registered model that can enter), then
:func:`compare_datatrees` compares them:

1. PSIS-LOO (``arviz.loo``) of each model on the ``astrometry`` variable of its DataTree's
   ``log_likelihood`` group: the log density of each measured point's line of sight (both
   components) given every other point, with the relative efficiency ``r_eff`` = mean bulk
   ESS of the parameters / number of draws;
2. the table of ``arviz.compare``: ``elpd_loo`` (expected log pointwise predictive density,
   higher is better), its standard error ``se``, the difference from the best ``elpd_diff`` and
   its standard error ``dse``, the effective number of parameters ``p_loo``, the weight
   (``method="stacking"``, default: the stacking of predictive distributions; or
   ``"bb-pseudo-bma"`` / ``"pseudo-bma"``), and per model the points whose Pareto k exceeds
   arviz's threshold (``min(1 - 1/log10 S, 0.7)``; their LOO estimate is unreliable: points
   that move the posterior much on their own, e.g. the first or last frame of a short
   station);
3. the model average: the weights' mixture of the posterior draws of ``ra_g``, ``dec_g``,
   ``vg``, ``v_init`` (``n_average`` draws, split between the models by a multinomial draw of
   the weights and picked at random within each model), with medians, sds and credible
   intervals.

Which models enter: only models whose pointwise log-likelihood is the density of the same data
(the ``pointwise_data`` tag of :mod:`bayesmeteor.inference.likelihoods.base`). The kinematic
models (``mpf-*``, ``flexible``) give each point's two angular components (cross-track and
along-track, i.e. geometry and timing); ``ip`` and ``los`` give one cross-track component per
ray and no timing, a density of other data in other units (rad^-1 instead of rad^-2), so their
elpd is not comparable with the kinematic models' and :func:`compare_datatrees` refuses the
mix (comparing ``ip`` with ``los`` alone is allowed but says little: to first order both are
the same cross-track angle). A model that also fits magnitudes (an ablation model) stores them
as a second variable, which the comparison leaves out: its ``astrometry`` term is then the
predictive density of the same line-of-sight data, conditioned on the magnitudes as well. Models
with different outlier masks are compared on the points they share (by their ``point`` label,
``"<station>:<frame index>"``); the others are reported as left out.

``bayesmeteor.sample(event, model="auto")`` and ``bayesmeteor sample --model auto`` run this and
return the DataTree of the model with the largest weight, with the comparison in its attributes
(``model_selection``, JSON) and the model average in its ``model_average`` group.
"""

from __future__ import annotations

import json
import math
import warnings
from dataclasses import dataclass, field

import numpy as np
import xarray as xr

from bayesmeteor.errors import ValidationError
from bayesmeteor.inference.likelihoods.base import LOS_2D, POINTWISE_VAR
from bayesmeteor.methods import EVENT_MODELS, get_model_class

__all__ = ["compare_datatrees", "ModelComparison", "loo_of",
           "format_comparison",
           "model_average", "comparable_models", "selection_datatree", "DEFAULT_MODELS",
           "AVERAGED", "WEIGHT_METHODS"]

DEFAULT_MODELS = ("mpf-const", "mpf-linear", "mpf-exp", "flexible")
"""The kinematic models compared by default (``ablation``, slow, only when asked for)."""
AVERAGED = ("ra_g", "dec_g", "vg", "v_init")
"""The derived quantities of the model average."""
WEIGHT_METHODS = ("stacking", "bb-pseudo-bma", "pseudo-bma")
DEFAULT_AVERAGE_DRAWS = 20_000


def comparable_models(tag: str = LOS_2D) -> list[str]:
    """Registered event models whose pointwise log-likelihood has the tag ``tag`` (default:
    both components of every line of sight), :data:`DEFAULT_MODELS` first."""
    out = [m for m in DEFAULT_MODELS if m in EVENT_MODELS]
    for name in EVENT_MODELS:
        if name in out:
            continue
        try:
            cls = get_model_class(name)
        except Exception:  # noqa: BLE001 -- a model whose module does not import: left out
            continue
        if getattr(cls, "pointwise_data", "") == tag:
            out.append(name)
    return out


@dataclass
class ModelComparison:
    """The result of :func:`compare_datatrees` / :func:`compare_models`.

    Attributes
    ----------
    table : list of dict
        One row per model, best first: ``model``, ``rank``, ``elpd_loo``, ``se``, ``p_loo``,
        ``elpd_diff``, ``dse``, ``weight``, ``n_points``, ``n_high_k`` (points with Pareto k
        above ``k_threshold``), ``max_k``, ``k_threshold``, ``converged``.
    weights : {model: weight}
    method : the weighting method.
    best : the model with the largest weight (ties: the larger elpd).
    average : {"draws": {name: array}, "summary": {name: {...}}, "n": {model: draws taken}}
    points : the point labels compared; ``left_out`` {model: number of its points not shared}.
    warnings : list of str
    datatrees, loo : {model: DataTree}, {model: arviz ELPDData}
    """

    table: list[dict]
    weights: dict[str, float]
    method: str
    best: str
    average: dict
    points: list[str]
    left_out: dict[str, int]
    warnings: list[str] = field(default_factory=list)
    datatrees: dict = field(default_factory=dict, repr=False)
    loo: dict = field(default_factory=dict, repr=False)

    def to_dict(self) -> dict:
        """JSON-able summary (no DataTrees, no draws)."""
        return {"method": self.method, "best": self.best, "weights": self.weights,
                "table": self.table, "n_points": len(self.points), "left_out": self.left_out,
                "average": {"summary": self.average.get("summary", {}),
                            "n": self.average.get("n", {})},
                "warnings": list(self.warnings)}

    def format(self) -> str:
        """The comparison as a plain-text table, the model average and the warnings."""
        return format_comparison(self.to_dict())


def format_comparison(d: dict) -> str:
    """Plain text of a comparison's :meth:`ModelComparison.to_dict` (also the JSON of a
    DataTree's ``model_selection`` attribute): the table, the selected model, the model
    average and the warnings."""
    head = (f"{'model':>12s} {'elpd_loo':>10s} {'se':>7s} {'elpd_diff':>10s} {'dse':>7s} "
            f"{'p_loo':>7s} {'weight':>7s} {'points':>6s} {'high k':>6s}")
    lines = [f"model comparison (PSIS-LOO on {d.get('n_points', '?')} points, "
             f"{d.get('method', '?')} weights)", head]
    for r in d.get("table", []):
        lines.append(f"{r['model']:>12s} {r['elpd_loo']:10.2f} {r['se']:7.2f} "
                     f"{r['elpd_diff']:10.2f} {r['dse']:7.2f} {r['p_loo']:7.2f} "
                     f"{r['weight']:7.3f} {r['n_points']:6d} {r['n_high_k']:6d}")
    lines.append(f"selected: {d.get('best', '?')}")
    s = d.get("average", {}).get("summary", {})
    parts = []
    for name, unit in (("ra_g", "deg"), ("dec_g", "deg"), ("vg", "km/s"), ("v_init", "km/s")):
        e = s.get(name)
        if e and e.get("median") is not None and math.isfinite(e["median"]):
            parts.append(f"{name} {e['median']:.4f} +- {e['sd']:.4f} {unit}")
    if parts:
        lines.append("model average: " + ", ".join(parts))
    for w in d.get("warnings", []):
        lines.append(f"WARNING: {w}")
    return "\n".join(lines)


def _reff(dt, n_samples: int) -> float:
    """Relative efficiency of the log-likelihood draws: mean bulk ESS of the parameters (the
    DataTree's ``sample_stats.ess_bulk``) over the number of draws, in (0, 1]."""
    ss = dt["sample_stats"] if "sample_stats" in dt.children else None
    ess = np.asarray(ss["ess_bulk"].values, float) if ss is not None and "ess_bulk" in ss \
        else np.array([])
    ess = ess[np.isfinite(ess) & (ess > 0)]
    if not ess.size:
        return 1.0
    return float(min(1.0, max(float(np.mean(ess)) / max(n_samples, 1), 1e-6)))


def loo_of(dt, points=None, var_name: str = POINTWISE_VAR):
    """PSIS-LOO (``arviz.loo``, pointwise) of a posterior DataTree's ``log_likelihood``
    variable ``var_name`` on the point labels ``points`` (default all), with ``r_eff`` from the
    parameters' ESS."""
    import arviz as az

    if "log_likelihood" not in dt.children or var_name not in dt["log_likelihood"]:
        raise ValidationError(
            f"the posterior of model {dt.attrs.get('model', '?')!r} has no pointwise "
            f"log-likelihood {var_name!r} (sampled with pointwise=False, or a model without the "
            "pointwise hook: bayesmeteor.inference.likelihoods.base)")
    ds = dt["log_likelihood"].to_dataset()[[var_name]]
    if points is not None:
        ds = ds.sel(point=list(points))
    n = int(ds.sizes["chain"] * ds.sizes["draw"])
    tree = xr.DataTree.from_dict({"log_likelihood": ds})
    with warnings.catch_warnings():
        # arviz's Pareto-k warning: compare_datatrees reports the points per model itself
        warnings.filterwarnings("ignore", message=".*Pareto distribution.*")
        return az.loo(tree, pointwise=True, var_name=var_name, reff=_reff(dt, n))


def _flat(dt, name) -> np.ndarray:
    return np.asarray(dt["posterior"][name].values, float).reshape(-1)


def model_average(trees: dict, weights: dict, rng: np.random.Generator, n: int | None = None,
                  names=AVERAGED) -> dict:
    """The weights' mixture of the posteriors ``trees`` (module docstring, step 3):
    ``{"draws": {name: (n,)}, "summary": {name: {median, sd, ci_68, ci_95, units}},
    "n": {model: draws}}``; models without a variable are left out of its mixture."""
    from bayesmeteor.inference.sampling.results import summary

    models = [m for m in trees if weights.get(m, 0.0) > 0]
    w = np.array([weights[m] for m in models], float)
    w = w / w.sum()
    sizes = {m: int(trees[m]["posterior"].sizes["chain"] * trees[m]["posterior"].sizes["draw"])
             for m in models}
    n_total = int(n) if n is not None else min(DEFAULT_AVERAGE_DRAWS, min(sizes.values()))
    counts = rng.multinomial(n_total, w)
    picks = {m: rng.choice(sizes[m], size=c, replace=c > sizes[m]) for m, c in
             zip(models, counts)}
    draws = {}
    for name in names:
        if not all(name in trees[m]["posterior"] for m in models):
            continue
        draws[name] = np.concatenate([_flat(trees[m], name)[picks[m]] for m in models])
    post = xr.Dataset({k: (("chain", "draw"), v[None, :]) for k, v in draws.items()})
    first = trees[models[0]]["posterior"]
    for k in draws:
        post[k].attrs = {a: first[k].attrs[a] for a in ("units", "circular")
                         if a in first[k].attrs}
    s = summary(xr.DataTree.from_dict({"posterior": post}), ess=False)
    stats = {k: {q: e.get(q) for q in ("median", "sd", "ci_68", "ci_95", "units")}
             for k, e in s["variables"].items()}
    if "radiant_covariance" in s:
        stats["radiant_covariance"] = s["radiant_covariance"]
    return {"draws": draws, "summary": stats, "n": {m: int(c) for m, c in zip(models, counts)}}


def compare_datatrees(trees: dict, *, method: str = "stacking", seed=None,
                      n_average: int | None = None) -> ModelComparison:
    """Compare posterior DataTrees ``{model: DataTree}`` of one event by PSIS-LOO and average
    them (module docstring); ``seed`` seeds the mixture's draws."""
    import arviz as az

    if method not in WEIGHT_METHODS:
        raise ValidationError(f"method = {method!r}: use one of {list(WEIGHT_METHODS)}")
    if len(trees) < 2:
        raise ValidationError(f"a comparison needs at least 2 models, got {list(trees)}")
    tags = {}
    for m, dt in trees.items():
        if "log_likelihood" not in dt.children:
            raise ValidationError(f"model {m!r}: its DataTree has no log_likelihood group "
                                  "(sampled with pointwise=False?)")
        tags[m] = str(dt["log_likelihood"].attrs.get("pointwise_data", ""))
    if len(set(tags.values())) > 1:
        raise ValidationError(
            f"models {tags} give pointwise log-likelihoods of different data: the kinematic "
            f"models ({LOS_2D!r}) score both components of every line of sight, ip/los one "
            "cross-track component per ray, so their elpd are not comparable; compare models "
            "of one kind")
    events = {str(dt.attrs.get("event", "")) for dt in trees.values()}
    if len(events) > 1:
        raise ValidationError(f"the DataTrees are posteriors of different events {events}")
    labels = {m: [str(p) for p in dt["log_likelihood"]["point"].values]
              for m, dt in trees.items()}
    common = set.intersection(*(set(v) for v in labels.values()))
    points = [p for p in labels[next(iter(trees))] if p in common]
    if len(points) < 2:
        raise ValidationError(f"the models share {len(points)} points: nothing to compare")
    left_out = {m: len(v) - len(points) for m, v in labels.items()}
    warns = []
    if any(left_out.values()):
        warns.append("points left out of the comparison (not used by every model: different "
                     f"outlier masks): {', '.join(f'{m} {k}' for m, k in left_out.items() if k)}")
    loos = {m: loo_of(dt, points) for m, dt in trees.items()}
    df = az.compare(loos, method=method, round_to="none")
    table = []
    for m, row in df.iterrows():
        lo = loos[m]
        k = np.asarray(lo.pareto_k.values, float)
        thr = float(lo.good_k)
        table.append({"model": str(m), "rank": int(row["rank"]), "elpd_loo": float(row["elpd"]),
                      "se": float(row["se"]), "p_loo": float(row["p"]),
                      "elpd_diff": float(row["elpd_diff"]), "dse": float(row["dse"]),
                      "weight": float(row["weight"]), "n_points": len(points),
                      "n_high_k": int(np.sum(k > thr)), "max_k": float(np.max(k)),
                      "k_threshold": thr,
                      "converged": bool(int(trees[m].attrs.get("converged", 0)))})
        if table[-1]["n_high_k"]:
            warns.append(f"{m}: {table[-1]['n_high_k']} point(s) with Pareto k > {thr:.2f} "
                         f"(max {table[-1]['max_k']:.2f}): their LOO estimate is unreliable "
                         "(influential points)")
        if not table[-1]["converged"]:
            warns.append(f"{m}: the sampler did not meet its convergence rule")
    weights = {r["model"]: r["weight"] for r in table}
    best = max(table, key=lambda r: (r["weight"], r["elpd_loo"]))["model"]
    if len(table) > 1:
        second = sorted(table, key=lambda r: -r["elpd_loo"])[1]
        if second["elpd_diff"] > -2.0 * second["dse"]:
            warns.append(f"{table[0]['model']} and {second['model']} predict about equally "
                         f"well (elpd difference {-second['elpd_diff']:.1f} +- "
                         f"{second['dse']:.1f}): prefer the model average")
    ss = seed if isinstance(seed, np.random.SeedSequence) else np.random.SeedSequence(seed)
    avg = model_average(trees, weights, np.random.default_rng(ss), n_average)
    return ModelComparison(table, weights, method, best, avg, points, left_out, warns,
                           dict(trees), loos)


def selection_datatree(comparison: ModelComparison) -> xr.DataTree:
    """The DataTree ``sample(event, "auto")`` returns: the selected model's, with the
    comparison (:meth:`ModelComparison.to_dict`, JSON) in the root attribute
    ``model_selection``, ``selected_model`` and ``model_weights``, and the model average's
    draws in the group ``model_average`` (dim ``sample``; attributes: the weights)."""
    dt = comparison.datatrees[comparison.best].copy()
    draws = comparison.average.get("draws", {})
    first = dt["posterior"]
    ds = xr.Dataset({k: (("sample",), v) for k, v in draws.items()})
    for k in draws:
        ds[k].attrs = {a: first[k].attrs[a] for a in ("units", "circular") if a in first[k].attrs}
    ds.attrs = {"weights": json.dumps(comparison.weights), "method": comparison.method,
                "n_per_model": json.dumps(comparison.average.get("n", {}))}
    dt["model_average"] = ds
    dt.attrs = dict(dt.attrs) | {
        "model_selection": json.dumps(comparison.to_dict()),
        "selected_model": comparison.best, "model_weights": json.dumps(comparison.weights)}
    return dt
