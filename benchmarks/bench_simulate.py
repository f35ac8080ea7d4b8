"""Meteors simulated per second per core, for each system (and its usual showers).

Usage: python benchmarks/bench_simulate.py [-n 40] [--seed 1] [--atmosphere msis]
Runs serially in one process (one core) after a warm-up meteor (numba cache, ephemeris, IERS,
MSIS), counts every draw (accepted or rejected) and writes
benchmarks/results/bench_simulate.json.
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import time
from pathlib import Path

from bayesmeteor.simulate.api import make_context, simulate_one

CASES = [
    ("camo", "DRA"), ("camo", "GEM"), ("camo", "PER"),
    ("moderate", "DRA"), ("moderate", "GEM"), ("moderate", "PER"),
    ("allsky", "DRA"), ("allsky", "GEM"), ("allsky", "PER"), ("allsky", "TAU"),
    ("allsky", "FIREBALL"), ("moderate_2station", "GEM"),
]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("-n", type=int, default=40)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--atmosphere", default="msis", choices=["msis", "polynomial"])
    args = ap.parse_args(argv)
    rows = []
    print(f"{'system':18s} {'shower':9s} {'meteor/s':>9s} {'ms/meteor':>10s} {'draws/met':>9s}")
    for system, shower in CASES:
        ctx = make_context(system, shower, atmosphere=args.atmosphere)
        simulate_one(ctx, None, seed=args.seed + 1000, index=0)   # warm-up
        draws = 0
        t0 = time.perf_counter()
        for k in range(args.n):
            draws += simulate_one(ctx, None, seed=args.seed, index=k).truth["attempts"]
        dt = time.perf_counter() - t0
        row = {"system": system, "shower": shower, "n": args.n,
               "meteors_per_s": args.n / dt, "ms_per_meteor": 1e3 * dt / args.n,
               "draws_per_meteor": draws / args.n}
        rows.append(row)
        print(f"{system:18s} {shower:9s} {row['meteors_per_s']:9.1f} "
              f"{row['ms_per_meteor']:10.1f} {row['draws_per_meteor']:9.2f}")
    out = Path(__file__).parent / "results" / "bench_simulate.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps({
        "benchmark": "bench_simulate", "date_utc": datetime.datetime.now(datetime.UTC).isoformat(),
        "python": platform.python_version(), "machine": platform.machine(),
        "cpu_count": os.cpu_count(), "processes": 1, "seed": args.seed,
        "atmosphere": args.atmosphere, "results": rows}, indent=1))
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
