"""``calib inspect``: what a data file holds, as calib reads it."""

from __future__ import annotations

import argparse

SUMMARY = "what a data file holds: format, kind, columns, units, metadata (--json for SI)"

DESCRIPTION = """\
Read data files as 'calib fit' would and say what was recognised: the format
(calib's CSV, a lab text export, an xlook binary file), the kind (critical-
velocity table, stop-start table, force trace or friction record), each field
with the column it came from and the unit assumed ("assumed" when the file gives
none), the fields derived from others (a friction record's load-point velocity
from its displacement, or the other way round), the number of rows, the header
metadata in SI units, and any warnings. A file that cannot be read is an error
(exit status 2) listing every problem with its line and column.

Columns whose names calib does not know can be mapped with --columns, e.g.
--columns 't=Time,disp=LVDT[mm],mu=Friction' (a unit in brackets overrides the
file's; for a raw channel it may start with a scale: 'disp=ch2[0.25 um]').

With --json, print an object per file (a list of them for several files) with
keys kind, format, n_rows, metadata, columns, sources (where each field came
from), warnings and data (every field in SI units; for a stop-start table k and
V per row even when they come from the header).

examples:
  calib inspect data/hexadecane.csv
  calib inspect --json data/hexadecane.csv | python3 -m json.tool
  calib inspect run.txt --columns 't=Time,disp=LVDT[mm],mu=Friction'
"""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from calib.commands.options import add_columns_option, add_reduce_option

    parser.add_argument("files", nargs="+", metavar="FILE", help="data files to read")
    parser.add_argument(
        "--json",
        action="store_true",
        help="print what was read as JSON, values in SI units",
    )
    add_columns_option(parser)
    add_reduce_option(parser)


def run(args: argparse.Namespace) -> int:
    import json
    import sys

    from calib.commands.options import parse_columns_option
    from calib.io import load_files
    from calib.io.summary import describe, to_json

    datasets = load_files(
        args.files,
        columns=parse_columns_option(args.columns),
        format=args.format,
        reduce=args.reduce,
    )
    if args.json:
        objects = [to_json(d) for d in datasets]
        payload = objects[0] if len(objects) == 1 else objects
        # long data lists on one line each would be unreadable anyway; keep big output compact
        indent = 1 if sum(d.n_rows for d in datasets) <= 1000 else None
        json.dump(payload, sys.stdout, indent=indent, allow_nan=False)
        sys.stdout.write("\n")
    else:
        sys.stdout.write("\n\n".join(describe(d) for d in datasets) + "\n")
    return 0
