"""Calibration of the Monte Carlo solver's stated apparent-radiant uncertainty, Paper I's answer
(``mc_answer="best"``: the run of least timing cost, the spread of the runs that pass the
timing filter) against ours (``"weighted"``, the default: every run weighted by its timing
likelihood).

The apparent radiant is scored (not the geocentric one) so that the figure measures the MC
spread itself and not the speed bias of the pre-detection drag, which the zenith attraction
turns into a geocentric radiant shift on CAMO data (see docs/reproduction.md).

Per cell (CAMO Draconids, moderate-FOV Geminids, all-sky Perseids; meteor k of
``simulate_one(system, shower, 2020, k)``, the truth's reference clock): ``lambda_R =
sqrt(mean(z^2) / 2)`` with ``z^2`` the squared error in units of the stated RA and Dec sigmas
(1 = honest), the same from the median (robust to a few failures), the fraction inside the
95 % region, and the median n_eff of the weights.

    python benchmarks/bench_mc_calibration.py [-n 20] [--runs 100] [--seed 3]

Writes benchmarks/results/bench_mc_calibration.json.
"""

from __future__ import annotations

import argparse
import json
import math
import warnings
from pathlib import Path

import numpy as np

import bayesmeteor as bm
from bayesmeteor.errors import BayesMeteorError

CELLS = (("camo", "DRA"), ("moderate", "GEM"), ("allsky", "PER"))
_OUT = Path(__file__).resolve().parent / "results" / "bench_mc_calibration.json"


def _sigma(block, key) -> float:
    v = block[key]
    return float(v["sigma"] if isinstance(v, dict) else v)


def z2_apparent(sol, truth) -> float:
    """Squared apparent-radiant error in units of the stated RA/Dec sigmas (no correlation)."""
    t = truth["radiant_apparent"]
    cosd = math.cos(math.radians(t["dec_deg"]))
    dra = ((sol.ra_app_deg - t["ra_deg"] + 180.0) % 360.0 - 180.0) * cosd
    ddec = sol.dec_app_deg - t["dec_deg"]
    u = sol.uncertainty
    return (dra / (_sigma(u, "ra_app_deg") * cosd)) ** 2 + (ddec / _sigma(u, "dec_app_deg")) ** 2


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("-n", type=int, default=20, help="meteors per cell")
    ap.add_argument("--runs", type=int, default=100, help="mc_runs")
    ap.add_argument("--seed", type=int, default=3, help="MC seed")
    ap.add_argument("--out", default=str(_OUT))
    args = ap.parse_args(argv)
    warnings.simplefilter("ignore")
    out = {"benchmark": "bench_mc_calibration", "n": args.n, "mc_runs": args.runs,
           "seed": args.seed, "cells": {}}
    print(f"{'cell':<14} {'answer':<9} {'n':>3} {'lambda_R':>9} {'(median)':>9} "
          f"{'in 95 %':>8} {'n_eff':>6}")
    for system, shower in CELLS:
        rows = {"best": [], "weighted": []}
        for k in range(args.n):
            ev = bm.simulate_one(system, shower, 2020, k)
            ref = next((s for s, v in ev.truth["time_offsets_s"].items() if v == 0.0), None)
            for ans in rows:
                try:
                    sol = bm.solve(ev, "mc", seed=args.seed, mc_runs=args.runs, mc_answer=ans,
                                   reference_station=ref)
                except BayesMeteorError:
                    continue
                rows[ans].append((z2_apparent(sol, ev.truth), sol.uncertainty.get("n_eff")))
        for ans, r in rows.items():
            z2 = np.array([x[0] for x in r])
            ne = [x[1] for x in r if x[1] is not None]
            cell = {"n": int(z2.size),
                    "lambda_R": float(np.sqrt(np.mean(z2) / 2.0)),
                    "lambda_R_median": float(np.sqrt(np.median(z2) / (2.0 * math.log(2.0)))),
                    "in_95": float(np.mean(z2 < 2.0 * math.log(20.0))),
                    "n_eff_median": float(np.median(ne)) if ne else None}
            out["cells"][f"{system}-{shower}-{ans}"] = cell
            print(f"{system + '-' + shower:<14} {ans:<9} {cell['n']:>3} {cell['lambda_R']:>9.2f} "
                  f"{cell['lambda_R_median']:>9.2f} {cell['in_95']:>8.2f} "
                  f"{'' if cell['n_eff_median'] is None else round(cell['n_eff_median']):>6}")
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(out, indent=1))
    print(f"wrote {args.out}")
    return out


if __name__ == "__main__":
    main()
