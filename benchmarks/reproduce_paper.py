"""Reproduce Vida et al. (2020, Paper II) end to end and write ``docs/reproduction.md``.

Experiments (each a resumable campaign, :mod:`bayesmeteor.campaign`, in ``OUT/<name>/``):

============  ===========================================================================
accuracy      Tables 5-7: camo, moderate, allsky x DRA, GEM, PER x n meteors x the 8
              classical solvers (ip, los, los-fhav, mc, mpf-const, mpf-const-fhav,
              mpf-linear, mpf-exp); Table 9 from its MC (and MPF) uncertainties
bayes         the same meteors (the first ``n_bayes`` of each cell) with our posteriors
              (bayes-los; full mode also bayes-mpf-linear): accuracy, calibration
fireball      Table 8: the long all-sky fireball, ip/los/los-fhav/mc, also without
              gravity compensation (``*-nograv``)
convergence   the 2-station GEM convergence-angle study per system (the paper's figures
              fig:somn_convergence_angle, fig:cams_convergence_angle,
              fig:camo_convergence_angle)
taurids       the 2015 Taurid resonant branch on the all-sky system: can a solver recover
              a in 2.24-2.28 AU (fig:2015taurids_lasun_a_comparison)?
============  ===========================================================================

Modes (``--mode``): ``full`` is the paper's size (100 meteors per cell, 1000 per convergence
system, MC with 100 runs); ``reduced`` (default) is sized to finish in under 20 minutes on 2
cores so that it can be re-run often; ``smoke`` is a seconds-long check of the machinery (used
by the tests). Meteor k of a (system, shower) is ``bayesmeteor.simulate_one(system, shower,
SEED, k)`` in every mode, so a reduced run's meteors are the first ones of the full run.

Usage::

    python benchmarks/reproduce_paper.py                       # reduced, 2 workers
    python benchmarks/reproduce_paper.py --mode full --workers 8
    python benchmarks/reproduce_paper.py --report-only         # re-write the page from OUT
    python benchmarks/reproduce_paper.py --only fireball,taurids
    python benchmarks/reproduce_paper.py --preatmosphere-only  # the pre-atmosphere section
    python benchmarks/reproduce_paper.py --ablation-only       # the ablation-posterior section

An interrupted run resumes where it stopped (same command). The page is written to
``docs/reproduction.md`` (``--doc``), its figures to ``docs/figures/reproduction/`` and the
numbers to ``OUT/reproduction.json``; the complete campaign reports (every table, CSV and
figure) are in ``OUT/<experiment>/report/``. The pre-atmosphere section comes from
``benchmarks/bench_preatmosphere.py``'s JSON (``--preatmosphere``), rendered by
``benchmarks/preatmosphere_report.py``; the ablation-posterior section from the coverage
records of ``benchmarks/bench_ablation_likelihood.py`` (``benchmarks/ablation_report.py``).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import time
from datetime import UTC, datetime
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from bayesmeteor.campaign import CampaignSpec, evaluate_campaign, run_campaign  # noqa: E402

SEED = 2020
CLASSICAL = ["ip", "los", "los-fhav", "mc", "mpf-const", "mpf-const-fhav", "mpf-linear",
             "mpf-exp"]
SYSTEMS = ["camo", "moderate", "allsky"]
SHOWERS = ["DRA", "GEM", "PER"]
CONV_SYSTEMS = ["allsky_2station", "moderate_2station", "camo_2station"]
CONV_METHODS = ["ip", "los", "los-fhav", "mc", "mpf-const", "mpf-linear", "mpf-exp"]
TAURID_METHODS = ["ip", "los", "los-fhav", "mc", "mpf-const", "mpf-linear", "bayes-los"]

MODES = {
    "full": {"n": 100, "n_bayes": 30, "bayes": ["bayes-los", "bayes-mpf-linear"],
             "n_fireball": 100, "n_conv": 1000, "n_taurid": 100, "mc_runs": 100,
             "conv_bins": 30, "n_boot": 1000, "n_boot_table9": 200},
    "reduced": {"n": 20, "n_bayes": 3, "bayes": ["bayes-los"], "n_fireball": 12, "n_conv": 36,
                "n_taurid": 20, "mc_runs": 15, "conv_bins": 9, "n_boot": 1000,
                "n_boot_table9": 100},
    "smoke": {"n": 1, "n_bayes": 1, "bayes": ["bayes-los"], "n_fireball": 1, "n_conv": 3,
              "n_taurid": 1, "mc_runs": 3, "conv_bins": 2, "n_boot": 50, "n_boot_table9": 20},
}
"""Sizes per mode. ``mc_runs``: accepted Monte Carlo runs per MC solve (Paper II: 100; the
reduced mode's 15 give its sigmas to ~19 % and its solutions the same centre). ``bayes``: the
posteriors run on the first ``n_bayes`` meteors of every cell (bayes-mpf-linear costs 10-100 s
per meteor where the deceleration is not resolved, so only the full mode has it).
``n_boot_table9``: resamples of the truncated-normal fits' intervals (each refit takes ~0.1 s).
"""

BAYES_OPTIONS = {"progress": False}
"""Sampler options of the Bayesian methods (defaults of :func:`bayesmeteor.sample`)."""


def build_specs(mode: str, only=None) -> dict[str, CampaignSpec]:
    """The campaign of every experiment (module docstring) at the sizes of ``mode``."""
    p = MODES[mode]
    # "mc" is Paper I's method (the run with the smallest timing cost); "mc-weighted" is our
    # default answer (timing-likelihood weighted runs), beside it in the accuracy tables.
    mc = {"mc_runs": p["mc_runs"], "mc_answer": "best"}
    specs = {
        "accuracy": CampaignSpec(
            name="accuracy", systems=SYSTEMS, showers=SHOWERS, n=p["n"], seed=SEED,
            methods=[{"label": m, "method": m, "options": mc if m == "mc" else {}}
                     for m in CLASSICAL]
            + [{"label": "mc-weighted", "method": "mc", "options": {"mc_runs": p["mc_runs"]}}]),
        "bayes": CampaignSpec(
            name="bayes", systems=SYSTEMS, showers=SHOWERS, n=p["n_bayes"], seed=SEED,
            methods=[{"label": m, "method": m, "options": dict(BAYES_OPTIONS)}
                     for m in p["bayes"]]),
        "fireball": CampaignSpec(
            name="fireball", systems=["allsky"], showers=["FIREBALL"], n=p["n_fireball"],
            seed=SEED,
            methods=[{"label": m, "method": m, "options": mc if m == "mc" else {}}
                     for m in ("ip", "los", "los-fhav", "mc")]
            + [{"label": f"{m}-nograv", "method": m,
                "options": {"gravity": False, **(mc if m == "mc" else {})}}
               for m in ("ip", "los", "los-fhav", "mc")]),
        "convergence": CampaignSpec(
            name="convergence", systems=CONV_SYSTEMS, showers=["GEM"], n=p["n_conv"],
            seed=SEED,
            methods=[{"label": m, "method": m, "options": mc if m == "mc" else {}}
                     for m in CONV_METHODS]),
        "taurids": CampaignSpec(
            name="taurids", systems=["allsky"], showers=["TAU"], n=p["n_taurid"], seed=SEED,
            methods=[{"label": m, "method": m,
                      "options": mc if m == "mc" else dict(BAYES_OPTIONS)
                      if m.startswith("bayes") else {}} for m in TAURID_METHODS]),
    }
    if only:
        unknown = set(only) - set(specs)
        if unknown:
            raise SystemExit(f"unknown experiment(s) {sorted(unknown)}; known: {list(specs)}")
        specs = {k: v for k, v in specs.items() if k in only}
    return specs


def machine_info() -> dict:
    """What the run ran on (CPU model, cores, memory, Python and key package versions)."""
    import numba
    import numpy
    import scipy

    import bayesmeteor

    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    mem = None
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemTotal"):
                mem = round(int(line.split()[1]) / 1024**2, 1)
    except OSError:
        pass
    try:
        commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT,
                                capture_output=True, text=True, timeout=10).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        commit = ""
    return {"cpu": cpu, "cores": os.cpu_count(), "memory_gib": mem,
            "platform": platform.platform(), "python": platform.python_version(),
            "numpy": numpy.__version__, "scipy": scipy.__version__, "numba": numba.__version__,
            "bayesmeteor": bayesmeteor.__version__, "git_commit": commit}


def run_experiments(specs: dict, out: Path, workers: int, executor: str) -> dict:
    """Run (or resume) every campaign; returns ``{name: run summary}`` with wall times (a
    resumed run adds to the stored time)."""
    times_path = out / "timings.json"
    times = json.loads(times_path.read_text()) if times_path.exists() else {}
    for name, spec in specs.items():
        print(f"== {name}: {len(spec.tasks())} tasks", file=sys.stderr, flush=True)
        summary = run_campaign(spec, out / name, executor=executor, workers=workers)
        prev = times.get(name, {})
        ran = summary["ran"]
        times[name] = {"tasks": summary["tasks"], "errors_last_run": summary["errors"],
                       "wall_s": prev.get("wall_s", 0.0) + summary["elapsed_s"] * (ran > 0),
                       "worker_failures": len(summary["worker_failures"]),
                       "executor": summary["executor"], "workers": workers}
        times_path.write_text(json.dumps(times, indent=1) + "\n")
    return times


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--mode", choices=list(MODES), default="reduced")
    ap.add_argument("--out", type=Path, default=None,
                    help="campaign folder (default runs/paper_<mode>)")
    ap.add_argument("--doc", type=Path, default=ROOT / "docs" / "reproduction.md",
                    help="the page to write (figures go to <its folder>/figures/reproduction)")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--executor", default="process", choices=["serial", "process", "dask"])
    ap.add_argument("--only", default=None, help="comma-separated experiments")
    ap.add_argument("--report-only", action="store_true", help="do not run; re-write the page")
    ap.add_argument("--preatmosphere", type=Path, default=None,
                    help="JSON of benchmarks/bench_preatmosphere.py (default "
                         "benchmarks/results/bench_preatmosphere.json, if present)")
    ap.add_argument("--preatmosphere-only", action="store_true",
                    help="only re-render the pre-atmosphere section into the existing page "
                         "(no campaign is run or read)")
    ap.add_argument("--ablation-only", action="store_true",
                    help="only re-render the ablation-posterior section into the existing "
                         "page (from the coverage records; no campaign is run or read)")
    args = ap.parse_args(argv)

    from paper_report import write_page  # benchmarks/paper_report.py

    if args.preatmosphere_only:
        return _preatmosphere_only(args.doc, args.preatmosphere)
    if args.ablation_only:
        return _ablation_only(args.doc)

    out = args.out or ROOT / "runs" / f"paper_{args.mode}"
    out.mkdir(parents=True, exist_ok=True)
    only = args.only.split(",") if args.only else None
    specs = build_specs(args.mode, only)
    t0 = time.perf_counter()
    if not args.report_only:
        info = machine_info()
        info["date_utc"] = datetime.now(UTC).isoformat(timespec="seconds")
        info["workers"], info["executor"] = args.workers, args.executor
        (out / "machine.json").write_text(json.dumps(info, indent=1) + "\n")
        run_experiments(specs, out, args.workers, args.executor)
    p = MODES[args.mode]
    t_report = time.perf_counter()
    analyses = {}
    for name in build_specs(args.mode):
        if not (out / name / "results.sqlite").exists():
            continue
        # The campaign reports' own figures (a hexbin per group, ...) only in full mode: the
        # page draws its figures itself.
        analyses[name] = evaluate_campaign(out / name, n_boot=p["n_boot"], seed=SEED,
                                           figures=args.mode == "full")["analysis"]
    write_page(analyses, out, args.doc, args.mode, MODES[args.mode], argv_text(args),
               t_start=t_report, preatmosphere_json=args.preatmosphere)
    print(f"wrote {args.doc} ({time.perf_counter() - t0:.0f} s)", file=sys.stderr)
    return 0


def _preatmosphere_only(doc: Path, path: Path | None) -> int:
    """Re-render the pre-atmosphere section of ``doc`` from the benchmark JSON."""
    from preatmosphere_report import DEFAULT_JSON, section, splice

    text, _ = section(path)
    if not text:
        print(f"no pre-atmosphere benchmark JSON at {path or DEFAULT_JSON}: run "
              "benchmarks/bench_preatmosphere.py first", file=sys.stderr)
        return 1
    page = doc.read_text() if doc.exists() else ""
    doc.parent.mkdir(parents=True, exist_ok=True)
    doc.write_text(splice(page, text))
    print(f"wrote the pre-atmosphere section of {doc}", file=sys.stderr)
    return 0


def _ablation_only(doc: Path) -> int:
    """Re-render the ablation-posterior section of ``doc`` from the coverage records."""
    from ablation_report import TITLE, section
    from preatmosphere_report import splice

    text, _ = section(write=True)
    if not text:
        print("no ablation coverage records: run benchmarks/bench_ablation_likelihood.py "
              "coverage first", file=sys.stderr)
        return 1
    page = doc.read_text() if doc.exists() else ""
    doc.parent.mkdir(parents=True, exist_ok=True)
    doc.write_text(splice(page, text, TITLE))
    print(f"wrote the ablation-posterior section of {doc}", file=sys.stderr)
    return 0


def argv_text(args) -> str:
    parts = ["python benchmarks/reproduce_paper.py"]
    if args.mode != "reduced":
        parts.append(f"--mode {args.mode}")
    if args.workers != 2:
        parts.append(f"--workers {args.workers}")
    return " ".join(parts)


if __name__ == "__main__":
    raise SystemExit(main())
