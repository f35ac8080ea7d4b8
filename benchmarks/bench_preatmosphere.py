"""Score the pre-atmosphere correction: V_g bias, sigma_V, lambda_V and lambda_R of los, mc and
mpf-linear without and with ``preatmosphere="auto"``, on meteors the table was not fitted to.

    nice -n 10 python benchmarks/bench_preatmosphere.py    # 100 + 40 per cell, ~25 min, 1 core
    python benchmarks/bench_preatmosphere.py --n 1 --n-robust 1 --quiet       # smoke

Held-out meteors (seeds not used by fit_preatmosphere.py):

* **default**: the simulator's defaults (NRLMSISE-00 at the event's hour, luminous efficiency
  0.7 %, the real showers), every system x shower (camo, moderate, allsky x DRA, GEM, PER),
  ``--n`` meteors each. The same solutions are also corrected without the magnitude term
  (``use_magnitude=False``: the ``no_mag`` entries, what an event without magnitudes gets).
* **robustness** (``--n-robust`` each, camo DRA, moderate GEM, allsky PER), models the table
  was not trained on: an exponential atmosphere (H = 6 km); luminous efficiencies 0.1 and
  8 x 0.7 % (0.07 % and 5.6 %, outside the training range 0.18-2.8 %); a fragmenting body
  (:class:`~bayesmeteor.models.ablation_variants.AblationVariant`: splits 70/30 after 30 % of
  its mass is lost, the camera sees the light-weighted centroid); clock errors on every camera
  including the reference (``reference_clock_error=True``).

MC runs ``--mc-runs`` (default 20) accepted runs to save CPU (Paper II: 100). LoS states no
uncertainty block; "before" uses its formal covariance propagated to the orbit
(:func:`bayesmeteor.results.preatmosphere.formal_uncertainty`). Statistics are those of
:mod:`bayesmeteor.evaluation` (``group_stats``: sigma_V = clipped RMS of dVg over the
non-failed; ``calibrate_group``: lambda_V = RMS of dVg / sigma_Vg and lambda_R over the meteors
the paper's calibration keeps, with 200-bootstrap 95 % intervals; ``lambda_V_nonfailed``
also drops the failures by the V_g window, which the paper's calibration keeps). The V_g bias
is the mean error of the kept meteors with its standard error. Meteors are cached
(benchmarks/results/preatmosphere/bench_*.jsonl: resumable; a table change needs a new
cache). Prints a table, writes benchmarks/results/bench_preatmosphere.json, which
benchmarks/reproduce_paper.py renders into docs/reproduction.md.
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
from preatmosphere_report import rows  # noqa: E402

from bayesmeteor.evaluation.calibration import calibrate_group  # noqa: E402
from bayesmeteor.evaluation.scoring import classify, criteria_for, group_stats  # noqa: E402
from bayesmeteor.models.ablation_variants import AblationVariant  # noqa: E402
from bayesmeteor.results.preatmosphere import correct_solution, load_table  # noqa: E402
from bayesmeteor.simulate.api import simulate  # noqa: E402

METHODS = ("los", "mc", "mpf-linear")
DEFAULT_CELLS = tuple((s, sh) for s in ("camo", "moderate", "allsky")
                      for sh in ("DRA", "GEM", "PER"))
ROBUST_CELLS = (("camo", "DRA"), ("moderate", "GEM"), ("allsky", "PER"))
VARIANTS = {
    "default": {},
    "exponential": {"atm": "exponential"},
    "lum_x0.1": {"lum": 0.1},
    "lum_x8": {"lum": 8.0},
    "fragmenting": {"sim": {"ablation_model": AblationVariant(split_mass_loss=0.3,
                                                              split_fraction=0.7)}},
    "clock_errors": {"sim": {"reference_clock_error": True}},
}
"""Data variants (module docstring); ``no_mag`` is a correction variant of ``default``."""
WHICH = ("before", "after", "after_no_mag")
SEED = 151_000
OUT = Path(__file__).resolve().parent / "results"


def cells(variant: str):
    return DEFAULT_CELLS if variant == "default" else ROBUST_CELLS


def run(args) -> list[dict]:
    table = load_table(args.table)
    atmos = P.atmospheres(["exponential"])
    tag = Path(str(args.table)).stem if args.table != "auto" else "auto"
    cache = P.Cache(args.cache / f"bench_{tag}_mc{args.mc_runs}.jsonl")
    methods = {m: ({"mc_runs": args.mc_runs} if m == "mc" else {}) for m in METHODS}
    correct = {"after": lambda sol, ev: correct_solution(sol, ev, table),
               "after_no_mag": lambda sol, ev: correct_solution(sol, ev, table,
                                                                use_magnitude=False)}
    t0 = time.time()
    for vi, var in enumerate(VARIANTS):
        spec = VARIANTS[var]
        n = args.n if var == "default" else args.n_robust
        opts = dict(spec.get("sim", {}))
        if "atm" in spec:
            opts["atmosphere"] = atmos[spec["atm"]]
        for ci, (s, sh) in enumerate(cells(var)):
            system = P.lum_system(s, spec.get("lum", 1.0))
            for k in range(n):
                key = f"{var}|{s}|{sh}|{k}"
                if key in cache:
                    continue
                try:
                    ev = simulate(system, sh, n=1, seed=SEED + 100 * vi + ci, start=k,
                                  **opts)[0]
                except Exception as exc:  # noqa: BLE001 - a cell nothing passes is a result
                    cache.add({"key": key, "error": f"{type(exc).__name__}: {exc}"})
                    continue
                rec = P.solve_record(ev, methods, seed=k, correct=correct, variant=var,
                                     system=s, shower=sh)
                rec["key"] = key
                cache.add(rec)
            if not args.quiet:
                print(f"  {var} {s} {sh}: {n} meteors ({time.time() - t0:.0f} s)", flush=True)
    return cache.values()


def _stats(rows, system, which) -> dict:
    crit = criteria_for(system)
    errs, cal = [], []
    for r in rows:
        x = r if which == "before" else r.get(which)
        if not x or "error" in x:
            continue
        errs.append(x["errors"])
        c = x["calibration"]
        if c and c.get("vg_ci95_km_s") and None in c["vg_ci95_km_s"]:
            c = dict(c, vg_ci95_km_s=None)   # NaN ends, stored as null by the cache
        cal.append(c)
    if not errs:
        return {"n": 0}
    g = group_stats(errs, crit, n_boot=0)
    c = calibrate_group(cal, errs, crit, n_boot=200, seed=0)
    # the same without the failures by the V_g window too (the paper's selection drops only
    # radiant failures): a method's gross speed failures are counted by F, not by lambda_V
    ok = [i for i, e in enumerate(errs) if classify(e, crit) == "ok"]
    c_ok = calibrate_group([cal[i] for i in ok], [errs[i] for i in ok], crit, n_boot=200,
                           seed=0)
    kept = [e for e in errs if P.kept(e, system) and e.get("dvg_km_s") is not None]
    dvg = np.array([e["dvg_km_s"] for e in kept])
    se = float(np.std(dvg, ddof=1) / math.sqrt(dvg.size)) if dvg.size > 1 else math.nan
    return {"n": len(errs), "n_kept": len(kept), "F": g.F,
            "vg_bias_km_s": float(np.mean(dvg)) if dvg.size else math.nan,
            "vg_bias_se_km_s": se,
            "vg_median_err_km_s": float(np.median(dvg)) if dvg.size else math.nan,
            "sigma_V_km_s": g.sigma_V, "sigma_R_deg": g.sigma_R,
            "lambda_V": c["lambda_V"], "lambda_V_ci": c["lambda_V_ci"],
            "coverage_vg_68": c["coverage_vg_68"], "coverage_vg_95": c["coverage_vg_95"],
            "lambda_R": c["lambda_R"], "lambda_R_ci": c.get("lambda_R_ci"), "n_cal": c["n_vg"],
            "lambda_V_nonfailed": c_ok["lambda_V"], "lambda_V_nonfailed_ci": c_ok["lambda_V_ci"],
            "n_cal_nonfailed": c_ok["n_vg"]}


def summarise(records) -> dict:
    out = {}
    for var in VARIANTS:
        for s, sh in cells(var):
            recs = [r for r in records if r.get("variant") == var and r.get("system") == s
                    and r.get("shower") == sh and "methods" in r]
            for m in METHODS:
                rows = [r["methods"][m] for r in recs if m in r["methods"]
                        and "error" not in r["methods"][m]]
                after = [r["after"] for r in rows if "dv_m_s" in r.get("after", {})]
                out[f"{var}|{s}|{sh}|{m}"] = {
                    "n_meteors": len(recs), "n_solved": len(rows),
                    **{w: _stats(rows, s, w) for w in WHICH
                       if var == "default" or w != "after_no_mag"},
                    "dv_median_m_s": float(np.median([a["dv_m_s"] for a in after]))
                    if after else None,
                    "sigma_dv_median_m_s": float(np.median([a["sigma_dv_m_s"] for a in after]))
                    if after else None,
                    "n_extrapolation_warnings": sum(1 for a in after if a.get("n_warnings")),
                    "true_dv_atm_median_m_s": float(np.median([r["dv_m_s"] for r in recs]))
                    if recs else None}
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--n", type=int, default=100, help="meteors per default cell")
    ap.add_argument("--n-robust", type=int, default=40, help="meteors per robustness cell")
    ap.add_argument("--mc-runs", type=int, default=20, help="accepted Monte Carlo runs")
    ap.add_argument("--table", default="auto", help="correction table (default: shipped)")
    ap.add_argument("--cache", type=Path, default=OUT / "preatmosphere")
    ap.add_argument("--out", type=Path, default=OUT / "bench_preatmosphere.json")
    ap.add_argument("--quiet", action="store_true")
    args = ap.parse_args(argv)
    t0 = time.time()
    res = summarise(run(args))
    print("\n".join(rows(res)))
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(P._clean({
        "n": args.n, "n_robust": args.n_robust, "mc_runs": args.mc_runs, "table": args.table,
        "table_version": load_table(args.table).version,
        "command": "python benchmarks/bench_preatmosphere.py " + " ".join(
            argv if argv is not None else sys.argv[1:]),
        "results": res}), indent=1) + "\n")
    print(f"\nwrote {args.out} ({time.time() - t0:.0f} s; wall-clock times on a shared machine "
          "are noisy)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
