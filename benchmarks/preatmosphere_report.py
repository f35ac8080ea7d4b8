"""Render the pre-atmosphere benchmark (``benchmarks/bench_preatmosphere.py``'s JSON) as the
"Pre-atmosphere correction" section of docs/reproduction.md.

:func:`section` makes the markdown from the JSON; :func:`splice` puts it into an existing page
(replacing a previous version of the section), which is what
``python benchmarks/reproduce_paper.py --preatmosphere-only`` does without re-running the
campaigns; :func:`paper_report.write_page` includes it in a full regeneration.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

HERE = Path(__file__).resolve().parent
_FRESH = HERE / "results" / "bench_preatmosphere.json"
_SHIPPED = HERE.parent / "docs" / "figures" / "bench_preatmosphere.json"
DEFAULT_JSON = _FRESH if _FRESH.exists() else _SHIPPED
"""A fresh benchmark run if there is one, else the committed copy of the run on the page."""
TITLE = "## Pre-atmosphere correction (issue 14, part 2)"
BEFORE = "## Differences larger than the statistical error"
"""The section goes before this heading when the page has no pre-atmosphere section yet."""
TARGET = 1.5
"""The issue's target: corrected lambda_V <= 1.5 in every cell."""
VARIANT_TEXT = {
    "default": "simulator defaults",
    "exponential": "exponential atmosphere (H = 6 km)",
    "lum_x0.1": "luminous efficiency 0.07 % (x0.1, below the training range)",
    "lum_x8": "luminous efficiency 5.6 % (x8, above the training range)",
    "fragmenting": "fragmenting body (70/30 split after 30 % mass loss)",
    "clock_errors": "clock errors on every camera (reference too)",
}


def _fmt(x, f=".3f"):
    return "-" if x is None or (isinstance(x, float) and not math.isfinite(x)) else format(x, f)


def _bias(s: dict) -> str:
    return f"{_fmt(s.get('vg_bias_km_s'))} +- {_fmt(s.get('vg_bias_se_km_s'))}"


def _lam(s: dict, key: str = "lambda_V") -> str:
    ci = s.get(key + "_ci") or [None, None]
    return f"{_fmt(s.get(key), '.2f')} [{_fmt(ci[0], '.2f')}, {_fmt(ci[1], '.2f')}]"


def rows(results: dict, variant: str | None = None) -> list[str]:
    """Markdown table of the results (one row per data variant x system x shower x method),
    only ``variant``'s rows when given."""
    out = ["| data | system | shower | method | n kept | V_g bias km/s before -> after (+- s.e.) "
           "| sigma_V before -> after | lambda_V before -> after [95 % CI] | lambda_V no-mag "
           "| lambda_V after, non-failed | lambda_R before -> after |",
           "|---|---|---|---|---|---|---|---|---|---|---|"]
    for key, v in results.items():
        var, s, sh, m = key.split("|")
        if variant is not None and var != variant:
            continue
        b, a, nm = v.get("before", {}), v.get("after", {}), v.get("after_no_mag", {})
        out.append(
            f"| {var} | {s} | {sh} | {m} | {b.get('n_kept', 0)} -> {a.get('n_kept', 0)} | "
            f"{_bias(b)} -> {_bias(a)} | "
            f"{_fmt(b.get('sigma_V_km_s'))} -> {_fmt(a.get('sigma_V_km_s'))} | "
            f"{_lam(b)} -> {_lam(a)} | {_lam(nm) if nm else '-'} | "
            f"{_lam(a, 'lambda_V_nonfailed') if 'lambda_V_nonfailed' in a else '-'} | "
            f"{_fmt(b.get('lambda_R'), '.2f')} -> {_fmt(a.get('lambda_R'), '.2f')} |")
    return out


def target_summary(results: dict, variant: str = "default") -> dict:
    """Per method: cells of ``variant``, cells whose corrected lambda_V <= TARGET, and whose
    95 % interval reaches TARGET (not excluded); also the uncorrected count."""
    out: dict = {}
    for key, v in results.items():
        var, _, _, m = key.split("|")
        if var != variant:
            continue
        a, b = v.get("after", {}), v.get("before", {})
        e = out.setdefault(m, {"cells": 0, "after_ok": 0, "after_ci_ok": 0, "before_ok": 0,
                               "after_nonfailed_ok": 0})
        e["cells"] += 1
        lam, ci = a.get("lambda_V"), a.get("lambda_V_ci") or [None, None]
        e["after_ok"] += int(lam is not None and lam <= TARGET)
        e["after_ci_ok"] += int(ci[0] is not None and ci[0] <= TARGET)
        e["before_ok"] += int(b.get("lambda_V") is not None and b["lambda_V"] <= TARGET)
        nf = a.get("lambda_V_nonfailed")
        e["after_nonfailed_ok"] += int(nf is not None and nf <= TARGET)
    return out


def section(path: Path | str | None = None) -> tuple[str, dict]:
    """The markdown section and its numbers from the benchmark JSON at ``path`` (default
    :data:`DEFAULT_JSON`); ``("", {})`` when there is none."""
    path = Path(path) if path is not None else DEFAULT_JSON
    if not path.exists():
        return "", {}
    data = json.loads(path.read_text())
    res = data["results"]
    summ = target_summary(res)
    L = [TITLE, "",
         f"*From `{data.get('command', 'python benchmarks/bench_preatmosphere.py')}` "
         f"(table {data.get('table_version', '?')}; {data.get('n')} meteors per default cell, "
         f"{data.get('n_robust')} per robustness cell, MC with {data.get('mc_runs', '?')} "
         "accepted runs), rendered by `python benchmarks/reproduce_paper.py "
         "--preatmosphere-only`.*", "",
         "`solve(..., preatmosphere=\"auto\")` adds the calibrated speed lost before the first "
         "detected point (docs/guide/methods.md). Held-out simulated meteors (seeds the table "
         "was not fitted to); \"before\" is the method as published (LoS: its formal "
         "covariance), \"after\" with the correction and its scatter propagated. V_g bias: "
         "mean error of the kept meteors +- its standard error; lambda_V = RMS of "
         "dV_g / sigma_Vg (1 = honest), lambda_R the radiant's inflation factor, both over "
         "the meteors the paper's calibration keeps, with 200-bootstrap 95 % intervals. "
         "\"no-mag\": the same solutions corrected without the magnitude term "
         "(`use_magnitude=False`, what an event without magnitudes gets). \"non-failed\": "
         "lambda_V without the meteors that fail by the V_g window too (5/1/0.5 km/s; the "
         "paper's selection drops only radiant failures, so a method's gross speed failures "
         "stay in lambda_V). n kept: meteors inside the convergence cut and the radiant window "
         "(of n simulated per cell).", ""]
    L.append(f"Target lambda_V <= {TARGET} (simulator defaults, cells per method): " + "; ".join(
        f"{m}: {e['after_ok']}/{e['cells']} corrected ({e['after_ci_ok']}/{e['cells']} "
        f"within the 95 % interval, {e['after_nonfailed_ok']}/{e['cells']} without the V_g "
        f"failures), {e['before_ok']}/{e['cells']} uncorrected"
        for m, e in summ.items()) + ".")
    L += ["", "### Simulator defaults", ""] + rows(res, "default")
    others = [v for v in VARIANT_TEXT if v != "default"
              and any(k.startswith(v + "|") for k in res)]
    if others:
        L += ["", "### Data made with other assumptions (not tuned to)", "",
              "; ".join(f"**{v}**: {VARIANT_TEXT[v]}" for v in others) + ".", "",
              f"Corrected lambda_V <= {TARGET} (cells per method, all / without the V_g "
              "failures): " + "; ".join(
                  f"{v}: " + ", ".join(f"{m} {e['after_ok']}/{e['cells']} "
                                       f"({e['after_nonfailed_ok']}/{e['cells']})"
                                       for m, e in target_summary(res, v).items())
                  for v in others) + ".", ""]
        for v in others:
            L += rows(res, v)[(0 if v == others[0] else 2):]
    return "\n".join(L) + "\n", {"summary": summ, "source": str(path)}


def splice(page: str, text: str, title: str = TITLE) -> str:
    """``page`` with its section ``title`` (default the pre-atmosphere one) replaced by
    ``text`` (or inserted before the "Differences" heading, else at the end)."""
    lines = page.splitlines()
    if title in lines:
        i = lines.index(title)
        j = next((k for k in range(i + 1, len(lines)) if lines[k].startswith("## ")),
                 len(lines))
        lines[i:j] = text.rstrip("\n").split("\n") + [""]
    elif BEFORE in lines:
        i = lines.index(BEFORE)
        lines[i:i] = text.rstrip("\n").split("\n") + [""]
    else:
        lines += [""] + text.rstrip("\n").split("\n")
    return "\n".join(lines).rstrip() + "\n"


__all__ = ["section", "splice", "rows", "target_summary", "DEFAULT_JSON", "TITLE"]
