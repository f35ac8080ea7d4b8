"""Numba kernels of the clock-offset refinement (:mod:`.timing`): the shared Chebyshev length
curve fitted by weighted least squares, its variable-projection residuals and their analytic
Jacobian with respect to the offsets, and a bounded Levenberg-Marquardt on them.

The problem (stage 3 of :mod:`.timing`): rows ``i`` of the stations being fitted, each with
its own-clock time ``t_i``, station ``s(i)`` with offset ``x_s`` and weight ``w_s``; the
length ``d_i(x_s)`` of the ray on the current line with the station moved to the corrected
time (:func:`bayesmeteor.models.kernels.station_lengths`), or a given constant. With the
design ``A_ik = T_k((t_i + x_s(i) - centre) / half)`` and ``M = W A``, the polynomial is
``c = M^+ W d`` and the residuals ``r = W d - M c``, a function of the offsets alone
(variable projection). Its Jacobian (Golub & Pereyra 1973, full form) is::

    dr/dx_f = P (W dd/dx_f - dM/dx_f c) - (M^+)^T (dM/dx_f)^T r,      P = I - Q Q^T

with ``M = Q R``; ``dM/dx_f`` and ``dd/dx_f`` are non-zero only on station ``f``'s rows:
``w_f T_k'(z) / half`` analytically and the along-track speed of the station's motion (a
central difference of the length kernel, 1 ms step: the lengths are smooth, ~0.5 km/s at
most, so the difference is exact to ~1e-9).

Units: s, m. The minimiser is an exact-Jacobian projected Levenberg-Marquardt (offsets held
in their box ``[lo, hi]``; bound offsets whose gradient points out are frozen for the step),
iterated until the actual (accepted step) or predicted (rejected step) relative decrease of
the cost is below 1e-12, as the former ``scipy.optimize.least_squares`` calls (``ftol``): the
offsets are then within ~1e-5 of their uncertainty of the minimum, and the cost's own
rounding (lengths of ~1e5 m) is not much smaller.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from bayesmeteor.models.kernels import (
    gravity_drop_rates,
    gravity_drops,
    lengths_with_drops,
    station_lengths,
)

__all__ = ["cheb_fit", "all_lengths", "vp_residuals", "refine_offsets", "FD_STEP_S"]

FD_STEP_S = 1e-3
"""Central-difference step (s) of the lengths' derivative with respect to an offset."""


@njit(cache=True)
def _design(z, deg):
    n = z.shape[0]
    A = np.empty((n, deg + 1))
    for i in range(n):
        A[i, 0] = 1.0
        if deg >= 1:
            A[i, 1] = z[i]
        for k in range(2, deg + 1):
            A[i, k] = 2.0 * z[i] * A[i, k - 1] - A[i, k - 2]
    return A


@njit(cache=True)
def _design_derivative(z, deg):
    """``T_k'(z)`` (n, deg + 1)."""
    n = z.shape[0]
    T = _design(z, deg)
    D = np.zeros((n, deg + 1))
    for i in range(n):
        if deg >= 1:
            D[i, 1] = 1.0
        for k in range(2, deg + 1):
            D[i, k] = 2.0 * T[i, k - 1] + 2.0 * z[i] * D[i, k - 1] - D[i, k - 2]
    return D


@njit(cache=True)
def _qt(Q, v):
    """``Q^T v``."""
    n, p = Q.shape
    out = np.zeros(p)
    for k in range(p):
        acc = 0.0
        for i in range(n):
            acc += Q[i, k] * v[i]
        out[k] = acc
    return out


@njit(cache=True)
def _q(Q, y):
    """``Q y``."""
    n, p = Q.shape
    out = np.zeros(n)
    for i in range(n):
        acc = 0.0
        for k in range(p):
            acc += Q[i, k] * y[k]
        out[i] = acc
    return out


@njit(cache=True)
def _qr_solve(M, b):
    """Least squares ``M c = b`` by QR: returns ``(Q, R, c, r)`` with ``r = b - M c``."""
    Q, R = np.linalg.qr(M)
    qb = _qt(Q, b)
    p = R.shape[0]
    c = np.zeros(p)
    for k in range(p - 1, -1, -1):
        acc = qb[k]
        for j in range(k + 1, p):
            acc -= R[k, j] * c[j]
        c[k] = acc / R[k, k] if R[k, k] != 0.0 else 0.0
    r = b - _q(Q, qb)
    return Q, R, c, r


@njit(cache=True)
def cheb_fit(z, d, w, deg):
    """Weighted least-squares Chebyshev fit of ``d`` (n,) at scaled times ``z`` (n,) with
    row weights ``w`` (n,): returns ``(weighted residuals (n,), coefficients (deg + 1,))``."""
    A = _design(z, deg)
    n = z.shape[0]
    M = np.empty_like(A)
    b = np.empty(n)
    for i in range(n):
        b[i] = w[i] * d[i]
        for k in range(deg + 1):
            M[i, k] = w[i] * A[i, k]
    _, _, c, r = _qr_solve(M, b)
    return r, c


@njit(cache=True)
def all_lengths(t_raw, start, stop, azalt, itrs, u, los_itrs, c2i, pom, era0, rate, P0, R,
                gpar, gcoef, gpoint, gradiant, offsets, out):
    """Lengths (m) of every fitted station (rows ``start[j]:stop[j]``) at ``offsets`` (per
    fitted station, s), written to ``out``."""
    for j in range(start.shape[0]):
        a, b = start[j], stop[j]
        L = station_lengths(t_raw[a:b], itrs[a:b], u[a:b], los_itrs[a:b], azalt[j],
                            offsets[j], c2i, pom, era0, rate, P0, R, gpar, gcoef, gpoint,
                            gradiant)
        for k in range(b - a):
            out[a + k] = L[k]


@njit(cache=True)
def vp_residuals(t_raw, start, stop, wst, d, dd, offsets, free, centre, half, deg,
                 want_jac):
    """Variable-projection residuals (n,) of the weighted shared-curve fit and, with
    ``want_jac``, their Jacobian (n, len(free)) with respect to the offsets of the fitted
    stations listed in ``free``; ``d`` the lengths, ``dd`` their derivatives (module
    docstring). Returns ``(r, J, coefficients)``."""
    n = t_raw.shape[0]
    m = start.shape[0]
    z = np.empty(n)
    wrow = np.empty(n)
    for j in range(m):
        for i in range(start[j], stop[j]):
            z[i] = (t_raw[i] + offsets[j] - centre) / half
            wrow[i] = wst[j]
    A = _design(z, deg)
    p = deg + 1
    M = np.empty((n, p))
    b = np.empty(n)
    for i in range(n):
        b[i] = wrow[i] * d[i]
        for k in range(p):
            M[i, k] = wrow[i] * A[i, k]
    Q, Rm, c, r = _qr_solve(M, b)
    nf = free.shape[0]
    J = np.zeros((n, nf))
    if not want_jac or nf == 0:
        return r, J, c
    D = _design_derivative(z, deg)
    for col in range(nf):
        j = free[col]
        v = np.zeros(n)
        g = np.zeros(p)
        for i in range(start[j], stop[j]):
            dp = 0.0
            for k in range(p):
                dk = wrow[i] * D[i, k] / half
                dp += dk * c[k]
                g[k] += dk * r[i]
            v[i] = wrow[i] * dd[i] - dp
        # P v
        pv = v - _q(Q, _qt(Q, v))
        # Q R^-T g (forward substitution R^T y = g)
        y = np.zeros(p)
        for k in range(p):
            acc = g[k]
            for i2 in range(k):
                acc -= Rm[i2, k] * y[i2]
            y[k] = acc / Rm[k, k] if Rm[k, k] != 0.0 else 0.0
        qy = _q(Q, y)
        for i in range(n):
            J[i, col] = pv[i] - qy[i]
    return r, J, c


@njit(cache=True)
def _evaluate(t_raw, start, stop, azalt, itrs, u, los_itrs, c2i, pom, era0, rate, P0, R,
              gpar, gcoef, gpoint, gradiant, fixed_lengths, d_fixed, wst, offsets, free,
              centre, half, deg, want_jac, d, dd, last):
    """Residuals (and Jacobian) at ``offsets``. ``d`` (lengths), ``dd`` (their derivatives)
    and ``last`` (the offsets they belong to, per station; NaN: none) are kept between calls:
    a station whose offset did not change is not recomputed."""
    if fixed_lengths:
        return vp_residuals(t_raw, start, stop, wst, d_fixed, dd, offsets, free, centre, half,
                            deg, want_jac)
    is_free = np.zeros(start.shape[0], dtype=np.bool_)
    for col in range(free.shape[0]):
        is_free[free[col]] = True
    for j in range(start.shape[0]):
        if offsets[j] == last[j]:
            continue
        a, b = start[j], stop[j]
        n = b - a
        t = np.empty(n)
        for k in range(n):
            t[k] = t_raw[a + k] + offsets[j]
        dh = gravity_drops(t, gpar, gcoef, gpoint, gradiant)
        L = lengths_with_drops(t_raw[a:b], itrs[a:b], u[a:b], los_itrs[a:b], azalt[j],
                               offsets[j], c2i, pom, era0, rate, P0, R, dh)
        if is_free[j]:
            # drops at t +- h from their rate (exact to O(h^2), which the central difference
            # cancels): the integrated drop is the dearest part of the lengths
            ddh = gravity_drop_rates(t, gpar, gcoef, gpoint, gradiant)
            hi = lengths_with_drops(t_raw[a:b], itrs[a:b], u[a:b], los_itrs[a:b], azalt[j],
                                    offsets[j] + FD_STEP_S, c2i, pom, era0, rate, P0, R,
                                    dh + FD_STEP_S * ddh)
            lo = lengths_with_drops(t_raw[a:b], itrs[a:b], u[a:b], los_itrs[a:b], azalt[j],
                                    offsets[j] - FD_STEP_S, c2i, pom, era0, rate, P0, R,
                                    dh - FD_STEP_S * ddh)
            for k in range(n):
                dd[a + k] = (hi[k] - lo[k]) / (2.0 * FD_STEP_S)
        for k in range(n):
            d[a + k] = L[k]
        last[j] = offsets[j]
    return vp_residuals(t_raw, start, stop, wst, d, dd, offsets, free, centre, half, deg,
                        want_jac)


@njit(cache=True)
def refine_offsets(t_raw, start, stop, azalt, itrs, u, los_itrs, c2i, pom, era0, rate, P0, R,
                   gpar, gcoef, gpoint, gradiant, fixed_lengths, d_fixed, wst, offsets, free,
                   lo, hi, centre, half, deg, max_iter):
    """Offsets (per fitted station, s) minimising the weighted shared-curve residuals, the
    ``free`` ones within ``[lo, hi]`` (module docstring); returns ``(offsets, iterations,
    evaluations)``."""
    nf = free.shape[0]
    x = offsets.copy()
    for a in range(nf):
        x[free[a]] = min(max(x[free[a]], lo[a]), hi[a])
    n = t_raw.shape[0]
    d, dd = np.empty(n), np.zeros(n)
    last = np.full(start.shape[0], np.nan)
    r, J, _ = _evaluate(t_raw, start, stop, azalt, itrs, u, los_itrs, c2i, pom, era0, rate,
                        P0, R, gpar, gcoef, gpoint, gradiant, fixed_lengths, d_fixed, wst, x,
                        free, centre, half, deg, True, d, dd, last)
    nev = 1
    cost = 0.5 * (r @ r)
    mu = -1.0
    nu = 2.0
    it = 0
    while it < max_iter:
        it += 1
        g = J.T @ r
        H = J.T @ J
        act = np.zeros(nf, dtype=np.bool_)
        gmax = 0.0
        for a in range(nf):
            v = x[free[a]]
            if (v <= lo[a] and g[a] > 0.0) or (v >= hi[a] and g[a] < 0.0):
                act[a] = True
            elif H[a, a] > 0.0:
                # cosine between the residuals and the column: 0 at a minimum
                gmax = max(gmax, abs(g[a]) / math.sqrt(H[a, a] * 2.0 * cost))
        if cost == 0.0 or gmax <= 1e-12:
            break
        dmax = 0.0
        for a in range(nf):
            dmax = max(dmax, H[a, a])
        if mu < 0.0:
            mu = 1e-8                 # Marquardt damping, relative to diag(J^T J)
        accepted = False
        done = False
        while not accepted:
            A = H.copy()
            rhs = -g
            for a in range(nf):
                A[a, a] += mu * max(H[a, a], 1e-12 * dmax)
                if act[a]:
                    for b2 in range(nf):
                        A[a, b2] = 0.0
                        A[b2, a] = 0.0
                    A[a, a] = 1.0
                    rhs[a] = 0.0
            step = np.linalg.solve(A, rhs)
            xn = x.copy()
            for a in range(nf):
                k = free[a]
                xn[k] = min(max(x[k] + step[a], lo[a]), hi[a])
                step[a] = xn[k] - x[k]
            smax = 0.0
            xmax = 0.0
            for a in range(nf):
                smax = max(smax, abs(step[a]))
                xmax = max(xmax, abs(x[free[a]]))
            if smax <= 1e-15 * (1.0 + xmax):
                done = True
                break
            rn, Jn, _ = _evaluate(t_raw, start, stop, azalt, itrs, u, los_itrs, c2i, pom,
                                  era0, rate, P0, R, gpar, gcoef, gpoint, gradiant,
                                  fixed_lengths, d_fixed, wst, xn, free, centre, half, deg,
                                  True, d, dd, last)
            nev += 1
            cn = 0.5 * (rn @ rn)
            pred = -(g @ step + 0.5 * (step @ (H @ step)))
            actual = cost - cn
            if actual >= 0.0 and cn == cn:
                accepted = True
                rho = actual / pred if pred > 0.0 else 0.0
                mu *= max(1.0 / 3.0, 1.0 - (2.0 * rho - 1.0) ** 3)
                nu = 2.0
                x = xn
                r, J = rn, Jn
                small_f = actual <= 1e-12 * cost
                small_x = smax <= 1e-13 * (1.0 + xmax)
                cost = cn
                if small_f or small_x:
                    done = True
            else:
                if pred <= 1e-12 * cost:      # nothing left to gain above the rounding
                    done = True
                    break
                mu *= nu
                nu *= 2.0
                if mu > 1e20:
                    done = True
                    break
        if done:
            break
    return x, it, nev
