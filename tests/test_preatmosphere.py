"""The pre-atmosphere correction (bayesmeteor.results.preatmosphere): features, the table and
its fits, the correction of solutions and posteriors, the solve() option and the report."""

from __future__ import annotations

import copy
import json
import math

import numpy as np
import pytest
import xarray as xr

import bayesmeteor as bm
from bayesmeteor.observations.event import Event, Station
from bayesmeteor.reports.text import format_report, summary_line
from bayesmeteor.results.orbit import compute_orbits
from bayesmeteor.results.preatmosphere import (
    Features,
    PreatmosphereError,
    correct_posterior,
    correct_solution,
    formal_uncertainty,
    load_table,
    resolve_option,
    solution_features,
    truth_features,
)
from bayesmeteor.results.preatmosphere.features import design, peak_absolute_magnitude
from bayesmeteor.results.preatmosphere.table import (
    Correction,
    default_table_path,
    fit_atmosphere_entry,
    fit_method_entry,
)


@pytest.fixture(scope="module")
def table():
    return load_table("auto")


@pytest.fixture(scope="module")
def camo_gem():
    """Five CAMO Geminids (MSIS default) and their LoS solutions."""
    evs = bm.simulate("camo", "GEM", n=5, seed=777)
    return evs, [bm.solve(e, "los") for e in evs]


# --------------------------------------------------------------------------- features

def test_peak_absolute_magnitude_arithmetic():
    t = np.arange(5) * 0.04
    st = Station(id="A", lat_deg=43.0, lon_deg=-80.0, height_m=300.0, t_s=t,
                 ra_deg=np.linspace(10, 11, 5), dec_deg=np.full(5, 40.0),
                 mag=np.array([5.0, 4.0, 3.0, 4.0, 6.0]))
    ev = Event("2020-01-01T00:00:00", [st, dataclass_copy(st, "B")])
    r = np.full(5, 200e3)
    # brightest absolute: 3.0 seen by B at 400 km -> 3 - 5 log10(4); A alone: 3 - 5 log10(2)
    assert peak_absolute_magnitude(ev, [r, r * 2]) == pytest.approx(3.0 - 5 * math.log10(4))
    assert peak_absolute_magnitude(ev, [r, None]) == pytest.approx(3.0 - 5 * math.log10(2))
    assert peak_absolute_magnitude(ev, [None, None]) is None


def dataclass_copy(st, sid):
    import dataclasses

    return dataclasses.replace(st, id=sid, lat_deg=st.lat_deg + 0.5)


def test_solution_features_agree_with_truth(camo_gem):
    evs, sols = camo_gem
    for ev, sol in zip(evs, sols):
        ft, fs = truth_features(ev), solution_features(sol, ev)
        # the zenith angles differ by no more than the solution's radiant error
        app = ev.truth["radiant_apparent"]
        err = math.degrees(bm.observations.frames.angle_between(
            sol.radiant_gcrs, bm.observations.frames.radec_to_unit(app["ra_deg"],
                                                                   app["dec_deg"])))
        assert abs(fs.zenith_deg - ft.zenith_deg) <= err + 0.01
        assert fs.begin_height_m == pytest.approx(ft.begin_height_m, abs=500.0)
        assert fs.peak_abs_mag == pytest.approx(ft.peak_abs_mag, abs=0.05)
        assert fs.v_m_s == pytest.approx(ft.v_m_s, rel=0.02)
        assert fs.v_fhav_m_s is not None and ft.v_fhav_m_s is None
    # without the event there is no magnitude
    assert solution_features(sols[0]).peak_abs_mag is None


def test_features_validation():
    with pytest.raises(bm.errors.BayesMeteorError, match="zenith_deg"):
        Features(v_m_s=3e4, zenith_deg=95.0, begin_height_m=1e5)
    with pytest.raises(bm.errors.BayesMeteorError, match="v_m_s"):
        Features(v_m_s=float("nan"), zenith_deg=10.0, begin_height_m=1e5)
    f = Features(v_m_s=3e4, zenith_deg=60.0, begin_height_m=1.1e5)
    assert design(f, ["1", "ln_v", "ln_cos_z", "h_b"]) == pytest.approx(
        [1.0, 0.0, math.log(0.5), 1.0])
    with pytest.raises(bm.errors.ValidationError, match="needs the feature 'peak_abs_mag'"):
        design(f, ["m_peak"])
    with pytest.raises(bm.errors.BayesMeteorError, match="unknown pre-atmosphere term"):
        design(f, ["nope"])


# --------------------------------------------------------------------------- table

def test_shipped_table_is_complete(table):
    assert default_table_path().is_file()
    assert set(table.systems) == {"camo", "moderate", "allsky"}
    d = table.data
    assert d["command"].startswith("python benchmarks/fit_preatmosphere.py")
    for s in table.systems:
        assert set(table.classes(s)) == {"any", "porous", "cometary", "asteroidal"}
        for cls in table.classes(s):
            for variant in ("with_mag", "no_mag"):
                e = d["systems"][s]["atmosphere"][cls][variant]
                assert 0.02 < e["sigma_ln"] < 1.0 and e["n"] >= 30
        for m in ("ip", "los", "los-fhav", "mpf-const", "mpf-linear", "mpf-exp"):
            assert m in d["systems"][s]["methods"], (s, m)
            assert d["systems"][s]["methods"][m]["k"] >= 1.0
        assert table.method_key(s, "mc") == "los"
        assert table.method_key(s, "bayes-mpf-linear") == "mpf-linear"
        assert table.method_key(s, "no-such-method") is None


def test_table_errors(tmp_path, table):
    with pytest.raises(PreatmosphereError, match="cannot be read"):
        load_table(tmp_path / "missing.json")
    bad = tmp_path / "bad.json"
    bad.write_text("{ not json")
    with pytest.raises(PreatmosphereError, match="invalid JSON at line 1"):
        load_table(bad)
    with pytest.raises(PreatmosphereError, match="not a 'bayesmeteor.preatmosphere' table"):
        load_table({"format": "x"})
    d = copy.deepcopy(table.data)
    d["systems"]["camo"]["atmosphere"]["any"]["with_mag"]["terms"][1] = "bogus"
    with pytest.raises(PreatmosphereError, match="camo.atmosphere.any.with_mag: unknown term"):
        load_table(d)
    d = copy.deepcopy(table.data)
    d["systems"]["camo"]["methods"]["los"]["k"] = -1
    with pytest.raises(PreatmosphereError, match="'k' must be"):
        load_table(d)
    d = copy.deepcopy(table.data)
    del d["systems"]["camo"]["atmosphere"]["any"]
    with pytest.raises(PreatmosphereError, match="no 'any' class"):
        load_table(d)
    f = Features(v_m_s=3e4, zenith_deg=30.0, begin_height_m=1e5, peak_abs_mag=3.0)
    with pytest.raises(PreatmosphereError, match="no system 'cams'"):
        table.predict(f, "cams")
    with pytest.raises(PreatmosphereError, match="no meteoroid class 'iron'"):
        table.predict(f, "camo", "iron")


def test_prediction_physics(table):
    """The fitted atmospheric loss behaves as drag does: larger for a deeper begin point and
    for a fainter (smaller) meteoroid at the same speed and angle."""
    base = dict(v_m_s=35e3, zenith_deg=40.0, peak_abs_mag=3.5)
    hi = table.predict(Features(begin_height_m=100e3, **base), "camo")
    lo = table.predict(Features(begin_height_m=92e3, **base), "camo")
    assert lo.atm_mean > hi.atm_mean > 10.0
    faint = table.predict(Features(begin_height_m=96e3, **(base | {"peak_abs_mag": 5.0})),
                          "camo")
    bright = table.predict(Features(begin_height_m=96e3, **(base | {"peak_abs_mag": 2.0})),
                           "camo")
    assert faint.atm_mean > bright.atm_mean
    c = table.predict(Features(begin_height_m=96e3, v_fhav_m_s=34.9e3, v_avg_m_s=34.6e3,
                               **base), "camo", method="los", stated_sigma_m_s=5.0)
    assert c.info["method_term"] == "los" and c.method_var > 0
    # without the speeds the method term needs, only the atmospheric part, with a warning
    c = table.predict(Features(begin_height_m=96e3, **base), "camo", method="los")
    assert c.method_var == 0 and "not applied" in c.info["warnings"][-1]
    far = table.predict(Features(begin_height_m=200e3, **base), "camo")
    assert any("outside the training range" in w for w in far.info["warnings"])


def test_correction_moments_match_its_draws():
    c = Correction(math.log(150.0), 0.3, 20.0, 15.0 ** 2)
    x = c.draws(np.random.default_rng(3), 400_000)
    assert np.mean(x) == pytest.approx(c.mean, rel=3e-3)
    assert np.std(x) == pytest.approx(c.sd, rel=5e-3)
    assert c.atm_mean == pytest.approx(150.0 * math.exp(0.045))


def test_fits_recover_known_models():
    rng = np.random.default_rng(5)
    n = 600
    v = rng.uniform(15e3, 70e3, n)
    z = rng.uniform(0, 70, n)
    h = rng.uniform(85e3, 115e3, n)
    feats = [Features(v_m_s=a, zenith_deg=b, begin_height_m=c) for a, b, c in zip(v, z, h)]
    X = np.array([design(f, ["1", "ln_v", "ln_cos_z", "h_b"]) for f in feats])
    beta = np.array([4.5, -0.8, -0.3, -0.6])
    dv = np.exp(X @ beta + 0.2 * rng.standard_normal(n))
    e = fit_atmosphere_entry(feats, dv, ["1", "ln_v", "ln_cos_z", "h_b"])
    assert e["coef"] == pytest.approx(beta, abs=0.05)
    assert e["sigma_ln"] == pytest.approx(0.2, rel=0.1)
    # method term: y = 10 + 0.2 dv_atm + N(0, (2 sig)^2 + 15^2); dv_atm is per 100 m/s
    n = 3000
    feats = [feats[0]] * n
    sig = rng.uniform(1, 40, n)
    dva = rng.uniform(50, 300, n)
    y = 10 + 0.2 * dva + np.sqrt((2 * sig) ** 2 + 15 ** 2) * rng.standard_normal(n)
    m = fit_method_entry(feats, y, sig, dva, ["1", "dv_atm"])
    assert m["coef"] == pytest.approx([10.0, 20.0], abs=3.5)
    assert m["k"] == pytest.approx(2.0, rel=0.1)
    assert m["s_m_s"] == pytest.approx(15.0, rel=0.2)
    assert m["z_rms"] == pytest.approx(1.0, abs=0.1)



def test_method_fit_with_missing_sigmas_and_wild_decelerations():
    """A few rows without a stated sigma no longer let the fit collapse s to 0 (each would be
    fitted exactly): they get the median stated sigma, and so does a prediction without one.
    A broken fit's deceleration of tens of km/s is held at the training's fences."""
    rng = np.random.default_rng(11)
    n = 400
    v_avg = rng.uniform(20e3, 40e3, n)
    decel = rng.uniform(0.0, 600.0, n)
    feats = [Features(v_m_s=a + d, zenith_deg=30.0, begin_height_m=100e3, v_fhav_m_s=a + d,
                      v_avg_m_s=a) for a, d in zip(v_avg, decel)]
    sig = rng.uniform(5, 30, n)
    y = 0.1 * decel + np.sqrt((2 * sig) ** 2 + 10 ** 2) * rng.standard_normal(n)
    sig[:3] = np.nan                       # LoS now and then states no speed sigma
    feats[3] = Features(v_m_s=30e3, zenith_deg=30.0, begin_height_m=100e3, v_fhav_m_s=8e3,
                        v_avg_m_s=30e3)    # v_fhav - v_avg = -22 km/s: a failed fit
    y[3] = 0.0
    m = fit_method_entry(feats, y, sig, np.full(n, 100.0), ["1", "dv_atm", "decel"])
    assert m["s_m_s"] == pytest.approx(10.0, rel=0.3) and m["k"] == pytest.approx(2.0, rel=0.1)
    assert m["sigma_fill_m_s"] == pytest.approx(np.nanmedian(sig))
    lo, hi = m["clip"]["decel"]
    # 0-6 (per 100 m/s) uniform: Q1 - 3 IQR = -7.5, and the largest value 6; not -220
    assert -8.5 < lo < -6.5 and 5.9 < hi < 6.01
    assert m["coef"][2] == pytest.approx(10.0, abs=1.5)
    tab = load_table("auto")
    data = copy.deepcopy(tab.data)
    data["systems"]["camo"]["methods"]["los"] = m
    t2 = load_table(data)
    f = Features(v_m_s=30e3, zenith_deg=30.0, begin_height_m=100e3, peak_abs_mag=3.0,
                 v_fhav_m_s=8e3, v_avg_m_s=30e3)
    c = t2.predict(f, "camo", method="los", stated_sigma_m_s=None)
    assert c.method_var == pytest.approx((m["k"] * m["sigma_fill_m_s"]) ** 2
                                         + m["s_m_s"] ** 2)
    assert any("states no speed sigma" in w for w in c.info["warnings"])
    assert "decel" in c.info["outside_training"]
    assert abs(c.method_bias - np.dot(m["coef"], [1.0, c.atm_mean / 100.0, lo])) < 1e-6
    bad = copy.deepcopy(data)
    bad["systems"]["camo"]["methods"]["los"]["sigma_fill_m_s"] = -1.0
    with pytest.raises(PreatmosphereError, match="sigma_fill_m_s"):
        load_table(bad)


# --------------------------------------------------------------------------- solutions

def test_correct_solution(camo_gem, table):
    evs, sols = camo_gem
    ev, sol = evs[0], sols[0]
    c = correct_solution(sol, ev, table)
    pre = c.extra["preatmosphere"]
    assert pre["system"] == "camo" and "limiting magnitude" in pre["system_reason"]
    assert pre["variant"] == "with_mag" and pre["method_term"] == "los"
    assert c.v_init_m_s == pytest.approx(sol.v_init_m_s + pre["dv_m_s"])
    assert 30.0 < pre["dv_m_s"] < 800.0
    # direction and begin point kept, orbit recomputed at the corrected speed
    assert np.array_equal(c.radiant_gcrs, sol.radiant_gcrs)
    assert c.orbit.vg_m_s > sol.orbit.vg_m_s
    dvg = (c.orbit.vg_m_s - sol.orbit.vg_m_s)
    assert dvg == pytest.approx(pre["dv_m_s"] * c.v_init_m_s / c.orbit.vg_m_s, rel=0.02)
    # the original is untouched and kept
    assert "preatmosphere" not in sol.extra and sol.uncertainty is None
    assert pre["uncorrected"]["orbit"] is sol.orbit
    # LoS had no block: formal + correction; V_g sigma at least the correction's
    u = c.uncertainty
    assert u["method"] == "formal" and u["preatmosphere"]["dv_m_s"] == pre["dv_m_s"]
    f = formal_uncertainty(sol)
    assert u["vg_km_s"]["sigma"] > f["vg_km_s"]["sigma"]
    assert u["vg_km_s"]["sigma"] >= 0.9 * pre["sigma_m_s"] / 1e3
    lo, hi = u["vg_km_s"]["ci95"]
    assert lo < c.orbit.vg_m_s / 1e3 < hi
    assert c.v_init_sigma_m_s > sol.v_init_sigma_m_s
    d = c.to_dict()
    assert d["preatmosphere"]["dv_m_s"] == pytest.approx(pre["dv_m_s"])
    assert "uncorrected" not in d["preatmosphere"]
    json.dumps(d)
    assert sol.to_dict()["preatmosphere"] is None
    with pytest.raises(PreatmosphereError, match="already corrected"):
        correct_solution(c, ev, table)


def test_correction_reduces_the_vg_bias(camo_gem, table):
    """CAMO Geminids lose ~0.1-0.3 km/s above the first point: LoS's V_g is biased low by
    about that, the corrected V_g much less, and the corrected errors are of the stated size."""
    evs, sols = camo_gem
    before, after, z = [], [], []
    for ev, sol in zip(evs, sols):
        c = correct_solution(sol, ev, table)
        vg = ev.truth["vg_km_s"]
        before.append(sol.orbit.vg_m_s / 1e3 - vg)
        after.append(c.orbit.vg_m_s / 1e3 - vg)
        z.append(after[-1] / c.uncertainty["vg_km_s"]["sigma"])
    assert np.mean(before) < -0.1
    assert abs(np.mean(after)) < 0.5 * abs(np.mean(before))
    assert np.sqrt(np.mean(np.square(z))) < 3.0


def test_solve_option_and_report(camo_gem, table):
    evs, sols = camo_gem
    ev = evs[1]
    s1 = bm.solve(ev, "los", preatmosphere="auto")
    s2 = correct_solution(bm.solve(ev, "los"), ev, table)
    assert s1.v_init_m_s == pytest.approx(s2.v_init_m_s, rel=1e-12)
    assert s1.orbit.vg_m_s == pytest.approx(s2.orbit.vg_m_s, rel=1e-12)
    off = bm.solve(ev, "los", preatmosphere="off")
    assert off.v_init_m_s == pytest.approx(sols[1].v_init_m_s, rel=1e-12)
    s3 = bm.solve(ev, "los", preatmosphere={"system": "moderate", "use_magnitude": False})
    assert s3.extra["preatmosphere"]["system"] == "moderate"
    assert s3.extra["preatmosphere"]["variant"] == "no_mag"
    assert "Pre-atmosphere correction: off" in format_report(off, ev)
    text = format_report(s1, ev)
    assert "Pre-atmosphere correction: v_init +" in text and "uncorrected: v_init" in text
    inside = not s1.extra["preatmosphere"]["outside_training"]
    assert ("inside the table's training range" in text) == inside
    assert ("EXTRAPOLATED" in text) == (not inside)
    with pytest.raises(PreatmosphereError, match="preatmosphere=3"):
        resolve_option(3)
    with pytest.raises(PreatmosphereError, match="unknown"):
        resolve_option({"sytem": "camo"})
    assert resolve_option("OFF") is None and resolve_option(None) is None


def test_mpf_block_update(camo_gem, table):
    evs, _ = camo_gem
    ev = evs[2]
    sol = bm.solve(ev, "mpf-linear")
    c = correct_solution(sol, ev, table)
    u0, u1 = sol.uncertainty, c.uncertainty
    assert u1["method"] == "mpf-jacobian"
    var = c.extra["preatmosphere"]["sigma_m_s"] ** 2
    # V_g's variance grew by (dVg/dv)^2 var, the apparent radiant's did not change
    dvg_dv = c.v_init_m_s / c.orbit.vg_m_s  # from V_g^2 = v^2 - 2 GM / r
    grow = u1["vg_km_s"]["sigma"] ** 2 - u0["vg_km_s"]["sigma"] ** 2
    assert grow == pytest.approx(var * dvg_dv ** 2 / 1e6, rel=0.05)
    assert u1["ra_app_deg"]["sigma"] == pytest.approx(u0["ra_app_deg"]["sigma"])
    m0 = np.asarray(u0["covariance"]["matrix"])
    m1 = np.asarray(u1["covariance"]["matrix"])
    assert m1[2, 2] - m0[2, 2] == pytest.approx(grow, rel=1e-6)
    assert np.all(np.linalg.eigvalsh(m1 - m0) > -1e-12)
    # intervals move with V_g
    shift = (c.orbit.vg_m_s - sol.orbit.vg_m_s) / 1e3
    assert np.mean(u1["vg_km_s"]["ci95"]) == pytest.approx(np.mean(u0["vg_km_s"]["ci95"])
                                                           + shift, abs=1e-9)


def test_system_choice(table):
    ev = bm.simulate("moderate", "GEM", n=1, seed=3)[0]
    assert table.select_system(ev)[0] == "moderate"
    assert table.select_system(ev, system="allsky") == ("allsky", "given")
    # no metadata: the stations' astrometric sigma (here 30 arcsec) decides
    import dataclasses

    st = [dataclasses.replace(s, meta={}) for s in ev.stations]
    plain = Event(ev.reference_utc, st, name="plain")
    name, why = table.select_system(plain)
    assert name == "moderate" and "sigma_arcsec" in why
    st = [dataclasses.replace(s, meta={}, sigma_arcsec=None) for s in ev.stations]
    with pytest.raises(PreatmosphereError, match="pass system="):
        table.select_system(Event(ev.reference_utc, st, name="bare"))


# --------------------------------------------------------------------------- posteriors

def _fake_posterior(sol, rng, n_chain=4, n_draw=50):
    """A posterior-like DataTree around a point solution (apparent radiant and speed jittered,
    derived quantities from compute_orbits at the begin point, as bayesmeteor.sample does)."""
    n = n_chain * n_draw
    ra = sol.ra_app_deg + 1e-3 * rng.standard_normal(n)
    dec = sol.dec_app_deg + 1e-3 * rng.standard_normal(n)
    v = sol.v_init_m_s + 20.0 * rng.standard_normal(n)
    R = bm.observations.frames.radec_to_unit(ra, dec)
    o = compute_orbits(sol.reference_utc, sol.begin_gcrs_m, R, v, time_offset_s=sol.begin_time_s)
    sh = (n_chain, n_draw)
    data = {"ra_app": ra, "dec_app": dec, "v_init": v / 1e3, "ra_g": o.ra_geo_deg,
            "dec_g": o.dec_geo_deg, "vg": o.vg_m_s / 1e3, "a": o.a_au, "e": o.e, "i": o.i_deg,
            "q": o.q_au, "omega": o.omega_deg, "node": o.node_deg}
    ds = xr.Dataset({k: (("chain", "draw"), np.asarray(x).reshape(sh), {"units": "u"})
                     for k, x in data.items()},
                    coords={"chain": np.arange(n_chain), "draw": np.arange(n_draw)})
    dt = xr.DataTree.from_dict({"posterior": ds})
    dt.attrs = {"model": "mpf-linear"}
    return dt


def test_correct_posterior(camo_gem, table):
    evs, sols = camo_gem
    ev, sol = evs[3], sols[3]
    dt = _fake_posterior(sol, np.random.default_rng(1))
    out = correct_posterior(dt, sol, ev, table, seed=11)
    post, old = out["posterior"], dt["posterior"]
    pre = json.loads(out.attrs["preatmosphere"])
    assert pre["method_term"] == "mpf-linear" and pre["system"] == "camo"
    dv = post["dv_preatmosphere"].values * 1e3
    assert np.allclose(post["v_init"].values, old["v_init"].values + dv / 1e3)
    assert np.mean(dv) == pytest.approx(pre["dv_m_s"], rel=0.15)
    assert np.std(dv) == pytest.approx(pre["sigma_m_s"], rel=0.2)
    assert np.array_equal(post["vg_uncorrected"].values, old["vg"].values)
    assert np.all(post["vg"].values > post["vg_uncorrected"].values - 1e-3)
    # every corrected draw's orbit is the one of its own corrected speed
    k = (1, 7)
    R = bm.observations.frames.radec_to_unit(post["ra_app"].values[k],
                                             post["dec_app"].values[k])
    o = compute_orbits(sol.reference_utc, sol.begin_gcrs_m, R, post["v_init"].values[k] * 1e3,
                       time_offset_s=sol.begin_time_s)
    assert post["vg"].values[k] == pytest.approx(o.vg_m_s[0] / 1e3, rel=1e-12)
    assert post["dec_g"].values[k] == pytest.approx(o.dec_geo_deg[0], abs=1e-10)
    # seeded: the same seed gives the same draws; the input is untouched
    again = correct_posterior(dt, sol, ev, table, seed=11)
    assert np.array_equal(again["posterior"]["vg"].values, post["vg"].values)
    assert "vg_uncorrected" not in dt["posterior"]
    with pytest.raises(PreatmosphereError, match="already corrected"):
        correct_posterior(out, sol, ev, table)
    with pytest.raises(PreatmosphereError, match="no 'posterior' group"):
        correct_posterior(xr.DataTree(), sol, ev, table)


def test_bayes_solution_corrects_its_posterior(camo_gem, table):
    """A bayes-* solution (point solution + DataTree in extra["posterior"]): the posterior is
    corrected draw by draw and the block re-summarised from it (as solve() does)."""
    from bayesmeteor.inference.sample import posterior_summary

    evs, sols = camo_gem
    ev, sol = evs[4], sols[4]
    import dataclasses

    bay = dataclasses.replace(sol, method="bayes-los",
                              extra={"posterior": _fake_posterior(sol, np.random.default_rng(2))})
    bay.uncertainty = posterior_summary(bay.extra["posterior"])
    c = correct_solution(bay, ev, table, seed=5, summarize=posterior_summary)
    post = c.extra["posterior"]["posterior"]
    assert "vg_uncorrected" in post and c.extra["preatmosphere"]["method_term"] == "los-fhav"
    assert c.uncertainty["method"] == "bayes"
    assert c.uncertainty["vg_km_s"]["median"] == pytest.approx(
        float(np.median(post["vg"].values)))
    assert c.uncertainty["vg_km_s"]["median"] > bay.uncertainty["vg_km_s"]["median"]
    assert c.uncertainty["preatmosphere"]["dv_m_s"] == c.extra["preatmosphere"]["dv_m_s"]


def test_real_fireball_is_flagged_outside_the_training():
    """The bundled Winchcombe fireball (LoS V_g 8.2 km/s, five cameras) is outside the table's
    training: the correction says so in the warnings and the report, never silently."""
    from bayesmeteor.examples import example_path

    with pytest.warns(UserWarning):
        ev = bm.read_event(example_path("winchcombe"))
    sol = bm.solve(ev, "los", preatmosphere="auto")
    pre = sol.extra["preatmosphere"]
    assert "ln_v" in pre["outside_training"] and pre["system"] == "allsky"
    assert any(w.startswith("pre-atmosphere correction EXTRAPOLATED") for w in sol.warnings)
    assert "EXTRAPOLATED: outside the table's training range in ln_v" in format_report(sol, ev)
    assert summary_line(sol).endswith(f"[pre-atmosphere {pre['dv_m_s'] / 1e3:+.3f} km/s, "
                                      "EXTRAPOLATED]")


def test_ablation_posterior_refuses_the_correction(camo_gem):
    """The ablation posterior models the drag above the first point itself: correcting it
    would count the loss twice, so the option is refused before anything is sampled."""
    from bayesmeteor.errors import ValidationError

    with pytest.raises(ValidationError, match="bayes-ablation.*does not apply"):
        bm.solve(camo_gem, "bayes-ablation", seed=1, preatmosphere="auto")
