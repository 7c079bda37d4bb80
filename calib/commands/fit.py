"""``calib fit``: calibrate friction laws on data files and compare them by evidence."""

from __future__ import annotations

import argparse

SUMMARY = "fit friction laws to data files: estimators, posteriors, evidence, report"
DESCRIPTION = """\
Calibrate friction laws on the files of one experiment (critical-velocity
tables V_c(k), stop-start tables, traces, friction records of velocity steps
and slide-hold-slide tests) and say which law the data favour.

Stages, each saved in the output directory as soon as it is done:
  1. closed-form estimates (for models I and II: eqs. 17 and 25 of Batista &
     Carlson 1998),
  2. the same refined on the simulation (V_c(up) from the stick-slip dynamics),
  3. power law V_c ~ k^-gamma, and tau from the stop-start onset via t* (eq. 5),
  4. emcee posteriors and the Bayesian evidence of each law (thermodynamic
     integration with stepping stone and a nested-sampling check, or importance
     sampling when every likelihood evaluation simulates; Laplace and BIC beside
     them) and the Bayes factor of every pair,
  5. report.html / report.md with figures, summary.json, samples and chains.

An interrupted run keeps the stages it finished; --resume continues the chains.
A run that fails before its first stage is done (bad data, a parameter without a
value) leaves the output directory as it found it, and makes none.
One run at a time per output directory: a second run on a directory in use stops
at once (exit status 2) and names the run that holds it (DIR/.calib.lock).

Friction records (mu against time, with the load-point displacement) are fitted
sample by sample on the simulated slider: each velocity step alone by least
squares (the step table), the whole record in the posterior; the noise is white
or AR(1) (chosen from the least-squares residuals unless --noise says), and a
machine stiffness the file does not state is fitted with --free k.

examples:
  calib fit data/hexadecane.csv            (writes reports/hexadecane/)
  calib fit data/velstep4_BRAVA_expb819_basalt.txt --model aging,slip --k free
  calib fit RECORD --model aging --states 1,2 --fix k=0.005/um --trend linear
"""


#: what a run refused by a directory in use can do (calib.io.lock.OutputDirectoryInUse)
IN_USE_REMEDY = "wait until that run finishes, or write elsewhere with --out DIR"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of ``calib fit``, in the order ``calib fit --help`` lists them."""
    from calib.commands.options import add_columns_option, add_reduce_option

    _add_data_options(parser)
    _add_sampling_options(parser)
    _add_execution_options(parser)
    _add_parameter_options(parser)
    _add_record_options(parser)
    add_columns_option(parser)
    add_reduce_option(parser)


def _add_data_options(parser: argparse.ArgumentParser) -> None:
    """The data files, the laws to fit and the output directory."""
    from calib.commands.options import law_choices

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


def _add_sampling_options(parser: argparse.ArgumentParser) -> None:
    """The seed of every draw, the emcee sampler and how the evidence is computed."""
    parser.add_argument("--seed", type=int, default=1, help="seed of every random draw (1)")
    parser.add_argument("--walkers", type=int, default=32, help="emcee walkers (32)")
    parser.add_argument("--max-steps", type=int, default=20_000, help="step cap per chain (20000)")
    parser.add_argument(
        "--temperatures", type=int, default=20, help="rungs of the evidence ladder (20)"
    )
    parser.add_argument(
        "--evidence",
        choices=("auto", "ladder", "importance"),
        default="auto",
        help="how ln Z is computed: the thermodynamic-integration ladder, or importance "
        "sampling from proposals fitted to the posterior; auto (default): importance "
        "sampling when every likelihood evaluation simulates (friction records)",
    )


def _add_execution_options(parser: argparse.ArgumentParser) -> None:
    """Where the work runs, whether the posterior stage runs, resuming, progress output."""
    parser.add_argument(
        "--workers",
        type=_workers,
        default="auto",
        metavar="N|auto",
        help="local processes for the posteriors: the laws run side by side (with one "
        "law, an expensive likelihood is split by walkers). 'auto' (default): one per "
        "law, up to the CPUs available; 1: all in this process (whose compiled batch "
        "loops still use every CPU). Results do not depend on it",
    )
    parser.add_argument(
        "--scheduler", default=None, help="dask scheduler address, or 'local' for a LocalCluster"
    )
    parser.add_argument(
        "--no-posterior", action="store_true", help="estimators only (no MCMC, no evidence)"
    )
    parser.add_argument("--resume", action="store_true", help="continue interrupted chains")
    parser.add_argument("--quiet", action="store_true", help="no progress output")


def _workers(text: str) -> int | str:
    """--workers N (N >= 1) or 'auto'."""
    if text.strip().lower() == "auto":
        return "auto"
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected a whole number >= 1 or 'auto', got {text!r}"
        ) from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a whole number >= 1 or 'auto', got {value}")
    return value


def _add_parameter_options(parser: argparse.ArgumentParser) -> None:
    """The 'parameters' group: parameters held, freed, and numbers of state variables."""
    group = parser.add_argument_group("parameters")
    group.add_argument(
        "--fix",
        action="append",
        metavar="NAME=Q",
        help="hold a parameter at a value (SI number or quantity with units; repeatable), "
        "e.g. --fix k=0.005/um --fix v0=1um/s",
    )
    group.add_argument(
        "--k",
        metavar="Q|free",
        help="the machine stiffness over the normal stress: a value (e.g. 0.005/um), or 'free' "
        "to fit it; default: the file header's (shorthand for --fix k=Q and --free k)",
    )
    group.add_argument(
        "--free",
        metavar="NAME[,NAME...]",
        help="estimate a parameter the data files would state, e.g. 'k' (a machine "
        "stiffness), with its law's prior",
    )
    group.add_argument(
        "--states",
        default="1",
        metavar="N[,N...]",
        help="numbers of state variables of the laws that take several; each is its own "
        "law in the comparison, e.g. '1,2' fits aging and aging-2sv (default 1)",
    )


def _add_record_options(parser: argparse.ArgumentParser) -> None:
    """The 'friction records' group: the steps fitted one by one, the joint fit, the
    trend and the noise model of mu."""
    records = parser.add_argument_group("friction records")
    records.add_argument(
        "--steps",
        default="all",
        metavar="N[,N...]|all",
        help="which velocity steps and holds (numbered from 1, as 'calib extract' lists "
        "them) to fit one by one, each on its steady-state window; all (default): those "
        "that can be fitted (extract says why the others cannot)",
    )
    records.add_argument(
        "--window",
        metavar="BEFORE,AFTER",
        help="the fit window of every step: load-point slip before and after its change "
        "('50um,200um') or rows ('2000,5000'); default: the steady-state rule that "
        "'calib extract' states and shows",
    )
    records.add_argument(
        "--joint",
        action="store_true",
        help="fit the whole record in one simulation only (no step-by-step table)",
    )
    records.add_argument(
        "--trend",
        choices=("none", "linear"),
        default="none",
        help="fit a linear trend of mu in load-point displacement (default none)",
    )
    records.add_argument(
        "--noise",
        choices=("auto", "white", "ar1"),
        default="auto",
        help="noise model of mu: white, AR(1), or auto: AR(1) when the lag-1 correlation of "
        "the least-squares residuals exceeds 0.2 (default auto)",
    )


def run(args: argparse.Namespace) -> int:
    import shlex
    import sys
    from pathlib import Path

    from calib.commands.extract import parse_window
    from calib.commands.options import (
        fit_settings_from,
        parse_fixed,
        parse_models,
        parse_whole_numbers,
        progress_reporter,
        reading_options,
    )
    from calib.errors import InputError
    from calib.io.lock import OutputDirectoryInUse
    from calib.jobs import fit_and_report
    from calib.results import FitResult

    folders = [f for f in args.files if Path(f).is_dir()]
    if folders:
        raise InputError(
            ", ".join(folders) + ": a directory, not a data file; give the data files in it"
        )
    missing = [f for f in args.files if not Path(f).is_file()]
    if missing:
        raise InputError("no such file: " + ", ".join(missing))
    models = parse_models(args.model)
    k_free = ("k",) if (args.k or "").strip().lower() == "free" else ()
    if args.k and any(f.split("=", 1)[0].strip() == "k" for f in args.fix or ()):
        raise InputError(f"--k {args.k} and --fix k=...: give the stiffness once")
    k_fix = [f"k={args.k}"] if args.k and not k_free else []
    settings = fit_settings_from(
        models=models,
        walkers=args.walkers,
        max_steps=args.max_steps,
        temperatures=args.temperatures,
        seed=args.seed,
        workers=args.workers,
        scheduler=args.scheduler,
        resume=args.resume,
        posterior=not args.no_posterior,
        fixed=parse_fixed([*(args.fix or ()), *k_fix], models),
        free=tuple(p.strip() for p in (args.free or "").split(",") if p.strip()) + k_free,
        states=parse_whole_numbers(args.states, "--states"),
        steps=None
        if args.steps.strip().lower() == "all"
        else parse_whole_numbers(args.steps, "--steps"),
        joint=args.joint,
        window=parse_window(args.window),
        trend=args.trend,
        noise=args.noise,
        evidence=args.evidence,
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
                **reading_options(args),
            )
    except OutputDirectoryInUse as exc:
        raise exc.with_remedy(IN_USE_REMEDY) from None
    print(FitResult.read(out / "summary.json").summary())
    print(f"\nwrote {out / 'summary.json'}")
    if (out / "report.html").exists():
        print(f"wrote {out / 'report.html'}")
    return 0
