"""``calib run``: a declarative run described by a TOML pipeline file."""

from __future__ import annotations

import argparse

SUMMARY = "run a pipeline file (a fit, a synthetic validation, or the paper reproduction)"
DESCRIPTION = """\
Run a declarative pipeline: a TOML file whose top-level `kind` is

  fit         data files, models, priors, sampler and evidence settings, output dir
              (pipelines/hexadecane.toml is `calib fit data/hexadecane.csv` written out)
  validation  synthetic V_c(up) tables from known parameters, fitted back: coverage of
              the 95 % intervals and the model choice (pipelines/synthetic_validation.toml)
  paper       Batista & Carlson (1998) reproduced by the simulation, no fitting
              (pipelines/batista_carlson_1998.toml -> reports/batista_carlson_1998/)

Paths in the file are relative to the file; quantities may carry units ("2 s",
"1 1/um"). Every problem with the file (unknown key, wrong type, bad quantity,
missing data file) is listed at once. See pipelines/README.md for the schema.

Stage lines go to stderr as the run proceeds (--quiet: none). One run at a time per
output directory: a second run on a directory in use stops at once (exit status 2).

example:  calib run pipelines/batista_carlson_1998.toml --out /tmp/paper
"""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("pipeline", metavar="PIPELINE.toml", help="the pipeline file")
    parser.add_argument(
        "--out", metavar="DIR", default=None, help="output directory (overrides [output] dir)"
    )
    parser.add_argument("--check", action="store_true", help="only validate the file; run nothing")
    parser.add_argument("--quiet", action="store_true", help="no progress lines on stderr")


def run(args: argparse.Namespace) -> int:
    import sys
    from pathlib import Path

    from calib.commands.options import progress_reporter
    from calib.io.lock import OutputDirectoryInUse
    from calib.jobs import run_pipeline
    from calib.pipeline import load_pipeline

    pipeline = load_pipeline(args.pipeline)
    if args.check:
        print(f"{args.pipeline}: a valid {pipeline.kind} pipeline")
        return 0
    try:
        if pipeline.kind == "paper":  # the paper reports one line of text per stage
            written = run_pipeline(
                pipeline,
                out_dir=Path(args.out) if args.out else None,
                progress=None if args.quiet else StageLines(sys.stderr),
            )
        else:  # fits: stage lines and progress bars, as calib fit shows them
            with progress_reporter(enabled=not args.quiet) as progress:
                written = run_pipeline(
                    pipeline, out_dir=Path(args.out) if args.out else None, progress=progress
                )
    except OutputDirectoryInUse as exc:
        raise exc.with_remedy(
            "wait until that run finishes, or write elsewhere with --out DIR "
            "(or the pipeline's [output] dir)"
        ) from None
    from calib.results import FitResult

    cwd = Path.cwd()
    for path in written:
        path = Path(path)
        if path.is_dir() and (path / "summary.json").is_file():
            # a fit: the same results summary as 'calib fit' prints
            print(FitResult.read(path / "summary.json").summary() + "\n")
        try:
            shown = path.resolve().relative_to(cwd)
        except ValueError:
            shown = path
        print(f"wrote {shown}", file=sys.stdout)
    return 0


class StageLines:
    """The progress callback of ``calib run``: one line per stage on ``stream``,
    stamped with the time since the run started, e.g. ``[  12.3 s] Fig. 4: ...``."""

    def __init__(self, stream):
        import time

        self._clock = time.perf_counter
        self._t0 = self._clock()
        self._stream = stream

    def __call__(self, message: str) -> None:
        print(f"[{self._clock() - self._t0:7.1f} s] {message}", file=self._stream, flush=True)
