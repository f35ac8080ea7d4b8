"""Validation figures of the simulator, per system and shower, and the Paper II table 4 check.

Usage: python benchmarks/validate_simulator.py [-n 100] [--seed 1] [--workers 4]

Per (system, shower): how many draws survive each filter (night, radiant altitude/zenith,
orbit limits, brightness, FOV overlap, points per station, fireball duration, final exact
checks), the median number of points per station, median duration, median max convergence
angle (noise-free planes), median begin/end heights, and the spread of v_init, mass and zenith
angle. Table 4 (``observed_vs_simulated.csv``): the simulated meteor of each system in the paper
is a CAMO Draconid and moderate/all-sky Geminids (figure captions of section 2.4); we check that
the tabulated simulated (and observed) initial speed, photometric mass (tau = 0.7 %, from the
detected light curve, as the table's caption says) and zenith angle lie inside the range of our
simulated ones (to half the last tabulated digit). Also the median lag at the end of CAMO
Draconids (the paper's figure fig:camo_obs_sim_comp compares such lags), and the deceleration
before the first detected point, v_init_two_body - v_init (two-body speed at the begin point minus
the model speed there), beside Paper II section 3.3, which quotes (from Vida et al. 2018) a
systematic V_g underestimate of ~200 m/s for cometary and ~300 m/s for asteroidal CAMO meteors
(a solver figure, so it also contains the solvers' own initial-speed bias). Writes
benchmarks/results/validate_simulator.json.
"""

from __future__ import annotations

import argparse
import csv
import datetime
import json
from pathlib import Path

import numpy as np

from bayesmeteor.simulate.api import simulate
from bayesmeteor.simulate.observe import STAGES

CASES = [
    ("camo", "DRA"), ("camo", "GEM"), ("camo", "PER"),
    ("moderate", "DRA"), ("moderate", "GEM"), ("moderate", "PER"),
    ("allsky", "DRA"), ("allsky", "GEM"), ("allsky", "PER"), ("allsky", "TAU"),
    ("allsky", "FIREBALL"), ("moderate_2station", "GEM"), ("allsky_2station", "GEM"),
    # The paper's CAMO Draconid (table 4: z = 15 deg) needs the radiant near culmination,
    # i.e. the outburst peak time (~21 UT, daylight in Ontario): exact timing, no night filter.
    ("camo", "DRA", {"timing": "exact", "sun_limit_deg": 90.0, "label": "peak time, day"}),
]
TOL = {"v_init_km_s": 0.05, "zenith_deg": 0.5}   # half the last tabulated digit
TABLE4_SHOWER = {"camo": "DRA", "moderate": "GEM", "allsky": "GEM"}
TABLES = Path(__file__).resolve().parents[2] / "shared" / "reference" / "paper_tables"
PAPER2_CAMO_VG_BIAS_M_S = {"DRA": 200.0, "GEM": 300.0}   # Paper II sec. 3.3 (Vida et al. 2018)


def _survival(events) -> dict:
    draws = sum(e.truth["attempts"] for e in events)
    rej = {s: sum(e.truth["rejections"].get(s, 0) for e in events) for s in STAGES}
    left, out = draws, {"draws": draws}
    for s in STAGES:
        left -= rej[s]
        out[f"after_{s}"] = left
    return out


def _photometric_mass_g(ev) -> float:
    """Photometric mass (tau = 0.7 %) of the detected part: sum of 2 I dt / (tau v^2) over the
    station with the most frames, I from its apparent magnitudes, ranges and P0m."""
    st = max(ev.stations, key=lambda s: s.n)
    info = ev.truth["stations"][st.id]
    x = np.array(info["position_gcrs_m"])
    site = ev.station_position(st.id, np.array(info["t_true_s"]))
    m_abs = st.mag - 5.0 * np.log10(np.linalg.norm(x - site, axis=1) / 1e5)
    lum = st.meta["p0m_w"] * 10.0 ** (-0.4 * m_abs)
    v = np.array(info["speed_km_s"]) * 1e3
    return float(np.sum(2.0 * lum / (0.007 * v * v)) / st.fps * 1e3)


def _end_lag_m(ev) -> float:
    """Lag at the last point of the longest station track: v_init (t - t0) - (L - L0)."""
    st = max(ev.truth["stations"].values(), key=lambda s: len(s["t_true_s"]))
    t = np.array(st["t_true_s"])
    length = np.array(st["length_m"])
    v0 = st["speed_km_s"][0] * 1e3
    return float(v0 * (t[-1] - t[0]) - (length[-1] - length[0]))


def summarise(system, shower, events, label="") -> dict:
    tr = [e.truth for e in events]
    pts = [s.n for e in events for s in e.stations]
    dur = [s.duration_s for e in events for s in e.stations]
    row = {"system": system, "shower": shower, "label": label, "n": len(events),
           **_survival(events),
           "median_points_per_station": float(np.median(pts)),
           "median_station_duration_s": float(np.median(dur)),
           "median_event_duration_s": float(np.median([t["duration_s"] for t in tr])),
           "median_max_convergence_deg": float(np.median([t["max_convergence_angle_deg"]
                                                          for t in tr])),
           "median_stations": float(np.median([len(e.stations) for e in events])),
           "median_begin_height_km": float(np.median([t["begin_point"]["height_m"]
                                                      for t in tr])) / 1e3,
           "median_end_height_km": float(np.median([t["end_point"]["height_m"] for t in tr]))
           / 1e3}
    decel = [1e3 * (t["v_init_two_body_km_s"] - t["v_init_km_s"]) for t in tr
             if t["mass_kg"] is not None]
    if decel:
        row["predetection_decel_m_s"] = {
            "median": float(np.median(decel)), "p10": float(np.percentile(decel, 10)),
            "p90": float(np.percentile(decel, 90))}
    for key, vals in (("v_init_km_s", [t["v_init_km_s"] for t in tr]),
                      ("zenith_deg", [t["zenith_angle_deg"] for t in tr]),
                      ("mass_g", [1e3 * t["mass_kg"] for t in tr if t["mass_kg"] is not None]),
                      ("photometric_mass_g", [_photometric_mass_g(e) for e in events
                                              if e.truth["mass_kg"] is not None])):
        if vals:
            row[key] = {"min": float(np.min(vals)), "p05": float(np.percentile(vals, 5)),
                        "median": float(np.median(vals)), "p95": float(np.percentile(vals, 95)),
                        "max": float(np.max(vals))}
    if system == "camo" and shower == "DRA" and "stations" in tr[0] and tr[0]["stations"] and \
            "t_true_s" in next(iter(tr[0]["stations"].values())):
        lags = [_end_lag_m(e) for e in events]
        row["end_lag_m"] = {"median": float(np.median(lags)), "p05": float(np.percentile(lags, 5)),
                            "p95": float(np.percentile(lags, 95))}
    return row


def table4(rows) -> list[dict]:
    path = TABLES / "observed_vs_simulated.csv"
    if not path.exists():
        return []
    out = []
    with path.open() as f:
        table = list(csv.DictReader(f))
    for t4 in table:
        for row in rows:
            if row["system"] != t4["system"] or row["shower"] != TABLE4_SHOWER[t4["system"]]:
                continue
            chk = {"system": t4["system"], "shower": row["shower"], "label": row["label"]}
            for key, col, unit in (("v_init_km_s", "initial_speed", "km_s"),
                                   ("photometric_mass_g", "mass", "g"),
                                   ("zenith_deg", "zenith_angle", "deg")):
                rng = row[key]
                for kind in ("sim", "obs"):
                    x = float(t4[f"{col}_{kind}_{unit}"])
                    tol = TOL.get(key, 0.5 * 10 ** np.floor(np.log10(x)))
                    chk[f"{key}_{kind}"] = x
                    chk[f"{key}_{kind}_inside"] = bool(rng["min"] - tol <= x <= rng["max"] + tol)
                chk[f"{key}_range"] = [rng["min"], rng["max"]]
            out.append(chk)
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("-n", type=int, default=100)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--workers", type=int, default=1)
    args = ap.parse_args(argv)
    rows = []
    for case in CASES:
        system, shower = case[:2]
        opts = dict(case[2]) if len(case) > 2 else {}
        label = opts.pop("label", "")
        evs = simulate(system, shower, n=args.n, seed=args.seed, workers=args.workers,
                       truth_detail=True, **opts)
        rows.append(summarise(system, shower, evs, label))
        r = rows[-1]
        surv = " ".join(f"{s[:4]}={r['after_' + s]}" for s in STAGES)
        print(f"{system:17s} {shower:8s} {label} draws={r['draws']:5d} {surv} | pts "
              f"{r['median_points_per_station']:5.0f} dur {r['median_event_duration_s']:5.2f} s "
              f"Q {r['median_max_convergence_deg']:5.1f} | h {r['median_begin_height_km']:5.1f}"
              f"->{r['median_end_height_km']:5.1f} km | v {r['v_init_km_s']['median']:5.1f} "
              f"zc {r['zenith_deg']['median']:4.1f} [{r['zenith_deg']['min']:4.1f}, "
              f"{r['zenith_deg']['max']:4.1f}]"
              + (f" m {r['mass_g']['median']:.3g} g phot {r['photometric_mass_g']['median']:.3g}"
                 f" g" if "mass_g" in r else ""))
    t4 = table4(rows)
    for c in t4:
        print("Table 4", c["system"], c["shower"], c["label"], {k: v for k, v in c.items()
                                                    if k.endswith(("_inside", "_range"))})
    for r in rows:
        if "end_lag_m" in r:
            print(f"CAMO DRA {r['label']} lag at the end (m):", r["end_lag_m"])
    for r in rows:
        if "predetection_decel_m_s" in r:
            d = r["predetection_decel_m_s"]
            ref = (f" (Paper II: V_g low by ~{PAPER2_CAMO_VG_BIAS_M_S[r['shower']]:.0f} m/s)"
                   if r["system"] == "camo" and r["shower"] in PAPER2_CAMO_VG_BIAS_M_S else "")
            print(f"pre-detection deceleration {r['system']:17s} {r['shower']:4s} {r['label']:15s}"
                  f" median {d['median']:6.1f} m/s [p10 {d['p10']:6.1f}, p90 {d['p90']:6.1f}]{ref}")
    out = Path(__file__).parent / "results" / "validate_simulator.json"
    out.write_text(json.dumps({"script": "validate_simulator", "n": args.n, "seed": args.seed,
                               "date_utc": datetime.datetime.now(datetime.UTC).isoformat(),
                               "cases": rows, "table4": t4}, indent=1))
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
