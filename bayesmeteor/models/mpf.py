"""Numba kernels of the multi-parameter fit (MPF, Gural 2012): the modelled meteor position at
every frame time, and the angular residual of every measured line of sight against the direction
from its (rotating, time-shifted) station to that position, with the analytic Jacobian.

The point solvers (:mod:`.mpf`) and the Bayesian MPF likelihoods share these kernels unchanged:
they are plain array functions ``phys + ray arrays -> residuals (+ Jacobian)``.

Frame and units: GCRS, metres, seconds, radians.

Physical parameter vector ``phys`` (length ``6 + n_kin + M``)
-----------------------------------------------------------------
``phys[0:3] = P``
    Position of the meteor at the reference time ``t_ref`` (s, corrected clock), m.
``phys[3:6] = R``
    Unit vector towards the radiant = minus the direction of motion at ``t_ref`` (used as given;
    callers keep it normalised).
``phys[6:6+n_kin] = kin``
    Parameters of the length model of :mod:`bayesmeteor.models.kinematics` (``model_id``), in model
    time ``tau = t - t_ref``: constant ``(v)``, linear ``(v, a1, t0)``, quadratic, ``exp``
    ``(v_inf, a1, a2)``, ``exp_gural``.
``phys[6+n_kin:] = dt``
    Clock correction of each of the ``M`` stations (s, added to its raw times); callers hold the
    reference station's fixed.

Model (ray ``k`` of station ``j``, corrected time ``t = t_raw + dt_j``, ``tau = t - t_ref``)::

    X(t) = P - R L(tau) - f G(t) P_perp,      P_perp = P - (P . R) R

``G P_perp`` is the gravity drop along the cross-track part of the local downward radial (the
convention of :func:`bayesmeteor.models.kernels.bent_points`; the along-track pull belongs to L),
with the line tangent to the path at ``t_ref`` (zero drop and drop rate there, symmetric in tau) and
``f`` the gravity factor:

* ``GRAVITY_INTEGRATED`` (the project's default model, :class:`~.rays.Gravity` "integrated"):
  ``G = GM int_tref^t (t - t') rho(t')^-3 dt'`` with ``rho`` the geocentric distance of the
  undropped point ``P - R L`` (in closed form, 16-point Gauss-Legendre as the fallback:
  :mod:`.mpf_drop`), the first-order two-body bending over the modelled motion;
* ``GRAVITY_CONSTANT``: ``G = 1/2 g0 tau^2 / rho(t)``, ``g0 = GM / |P|^2`` (Paper I/II).

Gural's code uses ``1/2 g tau^2`` along the radial of ``P`` with ``g = 9.80665 R_E/(R_E + h)``
(a linear height ratio, not squared); WMPL's drop is antisymmetric in t. Neither is used here.

Residuals: the two signed components (rad) of the model direction ``X - S`` relative to the
measured unit ``u`` in its tangent basis ``(e1, e2)`` (the exact-angle components of
:func:`bayesmeteor.models.kernels.angular_residuals`), times ``weight[k]``. For Earth-fixed lines of
sight (azimuth/altitude data) ``u, e1, e2`` are given in the ITRS and the model direction is
rotated into the ITRS at the ray's corrected time, so the measurement stays fixed while the
offsets move; RA/Dec lines of sight are fixed in the GCRS.

Jacobian: exact except for the dependence of the (metre-sized) drop magnitude ``G`` on ``P``,
``R`` and the kinematic parameters, a relative error of ~3 drop/|P| ~ 1e-6 in those columns
(the drop's dependence on time, and on ``P_perp``, is included).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from bayesmeteor.models import kernels
from bayesmeteor.models.kinematics import (
    ID_CONSTANT,
    ID_EXP,
    ID_EXP_GURAL,
    ID_LINEAR,
    ID_QUADRATIC,
    ID_SPLINE,
    length_by_id,
    speed_by_id,
    spline_lag,
)
from bayesmeteor.models.mpf_drop import (  # noqa: F401  (GRAVITY_*, drop_factors re-exported)
    _CH_CHEB,
    _CH_MONO,
    _CH_NODES,
    _CHEB_DEGREES,
    _GL_W,
    _GL_X,
    GRAVITY_CONSTANT,
    GRAVITY_INTEGRATED,
    GRAVITY_MODES,
    GRAVITY_OFF,
    _drop,
    _drop_any,
    _drop_many,
    _drop_setup,
    drop_factors,
)

__all__ = ["GRAVITY_OFF", "GRAVITY_CONSTANT", "GRAVITY_INTEGRATED", "GRAVITY_MODES",
           "drop_factors", "kin_jacobian", "mpf_evaluate", "mpf_sq_residuals", "mpf_positions",
           "rotation_terms", "ray_offset", "MPFData", "MPFParams", "profile_guesses"]



@njit(cache=True)
def kin_jacobian(model_id, t, p, out):
    """dL/dp (SI) of length model ``model_id`` at scalar model time ``t`` (s), into ``out``."""
    if model_id == ID_CONSTANT:
        out[0] = t
    elif model_id == ID_LINEAR:
        tp = max(t - p[2], 0.0)
        out[0] = t
        out[1] = -0.5 * tp * tp
        out[2] = p[1] * tp
    elif model_id == ID_QUADRATIC:
        tp = max(t - p[3], 0.0)
        out[0] = t
        out[1] = -0.5 * tp * tp
        out[2] = tp * tp * tp / 3.0
        out[3] = p[1] * tp - p[2] * tp * tp
    elif model_id == ID_EXP_GURAL:
        e = math.exp(p[2] * t)
        out[0] = t
        out[1] = -e
        out[2] = -p[1] * t * e
    elif model_id == ID_EXP:
        e = math.exp(p[2] * t)
        out[0] = t
        out[1] = -math.expm1(p[2] * t)
        out[2] = -p[1] * t * e
    elif model_id == ID_SPLINE:
        # dL/da_k = -D of a unit deceleration at knot k; the knot grid (t_0, h) is fixed
        q = p.copy()
        out[0] = t
        out[1] = 0.0
        out[2] = 0.0
        for k in range(p.shape[0] - 3):
            q[3:] = 0.0
            q[3 + k] = 1.0
            out[3 + k] = -spline_lag(t, q)[0]


@njit(cache=True)
def mpf_positions(phys, model_id, n_kin, t_ref, t, gm, gfactor, gmode):
    """Modelled positions X (n, 3), m, and velocities dX/dt (n, 3), m/s, at corrected times
    ``t`` (n,), s (GCRS; ``phys`` as in the module docstring, only its first 6 + n_kin used)."""
    P = phys[0:3]
    R = phys[3:6]
    kin = phys[6:6 + n_kin].copy()
    PR = P[0] * R[0] + P[1] * R[1] + P[2] * R[2]
    Pp = P - PR * R
    g0 = gm / (P[0] * P[0] + P[1] * P[1] + P[2] * P[2])
    n = t.shape[0]
    X = np.empty((n, 3))
    V = np.empty((n, 3))
    lo, hi = 0.0, 0.0
    for k in range(n):
        lo = min(lo, t[k] - t_ref)
        hi = max(hi, t[k] - t_ref)
    cf = _drop_setup(P, R, kin, model_id, lo, hi, gmode, _CH_NODES, _CH_CHEB, _CH_MONO,
                     _CHEB_DEGREES)
    for k in range(n):
        tau = t[k] - t_ref
        L = length_by_id(model_id, tau, kin)
        v = speed_by_id(model_id, tau, kin)
        for i in range(3):
            X[k, i] = P[i] - R[i] * L
        G, Gt = _drop_any(cf, P, R, kin, model_id, tau, v, X[k], gm, g0, gmode)
        for i in range(3):
            X[k, i] -= gfactor * G * Pp[i]
            V[k, i] = -R[i] * v - gfactor * Gt * Pp[i]
    return X, V


@njit(cache=True)
def station_terms(itrs, pom, era0, rate, dts):
    """Per station ``j``: its ITRS position (m) through the frozen polar motion ``pom`` (3, 3),
    and ``cos, sin`` of its Earth rotation angle ``era0 + rate dt_j`` (rad) at its clock
    correction ``dts[j]`` (s); the kernels combine them with :func:`rotation_terms`."""
    M = itrs.shape[0]
    p = np.empty((M, 3))
    ca = np.empty(M)
    sa = np.empty(M)
    for j in range(M):
        for i in range(3):
            p[j, i] = pom[i, 0] * itrs[j, 0] + pom[i, 1] * itrs[j, 1] + pom[i, 2] * itrs[j, 2]
        ca[j] = math.cos(era0 + rate * dts[j])
        sa[j] = math.sin(era0 + rate * dts[j])
    return p, ca, sa


@njit(cache=True)
def rotation_terms(t_raw, rate):
    """``cos, sin`` of ``rate * t_raw`` (n,): the per-ray part of the Earth rotation angle
    ``era0 + rate (t_raw + dt_j)``, combined with the station's ``era0 + rate dt_j`` by the
    addition theorem in :func:`mpf_evaluate` and :func:`mpf_sq_residuals` (so both give
    identical station positions)."""
    n = t_raw.shape[0]
    cb = np.empty(n)
    sb = np.empty(n)
    for k in range(n):
        cb[k] = math.cos(rate * t_raw[k])
        sb[k] = math.sin(rate * t_raw[k])
    return cb, sb


@njit(cache=True)
def mpf_evaluate(phys, model_id, n_kin, t_ref, t_raw, station, itrs, u, e1, e2, earth_fixed,
                 weight, c2i, pom, era0, rate, gm, gfactor, gmode, want_jac):
    """Weighted residuals (n, 2), rad, and (if ``want_jac``) their Jacobian (2n, 6 + n_kin + M)
    with respect to ``phys`` (rows ``2k, 2k + 1`` are ray ``k``'s two components); also the
    model points X (n, 3) and station positions S (n, 3), GCRS m.

    Rays: raw times ``t_raw`` (n,), station index ``station`` (n,), station ITRS positions
    ``itrs`` (M, 3), unit lines of sight and tangent bases ``u, e1, e2`` (n, 3) (ITRS rows where
    ``earth_fixed[k]``, else GCRS), ``weight`` (n,). Earth orientation: ``c2i, pom, era0, rate``
    of :meth:`bayesmeteor.observations.frames.EarthOrientation.kernel_arrays`. Gravity: ``gm``
    (m^3/s^2), factor ``gfactor``, mode ``gmode`` (GRAVITY_*)."""
    n = t_raw.shape[0]
    M = itrs.shape[0]
    npar = 6 + n_kin + M
    P = phys[0:3]
    R = phys[3:6]
    kin = phys[6:6 + n_kin].copy()
    dts = phys[6 + n_kin:6 + n_kin + M]
    res = np.empty((n, 2))
    jac = np.zeros((2 * n if want_jac else 0, npar))
    Xo = np.empty((n, 3))
    So = np.empty((n, 3))
    p, ca, sa = station_terms(itrs, pom, era0, rate, dts)
    cb, sb = rotation_terms(t_raw, rate)
    PR = P[0] * R[0] + P[1] * R[1] + P[2] * R[2]
    Pp = P - PR * R
    g0 = gm / (P[0] * P[0] + P[1] * P[1] + P[2] * P[2])
    nloc = 7 + n_kin
    dk = np.zeros(max(n_kin, 1))
    X = np.empty(3)
    Xt = np.empty(3)
    d = np.empty(3)
    dtv = np.empty(3)
    D = np.zeros((3, nloc))
    Mt = np.empty((3, 3))
    lo, hi = 0.0, 0.0
    for k in range(n):
        tk = t_raw[k] + dts[station[k]] - t_ref
        lo = min(lo, tk)
        hi = max(hi, tk)
    cf = _drop_setup(P, R, kin, model_id, lo, hi, gmode, _CH_NODES, _CH_CHEB, _CH_MONO,
                     _CHEB_DEGREES)
    for k in range(n):
        j = station[k]
        t = t_raw[k] + dts[j]
        tau = t - t_ref
        L = length_by_id(model_id, tau, kin)
        v = speed_by_id(model_id, tau, kin)
        for i in range(3):
            X[i] = P[i] - R[i] * L
            Xt[i] = -R[i] * v
        G, Gt = _drop_any(cf, P, R, kin, model_id, tau, v, X, gm, g0, gmode)
        G *= gfactor
        Gt *= gfactor
        for i in range(3):
            X[i] -= G * Pp[i]
            Xt[i] -= Gt * Pp[i]
        # station position and velocity: S = c2i Rz(era0 + rate t) pom r
        c = ca[j] * cb[k] - sa[j] * sb[k]      # cos, sin of era0 + rate t
        s = sa[j] * cb[k] + ca[j] * sb[k]
        q0 = c * p[j, 0] - s * p[j, 1]
        q1 = s * p[j, 0] + c * p[j, 1]
        q2 = p[j, 2]
        for i in range(3):
            Si = c2i[i, 0] * q0 + c2i[i, 1] * q1 + c2i[i, 2] * q2
            Sti = rate * (-c2i[i, 0] * q1 + c2i[i, 1] * q0)
            d[i] = X[i] - Si
            dtv[i] = Xt[i] - Sti
            Xo[k, i] = X[i]
            So[k, i] = Si
        if earth_fixed[k]:
            # d' = pom^T Rz^T c2i^T d, and its time derivative (Earth rotation included)
            w0 = c2i[0, 0] * d[0] + c2i[1, 0] * d[1] + c2i[2, 0] * d[2]
            w1 = c2i[0, 1] * d[0] + c2i[1, 1] * d[1] + c2i[2, 1] * d[2]
            w2 = c2i[0, 2] * d[0] + c2i[1, 2] * d[1] + c2i[2, 2] * d[2]
            z0 = c2i[0, 0] * dtv[0] + c2i[1, 0] * dtv[1] + c2i[2, 0] * dtv[2]
            z1 = c2i[0, 1] * dtv[0] + c2i[1, 1] * dtv[1] + c2i[2, 1] * dtv[2]
            z2 = c2i[0, 2] * dtv[0] + c2i[1, 2] * dtv[1] + c2i[2, 2] * dtv[2]
            y0, y1, y2 = c * w0 + s * w1, -s * w0 + c * w1, w2
            yt0 = c * z0 + s * z1 + rate * (-s * w0 + c * w1)
            yt1 = -s * z0 + c * z1 + rate * (-c * w0 - s * w1)
            yt2 = z2
            for i in range(3):
                d[i] = pom[0, i] * y0 + pom[1, i] * y1 + pom[2, i] * y2
                dtv[i] = pom[0, i] * yt0 + pom[1, i] * yt1 + pom[2, i] * yt2
            if want_jac:
                # Mt = pom^T Rz^T c2i^T
                for i in range(3):
                    for m in range(3):
                        r0 = c * c2i[m, 0] + s * c2i[m, 1]
                        r1 = -s * c2i[m, 0] + c * c2i[m, 1]
                        r2 = c2i[m, 2]
                        Mt[i, m] = pom[0, i] * r0 + pom[1, i] * r1 + pom[2, i] * r2
        du = d[0] * u[k, 0] + d[1] * u[k, 1] + d[2] * u[k, 2]
        w1 = d[0] * e1[k, 0] + d[1] * e1[k, 1] + d[2] * e1[k, 2]
        w2 = d[0] * e2[k, 0] + d[1] * e2[k, 1] + d[2] * e2[k, 2]
        wn = math.sqrt(w1 * w1 + w2 * w2)
        gamma = math.atan2(wn, du)
        f = gamma / wn if wn > 0.0 else 1.0 / du
        wk = weight[k]
        res[k, 0] = wk * f * w1
        res[k, 1] = wk * f * w2
        if not want_jac:
            continue
        # d(residual)/d(d): r_i = h(x) g_i, g_i = w_i / du, x = |g|, h = atan(x) / x
        g1 = w1 / du
        g2 = w2 / du
        x2 = g1 * g1 + g2 * g2
        if x2 < 1e-8:
            h = 1.0 - x2 / 3.0
            hp = -2.0 / 3.0 + 0.8 * x2
        else:
            x = math.sqrt(x2)
            h = math.atan(x) / x
            hp = (1.0 / (1.0 + x2) - h) / x2
        # local derivatives of d: columns P (3), R (3), kin (n_kin), t (1)
        for i in range(3):
            for m in range(3):
                dim = 1.0 if i == m else 0.0
                D[i, m] = dim - G * (dim - R[i] * R[m])
                D[i, 3 + m] = -L * dim + G * (PR * dim + R[i] * P[m])
        if n_kin > 0:
            kin_jacobian(model_id, tau, kin, dk)
            for i in range(3):
                for m in range(n_kin):
                    D[i, 6 + m] = -R[i] * dk[m]
        if earth_fixed[k]:
            for m in range(6 + n_kin):
                c0 = Mt[0, 0] * D[0, m] + Mt[0, 1] * D[1, m] + Mt[0, 2] * D[2, m]
                c1 = Mt[1, 0] * D[0, m] + Mt[1, 1] * D[1, m] + Mt[1, 2] * D[2, m]
                c2 = Mt[2, 0] * D[0, m] + Mt[2, 1] * D[1, m] + Mt[2, 2] * D[2, m]
                D[0, m], D[1, m], D[2, m] = c0, c1, c2
        for i in range(3):
            D[i, nloc - 1] = dtv[i]
        col_t = 6 + n_kin + j
        for comp in range(2):
            gc = g1 if comp == 0 else g2
            for m in range(nloc):
                # dg_i/dd . D[:, m] = (e_i . D - g_i u . D) / du
                uD = u[k, 0] * D[0, m] + u[k, 1] * D[1, m] + u[k, 2] * D[2, m]
                e1D = e1[k, 0] * D[0, m] + e1[k, 1] * D[1, m] + e1[k, 2] * D[2, m]
                e2D = e2[k, 0] * D[0, m] + e2[k, 1] * D[1, m] + e2[k, 2] * D[2, m]
                dg1 = (e1D - g1 * uD) / du
                dg2 = (e2D - g2 * uD) / du
                dgc = dg1 if comp == 0 else dg2
                val = wk * (h * dgc + gc * hp * (g1 * dg1 + g2 * dg2))
                col = m if m < nloc - 1 else col_t
                jac[2 * k + comp, col] += val
    return res, jac, Xo, So


@njit(cache=True, inline="always")
def ray_offset(X0, X1, X2, j, k, p, ca, sa, cos_b, sin_b, c2i, pom, earth_fixed, u, e1, e2):
    """Model point ``X`` (GCRS, m) seen from station ``j`` at ray ``k``: its components
    ``(du, a1, a2)`` along the ray's observed direction ``u[k]`` and the two perpendiculars
    ``e1[k], e2[k]`` (m), and its distance (m). The station moves with the Earth (its ITRS
    position and rotation angle from :func:`station_terms` and :func:`rotation_terms`); rays
    measured in an Earth-fixed frame (``earth_fixed[k]``) are compared there. Shared by the
    lean residual kernel below and the ablation likelihood's."""
    c = ca[j] * cos_b[k] - sa[j] * sin_b[k]
    s = sa[j] * cos_b[k] + ca[j] * sin_b[k]
    q0 = c * p[j, 0] - s * p[j, 1]
    q1 = s * p[j, 0] + c * p[j, 1]
    q2 = p[j, 2]
    d0 = X0 - (c2i[0, 0] * q0 + c2i[0, 1] * q1 + c2i[0, 2] * q2)
    d1 = X1 - (c2i[1, 0] * q0 + c2i[1, 1] * q1 + c2i[1, 2] * q2)
    d2 = X2 - (c2i[2, 0] * q0 + c2i[2, 1] * q1 + c2i[2, 2] * q2)
    dist = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
    if earth_fixed[k]:
        w0 = c2i[0, 0] * d0 + c2i[1, 0] * d1 + c2i[2, 0] * d2
        w1 = c2i[0, 1] * d0 + c2i[1, 1] * d1 + c2i[2, 1] * d2
        w2 = c2i[0, 2] * d0 + c2i[1, 2] * d1 + c2i[2, 2] * d2
        y0, y1, y2 = c * w0 + s * w1, -s * w0 + c * w1, w2
        d0 = pom[0, 0] * y0 + pom[1, 0] * y1 + pom[2, 0] * y2
        d1 = pom[0, 1] * y0 + pom[1, 1] * y1 + pom[2, 1] * y2
        d2 = pom[0, 2] * y0 + pom[1, 2] * y1 + pom[2, 2] * y2
    du = d0 * u[k, 0] + d1 * u[k, 1] + d2 * u[k, 2]
    a1 = d0 * e1[k, 0] + d1 * e1[k, 1] + d2 * e1[k, 2]
    a2 = d0 * e2[k, 0] + d1 * e2[k, 1] + d2 * e2[k, 2]
    return du, a1, a2, dist


@njit(cache=True)
def mpf_sq_residuals(phys, model_id, n_kin, t_ref, t_raw, station, itrs, u, e1, e2,
                     earth_fixed, weight, c2i, pom, era0, rate, gm, gfactor, gmode, cos_b, sin_b,
                     out):
    """Squared norms of the weighted residuals of :func:`mpf_evaluate` (the same model and
    angle), into ``out`` (n,), rad^2: the likelihoods' lean path (no Jacobian, no point
    arrays). ``cos_b, sin_b`` (n,) are ``cos, sin`` of ``rate * t_raw`` (fixed per ray: the
    Earth rotation angle at the corrected time follows by the addition theorem from the
    station's ``era0 + rate dt_j``); the angle ``gamma = atan(|w| / du)`` is squared through
    its series ``gamma^2 = y (1 - y/3 + y^2/5 - y^3/7 + y^4/9)^2`` (``y = |w|^2 / du^2``,
    truncation below ``y^6 / 11``, i.e. exact in double precision for ``y < 1e-4``, lines of
    sight within 0.6 deg of the model), else ``atan2``."""
    n = t_raw.shape[0]
    M = itrs.shape[0]
    P = phys[0:3]
    R = phys[3:6]
    kin = phys[6:6 + n_kin].copy()
    dts = phys[6 + n_kin:6 + n_kin + M]
    p, ca, sa = station_terms(itrs, pom, era0, rate, dts)
    PR = P[0] * R[0] + P[1] * R[1] + P[2] * R[2]
    Pp0, Pp1, Pp2 = P[0] - PR * R[0], P[1] - PR * R[1], P[2] - PR * R[2]
    g0 = gm / (P[0] * P[0] + P[1] * P[1] + P[2] * P[2])
    lo, hi = 0.0, 0.0
    for k in range(n):
        tk = t_raw[k] + dts[station[k]] - t_ref
        lo = min(lo, tk)
        hi = max(hi, tk)
    cf = _drop_setup(P, R, kin, model_id, lo, hi, gmode, _CH_NODES, _CH_CHEB, _CH_MONO,
                     _CHEB_DEGREES)
    taus = np.empty(n)
    for k in range(n):
        taus[k] = t_raw[k] + dts[station[k]] - t_ref
    Gs = np.zeros(n)
    if cf.shape[0] > 0:
        _drop_many(cf, taus, gm, Gs)
    X = np.empty(3)
    for k in range(n):
        j = station[k]
        tau = taus[k]
        L = length_by_id(model_id, tau, kin)
        X[0] = P[0] - R[0] * L
        X[1] = P[1] - R[1] * L
        X[2] = P[2] - R[2] * L
        if gmode != GRAVITY_OFF:
            if cf.shape[0] > 0:
                G = Gs[k]
            else:
                v = speed_by_id(model_id, tau, kin)
                G, _ = _drop(P, R, kin, model_id, tau, v, X, gm, g0, gmode, _GL_X, _GL_W)
            G *= gfactor
            X[0] -= G * Pp0
            X[1] -= G * Pp1
            X[2] -= G * Pp2
        du, a1, a2, _ = ray_offset(X[0], X[1], X[2], j, k, p, ca, sa, cos_b, sin_b, c2i, pom,
                                   earth_fixed, u, e1, e2)
        wn2 = a1 * a1 + a2 * a2
        if du > 0.0 and wn2 < 1e-4 * du * du:
            y = wn2 / (du * du)
            f = 1.0 - y * (1.0 / 3.0 - y * (0.2 - y * (1.0 / 7.0 - y / 9.0)))
            g2 = y * f * f
        else:
            g = math.atan2(math.sqrt(wn2), du)
            g2 = g * g
        out[k] = weight[k] * weight[k] * g2


@dataclass(eq=False)
class MPFData:
    """The ray arrays of one event for :func:`mpf_evaluate`, with a length model and gravity.

    Build it with :meth:`from_rays`; call :meth:`residuals` / :meth:`jacobian` with a ``phys``
    vector (module docstring). ``station`` indexes all ``M`` stations of the event, so ``phys``
    always carries one offset per station (fixed ones held by the caller)."""

    model_id: int
    n_kin: int
    t_ref: float
    t_raw: np.ndarray
    station: np.ndarray
    itrs: np.ndarray
    u: np.ndarray
    e1: np.ndarray
    e2: np.ndarray
    earth_fixed: np.ndarray
    weight: np.ndarray
    c2i: np.ndarray
    pom: np.ndarray
    era0: float
    rate: float
    gm: float
    gfactor: float
    gmode: int

    @property
    def n(self) -> int:
        return int(self.t_raw.size)

    @property
    def n_phys(self) -> int:
        return 6 + self.n_kin + self.itrs.shape[0]

    @classmethod
    def from_rays(cls, event, rays, rows, model, t_ref: float, *, gravity_factor: float = 1.0,
                  gravity_model: str = "integrated", weights=None) -> MPFData:
        """Arrays of ``rays`` (:class:`~.rays.Rays`) rows ``rows`` for length model ``model``
        (:class:`~bayesmeteor.models.kinematics.KinematicModel`). Lines of sight of azimuth/altitude
        stations are taken Earth-fixed at the rays' corrected times (so ``phys`` offsets equal
        to ``rays.offsets`` reproduce ``rays`` exactly). ``weights`` (N,) default: ``1/sigma``
        relative to the median sigma where the event gives sigmas, else 1."""
        rows = np.asarray(rows)
        eo = event.earth
        c2i, pom, era0, rate = eo.kernel_arrays()
        u = np.array(rays.u[rows])
        e1 = np.array(rays.e1[rows])
        e2 = np.array(rays.e2[rows])
        st = rays.station[rows].astype(np.int64)
        fixed = np.array([event.stations[j].directions == "azalt" for j in st], dtype=np.bool_)
        if fixed.any():
            ui = eo.gcrs_to_itrs(u[fixed], rays.t[rows][fixed])
            ui /= np.linalg.norm(ui, axis=1, keepdims=True)
            b1, b2 = kernels.tangent_basis(np.ascontiguousarray(ui))
            u[fixed], e1[fixed], e2[fixed] = ui, b1, b2
        if weights is None:
            w = np.ones(rays.t.size)
            if rays.sigma is not None:
                w = np.median(rays.sigma[rays.used]) / rays.sigma
        else:
            w = np.asarray(weights, float)
        gf = float(gravity_factor)
        return cls(model_id=int(model.model_id), n_kin=int(model.n_params), t_ref=float(t_ref),
                   t_raw=np.ascontiguousarray(rays.t_raw[rows], dtype=float), station=st,
                   itrs=np.ascontiguousarray(rays.itrs, dtype=float),
                   u=np.ascontiguousarray(u), e1=np.ascontiguousarray(e1),
                   e2=np.ascontiguousarray(e2), earth_fixed=fixed,
                   weight=np.ascontiguousarray(w[rows], dtype=float),
                   c2i=np.ascontiguousarray(c2i), pom=np.ascontiguousarray(pom),
                   era0=float(era0), rate=float(rate), gm=kernels.GM_EARTH, gfactor=gf,
                   gmode=GRAVITY_MODES[gravity_model] if gf != 0.0 else GRAVITY_OFF)

    def _call(self, phys, want_jac):
        return mpf_evaluate(np.ascontiguousarray(phys, dtype=float), self.model_id, self.n_kin,
                            self.t_ref, self.t_raw, self.station, self.itrs, self.u, self.e1,
                            self.e2, self.earth_fixed, self.weight, self.c2i, self.pom,
                            self.era0, self.rate, self.gm, self.gfactor, self.gmode, want_jac)

    def residuals(self, phys) -> np.ndarray:
        """Weighted residuals (n, 2), rad."""
        return self._call(phys, False)[0]

    def jacobian(self, phys) -> tuple[np.ndarray, np.ndarray]:
        """(residuals (n, 2), Jacobian (2n, n_phys))."""
        res, jac, _, _ = self._call(phys, True)
        return res, jac

    def points(self, phys) -> tuple[np.ndarray, np.ndarray]:
        """Model points X and station positions S (n, 3), GCRS m, at the rays' times."""
        _, _, X, S = self._call(phys, False)
        return X, S

    def positions(self, phys, t) -> tuple[np.ndarray, np.ndarray]:
        """Model positions and velocities (GCRS, m and m/s) at corrected times ``t`` (s)."""
        return mpf_positions(np.ascontiguousarray(phys, dtype=float), self.model_id,
                             self.n_kin, self.t_ref,
                             np.ascontiguousarray(np.atleast_1d(t), dtype=float), self.gm,
                             self.gfactor, self.gmode)


class MPFParams:
    """The well-conditioned internal parameters of the MPF and their map to ``phys``.

    ``theta = (alpha, beta, x, y, z, kin..., dt of each free station)``:

    * ``alpha, beta`` (rad): radiant ``R = norm(R0 + alpha a + beta b)``, gnomonic angles
      around the anchor radiant ``R0`` with ``(a, b)`` perpendicular to it;
    * ``x, y, z`` (m): position at ``t_ref``, ``A + x a + y b + z R0`` (``x, y`` the offset
      perpendicular to the track, ``z`` along it);
    * kinematics as in :mod:`bayesmeteor.models.kinematics` except for ``exp``, whose internal
      ``(v, q, ln_a2)`` give ``a2 = exp(ln_a2)`` and ``a1 = exp(q - a2 tau_c)`` (``q`` is the
      log of the lag scale ``a1 exp(a2 tau_c)`` at model time ``tau_c``, usually the last
      point), which removes the a1-a2 correlation and keeps both positive;
    * ``dt`` (s): clock corrections of the stations ``free``; the others are ``dt_fixed``.
    """

    _KIN = {"constant": ["v"], "linear": ["v", "a1", "t0"], "quadratic": ["v", "a1", "a2", "t0"],
            "exp": ["v", "q", "ln_a2"]}

    def __init__(self, model, R0, A, free, dt_fixed, tau_c: float, station_ids):
        if model.name not in self._KIN:
            raise ValueError(f"MPFParams: no internal parametrisation for {model.name!r}")
        self.model = model
        self.R0 = np.asarray(R0, float) / np.linalg.norm(R0)
        e1, e2 = kernels.tangent_basis(np.ascontiguousarray(self.R0.reshape(1, 3)))
        self.a, self.b = e1[0], e2[0]
        self.B = np.column_stack([self.a, self.b, self.R0])
        self.A = np.asarray(A, float)
        self.free = np.asarray(free, dtype=int)
        self.dt_fixed = np.asarray(dt_fixed, float)
        self.tau_c = float(tau_c)
        self.nk = model.n_params
        self.names = (["alpha", "beta", "x", "y", "z"] + self._KIN[model.name]
                      + [f"dt_{station_ids[j]}" for j in self.free])
        self.n = len(self.names)

    @property
    def kin_slice(self) -> slice:
        return slice(5, 5 + self.nk)

    @property
    def dt_slice(self) -> slice:
        return slice(5 + self.nk, self.n)

    def kin(self, theta) -> np.ndarray:
        """Kinematic parameters in :mod:`bayesmeteor.models.kinematics` form."""
        k = np.array(theta[self.kin_slice], float)
        if self.model.name == "exp":
            a2 = np.exp(k[2])
            k[1], k[2] = np.exp(k[1] - a2 * self.tau_c), a2
        return k

    def kin_internal(self, kin) -> np.ndarray:
        """Inverse of :meth:`kin`."""
        k = np.array(kin, float)
        if self.model.name == "exp":
            k[1] = np.log(max(k[1], 1e-300)) + k[2] * self.tau_c
            k[2] = np.log(k[2])
        return k

    def phys(self, theta) -> np.ndarray:
        """The kernel's ``phys`` vector (:func:`mpf_evaluate`)."""
        th = np.asarray(theta, float)
        n = self.R0 + th[0] * self.a + th[1] * self.b
        dt = self.dt_fixed.copy()
        dt[self.free] = th[self.dt_slice]
        return np.concatenate([self.A + self.B @ th[2:5], n / np.linalg.norm(n),
                               self.kin(th), dt])

    def dphys(self, theta) -> np.ndarray:
        """d phys / d theta, shape (6 + n_kin + M, n)."""
        th = np.asarray(theta, float)
        nk = self.nk
        D = np.zeros((6 + nk + self.dt_fixed.size, self.n))
        D[0:3, 2:5] = self.B
        n = self.R0 + th[0] * self.a + th[1] * self.b
        nn = np.linalg.norm(n)
        R = n / nn
        D[3:6, 0] = (self.a - R * (R @ self.a)) / nn
        D[3:6, 1] = (self.b - R * (R @ self.b)) / nn
        D[6:6 + nk, 5:5 + nk] = np.eye(nk)
        if self.model.name == "exp":
            a1, a2 = self.kin(th)[1:]
            D[7, 6], D[7, 7], D[8, 7] = a1, -self.tau_c * a2 * a1, a2
        for i, j in enumerate(self.free):
            D[6 + nk + j, 5 + nk + i] = 1.0
        return D


def profile_guesses(name: str, tau, L, n_best: int = 3):
    """Kinematic seeds from the LoS lengths ``L`` (m) against model time ``tau`` (s): a grid
    over the nonlinear parameter (linear: t0; exp: a2) with linear least squares for the rest
    (``L = z0 + L_model``). Returns up to ``n_best`` (rss, z0, kin) at the profile's local
    minima, best first; a negative deceleration is replaced by (almost) none."""
    one = np.ones_like(tau)

    def fit(cols):
        A = np.column_stack([one, tau] + cols)
        coef = np.linalg.lstsq(A, L, rcond=None)[0]
        r = L - A @ coef
        return float(r @ r), coef

    rss0, (z0, v0) = fit([])
    if name == "constant":
        return [(rss0, z0, np.array([v0]))]
    lo, hi = float(tau.min()), float(tau.max())
    span = max(hi - lo, 1e-3)
    out = []
    if name == "linear":
        for t0 in np.linspace(lo, hi, 41):
            rss, c = fit([-0.5 * np.maximum(tau - t0, 0.0) ** 2])
            out.append((rss, c[0], np.array([c[1], c[2], t0])) if c[2] > 0 else
                       (rss0, z0, np.array([v0, 0.0, t0])))
    else:
        for a2 in np.geomspace(0.2 / span, 40.0 / span, 48):
            E = np.expm1(a2 * tau)
            s = float(np.max(np.abs(E)))
            rss, c = fit([-E / s])
            out.append((rss, c[0], np.array([c[1], c[2] / s, a2])) if c[2] > 0 else
                       (rss0, z0, np.array([v0, 1e-3 / np.expm1(a2 * hi), a2])))
    rss = np.array([o[0] for o in out])
    idx = [i for i in range(len(out)) if (i == 0 or rss[i] <= rss[i - 1])
           and (i == len(out) - 1 or rss[i] <= rss[i + 1])]
    return [out[i] for i in sorted(idx, key=lambda i: rss[i])[:n_best]]
