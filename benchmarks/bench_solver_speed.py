"""Speed of the point solvers ``los`` and ``mc`` per event (issue 15), with the answers kept so
that two runs (e.g. before and after a change) can be compared for accuracy.

Usage: python benchmarks/bench_solver_speed.py [-n 8] [--seed 11] [--mc-runs 100]
       [--mc-workers 1,2] [--repeats 3] [--methods los,mc] [--out FILE]
       python benchmarks/bench_solver_speed.py --compare BEFORE.json AFTER.json

Events (fixed): ``n`` moderate-FOV Geminids with every camera's clock off by up to +-1 s
(``simulate("moderate", "GEM", n, seed, reference_clock_error=True)``: 3 stations, ~15 points
each), ``n // 2`` CAMO Draconids and all-sky Perseids (``simulate(system, shower, n // 2,
seed)``) and the bundled Winchcombe fireball (5 cameras, real data). Every solve runs with the
default options (``seed`` fixed), one process, after a warm-up solve (numba compilation,
ephemeris, IERS tables excluded).

Times: CPU seconds of this process (``time.process_time``; for ``mc_workers > 1`` the wall time,
since the runs use other processes) and wall seconds, per solve. ``los_first`` is the first
solve of a freshly read event (it includes the event's Earth-orientation setup, ~10-20 ms of
astropy/ERFA), ``los`` the median of ``repeats`` further solves of the same event. ``mc`` is one
solve with ``mc_runs`` runs (default 100) per worker count. The machine's load average is
recorded before and after: timings on a shared machine are noisy, so compare medians and the
load.

Answers kept per event and method: apparent and geocentric radiant, v_init, V_g, clock
offsets and (mc) the uncertainty block's sigmas and n_eff. ``--compare`` prints, for two result
files, the medians side by side and the largest differences of the answers (radiant in arcsec
and in units of its own uncertainty, speeds in m/s, offsets in s, mc sigmas relative).

Writes benchmarks/results/bench_solver_speed.json by default.
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import subprocess
import time
import warnings
from pathlib import Path

import numpy as np

import bayesmeteor as bm
from bayesmeteor.examples import example_path
from bayesmeteor.observations.io.event_json import event_from_dict, event_to_dict

_OUT = Path(__file__).parent / "results" / "bench_solver_speed.json"


def make_events(n: int, seed: int) -> list[tuple[str, dict]]:
    """(case, event dict) of the fixed set; dicts so that each solve can read a fresh Event."""
    out = []
    for e in bm.simulate("moderate", "GEM", n, seed=seed, reference_clock_error=True):
        out.append(("moderate/GEM clocks +-1 s", event_to_dict(e)))
    for system, shower in (("camo", "DRA"), ("allsky", "PER")):
        for e in bm.simulate(system, shower, max(1, n // 2), seed=seed):
            out.append((f"{system}/{shower}", event_to_dict(e)))
    out.append(("winchcombe", event_to_dict(bm.read_event(example_path("winchcombe")))))
    return out


def answers(sol) -> dict:
    """The numbers compared between runs."""
    o = sol.orbit
    rcov = sol.radiant_covariance
    row = {"ra_app_deg": sol.ra_app_deg, "dec_app_deg": sol.dec_app_deg,
           "v_init_m_s": sol.v_init_m_s, "v_init_sigma_m_s": sol.v_init_sigma_m_s,
           "offsets_s": dict(sol.time_offsets_s), "timing_rms_s": sol.timing_rms_s,
           "radiant_sigma_arcsec": (float(np.degrees(np.sqrt(np.trace(rcov))) * 3600)
                                    if rcov is not None else None),
           "ra_geo_deg": o.ra_geo_deg if o else None, "dec_geo_deg": o.dec_geo_deg if o else None,
           "vg_m_s": o.vg_m_s if o else None}
    unc = sol.uncertainty or {}
    if unc.get("method") == "monte-carlo":
        row["mc_sigma"] = {k: v["sigma"] for k, v in unc.items()
                           if isinstance(v, dict) and "sigma" in v}
        row["mc_n_eff"] = unc.get("n_eff")
        row["mc_ra_app_sigma_deg"] = unc["ra_app_deg"]["sigma"]
        row["mc_dec_app_sigma_deg"] = unc["dec_app_deg"]["sigma"]
    return row


def _timed(event, method, **options):
    """``bm.solve(event, method, **options)`` with its CPU and wall seconds."""
    c0, w0 = time.process_time(), time.perf_counter()
    out = bm.solve(event, method, **options)
    return out, time.process_time() - c0, time.perf_counter() - w0


def run(args) -> dict:
    warnings.simplefilter("ignore")
    events = make_events(args.n, args.seed)
    methods = args.methods.split(",")
    workers = [int(w) for w in args.mc_workers.split(",")]
    warm = event_from_dict(events[0][1])
    bm.solve(warm, "los")                                    # compile, ephemeris, IERS
    for w in workers:
        bm.solve(warm, "mc", seed=0, mc_runs=4, mc_workers=w)
    load0 = os.getloadavg()
    rows = []
    for case, data in events:
        row = {"case": case, "event": data.get("name"), "answers": {}}
        ev = event_from_dict(data)
        row["n_stations"], row["n_points"] = len(ev.stations), int(sum(s.n for s in ev.stations))
        if "los" in methods:
            sol, cpu, wall = _timed(ev, "los")
            row.update(los_first_cpu_s=cpu, los_first_wall_s=wall)
            t = [_timed(ev, "los")[1:] for _ in range(args.repeats)]
            row.update(los_cpu_s=float(np.median([c for c, _ in t])),
                       los_wall_s=float(np.median([w for _, w in t])))
            row["answers"]["los"] = answers(sol)
        if "mc" in methods:
            for w in workers:
                sol, cpu, wall = _timed(ev, "mc", seed=3, mc_runs=args.mc_runs, mc_workers=w)
                row[f"mc_w{w}_cpu_s"], row[f"mc_w{w}_wall_s"] = cpu, wall
                row["answers"][f"mc_w{w}"] = answers(sol)
            sol, cpu, wall = _timed(ev, "mc", seed=3, mc_runs=args.mc_runs, mc_answer="best")
            row["mc_best_cpu_s"], row["mc_best_wall_s"] = cpu, wall
            row["answers"]["mc_best"] = answers(sol)
        rows.append(row)
        print(f"{case:<26} {row['event'][:24]:<24} " + " ".join(
            f"{k}={v:.3f}" for k, v in row.items() if k.endswith("_s")), flush=True)
    load1 = os.getloadavg()
    return {"benchmark": "bench_solver_speed",
            "date_utc": datetime.datetime.now(datetime.UTC).isoformat(),
            "code": _git_describe(), "bayesmeteor": bm.__file__,
            "python": platform.python_version(), "machine": platform.machine(),
            "cpu_count": os.cpu_count(), "loadavg_before": load0, "loadavg_after": load1,
            "n": args.n, "seed": args.seed, "mc_runs": args.mc_runs, "mc_workers": workers,
            "repeats": args.repeats, "summary": summarise(rows), "runs": rows}


def _git_describe() -> str | None:
    try:
        return subprocess.run(["git", "-C", str(Path(bm.__file__).parent), "rev-parse",
                               "--short", "HEAD"], capture_output=True, text=True,
                              check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return None


def summarise(rows) -> dict:
    """case -> median of every timing column (and the number of events)."""
    out = {}
    for case in dict.fromkeys(r["case"] for r in rows):
        rs = [r for r in rows if r["case"] == case]
        keys = [k for k in rs[0] if k.endswith("_s")]
        out[case] = {"n": len(rs), **{k: float(np.median([r[k] for r in rs])) for k in keys}}
    return out


def print_summary(res: dict) -> None:
    print(f"code {res.get('code')}  load average before {res['loadavg_before'][0]:.2f}, after "
          f"{res['loadavg_after'][0]:.2f} on {res['cpu_count']} CPUs; medians per event, s")
    for case, s in res["summary"].items():
        print(f"  {case:<26} n={s['n']:<3} " + " ".join(
            f"{k}={v:.3f}" for k, v in s.items() if k != "n"))


def _gc_arcsec(ra1, dec1, ra2, dec2) -> float:
    a1, d1, a2, d2 = map(np.radians, (ra1, dec1, ra2, dec2))
    u = np.array([np.cos(d1) * np.cos(a1), np.cos(d1) * np.sin(a1), np.sin(d1)])
    v = np.array([np.cos(d2) * np.cos(a2), np.cos(d2) * np.sin(a2), np.sin(d2)])
    return float(np.degrees(np.arctan2(np.linalg.norm(np.cross(u, v)), u @ v)) * 3600)


def compare(before: dict, after: dict) -> dict:
    """Timing medians side by side and the largest answer differences per method."""
    print("timing medians per event, s (before -> after, ratio)")
    for case, s in after["summary"].items():
        b = before["summary"].get(case, {})
        cells = [f"{k[:-2]} {b[k]:.3f} -> {v:.3f} (x{b[k] / v:.1f})" for k, v in s.items()
                 if k in b and k.endswith("_s") and v > 0]
        print(f"  {case:<26} " + "; ".join(cells))
    worst: dict = {}

    def upd(key, val, where):
        if val is not None and np.isfinite(val) and val > worst.get(key, (-1.0, ""))[0]:
            worst[key] = (float(val), where)

    old = {(r["event"], r["case"]): r for r in before["runs"]}
    for r in after["runs"]:
        o = old.get((r["event"], r["case"]))
        if o is None:
            continue
        for m, y in r["answers"].items():
            x = o["answers"].get(m)
            if x is None:
                continue
            where = f"{r['event']}"
            d = _gc_arcsec(x["ra_app_deg"], x["dec_app_deg"], y["ra_app_deg"], y["dec_app_deg"])
            upd(f"{m} apparent radiant, arcsec", d, where)
            if y.get("radiant_sigma_arcsec"):
                upd(f"{m} apparent radiant / its sigma", d / y["radiant_sigma_arcsec"], where)
            if y.get("mc_ra_app_sigma_deg"):
                s = 3600 * np.hypot(y["mc_ra_app_sigma_deg"] * np.cos(np.radians(
                    y["dec_app_deg"])), y["mc_dec_app_sigma_deg"])
                upd(f"{m} apparent radiant / mc sigma", d / s, where)
            upd(f"{m} v_init, m/s", abs(x["v_init_m_s"] - y["v_init_m_s"]), where)
            if y.get("v_init_sigma_m_s") and np.isfinite(y["v_init_sigma_m_s"]):
                upd(f"{m} v_init / its sigma",
                    abs(x["v_init_m_s"] - y["v_init_m_s"]) / y["v_init_sigma_m_s"], where)
            upd(f"{m} clock offsets, s", max(abs(x["offsets_s"][k] - y["offsets_s"][k])
                                             for k in x["offsets_s"]), where)
            if x["ra_geo_deg"] is not None and y["ra_geo_deg"] is not None:
                upd(f"{m} geocentric radiant, arcsec", _gc_arcsec(
                    x["ra_geo_deg"], x["dec_geo_deg"], y["ra_geo_deg"], y["dec_geo_deg"]), where)
                upd(f"{m} V_g, m/s", abs(x["vg_m_s"] - y["vg_m_s"]), where)
            for k, v in (x.get("mc_sigma") or {}).items():
                w = y["mc_sigma"].get(k)
                if v and w is not None:
                    upd(f"{m} mc sigmas, relative (worst column)", abs(v - w) / abs(v),
                        f"{where} {k}")
            if x.get("mc_n_eff"):
                upd(f"{m} mc n_eff, relative", abs(x["mc_n_eff"] - y["mc_n_eff"]) /
                    x["mc_n_eff"], where)
    print("largest differences of the answers (after vs before)")
    for k in sorted(worst):
        print(f"  {k:<44} {worst[k][0]:.3g}   ({worst[k][1]})")
    return {k: {"value": v, "where": w} for k, (v, w) in worst.items()}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("-n", type=int, default=8, help="moderate GEM events (CAMO, all-sky: n//2)")
    ap.add_argument("--seed", type=int, default=11)
    ap.add_argument("--methods", default="los,mc")
    ap.add_argument("--mc-runs", type=int, default=100)
    ap.add_argument("--mc-workers", default="1,2", help="comma-separated worker counts")
    ap.add_argument("--repeats", type=int, default=3, help="repeated los solves per event")
    ap.add_argument("--out", default=str(_OUT))
    ap.add_argument("--compare", nargs=2, metavar=("BEFORE", "AFTER"),
                    help="compare two result files instead of running")
    args = ap.parse_args(argv)
    if args.compare:
        before, after = (json.loads(Path(p).read_text()) for p in args.compare)
        print_summary(before)
        print_summary(after)
        compare(before, after)
        return 0
    res = run(args)
    print_summary(res)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(res, indent=1, default=float))
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
