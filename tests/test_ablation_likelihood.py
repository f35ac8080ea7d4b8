"""The physical ablation likelihood (``model="ablation"``) and its single-body kernel: the
adaptive integration against SciPy, the line equations against the simulator's rates, the
simulator's optional adaptive integrator against its RK4, the height sphere against geodetic
heights, exact-data recovery of v_inf and the radiant, the model contract, options, priors,
the registry, the simulator's ablation variants. Coverage on noisy events is a benchmark
(benchmarks/bench_ablation_likelihood.py), not a test."""

from __future__ import annotations

import dataclasses
import math
import warnings

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import bayesmeteor as bm
from bayesmeteor.errors import ValidationError
from bayesmeteor.inference.likelihoods import ablation_kernel as K
from bayesmeteor.inference.likelihoods import check_model
from bayesmeteor.inference.likelihoods.ablation import AblationModel, height_sphere
from bayesmeteor.inference.priors import Uniform
from bayesmeteor.methods import available_methods, available_models
from bayesmeteor.models import single_body as sb
from bayesmeteor.models.ablation import (
    AblationSettings,
    MeteoroidParams,
    _param_vector,
    _rates,
    heat_of_ablation_from_sigma,
    simulate_ablation,
)
from bayesmeteor.models.ablation_variants import AblationVariant
from bayesmeteor.models.atmosphere import AtmosphereTable, default_atmosphere
from bayesmeteor.observations import frames
from bayesmeteor.simulate.api import make_context, simulate_one
from bayesmeteor.simulate.context import SimulationOptions

GM = 3.986004418e14
SIGMA_LAW = AblationVariant(settings=(("ablation", "sigma"), ("integrator", "dopri5")))


def _line_q(B=0.2, sigma=0.1e-6, h_onset_lnrho=-60.0, h_P=100e3, z_deg=40.0, N=6388e3):
    """q of a line through a point h_P above a sphere (centre 0, radius N), zenith z."""
    P = np.array([N + h_P, 0.0, 0.0])
    z = math.radians(z_deg)
    R = np.array([math.cos(z), math.sin(z), 0.0])
    return np.array([P @ P, P @ R, N, P @ P, P @ R, GM, B, sigma, h_onset_lnrho]), P, R


@pytest.fixture(scope="module")
def atm():
    return default_atmosphere()


@pytest.fixture(scope="module")
def camo_event():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return simulate_one("camo", "DRA", seed=1, index=0)


@pytest.fixture(scope="module")
def camo_model(camo_event):
    return AblationModel(camo_event)


# --------------------------------------------------------------------------- the kernel


def test_line_integration_matches_scipy(atm):
    """Adaptive Dormand-Prince steps with their dense output against DOP853 at 1e-13."""
    q, _, _ = _line_q(B=0.3, sigma=0.2e-6, h_onset_lnrho=math.log(3e-7))
    y0 = np.array([0.0, 24e3, 0.0])
    tab, n, st, tau_top, y_top = sb.integrate_line(y0, q, atm.h0, atm.dh, atm.coeffs, 180e3,
                                                   -0.4, 0.4, 0.02, sb.LINE_ATOL, 0.0, 500,
                                                   1000.0)
    assert st == 0 and 10 < n < 200
    assert sb.line_height(y_top[0], q) == pytest.approx(180e3, abs=1e-6)

    def f(t, y):
        return list(sb.line_rates(y[0], y[1], y[2], q, atm.h0, atm.dh, atm.coeffs))

    back = solve_ivp(f, (0.0, tau_top), y0, method="DOP853", rtol=1e-13, atol=1e-10,
                     dense_output=True)
    fwd = solve_ivp(f, (0.0, 0.4), y0, method="DOP853", rtol=1e-13, atol=1e-10,
                    dense_output=True)
    assert np.all(np.abs(y_top - back.y[:, -1]) < [1e-3, 1e-3, 1e-6]), y_top - back.y[:, -1]
    out = np.empty(3)
    for tau in np.linspace(-0.4, 0.4, 81):
        assert sb.eval_line(tab, n, tau, out)
        ref = (back if tau < 0 else fwd).sol(tau)
        assert np.all(np.abs(out - ref) < [2e-5, 2e-4, 1e-7]), (tau, out - ref)
    assert not sb.eval_line(tab, n, 0.5, out)        # outside the integrated interval


def test_line_equations_are_the_simulators_sigma_law(atm):
    """Drag, mass loss and luminosity of the line equations equal models.ablation's rates in
    constant-sigma mode at the same state (onset far above: sigma_eff = sigma)."""
    pm = MeteoroidParams(mass=2e-5, density=900.0, v_inf=30e3, zenith_angle=0.6,
                         q=heat_of_ablation_from_sigma(0.08), shape_factor=1.3,
                         drag_coeff=0.9)
    p = _param_vector(pm, AblationSettings(ablation="sigma"))
    B = pm.drag_coeff * pm.shape_factor * pm.density ** (-2 / 3) * pm.mass ** (-1 / 3)
    sigma = pm.heat_transfer_coeff / (2 * pm.q * pm.drag_coeff)
    q, _, _ = _line_q(B=B, sigma=sigma, h_onset_lnrho=-80.0, h_P=95e3)
    v = 29.5e3
    r = _rates(95e3, v * math.sin(0.6), -v * math.cos(0.6), pm.mass, 300.0, p, atm.h0, atm.dh,
               atm.coeffs)
    a_d, mloss = r[6], r[7]
    dL, dv, dlnmu = sb.line_rates(0.0, v, 0.0, q, atm.h0, atm.dh, atm.coeffs)
    gal = GM * q[4] / q[3] ** 1.5
    assert dv - gal == pytest.approx(-a_d, rel=1e-12)
    assert dlnmu == pytest.approx(-mloss / pm.mass, rel=1e-12)
    lum = pm.lum_eff * (0.5 * mloss * v * v + pm.mass * v * a_d)
    lnI = sb.line_log_luminosity(0.0, v, 0.0, q, atm.h0, atm.dh, atm.coeffs)
    assert math.log(lum) == pytest.approx(lnI + math.log(pm.lum_eff * pm.mass), abs=1e-12)


def test_ablation_onset_fractions(atm):
    """sigma_eff / sigma = 1 / (1 + (rho_on / rho_a)^2): 12 %, 50 %, 88 % at rho_on / e,
    rho_on, e rho_on (the documented onset)."""
    h = 100e3
    lr = float(atm.log_density(h))
    for shift, frac in ((1.0, 1 / (1 + math.e ** 2)), (0.0, 0.5), (-1.0, 1 / (1 + math.e ** -2))):
        q, _, _ = _line_q(B=0.2, sigma=1e-7, h_onset_lnrho=lr + shift, h_P=h)
        _, _, dlnmu = sb.line_rates(0.0, 3e4, 0.0, q, atm.h0, atm.dh, atm.coeffs)
        q[8] = -200.0
        _, _, full = sb.line_rates(0.0, 3e4, 0.0, q, atm.h0, atm.dh, atm.coeffs)
        assert dlnmu / full == pytest.approx(frac, rel=1e-9)
    assert frac == pytest.approx(0.88, abs=0.005)


@pytest.mark.parametrize("mode", ["langmuir", "sigma"])
def test_simulator_adaptive_integrator_matches_rk4(mode):
    """AblationSettings(integrator="dopri5") (the likelihood's Dormand-Prince scheme on the
    simulator's equations) reproduces the fixed-step RK4 rows."""
    pm = MeteoroidParams(mass=1e-5, density=2000.0, v_inf=35e3, zenith_angle=math.radians(45),
                         q=heat_of_ablation_from_sigma(0.042))
    a = simulate_ablation(pm, settings=AblationSettings(ablation=mode))
    b = simulate_ablation(pm, settings=AblationSettings(ablation=mode, integrator="dopri5"))
    assert a.termination == b.termination and abs(len(a) - len(b)) <= 1
    # compare while 1 % of the mass is left: at the very end the deceleration of the
    # constant-sigma body diverges and the fixed 1 ms RK4 step is the less accurate one
    n = int(np.flatnonzero(a.mass >= 0.01 * pm.mass)[-1])
    assert np.max(np.abs(a.height[:n] - b.height[:n])) < 1e-4
    assert np.max(np.abs(a.length[:n] - b.length[:n])) < 1e-4
    assert np.max(np.abs(a.speed[:n] - b.speed[:n])) < 1e-3
    ok = np.isfinite(a.abs_mag[:n]) & np.isfinite(b.abs_mag[:n])
    assert np.max(np.abs(a.abs_mag[:n][ok] - b.abs_mag[:n][ok])) < 1e-4
    assert b.n_substeps < len(b) / 2          # far fewer steps than output rows


def test_integrator_setting_is_validated():
    with pytest.raises(ValidationError, match="integrator"):
        AblationSettings(integrator="euler")


def test_height_sphere_is_geodetic(camo_event):
    """Heights from the sphere on the polar axis: exact at the anchor, within 1 m 30 km away
    along the track and within 5 m 100 km away."""
    eo = camo_event.earth
    X = eo.itrs_to_gcrs(frames.geodetic_to_itrs(43.3, -81.0, 100e3), 0.0)
    C, N = height_sphere(camo_event, X, 0.0)
    for d_km, tol in ((0.0, 1e-6), (30.0, 1.0), (100.0, 5.0)):
        for az in (0.0, 90.0):
            east = np.cross([0, 0, 1.0], X)
            east /= np.linalg.norm(east)
            north = np.cross(X / np.linalg.norm(X), east)
            u = math.cos(math.radians(az)) * north + math.sin(math.radians(az)) * east
            Y = X + d_km * 1e3 * u
            h_geo = frames.itrs_to_geodetic(eo.gcrs_to_itrs(Y, 0.0))[2]
            assert abs(np.linalg.norm(Y - C) - N - h_geo) < tol


# --------------------------------------------------------------------------- the likelihood


def test_registered():
    assert "ablation" in available_models(events_only=True)
    assert "bayes-ablation" in available_methods()


def test_contract_and_parameters(camo_model):
    m = camo_model
    check_model(m, m.default_priors())
    assert m.param_names[:12] == ("xi", "eta", "x", "y", "z", "v_mid", "ln_m", "ln_rho",
                                  "ln_gamma_a", "ln_sigma_ref", "h_onset", "ln_tau")
    assert m.param_names[-2:] == ("sigma_tavis", "sigma_elgin")
    assert m.has_mags and m.mag_mode == 1
    x = m.initial_point()
    ll = m.log_likelihood(x)
    assert math.isfinite(ll)
    # the support: v_inf above 73 km/s or a speed below the ODE's floor is -inf
    bad = x.copy()
    bad[5] = 80e3
    assert m.log_likelihood(bad) == -math.inf
    bad[5] = 500.0
    assert m.log_likelihood(bad) == -math.inf


def test_derived_quantities(camo_model, camo_event):
    m = camo_model
    x = m.initial_point()
    d = m.derived(np.vstack([x, x]))
    for k in ("ra_g", "dec_g", "vg", "v_init", "v_inf", "m0", "rho", "sigma", "lum_eff",
              "dv_before_first_point", "a", "e"):
        assert d[k].shape == (2,) and np.all(np.isfinite(d[k])), k
        assert k in m.derived_units
    tr = camo_event.truth
    # noisy data, but the point is the start fit: within a few posterior sigmas
    assert abs(d["vg"][0] - tr["vg_km_s"]) < 0.03
    assert abs(d["v_inf"][0] - tr["v_top_km_s"]) < 0.03
    assert d["v_inf"][0] > d["v_init"][0]
    assert d["dv_before_first_point"][0] == pytest.approx(
        tr["v_init_two_body_km_s"] - tr["v_init_km_s"], abs=0.02)
    # V_g from energy conservation from h_top (180 km, where v_inf is defined)
    # sigma = sigma_ref (1 + (rho_on / rho_ref)^2) >= sigma_ref, the reference on or near the
    # track (where the Laplace variance of ln_sigma_ref is smallest)
    atm = m.atmosphere
    rho_ref, rho_on = atm.density(m.h_sigma_ref), atm.density(x[10])
    assert d["sigma"][0] == pytest.approx(math.exp(x[9]) * 1e6 * (1 + (rho_on / rho_ref) ** 2),
                                          rel=1e-3)
    assert m.point.end["height_m"] - 10e3 <= m.h_sigma_ref <= m.h_begin + 10e3
    assert m.metadata()["sigma_reference_height_m"] == m.h_sigma_ref
    assert d["rho"][0] == pytest.approx(math.exp(x[7]))


def test_exact_data_recovery():
    """Noise-free data simulated with the constant-sigma law on the same adaptive kernel (and
    the simulator's atmosphere table): v_inf and V_g to < 1 m/s, the radiant to 1e-5 deg. The
    law ablates from 180 km, which the track cannot tell: the onset prior is put there."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ev = simulate_one("camo", "GEM", seed=1, index=1, noise=False, ablation_model=SIGMA_LAW)
    ctx = make_context("camo", "GEM", SimulationOptions(noise=False, ablation_model=SIGMA_LAW))
    m = AblationModel(ev, atmosphere=ctx.atmosphere(ev.reference_utc), onset_m=190e3,
                      onset_sd_m=1.0)
    x = m.initial_point()
    res = m.core_residuals(x[:len(m._core_names)])
    assert np.sqrt(np.mean(res ** 2)) < 1e-3 * math.pi / 180 / 3600      # < 1 mas
    d = m.derived(x[None, :])
    tr = ev.truth
    assert abs(d["v_inf"][0] - tr["v_top_km_s"]) < 1e-3
    assert abs(d["vg"][0] - tr["vg_km_s"]) < 1e-3
    assert abs(d["dv_before_first_point"][0]
               - (tr["v_init_two_body_km_s"] - tr["v_init_km_s"])) < 1e-3
    ra, dec = tr["radiant_geocentric"]["ra_deg"], tr["radiant_geocentric"]["dec_deg"]
    sep = np.degrees(frames.angle_between(frames.radec_to_unit(ra, dec),
                                          frames.radec_to_unit(d["ra_g"][0], d["dec_g"][0])))
    assert sep < 1e-5


def test_heat_balance_data_recovery():
    """Noise-free data of the simulator's own physics (Knudsen-Langmuir ablation with the heat
    balance, not the likelihood's onset law), with its true clock as the reference: v_inf and
    the speed lost before the first point to < 3 m/s (of 77 m/s)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ev = simulate_one("camo", "DRA", seed=2, index=1, noise=False)
        m = AblationModel(ev, solver_options={"reference_station": "tavis"})
    d = m.derived(m.initial_point()[None, :])
    tr = ev.truth
    dv_true = tr["v_init_two_body_km_s"] - tr["v_init_km_s"]
    assert dv_true > 0.05
    assert abs(d["v_inf"][0] - tr["v_top_km_s"]) < 3e-3
    assert abs(d["dv_before_first_point"][0] - dv_true) < 3e-3


def test_angles_only_and_white_magnitudes(camo_event):
    m0 = AblationModel(camo_event, magnitudes="none")
    assert "ln_tau" not in m0.param_names and not m0.has_mags
    assert math.isfinite(m0.log_likelihood(m0.initial_point()))
    assert "lum_eff" not in m0.derived(m0.initial_point()[None, :])
    mw = AblationModel(camo_event, magnitude_noise="white")
    assert mw.param_names[-2:] == ("sigma_mag_tavis", "sigma_mag_elgin")
    assert math.isfinite(mw.log_likelihood(mw.initial_point()))
    mt = AblationModel(camo_event, noise="student_t")
    assert math.isfinite(mt.log_likelihood(mt.initial_point()))


@pytest.mark.parametrize("kw, word", [({"magnitudes": "flux"}, "magnitudes"),
                                      ({"magnitude_noise": "gp"}, "magnitude_noise"),
                                      ({"rtol": -1.0}, "rtol"),
                                      ({"h_top_m": -5.0}, "h_top_m"),
                                      ({"p0m_w": {"nowhere": 840.0}}, "p0m_w"),
                                      ({"v_bounds": (5e4, 2e4)}, "v_bounds"),
                                      ({"atmosphere": "moon"}, "atmosphere"),
                                      ({"max_toffset": 1.0}, "unknown")])
def test_bad_options_raise(camo_event, camo_model, kw, word):
    with pytest.raises(ValidationError, match=word):
        AblationModel(camo_event, point=camo_model.point, **kw)


def test_undetermined_begin_height_is_a_clear_error(camo_event, camo_model):
    """A point solution that begins outside the onset's support (a degenerate geometry: an
    all-sky pair at 0.1 deg of convergence put an mpf-linear begin at 35 km) is refused with
    the event, the height and the way out; an explicit onset_m outside it too."""
    pt = camo_model.point
    bad = dataclasses.replace(pt, begin={**pt.begin, "height_m": 35.2e3})
    with pytest.raises(ValidationError, match=r"begins at 35\.2 km, outside the onset's "
                                              r"60-200 km: the trajectory is not determined"):
        AblationModel(camo_event, point=bad)
    with pytest.raises(ValidationError, match="onset_m = 250000.0 m must be within 60-200 km"):
        AblationModel(camo_event, point=pt, onset_m=250e3)


def test_priors_documented_and_overridable(camo_event, camo_model):
    pri = camo_model.default_priors()
    assert tuple(pri.param_names) == camo_model.param_names
    assert pri["ln_rho"].support == pytest.approx((math.log(100.0), math.log(8000.0)))
    assert pri["h_onset"].mu == pytest.approx(camo_model.h_begin)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        dt = bm.sample(camo_event, "ablation", seed=3, max_steps=200, check_every=100,
                       point=camo_model.point,
                       priors={"ln_rho": Uniform(math.log(2000.0), math.log(3000.0))})
    rho = dt["posterior"]["rho"].values
    assert np.all((rho >= 2000.0) & (rho <= 3000.0))
    for k in ("v_inf", "m0", "sigma", "dv_before_first_point", "vg", "ra_g"):
        assert np.isfinite(dt["posterior"][k].values).mean() > 0.99, k
        assert dt["posterior"][k].attrs["units"] == camo_model.derived_units[k]


def test_bayes_ablation_solution_is_the_ablation_estimate(camo_event, camo_model):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        sol = bm.solve(camo_event, "bayes-ablation", seed=1, max_steps=200, check_every=100)
    assert sol.method == "bayes-ablation" and sol.velocity_method == "ablation"
    post = sol.extra["posterior"]["posterior"]
    assert sol.orbit.vg_m_s / 1e3 == pytest.approx(float(np.median(post["vg"].values)),
                                                   abs=0.01)
    assert sol.v_init_m_s / 1e3 == pytest.approx(float(np.median(post["v_init"].values)),
                                                 abs=1e-3)
    assert set(sol.extra["ablation"]) == {"v_inf", "m0", "rho", "sigma",
                                          "dv_before_first_point"}
    assert sol.to_dict()["vg_km_s"] == pytest.approx(sol.orbit.vg_m_s / 1e3)


def test_kernel_residuals_are_the_loglike(camo_model):
    """The packed log-likelihood is the Gaussian sum of ablation_residuals' angles plus the
    energy term (checked against a NumPy evaluation)."""
    m = camo_model
    x = m.initial_point()
    res, mres = m.all_residuals(x[:len(m._core_names)])
    sig = m.sigmas(x)
    s = sig[m.station] * m.scale
    ll_ang = float(np.sum(-2 * np.log(s) - np.log(2 * np.pi)
                          - 0.5 * np.sum(res ** 2, axis=1) / s ** 2))
    e = m.energy_ratios(mres)
    M = e.size
    C = m.energy_sigma ** 2 * np.ones((M, M)) + m.energy_station_sigma ** 2 * np.eye(M)
    ll_e = float(-0.5 * e @ np.linalg.solve(C, e) - 0.5 * np.linalg.slogdet(C)[1]
                 - 0.5 * M * np.log(2 * np.pi))
    fine = K.ablation_loglike_packed(np.ascontiguousarray(x), *m._packed_fine)
    assert fine == pytest.approx(ll_ang + ll_e, rel=1e-10)
    # the sampler's likelihood integrates with looser tolerances: a tiny difference
    assert abs(m.log_likelihood(x) - fine) < 0.05
    assert K.N_PHYS == 11


def test_sampling_tolerances_follow_the_noise(camo_model):
    """The sampler's length tolerance is 1e-3 of the smallest station noise in metres (at least
    1e-4 m), 0.1 m/s above the first point; over draws of the Laplace start its log-likelihood
    stays within 0.01 of a 1e4 times tighter integration, and so do the derived speeds (m/s)."""
    m = camo_model
    a = m.sampling_atol()
    rng_m = np.linalg.norm(m.data.itrs - m._anchor_itrs, axis=1)
    assert a[0] == pytest.approx(max(1e-4, 1e-3 * float(np.min(m.sigma_nominal * rng_m))))
    assert a[4] == 0.1 and a[3] >= a[0]
    X = np.random.default_rng(3).multivariate_normal(m.initial_point(), m.initial_covariance(),
                                                     40)
    ref = m._pack_with(sb.LINE_ATOL * 0.01)
    ll = np.array([m.log_likelihood(t) for t in X])
    ll_ref = np.array([K.ablation_loglike_packed(np.ascontiguousarray(t), *ref) for t in X])
    ok = np.isfinite(ll_ref)
    assert ok.sum() >= 30 and np.array_equal(np.isfinite(ll), ok)
    assert np.max(np.abs(ll[ok] - ll_ref[ok])) < 0.01
    d = m.derived(X[ok])
    packed, m._packed = m._packed, ref
    try:
        d_ref = m.derived(X[ok])
    finally:
        m._packed = packed
    assert np.max(np.abs(d["vg"] - d_ref["vg"])) < 1e-3          # km/s
    assert np.max(np.abs(d["v_inf"] - d_ref["v_inf"])) < 1e-3


def test_derived_of_repeated_rows(camo_model):
    """A chain repeats rejected positions: derived() computes each distinct row once and gives
    every row the values it would get alone (the orbit epoch is fixed, so a draw's values do
    not depend on the batch)."""
    m = camo_model
    x = m.initial_point()
    X = np.random.default_rng(5).multivariate_normal(x, m.initial_covariance(), 3)
    rows = X[[0, 1, 1, 2, 0, 0]]
    d = m.derived(rows)
    for k, r in enumerate(rows):
        one = m.derived(r[None, :])
        for name in ("vg", "ra_g", "v_inf", "m0", "sigma"):
            assert d[name][k] == pytest.approx(one[name][0], rel=1e-12, abs=1e-12), name
    assert m.derived_per_draw


def test_initial_walkers_screen_far_starts():
    """init_max_drop: no walker starts more than max_drop below the mean's log-probability
    (a narrow, curved posterior's Gaussian start), while by default any finite one is kept."""
    from bayesmeteor.inference.sampling import initial_walkers

    def lp(x):                      # a banana: the Gaussian start puts walkers off the ridge
        return -0.5 * x[0] ** 2 - 0.5 * ((x[1] - x[0] ** 2) / 0.3) ** 2

    cov = np.diag([1.0, 1.0])
    rng = np.random.default_rng
    free = initial_walkers(lp, np.zeros(2), cov, 64, rng(1))
    assert min(lp(w) for w in free) < -20.0
    screened = initial_walkers(lp, np.zeros(2), cov, 64, rng(1), max_drop=8.0)
    assert min(lp(w) for w in screened) >= -8.0


# --------------------------------------------------------------------------- the variants


def test_variants():
    pm = MeteoroidParams(mass=1e-5, density=1500.0, v_inf=30e3, zenith_angle=0.7,
                         q=heat_of_ablation_from_sigma(0.05))
    base = simulate_ablation(pm)
    bright = AblationVariant(lum_eff=0.021)(pm)
    np.testing.assert_allclose(bright.luminosity, base.luminosity * 3.0, rtol=1e-12)
    np.testing.assert_array_equal(bright.length, base.length)
    frag = AblationVariant(split_mass_loss=0.3, split_fraction=0.7)(pm)
    assert frag.termination == "fragmented"
    i = int(np.flatnonzero(base.mass <= 0.7 * pm.mass)[0])
    np.testing.assert_array_equal(frag.length[:i], base.length[:i])
    assert frag.mass[i] == pytest.approx(base.mass[i], rel=1e-12)
    # after the split the pieces (smaller, so they decelerate more) fall behind the parent
    assert frag.length[i + 300] < base.length[i + 300]
    assert np.all(np.diff(frag.length) >= 0)
    with pytest.raises(ValidationError, match="split_mass_loss"):
        AblationVariant(split_mass_loss=1.5)
    with pytest.raises(ValidationError, match="unknown AblationSettings"):
        AblationVariant(settings=(("stepsize", 1.0),))


def test_simulator_takes_an_ablation_model():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ev = simulate_one("camo", "DRA", seed=1, index=0,
                          ablation_model=AblationVariant(lum_eff=0.02))
    assert ev.truth["dynamics"]["ablation_model"] == "tau 0.02"
    with pytest.raises(ValidationError, match="ablation_model"):
        SimulationOptions(ablation_model="simulate_ablation")
    assert dataclasses.replace(SimulationOptions(), ablation_model=SIGMA_LAW).ablation_model \
        is SIGMA_LAW


def _with_mags(event, shift):
    sts = [dataclasses.replace(st, mag=st.mag + shift.get(st.id, 0.0)) for st in event.stations]
    return bm.Event(event.reference_utc, sts, name=event.name, truth=event.truth,
                    conventions=event.conventions)


def test_implausible_photometry_is_ignored_with_a_warning(camo_event, camo_model):
    """A flux column read as magnitudes, or two stations whose light disagrees by > 5 mag:
    their photometry is dropped, the angles still used."""
    ev = _with_mags(camo_event, {"elgin": 1e5})
    m = AblationModel(ev, point=camo_model.point)
    assert list(m.mag_stations) == [0] and "ln_tau" in m.param_names
    assert any("elgin" in w and "not magnitudes" in w for w in m.warnings())
    ev2 = _with_mags(camo_event, {"elgin": 8.0})
    m2 = AblationModel(ev2, point=camo_model.point)
    assert not m2.has_mags and "ln_tau" not in m2.param_names
    assert sum("disagrees" in w for w in m2.warnings()) == 2
    assert math.isfinite(m2.log_likelihood(m2.initial_point()))
    # the check holds with white magnitude noise too (it had no weights there)
    m3 = AblationModel(ev2, point=camo_model.point, magnitude_noise="white")
    assert not m3.has_mags and sum("disagrees" in w for w in m3.warnings()) == 2


def test_atmosphere_option(camo_event, camo_model):
    tab = AtmosphereTable.from_polynomial()
    m = AblationModel(camo_event, point=camo_model.point, atmosphere=tab)
    assert m.atmosphere is tab
    assert math.isfinite(m.log_likelihood(m.initial_point()))


def test_bayes_solver_takes_priors(camo_event):
    """solve(event, "bayes-<model>", priors=...) hands the priors to the sampler, not to the
    classical point solver (which rejected them as an unknown option)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        sol = bm.solve(camo_event, "bayes-mpf-linear", seed=1, max_steps=100,
                       priors={"v_mean": Uniform(10e3, 40e3)})
    post = sol.extra["posterior"]
    assert '"hi": 40000.0' in str(post.attrs["priors"])
    v = post["posterior"]["v_mean"].values
    assert v.min() >= 10e3 and v.max() <= 40e3
