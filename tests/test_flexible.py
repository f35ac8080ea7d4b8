"""The flexible-kinematics likelihood ``flexible`` (issue 14 part 3): the monotone spline law
against quadrature, its parametrisation (lag RMS, mean speed), the shared MPF kernel, the
gravity drop's tolerance, the pointwise log-likelihood of every event model, noise-free
recovery (constant speed, deceleration, clock offsets, a same-site camera pair) and a small
coverage check."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
from scipy.integrate import quad

import bayesmeteor as bm
from bayesmeteor.errors import ValidationError
from bayesmeteor.inference import sample as bayes
from bayesmeteor.inference.likelihoods import check_model
from bayesmeteor.inference.likelihoods.base import LOS_2D, POINTWISE_VAR
from bayesmeteor.inference.likelihoods.noise import gaussian_loglike
from bayesmeteor.models.kinematics import spline_lag, spline_model
from bayesmeteor.results.orbit import compute_orbit

from .exact import exact_event, radiant_error_deg

OFFS = {"B": 0.3, "C": -0.2}
FAST = {"max_steps": 600, "check_every": 100}


def _quiet(fn, *a, **k):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return fn(*a, **k)


@pytest.fixture(scope="module")
def noisy():
    return exact_event(offsets=OFFS, gravity=True, decel=1500.0, noise_arcsec=10.0,
                       rng=np.random.default_rng(3))


@pytest.fixture(scope="module")
def models(noisy):
    out = {name: _quiet(bayes.build_model, noisy, name)
           for name in ("ip", "los", "mpf-const", "mpf-exp")}
    out["mpf-linear"] = _quiet(bayes.build_model, noisy, "mpf-linear")
    out["flexible"] = _quiet(bayes.build_model, noisy, "flexible", point=out["mpf-linear"].point)
    return out


def _draws(m, n=6, scale=3.0, seed=0):
    rng = np.random.default_rng(seed)
    sd = np.sqrt(np.diag(m.initial_covariance()))
    x = m.initial_point() + scale * rng.standard_normal((n, m.ndim)) * sd
    nsig = len(m.station_ids)
    x[:, -nsig:] = np.abs(x[:, -nsig:])
    if "lag" in m.param_names:
        i = m.param_names.index("lag")
        x[:, i] = np.abs(x[:, i])
    return x


# --------------------------------------------------------------------------- the spline law

def test_spline_lag_is_the_double_integral_of_the_deceleration():
    """D(t) = int (t - u) a(u) du and A(t) = int a of the piecewise-linear a >= 0 (zero before
    the first knot, constant after the last), by adaptive quadrature."""
    rng = np.random.default_rng(1)
    K, t0, h = 5, -0.1, 0.25
    knots = t0 + h * np.arange(K)
    for _ in range(3):
        a = rng.uniform(0.0, 3000.0, K)
        p = np.concatenate([[30e3, t0, h], a])

        def acc(u, a=a):
            return 0.0 if u < t0 else float(np.interp(u, knots, a))

        for t in (-0.3, 0.05, 0.6, 1.0, 1.4):
            D, A = spline_lag(t, p)
            lo = min(t0, t)
            wantD = quad(lambda u, t=t: (t - u) * acc(u), lo, t, points=list(knots),
                         limit=200, epsabs=1e-12)[0] if t > t0 else 0.0
            wantA = quad(acc, lo, t, points=list(knots), limit=200,
                         epsabs=1e-12)[0] if t > t0 else 0.0
            assert D == pytest.approx(wantD, rel=1e-10, abs=1e-10)
            assert A == pytest.approx(wantA, rel=1e-10, abs=1e-10)
        law = spline_model(K)
        t = np.linspace(-0.2, 1.3, 31)
        L, V = law.length(t, p), law.speed(t, p)
        assert np.all(np.diff(V) <= 1e-9) and np.all(np.diff(L) > 0)    # monotone
        J = law.jac_length(t, p)
        for k in range(K):
            dp = np.zeros_like(p)
            dp[3 + k] = 1.0
            fd = (law.length(t, p + dp) - law.length(t, p - dp)) / 2.0
            np.testing.assert_allclose(J[:, 3 + k], fd, rtol=1e-9, atol=1e-9)
    with pytest.raises(ValidationError, match="2 knots"):
        spline_model(1)


def test_integrated_drop_of_the_spline_law_matches_quadrature():
    """SPLINE_CHEB_TOL (the spline's lag is only piecewise smooth): the integrated gravity
    drop stays within 1e-7 of its defining integral (a micrometre of a 10 m drop)."""
    from bayesmeteor.models.mpf import GRAVITY_INTEGRATED, drop_factors
    from bayesmeteor.models.mpf_drop import (
        _CH_CHEB,
        _CH_MONO,
        _CH_NODES,
        _CHEB_DEGREES,
        _drop_setup,
    )

    gm = 3.986004418e14
    rng = np.random.default_rng(4)
    K = 5
    law = spline_model(K)
    for case in range(4):
        el = np.radians(rng.uniform(15.0, 80.0))
        P = np.array([0.0, 0.0, 6.371e6 + rng.uniform(80e3, 110e3)])
        R = np.array([np.cos(el), 0.0, np.sin(el)])
        v, dur = rng.uniform(15e3, 70e3), rng.uniform(0.5, 2.0)
        a = rng.uniform(0.0, 0.3 * v / dur, K)
        if case == 3:   # a Winchcombe-like fireball: 8 s, 14 km/s, up to 4 km/s^2 at the end
            v, dur, a = 14e3, 8.0, np.array([1.0, 3.0, 440.0, 3000.0, 3900.0])
        kin = np.concatenate([[v, -0.1 * dur, 1.1 * dur / (K - 1)], a])
        tau = np.linspace(-0.1 * dur, dur, 7)
        phys = np.concatenate([P, R, kin, np.zeros(3)])
        G, _ = drop_factors(phys, law.model_id, law.n_params, tau, gm, GRAVITY_INTEGRATED, True)
        knots = list(kin[1] + kin[2] * np.arange(K))

        def h(t, P=P, R=R, kin=kin):
            return np.linalg.norm(P - R * float(law.length(t, kin))) ** -3

        for k in range(tau.size):
            if tau[k] == 0.0:
                continue
            pts = [x for x in knots if min(0, tau[k]) < x < max(0, tau[k])] or None
            g = quad(lambda t, tk=tau[k]: (tk - t) * h(t), 0.0, tau[k], epsabs=0,
                     epsrel=1e-13, limit=200, points=pts)[0]
            assert G[k] == pytest.approx(gm * g, rel=1e-7)
        # the Chebyshev form applies (not the 16-point quadrature per point, 14x the cost)
        cf = _drop_setup(P, R, kin, law.model_id, tau[0], tau[-1], GRAVITY_INTEGRATED,
                         _CH_NODES, _CH_CHEB, _CH_MONO, _CHEB_DEGREES)
        assert cf.size > 0


# --------------------------------------------------------------------------- the likelihood

def test_parametrisation_mean_speed_and_lag_rms(models):
    """Over the observed model times the path is the line (position, v_mean) minus a residual
    whose RMS is the ``lag`` parameter (phys_of_theta, spline_decelerations)."""
    m = models["flexible"]
    il, iv = m.param_names.index("lag"), m.param_names.index("v_mean")
    tau = m.t - m.t_ref
    for th in _draws(m, n=4, scale=2.0, seed=5):
        th0 = th.copy()
        th0[il] = 0.0
        p0, p1 = m.phys(th0), m.phys(th)
        np.testing.assert_allclose(p0[3:6], p1[3:6], rtol=0, atol=1e-15)   # same direction
        kin = p1[6:6 + m.n_kin]
        assert np.all(kin[3:] >= 0.0)                                        # monotone
        shift = float((p0[:3] - p1[:3]) @ p1[3:6])                        # along the motion
        s = shift + kin[0] * tau - np.array([spline_lag(float(t), kin)[0] for t in tau])
        A = np.column_stack([np.ones_like(tau), tau])
        c = np.linalg.lstsq(A, s, rcond=None)[0]
        assert c[1] == pytest.approx(th[iv], rel=1e-10)
        assert c[0] == pytest.approx(0.0, abs=1e-6)
        assert np.sqrt(np.mean((s - A @ c) ** 2)) == pytest.approx(th[il], rel=1e-9)


def test_loglike_is_the_shared_kernel_plus_noise(models):
    m = models["flexible"]
    for th in _draws(m, n=4):
        res = m.data.residuals(m.phys(th))
        want = gaussian_loglike(np.ascontiguousarray(res), m.station, m.sigmas(th), m.scale)
        assert m.log_likelihood(th) == pytest.approx(want, rel=1e-11)


def test_contract_support_and_batch(models):
    from bayesmeteor.inference.likelihoods import LogPosterior
    from bayesmeteor.inference.sampling.batch import batch_log_posterior

    m = models["flexible"]
    pri = m.default_priors()
    check_model(m, pri)
    x0 = m.initial_point()
    assert math.isfinite(m.log_likelihood(x0)) and math.isfinite(pri.log_prob(x0))
    bad = x0.copy()
    bad[-1] = -bad[-1]
    assert m.log_likelihood(bad) == -math.inf
    assert m.log_likelihood(np.full(m.ndim, np.nan)) == -math.inf
    np.linalg.cholesky(m.initial_covariance())
    th = _draws(m, n=7)
    np.testing.assert_array_equal(m.log_likelihood_many(th),
                                  [m.log_likelihood(t) for t in th])
    post = LogPosterior(m, pri)
    batch = batch_log_posterior(post)
    assert batch.compiled is not None and batch(th) == [post(t) for t in th]
    names = m.param_names
    assert names[5:7] == ("v_mean", "lag") and names[7:7 + m.n_knots - 1] == tuple(
        f"e_{k}" for k in range(1, m.n_knots))
    assert pri["e_1"].log_prob(np.array(0.0)) == pytest.approx(-0.5 * math.log(2 * math.pi))


def test_bad_options(noisy, models):
    p = models["mpf-linear"].point
    for kw, word in (({"n_knots": 1}, "n_knots"), ({"n_knots": 2.5}, "n_knots"),
                     ({"smoothness": -1.0}, "smoothness"), ({"knots": 4}, "option")):
        with pytest.raises(ValidationError, match=word):
            bayes.build_model(noisy, "flexible", point=p, **kw)
    with pytest.raises(ValidationError, match="mpf-linear"):
        bayes.build_model(noisy, "flexible", point=models["mpf-const"].point)


@pytest.mark.parametrize("name", ["ip", "los", "mpf-const", "mpf-linear", "mpf-exp",
                                  "flexible"])
def test_pointwise_loglike_sums_to_the_loglike(models, name):
    m = models[name]
    th = _draws(m, n=5)
    th[0, -1] = -1.0                                      # outside the support
    pw = m.log_likelihood_pointwise(th)
    assert list(pw) == [POINTWISE_VAR]
    v = pw[POINTWISE_VAR]
    assert v.shape == (5, m.t.size)
    assert np.all(v[0] == -np.inf)
    np.testing.assert_allclose(v[1:].sum(axis=1), m.log_likelihood_many(th[1:]), rtol=1e-11)
    pts = m.pointwise_coords()["point"]
    assert len(pts) == m.t.size and len(set(pts)) == m.t.size
    assert m.pointwise_data == (LOS_2D if name not in ("ip", "los") else f"{name}-1d")


def test_pointwise_student_t(noisy, models):
    m = _quiet(bayes.build_model, noisy, "flexible", point=models["mpf-linear"].point,
               noise="student_t", nu=3.0)
    th = _draws(m, n=3)
    np.testing.assert_allclose(m.log_likelihood_pointwise(th)[POINTWISE_VAR].sum(axis=1),
                               m.log_likelihood_many(th), rtol=1e-11)


# --------------------------------------------------------------------------- posteriors

def _angle_deg(post, R):
    ra, dec = np.radians(post["ra_app"].values.ravel()), np.radians(post["dec_app"].values.ravel())
    u = np.stack([np.cos(dec) * np.cos(ra), np.cos(dec) * np.sin(ra), np.sin(dec)], -1)
    return np.degrees(np.arccos(np.clip(u @ R, -1, 1)))


@pytest.mark.parametrize("decel", [0.0, 2000.0])
def test_noise_free_concentrates_on_truth(decel):
    """A noise-free event with clock offsets, constant speed or a constant deceleration (the
    spline represents it exactly): radiant, offsets, speed and deceleration of the truth."""
    ev = exact_event(offsets=OFFS, gravity=True, decel=decel)
    dt, m = _quiet(bayes.sample, ev, "flexible", seed=3, return_model=True, **FAST)
    post = dt["posterior"]
    assert np.median(_angle_deg(post, ev.truth["radiant_gcrs"])) < 1e-6
    for sid, v in OFFS.items():
        assert abs(float(post[f"dt_{sid}"].median()) - v) < 1e-6
    assert abs(float(post["v_init"].median()) - 30.0) < 1e-4
    a = np.median(post["decel"].values.reshape(-1, m.n_knots), axis=0)
    np.testing.assert_allclose(a, decel, rtol=0, atol=0.05 if decel else 1e-3)
    assert post["decel"].attrs["units"] == "m/s^2"
    assert dt["log_likelihood"][POINTWISE_VAR].dims == ("chain", "draw", "point")


def test_same_site_pair_and_bayes_solver():
    """Two cameras 40 m apart on their own clocks plus one elsewhere (tests/test_sites.py),
    noise-free, through the ``bayes-flexible`` solver."""
    sites = (("A", 43.20, -81.30, 300.0), ("A2", 43.20036, -81.30, 302.0),
             ("B", 43.25, -80.07, 250.0))
    offs = {"A2": 0.4, "B": -0.7}
    ev = exact_event(stations=sites, offsets=offs, windows=[(0.0, 0.9), (0.3, 1.0),
                                                            (0.1, 1.0)], gravity=True,
                     decel=1000.0)
    sol = _quiet(bm.solve, ev, "bayes-flexible", seed=2, **FAST)
    assert sol.method == "bayes-flexible"
    assert radiant_error_deg(sol, ev) < 1e-6
    post = sol.extra["posterior"]["posterior"]
    assert abs(float(post["dt_A2"].median()) - 0.4) < 1e-6
    assert abs(float(post["dt_B"].median()) + 0.7) < 1e-6
    assert sol.uncertainty["vg_km_s"]["sigma"] < 1e-3


@pytest.mark.slow
def test_coverage_small():
    """Small calibration check: over 24 noisy decelerating events the truth falls in the 68 %
    region of the geocentric radiant and in the 68 % interval of V_g about as often as it
    should (binomial 3 sigma)."""
    hits_r, hits_v = [], []
    for k in range(24):
        ev = exact_event(offsets=OFFS, gravity=True, noise_arcsec=20.0, decel=800.0 + 50 * k,
                         azimuth_deg=30.0 + 11.0 * k, rng=np.random.default_rng(200 + k))
        dt = _quiet(bayes.sample, ev, "flexible", seed=k, max_steps=3000)
        s = bayes.posterior_summary(dt)
        t = ev.truth
        o = compute_orbit(ev.reference_utc, t["begin_gcrs_m"], t["radiant_gcrs"],
                          t["v_init_m_s"])
        c = np.asarray(s["covariance"]["matrix"])[:2, :2]
        ra0, dec0 = s["covariance"]["center"][:2]
        d = np.array([((o.ra_geo_deg - ra0 + 180) % 360 - 180) * math.cos(math.radians(dec0)),
                      o.dec_geo_deg - dec0])
        hits_r.append(d @ np.linalg.solve(c, d) < 2.279)   # chi2(2) 68 %
        lo, hi = np.quantile(dt["posterior"]["vg"].values, [0.16, 0.84])
        hits_v.append(lo <= o.vg_m_s / 1e3 <= hi)
    sd = 3 * math.sqrt(0.68 * 0.32 / 24)
    assert abs(np.mean(hits_r) - 0.68) < sd
    assert abs(np.mean(hits_v) - 0.68) < sd
