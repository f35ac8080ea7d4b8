"""Score the pre-atmosphere correction: V_g bias, sigma_V, lambda_V (and the radiant's sigma_R,
lambda_R) of los and mpf-linear without and with ``preatmosphere="auto"``.

    nice -n 10 python benchmarks/bench_preatmosphere.py            # ~30 min on 1 core
    python benchmarks/bench_preatmosphere.py --n 5 --n-robust 3    # quick look

Held-out meteors (seeds not used by fit_preatmosphere.py):

* **default**: the simulator's defaults (NRLMSISE-00 at the event's hour, luminous
  efficiency 0.7 %, the real showers): camo DRA, camo GEM, moderate DRA, moderate GEM, allsky
  PER, ``--n`` meteors each;
* **robustness** (``--n-robust`` each, camo DRA, camo GEM, moderate GEM): an exponential
  atmosphere (H = 6 km), luminous efficiencies 0.25 and 4 x 0.7 % (both outside the training
  range 0.35-1.4 %). No fragmenting body: the simulator has no fragmentation.

LoS states no uncertainty block; "before" uses its formal covariance propagated to the orbit
(:func:`bayesmeteor.results.preatmosphere.formal_uncertainty`). Statistics are those of
:mod:`bayesmeteor.evaluation` (``group_stats``: failures, sigma_V = clipped RMS of dVg over the
non-failed; ``calibrate_group``: lambda_V = RMS of dVg / sigma_Vg over the meteors the paper's
calibration keeps). Prints a table, writes benchmarks/results/bench_preatmosphere.json.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

import _preatmosphere as P  # noqa: E402

from bayesmeteor.evaluation.calibration import calibrate_group  # noqa: E402
from bayesmeteor.evaluation.scoring import criteria_for, group_stats  # noqa: E402
from bayesmeteor.results.preatmosphere import correct_solution, load_table  # noqa: E402
from bayesmeteor.simulate.api import simulate  # noqa: E402

METHODS = ("los", "mpf-linear")
DEFAULT_CELLS = (("camo", "DRA"), ("camo", "GEM"), ("moderate", "DRA"), ("moderate", "GEM"),
                 ("allsky", "PER"))
ROBUST_CELLS = (("camo", "DRA"), ("camo", "GEM"), ("moderate", "GEM"))
VARIANTS = {"default": {}, "exponential": {"atm": "exponential"}, "lum_x0.25": {"lum": 0.25},
            "lum_x4": {"lum": 4.0}}
SEED = 151_000
OUT = Path(__file__).resolve().parent / "results"


def run(args) -> dict:
    table = load_table(args.table)
    atmos = P.atmospheres(["exponential"])
    cache = P.Cache(OUT / "preatmosphere" / f"bench_{Path(str(args.table)).stem}.jsonl")

    def correct(sol, ev):
        return correct_solution(sol, ev, table)

    t0 = time.time()
    jobs = [(v, s, sh, args.n if v == "default" else args.n_robust)
            for v in VARIANTS for s, sh in (DEFAULT_CELLS if v == "default" else ROBUST_CELLS)]
    for vi, (var, s, sh, n) in enumerate(jobs):
        spec = VARIANTS[var]
        opts = {"atmosphere": atmos[spec["atm"]]} if "atm" in spec else {}
        system = P.lum_system(s, spec.get("lum", 1.0))
        for k in range(n):
            key = f"{var}|{s}|{sh}|{k}"
            if key in cache:
                continue
            try:
                ev = simulate(system, sh, n=1, seed=SEED + 100 * vi, start=k, **opts)[0]
            except Exception as exc:  # noqa: BLE001
                cache.add({"key": key, "error": str(exc)})
                continue
            rec = P.solve_record(ev, METHODS, seed=k, correct=correct, variant=var, system=s,
                                 shower=sh)
            rec["key"] = key
            cache.add(rec)
        if not args.quiet:
            print(f"  {var} {s} {sh}: {n} meteors ({time.time() - t0:.0f} s)", flush=True)
    return summarise(cache.values())


def _stats(rows, system, which) -> dict:
    crit = criteria_for(system)
    errs, cal = [], []
    for r in rows:
        x = r if which == "before" else r.get("corrected")
        if not x or "error" in x:
            continue
        errs.append(x["errors"])
        cal.append(x["calibration"])
    if not errs:
        return {"n": 0}
    g = group_stats(errs, crit, n_boot=0)
    c = calibrate_group(cal, errs, crit, n_boot=200, seed=0)
    kept = [e for e in errs if P.kept(e, system) and e.get("dvg_km_s") is not None]
    dvg = np.array([e["dvg_km_s"] for e in kept])
    return {"n": len(errs), "n_kept": len(kept), "F": g.F,
            "vg_bias_km_s": float(np.median(dvg)) if dvg.size else math.nan,
            "vg_mean_err_km_s": float(np.mean(dvg)) if dvg.size else math.nan,
            "sigma_V_km_s": g.sigma_V, "sigma_R_deg": g.sigma_R,
            "lambda_V": c["lambda_V"], "lambda_V_ci": c["lambda_V_ci"],
            "coverage_vg_68": c["coverage_vg_68"], "coverage_vg_95": c["coverage_vg_95"],
            "lambda_R": c["lambda_R"], "n_cal": c["n_vg"]}


def summarise(records) -> dict:
    out = {}
    for var in VARIANTS:
        for s, sh in DEFAULT_CELLS if var == "default" else ROBUST_CELLS:
            recs = [r for r in records if r.get("variant") == var and r.get("system") == s
                    and r.get("shower") == sh and "methods" in r]
            for m in METHODS:
                rows = [r["methods"][m] for r in recs if m in r["methods"]
                        and "error" not in r["methods"][m]]
                dv = [r["corrected"]["dv_m_s"] for r in rows
                      if "corrected" in r and "dv_m_s" in r["corrected"]]
                sd = [r["corrected"]["sigma_dv_m_s"] for r in rows
                      if "corrected" in r and "dv_m_s" in r["corrected"]]
                true_dv = [rec["dv_m_s"] for rec in recs]
                out[f"{var}|{s}|{sh}|{m}"] = {
                    "before": _stats(rows, s, "before"), "after": _stats(rows, s, "after"),
                    "dv_median_m_s": float(np.median(dv)) if dv else None,
                    "sigma_dv_median_m_s": float(np.median(sd)) if sd else None,
                    "true_dv_atm_median_m_s": float(np.median(true_dv)) if true_dv else None}
    return out


def _fmt(x, f=".3f"):
    return "-" if x is None or (isinstance(x, float) and not math.isfinite(x)) else format(x, f)


def print_table(res) -> None:
    print("\n| variant | system | shower | method | n | Vg bias before -> after (km/s) | "
          "sigma_V before -> after | lambda_V before -> after | cov Vg 95 % after | "
          "lambda_R before -> after | dv median (sigma) m/s | true dv_atm m/s |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for key, v in res.items():
        var, s, sh, m = key.split("|")
        b, a = v["before"], v["after"]
        print(f"| {var} | {s} | {sh} | {m} | {a.get('n_kept', 0)} | "
              f"{_fmt(b.get('vg_bias_km_s'))} -> {_fmt(a.get('vg_bias_km_s'))} | "
              f"{_fmt(b.get('sigma_V_km_s'))} -> {_fmt(a.get('sigma_V_km_s'))} | "
              f"{_fmt(b.get('lambda_V'), '.2f')} -> {_fmt(a.get('lambda_V'), '.2f')} | "
              f"{_fmt(a.get('coverage_vg_95'), '.2f')} | "
              f"{_fmt(b.get('lambda_R'), '.2f')} -> {_fmt(a.get('lambda_R'), '.2f')} | "
              f"{_fmt(v['dv_median_m_s'], '.0f')} ({_fmt(v['sigma_dv_median_m_s'], '.0f')}) | "
              f"{_fmt(v['true_dv_atm_median_m_s'], '.0f')} |")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--n", type=int, default=60, help="meteors per default cell")
    ap.add_argument("--n-robust", type=int, default=30, help="meteors per robustness cell")
    ap.add_argument("--table", default="auto", help="correction table (default: shipped)")
    ap.add_argument("--quiet", action="store_true")
    args = ap.parse_args(argv)
    t0 = time.time()
    res = run(args)
    print_table(res)
    OUT.mkdir(parents=True, exist_ok=True)
    path = OUT / "bench_preatmosphere.json"
    path.write_text(json.dumps({"n": args.n, "n_robust": args.n_robust, "table": args.table,
                                "results": res}, indent=1, default=float) + "\n")
    print(f"\nwrote {path} ({time.time() - t0:.0f} s; wall-clock times on a shared machine "
          "are noisy)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
