"""Lines of sight (Borovička 1990, as modified in WMPL): the line that minimises the angular
misfit of every measured line of sight.

Parametrisation (differs from WMPL, which varies the 6 components of ``P0`` and ``R`` with
Nelder-Mead, two of them gauge freedoms): 4 parameters ``p = (alpha, beta, x, y)`` around a
seed line ``(A, R0)``: direction ``R = norm(R0 + alpha a + beta b)`` (gnomonic angles, rad) and
the line's intersection with the plane through the anchor ``A`` perpendicular to ``R0`` at
``A + x a + y b`` (m), with ``(a, b)`` an orthonormal basis perpendicular to ``R0``. Every line
within 90 deg of the seed has exactly one parameter vector. The anchor is the seed line's point
nearest the centre of the observations, and the fit is repeated once from its own solution so
that the reported covariance is that of small angles about the fitted direction.

Objective: the weighted sum of squared angular residuals (two signed components per ray,
:func:`bayesmeteor.models.kernels.bent_residuals`, including the gravity drop when on),
minimised by Levenberg-Marquardt (numba, :func:`_line_lm`: Marquardt scaling, iterated to
machine precision) with a central-difference Jacobian of the numba residual kernel.
``loss="l1"`` gives WMPL's objective, the weighted sum of (unsquared) angles, smoothed as
``sum W_k f^2 rho(gamma_k^2 / f^2)`` with the soft-L1 ``rho(z) = 2 (sqrt(1 + z) - 1)`` and a
small ``f`` (default 1 arcsec), minimised by iteratively reweighted least squares on both
components of each ray, so the loss is rotation invariant.

Weights: per point ``1/sigma`` (relative, from ``Station.sigma_deg`` or ``sigma_arcsec`` when all
stations give one), times ``sin q_j`` for ``station_weights="incidence"`` (WMPL's ``sin^2 q_j``
weight on the squared angles, used by WMPL with more than two stations; ``q_j`` is the angle
between the radiant and the station's mean line of sight). Off by default: the angular
residuals are already the measurement errors, so a least-squares fit needs no geometric weight.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from bayesmeteor.errors import ConvergenceError, ValidationError
from bayesmeteor.models import kernels
from bayesmeteor.models.kernels import bent_residuals
from bayesmeteor.models.rays import OFF, Gravity, Line, Rays

__all__ = ["LineFit", "fit_line", "ray_weights", "perpendicular_basis"]

_STEPS = np.array([1e-8, 1e-8, 1e-3, 1e-3])   # FD steps: rad, rad, m, m
_ARCSEC = np.pi / 180.0 / 3600.0


@dataclass(frozen=True, eq=False)
class LineFit:
    """Result of :func:`fit_line`.

    Attributes
    ----------
    line : Line
        Fitted line (point: the anchor-plane intersection, near the observations' centre).
    cost : float
        Final objective, 1/2 sum of squared weighted residuals (rad^2; for ``loss="l1"`` the
        last reweighted one).
    rms_arcsec : float
        RMS angular residual of the used points (unweighted, arcsec). The residuals are the
        cross-track part of the errors only, so this estimates the per-axis sigma.
    nfev : int
        Residual evaluations (all passes; the Jacobian's are not counted).
    success : bool
    message : str
    covariance : ndarray (4, 4)
        Covariance of ``(alpha, beta, x, y)`` about the solution (rad, m), scaled by the
        residual variance ``sum(r^2) / (N - 4)`` (an a-posteriori estimate; one degree of
        freedom per ray since the along-track error component leaves no residual).
    basis : ndarray (2, 3)
        The perpendicular unit vectors ``a, b`` of ``alpha, beta`` (GCRS).
    radiant_covariance : ndarray (3, 3)
        Covariance of the radiant unit vector (rad^2, GCRS).
    iterations : int
        Reweighting iterations (1 for ``loss="l2"``).
    """

    line: Line
    cost: float
    rms_arcsec: float
    nfev: int
    success: bool
    message: str
    covariance: np.ndarray
    basis: np.ndarray
    radiant_covariance: np.ndarray
    iterations: int


def perpendicular_basis(r: np.ndarray) -> np.ndarray:
    """Two orthonormal vectors (2, 3) perpendicular to unit ``r`` (regular everywhere)."""
    e1, e2 = kernels.tangent_basis(np.ascontiguousarray(np.asarray(r, float).reshape(1, 3)))
    return np.array([e1[0], e2[0]])


def ray_weights(rays: Rays, line: Line | None = None, station_weights: str | None = None
                ) -> np.ndarray:
    """Relative residual weights (N,) for every row (see the module docstring)."""
    w = np.ones(rays.t.size)
    if rays.sigma is not None:
        w = np.median(rays.sigma[rays.used]) / rays.sigma
    if station_weights in (None, "none", False):
        return w
    if station_weights != "incidence":
        raise ValidationError(f"option 'station_weights' = {station_weights!r} must be None or "
                              "'incidence'")
    live = [j for j, sl in enumerate(rays.slices) if rays.used[sl].any()]
    if line is None or len(live) <= 2:
        return w
    for j in live:
        sl = rays.slices[j]
        mean_u = rays.u[sl][rays.used[sl]].mean(axis=0)
        q = np.arctan2(np.linalg.norm(np.cross(line.radiant, mean_u)),
                       abs(np.dot(line.radiant, mean_u)))
        w[sl] *= np.sin(q)
    return w


def fit_line(rays: Rays, seed: Line, gravity: Gravity = OFF, *, loss: str = "l2",
             weights: np.ndarray | None = None, l1_scale_arcsec: float = 1.0,
             max_nfev: int = 200, max_irls: int = 60) -> LineFit:
    """LoS line fit of the used rays, started from ``seed`` (module docstring)."""
    if loss not in ("l2", "l1"):
        raise ValidationError(f"option 'loss' = {loss!r} must be 'l2' or 'l1'")
    idx = np.flatnonzero(rays.used)
    if idx.size < 4:
        raise ValidationError(f"only {idx.size} usable points; the line needs at least 4")
    data = _Data(rays, idx, gravity,
                 np.ones(idx.size) if weights is None else np.asarray(weights, float)[idx])
    f_scale = l1_scale_arcsec * _ARCSEC
    omega = np.ones(idx.size)
    line, nfev, it, success, message = seed, 0, 0, True, ""
    for it in range(1, (max_irls if loss == "l1" else 1) + 1):
        prev = line
        # Two passes: the second re-anchors at the first solution (covariance about p = 0).
        for _ in range(2):
            line, sol = _solve(data, line, np.sqrt(omega), max_nfev)
            nfev += sol.nfev
        success, message = bool(sol.success), str(sol.message)
        if loss == "l2":
            break
        gamma = np.hypot(*_raw_residuals(data, line).T)
        omega = 1.0 / np.sqrt(1.0 + (gamma / f_scale) ** 2)
        if it > 1 and (np.linalg.norm(line.radiant - prev.radiant) < 1e-11 and
                       _offset(line, prev) < 1e-5):
            break
    J = sol.jac
    cost = float(sol.cost)
    if not np.isfinite(cost):
        raise ConvergenceError(f"LoS fit: non-finite residuals ({message}); a line of sight is "
                               "parallel to the trajectory or the seed is far off")
    # One degree of freedom per ray, not two: the component of a ray's error along the
    # meteor's apparent path only slides its closest point along the line and leaves no
    # residual, so the residual variance is sum(r^2) / (N - 4).
    s2 = 2.0 * cost / max(idx.size - 4, 1)
    try:
        cov = np.linalg.inv(J.T @ J) * s2
    except np.linalg.LinAlgError:
        cov = np.full((4, 4), np.nan)
    basis = sol.basis
    rcov = basis.T @ cov[:2, :2] @ basis
    gamma = np.hypot(*_raw_residuals(data, line).T)
    return LineFit(line=line, cost=cost, rms_arcsec=float(np.sqrt(np.mean(gamma ** 2)) / _ARCSEC),
                   nfev=nfev, success=success, message=message, covariance=cov, basis=basis,
                   radiant_covariance=rcov, iterations=it)


class _Data:
    """Contiguous arrays of the used rays, as the kernel wants them."""

    def __init__(self, rays: Rays, idx, gravity: Gravity, w):
        self.S = np.ascontiguousarray(rays.S[idx])
        self.u = np.ascontiguousarray(rays.u[idx])
        self.e1 = np.ascontiguousarray(rays.e1[idx])
        self.e2 = np.ascontiguousarray(rays.e2[idx])
        self.dh = np.ascontiguousarray(gravity.drop(rays.t[idx]))
        self.w = np.ascontiguousarray(w, dtype=float)


def _raw_residuals(data: _Data, line: Line) -> np.ndarray:
    return kernels.bent_residuals(data.S, data.u, data.e1, data.e2, data.dh,
                                  np.ones(len(data.dh)), line.point, line.radiant)


def _offset(a: Line, b: Line) -> float:
    d = a.point - b.point
    return float(np.linalg.norm(d - np.dot(d, b.radiant) * b.radiant))


@njit(cache=True)
def _line_residuals(S, u, e1, e2, dh, w, A, R0, a, b, p):
    """Residuals (2n,) at parameters ``p = (alpha, beta, x, y)`` about anchor ``A`` and
    seed direction ``R0`` with perpendicular basis ``a, b``."""
    P = A + p[2] * a + p[3] * b
    R = R0 + p[0] * a + p[1] * b
    R = R / math.sqrt(R[0] * R[0] + R[1] * R[1] + R[2] * R[2])
    return bent_residuals(S, u, e1, e2, dh, w, P, R).ravel()


@njit(cache=True)
def _line_jacobian(S, u, e1, e2, dh, w, A, R0, a, b, p, steps):
    """Central-difference Jacobian (2n, 4) of :func:`_line_residuals`."""
    n2 = 2 * S.shape[0]
    J = np.empty((n2, 4))
    for i in range(4):
        dp = np.zeros(4)
        dp[i] = steps[i]
        fp = _line_residuals(S, u, e1, e2, dh, w, A, R0, a, b, p + dp)
        fm = _line_residuals(S, u, e1, e2, dh, w, A, R0, a, b, p - dp)
        for k in range(n2):
            J[k, i] = (fp[k] - fm[k]) / (2.0 * steps[i])
    return J


@njit(cache=True)
def _line_lm(S, u, e1, e2, dh, w, A, R0, a, b, steps, max_nfev):
    """Levenberg-Marquardt (Marquardt scaling, Nielsen's damping update) of the 4 line
    parameters from ``p = 0``, iterated to machine precision (the relative cost decrease,
    predicted and actual, below 1e-15, or the gradient orthogonal to the residuals).
    Returns ``(p, residuals, Jacobian at p, nfev, status)``; status 1 converged, 0 the
    evaluation budget ran out, -1 non-finite residuals."""
    p = np.zeros(4)
    r = _line_residuals(S, u, e1, e2, dh, w, A, R0, a, b, p)
    nfev = 1
    if not np.all(np.isfinite(r)):
        return p, r, np.zeros((r.shape[0], 4)), nfev, -1
    J = _line_jacobian(S, u, e1, e2, dh, w, A, R0, a, b, p, steps)
    cost = 0.5 * (r @ r)
    mu = 1e-3
    nu = 2.0
    while nfev < max_nfev:
        g = J.T @ r
        H = J.T @ J
        cos = 0.0
        for i in range(4):
            if H[i, i] > 0.0 and cost > 0.0:
                cos = max(cos, abs(g[i]) / math.sqrt(H[i, i] * 2.0 * cost))
        if cost == 0.0 or cos <= 1e-15:
            return p, r, J, nfev, 1
        dmax = max(H[0, 0], H[1, 1], H[2, 2], H[3, 3])
        M = H.copy()
        for i in range(4):
            M[i, i] += mu * max(H[i, i], 1e-15 * dmax)
        step = np.linalg.solve(M, -g)
        pred = -(g @ step + 0.5 * (step @ (H @ step)))
        pn = p + step
        rn = _line_residuals(S, u, e1, e2, dh, w, A, R0, a, b, pn)
        nfev += 1
        cn = 0.5 * (rn @ rn)
        if np.isfinite(cn) and cn <= cost:
            actual = cost - cn
            rho = actual / pred if pred > 0.0 else 0.0
            mu *= max(1.0 / 3.0, 1.0 - (2.0 * rho - 1.0) ** 3)
            nu = 2.0
            p, r = pn, rn
            J = _line_jacobian(S, u, e1, e2, dh, w, A, R0, a, b, p, steps)
            small = actual <= 1e-15 * cost and pred <= 1e-15 * cost
            cost = cn
            if small:
                return p, r, J, nfev, 1
        else:
            if pred <= 1e-15 * cost:      # no predicted gain left: at the minimum
                return p, r, J, nfev, 1
            mu *= nu
            nu *= 2.0
    return p, r, J, nfev, 0


class _LMResult:
    """What :func:`_solve` reports of one solve (the fields of scipy's result it used)."""

    def __init__(self, p, fun, jac, nfev, status, basis):
        self.x, self.fun, self.jac, self.nfev, self.basis = p, fun, jac, int(nfev), basis
        self.cost = 0.5 * float(fun @ fun)
        self.success = status == 1 and bool(np.all(np.isfinite(fun)))
        self.message = {1: "converged (relative cost change below 1e-15)",
                        0: "evaluation budget exhausted",
                        -1: "non-finite residuals"}[int(status)]


def _solve(data: _Data, seed: Line, extra_w, max_nfev):
    """One LM solve (numba, :func:`_line_lm`) from ``seed`` with residual weights
    ``data.w * extra_w``."""
    R0 = np.ascontiguousarray(seed.radiant, dtype=float)
    basis = perpendicular_basis(R0)
    a, b = np.ascontiguousarray(basis[0]), np.ascontiguousarray(basis[1])
    # Anchor: the seed line's point nearest the mean of the rays' closest points.
    _, tau, _, _ = kernels.closest_points(data.S, data.u, seed.point, R0)
    tau_mid = np.nanmedian(tau)
    A = seed.point + (tau_mid if np.isfinite(tau_mid) else 0.0) * R0
    w = np.ascontiguousarray(data.w * extra_w)
    p, fun, jac, nfev, status = _line_lm(data.S, data.u, data.e1, data.e2, data.dh, w, A, R0,
                                         a, b, _STEPS, int(max_nfev))
    R = R0 + p[0] * a + p[1] * b
    line = Line(A + p[2] * a + p[3] * b, R / np.sqrt(R @ R))
    # Jacobian at the solution, for the covariance; basis is seed-relative and the
    # second pass (re-anchored at this solution) makes it the fitted direction's.
    return line, _LMResult(p, fun, jac, nfev, status, basis)
