"""Speed and calibration of the physical ablation likelihood (``sample(event, "ablation")``).

Sub-commands (each prints a table and merges its figures into
``benchmarks/results/bench_ablation_likelihood.json``):

``eval``
    One log-likelihood evaluation (``Model.log_likelihood``, the sampler's entry point, and the
    numba kernel alone) at the starting point of simulated events with ~100 points: CPU time
    per call (``time.process_time``, best of ``--repeat`` blocks; the machine is shared, so
    wall times are noisy), the number of integration steps (each six right-hand-side
    evaluations) and of points.
``posterior``
    ``bayesmeteor.sample(event, "ablation")`` with its defaults on a CAMO Draconid and a
    moderate-FOV Geminid: wall time (point solution, start fit, sampling and derived
    quantities), steps, walkers, max tau, ESS (bulk, arviz) of the geocentric radiant, V_g and
    v_inf.
``coverage --case NAME -n N``
    ``solve(event, "bayes-ablation")`` on N simulated meteors (simulator seed 2, meteors
    ``--start`` .. ``--start + N - 1``) of a case (below), and per case: the V_g bias (posterior
    median minus truth, mean and its standard error), ``lambda_V = sqrt(mean z^2)`` (z = error
    / posterior sd) and its std, the 68/95 % coverage of the equal-tailed intervals of V_g and
    v_inf, ``lambda_R`` and the radiant's 1/2-sigma coverage
    (:func:`bayesmeteor.evaluation.calibration.calibrate_group`), the classical mpf-linear
    point solution's V_g bias on the same meteors, and the median wall time and ESS.
``report``
    The table of every case stored (the per-meteor records of a case are in
    ``benchmarks/results/bench_ablation_coverage_<case>.json``, so several cases may run at
    once; a case resumes where it stopped).

Every method gets ``reference_station`` = the system's first station when it saw the meteor
(the simulator's true clock; :func:`reference_option`).

Cases (``--case``): the nine cells ``<system>-<shower>`` of the paper's grid (``camo``,
``moderate``, ``allsky`` x ``DRA``, ``GEM``, ``PER``; the simulator's defaults: CBK single body
with Knudsen-Langmuir ablation and heat balance, NRLMSISE-00), and robustness runs on CAMO
Draconids: ``camo-DRA-expatm`` (data from the isothermal exponential atmosphere, H = 6 km,
fitted with MSIS), ``camo-DRA-tau2`` (luminous efficiency 2 % instead of 0.7 %, the prior's
median), ``camo-DRA-frag`` (the body splits 70/30 when it has lost 30 % of its mass; light
centroid and total light observed), ``moderate-GEM-angles`` (magnitudes ignored),
``moderate-GEM-rho`` and ``moderate-GEM-sigma`` (diagnoses
of the moderate-GEM bias: the density prior narrowed to the simulated Geminids' 1000-3000
kg/m^3; a log-normal prior on the ablation coefficient).

``tolerance``
    The sampler's integration tolerances against 1e4 times tighter ones: log-likelihood, V_g
    and v_inf differences over draws of the Laplace start.

Usage::

    nice -n 10 python benchmarks/bench_ablation_likelihood.py eval
    nice -n 10 python benchmarks/bench_ablation_likelihood.py tolerance
    nice -n 10 python benchmarks/bench_ablation_likelihood.py posterior
    nice -n 10 python benchmarks/bench_ablation_likelihood.py coverage --case camo-DRA -n 30
    python benchmarks/bench_ablation_likelihood.py report
"""

from __future__ import annotations

import argparse
import concurrent.futures as cf
import json
import math
import sys
import time
import warnings
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import bayesmeteor as bm  # noqa: E402
from bayesmeteor.inference.priors import Normal, Uniform  # noqa: E402
from bayesmeteor.models.ablation_reference import exponential_atmosphere  # noqa: E402
from bayesmeteor.models.ablation_variants import AblationVariant  # noqa: E402

OUT = Path(__file__).resolve().parent / "results" / "bench_ablation_likelihood.json"
SIM_SEED = 2

CASES = {
    "camo-DRA": ("camo", "DRA", {}, {}),
    "moderate-GEM": ("moderate", "GEM", {}, {}),
    # the other cells of the paper's 3 x 3 (system x shower) grid
    "camo-GEM": ("camo", "GEM", {}, {}),
    "camo-PER": ("camo", "PER", {}, {}),
    "moderate-DRA": ("moderate", "DRA", {}, {}),
    "moderate-PER": ("moderate", "PER", {}, {}),
    "allsky-DRA": ("allsky", "DRA", {}, {}),
    "allsky-GEM": ("allsky", "GEM", {}, {}),
    "camo-DRA-expatm": ("camo", "DRA", {"atmosphere": "exponential"}, {}),
    "camo-DRA-tau2": ("camo", "DRA", {"ablation_model": AblationVariant(lum_eff=0.02)}, {}),
    "camo-DRA-frag": ("camo", "DRA", {"ablation_model": AblationVariant(
        split_mass_loss=0.3, split_fraction=0.7)}, {}),
    "moderate-GEM-angles": ("moderate", "GEM", {}, {"magnitudes": "none"}),
    "allsky-PER": ("allsky", "PER", {}, {}),
    # diagnosis of the moderate-GEM bias: the density prior narrowed to the simulated Geminids'
    # range (not a default: it shows how much of the bias the broad density prior makes)
    "moderate-GEM-rho": ("moderate", "GEM", {}, {"priors": {"ln_rho": Uniform(
        math.log(1000.0), math.log(3000.0))}}),
    # diagnosis: a log-normal prior on the effective ablation coefficient (median 0.05
    # s^2/km^2, a factor 3.3 at 1 sigma: Ceplecha's classes span 0.014-0.21) instead of the flat
    # ln sigma on 0.001-1 s^2/km^2
    "moderate-GEM-sigma": ("moderate", "GEM", {}, {"priors": {"ln_sigma_ref": Normal(
        math.log(0.05e-6), 1.2)}}),
}


def _sim_options(opts: dict) -> dict:
    out = dict(opts)
    if out.get("atmosphere") == "exponential":
        out["atmosphere"] = exponential_atmosphere()
    return out


def simulate_case(case: str, index: int, seed: int = SIM_SEED):
    from bayesmeteor.simulate.api import simulate_one

    system, shower, sim, _ = CASES[case]
    return simulate_one(system, shower, seed=seed, index=index, **_sim_options(sim))


def _load(path: Path = OUT) -> dict:
    return json.loads(path.read_text()) if path.exists() else {}


def _case_file(case: str) -> Path:
    return OUT.parent / f"bench_ablation_coverage_{case}.json"


def _save(key: str, value) -> None:
    data = _load()
    data[key] = value
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(json.dumps(data, indent=1, default=float))


# --------------------------------------------------------------------------- eval

def cmd_eval(args) -> None:
    from bayesmeteor.inference.likelihoods import ablation_kernel as K
    from bayesmeteor.inference.likelihoods.ablation import AblationModel

    rows = []
    for case, idx in (("camo-DRA", 0), ("moderate-GEM", 0), ("moderate-GEM", 1)):
        ev = simulate_case(case, idx, seed=1)
        m = AblationModel(ev)
        x = m.initial_point()
        th = np.ascontiguousarray(x)
        F, Iarr = m._packed
        taus = np.empty(m.t.size)
        st = K._solve(th, F, Iarr, taus)
        m.log_likelihood(x)
        best_py, best_k = [], []
        for _ in range(args.repeat):
            t0 = time.process_time()
            for _ in range(args.calls):
                m.log_likelihood(x)
            best_py.append((time.process_time() - t0) / args.calls * 1e6)
            t0 = time.process_time()
            for _ in range(args.calls):
                K.ablation_loglike_packed(th, F, Iarr)
            best_k.append((time.process_time() - t0) / args.calls * 1e6)
        rows.append({"event": ev.name, "n_points": int(m.t.size),
                     "n_magnitudes": int(m.mag_row.size), "ndim": m.ndim,
                     "integration_steps": int(st[2]), "rhs_evaluations": 6 * int(st[2]),
                     "us_per_eval": min(best_py), "us_kernel": min(best_k),
                     "us_median": float(np.median(best_py))})
    print(f"{'event':28s} {'points':>6s} {'mags':>5s} {'ndim':>4s} {'steps':>5s} "
          f"{'us/eval':>8s} {'kernel':>7s}")
    for r in rows:
        print(f"{r['event']:28s} {r['n_points']:6d} {r['n_magnitudes']:5d} {r['ndim']:4d} "
              f"{r['integration_steps']:5d} {r['us_per_eval']:8.1f} {r['us_kernel']:7.1f}")
    _save("eval", rows)


# --------------------------------------------------------------------------- tolerance

def cmd_tolerance(args) -> None:
    """The sampler's integration tolerances against 100x tighter ones than the start fit's:
    log-likelihood and derived V_g / v_inf differences over draws of the Laplace start."""
    from bayesmeteor.inference.likelihoods import ablation_kernel as K
    from bayesmeteor.inference.likelihoods.ablation import AblationModel
    from bayesmeteor.models.single_body import LINE_ATOL

    rows = []
    for case, idx in (("camo-DRA", 0), ("moderate-GEM", 0), ("moderate-GEM", 1),
                      ("allsky-PER", 0)):
        ev = simulate_case(case, idx, seed=1)
        m = AblationModel(ev)
        x = m.initial_point()
        X = np.random.default_rng(0).multivariate_normal(x, m.initial_covariance(), args.draws)
        ref = m._pack_with(LINE_ATOL * 0.01)
        ll_ref = np.array([K.ablation_loglike_packed(np.ascontiguousarray(t), *ref) for t in X])
        ll = np.array([m._loglike(np.ascontiguousarray(t)) for t in X])
        ok = np.isfinite(ll_ref) & np.isfinite(ll)
        taus = np.empty(m.t.size)
        steps = int(K._solve(np.ascontiguousarray(x), *m._packed, taus)[2])
        steps_ref = int(K._solve(np.ascontiguousarray(x), *ref, taus)[2])
        d_samp = m.derived(X[ok])
        packed = m._packed
        m._packed = ref
        d_ref = m.derived(X[ok])
        m._packed = packed
        dvg = 1e3 * np.nanmax(np.abs(d_samp["vg"] - d_ref["vg"]))
        dvi = 1e3 * np.nanmax(np.abs(d_samp["v_inf"] - d_ref["v_inf"]))
        rows.append({"event": ev.name, "atol_m": float(m.sampling_atol()[0]),
                     "steps": steps, "steps_ref": steps_ref,
                     "dll_max": float(np.max(np.abs(ll[ok] - ll_ref[ok]))),
                     "dvg_max_m_s": float(dvg), "dvinf_max_m_s": float(dvi),
                     "n_draws": int(ok.sum())})
    print(f"{'event':28s} {'atol m':>8s} {'steps':>5s} {'ref':>4s} {'|dll|max':>9s} "
          f"{'dVg m/s':>8s} {'dvinf':>7s}")
    for r in rows:
        print(f"{r['event']:28s} {r['atol_m']:8.1e} {r['steps']:5d} {r['steps_ref']:4d} "
              f"{r['dll_max']:9.2e} {r['dvg_max_m_s']:8.3f} {r['dvinf_max_m_s']:7.3f}")
    _save("tolerance", rows)


# --------------------------------------------------------------------------- posterior

def cmd_posterior(args) -> None:
    import arviz_stats

    rows = []
    for case, idx in (("camo-DRA", 0), ("moderate-GEM", 0), ("moderate-GEM", 1),
                      ("allsky-PER", 0)):
        ev = simulate_case(case, idx, seed=1)
        ref = reference_option(case, ev)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            bm.sample(ev, "ablation", seed=0, max_steps=200, **ref)    # warm the numba caches
            t0 = time.perf_counter()
            c0 = time.process_time()
            dt = bm.sample(ev, "ablation", seed=args.seed, **ref)
            wall, cpu = time.perf_counter() - t0, time.process_time() - c0
        names = ["ra_g", "dec_g", "vg", "v_inf"]
        ess = arviz_stats.ess(dt, var_names=names)
        rows.append({"event": ev.name, "wall_s": wall, "cpu_s": cpu,
                     "n_points": int(sum(st.t_s.size for st in ev.stations)),
                     "n_stations": len(ev.stations),
                     "rhat_max": float(np.max(dt["sample_stats"].attrs.get(
                         "monitored_rhat", [np.nan]))),
                     "n_steps": int(dt.attrs["n_steps"]), "n_walkers": int(dt.attrs["n_walkers"]),
                     "tau_max": float(np.max(dt.attrs["tau"])),
                     "converged": bool(dt.attrs["converged"]),
                     **{f"ess_{k}": float(ess[k]) for k in names}})
    print(f"{'event':28s} {'pts':>4s} {'wall s':>7s} {'cpu s':>6s} {'steps':>6s} {'walk':>4s} "
          f"{'tau':>6s} {'ESS ra':>7s} {'dec':>6s} {'vg':>6s} {'v_inf':>6s} {'R-hat':>6s}")
    for r in rows:
        print(f"{r['event']:28s} {r['n_points']:4d} {r['wall_s']:7.1f} {r['cpu_s']:6.1f} "
              f"{r['n_steps']:6d} "
              f"{r['n_walkers']:4d} {r['tau_max']:6.1f} {r['ess_ra_g']:7.0f} "
              f"{r['ess_dec_g']:6.0f} {r['ess_vg']:6.0f} {r['ess_v_inf']:6.0f} "
              f"{r['rhat_max']:6.3f}")
    _save("posterior", rows)


# --------------------------------------------------------------------------- coverage

def _interval_stats(a, truth):
    a = a[np.isfinite(a)]
    lo68, hi68 = np.quantile(a, [0.16, 0.84])
    lo95, hi95 = np.quantile(a, [0.025, 0.975])
    med, sd = float(np.median(a)), float(np.std(a))
    return {"truth": truth, "median": med, "sd": sd, "z": (med - truth) / sd if sd > 0 else None,
            "in68": bool(lo68 <= truth <= hi68), "in95": bool(lo95 <= truth <= hi95)}


def reference_option(case: str, event) -> dict:
    """``reference_station`` = the system's first station (the simulator's true clock: the
    truth's offsets are relative to it) when it saw the meteor, as a trusted clock would be
    chosen; else the solvers' default. With another reference the whole event's clock is off
    by that station's offset (up to 1 s), and the Earth's rotation over it biases every
    solver (94 m/s in v_inf on one noise-free CAMO Geminid)."""
    from bayesmeteor.simulate.systems import get_system

    ref = get_system(CASES[case][0]).stations[0].id
    return {"reference_station": ref} if ref in event.station_ids else {}


def run_one(case: str, index: int) -> dict:
    from bayesmeteor.evaluation.calibration import calibration_inputs

    _, _, _, model_opts = CASES[case]
    rec = {"case": case, "index": index}
    try:
        ev = simulate_case(case, index)
        tr = ev.truth
        rec["event"] = ev.name
        rec["convergence_deg"] = tr.get("max_convergence_angle_deg")
        ref = reference_option(case, ev)
        rec["reference_station"] = ref.get("reference_station")
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            try:
                mpf = bm.solve(ev, "mpf-linear", min_convergence_deg=0.0,
                               require_overlap=False, uncertainty=False, **ref)
                rec["mpf_dvg_km_s"] = (None if mpf.orbit is None
                                       else mpf.orbit.vg_m_s / 1e3 - tr["vg_km_s"])
            except Exception as exc:  # the baseline may fail where the posterior does not
                rec["mpf_error"] = f"{type(exc).__name__}: {exc}"
            t0 = time.perf_counter()
            sol = bm.solve(ev, "bayes-ablation", seed=index, **model_opts, **ref)
            rec["wall_s"] = time.perf_counter() - t0
        dt = sol.extra["posterior"]
        post = dt["posterior"]
        rec["converged"] = bool(dt.attrs["converged"])
        rec["n_steps"] = int(dt.attrs["n_steps"])
        rec["tau_max"] = float(np.max(dt.attrs["tau"]))
        dv_true = tr["v_init_two_body_km_s"] - tr["v_init_km_s"]
        for key, truth in (("vg", tr["vg_km_s"]), ("v_inf", tr["v_top_km_s"]),
                           ("v_init", tr["v_init_km_s"]), ("dv_before_first_point", dv_true)):
            rec[key] = _interval_stats(np.asarray(post[key].values, float).ravel(), truth)
        rec["ess_vg"] = float(sol.uncertainty["vg_km_s"]["ess_bulk"] or 0.0)
        rec["calibration"] = calibration_inputs(tr, sol)
        rec["solution_dvg_km_s"] = (None if sol.orbit is None
                                    else sol.orbit.vg_m_s / 1e3 - tr["vg_km_s"])
    except Exception as exc:
        rec["error"] = f"{type(exc).__name__}: {exc}"
    return rec


def summarise(records: list[dict]) -> dict:
    from bayesmeteor.evaluation.calibration import calibrate_group

    ok = [r for r in records if "error" not in r]
    out = {"n": len(records), "n_ok": len(ok), "errors": [r["error"] for r in records
                                                           if "error" in r]}
    if not ok:
        return out
    dvg = np.array([r["vg"]["median"] - r["vg"]["truth"] for r in ok])
    z = np.array([r["vg"]["z"] for r in ok], float)
    zi = np.array([r["v_inf"]["z"] for r in ok], float)
    out |= {"vg_bias_km_s": float(np.mean(dvg)),
            "vg_bias_se_km_s": float(np.std(dvg, ddof=1) / math.sqrt(len(dvg)))
            if len(dvg) > 1 else math.nan,
            "vg_rms_err_km_s": float(np.sqrt(np.mean(dvg ** 2))),
            "lambda_V": float(np.sqrt(np.mean(z ** 2))), "lambda_V_std": float(np.std(z)),
            "lambda_v_inf": float(np.sqrt(np.mean(zi ** 2))),
            "cov68_vg": float(np.mean([r["vg"]["in68"] for r in ok])),
            "cov95_vg": float(np.mean([r["vg"]["in95"] for r in ok])),
            "cov68_v_inf": float(np.mean([r["v_inf"]["in68"] for r in ok])),
            "cov95_v_inf": float(np.mean([r["v_inf"]["in95"] for r in ok])),
            "cov95_dv_before": float(np.mean([r["dv_before_first_point"]["in95"]
                                              for r in ok])),
            "dv_before_true_km_s": float(np.mean([r["dv_before_first_point"]["truth"]
                                                  for r in ok])),
            "converged": float(np.mean([r["converged"] for r in ok])),
            "wall_s_median": float(np.median([r["wall_s"] for r in ok])),
            "ess_vg_median": float(np.median([r["ess_vg"] for r in ok]))}
    mpf = [r["mpf_dvg_km_s"] for r in ok if r.get("mpf_dvg_km_s") is not None]
    out["mpf_vg_bias_km_s"] = float(np.mean(mpf)) if mpf else math.nan
    cal = [r["calibration"] for r in ok if r.get("calibration")]
    if len(cal) >= 3:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            st = calibrate_group(cal, n_boot=200)
        out |= {"lambda_R": st["lambda_R"], "lambda_R_ci": st["lambda_R_ci"],
                "cov_radiant_1sigma": st["coverage_1sigma"],
                "cov_radiant_2sigma": st["coverage_2sigma"]}
    return out


def cmd_coverage(args) -> None:
    if args.case not in CASES:
        raise SystemExit(f"unknown case {args.case!r}; choose from {sorted(CASES)}")
    path = _case_file(args.case)
    prev = {r["index"]: r for r in _load(path).get("records", [])}
    todo = [k for k in range(args.start, args.start + args.n) if k not in prev or args.redo]
    t0 = time.perf_counter()
    with cf.ProcessPoolExecutor(max_workers=args.workers) as pool:
        for rec in pool.map(run_one, [args.case] * len(todo), todo):
            prev[rec["index"]] = rec
            dvg = 1e3 * (rec["vg"]["median"] - rec["vg"]["truth"]) if "vg" in rec else 0.0
            msg = rec.get("error") or (f"dVg {dvg:+7.1f}"
                                       f" m/s z {rec['vg']['z']:+.2f}, v_inf z "
                                       f"{rec['v_inf']['z']:+.2f}, {rec['wall_s']:.0f} s")
            print(f"{args.case} {rec['index']:3d}: {msg}", flush=True)
            recs = [prev[k] for k in sorted(prev)]
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_text(json.dumps({"case": args.case, "records": recs,
                                        "summary": summarise(recs)}, indent=1, default=float))
    print(f"{len(todo)} meteors in {time.perf_counter() - t0:.0f} s")
    _print_report({args.case: _load(path)})


def _print_report(cov: dict) -> None:
    print(f"{'case':22s} {'n':>3s} {'bias Vg':>9s} {'+-':>6s} {'MPF bias':>9s} {'lamV':>5s} "
          f"{'lamR':>5s} {'c68 Vg':>6s} {'c95 Vg':>6s} {'c95 vinf':>8s} {'c95 dv':>6s} "
          f"{'wall':>5s} {'ESS':>5s}")
    for case, d in cov.items():
        s = d["summary"]
        if not s.get("n_ok"):
            print(f"{case:22s} {s['n']:3d} no successful run")
            continue
        print(f"{case:22s} {s['n_ok']:3d} {1e3 * s['vg_bias_km_s']:+8.1f}m "
              f"{1e3 * s['vg_bias_se_km_s']:5.1f}m {1e3 * s['mpf_vg_bias_km_s']:+8.1f}m "
              f"{s['lambda_V']:5.2f} {s.get('lambda_R', math.nan):5.2f} "
              f"{s['cov68_vg']:6.2f} {s['cov95_vg']:6.2f} {s['cov95_v_inf']:8.2f} "
              f"{s['cov95_dv_before']:6.2f} {s['wall_s_median']:5.0f} {s['ess_vg_median']:5.0f}")


def _print_against_paper(cov: dict) -> None:
    """sigma_R (geocentric radiant) and sigma_V of the posterior medians (Paper II's statistic:
    RMS after 3-sigma clipping of the meteors inside the failure windows and the convergence
    cut) against the best of the paper's eight solvers in the same cell (issue 14: <= 0.8x and
    <= 0.7x; :func:`ablation_report.against_paper`)."""
    from ablation_report import against_paper, meteor_rows

    print(f"{'case':22s} {'n':>3s} {'F':>2s} {'cut':>3s} {'sigma_R':>8s} {'best':>5s} "
          f"{'ratio':>5s} {'sigma_V':>7s} {'best':>5s} {'ratio':>5s}")
    for case, d in cov.items():
        if len(case.split("-")) != 2:        # robustness variants: no paper counterpart
            continue
        p = against_paper(case, meteor_rows(case, d["records"]))
        if p:
            print(f"{case:22s} {p['n_used']:3d} {p['n_failed']:2d} {p['n_cut']:3d} "
                  f"{p['sigma_R']:8.4f} {p['best_R']:5.2f} {p['ratio_R']:5.2f} "
                  f"{p['sigma_V']:7.3f} {p['best_V']:5.2f} {p['ratio_V']:5.2f}")


def cmd_report(args) -> None:
    data = _load()
    for key in ("eval", "posterior"):
        if key in data:
            print(key, json.dumps(data[key], indent=1, default=float))
    cov = {c: _load(_case_file(c)) for c in CASES if _case_file(c).exists()}
    _print_report(cov)
    _print_against_paper(cov)
    _save("coverage", {c: d["summary"] for c, d in cov.items()})


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    e = sub.add_parser("eval")
    e.add_argument("--repeat", type=int, default=5)
    e.add_argument("--calls", type=int, default=2000)
    t = sub.add_parser("tolerance")
    t.add_argument("--draws", type=int, default=200)
    p = sub.add_parser("posterior")
    p.add_argument("--seed", type=int, default=1)
    c = sub.add_parser("coverage")
    c.add_argument("--case", required=True)
    c.add_argument("-n", type=int, default=30)
    c.add_argument("--start", type=int, default=0)
    c.add_argument("--workers", type=int, default=1)
    c.add_argument("--redo", action="store_true")
    sub.add_parser("report")
    args = ap.parse_args(argv)
    {"eval": cmd_eval, "tolerance": cmd_tolerance, "posterior": cmd_posterior,
     "coverage": cmd_coverage, "report": cmd_report}[args.cmd](args)


if __name__ == "__main__":
    main()
