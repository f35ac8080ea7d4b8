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
    from .frames import Conventions
    from .io import read_event

    from .examples import example_path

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

    from .simulate.cli import add_parser as add_simulate_parser

    add_simulate_parser(sub)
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
