"""Make the pre-atmosphere correction table (bayesmeteor/data/preatmosphere/preatmosphere_v1.json).

    nice -n 10 python benchmarks/fit_preatmosphere.py            # resumable; ~40 min on 1 core
    python benchmarks/fit_preatmosphere.py --n-truth 1 --n-solve 1 --out /tmp/t.json  # smoke

Stages (each meteor is cached in benchmarks/results/preatmosphere/*.jsonl, so an interrupted
run resumes):

1. **Atmosphere (truth only).** For each system (camo, moderate, allsky), meteoroid class
   (porous, cometary, asteroidal: the Draconid, Perseid and Geminid populations), geocentric
   speed (14-68 km/s), atmosphere (WMPL's polynomial and twelve NRLMSISE-00 profiles: four
   seasons x three times of night, F10.7 70/150/250) and luminous efficiency (0.25-4 x 0.7 %),
   ``--n-truth`` meteors: their truth features and ``dv = v_inf - v_b``. Fit per system and
   class (and ``any``, all pooled) ``ln dv`` on the terms, with and without the peak
   magnitude.
2. **Methods (solved).** ``--n-solve`` meteors per system x class x speed, each with an
   atmosphere and luminous efficiency of the training set, solved by ip, los, los-fhav,
   mpf-const, mpf-const-fhav, mpf-linear and mpf-exp; per system and method the term
   ``v_b - v_hat ~ N(c0 + c1 dv_atm, k^2 sigma_hat^2 + s^2)`` on the meteors the calibration
   keeps (convergence cut, radiant inside the failure window).
3. **Held-out checks (truth only)**, written into the table's ``validation``: fresh seeds with
   the simulator's defaults (MSIS at the event's hour, the real showers), an exponential
   atmosphere (H = 6 km), a luminous efficiency proportional to the speed, constant ones
   at the ends of the training range (0.25 and 4 x 0.7 %) and a fragmenting body: mean and sd of the
   normalised residual ``(ln dv - mu) / s`` of the ``any`` entries (0 and 1 if the scatter
   covers them).

A fragmenting body, luminous efficiencies outside the training range and clock errors are
checked on solved meteors by benchmarks/bench_preatmosphere.py.
"""

from __future__ import annotations

import argparse
import datetime
import json
import math
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

import _preatmosphere as P  # noqa: E402

from bayesmeteor._version import __version__  # noqa: E402
from bayesmeteor.models.ablation_variants import AblationVariant  # noqa: E402
from bayesmeteor.results.preatmosphere import Features  # noqa: E402
from bayesmeteor.results.preatmosphere.table import (  # noqa: E402
    TABLE_FORMAT,
    TABLE_VERSION,
    PreatmosphereTable,
    fit_atmosphere_entry,
    fit_method_entry,
)
from bayesmeteor.simulate.api import simulate  # noqa: E402
from bayesmeteor.simulate.showers import get_shower  # noqa: E402
from bayesmeteor.simulate.systems import get_system  # noqa: E402

SYSTEMS = ("camo", "moderate", "allsky")
METHODS = ("ip", "los", "los-fhav", "mpf-const", "mpf-const-fhav", "mpf-linear", "mpf-exp")
ATM_TERMS = {"with_mag": ["1", "ln_v", "ln_v2", "ln_cos_z", "h_b", "h_b2", "m_peak", "m_peak2"],
             "no_mag": ["1", "ln_v", "ln_v2", "ln_cos_z", "h_b", "h_b2"]}
"""Chosen by 5-fold cross-validation on the truth stage: beyond the linear terms, the squares
of the begin height and of the magnitude lower the CV scatter of ln dv from 0.21/0.20/0.25 to
0.18/0.18/0.23 (camo/moderate/allsky); speed-height and angle-height products add < 0.005."""
METHOD_TERMS = ["1", "dv_atm", "decel"]
"""The observed deceleration (v_fhav - v_avg of the solution) lowers the method terms' negative
log-likelihood by 10-130 (camo mpf-linear: 459 -> 327) over ["1", "dv_atm"] alone."""
TRAIN_ATMOS = ("polynomial",) + tuple(P.msis_name(d, f) for d, f in P.MSIS_VARIANTS)
HELD_OUT = {"default": {}, "exponential": {"atm": "exponential"}, "lum_speed": {"lum": "speed"},
            "lum_x0.25": {"lum": 0.25}, "lum_x4": {"lum": 4.0},
            "fragmenting": {"sim": {"ablation_model": AblationVariant(split_mass_loss=0.3,
                                                                      split_fraction=0.7)}}}
"""Held-out checks: the simulator's defaults, an exponential atmosphere, a luminous efficiency
proportional to the speed (0.7 % x v_inf / 30 km/s: 0.55 % for Draconids, 1.4 % for Perseids),
the two ends of the training range of constant luminous efficiencies, and a fragmenting body
(70/30 split after 30 % mass loss; the camera sees the light-weighted centroid)."""
SEED_TRUTH, SEED_SOLVE, SEED_HELD = 141_000, 142_000, 143_000

OUT_DEFAULT = (Path(__file__).resolve().parents[1] / "bayesmeteor" / "data" / "preatmosphere"
               / "preatmosphere_v1.json")
CACHE_DEFAULT = Path(__file__).resolve().parent / "results" / "preatmosphere"


def _git() -> str:
    try:
        return subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True,
                              text=True, cwd=Path(__file__).parent, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return ""


def _sim(system, cls_or_shower, vg, atm, lum, n, seed, start=0, **kw):
    shower = P.training_shower(cls_or_shower, vg) if vg is not None else cls_or_shower
    options = dict(kw, start=start)
    if atm is not None:
        options["atmosphere"] = atm
    return simulate(P.lum_system(system, lum), shower, n=n, seed=seed, **options)


# --------------------------------------------------------------------------- stage 1

def truth_stage(cache: P.Cache, n: int, atmos: dict, quiet: bool) -> None:
    cells = [(s, c, v, a, f) for s in SYSTEMS for c in P.CLASS_BASE for v in P.SPEEDS_KM_S
             for a in TRAIN_ATMOS for f in P.LUM_FACTORS]
    t0 = time.time()
    for i, (s, c, v, a, f) in enumerate(cells):
        key = f"{s}|{c}|{v:g}|{a}|{f:g}|n{n}"
        if key in cache:
            continue
        try:
            evs = _sim(s, c, v, atmos[a], f, n, SEED_TRUTH + i)
        except Exception as exc:  # noqa: BLE001 - a configuration nothing passes
            cache.add({"key": key, "error": f"{type(exc).__name__}: {exc}", "rows": []})
            continue
        rows = [P.truth_record(e, system=s, cls=c, vg=v, atm=a, lum=f) for e in evs]
        cache.add({"key": key, "rows": rows})
        if not quiet:
            print(f"  truth {i + 1}/{len(cells)} {key}  ({time.time() - t0:.0f} s)", flush=True)


def _truth_rows(cache, system=None, cls=None):
    out = []
    for r in cache.values():
        for row in r.get("rows", []):
            if (system is None or row["system"] == system) and (cls is None or row["cls"] == cls):
                out.append(row)
    return out


def fit_atmosphere(cache) -> dict:
    out = {}
    for s in SYSTEMS:
        out[s] = {}
        for c in ("any",) + tuple(P.CLASS_BASE):
            rows = _truth_rows(cache, s, None if c == "any" else c)
            feats = [Features(**r["features"]) for r in rows]
            dv = [r["dv_m_s"] for r in rows]
            out[s][c] = {k: fit_atmosphere_entry(feats, dv, terms) for k, terms in
                         ATM_TERMS.items()}
            for k, e in out[s][c].items():
                e["cv_sigma_ln"] = _cv_sigma(feats, dv, ATM_TERMS[k])
    return out


def _cv_sigma(feats, dv, terms, folds=5) -> float:
    """5-fold cross-validated residual sd of ln dv (the scatter on meteors not fitted)."""
    idx = np.arange(len(feats))
    res = []
    for k in range(folds):
        test = idx % folds == k
        e = fit_atmosphere_entry([f for f, t in zip(feats, test) if not t],
                                 [d for d, t in zip(dv, test) if not t], terms)
        for f, d in zip([f for f, t in zip(feats, test) if t], [d for d, t in zip(dv, test)
                                                                 if t]):
            try:
                x = np.array([_term(f, t) for t in terms])
            except ValueError:
                continue
            res.append(math.log(d) - float(np.dot(e["coef"], x)))
    return float(np.std(res))


def _term(f, t):
    from bayesmeteor.results.preatmosphere.features import design

    return design(f, [t])[0]


# --------------------------------------------------------------------------- stage 2

def solve_stage(cache: P.Cache, n: int, atmos: dict, quiet: bool) -> None:
    cells = [(s, c, v) for s in SYSTEMS for c in P.CLASS_BASE for v in P.SPEEDS_KM_S]
    t0 = time.time()
    for i, (s, c, v) in enumerate(cells):
        for k in range(n):
            key = f"{s}|{c}|{v:g}|{k}"
            if key in cache:
                continue
            # each meteor gets one of the training atmospheres and luminous efficiencies
            a = TRAIN_ATMOS[(i + k) % len(TRAIN_ATMOS)]
            f = P.LUM_FACTORS[(i + 2 * k) % len(P.LUM_FACTORS)]
            try:
                ev = _sim(s, c, v, atmos[a], f, 1, SEED_SOLVE + i, start=k)[0]
            except Exception as exc:  # noqa: BLE001
                cache.add({"key": key, "error": f"{type(exc).__name__}: {exc}"})
                continue
            rec = P.solve_record(ev, METHODS, seed=k, system=s, cls=c, vg=v, atm=a, lum=f)
            rec["key"] = key
            cache.add(rec)
        if not quiet:
            print(f"  solve {i + 1}/{len(cells)} {s} {c} {v:g}  ({time.time() - t0:.0f} s)",
                  flush=True)


def fit_methods(cache, table: PreatmosphereTable) -> dict:
    out = {s: {} for s in SYSTEMS}
    for s in SYSTEMS:
        recs = [r for r in cache.values() if r.get("system") == s and "methods" in r]
        for m in METHODS:
            feats, y, sig, dva = [], [], [], []
            for r in recs:
                mr = r["methods"].get(m)
                if not mr or "error" in mr or not P.kept(mr["errors"], s):
                    continue
                f = Features(**mr["features"])
                c = table.predict(f, s, "any")
                feats.append(f)
                y.append(r["v_b_m_s"] - mr["v_hat_m_s"])
                sig.append(np.nan if mr["sigma_m_s"] is None else mr["sigma_m_s"])
                dva.append(c.atm_mean)
            if len(y) < 12:
                continue
            out[s][m] = fit_method_entry(feats, y, sig, dva, METHOD_TERMS)
            out[s][m]["cv_z_rms"] = _cv_method(feats, y, sig, dva)
    return out


def _cv_method(feats, y, sig, dva, folds=5) -> float:
    """5-fold cross-validated RMS of (y - prediction) / sqrt(k^2 sigma^2 + s^2): the
    lambda_V-like figure of the method term on meteors it was not fitted to."""
    from bayesmeteor.results.preatmosphere.features import design
    from bayesmeteor.results.preatmosphere.table import _clip_terms

    z = []
    idx = np.arange(len(y))
    for k in range(folds):
        test = idx % folds == k
        e = fit_method_entry([f for f, t in zip(feats, test) if not t],
                             [v for v, t in zip(y, test) if not t],
                             [v for v, t in zip(sig, test) if not t],
                             [v for v, t in zip(dva, test) if not t], METHOD_TERMS)
        for i in idx[test]:
            x = _clip_terms(e, METHOD_TERMS, design(feats[i], METHOD_TERMS,
                                                    {"dv_atm_m_s": dva[i]}))
            sd = sig[i] if np.isfinite(sig[i]) and sig[i] > 0 else (e["sigma_fill_m_s"] or 0.0)
            z.append((y[i] - float(np.dot(e["coef"], x)))
                     / math.sqrt((e["k"] * sd) ** 2 + e["s_m_s"] ** 2))
    return float(np.sqrt(np.mean(np.square(z))))


# --------------------------------------------------------------------------- stage 3

def held_out(cache: P.Cache, n: int, atmos: dict, table: PreatmosphereTable) -> dict:
    out = {}
    for name, var in HELD_OUT.items():
        out[name] = {}
        for si, s in enumerate(SYSTEMS):
            for ci, code in enumerate(P.CLASS_BASE.values()):
                key = f"held|{name}|{s}|{code}|n{n}"
                if key not in cache:
                    atm = atmos[var["atm"]] if "atm" in var else None
                    lum = var.get("lum", 1.0)
                    if lum == "speed":
                        lum = P.v_inf_km_s(get_shower(code).vg_km_s) / 30.0
                    try:
                        evs = _sim(s, code, None, atm, lum, n, SEED_HELD + 10 * si + ci,
                                   **var.get("sim", {}))
                        rows = [P.truth_record(e, system=s, cls=code) for e in evs]
                    except Exception as exc:  # noqa: BLE001
                        rows = []
                        print(f"  held-out {key}: {exc}")
                    cache.add({"key": key, "rows": rows})
                rows = cache.rows[key]["rows"]
                z = {"with_mag": [], "no_mag": []}
                for r in rows:
                    f = Features(**r["features"])
                    for variant in z:
                        c = table.predict(f, s, "any", use_magnitude=variant == "with_mag")
                        z[variant].append((math.log(r["dv_m_s"]) - c.atm_ln_mu)
                                          / c.atm_ln_sigma)
                out[name][f"{s}/{code}"] = {
                    "n": len(rows),
                    "dv_median_m_s": float(np.median([r["dv_m_s"] for r in rows]))
                    if rows else None,
                    **{f"z_{k}": {"mean": float(np.mean(v)), "sd": float(np.std(v))}
                       for k, v in z.items() if v}}
    return out


# --------------------------------------------------------------------------- main

def _system_info(name: str) -> dict:
    s = get_system(name)
    st = s.stations[0]
    return {"lim_mag": st.lim_mag, "sigma_arcsec": st.sigma_arcsec, "fps": st.fps,
            "fov_deg": [st.fov_width_deg, st.fov_height_deg], "p0m_w": st.p0m_w,
            "n_stations": len(s.stations)}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--n-truth", type=int, default=2, help="meteors per truth cell")
    ap.add_argument("--n-solve", type=int, default=18, help="solved meteors per "
                    "system x class x speed")
    ap.add_argument("--n-held", type=int, default=40, help="meteors per held-out cell")
    ap.add_argument("--out", type=Path, default=OUT_DEFAULT)
    ap.add_argument("--cache", type=Path, default=CACHE_DEFAULT)
    ap.add_argument("--quiet", action="store_true")
    args = ap.parse_args(argv)
    t0 = time.time()
    atmos = P.atmospheres()
    cache = P.Cache(args.cache / f"truth_n{args.n_truth}.jsonl")
    print("stage 1: atmospheric loss from the truth", flush=True)
    truth_stage(cache, args.n_truth, atmos, args.quiet)
    systems = {s: {"system": _system_info(s), "atmosphere": {}, "methods": {}}
               for s in SYSTEMS}
    for s, classes in fit_atmosphere(cache).items():
        systems[s]["atmosphere"] = classes
    command = "python benchmarks/fit_preatmosphere.py " + " ".join(
        str(a) for a in (argv if argv is not None else sys.argv[1:]))
    data = {
        "format": TABLE_FORMAT, "version": TABLE_VERSION, "table_version": "1.0",
        "created_utc": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
        "bayesmeteor_version": __version__, "git_commit": _git(), "command": command.strip(),
        "definition": {
            "dv": "v_inf - v_hat (m/s), added to a method's v_init at the begin point",
            "v_inf": "speed the meteoroid would have at the begin point without an "
                     "atmosphere: sqrt(V_g^2 + 2 GM / r_b) (simulator: v_init_two_body_km_s)",
            "atmosphere": "ln(v_inf - v_b) ~ N(coef . terms, sigma_ln^2); v_b the true speed "
                          "at the begin point",
            "method": "v_b - v_hat ~ N(coef . terms, k^2 sigma_hat^2 + s_m_s^2); sigma_hat "
                      "the method's stated speed sigma (0 if none)"},
        "training": {
            "systems": list(SYSTEMS), "classes": {c: f"population of {b}" for c, b in
                                                  P.CLASS_BASE.items()},
            "vg_km_s": list(P.SPEEDS_KM_S), "atmospheres": list(TRAIN_ATMOS),
            "lum_eff": [0.007 * f for f in P.LUM_FACTORS], "n_per_truth_cell": args.n_truth,
            "n_solved_per_cell": args.n_solve, "methods": list(METHODS),
            "seeds": {"truth": SEED_TRUTH, "solve": SEED_SOLVE, "held_out": SEED_HELD},
            "n_truth_meteors": len(_truth_rows(cache))},
        "method_aliases": {"mc": "los", "bayes-los": "los-fhav", "bayes-ip": "los-fhav",
                           "bayes-mpf-const": "mpf-const", "bayes-mpf-linear": "mpf-linear",
                           "bayes-mpf-exp": "mpf-exp"},
        "systems": systems}
    table = PreatmosphereTable(data, "(being fitted)")
    print(f"stage 2: method terms from solved meteors ({time.time() - t0:.0f} s)", flush=True)
    scache = P.Cache(args.cache / f"solve_n{args.n_solve}.jsonl")
    solve_stage(scache, args.n_solve, atmos, args.quiet)
    for s, meths in fit_methods(scache, table).items():
        systems[s]["methods"] = meths
    data["training"]["n_solved_meteors"] = sum(1 for r in scache.values() if "methods" in r)
    table = PreatmosphereTable(data, "(being fitted)")
    print(f"stage 3: held-out checks ({time.time() - t0:.0f} s)", flush=True)
    hcache = P.Cache(args.cache / f"held_n{args.n_held}.jsonl")
    data["validation"] = held_out(hcache, args.n_held, atmos, table)
    PreatmosphereTable(data, str(args.out))  # validates
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(data, indent=1) + "\n")
    _print(data)
    print(f"wrote {args.out} ({time.time() - t0:.0f} s)")
    return 0


def _print(data) -> None:
    print("\natmosphere entries (ln dv): sigma_ln fit / 5-fold CV, n")
    for s, e in data["systems"].items():
        for c, v in e["atmosphere"].items():
            print(f"  {s:9s} {c:11s} " + "  ".join(
                f"{k}: {x['sigma_ln']:.3f}/{x['cv_sigma_ln']:.3f} n={x['n']}"
                for k, x in v.items()))
    print("\nmethod terms: coef (m/s), k, s (m/s), n, z_rms (fit / 5-fold CV)")
    for s, e in data["systems"].items():
        for m, x in e["methods"].items():
            print(f"  {s:9s} {m:15s} {np.round(x['coef'], 1)} k={x['k']:.2f} "
                  f"s={x['s_m_s']:.1f} n={x['n']} z_rms={x['z_rms']:.2f} "
                  f"cv={x.get('cv_z_rms', math.nan):.2f}")
    print("\nheld-out (ln dv - mu) / s of the 'any' entries: mean, sd (with mag | no mag)")
    for name, cells in data["validation"].items():
        for k, v in cells.items():
            a, b = v.get("z_with_mag", {}), v.get("z_no_mag", {})
            print(f"  {name:12s} {k:16s} n={v['n']:3d} dv {v['dv_median_m_s'] or 0:6.1f}  "
                  f"{a.get('mean', math.nan):+.2f} {a.get('sd', math.nan):.2f} | "
                  f"{b.get('mean', math.nan):+.2f} {b.get('sd', math.nan):.2f}")


if __name__ == "__main__":
    raise SystemExit(main())
