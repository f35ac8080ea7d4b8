"""Kinematic likelihoods ``"mpf-const"``, ``"mpf-linear"``, ``"mpf-exp"``: every line of sight
against the direction from its station (moving with the Earth, at the frame's corrected time) to
the modelled meteor position at that time (length model + gravity drop), with the stations'
clock offsets as parameters.

The model and residuals are the MPF solver's numba kernel
(:func:`bayesmeteor.models.mpf.mpf_evaluate`, reused unchanged; frame GCRS, m, s, rad):
``X(t) = P - R L(t - t_ref) - f G(t) P_perp``, residual = the two tangent components of
``X - S`` relative to the measured ``u`` (d = 2: the along-track component is the timing
misfit). Data: the used rays of the classical MPF point solution of the same name (its reference
time ``t_ref``, gravity model and factor, outlier mask); azimuth/altitude lines of sight stay
fixed to the Earth while the offsets move (as in the solver).

Parameters (``param_names``)
----------------------------
``xi, eta`` (rad)
    Radiant at ``t_ref`` in the gnomonic tangent plane of the MPF radiant ``r0`` (east/north
    basis of :func:`bayesmeteor.inference.priors.tangent_basis`), as in the geometric models.
``x, y, z`` (m)
    Position at ``t_ref``: ``P_mpf + x e_east + y e_north + z r0`` (``x, y``: the offset
    perpendicular to the track; ``z`` along it).
kinematics
    ``mpf-const``: ``v`` (m/s). The decelerating models, ``mpf-linear`` (``L = v t - a1
    max(t - t0, 0)^2 / 2``, a1 in m/s^2) and ``mpf-exp`` (``L = v t - a1 (exp(a2 t) - 1)``, a1
    in m, a2 in 1/s), write the length as a line minus ``a1`` times a shape ``s(t; kappa)``
    (``kappa = t0``, resp. ``a2``) and are parametrised by what the data pin down
    (:func:`lag_shape`; ``t_k`` the observed model times of the used points at the point
    solution's offsets, fixed): ``v_mean`` (m/s), the slope of the least-squares line of the
    modelled path through the observed times (the mean observed speed); ``lag`` (m), the RMS
    about that line of the deceleration's lag ``a1 s(t_k)``; and the shape, ``t0`` (s, onset in
    model time ``t - t_ref``, mpf-linear) or ``ln_a2`` (log of a2 in 1/s, mpf-exp). So
    ``a1 = lag / rho(kappa)`` with ``rho`` the RMS of the residual of ``s`` about its line,
    ``v = v_mean + a1 beta(kappa)`` (``beta`` the slope of that line) and ``z`` places the line
    (the kernel's position is shifted by ``-a1 (alpha - beta mean) R``). Over the observed
    times the path is then ``line(z, v_mean) + lag * unit-RMS shape``: the information on
    ``lag`` is the same for every onset or a2, so an unresolved deceleration (lag ~ 0) leaves
    the shape flat at its prior instead of the funnel of ``(v, a1, t0)`` or ``(v, a1, a2)``,
    where ``a1`` is free as the onset approaches the last frame, and ``v_mean`` and ``z`` do
    not move with the shape. The deceleration ``a1`` (and ``a2``) are derived quantities.
``dt_<station>`` (s)
    Clock correction of every station whose offset the MPF solution estimated (the reference
    station and fixed ones are held).
``sigma_<station>`` (rad)
    Noise scales (:class:`~bayesmeteor.inference.likelihoods.geometric.RayModel`).

Default priors: isotropic radiant; ``x, y, z`` uniform within ``+-max_line_offset_m`` (100 km);
``v`` uniform between the escape speed at the height of ``P_mpf`` and 73 km/s, ``v_mean`` (the
mean speed of a decelerating track, which may lie far below the escape speed) between
:data:`V_MIN_DECELERATED_M_S` (1 km/s) and 73 km/s (or ``v_bounds``, m/s, for both); ``lag``
uniform on ``[0, lag_max]`` with ``lag_max`` the lag RMS of a constant deceleration
``decel_max`` (default 20 v / span, m/s^2, the MPF solver's bound) over the whole observed span
(:attr:`MPFModel.lag_max`); ``t0`` uniform over the observed model times; ``ln_a2`` uniform on
``[ln(0.1 / span), ln(50 / span)]`` (v_inf = v_mean + a1 beta is not bounded by the speed
prior); ``dt`` uniform within the point solution's clock-offset search window
(``max_toffset``, default 2 s, or the window the solver widened it to), and at least 0.5 s
beyond every point-solution offset (:func:`offset_prior_window`); noise scales log-normal
around the nominal.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from bayesmeteor.errors import ValidationError
from bayesmeteor.inference.likelihoods.base import DERIVED_NAMES, LOS_2D
from bayesmeteor.inference.likelihoods.derived import (
    _gauss_total,
    _sigmas,
    geometry_warnings,
    noise_loglike,
    orbit_quantities,
)
from bayesmeteor.inference.likelihoods.geometric import RadiantPrior, RayModel
from bayesmeteor.inference.likelihoods.noise import _t_const
from bayesmeteor.inference.priors import (
    R_EARTH_MEAN_M,
    PriorSet,
    Uniform,
    speed_prior,
    tangent_basis,
)
from bayesmeteor.models.kinematics import get_model
from bayesmeteor.models.mpf import (
    MPFData,
    mpf_evaluate,
    mpf_positions,
    mpf_sq_residuals,
    rotation_terms,
)
from bayesmeteor.solvers.mpf import MPF_METHODS

V_MIN_DECELERATED_M_S = 1000.0
"""Default lower bound (m/s) of the ``v_mean`` speed prior: below the speeds at
which meteors stop emitting light (~2-3 km/s), so it never cuts a real fireball's end."""

__all__ = ["MPFModel", "MPFConstModel", "MPFLinearModel", "MPFExpModel", "mpf_loglike",
           "mpf_loglike_packed", "mpf_loglike_packed_many", "pack_arrays", "phys_of_theta",
           "lag_shape", "begin_states", "mpf_pointwise_packed_many", "spline_decelerations",
           "MPF_POINT_DEFAULTS", "offset_prior_window", "OFFSET_PRIOR_MARGIN_S"]

MPF_POINT_DEFAULTS = {"min_convergence_deg": 0.0, "require_overlap": False,
                      "uncertainty": False}
"""Classical options changed for the MPF point solution of a posterior: narrow geometry and
unresolvable offsets widen the posterior instead of raising."""

KIN_CONST, KIN_LINEAR, KIN_EXP, KIN_SPLINE = 0, 1, 2, 3
_KIN = {"constant": (KIN_CONST, ("v",), ("m/s",)),
        "linear": (KIN_LINEAR, ("v_mean", "lag", "t0"), ("m/s", "m", "s")),
        "exp": (KIN_EXP, ("v_mean", "lag", "ln_a2"), ("m/s", "m", "log(1/s)"))}


@njit(cache=True, error_model="numpy")
def lag_shape(kin_code, kappa, kaux):
    """The deceleration shape of the kinematic model over the observed model times
    ``kaux[2:]`` (``kaux = [mean time, sum of squared deviations, times...]``): the
    least-squares line ``alpha + beta (tau - mean)`` of ``s(tau)`` (linear: ``s = max(tau - t0,
    0)^2 / 2``, ``kappa = t0``; exp: ``s = expm1(a2 tau)``, ``kappa = a2``), returned as
    ``(alpha - beta mean, beta, rho)`` with ``rho`` the RMS of the residual ``s - line``
    (computed without the linear part of ``expm1``, which the line absorbs exactly)."""
    tbar, stt = kaux[0], kaux[1]
    n = kaux.shape[0] - 2
    sv = np.empty(n)
    sum_s = 0.0
    sum_ts = 0.0
    for i in range(n):
        t = kaux[2 + i]
        if kin_code == KIN_LINEAR:
            d = t - kappa
            v = 0.5 * d * d if d > 0.0 else 0.0
        else:
            x = kappa * t
            v = math.expm1(x) - x
        sv[i] = v
        sum_s += v
        sum_ts += (t - tbar) * v
    alpha = sum_s / n
    beta = sum_ts / stt
    q = 0.0
    for i in range(n):
        r = sv[i] - alpha - beta * (kaux[2 + i] - tbar)
        q += r * r
    if kin_code == KIN_EXP:   # add back the linear part kappa * tau
        alpha += kappa * tbar
        beta += kappa
    return alpha - beta * tbar, beta, math.sqrt(q / n)


@njit(cache=True, error_model="numpy")
def spline_decelerations(theta, kaux, out):
    """Knot decelerations (m/s^2) of the flexible model (:mod:`.flexible`) into ``out`` (K,):
    ``theta[6]`` is the ``lag`` (m, RMS of the lag about its line over the observed times) and
    ``theta[7:6 + K]`` the random-walk innovations ``e_k`` of the shape; ``kaux = [K, step,
    t_0, h, G (K x K), ...]`` with ``G`` the Gram matrix of the knots' unit lag residuals
    (mean over the observed times). The shape ``u_k = exp(step r_k)`` (``r_0 = 0``, ``r_k =
    r_{k-1} + e_k``) is scaled to the RMS ``lag``: ``a_k = lag u_k / sqrt(u G u)``."""
    K = int(kaux[0])
    r = 0.0
    wmax = 0.0
    out[0] = 0.0
    for k in range(1, K):
        r += kaux[1] * theta[6 + k]
        out[k] = r
        wmax = max(wmax, r)
    for k in range(K):
        out[k] = math.exp(out[k] - wmax)
    q = 0.0
    for j in range(K):
        for k in range(K):
            q += out[j] * kaux[4 + j * K + k] * out[k]
    f = theta[6] / math.sqrt(q)
    for k in range(K):
        out[k] *= f


@njit(cache=True, error_model="numpy")
def phys_of_theta(theta, frame, kin_code, n_kin, kaux, free, dt_fixed):
    """The kernel's ``phys`` vector (:mod:`bayesmeteor.models.mpf`) of ``theta``;
    ``frame`` rows ``P_mpf, r0, e_east, e_north``; ``kaux`` the observed model times of
    :func:`lag_shape` (the spline's constants for ``KIN_SPLINE``); ``free`` the stations whose
    offsets follow the kinematic parameters of ``theta``, the others ``dt_fixed``. Decelerating
    models (module docstring): ``theta[5:8] = (v_mean, lag, kappa)`` with ``kappa = t0``
    (linear) or ``ln a2`` (exp) give ``a1 = lag / rho``, ``v = v_mean + a1 beta`` and the
    position shifted by ``-a1 (alpha - beta mean) R``, so that over the observed times the
    path is the line ``(position, v_mean)`` plus ``lag`` times a unit-RMS residual shape.
    The flexible model (``KIN_SPLINE``, :mod:`.flexible`): ``theta[5:6 + K] = (v_mean,
    lag, e_1..e_{K-1})`` give the knot decelerations ``a_k`` (:func:`spline_decelerations`),
    ``v = v_mean + sum a_k beta_k`` and the shift ``-sum a_k c_k R`` (the lines ``c_k + beta_k
    tau`` of the unit lags of the knots, in ``kaux``); the kernel's kinematics are ``(v, t_0,
    h, a_0..a_{K-1})`` (``n_kin = K + 3``)."""
    M = dt_fixed.shape[0]
    phys = np.empty(6 + n_kin + M)
    xi, eta, x, y, z = theta[0], theta[1], theta[2], theta[3], theta[4]
    rn = 0.0
    for i in range(3):
        phys[i] = frame[0, i] + x * frame[2, i] + y * frame[3, i] + z * frame[1, i]
        phys[3 + i] = frame[1, i] + xi * frame[2, i] + eta * frame[3, i]
        rn += phys[3 + i] * phys[3 + i]
    rn = math.sqrt(rn)
    for i in range(3):
        phys[3 + i] /= rn
    n_theta = n_kin
    if kin_code == KIN_SPLINE:
        K = n_kin - 3
        n_theta = K + 1
        a = np.empty(K)
        spline_decelerations(theta, kaux, a)
        v = theta[5]
        h = 0.0
        o = 4 + K * K
        for k in range(K):
            h += a[k] * kaux[o + k]
            v += a[k] * kaux[o + K + k]
            phys[9 + k] = a[k]
        phys[6] = v
        phys[7] = kaux[2]
        phys[8] = kaux[3]
        for i in range(3):
            phys[i] -= h * phys[3 + i]
    else:
        for i in range(n_kin):
            phys[6 + i] = theta[5 + i]
    if kin_code == KIN_LINEAR or kin_code == KIN_EXP:
        kappa = theta[7] if kin_code == KIN_LINEAR else math.exp(theta[7])
        c, beta, rho = lag_shape(kin_code, kappa, kaux)
        a1 = theta[6] / rho
        phys[6] = theta[5] + a1 * beta
        phys[7] = a1
        phys[8] = kappa
        h = a1 * c
        for i in range(3):
            phys[i] -= h * phys[3 + i]
    for j in range(M):
        phys[6 + n_kin + j] = dt_fixed[j]
    for i in range(free.shape[0]):
        phys[6 + n_kin + free[i]] = theta[5 + n_theta + i]
    return phys


@njit(cache=True, error_model="numpy")
def mpf_loglike(theta, frame, kin_code, n_kin, kaux, free, dt_fixed, model_id, t_ref, t_raw,
                station, itrs, u, e1, e2, earth_fixed, weight, c2i, pom, era0, rate, gm,
                gfactor, gmode, i_sig, sig_fixed, scale, family, nu, log_scale_sum):
    """Log-likelihood of the MPF models: :func:`phys_of_theta`, the MPF residuals
    (:func:`~bayesmeteor.models.mpf.mpf_evaluate`, no Jacobian), and the noise density
    of the (n, 2) residuals (:func:`~bayesmeteor.inference.likelihoods.derived.noise_loglike`;
    ``log_scale_sum = 2 sum log scale_k``)."""
    phys = phys_of_theta(theta, frame, kin_code, n_kin, kaux, free, dt_fixed)
    for i in range(phys.shape[0]):
        if not math.isfinite(phys[i]):
            return -np.inf
    res, _, _, _ = mpf_evaluate(phys, model_id, n_kin, t_ref, t_raw, station, itrs, u, e1, e2,
                                earth_fixed, weight, c2i, pom, era0, rate, gm, gfactor, gmode,
                                False)
    return noise_loglike(res, station, theta, i_sig, sig_fixed, scale, family, nu,
                         log_scale_sum)


_NF, _NI = 8, 10


def pack_arrays(frame, kin_code, n_kin, kaux, free, dt_fixed, model_id, t_ref, t_raw, station,
                itrs, u, e1, e2, earth_fixed, weight, c2i, pom, era0, rate, gm, gfactor, gmode,
                i_sig, sig_fixed, scale, family, nu, log_scale_sum):
    """The arguments of :func:`mpf_loglike` in two flat arrays ``(F, I)`` (float64, int64) for
    :func:`mpf_loglike_packed` (one numba dispatch of three arrays instead of thirty
    arguments: the dispatch costs ~0.1 us per argument), with ``cos, sin(rate t_raw)``."""
    n, M = int(np.size(t_raw)), int(np.shape(itrs)[0])
    cb, sb = rotation_terms(np.ascontiguousarray(t_raw, dtype=float), float(rate))
    kaux = np.ascontiguousarray(kaux, dtype=float)
    fl = np.concatenate([
        [0.0, t_ref, era0, rate, gm, gfactor, nu, log_scale_sum],
        np.ravel(frame), dt_fixed, sig_fixed, np.ravel(c2i), np.ravel(pom), np.ravel(itrs),
        t_raw, weight, scale, cb, sb, np.ravel(u), np.ravel(e1), np.ravel(e2), kaux])
    it = np.concatenate([[kin_code, n_kin, model_id, gmode, family, i_sig, n, M, len(free),
                          kaux.size], free, station, np.asarray(earth_fixed, np.int64)])
    return (np.ascontiguousarray(fl, dtype=np.float64), np.ascontiguousarray(it, dtype=np.int64))


@njit(cache=True, error_model="numpy")
def _packed_sq(theta, fl, it, q):
    """The squared weighted residuals (rad^2) of ``theta`` into ``q`` (n,) from the arrays of
    :func:`pack_arrays`; returns the noise scales (M,), empty where ``theta`` is outside the
    support (a non-positive scale, a non-finite ``phys``)."""
    kin_code, n_kin, model_id, gmode = it[0], it[1], it[2], it[3]
    i_sig, n, M, nf, nka = it[5], it[6], it[7], it[8], it[9]
    t_ref, era0, rate, gm, gfactor = fl[1], fl[2], fl[3], fl[4], fl[5]
    o = _NF
    frame = fl[o:o + 12].reshape((4, 3))
    o += 12
    dt_fixed = fl[o:o + M]
    sig_fixed = fl[o + M:o + 2 * M]
    o += 2 * M
    c2i = fl[o:o + 9].reshape((3, 3))
    pom = fl[o + 9:o + 18].reshape((3, 3))
    o += 18
    itrs = fl[o:o + 3 * M].reshape((M, 3))
    o += 3 * M
    t_raw = fl[o:o + n]
    weight = fl[o + n:o + 2 * n]
    cos_b = fl[o + 3 * n:o + 4 * n]
    sin_b = fl[o + 4 * n:o + 5 * n]
    o += 5 * n
    u = fl[o:o + 3 * n].reshape((n, 3))
    e1 = fl[o + 3 * n:o + 6 * n].reshape((n, 3))
    e2 = fl[o + 6 * n:o + 9 * n].reshape((n, 3))
    o += 9 * n
    kaux = fl[o:o + nka]
    free = it[_NI:_NI + nf]
    station = it[_NI + nf:_NI + nf + n]
    efix = it[_NI + nf + n:_NI + nf + 2 * n]
    sigma = _sigmas(theta, i_sig, sig_fixed)
    if sigma.shape[0] == 0:
        return sigma
    phys = phys_of_theta(theta, frame, kin_code, n_kin, kaux, free, dt_fixed)
    for i in range(phys.shape[0]):
        if not math.isfinite(phys[i]):
            return np.empty(0)
    mpf_sq_residuals(phys, model_id, n_kin, t_ref, t_raw, station, itrs, u, e1, e2, efix,
                     weight, c2i, pom, era0, rate, gm, gfactor, gmode, cos_b, sin_b, q)
    return sigma


@njit(cache=True, error_model="numpy")
def _packed_points(fl, it):
    """``(station (n,), scale (n,))`` of the arrays of :func:`pack_arrays`."""
    n, M, nf = it[6], it[7], it[8]
    o = _NF + 12 + 2 * M + 18 + 3 * M
    return it[_NI + nf:_NI + nf + n], fl[o + 2 * n:o + 3 * n]


@njit(cache=True, error_model="numpy")
def mpf_loglike_packed(theta, fl, it):
    """:func:`mpf_loglike` on the arrays of :func:`pack_arrays`, through the lean residual
    kernel :func:`~bayesmeteor.models.mpf.mpf_sq_residuals` (the same model and
    angles as :func:`~bayesmeteor.models.mpf.mpf_evaluate`) and the per-station noise
    sums (Gaussian as :func:`~.derived.noise_loglike`; Student-t as
    :func:`~.noise.student_t_loglike`, d = 2)."""
    family, n, M = it[4], it[6], it[7]
    nu, lss = fl[6], fl[7]
    q = np.empty(n)
    sigma = _packed_sq(theta, fl, it, q)
    if sigma.shape[0] == 0:
        return -np.inf
    station, scale = _packed_points(fl, it)
    if family == 0:
        Q = np.zeros(M)
        cnt = np.zeros(M)
        for k in range(n):
            Q[station[k]] += q[k] / (scale[k] * scale[k])
            cnt[station[k]] += 1.0
        return _gauss_total(Q, cnt, sigma, 2, lss)
    total = 0.0
    for k in range(n):
        s = sigma[station[k]] * scale[k]
        total += -2.0 * math.log(s) - 0.5 * (nu + 2.0) * math.log1p(q[k] / (nu * s * s))
    total += n * _t_const(nu, 2)
    return total if total == total else -np.inf


@njit(cache=True, error_model="numpy")
def mpf_loglike_packed_many(thetas, fl, it):
    """:func:`mpf_loglike_packed` of every row of ``thetas`` (n, ndim) (the sampler's batch)."""
    out = np.empty(thetas.shape[0])
    for i in range(thetas.shape[0]):
        out[i] = mpf_loglike_packed(thetas[i], fl, it)
    return out


@njit(cache=True, error_model="numpy")
def mpf_pointwise_packed_many(thetas, fl, it):
    """Pointwise log-likelihood (nd, n) of every row of ``thetas``: the log density of each
    point's two residual components (d = 2), whose sum over the points is
    :func:`mpf_loglike_packed` (up to rounding); rows outside the support are -inf."""
    family, n, M = it[4], it[6], it[7]
    nu = fl[6]
    station, scale = _packed_points(fl, it)
    nd = thetas.shape[0]
    out = np.empty((nd, n))
    q = np.empty(n)
    c = -math.log(2.0 * math.pi) if family == 0 else _t_const(nu, 2)
    ls = np.empty(n)
    inv2 = np.empty(n)
    for k in range(n):
        ls[k] = c - 2.0 * math.log(scale[k])
        inv2[k] = 1.0 / (scale[k] * scale[k])
    lsig = np.empty(M)
    for i in range(nd):
        sigma = _packed_sq(thetas[i], fl, it, q)
        if sigma.shape[0] == 0:
            out[i, :] = -np.inf
            continue
        for j in range(M):
            lsig[j] = 2.0 * math.log(sigma[j])
        for k in range(n):
            j = station[k]
            z = q[k] * inv2[k] / (sigma[j] * sigma[j])
            if family == 0:
                out[i, k] = ls[k] - lsig[j] - 0.5 * z
            else:
                out[i, k] = ls[k] - lsig[j] - 0.5 * (nu + 2.0) * math.log1p(z / nu)
    return out


@njit(cache=True, error_model="numpy")
def begin_states(thetas, frame, kin_code, n_kin, kaux, free, dt_fixed, model_id, t_ref,
                 t_raw_b, jb, gm, gfactor, gmode):
    """Begin state of every draw (rows of ``thetas``): modelled position (n, 3) m, unit vector
    towards the radiant (minus the velocity direction) (n, 3), speed (n,) m/s and corrected
    time (n,) s of the begin station ``jb``'s first used frame (raw time ``t_raw_b``), and the
    kernel's kinematic parameters (n, n_kin) (:mod:`bayesmeteor.models.kinematics`)."""
    nd = thetas.shape[0]
    X = np.empty((nd, 3))
    R = np.empty((nd, 3))
    v = np.empty(nd)
    tb = np.empty(nd)
    kin = np.empty((nd, n_kin))
    t1 = np.empty(1)
    for i in range(nd):
        phys = phys_of_theta(thetas[i], frame, kin_code, n_kin, kaux, free, dt_fixed)
        for k in range(n_kin):
            kin[i, k] = phys[6 + k]
        t1[0] = t_raw_b + phys[6 + n_kin + jb]
        Xi, Vi = mpf_positions(phys, model_id, n_kin, t_ref, t1, gm, gfactor, gmode)
        s = math.sqrt(Vi[0, 0] ** 2 + Vi[0, 1] ** 2 + Vi[0, 2] ** 2)
        for k in range(3):
            X[i, k] = Xi[0, k]
            R[i, k] = -Vi[0, k] / s
        v[i] = s
        tb[i] = t1[0]
    return X, R, v, tb, kin


class MPFModel(RayModel):
    """An MPF likelihood (module docstring).

    Parameters
    ----------
    event : bayesmeteor.Event
    point : Solution, optional
        The classical MPF solution of the same method (computed if not given, with
        ``solver_options`` and :data:`MPF_POINT_DEFAULTS`).
    v_bounds : (lo, hi), optional
        Speed prior bounds (m/s); default escape speed .. 73 km/s.
    decel_max : float, optional
        Upper bound of the deceleration prior (m/s^2; ``a1`` of mpf-linear, ``exp(ln_decel)``
        of mpf-exp; default 20 v / span).
    noise, nu, noise_scales, sigma_arcsec, sigma_log, max_line_offset_m :
        As :class:`~bayesmeteor.inference.likelihoods.geometric.GeometricModel`.
    """

    residual_dim = 2
    name = "mpf-linear"
    _method = "mpf-linear"
    OPTIONS = RayModel.OPTIONS | {"v_bounds": None, "decel_max": None}
    derived_per_draw = True

    def __init__(self, event, *, point=None, solver_options=None, v_bounds=None,
                 decel_max=None, **options):
        self._check_options(options)
        sol = point if point is not None else self.compute_point(event, solver_options)
        self.v_bounds = v_bounds
        self.decel_max = decel_max
        self._setup_mpf(event, sol, options)

    def _check_options(self, options):
        bad = sorted(set(options) - set(RayModel.OPTIONS))
        if bad:
            raise ValidationError(f"unknown {self.name} model option(s) {bad}; known: "
                                  f"{sorted(self.OPTIONS)}")

    def _setup_mpf(self, event, sol, options):
        """Rays, kernel arrays, frame, start and packed arrays around the MPF solution ``sol``;
        the kinematic law comes from :meth:`_kinematic_law` and :meth:`_kinematic_start`."""
        mp = sol.extra.get("mpf")
        if mp is None or mp.get("model") != MPF_METHODS[self._method]:
            raise ValidationError(f"the point solution of a {self.name!r} posterior must be "
                                  f"a {self._method!r} Solution")
        self.point = sol
        from bayesmeteor.models.rays import build_rays

        ids = list(event.station_ids)
        used = np.concatenate([st.used for st in sol.stations])
        dt_all = np.array([sol.time_offsets_s[sid] for sid in ids])
        rays = build_rays(event, dt_all, used=used)
        self._setup_rays(event, rays, used, np.zeros(used.size), **options)
        opts = sol.options
        self.t_ref = float(mp["t_ref_s"])
        tau = self.t - self.t_ref
        self.tau_range = (float(tau.min()), float(tau.max()))
        self.span = max(self.tau_range[1] - self.tau_range[0], 1e-3)
        self.kin_model, self.kin_code, kin_names, kin_units = self._kinematic_law()
        self.n_kin = self.kin_model.n_params
        gf = float(opts.get("gravity_factor", 1.0)) if opts.get("gravity", True) else 0.0
        self.data = MPFData.from_rays(event, rays, self.rows, self.kin_model, self.t_ref,
                                      gravity_factor=gf,
                                      gravity_model=opts.get("gravity_model", "integrated"),
                                      weights=np.ones(rays.t.size))
        self.free = np.array([ids.index(n[3:]) for n in mp["names"] if n.startswith("dt_")],
                             dtype=np.int64)
        self.dt_fixed = np.ascontiguousarray(dt_all, dtype=float)
        P0 = np.asarray(mp["position_ref_gcrs_m"], float)
        r0 = np.asarray(mp["radiant_ref_gcrs"], float)
        basis = tangent_basis(r0)
        self.frame = np.ascontiguousarray(np.stack([P0, basis[0], basis[1], basis[2]]))
        self.kaux, kin0, z0 = self._kinematic_start(mp["kinematics"], tau)
        self._core0 = np.concatenate([np.zeros(5), kin0, dt_all[self.free]])
        self._core0[4] = z0          # z of the observed path's line (see phys_of_theta)
        self._core_names = ("xi", "eta", "x", "y", "z") + kin_names + tuple(
            f"dt_{ids[j]}" for j in self.free)
        self._core_units = ("rad", "rad", "m", "m", "m") + kin_units + ("s",) * self.free.size
        self.max_toffset = offset_prior_window(sol, dt_all[self.free])
        self.height_m = float(np.linalg.norm(P0) - R_EARTH_MEAN_M)
        jb = ids.index(sol.begin["station"])
        self.begin_station = jb
        self.t_raw_begin = float(self.t_raw[self.station == jb][0])
        self.t_begin_point = self.t_raw_begin + float(dt_all[jb])
        self._before_noise()
        self._finish_noise()
        d = self.data
        self._args = (self.frame, self.kin_code, self.n_kin, self.kaux, self.free,
                      self.dt_fixed, d.model_id, d.t_ref, d.t_raw, d.station, d.itrs, d.u,
                      d.e1, d.e2, d.earth_fixed, d.weight, d.c2i, d.pom, d.era0, d.rate, d.gm,
                      d.gfactor, d.gmode)
        self._packed = pack_arrays(*self._args, self._i_sig, self._sig_fixed, self.scale,
                                   self.family, self.nu, self._log_scale_sum * 2.0)

    def _before_noise(self):
        """Hook: refine the start ``_core0`` before the noise scales are set (no-op)."""

    def _kinematic_law(self):
        """``(KinematicModel, kin_code, kinematic parameter names, units)`` of the model."""
        law = get_model(MPF_METHODS[self._method])
        return (law,) + _KIN[law.name]

    def _kinematic_start(self, k, tau):
        """``(kaux, kinematic start, z start)`` from the point solution's kinematics ``k``
        (its ``extra["mpf"]["kinematics"]``) and the observed model times ``tau`` (s)."""
        self.ln_a2_range = (math.log(0.1 / self.span), math.log(50.0 / self.span))
        # the observed model times of the lag shape (fixed: the point solution's offsets)
        kaux = np.ascontiguousarray(np.concatenate(
            [[tau.mean(), max(float(np.sum((tau - tau.mean()) ** 2)), 1e-300)], tau]))
        z0 = 0.0
        if self.kin_code == KIN_CONST:
            return kaux, [k["v_m_s"]], z0
        if self.kin_code == KIN_LINEAR:
            v, a1, kappa = k["v_m_s"], max(k["a1_m_s2"], 0.0), k["t0_model_s"]
        else:
            v, a1, kappa = k["v_inf_m_s"], max(k["a1_m"], 0.0), k["a2_s"]
        c, beta, rho = lag_shape(self.kin_code, kappa, kaux)
        # the same path over the observed times (an onset before the first frame is the
        # same line plus parabola), then the shape parameter into its prior's range
        kin0 = [v - a1 * beta, a1 * rho, kappa]
        z0 = a1 * c
        if self.kin_code == KIN_LINEAR:
            # an onset within 1e-4 s of the last time leaves no room for the Laplace
            # start's differences (no lag shape beyond it)
            lo, hi = self.tau_range
            kin0[2] = min(max(kappa, lo), hi - 1e-4) if rho > 0 else 0.5 * (lo + hi)
        else:
            lo, hi = self.ln_a2_range
            kin0[2] = min(max(math.log(max(kappa, 1e-300)), lo), hi)
        return kaux, kin0, z0

    # point solution
    @classmethod
    def compute_point(cls, event, solver_options=None):
        """The classical MPF Solution this model starts from."""
        from bayesmeteor.methods import solve

        opts = dict(MPF_POINT_DEFAULTS) | dict(solver_options or {})
        return solve(event, cls._method, seed=0, **opts)

    @staticmethod
    def solution_of_point(point):
        return point

    @classmethod
    def point_method_name(cls) -> str:
        return cls._method

    # core
    def phys(self, theta) -> np.ndarray:
        """The kernel's ``phys`` vector of ``theta`` (core part used)."""
        return phys_of_theta(np.ascontiguousarray(theta, dtype=float), self.frame,
                             self.kin_code, self.n_kin, self.kaux, self.free, self.dt_fixed)

    def core_residuals(self, core):
        return self.data.residuals(self.phys(core))

    def core_initial(self):
        return self._core0.copy()

    def core_steps(self):
        kin = {KIN_CONST: [1e-2], KIN_LINEAR: [1e-2, 1e-2, 1e-5],
               KIN_EXP: [1e-2, 1e-2, 1e-6]}[self.kin_code]
        return np.array([1e-8, 1e-8, 1e-2, 1e-2, 1e-2] + kin + [1e-6] * self.free.size)

    def core_priors(self):
        lim = self.max_line_offset_m
        out = {("xi", "eta"): RadiantPrior(self.frame[1]), "x": Uniform(-lim, lim),
               "y": Uniform(-lim, lim), "z": Uniform(-lim, lim)}
        lo, hi = (None, None) if self.v_bounds is None else self.v_bounds
        vname = self._core_names[5]
        if lo is None and vname != "v":
            # the mean speed of a decelerating track may be far below the escape speed (a
            # fireball), which bounds only the speed before the atmosphere
            lo = V_MIN_DECELERATED_M_S
        out[vname] = speed_prior(self.height_m, lo=lo, hi=hi, name=vname)
        if self.kin_code in (KIN_LINEAR, KIN_EXP):
            out["lag"] = Uniform(0.0, self.lag_max)
            if self.kin_code == KIN_LINEAR:
                out["t0"] = Uniform(*self.tau_range)
            else:
                out["ln_a2"] = Uniform(*self.ln_a2_range)
        mt = self.max_toffset
        for n in self._core_names:
            if n.startswith("dt_"):
                out[n] = Uniform(-mt, mt)
        return out

    @property
    def lag_max(self) -> float:
        """Upper bound (m) of the ``lag`` prior: the lag RMS of a constant deceleration
        ``decel_max`` (default 20 v / span, m/s^2) over the whole observed span."""
        v0 = float(self._core0[5])
        amax = 20.0 * v0 / self.span if self.decel_max is None else float(self.decel_max)
        return amax * float(lag_shape(KIN_LINEAR, self.tau_range[0], self.kaux)[2])

    def default_priors(self) -> PriorSet:
        return PriorSet(self.core_priors() | self.noise_priors(), self.param_names)

    def _loglike(self, theta):
        return mpf_loglike_packed(theta, *self._packed)

    def _loglike_many(self, thetas):
        return mpf_loglike_packed_many(thetas, *self._packed)

    pointwise_data = LOS_2D

    def _pointwise_many(self, thetas):
        return mpf_pointwise_packed_many(thetas, *self._packed)

    def _loglike_reference(self, theta):
        """:func:`mpf_loglike` (the full kernel with its residual vectors): the value of
        :meth:`_loglike` up to rounding."""
        return mpf_loglike(theta, *self._args, self._i_sig, self._sig_fixed, self.scale,
                           self.family, self.nu, self._log_scale_sum * 2.0)

    def line(self, theta):
        """``(position at t_ref, unit radiant)`` of ``theta`` (GCRS)."""
        p = self.phys(np.asarray(theta, float))
        return p[0:3].copy(), p[3:6].copy()

    # derived
    def derived(self, theta_samples):
        th = np.ascontiguousarray(np.atleast_2d(np.asarray(theta_samples, float)))
        d = self.data
        X, R, v, tb, kin = begin_states(th, self.frame, self.kin_code, self.n_kin, self.kaux,
                                        self.free, self.dt_fixed, d.model_id, d.t_ref,
                                        self.t_raw_begin, self.begin_station, d.gm, d.gfactor,
                                        d.gmode)
        # The begin time moves with the begin station's offset (milliseconds): one ephemeris
        # epoch, the point solution's begin time, is used for the Earth's state (30 m of
        # orbital motion per ms), so that a draw's values depend on that draw only.
        out = orbit_quantities(self.event.reference_utc, X, R, v, self.t_begin_point)
        if self.kin_code == KIN_LINEAR:
            out["a1"] = kin[:, 1]
        elif self.kin_code == KIN_EXP:
            out["a1"], out["a2"] = kin[:, 1], kin[:, 2]
        return out

    def warnings(self):
        out = geometry_warnings(self.point)
        out += list(self.point.optimizer.get("warnings", []) or [])
        return out

    def metadata(self):
        return super().metadata() | {
            "point_method": self._method, "kinematic_model": self.kin_model.name,
            "t_ref_s": self.t_ref, "kinematic_parameters": list(self._core_names[5:5 + self.n_kin]),
            "gravity_factor": float(self.data.gfactor), "gravity_mode": int(self.data.gmode),
            "free_offsets": [self.station_ids[j] for j in self.free],
            "reference_station": self.point.reference_station,
            "position_ref_gcrs_m": self.frame[0], "reference_radiant_gcrs": self.frame[1]}

    def constant_data(self):
        return super().constant_data() | {"frame": (("frame_row", "xyz"), self.frame)}


OFFSET_PRIOR_MARGIN_S = 0.5
"""The clock-offset prior reaches at least this far (s) beyond every point-solution offset."""


def offset_prior_window(point, dt_free) -> float:
    """Half-width (s) of the uniform clock-offset priors: the point solution's final search
    window (``Solution.timing_info["window_s"]``, which the solver may have widened beyond
    ``max_toffset``), and at least :data:`OFFSET_PRIOR_MARGIN_S` beyond its largest free
    offset, so that the prior never excludes the point solution."""
    info = getattr(point, "timing_info", None) or {}
    window = info.get("window_s", point.options.get("max_toffset", 2.0))
    far = float(np.max(np.abs(dt_free), initial=0.0))
    return max(float(window), far + OFFSET_PRIOR_MARGIN_S)


class MPFConstModel(MPFModel):
    """MPF likelihood with constant speed."""

    name = "mpf-const"
    _method = "mpf-const"


class MPFLinearModel(MPFModel):
    """MPF likelihood with linear deceleration from an onset ``t0``."""

    name = "mpf-linear"
    _method = "mpf-linear"
    derived_units = dict(DERIVED_NAMES) | {"a1": "m/s^2"}


class MPFExpModel(MPFModel):
    """MPF likelihood with the exponential (Jacchia/Whipple) deceleration."""

    name = "mpf-exp"
    _method = "mpf-exp"
    derived_units = dict(DERIVED_NAMES) | {"a1": "m", "a2": "1/s"}
