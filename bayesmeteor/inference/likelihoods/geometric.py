"""Geometry-only likelihoods: ``"ip"`` and ``"los"``, and :class:`RayModel`, the base of every
likelihood built on an event's rays (also the kinematic ``mpf-*`` ones).

Data: the used rays of the matching classical point solution (``solve(event, "ip")`` or
``"los"``), frame GCRS, m, s, rad. Ray ``k`` is ``S_k + s u_k`` with ``S_k`` the station at the
point's corrected time (the point solution's clock offsets, held fixed: a millisecond moves a
station by < 1 m), and the gravity drop ``dh_k`` (m) of the point solution's
:class:`~bayesmeteor.models.rays.Gravity` (its length model, held fixed), exactly as the LoS fit
uses them (:func:`bayesmeteor.models.kernels.bent_points`).

Parameters (``param_names``)
----------------------------
``xi, eta`` (rad)
    The radiant in the gnomonic tangent plane of the point estimate ``r0``:
    ``R = (r0 + xi e_east + eta e_north) / sqrt(1 + xi^2 + eta^2)`` (the basis of
    :func:`bayesmeteor.inference.priors.tangent_basis`, so ``xi ~ dRA cos Dec``, ``eta ~ dDec``; no
    singularity at the poles or RA = 0/360). The
    :class:`~bayesmeteor.inference.priors.IsotropicDirection` prior uses the same map.
``x, y`` (m)
    The line's intersection with the plane through the anchor ``A`` perpendicular to ``r0`` is
    ``A + x e_east + y e_north``; ``A`` is the point-solution line's point nearest the middle of
    the observations (the 4-parameter parametrisation of :mod:`bayesmeteor.solvers.lines`).
``sigma_<station>`` (rad)
    Per-station angular noise scale (1-sigma per axis); point ``k`` has ``sigma_j * scale_k``
    with ``scale_k`` the file's per-point sigma relative to the station's median (else 1).
    Not sampled with ``noise_scales="fixed"`` (then the nominal values are used).

Residuals (d = 1 per ray; the along-track error component of a ray only slides its closest
point along the line, so geometry leaves one degree of freedom per ray):

* ``los``: the angle between ``u_k`` and the direction from ``S_k`` to the closest point of the
  gravity-bent line (the LoS objective, :func:`bayesmeteor.models.kernels.bent_residuals`).
* ``ip``: the signed angle of ``u_k`` from the plane through ``S_k`` that contains the (bent)
  line: each line of sight's distance from its station's trajectory plane.

Noise density: Gaussian (default) or Student-t (``noise="student_t"``, ``nu`` = 4) from
:mod:`bayesmeteor.inference.likelihoods.noise`. Default priors (:meth:`RayModel.default_priors`):
isotropic radiant; ``x, y`` uniform within ``+-max_line_offset_m`` (100 km); noise scales
``LogNormal(nominal, sigma_log = 0.5)`` with the nominal per station from (in order) the
``sigma_arcsec`` option, the file's per-point sigmas (median), the station's ``sigma_arcsec``,
else the point solution's RMS residual (then recorded as ``"rms"`` in the metadata).

Speed: these models have none. :meth:`derived` draws it for every posterior draw from the
timing of the lengths projected on that draw's line (:mod:`.derived`, documented there).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from bayesmeteor.errors import ValidationError
from bayesmeteor.inference.likelihoods.base import POINTWISE_VAR, Model
from bayesmeteor.inference.likelihoods.derived import _gauss_total, _line, _sigmas, bent_point
from bayesmeteor.inference.likelihoods.noise import DEFAULT_NU, _t_const, student_t_loglike
from bayesmeteor.inference.priors import (
    HalfNormal,
    IsotropicDirection,
    LogNormal,
    Normal,
    PriorSet,
    TruncatedNormal,
    Uniform,
    tangent_basis,
)

__all__ = ["RadiantPrior", "RayModel", "GeometricModel", "IPModel", "LOSModel", "line_of_theta",
           "los_residuals", "ip_residuals", "geometric_loglike", "geometric_loglike_many",
           "geometric_pointwise_many",
           "prior_precision",
           "point_solution", "POINT_DEFAULTS"]

_ARCSEC = math.pi / 180.0 / 3600.0
MIN_SIGMA_RAD = 1e-6 * _ARCSEC
"""Floor of nominal and initial noise scales (noise-free data: the residuals are ~1e-12 rad)."""

POINT_DEFAULTS = {"min_convergence_deg": 0.0}
"""Classical options changed for the point solution of a posterior: a small convergence angle
widens the posterior instead of raising GeometryError."""

FAMILIES = {"gaussian": 0, "student_t": 1, "student-t": 1, "t": 1}


# --------------------------------------------------------------------------- numba kernels


@njit(cache=True, error_model="numpy")
def _angle_components(S, u, e1, e2, k, X0, X1, X2):
    """Signed angular residual of ray ``k`` towards ``X`` (as kernels.angular_residuals)."""
    d0, d1, d2 = X0 - S[k, 0], X1 - S[k, 1], X2 - S[k, 2]
    du = d0 * u[k, 0] + d1 * u[k, 1] + d2 * u[k, 2]
    w1 = d0 * e1[k, 0] + d1 * e1[k, 1] + d2 * e1[k, 2]
    w2 = d0 * e2[k, 0] + d1 * e2[k, 1] + d2 * e2[k, 2]
    w = math.sqrt(w1 * w1 + w2 * w2)
    gamma = math.atan2(w, du)
    f = gamma / w if w > 0.0 else 1.0 / du
    return f * w1, f * w2


@njit(cache=True, error_model="numpy")
def _plane_angle(S, u, k, X0, X1, X2, R0, R1, R2):
    """Signed angle (rad) of ``u_k`` from the plane through ``S_k`` containing ``X + tau R``."""
    d0, d1, d2 = X0 - S[k, 0], X1 - S[k, 1], X2 - S[k, 2]
    n0, n1, n2 = R1 * d2 - R2 * d1, R2 * d0 - R0 * d2, R0 * d1 - R1 * d0
    nn = math.sqrt(n0 * n0 + n1 * n1 + n2 * n2)
    sn = (u[k, 0] * n0 + u[k, 1] * n1 + u[k, 2] * n2) / nn
    return math.asin(min(1.0, max(-1.0, sn)))


@njit(cache=True, error_model="numpy")
def los_residuals(theta, frame, S, u, e1, e2, dh):
    """LoS residuals (n, 2), rad, of the line ``theta[:4]``: both tangent components (the
    along-track one is zero by construction; the pair is smooth where the angle is 0)."""
    P0, P1, P2, R0, R1, R2 = _line(theta, frame)
    n = S.shape[0]
    out = np.empty((n, 2))
    for k in range(n):
        X0, X1, X2, _, _ = bent_point(S, u, k, dh[k], P0, P1, P2, R0, R1, R2)
        out[k, 0], out[k, 1] = _angle_components(S, u, e1, e2, k, X0, X1, X2)
    return out


@njit(cache=True, error_model="numpy")
def ip_residuals(theta, frame, S, u, dh):
    """IP residuals (n, 1), rad: signed angle of each ray from its trajectory plane."""
    P0, P1, P2, R0, R1, R2 = _line(theta, frame)
    n = S.shape[0]
    out = np.empty((n, 1))
    for k in range(n):
        X0, X1, X2, _, _ = bent_point(S, u, k, dh[k], P0, P1, P2, R0, R1, R2)
        out[k, 0] = _plane_angle(S, u, k, X0, X1, X2, R0, R1, R2)
    return out


@njit(cache=True, error_model="numpy")
def _angle(S, u, e1, e2, k, X0, X1, X2):
    """Unsigned angle (rad) between ray ``k`` and ``X - S_k`` (atan2 form, as
    :func:`_angle_components`)."""
    d0, d1, d2 = X0 - S[k, 0], X1 - S[k, 1], X2 - S[k, 2]
    du = d0 * u[k, 0] + d1 * u[k, 1] + d2 * u[k, 2]
    w1 = d0 * e1[k, 0] + d1 * e1[k, 1] + d2 * e1[k, 2]
    w2 = d0 * e2[k, 0] + d1 * e2[k, 1] + d2 * e2[k, 2]
    return math.atan2(math.sqrt(w1 * w1 + w2 * w2), du)


@njit(cache=True, error_model="numpy")
def geometric_loglike(theta, kind, frame, S, u, e1, e2, dh, station, scale, i_sig, sig_fixed,
                      family, nu, log_scale_sum):
    """Log-likelihood of the geometric models in one pass, d = 1 residual per ray.
    ``kind`` 0 = los (angle to the bent line), 1 = ip (angle from the trajectory plane);
    noise scales ``theta[i_sig:i_sig + M]`` (or ``sig_fixed`` when ``i_sig < 0``);
    ``family`` 0 = Gaussian, 1 = Student-t with ``nu``; ``log_scale_sum = sum log scale_k``.
    -inf for non-positive scales or non-finite values."""
    sigma = _sigmas(theta, i_sig, sig_fixed)
    if sigma.shape[0] == 0:
        return -np.inf
    P0, P1, P2, R0, R1, R2 = _line(theta, frame)
    n = S.shape[0]
    m = sigma.shape[0]
    gauss = family == 0
    Q = np.zeros(m)
    cnt = np.zeros(m)
    res = np.empty((0 if gauss else n, 1))
    for k in range(n):
        X0, X1, X2, _, _ = bent_point(S, u, k, dh[k], P0, P1, P2, R0, R1, R2)
        if kind == 0:
            r = _angle(S, u, e1, e2, k, X0, X1, X2)
        else:
            r = _plane_angle(S, u, k, X0, X1, X2, R0, R1, R2)
        if gauss:
            Q[station[k]] += r * r / (scale[k] * scale[k])
            cnt[station[k]] += 1.0
        else:
            res[k, 0] = r
    if gauss:
        return _gauss_total(Q, cnt, sigma, 1, log_scale_sum)
    v = student_t_loglike(res, station, sigma, scale, nu)
    return v if v == v else -np.inf


@njit(cache=True, error_model="numpy")
def geometric_loglike_many(thetas, kind, frame, S, u, e1, e2, dh, station, scale, i_sig,
                           sig_fixed, family, nu, log_scale_sum):
    """:func:`geometric_loglike` of every row of ``thetas`` (n, ndim) (the sampler's batch)."""
    out = np.empty(thetas.shape[0])
    for i in range(thetas.shape[0]):
        out[i] = geometric_loglike(thetas[i], kind, frame, S, u, e1, e2, dh, station, scale,
                                   i_sig, sig_fixed, family, nu, log_scale_sum)
    return out


@njit(cache=True, error_model="numpy")
def geometric_pointwise_many(thetas, kind, frame, S, u, e1, e2, dh, station, scale, i_sig,
                             sig_fixed, family, nu):
    """Pointwise log-likelihood (nd, n) of the geometric models: the log density of each
    ray's residual (d = 1) under every row of ``thetas``; the sum over the rays is
    :func:`geometric_loglike` (up to rounding); rows outside the support are -inf."""
    nd = thetas.shape[0]
    n = S.shape[0]
    out = np.empty((nd, n))
    c_g = -0.5 * math.log(2.0 * math.pi)
    c_t = _t_const(nu, 1)
    for i in range(nd):
        sigma = _sigmas(thetas[i], i_sig, sig_fixed)
        if sigma.shape[0] == 0:
            out[i, :] = -np.inf
            continue
        P0, P1, P2, R0, R1, R2 = _line(thetas[i], frame)
        for k in range(n):
            X0, X1, X2, _, _ = bent_point(S, u, k, dh[k], P0, P1, P2, R0, R1, R2)
            if kind == 0:
                r = _angle(S, u, e1, e2, k, X0, X1, X2)
            else:
                r = _plane_angle(S, u, k, X0, X1, X2, R0, R1, R2)
            s = sigma[station[k]] * scale[k]
            if family == 0:
                out[i, k] = c_g - math.log(s) - 0.5 * r * r / (s * s)
            else:
                out[i, k] = c_t - math.log(s) - 0.5 * (nu + 1.0) * math.log1p(r * r
                                                                            / (nu * s * s))
            if out[i, k] != out[i, k]:
                out[i, k] = -np.inf
    return out


def line_of_theta(theta, frame) -> tuple[np.ndarray, np.ndarray]:
    """``(point, unit radiant)`` (GCRS, m) of ``theta[:4]`` in ``frame`` (4, 3)."""
    P0, P1, P2, R0, R1, R2 = _line(np.asarray(theta, float), frame)
    return np.array([P0, P1, P2]), np.array([R0, R1, R2])


# --------------------------------------------------------------------------- helpers


class RadiantPrior(IsotropicDirection):
    """:class:`~bayesmeteor.inference.priors.IsotropicDirection` (gnomonic) with a scalar fast path
    for one ``(xi, eta)`` pair (the sampler's inner loop); the same density."""

    def log_prob(self, x):
        if type(x) is np.ndarray and x.shape == (2,) and self.projection == "gnomonic":
            xi, eta = x.tolist()
            r2 = xi * xi + eta * eta
            if not r2 <= self._rho_max * self._rho_max:
                return -math.inf
            return self._log_norm - 1.5 * math.log1p(r2)
        return super().log_prob(x)



def prior_precision(prior) -> float:
    """Approximate precision (1 / variance) of a scalar prior, for the Laplace start (0 for
    improper or unknown shapes)."""
    if isinstance(prior, Uniform):
        return 12.0 / (prior.hi - prior.lo) ** 2
    if isinstance(prior, Normal | TruncatedNormal | HalfNormal):
        return 1.0 / prior.sigma ** 2
    if isinstance(prior, LogNormal):
        return 1.0 / (prior.median * prior.sigma_log) ** 2
    return 0.0


def point_solution(event, method: str, solver_options: dict | None = None):
    """``(fit, solution)`` of the classical ``"ip"`` or ``"los"`` pipeline (with
    :data:`POINT_DEFAULTS`)."""
    from bayesmeteor.solvers.pipeline import Context, fit_event, resolve_options, solution_of

    opts = dict(POINT_DEFAULTS) | dict(solver_options or {})
    ctx = Context.create(event, resolve_options(opts))
    fit = fit_event(ctx, method)
    velocity = "fhav" if method == "ip" else "sliding"
    return fit, solution_of(fit, method, velocity)


# --------------------------------------------------------------------------- base class


class RayModel(Model):
    """Common machinery of likelihoods on an event's rays (module docstring): data arrays of
    the used rays, the noise parameters and their priors, the Laplace start from the Fisher
    information, and the DataTree hooks. Subclasses set ``residual_dim``, the geometric/
    kinematic parameters (``_core_names``, ``_core_units``) and implement
    :meth:`core_residuals`, :meth:`_loglike`, :meth:`core_initial`, :meth:`core_priors` and
    :meth:`derived`."""

    residual_dim = 1
    #: Options understood by the constructor (name -> default), shared by every ray model.
    OPTIONS = {"noise": "gaussian", "nu": DEFAULT_NU, "noise_scales": "sampled",
               "sigma_arcsec": None, "sigma_log": 0.5, "max_line_offset_m": 100e3}

    def _setup_rays(self, event, rays, used, gravity_drop, *, noise="gaussian", nu=DEFAULT_NU,
                    noise_scales="sampled", sigma_arcsec=None, sigma_log=0.5,
                    max_line_offset_m=100e3):
        fam = FAMILIES.get(str(noise).lower())
        if fam is None:
            raise ValidationError(f"noise = {noise!r}: use 'gaussian' or 'student_t'")
        if noise_scales not in ("sampled", "fixed"):
            raise ValidationError(f"noise_scales = {noise_scales!r}: use 'sampled' or 'fixed'")
        self.event = event
        self.family, self.noise = fam, "gaussian" if fam == 0 else "student_t"
        self.nu = float(nu)
        if fam == 1 and not self.nu > 0:
            raise ValidationError(f"Student-t nu = {nu!r} must be positive")
        self.sigma_log = float(sigma_log)
        self.max_line_offset_m = float(max_line_offset_m)
        idx = np.flatnonzero(used)
        self.rows = idx
        self.station_ids = list(rays.station_ids)
        self.S = np.ascontiguousarray(rays.S[idx])
        self.u = np.ascontiguousarray(rays.u[idx])
        self.e1 = np.ascontiguousarray(rays.e1[idx])
        self.e2 = np.ascontiguousarray(rays.e2[idx])
        self.t = np.ascontiguousarray(rays.t[idx])
        self.t_raw = np.ascontiguousarray(rays.t_raw[idx])
        self.station = np.ascontiguousarray(rays.station[idx], dtype=np.int64)
        starts = np.array([sl.start for sl in rays.slices], dtype=np.int64)
        self.frame_index = idx - starts[self.station]
        self.dh = np.ascontiguousarray(gravity_drop[idx], dtype=float)
        self.offsets = np.asarray(rays.offsets, float).copy()
        m = len(self.station_ids)
        present = np.bincount(self.station, minlength=m)
        if np.any(present == 0):
            raise ValidationError("every station needs at least one used point; station(s) "
                                  f"{[self.station_ids[j] for j in np.flatnonzero(present == 0)]}"
                                  " have none")
        self.n_points = present
        # Per-point scales and the nominal sigma of every station.
        scale = np.ones(idx.size)
        nominal = np.full(m, np.nan)
        source = [""] * m
        user = sigma_arcsec if isinstance(sigma_arcsec, dict) else (
            {} if sigma_arcsec is None else {sid: sigma_arcsec for sid in self.station_ids})
        unknown = sorted(set(user) - set(self.station_ids))
        if unknown:
            raise ValidationError(f"sigma_arcsec given for unknown station(s) {unknown}")
        for j, st in enumerate(event.stations):
            rows = self.station == j
            if st.id in user:
                val = float(user[st.id])
                if not (val > 0 and math.isfinite(val)):
                    raise ValidationError(f"sigma_arcsec of {st.id!r} = {val!r} must be > 0")
                nominal[j], source[j] = val * _ARCSEC, "option"
            if st.sigma_deg is not None:
                sig = np.radians(np.asarray(st.sigma_deg, float))[self.rows[rows]
                                                                   - rays.slices[j].start]
                med = float(np.median(sig))
                scale[rows] = sig / med
                if not np.isfinite(nominal[j]):
                    nominal[j], source[j] = med, "per-point"
            elif st.sigma_arcsec is not None and not np.isfinite(nominal[j]):
                nominal[j], source[j] = float(st.sigma_arcsec) * _ARCSEC, "station"
        if not np.all(np.isfinite(scale) & (scale > 0)):
            raise ValidationError("per-point sigmas must be positive and finite")
        self.scale = np.ascontiguousarray(scale)
        self._log_scale_sum = float(np.sum(np.log(scale)))
        self._nominal, self.sigma_source = nominal, source
        self.fixed_noise = noise_scales == "fixed"

    def _finish_noise(self):
        """Nominal sigmas still missing -> the RMS of the core initial point; noise names."""
        res = self.core_residuals(self.core_initial())
        q = np.sum(res ** 2, axis=1) / self.scale ** 2
        m = len(self.station_ids)
        d = self.residual_dim
        rms = np.array([math.sqrt(np.mean(q[self.station == j]) / d) for j in range(m)])
        self.sigma_mle = np.maximum(np.where(np.isfinite(rms), rms, MIN_SIGMA_RAD), MIN_SIGMA_RAD)
        for j in range(m):
            if not np.isfinite(self._nominal[j]):
                self._nominal[j], self.sigma_source[j] = self.sigma_mle[j], "rms"
        self.sigma_nominal = np.maximum(self._nominal, MIN_SIGMA_RAD)
        self.sigma_names = tuple(f"sigma_{sid}" for sid in self.station_ids)
        self._sig_fixed = np.ascontiguousarray(self.sigma_nominal)
        n_core = len(self._core_names)
        self._i_sig = -1 if self.fixed_noise else n_core
        self.param_names = tuple(self._core_names) + (() if self.fixed_noise
                                                      else self.sigma_names)
        self.param_units = tuple(self._core_units) + (() if self.fixed_noise
                                                      else ("rad",) * m)

    # -- the Model interface
    def log_likelihood(self, theta) -> float:
        if type(theta) is not np.ndarray or theta.dtype != np.float64:
            theta = np.asarray(theta, dtype=np.float64)
        if theta.shape != (len(self.param_names),):
            return -math.inf
        try:
            return float(self._loglike(theta))
        except (ZeroDivisionError, ValueError, FloatingPointError):  # pathological theta
            return -math.inf

    def log_likelihood_many(self, thetas) -> np.ndarray:
        """:meth:`log_likelihood` of every row of ``thetas`` (n, ndim), one compiled loop
        (:meth:`_loglike_many`); the same values as the one-row entry point."""
        th = np.ascontiguousarray(thetas, dtype=np.float64)
        if th.ndim != 2 or th.shape[1] != len(self.param_names):
            raise ValidationError(f"thetas must have shape (n, {len(self.param_names)}), got "
                                  f"{th.shape}")
        try:
            return np.asarray(self._loglike_many(th), dtype=float)
        except (ZeroDivisionError, ValueError, FloatingPointError):  # pathological row
            return np.array([self.log_likelihood(t) for t in th])

    def log_likelihood_pointwise(self, thetas) -> dict[str, np.ndarray]:
        """``{"astrometry": (n, n_points)}``: the log density of each used ray's residual under
        every row of ``thetas`` (:meth:`_pointwise_many`; base module docstring)."""
        th = np.ascontiguousarray(np.atleast_2d(thetas), dtype=np.float64)
        if th.shape[1] != len(self.param_names):
            raise ValidationError(f"thetas must have shape (n, {len(self.param_names)}), got "
                                  f"{th.shape}")
        return {POINTWISE_VAR: np.asarray(self._pointwise_many(th), dtype=float)}

    def pointwise_coords(self) -> dict:
        """``point`` labels ``"<station>:<frame index>"`` of the used rays, with the station id
        (``point_station``) and frame index (``point_frame``) apart."""
        sid = np.array([self.station_ids[j] for j in self.station], dtype=str)
        return {"point": np.array([f"{s}:{i}" for s, i in zip(sid, self.frame_index)]),
                "point_station": sid, "point_frame": np.asarray(self.frame_index, np.int64)}

    def sigmas(self, theta) -> np.ndarray:
        """Noise scales (M,) rad of ``theta`` (the fixed nominal ones if not sampled)."""
        return self._sig_fixed.copy() if self.fixed_noise else \
            np.asarray(theta, float)[self._i_sig:self._i_sig + len(self.station_ids)]

    def residuals(self, theta) -> np.ndarray:
        """Angular residuals (n, residual_dim or 2), rad, of the used rays."""
        return self.core_residuals(np.asarray(theta, float)[:len(self._core_names)])

    def initial_point(self) -> np.ndarray:
        x = self.core_initial()
        return x if self.fixed_noise else np.concatenate([x, self.sigma_mle])

    def fisher_information(self, theta=None) -> np.ndarray:
        """Expected Fisher information at ``theta`` (default the initial point): Gauss-Newton
        for the core parameters (central differences of :meth:`core_residuals`),
        ``2 d n_j / sigma_j^2`` for the noise scales (times ``(nu + d) / (nu + d + 2)`` for
        Student-t)."""
        theta = self.initial_point() if theta is None else np.asarray(theta, float)
        nc = len(self._core_names)
        core = theta[:nc]
        steps = self.core_steps()
        r0 = self.core_residuals(core)
        J = np.empty((r0.size, nc))
        for i in range(nc):
            dp = np.zeros(nc)
            dp[i] = steps[i]
            rp, rm = self.core_residuals(core + dp), self.core_residuals(core - dp)
            ok_p, ok_m = np.all(np.isfinite(rp)), np.all(np.isfinite(rm))
            if ok_p and ok_m:
                J[:, i] = (rp - rm).ravel() / (2.0 * steps[i])
            elif ok_p or ok_m:   # at the edge of the model's domain: one-sided
                J[:, i] = ((rp - r0) if ok_p else (r0 - rm)).ravel() / steps[i]
            else:                # undetermined by the data: the prior's precision only
                J[:, i] = 0.0
        sig = self.sigmas(theta)
        w = 1.0 / (sig[self.station] * self.scale) ** 2
        w = np.repeat(w, r0.shape[1])
        d = self.residual_dim
        f = (self.nu + d) / (self.nu + d + 2.0) if self.family == 1 else 1.0
        F = np.zeros((self.ndim, self.ndim))
        F[:nc, :nc] = f * (J.T * w) @ J
        if not self.fixed_noise:
            for j in range(len(self.station_ids)):
                F[nc + j, nc + j] = f * 2.0 * d * self.n_points[j] / sig[j] ** 2
        return F

    def initial_covariance(self, priors: PriorSet | None = None) -> np.ndarray:
        """Inverse of (Fisher information + the priors' precisions on the diagonal)."""
        F = self.fisher_information()
        pri = priors if priors is not None else self.default_priors()
        prec = np.array([prior_precision(pri[n]) for n in self.param_names])
        H = F + np.diag(prec)
        # Floor: a tiny ridge keeps a parameter the data do not constrain finite.
        scale = np.sqrt(np.maximum(np.diag(H), 1e-300))
        Hn = H / np.outer(scale, scale) + 1e-12 * np.eye(self.ndim)
        cov = np.linalg.inv(Hn) / np.outer(scale, scale)
        return 0.5 * (cov + cov.T)

    def noise_priors(self) -> dict:
        if self.fixed_noise:
            return {}
        return {n: LogNormal(s, self.sigma_log) for n, s in zip(self.sigma_names,
                                                                self.sigma_nominal)}

    def default_priors(self) -> PriorSet:
        return PriorSet(self.core_priors() | self.noise_priors(), self.param_names)

    def observed_data(self) -> dict:
        return {"los_gcrs": (("point", "xyz"), self.u), "t_s": (("point",), self.t_raw)}

    def constant_data(self) -> dict:
        return {"station_gcrs_m": (("point", "xyz"), self.S),
                "t_corr_s": (("point",), self.t),
                "station_index": (("point",), self.station),
                "gravity_drop_m": (("point",), self.dh),
                "sigma_scale": (("point",), self.scale),
                "sigma_nominal_rad": (("station",), self.sigma_nominal),
                "station_offsets_s": (("station",), self.offsets)}

    def metadata(self) -> dict:
        return {"event": getattr(self.event, "name", ""), "noise": self.noise,
                "nu": self.nu if self.family == 1 else "", "noise_scales":
                "fixed" if self.fixed_noise else "sampled", "sigma_log": self.sigma_log,
                "station_ids": list(self.station_ids), "sigma_source": list(self.sigma_source),
                "residual_dim": self.residual_dim}

    def warnings(self) -> list[str]:
        """Warnings about degenerate data, before sampling (see also bayes.summary)."""
        return []

    # -- for subclasses
    _core_names: tuple[str, ...] = ()
    _core_units: tuple[str, ...] = ()

    def core_residuals(self, core) -> np.ndarray:
        raise NotImplementedError

    def core_initial(self) -> np.ndarray:
        raise NotImplementedError

    def core_steps(self) -> np.ndarray:
        raise NotImplementedError

    def core_priors(self) -> dict:
        raise NotImplementedError

    def _loglike(self, theta) -> float:
        raise NotImplementedError

    def _loglike_many(self, thetas) -> np.ndarray:
        return np.array([self._loglike(t) for t in thetas])

    def _pointwise_many(self, thetas) -> np.ndarray:
        raise NotImplementedError


# --------------------------------------------------------------------------- ip and los


class GeometricModel(RayModel):
    """A geometry-only likelihood (``ip`` or ``los``; module docstring).

    Parameters
    ----------
    event : bayesmeteor.Event
    point : (fit, solution), optional
        The classical point solution (:func:`point_solution`); computed if not given, with
        ``solver_options``.
    noise, nu, noise_scales, sigma_arcsec, sigma_log, max_line_offset_m :
        Noise family (``"gaussian"``/``"student_t"``), Student-t dof, ``"sampled"``/``"fixed"``
        noise scales, nominal sigma (arcsec, scalar or ``{station: arcsec}``), log-normal
        width of their prior, bound of the line offsets (m).
    speed_part : float
        Fraction of the time-sorted points whose lengths time the speed (0.5: FHAV's window).
    speed_offsets : "free" or "fixed"
        Clock offsets in that timing: one free intercept per station (marginalised, default)
        or the point solution's (:mod:`.derived`).
    derived_seed : int or SeedSequence
        Seeds the speed draws of :meth:`derived` (``bayes.sample`` passes a child of its seed).
    """

    name = "los"
    _kind = 0
    _method = "los"
    _core_names = ("xi", "eta", "x", "y")
    _core_units = ("rad", "rad", "m", "m")
    OPTIONS = RayModel.OPTIONS | {"speed_part": 0.5, "speed_offsets": "free",
                                  "derived_seed": 0}

    def __init__(self, event, *, point=None, solver_options=None, speed_part=0.5,
                 speed_offsets="free", derived_seed=0, **options):
        bad = sorted(set(options) - set(RayModel.OPTIONS))
        if bad:
            raise ValidationError(f"unknown {self._method} model option(s) {bad}; known: "
                                  f"{sorted(self.OPTIONS)}")
        fit, sol = point if point is not None else self.compute_point(event, solver_options)
        self.fit, self.point = fit, sol
        rays = fit.rays
        self._setup_rays(event, rays, rays.used, fit.grav.drop(rays.t), **options)
        line = fit.line
        r0 = line.radiant
        basis = tangent_basis(r0)
        from bayesmeteor.models.kernels import closest_points

        _, tau, _, _ = closest_points(self.S, self.u, line.point, r0)
        tau_mid = float(np.nanmedian(tau))
        A = line.point + (tau_mid if np.isfinite(tau_mid) else 0.0) * r0
        self.frame = np.ascontiguousarray(np.stack([A, basis[0], basis[1], basis[2]]))
        if not 0.0 < float(speed_part) <= 1.0:
            raise ValidationError(f"speed_part = {speed_part!r} must be in (0, 1]")
        self.speed_part = float(speed_part)
        if speed_offsets not in ("free", "fixed"):
            raise ValidationError(f"speed_offsets = {speed_offsets!r}: use 'free' or 'fixed'")
        self.speed_offsets = speed_offsets
        self.derived_seed = derived_seed
        self._finish_noise()

    # point solution
    @classmethod
    def compute_point(cls, event, solver_options=None):
        """The classical point solution this model starts from: ``(fit, solution)``."""
        return point_solution(event, cls._method, solver_options)

    @staticmethod
    def solution_of_point(point):
        return point[1]

    @classmethod
    def point_method_name(cls) -> str:
        return cls._method

    # core
    def core_residuals(self, core):
        core = np.ascontiguousarray(core, dtype=float)
        if self._kind == 0:
            return los_residuals(core, self.frame, self.S, self.u, self.e1, self.e2, self.dh)
        return ip_residuals(core, self.frame, self.S, self.u, self.dh)

    def core_initial(self):
        return np.zeros(4)

    def core_steps(self):
        return np.array([1e-7, 1e-7, 1e-2, 1e-2])

    def core_priors(self):
        lim = self.max_line_offset_m
        return {("xi", "eta"): RadiantPrior(self.frame[1]),
                "x": Uniform(-lim, lim), "y": Uniform(-lim, lim)}

    def _loglike(self, theta):
        return geometric_loglike(theta, self._kind, self.frame, self.S, self.u, self.e1, self.e2,
                                 self.dh, self.station, self.scale, self._i_sig, self._sig_fixed,
                                 self.family, self.nu, self._log_scale_sum * self.residual_dim)

    def _loglike_many(self, thetas):
        return geometric_loglike_many(thetas, self._kind, self.frame, self.S, self.u, self.e1,
                                      self.e2, self.dh, self.station, self.scale, self._i_sig,
                                      self._sig_fixed, self.family, self.nu,
                                      self._log_scale_sum * self.residual_dim)

    def _pointwise_many(self, thetas):
        return geometric_pointwise_many(thetas, self._kind, self.frame, self.S, self.u,
                                        self.e1, self.e2, self.dh, self.station, self.scale,
                                        self._i_sig, self._sig_fixed, self.family, self.nu)

    @property
    def pointwise_data(self) -> str:
        """``"los-1d"`` / ``"ip-1d"``: one cross-track component per ray (base module
        docstring): not comparable with the two-component kinematic models."""
        return f"{self._method}-1d"

    def line(self, theta) -> tuple[np.ndarray, np.ndarray]:
        """``(point, unit radiant)`` of ``theta`` (GCRS)."""
        return line_of_theta(theta, self.frame)

    # derived
    def derived(self, theta_samples):
        from bayesmeteor.inference.likelihoods.derived import geometric_derived

        return geometric_derived(self, np.atleast_2d(np.asarray(theta_samples, float)))

    def monitor_quantities(self, theta_samples):
        from bayesmeteor.inference.likelihoods.derived import geometric_monitor

        return geometric_monitor(self, np.atleast_2d(np.asarray(theta_samples, float)))

    def warnings(self):
        from bayesmeteor.inference.likelihoods.derived import geometry_warnings

        return geometry_warnings(self.point)

    def metadata(self):
        return super().metadata() | {
            "point_method": self._method, "speed": "drawn per posterior draw from the timing "
            "of the lengths projected on its line (first speed_part of the points)",
            "speed_part": self.speed_part, "speed_offsets": self.speed_offsets,
            "anchor_gcrs_m": self.frame[0], "reference_radiant_gcrs": self.frame[1]}

    def constant_data(self):
        return super().constant_data() | {"frame": (("frame_row", "xyz"), self.frame)}


class LOSModel(GeometricModel):
    """Each line of sight's angle from the (gravity-bent) trajectory line; module docstring."""

    name = "los"
    _kind = 0
    _method = "los"


class IPModel(GeometricModel):
    """Each line of sight's signed angle from its station's trajectory plane (the plane
    through the station and the bent line); module docstring."""

    name = "ip"
    _kind = 1
    _method = "ip"
