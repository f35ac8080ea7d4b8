"""The fast paths of the point solvers (issue 15) against their definitions: the timing
refinement's analytic Jacobian and minimiser, the drops' time derivatives, the numba line fit,
the IP kernel, the sliding fit's shared lag slope, and the Monte Carlo per-run samples and
vectorised orbits against full Solutions."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import least_squares

from bayesmeteor.models import kernels
from bayesmeteor.models.rays import Gravity, build_rays
from bayesmeteor.observations.geometry import plane_normal
from bayesmeteor.solvers import montecarlo as mc
from bayesmeteor.solvers import pipeline as pl
from bayesmeteor.solvers import timing as tm
from bayesmeteor.solvers import timing_fit as tf
from bayesmeteor.solvers import velocity
from bayesmeteor.solvers.lines import _Data, _raw_residuals, fit_line
from bayesmeteor.solvers.planes import intersecting_planes

from .conftest import make_synthetic_event
from .exact import exact_event


@pytest.fixture(scope="module")
def fitted():
    """A converged LoS fit of a noisy 3-station event with clock offsets."""
    ev = exact_event(offsets={"B": 0.3, "C": -0.2}, gravity=True, noise_arcsec=20.0,
                     rng=np.random.default_rng(4))
    ctx = pl.Context.create(ev, pl.resolve_options({}))
    return ctx, pl.fit_event(ctx, "los")


def _gravities():
    coef = np.array([1.0e5, -3.0e4, -500.0, 20.0, 3.0])
    P = np.array([4.5e6, 2.0e6, 4.1e6])
    R = np.array([0.3, 0.5, 0.8]) / np.linalg.norm([0.3, 0.5, 0.8])
    for model in ("integrated", "constant", "inverse_square"):
        yield Gravity(t0=-0.3, r0=6.47e6, vz=-2.0e4, factor=0.9, model=model, point=P,
                      radiant=R, length=(coef, 0.2, 0.9))


@pytest.mark.parametrize("grav", list(_gravities()), ids=lambda g: g.model)
def test_drop_rates_are_the_derivative_of_the_drops(grav):
    t = np.linspace(-0.28, 1.5, 37)       # away from the tangent time t0 = -0.3 (a kink)
    args = grav.kernel_args()
    h = 1e-5
    fd = (kernels.gravity_drops(t + h, *args) - kernels.gravity_drops(t - h, *args)) / (2 * h)
    rate = kernels.gravity_drop_rates(t, *args)
    assert np.max(np.abs(rate - fd)) < 1e-6 * np.max(np.abs(rate))


def test_variable_projection_jacobian_matches_finite_differences(fitted):
    ctx, fit = fitted
    fn = pl.StationLengths(ctx, fit.rays, fit.line, fit.grav)
    prob = tm._Problem(fit.rays.per_station(fit.rays.t_raw), [None] * 3, 3, fn)
    live = [0, 1, 2]
    off = fit.rays.offsets + np.array([0.0, 2e-3, -1e-3])
    prob.set_scale(off, live, 0.5)
    rows = prob.kernel_rows(live)
    free = np.array([j for j in live if j != ctx.ref], dtype=np.int64)
    w = np.array([1.0, 2.0, 0.5])
    n = rows[0].size

    def evaluate(o, jac):
        return tf._evaluate(*rows, w, o, free, prob.centre, prob.half, 3, jac, np.empty(n),
                            np.zeros(n), np.full(3, np.nan))

    r, J, _ = evaluate(off, True)
    # the residuals are those of the Python fit of the shared curve
    prob.w = w
    assert np.allclose(r, prob.fit(off, live)[0], rtol=0, atol=1e-9)
    for col, j in enumerate(free):
        h = 1e-5
        o1, o2 = off.copy(), off.copy()
        o1[j] += h
        o2[j] -= h
        fd = (evaluate(o1, False)[0] - evaluate(o2, False)[0]) / (2 * h)
        assert np.max(np.abs(J[:, col] - fd)) < 1e-5 * np.max(np.abs(fd))


def test_refinement_reaches_the_least_squares_minimum():
    """Given lengths (no length model): the numba minimiser and scipy's least_squares agree."""
    rng = np.random.default_rng(3)
    t_true = [np.sort(rng.uniform(0.0, 1.0, 25)) for _ in range(3)]
    offs = np.array([0.0, 0.31, -0.22])

    def length(t):
        return 1.0e5 + 3.0e4 * t - 800.0 * t ** 2 - 300.0 * t ** 3

    d = [length(t) + rng.normal(0.0, 5.0, t.size) for t in t_true]
    tr = [t - o for t, o in zip(t_true, offs)]
    prob = tm._Problem(tr, d, 3)
    live = [0, 1, 2]
    start = np.array([0.0, 0.2, -0.1])
    prob.set_scale(start, live, 0.5)
    prob.w = np.array([1.0, 0.7, 1.3])
    lo, hi = start[1:] - 0.5, start[1:] + 0.5
    x, _, _ = tf.refine_offsets(*prob.kernel_rows(live), prob.w, start,
                                np.array([1, 2], dtype=np.int64), lo, hi, prob.centre,
                                prob.half, 3, 200)

    def fun(v):
        return prob.fit(np.array([0.0, *v]), live)[0]

    ref = least_squares(fun, start[1:], bounds=(lo, hi), x_scale=1e-3, ftol=1e-15, xtol=1e-15,
                        gtol=1e-15)
    assert np.max(np.abs(x[1:] - ref.x)) < 1e-9
    assert np.max(np.abs(x - offs)) < 0.01          # and it is the right answer


def test_timing_refinement_recovers_noise_free_offsets():
    ev = exact_event(offsets={"B": 0.4, "C": -0.3}, gravity=True)
    sol = pl.run_pipeline(ev, "los", {}, "sliding")
    for sid, v in ev.truth["time_offsets_s"].items():
        assert abs(sol.time_offsets_s[sid] - v) < 1e-8


def test_line_fit_reaches_the_least_squares_minimum(fitted):
    ctx, fit = fitted
    res = fit_line(fit.rays, fit.line, fit.grav)
    data = _Data(fit.rays, np.flatnonzero(fit.rays.used), fit.grav,
                 np.ones(int(fit.rays.used.sum())))
    a, b = res.basis
    p0, r0 = res.line.point, res.line.radiant

    def fun(p):
        R = r0 + p[0] * a + p[1] * b
        return kernels.bent_residuals(data.S, data.u, data.e1, data.e2, data.dh, data.w,
                                      p0 + p[2] * a + p[3] * b, R / np.linalg.norm(R)).ravel()

    ref = least_squares(fun, np.zeros(4), method="lm", x_scale="jac", ftol=1e-15, xtol=1e-15,
                        gtol=1e-15)
    # the fitted line is already the minimum: scipy moves it by nothing measurable
    assert np.hypot(*ref.x[:2]) < 1e-12 and np.hypot(*ref.x[2:]) < 1e-6
    assert abs(res.cost - 0.5 * np.sum(_raw_residuals(data, res.line) ** 2)) < 1e-12 * res.cost


def test_ip_kernel_normals_are_the_plane_normals():
    ev = make_synthetic_event()
    rays = build_rays(ev)
    res = intersecting_planes(rays, max_iter=1)     # one pass: the raw lines of sight
    for j, sl in enumerate(rays.slices):
        assert np.allclose(res.normals[j], plane_normal(rays.u[sl]), rtol=0, atol=1e-12)


def test_sliding_fit_shared_lag_slope():
    """The lag slope of a candidate, fitted directly, is v_all - v (one fit for all)."""
    rng = np.random.default_rng(8)
    t = np.sort(rng.uniform(0.0, 1.2, 60))
    d = 3.0e4 * t - 4000.0 * t ** 3 + rng.normal(0.0, 8.0, t.size)
    w = rng.uniform(0.5, 2.0, t.size)
    v, c, _ = velocity._robust_line(t[:20], d[:20], w[:20], 1.0)
    direct, _, _ = velocity._robust_line(t, d - (v * t + c), w, 1.0)
    v_all, _, _ = velocity._robust_line(t, d, w, 1.0)
    assert abs(direct - (v_all - v)) < 1e-6


def test_mc_samples_equal_full_solutions():
    """A run's sample row (no Solution built) and its vectorised orbit are those of the full
    Solution of the run."""
    ev = exact_event(offsets={"B": 0.3, "C": -0.2}, gravity=True, noise_arcsec=10.0,
                    rng=np.random.default_rng(2))
    opts = pl.resolve_options({}, mc.MC_DEFAULTS)
    ctx = pl.Context.create(ev, opts)
    nominal = mc.fit_event(ctx, "los")
    sigma = mc._station_sigmas(nominal)
    seqs = np.random.SeedSequence(5).spawn(4)
    runs = mc._run_batch(nominal, sigma, seqs, np.arange(4), True, np.inf)
    rows = [r.sample for r in runs]
    mc._attach_orbits(nominal, rows)
    for r, row in zip(runs, rows):
        full = mc._sample_of_solution(mc._run_solution(nominal, r))
        for k, v in full.items():
            if isinstance(v, dict):
                assert v == pytest.approx(row[k], abs=1e-12)
            else:
                assert np.allclose(row[k], v, rtol=1e-12, atol=1e-12, equal_nan=True), k
