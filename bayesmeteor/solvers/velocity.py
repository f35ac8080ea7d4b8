"""Speeds from the along-track lengths: the Paper I sliding ("progressive") fit for the initial
velocity, the first-half average velocity (FHAV), the average velocity, and lags.

Inputs are pooled points ``(t, L)``: corrected times (s, reference station's clock) and lengths
from the begin point (m, increasing with time), with their station index.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

__all__ = ["SlidingFit", "sliding_fit", "fhav", "average_velocity", "initial_slope_guess",
           "line_fit"]


@dataclass(frozen=True)
class SlidingFit:
    """Result of :func:`sliding_fit`: ``L ~ v t + c`` over points ``[start, end)`` of the
    time-sorted pool. ``sigma_v`` (m/s) is the standard error scaled by the robust residual
    variance (WMPL reports the unscaled ``(J^T J)^-1``, which is not a calibrated error);
    ``accepted`` is False when no candidate passed the lag test and the fallback was used."""

    v: float
    c: float
    sigma_v: float
    start: int
    end: int
    fraction: float
    score: float
    accepted: bool


def line_fit(t, d):
    """Ordinary least-squares ``d = v t + c``; returns ``(v, c)`` (closed form about the mean
    time, where the two columns are orthogonal)."""
    t = np.asarray(t, float)
    d = np.asarray(d, float)
    x = t - t.mean()
    xx = float(x @ x)
    v = float(x @ d / xx) if xx > 0 else 0.0     # one time only: lstsq's minimum-norm slope
    return v, float(d.mean() - v * t.mean())


def fhav(t, d):
    """First-half average velocity (§3.4): the OLS slope through the first ``floor(N/2)``
    time-sorted pooled points. Returns ``(v, c)``. Exact for constant speed; for a
    decelerating meteor it is the mean speed over the first half (biased low)."""
    order = np.argsort(t, kind="stable")
    half = max(2, len(order) // 2)
    sel = order[:half]
    return line_fit(np.asarray(t)[sel], np.asarray(d)[sel])


def average_velocity(t_list, d_list) -> float:
    """Mean over stations of (last - first length) / (last - first time), m/s (WMPL's v_avg)."""
    vs = [(d[-1] - d[0]) / (t[-1] - t[0]) for t, d in zip(t_list, d_list)
          if len(t) > 1 and t[-1] > t[0]]
    return float(np.mean(vs)) if vs else float("nan")


def initial_slope_guess(t_list, d_list, part: float = 0.25) -> float:
    """Median over stations of the OLS slope of their first ``part`` of points (at least 4)."""
    vs = []
    for t, d in zip(t_list, d_list):
        n = len(t)
        k = min(n, max(4, int(part * n)))
        if k >= 2:
            vs.append(line_fit(t[:k], d[:k])[0])
    return float(np.median(vs))


@njit(cache=True, error_model="numpy")
def _soft_l1_objective(t, d, w, tc, p0, p1, f2, r):
    """Soft-L1 objective of the line ``d = p0 (t - tc) + p1``; fills ``r`` with residuals."""
    obj = 0.0
    for k in range(t.size):
        r[k] = d[k] - (p0 * (t[k] - tc) + p1)
        obj += w[k] * 2.0 * f2 * (math.sqrt(1.0 + r[k] * r[k] / f2) - 1.0)
    return obj


@njit(cache=True, error_model="numpy")
def _robust_line_kernel(t, d, w, f_scale, max_iter):
    """The damped-Newton soft-L1 line fit of :func:`_robust_line` (numba): returns
    ``(v, c, sigma_v)``."""
    n = t.size
    tc = 0.0
    for k in range(n):
        tc += t[k]
    tc /= n
    # Weighted least-squares start (the 2 x 2 normal equations of the centred design).
    s00 = s01 = s11 = b0 = b1 = 0.0
    for k in range(n):
        x = t[k] - tc
        s00 += w[k] * x * x
        s01 += w[k] * x
        s11 += w[k]
        b0 += w[k] * x * d[k]
        b1 += w[k] * d[k]
    det = s00 * s11 - s01 * s01
    p0 = (s11 * b0 - s01 * b1) / det
    p1 = (s00 * b1 - s01 * b0) / det
    f2 = f_scale * f_scale
    r = np.empty(n)
    rn = np.empty(n)
    obj = _soft_l1_objective(t, d, w, tc, p0, p1, f2, r)
    for _ in range(max_iter):
        g0 = g1 = h00 = h01 = h11 = 0.0
        for k in range(n):
            x = t[k] - tc
            z = 1.0 + r[k] * r[k] / f2
            gk = w[k] * 2.0 * r[k] / math.sqrt(z)
            hk = w[k] * 2.0 / z ** 1.5
            g0 -= x * gk
            g1 -= gk
            h00 += hk * x * x
            h01 += hk * x
            h11 += hk
        det = h00 * h11 - h01 * h01
        st0 = -(h11 * g0 - h01 * g1) / det
        st1 = -(h00 * g1 - h01 * g0) / det
        lam = 1.0
        while True:
            new_obj = _soft_l1_objective(t, d, w, tc, p0 + lam * st0, p1 + lam * st1, f2, rn)
            if new_obj <= obj or lam < 1e-6:
                break
            lam *= 0.5
        p0 += lam * st0
        p1 += lam * st1
        done = abs(lam * st0) <= 1e-12 * max(abs(p0), 1.0) or new_obj >= obj
        obj = new_obj
        r[:] = rn
        if done:
            break
    # Sandwich (M-estimator) covariance H^-1 B H^-1, B = sum (w phi')^2 a a^T.
    h00 = h01 = h11 = q00 = q01 = q11 = 0.0
    for k in range(n):
        x = t[k] - tc
        z = 1.0 + r[k] * r[k] / f2
        hk = w[k] * 2.0 / z ** 1.5
        gk = w[k] * 2.0 * r[k] / math.sqrt(z)
        h00 += hk * x * x
        h01 += hk * x
        h11 += hk
        q00 += gk * gk * x * x
        q01 += gk * gk * x
        q11 += gk * gk
    det = h00 * h11 - h01 * h01
    i00, i01 = h11 / det, -h01 / det
    # (H^-1 B H^-1)[0, 0]
    a0 = i00 * q00 + i01 * q01
    a1 = i00 * q01 + i01 * q11
    cov00 = (a0 * i00 + a1 * i01) * n / max(n - 2, 1)
    return p0, p1 - p0 * tc, math.sqrt(cov00)


def _robust_line(t, d, w, f_scale, max_iter=60):
    """Soft-L1 fit ``d = v t + c``: minimises ``sum w phi(r)`` with
    ``phi(r) = 2 f^2 (sqrt(1 + (r/f)^2) - 1)`` (scipy's ``soft_l1`` objective, as WMPL). The
    objective is convex, so a damped Newton iteration from the weighted least-squares line
    converges to the same minimum as a general optimiser, an order of magnitude faster.
    Returns ``(v, c, sigma_v)``; ``sigma_v`` is its sandwich standard error (numba kernel
    :func:`_robust_line_kernel`)."""
    v, c, sig = _robust_line_kernel(np.ascontiguousarray(t, dtype=float),
                                    np.ascontiguousarray(d, dtype=float),
                                    np.ascontiguousarray(w, dtype=float), float(f_scale),
                                    int(max_iter))
    return float(v), float(c), float(sig)


@njit(cache=True, error_model="numpy")
def _sliding_candidates(t, d, w, f_scale, begins, ends):
    """Every candidate ``[b, e)`` of :func:`sliding_fit` (numba): rows ``(v, c, sigma_v,
    lag_slope, score)``. The robust slope of the lag ``d - (v t + c)`` of all points is
    ``v_all - v``, ``v_all`` the robust slope of all the points themselves (the soft-L1
    objective of the lag line ``(a, b)`` is that of the line ``(v + a, c + b)``), so one fit
    serves every candidate."""
    out = np.empty((begins.size, 5))
    v_all, _, _ = _robust_line_kernel(t, d, w, f_scale, 60)
    for i in range(begins.size):
        b, e = begins[i], ends[i]
        v, c, sig = _robust_line_kernel(t[b:e], d[b:e], w[b:e], f_scale, 60)
        num = den = 0.0
        for k in range(b, e):
            rk = d[k] - (v * t[k] + c)
            num += w[k] * rk * rk
            den += w[k]
        out[i, 0], out[i, 1], out[i, 2] = v, c, sig
        out[i, 3], out[i, 4] = v_all - v, math.sqrt(num / den)
    return out


def sliding_fit(t, d, w=None, n_stations: int = 1, v0: float | None = None, *,
                part: float = 0.25, f_scale: float = 1.0, max_lag_slope: float = 100.0,
                starts=(0, 1, 2, 3)) -> SlidingFit:
    """Paper I sliding fit of the initial velocity (§3.3 of the algorithm reference).

    For start index ``b`` in ``starts`` and fractions ``p = part, part + 0.05, ..., 0.75`` of the
    ``N`` time-sorted points, fit ``L = v t + c`` on ``[b, e)`` with ``e = floor(p N)`` (at least
    ``4 n_stations`` points) with the soft-L1 loss (``f_scale`` m, WMPL's 1 m); accept the
    candidate if the lag of *all* points relative to it has a robust slope ``<= max_lag_slope``
    (m/s); keep the accepted candidate with the smallest weighted RMS residual. If none is
    accepted, fall back to ``v0`` with the intercept from OLS.
    """
    t = np.asarray(t, float)
    d = np.asarray(d, float)
    w = np.ones_like(t) if w is None else np.asarray(w, float)
    order = np.argsort(t, kind="stable")
    t, d, w = t[order], d[order], w[order]
    n = t.size
    if v0 is None:
        v0 = line_fit(t[:max(4, n // 4)], d[:max(4, n // 4)])[0]
    cand = []                                   # (b, e, p) in the order of the scan
    for b in starts:
        for p in np.arange(part, 0.8, 0.05):
            e = int(p * n)
            if e - b < 4 * n_stations:
                e = b + 4 * n_stations
            e = min(e, n - 1) if n > 4 else n
            if e - b < 3:
                continue
            cand.append((int(b), int(e), float(p)))
    best = None
    if cand:
        rows = _sliding_candidates(t, d, w, float(f_scale),
                                   np.array([c[0] for c in cand], dtype=np.int64),
                                   np.array([c[1] for c in cand], dtype=np.int64))
        for (b, e, p), (v, c, sig, lag_slope, score) in zip(cand, rows):
            if lag_slope > max_lag_slope:
                continue
            if best is None or score < best[0]:
                best = (float(score), float(v), float(c), b, e, p, float(sig))
    if best is None:
        c = float(np.mean(d - v0 * t))
        return SlidingFit(v=abs(v0), c=c, sigma_v=float("nan"), start=0, end=n, fraction=1.0,
                          score=float("nan"), accepted=False)
    score, v, c, b, e, p, sigma_v = best
    return SlidingFit(v=abs(v), c=c, sigma_v=sigma_v, start=b, end=e, fraction=p, score=score,
                      accepted=True)
