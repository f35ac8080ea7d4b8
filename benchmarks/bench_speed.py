"""Speed of every solver method and of the posterior of every event model, on one core.

Events (fixed: the simulator's meteors, clock offsets drawn within +-1 s, the systems'
default): moderate-FOV Geminids (``simulate("moderate", "GEM", seed=1)``: the first five with
three stations and at most 60 points, i.e. ~10-20 points per camera), CAMO Draconids
(``"camo", "DRA"``, the first five) and all-sky Perseids (``"allsky", "PER"``, the first five).
``--quick``: the first event of each system, the posteriors of the moderate one only.

Every method runs once on a warm-up event first (numba compilation, ephemeris, caches), then
once per event; wall and CPU time per call (the point solution included in a posterior). One
core: the thread variables are set to 1 before NumPy loads and numba uses one thread.
Classical methods (``--methods``, default ip, los, los-fhav, mc with 100 runs, mpf-const,
mpf-linear, mpf-exp) and posteriors (``bayesmeteor.sample(event, model, seed)``, every event
model of the registry unless ``--models``) with their defaults; a posterior's figures: steps,
walkers x ensembles, the bulk ESS of ra_g, dec_g, vg (the DataTree's summary), R-hat across
ensembles, whether the stopping rule was met. Failures (an exception, offsets on their bound)
are recorded, not tuned away: clock handling is being changed elsewhere.

``--profile los,mc``: cProfile of those methods on the first event set (cumulative top 25).

Targets (issue 15), for a 3-station moderate event of ~30 points with clock offsets: a
posterior of every kinematic model (``mpf-const``, ``mpf-linear``, ``mpf-exp``, ``flexible``)
with ESS >= 1000 and R-hat <= 1.01 in <= 10 s (ablation <= 60 s); ``los`` <= 0.05 s; ``mc``
(100 runs) <= 2 s. ``--models auto`` times the model comparison (``sample(event, "auto")``:
the four kinematic posteriors, PSIS-LOO, the average; its ESS/R-hat are the selected model's).

Usage: python benchmarks/bench_speed.py [--quick] [--models mpf-linear] [--methods los,mc]
       [--sets moderate-GEM] [--profile los,mc] [--out benchmarks/results/bench_speed.json]
Wall times on a shared machine are noisy: CPU times and the load average are recorded too.
"""

from __future__ import annotations

import os

for _k in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS",
           "VECLIB_MAXIMUM_THREADS", "NUMEXPR_NUM_THREADS"):
    os.environ.setdefault(_k, "1")

import argparse  # noqa: E402
import cProfile  # noqa: E402
import datetime  # noqa: E402
import io  # noqa: E402
import json  # noqa: E402
import platform  # noqa: E402
import pstats  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
import warnings  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import bayesmeteor as bm  # noqa: E402
from bayesmeteor.inference import sample as bayes  # noqa: E402
from bayesmeteor.inference.sampling import summary  # noqa: E402
from bayesmeteor.methods import EVENT_MODELS  # noqa: E402

METHODS = ("ip", "los", "los-fhav", "mc", "mpf-const", "mpf-linear", "mpf-exp")
METHOD_OPTIONS = {"mc": {"mc_runs": 100}}
SETS = (("moderate", "GEM", 5, 60), ("camo", "DRA", 5, None), ("allsky", "PER", 5, None))
SEED = 1


def event_set(quick: bool) -> dict[str, list]:
    """{system: events} (module docstring)."""
    out = {}
    for system, shower, n, max_points in SETS:
        want = 1 if quick else n
        evs = []
        for ev in bm.simulate(system, shower, n=4 * n, seed=SEED):
            pts = sum(s.n for s in ev.stations)
            if system == "moderate" and (len(ev.stations) < 3 or pts > max_points):
                continue
            evs.append(ev)
            if len(evs) == want:
                break
        out[f"{system}-{shower}"] = evs
    return out


def _timed(fn):
    w0, c0 = time.perf_counter(), time.process_time()
    out = fn()
    return out, time.perf_counter() - w0, time.process_time() - c0


def run_method(ev, method: str) -> dict:
    rec = {"event": ev.name, "points": int(sum(s.n for s in ev.stations))}
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            sol, wall, cpu = _timed(lambda: bm.solve(ev, method, seed=0,
                                                     **METHOD_OPTIONS.get(method, {})))
    except Exception as exc:  # noqa: BLE001 -- a failure is a result
        return rec | {"error": f"{type(exc).__name__}: {exc}"}
    return rec | {"wall_s": wall, "cpu_s": cpu,
                  "offsets_on_bound": bool(getattr(sol, "any_offset_on_bound", False))}


def run_posterior(ev, model: str, seed: int = 1) -> dict:
    rec = {"event": ev.name, "points": int(sum(s.n for s in ev.stations))}
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            dt, wall, cpu = _timed(lambda: bayes.sample(ev, model, seed=seed))
    except Exception as exc:  # noqa: BLE001 -- a failure is a result
        return rec | {"error": f"{type(exc).__name__}: {exc}"}
    v = summary(dt)["variables"]
    ss = dt["sample_stats"].attrs
    rhat = ss.get("monitored_rhat")
    rec |= {"wall_s": wall, "cpu_s": cpu, "n_steps": int(dt.attrs["n_steps"]),
            "n_walkers": int(dt.attrs["n_walkers"]),
            "n_ensembles": int(dt.attrs.get("n_ensembles", 1)),
            "evaluations": int(dt.attrs["n_steps"]) * int(dt.attrs["n_walkers"])
            * int(dt.attrs.get("n_ensembles", 1)),
            "converged": bool(int(dt.attrs["converged"])),
            "tau_max": float(np.max(dt.attrs["tau"])),
            "ess": {k: v[k].get("ess_bulk") for k in ("ra_g", "dec_g", "vg") if k in v},
            "rhat_max": None if rhat is None else float(np.max(rhat))}
    return rec


def _median(recs, key):
    vals = [r[key] for r in recs if r.get(key) is not None]
    return float(np.median(vals)) if vals else None


def _stats(recs: list[dict]) -> dict:
    ok = [r for r in recs if "error" not in r]
    out = {"n": len(recs), "failed": len(recs) - len(ok),
           "median_wall_s": _median(ok, "wall_s"), "median_cpu_s": _median(ok, "cpu_s"),
           "max_wall_s": max((r["wall_s"] for r in ok), default=None)}
    if ok and "ess" in ok[0]:
        ess = [min(e for e in r["ess"].values() if e is not None) for r in ok if r["ess"]]
        out |= {"median_steps": _median(ok, "n_steps"), "min_ess": min(ess, default=None),
                "median_min_ess": float(np.median(ess)) if ess else None,
                "max_rhat": max((r["rhat_max"] for r in ok if r["rhat_max"] is not None),
                                default=None),
                "not_converged": sum(not r["converged"] for r in ok)}
    if ok and "offsets_on_bound" in ok[0]:
        out["offsets_on_bound"] = sum(r["offsets_on_bound"] for r in ok)
    return out


def profile(events, methods, top: int = 25) -> dict:
    """cProfile text of every method over the events (after the warm-up)."""
    out = {}
    for m in methods:
        pr = cProfile.Profile()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            pr.enable()
            for ev in events:
                try:
                    bm.solve(ev, m, seed=0, **METHOD_OPTIONS.get(m, {}))
                except Exception:  # noqa: BLE001,S112 -- profiled as far as it goes
                    continue
            pr.disable()
        buf = io.StringIO()
        pstats.Stats(pr, stream=buf).sort_stats("cumulative").print_stats(top)
        out[m] = buf.getvalue()
        print(f"--- profile of {m} over {len(events)} events\n{out[m]}")
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="one event per system")
    ap.add_argument("--methods", default=",".join(METHODS))
    ap.add_argument("--models", default=None, help="posterior models (default: all event "
                                                   "models; '' for none)")
    ap.add_argument("--profile", default="", help="methods to profile, e.g. los,mc")
    ap.add_argument("--sets", default=None, help="event sets (default all: moderate-GEM, "
                                                 "camo-DRA, allsky-PER)")
    ap.add_argument("--out", default=str(Path(__file__).parent / "results" / "bench_speed.json"))
    args = ap.parse_args(argv)
    try:
        import numba

        numba.set_num_threads(1)
    except (ImportError, ValueError):
        pass
    methods = [m for m in args.methods.split(",") if m]
    models = list(EVENT_MODELS) if args.models is None else [m for m in args.models.split(",")
                                                             if m]
    sets = event_set(args.quick)
    if args.sets:
        sets = {k: v for k, v in sets.items() if k in args.sets.split(",")}
    warm = bm.simulate("moderate", "GEM", n=1, seed=SEED + 1)[0]
    t0 = time.perf_counter()
    for m in methods:
        run_method(warm, m)
    for m in models:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            try:
                bayes.sample(warm, m, seed=0, max_steps=200)
            except Exception:  # noqa: BLE001,S110 -- warm-up only
                pass
    print(f"warm-up {time.perf_counter() - t0:.1f} s; events: "
          + ", ".join(f"{k} {[sum(s.n for s in e.stations) for e in v]} points"
                      for k, v in sets.items()))
    results: dict = {"methods": {}, "posteriors": {}}
    for m in methods:
        for name, evs in sets.items():
            recs = [run_method(ev, m) for ev in evs]
            st = _stats(recs)
            results["methods"].setdefault(m, {})[name] = {"stats": st, "events": recs}
            print(f"{m:>11s} {name:>13s}: median {st['median_wall_s'] or float('nan'):7.3f} s "
                  f"(cpu {st['median_cpu_s'] or float('nan'):7.3f}), failed {st['failed']}"
                  f", offsets on bound {st.get('offsets_on_bound', 0)}", flush=True)
    post_sets = {k: v for k, v in sets.items() if not args.quick or k.startswith("moderate")}
    for m in models:
        for name, evs in post_sets.items():
            recs = [run_posterior(ev, m) for ev in evs]
            st = _stats(recs)
            results["posteriors"].setdefault(m, {})[name] = {"stats": st, "events": recs}
            nan = float("nan")
            print(f"posterior {m:>11s} {name:>13s}: median {st['median_wall_s'] or nan:6.2f} s"
                  f" (cpu {st['median_cpu_s'] or nan:6.2f}), steps {st.get('median_steps')}"
                  f", min ESS {st.get('min_ess') or nan:.0f}, max R-hat "
                  f"{st.get('max_rhat') or nan:.4f}, failed {st['failed']}, not converged "
                  f"{st.get('not_converged')}", flush=True)
    prof = profile(next(iter(sets.values())), [m for m in args.profile.split(",") if m]) \
        if args.profile else {}
    out = {"benchmark": "bench_speed",
           "date_utc": datetime.datetime.now(datetime.UTC).isoformat(),
           "python": platform.python_version(), "machine": platform.machine(),
           "cpu_count": os.cpu_count(), "load_avg_end": os.getloadavg(),
           "command": "python benchmarks/bench_speed.py "
                      + " ".join(sys.argv[1:] if argv is None else argv),
           "events": {k: [e.name for e in v] for k, v in sets.items()},
           "targets": {"posterior_wall_s": 10.0, "ablation_wall_s": 60.0, "ess": 1000,
                       "rhat": 1.01, "los_wall_s": 0.05, "mc_wall_s": 2.0},
           **results, "profiles": prof}
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(out, indent=1) + "\n")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
