"""Fast single-body kernel: the drag, ablation and luminosity equations of :mod:`.ablation`
integrated with adaptive steps, for the ablation likelihood and (optionally) the simulator.

Integrator: Dormand-Prince 5(4) (Dormand & Prince 1980; the ``dopri5`` of Hairer, Norsett &
Wanner, *Solving ODEs I*, II.5), FSAL, error per component ``|e_i| / (atol_i + rtol |y_i|)``
(RMS over the components <= 1), step factor ``0.9 err^(-1/5)`` within [0.2, 5] (1 after a
rejection), with the 4th-order continuous extension (Shampine's coefficients, as in
``dopri5``'s ``contd5``) as dense output. One step costs six evaluations of the right-hand
side. The same scheme (tableau, controller, dense output) integrates two forms of the
equations:

* the likelihood's, along a straight line (below; :func:`integrate_line`, scalar code for
  speed: 29 steps and ~20 us for a CAMO Draconid from 180 km to its last frame);
* the simulator's full state ``(s, h, v_h, v_v, m, T)`` with its rates
  :func:`bayesmeteor.models.ablation_rates.rates` (Knudsen-Langmuir or constant sigma, the heat
  balance, gravity and curvature): ``AblationSettings(integrator="dopri5")`` makes
  :func:`~bayesmeteor.models.ablation.simulate_ablation` use :func:`integrate_polar` instead
  of the fixed-step RK4 (same output grid, same termination rules; it agrees with RK4 to
  1e-6 m and 1e-7 mag on the Geminid-like test case).

In constant-sigma mode (``AblationSettings(ablation="sigma")``) the two forms are the same
physics: ``tests/test_ablation_likelihood.py`` recovers the simulated ``v_inf`` from exact data
to centimetres per second.

Line equations (SI units, GCRS). The meteoroid moves along ``-R`` (``R``
the unit vector towards the radiant) through ``P`` at model time 0; ``L`` is the length
travelled since then (negative before), so the point is ``X = P - L R`` (the cross-track
gravity drop, metres, is added by the caller). State ``(L, v, ln mu)`` with ``mu = m / m_P``
the mass relative to the mass at ``P``::

    dL/dt = v,   dv/dt = -a_d + GM (X . R) / |X|^3,   d ln mu / dt = -sigma_eff v a_d,
    a_d = B mu^(-1/3) rho_a(h(X)) v^2,   B = Gamma A rho_m^(-2/3) m_P^(-1/3)  [m^2/kg],
    sigma_eff = sigma / (1 + (rho_on / rho_a)^k),   k = ONSET_STEEPNESS = 2

i.e. the drag of :mod:`.ablation` (``a_d = Gamma S rho_a v^2 / m``, ``S = A (m/rho_m)^(2/3)``),
its constant-ablation-coefficient law (``dm/dt = -sigma m v a_d``, ``sigma = Lambda / (2 q
Gamma)``) switched on where the air density passes ``rho_on`` (the thermal onset: a body must
heat up before it ablates; in the heat-balance model the apparent ablation coefficient rises
from ~0 to sigma over one to two scale heights, at a density set by the heat flux or the heat
capacity, both ~ rho_a in an exponential atmosphere; ``sigma_eff`` is 12 %, 50 %, 88 % of
sigma at ``rho_a = rho_on / e, rho_on, e rho_on``), and the along-track part of a point-mass
Earth's gravity (energy ``v^2/2 - GM/|X|`` is conserved without drag). The luminosity is
``I = tau (|dm/dt| v^2 / 2 + m v a_d) = tau m_P mu v a_d (1 + sigma_eff v^2 / 2)``
(:func:`line_log_luminosity`): before the onset only the drag work shines. The height is measured
from the sphere through the parallel of the reference latitude ``phi`` centred on the polar
axis (centre ``C``: the ellipsoid normal's intersection with the axis, radius the prime
vertical radius of curvature ``N``): ``h = |X - C| - N``. It equals the geodetic height on
that parallel and differs from it by ``d^2 (1/M - 1/N) / 2`` at a north-south distance ``d``
(0.3 m at 30 km, 3 m at 100 km, mid latitudes), and it does not change with the Earth's
rotation (``C`` is on the axis).

Parameter vector ``q`` of the line equations: ``|P - C|^2, (P - C) . R, N, |P|^2, P . R, GM,
B, sigma, ln rho_on`` (:data:`NQ`).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from bayesmeteor.models.ablation_rates import rates as _rates
from bayesmeteor.models.atmosphere import table_log_density

__all__ = ["NQ", "ONSET_STEEPNESS", "LINE_ATOL", "FAR_FACTOR", "line_rates", "line_height",
           "line_log_luminosity", "integrate_line", "eval_line", "integrate_polar",
           "dp5_step", "dp5_dense", "dp5_value"]

NQ = 9
_Q_A0, _Q_A1, _Q_N, _Q_B0, _Q_B1, _Q_GM, _Q_B, _Q_SIG, _Q_ON = range(NQ)
#: Exponent k of the ablation onset ``sigma_eff = sigma / (1 + (rho_on / rho_a)^k)``.
ONSET_STEEPNESS = 2.0

#: Default absolute tolerances of the line state (L [m], v [m/s], ln mu): the length error of a
#: whole likelihood integration stays below ~1e-5 m, far below any camera's resolution, so the
#: adaptive step choice does not make the likelihood rough at the sampler's scale.
LINE_ATOL = np.array([1e-6, 1e-6, 1e-9])
#: Factor on the tolerances of the backward pass once it is above the earliest requested time:
#: there only the state at ``h_top`` is used (speed to ~1e-3 m/s).
FAR_FACTOR = 1e3

# ---- Dormand-Prince 5(4) tableau -----------------------------------------------------------
_C2, _C3, _C4, _C5 = 0.2, 0.3, 0.8, 8.0 / 9.0
_A21 = 0.2
_A31, _A32 = 3.0 / 40.0, 9.0 / 40.0
_A41, _A42, _A43 = 44.0 / 45.0, -56.0 / 15.0, 32.0 / 9.0
_A51, _A52, _A53, _A54 = 19372.0 / 6561.0, -25360.0 / 2187.0, 64448.0 / 6561.0, -212.0 / 729.0
_A61, _A62, _A63, _A64, _A65 = (9017.0 / 3168.0, -355.0 / 33.0, 46732.0 / 5247.0, 49.0 / 176.0,
                                -5103.0 / 18656.0)
_A71, _A73, _A74, _A75, _A76 = (35.0 / 384.0, 500.0 / 1113.0, 125.0 / 192.0, -2187.0 / 6784.0,
                                11.0 / 84.0)
_E1, _E3, _E4, _E5, _E6, _E7 = (71.0 / 57600.0, -71.0 / 16695.0, 71.0 / 1920.0,
                                -17253.0 / 339200.0, 22.0 / 525.0, -1.0 / 40.0)
_D1, _D3, _D4, _D5, _D6, _D7 = (-12715105075.0 / 11282082432.0, 87487479700.0 / 32700410799.0,
                                -10690763975.0 / 1880347072.0,
                                701980252875.0 / 199316789632.0,
                                -1453857185.0 / 822651844.0, 69997945.0 / 29380423.0)


# ---- right-hand sides ----------------------------------------------------------------------
@njit(cache=True)
def line_height(L, q):
    """Height [m] of the line point ``P - L R`` (module docstring)."""
    return math.sqrt(max(q[_Q_A0] - 2.0 * q[_Q_A1] * L + L * L, 0.0)) - q[_Q_N]


@njit(cache=True)
def line_rates(L, v, lnmu, q, h0, dh, coeffs):
    """``(dL/dt, dv/dt, d ln mu/dt)`` of the line equations (module docstring)."""
    lr = table_log_density(line_height(L, q), h0, dh, coeffs)
    ad = q[_Q_B] * math.exp(lr - lnmu / 3.0) * v * v
    r2 = q[_Q_B0] - 2.0 * q[_Q_B1] * L + L * L
    g = q[_Q_GM] * (q[_Q_B1] - L) / (r2 * math.sqrt(r2))
    sig = q[_Q_SIG] / (1.0 + math.exp(ONSET_STEEPNESS * (q[_Q_ON] - lr)))
    return v, g - ad, -sig * v * ad


@njit(cache=True)
def line_log_luminosity(L, v, lnmu, q, h0, dh, coeffs):
    """``ln(I / (tau m_P))`` [ln(W/kg)] at a line state: ``ln(mu v a_d (1 + sigma_eff v^2/2))``."""
    lr = table_log_density(line_height(L, q), h0, dh, coeffs)
    sig = q[_Q_SIG] / (1.0 + math.exp(ONSET_STEEPNESS * (q[_Q_ON] - lr)))
    return (2.0 / 3.0 * lnmu + math.log(q[_Q_B]) + lr + 3.0 * math.log(v)
            + math.log1p(0.5 * sig * v * v))


@njit(cache=True)
def _polar_rhs(y, out, p, h0, dh, coeffs):
    """Time derivatives of the simulator's state ``(s, h, v_h, v_v, m, T)`` into ``out``."""
    r = _rates(y[1], y[2], y[3], y[4], y[5], p, h0, dh, coeffs)
    for i in range(6):
        out[i] = r[i]


# ---- the step, its error and the dense output ----------------------------------------------
@njit(cache=True)
def dp5_step(y, k, h, q, h0, dh, coeffs, yt, yn, atol, rtol):
    """One Dormand-Prince step of the simulator's equations (:func:`_polar_rhs`, parameters
    ``q`` of :func:`bayesmeteor.models.ablation._param_vector`) of size ``h`` (either sign)
    from ``y`` with ``k[0] = f(y)``:
    fills ``k[1:7]`` (``k[6] = f(yn)``, first-same-as-last), the 5th-order ``yn`` and returns
    the RMS scaled error (> 1: reject; inf if a stage is not finite)."""
    n = y.shape[0]
    for i in range(n):
        yt[i] = y[i] + h * _A21 * k[0, i]
    _polar_rhs(yt, k[1], q, h0, dh, coeffs)
    for i in range(n):
        yt[i] = y[i] + h * (_A31 * k[0, i] + _A32 * k[1, i])
    _polar_rhs(yt, k[2], q, h0, dh, coeffs)
    for i in range(n):
        yt[i] = y[i] + h * (_A41 * k[0, i] + _A42 * k[1, i] + _A43 * k[2, i])
    _polar_rhs(yt, k[3], q, h0, dh, coeffs)
    for i in range(n):
        yt[i] = y[i] + h * (_A51 * k[0, i] + _A52 * k[1, i] + _A53 * k[2, i] + _A54 * k[3, i])
    _polar_rhs(yt, k[4], q, h0, dh, coeffs)
    for i in range(n):
        yt[i] = y[i] + h * (_A61 * k[0, i] + _A62 * k[1, i] + _A63 * k[2, i] + _A64 * k[3, i]
                            + _A65 * k[4, i])
    _polar_rhs(yt, k[5], q, h0, dh, coeffs)
    for i in range(n):
        yn[i] = y[i] + h * (_A71 * k[0, i] + _A73 * k[2, i] + _A74 * k[3, i] + _A75 * k[4, i]
                            + _A76 * k[5, i])
    _polar_rhs(yn, k[6], q, h0, dh, coeffs)
    err = 0.0
    for i in range(n):
        e = h * (_E1 * k[0, i] + _E3 * k[2, i] + _E4 * k[3, i] + _E5 * k[4, i]
                 + _E6 * k[5, i] + _E7 * k[6, i])
        sc = atol[i] + rtol * max(abs(y[i]), abs(yn[i]))
        err += (e / sc) ** 2
    err = math.sqrt(err / n)
    return err if err == err else np.inf


@njit(cache=True)
def dp5_dense(y, yn, k, h, rc):
    """Coefficients ``rc`` (5, n) of the step's continuous extension (:func:`dp5_value`)."""
    for i in range(y.shape[0]):
        ydiff = yn[i] - y[i]
        bspl = h * k[0, i] - ydiff
        rc[0, i] = y[i]
        rc[1, i] = ydiff
        rc[2, i] = bspl
        rc[3, i] = ydiff - h * k[6, i] - bspl
        rc[4, i] = h * (_D1 * k[0, i] + _D3 * k[2, i] + _D4 * k[3, i] + _D5 * k[4, i]
                        + _D6 * k[5, i] + _D7 * k[6, i])


@njit(cache=True)
def dp5_value(rc, i, th):
    """Component ``i`` of the dense output at the step fraction ``th`` in [0, 1]."""
    t1 = 1.0 - th
    return rc[0, i] + th * (rc[1, i] + t1 * (rc[2, i] + th * (rc[3, i] + t1 * rc[4, i])))


@njit(cache=True)
def _next_h(h, err, rejected):
    fac = 5.0 if err < 1e-10 else min(5.0, max(0.2, 0.9 * err ** -0.2))
    if rejected:
        fac = min(fac, 1.0)
    return h * fac


# ---- the likelihood's integration along the line -------------------------------------------
# step table columns: t_start, h, then the (5, 3) dense coefficients row-major
_NT = 2 + 15


@njit(cache=True)
def _line_step(L, v, w, f0, f1, f2, h, q, h0, dh, coeffs):
    """:func:`dp5_step` of the line equations with scalar state ``(L, v, ln mu) = (L, v, w)``
    and ``f = f(state)``: returns the new state, its rates (first-same-as-last) and the stage
    rates 3-6 that the error and the dense output need (scalar code: no array traffic in the
    likelihood's innermost loop)."""
    a0, a1, a2 = line_rates(L + h * _A21 * f0, v + h * _A21 * f1, w + h * _A21 * f2,
                            q, h0, dh, coeffs)
    b0, b1, b2 = line_rates(L + h * (_A31 * f0 + _A32 * a0), v + h * (_A31 * f1 + _A32 * a1),
                            w + h * (_A31 * f2 + _A32 * a2), q, h0, dh, coeffs)
    c0, c1, c2 = line_rates(L + h * (_A41 * f0 + _A42 * a0 + _A43 * b0),
                            v + h * (_A41 * f1 + _A42 * a1 + _A43 * b1),
                            w + h * (_A41 * f2 + _A42 * a2 + _A43 * b2), q, h0, dh, coeffs)
    d0, d1, d2 = line_rates(L + h * (_A51 * f0 + _A52 * a0 + _A53 * b0 + _A54 * c0),
                            v + h * (_A51 * f1 + _A52 * a1 + _A53 * b1 + _A54 * c1),
                            w + h * (_A51 * f2 + _A52 * a2 + _A53 * b2 + _A54 * c2),
                            q, h0, dh, coeffs)
    e0, e1, e2 = line_rates(L + h * (_A61 * f0 + _A62 * a0 + _A63 * b0 + _A64 * c0 + _A65 * d0),
                            v + h * (_A61 * f1 + _A62 * a1 + _A63 * b1 + _A64 * c1 + _A65 * d1),
                            w + h * (_A61 * f2 + _A62 * a2 + _A63 * b2 + _A64 * c2 + _A65 * d2),
                            q, h0, dh, coeffs)
    Ln = L + h * (_A71 * f0 + _A73 * b0 + _A74 * c0 + _A75 * d0 + _A76 * e0)
    vn = v + h * (_A71 * f1 + _A73 * b1 + _A74 * c1 + _A75 * d1 + _A76 * e1)
    wn = w + h * (_A71 * f2 + _A73 * b2 + _A74 * c2 + _A75 * d2 + _A76 * e2)
    g0, g1, g2 = line_rates(Ln, vn, wn, q, h0, dh, coeffs)
    return (Ln, vn, wn, g0, g1, g2, b0, b1, b2, c0, c1, c2, d0, d1, d2, e0, e1, e2)


@njit(cache=True)
def _store(table, r, t, h, y0, y1, y2, st, f0, f1, f2):
    """Row ``r`` of the step table: ``t, h`` and the dense coefficients (:func:`dp5_dense`)
    of the step from ``(y0, y1, y2)`` with rates ``f`` to ``st[0:3]`` (rates ``st[3:6]``,
    stages 3-6 in ``st[6:18]``)."""
    table[r, 0] = t
    table[r, 1] = h
    _store1(table, r, 0, h, y0, st[0], f0, st[3], st[6], st[9], st[12], st[15])
    _store1(table, r, 1, h, y1, st[1], f1, st[4], st[7], st[10], st[13], st[16])
    _store1(table, r, 2, h, y2, st[2], f2, st[5], st[8], st[11], st[14], st[17])


@njit(cache=True)
def _store1(table, r, i, h, y, yn, f, fn, k3, k4, k5, k6):
    ydiff = yn - y
    bspl = h * f - ydiff
    table[r, 2 + i] = y
    table[r, 5 + i] = ydiff
    table[r, 8 + i] = bspl
    table[r, 11 + i] = ydiff - h * fn - bspl
    table[r, 14 + i] = h * (_D1 * f + _D3 * k3 + _D4 * k4 + _D5 * k5 + _D6 * k6 + _D7 * fn)


@njit(cache=True)
def _err1(h, y, yn, f, fn, k3, k4, k5, k6, atol, rtol):
    e = h * (_E1 * f + _E3 * k3 + _E4 * k4 + _E5 * k5 + _E6 * k6 + _E7 * fn)
    return e / (atol + rtol * max(abs(y), abs(yn)))


@njit(cache=True)
def _line_pass(y0, direction, q, h0, dh, coeffs, h_top, tau_stop, h_first, atol, rtol,
               max_steps, v_min, table, row0):
    """Integrate from model time 0 in ``direction`` (-1 backward, +1 forward) until the model
    time passes ``tau_stop`` and, backward, the height is above ``h_top`` (beyond ``tau_stop``
    with the tolerances ``atol[3:6]`` when given, else ``atol`` times :data:`FAR_FACTOR`);
    accepted steps go
    to ``table`` rows ``row0, row0 + 1, ...``. Returns (rows used, status: 0 ok, 1 step budget,
    2 non-finite or unphysical state: speed below ``v_min``)."""
    L, v, w = y0[0], y0[1], y0[2]
    f0, f1, f2 = line_rates(L, v, w, q, h0, dh, coeffs)
    t = 0.0
    h = direction * h_first
    rejected = False
    n = 0
    for _ in range(max_steps):
        st = _line_step(L, v, w, f0, f1, f2, h, q, h0, dh, coeffs)
        a0, a1, a2 = atol[0], atol[1], atol[2]
        if direction < 0 and t <= tau_stop:
            if atol.shape[0] >= 6:
                a0, a1, a2 = atol[3], atol[4], atol[5]
            else:
                a0, a1, a2 = FAR_FACTOR * a0, FAR_FACTOR * a1, FAR_FACTOR * a2
        e0 = _err1(h, L, st[0], f0, st[3], st[6], st[9], st[12], st[15], a0, rtol)
        e1 = _err1(h, v, st[1], f1, st[4], st[7], st[10], st[13], st[16], a1, rtol)
        e2 = _err1(h, w, st[2], f2, st[5], st[8], st[11], st[14], st[17], a2, rtol)
        err = math.sqrt((e0 * e0 + e1 * e1 + e2 * e2) / 3.0)
        if not (err <= 1.0):
            h = _next_h(h, err, True) if err == err and err < np.inf else 0.2 * h
            rejected = True
            if abs(h) < 1e-9:
                return n, 2
            continue
        if not (st[1] > v_min):
            return n, 2
        r = row0 + n
        if r >= table.shape[0]:
            return n, 1
        _store(table, r, t, h, L, v, w, st, f0, f1, f2)
        n += 1
        t += h
        L, v, w, f0, f1, f2 = st[0], st[1], st[2], st[3], st[4], st[5]
        done = direction * (t - tau_stop) >= 0.0
        if direction < 0:
            done = done and line_height(L, q) >= h_top
        if done:
            return n, 0
        h = _next_h(h, err, rejected)
        rejected = False
    return n, 1


@njit(cache=True)
def integrate_line(y0, q, h0, dh, coeffs, h_top, tau_lo, tau_hi, h_first, atol, rtol,
                   max_steps, v_min):
    """The line equations from the state ``y0 = (0, v_P, 0)`` at model time 0, backward until
    the height ``h_top`` [m] (and ``tau_lo``) and forward until ``tau_hi`` [s].

    ``atol``: absolute tolerances of ``(L, v, ln mu)`` (3,), optionally followed by those of
    the backward pass beyond ``tau_lo`` (6,; default :data:`FAR_FACTOR` times the first three).

    Returns ``(table, n, status, tau_top, y_top)``: the accepted steps sorted by time (rows
    ``t_start, h, dense coefficients``; evaluate with :func:`eval_line`), their number, 0 if
    both passes succeeded (1 step budget, 2 unphysical state), the model time where the line
    crosses ``h_top`` and the state there."""
    tab = np.empty((2 * max_steps, _NT))
    nb, sb = _line_pass(y0, -1.0, q, h0, dh, coeffs, h_top, min(tau_lo, 0.0), h_first,
                        atol, rtol, max_steps, v_min, tab, 0)
    y_top = np.full(3, np.nan)
    if sb != 0:
        return tab[:0], 0, sb, np.nan, y_top
    nf, sf = _line_pass(y0, 1.0, q, h0, dh, coeffs, h_top, max(tau_hi, 0.0), h_first,
                        atol, rtol, max_steps, v_min, tab, nb)
    if sf != 0:
        return tab[:0], 0, sf, np.nan, y_top
    # the crossing of h_top lies in the first backward step whose end is above it
    rc = np.empty((5, 3))
    tau_top = np.nan
    for r in range(nb):
        for a in range(5):
            for b in range(3):
                rc[a, b] = tab[r, 2 + 3 * a + b]
        if line_height(dp5_value(rc, 0, 1.0), q) < h_top:
            continue
        lo, hi = 0.0, 1.0
        if line_height(rc[0, 0], q) < h_top:
            for _ in range(60):      # bisection to machine precision in the step fraction
                mid = 0.5 * (lo + hi)
                if line_height(dp5_value(rc, 0, mid), q) < h_top:
                    lo = mid
                else:
                    hi = mid
                if hi - lo < 1e-15:
                    break
        else:
            hi = 0.0
        tau_top = tab[r, 0] + hi * tab[r, 1]
        for i in range(3):
            y_top[i] = dp5_value(rc, i, hi)
        break
    # sorted by time: the backward steps reversed, then the forward ones
    out = np.empty((nb + nf, _NT))
    for r in range(nb):
        out[r] = tab[nb - 1 - r]
    for r in range(nf):
        out[nb + r] = tab[nb + r]
    return out, nb + nf, 0, tau_top, y_top


@njit(cache=True)
def eval_line(table, n, tau, out):
    """Dense-output state ``(L, v, ln mu)`` at model time ``tau`` into ``out`` (3,); False if
    ``tau`` is outside the integrated interval."""
    lo, hi = 0, n - 1
    # left edge of row r: min(t_start, t_start + h)
    while lo < hi:
        mid = (lo + hi + 1) // 2
        if min(table[mid, 0], table[mid, 0] + table[mid, 1]) <= tau:
            lo = mid
        else:
            hi = mid - 1
    r = lo
    t0, h = table[r, 0], table[r, 1]
    th = (tau - t0) / h
    if not (-1e-9 <= th <= 1.0 + 1e-9):
        return False
    t1 = 1.0 - th
    for i in range(3):
        o = 2 + i
        out[i] = table[r, o] + th * (table[r, o + 3] + t1 * (
            table[r, o + 6] + th * (table[r, o + 9] + t1 * table[r, o + 12])))
    return True


# ---- the simulator's state with adaptive steps ---------------------------------------------
@njit(cache=True)
def integrate_polar(y0, p, dt, h0, dh, coeffs, lims, max_steps, cap, rtol, atol):
    """The simulator's equations (:func:`bayesmeteor.models.ablation_rates.rates`, state ``(s, h,
    v_h, v_v, m, T)``) with adaptive Dormand-Prince steps, recorded on the grid ``t_k = k dt``
    by the dense output; the rows, columns and termination rules of
    :func:`bayesmeteor.models.ablation._integrate` (checked at every row). ``max_steps`` bounds
    the output rows, and ``200 max_steps`` the integration steps. Returns ``(rows, reason,
    accepted steps)``."""
    h_top, h_cold, t_cold = lims[0], lims[1], lims[2]
    m_min, h_min, v_min = lims[3], lims[4], lims[5]
    tau, lum_mode, always_cold = p[11], p[13], p[14] == 1.0
    out = np.empty((cap, 11))
    y = y0.copy()
    yt = np.empty(6)
    yn = np.empty(6)
    ys = np.empty(6)
    k = np.empty((7, 6))
    rc = np.empty((5, 6))
    _polar_rhs(y, k[0], p, h0, dh, coeffs)
    t_left = 0.0
    hstep = dt
    n_acc = 0
    have = False       # a step [t_left, t_left + h_done] with dense coefficients in rc
    h_done = 0.0
    n = 0
    reason = 0
    was_hot = y[5] >= t_cold
    rejected = False
    budget = 200 * max_steps
    while True:
        t_row = n * dt
        # advance until the current step covers t_row
        while n > 0 and not (have and t_row <= t_left + h_done):
            if have:
                t_left += h_done
                for i in range(6):
                    y[i] = yn[i]
                    k[0, i] = k[6, i]
                have = False
            err = dp5_step(y, k, hstep, p, h0, dh, coeffs, yt, yn, atol, rtol)
            bad = not (yn[4] > 0.0)
            if err > 1.0 or bad:
                hstep = _next_h(hstep, err, True) if (err < np.inf and not bad) \
                    else 0.25 * hstep
                rejected = True
                budget -= 1
                if hstep < 1e-12 or budget <= 0:
                    reason = 1 if bad else (4 if err == np.inf else 7)
                    return out[:n], reason, n_acc
                continue
            dp5_dense(y, yn, k, hstep, rc)
            h_done = hstep
            have = True
            n_acc += 1
            budget -= 1
            hstep = _next_h(hstep, err, rejected)
            rejected = False
            if budget <= 0:
                return out[:n], 7, n_acc
        if n == 0:
            for i in range(6):
                ys[i] = y[i]
        else:
            th = (t_row - t_left) / h_done
            for i in range(6):
                ys[i] = dp5_value(rc, i, th)
        r = _rates(ys[1], ys[2], ys[3], ys[4], ys[5], p, h0, dh, coeffs)
        if n == out.shape[0]:
            bigger = np.empty((2 * out.shape[0], 11))
            bigger[:n] = out[:n]
            out = bigger
        v = r[0]
        decel = r[6] if lum_mode == 0.0 else (r[8] if lum_mode == 1.0 else 0.0)
        out[n, 0] = t_row
        out[n, 1] = ys[0]
        out[n, 2] = ys[1]
        out[n, 3] = v
        out[n, 4] = ys[4]
        out[n, 5] = ys[5]
        out[n, 6] = tau * (0.5 * r[7] * v * v + ys[4] * v * decel)
        out[n, 7] = r[6]
        out[n, 8] = r[7]
        out[n, 9] = ys[2]
        out[n, 10] = ys[3]
        finite = True
        for i in range(6):
            finite = finite and math.isfinite(ys[i])
        n += 1
        if not finite:
            return out[:n - 1], 4, n_acc
        if n > 1:
            was_hot = was_hot or ys[5] >= t_cold
            if ys[4] <= max(m_min, r[7] * dt):
                reason = 1
            elif ys[1] < h_cold and ys[5] < t_cold and (was_hot or always_cold):
                reason = 2
            elif ys[1] > h_top:
                reason = 3
            elif ys[1] < h_min:
                reason = 5
            elif v < v_min:
                reason = 6
            if reason != 0:
                return out[:n], reason, n_acc
        if n > max_steps:
            return out[:n], 7, n_acc
