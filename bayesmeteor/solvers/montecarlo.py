"""The Monte Carlo solver of Vida et al. (2020, Paper I): method ``"mc"``.

1. The nominal solution is the LoS pipeline's; each station's RMS angular residual
   ``sigma_j`` (the cross-track scatter, i.e. the per-axis noise) is measured on it.
2. Run ``i`` perturbs every used line of sight by independent ``N(0, (k sigma_j)^2)`` angles
   along the two axes of its tangent basis (``k = mc_noise_scale``, 1 as in WMPL; the basis of
   :func:`bayesmeteor.models.kernels.tangent_basis` is regular everywhere, unlike WMPL's u x z).
3. The line is re-fitted to the perturbed rays, but the clock offsets, lengths, velocities
   and the timing cost are computed from the *original* rays projected onto that line, so the
   timing cost measures how dynamically consistent the real data are on each candidate line.
   The line is fitted at the nominal offsets (the perturbation moves the offsets by
   milliseconds, i.e. the stations by centimetres to a metre, far below the noise).
4. The answer (``mc_answer``):

   * ``"weighted"`` (default): every run that solves counts, weighted by the likelihood of the
     original data's timing on its line, ``w_i ~ exp(-chi2_i / 2)`` with ``chi2_i`` the sum over
     stations of ``n_j (rms_ij / rms_j)^2`` (``rms_j``: the station's length scatter about the
     shared curve on the nominal line, ``n_j`` its points). The runs sample the geometric
     uncertainty of the line; the weights add what the dynamics (the stations' lengths agreeing
     in time) say about it, so the weighted runs approximate the joint posterior. The solution
     is the weighted mean line, re-timed on the original rays; the uncertainties are the
     weighted spread. When the timing cost is flat across the runs (good geometry: CAMO, most
     moderate-FOV events) the weights are nearly equal and the answer is the runs' mean, which
     is the LoS solution to a fraction of its error; when the geometry is poor (small
     convergence angles) the weights concentrate on the dynamically consistent lines. The
     block reports the weights' effective number of runs ``n_eff``; below 10 the answer rests
     on few runs (a warning says so: raise ``mc_runs``).
   * ``"best"`` (Paper I, WMPL): a run is accepted if its timing cost is no worse than the
     nominal one (``mc_geometric=True`` accepts all; so does the fallback when fewer than 2 runs
     pass), runs are made until ``mc_runs`` are accepted or ``mc_runs_max`` (default 10 x) have
     been tried, and the solution is the accepted run (nominal included) with the smallest
     timing cost. Picking the minimum of a noisy cost moves the answer by up to the runs' own
     spread when the cost is flat (on CAMO-like data it can land outside the runs' 95 %
     interval); it is kept to reproduce Paper II.

5. Uncertainties: the (weighted) spread of the runs plus the nominal one: standard deviations
   (ddof 0; circular for RA, longitudes and orbital angles), 95 % percentile intervals
   (circular ones for angles), and covariances.

Differences from WMPL, on purpose: the timing cost is this project's smooth one (the RMS of the
stations' lengths about the shared length curve, :mod:`.timing`), not the piecewise-linear
f_dt; the line fit is the 4-parameter least-squares fit of :mod:`.lines`; every run draws from
its own generator spawned from ``SeedSequence(seed)`` (run ``i`` is the same whatever the number
of worker processes or the batch size), so results are identical serially and in parallel.
"""

from __future__ import annotations

import atexit
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, replace

import numpy as np
from scipy import stats

from bayesmeteor.errors import BayesMeteorError, ValidationError
from bayesmeteor.models.rays import Line, build_rays, project
from bayesmeteor.observations import frames
from bayesmeteor.solvers.pipeline import (
    SPEED_RANGE_M_S,
    Context,
    Fit,
    build_solution,
    end_row,
    fit_event,
    kinematics,
    line_solver,
    make_gravity,
    resolve_options,
    solution_of,
    timing_step,
)
from bayesmeteor.solvers.velocity import average_velocity

__all__ = ["MC_DEFAULTS", "solve_mc", "circular_std_deg", "circular_interval_deg"]

MC_DEFAULTS = {
    "mc_runs": 100,             # accepted runs wanted (Paper II: 100)
    "mc_runs_max": None,        # runs tried at most (default 10 x mc_runs)
    "mc_noise_scale": 1.0,      # k: noise = k x station RMS residual, per axis
    "mc_geometric": False,      # True: accept every run (no timing-cost filter)
    "mc_workers": 1,            # processes (results identical for any number)
    "mc_batch": 25,             # runs per task handed to a worker
    "mc_answer": "weighted",    # "weighted" (timing-likelihood weights) or "best" (Paper I)
}

MC_ANSWERS = ("weighted", "best")
MIN_N_EFF = 10.0
"""Below this effective number of runs the weighted answer rests on too few runs (warning)."""

_ARCSEC = np.pi / 180.0 / 3600.0
_FALLBACK_SIGMA = np.radians(1.0)   # WMPL's fallback when a station's RMS is undefined


@dataclass
class _Run:
    index: int
    cost: float                 # timing RMS (s) of the original rays on the run's line
    offsets: np.ndarray
    line_point: np.ndarray
    line_radiant: np.ndarray
    timing: object
    ok: bool
    sampled: bool = False       # sample computed (None: the run implies no meteor speed)
    sample: dict | None = None


def _station_sigmas(fit: Fit) -> np.ndarray:
    """Per-station RMS angular residual (rad) of the nominal fit, per point."""
    proj = project(fit.rays, fit.line, fit.grav)
    sig = np.empty(fit.rays.station.size)
    for sl in fit.rays.slices:
        u = fit.rays.used[sl]
        g = proj.angle[sl][u]
        s = float(np.sqrt(np.mean(g ** 2))) if g.size else np.nan
        sig[sl] = s if np.isfinite(s) and s > 0 else _FALLBACK_SIGMA
    return sig


def _one_run(fit: Fit, sigma: np.ndarray, seq: np.random.SeedSequence, index: int) -> _Run:
    """Monte Carlo run ``index``: perturb, re-fit the line, time the original rays on it."""
    ctx, opts = fit.ctx, fit.ctx.opts
    rng = np.random.default_rng(seq)
    eps = rng.standard_normal((sigma.size, 2)) * (float(opts["mc_noise_scale"]) * sigma)[:, None]
    rays = fit.rays
    try:
        u = rays.u + eps[:, :1] * rays.e1 + eps[:, 1:] * rays.e2
        line, _ = line_solver(ctx, "los")(rays.with_directions(u), fit.line, fit.grav)
        timing = timing_step(ctx, rays, line, fit.grav, grid=False)
    except (ValidationError, np.linalg.LinAlgError, FloatingPointError):
        return _Run(index, np.inf, rays.offsets.copy(), fit.line.point.copy(),
                    fit.line.radiant.copy(), None, False)
    cost = float(timing.rms_s) if timing.success else np.inf
    return _Run(index, cost, timing.offsets.copy(), line.point.copy(), line.radiant.copy(),
                timing, bool(np.isfinite(cost)))


def _run_batch(fit: Fit, sigma: np.ndarray, seqs, indices, geometric: bool,
               nominal_cost: float) -> list[_Run]:
    """Runs ``indices``; those accepted (``geometric`` or timing cost within the nominal one)
    carry their sample row (:func:`_run_sample`), computed here so that it runs in the
    worker processes too."""
    out = []
    for k, i in enumerate(indices):
        r = _one_run(fit, sigma, seqs[k], int(i))
        if r.ok and (geometric or r.cost <= nominal_cost):
            r.sample, r.sampled = _run_sample(fit, r), True
        out.append(r)
    return out


_POOL: dict = {"workers": 0, "executor": None}
"""The worker processes of ``mc_workers > 1``, kept between solves: starting them costs about
as much as 100 runs, so a pool per solve would eat the gain of a second worker."""


def _shared_pool(workers: int) -> ProcessPoolExecutor:
    """The process pool of ``workers`` processes (started on first use, restarted if the
    number changes or a worker died; shut down at exit)."""
    ex = _POOL["executor"]
    if ex is not None and (_POOL["workers"] != workers or getattr(ex, "_broken", False)):
        ex.shutdown(wait=False, cancel_futures=True)
        ex = None
    if ex is None:
        if _POOL["workers"] == 0:
            atexit.register(_shutdown_pool)
        ex = ProcessPoolExecutor(max_workers=workers)
        _POOL["workers"], _POOL["executor"] = workers, ex
    return ex


def _shutdown_pool() -> None:
    ex = _POOL["executor"]
    if ex is not None:
        ex.shutdown(wait=False, cancel_futures=True)
    _POOL["executor"] = None


def circular_std_deg(x_deg) -> float:
    """Circular standard deviation (deg) of angles in degrees (scipy.stats.circstd)."""
    return float(stats.circstd(np.asarray(x_deg, float), high=360.0, low=0.0))


def circular_interval_deg(x_deg, level: float = 0.95, low: float = 0.0) -> list[float]:
    """Central interval (deg) of angles: percentiles of the values unwrapped around their
    circular mean, which is taken in [low, low + 360) (the ends may lie outside it)."""
    x = np.asarray(x_deg, float)
    mean = float(stats.circmean(x, high=low + 360.0, low=low))
    d = (x - mean + 180.0) % 360.0 - 180.0
    q = np.percentile(d, [50 * (1 - level), 50 * (1 + level)])
    return [float(mean + q[0]), float(mean + q[1])]


def weighted_quantiles(x, w, q) -> np.ndarray:
    """Quantiles ``q`` (0..1) of values ``x`` with weights ``w`` (the weighted empirical
    distribution, each value at the middle of its weight; linear in between)."""
    order = np.argsort(x)
    x, w = np.asarray(x, float)[order], np.asarray(w, float)[order]
    c = (np.cumsum(w) - 0.5 * w) / w.sum()
    return np.interp(q, c, x)


def _stat(x, circular: bool, low: float = 0.0, w=None) -> dict:
    x = np.asarray(x, float)
    if w is None:
        x = x[np.isfinite(x)]
        if x.size == 0:
            return {"sigma": None, "ci95": None}
        if circular:
            return {"sigma": circular_std_deg(x), "ci95": circular_interval_deg(x, low=low)}
        return {"sigma": float(np.std(x)),
                "ci95": [float(v) for v in np.percentile(x, [2.5, 97.5])]}
    ok = np.isfinite(x) & (w > 0)
    if not ok.any():
        return {"sigma": None, "ci95": None}
    x, w = x[ok], w[ok] / w[ok].sum()
    if circular:
        a = np.radians(x)
        c, s_ = float(w @ np.cos(a)), float(w @ np.sin(a))
        r = min(1.0, np.hypot(c, s_))
        mean = (np.degrees(np.arctan2(s_, c)) - low) % 360.0 + low
        d = (x - mean + 180.0) % 360.0 - 180.0
        q = weighted_quantiles(d, w, [0.025, 0.975])
        return {"sigma": float(np.degrees(np.sqrt(-2.0 * np.log(r)))) if r > 0 else None,
                "ci95": [float(mean + q[0]), float(mean + q[1])]}
    mean = float(w @ x)
    return {"sigma": float(np.sqrt(w @ (x - mean) ** 2)),
            "ci95": [float(v) for v in weighted_quantiles(x, w, [0.025, 0.975])]}


_NOTES = {
    "best": "spread of the accepted runs plus the nominal solution; RA sigmas are in degrees of "
            "RA (multiply by cos(dec) for on-sky angles); the solution is the run with the "
            "smallest timing cost, which need not lie inside the intervals",
    "weighted": "timing-likelihood weighted spread of the runs plus the nominal solution "
                "(n_eff: effective number of runs); RA sigmas are in degrees of RA (multiply "
                "by cos(dec) for on-sky angles); the solution is the weighted mean line",
}


_ORBIT_COLUMNS = {"ra_geo_deg": ("ra_geo_deg", 1.0), "dec_geo_deg": ("dec_geo_deg", 1.0),
                  "vg_km_s": ("vg_m_s", 1e-3), "a_au": ("a_au", 1.0), "e": ("e", 1.0),
                  "i_deg": ("i_deg", 1.0), "q_au": ("q_au", 1.0), "Q_au": ("Q_au", 1.0),
                  "omega_deg": ("omega_deg", 1.0), "node_deg": ("node_deg", 1.0),
                  "pi_deg": ("pi_deg", 1.0), "true_anomaly_deg": ("true_anomaly_deg", 1.0),
                  "period_yr": ("period_yr", 1.0),
                  "tisserand_jupiter": ("tisserand_jupiter", 1.0),
                  "sol_lon_deg": ("sol_lon_deg", 1.0)}
"""Sample column -> (orbit attribute, factor) of the uncertainty block's orbit columns."""


def _num(v) -> float:
    return np.nan if v is None else float(v)


def _sample_of_solution(sol) -> dict:
    """The per-run values the uncertainty block summarises, from a full Solution."""
    row = {"ra_app_deg": _num(sol.ra_app_deg), "dec_app_deg": _num(sol.dec_app_deg),
           "v_init_km_s": _num(sol.v_init_m_s) / 1e3, "v_avg_km_s": _num(sol.v_avg_m_s) / 1e3,
           "begin_lat_deg": _num(sol.begin["lat_deg"]),
           "begin_lon_deg": _num(sol.begin["lon_deg"]),
           "begin_height_m": _num(sol.begin["height_m"]),
           "end_height_m": _num(sol.end["height_m"]), "timing_rms_s": _num(sol.timing_rms_s),
           "offsets": dict(sol.time_offsets_s), "begin_gcrs_m": np.asarray(sol.begin_gcrs_m),
           "radiant_gcrs": np.asarray(sol.radiant_gcrs), "v_init_m_s": float(sol.v_init_m_s),
           "begin_time_s": float(sol.begin_time_s)}
    for k, (attr, f) in _ORBIT_COLUMNS.items():
        v = None if sol.orbit is None else getattr(sol.orbit, attr)
        row[k] = _num(v) * f
    return row


def _uncertainties(rows, runs_tried: int, mode: str, weights=None) -> tuple[dict, dict]:
    """The uncertainty block and the per-run samples (arrays) from the runs' sample rows
    (:func:`_sample_of_solution`, :func:`_run_sample`; nominal first); ``weights`` (one per
    row) for the weighted answer, else equal."""
    keys = ["ra_app_deg", "dec_app_deg", "v_init_km_s", "v_avg_km_s", *_ORBIT_COLUMNS,
            "begin_lat_deg", "begin_lon_deg", "begin_height_m", "end_height_m",
            "timing_rms_s"]
    samples = {k: np.array([r[k] for r in rows], dtype=float) for k in keys}
    circular = {"ra_app_deg", "ra_geo_deg", "omega_deg", "node_deg", "pi_deg",
                "true_anomaly_deg", "sol_lon_deg", "begin_lon_deg"}
    w = None if weights is None else np.asarray(weights, float)
    block = {"method": "monte-carlo", "mode": mode, "n_runs": runs_tried,
             "n_accepted": len(rows) - 1, "n_used": len(rows),
             "note": _NOTES["best" if w is None else "weighted"]}
    for k, v in samples.items():
        # longitudes are reported in (-180, 180] like Solution.begin
        block[k] = _stat(v, k in circular, low=-180.0 if k == "begin_lon_deg" else 0.0, w=w)
    offs = {sid: np.array([r["offsets"][sid] for r in rows]) for sid in rows[0]["offsets"]}
    block["time_offsets_s"] = {sid: _stat(v, False, w=w) for sid, v in offs.items()}
    # Covariance of the geocentric radiant (on-sky, deg^2) and Vg (km/s) about the mean.
    ok = np.isfinite(samples["ra_geo_deg"]) & np.isfinite(samples["vg_km_s"])
    if ok.sum() >= 3:
        ra, dec, vg = (samples[k][ok] for k in ("ra_geo_deg", "dec_geo_deg", "vg_km_s"))
        ra0 = float(stats.circmean(ra, high=360.0, low=0.0)) if w is None else float(
            np.degrees(np.arctan2(w[ok] @ np.sin(np.radians(ra)), w[ok] @ np.cos(np.radians(ra)))))
        x = ((ra - ra0 + 180.0) % 360.0 - 180.0) * np.cos(np.radians(np.mean(dec)))
        cov = np.cov(np.vstack([x, dec, vg]), ddof=0, aweights=None if w is None else w[ok])
        block["covariance"] = {"names": ["ra_geo_cosdec_deg", "dec_geo_deg", "vg_km_s"],
                               "matrix": cov.tolist()}
    # State vector (begin point and velocity vector, GCRS) covariance, m and m/s.
    state = np.array([np.concatenate([r["begin_gcrs_m"], -r["v_init_m_s"] * r["radiant_gcrs"]])
                      for r in rows])
    block["state_covariance"] = {"names": ["x_m", "y_m", "z_m", "vx_m_s", "vy_m_s", "vz_m_s"],
                                 "matrix": np.cov(state.T, ddof=0, aweights=w).tolist()}
    return block, samples


def _generate_runs(fit: Fit, sigma: np.ndarray, seed, n_target: int, n_max: int, workers: int,
                   batch: int, geometric: bool, nominal_cost: float) -> tuple[list, int]:
    """Runs in index order until ``n_target`` accepted or ``n_max`` tried; returns (accepted
    runs, runs tried). Which runs are accepted does not depend on ``workers`` or ``batch``."""
    root = np.random.SeedSequence(seed)
    seqs = root.spawn(n_max)
    accepted, tried = [], 0
    # The fit (~20 kB) travels with each batch, so the pool can outlive this solve.
    pool = _shared_pool(workers) if workers > 1 else None
    start = 0
    while start < n_max and len(accepted) < n_target:
        need = n_target - len(accepted)
        # Accepted fraction unknown: generate a round of at least the runs still needed.
        stop = min(n_max, start + max(need, batch))
        idx = np.arange(start, stop)
        if pool is None:
            runs = _run_batch(fit, sigma, [seqs[i] for i in idx], idx, geometric,
                              nominal_cost)
        else:
            # At least one batch per worker, so that a round of few runs is still shared.
            size = max(1, min(batch, -(-idx.size // workers)))
            chunks = [idx[k:k + size] for k in range(0, idx.size, size)]
            futs = [pool.submit(_run_batch, fit, sigma, [seqs[i] for i in c], c, geometric,
                                nominal_cost) for c in chunks]
            runs = [r for f in futs for r in f.result()]
        for r in sorted(runs, key=lambda r: r.index):
            if len(accepted) >= n_target:
                break
            tried = r.index + 1
            if r.ok and (geometric or r.cost <= nominal_cost):
                accepted.append(r)
        start = stop
    # Runs tried = up to the one that completed the target (independent of batching).
    return accepted, tried if len(accepted) >= n_target else min(start, n_max)


def solve_mc(event, seed=None, **options):
    """Monte Carlo solver (Vida et al. 2020; module docstring). Options: the LoS pipeline's
    plus ``mc_runs`` (100 accepted runs), ``mc_runs_max`` (10 x), ``mc_noise_scale`` (1),
    ``mc_geometric`` (False), ``mc_workers`` (1; results identical for any number),
    ``mc_batch`` (25), ``mc_answer`` ("weighted"; "best" for Paper I's rule). ``seed`` seeds
    every run."""
    opts = resolve_options(options, MC_DEFAULTS)
    answer = str(opts["mc_answer"]).lower()
    if answer not in MC_ANSWERS:
        raise ValidationError(f"option 'mc_answer' = {opts['mc_answer']!r} must be one of "
                              f"{', '.join(MC_ANSWERS)}")
    n_target = int(opts["mc_runs"])
    if n_target < 1:
        raise ValidationError(f"option 'mc_runs' = {opts['mc_runs']!r} must be >= 1")
    n_max = int(opts["mc_runs_max"] or 10 * n_target)
    if n_max < n_target:
        raise ValidationError(f"option 'mc_runs_max' = {n_max} is below mc_runs = {n_target}")
    workers = max(1, int(opts["mc_workers"]))
    ctx = Context.create(event, opts)
    nominal = fit_event(ctx, "los")
    nominal_cost = float(nominal.timing.rms_s) if nominal.timing is not None else np.inf
    sigma = _station_sigmas(nominal)
    if nominal.timing is not None and opts["timing_degree"] == "auto":
        # Runs keep the nominal degree of the shared length curve: the same model for every
        # candidate line (comparable timing costs) and no per-run degree search.
        nominal.ctx = replace(ctx, opts={**opts, "timing_degree": int(nominal.timing.degree)})

    geometric = bool(opts["mc_geometric"])
    if answer == "weighted":
        # Every run that solves counts; the timing enters through the weights.
        runs, tried = _generate_runs(nominal, sigma, seed, n_target, n_max, workers,
                                     int(opts["mc_batch"]), True, nominal_cost)
        mode = "weighted (geometric: equal weights)" if geometric else "weighted"
    else:
        runs, tried = _generate_runs(nominal, sigma, seed, n_target, n_max, workers,
                                     int(opts["mc_batch"]), geometric, nominal_cost)
        mode = "geometric" if geometric else "timing"
    if answer == "best" and len(runs) < 2 and not geometric:
        # WMPL's fallback: too few runs pass the timing filter -> geometric uncertainties.
        runs, tried = _generate_runs(nominal, sigma, seed, n_target, n_max, workers,
                                     int(opts["mc_batch"]), True, nominal_cost)
        mode = "geometric (fallback: fewer than 2 runs passed the timing filter)"

    nominal_sol = solution_of(nominal, "mc", "sliding")
    rows, kept = [_sample_of_solution(nominal_sol)], []
    for r in runs:
        row = r.sample if r.sampled else _run_sample(nominal, r)
        if row is None:            # a perturbed line that implies no meteor speed
            continue
        rows.append(row)
        kept.append(r)
    runs = kept
    _attach_orbits(nominal, rows[1:])
    costs = np.array([nominal_cost] + [r.cost for r in runs])
    if answer == "weighted":
        w = np.ones(costs.size) if geometric else _timing_weights(nominal, runs)
        w /= w.sum()
        block, samples = _uncertainties(rows, tried, mode, w)
        n_eff = float(1.0 / np.sum(w ** 2))
        block["n_eff"] = n_eff
        block["nominal_timing_rms_s"] = nominal_cost
        pts = np.array([nominal.line.point] + [r.line_point for r in runs])
        rad = np.array([nominal.line.radiant] + [r.line_radiant for r in runs])
        sol = _line_solution(nominal, _mean_line(nominal.line, pts, rad, w))
        sol.extra["mc_weights"] = w
        if n_eff < MIN_N_EFF:
            sol.warnings.append(
                f"mc: the timing weights rest on n_eff = {n_eff:.1f} of {w.size} runs (the "
                "dynamics pin the line down much more than the angles do); the answer and its "
                "spread are noisy: raise mc_runs")
    else:
        best = int(np.argmin(costs))
        block, samples = _uncertainties(rows, tried, mode)
        block["best_run"] = None if best == 0 else int(runs[best - 1].index)
        block["nominal_timing_rms_s"] = nominal_cost
        sol = nominal_sol if best == 0 else _run_solution(nominal, runs[best - 1])
    sol.uncertainty = block
    sol.extra["mc_samples"] = samples
    sol.extra["mc_nominal"] = nominal_sol
    sol.extra["mc_station_sigma_arcsec"] = {
        sid: float(sigma[sl][0] / _ARCSEC) for sid, sl in zip(nominal.rays.station_ids,
                                                             nominal.rays.slices)}
    sol.optimizer["mc_runs_tried"] = tried
    sol.optimizer["mc_runs_accepted"] = len(runs)
    return sol


def _timing_weights(nominal: Fit, runs) -> np.ndarray:
    """Relative likelihoods of the original data's timing on each run's line (nominal first):
    ``exp(-chi2 / 2)`` with ``chi2 = sum_j n_j (rms_j / rms_nominal_j)^2`` over stations (their
    length scatter about the shared curve, in units of the nominal scatter)."""
    n_j = nominal.rays.n_used().astype(float)
    ref = np.asarray(nominal.timing.station_rms_m, float)
    ok = np.isfinite(ref) & (ref > 0) & (n_j > 0)

    def chi2(timing):
        r = np.asarray(timing.station_rms_m, float)
        return float(np.sum(n_j[ok] * (r[ok] / ref[ok]) ** 2))

    c = np.array([chi2(nominal.timing)] + [chi2(r.timing) for r in runs])
    c = np.where(np.isfinite(c), c, np.inf)
    return np.exp(-0.5 * (c - c.min()))


def _mean_line(nominal_line: Line, pts: np.ndarray, rad: np.ndarray, w) -> Line:
    """Weighted mean of lines through ``pts`` (n, 3) m with unit radiants ``rad`` (n, 3): the
    mean radiant, and the mean of the lines' crossings of the plane through the nominal line's
    point perpendicular to it."""
    r = w @ rad
    r /= np.linalg.norm(r)
    p0 = nominal_line.point
    s = ((p0 - pts) @ r) / (rad @ r)
    return Line(w @ (pts + s[:, None] * rad), r)


def _line_solution(nominal: Fit, line: Line):
    """Solution of the original rays on ``line``: clock offsets re-estimated from the nominal
    ones (no grid), then lengths, speeds, residuals and orbit."""
    ctx = nominal.ctx
    timing = timing_step(ctx, nominal.rays, line, nominal.grav, grid=False)
    run = _Run(-1, float(timing.rms_s), timing.offsets.copy(), line.point, line.radiant,
               timing, True)
    return _run_solution(nominal, run)


def _run_solution(nominal: Fit, run: _Run):
    """Solution of an accepted run: the original rays at the run's offsets, on its line. The
    perturbation moved the offsets by milliseconds, so the line (fitted at the nominal offsets)
    is not re-fitted; the stations are moved to the new times."""
    ctx = nominal.ctx
    rays, line, grav = _run_rays(nominal, run)
    sol = build_solution(ctx, "mc", "sliding", rays, line, grav, nominal.info, nominal.ip,
                         run.timing, 1, nominal.n_rejected)
    sol.optimizer["converged"] = nominal.converged
    return sol


def _run_rays(nominal: Fit, run: _Run):
    """The original rays at a run's offsets, its line and gravity (as :func:`_run_solution`)."""
    ctx = nominal.ctx
    rays = build_rays(ctx.event, run.offsets, used=nominal.rays.used)
    line = Line(run.line_point, run.line_radiant)
    grav = make_gravity(ctx, rays, line, None, run.timing) if nominal.grav.on else nominal.grav
    return rays, line, grav


def _run_sample(nominal: Fit, run: _Run) -> dict | None:
    """The sample row of a run (:func:`_sample_of_solution` of its :func:`_run_solution`,
    orbit columns NaN until :func:`_attach_orbits`) without building the Solution: the same
    projection, lengths and sliding fit (:func:`~.pipeline.kinematics`), the begin and end
    points only. None where the Solution would raise GeometryError (speed out of range)."""
    ctx = nominal.ctx
    rays, line, grav = _run_rays(nominal, run)
    k = kinematics(ctx, rays, line, grav, "sliding")
    lo, hi = SPEED_RANGE_M_S
    if not (np.isfinite(k.v_init) and lo <= k.v_init <= hi):
        return None
    X, t = k.proj.model_points, rays.t
    rows = [k.kb, end_row(rays, k.L)]
    lat, lon, h = frames.itrs_to_geodetic(ctx.event.earth.gcrs_to_itrs(X[rows], t[rows]))
    lat, lon, h = np.asarray(lat), np.asarray(lon), np.asarray(h)
    ra, dec = frames.unit_to_radec(line.radiant)
    row = {"ra_app_deg": float(ra), "dec_app_deg": float(dec),
           "v_init_km_s": float(k.v_init) / 1e3,
           "v_avg_km_s": average_velocity(k.per_t, k.per_L) / 1e3,
           "begin_lat_deg": float(lat[0]), "begin_lon_deg": float(lon[0]),
           "begin_height_m": float(h[0]), "end_height_m": float(h[1]),
           "timing_rms_s": _num(run.timing.rms_s),
           "offsets": {sid: float(v) for sid, v in zip(rays.station_ids, rays.offsets)},
           "begin_gcrs_m": X[k.kb].copy(), "radiant_gcrs": line.radiant.copy(),
           "v_init_m_s": float(k.v_init), "begin_time_s": float(t[k.kb])}
    for key in _ORBIT_COLUMNS:
        row[key] = np.nan
    return row


def _attach_orbits(nominal: Fit, rows: list[dict]) -> None:
    """Fill the orbit columns of the run rows with one vectorised
    :func:`~bayesmeteor.results.orbit.compute_orbits` call (the values
    :func:`~.pipeline.attach_orbit` gives each run's Solution; NaN where it has no orbit)."""
    if not rows or not nominal.ctx.opts["orbit"]:
        return
    from bayesmeteor.results.orbit import compute_orbit, compute_orbits

    ref = nominal.ctx.event.reference_utc
    args = (np.array([r["begin_gcrs_m"] for r in rows]),
            np.array([r["radiant_gcrs"] for r in rows]),
            np.array([r["v_init_m_s"] for r in rows]),
            np.array([r["begin_time_s"] for r in rows]))
    try:
        orb = compute_orbits(ref, *args[:3], time_offset_s=args[3], invalid="nan")
    except (BayesMeteorError, OSError):
        orb = None        # one row spoils the batch: each run on its own, as attach_orbit
    for i, row in enumerate(rows):
        for key, (attr, f) in _ORBIT_COLUMNS.items():
            if orb is not None:
                row[key] = float(getattr(orb, attr)[i]) * f
        if orb is None:
            try:
                o = compute_orbit(ref, args[0][i], args[1][i], args[2][i],
                                  time_offset_s=args[3][i])
            except (BayesMeteorError, OSError):
                continue
            for key, (attr, f) in _ORBIT_COLUMNS.items():
                row[key] = _num(getattr(o, attr)) * f
