"""Render the ablation-posterior coverage campaign (``benchmarks/bench_ablation_likelihood.py
coverage``) as the "Physical ablation posterior" section of docs/reproduction.md, against the
targets of issue 14 part 1.

Inputs: the per-case record files ``benchmarks/results/bench_ablation_coverage_<case>.json``
when present, else the committed digest ``docs/figures/bench_ablation_coverage.json`` (written
by :func:`digest`: per case the summary and, per meteor, what the section needs). Usage::

    python benchmarks/ablation_report.py     # write the digest from the records, print it
    python benchmarks/reproduce_paper.py --ablation-only   # ... and splice it into the page

Per cell (system x shower of the paper's grid, simulator defaults): the V_g bias (posterior
median minus truth: mean +- standard error), lambda_V = RMS of z = error / posterior sd,
lambda_R (the radiant's inflation factor, :func:`bayesmeteor.evaluation.calibration.
calibrate_group`, with its bootstrap interval), the 95 % coverage of V_g, and Paper II's
sigma_R / sigma_V of the posterior medians (3-sigma-clipped RMS of the meteors inside the
failure windows and the convergence cut) beside the best of the paper's eight solvers in the
same cell. Robustness cases (data made with other assumptions) get the calibration columns.
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))

RESULTS = HERE / "results"
SHIPPED = HERE.parent / "docs" / "figures" / "bench_ablation_coverage.json"
TITLE = "## Physical ablation posterior (issue 14, part 1)"
SYSTEMS = ("camo", "moderate", "allsky")
SHOWERS = ("DRA", "GEM", "PER")
TARGETS = {"bias_km_s": 0.03, "lambda": (0.8, 1.25), "ratio_R": 0.8, "ratio_V": 0.7,
           "n": 100}
"""Issue 14's targets: |V_g bias| <= 30 m/s, lambda_V and lambda_R in [0.8, 1.25],
sigma_R <= 0.8x and sigma_V <= 0.7x the paper's best, >= 100 meteors per cell."""
ROBUST_TEXT = {
    "camo-DRA-expatm": "CAMO Draconids, data from an exponential atmosphere (H = 6 km)",
    "camo-DRA-tau2": "CAMO Draconids, luminous efficiency 2 % (the prior's median is 0.7 %)",
    "camo-DRA-frag": "CAMO Draconids, fragmenting body (70/30 split after 30 % mass loss)",
    "moderate-GEM-angles": "moderate Geminids, magnitudes ignored (angles only)",
}


def _case_files() -> dict[str, Path]:
    return {p.stem.removeprefix("bench_ablation_coverage_"): p
            for p in sorted(RESULTS.glob("bench_ablation_coverage_*.json"))}


def _convergence(case: str, rec: dict) -> float | None:
    """The meteor's noise-free convergence angle (deg): recorded by newer runs, else from the
    simulator (deterministic in the case's seed and the meteor's index)."""
    if rec.get("convergence_deg") is not None:
        return float(rec["convergence_deg"])
    from bench_ablation_likelihood import simulate_case

    q = simulate_case(case, rec["index"]).truth.get("max_convergence_angle_deg")
    return None if q is None else float(q)


def meteor_rows(case: str, records: list[dict]) -> list[dict]:
    """Per meteor of a case's coverage records: index, error, the convergence angle (deg) and
    (when it was solved) the radiant error ``theta_deg`` and ``dvg_km_s``."""
    rows = []
    for r in records:
        row = {"index": r["index"], "error": r.get("error"),
               "convergence_deg": _convergence(case, r)}
        c = r.get("calibration")
        if c:
            row |= {"theta_deg": c["theta_deg"], "dvg_km_s": c["dvg_km_s"]}
        rows.append(row)
    return rows


def digest(out: Path | None = None) -> dict:
    """Summaries and per-meteor essentials of every case file in ``benchmarks/results``;
    written to ``out`` (JSON) when given."""
    from bench_ablation_likelihood import summarise

    cases = {}
    for case, path in _case_files().items():
        recs = json.loads(path.read_text())["records"]
        cases[case] = {"summary": summarise(recs), "meteors": meteor_rows(case, recs)}
    data = {"command": "python benchmarks/bench_ablation_likelihood.py coverage --case C -n N",
            "cases": cases}
    if out is not None:
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(json.dumps(data, indent=1, default=float))
    return data


def against_paper(case: str, meteors: list[dict]) -> dict | None:
    """sigma_R, sigma_V (Paper II's statistic) of a grid cell and the paper's best."""
    from bayesmeteor.evaluation.scoring import clipped_rms, criteria_for
    from bayesmeteor.evaluation.tables import paper_values

    system, shower = case.split("-")
    paper = [v for (sy, _, sh), v in paper_values()["accuracy"].items()
             if sy == system and sh == shower]
    if not paper:
        return None
    crit = criteria_for(system, shower)
    th, dv, fail, cut = [], [], 0, 0
    for m in meteors:
        q = m.get("convergence_deg")
        if q is not None and q < crit.min_convergence_deg:   # before the failures, as Paper II
            cut += 1
            continue
        if m.get("error") or m.get("theta_deg") is None \
                or m["theta_deg"] > crit.window_radiant_deg \
                or abs(m["dvg_km_s"]) > crit.window_vg_km_s:
            fail += 1
            continue
        th.append(m["theta_deg"])
        dv.append(m["dvg_km_s"])
    sr, sv = clipped_rms(th), clipped_rms(dv)
    br, bv = min(v[1] for v in paper), min(v[2] for v in paper)
    return {"n_used": len(th), "n_failed": fail, "n_cut": cut, "sigma_R": sr, "best_R": br,
            "ratio_R": sr / br, "sigma_V": sv, "best_V": bv, "ratio_V": sv / bv}


def _lam(s: dict, key: str) -> str:
    v = s.get(key)
    if v is None or not math.isfinite(v):
        return "-"
    ci = s.get(key + "_ci")
    return f"{v:.2f}" + (f" [{ci[0]:.2f}, {ci[1]:.2f}]" if ci else "")


def _bias(s: dict) -> str:
    return f"{1e3 * s['vg_bias_km_s']:+.0f} +- {1e3 * s['vg_bias_se_km_s']:.0f}"


def section(path: Path | None = None, *, write: bool = False) -> tuple[str, dict]:
    """The markdown section and its target checks, from the digest at ``path`` (default: a
    fresh digest of benchmarks/results if there are case files, written to :data:`SHIPPED`
    when ``write``; else the committed one)."""
    if path is None:
        data = digest(SHIPPED if write else None) if _case_files() else (
            json.loads(SHIPPED.read_text()) if SHIPPED.exists() else None)
    else:
        data = json.loads(Path(path).read_text())
    if not data:
        return "", {}
    cases = data["cases"]
    lo, hi = TARGETS["lambda"]
    L = [TITLE, "",
         f"*From `{data['command']}` (resumable; records in benchmarks/results, digest in "
         "docs/figures/bench_ablation_coverage.json), rendered by `python "
         "benchmarks/reproduce_paper.py --ablation-only`.*", "",
         "`solve(event, \"bayes-ablation\")` with its defaults (docs/guide/posterior.md) on "
         "meteors of our simulator (simulator seed 2; CBK single body with heat balance, "
         "NRLMSISE-00: not the fit's kernel, which switches the ablation on smoothly). V_g bias "
         "= posterior median minus truth (m/s, mean +- standard error; every meteor solved, no "
         "convergence cut); MPF-linear: the "
         "classical point solution on the same meteors. lambda_V = RMS of (error / posterior "
         "sd); lambda_R with its 200-bootstrap 95 % interval. sigma_R (deg) and sigma_V "
         "(km/s): Paper II's clipped RMS of the posterior medians inside the failure windows "
         "and the convergence cut, against the best of the paper's eight solvers in the "
         f"cell. Targets: |bias| <= {1e3 * TARGETS['bias_km_s']:.0f} m/s, lambda in "
         f"[{lo}, {hi}], sigma_R <= {TARGETS['ratio_R']}x and sigma_V <= "
         f"{TARGETS['ratio_V']}x the best, >= {TARGETS['n']} meteors per cell.", "",
         "| cell | n | V_g bias (m/s) | MPF-linear bias | lambda_V | lambda_R | V_g in 95 % "
         "| sigma_R (best) | ratio | sigma_V (best) | ratio | targets met |",
         "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    checks = {}
    for sy in SYSTEMS:
        for sh in SHOWERS:
            case = f"{sy}-{sh}"
            d = cases.get(case)
            if not d or not d["summary"].get("n_ok"):
                L.append(f"| {case} | 0 | not run | | | | | | | | | |")
                checks[case] = {"n": 0}
                continue
            s, p = d["summary"], against_paper(case, d["meteors"])
            lr = s.get("lambda_R", math.nan)
            ch = {"n": s["n_ok"], "n_ok": s["n_ok"] >= TARGETS["n"],
                  "bias_ok": abs(s["vg_bias_km_s"]) <= TARGETS["bias_km_s"],
                  "lambda_V_ok": lo <= s["lambda_V"] <= hi,
                  "lambda_R_ok": bool(lo <= lr <= hi),
                  "ratio_R_ok": bool(p and p["ratio_R"] <= TARGETS["ratio_R"]),
                  "ratio_V_ok": bool(p and p["ratio_V"] <= TARGETS["ratio_V"])}
            checks[case] = ch | {"summary": s, "paper": p}
            met = [k.removesuffix("_ok") for k, v in ch.items() if k.endswith("_ok") and v]
            miss = [k.removesuffix("_ok") for k, v in ch.items() if k.endswith("_ok") and not v]
            pr = (f"{p['sigma_R']:.4f} ({p['best_R']:.2f}) | {p['ratio_R']:.2f} | "
                  f"{p['sigma_V']:.3f} ({p['best_V']:.2f}) | {p['ratio_V']:.2f}"
                  if p else "- | - | - | -")
            L.append(f"| {case} | {s['n_ok']} | {_bias(s)} | "
                     f"{1e3 * s['mpf_vg_bias_km_s']:+.0f} | {s['lambda_V']:.2f} | "
                     f"{_lam(s, 'lambda_R')} | {s['cov95_vg']:.2f} | {pr} | "
                     f"{len(met)}/{len(ch) - 1}" + (f" (not: {', '.join(miss)})" if miss
                                                     else "") + " |")
    n_met = sum(all(v for k, v in c.items() if k.endswith("_ok")) for c in checks.values()
                if c.get("n"))
    n_run = sum(1 for c in checks.values() if c.get("n"))
    L += ["", f"Cells meeting every target: {n_met} of 9 ({n_run} run).", ""]
    robust = [c for c in ROBUST_TEXT if c in cases and cases[c]["summary"].get("n_ok")]
    if robust:
        L += ["### Data made with other assumptions (not tuned to)", "",
              "| case | n | V_g bias (m/s) | MPF-linear bias | lambda_V | lambda_R | "
              "V_g in 95 % |", "|---|---|---|---|---|---|---|"]
        for c in robust:
            s = cases[c]["summary"]
            L.append(f"| {ROBUST_TEXT[c]} | {s['n_ok']} | {_bias(s)} | "
                     f"{1e3 * s['mpf_vg_bias_km_s']:+.0f} | {s['lambda_V']:.2f} | "
                     f"{_lam(s, 'lambda_R')} | {s['cov95_vg']:.2f} |")
        L.append("")
    return "\n".join(L) + "\n", {"checks": checks}


def main() -> None:
    text, _ = section(write=True)
    print(text or "no ablation coverage records (run bench_ablation_likelihood.py coverage)")


if __name__ == "__main__":
    main()
