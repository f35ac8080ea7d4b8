"""The correction table: its JSON format, loading, the choice of a system entry, the prediction
of the correction for one meteor, and the fits that make the table (used by
``benchmarks/fit_preatmosphere.py``).

A prediction (:class:`Correction`) has two parts, each with its scatter:

* **atmosphere** ``dv_atm = v_inf - v_b`` (m/s): the speed lost to drag above the begin point,
  with ``v_inf`` the speed the meteoroid would have at the begin point without an atmosphere
  (module docstring of :mod:`bayesmeteor.results.preatmosphere`). Lognormal:
  ``ln dv_atm ~ N(beta . x, s^2)`` with ``x`` the entry's terms (:data:`.features.TERMS`) and a
  constant ``s`` (so the scatter in m/s grows with the correction). Per system and meteoroid
  class, with magnitudes (``with_mag``) or without (``no_mag``).
* **method** ``v_b - v_hat`` (m/s): what the method's own estimate ``v_hat`` misses of the true
  speed at the begin point (a sliding fit or a constant/linear-deceleration model fitted to a
  decelerating meteor reads low). Gaussian: ``N(gamma . x_m, k^2 sigma_hat^2 + s_m^2)`` with
  ``sigma_hat`` the method's stated speed sigma (0 when it states none), ``k >= 1`` and
  ``s_m``: the fitted inflation and floor of the method's speed error. The correction adds
  ``gamma . x_m`` and the variance ``(k^2 - 1) sigma_hat^2 + s_m^2`` beyond what the method
  already states. Per system and method.

The corrected speed is ``v_hat + E[dv_atm] + gamma . x_m``, with the added variance
``Var[dv_atm] + (k^2 - 1) sigma_hat^2 + s_m^2``.
"""

from __future__ import annotations

import copy
import json
import math
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

import numpy as np

from bayesmeteor.errors import ValidationError
from bayesmeteor.results.preatmosphere.features import TERMS, Features, design

__all__ = ["PreatmosphereError", "PreatmosphereTable", "Correction", "load_table",
           "default_table_path", "fit_atmosphere_entry", "fit_method_entry", "TABLE_FORMAT",
           "METHOD_ALIASES", "CLASSES"]

TABLE_FORMAT = "bayesmeteor.preatmosphere"
TABLE_VERSION = 1
DEFAULT_TABLE = "preatmosphere_v1.json"

CLASSES = ("any", "porous", "cometary", "asteroidal")
"""Meteoroid classes of the shipped table (``any``: the three pooled, the default)."""

METHOD_ALIASES = {
    "mc": "los",
    "bayes-los": "los-fhav",
    "bayes-ip": "los-fhav",
    "bayes-mpf-const": "mpf-const",
    "bayes-mpf-linear": "mpf-linear",
    "bayes-mpf-exp": "mpf-exp",
}
"""Methods without a method term of their own and the method whose term they use: Monte Carlo
reports the sliding-fit speed of the LoS pipeline; the geometric posteriors draw the speed from
a constant-speed fit to the first half of the points (a first-half average); the kinematic
posteriors share their classical fit's model. A table may override these."""


class PreatmosphereError(ValidationError):
    """The pre-atmosphere correction cannot be applied as asked: unknown table, system, class
    or method, a table that fails validation, or features it cannot use."""


def default_table_path() -> Path:
    """The table shipped with the package (``bayesmeteor/data/preatmosphere/``)."""
    return Path(str(resources.files("bayesmeteor") / "data" / "preatmosphere" / DEFAULT_TABLE))


@dataclass(frozen=True)
class Correction:
    """The predicted correction of one meteor (speeds m/s). ``atm_ln_mu``, ``atm_ln_sigma``:
    the lognormal of ``dv_atm``; ``atm_mean``, ``atm_sd`` its mean and sd; ``method_bias`` and
    ``method_var`` the method term's mean and added variance; ``mean`` (added to v_init) and
    ``sd`` (square root of the added variance). ``info``: system, class, variant, method term
    used, reasons, extrapolation warnings; ``outside_training``: the terms outside the
    training range (empty when the meteor is inside it)."""

    atm_ln_mu: float
    atm_ln_sigma: float
    method_bias: float
    method_var: float
    info: dict = field(default_factory=dict)

    @property
    def atm_mean(self) -> float:
        return math.exp(self.atm_ln_mu + 0.5 * self.atm_ln_sigma ** 2)

    @property
    def atm_sd(self) -> float:
        s2 = self.atm_ln_sigma ** 2
        return math.sqrt(math.expm1(s2)) * self.atm_mean

    @property
    def mean(self) -> float:
        return self.atm_mean + self.method_bias

    @property
    def variance(self) -> float:
        return self.atm_sd ** 2 + self.method_var

    @property
    def sd(self) -> float:
        return math.sqrt(self.variance)

    def draws(self, rng: np.random.Generator, n: int) -> np.ndarray:
        """``n`` draws of the correction (m/s): lognormal atmosphere plus Gaussian method
        term, independent."""
        atm = np.exp(self.atm_ln_mu + self.atm_ln_sigma * rng.standard_normal(n))
        meth = self.method_bias + math.sqrt(max(self.method_var, 0.0)) * rng.standard_normal(n)
        return atm + meth

    def to_dict(self) -> dict:
        return {"dv_m_s": self.mean, "sigma_m_s": self.sd,
                "atmosphere": {"mean_m_s": self.atm_mean, "sd_m_s": self.atm_sd,
                               "ln_mu": self.atm_ln_mu, "ln_sigma": self.atm_ln_sigma},
                "shortfall": {"bias_m_s": self.method_bias,
                           "added_sd_m_s": math.sqrt(max(self.method_var, 0.0))},
                **copy.deepcopy(self.info)}


def _check_entry(e, where: str, kind: str) -> None:
    if not isinstance(e, dict):
        raise PreatmosphereError(f"{where}: not an object")
    terms, coef = e.get("terms"), e.get("coef")
    if not isinstance(terms, list) or not isinstance(coef, list) or len(terms) != len(coef):
        raise PreatmosphereError(f"{where}: 'terms' and 'coef' must be lists of equal length")
    for t in terms:
        if t not in TERMS:
            raise PreatmosphereError(f"{where}: unknown term {t!r}")
    if not all(isinstance(c, (int, float)) and math.isfinite(c) for c in coef):
        raise PreatmosphereError(f"{where}: 'coef' must be finite numbers")
    keys = ("sigma_ln",) if kind == "atm" else ("k", "s_m_s")
    for key in keys:
        v = e.get(key)
        if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
            raise PreatmosphereError(f"{where}: {key!r} must be a finite number >= 0, got {v!r}")
    fill = e.get("sigma_fill_m_s")
    if kind == "method" and fill is not None and not (
            isinstance(fill, (int, float)) and math.isfinite(fill) and fill > 0):
        raise PreatmosphereError(f"{where}: 'sigma_fill_m_s' must be null or a finite number "
                                 f"> 0, got {fill!r}")


class PreatmosphereTable:
    """A loaded, validated correction table (module docstring; the format is documented in
    docs/guide/methods.md). ``source`` is the file it came from."""

    def __init__(self, data: dict, source: str = ""):
        self.source = source
        where = f"pre-atmosphere table {source or '(in memory)'}"
        if not isinstance(data, dict) or data.get("format") != TABLE_FORMAT:
            raise PreatmosphereError(f"{where}: not a {TABLE_FORMAT!r} table (format "
                                     f"{data.get('format') if isinstance(data, dict) else None!r})")
        if int(data.get("version", -1)) != TABLE_VERSION:
            raise PreatmosphereError(f"{where}: version {data.get('version')!r}; this bayesmeteor "
                                     f"reads version {TABLE_VERSION}")
        systems = data.get("systems")
        if not isinstance(systems, dict) or not systems:
            raise PreatmosphereError(f"{where}: no 'systems'")
        for name, s in systems.items():
            for cls, variants in (s.get("atmosphere") or {}).items():
                for var, e in variants.items():
                    _check_entry(e, f"{where}: systems.{name}.atmosphere.{cls}.{var}", "atm")
            for meth, e in (s.get("methods") or {}).items():
                _check_entry(e, f"{where}: systems.{name}.methods.{meth}", "method")
            if "any" not in (s.get("atmosphere") or {}):
                raise PreatmosphereError(f"{where}: system {name!r} has no 'any' class")
        self.data = data

    @property
    def systems(self) -> list[str]:
        return list(self.data["systems"])

    @property
    def version(self) -> str:
        return str(self.data.get("table_version", self.data.get("version")))

    def classes(self, system: str) -> list[str]:
        return list(self._system(system)["atmosphere"])

    def _system(self, system: str) -> dict:
        s = self.data["systems"].get(str(system).lower())
        if s is None:
            raise PreatmosphereError(f"pre-atmosphere table has no system {system!r}; it has "
                                     f"{self.systems} (pass system= one of them)")
        return s

    # ---------------------------------------------------------------------- system choice
    def select_system(self, event=None, solution=None, system: str | None = None
                      ) -> tuple[str, str]:
        """``(name, reason)`` of the system entry to use: ``system`` if given; else the
        nearest entry by the stations' limiting magnitude when every station states one
        (``Station.meta["lim_mag"]``, as simulated events do); else the nearest by the
        astrometric precision (the stations' ``sigma_arcsec`` if given, else the solution's
        RMS residuals) and frame rate. PreatmosphereError when nothing is known."""
        if system is not None:
            self._system(system)
            return str(system).lower(), "given"
        entries = {k: v.get("system", {}) for k, v in self.data["systems"].items()}
        stations = list(getattr(event, "stations", []) or [])
        lm = [s.meta.get("lim_mag") for s in stations] if stations else []
        if lm and all(isinstance(v, (int, float)) and math.isfinite(v) for v in lm):
            x = float(np.median(lm))
            name = min(entries, key=lambda k: abs(entries[k].get("lim_mag", math.inf) - x))
            return name, f"stations' limiting magnitude {x:+.1f} (nearest: {name})"
        sig = [s.sigma_arcsec for s in stations if getattr(s, "sigma_arcsec", None)]
        what = "stations' sigma_arcsec"
        if not sig and solution is not None:
            sig = [s.rms_arcsec for s in solution.stations
                   if s.rms_arcsec is not None and math.isfinite(s.rms_arcsec)]
            what = "solution's RMS residuals"
        fps = [s.fps for s in stations if getattr(s, "fps", None)]
        if not sig:
            raise PreatmosphereError(
                "cannot tell which observing system this event resembles (no limiting "
                "magnitude, astrometric sigma or residuals): pass system= one of "
                f"{self.systems}")
        x = math.log(max(float(np.median(sig)), 1e-3))
        f = math.log(float(np.median(fps))) if fps else None

        def dist(k):
            e = entries[k]
            d = abs(math.log(e.get("sigma_arcsec", 1.0)) - x)
            if f is not None and e.get("fps"):
                d += 0.25 * abs(math.log(e["fps"]) - f)
            return d

        name = min(entries, key=dist)
        return name, (f"{what} {math.exp(x):.3g} arcsec" + (f", {math.exp(f):.3g} fps"
                                                             if f is not None else "")
                      + f" (nearest: {name}; pass system= to choose)")

    # ---------------------------------------------------------------------- prediction
    def method_key(self, system: str, method: str | None) -> str | None:
        """The method term used for ``method`` (itself, its alias, or None)."""
        if method is None:
            return None
        meths = self._system(system).get("methods") or {}
        key = str(method).lower()
        if key in meths:
            return key
        aliases = dict(METHOD_ALIASES) | dict(self.data.get("method_aliases") or {})
        alias = aliases.get(key)
        return alias if alias in meths else None

    def predict(self, features: Features, system: str, meteoroid_class: str = "any",
                method: str | None = None, stated_sigma_m_s: float | None = None,
                use_magnitude: bool = True) -> Correction:
        """The :class:`Correction` of a meteor with ``features`` seen by ``system``
        (``method``: the method whose estimate is corrected, for its method term; None: the
        atmospheric part only). ``stated_sigma_m_s``: the method's own speed sigma (None or
        NaN: none stated). The ``with_mag`` variant is used when the features have a peak
        magnitude and ``use_magnitude``."""
        s = self._system(system)
        atm = s["atmosphere"]
        cls = str(meteoroid_class).lower()
        if cls not in atm:
            raise PreatmosphereError(f"pre-atmosphere table: system {system!r} has no "
                                     f"meteoroid class {meteoroid_class!r}; it has {list(atm)}")
        variants = atm[cls]
        has_mag = features.peak_abs_mag is not None and math.isfinite(features.peak_abs_mag)
        variant = "with_mag" if (use_magnitude and has_mag and "with_mag" in variants) \
            else "no_mag"
        if variant not in variants:
            raise PreatmosphereError(f"pre-atmosphere table: system {system!r}, class {cls!r} "
                                     f"has no {variant!r} entry (it has {list(variants)})")
        e = variants[variant]
        x = design(features, e["terms"])
        mu = float(np.dot(e["coef"], x))
        outside = _outside(e, e["terms"], x)
        info = {"system": system, "meteoroid_class": cls, "variant": variant,
                "method": method, "method_term": None, "features": features.to_dict(),
                "warnings": [w for _, w in outside], "outside_training": [t for t, _ in outside]}
        corr = Correction(mu, float(e["sigma_ln"]), 0.0, 0.0, info)
        key = self.method_key(system, method)
        if method is not None and key is None:
            info["warnings"].append(f"the table has no method term for {method!r} on "
                                    f"{system!r}: only the atmospheric part is applied")
        if key is None:
            return corr
        m = s["methods"][key]
        try:
            xm = design(features, m["terms"], {"dv_atm_m_s": corr.atm_mean})
        except ValidationError as exc:
            info["warnings"].append(f"method term {key!r} not applied: {exc}")
            return corr
        stated = stated_sigma_m_s is not None and math.isfinite(stated_sigma_m_s) \
            and stated_sigma_m_s > 0
        sig = float(stated_sigma_m_s) if stated else 0.0
        k = max(float(m["k"]), 1.0)
        var = (k * k - 1.0) * sig * sig + float(m["s_m_s"]) ** 2
        fill = m.get("sigma_fill_m_s")
        if not stated and isinstance(fill, (int, float)) and fill > 0:
            # the method states no sigma here though it usually does: its training median
            var += (k * float(fill)) ** 2
            info["warnings"].append(f"{method} states no speed sigma: the method term assumes "
                                    f"the training median {fill:.3g} m/s")
        info["method_term"] = key
        outside = _outside(m, m["terms"], xm)
        info["warnings"] += [w for _, w in outside]
        info["outside_training"] += [t for t, _ in outside if t not in info["outside_training"]]
        xm = _clip_terms(m, m["terms"], xm)
        return Correction(mu, float(e["sigma_ln"]), float(np.dot(m["coef"], xm)), var, info)


CLIPPED_TERMS = ("decel",)
"""Method terms held inside Tukey's far-out fences of their training values
(``[Q1 - 3 IQR, Q3 + 3 IQR]``, the entry's ``clip``), in the fit and in a prediction: the
observed deceleration ``v_fhav - v_avg`` of a failed fit can be tens of km/s, which a linear
term would turn into a correction of kilometres per second."""


def _clip_terms(entry, terms, x) -> np.ndarray:
    clip = entry.get("clip") or {}
    x = np.array(x, float)
    for i, t in enumerate(terms):
        if t in clip:
            x[i] = min(max(x[i], clip[t][0]), clip[t][1])
    return x


def _outside(entry, terms, x) -> list[tuple[str, str]]:
    """``(term, warning)`` of each term of ``x`` outside the entry's training range (or clip)."""
    out = []
    rng = entry.get("ranges") or {}
    clip = entry.get("clip") or {}
    for t, v in zip(terms, x):
        if t in clip and not (clip[t][0] <= v <= clip[t][1]):
            out.append((t, f"feature {t} = {v:.3g} is outside the bulk of the training "
                        f"[{clip[t][0]:.3g}, {clip[t][1]:.3g}]: held at the nearer end"))
            continue
        r = rng.get(t)
        if r and not (r[0] - 1e-9 <= v <= r[1] + 1e-9):
            out.append((t, f"feature {t} = {v:.3g} is outside the training range "
                        f"[{r[0]:.3g}, {r[1]:.3g}]: the correction is extrapolated"))
    return out


def load_table(table="auto") -> PreatmosphereTable:
    """A :class:`PreatmosphereTable` from ``"auto"`` (the shipped table), a path (JSON), a
    mapping, or a table (returned as is). PreatmosphereError naming the file otherwise."""
    if isinstance(table, PreatmosphereTable):
        return table
    if isinstance(table, dict):
        return PreatmosphereTable(table, "(mapping)")
    path = default_table_path() if table in ("auto", None, True) else Path(table)
    try:
        text = path.read_text()
    except OSError as exc:
        raise PreatmosphereError(f"pre-atmosphere table {str(path)!r} cannot be read: "
                                 f"{exc.strerror or exc}") from exc
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise PreatmosphereError(f"pre-atmosphere table {str(path)!r}: invalid JSON at line "
                                 f"{exc.lineno}: {exc.msg}") from exc
    return PreatmosphereTable(data, str(path))


# --------------------------------------------------------------------------- fitting

def _ranges(terms, X) -> dict:
    return {t: [float(np.min(X[:, i])), float(np.max(X[:, i]))]
            for i, t in enumerate(terms) if t != "1"}


def fit_atmosphere_entry(features: list[Features], dv_m_s, terms) -> dict:
    """Ordinary least squares of ``ln dv`` on ``terms`` (rows with dv <= 0 or a missing
    feature are dropped); ``sigma_ln`` is the residual sd with the degrees of freedom
    removed. Returns the JSON entry (``terms``, ``coef``, ``sigma_ln``, ``n``, ``ranges``,
    ``residual_quantiles_ln``)."""
    dv = np.asarray(dv_m_s, float)
    rows, y = [], []
    for f, d in zip(features, dv):
        if not (np.isfinite(d) and d > 0):
            continue
        try:
            rows.append(design(f, terms))
        except ValidationError:
            continue
        y.append(math.log(d))
    X, y = np.array(rows), np.array(y)
    if y.size < 3 * len(terms):
        raise PreatmosphereError(f"too few training rows ({y.size}) for {len(terms)} terms")
    coef, *_ = np.linalg.lstsq(X, y, rcond=None)
    r = y - X @ coef
    s = float(np.sqrt(r @ r / (y.size - len(terms))))
    return {"terms": list(terms), "coef": [float(c) for c in coef], "sigma_ln": s,
            "n": int(y.size), "ranges": _ranges(terms, X),
            "residual_quantiles_ln": [float(q) for q in np.quantile(r, [0.025, 0.5, 0.975])]}


def fit_method_entry(features: list[Features], y_m_s, stated_sigma_m_s, dv_atm_m_s,
                     terms=("1", "dv_atm")) -> dict:
    """Maximum-likelihood fit of ``y = v_b - v_hat ~ N(gamma . x, k^2 sigma_hat^2 + s^2)``
    (``k >= 1``) on ``terms`` (``dv_atm`` is each row's atmospheric prediction, m/s).
    ``sigma_hat`` NaN or <= 0 (none stated) counts as 0 when no row states one (IP); else it is
    filled with the median of the stated ones (``sigma_fill_m_s``, used again for a prediction
    without a stated sigma): otherwise the likelihood is unbounded as ``s -> 0`` (a row of
    variance ``s^2`` fitted exactly) and such a prediction would add no variance. Returns the
    JSON entry (``terms``, ``coef`` in m/s, ``k``, ``s_m_s``, ``sigma_fill_m_s``, ``n``,
    ``ranges``, ``clip`` (:data:`CLIPPED_TERMS`), ``z_rms``: RMS of the normalised
    residuals)."""
    from scipy.optimize import minimize

    y = np.asarray(y_m_s, float)
    sig = np.asarray(stated_sigma_m_s, float)
    given = np.isfinite(sig) & (sig > 0)
    fill = float(np.median(sig[given])) if given.any() else None
    sig = np.where(given, sig, 0.0 if fill is None else fill)
    rows, keep = [], []
    for i, f in enumerate(features):
        try:
            rows.append(design(f, terms, {"dv_atm_m_s": float(dv_atm_m_s[i])}))
            keep.append(i)
        except ValidationError:
            continue
    X = np.array(rows)
    y, sig = y[keep], sig[keep]
    ok = np.isfinite(y) & np.all(np.isfinite(X), axis=1)
    X, y, sig = X[ok], y[ok], sig[ok]
    if y.size < 3 * len(terms) + 2:
        raise PreatmosphereError(f"too few training rows ({y.size}) for the method term")
    clip = {}
    for i, t in enumerate(terms):
        if t in CLIPPED_TERMS:
            q1, q3 = np.quantile(X[:, i], [0.25, 0.75])
            clip[t] = [float(max(q1 - 3 * (q3 - q1), X[:, i].min())),
                       float(min(q3 + 3 * (q3 - q1), X[:, i].max()))]
    X = np.array([_clip_terms({"clip": clip}, terms, row) for row in X])

    def solve(p):
        # bounded (k - 1 in [e^-15, e^6], s in [e^-15, e^12] m/s) so that no trial of the
        # simplex makes every weight vanish; the weighted normal equations by least squares
        p = np.clip(p, [-15.0, -15.0], [6.0, 12.0])
        k, s = 1.0 + math.exp(p[0]), math.exp(p[1])
        var = (k * sig) ** 2 + s * s
        w = np.sqrt(1.0 / var)
        g, *_ = np.linalg.lstsq(X * w[:, None], y * w, rcond=None)
        r = y - X @ g
        return g, var, r, k, s

    def nll(p):
        _, var, r, _, _ = solve(p)
        return 0.5 * float(np.sum(np.log(var) + r * r / var))

    s0 = max(float(np.std(y)), 1.0)
    best = None
    for k0 in (1e-3, 0.5, 2.0):
        res = minimize(nll, [math.log(k0), math.log(s0)], method="Nelder-Mead",
                       options={"xatol": 1e-6, "fatol": 1e-8, "maxiter": 4000})
        if best is None or res.fun < best.fun:
            best = res
    g, var, r, k, s = solve(best.x)
    return {"terms": list(terms), "coef": [float(c) for c in g], "k": float(k),
            "s_m_s": float(s), "sigma_fill_m_s": fill, "n": int(y.size),
            "ranges": _ranges(terms, X), "clip": clip,
            "z_rms": float(np.sqrt(np.mean(r * r / var))),
            "median_residual_m_s": float(np.median(r))}
