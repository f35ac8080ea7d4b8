"""Speeds from the along-track lengths: the Paper I sliding ("progressive") fit for the initial
velocity, the first-half average velocity (FHAV), the average velocity, and lags.

Inputs are pooled points ``(t, L)``: corrected times (s, reference station's clock) and lengths
from the begin point (m, increasing with time), with their station index.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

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
    """Ordinary least-squares ``d = v t + c``; returns ``(v, c)``."""
    t = np.asarray(t, float)
    d = np.asarray(d, float)
    tc = t.mean()
    A = np.column_stack([t - tc, np.ones_like(t)])
    (v, c0), *_ = np.linalg.lstsq(A, d, rcond=None)
    return float(v), float(c0 - v * tc)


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


def _robust_line(t, d, w, f_scale, max_iter=60):
    """Soft-L1 fit ``d = v t + c``: minimises ``sum w phi(r)`` with
    ``phi(r) = 2 f^2 (sqrt(1 + (r/f)^2) - 1)`` (scipy's ``soft_l1`` objective, as WMPL). The
    objective is convex, so a damped Newton iteration from the OLS line converges to the same
    minimum as a general optimiser, an order of magnitude faster. Returns ``(v, c, sigma_v)``;
    ``sigma_v`` is its sandwich standard error."""
    tc = float(np.mean(t))
    A = np.column_stack([t - tc, np.ones_like(t)])
    p = np.linalg.lstsq(A * np.sqrt(w)[:, None], d * np.sqrt(w), rcond=None)[0]
    f2 = f_scale * f_scale

    def objective(q):
        r = d - A @ q
        return float(np.sum(w * 2.0 * f2 * (np.sqrt(1.0 + r * r / f2) - 1.0))), r

    obj, r = objective(p)
    for _ in range(max_iter):
        z = 1.0 + r * r / f2
        grad = -A.T @ (w * 2.0 * r / np.sqrt(z))
        H = A.T @ (A * (w * 2.0 / z**1.5)[:, None])
        step = np.linalg.solve(H, -grad)
        lam = 1.0
        while True:
            new_obj, new_r = objective(p + lam * step)
            if new_obj <= obj or lam < 1e-6:
                break
            lam *= 0.5
        p = p + lam * step
        done = abs(lam * step[0]) <= 1e-12 * max(abs(p[0]), 1.0) or new_obj >= obj
        obj, r = new_obj, new_r
        if done:
            break
    # Sandwich (M-estimator) covariance H^-1 B H^-1, B = sum (w phi')^2 a a^T: reduces to
    # sigma^2 (A^T A)^-1 for least squares and stays calibrated in the L1-like regime.
    z = 1.0 + r * r / f2
    Hinv = np.linalg.pinv(A.T @ (A * (w * 2.0 / z**1.5)[:, None]))
    g = w * 2.0 * r / np.sqrt(z)
    cov = Hinv @ (A.T @ (A * (g * g)[:, None])) @ Hinv * t.size / max(t.size - 2, 1)
    sigma_v = float(np.sqrt(cov[0, 0]))
    v, c0 = float(p[0]), float(p[1])
    return v, c0 - v * tc, sigma_v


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
    best = None
    for b in starts:
        for p in np.arange(part, 0.8, 0.05):
            e = int(p * n)
            if e - b < 4 * n_stations:
                e = b + 4 * n_stations
            e = min(e, n - 1) if n > 4 else n
            if e - b < 3:
                continue
            v, c, sig = _robust_line(t[b:e], d[b:e], w[b:e], f_scale)
            lag = d - (v * t + c)
            lag_slope, _, _ = _robust_line(t, lag, w, f_scale)
            if lag_slope > max_lag_slope:
                continue
            r = d[b:e] - (v * t[b:e] + c)
            score = float(np.sqrt(np.sum(w[b:e] * r ** 2) / np.sum(w[b:e])))
            if best is None or score < best[0]:
                best = (score, v, c, b, e, float(p), sig)
    if best is None:
        c = float(np.mean(d - v0 * t))
        return SlidingFit(v=abs(v0), c=c, sigma_v=float("nan"), start=0, end=n, fraction=1.0,
                          score=float("nan"), accepted=False)
    score, v, c, b, e, p, sigma_v = best
    return SlidingFit(v=abs(v), c=c, sigma_v=sigma_v, start=b, end=e, fraction=p, score=score,
                      accepted=True)
