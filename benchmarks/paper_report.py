"""Write ``docs/reproduction.md`` from the analyses of ``reproduce_paper.py``'s campaigns.

Every table puts our figure, its percentile-bootstrap 95 % interval and the paper's value side
by side; a difference counts as *significant* (marked ``!``) when the paper's value lies
outside our interval. The hand-written discussion (``benchmarks/reproduction_discussion.md``)
is inserted after the generated lists of significant differences, so that the page is
regenerated whole by the script.
"""

from __future__ import annotations

import json
import math
import time
from pathlib import Path

import numpy as np

from bayesmeteor.campaign import ResultStore
from bayesmeteor.evaluation.calibration import fit_truncnorm_paper, sigma_err
from bayesmeteor.evaluation.scoring import (
    classify,
    convergence_study,
    paper_method_name,
)
from bayesmeteor.evaluation.tables import paper_values
from bayesmeteor.jsonable import to_jsonable

HERE = Path(__file__).resolve().parent
DISCUSSION = HERE / "reproduction_discussion.md"
ORDER = ["ip", "los", "los-fhav", "mc", "mpf-const", "mpf-const-fhav", "mpf-linear",
         "mpf-exp", "bayes-ip", "bayes-los", "bayes-mpf-const", "bayes-mpf-linear",
         "bayes-mpf-exp"]
TITLES = {"allsky": "Table 5: all-sky", "moderate": "Table 6: moderate FOV (CAMS-like)",
          "camo": "Table 7: CAMO"}


def _order(methods):
    return sorted(methods, key=lambda m: (ORDER.index(m.replace("-nograv", ""))
                                          if m.replace("-nograv", "") in ORDER else 99, m))


def _f(x, nd=2):
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "-"
    return f"{x:.{nd}f}"


def _table(header, rows) -> str:
    out = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    out += ["| " + " | ".join(str(c) for c in r) + " |" for r in rows]
    return "\n".join(out) + "\n"


MIN_N_SIGMA = 8
"""Fewest non-failed meteors for which a sigma's bootstrap interval is trusted for a flag
(percentile intervals of an RMS from fewer points are much too narrow)."""


def _compare(ours, ci, paper, n_ok):
    """(cell text, significant?) for one sigma: the paper's value outside our bootstrap 95 %
    interval, with at least :data:`MIN_N_SIGMA` non-failed meteors."""
    if ours is None or not math.isfinite(ours):
        return "-", False
    lo, hi = ci if ci else (math.nan, math.nan)
    txt = f"{_f(ours, 3)} [{_f(lo, 3)}, {_f(hi, 3)}]"
    sig = (paper is not None and n_ok >= MIN_N_SIGMA and math.isfinite(lo)
           and not (lo <= paper <= hi))
    return txt + (" !" if sig else ""), sig


def _f_differs(f_ours, n_ours, f_paper, n_paper, alpha=0.05) -> bool:
    """Failure counts differ: two-sided Fisher exact test of f_ours/n_ours against the
    paper's f_paper/n_paper at level ``alpha``."""
    from scipy.stats import fisher_exact

    if n_ours <= 0:
        return False
    p = fisher_exact([[f_ours, n_ours - f_ours], [f_paper, n_paper - f_paper]]).pvalue
    return bool(p < alpha)


# --------------------------------------------------------------------------- tables

def accuracy_section(acc: dict, extra: dict | None, diffs: list) -> str:
    """Tables 5-7: per system, rows solver x shower."""
    pv = paper_values()["accuracy"]
    parts = []
    groups = dict(acc)
    if extra:
        groups.update(extra)
    for sy in ["allsky", "moderate", "camo"]:
        keys = [k for k in groups if k[0] == sy]
        if not keys:
            continue
        rows = []
        for sh in sorted({k[1] for k in keys}):
            for m in _order({k[2] for k in keys if k[1] == sh}):
                s = groups[(sy, sh, m)].to_dict()
                p = pv.get((sy, paper_method_name(m), sh))
                ci = s.get("ci") or {}
                f_ours = f"{s['F']}/{s['n']}"
                f_pct = s["F_percent"]
                f_sig = p is not None and _f_differs(s["F"], s["n"], p[0], 100)
                r_txt, r_sig = _compare(s["sigma_R"], ci.get("sigma_R"), p[1] if p else None,
                                        s["n_ok"])
                v_txt, v_sig = _compare(s["sigma_V"], ci.get("sigma_V"), p[2] if p else None,
                                        s["n_ok"])
                rows.append([sh, paper_method_name(m),
                             f"{f_ours} ({_f(f_pct, 0)} %)" + (" !" if f_sig else ""),
                             f"{p[0]} %" if p else "", r_txt, _f(p[1]) if p else "", v_txt,
                             _f(p[2]) if p else "", _f(s["bias_V"], 3)])
                for name, sig, o, pp in (("F %", f_sig, f_pct, p[0] if p else None),
                                         ("sigma_R", r_sig, s["sigma_R"], p[1] if p else None),
                                         ("sigma_V", v_sig, s["sigma_V"], p[2] if p else None)):
                    if sig:
                        diffs.append({"table": TITLES[sy], "system": sy, "shower": sh,
                                      "method": m, "figure": name, "ours": o, "paper": pp,
                                      "n": s["n"]})
        parts.append(f"### {TITLES[sy]}\n\n" + _table(
            ["shower", "solver", "F ours (kept)", "F paper", "sigma_R ours [95 %]",
             "sigma_R paper", "sigma_V ours [95 %]", "sigma_V paper", "Vg bias ours"], rows))
    return "\n".join(parts)


def fireball_section(acc: dict, diffs: list) -> str:
    pv = paper_values()["fireball"]
    rows = []
    for m in _order({k[2] for k in acc}):
        key = next(k for k in acc if k[2] == m)
        s = acc[key].to_dict()
        ci = s.get("ci") or {}
        p = pv.get(paper_method_name(m)) if not m.endswith("-nograv") else None
        # Paper: failures in % of 74 kept fireballs.
        f_sig = p is not None and _f_differs(s["F"], s["n"], round(p[0] * 0.74), 74)
        r_txt, r_sig = _compare(s["sigma_R"], ci.get("sigma_R"), p[1] if p else None,
                                s["n_ok"])
        v_txt, v_sig = _compare(s["sigma_V"], ci.get("sigma_V"), p[2] if p else None,
                                s["n_ok"])
        rows.append([paper_method_name(m.replace("-nograv", "")) +
                     (" (no gravity)" if m.endswith("-nograv") else ""),
                     f"{s['F']}/{s['n']} ({_f(s['F_percent'], 0)} %)" + (" !" if f_sig else ""),
                     f"{p[0]:.0f} %" if p else "", r_txt, _f(p[1]) if p else "", v_txt,
                     _f(p[2]) if p else "", f"{s['n_filtered']}/{s['n_total']}"])
        for name, sig, o, pp in (("F %", f_sig, s["F_percent"], p[0] if p else None),
                                 ("sigma_R", r_sig, s["sigma_R"], p[1] if p else None),
                                 ("sigma_V", v_sig, s["sigma_V"], p[2] if p else None)):
            if sig:
                diffs.append({"table": "Table 8: fireball", "system": "allsky",
                              "shower": "FIREBALL", "method": m, "figure": name, "ours": o,
                              "paper": pp, "n": s["n"]})
    return _table(["solver", "F ours (kept)", "F paper", "sigma_R ours [95 %]",
                   "sigma_R paper", "sigma_V ours [95 %]", "sigma_V paper",
                   "filtered / simulated"], rows)


def _tn_boot(a: dict, key, n_boot: int, seed: int) -> tuple:
    """Bootstrap 95 % interval of the truncated-normal sigma (Table 9) of one group."""
    crit = a["criteria"][key]
    th, sr = [], []
    for r, e in zip(a["calibration_inputs"][key], a["errors"][key]):
        if r is None or classify(e, crit) == "filtered" or not e.get("ok"):
            continue
        if r["theta_deg"] > crit.window_radiant_deg:
            continue
        th.append(r["theta_deg"])
        sr.append(r["sigma_rad_deg"] if r["sigma_rad_deg"] is not None else math.nan)
    x = sigma_err(th, sr)
    if x.size < 5:
        return math.nan, math.nan
    rng = np.random.default_rng(seed)
    vals = [fit_truncnorm_paper(x[rng.integers(0, x.size, x.size)])["scale"]
            for _ in range(n_boot)]
    return tuple(np.nanquantile(vals, [0.025, 0.975]))


TABLE9_METHODS = ("mc", "mpf-linear", "bayes-los", "bayes-mpf-linear")
"""Methods given Table 9's sigma_err fits (the paper's values only exist for MC)."""


def calibration_section(analyses: dict, n_boot: int, diffs: list) -> tuple[str, str]:
    """Table 9 (:data:`TABLE9_METHODS`, ``n_boot`` resamples for the intervals of its
    truncated-normal sigma) and the calibration of every method with stated uncertainties
    (MC, MPF, Bayesian)."""
    pv = paper_values()["calibration"]
    t9 = []
    groups = [("accuracy", m) for m in TABLE9_METHODS] + [("bayes", m) for m in TABLE9_METHODS]
    for name, method in groups:
        a = analyses.get(name)
        if not a:
            continue
        for key in sorted(k for k in a["calibration"] if k[2] == method):
            sy, sh, _ = key
            c = a["calibration"][key]
            p = pv.get((sy, sh)) if method == "mc" else None
            lo, hi = _tn_boot(a, key, n_boot, 9)
            tn = c["truncnorm"]["scale"]
            sig = (p is not None and c["n_sigma_err"] >= MIN_N_SIGMA and math.isfinite(lo)
                   and not lo <= p[0] <= hi)
            if sig:
                diffs.append({"table": "Table 9", "system": sy, "shower": sh, "method": "mc",
                              "figure": "truncnorm sigma", "ours": tn, "paper": p[0],
                              "n": c["n_sigma_err"]})
            t9.append([paper_method_name(method), sy, sh, c["n_sigma_err"],
                       f"{_f(tn)} [{_f(lo)}, {_f(hi)}]" + (" !" if sig else ""),
                       _f(p[0]) if p else "", f"{_f(c['chi2']['df'])}, {_f(c['chi2']['scale'])}",
                       f"{_f(p[1])}, {_f(p[2])}" if p else "",
                       f"{_f(c['lambda_R'])} [{_f(c['lambda_R_ci'][0])}, "
                       f"{_f(c['lambda_R_ci'][1])}]"])
    table9 = _table(["method", "system", "shower", "n", "truncnorm sigma ours [95 %]", "paper",
                     "chi2 k, scale ours", "paper", "inflation lambda_R [95 %]"], t9)
    rows = []
    for name in ("accuracy", "bayes", "taurids", "fireball"):
        an = analyses.get(name)
        if not an:
            continue
        for key in sorted(an["calibration"], key=lambda k: (k[0], k[1], _order([k[2]])[0])):
            c = an["calibration"][key]
            if not c.get("n_d2"):
                continue
            rows.append([key[0], key[1], paper_method_name(key[2]), c["n_d2"],
                         f"{_f(c['lambda_R'])} [{_f(c['lambda_R_ci'][0])}, "
                         f"{_f(c['lambda_R_ci'][1])}]",
                         _f(c["coverage_1sigma"]), _f(c["coverage_2sigma"]),
                         _f(c["coverage_3sigma"]), _f(c.get("lambda_V")),
                         _f(c.get("coverage_vg_68")), _f(c.get("coverage_vg_95"))])
    cal = _table(["system", "shower", "method", "n", "lambda_R [95 %]", "cov 1s (0.39)",
                  "cov 2s (0.86)", "cov 3s (0.99)", "lambda_V", "cov Vg 1s (0.68)",
                  "cov Vg 2s (0.95)"], rows)
    return table9, cal


def pooled_calibration(analyses: dict) -> dict:
    """Per (method, system), d2 of its three showers pooled: inflation factor and coverages."""
    from bayesmeteor.evaluation.calibration import coverage_2d, inflation_factor

    pooled = {}
    for name in ("accuracy", "bayes"):
        an = analyses.get(name)
        if not an:
            continue
        for key, c in an["calibration"].items():
            d2 = np.asarray(c.get("d2", []), float)
            pooled.setdefault((key[2], key[0]), []).append(d2[np.isfinite(d2)])
    out = {}
    for (m, sy), parts in pooled.items():
        d2 = np.concatenate(parts) if parts else np.array([])
        if d2.size:
            cov = coverage_2d(d2)
            out[f"{m}/{sy}"] = {"method": m, "system": sy, "n": int(d2.size),
                                "lambda_R": inflation_factor(d2), "coverage_1sigma": cov[1],
                                "coverage_2sigma": cov[2], "coverage_3sigma": cov[3]}
    return out


def decomposition_section(out: Path) -> tuple[str, dict]:
    """Where the geocentric radiant error comes from: per (system, shower), LoS's median
    apparent-radiant error next to the geocentric one, the median Vg error and the median
    v_init error against the speed at the first detected point and at the top of the
    atmosphere (180 km, the speed before any drag)."""
    from bayesmeteor.evaluation.scoring import great_circle_deg

    db = out / "accuracy"
    if not (db / "results.sqlite").exists():
        return "", {}
    rows, numbers = [], {}
    with ResultStore(db, readonly=True) as store:
        for sy in ("allsky", "moderate", "camo"):
            for sh in ("DRA", "GEM", "PER"):
                app, geo, dvg, dvi, dvt = [], [], [], [], []
                for r in store.rows(sy, sh, "los"):
                    rec = r["record"] or {}
                    sol, tr = rec.get("solution") or {}, rec.get("truth") or {}
                    e = rec.get("errors") or {}
                    if not e.get("ok") or not sol.get("radiant_apparent"):
                        continue
                    a, ta = sol["radiant_apparent"], tr["radiant_apparent"]
                    app.append(great_circle_deg(a["ra_deg"], a["dec_deg"], ta["ra_deg"],
                                                ta["dec_deg"]))
                    geo.append(e["theta_deg"])
                    dvg.append(e["dvg_km_s"])
                    dvi.append(sol["v_init_km_s"] - tr["v_init_km_s"])
                    dvt.append(sol["v_init_km_s"] - tr["v_top_km_s"])
                if not geo:
                    continue
                med = [float(np.median(x)) for x in (app, geo, dvg, dvi, dvt)]
                numbers[f"{sy}/{sh}"] = dict(zip(("apparent_deg", "geocentric_deg", "dvg_km_s",
                                                  "dv_first_km_s", "dv_top_km_s"), med))
                rows.append([sy, sh, len(geo), _f(med[0], 4), _f(med[1], 4), _f(med[2], 3),
                             _f(med[3], 3), _f(med[4], 3)])
    return _table(["system", "shower", "n", "apparent theta (deg)", "geocentric theta (deg)",
                   "dVg (km/s)", "dv_init vs first point (km/s)",
                   "dv_init vs top of atmosphere (km/s)"], rows), numbers


# --------------------------------------------------------------------------- figures

def taurid_section(out: Path, figdir: Path, make_fig: bool) -> tuple[str, dict]:
    """Semi-major axis of the simulated 2015 Taurids vs each solver's (the paper's fig.)."""
    db = out / "taurids"
    if not (db / "results.sqlite").exists():
        return "", {}
    data = {}
    with ResultStore(db, readonly=True) as store:
        for r in store.rows("allsky", "TAU"):
            rec = r["record"] or {}
            tr = rec.get("truth") or {}
            sol = rec.get("solution") or {}
            a_true = (tr.get("orbit") or {}).get("a_au")
            a_est = (sol.get("orbit") or {}).get("a_au") if sol else None
            if a_true is None:
                continue
            data.setdefault(r["method"], []).append(
                (tr.get("sol_lon_deg"), a_true, a_est if a_est is not None else math.nan))
    stats, rows = {}, []
    for m in _order(data):
        arr = np.array(data[m], float)
        est = arr[:, 2]
        good = np.isfinite(est) & (est > 0)
        inside = np.mean((est[good] >= 2.24) & (est[good] <= 2.28)) if good.any() else math.nan
        da = est[good] - arr[good, 1]
        stats[m] = {"n": int(arr.shape[0]), "n_bound": int(good.sum()),
                    "fraction_in_branch": float(inside),
                    "median_abs_da_au": float(np.median(np.abs(da))) if da.size else math.nan,
                    "iqr_a_au": float(np.subtract(*np.percentile(est[good], [75, 25])))
                    if good.sum() > 1 else math.nan}
        rows.append([paper_method_name(m), stats[m]["n"], stats[m]["n_bound"],
                     _f(stats[m]["fraction_in_branch"]), _f(stats[m]["median_abs_da_au"], 3),
                     _f(stats[m]["iqr_a_au"], 3)])
    text = _table(["solver", "meteors", "bound orbits", "fraction with a in 2.24-2.28 AU",
                   "median abs(a error) (AU)", "IQR of estimated a (AU)"], rows)
    if make_fig and data:
        import matplotlib

        matplotlib.use("Agg", force=False)
        import matplotlib.pyplot as plt

        fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
        for ax, (lo, hi) in zip(axes, ((0.5, 6.0), (2.0, 2.5))):
            first = next(iter(data.values()))
            t = np.array(first, float)
            ax.scatter(t[:, 0], t[:, 1], s=14, c="tab:blue", label="simulated", zorder=3)
            for j, m in enumerate(_order(data)):
                arr = np.array(data[m], float)
                ax.scatter(arr[:, 0], arr[:, 2], s=9, marker="x", color=f"C{j + 1}",
                           label=paper_method_name(m), alpha=0.8)
            for y in (2.24, 2.28):
                ax.axhline(y, color="k", ls="--", lw=0.8)
            ax.set_ylim(lo, hi)
            ax.set_xlabel("solar longitude (deg)")
            ax.set_ylabel("semi-major axis a (AU)")
            ax.grid(alpha=0.3)
        axes[0].legend(fontsize=7, ncol=2)
        axes[0].set_title("2015 Taurids, all-sky: simulated vs estimated a", fontsize=9)
        axes[1].set_title("narrower range (resonant branch 2.24-2.28 AU dashed)", fontsize=9)
        fig.tight_layout()
        fig.savefig(figdir / "taurids_a_vs_sollon.png", dpi=90)
        plt.close(fig)
        text += "\n![Taurids](figures/reproduction/taurids_a_vs_sollon.png)\n"
    return text, stats


def convergence_section(a: dict, nbins: int, figdir: Path, make_fig: bool) -> tuple[str, dict]:
    """Median radiant and Vg error per convergence-angle bin, per 2-station system."""
    from bayesmeteor.evaluation.plots import plot_convergence

    text, numbers = [], {}
    labels = {"allsky_2station": "all-sky (SOMN-like, fig:somn_convergence_angle)",
              "moderate_2station": "moderate FOV (CAMS-like, fig:cams_convergence_angle)",
              "camo_2station": "CAMO (fig:camo_convergence_angle)"}
    for sy in ("allsky_2station", "moderate_2station", "camo_2station"):
        keys = [k for k in a["errors"] if k[0] == sy]
        if not keys:
            continue
        studies = {k[2]: convergence_study(a["errors"][k], nbins=nbins, n_boot=300, seed=3)
                   for k in keys}
        rows = []
        for m in _order(studies):
            errs = [e for e in a["errors"][(sy, "GEM", m)] if e.get("ok")]
            lowq = [e["theta_deg"] for e in errs if e["convergence_deg"] is not None
                    and e["convergence_deg"] < 10]
            highq = [e["theta_deg"] for e in errs if e["convergence_deg"] is not None
                     and e["convergence_deg"] >= 20]
            numbers[f"{sy}/{m}"] = {"median_theta_q_lt_10": float(np.median(lowq))
                                    if lowq else None,
                                    "median_theta_q_ge_20": float(np.median(highq))
                                    if highq else None,
                                    "n_low": len(lowq), "n_high": len(highq)}
            rows.append([paper_method_name(m), len(errs),
                         f"{_f(numbers[f'{sy}/{m}']['median_theta_q_lt_10'], 3)} ({len(lowq)})",
                         f"{_f(numbers[f'{sy}/{m}']['median_theta_q_ge_20'], 3)} ({len(highq)})",
                         _f(float(np.median([e['dvg_km_s'] for e in errs])) if errs else None,
                            3)])
        block = f"**{labels[sy]}**\n\n" + _table(
            ["solver", "solutions", "median theta, Q < 10 deg (n)", "median theta, Q >= 20 deg "
             "(n)", "median dVg (km/s)"], rows)
        if make_fig:
            import matplotlib.pyplot as plt

            fig = plot_convergence(studies, f"{sy} GEM: error vs convergence angle")
            name = f"convergence_{sy}.png"
            fig.savefig(figdir / name, dpi=90)
            plt.close(fig)
            block += f"\n![{sy}](figures/reproduction/{name})\n"
        text.append(block)
    return "\n".join(text), numbers


def accuracy_figures(acc: dict, figdir: Path) -> list[str]:
    """Paper II's accuracy bars (figs. 3, 6, 9), one per system."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    from bayesmeteor.evaluation.plots import plot_accuracy_bars

    names = []
    for sy in ("allsky", "moderate", "camo"):
        if any(k[0] == sy for k in acc):
            fig = plot_accuracy_bars(acc, sy)
            fig.savefig(figdir / f"accuracy_{sy}.png", dpi=90)
            plt.close(fig)
            names.append(f"accuracy_{sy}.png")
    return names


# --------------------------------------------------------------------------- page

def _timing_table(out: Path, report_s: float | None) -> str:
    p = out / "timings.json"
    if not p.exists():
        return ""
    t = json.loads(p.read_text())
    rows = [[k, v["tasks"], f"{v['wall_s'] / 60:.1f}", v["workers"]] for k, v in t.items()]
    total = sum(v["wall_s"] for v in t.values())
    if report_s is not None:
        # Evaluation (bootstrap intervals), report folders, figures and this page.
        rows.append(["evaluation, reports, figures", "", f"{report_s / 60:.1f}", 1])
        total += report_s
    rows.append(["**total**", sum(v["tasks"] for v in t.values()), f"**{total / 60:.1f}**", ""])
    return _table(["experiment", "tasks (meteor x method)", "wall time (min)", "workers"], rows)


def write_page(analyses: dict, out: Path, doc: Path, mode: str, params: dict,
               command: str, t_start: float | None = None,
               preatmosphere_json: Path | None = None) -> None:
    """The whole page (module docstring) and ``OUT/reproduction.json``; ``t_start``
    (``time.perf_counter()`` when the evaluation began) adds the evaluation/report time to the
    timing table; ``preatmosphere_json`` (default benchmarks/results/bench_preatmosphere.json,
    if present) adds the pre-atmosphere section (:mod:`preatmosphere_report`)."""
    from ablation_report import section as ablation_section
    from preatmosphere_report import section as preatmosphere_section

    doc = Path(doc)
    figdir = doc.parent / "figures" / "reproduction"
    make_fig = mode != "smoke"
    if make_fig:
        figdir.mkdir(parents=True, exist_ok=True)
    machine = json.loads((out / "machine.json").read_text()) if (out / "machine.json").exists() \
        else {}
    diffs: list = []
    numbers: dict = {"mode": mode, "params": params, "machine": machine}
    L = ["# Reproduction of Vida et al. (2020, Paper II)", "",
         f"*Generated by `{command}` ({mode} mode) - do not edit by hand; the discussion "
         "comes from `benchmarks/reproduction_discussion.md`.*", ""]
    L += ["## Run", "",
          f"- Mode **{mode}**: {params['n']} meteors per (system, shower) for Tables 5-7, "
          f"{params['n_bayes']} of them also with the posteriors, {params['n_fireball']} "
          f"fireballs, {params['n_conv']} two-station Geminids per system for the "
          f"convergence study ({params['conv_bins']} equal-count bins), "
          f"{params['n_taurid']} Taurids; MC with {params['mc_runs']} accepted runs "
          "(Paper II: 100). Paper II used 100 meteors per cell, 1000 per convergence system.",
          f"- Machine: {machine.get('cpu', '?')}, {machine.get('cores', '?')} cores, "
          f"{machine.get('memory_gib', '?')} GiB; {machine.get('platform', '')}; Python "
          f"{machine.get('python', '')}, numpy {machine.get('numpy', '')}, scipy "
          f"{machine.get('scipy', '')}, numba {machine.get('numba', '')}; bayesmeteor "
          f"{machine.get('bayesmeteor', '')} (git {machine.get('git_commit', '?')}); started "
          f"{machine.get('date_utc', '?')} with {machine.get('workers', '?')} "
          f"{machine.get('executor', '')} workers.",
          "- Intervals are percentile-bootstrap 95 % intervals (1000 resamples of the kept "
          "meteors). **!** marks a significant difference: for sigma_R and sigma_V the paper's "
          f"value outside our interval (only with >= {MIN_N_SIGMA} non-failed meteors); for "
          "the failures F a two-sided Fisher exact test of our F/kept against the paper's "
          "F/100 (Table 8: of 74) at p < 0.05.",
          "- Criteria as Paper II (docs/campaigns.md): failure windows 5/1/0.5 deg and km/s "
          "(all-sky/moderate/CAMO), 0.5/0.5 for the fireball; convergence cuts 15/10/1/5 deg; "
          "sigma = RMS after 3-sigma clipping of the non-failed.", "",
          None]                            # the timing table, filled in at the end
    slot = len(L) - 1
    a = analyses.get("accuracy")
    b = analyses.get("bayes")
    if a:
        L += ["## Solver accuracy (Tables 5-7)", "",
              "Ours: F = failures / kept meteors; sigma_R (deg), sigma_V (km/s) with 95 % "
              "intervals. Paper: failures of 100, sigma_R, sigma_V. The Bayesian rows "
              "(posterior medians) are on the first meteors of the same sets.", "",
              accuracy_section(a["accuracy"], b["accuracy"] if b else None, diffs)]
        numbers["accuracy"] = {"/".join(k): v.to_dict() for k, v in a["accuracy"].items()}
        if make_fig:
            for name in accuracy_figures(a["accuracy"], figdir):
                L.append(f"![{name}](figures/reproduction/{name})")
            L.append("")
        text, dec = decomposition_section(out)
        if text:
            L += ["Where the geocentric radiant error comes from (LoS, medians over the "
                  "meteors with an orbit): the apparent radiant against the geocentric one, "
                  "and the speed errors against the speed at the first detected point and "
                  "before any atmospheric drag. The geocentric radiant inherits the Vg error "
                  "through the zenith attraction, which is largest for slow meteors.", "",
                  text]
            numbers["error_decomposition"] = dec
    if b:
        numbers["bayes"] = {"/".join(k): v.to_dict() for k, v in b["accuracy"].items()}
    f = analyses.get("fireball")
    if f:
        L += ["## Long-duration fireball (Table 8), with and without gravity", "",
              "All-sky system, v0 14 km/s, 30 deg entry, 6.5 s; kept: convergence >= 5 deg "
              "and a total duration >= 4 s (WMPL's code).", "",
              fireball_section(f["accuracy"], diffs)]
        numbers["fireball"] = {"/".join(k): v.to_dict() for k, v in f["accuracy"].items()}
    c = analyses.get("convergence")
    if c:
        text, conv = convergence_section(c, params["conv_bins"], figdir, make_fig)
        L += ["## Accuracy vs convergence angle (two stations, Geminids)", "",
              "Median radiant error theta and median signed Vg error per equal-count bin of "
              "the convergence angle Q, all solutions with an orbit (no window, no filter).",
              "", text]
        numbers["convergence"] = conv
    text, tau = taurid_section(out, figdir, make_fig)
    if text:
        L += ["## The 2015 Taurid resonant branch from all-sky data", "",
              "Simulated meteors all have a in 2.24-2.28 AU; can a solver recover that?", "",
              text]
        numbers["taurids"] = tau
    table9, cal = calibration_section(analyses, params.get("n_boot_table9", 100), diffs)
    L += ["## Error calibration (Table 9) and our uncertainties", "",
          "Table 9: fits to sigma_err = theta / sigma_rad of the MC solutions, and the same for "
          "MPF-linear and our posteriors (truncated normal sigma with a bootstrap interval of "
          f"{params.get('n_boot_table9', 100)} resamples; "
          "chi2 k and scale; no fit below 3 meteors, no interval below 5). For honest errors "
          "sigma_err ~ Rayleigh(1/sqrt 2), whose all-free truncnorm fit is about 1.0-1.1; "
          "lambda_R is the factor the stated radiant sigmas must be multiplied by to be "
          "calibrated (1 = honest).", "", table9, "",
          "Every method with stated uncertainties (coverage of the 1/2/3-sigma radiant "
          "regions, nominal 0.393/0.865/0.989, and of the 1/2-sigma Vg intervals, nominal "
          "0.683/0.954):", "", cal]
    pooled = pooled_calibration(analyses)
    if pooled:
        L += ["Pooled over the three showers of each system (Tables 5-7 meteors):", "",
              _table(["method", "system", "n", "lambda_R", "cov 1s (0.39)", "cov 2s (0.86)",
                      "cov 3s (0.99)"],
                     [[paper_method_name(v["method"]), v["system"], v["n"], _f(v["lambda_R"]),
                       _f(v["coverage_1sigma"]), _f(v["coverage_2sigma"]),
                       _f(v["coverage_3sigma"])] for v in
                      sorted(pooled.values(), key=lambda v: (_order([v["method"]])[0],
                                                             v["system"]))])]
        numbers["pooled_calibration"] = pooled
    text, pre = preatmosphere_section(preatmosphere_json)
    if text:
        L += [text]
        numbers["preatmosphere"] = pre
    text, abl = ablation_section()
    if text:
        L += [text]
        numbers["ablation"] = abl
    L += ["## Differences larger than the statistical error", ""]
    if diffs:
        L += ["Significant differences (criteria under Run):", "",
              _table(["table", "system", "shower", "solver", "figure", "ours", "paper",
                      "kept n"],
                     [[d["table"], d["system"], d["shower"], paper_method_name(d["method"]),
                       d["figure"], _f(d["ours"], 3), _f(d["paper"], 3), d["n"]]
                      for d in diffs])]
    else:
        L += ["None by the criteria under Run.", ""]
    numbers["significant_differences"] = diffs
    if DISCUSSION.exists():
        L += [DISCUSSION.read_text().strip(), ""]
    L[slot] = _timing_table(out, None if t_start is None else time.perf_counter() - t_start)
    doc.parent.mkdir(parents=True, exist_ok=True)
    doc.write_text("\n".join(L).rstrip() + "\n")
    (out / "reproduction.json").write_text(json.dumps(to_jsonable(numbers), indent=1) + "\n")


__all__ = ["write_page"]
