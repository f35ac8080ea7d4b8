"""The starting point of the ablation likelihood (:mod:`.ablation`): a weighted least-squares
fit of the angles and photometry from the MPF trajectory, then the prior-only directions of
the physical parameters placed by the priors.

The fit runs in the coordinates the data determine: the core parameters with ``ln B`` (``B =
Gamma A rho^(-2/3) m^(-1/3)``, the drag per unit air density and v^2), ``ln_sigma_ref`` and
``ln(tau m)`` (with magnitudes) in place of ``ln_m, ln_rho, ln_gamma_a, ln_tau``; weights are
the per-station RMS residuals (angles) and the photometric model errors, recomputed once; weak
pseudo-observations keep ``ln B`` and ``ln_sigma_ref`` finite where the track does not resolve
the deceleration, and the onset prior (as a pseudo-observation) keeps ``h_onset`` near its
centre. Starts: ``B`` from the MPF deceleration at the anchor with an early onset and a smaller
ablation coefficient and with a late onset and a larger one, ``B / e^2`` with the first and
``B e^2`` with the second; the best fit is kept. Then ``(ln_m, ln_rho, ln_gamma_a, ln_tau)``
is the point nearest the priors' centres (in prior widths) that gives the fitted ``B`` and
``tau m``, with ``rho`` and ``m`` kept inside their prior ranges.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.optimize import least_squares

from bayesmeteor.inference.likelihoods import ablation_kernel as K
from bayesmeteor.inference.likelihoods import ablation_priors as A
from bayesmeteor.models.single_body import ONSET_STEEPNESS

__all__ = ["start_point", "physical_from_identified", "inconsistent_mag_stations",
           "choose_sigma_reference", "fisher_information", "energy_information"]

_LN_SIGMA_STARTS = (math.log(2e-8), math.log(1e-7))
_LN_RHO_C, _SIG_LN_RHO = math.log(900.0), 1.1
_SIG_LN_M = 10.0


def physical_from_identified(ln_b: float, ln_lum: float | None) -> np.ndarray:
    """``(ln_m, ln_rho, ln_gamma_a, ln_tau)`` nearest the prior centres (weighted by the prior
    widths) with ``ln_gamma_a - 2/3 ln_rho - 1/3 ln_m = ln_b`` and (if given) ``ln_tau + ln_m =
    ln_lum``; ``rho`` and ``m`` clipped into their prior ranges (the other parameters then
    absorb the constraint). Without magnitudes ``ln_tau`` is returned as its prior centre."""
    lo_r, hi_r = (math.log(v) for v in A.RHO_RANGE)
    lo_m, hi_m = (math.log(v) for v in A.M_RANGE)
    c = np.array([0.5 * (lo_m + hi_m), _LN_RHO_C, A.LN_GA0, A.LN_TAU0])
    s = np.array([_SIG_LN_M, _SIG_LN_RHO, A.SIG_LN_GA, A.SIG_LN_TAU])
    rows = [[-1.0 / 3.0, -2.0 / 3.0, 1.0, 0.0]]
    b = [ln_b]
    if ln_lum is not None:
        rows.append([1.0, 0.0, 0.0, 1.0])
        b.append(ln_lum)
    Amat = np.array(rows)
    bvec = np.array(b)
    x = c
    pinned = np.zeros(4, bool)
    for _ in range(3):
        w = np.where(pinned, 1e-8, s) ** 2
        Winv = np.diag(w)
        lam = np.linalg.solve(Amat @ Winv @ Amat.T, bvec - Amat @ c)
        x = c + Winv @ Amat.T @ lam
        lo = np.array([lo_m, lo_r, -np.inf, -np.inf]) + 1e-6
        hi = np.array([hi_m, hi_r, np.inf, np.inf]) - 1e-6
        out = (x < lo) | (x > hi)
        if not out.any():
            break
        c = np.where(out, np.clip(x, lo, hi), c)
        pinned |= out
    return x


def _theta(model, u):
    """Core vector of the identified coordinates ``u = (xi, eta, x, y, z, v_mid, ln B,
    ln_sigma, h_onset, [ln(tau m)], dt...)``."""
    nc = len(model._core_names)
    has = model.has_mags
    core = np.empty(nc)
    core[:6] = u[:6]
    ln_b, ln_sig = u[6], u[7]
    ln_lum = u[9] if has else None
    j = 10 if has else 9
    if has:
        ln_m = ln_lum - A.LN_TAU0
        ln_rho = 1.5 * (A.LN_GA0 - ln_b - ln_m / 3.0)
    else:
        ln_rho = _LN_RHO_C
        ln_m = 3.0 * (A.LN_GA0 - 2.0 / 3.0 * ln_rho - ln_b)
    core[6:11] = ln_m, ln_rho, A.LN_GA0, ln_sig, u[8]
    if has:
        core[11] = A.LN_TAU0
    core[11 + int(has):] = u[j:]
    return core


def _fit(model, u0, w_ang, w_mag, ln_b0):
    """Least squares from ``u0`` in units of typical posterior widths (so that the step
    tolerances mean the same for every coordinate)."""
    n_ang = 2 * model.t.size
    energy = model.mag_mode == 1
    n_mag = model.mag_stations.size if energy else model.mag_row.size
    s_e = math.hypot(model.energy_sigma, model.energy_station_sigma)
    scale = np.concatenate([[1e-6, 1e-6, 1.0, 1.0, 1.0, 1.0, 1e-2, 1e-2, 10.0],
                            [1e-2] * int(model.has_mags), [1e-4] * model.free.size])

    def fun(z):
        u = u0 + z * scale
        res, mres = model.all_residuals(_theta(model, u))
        out = np.empty(n_ang + n_mag + 3)
        out[:n_ang] = (res * w_ang[:, None]).ravel()
        if n_mag:
            out[n_ang:n_ang + n_mag] = (model.energy_ratios(mres) / s_e if energy
                                        else mres * w_mag)
        out[-3] = (u[6] - ln_b0) / 4.0
        out[-2] = (u[7] - math.log(5e-8)) / 3.0
        out[-1] = (u[8] - model.onset_m) / model.onset_sd_m
        return np.where(np.isfinite(out), out, 1e6)

    def jac(z):
        J = np.empty((n_ang + n_mag + 3, z.size))
        for i in range(z.size):
            d = np.zeros(z.size)
            d[i] = 1e-3
            J[:, i] = (fun(z + d) - fun(z - d)) / 2e-3
        return J

    r = least_squares(fun, np.zeros(u0.size), jac=jac, method="trf", max_nfev=300,
                      xtol=1e-10, ftol=1e-14, gtol=1e-10)
    return u0 + r.x * scale, float(r.cost)


def start_point(model) -> np.ndarray:
    """The core starting vector of ``model`` (module docstring)."""
    ln_b_mpf = math.log(model.decel_floor_b())
    has = model.has_mags
    sigm = model.sigma_mag0
    best = None
    early = (_LN_SIGMA_STARTS[0], model.onset_m + model.onset_sd_m)
    late = (_LN_SIGMA_STARTS[1], model.onset_m - 0.5 * model.onset_sd_m)
    starts = [(ln_b_mpf, *early), (ln_b_mpf, *late), (ln_b_mpf - 2.0, *early),
              (ln_b_mpf + 2.0, *late)]
    for ln_b0, ln_sig0, h_on in starts:
        u = _initial_u(model, ln_b0, ln_sig0, h_on)
        if has:
            # the luminosity scale that centres the magnitude residuals
            _, mres = model.all_residuals(_theta(model, u))
            if not np.all(np.isfinite(mres)):
                continue
            u[9] = -float(np.mean(mres)) * math.log(10.0) / 2.5
        res, _ = model.all_residuals(_theta(model, u))
        if not np.all(np.isfinite(res)):
            continue
        w_ang = _station_weights(model, res)
        w_mag = np.full(model.mag_row.size, 1.0 / sigm)
        for _ in range(2):
            u, cost = _fit(model, u, w_ang, w_mag, ln_b_mpf)
            res, mres = model.all_residuals(_theta(model, u))
            if not np.all(np.isfinite(res)):
                break
            w_ang = _station_weights(model, res)
            if has and np.all(np.isfinite(mres)):
                w_mag = np.full(mres.size, 1.0 / max(float(np.sqrt(np.mean(mres ** 2))),
                                                     0.01))
        res, mres = model.all_residuals(_theta(model, u))
        if not np.all(np.isfinite(res)):
            continue
        score = _neg_loglike(model, res, mres)
        if best is None or score < best[0]:
            best = (score, u)
    if best is None:
        from bayesmeteor.errors import ConvergenceError

        raise ConvergenceError(f"ablation model of {model.event.name!r}: no start of the "
                               "least-squares fit integrates (the MPF trajectory is far from "
                               "any single-body solution)")
    u = best[1]
    core = _theta(model, u)
    ln_lum = u[9] if has else None
    core[6], core[7], core[8], tau = physical_from_identified(u[6], ln_lum)
    core[10] = float(np.clip(core[10], A.H_ONSET_RANGE[0] + 1.0, A.H_ONSET_RANGE[1] - 1.0))
    if has:
        core[11] = tau
    return core


def inconsistent_mag_stations(model, max_ln_ratio: float = math.log(100.0)) -> list[int]:
    """Stations whose summed light (observed over model, :meth:`.AblationModel.energy_ratios`)
    at the first start point deviates from the median of the stations by more than
    ``max_ln_ratio`` (5 mag): with three or more stations the outliers, with two both (which
    one is wrong cannot be told). Different photometric systems, saturation or a mislabelled
    column do that; a single body's light curve does not."""
    if model.mag_stations.size < 2:
        return []
    u = _initial_u(model, math.log(model.decel_floor_b()), _LN_SIGMA_STARTS[0], model.onset_m)
    _, mres = model.all_residuals(_theta(model, u))
    if not np.all(np.isfinite(mres)):
        return []
    e = model.energy_ratios(mres)
    if e.size == 2:
        return list(model.mag_stations) if abs(e[0] - e[1]) > max_ln_ratio else []
    dev = np.abs(e - np.median(e))
    return [int(j) for j, d in zip(model.mag_stations, dev) if d > max_ln_ratio]


def _initial_u(model, ln_b0, ln_sig0, h_on):
    return np.concatenate([[0.0, 0.0, 0.0, 0.0, 0.0, model.v_mpf, ln_b0, ln_sig0, h_on],
                           [0.0] * int(model.has_mags), model.dt_fixed[model.free]])


def _station_weights(model, res):
    q = np.sum(res ** 2, axis=1) / model.scale ** 2
    w = np.empty(model.t.size)
    for j in range(len(model.station_ids)):
        rows = model.station == j
        rms = max(math.sqrt(float(np.mean(q[rows])) / 2.0), 1e-9)
        w[rows] = 1.0 / (rms * model.scale[rows])
    return w


def _neg_loglike(model, res, mres):
    """Profile -log-likelihood with per-station noise at its maximum (for choosing starts)."""
    q = np.sum(res ** 2, axis=1) / model.scale ** 2
    total = 0.0
    for j in range(len(model.station_ids)):
        rows = model.station == j
        total += float(np.sum(rows)) * math.log(max(float(np.mean(q[rows])), 1e-30))
    if model.has_mags:
        for j in model.mag_stations:
            r = mres[model.station[model.mag_row] == j]
            total += 0.5 * r.size * math.log(max(float(np.mean(r ** 2)), 1e-8))
    return total


def choose_sigma_reference(model, h_end: float) -> None:
    """Put the sampled ablation coefficient ``ln_sigma_ref`` at the height where the track
    fixes it best: the effective coefficient ``sigma / (1 + (rho_on / rho_ref)^2)`` at the
    reference density whose Laplace variance (start point, Fisher information and priors) is
    smallest, searched every 100 m from 10 km below the lower end of the track to 10 km
    above its begin. There it is uncorrelated with ``h_onset`` to first order, and the
    posterior is nearly Gaussian: on a CAMO Draconid the coefficient at the middle of the
    track (the former parameter) lay on a curved ridge with the onset (correlation 0.8, tau
    ~200 steps), 3 km lower it has correlation 0.0 and a quarter of the width. The start
    vector is re-expressed at that reference (the same physical point)."""
    i, j = K.I_LN_SIGMA, K.I_H_ON
    try:
        C = model.initial_covariance()
    except np.linalg.LinAlgError:
        return
    if not np.all(np.isfinite(C[np.ix_([i, j], [i, j])])):
        return
    core = model._core0
    k = ONSET_STEEPNESS
    lr_on = model._ln_rho(core[j])
    dlr = 0.5 * (model._ln_rho(core[j] + 1.0) - model._ln_rho(core[j] - 1.0))
    lo = min(h_end, model.height_m) - 10e3
    hi = max(model.h_begin, model.height_m) + 10e3
    grid = np.arange(lo, hi + 1.0, 100.0)
    lr = np.array([model._ln_rho(h) for h in grid])

    def expit(z):
        return 1.0 / (1.0 + np.exp(-z))

    g = k * dlr * (expit(k * (lr_on - model.ln_rho_ref)) - expit(k * (lr_on - lr)))
    var = C[i, i] + 2.0 * g * C[i, j] + g * g * C[j, j]
    best = int(np.argmin(var))
    new = float(lr[best])
    core[i] += (math.log1p(math.exp(k * (lr_on - model.ln_rho_ref)))
                - math.log1p(math.exp(k * (lr_on - new))))
    model.ln_rho_ref, model.h_sigma_ref = new, float(grid[best])
    model._pack()


def energy_information(model, core, steps) -> np.ndarray:
    """Fisher information of the energy likelihood (central differences of the station
    log-ratios ``e_j``, covariance ``s_E^2 11^T + s_c^2 I``)."""
    nc = core.size
    J = np.empty((model.mag_stations.size, nc))
    for i in range(nc):
        dp = np.zeros(nc)
        dp[i] = steps[i]
        J[:, i] = (model.energy_ratios(model.all_residuals(core + dp)[1])
                   - model.energy_ratios(model.all_residuals(core - dp)[1])) / (2.0 * steps[i])
    m = model.mag_stations.size
    C = model.energy_sigma ** 2 * np.ones((m, m)) + model.energy_station_sigma ** 2 * np.eye(m)
    return np.nan_to_num(J.T @ np.linalg.solve(C, J))


def fisher_information(model, theta=None) -> np.ndarray:
    """Gauss-Newton information of the angles and magnitudes (central differences of
    :meth:`all_residuals`; one-sided where the integration fails on one side, e.g. a start
    next to a rejection-limited step pattern) plus ``2 d n_j / sigma_j^2`` for every noise
    scale."""
    theta = model.initial_point() if theta is None else np.asarray(theta, float)
    nc = len(model._core_names)
    core = theta[:nc]
    steps = model.core_steps()
    r0, m0 = model.all_residuals(core)
    J = np.empty((r0.size, nc))
    Jm = np.empty((m0.size, nc))
    for i in range(nc):
        dp = np.zeros(nc)
        dp[i] = steps[i]
        rp, mp_ = model.all_residuals(core + dp)
        rm, mm = model.all_residuals(core - dp)
        h = 2.0 * steps[i]
        if not np.all(np.isfinite(rp)):
            rp, mp_, h = r0, m0, steps[i]
        elif not np.all(np.isfinite(rm)):
            rm, mm, h = r0, m0, steps[i]
        J[:, i] = (rp - rm).ravel() / h
        Jm[:, i] = (mp_ - mm) / h
    J = np.nan_to_num(J)
    Jm = np.nan_to_num(Jm)
    sig = model.sigmas(theta)
    w = np.repeat(1.0 / (sig[model.station] * model.scale) ** 2, 2)
    f = (model.nu + 2.0) / (model.nu + 4.0) if model.family == 1 else 1.0
    F = np.zeros((model.ndim, model.ndim))
    F[:nc, :nc] = f * (J.T * w) @ J
    if model.has_mags:
        sm = model.sigmas_mag(theta)
        if model.mag_mode == 1:
            F[:nc, :nc] += energy_information(model, core, steps)
        else:
            wm = 1.0 / sm[model.mag_sidx[model.station[model.mag_row]]] ** 2
            fm = (model.nu + 1.0) / (model.nu + 3.0) if model.family == 1 else 1.0
            F[:nc, :nc] += fm * (Jm.T * wm) @ Jm
    if not model.fixed_noise:
        for j in range(len(model.station_ids)):
            F[nc + j, nc + j] = f * 4.0 * model.n_points[j] / sig[j] ** 2
        if model._i_sigm >= 0:
            sm = model.sigmas_mag(theta)
            for i, j in enumerate(model.mag_stations):
                nj = int(np.sum(model.station[model.mag_row] == j))
                F[model._i_sigm + i, model._i_sigm + i] = 2.0 * nj / sm[i] ** 2
    return F
