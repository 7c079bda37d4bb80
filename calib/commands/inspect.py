"""``calib inspect``: what a data file holds, as calib reads it."""

from __future__ import annotations

import argparse

SUMMARY = "what a data file holds: kind, columns, units, metadata (--json for SI values)"

DESCRIPTION = """\
Read data files as 'calib fit' would and say what was recognised: the kind
(critical-velocity table, stop-start table or force trace), each column with the
unit it is written in, the number of rows, the header metadata in SI units, and
any warnings. A file that cannot be read is an error (exit status 2) listing
every problem with its line and column.

With --json, print an object per file (a list of them for several files) with
keys kind, n_rows, metadata, columns, warnings and data (every column in SI
units; for a stop-start table k and V per row even when they come from the
header).

examples:
  calib inspect data/hexadecane.csv
  calib inspect --json data/hexadecane.csv | python3 -m json.tool
"""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("files", nargs="+", metavar="FILE", help="data files (CSV) to read")
    parser.add_argument(
        "--json",
        action="store_true",
        help="print what was read as JSON, values in SI units",
    )


def run(args: argparse.Namespace) -> int:
    import json
    import sys

    from calib.io import load_files
    from calib.io.summary import describe, to_json

    datasets = load_files(args.files)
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
