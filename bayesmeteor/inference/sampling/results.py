"""The posterior as an ArviZ 1.x :class:`xarray.DataTree`, its summary, and netCDF I/O.

Layout of :func:`build_datatree`
--------------------------------
* ``posterior``: one variable per model parameter and per derived quantity, dims
  ``(chain, draw[, <name>_dim_k])``. As with ``arviz_base.from_emcee``, a chain is one walker:
  ``chain = ensemble * n_walkers + walker``, with non-index coordinates ``ensemble`` and
  ``walker`` on ``chain``. Only post-burn-in (thinned) steps are kept; ``draw`` holds the step
  number in the emcee chain. Each variable has a ``units`` attribute; circular angles
  (``ra_g``, ``ra_app``, ``omega``, ``node``) carry ``circular = 1``.
* ``warmup_posterior`` (only with ``save_warmup=True``): the burn-in steps, same layout.
* ``sample_stats``: ``lp`` (log posterior), ``log_likelihood``, ``log_prior`` (chain, draw);
  ``acceptance_fraction`` (chain); ``tau``, ``n_over_tau``, ``ess_bulk``, ``ess_tail``,
  ``ess_tau`` and, with several ensembles, ``rhat_ensembles`` (param); ``tau_history``
  (check, param).
* ``log_likelihood`` (models with the pointwise hook, unless ``pointwise=False``): the
  log-likelihood of every measured point under the posterior draws (every k-th step, at most
  :data:`POINTWISE_MAX_DRAWS` draws, :func:`pointwise_slice`), one variable per data term
  (``astrometry``: both components of a point's line of sight together), dims ``(chain, draw,
  point)`` with the ``point`` labels ``"<station>:<frame index>"`` (and ``point_station``,
  ``point_frame``; a variable of other data, e.g. the ablation model's ``photometry``, has its
  own point dim, the model's ``pointwise_dims``); attribute ``pointwise_data`` (what the
  astrometric values are the density of:
  :mod:`bayesmeteor.inference.likelihoods.base`). ``arviz.loo`` reads it. Memory: 8 bytes per
  draw and point (20000 draws x 40 points: 6.4 MB).
* ``observed_data`` / ``constant_data``: the model's hooks.
* root attributes: bayesmeteor version, model name, parameter names and units, priors (JSON),
  seed and seed entropy, moves, walkers, ensembles, n_steps, burn_in, thin, converged (0/1),
  the reason, tau, and the settings of the stopping rule.

``az.summary``, ``az.ess`` work on it; :func:`to_netcdf` / :func:`from_netcdf` round-trip it
(h5netcdf engine).
"""

from __future__ import annotations

import datetime
import json
import math

import numpy as np
import xarray as xr

from bayesmeteor._version import __version__
from bayesmeteor.errors import ValidationError

__all__ = [
    "build_datatree",
    "pointwise_slice",
    "POINTWISE_MAX_DRAWS",
    "summary",
    "format_summary",
    "radiant_offsets",
    "unwrap_deg",
    "to_netcdf",
    "from_netcdf",
    "CIRCULAR_DEFAULT",
]

#: Variables treated as angles on a circle (deg) unless the DataTree says otherwise.
CIRCULAR_DEFAULT = ("ra_g", "ra_app", "omega", "node")


def _jsonable(obj):
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.generic):
        return obj.item()
    return obj


def _netcdf_attr(v):
    """Attributes netCDF can store: str, numbers, 1-D numeric arrays (bool -> int)."""
    if isinstance(v, bool | np.bool_):
        return int(v)
    if v is None:
        return ""
    if isinstance(v, list | tuple) and v and all(isinstance(x, str) for x in v):
        return json.dumps(list(v))
    if isinstance(v, dict):
        return json.dumps(_jsonable(v))
    return v


def _group_attrs() -> dict:
    import emcee

    return {"created_at": datetime.datetime.now(datetime.UTC).isoformat(),
            "inference_library": "emcee", "inference_library_version": emcee.__version__,
            "creation_library": "bayesmeteor", "creation_library_version": __version__}


def _hook_dataset(data: dict, group: str) -> xr.Dataset:
    ds = xr.Dataset()
    for name, value in (data or {}).items():
        if isinstance(value, xr.DataArray):
            ds[name] = value
        elif isinstance(value, tuple) and len(value) == 2 and isinstance(value[0], tuple | list):
            ds[name] = (tuple(value[0]), np.asarray(value[1]))
        else:
            arr = np.atleast_1d(np.asarray(value))
            ds[name] = (tuple(f"{name}_dim_{k}" for k in range(arr.ndim)), arr)
    ds.attrs.update(_group_attrs())
    return ds


def _chain_coords(n_ens, n_walkers, steps):
    chain = np.arange(n_ens * n_walkers)
    return {"chain": chain, "draw": np.asarray(steps, dtype=np.int64),
            "ensemble": ("chain", chain // n_walkers), "walker": ("chain", chain % n_walkers)}


def _by_chain(arr):
    """(E, T, W, ...) -> (E*W, T, ...)."""
    arr = np.asarray(arr)
    e, t, w = arr.shape[:3]
    return np.moveaxis(arr, 2, 1).reshape((e * w, t) + arr.shape[3:])


def _posterior_dataset(result, sl, model, derived, units):
    chain = result.chain[:, sl]
    steps = np.arange(result.chain.shape[1])[sl]
    n_ens, n_t, n_w, ndim = chain.shape
    coords = _chain_coords(n_ens, n_w, steps)
    by_chain = _by_chain(chain)
    data = {}
    for k, name in enumerate(result.param_names):
        data[name] = xr.Variable(("chain", "draw"), by_chain[:, :, k],
                                 attrs={"units": units[k]})
    if derived and model is not None and n_t:
        flat = by_chain.reshape(-1, ndim)
        der_units = dict(getattr(model, "derived_units", {}) or {})
        circ = set(getattr(model, "circular_derived", CIRCULAR_DEFAULT))
        cache = getattr(result, "derived_cache", None)
        d = result.diagnostics
        use_cache = (cache is not None and model is result.model
                     and sl == slice(d.burn_in, None, d.thin))
        for name, arr in (cache if use_cache else model.derived(flat)).items():
            arr = np.asarray(arr)
            if arr.shape[:1] != (flat.shape[0],):
                raise ValidationError(f"derived()[{name!r}] has shape {arr.shape}; expected "
                                      f"({flat.shape[0]}, ...)")
            if name in data:
                raise ValidationError(f"derived variable {name!r} clashes with a parameter")
            arr = arr.reshape((n_ens * n_w, n_t) + arr.shape[1:])
            dims = ("chain", "draw") + tuple(f"{name}_dim_{k}" for k in range(arr.ndim - 2))
            attrs = {"units": der_units.get(name, "")}
            if name in circ:
                attrs["circular"] = 1
            data[name] = xr.Variable(dims, arr, attrs=attrs)
    ds = xr.Dataset(data, coords=coords)
    ds.attrs.update(_group_attrs())
    return ds


POINTWISE_MAX_DRAWS = 20_000
"""``pointwise=True`` keeps every k-th step of the posterior in the ``log_likelihood`` group, k
the smallest giving at most this many draws (walkers x steps): PSIS-LOO's precision follows
the effective sample size (~1000-3000 here), which thinning by a fraction of tau keeps."""


def pointwise_slice(result, post_sl, pointwise) -> slice | None:
    """The chain steps of the ``log_likelihood`` group: ``pointwise`` True (every k-th step of
    the posterior ``post_sl``, at most :data:`POINTWISE_MAX_DRAWS` draws), an int k >= 1 (every
    k-th), or False/0 (none)."""
    if pointwise is False or pointwise is None:
        return None
    steps = np.arange(result.chain.shape[1])[post_sl]
    if not steps.size:
        return None
    if pointwise is True:
        n_chain = result.chain.shape[0] * result.chain.shape[2]
        k = max(1, math.ceil(steps.size * n_chain / POINTWISE_MAX_DRAWS))
    else:
        if isinstance(pointwise, float) and not pointwise.is_integer():
            raise ValidationError(f"pointwise = {pointwise!r}: use True, False or a thinning "
                                  "factor >= 1")
        k = int(pointwise)
        if k < 1:
            return None
    # the last steps kept, so that the group ends where the posterior does
    start = int(steps[0] + (steps.size - 1) % k * (post_sl.step or 1))
    return slice(start, None, k * (post_sl.step or 1))


def _pointwise_dataset(result, sl, model) -> xr.Dataset | None:
    """The ``log_likelihood`` group: the model's pointwise hook on the draws ``sl``."""
    chain = result.chain[:, sl]
    n_ens, n_t, n_w, ndim = chain.shape
    if not n_t:
        return None
    values = model.log_likelihood_pointwise(_by_chain(chain).reshape(-1, ndim))
    if not values:
        return None
    coords = dict(model.pointwise_coords() or {})
    dims = dict(getattr(model, "pointwise_dims", None) or {})
    steps = np.arange(result.chain.shape[1])[sl]
    data = {}
    for name, arr in values.items():
        arr = np.asarray(arr, dtype=float)
        if arr.ndim != 2 or arr.shape[0] != n_ens * n_w * n_t:
            raise ValidationError(f"log_likelihood_pointwise()[{name!r}] has shape {arr.shape};"
                                  f" expected ({n_ens * n_w * n_t}, n_points)")
        data[name] = (("chain", "draw", dims.get(name, "point")),
                      arr.reshape(n_ens * n_w, n_t, -1))
    # index coordinates of the point dims; the others (station, frame) along "point" unless
    # given as (dim, values)
    used = {v[0][2] for v in data.values()}
    pc = {}
    for k, v in coords.items():
        if k in used:
            pc[k] = np.asarray(v)
        elif isinstance(v, tuple):
            pc[k] = (v[0], np.asarray(v[1]))
        else:
            pc[k] = ("point", np.asarray(v))
    ds = xr.Dataset(data, coords=_chain_coords(n_ens, n_w, steps) | pc)
    ds.attrs.update(_group_attrs() | {"pointwise_data": str(getattr(model, "pointwise_data",
                                                                     ""))})
    return ds


def build_datatree(result, model=None, *, derived: bool = True, save_warmup: bool = False,
                   attrs: dict | None = None, pointwise: bool | int = True) -> xr.DataTree:
    """Assemble the DataTree of a :class:`~bayesmeteor.inference.sampling.SamplingResult` (layout in
    the module docstring). ``model`` defaults to ``result.model``; ``derived=False`` skips the
    model's ``derived()`` hook; ``pointwise`` sets the ``log_likelihood`` group's draws
    (:func:`pointwise_slice`: True thinned to at most :data:`POINTWISE_MAX_DRAWS`, an int
    thinning factor, False none); ``attrs`` are added to the root attributes."""
    model = model if model is not None else result.model
    d = result.diagnostics
    units = tuple(result.param_units) or ("",) * len(result.param_names)
    post_sl = slice(d.burn_in, None, d.thin)
    groups = {"posterior": _posterior_dataset(result, post_sl, model, derived, units)}
    if save_warmup and d.burn_in:
        groups["warmup_posterior"] = _posterior_dataset(result, slice(0, d.burn_in), model,
                                                        derived, units)

    pcoords = groups["posterior"].coords
    coords = {k: pcoords[k] for k in ("chain", "draw", "ensemble", "walker")}
    stats = {"lp": (("chain", "draw"), _by_chain(result.log_prob[:, post_sl]))}
    for key, arr in result.blobs.items():
        stats[key] = (("chain", "draw"), _by_chain(arr[:, post_sl]))
    stats["acceptance_fraction"] = (("chain",), d.acceptance_fraction.reshape(-1))
    for key in ("tau", "n_over_tau", "ess_bulk", "ess_tail", "ess_tau"):
        stats[key] = (("param",), np.asarray(getattr(d, key), float))
    if d.rhat is not None:
        stats["rhat_ensembles"] = (("param",), np.asarray(d.rhat, float))
    stats["tau_history"] = (("check", "param"), d.tau_history)
    ss = xr.Dataset(stats, coords=coords | {"param": list(result.param_names),
                                            "check_step": ("check", d.check_steps)})
    ss.attrs.update(_group_attrs() | d.to_attrs())
    groups["sample_stats"] = ss

    ll_sl = pointwise_slice(result, post_sl, pointwise) if model is not None else None
    if ll_sl is not None:
        ll = _pointwise_dataset(result, ll_sl, model)
        if ll is not None:
            groups["log_likelihood"] = ll
    if model is not None:
        obs, const = model.observed_data(), model.constant_data()
        if obs:
            groups["observed_data"] = _hook_dataset(obs, "observed_data")
        if const:
            groups["constant_data"] = _hook_dataset(const, "constant_data")

    root = {
        "bayesmeteor_version": __version__,
        "model": getattr(model, "name", "") or (type(model).__name__ if model else ""),
        "param_names": list(result.param_names), "param_units": list(units),
        "priors": result.priors.describe() if result.priors is not None else "",
    }
    root |= dict(result.settings)
    root |= {k: v for k, v in d.to_attrs().items()
             if k in ("n_steps", "burn_in", "thin", "converged", "convergence_reason", "tau",
                      "n_over_tau")}
    if d.rhat is not None:
        root["rhat_ensembles"] = np.asarray(d.rhat, float)
    if model is not None:
        root |= {f"model_{k}": v for k, v in model.metadata().items()}
    root |= dict(attrs or {})
    dt = xr.DataTree.from_dict(groups)
    dt.attrs = {k: _netcdf_attr(v) for k, v in root.items()}
    return dt


# --------------------------------------------------------------------------- summaries


def unwrap_deg(x, center) -> np.ndarray:
    """Angles (deg) unwrapped to within 180 deg of ``center``."""
    return center + (np.asarray(x, float) - center + 180.0) % 360.0 - 180.0


def _circular_center(x) -> float:
    r = np.radians(x[np.isfinite(x)])
    return math.degrees(math.atan2(np.mean(np.sin(r)), np.mean(np.cos(r)))) % 360.0


def radiant_offsets(ra_deg, dec_deg, *, center=None):
    """Offsets of directions from a centre (default: the median), deg:
    ``(dra cos dec0, ddec)`` with RA unwrapped around the centre and ``dec0`` the centre's
    declination; returns ``(dx, dy, (ra0, dec0))``."""
    ra = np.asarray(ra_deg, float)
    dec = np.asarray(dec_deg, float)
    if center is None:
        c = _circular_center(ra)
        ra0 = float(np.nanmedian(unwrap_deg(ra, c))) % 360.0
        dec0 = float(np.nanmedian(dec))
    else:
        ra0, dec0 = (float(v) for v in center)
    dx = (unwrap_deg(ra, ra0) - ra0) * math.cos(math.radians(dec0))
    return dx, dec - dec0, (ra0, dec0)


def _is_circular(da, name, circular):
    if circular is not None:
        return name in circular
    if "circular" in da.attrs:
        return bool(int(da.attrs["circular"]))
    return name in CIRCULAR_DEFAULT


def summary(dt: xr.DataTree, var_names=None, *, probs=(0.68, 0.95), circular=None,
            ess: bool = True) -> dict:
    """Posterior summary per scalar variable: median, mean, sd, equal-tailed credible intervals
    (``ci_68`` and ``ci_95`` by default), units, bulk ESS (arviz_stats' rank-normalised
    estimator, :mod:`.fastdiag`; walkers as chains); plus the covariance of the geocentric
    radiant ``(ra_g cos dec_g, dec_g)`` (deg^2, about the medians) when both exist.

    Circular variables (see :data:`CIRCULAR_DEFAULT`; a ``circular`` attribute overrides) are
    unwrapped around their circular mean before the quantiles: the median is reported in
    [0, 360) and the interval ends are *not* wrapped, so ``lo <= median <= hi`` always (take
    ``% 360`` for display). NaN draws (e.g. no orbit) are ignored and counted in
    ``valid_fraction``. ``ess=False`` skips the ESS (the costly part on long chains).
    """
    from bayesmeteor.inference.sampling.fastdiag import ess_bulk

    post = dt["posterior"].to_dataset()
    names = list(var_names) if var_names is not None else [
        n for n, v in post.data_vars.items() if v.dims == ("chain", "draw")]
    qs = []
    for p in probs:
        if not 0 < p < 1:
            raise ValidationError(f"credible probability must be in (0, 1), got {p!r}")
        qs += [0.5 - p / 2, 0.5 + p / 2]
    out = {}
    for name in names:
        da = post[name]
        x = np.asarray(da.values, float)
        flat = x.reshape(-1)
        ok = np.isfinite(flat)
        entry = {"units": da.attrs.get("units", ""), "valid_fraction": float(ok.mean())}
        if not ok.any():
            out[name] = entry | {"median": math.nan}
            continue
        circ = _is_circular(da, name, circular)
        vals = flat[ok]
        if circ:
            vals = unwrap_deg(vals, _circular_center(vals))
        med = float(np.median(vals))
        q = np.quantile(vals, qs)
        entry |= {"median": med % 360.0 if circ else med, "mean": float(np.mean(vals)),
                  "sd": float(np.std(vals, ddof=1)) if vals.size > 1 else math.nan,
                  "circular": circ}
        if circ:
            entry["mean"] %= 360.0
            q = q - med + entry["median"]
        for k, p in enumerate(probs):
            entry[f"ci_{100 * p:g}"] = [float(q[2 * k]), float(q[2 * k + 1])]
        if ess and x.shape[1] >= 4 and ok.all():
            xe = unwrap_deg(x, _circular_center(vals)) if circ else x
            entry["ess_bulk"] = ess_bulk(xe)
        out[name] = entry
    result = {"variables": out, "probs": list(probs),
              "n_draws": int(post.sizes["chain"] * post.sizes["draw"]),
              "converged": bool(int(dt.attrs.get("converged", 0)))}
    if "ra_g" in post and "dec_g" in post:
        ra, dec = post["ra_g"].values.reshape(-1), post["dec_g"].values.reshape(-1)
        good = np.isfinite(ra) & np.isfinite(dec)
        if good.sum() > 2:
            dx, dy, (ra0, dec0) = radiant_offsets(ra[good], dec[good])
            cov = np.cov(np.stack([dx, dy]))
            result["radiant_covariance"] = {
                "vars": ["ra_g_cos_dec", "dec_g"], "units": "deg^2",
                "center_deg": [ra0, dec0], "matrix": cov.tolist(),
                "sigma_deg": np.sqrt(np.diag(cov)).tolist(),
                "correlation": float(cov[0, 1] / math.sqrt(cov[0, 0] * cov[1, 1]))
                if cov[0, 0] > 0 and cov[1, 1] > 0 else math.nan}
    return result


def format_summary(s: dict) -> str:
    """Plain-text table of :func:`summary`."""
    probs = s["probs"]
    head = f"{'variable':>12s} {'median':>14s} " + " ".join(
        f"{f'{100 * p:g}% interval':>30s}" for p in probs) + f" {'units':>8s}"
    lines = [head]
    for name, e in s["variables"].items():
        if not math.isfinite(e.get("median", math.nan)):
            lines.append(f"{name:>12s} {'(no valid draws)':>14s}")
            continue
        cis = " ".join(f"{'[' + format(e[f'ci_{100 * p:g}'][0], '.6g') + ', ':>16s}"
                       f"{format(e[f'ci_{100 * p:g}'][1], '.6g') + ']':<14s}" for p in probs)
        lines.append(f"{name:>12s} {e['median']:14.7g} {cis} {e['units']:>8s}")
    rc = s.get("radiant_covariance")
    if rc:
        sx, sy = (3600 * v for v in rc["sigma_deg"])
        lines.append(f"geocentric radiant: sigma(ra cos dec) = {sx:.2f} arcsec, sigma(dec) = "
                     f"{sy:.2f} arcsec, correlation {rc['correlation']:.3f}")
    if not s.get("converged", True):
        lines.append("WARNING: the sampler did not meet its convergence rule")
    return "\n".join(lines)


# --------------------------------------------------------------------------- netCDF


def _engine() -> str:
    for mod, eng in (("h5netcdf", "h5netcdf"), ("netCDF4", "netcdf4")):
        try:
            __import__(mod)
            return eng
        except ImportError:
            continue
    raise ValidationError("saving a DataTree needs a netCDF4 engine: pip install h5netcdf")


def to_netcdf(dt: xr.DataTree, path) -> None:
    """Write the DataTree to a netCDF4/HDF5 file (one netCDF group per DataTree group)."""
    dt.to_netcdf(str(path), engine=_engine())


def from_netcdf(path) -> xr.DataTree:
    """Read a DataTree written by :func:`to_netcdf` (loaded into memory, file closed)."""
    with xr.open_datatree(str(path), engine=_engine()) as dt:
        return dt.load()
