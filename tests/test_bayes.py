"""bayesmeteor.sample and the bayes-* solver methods: the DataTree, seeding, noise-free
concentration on the truth, the Solution's uncertainty block, degenerate cases and the CLI."""

from __future__ import annotations

import argparse
import json
import math
import warnings

import numpy as np
import pytest

from bayesmeteor.inference import sample as bayes
from bayesmeteor.inference.likelihoods.base import DERIVED_NAMES
from bayesmeteor.inference.sample import PosteriorWarning
from bayesmeteor.inference.sampling import from_netcdf, to_netcdf
from bayesmeteor.results.orbit import compute_orbit

from .exact import exact_event

OFFS = {"B": 0.3, "C": -0.2}
FAST = {"max_steps": 600, "check_every": 100}


def _quiet(fn, *a, **k):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return fn(*a, **k)


def _angle_deg(ra, dec, R):
    ra, dec = np.radians(ra), np.radians(dec)
    u = np.stack([np.cos(dec) * np.cos(ra), np.cos(dec) * np.sin(ra), np.sin(dec)], -1)
    return np.degrees(np.arccos(np.clip(u @ R, -1, 1)))


def _truth_orbit(ev):
    t = ev.truth
    return compute_orbit(ev.reference_utc, t["begin_gcrs_m"], t["radiant_gcrs"],
                         t["v_init_m_s"])


@pytest.fixture(scope="module")
def noisy():
    return exact_event(offsets=OFFS, gravity=True, noise_arcsec=10.0,
                       rng=np.random.default_rng(7))


@pytest.fixture(scope="module")
def los_post(noisy):
    return _quiet(bayes.sample, noisy, "los", seed=5, return_model=True, **FAST)


def test_datatree_layout(los_post):
    import arviz_stats

    dt, m = los_post
    assert {"posterior", "sample_stats", "observed_data", "constant_data"} <= set(dt.children)
    post = dt["posterior"]
    for name in list(m.param_names) + list(DERIVED_NAMES):
        assert post[name].dims == ("chain", "draw"), name
    # one chain per walker of every ensemble (two by default: R-hat across them)
    assert int(dt.attrs["n_ensembles"]) == bayes.DEFAULT_ENSEMBLES == 2
    assert post.sizes["chain"] == 2 * int(dt.attrs["n_walkers"])
    assert "rhat_ensembles" in dt["sample_stats"]
    assert post["ra_g"].attrs["units"] == "deg" and post["vg"].attrs["units"] == "km/s"
    assert dt.attrs["model"] == "los" and dt.attrs["point_method"] == "los"
    assert np.all(np.isfinite(post["vg"].values))
    table = arviz_stats.summary(dt, var_names=["xi", "ra_g", "vg"])
    assert len(table) == 3
    assert float(arviz_stats.ess(dt, var_names=["ra_g"])["ra_g"]) > 50


def test_default_run_reaches_the_ess_asked_for(noisy):
    """With the defaults the sampler stops on the ESS rule: the DataTree's reported bulk ESS
    (the summary's) of ra_g, dec_g and vg is at least the target and R-hat across the two
    ensembles at most 1.01."""
    dt = _quiet(bayes.sample, noisy, "mpf-const", seed=2, target_ess=600)
    assert int(dt.attrs["converged"]) == 1 and dt.attrs["stop_rule"] == "ess"
    v = bayes.posterior_summary(dt)
    for key in ("ra_geo_deg", "dec_geo_deg", "vg_km_s"):
        assert v[key]["ess_bulk"] >= 600
    assert np.all(dt["sample_stats"].attrs["monitored_rhat"] <= 1.01)
    assert np.all(dt["sample_stats"]["rhat_ensembles"].values < 1.05)


def test_netcdf_roundtrip(los_post, tmp_path):
    dt, _ = los_post
    to_netcdf(dt, tmp_path / "post.nc")
    back = from_netcdf(tmp_path / "post.nc")
    assert np.array_equal(back["posterior"]["ra_g"].values, dt["posterior"]["ra_g"].values)
    assert json.loads(back.attrs["warnings"]) == json.loads(dt.attrs["warnings"])


def test_seeded(noisy, los_post):
    dt, m = los_post
    point = (m.fit, m.point)
    again = _quiet(bayes.sample, noisy, "los", seed=5, point=point, **FAST)
    other = _quiet(bayes.sample, noisy, "los", seed=6, point=point, **FAST)
    for k in ("xi", "sigma_A", "v_init", "ra_g"):
        assert np.array_equal(again["posterior"][k].values, dt["posterior"][k].values)
    assert not np.array_equal(other["posterior"]["xi"].values, dt["posterior"]["xi"].values)


def test_posterior_covers_truth_noisy(noisy, los_post):
    """10 arcsec noise: the truth is inside the 99.7 % region of the geocentric radiant and the
    noise scales are recovered."""
    dt, _ = los_post
    s = bayes.posterior_summary(dt)
    o = _truth_orbit(noisy)
    c = np.asarray(s["covariance"]["matrix"])[:2, :2]
    ra0, dec0 = s["covariance"]["center"][:2]
    d = np.array([((o.ra_geo_deg - ra0 + 180) % 360 - 180) * math.cos(math.radians(dec0)),
                  o.dec_geo_deg - dec0])
    assert d @ np.linalg.solve(c, d) < 11.8   # chi2(2) 99.7 %
    for sid in "ABC":
        lo, hi = s["noise_sigma_arcsec"][sid]["ci95"]
        assert lo < 10.0 < hi


def test_noise_free_los_concentrates_on_truth():
    ev = exact_event(offsets=OFFS, gravity=True)
    dt = _quiet(bayes.sample, ev, "los", seed=1, **FAST)
    post = dt["posterior"]
    ang = _angle_deg(post["ra_app"].values.ravel(), post["dec_app"].values.ravel(),
                     ev.truth["radiant_gcrs"])
    assert np.max(ang) < 1e-7
    assert abs(float(post["v_init"].median()) - 30.0) < 1e-5
    o = _truth_orbit(ev)
    assert abs(float(post["vg"].median()) - o.vg_m_s / 1e3) < 1e-5


def test_fixed_noise_posterior_centred_on_truth():
    """Noise-free data with the noise held at 5 arcsec: the posterior is the Laplace Gaussian
    around the truth (median within a fraction of its width, width as predicted)."""
    ev = exact_event(offsets=OFFS, gravity=True)
    dt, m = _quiet(bayes.sample, ev, "los", seed=2, noise_scales="fixed", sigma_arcsec=5.0,
                   return_model=True, max_steps=1500)
    post = dt["posterior"]
    sd_lap = np.sqrt(np.diag(m.initial_covariance()))
    for k, name in enumerate(("xi", "eta")):
        x = post[name].values.ravel()
        truth = m.frame[2 + k] @ ev.truth["radiant_gcrs"]
        assert abs(np.median(x) - truth) < 0.25 * np.std(x)
        assert np.std(x) == pytest.approx(sd_lap[k], rel=0.15)


def test_noise_free_mpf_linear_concentrates_on_truth():
    ev = exact_event(offsets=OFFS, gravity=True, decel=2000.0)
    dt = _quiet(bayes.sample, ev, "mpf-linear", seed=3, **FAST)
    post = dt["posterior"]
    ang = _angle_deg(post["ra_app"].values.ravel(), post["dec_app"].values.ravel(),
                     ev.truth["radiant_gcrs"])
    assert np.median(ang) < 1e-6
    for sid, v in OFFS.items():
        assert abs(float(post[f"dt_{sid}"].median()) - v) < 1e-6
    assert abs(float(post["a1"].median()) - 2000.0) < 1e-2   # derived from (lag, t0)
    assert post["a1"].attrs["units"] == "m/s^2"
    assert abs(float(post["v_init"].median()) - 30.0) < 1e-4


def test_solve_bayes_solution(noisy):
    from bayesmeteor import solve

    sol = _quiet(solve, noisy, "bayes-mpf-const", seed=4, **FAST)
    assert sol.method == "bayes-mpf-const"
    u = json.loads(sol.to_json())["uncertainty"]
    assert u["method"] == "bayes" and u["model"] == "mpf-const"
    for key in ("ra_geo_deg", "dec_geo_deg", "vg_km_s", "v_init_km_s", "ra_app_deg",
                "dec_app_deg", "a_au", "e", "i_deg", "q_au", "omega_deg", "node_deg"):
        e = u[key]
        assert {"median", "sigma", "ci68", "ci95"} <= set(e), key
        assert e["ci95"][0] <= e["ci68"][0] <= e["median"] <= e["ci68"][1] <= e["ci95"][1], key
    assert set(u["time_offsets_s"]) == {"B", "C"}
    assert np.asarray(u["covariance"]["matrix"]).shape == (3, 3)
    assert sol.radiant_covariance.shape == (3, 3)
    assert 0 < sol.radiant_sigma_deg < 0.1
    assert "posterior" in sol.extra
    posterior_warns = json.loads(sol.extra["posterior"].attrs["warnings"])
    assert set(posterior_warns) <= set(sol.warnings)


def test_solve_bayes_reports_an_unconverged_sampler(noisy):
    """A posterior stopped by the step cap says so in the Solution (and so in its report)."""
    from bayesmeteor import solve

    sol = _quiet(solve, noisy, "bayes-los", seed=4, max_steps=200, check_every=100)
    assert int(sol.extra["posterior"].attrs["converged"]) == 0
    assert any("did not meet its convergence rule" in w for w in sol.warnings)
    from bayesmeteor.reports.text import format_report

    assert "did not meet its convergence rule" in format_report(sol, noisy, points=False)


def test_student_t_option(noisy, los_post):
    _, m = los_post
    dt = _quiet(bayes.sample, noisy, "ip", seed=8, noise="student_t", nu=5.0, **FAST)
    assert dt.attrs["model_noise"] == "student_t"
    assert np.isfinite(dt["posterior"]["ra_g"].values).all()


def test_small_convergence_angle_widens_and_warns():
    """Two nearly collinear stations: no GeometryError, a warning and a wide radiant."""
    sts = (("A", 43.20, -81.30, 300.0), ("B", 43.20, -80.40, 250.0))
    ev = exact_event(stations=sts, mid=(43.22, -80.85, 90e3), azimuth_deg=90.0,
                     elevation_deg=40.0, windows=[(0, 0.9), (0.1, 1.0)], noise_arcsec=20.0,
                     rng=np.random.default_rng(1))
    assert ev.max_convergence_angle_deg < 1.5
    with pytest.warns(PosteriorWarning, match="convergence angle"):
        dt = bayes.sample(ev, "los", seed=1, **FAST)
    s = bayes.posterior_summary(dt)
    assert any("convergence angle" in w for w in s["warnings"])
    assert max(s["radiant_covariance"]["sigma_deg"]) > 0.05


def test_unresolved_offset_warns():
    """Station C sees a part of the track no other station sees: its offset rests on the
    kinematic model only; sampling does not crash and the summary says so."""
    ev = exact_event(offsets={"C": 0.05}, windows=[(0.0, 0.4), (0.0, 0.45), (0.6, 1.0)],
                     noise_arcsec=30.0, rng=np.random.default_rng(2))
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        dt = bayes.sample(ev, "mpf-linear", seed=2, **FAST)
    msgs = [str(w.message) for w in rec if issubclass(w.category, PosteriorWarning)]
    assert any("C" in w and ("overlap" in w or "not resolved" in w) for w in msgs)
    assert np.isfinite(dt["posterior"]["ra_g"].values).any()


def test_cli_sample(noisy, tmp_path, capsys):
    from bayesmeteor.cli.sample import add_parser
    from bayesmeteor.observations.io import write_event

    path = tmp_path / "ev.json"
    write_event(noisy, path)
    parser = argparse.ArgumentParser()
    add_parser(parser.add_subparsers())
    out = tmp_path / "post.nc"
    args = parser.parse_args(["sample", str(path), "--model", "los", "--out", str(out),
                              "--summary", "--seed", "3", "--max-steps", "300", "--quiet",
                              "--json", str(tmp_path / "u.json"), "--corner",
                              str(tmp_path / "c.png")])
    assert _quiet(args.func, args) == 0
    assert out.exists() and (tmp_path / "c.png").stat().st_size > 1000
    assert "ra_g" in capsys.readouterr().out
    assert json.loads((tmp_path / "u.json").read_text())["model"] == "los"


@pytest.mark.slow
def test_coverage_small_sbc():
    """A small simulation-based calibration (benchmarks/sbc_calibration.py does >= 200): the
    truth's coverage of the 68 % region of the geocentric radiant over 30 noisy events."""
    hits = []
    for k in range(30):
        ev = exact_event(offsets=OFFS, gravity=True, noise_arcsec=20.0,
                         azimuth_deg=30.0 + 9.0 * k, rng=np.random.default_rng(100 + k))
        dt = _quiet(bayes.sample, ev, "los", seed=k, max_steps=1500)
        s = bayes.posterior_summary(dt)
        o = _truth_orbit(ev)
        c = np.asarray(s["covariance"]["matrix"])[:2, :2]
        ra0, dec0 = s["covariance"]["center"][:2]
        d = np.array([((o.ra_geo_deg - ra0 + 180) % 360 - 180) * math.cos(math.radians(dec0)),
                      o.dec_geo_deg - dec0])
        hits.append(d @ np.linalg.solve(c, d) < 2.279)   # chi2(2) 68 %
    assert 0.68 - 3 * 0.085 < np.mean(hits) < 0.68 + 3 * 0.085
