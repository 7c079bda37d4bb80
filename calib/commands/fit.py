"""``calib fit``: calibrate friction laws on data files and compare them by evidence."""

from __future__ import annotations

import argparse

SUMMARY = "fit friction laws to data files: estimators, posteriors, evidence, report"
DESCRIPTION = """\
Calibrate friction laws on the files of one experiment (critical-velocity
tables V_c(k), stop-start tables, traces) and say which law the data favour.

Stages, each saved in the output directory as soon as it is done:
  1. closed-form estimates (for models I and II: eqs. 17 and 25 of Batista &
     Carlson 1998),
  2. the same refined on the simulation (V_c(up) from the stick-slip dynamics),
  3. power law V_c ~ k^-gamma, and tau from the stop-start onset via t* (eq. 5),
  4. emcee posteriors and the Bayesian evidence of each law (thermodynamic
     integration, stepping stone, Laplace, BIC) and the Bayes factor of every pair,
  5. report.html / report.md with figures, summary.json, samples and chains.

An interrupted run keeps the stages it finished; --resume continues the chains.
One run at a time per output directory: a second run on a directory in use stops
at once (exit status 2) and names the run that holds it (DIR/.calib.lock).

example:  calib fit data/hexadecane.csv            (writes reports/hexadecane/)
"""


#: what a run refused by a directory in use can do (calib.io.lock.OutputDirectoryInUse)
IN_USE_REMEDY = "wait until that run finishes, or write elsewhere with --out DIR"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from calib.commands.options import add_columns_option, law_choices

    parser.add_argument("files", nargs="+", metavar="FILE", help="data files of one experiment")
    parser.add_argument(
        "--model",
        metavar="LAW[,LAW...]",
        default=None,
        help="which law(s) to fit, comma-separated (default: every law that predicts the data; "
        f"available: {', '.join(law_choices())}; 'both' means I,II)",
    )
    parser.add_argument(
        "--out", metavar="DIR", help="output directory (default: reports/<first file's stem>/)"
    )
    parser.add_argument("--seed", type=int, default=1, help="seed of every random draw (1)")
    parser.add_argument("--walkers", type=int, default=32, help="emcee walkers (32)")
    parser.add_argument("--max-steps", type=int, default=20_000, help="step cap per chain (20000)")
    parser.add_argument(
        "--temperatures", type=int, default=20, help="rungs of the evidence ladder (20)"
    )
    parser.add_argument(
        "--workers",
        type=int,
        default=None,
        help="local processes: laws run in parallel, expensive likelihoods split by walkers",
    )
    parser.add_argument(
        "--scheduler", default=None, help="dask scheduler address, or 'local' for a LocalCluster"
    )
    parser.add_argument(
        "--no-posterior", action="store_true", help="estimators only (no MCMC, no evidence)"
    )
    parser.add_argument("--resume", action="store_true", help="continue interrupted chains")
    parser.add_argument("--quiet", action="store_true", help="no progress output")
    add_columns_option(parser)


def run(args: argparse.Namespace) -> int:
    import shlex
    import sys
    from pathlib import Path

    from calib.commands.options import (
        fit_settings_from,
        parse_columns_option,
        parse_models,
        progress_reporter,
    )
    from calib.errors import InputError
    from calib.io.lock import OutputDirectoryInUse
    from calib.jobs import fit_and_report
    from calib.results import FitResult

    missing = [f for f in args.files if not Path(f).is_file()]
    if missing:
        raise InputError("no such file: " + ", ".join(missing))
    settings = fit_settings_from(
        models=parse_models(args.model),
        walkers=args.walkers,
        max_steps=args.max_steps,
        temperatures=args.temperatures,
        seed=args.seed,
        workers=args.workers,
        scheduler=args.scheduler,
        resume=args.resume,
        posterior=not args.no_posterior,
    )
    command = "calib fit " + " ".join(shlex.quote(a) for a in sys.argv[2:] or args.files)
    try:
        with progress_reporter(enabled=not args.quiet) as progress:
            out = fit_and_report(
                [Path(f) for f in args.files],
                settings,
                out_dir=Path(args.out) if args.out else None,
                command=command,
                progress=progress,
                columns=parse_columns_option(args.columns),
                format=args.format,
            )
    except OutputDirectoryInUse as exc:
        raise exc.with_remedy(IN_USE_REMEDY) from None
    print(FitResult.read(out / "summary.json").summary())
    print(f"\nwrote {out / 'summary.json'}")
    if (out / "report.html").exists():
        print(f"wrote {out / 'report.html'}")
    return 0
