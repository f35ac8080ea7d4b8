"""Model comparison (issue 14 part 3): the DataTree's ``log_likelihood`` group, PSIS-LOO with
ArviZ, Pareto-k warnings, stacking weights, the model average, ``sample(model="auto")`` and the
CLI, the ablation model's pointwise hook."""

from __future__ import annotations

import argparse
import json
import warnings

import numpy as np
import pytest
import xarray as xr

from bayesmeteor.errors import ValidationError
from bayesmeteor.inference import sample as bayes
from bayesmeteor.inference.compare import (
    DEFAULT_MODELS,
    comparable_models,
    compare_datatrees,
    format_comparison,
    model_average,
)
from bayesmeteor.inference.likelihoods.base import LOS_2D, POINTWISE_VAR
from bayesmeteor.inference.sample import compare_models
from bayesmeteor.inference.sampling import from_netcdf, to_netcdf

from .exact import exact_event

OFFS = {"B": 0.3, "C": -0.2}
FAST = {"max_steps": 500, "check_every": 100}
TRIO = ("mpf-const", "mpf-linear", "flexible")


def _quiet(fn, *a, **k):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return fn(*a, **k)


@pytest.fixture(scope="module")
def decelerating():
    ev = exact_event(offsets=OFFS, gravity=True, decel=2500.0, noise_arcsec=10.0,
                     rng=np.random.default_rng(5))
    return ev, _quiet(compare_models, ev, TRIO, seed=1, **FAST)


@pytest.fixture(scope="module")
def constant():
    ev = exact_event(offsets=OFFS, gravity=True, noise_arcsec=10.0,
                     rng=np.random.default_rng(6))
    return ev, _quiet(bayes.sample, ev, "auto", seed=2, auto_models=list(TRIO), **FAST)


# --------------------------------------------------------------------------- the group

def test_log_likelihood_group(decelerating, tmp_path):
    ev, cmp = decelerating
    dt = cmp.datatrees["mpf-linear"]
    ll = dt["log_likelihood"]
    post = dt["posterior"]
    n_pts = dt["constant_data"]["t_corr_s"].sizes["point"]
    assert ll[POINTWISE_VAR].dims == ("chain", "draw", "point")
    assert ll.sizes["chain"] == post.sizes["chain"] and ll.sizes["point"] == n_pts
    assert 0 < ll.sizes["draw"] <= post.sizes["draw"]
    assert ll.attrs["pointwise_data"] == LOS_2D
    labels = [str(p) for p in ll["point"].values]
    assert labels[0] == f"{ev.stations[0].id}:0" and len(set(labels)) == n_pts
    assert list(ll["point_station"].values[:1]) == [ev.stations[0].id]
    # the draws kept are posterior draws: their sum over the points is their log-likelihood
    out = tmp_path / "p.nc"
    d2, m2 = _quiet(bayes.sample, ev, "mpf-const", seed=3, return_model=True, max_steps=300,
                    check_every=100, pointwise=3)
    to_netcdf(d2, out)
    back = from_netcdf(out)
    v = back["log_likelihood"][POINTWISE_VAR]
    th = np.stack([back["posterior"][n].sel(draw=v["draw"]).values for n in m2.param_names],
                  axis=-1).reshape(-1, m2.ndim)
    np.testing.assert_allclose(v.values.reshape(-1, v.sizes["point"]).sum(axis=1),
                               m2.log_likelihood_many(th), rtol=1e-10)
    assert "log_likelihood" not in _quiet(bayes.sample, ev, "mpf-const", seed=3,
                                          max_steps=200, check_every=100,
                                          pointwise=False).children


# --------------------------------------------------------------------------- comparisons

def test_decelerating_meteor_prefers_a_decelerating_model(decelerating):
    _, cmp = decelerating
    rows = {r["model"]: r for r in cmp.table}
    assert cmp.best in ("mpf-linear", "flexible")
    assert rows["mpf-const"]["weight"] < 0.05
    assert rows["mpf-const"]["elpd_diff"] < -4.0 * rows["mpf-const"]["dse"]
    assert sum(cmp.weights.values()) == pytest.approx(1.0)
    assert cmp.points and not any(cmp.left_out.values())
    text = cmp.format()
    assert "elpd_loo" in text and f"selected: {cmp.best}" in text
    assert format_comparison(json.loads(json.dumps(cmp.to_dict()))) == text


def test_constant_speed_does_not_reject_const(constant):
    _, dt = constant
    sel = json.loads(dt.attrs["model_selection"])
    rows = {r["model"]: r for r in sel["table"]}
    c = rows["mpf-const"]
    assert c["elpd_diff"] > -2.0 * max(c["dse"], 1.0)
    assert dt.attrs["selected_model"] == sel["best"] == dt.attrs["model"]
    assert json.loads(dt.attrs["model_weights"]) == sel["weights"]


def _medians(tree, name):
    return float(np.median(tree["posterior"][name].values))


@pytest.mark.parametrize("which", ["decelerating", "constant"])
def test_average_within_the_component_spread(which, request):
    _, obj = request.getfixturevalue(which)
    if isinstance(obj, xr.DataTree):
        avg = obj["model_average"]
        sel = json.loads(obj.attrs["model_selection"])
        weights = sel["weights"]
        summ = {k: float(np.median(avg[k].values)) for k in ("ra_g", "dec_g", "vg")}
        sds = {k: float(np.std(avg[k].values)) for k in summ}
        assert avg["vg"].attrs["units"] == "km/s"
        comp = {k: [sel["average"]["summary"][k]["median"]] for k in summ}
    else:
        weights = obj.weights
        summ = {k: obj.average["summary"][k]["median"] for k in ("ra_g", "dec_g", "vg")}
        sds = {k: obj.average["summary"][k]["sd"] for k in summ}
        comp = {k: [_medians(obj.datatrees[m], k) for m in obj.datatrees
                    if weights[m] > 0] for k in summ}
    assert sum(weights.values()) == pytest.approx(1.0)
    for k in summ:
        lo, hi = min(comp[k]), max(comp[k])
        assert lo - 0.1 * sds[k] <= summ[k] <= hi + 0.1 * sds[k]


def _fake_tree(ll, ra, event="e", model="m", seed=0):
    rng = np.random.default_rng(seed)
    nc, nd, npt = ll.shape
    post = xr.Dataset({n: (("chain", "draw"), v + 0.01 * rng.standard_normal((nc, nd)))
                       for n, v in (("ra_g", ra), ("dec_g", 10.0), ("vg", 30.0),
                                    ("v_init", 31.0))})
    for n, u in (("ra_g", "deg"), ("dec_g", "deg"), ("vg", "km/s"), ("v_init", "km/s")):
        post[n].attrs["units"] = u
    ds = xr.Dataset({POINTWISE_VAR: (("chain", "draw", "point"), ll)},
                    coords={"point": [f"A:{k}" for k in range(npt)]})
    ds.attrs["pointwise_data"] = LOS_2D
    t = xr.DataTree.from_dict({"posterior": post, "log_likelihood": ds})
    t.attrs.update({"event": event, "model": model, "converged": 1})
    return t


def test_compare_datatrees_weights_warnings_and_refusals():
    """Hand-made posteriors: a model that predicts every point better takes the weight; an
    influential point gets a Pareto-k warning; mixed data and events are refused."""
    rng = np.random.default_rng(0)
    base = -0.5 * rng.standard_normal((4, 500, 30)) ** 2 - 1.0
    good = _fake_tree(base + 0.5, 100.0, model="good")
    bad = base.copy()
    bad[:, :, 0] = -0.5 * (3.0 + 4.0 * rng.standard_exponential((4, 500))) ** 2   # heavy tail
    poor = _fake_tree(bad, 101.0, model="poor")
    cmp = compare_datatrees({"good": good, "poor": poor}, seed=1)
    assert cmp.best == "good" and cmp.weights["good"] > 0.9
    assert any("Pareto k" in w and w.startswith("poor") for w in cmp.warnings)
    assert cmp.table[0]["model"] == "good" and cmp.table[1]["n_high_k"] >= 1
    avg = model_average({"good": good, "poor": poor}, {"good": 0.5, "poor": 0.5},
                        np.random.default_rng(2), n=4000)
    assert avg["n"]["good"] + avg["n"]["poor"] == 4000
    frac = np.mean(avg["draws"]["ra_g"] > 100.5)
    assert abs(frac - 0.5) < 0.05
    other = _fake_tree(base, 100.0)
    other["log_likelihood"].attrs["pointwise_data"] = "los-1d"
    with pytest.raises(ValidationError, match="different data"):
        compare_datatrees({"good": good, "los": other})
    with pytest.raises(ValidationError, match="different events"):
        compare_datatrees({"good": good, "x": _fake_tree(base, 100.0, event="f")})
    with pytest.raises(ValidationError, match="at least 2"):
        compare_datatrees({"good": good})
    with pytest.raises(ValidationError, match="method"):
        compare_datatrees({"good": good, "poor": poor}, method="bma")


def test_candidates_and_bad_requests(constant):
    ev, _ = constant
    assert tuple(DEFAULT_MODELS) == ("mpf-const", "mpf-linear", "mpf-exp", "flexible")
    assert set(DEFAULT_MODELS) | {"ablation"} <= set(comparable_models())
    assert "ip" not in comparable_models() and "los" not in comparable_models()
    with pytest.raises(ValidationError, match="unknown event model"):
        compare_models(ev, ["mpf-const", "bogus"])
    with pytest.raises(ValidationError, match="each model once"):
        compare_models(ev, ["mpf-const", "mpf-const"])
    with pytest.raises(ValidationError, match="one model"):
        bayes.sample(ev, "auto", priors={})


def test_cli_sample_auto(constant, tmp_path, capsys):
    from bayesmeteor.cli.sample import add_parser
    from bayesmeteor.observations.io import write_event

    ev, _ = constant
    src = tmp_path / "ev.json"
    write_event(ev, src)
    ap = argparse.ArgumentParser()
    sub = ap.add_subparsers()
    add_parser(sub)
    out = tmp_path / "auto.nc"
    args = ap.parse_args(["sample", str(src), "--model", "auto", "--candidates",
                          "mpf-const,mpf-linear", "--weights", "pseudo-bma", "--out", str(out),
                          "--seed", "4", "--max-steps", "400", "--quiet"])
    assert _quiet(args.func, args) == 0
    text = capsys.readouterr().out
    assert "model comparison" in text and "selected:" in text and "mpf-linear" in text
    back = from_netcdf(out)
    assert "model_average" in back.children
    assert json.loads(back.attrs["model_selection"])["method"] == "pseudo-bma"
    bad = ap.parse_args(["sample", str(src), "--candidates", "mpf-const", "--out", str(out)])
    with pytest.raises(ValidationError, match="auto"):
        args.func(bad)


# --------------------------------------------------------------------------- ablation hook

@pytest.fixture(scope="module")
def camo_event():
    from bayesmeteor.simulate.api import simulate_one

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return simulate_one("camo", "DRA", seed=1, index=0)


@pytest.mark.parametrize("opts", [{}, {"magnitude_noise": "white"}, {"magnitudes": "none"}])
def test_ablation_pointwise_sums_to_its_loglike(camo_event, opts):
    from bayesmeteor.inference.likelihoods.ablation import AblationModel

    m = _quiet(AblationModel, camo_event, **opts)
    rng = np.random.default_rng(1)
    sd = np.sqrt(np.diag(m.initial_covariance()))
    th = m.initial_point() + 0.5 * rng.standard_normal((3, m.ndim)) * sd
    pw = m.log_likelihood_pointwise(th)
    assert pw[POINTWISE_VAR].shape == (3, m.t.size)
    total = sum(v.sum(axis=1) for v in pw.values())
    np.testing.assert_allclose(total, [m.log_likelihood(t) for t in th], rtol=1e-10)
    coords = m.pointwise_coords()
    if opts.get("magnitudes") == "none":
        assert "photometry" not in pw
    else:
        k = pw["photometry"].shape[1]
        assert k == (1 if not opts else m.mag_row.size) == len(coords["mag_point"])
    assert m.pointwise_data == LOS_2D


@pytest.mark.slow
def test_flexible_beats_the_parametric_laws_on_a_simulated_camo_meteor(camo_event):
    """A simulated CAMO Draconid (single-body ablation: the deceleration grows along the
    track, which neither a constant speed nor a constant deceleration from an onset follows):
    the flexible model predicts the lines of sight better than mpf-linear by > 2 dse."""
    cmp = _quiet(compare_models, camo_event, TRIO, seed=1)
    rows = {r["model"]: r for r in cmp.table}
    assert cmp.best == "flexible"
    assert rows["mpf-linear"]["elpd_diff"] < -2.0 * rows["mpf-linear"]["dse"]
    assert rows["mpf-const"]["weight"] < 0.01
