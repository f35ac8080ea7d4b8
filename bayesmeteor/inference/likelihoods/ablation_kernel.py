"""Numba kernels of the ablation likelihood (:mod:`.ablation`): the model positions and
magnitudes of every ray for a parameter vector, the log-likelihood, and the per-draw states the
derived quantities need. Frame GCRS, SI units, angles in rad.

``theta`` layout (:data:`I_KIN` ...): ``xi, eta`` (radiant in the tangent plane of the frame's
``r0``), ``x, y, z`` (position at the anchor time ``t_a``: ``A + x e_east + y e_north + z r0``),
``v_mid`` (speed at ``t_a``, m/s), ``ln_m`` (mass at ``t_a``, ln kg), ``ln_rho`` (bulk density,
ln kg/m^3), ``ln_gamma_a`` (drag-shape factor Gamma A, ln), ``ln_sigma_ref`` (effective
ablation coefficient at the reference air density ``rho_ref`` (packed),
``sigma / (1 + (rho_on / rho_ref)^2)``, ln s^2/m^2),
``h_onset`` (height of the ablation onset, m; the kernel uses the air density there,
``rho_on``), ``ln_tau`` (luminous efficiency, ln; only with magnitudes), the free clock
corrections (s), the angular noise scales (rad, one per station), the magnitude noise scales
(mag, one per station with magnitudes, ``mag_mode`` 0).

Model of ray ``k`` (station ``j``, model time ``tau = t_raw + dt_j - t_a``): the line state of
:func:`bayesmeteor.models.single_body.integrate_line` (``B = Gamma A rho^(-2/3) m^(-1/3)``,
``sigma``, ``rho_on``) gives ``L(tau)``; the position is ``X = P - L R - G(tau) P_perp`` with
``G`` the MPF kernel's integrated gravity drop (:mod:`bayesmeteor.models.mpf_drop`, evaluated
along the constant-speed line: the deceleration changes it by < 1 mm); the residual is the two
tangent components of the direction from the station (Earth rotation, clock offset) to ``X``
relative to the measured line of sight (as :func:`bayesmeteor.models.mpf.mpf_sq_residuals`,
signed). Magnitude: ``-2.5 log10(tau m I_1 / P0m_j) + 5 log10(range / 100 km)`` (apparent;
without the range term for absolute magnitudes), ``I_1`` of
:func:`bayesmeteor.models.single_body.line_log_luminosity`; compared per frame
(``mag_mode`` 0) or through the stations' summed light (1, :func:`_energy_loglike`).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from bayesmeteor.inference.likelihoods.derived import _gauss_total
from bayesmeteor.inference.likelihoods.noise import _t_const
from bayesmeteor.models.atmosphere import table_log_density
from bayesmeteor.models.kinematics import ID_CONSTANT
from bayesmeteor.models.mpf import ray_offset, rotation_terms, station_terms
from bayesmeteor.models.mpf_drop import (
    _CH_CHEB,
    _CH_MONO,
    _CH_NODES,
    _CHEB_DEGREES,
    _GL_W,
    _GL_X,
    GRAVITY_INTEGRATED,
    GRAVITY_OFF,
    _drop,
    _drop_eval,
    _drop_many,
    _drop_setup,
)
from bayesmeteor.models.single_body import (
    FAR_FACTOR,
    NQ,
    ONSET_STEEPNESS,
    eval_line,
    integrate_line,
    line_log_luminosity,
)

__all__ = ["I_KIN", "I_LN_M", "I_LN_RHO", "I_LN_GA", "I_LN_SIGMA", "I_H_ON", "N_PHYS", "pack",
           "ablation_loglike_packed", "ablation_residuals", "ablation_draw_states"]

I_KIN, I_LN_M, I_LN_RHO, I_LN_GA, I_LN_SIGMA, I_H_ON = 5, 6, 7, 8, 9, 10
#: Support of the asymptotic ablation coefficient sigma [s^2/m^2] (0.001-1 s^2/km^2).
LN_SIGMA_MIN, LN_SIGMA_MAX = math.log(1e-9), math.log(1e-6)
N_PHYS = 11          # theta entries before ln_tau / the clock corrections
_LN10 = math.log(10.0)
_NF, _NI = 17, 15


def pack(*, t_a, era0, rate, gm, gfactor, nu, lss, h_top, v_max, n_curv, atm, h_first, rtol,
         v_min, v_lo, ln_rho_ref, frame, centre, atol, dt_fixed, sig_fixed, sigm_fixed, ln_p0m,
         c2i, pom, itrs, t_raw, scale, u, e1, e2, mag_obs, n_stations, free, i_sig, i_sigm,
         family, i_tau, mag_kind, gmode, max_steps, station, earth_fixed, mag_row, mag_sidx,
         mag_mode=0, mag_w=None, energy_sigma=0.3, energy_station_sigma=0.2):
    """The kernel arguments in two flat arrays ``(fl, it)`` (float64, int64); see
    :func:`_unpack` for the layout. ``atol``: the integration's absolute tolerances, (3,) on
    the observed span (above it :data:`~bayesmeteor.models.single_body.FAR_FACTOR` times
    them) or (6,) with those above the first point."""
    n, M = int(np.size(t_raw)), int(n_stations)
    cb, sb = rotation_terms(np.ascontiguousarray(t_raw, dtype=float), float(rate))
    nm = int(np.size(mag_row))
    Mm = int(np.size(sigm_fixed))
    mag_w = np.zeros(nm) if mag_w is None else np.asarray(mag_w, float)
    coeffs = np.ascontiguousarray(atm.coeffs, dtype=float)
    atol = np.asarray(atol, float)
    if atol.size == 3:
        atol = np.concatenate([atol, FAR_FACTOR * atol])
    fl = np.concatenate([
        [t_a, era0, rate, gm, gfactor, nu, lss, h_top, v_max, n_curv, atm.h0, atm.dh, h_first,
         rtol, v_min, v_lo, ln_rho_ref],
        np.ravel(frame), centre, atol, dt_fixed, sig_fixed, sigm_fixed, ln_p0m, np.ravel(c2i),
        np.ravel(pom), np.ravel(itrs), t_raw, scale, cb, sb, np.ravel(u), np.ravel(e1),
        np.ravel(e2), mag_obs, np.ravel(coeffs), mag_w, [energy_sigma, energy_station_sigma]])
    it = np.concatenate([[n, M, len(free), i_sig, i_sigm, family, i_tau, mag_kind, gmode,
                          coeffs.shape[0], nm, Mm, max_steps, 0, mag_mode],
                         free, station, np.asarray(earth_fixed, np.int64), mag_row, mag_sidx])
    return (np.ascontiguousarray(fl, dtype=np.float64), np.ascontiguousarray(it, dtype=np.int64))


@njit(cache=True)
def _unpack(fl, it):
    n, M, nf, nm, Mm, natm = it[0], it[1], it[2], it[10], it[11], it[9]
    o = _NF
    frame = fl[o:o + 12].reshape((4, 3))
    centre = fl[o + 12:o + 15]
    atol = fl[o + 15:o + 21]
    o += 21
    dt_fixed = fl[o:o + M]
    sig_fixed = fl[o + M:o + 2 * M]
    sigm_fixed = fl[o + 2 * M:o + 2 * M + Mm]
    ln_p0m = fl[o + 2 * M + Mm:o + 3 * M + Mm]
    o += 3 * M + Mm
    c2i = fl[o:o + 9].reshape((3, 3))
    pom = fl[o + 9:o + 18].reshape((3, 3))
    o += 18
    itrs = fl[o:o + 3 * M].reshape((M, 3))
    o += 3 * M
    t_raw = fl[o:o + n]
    scale = fl[o + n:o + 2 * n]
    cos_b = fl[o + 2 * n:o + 3 * n]
    sin_b = fl[o + 3 * n:o + 4 * n]
    o += 4 * n
    u = fl[o:o + 3 * n].reshape((n, 3))
    e1 = fl[o + 3 * n:o + 6 * n].reshape((n, 3))
    e2 = fl[o + 6 * n:o + 9 * n].reshape((n, 3))
    o += 9 * n
    mag_obs = fl[o:o + nm]
    coeffs = fl[o + nm:o + nm + 4 * natm].reshape((natm, 4))
    o += nm + 4 * natm
    mag_w = fl[o:o + nm + 2]
    j = _NI
    free = it[j:j + nf]
    station = it[j + nf:j + nf + n]
    efix = it[j + nf + n:j + nf + 2 * n]
    mag_row = it[j + nf + 2 * n:j + nf + 2 * n + nm]
    mag_sidx = it[j + nf + 2 * n + nm:j + nf + 2 * n + nm + M]
    return (frame, centre, atol, dt_fixed, sig_fixed, sigm_fixed, ln_p0m, c2i, pom, itrs,
            t_raw, scale, cos_b, sin_b, u, e1, e2, mag_obs, coeffs, free, station, efix,
            mag_row, mag_sidx, mag_w)


@njit(cache=True)
def _anchor(theta, frame):
    """Position ``P`` (3,) at the anchor time and unit radiant ``R`` (3,) of ``theta``."""
    P = np.empty(3)
    R = np.empty(3)
    rn = 0.0
    for i in range(3):
        P[i] = frame[0, i] + theta[2] * frame[2, i] + theta[3] * frame[3, i] \
            + theta[4] * frame[1, i]
        R[i] = frame[1, i] + theta[0] * frame[2, i] + theta[1] * frame[3, i]
        rn += R[i] * R[i]
    rn = math.sqrt(rn)
    for i in range(3):
        R[i] /= rn
    return P, R


@njit(cache=True)
def _solve(theta, fl, it, taus_out, jb=-1, t_raw_b=0.0):
    """Integrate the line for ``theta``: returns ``(status, table, n_rows, tau_top, y_top, q,
    P, R, dts)`` and the model times of every ray in ``taus_out``; status 0 ok, 1 step budget,
    2 unphysical state, 3 parameters out of the support (non-finite, speed at ``h_top``
    outside [max(escape, v_lo), v_max]). With a station ``jb >= 0`` the integration covers
    only ``h_top`` to the anchor and the raw time ``t_raw_b`` of that station (what the derived
    quantities need)."""
    (frame, centre, atol, dt_fixed, _, _, _, _, _, _, t_raw, _, _, _, _, _, _, _, coeffs, free,
     station, _, _, _, _) = _unpack(fl, it)
    n, nf, i_tau, max_steps = it[0], it[2], it[6], it[12]
    t_a, gm, h_top, v_max, n_curv = fl[0], fl[3], fl[7], fl[8], fl[9]
    h0, dh, h_first, rtol, v_min = fl[10], fl[11], fl[12], fl[13], fl[14]
    q = np.empty(NQ)
    empty = np.empty((0, 17))
    y_top = np.full(3, np.nan)
    P, R = _anchor(theta, frame)
    dts = dt_fixed.copy()
    i_dt = N_PHYS + (1 if i_tau >= 0 else 0)
    for i in range(nf):
        dts[free[i]] = theta[i_dt + i]
    for i in range(i_dt + nf):
        if not math.isfinite(theta[i]):
            return 3, empty, 0, np.nan, y_top, q, P, R, dts
    lo, hi = 0.0, 0.0
    for k in range(n):
        tau = t_raw[k] + dts[station[k]] - t_a
        taus_out[k] = tau
        lo = min(lo, tau)
        hi = max(hi, tau)
    if jb >= 0:
        tb = t_raw_b + dts[jb] - t_a
        lo, hi = min(tb, 0.0), max(tb, 0.0)
    v_mid = theta[I_KIN]
    if not (v_mid > v_min):
        return 3, empty, 0, np.nan, y_top, q, P, R, dts
    lnB = theta[I_LN_GA] - (2.0 / 3.0) * theta[I_LN_RHO] - theta[I_LN_M] / 3.0
    if not (-40.0 < lnB < 40.0 and -60.0 < theta[I_LN_SIGMA] < 0.0):
        return 3, empty, 0, np.nan, y_top, q, P, R, dts
    pc = 0.0
    pr = 0.0
    pp = 0.0
    ppr = 0.0
    for i in range(3):
        d = P[i] - centre[i]
        pc += d * d
        pr += d * R[i]
        pp += P[i] * P[i]
        ppr += P[i] * R[i]
    q[0], q[1], q[2], q[3], q[4], q[5] = pc, pr, n_curv, pp, ppr, gm
    q[6] = math.exp(lnB)
    q[8] = table_log_density(theta[I_H_ON], h0, dh, coeffs)
    # theta holds the effective coefficient at the reference density, sigma_eff(rho_ref) (what
    # the track measures); sigma = sigma_eff (1 + (rho_on / rho_ref)^k), inside its support
    ln_sigma = theta[I_LN_SIGMA] + math.log1p(math.exp(ONSET_STEEPNESS * (q[8] - fl[16])))
    if not (LN_SIGMA_MIN <= ln_sigma <= LN_SIGMA_MAX):
        return 3, empty, 0, np.nan, y_top, q, P, R, dts
    q[7] = math.exp(ln_sigma)
    y0 = np.array([0.0, v_mid, 0.0])
    table, nrow, st, tau_top, y_top = integrate_line(y0, q, h0, dh, coeffs, h_top, lo, hi,
                                                     h_first, atol, rtol, max_steps, v_min)
    if st != 0:
        return st, empty, 0, np.nan, y_top, q, P, R, dts
    # support: the speed at h_top between the escape speed there and v_max
    r2 = pp - 2.0 * ppr * y_top[0] + y_top[0] * y_top[0]
    v_esc = max(math.sqrt(2.0 * gm / math.sqrt(r2)), fl[15])
    if not (v_esc <= y_top[1] <= v_max):
        return 3, empty, 0, tau_top, y_top, q, P, R, dts
    return 0, table, nrow, tau_top, y_top, q, P, R, dts


@njit(cache=True)
def _drop_factors(P, R, v, taus, gm, gmode):
    """Drop factors G (n,) of the integrated gravity drop along the constant-speed line."""
    n = taus.shape[0]
    G = np.zeros(n)
    if gmode == GRAVITY_OFF:
        return G
    lo, hi = 0.0, 0.0
    for k in range(n):
        lo = min(lo, taus[k])
        hi = max(hi, taus[k])
    kin = np.array([v])
    cf = _drop_setup(P, R, kin, ID_CONSTANT, lo, hi, GRAVITY_INTEGRATED, _CH_NODES, _CH_CHEB,
                     _CH_MONO, _CHEB_DEGREES)
    if cf.shape[0] > 0:
        _drop_many(cf, taus, gm, G)
        return G
    X = np.empty(3)
    g0 = gm / (P[0] * P[0] + P[1] * P[1] + P[2] * P[2])
    for k in range(n):
        for i in range(3):
            X[i] = P[i] - R[i] * v * taus[k]
        G[k], _ = _drop(P, R, kin, ID_CONSTANT, taus[k], v, X, gm, g0, GRAVITY_INTEGRATED,
                        _GL_X, _GL_W)
    return G


@njit(cache=True)
def ablation_residuals(theta, fl, it, res, mres):
    """Angular residuals ``res`` (n, 2), rad, and magnitude residuals ``mres`` (nm,),
    observed minus model, of ``theta``; returns the status of :func:`_solve` (residuals are
    only filled for status 0)."""
    (frame, centre, atol, dt_fixed, sig_fixed, sigm_fixed, ln_p0m, c2i, pom, itrs, t_raw,
     scale, cos_b, sin_b, u, e1, e2, mag_obs, coeffs, free, station, efix, mag_row,
     mag_sidx, _) = _unpack(fl, it)
    n, nm, i_tau, mag_kind, gmode = it[0], it[10], it[6], it[7], it[8]
    era0, rate, gm, gfactor, h0, dh = fl[1], fl[2], fl[3], fl[4], fl[10], fl[11]
    taus = np.empty(n)
    st, table, nrow, _, _, q, P, R, dts = _solve(theta, fl, it, taus)
    if st != 0:
        return st
    p, ca, sa = station_terms(itrs, pom, era0, rate, dts)
    G = _drop_factors(P, R, theta[I_KIN], taus, gm, gmode)
    PR = P[0] * R[0] + P[1] * R[1] + P[2] * R[2]
    Pp0, Pp1, Pp2 = P[0] - PR * R[0], P[1] - PR * R[1], P[2] - PR * R[2]
    ys = np.empty(3)
    Ls = np.empty(n)
    vs = np.empty(n)
    ws = np.empty(n)
    rng = np.empty(n)
    for k in range(n):
        if not eval_line(table, nrow, taus[k], ys):
            return 2
        L = ys[0]
        Ls[k], vs[k], ws[k] = ys[0], ys[1], ys[2]
        g = gfactor * G[k]
        X0 = P[0] - R[0] * L - g * Pp0
        X1 = P[1] - R[1] * L - g * Pp1
        X2 = P[2] - R[2] * L - g * Pp2
        du, a1, a2, rng[k] = ray_offset(X0, X1, X2, station[k], k, p, ca, sa, cos_b, sin_b,
                                        c2i, pom, efix, u, e1, e2)
        wn2 = a1 * a1 + a2 * a2
        # signed tangent components of the angle gamma = atan(|a| / du): f = gamma / |a|
        if du > 0.0 and wn2 < 1e-4 * du * du:
            y = wn2 / (du * du)
            f = (1.0 - y * (1.0 / 3.0 - y * (0.2 - y * (1.0 / 7.0 - y / 9.0)))) / du
        else:
            wn = math.sqrt(wn2)
            f = math.atan2(wn, du) / wn if wn > 0.0 else 1.0 / du
        res[k, 0] = f * a1
        res[k, 1] = f * a2
    if nm > 0:
        ln_lum = (theta[i_tau] + theta[I_LN_M]) if i_tau >= 0 else 0.0
        for i in range(nm):
            k = mag_row[i]
            lnI = ln_lum + line_log_luminosity(Ls[k], vs[k], ws[k], q, h0, dh, coeffs)
            m = -2.5 / _LN10 * (lnI - ln_p0m[station[k]])
            if mag_kind == 0:
                m += 5.0 / _LN10 * math.log(rng[k] / 1.0e5)
            mres[i] = mag_obs[i] - m
    return 0


@njit(cache=True)
def _energy_loglike(mres, mag_obs, mag_row, station, mag_sidx, mag_w, n_sta):
    """Photometric-energy log density: per station with magnitudes, ``e_j = ln(E_obs / E_mod)``
    with ``E = sum_k w_k I_k`` over its magnitude frames (trapezoid weights ``w``, s) and
    ``I_obs / I_mod = 10^(0.4 (m_mod - m_obs)) = 10^(-0.4 mres)``; ``e_j = d + c_j`` with a
    common model error ``d ~ N(0, s_E^2)`` and station calibration errors ``c_j ~ N(0,
    s_c^2)`` (``mag_w[-2:] = s_E, s_c``)."""
    nm = mres.shape[0]
    sE, sc = mag_w[nm], mag_w[nm + 1]
    eo = np.zeros(n_sta)
    em = np.zeros(n_sta)
    # observed and model light relative to the model magnitude 0 (a common factor per point)
    for i in range(nm):
        jm = mag_sidx[station[mag_row[i]]]
        mm = mag_obs[i] - mres[i]
        eo[jm] += mag_w[i] * math.exp(-0.4 * _LN10 * mag_obs[i])
        em[jm] += mag_w[i] * math.exp(-0.4 * _LN10 * mm)
    e = np.empty(n_sta)
    for j in range(n_sta):
        if not (eo[j] > 0.0 and em[j] > 0.0):
            return -np.inf
        e[j] = math.log(eo[j] / em[j])
    # covariance sE^2 11^T + sc^2 I: mean along 1, deviations orthogonal to it
    m = n_sta
    mean = 0.0
    for j in range(m):
        mean += e[j]
    mean /= m
    dev = 0.0
    for j in range(m):
        dev += (e[j] - mean) ** 2
    v1 = sc * sc + m * sE * sE         # eigenvalue along 1 / sqrt(m)
    out = -0.5 * (m * mean * mean / v1 + math.log(v1))
    out += -0.5 * (dev / (sc * sc) + (m - 1) * math.log(sc * sc))
    return out - 0.5 * m * math.log(2.0 * math.pi)


@njit(cache=True)
def ablation_loglike_packed(theta, fl, it):
    """Log-likelihood of ``theta`` (module docstring): the angular residuals' noise density
    (Gaussian per station, d = 2, or Student-t) plus the magnitudes' (``mag_mode`` 0: one
    scale per station, same family; 1: the photometric energy per station,
    :func:`_energy_loglike`); ``-inf`` outside the support."""
    n, M, nm, Mm = it[0], it[1], it[10], it[11]
    i_sig, i_sigm, family, mag_mode = it[3], it[4], it[5], it[14]
    nu, lss = fl[5], fl[6]
    (_, _, _, _, sig_fixed, sigm_fixed, _, _, _, _, _, scale, _, _, _, _, _, mag_obs, _, _,
     station,
     _, mag_row, mag_sidx, mag_w) = _unpack(fl, it)
    sigma = np.empty(M)
    for j in range(M):
        sigma[j] = theta[i_sig + j] if i_sig >= 0 else sig_fixed[j]
        if not (sigma[j] > 0.0) or math.isinf(sigma[j]):
            return -np.inf
    sigm = np.empty(Mm)
    for j in range(Mm):
        sigm[j] = theta[i_sigm + j] if i_sigm >= 0 else sigm_fixed[j]
        if not (sigm[j] > 0.0) or math.isinf(sigm[j]):
            return -np.inf
    res = np.empty((n, 2))
    mres = np.empty(nm)
    if ablation_residuals(theta, fl, it, res, mres) != 0:
        return -np.inf
    total = 0.0
    if family == 0:
        Q = np.zeros(M)
        cnt = np.zeros(M)
        for k in range(n):
            Q[station[k]] += (res[k, 0] ** 2 + res[k, 1] ** 2) / (scale[k] * scale[k])
            cnt[station[k]] += 1.0
        total = _gauss_total(Q, cnt, sigma, 2, lss)
    else:
        for k in range(n):
            s = sigma[station[k]] * scale[k]
            qk = res[k, 0] ** 2 + res[k, 1] ** 2
            total += -2.0 * math.log(s) - 0.5 * (nu + 2.0) * math.log1p(qk / (nu * s * s))
        total += n * _t_const(nu, 2)
    if nm > 0 and mag_mode == 1:
        n_sta = 0
        for j in range(M):
            n_sta += 1 if mag_sidx[j] >= 0 else 0
        total += _energy_loglike(mres, mag_obs, mag_row, station, mag_sidx, mag_w, n_sta)
    elif nm > 0 and family == 0:
        Qm = np.zeros(Mm)
        cm = np.zeros(Mm)
        for i in range(nm):
            jm = mag_sidx[station[mag_row[i]]]
            Qm[jm] += mres[i] * mres[i]
            cm[jm] += 1.0
        total += _gauss_total(Qm, cm, sigm, 1, 0.0)
    elif nm > 0:
        for i in range(nm):
            s = sigm[mag_sidx[station[mag_row[i]]]]
            total += -math.log(s) - 0.5 * (nu + 1.0) * math.log1p(mres[i] ** 2 / (nu * s * s))
        total += nm * _t_const(nu, 1)
    return total if total == total else -np.inf


@njit(cache=True)
def ablation_draw_states(thetas, fl, it, jb, t_raw_b):
    """Per draw (rows of ``thetas``): the begin point (station ``jb``'s first used frame, raw
    time ``t_raw_b``): position (n, 3) m, unit radiant of the velocity there (n, 3), model
    speed, drag-free (two-body) speed, corrected time; the speed at ``h_top`` (v_inf), the
    mass ratio ``m(h_top) / m(t_a)``, the asymptotic ablation coefficient sigma (s^2/m^2) and a
    flag (1 where the draw integrates)."""
    nd = thetas.shape[0]
    n, gmode = it[0], it[8]
    gm, gfactor, t_a = fl[3], fl[4], fl[0]
    Xb = np.full((nd, 3), np.nan)
    Rb = np.full((nd, 3), np.nan)
    vb = np.full(nd, np.nan)
    vfree = np.full(nd, np.nan)
    tb = np.full(nd, np.nan)
    vtop = np.full(nd, np.nan)
    mu_top = np.full(nd, np.nan)
    sig = np.full(nd, np.nan)
    ok = np.zeros(nd, dtype=np.int64)
    taus = np.empty(n)
    ys = np.empty(3)
    kin = np.empty(1)
    for i in range(nd):
        st, table, nrow, _, y_top, q, P, R, dts = _solve(thetas[i], fl, it, taus, jb, t_raw_b)
        if st != 0:
            continue
        sig[i] = q[7]
        tau = t_raw_b + dts[jb] - t_a
        if not eval_line(table, nrow, tau, ys):
            continue
        kin[0] = thetas[i, I_KIN]
        G, Gt = 0.0, 0.0
        if gmode != GRAVITY_OFF:
            lo, hi = min(tau, 0.0), max(tau, 0.0)
            cf = _drop_setup(P, R, kin, ID_CONSTANT, lo, hi, GRAVITY_INTEGRATED, _CH_NODES,
                             _CH_CHEB, _CH_MONO, _CHEB_DEGREES)
            if cf.shape[0] > 0:
                G, Gt = _drop_eval(cf, tau, gm)
            G *= gfactor
            Gt *= gfactor
        PR = P[0] * R[0] + P[1] * R[1] + P[2] * R[2]
        V = np.empty(3)
        r2 = 0.0
        for c in range(3):
            pp = P[c] - PR * R[c]
            Xb[i, c] = P[c] - R[c] * ys[0] - G * pp
            V[c] = -R[c] * ys[1] - Gt * pp
            r2 += Xb[i, c] * Xb[i, c]
        sv = math.sqrt(V[0] * V[0] + V[1] * V[1] + V[2] * V[2])
        for c in range(3):
            Rb[i, c] = -V[c] / sv
        rt2 = 0.0
        for c in range(3):
            rt2 += (P[c] - R[c] * y_top[0]) ** 2
        vb[i] = ys[1]
        vtop[i] = y_top[1]
        vfree[i] = math.sqrt(y_top[1] ** 2 + 2.0 * gm * (1.0 / math.sqrt(r2)
                                                         - 1.0 / math.sqrt(rt2)))
        tb[i] = t_a + tau
        mu_top[i] = math.exp(y_top[2])
        ok[i] = 1
    return Xb, Rb, vb, vfree, tb, vtop, mu_top, sig, ok
