"""``calib inspect``: what a data file holds, as calib reads it."""

from __future__ import annotations

import argparse

SUMMARY = "what a data file holds: format, kind, channels, units, ranges, what is unusual"

DESCRIPTION = """\
Read data files as 'calib fit' would and say what was recognised: the format
(calib's CSV, a lab text export, an xlook binary file), the kind (critical-
velocity table, stop-start table, force trace or friction record), each field
with the column it came from and the unit assumed ("assumed" when the file gives
none), the fields derived from others (a friction record's load-point velocity
from its displacement, or the other way round), the number of rows, the header
metadata in SI units, and any warnings; then every channel (column) of the file
as written: name, unit, range, and what is unusual (a constant channel that may be
a sample period, instrument units, a normal stress <= 0, time that repeats or
steps back, changes of the sampling rate, jumps that look like transducer resets).

A file that is readable as a table but is not a data set as it stands (a raw
xlook file in ADC bits, a time channel that is a sample period...) is still shown,
with why calib cannot use it as it is and what it would need (a --columns
mapping, a reduction recipe, --rows); 'calib fit' and 'calib extract' refuse it
with the same reasons. Only a file that cannot be read at all is an error (exit
status 2) listing every problem with its line and column.

Rows a friction record cannot use (normal stress <= 0 before loading or after
unloading, a repeated time, a row out of time order) are left out with a warning
naming them; --rows A:B keeps only data rows A to B (1-based, both included).
Text files may be UTF-8, UTF-16 or cp1252/Latin-1 (detected; --encoding to say).

With --reduce RECIPE, what is shown is the record the recipe makes of the raw
file (the raw channels: 'calib inspect RAW' without it); a recipe whose result is
not a friction record is an error (exit status 2) saying why.

Columns whose names calib does not know can be mapped with --columns, e.g.
--columns 't=Time,disp=LVDT[mm],mu=Friction' (a unit in brackets overrides the
file's; for a raw channel it may start with a scale: 'disp=ch2[0.25 um]').

With --json, print an object per file (a list of them for several files) with
keys kind, format, n_rows, metadata, columns, sources (where each field came
from), warnings and data (every field in SI units; for a stop-start table k and
V per row even when they come from the header), and channels (each with number,
name, unit, n, n_not_numbers, min, max, first, last, constant, monotonic, field),
unusual (the notes), encoding and usable. For a file that is not a data set as it
stands: kind null, usable false, n_rows, channels, unusual, problems and needs.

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


def _inspect(path: str, options: dict):
    """``(data set or None, raw table or None, problems)`` of one file: the data set as
    calib fit would read it, else its raw table and why it is not one. A file with
    faults of its own (a cell that is not a number, a short row) is an error. With a
    reduction recipe, the reduced record or the error that says why it is not one: the
    raw channels are not what is inspected then (``calib inspect RAW`` lists them)."""
    from calib.errors import DataError
    from calib.io import load_file
    from calib.io.raw import read_raw, select_rows

    if options.get("reduce") is not None:
        return load_file(path, **options), None, []
    dataset, problems = None, []
    try:
        dataset = load_file(path, **options)
    except DataError as exc:
        problems = exc.problems
    try:
        table = read_raw(path, format=options["format"], encoding=options["encoding"])
        table = select_rows(table, options["rows"], path=path)
    except DataError as exc:
        if dataset is None:
            raise DataError(path, problems or exc.problems) from None
        table = None
    if dataset is None and table.faults:
        raise DataError(path, problems)  # faults of the file itself (bad cells, short rows)
    return dataset, table, problems


def run(args: argparse.Namespace) -> int:
    import json
    import sys

    from calib.commands.options import reading_options
    from calib.errors import DataError
    from calib.io.summary import (
        describe,
        describe_channels,
        describe_raw,
        raw_to_json,
        to_json,
        with_channels,
    )

    options = reading_options(args)
    found, failures = [], []
    for path in args.files:
        try:
            found.append(_inspect(path, options))
        except DataError as exc:
            failures.append(exc)
    if failures:
        raise (
            failures[0]
            if len(failures) == 1
            else DataError(
                ", ".join(f.path for f in failures),
                [f"{f.path}: {p}" for f in failures for p in f.problems],
            )
        )
    if args.json:
        objects = [
            raw_to_json(t, p)
            if d is None
            else (to_json(d) if t is None else with_channels(to_json(d), t))
            for d, t, p in found
        ]
        payload = objects[0] if len(objects) == 1 else objects
        # long data lists on one line each would be unreadable anyway; keep big output compact
        indent = 1 if sum(o["n_rows"] for o in objects) <= 1000 else None
        json.dump(payload, sys.stdout, indent=indent, allow_nan=False)
        sys.stdout.write("\n")
    else:
        texts = [
            describe_raw(t, p)
            if d is None
            else "\n".join([describe(d), *(describe_channels(t) if t is not None else [])])
            for d, t, p in found
        ]
        sys.stdout.write("\n\n".join(texts) + "\n")
    return 0
