"""``bayesmeteor sample``: sample an event's posterior and write it as netCDF (ArviZ DataTree),
with an optional corner plot and a text summary.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from bayesmeteor.cli.common import add_reading_options, parse_options, read_event_args
from bayesmeteor.errors import ValidationError
from bayesmeteor.methods import available_models

__all__ = ["add_parser", "cmd_sample"]


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Add the ``sample`` subcommand to an argparse subparsers object; returns its parser."""
    p = subparsers.add_parser(
        "sample", help="sample the posterior of the trajectory (emcee) and write it as netCDF",
        description="Sample an event's posterior under a likelihood model (point solution of "
                    "the matching classical method, Laplace start, emcee until the effective "
                    "sample size asked for) and write the ArviZ DataTree (posterior "
                    "with ra_g, dec_g, vg, v_init, ra_app, dec_app, a, e, i, q, omega, node).")
    p.add_argument("event", nargs="+", metavar="EVENT")
    p.add_argument("--model", default="mpf-linear",
                   choices=available_models(events_only=True) + ["auto"],
                   help="likelihood model (default mpf-linear); auto: sample the candidate "
                        "kinematic models, compare them by PSIS-LOO, write the selected "
                        "model's posterior with the comparison and the model average")
    p.add_argument("--candidates", default=None, metavar="M1,M2,...",
                   help="models compared by --model auto (default mpf-const,mpf-linear,"
                        "mpf-exp,flexible; add ablation, ~10x slower)")
    p.add_argument("--weights", choices=["stacking", "bb-pseudo-bma", "pseudo-bma"],
                   default=None, help="model weights of --model auto (default stacking)")
    p.add_argument("--out", required=True, metavar="POST.nc", help="output netCDF file")
    p.add_argument("--corner", metavar="PNG", help="write a corner plot")
    p.add_argument("--summary", action="store_true", help="print the posterior summary")
    p.add_argument("--json", metavar="OUT", help="write the uncertainty block (posterior "
                                                   "summary) as JSON")
    p.add_argument("--seed", type=int, default=None,
                   help="seed (default: fresh entropy, recorded in the file)")
    p.add_argument("--max-steps", type=int, default=None, metavar="N",
                   help="step cap of the sampler (default 20000)")
    p.add_argument("--walkers", type=int, default=None, metavar="N",
                   help="walkers (default max(2 ndim + 2, 32))")
    p.add_argument("--moves", choices=["stretch", "de", "de-snooker"], default="de",
                   help="emcee moves (default de: differential evolution)")
    p.add_argument("--ensembles", type=int, default=None, metavar="N",
                   help="independent ensembles (default 2: R-hat across them)")
    p.add_argument("--target-ess", type=float, default=None, metavar="N",
                   help="bulk ESS of the geocentric radiant and V_g the sampler runs for "
                        "(default 1000)")
    p.add_argument("--backend", metavar="H5", help="HDF5 file to store (and resume) the chain")
    p.add_argument("--noise", choices=["gaussian", "student_t"], default="gaussian",
                   help="noise density (default gaussian)")
    p.add_argument("--nu", type=float, default=None, help="Student-t degrees of freedom (4)")
    p.add_argument("--sigma-arcsec", type=float, default=None, metavar="S",
                   help="nominal noise of every station, arcsec (centre of its prior)")
    p.add_argument("--fixed-noise", action="store_true",
                   help="hold the noise scales at their nominal values")
    p.add_argument("--max-toffset", type=float, default=None, metavar="S",
                   help="search window of the point solution's clock offsets, s (default 2, "
                        "widened automatically; the offset prior covers the final window)")
    p.add_argument("--no-gravity", action="store_true", help="no gravity drop in the model")
    p.add_argument("-O", "--option", action="append", metavar="NAME=VALUE",
                   help="any other sample() option, VALUE parsed as JSON if it can be; "
                        "repeatable")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    add_reading_options(p)
    p.set_defaults(func=cmd_sample)
    return p


def _options(args) -> dict:

    opts = {"moves": args.moves, "noise": args.noise, "progress": not args.quiet}
    for key, val in (("max_steps", args.max_steps), ("n_walkers", args.walkers),
                     ("n_ensembles", args.ensembles), ("target_ess", args.target_ess),
                     ("backend", args.backend), ("nu", args.nu),
                     ("sigma_arcsec", args.sigma_arcsec), ("max_toffset", args.max_toffset)):
        if val is not None:
            opts[key] = val
    if args.fixed_noise:
        opts["noise_scales"] = "fixed"
    if args.no_gravity:
        opts["gravity"] = False
    if args.model == "auto":
        if args.candidates:
            opts["auto_models"] = [m.strip() for m in args.candidates.split(",") if m.strip()]
        if args.weights:
            opts["auto_method"] = args.weights
    elif args.candidates or args.weights:
        raise ValidationError("--candidates and --weights belong to --model auto")
    opts.update(parse_options(args.option, "-O"))
    return opts


def cmd_sample(args) -> int:
    from bayesmeteor.inference import sample as bayes
    from bayesmeteor.inference.sampling import to_netcdf

    event = read_event_args(args.event, args)
    t0 = time.perf_counter()
    dt = bayes.sample(event, args.model, seed=args.seed, **_options(args))
    wall = time.perf_counter() - t0
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    to_netcdf(dt, out)
    print(f"  wrote {out} ({wall:.1f} s)", file=sys.stderr)
    if dt.attrs.get("model_selection") and not args.summary:   # --summary prints it too
        from bayesmeteor.inference.compare import format_comparison

        print(format_comparison(json.loads(dt.attrs["model_selection"])))
    if args.summary:
        print(bayes.summary_text(dt))
    if args.json:
        Path(args.json).write_text(json.dumps(bayes.posterior_summary(dt), indent=2) + "\n")
        print(f"  wrote {args.json}", file=sys.stderr)
    if args.corner:
        import matplotlib

        matplotlib.use("Agg")
        from bayesmeteor.reports.posterior_plots import corner_plot

        fig = corner_plot(dt, kinematic=_kinematic_names(dt))
        fig.savefig(args.corner, dpi=100, bbox_inches="tight")
        print(f"  wrote {args.corner}", file=sys.stderr)
    return 0


def _kinematic_names(dt) -> list[str]:
    """The speed/deceleration parameters of the posterior, for the corner plot."""
    raw = dt.attrs.get("param_names", "[]")
    names = json.loads(raw) if isinstance(raw, str) else list(raw)
    return [n for n in names if n in ("v_mean", "lag", "t0", "ln_a2")]
