"""The gravity drop of the MPF model (:mod:`.mpf_model`): the drop factor ``G`` (the drop is
``G P_perp``, m) and its rate at model times, in closed form where the series applies (the
Gegenbauer series of the constant-speed part, an exactly integrated Chebyshev interpolant of
the lag part; :func:`_drop_setup`) and by 16-point Gauss-Legendre otherwise.

Frame and units: GCRS, metres, seconds. ``gmode``: :data:`GRAVITY_OFF`,
:data:`GRAVITY_CONSTANT` (``1/2 g0 tau^2 / rho``) or :data:`GRAVITY_INTEGRATED` (the module
docstring of :mod:`.mpf_model`).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from bayesmeteor.models.kinematics import (
    ID_CONSTANT,
    ID_EXP,
    ID_EXP_GURAL,
    ID_LINEAR,
    ID_QUADRATIC,
    ID_SPLINE,
    length_by_id,
    speed_by_id,
)

__all__ = ["GRAVITY_OFF", "GRAVITY_CONSTANT", "GRAVITY_INTEGRATED", "GRAVITY_MODES",
           "DROP_TOL", "CHEB_TOL", "SPLINE_CHEB_TOL", "drop_factors"]

GRAVITY_OFF, GRAVITY_CONSTANT, GRAVITY_INTEGRATED = 0, 1, 2
GRAVITY_MODES = {"integrated": GRAVITY_INTEGRATED, "constant": GRAVITY_CONSTANT}
_GL_X, _GL_W = np.polynomial.legendre.leggauss(16)


def _cheb_tables(nmax):
    """For each degree N <= nmax: the Chebyshev points ``s_i = cos(pi (i + 1/2) / (N + 1))``
    and the matrix taking values there to the monomial coefficients (in ``s``) of the
    interpolant, split as values -> Chebyshev coefficients -> monomials so that rounding is
    not amplified (the Chebyshev coefficients of the corrections decay fast)."""
    nodes = np.zeros((nmax + 1, nmax + 1))
    cheb = np.zeros((nmax + 1, nmax + 1, nmax + 1))
    mono = np.zeros((nmax + 1, nmax + 1, nmax + 1))
    for N in range(1, nmax + 1):
        s = np.cos(np.pi * (np.arange(N + 1) + 0.5) / (N + 1))
        nodes[N, :N + 1] = s
        T = np.polynomial.chebyshev.chebvander(s, N)          # (N+1 nodes, N+1 degrees)
        cheb[N, :N + 1, :N + 1] = (2.0 / (N + 1)) * T.T
        cheb[N, 0, :N + 1] *= 0.5
        for k in range(N + 1):
            e = np.zeros(k + 1)
            e[k] = 1.0
            mono[N, :k + 1, k] = np.polynomial.chebyshev.cheb2poly(e)
    return nodes, cheb, mono


_CHEB_DEGREES = np.array([8, 12, 16, 20, 32], dtype=np.int64)
#: Degrees tried for the parametric laws (analytic lags: 20 is enough or nothing is); the
#: ``spline`` law's piecewise-cubic lag converges algebraically and may need 32 (a long,
#: strongly decelerating fireball: Winchcombe's 8 s), still far cheaper than the quadrature.
_N_DEGREES_PARAMETRIC = 4
_CH_NODES, _CH_CHEB, _CH_MONO = _cheb_tables(int(_CHEB_DEGREES.max()))
#: Relative truncation bound of the drop's series (and of the correction's Chebyshev tail).
DROP_TOL = 1e-15
#: Bound of the last two Chebyshev coefficients of the lag part, relative to ``h(0)``.
CHEB_TOL = 1e-14
#: The same bound for the ``spline`` law: its lag is piecewise cubic (the deceleration's slope
#: jumps at the knots), so the coefficients decay only algebraically and 1e-14 would always
#: fall back to Gauss-Legendre (9x the cost of the likelihood); the lag part is ~1e-4 of
#: ``h(0)``, so this bound leaves a relative error of the drop of ~1e-7 (a micrometre for a
#: 10 m drop; ``tests/test_flexible.py`` checks it against the quadrature).
SPLINE_CHEB_TOL = 1e-7
_NG_MAX = 60


@njit(cache=True)
def _length_kink(model_id, kin):
    """Model time before which ``L = v t`` exactly (linear/quadratic onset, the spline's
    first knot), else -inf."""
    if model_id == ID_LINEAR:
        return kin[2]
    if model_id == ID_QUADRATIC:
        return kin[3]
    if model_id == ID_CONSTANT:
        return np.inf
    if model_id == ID_SPLINE:
        return kin[1]
    return -np.inf


@njit(cache=True)
def _drop_setup(P, R, kin, model_id, tau_lo, tau_hi, gmode, ch_nodes, ch_cheb, ch_mono,
                degrees):
    """Coefficients of the integrated drop on model times ``[tau_lo, tau_hi]`` (which must hold
    0): ``cf`` (float array, see :func:`_drop_eval`), or an empty array where the series
    does not apply (then :func:`_drop` integrates by Gauss-Legendre per point).

    With ``a = |P|^2``, ``b = P . R`` and ``|R| = 1`` the integrand of G is
    ``h(L) = (a - 2 b L + L^2)^(-3/2) = a^(-3/2) sum_n C_n(x) e^n`` (``x = b / sqrt(a)``,
    ``e = L / sqrt(a)``, ``C_n`` the Gegenbauer polynomials of index 3/2, ``|C_n| <= (n+1)
    (n+2)/2``). Split ``L(t) = v t + l(t)`` (``v = kin[0]``; ``l`` is the lag):

    * the constant-speed part ``h(v t)`` integrates term by term in closed form:
      ``int_0^tau (tau - t) (v t)^n dt = v^n tau^(n+2) / ((n+1)(n+2))``; the series is cut
      where the tail bound ``(N+2)(N+3)/2 e_max^(N+1) / (1 - e_max)^3`` is below
      :data:`DROP_TOL` (``e_max = |v| max|tau| / sqrt(a)``, 1e-2 for a 60 km track: 8 terms);
    * the lag's part ``D(t) = h(L(t)) - h(v t)`` (zero for a constant speed, and before the
      onset of the linear/quadratic models, which makes it analytic on the rest) is
      interpolated at Chebyshev points of its interval by a polynomial of the smallest degree
      in ``degrees`` whose last two Chebyshev coefficients are below :data:`CHEB_TOL` times
      ``h(0)``; the polynomial integrates exactly. None good enough -> empty (fallback).
    """
    a = P[0] * P[0] + P[1] * P[1] + P[2] * P[2]
    ra = math.sqrt(a)
    h0 = 1.0 / (a * ra)
    v = kin[0]
    tmax = max(abs(tau_lo), abs(tau_hi))
    emax = abs(v) * tmax / ra
    if gmode != GRAVITY_INTEGRATED or not emax < 0.5:
        return np.empty(0)
    x = (P[0] * R[0] + P[1] * R[1] + P[2] * R[2]) / ra
    # Gegenbauer coefficients (index 3/2): n C_n = (2n + 1) x C_{n-1} - (n + 1) C_{n-2}
    ng = 1
    pw = emax * emax / (1.0 - emax) ** 3
    while ng < _NG_MAX:
        if 0.5 * (ng + 2) * (ng + 3) * pw < DROP_TOL:
            break
        ng += 1
        pw *= emax
    kink = _length_kink(model_id, kin)
    lo = max(tau_lo, kink)
    nd = 0
    if lo < tau_hi:
        nd = -1
        c = 0.5 * (lo + tau_hi)
        H = 0.5 * (tau_hi - lo)
        vals = np.empty(degrees[degrees.shape[0] - 1] + 1)
        coef = np.empty(vals.shape[0])
        # exponential lags (exp(a2 t)): start near the degree their Chebyshev series needs
        first = 0
        if model_id == ID_EXP or model_id == ID_EXP_GURAL:
            k = abs(kin[2]) * H
            first = 0 if k < 1.0 else (1 if k < 2.0 else (2 if k < 3.5 else 3))
            first = min(first, degrees.shape[0] - 1)
        n_deg = degrees.shape[0] if model_id == ID_SPLINE else min(degrees.shape[0],
                                                                   _N_DEGREES_PARAMETRIC)
        for idx in range(first, n_deg):
            N = degrees[idx]
            for i in range(N + 1):
                t = c + H * ch_nodes[N, i]
                L = length_by_id(model_id, t, kin)
                r2 = a - 2.0 * ra * x * L + L * L
                w = v * t
                q2 = a - 2.0 * ra * x * w + w * w
                vals[i] = 1.0 / (r2 * math.sqrt(r2)) - 1.0 / (q2 * math.sqrt(q2))
            for k in range(N + 1):
                acc = 0.0
                for i in range(N + 1):
                    acc += ch_cheb[N, k, i] * vals[i]
                coef[k] = acc
            tol = SPLINE_CHEB_TOL if model_id == ID_SPLINE else CHEB_TOL
            if abs(coef[N]) + abs(coef[N - 1]) < tol * h0:
                nd = N
                break
        if nd < 0:
            return np.empty(0)
    # layout: [ng, nd, h0, e_scale, c, H, B1(0), B2(0), cg (ng+1), ct (ng+1), b1 (nd+1),
    #          b2 (nd+1)]
    cf = np.zeros(8 + 2 * (ng + 1) + 2 * (nd + 1))
    cf[0], cf[1], cf[2], cf[3] = ng, nd, h0, v / ra
    cm2, cm1 = 0.0, 1.0
    for n in range(ng + 1):
        cn = 1.0 if n == 0 else ((2 * n + 1) * x * cm1 - (n + 1) * cm2) / n
        if n > 0:
            cm2, cm1 = cm1, cn
        cf[8 + n] = cn / ((n + 1) * (n + 2))
        cf[8 + ng + 1 + n] = cn / (n + 1)
    if nd > 0:
        cf[4], cf[5] = c, H
        o = 8 + 2 * (ng + 1)
        for j in range(nd + 1):
            m = 0.0
            for k in range(j, nd + 1):
                m += ch_mono[nd, j, k] * coef[k]
            cf[o + j] = H * m / (j + 1)               # B1(s) = sum b1_j s^(j+1)
            cf[o + nd + 1 + j] = H * H * m / (j + 2)  # B2(s) = sum b2_j s^(j+2)
        b1z, b2z = _lag_integrals(cf, 0.0)
        cf[6], cf[7] = b1z, b2z
    return cf


@njit(cache=True)
def _lag_integrals(cf, tau):
    """``B1 = int_c^tau D``, ``B2 = int_c^tau (t - c) D`` of the lag part (``D = 0`` left of its
    interval, so the argument is clamped there)."""
    ng, nd = int(cf[0]), int(cf[1])
    c, H = cf[4], cf[5]
    s = min(1.0, max(-1.0, (tau - c) / H))
    o = 8 + 2 * (ng + 1)
    p1 = 0.0
    p2 = 0.0
    for j in range(nd, -1, -1):
        p1 = p1 * s + cf[o + j]
        p2 = p2 * s + cf[o + nd + 1 + j]
    return p1 * s, p2 * s * s


@njit(cache=True)
def _drop_eval(cf, tau, gm):
    """G and dG/dt at model time ``tau`` from :func:`_drop_setup`'s coefficients."""
    ng, nd = int(cf[0]), int(cf[1])
    e = cf[3] * tau
    pg = 0.0
    pt = 0.0
    for n in range(ng, -1, -1):
        pg = pg * e + cf[8 + n]
        pt = pt * e + cf[8 + ng + 1 + n]
    G = cf[2] * tau * tau * pg
    Gt = cf[2] * tau * pt
    if nd > 0:
        b1, b2 = _lag_integrals(cf, tau)
        G += (tau - cf[4]) * (b1 - cf[6]) - (b2 - cf[7])
        Gt += b1 - cf[6]
    return gm * G, gm * Gt


@njit(cache=True)
def _drop_many(cf, tau, gm, out):
    """G alone (no rate) at model times ``tau`` (n,) into ``out``: :func:`_drop_eval` with the
    loops over the points innermost (independent, so they vectorise)."""
    ng, nd = int(cf[0]), int(cf[1])
    n = tau.shape[0]
    e = np.empty(n)
    for k in range(n):
        e[k] = cf[3] * tau[k]
        out[k] = cf[8 + ng]
    for j in range(ng - 1, -1, -1):
        c = cf[8 + j]
        for k in range(n):
            out[k] = out[k] * e[k] + c
    for k in range(n):
        out[k] *= cf[2] * tau[k] * tau[k]
    if nd > 0:
        o = 8 + 2 * (ng + 1)
        c0, H = cf[4], cf[5]
        p1 = np.empty(n)
        p2 = np.empty(n)
        for k in range(n):
            e[k] = min(1.0, max(-1.0, (tau[k] - c0) / H))
            p1[k] = cf[o + nd]
            p2[k] = cf[o + 2 * nd + 1]
        for j in range(nd - 1, -1, -1):
            c1 = cf[o + j]
            c2 = cf[o + nd + 1 + j]
            for k in range(n):
                p1[k] = p1[k] * e[k] + c1
                p2[k] = p2[k] * e[k] + c2
        for k in range(n):
            out[k] += (tau[k] - c0) * (p1[k] * e[k] - cf[6]) - (p2[k] * e[k] * e[k] - cf[7])
    for k in range(n):
        out[k] *= gm


@njit(cache=True)
def _drop(P, R, kin, model_id, tau, v, X, gm, g0, gmode, glx, glw):
    """The drop factor G (the drop is ``G P_perp``, m) at model time ``tau`` and dG/dt (1/s),
    per point (constant model; the integrated one by 16-point Gauss-Legendre: the fallback of
    :func:`_drop_setup` and the reference of its tests)."""
    if gmode == GRAVITY_CONSTANT:
        rho = math.sqrt(X[0] * X[0] + X[1] * X[1] + X[2] * X[2])
        rho_t = -(X[0] * R[0] + X[1] * R[1] + X[2] * R[2]) * v / rho
        G = 0.5 * g0 * tau * tau / rho
        return G, g0 * tau / rho - G * rho_t / rho
    if gmode == GRAVITY_INTEGRATED:
        acc = 0.0
        acc_t = 0.0
        for i in range(glx.shape[0]):
            tq = 0.5 * tau * (glx[i] + 1.0)
            Lq = length_by_id(model_id, tq, kin)
            x0 = P[0] - R[0] * Lq
            x1 = P[1] - R[1] * Lq
            x2 = P[2] - R[2] * Lq
            r = math.sqrt(x0 * x0 + x1 * x1 + x2 * x2)
            w = glw[i] / (r * r * r)
            acc += w * (tau - tq)
            acc_t += w
        return gm * 0.5 * tau * acc, gm * 0.5 * tau * acc_t
    return 0.0, 0.0


@njit(cache=True)
def _drop_any(cf, P, R, kin, model_id, tau, v, X, gm, g0, gmode):
    """:func:`_drop_eval` where the setup applies, else :func:`_drop`."""
    if cf.shape[0] > 0:
        return _drop_eval(cf, tau, gm)
    return _drop(P, R, kin, model_id, tau, v, X, gm, g0, gmode, _GL_X, _GL_W)


@njit(cache=True)
def drop_factors(phys, model_id, n_kin, tau, gm, gmode, series):
    """G and dG/dt (n,) at model times ``tau`` (n,) of ``phys`` (gravity factor 1): by the
    series of :func:`_drop_setup` if ``series`` (and it applies), else per point by
    Gauss-Legendre (for tests and accuracy checks)."""
    P = phys[0:3]
    R = phys[3:6]
    kin = phys[6:6 + n_kin].copy()
    g0 = gm / (P[0] * P[0] + P[1] * P[1] + P[2] * P[2])
    lo, hi = 0.0, 0.0
    for k in range(tau.shape[0]):
        lo = min(lo, tau[k])
        hi = max(hi, tau[k])
    cf = _drop_setup(P, R, kin, model_id, lo, hi, gmode, _CH_NODES, _CH_CHEB, _CH_MONO,
                     _CHEB_DEGREES) if series else np.empty(0)
    G = np.empty(tau.shape[0])
    Gt = np.empty(tau.shape[0])
    X = np.empty(3)
    for k in range(tau.shape[0]):
        L = length_by_id(model_id, tau[k], kin)
        v = speed_by_id(model_id, tau[k], kin)
        for i in range(3):
            X[i] = P[i] - R[i] * L
        G[k], Gt[k] = _drop_any(cf, P, R, kin, model_id, tau[k], v, X, gm, g0, gmode)
    return G, Gt
