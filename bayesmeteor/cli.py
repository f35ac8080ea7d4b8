"""The ``bayesmeteor`` command line: thin argparse wrappers around the package functions."""

from __future__ import annotations

import argparse
import sys
import warnings
from pathlib import Path

from . import __version__
from .errors import BayesMeteorError

__all__ = ["main"]


def _read(paths, args):
    from .examples import example_path
    from .frames import Conventions
    from .io import read_event

    conv = Conventions(aberration=not args.no_aberration, refracted=args.refracted)
    paths = [example_path(p) if str(p).startswith("example:") else p for p in paths]
    src = paths[0] if len(paths) == 1 else paths
    return read_event(src, directions=args.directions, conventions=conv)


def _add_reading_options(p):
    p.add_argument("--directions", choices=["radec", "azalt"], default=None,
                   help="GFE: which column set to use when a file has both (default: radec)")
    p.add_argument("--no-aberration", action="store_true",
                   help="treat directions as geometric (WMPL/RMS convention) instead of "
                        "astrometric (default: astrometric, aberration applied)")
    p.add_argument("--refracted", action="store_true",
                   help="altitudes still contain refraction: remove it (default: already removed)")


def cmd_info(args) -> int:
    event = _read(args.event, args)
    print(event.summary())
    return 0


def cmd_convert(args) -> int:
    from .io import write_event, write_gfe

    event = _read(args.input, args)
    out = Path(args.output)
    to = args.to or ("json" if out.suffix.lower() == ".json" else "gfe")
    if to == "json":
        print(write_event(event, out))
    else:
        for p in write_gfe(event, out):
            print(p)
    return 0


# --------------------------------------------------------------------------- solve

LAZY_METHODS = ("mc", "mpf-const", "mpf-const-fhav", "mpf-linear", "mpf-exp")
"""Methods registered on first use (their modules import on demand in ``solve``)."""

MC_RUNS_OPTION = "mc_runs"
"""The ``solve()`` option ``--mc-runs`` sets (Monte Carlo methods only)."""


def method_choices() -> list[str]:
    """Registered methods plus the lazily registered ones."""
    from .solvers import available_methods

    return sorted(set(available_methods()) | set(LAZY_METHODS))


def _parse_methods(text: str) -> list[str]:
    """Comma-separated method names, each a known choice or one the solvers' lazy lookup
    resolves (e.g. a family registered by a module imported on demand)."""
    from .errors import ValidationError
    from .solvers import _lookup

    methods = [m.strip().lower() for m in str(text).split(",") if m.strip()]
    choices = method_choices()
    bad = []
    for m in methods:
        if m not in choices:
            try:
                _lookup(m)
            except ValidationError:
                bad.append(m)
    if not methods or bad:
        raise ValidationError(f"--method {text!r}: unknown method(s) {', '.join(bad) or '(none)'}"
                              f"; choose from {', '.join(method_choices())} (comma-separated)")
    return list(dict.fromkeys(methods))


def _solve_options(args, method: str) -> dict:
    import json

    from .errors import ValidationError

    opts = {}
    if args.max_toffset is not None:
        opts["max_toffset"] = args.max_toffset
    if args.reference_station is not None:
        opts["reference_station"] = args.reference_station
    if args.no_gravity:
        opts["gravity"] = False
    if args.mc_runs is not None and method.startswith("mc"):
        opts[MC_RUNS_OPTION] = args.mc_runs
    for item in args.option or []:
        name, sep, value = item.partition("=")
        if not sep or not name.strip():
            raise ValidationError(f"--option {item!r}: expected NAME=VALUE")
        try:
            opts[name.strip()] = json.loads(value)
        except json.JSONDecodeError:
            opts[name.strip()] = value
    return opts


def _output_path(template, method: str, multi: bool) -> Path | None:
    """``template`` with ``{method}`` filled in; with several methods and no placeholder,
    ``_<method>`` goes before the suffix (report.txt -> report_los.txt)."""
    if template is None:
        return None
    text = str(template)
    if "{method}" in text:
        return Path(text.replace("{method}", method))
    p = Path(text)
    return p.with_name(f"{p.stem}_{method}{p.suffix}") if multi else p


def cmd_solve(args) -> int:
    import time

    from .report import summary_line, write_report
    from .solvers import solve

    methods = _parse_methods(args.method)
    event = _read(args.event, args)
    multi = len(methods) > 1
    out = Path(args.out) if args.out else None
    failed = 0
    for method in methods:
        t0 = time.perf_counter()
        try:
            sol = solve(event, method, seed=args.seed, **_solve_options(args, method))
        except BayesMeteorError as exc:
            print(f"bayesmeteor: error: method {method!r}: {exc}", file=sys.stderr)
            failed += 1
            continue
        dt = time.perf_counter() - t0
        print(f"{summary_line(sol)}  ({dt:.1f} s)", flush=True)
        for w in sol.timing_warnings:
            warnings.warn(w, stacklevel=1)
        written = []
        report = _output_path(args.report, method, multi) or (
            out / f"{method}_report.txt" if out else None)
        if report is not None:
            written.append(write_report(sol, report, event))
        js = _output_path(args.json, method, multi) or (
            out / f"{method}_solution.json" if out else None)
        if js is not None:
            js.parent.mkdir(parents=True, exist_ok=True)
            sol.to_json(js, points=args.points)
            written.append(js)
        plots = args.plots or (out / "plots" if out else None)
        if plots is not None:
            from .plots import save_all

            written += save_all(sol, plots, prefix=method)
        for p in written:
            print(f"  wrote {p}", file=sys.stderr)
    return 2 if failed else 0


def _add_solve_parser(sub):
    p = sub.add_parser(
        "solve", help="solve the trajectory: radiant, speeds, clock offsets, orbit; write a "
                      "text report, JSON and plots",
        description="Solve an event's trajectory with one or more methods and print one summary "
                    "line per method (geocentric radiant, Vg, v_init, orbit a/e/i). With several "
                    "methods, output paths get '_<method>' before their suffix unless they "
                    "contain '{method}'.")
    p.add_argument("event", nargs="+", metavar="EVENT")
    p.add_argument("--method", default="los", metavar="M[,M...]",
                   help="solver method(s), comma-separated, from: "
                        f"{', '.join(method_choices())} (default: los)")
    p.add_argument("--json", metavar="OUT", help="write the solution as JSON")
    p.add_argument("--points", action="store_true",
                   help="include the per-point arrays in the JSON")
    p.add_argument("--report", metavar="OUT", help="write the text report")
    p.add_argument("--plots", metavar="DIR", help="write the diagnostic plots (PNG) into DIR")
    p.add_argument("--out", metavar="DIR",
                   help="write <method>_report.txt, <method>_solution.json and plots/ into DIR "
                        "(explicit --report/--json/--plots take precedence)")
    p.add_argument("--seed", type=int, default=None,
                   help="seed of stochastic methods (e.g. mc)")
    p.add_argument("--max-toffset", type=float, default=None, metavar="S",
                   help="bound of the estimated clock offsets, s (default 1; offsets ending on "
                        "it are flagged)")
    p.add_argument("--reference-station", default=None, metavar="ID",
                   help="station whose clock is taken as right (default: most points)")
    p.add_argument("--no-gravity", action="store_true", help="no gravity drop in the model")
    p.add_argument("--mc-runs", type=int, default=None, metavar="N",
                   help="Monte Carlo runs (method mc; default: the solver's, 100)")
    p.add_argument("-O", "--option", action="append", metavar="NAME=VALUE",
                   help="any other solve() option, VALUE parsed as JSON if it can be "
                        "(e.g. -O gravity_model='\"constant\"' -O outlier_sigma=4); repeatable")
    _add_reading_options(p)
    p.set_defaults(func=cmd_solve)
    return p


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="bayesmeteor",
        description="Bayesian meteor trajectory estimation. EVENT is a GFE ECSV file, several "
                    "of them, a folder of them, an event JSON file, or a bundled example "
                    "(example:winchcombe).")
    parser.add_argument("--version", action="version", version=f"bayesmeteor {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True

    p = sub.add_parser("info", help="summarise an event: stations, points, durations, angular "
                                    "lengths, convergence angles, frame",
                       description="Summarise an event.")
    p.add_argument("event", nargs="+", metavar="EVENT")
    _add_reading_options(p)
    p.set_defaults(func=cmd_info)

    p = sub.add_parser("convert", help="convert between GFE ECSV and event JSON",
                       description="Convert an event between GFE ECSV files and event JSON.")
    p.add_argument("input", nargs="+", metavar="EVENT")
    p.add_argument("-o", "--output", required=True,
                   help="output: a .json file, or a folder for GFE files")
    p.add_argument("--to", choices=["json", "gfe"], default=None,
                   help="output format (default: json if OUTPUT ends in .json, else gfe)")
    _add_reading_options(p)
    p.set_defaults(func=cmd_convert)

    _add_solve_parser(sub)

    from .simulate.cli import add_parser as add_simulate_parser

    add_simulate_parser(sub)

    from .campaign.cli import add_parser as add_campaign_parser

    add_campaign_parser(sub)   # "campaign" and "evaluate" (alias "report")

    from .likelihoods.cli import add_parser as add_sample_parser

    add_sample_parser(sub)
    return parser


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    def show(message, category, filename, lineno, file=None, line=None):
        print(f"bayesmeteor: warning: {message}", file=sys.stderr)

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("default")
            warnings.showwarning = show
            return args.func(args)
    except BayesMeteorError as exc:
        print(f"bayesmeteor: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
