"""Campaign throughput (tasks = meteors x methods per second and per minute) per executor.

Usage: python benchmarks/bench_campaign.py [-n 12] [--methods ip,los] [--workers 2]
       [--executors serial,process,dask] [--system moderate] [--shower GEM]
Each executor runs the same fresh campaign (its own temporary folder) from start to finish,
including pool / cluster start-up, the store writes and the simulation of every meteor; the
time to the first result (start-up) is reported separately. Writes
benchmarks/results/bench_campaign.json.
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import sys
import tempfile
import time
from pathlib import Path

from bayesmeteor.campaign import CampaignSpec, ResultStore, run_campaign


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("-n", type=int, default=12, help="meteors")
    ap.add_argument("--methods", default="ip,los")
    ap.add_argument("--system", default="moderate")
    ap.add_argument("--shower", default="GEM")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--workers", type=int, default=os.cpu_count())
    ap.add_argument("--executors", default="serial,process,dask")
    args = ap.parse_args(argv)
    methods = [m for m in args.methods.split(",") if m]
    spec = CampaignSpec([args.system], [args.shower], args.n, methods, args.seed)
    # Warm-up in this process (numba cache, ephemeris, MSIS) so "serial" is not penalised.
    with tempfile.TemporaryDirectory() as tmp:
        run_campaign(CampaignSpec([args.system], [args.shower], 1, methods, args.seed + 1),
                     tmp, progress=False)
    rows = []
    print(f"{'executor':9s} {'workers':>7s} {'tasks':>6s} {'s':>7s} {'tasks/s':>8s} "
          f"{'tasks/min':>9s} {'first (s)':>9s}")
    for ex in [e for e in args.executors.split(",") if e]:
        first = []
        t0 = time.perf_counter()

        def on_result(_row, first=first, t0=t0):
            if not first:
                first.append(time.perf_counter() - t0)

        with tempfile.TemporaryDirectory() as tmp:
            s = run_campaign(spec, tmp, executor=ex, workers=args.workers, progress=False,
                             on_result=on_result)
            dt = time.perf_counter() - t0
            with ResultStore(tmp, readonly=True) as st:
                solve_s = sum(r["solve_s"] or 0 for r in st.rows(parse=False))
        w = 1 if ex == "serial" else args.workers
        row = {"executor": ex, "workers": w, "tasks": s["ran"], "errors": s["errors"],
               "elapsed_s": dt, "tasks_per_s": s["ran"] / dt,
               "tasks_per_min": 60 * s["ran"] / dt, "first_result_s": first[0] if first else None,
               "solver_cpu_s_per_task": solve_s / max(1, s["ran"])}
        rows.append(row)
        print(f"{ex:9s} {w:7d} {s['ran']:6d} {dt:7.1f} {row['tasks_per_s']:8.2f} "
              f"{row['tasks_per_min']:9.1f} {row['first_result_s'] or 0:9.1f}")
    out = Path(__file__).parent / "results" / "bench_campaign.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps({
        "benchmark": "bench_campaign", "date_utc": datetime.datetime.now(datetime.UTC).isoformat(),
        "python": platform.python_version(), "machine": platform.machine(),
        "cpu_count": os.cpu_count(), "system": args.system, "shower": args.shower, "n": args.n,
        "methods": methods, "seed": args.seed,
        "command": "python benchmarks/bench_campaign.py "
                   + " ".join(sys.argv[1:] if argv is None else argv),
        "results": rows}, indent=1) + "\n")
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
