"""The paper-reproduction script (benchmarks/reproduce_paper.py) on a seconds-long run."""

import json
import math
import sys
from pathlib import Path

import pytest

BENCH = Path(__file__).resolve().parents[1] / "benchmarks"
sys.path.insert(0, str(BENCH))

import paper_report  # noqa: E402
import reproduce_paper  # noqa: E402


def test_specs_cover_the_paper():
    specs = reproduce_paper.build_specs("full")
    acc = specs["accuracy"]
    assert set(acc.systems) == {"camo", "moderate", "allsky"}
    assert set(acc.showers) == {"DRA", "GEM", "PER"}
    assert acc.labels == reproduce_paper.CLASSICAL + ["mc-weighted"] and acc.n == 100
    assert acc.method("mc").options["mc_runs"] == 100
    assert acc.method("mc").options["mc_answer"] == "best"        # Paper I's rule
    assert "mc_answer" not in acc.method("mc-weighted").options    # our default
    fb = specs["fireball"]
    assert fb.showers == ["FIREBALL"]
    assert fb.method("los-nograv").method == "los"
    assert fb.method("los-nograv").options["gravity"] is False
    assert specs["convergence"].n == 1000
    assert set(specs["convergence"].systems) == set(reproduce_paper.CONV_SYSTEMS)
    assert specs["taurids"].showers == ["TAU"]
    # A reduced run's meteors are the first ones of the full run (same seed).
    red = reproduce_paper.build_specs("reduced")
    assert all(red[k].seed == specs[k].seed for k in specs)
    with pytest.raises(SystemExit, match="unknown experiment"):
        reproduce_paper.build_specs("reduced", ["tables"])


def test_significance_rules():
    # Fisher exact: 0/20 vs 1/100 is no evidence; 10/20 vs 1/100 is.
    assert not paper_report._f_differs(0, 20, 1, 100)
    assert paper_report._f_differs(10, 20, 1, 100)
    # A sigma is flagged only with enough meteors and the paper outside the interval.
    n = paper_report.MIN_N_SIGMA
    assert paper_report._compare(0.1, (0.08, 0.12), 0.2, n)[1]
    assert not paper_report._compare(0.1, (0.08, 0.12), 0.11, n)[1]
    assert not paper_report._compare(0.1, (0.08, 0.12), 0.2, n - 1)[1]


def test_smoke_run_writes_the_page(tmp_path):
    out, doc = tmp_path / "run", tmp_path / "docs" / "reproduction.md"
    rc = reproduce_paper.main(["--mode", "smoke", "--only", "fireball", "--out", str(out),
                               "--doc", str(doc), "--executor", "serial", "--workers", "1"])
    assert rc == 0
    text = doc.read_text()
    assert "Table 8" in text and "IP (no gravity)" in text
    assert "| 0.07 |" in text                        # the paper's LoS sigma_R beside ours
    assert "Differences larger than the statistical error" in text
    numbers = json.loads((out / "reproduction.json").read_text())
    assert set(numbers["fireball"]) == {f"allsky/FIREBALL/{m}" for m in
                                        ("ip", "los", "los-fhav", "mc", "ip-nograv",
                                         "los-nograv", "los-fhav-nograv", "mc-nograv")}
    timings = json.loads((out / "timings.json").read_text())
    assert timings["fireball"]["tasks"] == 8


def _bench_json(path):
    def stats(lam, ci, bias, n=12):
        return {"n": n, "n_kept": n, "vg_bias_km_s": bias, "vg_bias_se_km_s": 0.01,
                "sigma_V_km_s": abs(bias) + 0.02, "lambda_V": lam, "lambda_V_ci": ci,
                "lambda_R": 1.1, "lambda_V_nonfailed": min(lam, 1.3),
                "lambda_V_nonfailed_ci": [0.9, 1.5]}

    res = {"default|camo|DRA|los": {"before": stats(9.0, [6.0, 12.0], -0.15),
                                    "after": stats(1.2, [0.9, 1.6], 0.004),
                                    "after_no_mag": stats(1.4, [1.0, 1.9], 0.01)},
           "default|allsky|PER|mc": {"before": stats(3.0, [2.0, 4.5], -0.3),
                                     "after": stats(2.1, [1.4, 3.0], -0.2),
                                     "after_no_mag": stats(2.2, [1.5, 3.1], -0.2)},
           "fragmenting|camo|DRA|los": {"before": stats(8.0, [5.0, 11.0], -0.25),
                                        "after": stats(1.7, [1.6, 1.9], -0.05)}}
    path.write_text(json.dumps({"n": 12, "n_robust": 8, "mc_runs": 20, "table_version": "1.0",
                                "command": "python benchmarks/bench_preatmosphere.py --n 12",
                                "results": res}))
    return path


def test_preatmosphere_section_renders_and_splices(tmp_path):
    import preatmosphere_report as pr

    src = _bench_json(tmp_path / "bench.json")
    text, numbers = pr.section(src)
    assert text.startswith(pr.TITLE)
    # counts against the target: camo los passes, allsky mc does not (its interval reaches 1.5)
    assert numbers["summary"]["los"] == {"cells": 1, "after_ok": 1, "after_ci_ok": 1,
                                         "before_ok": 0, "after_nonfailed_ok": 1}
    assert numbers["summary"]["mc"] == {"cells": 1, "after_ok": 0, "after_ci_ok": 1,
                                        "before_ok": 0, "after_nonfailed_ok": 1}
    assert "| default | camo | DRA | los | 12 -> 12 | -0.150 +- 0.010 -> 0.004 +- 0.010 |" in text
    assert "9.00 [6.00, 12.00] -> 1.20 [0.90, 1.60] | 1.40 [1.00, 1.90] | 1.20 [0.90, 1.50] |" \
        in text
    assert "**fragmenting**" in text and "| fragmenting | camo | DRA | los |" in text
    assert pr.section(tmp_path / "missing.json") == ("", {})
    # into a page: before the differences heading; a second splice replaces, not duplicates
    page = "# P\n\n## A\n\nx\n\n" + pr.BEFORE + "\n\ny\n"
    once = pr.splice(page, text)
    assert once.index(pr.TITLE) < once.index(pr.BEFORE) and "## A\n\nx" in once
    assert pr.splice(once, text) == once
    # the script's --preatmosphere-only writes it into an existing page
    doc = tmp_path / "reproduction.md"
    doc.write_text(page)
    assert reproduce_paper.main(["--preatmosphere-only", "--preatmosphere", str(src),
                                 "--doc", str(doc)]) == 0
    assert doc.read_text() == once
    assert reproduce_paper.main(["--preatmosphere-only", "--preatmosphere",
                                 str(tmp_path / "none.json"), "--doc", str(doc)]) == 1


def _ablation_digest(path):
    """A digest of two grid cells and one robustness case (benchmarks/ablation_report.py)."""
    def summary(n, bias, lam_v, lam_r):
        return {"n": n, "n_ok": n, "vg_bias_km_s": bias, "vg_bias_se_km_s": 0.005,
                "mpf_vg_bias_km_s": -0.2, "lambda_V": lam_v, "lambda_R": lam_r,
                "lambda_R_ci": [lam_r - 0.1, lam_r + 0.1], "cov95_vg": 0.95}

    def meteors(n, theta, dv, conv=30.0):
        return [{"index": k, "error": None, "theta_deg": theta * (1 + (k % 2)),
                 "dvg_km_s": dv * (-1) ** k, "convergence_deg": conv} for k in range(n)]

    cases = {
        # passes everything: 100 meteors, small bias, lambdas near 1, RMS well below the best
        "camo-DRA": {"summary": summary(100, -0.005, 1.0, 1.05), "meteors": meteors(100, 0.004,
                                                                                     0.02)},
        # biased, too few meteors, and every meteor below the moderate convergence cut
        "moderate-GEM": {"summary": summary(20, 0.05, 0.95, 1.1),
                         "meteors": meteors(20, 0.01, 0.05, conv=5.0)},
        "camo-DRA-frag": {"summary": summary(4, 0.06, 3.8, 2.5), "meteors": []},
    }
    path.write_text(json.dumps({"command": "bench", "cases": cases}))
    return path


def test_ablation_section_renders_and_checks_targets(tmp_path):
    import ablation_report as ar
    import preatmosphere_report as pr

    text, numbers = ar.section(_ablation_digest(tmp_path / "digest.json"))
    assert text.startswith(ar.TITLE)
    ch = numbers["checks"]
    camo = ch["camo-DRA"]
    assert all(v for k, v in camo.items() if k.endswith("_ok"))
    # clipped RMS of 0.004/0.008 deg: sqrt(mean(theta^2)) against the paper's best 0.02
    assert camo["paper"]["sigma_R"] == pytest.approx(math.sqrt((0.004 ** 2 + 0.008 ** 2) / 2))
    assert camo["paper"]["ratio_V"] == pytest.approx(0.02 / camo["paper"]["best_V"])
    mod = ch["moderate-GEM"]
    assert not mod["n_ok"] and not mod["bias_ok"] and mod["lambda_V_ok"]
    assert mod["paper"]["n_cut"] == 20 and mod["paper"]["n_used"] == 0
    assert ch["allsky-PER"] == {"n": 0}
    assert "| allsky-PER | 0 | not run |" in text
    assert "Cells meeting every target: 1 of 9 (2 run)." in text
    assert "fragmenting body" in text and "| 3.80 | 2.50 [2.40, 2.60] |" in text
    page = "# P\n\n" + pr.BEFORE + "\n"
    once = pr.splice(page, text, ar.TITLE)
    assert once.index(ar.TITLE) < once.index(pr.BEFORE)
    assert pr.splice(once, text, ar.TITLE) == once
