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

example:  calib run pipelines/batista_carlson_1998.toml --out /tmp/paper
"""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("pipeline", metavar="PIPELINE.toml", help="the pipeline file")
    parser.add_argument(
        "--out", metavar="DIR", default=None, help="output directory (overrides [output] dir)"
    )
    parser.add_argument("--check", action="store_true", help="only validate the file; run nothing")


def run(args: argparse.Namespace) -> int:
    import sys
    from pathlib import Path

    from calib.pipeline import load_pipeline, run_pipeline

    pipeline = load_pipeline(args.pipeline)
    if args.check:
        print(f"{args.pipeline}: a valid {pipeline.kind} pipeline")
        return 0
    written = run_pipeline(pipeline, out_dir=Path(args.out) if args.out else None)
    cwd = Path.cwd()
    for path in written:
        path = Path(path)
        try:
            shown = path.resolve().relative_to(cwd)
        except ValueError:
            shown = path
        print(f"wrote {shown}", file=sys.stdout)
    return 0
