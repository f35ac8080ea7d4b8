"""Station clock offsets from the along-track lengths.

Each station's ``(t, L)`` curve (time on its own clock, length along the fitted line) must
coincide with the others' once its clock is corrected: ``L_jk = L(t_jk + dt_j)`` with one length
curve shared by all stations. Here ``L`` is a low-order polynomial (Chebyshev basis, degree 3
by default) and the offsets are found by variable projection: for given offsets the
polynomial is a weighted linear least-squares fit, and the offsets minimise its residual.

Search, in three stages:

1. **Coarse, window-free** (:func:`coarse_offsets`): stations whose tracks overlap in length
   are compared directly: at a common length two stations must show the same corrected time,
   so ``dt_j - dt_i`` is the median of ``T_i(L) - T_j(L)`` over the overlap (``T`` a low-order
   fit of time against length per station). These pairwise differences, weighted by the
   overlap, are solved for every station connected through overlaps to a held (reference,
   fixed or trusted) clock. No polynomial in time is involved, so no window limits it and the
   answer does not depend on which camera is the reference (the differences are pairwise).
2. **Grid** for groups of stations that overlap no held station: the group is shifted rigidly
   over the window ``[-max_toffset, max_toffset]`` (0.01 s steps) against the stations already
   placed, scoring the shared-curve fit (only the extrapolated shape of ``L`` places them:
   ``TimingResult.unconstrained``).
3. **Refinement**: bounded Levenberg-Marquardt of the shared-curve fit by variable projection
   with its exact Jacobian (numba, :mod:`.timing_fit`: the stations' lengths recomputed at
   every trial offset inside the kernel), each offset within 0.5 s of its start (the
   polynomial is flexible enough to fit stations that are seconds apart separately, so it must
   not be allowed to wander) and within the window; an offset whose start lies on or beyond
   the window's edge is held there. Lengths from a plain callable (no kernel form) fall back
   to ``scipy.optimize.least_squares`` with finite differences.

Window and widening: an offset must lie within ``+-max_toffset`` (default 2 s) of the
reference. When a coarse estimate lies beyond it, or a refined offset ends on it, the window is
widened (x2.5 steps, e.g. 2 -> 5 -> 10 s, up to ``widen_to``) and the search repeated;
``TimingResult.window`` is the final one and the pipeline reports the widening in
``Solution.timing_warnings``. An offset that still ends within 1e-6 of the last window is
flagged ``on_bound``: the true offset may lie outside the search range.

Differences from WMPL (§2.4, §3.2 and §7 item 6 of the algorithm reference), on purpose:

* WMPL's cost compares each pair of stations through a linear interpolant of one station's
  time as a function of its length. It is non-smooth (it changes with the overlap set and is
  piecewise linear), skips pairs with fewer than 4 overlapping points, and is undefined for
  stations that do not overlap. The shared polynomial is smooth in the offsets, uses every
  point, and still constrains stations that do not overlap (through the shape of ``L``); the
  pairwise comparison is used here only to start it.
* WMPL searches a fixed +-1 s (Gural's MPF +-10 s by brute force) around the reference.
* Residuals are weighted per station by ``1/rms_j`` from a first unweighted pass, so stations
  whose lengths are noisier (poorer geometry) count less; WMPL weights pairs by the LoS
  station weights.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.polynomial import chebyshev
from scipy.optimize import least_squares

from bayesmeteor.errors import ValidationError
from bayesmeteor.solvers.timing_fit import cheb_fit, refine_offsets

__all__ = ["TimingResult", "estimate_offsets", "coarse_offsets", "window_ladder",
           "REFINE_SPAN_S", "WIDEN_FACTOR"]

REFINE_SPAN_S = 0.5
"""The refinement keeps each offset within this (s) of its coarse start."""
WIDEN_FACTOR = 2.5
"""Each widening multiplies the window by this (2 -> 5 -> 12.5, capped at ``widen_to``)."""
_GRID_STEP_S = 0.01


@dataclass(frozen=True, eq=False)
class TimingResult:
    """Result of :func:`estimate_offsets`.

    Attributes
    ----------
    offsets : ndarray (M,)
        Corrections added to each station's times (s); fixed ones as given.
    free : ndarray (M,) bool
        Offsets that were estimated.
    on_bound : ndarray (M,) bool
        Estimated offsets that ended on the final window (``+-window``).
    unconstrained : ndarray (M,) bool
        Estimated offsets of stations whose lengths do not overlap any other station's: only
        the extrapolated shape of the shared curve places them (WMPL cannot place them at
        all); treat with suspicion.
    rms_m : float
        Weighted-fit RMS of the length residuals (m).
    rms_s : float
        The same expressed in time (rms_m divided by the mean speed), s.
    station_rms_m : ndarray (M,)
    degree : int
        Polynomial degree used.
    coefficients : ndarray
        Chebyshev coefficients of L in the scaled time ``(t - centre) / half_span``.
    centre, half_span : float
    success : bool
    window : float
        The search window (s) the offsets were finally searched in (``>= initial_window``).
    initial_window : float
        The window asked for (``max_toffset``).
    coarse : ndarray (M,) or None
        The coarse (stage 1-2) offsets the refinement started from (None without a grid).
    """

    offsets: np.ndarray
    free: np.ndarray
    on_bound: np.ndarray
    unconstrained: np.ndarray
    rms_m: float
    rms_s: float
    station_rms_m: np.ndarray
    degree: int
    coefficients: np.ndarray
    centre: float
    half_span: float
    success: bool
    window: float = np.inf
    initial_window: float = np.inf
    coarse: np.ndarray | None = None

    @property
    def widened(self) -> bool:
        """True when the window had to be widened beyond the one asked for."""
        return bool(self.window > self.initial_window * (1 + 1e-12))


def window_ladder(max_toffset: float, widen_to: float | None) -> list[float]:
    """The windows tried in turn (s): ``max_toffset``, then x :data:`WIDEN_FACTOR` steps up to
    ``widen_to`` (its last entry; none when ``widen_to`` is None or not above the first)."""
    out = [float(max_toffset)]
    if widen_to is None or not np.isfinite(widen_to):
        return out
    while out[-1] < widen_to * (1 - 1e-12):
        out.append(min(out[-1] * WIDEN_FACTOR, float(widen_to)))
    return out


class _Problem:
    def __init__(self, t_list, d_list, degree, lengths_fn=None):
        self.t = [np.asarray(t, float) for t in t_list]
        self.d = [np.asarray(d, float) if d is not None else None for d in d_list]
        self.lengths_fn = lengths_fn
        self.degree = 3 if degree == "auto" else int(degree)
        self.w = np.ones(len(self.t))
        self.centre, self.half = 0.0, 1.0
        self._last = {}
        self._rows = {}

    def set_scale(self, offsets, live, margin):
        """Chebyshev scaling from the corrected times at ``offsets`` widened by ``margin`` (s);
        held fixed while the offsets vary (the fitted curve does not depend on it, only the
        conditioning does)."""
        lo = min((self.t[j] + offsets[j]).min() for j in live) - margin
        hi = max((self.t[j] + offsets[j]).max() for j in live) + margin
        self.centre, self.half = 0.5 * (lo + hi), max(0.5 * (hi - lo), 1e-6)

    def lengths(self, j, dt):
        if self.lengths_fn is None:
            return self.d[j]
        hit = self._last.get(j)
        if hit is None or hit[0] != dt:        # stations held still reuse their lengths
            hit = self._last[j] = (dt, self.lengths_fn(j, dt))
        return hit[1]

    def fit_degree(self, n_rows, n_stations, degree=None) -> int:
        return min(self.degree if degree is None else degree, max(1, n_rows - n_stations - 1))

    def kernel_rows(self, stations):
        """The kernel arguments of :func:`.timing_fit.refine_offsets` describing the rows of
        ``stations`` (their times, row ranges and length model), or None when the lengths come
        from a plain callable (no kernel form)."""
        key = tuple(stations)
        if key not in self._rows:
            sizes = np.array([self.t[j].size for j in stations], dtype=np.int64)
            stop = np.cumsum(sizes)
            start = stop - sizes
            t = np.ascontiguousarray(np.concatenate([self.t[j] for j in stations]))
            if self.lengths_fn is None:
                geo = _fixed_geometry(t.size, len(stations))
                d = np.ascontiguousarray(np.concatenate([self.d[j] for j in stations]))
                self._rows[key] = (t, start, stop, *geo, True, d)
            elif hasattr(self.lengths_fn, "kernel_rows"):
                geo = self.lengths_fn.kernel_rows(stations)
                self._rows[key] = (t, start, stop, *geo, False, np.zeros(t.size))
            else:
                self._rows[key] = None
        return self._rows[key]

    def stack(self, offsets, stations):
        """Scaled corrected times, lengths and row weights of ``stations`` at ``offsets``."""
        tt = np.concatenate([(self.t[j] + offsets[j] - self.centre) / self.half
                             for j in stations])
        dd = np.concatenate([self.lengths(j, offsets[j]) for j in stations])
        ww = np.concatenate([np.full(self.t[j].size, self.w[j]) for j in stations])
        return tt, np.ascontiguousarray(dd, dtype=float), ww

    def fit(self, offsets, stations, degree=None, stacked=None):
        """Weighted residuals (m * weight), coefficients and degree of the shared curve
        (``stacked``: :meth:`stack`'s arrays, if already at hand)."""
        tt, dd, ww = self.stack(offsets, stations) if stacked is None else stacked
        deg = self.fit_degree(tt.size, len(stations), degree)
        r, coef = cheb_fit(tt, dd, ww, deg)
        return r, coef, deg


def _fixed_geometry(n, m):
    """Placeholder length-model arguments of the kernels when the lengths are given."""
    z = np.zeros((n, 3))
    return (np.zeros(m, dtype=np.bool_), z, z, z, np.eye(3), np.eye(3), 0.0, 0.0,
            np.zeros(3), np.array([0.0, 0.0, 1.0]), np.zeros(8), np.ones(1), np.zeros(3),
            np.zeros(3))


def estimate_offsets(t_list, d_list, *, reference: int, fixed: dict | None = None,
                     max_toffset: float = 2.0, widen_to: float | None = None,
                     degree="auto", initial=None, grid: bool = True, names=None,
                     lengths_fn=None) -> TimingResult:
    """Clock offsets of stations with times ``t_list[j]`` (own clock, s) and lengths
    ``d_list[j]`` (m, increasing along the flight).

    ``degree`` is the polynomial degree of the shared curve or "auto" (BIC over 1..7; the grid
    search uses 3). ``reference`` is fixed at 0 unless ``fixed`` (index -> s) says otherwise;
    ``fixed`` holds the user-fixed (and trusted) offsets; the rest are free within the window
    ``+-max_toffset``, widened up to ``widen_to`` (module docstring). ``initial`` (M,) starts
    the refinement; ``grid`` runs the coarse stages first (else the refinement starts at
    ``initial``). ``lengths_fn(j, dt)``, if given, returns station ``j``'s lengths for a trial
    offset ``dt`` (replacing ``d_list[j]``): the pipeline passes one that moves the station (and
    Earth-fixed lines of sight) to the trial times, so the lengths are consistent with the
    offsets being tried.
    """
    m = len(t_list)
    names = names or [str(j) for j in range(m)]
    if not max_toffset > 0:
        raise ValidationError(f"option 'max_toffset' = {max_toffset!r} must be > 0 s")
    if widen_to is not None and not widen_to > 0:
        raise ValidationError(f"option 'max_toffset_auto' = {widen_to!r} must be > 0 s "
                              "(or None: no widening)")
    fixed = dict(fixed or {})
    if reference not in fixed:
        fixed[reference] = 0.0
    for j, v in fixed.items():
        if not np.isfinite(v):
            raise ValidationError(f"station {names[j]!r}: fixed offset {v!r} is not finite")
    free = np.array([j not in fixed and len(t_list[j]) > 0 for j in range(m)])
    offsets = np.zeros(m) if initial is None else np.asarray(initial, float).copy()
    for j, v in fixed.items():
        offsets[j] = v
    live = [j for j in range(m) if len(t_list[j]) > 0]
    prob = _Problem(t_list, d_list, degree, lengths_fn)
    free_idx = np.flatnonzero(free)
    ladder = window_ladder(max_toffset, widen_to)
    coarse, anchored = None, np.ones(m, bool)

    if free_idx.size and grid:
        coarse, anchored = coarse_offsets(prob, offsets, free, live)
        need = float(np.max(np.abs(coarse[free & anchored]), initial=0.0))
        k = 0      # a coarse estimate beyond the window widens it at once
        while k + 1 < len(ladder) and need >= ladder[k] * (1 - 1e-6):
            k += 1
        ladder = ladder[k:]

    for w in ladder:
        if free_idx.size:
            start = offsets.copy()
            if grid:
                start = _place_unanchored(prob, coarse, free, anchored, live, w)
            # A start on or beyond the window's edge stays there (flagged on the bound): the
            # shared curve, able to fit stations seconds apart separately, would only pull it
            # further from the others.
            edge = free & (np.abs(start) >= w * (1 - 1e-9))
            start[free] = np.clip(start[free], -w, w)
            out = _search(prob, start, np.flatnonzero(free & ~edge), live, w, degree,
                          first=grid)
        else:
            out = offsets.copy()
            if degree == "auto":
                prob.set_scale(out, live, 0.0)
                prob.degree = _select_degree(prob, out, live, 0)
        on_bound = free & (np.abs(out) >= w * (1 - 1e-6))
        if not on_bound.any():
            break
    offsets = out

    prob.set_scale(offsets, live, 0.0)
    _, coef, deg = prob.fit(offsets, live)
    raw = np.concatenate([prob.lengths(j, offsets[j]) - chebyshev.chebval(
        (prob.t[j] + offsets[j] - prob.centre) / prob.half, coef) for j in live])
    st_rms = _station_rms(raw, prob, live, m, weighted=False)
    speed = abs(chebyshev.chebval(0.0, chebyshev.chebder(coef))) / prob.half
    rms_m = float(np.sqrt(np.mean(raw ** 2)))
    spans = {j: (prob.lengths(j, offsets[j]).min(), prob.lengths(j, offsets[j]).max())
             for j in live}
    unconstrained = np.array([bool(free[j]) and len(live) > 1 and not any(
        spans[i][0] <= spans[j][1] and spans[j][0] <= spans[i][1] for i in live if i != j)
        for j in range(m)])
    return TimingResult(offsets=offsets, free=free, on_bound=on_bound,
                        unconstrained=unconstrained, rms_m=rms_m,
                        rms_s=rms_m / speed if speed > 0 else np.nan, station_rms_m=st_rms,
                        degree=deg, coefficients=coef, centre=prob.centre,
                        half_span=prob.half, success=True, window=float(w),
                        initial_window=float(max_toffset), coarse=coarse)


def _search(prob, start, free_idx, live, window, degree, first: bool):
    """Stage 3 (refinement) from ``start``: unweighted (``first``: after the coarse stages),
    then weighted by each station's scatter about the shared curve (with the degree chosen by
    BIC when ``degree`` is "auto"), every offset within :data:`REFINE_SPAN_S` of its start."""
    m = start.size
    offsets = start.copy()
    if not free_idx.size:
        return offsets
    lo = np.maximum(-window, offsets[free_idx] - REFINE_SPAN_S)
    hi = np.minimum(window, offsets[free_idx] + REFINE_SPAN_S)
    prob.set_scale(offsets, live, REFINE_SPAN_S)
    if first:
        prob.w = np.ones(m)
        if degree == "auto":
            prob.degree = 3
        offsets = _refine(prob, offsets, free_idx, live, lo, hi)
    r, _, _ = prob.fit(offsets, live)
    rms = _station_rms(r, prob, live, m)
    floor = max(1e-3, 1e-3 * np.nanmax(rms[live]))
    prob.w = 1.0 / np.maximum(np.nan_to_num(rms, nan=floor), floor)
    for _ in range(2 if degree == "auto" else 1):
        if degree == "auto":
            prob.degree = _select_degree(prob, offsets, live, free_idx.size)
        offsets = _refine(prob, offsets, free_idx, live, lo, hi)
    return offsets


# --------------------------------------------------------------------------- coarse stages


def _time_of_length(t, L):
    """A low-order least-squares fit of time against length (degree 2 from 6 points, else 1),
    with one pass dropping points beyond 4 robust sigmas; returns ``fn(L) -> t`` or None."""
    if t.size < 2 or not np.ptp(L) > 0:
        return None
    deg = 2 if t.size >= 6 else 1
    c0, h0 = 0.5 * (L.min() + L.max()), 0.5 * np.ptp(L)
    x = (L - c0) / h0
    keep = np.ones(t.size, bool)
    for _ in range(2):
        coef = np.polynomial.polynomial.polyfit(x[keep], t[keep], deg)
        r = t - np.polynomial.polynomial.polyval(x, coef)
        mad = 1.4826 * np.median(np.abs(r[keep] - np.median(r[keep])))
        new = np.abs(r) <= max(4.0 * mad, 1e-9)
        if new.sum() < deg + 2 or np.array_equal(new, keep):
            break
        keep = new
    return lambda ll: np.polynomial.polynomial.polyval((ll - c0) / h0, coef)


def _pair_differences(prob, offsets, live):
    """Edges ``(i, j, d, w)``: ``dt_j - dt_i = d`` from the overlap in length of stations ``i``
    and ``j`` (at the corrected times of ``offsets``), weight ``w`` the points in it."""
    T, L = {}, {}
    for j in live:
        L[j] = np.asarray(prob.lengths(j, offsets[j]), float)
        T[j] = _time_of_length(prob.t[j] + offsets[j], L[j])
    edges = []
    for a, i in enumerate(live):
        for j in live[a + 1:]:
            if T[i] is None or T[j] is None:
                continue
            lo = max(L[i].min(), L[j].min())
            hi = min(L[i].max(), L[j].max())
            if not hi > lo:
                continue
            pts = np.concatenate([L[i], L[j]])
            pts = pts[(pts >= lo) & (pts <= hi)]
            ni = int(np.sum((L[i] >= lo) & (L[i] <= hi)))
            nj = int(np.sum((L[j] >= lo) & (L[j] <= hi)))
            if ni < 2 or nj < 2:
                continue
            d = float(np.median(T[i](pts) - T[j](pts)))
            edges.append((i, j, offsets[j] - offsets[i] + d, float(pts.size)))
    return edges


def _components(live, edges):
    parent = {j: j for j in live}

    def root(j):
        while parent[j] != j:
            parent[j] = parent[parent[j]]
            j = parent[j]
        return j

    for i, j, _, _ in edges:
        parent[root(i)] = root(j)
    groups = {}
    for j in live:
        groups.setdefault(root(j), []).append(j)
    return list(groups.values())


def _solve_graph(group, edges, held: dict) -> dict:
    """Offsets of ``group`` minimising ``sum w (o_j - o_i - d)^2`` with ``held`` values fixed
    (one member is held at its value in ``held`` if none of the group is)."""
    unknown = [j for j in group if j not in held]
    if not unknown:
        return {}
    col = {j: k for k, j in enumerate(unknown)}
    rows, rhs = [], []
    for i, j, d, w in edges:
        if i not in group:
            continue
        row = np.zeros(len(unknown))
        b = d
        for s, node in ((-1.0, i), (1.0, j)):
            if node in col:
                row[col[node]] += s
            else:
                b -= s * held[node]
        rows.append(np.sqrt(w) * row)
        rhs.append(np.sqrt(w) * b)
    x, *_ = np.linalg.lstsq(np.array(rows), np.array(rhs), rcond=None)
    return {j: float(x[col[j]]) for j in unknown}


def coarse_offsets(prob, offsets, free, live, iterations: int = 3):
    """Stage 1 (module docstring): offsets of every free station connected by length overlaps
    to a held one, from the pairwise differences (the lengths re-derived at the new offsets,
    ``iterations`` times: a clock error of seconds moves a station by ~1 km). Returns
    ``(offsets, anchored)``; unanchored stations keep their relative offsets within their group
    (placed by :func:`_place_unanchored`)."""
    out = offsets.copy()
    anchored = np.ones(out.size, bool)
    for _ in range(iterations):
        edges = _pair_differences(prob, out, live)
        new = out.copy()
        for group in _components(live, edges):
            held = {j: out[j] for j in group if not free[j]}
            if not held:
                anchored[group] = False
                first = max(group, key=lambda j: prob.t[j].size)
                held = {first: out[first]}
            else:
                anchored[group] = True
            for j, v in _solve_graph(group, edges, held).items():
                new[j] = v
        change = float(np.max(np.abs(new - out)))
        out = new
        if change < 1e-4:
            break
    return out, anchored


def _place_unanchored(prob, coarse, free, anchored, live, window):
    """Stage 2: each group of stations not connected to a held clock is shifted rigidly over
    the window against the stations placed so far (shared-curve fit of degree 3); largest
    groups first."""
    out = coarse.copy()
    placed = [j for j in live if anchored[j]]
    rest = [j for j in live if not anchored[j]]
    if not rest:
        return out
    edges = _pair_differences(prob, out, rest)
    groups = sorted(_components(rest, edges), key=lambda g: -sum(prob.t[j].size for j in g))
    n_grid = int(np.clip(2 * window / _GRID_STEP_S + 1, 101, 4001))
    keep_w = prob.w
    prob.w = np.ones(out.size)
    for g in groups:
        rel = out[g] - out[g[0]]
        lo, hi = -window - rel.min(), window - rel.max()
        if hi < lo:       # the group spans more than the window: centred, it ends on the bound
            out[g] = rel - 0.5 * (rel.min() + rel.max())
            placed += g
            continue
        trial = np.linspace(lo, hi, n_grid)
        prob.set_scale(out, placed + g, window + float(np.ptp(rel)))
        costs = np.empty(n_grid)
        for k, s in enumerate(trial):
            out[g] = rel + s
            r, _, _ = prob.fit(out, placed + g, degree=3)
            costs[k] = r @ r
        out[g] = rel + trial[int(np.argmin(costs))]
        placed += g
    prob.w = keep_w
    return out


# --------------------------------------------------------------------------- refinement


def _select_degree(prob, offsets, live, n_free, max_degree=7) -> int:
    """Degree of the shared curve minimising BIC = n ln(RSS/n) + k ln n (RSS floored at
    (1 nm)^2 per point so that noise-free data pick the lowest exact degree)."""
    n = sum(prob.t[j].size for j in live)
    best, best_bic = 1, np.inf
    keep = prob.degree
    stacked = prob.stack(offsets, live)
    for d in range(1, max_degree + 1):
        if d + 1 + n_free >= n:
            break
        prob.degree = d
        r, _, _ = prob.fit(offsets, live, stacked=stacked)
        rss = max(float(r @ r), 1e-18 * n)
        bic = n * np.log(rss / n) + (d + 1 + n_free) * np.log(n)
        if bic < best_bic - 1e-9:
            best, best_bic = d, bic
    prob.degree = keep
    return best


def _station_rms(r, prob, live, m, weighted=True):
    out = np.full(m, np.nan)
    start = 0
    for j in live:
        n = prob.t[j].size
        rj = r[start:start + n] / (prob.w[j] if weighted else 1.0)
        out[j] = np.sqrt(np.mean(rj ** 2))
        start += n
    return out


def _refine(prob, offsets, free_idx, live, lo, hi):
    """Stage 3's minimisation over the offsets ``free_idx`` within ``[lo, hi]``: the numba
    variable-projection Levenberg-Marquardt of :mod:`.timing_fit` (exact Jacobian), or, for
    lengths from a plain callable, ``scipy.optimize.least_squares`` with finite differences."""
    rows = prob.kernel_rows(live)
    n_rows = sum(prob.t[j].size for j in live)
    deg = prob.fit_degree(n_rows, len(live))
    if rows is not None:
        pos = {j: k for k, j in enumerate(live)}
        free = np.array([pos[j] for j in free_idx], dtype=np.int64)
        x, _, _ = refine_offsets(*rows, np.ascontiguousarray(prob.w[live], dtype=float),
                                 np.ascontiguousarray(offsets[live], dtype=float), free,
                                 np.asarray(lo, float), np.asarray(hi, float), prob.centre,
                                 prob.half, deg, 200)
        out = offsets.copy()
        out[live] = x
        return out

    def fun(x):
        o = offsets.copy()
        o[free_idx] = x
        return prob.fit(o, live)[0]

    span = hi - lo
    x0 = np.clip(offsets[free_idx], lo + 1e-12 * span, hi - 1e-12 * span)
    sol = least_squares(fun, x0, bounds=(lo, hi), method="trf",
                        jac="3-point", diff_step=1e-6, x_scale=1e-3,
                        ftol=1e-12, xtol=1e-12, gtol=1e-12, max_nfev=200)
    out = offsets.copy()
    out[free_idx] = sol.x
    return out
