"""Applying the pre-atmosphere correction to a :class:`~bayesmeteor.results.solution.Solution`
(:func:`correct_solution`) and to a posterior DataTree of :func:`bayesmeteor.sample`
(:func:`correct_posterior`).

**Solutions.** ``v_init`` becomes ``v_init + dv`` (the direction and the begin point are
kept), the orbit is recomputed at the begin point, and the added variance of ``dv``
(:class:`~.table.Correction`) is propagated linearly: ``J = d(output)/d(v_init)`` by central
differences through :func:`~bayesmeteor.results.orbit.compute_orbits` (steps of one sigma of
``dv``), each stated ``sigma`` becomes ``sqrt(sigma^2 + J^2 var)``, intervals move with their
value and widen by the same amount, the (ra_g cos dec_g, dec_g, V_g) covariance gains
``J J^T var`` and the state covariance ``var R R^T`` in its velocity block. A method without an
uncertainty block (LoS, LoS-FHAV) gets one: its formal radiant covariance and speed sigma
propagated the same way (:func:`formal_uncertainty`), plus the correction; IP (no radiant
covariance) gets only the speed-driven part. Nothing is lost: ``extra["preatmosphere"]`` holds
the correction, the uncorrected ``v_init``, its sigma, orbit and uncertainty block; the JSON
summary is ``uncertainty["preatmosphere"]`` (and ``Solution.to_dict()["preatmosphere"]``).

**Posteriors.** Every draw's ``v_init`` gets its own draw of ``dv`` (lognormal atmosphere plus
the Gaussian method term, seeded by the caller), and ``ra_g``, ``dec_g``, ``vg``, ``a``, ``e``,
``i``, ``q``, ``omega``, ``node`` are recomputed from the draw's apparent radiant at the point
solution's begin point and time; the uncorrected variables are kept as
``<name>_uncorrected``, the correction draws as ``dv_preatmosphere`` (km/s), and the root
attribute ``preatmosphere`` (JSON) says what was applied.
"""

from __future__ import annotations

import copy
import dataclasses
import json
import math
from pathlib import Path

import numpy as np

from bayesmeteor.errors import ValidationError
from bayesmeteor.observations import frames
from bayesmeteor.results.preatmosphere.features import solution_features
from bayesmeteor.results.preatmosphere.table import (
    PreatmosphereError,
    PreatmosphereTable,
    load_table,
)

__all__ = ["correct_solution", "correct_posterior", "formal_uncertainty", "resolve_option",
           "apply_option", "ORBIT_KEYS"]

ORBIT_KEYS = ("ra_geo_deg", "dec_geo_deg", "vg_km_s", "a_au", "e", "i_deg", "q_au", "Q_au",
              "omega_deg", "node_deg", "pi_deg", "true_anomaly_deg", "period_yr",
              "tisserand_jupiter")
"""Orbit quantities of an uncertainty block that depend on the speed."""

_CIRCULAR = {"ra_geo_deg", "ra_app_deg", "omega_deg", "node_deg", "pi_deg", "true_anomaly_deg"}
_CI_Z = {"ci68": 0.9945, "ci95": 1.96}
_POSTERIOR_VARS = {"ra_g": ("ra_geo_deg", 1.0), "dec_g": ("dec_geo_deg", 1.0),
                   "vg": ("vg_m_s", 1e-3), "a": ("a_au", 1.0), "e": ("e", 1.0),
                   "i": ("i_deg", 1.0), "q": ("q_au", 1.0), "omega": ("omega_deg", 1.0),
                   "node": ("node_deg", 1.0)}


# --------------------------------------------------------------------------- option

def resolve_option(value) -> dict | None:
    """``solve(..., preatmosphere=value)``: None for off (``"off"``, None, False); else a dict
    with ``table`` (``"auto"``, a path or a table) and the keywords of
    :func:`correct_solution` (``system``, ``meteoroid_class``, ``use_magnitude``). ``value`` is
    ``"auto"`` (or True), a path to a table, a :class:`~.table.PreatmosphereTable`, or a dict
    of those keys."""
    if value is None or value is False:
        return None
    if isinstance(value, PreatmosphereTable):
        return {"table": value}
    if isinstance(value, dict):
        extra = set(value) - {"table", "system", "meteoroid_class", "use_magnitude"}
        if extra:
            raise PreatmosphereError(f"preatmosphere options {sorted(extra)} are unknown; use "
                                     "table, system, meteoroid_class, use_magnitude")
        return {"table": "auto"} | dict(value)
    if value is True:
        return {"table": "auto"}
    if isinstance(value, (str, Path)):
        key = str(value).strip()
        if key.lower() == "off":
            return None
        if key.lower() == "auto":
            return {"table": "auto"}
        return {"table": Path(key)}
    raise PreatmosphereError(f"preatmosphere={value!r}: use 'off', 'auto', a table path or a "
                             "dict(table=, system=, meteoroid_class=)")


def apply_option(solution, event, value, seed=None, summarize=None):
    """The hook of :func:`bayesmeteor.solve`: ``solution`` corrected as ``value`` asks
    (:func:`resolve_option`), or unchanged for off."""
    opt = resolve_option(value)
    if opt is None:
        return solution
    if str(getattr(solution, "method", "")).lower() in NOT_CORRECTED:
        raise ValidationError(
            f"method {solution.method!r}: preatmosphere={value!r} does not apply: the physical "
            "ablation posterior models the drag above the first point itself (its v_inf); "
            "use preatmosphere='off'")
    return correct_solution(solution, event, seed=_draw_seed(seed), summarize=summarize, **opt)


NOT_CORRECTED = ("bayes-ablation",)
"""Methods whose answer already includes the speed lost above the first detected point."""

_SPAWN_KEY = 0x9A7  # the correction's draws: a stream of their own, apart from the method's


def _draw_seed(seed):
    """The seed of the correction's draws, derived from the solve's ``seed``."""
    if seed is None:
        return None
    if isinstance(seed, np.random.SeedSequence):
        return np.random.SeedSequence(seed.entropy, spawn_key=tuple(seed.spawn_key)
                                      + (_SPAWN_KEY,))
    return np.random.SeedSequence(int(seed), spawn_key=(_SPAWN_KEY,))


# --------------------------------------------------------------------------- propagation

def _outputs(sol, X, R, v, t) -> dict:
    """Speed-dependent reported quantities (arrays over rows) of begin states."""
    from bayesmeteor.results.orbit import compute_orbits

    ra, dec = frames.unit_to_radec(R)
    out = {"ra_app_deg": np.atleast_1d(ra), "dec_app_deg": np.atleast_1d(dec),
           "v_init_km_s": np.asarray(v, float) / 1e3}
    o = compute_orbits(sol.reference_utc, X, R, v, time_offset_s=t, invalid="nan")
    for name in ORBIT_KEYS:
        vals = np.asarray(getattr(o, "vg_m_s" if name == "vg_km_s" else name), float)
        out[name] = vals / 1e3 if name == "vg_km_s" else vals
    return out


def _diff(name, a, b):
    d = np.asarray(a, float) - np.asarray(b, float)
    return (d + 180.0) % 360.0 - 180.0 if name in _CIRCULAR else d


def _speed_jacobian(sol, v: float, h: float) -> dict:
    """d(output)/d(v_init) (per m/s) at speed ``v`` by central differences of step ``h``."""
    X = np.repeat(np.asarray(sol.begin_gcrs_m, float)[None], 2, axis=0)
    R = np.repeat(np.asarray(sol.radiant_gcrs, float)[None], 2, axis=0)
    out = _outputs(sol, X, R, np.array([v + h, v - h]), float(sol.begin_time_s))
    return {k: float(_diff(k, a[0], a[1]) / (2.0 * h)) for k, a in out.items()}


def _nominal(sol) -> dict:
    o = sol.orbit
    out = {"ra_app_deg": sol.ra_app_deg, "dec_app_deg": sol.dec_app_deg,
           "v_init_km_s": sol.v_init_m_s / 1e3}
    if o is not None:
        for k in ORBIT_KEYS:
            val = o.vg_m_s / 1e3 if k == "vg_km_s" else getattr(o, k, None)
            out[k] = None if val is None else float(val)
    return out


def formal_uncertainty(solution) -> dict | None:
    """An uncertainty block for a solution without one (LoS, LoS-FHAV): the formal covariance
    of the apparent radiant (``radiant_covariance``) and the speed sigma
    (``v_init_sigma_m_s``, 0 if NaN) propagated linearly (central differences through
    compute_orbits) to the apparent and geocentric radiant, V_g and the elements, in the Monte
    Carlo block's layout (``{"sigma", "ci95"}`` per key, ``covariance`` of
    (ra_g cos dec_g, dec_g, V_g), ``state_covariance``). The begin point's own uncertainty is
    not included. None without a radiant covariance or an orbit."""
    sol = solution
    C = sol.radiant_covariance
    if C is None or sol.orbit is None:
        return None
    R0 = np.asarray(sol.radiant_gcrs, float)
    e1 = np.cross(R0, [0.0, 0.0, 1.0])
    if np.linalg.norm(e1) < 1e-8:
        e1 = np.cross(R0, [1.0, 0.0, 0.0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(R0, e1)
    E = np.stack([e1, e2], axis=1)
    Cab = E.T @ np.asarray(C, float) @ E
    sv = float(sol.v_init_sigma_m_s) if math.isfinite(sol.v_init_sigma_m_s) else 0.0
    Cin = np.zeros((3, 3))
    Cin[:2, :2], Cin[2, 2] = Cab, sv * sv
    h = np.array([max(math.sqrt(max(Cab[0, 0], 0.0)), 1e-9),
                  max(math.sqrt(max(Cab[1, 1], 0.0)), 1e-9), max(sv, 1e-3)])
    X0, v0 = np.asarray(sol.begin_gcrs_m, float), float(sol.v_init_m_s)
    Rs, vs = [], []
    for i in range(3):
        for sgn in (1.0, -1.0):
            d = np.zeros(3)
            d[i] = sgn * h[i]
            R = R0 + d[0] * e1 + d[1] * e2
            Rs.append(R / np.linalg.norm(R))
            vs.append(v0 + d[2])
    out = _outputs(sol, np.repeat(X0[None], 6, axis=0), np.array(Rs), np.array(vs),
                   float(sol.begin_time_s))
    names = list(out)
    J = np.array([[_diff(k, out[k][2 * i], out[k][2 * i + 1]) / (2 * h[i]) for i in range(3)]
                  for k in names])
    Co = J @ Cin @ J.T
    nominal = _nominal(sol)
    block = {"method": "formal", "note": "formal radiant covariance and speed sigma of the "
             "fit, propagated linearly through compute_orbits (begin point fixed; no clock-"
             "offset or model error); ci95 = value +- 1.96 sigma; RA sigmas in degrees of RA"}
    for n, k in enumerate(names):
        s, val = math.sqrt(max(Co[n, n], 0.0)), nominal.get(k)
        ok = val is not None and math.isfinite(s)
        block[k] = {"sigma": s if math.isfinite(s) else None,
                    "ci95": [val - 1.96 * s, val + 1.96 * s] if ok else None}
    sel = [names.index(k) for k in ("ra_geo_deg", "dec_geo_deg", "vg_km_s")]
    cg = Co[np.ix_(sel, sel)].copy()
    c = math.cos(math.radians(sol.orbit.dec_geo_deg))
    cg[0, :] *= c
    cg[:, 0] *= c
    block["covariance"] = {"names": ["ra_geo_cosdec_deg", "dec_geo_deg", "vg_km_s"],
                           "matrix": cg.tolist()}
    # velocity = -v R: d/d(alpha, beta) = -v e_i, d/dv = -R
    Jv = np.stack([-v0 * e1, -v0 * e2, -R0], axis=1)
    S = np.zeros((6, 6))
    S[3:, 3:] = Jv @ Cin @ Jv.T
    block["state_covariance"] = {"names": ["x_m", "y_m", "z_m", "vx_m_s", "vy_m_s", "vz_m_s"],
                                 "matrix": S.tolist(), "note": "begin point fixed"}
    return block


def _update_block(block: dict, old: dict, new: dict, J: dict, var: float, R) -> dict:
    """The block with the correction's variance ``var`` (m^2/s^2) added along ``J`` and the
    values moved from ``old`` to ``new`` (module docstring)."""
    b = copy.deepcopy(block)
    for k, jk in J.items():
        e = b.get(k)
        if not isinstance(e, dict):
            continue
        add = jk * jk * var
        shift = 0.0
        if old.get(k) is not None and new.get(k) is not None:
            shift = float(_diff(k, new[k], old[k]))
        for f in ("median", "mean", "value"):
            if isinstance(e.get(f), (int, float)):
                e[f] = e[f] + shift
        s = e.get("sigma")
        if isinstance(s, (int, float)) and math.isfinite(s):
            e["sigma"] = math.sqrt(s * s + add)
        for ci, z in _CI_Z.items():
            iv = e.get(ci)
            if isinstance(iv, list) and len(iv) == 2 and None not in iv:
                hw = 0.5 * (iv[1] - iv[0])
                grow = math.sqrt(hw * hw + z * z * add) - hw
                e[ci] = [iv[0] + shift - grow, iv[1] + shift + grow]
    cov = b.get("covariance")
    if isinstance(cov, dict) and cov.get("names", [])[:3] == ["ra_geo_cosdec_deg", "dec_geo_deg",
                                                              "vg_km_s"]:
        c = math.cos(math.radians(new.get("dec_geo_deg") or 0.0))
        j = np.array([J.get("ra_geo_deg", 0.0) * c, J.get("dec_geo_deg", 0.0),
                      J.get("vg_km_s", 0.0)])
        m = np.asarray(cov["matrix"], float)
        m[:3, :3] += np.outer(j, j) * var
        cov["matrix"] = m.tolist()
        if cov.get("center") is not None and all(new.get(k) is not None for k in
                                                 ("ra_geo_deg", "dec_geo_deg", "vg_km_s")):
            ctr = list(cov["center"])
            for i, k in enumerate(("ra_geo_deg", "dec_geo_deg", "vg_km_s")):
                ctr[i] = ctr[i] + float(_diff(k, new[k], old[k]))
            cov["center"] = ctr
    st = b.get("state_covariance")
    if isinstance(st, dict) and st.get("matrix") is not None:
        m = np.asarray(st["matrix"], float)
        if m.shape == (6, 6):
            m[3:, 3:] += var * np.outer(R, R)
            st["matrix"] = m.tolist()
    return b


def _stated_sigma(sol) -> float | None:
    s = sol.v_init_sigma_m_s
    if s is not None and math.isfinite(s):
        return float(s)
    unc = sol.uncertainty if isinstance(sol.uncertainty, dict) else {}
    e = unc.get("v_init_km_s")
    if isinstance(e, dict) and isinstance(e.get("sigma"), (int, float)):
        return float(e["sigma"]) * 1e3
    return None


# --------------------------------------------------------------------------- solutions

def extrapolation_warning(corr, system: str) -> str:
    """The headline warning of a correction whose meteor is outside the table's training."""
    return (f"pre-atmosphere correction EXTRAPOLATED: this meteor is outside the training range "
            f"of the table's {system!r} entry ({', '.join(corr.info['outside_training'])}); "
            "the table was learned from simulated meteors of three systems, 14-68 km/s: the "
            "applied dv and its sigma are not calibrated for it")


def _features(sol, event):
    try:
        return solution_features(sol, event)
    except PreatmosphereError:
        raise
    except ValidationError as exc:
        raise PreatmosphereError(f"solution of {sol.event_name!r} ({sol.method}) cannot be "
                                 f"corrected: {exc}") from exc


def correct_solution(solution, event=None, table="auto", *, system: str | None = None,
                     meteoroid_class: str = "any", use_magnitude: bool = True, seed=None,
                     summarize=None):
    """A copy of ``solution`` with the pre-atmosphere correction applied (module docstring).

    Parameters
    ----------
    solution : Solution
        Any method's; ``solution.method`` picks the method term.
    event : Event, optional
        The solved event: its magnitudes give the peak-magnitude feature and its stations the
        system choice (without it the ``no_mag`` variant is used).
    table : "auto", path, mapping or PreatmosphereTable
    system, meteoroid_class : str
        Table entry (default: chosen by :meth:`~.table.PreatmosphereTable.select_system`;
        class ``"any"``).
    use_magnitude : bool
        Use the magnitude variant when the event has magnitudes.
    seed : for the draws of a posterior (``extra["posterior"]``, bayes-* methods).
    summarize : callable, optional
        ``DataTree -> uncertainty block`` for bayes-* solutions (``solve`` passes
        :func:`bayesmeteor.inference.sample.posterior_summary`); without it their block is
        updated linearly like the others.
    """
    sol = solution
    if isinstance(sol.extra, dict) and "preatmosphere" in sol.extra:
        raise PreatmosphereError(f"solution of {sol.event_name!r} ({sol.method}) is already "
                                 "corrected for the pre-atmosphere deceleration")
    tab = load_table(table)
    name, reason = tab.select_system(event, sol, system)
    feats = _features(sol, event)
    stated = _stated_sigma(sol)
    corr = tab.predict(feats, name, meteoroid_class, method=sol.method,
                       stated_sigma_m_s=stated, use_magnitude=use_magnitude)
    dv, var = corr.mean, corr.variance
    v_new = float(sol.v_init_m_s) + dv
    new = dataclasses.replace(sol)
    new.v_init_m_s = v_new
    new.v_init_sigma_m_s = math.sqrt((stated or 0.0) ** 2 + var)
    new.warnings = list(sol.warnings) + [f"pre-atmosphere correction: {w}"
                                         for w in corr.info["warnings"]]
    if corr.info.get("outside_training"):
        new.warnings.append(extrapolation_warning(corr, name))
    if sol.orbit is not None:
        from bayesmeteor.results.orbit import compute_orbit

        try:
            new.orbit = compute_orbit(sol.reference_utc, sol.begin_gcrs_m, sol.radiant_gcrs,
                                      v_new, time_offset_s=sol.begin_time_s)
        except ValidationError as exc:
            raise PreatmosphereError(f"orbit of the corrected speed {v_new / 1e3:.3f} km/s: "
                                     f"{exc}") from exc
    summary = corr.to_dict() | {
        "table": tab.source, "table_version": tab.version, "system_reason": reason,
        "v_init_uncorrected_km_s": sol.v_init_m_s / 1e3,
        "v_init_sigma_uncorrected_km_s": None if stated is None else stated / 1e3,
        "vg_uncorrected_km_s": None if sol.orbit is None else sol.orbit.vg_m_s / 1e3,
        "radiant_geocentric_uncorrected": None if sol.orbit is None else {
            "ra_deg": sol.orbit.ra_geo_deg, "dec_deg": sol.orbit.dec_geo_deg}}
    extra = dict(sol.extra)
    old_block = sol.uncertainty
    post = extra.get("posterior")
    if post is not None and hasattr(post, "children"):
        dt = correct_posterior(post, sol, event, tab, system=name,
                               meteoroid_class=meteoroid_class, use_magnitude=use_magnitude,
                               seed=seed, correction=corr)
        extra["posterior"] = dt
        block = summarize(dt) if summarize is not None else None
    else:
        block = None
    if block is None and new.orbit is not None:
        base = old_block if isinstance(old_block, dict) else formal_uncertainty(sol)
        h = max(math.sqrt(var), 1.0)
        J = _speed_jacobian(new, v_new, h)
        if base is not None:
            block = _update_block(base, _nominal(sol), _nominal(new), J, var,
                                  np.asarray(sol.radiant_gcrs, float))
        else:
            # IP: no radiant covariance; only what the speed's variance implies.
            nom = _nominal(new)
            block = {"method": "preatmosphere-only", "note": "the method states no radiant "
                     "uncertainty; only the speed variance (correction) is propagated"}
            for k, jk in J.items():
                s = abs(jk) * math.sqrt(var)
                if nom.get(k) is not None:
                    block[k] = {"sigma": s, "ci95": [nom[k] - 1.96 * s, nom[k] + 1.96 * s]}
    if block is not None:
        block = dict(block)
        block["preatmosphere"] = summary
    new.uncertainty = block
    extra["preatmosphere"] = summary | {"uncorrected": {
        "v_init_m_s": sol.v_init_m_s, "v_init_sigma_m_s": sol.v_init_sigma_m_s,
        "orbit": sol.orbit, "uncertainty": old_block}, "correction": corr}
    new.extra = extra
    return new


# --------------------------------------------------------------------------- posteriors

def correct_posterior(dt, solution, event=None, table="auto", *, system: str | None = None,
                      meteoroid_class: str = "any", method: str | None = None,
                      use_magnitude: bool = True, seed=None, correction=None):
    """A copy of the posterior DataTree ``dt`` of :func:`bayesmeteor.sample` with every draw's
    ``v_init`` corrected by its own draw of ``dv`` and the geocentric quantities recomputed
    (module docstring).

    ``solution`` is the point solution the posterior was built around (its begin point and time
    are used for every draw, its features for the correction; ``solve(event, "bayes-<model>")``
    returns it with the DataTree in ``extra["posterior"]``). ``method`` picks the method term
    (default ``"bayes-" + dt.attrs["model"]``). ``seed`` seeds the draws of ``dv``
    (``numpy.random.default_rng``). ``correction``: a precomputed
    :class:`~.table.Correction` (then the table is not consulted).
    """
    if "posterior" not in dt.children:
        raise PreatmosphereError("the DataTree has no 'posterior' group")
    ds = dt["posterior"].to_dataset()
    missing = [k for k in ("v_init", "ra_app", "dec_app") if k not in ds]
    if missing:
        raise PreatmosphereError(f"the posterior has no {missing}: not a DataTree of "
                                 "bayesmeteor.sample for a meteor event")
    if "v_init_uncorrected" in ds:
        raise PreatmosphereError("the posterior is already corrected for the pre-atmosphere "
                                 "deceleration")
    v = np.asarray(ds["v_init"].values, float) * 1e3
    shape = v.shape
    v = v.ravel()
    ok = np.isfinite(v)
    if correction is None:
        tab = load_table(table)
        name, reason = tab.select_system(event, solution, system)
        meth = method or ("bayes-" + str(dt.attrs.get("model", "")))
        sd = float(np.std(v[ok])) if ok.sum() > 1 else None
        correction = tab.predict(_features(solution, event), name, meteoroid_class,
                                 method=meth, stated_sigma_m_s=sd, use_magnitude=use_magnitude)
        correction.info["system_reason"] = reason
    rng = np.random.default_rng(seed)
    dv = correction.draws(rng, v.size)
    vc = v + dv
    R = frames.radec_to_unit(np.asarray(ds["ra_app"].values, float).ravel(),
                             np.asarray(ds["dec_app"].values, float).ravel())
    good = ok & np.all(np.isfinite(R), axis=1) & (vc > 0)
    new = {k: np.full(v.size, np.nan) for k in _POSTERIOR_VARS}
    if good.any():
        from bayesmeteor.results.orbit import compute_orbits

        o = compute_orbits(solution.reference_utc, np.asarray(solution.begin_gcrs_m, float),
                           R[good], vc[good], time_offset_s=float(solution.begin_time_s),
                           invalid="nan")
        for k, (field, f) in _POSTERIOR_VARS.items():
            new[k][good] = np.asarray(getattr(o, field), float) * f
    out = ds.copy()
    dims = ds["v_init"].dims
    for k in ("v_init",) + tuple(_POSTERIOR_VARS):
        if k not in ds:
            continue
        out[f"{k}_uncorrected"] = ds[k].copy()
        vals = vc / 1e3 if k == "v_init" else new[k]
        out[k] = (ds[k].dims, vals.reshape(shape), dict(ds[k].attrs))
    out["dv_preatmosphere"] = (dims, (dv / 1e3).reshape(shape), {"units": "km/s"})
    res = dt.copy()
    res["posterior"] = out
    res.attrs = dict(dt.attrs) | {"preatmosphere": json.dumps(
        _jsonable(correction.to_dict() | {"seed": None if seed is None else str(seed)}))}
    return res


def _jsonable(x):
    from bayesmeteor.jsonable import to_jsonable

    return to_jsonable(x)
