"""Numba kernels shared by every solver and likelihood: rays versus a straight line.

One kernel, many users: the classical solvers (IP, LoS, Monte Carlo), the multi-parameter
fits and the Bayesian likelihoods all call these functions unchanged. They take and return
plain float64 arrays (no Python objects), one row per measurement.

Frame and units: GCRS (see :mod:`bayesmeteor.observations.frames`), metres, seconds, radians.

Conventions
-----------
* A **ray** ``k`` is ``S[k] + s u[k]`` (station position ``S`` at the point's time, unit line of
  sight ``u``, ``s >= 0`` in front of the camera).
* The **line** is ``P0 + tau R`` with ``R`` the unit vector *towards the radiant*: the meteor
  moves along ``-R``, so ``tau`` decreases with time and ``-tau`` is the length along the track.
* **Gravity**: the modelled meteor point of ray ``k`` lies on the line shifted by the drop
  ``dh_k`` along the cross-track part of the local downward radial ``-r_hat``
  (``r_hat = X / |X|`` at the point), i.e. ``X_k = P0 - L_k R - dh_k r_hat_perp(X_k)``
  (:func:`bent_points`, drops given per ray, so any drop model can be used);
  :func:`gravity_drop` gives the closed forms, with ``t`` measured from the time at which the
  line is tangent to the path (the earliest observed point), where the drop is zero.
* **Angular residuals** are the model direction (station -> model point) minus the measured
  one, as two signed components in a tangent basis ``(e1, e2)`` of each measured ``u``. The
  basis comes from :func:`tangent_basis` and has no pole singularity; because it depends only on
  the measured data, the components are smooth functions of the line parameters, and
  ``e1**2 + e2**2`` is exactly the squared angle.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = [
    "GM_EARTH",
    "site_positions",
    "closest_points",
    "gravity_drop",
    "bent_points",
    "model_points",
    "tangent_basis",
    "angular_residuals",
    "ray_angles",
    "bent_residuals",
    "line_residuals",
    "cheb_value",
    "GRAVITY_OFF",
    "GRAVITY_CLOSED",
    "GRAVITY_INTEGRATED",
    "gravity_drops",
    "gravity_drop_rates",
    "station_lengths",
    "lengths_with_drops",
]

GM_EARTH = 3.986004418e14
"""Geocentric gravitational constant, m^3 s^-2 (IERS 2010 / WGS84; WMPL uses G M with
G = 6.67384e-11 and M = 5.9722e24, i.e. 3.98572e14, 0.007 % smaller)."""


@njit(cache=True)
def site_positions(r_itrs, t, c2i_t, pom_t, era0, rate):
    """GCRS positions (n, 3) of Earth-fixed sites ``r_itrs`` (n, 3), m, at times ``t`` (n,), s
    from the reference instant: ``S = c2i_t . Rz(era0 + rate t) . pom_t . r_itrs``.

    The matrices and angles are those of
    :meth:`bayesmeteor.observations.frames.EarthOrientation.kernel_arrays`, so shifted clocks (time
    offsets) can be evaluated inside a kernel.
    """
    n = t.shape[0]
    out = np.empty((n, 3))
    for k in range(n):
        p0 = pom_t[0, 0] * r_itrs[k, 0] + pom_t[0, 1] * r_itrs[k, 1] + pom_t[0, 2] * r_itrs[k, 2]
        p1 = pom_t[1, 0] * r_itrs[k, 0] + pom_t[1, 1] * r_itrs[k, 1] + pom_t[1, 2] * r_itrs[k, 2]
        p2 = pom_t[2, 0] * r_itrs[k, 0] + pom_t[2, 1] * r_itrs[k, 1] + pom_t[2, 2] * r_itrs[k, 2]
        a = era0 + rate * t[k]
        c, s = math.cos(a), math.sin(a)
        q0 = c * p0 - s * p1
        q1 = s * p0 + c * p1
        for i in range(3):
            out[k, i] = c2i_t[i, 0] * q0 + c2i_t[i, 1] * q1 + c2i_t[i, 2] * p2
    return out


@njit(cache=True)
def closest_points(S, u, P0, R):
    """Closest points between rays ``S[k] + s u[k]`` (n, 3) and one line ``P0 + tau R``.

    Direction vectors need not be unit. Returns ``(s, tau, ray_points, line_points)``: the ray
    parameters (n,), the line parameters (n,), the points on the rays ("observed CPA") and the
    points on the line ("model CPA"), both (n, 3). A ray exactly parallel to the line has no
    unique closest point: NaN is returned for it (WMPL returns infinities).
    """
    n = S.shape[0]
    s_out = np.empty(n)
    tau_out = np.empty(n)
    ray_pts = np.empty((n, 3))
    line_pts = np.empty((n, 3))
    c = R[0] * R[0] + R[1] * R[1] + R[2] * R[2]
    for k in range(n):
        w0 = S[k, 0] - P0[0]
        w1 = S[k, 1] - P0[1]
        w2 = S[k, 2] - P0[2]
        a = u[k, 0] * u[k, 0] + u[k, 1] * u[k, 1] + u[k, 2] * u[k, 2]
        b = u[k, 0] * R[0] + u[k, 1] * R[1] + u[k, 2] * R[2]
        d = u[k, 0] * w0 + u[k, 1] * w1 + u[k, 2] * w2
        e = R[0] * w0 + R[1] * w1 + R[2] * w2
        den = a * c - b * b
        if den <= 1e-15 * a * c:
            s_out[k] = np.nan
            tau_out[k] = np.nan
        else:
            s_out[k] = (b * e - c * d) / den
            tau_out[k] = (a * e - b * d) / den
        for i in range(3):
            ray_pts[k, i] = S[k, i] + s_out[k] * u[k, i]
            line_pts[k, i] = P0[i] + tau_out[k] * R[i]
    return s_out, tau_out, ray_pts, line_pts


@njit(cache=True)
def gravity_drop(t, gm, r0, vz):
    """Gravity drop ``dh(t)`` (m, positive downwards) for times ``t`` (n,) in s from the point
    where the line is tangent to the path; antisymmetric in ``t`` as in WMPL.

    * ``vz == 0`` (the default in the solvers): ``dh = 1/2 g0 t^2`` with ``g0 = gm / r0^2`` and
      ``r0`` the geocentric distance of the tangent point (Paper I/II). Applied along the
      *current* local radial (as :func:`model_points` does) this equals Keplerian motion to
      third order in ``t`` across the track: the t^3 terms of the f and g series differ from it
      only along the velocity, which the free length L(t) absorbs.
    * ``vz != 0``: the solution of ``dh'' = gm / (r0 + vz t)^2`` for a body whose geocentric
      distance changes at ``vz`` (m/s, negative when descending),
      ``dh = gm / vz^2 (x - ln(1 + x))`` with ``x = vz t / r0`` (a series is used for small
      ``x``; it tends to the first form as ``vz -> 0``). This is the exact drop in a 1/r^2 field
      along a *fixed* vertical; combined with the rotating local radial it double-counts the
      t^3 term, so it is offered only for comparison. (WMPL's second formula is the solution of
      the first-order equation ``dh' = gm t / r^2`` instead; it agrees to leading order.)
    """
    n = t.shape[0]
    out = np.empty(n)
    for k in range(n):
        tk = abs(t[k])
        if vz == 0.0:
            dh = 0.5 * gm / (r0 * r0) * tk * tk
        else:
            x = vz * tk / r0
            if abs(x) < 1e-3:
                # x - ln(1+x) = x^2/2 - x^3/3 + x^4/4 - x^5/5 + x^6/6 - ...
                f = x * x * (0.5 - x * (1.0 / 3.0 - x * (0.25 - x * (0.2 - x / 6.0))))
            else:
                f = x - math.log1p(x)
            dh = gm / (vz * vz) * f
        out[k] = dh if t[k] >= 0.0 else -dh
    return out


@njit(cache=True)
def bent_points(S, u, dh, P0, R):
    """Closest points of rays (n, 3) to the line ``P0 + tau R`` bent down by the drops
    ``dh`` (n,), m (positive downwards, any model: :func:`gravity_drop` or a precomputed one).

    Each ray's model point lies on the line shifted by the cross-track part of the drop,
    ``D_k = dh_k (r_hat - (r_hat . R_hat) R_hat)``, with ``r_hat`` the local radial of the
    undropped point of the same length (two passes; the second changes it by centimetres); the
    closest points are computed against the shifted line ``P0 - D_k + tau R``. A ray through
    ``P0 - L R - D`` then has a zero residual.

    Only the cross-track part is applied (a difference from WMPL, which shifts by the whole
    ``dh r_hat``): the along-track part would move the same line along itself, so residuals are
    identical, but with it ``-tau`` would be ``L - dh cos z`` instead of the along-track
    coordinate of the model point. Here ``-tau`` *is* the length travelled, including gravity's
    along-track pull (real motion, part of L(t), as in an ablation model and the simulator).

    Returns ``(s, tau, ray_points, line_points, drop)``: as :func:`closest_points`, with ``tau``
    measured along each shifted line from ``P0 - D_k`` (``-tau`` = length from ``P0``),
    ``line_points`` the bent-model points, and ``drop`` (n, 3) the vectors ``D_k``.
    """
    n = S.shape[0]
    s_out = np.empty(n)
    tau_out = np.empty(n)
    ray_pts = np.empty((n, 3))
    line_pts = np.empty((n, 3))
    drop = np.zeros((n, 3))
    rn2 = math.sqrt(R[0] * R[0] + R[1] * R[1] + R[2] * R[2])
    q0, q1, q2 = R[0] / rn2, R[1] / rn2, R[2] / rn2
    for k in range(n):
        D0 = D1 = D2 = 0.0
        sk, tk = _closest(S[k, 0], S[k, 1], S[k, 2], u[k, 0], u[k, 1], u[k, 2],
                          P0[0], P0[1], P0[2], R[0], R[1], R[2])
        if dh[k] != 0.0:
            x0, x1, x2 = P0[0] + tk * R[0], P0[1] + tk * R[1], P0[2] + tk * R[2]
            for _ in range(2):
                rn = math.sqrt(x0 * x0 + x1 * x1 + x2 * x2)
                h = dh[k] / rn
                c = x0 * q0 + x1 * q1 + x2 * q2           # r . R_hat (times |x|)
                D0, D1, D2 = h * (x0 - c * q0), h * (x1 - c * q1), h * (x2 - c * q2)
                sk, tk = _closest(S[k, 0], S[k, 1], S[k, 2], u[k, 0], u[k, 1], u[k, 2],
                                  P0[0] - D0, P0[1] - D1, P0[2] - D2, R[0], R[1], R[2])
                # r_hat at the undropped point of the same length, i.e. lp + drop
                x0 = (P0[0] - D0 + tk * R[0]) + D0
                x1 = (P0[1] - D1 + tk * R[1]) + D1
                x2 = (P0[2] - D2 + tk * R[2]) + D2
        drop[k, 0], drop[k, 1], drop[k, 2] = D0, D1, D2
        s_out[k] = sk
        tau_out[k] = tk
        ray_pts[k, 0] = S[k, 0] + sk * u[k, 0]
        ray_pts[k, 1] = S[k, 1] + sk * u[k, 1]
        ray_pts[k, 2] = S[k, 2] + sk * u[k, 2]
        line_pts[k, 0] = (P0[0] - D0) + tk * R[0]
        line_pts[k, 1] = (P0[1] - D1) + tk * R[1]
        line_pts[k, 2] = (P0[2] - D2) + tk * R[2]
    return s_out, tau_out, ray_pts, line_pts, drop


@njit(cache=True)
def _closest(S0, S1, S2, u0, u1, u2, P0, P1, P2, R0, R1, R2):
    """``(s, tau)`` of the closest points between one ray and one line (the arithmetic of
    :func:`closest_points`, allocation-free; NaN for a parallel ray)."""
    w0 = S0 - P0
    w1 = S1 - P1
    w2 = S2 - P2
    c = R0 * R0 + R1 * R1 + R2 * R2
    a = u0 * u0 + u1 * u1 + u2 * u2
    b = u0 * R0 + u1 * R1 + u2 * R2
    d = u0 * w0 + u1 * w1 + u2 * w2
    e = R0 * w0 + R1 * w1 + R2 * w2
    den = a * c - b * b
    if den <= 1e-15 * a * c:
        return np.nan, np.nan
    return (b * e - c * d) / den, (a * e - b * d) / den


@njit(cache=True)
def model_points(S, u, t, P0, R, gm, r0, vz, factor):
    """:func:`bent_points` with the drop ``factor * gravity_drop(t, gm, r0, vz)``; ``t`` (n,)
    in s from the tangent point. ``factor = 0`` gives the straight line."""
    n = S.shape[0]
    if factor == 0.0:
        dh = np.zeros(n)
    else:
        dh = gravity_drop(t, gm, r0, vz)
        for k in range(n):
            dh[k] *= factor
    return bent_points(S, u, dh, P0, R)


@njit(cache=True)
def tangent_basis(u):
    """Orthonormal tangent basis ``(e1, e2)`` (each (n, 3)) of unit vectors ``u`` (n, 3), with
    ``e1 x e2 = u``. ``e1`` is ``u`` crossed with the coordinate axis along which ``u`` has its
    smallest component, so the basis is regular everywhere (no pole singularity; it jumps where
    the choice of axis changes, which is harmless because it depends only on measured data)."""
    n = u.shape[0]
    e1 = np.empty((n, 3))
    e2 = np.empty((n, 3))
    for k in range(n):
        ax = 0
        if abs(u[k, 1]) < abs(u[k, ax]):
            ax = 1
        if abs(u[k, 2]) < abs(u[k, ax]):
            ax = 2
        # e1 = axis x u
        if ax == 0:
            a0, a1, a2 = 0.0, -u[k, 2], u[k, 1]
        elif ax == 1:
            a0, a1, a2 = u[k, 2], 0.0, -u[k, 0]
        else:
            a0, a1, a2 = -u[k, 1], u[k, 0], 0.0
        nrm = math.sqrt(a0 * a0 + a1 * a1 + a2 * a2)
        a0, a1, a2 = a0 / nrm, a1 / nrm, a2 / nrm
        e1[k, 0], e1[k, 1], e1[k, 2] = a0, a1, a2
        # e2 = u x e1
        e2[k, 0] = u[k, 1] * a2 - u[k, 2] * a1
        e2[k, 1] = u[k, 2] * a0 - u[k, 0] * a2
        e2[k, 2] = u[k, 0] * a1 - u[k, 1] * a0
    return e1, e2


@njit(cache=True)
def angular_residuals(S, u, e1, e2, X):
    """Signed angular residuals (n, 2), rad: the direction from ``S[k]`` to the model point
    ``X[k]`` relative to the measured unit ``u[k]``, as components along ``e1[k]``, ``e2[k]``.

    The components are ``gamma * (w . e_i) / |w|`` with ``w`` the part of the model direction
    perpendicular to ``u`` and ``gamma`` the exact angle, so their squares sum to ``gamma^2``
    at any size (not only for small angles).
    """
    n = S.shape[0]
    out = np.empty((n, 2))
    for k in range(n):
        d0 = X[k, 0] - S[k, 0]
        d1 = X[k, 1] - S[k, 1]
        d2 = X[k, 2] - S[k, 2]
        du = d0 * u[k, 0] + d1 * u[k, 1] + d2 * u[k, 2]
        w1 = d0 * e1[k, 0] + d1 * e1[k, 1] + d2 * e1[k, 2]
        w2 = d0 * e2[k, 0] + d1 * e2[k, 1] + d2 * e2[k, 2]
        w = math.sqrt(w1 * w1 + w2 * w2)
        gamma = math.atan2(w, du)
        f = gamma / w if w > 0.0 else 1.0 / du
        out[k, 0] = f * w1
        out[k, 1] = f * w2
    return out


@njit(cache=True)
def ray_angles(S, u, X):
    """Unsigned angle (n,), rad, between each ray ``u[k]`` and the direction ``X[k] - S[k]``
    (atan2 form, accurate at all angles)."""
    n = S.shape[0]
    out = np.empty(n)
    for k in range(n):
        d0 = X[k, 0] - S[k, 0]
        d1 = X[k, 1] - S[k, 1]
        d2 = X[k, 2] - S[k, 2]
        c0 = u[k, 1] * d2 - u[k, 2] * d1
        c1 = u[k, 2] * d0 - u[k, 0] * d2
        c2 = u[k, 0] * d1 - u[k, 1] * d0
        out[k] = math.atan2(math.sqrt(c0 * c0 + c1 * c1 + c2 * c2),
                            u[k, 0] * d0 + u[k, 1] * d1 + u[k, 2] * d2)
    return out


@njit(cache=True)
def bent_residuals(S, u, e1, e2, dh, weight, P0, R):
    """Weighted angular residuals (n, 2), rad, of rays against the line bent by the drops
    ``dh`` (n,): the fused :func:`bent_points` + :func:`angular_residuals`, each row scaled by
    ``weight[k]``. This is the LoS objective (sum of squares = weighted sum of squared
    angles)."""
    _, _, _, X, _ = bent_points(S, u, dh, P0, R)
    res = angular_residuals(S, u, e1, e2, X)
    for k in range(S.shape[0]):
        res[k, 0] *= weight[k]
        res[k, 1] *= weight[k]
    return res


@njit(cache=True)
def line_residuals(S, u, e1, e2, t, weight, P0, R, gm, r0, vz, factor):
    """:func:`bent_residuals` with the drop ``factor * gravity_drop(t, gm, r0, vz)``."""
    _, _, _, X, _ = model_points(S, u, t, P0, R, gm, r0, vz, factor)
    res = angular_residuals(S, u, e1, e2, X)
    for k in range(S.shape[0]):
        res[k, 0] *= weight[k]
        res[k, 1] *= weight[k]
    return res


# ------------------------------------------------------------------ length models and drops

GRAVITY_OFF, GRAVITY_CLOSED, GRAVITY_INTEGRATED = 0, 1, 2
"""Drop models of :func:`gravity_drops` (``gpar[0]``): none, the closed forms of
:func:`gravity_drop`, the integrated two-body drop along a Chebyshev length model."""

_GL_X, _GL_W = np.polynomial.legendre.leggauss(16)


@njit(cache=True)
def cheb_value(x, c):
    """Chebyshev series ``sum c_i T_i(x)`` at scalar ``x`` (Clenshaw, as ``numpy``'s
    ``chebval``)."""
    n = c.shape[0]
    if n == 1:
        return c[0]
    if n == 2:
        return c[0] + c[1] * x
    x2 = 2.0 * x
    c0 = c[n - 2]
    c1 = c[n - 1]
    for i in range(3, n + 1):
        tmp = c0
        c0 = c[n - i] - c1
        c1 = tmp + c1 * x2
    return c0 + c1 * x


@njit(cache=True)
def gravity_drops(t, gpar, gcoef, gpoint, gradiant):
    """Drop magnitudes (n,), m, at corrected times ``t`` (n,), s, of the drop model packed by
    :meth:`bayesmeteor.models.rays.Gravity.kernel_args`: ``gpar = (model, factor, t0, gm, r0,
    vz, centre, half_span)``; for :data:`GRAVITY_INTEGRATED` the length model's Chebyshev
    coefficients ``gcoef`` and the tangent point and direction ``gpoint``, ``gradiant``
    (16-point Gauss-Legendre, as ``Gravity``'s integrated model)."""
    n = t.shape[0]
    mode = int(gpar[0])
    factor, t0, gm = gpar[1], gpar[2], gpar[3]
    if mode == GRAVITY_OFF or factor == 0.0:
        return np.zeros(n)
    if mode == GRAVITY_CLOSED:
        tt = np.empty(n)
        for k in range(n):
            tt[k] = t[k] - t0
        out = gravity_drop(tt, gm, gpar[4], gpar[5])
        for k in range(n):
            out[k] *= factor
        return out
    centre, half = gpar[6], gpar[7]
    L0 = cheb_value((t0 - centre) / half, gcoef)
    # rho^2 = |point - L radiant|^2 = P^2 - 2 L (point . radiant) + L^2 radiant^2
    P2 = gpoint[0] * gpoint[0] + gpoint[1] * gpoint[1] + gpoint[2] * gpoint[2]
    pr = gpoint[0] * gradiant[0] + gpoint[1] * gradiant[1] + gpoint[2] * gradiant[2]
    R2 = gradiant[0] * gradiant[0] + gradiant[1] * gradiant[1] + gradiant[2] * gradiant[2]
    out = np.empty(n)
    for k in range(n):
        tau = t[k] - t0
        acc = 0.0
        for i in range(_GL_X.shape[0]):
            node = t0 + 0.5 * tau * (_GL_X[i] + 1.0)
            L = cheb_value((node - centre) / half, gcoef) - L0
            r2 = P2 - 2.0 * L * pr + L * L * R2
            acc += _GL_W[i] * (t[k] - node) / (r2 * math.sqrt(r2))
        L = cheb_value((t[k] - centre) / half, gcoef) - L0
        out[k] = factor * gm * math.sqrt(P2 - 2.0 * L * pr + L * L * R2) * (
            0.5 * tau * acc)
    return out


@njit(cache=True)
def _cheb_derivative(c):
    """Coefficients of the derivative of a Chebyshev series (``numpy``'s ``chebder``)."""
    n = c.shape[0] - 1
    if n < 1:
        return np.zeros(1)
    c = c.copy()
    der = np.empty(n)
    for j in range(n, 2, -1):
        der[j - 1] = (2 * j) * c[j]
        c[j - 2] += (j * c[j]) / (j - 2)
    if n > 1:
        der[1] = 4 * c[2]
    der[0] = c[1]
    return der


@njit(cache=True)
def gravity_drop_rates(t, gpar, gcoef, gpoint, gradiant):
    """Time derivatives ``d dh / dt`` (n,), m/s, of :func:`gravity_drops` (same arguments):
    ``g0 |t - t0|`` for the constant drop, ``gm / (vz r0) x / (1 + x)`` for the
    inverse-square one, and for the integrated one ``gm (rho' I + rho I')`` with
    ``I' = int_t0^t rho^-3`` (the same Gauss-Legendre nodes)."""
    n = t.shape[0]
    mode = int(gpar[0])
    factor, t0, gm = gpar[1], gpar[2], gpar[3]
    out = np.zeros(n)
    if mode == GRAVITY_OFF or factor == 0.0:
        return out
    if mode == GRAVITY_CLOSED:
        r0, vz = gpar[4], gpar[5]
        for k in range(n):
            tk = abs(t[k] - t0)
            if vz == 0.0:
                out[k] = factor * gm / (r0 * r0) * tk
            else:
                x = vz * tk / r0
                out[k] = factor * gm / (vz * r0) * x / (1.0 + x)
        return out
    centre, half = gpar[6], gpar[7]
    dcoef = _cheb_derivative(gcoef)
    L0 = cheb_value((t0 - centre) / half, gcoef)
    P2 = gpoint[0] * gpoint[0] + gpoint[1] * gpoint[1] + gpoint[2] * gpoint[2]
    pr = gpoint[0] * gradiant[0] + gpoint[1] * gradiant[1] + gpoint[2] * gradiant[2]
    R2 = gradiant[0] * gradiant[0] + gradiant[1] * gradiant[1] + gradiant[2] * gradiant[2]
    for k in range(n):
        tau = t[k] - t0
        acc = 0.0
        acc1 = 0.0
        for i in range(_GL_X.shape[0]):
            node = t0 + 0.5 * tau * (_GL_X[i] + 1.0)
            L = cheb_value((node - centre) / half, gcoef) - L0
            r2 = P2 - 2.0 * L * pr + L * L * R2
            q = _GL_W[i] / (r2 * math.sqrt(r2))
            acc += q * (t[k] - node)
            acc1 += q
        L = cheb_value((t[k] - centre) / half, gcoef) - L0
        rho = math.sqrt(P2 - 2.0 * L * pr + L * L * R2)
        dL = cheb_value((t[k] - centre) / half, dcoef) / half
        drho = (L * R2 - pr) * dL / rho
        out[k] = factor * gm * (drho * 0.5 * tau * acc + rho * 0.5 * tau * acc1)
    return out


@njit(cache=True)
def station_lengths(t_raw, r_itrs, u, los_itrs, azalt, dt, c2i_t, pom_t, era0, rate, P0, R,
                    gpar, gcoef, gpoint, gradiant):
    """Model lengths ``-tau`` (n,), m, of one station's rays on the bent line ``P0, R`` with
    its clock corrected by ``dt`` (s): the station (ITRS ``r_itrs`` (n, 3)) moved to the times
    ``t_raw + dt`` and, when ``azalt``, its Earth-fixed lines of sight ``los_itrs`` (n, 3)
    rotated with it (else the GCRS ``u`` (n, 3) are used); the drop of the packed gravity
    model (:func:`gravity_drops`) at those times."""
    n = t_raw.shape[0]
    t = np.empty(n)
    for k in range(n):
        t[k] = t_raw[k] + dt
    dh = gravity_drops(t, gpar, gcoef, gpoint, gradiant)
    return lengths_with_drops(t_raw, r_itrs, u, los_itrs, azalt, dt, c2i_t, pom_t, era0, rate,
                              P0, R, dh)


@njit(cache=True)
def lengths_with_drops(t_raw, r_itrs, u, los_itrs, azalt, dt, c2i_t, pom_t, era0, rate, P0, R,
                       dh):
    """:func:`station_lengths` with the drops ``dh`` (n,), m, given."""
    n = t_raw.shape[0]
    t = np.empty(n)
    for k in range(n):
        t[k] = t_raw[k] + dt
    S = site_positions(r_itrs, t, c2i_t, pom_t, era0, rate)
    if azalt:
        u = site_positions(los_itrs, t, c2i_t, pom_t, era0, rate)
    tau = bent_points(S, u, dh, P0, R)[1]
    out = np.empty(n)
    for k in range(n):
        out[k] = -tau[k]
    return out
