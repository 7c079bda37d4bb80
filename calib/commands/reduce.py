"""``calib reduce``: a raw record reduced by a declared recipe, written as calib CSV."""

from __future__ import annotations

import argparse

SUMMARY = "reduce a raw record (ADC channels) by a TOML recipe or an xlook script"

DESCRIPTION = """\
Apply a reduction recipe to the channels of a raw file (an xlook binary file or a
delimited text table, its channels in instrument units such as ADC bits) and write
the reduced record as calib CSV. The recipe is calib's TOML ([[step]] tables: scale,
running_sum, zero, remove_offset, set, delete_rows, delete_column, math,
elastic_correction, decimate, rename) or a lab's xlook reduction script (the commands
math, math_int, summation, zero, offset_int, r_col, r_row, ec and name are applied;
every other line is listed, with its number, as not applied). Nothing in a recipe is
evaluated as code.

The CSV's header records the raw file's sha256 and the recipe (file, format, sha256
and text), so the reduced record says where it came from; 'calib fit' carries it into
summary.json. 'calib inspect', 'extract' and 'fit' take --reduce RECIPE to reduce on
the fly.

Without --out, prints the reduced columns and the notes, and writes nothing. A recipe
that cannot be read or applied is an error (exit status 2) listing every problem as
FILE:LINE:COLUMN.

examples:
  calib reduce p655intact100l p655_r --out p655.csv
  calib reduce run.bin recipe.toml --out run.csv
  calib inspect run.bin --reduce recipe.toml
"""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("raw", metavar="RAW", help="the raw file (xlook binary or text table)")
    parser.add_argument("recipe", metavar="RECIPE", help="a TOML recipe or an xlook script")
    parser.add_argument("--out", metavar="FILE.csv", help="write the reduced record here")
    parser.add_argument(
        "--precision",
        choices=("float64", "float32"),
        help="float32: compute as xlook does (float32 values and sums, to reproduce a lab's "
        "xlook numbers, rounding included); default: the recipe's (float64 unless a TOML "
        'recipe says precision = "float32")',
    )
    parser.add_argument(
        "--format",
        metavar="NAME",
        help="read RAW as this format (xlook, delimited, calib-csv) instead of the one recognised",
    )
    parser.add_argument(
        "--encoding",
        metavar="NAME",
        help="the text encoding of a text RAW (utf-8, utf-16, cp1252, latin-1...); by default "
        "detected",
    )


def run(args: argparse.Namespace) -> int:
    import dataclasses

    from calib.io.loaders import check_encoding
    from calib.io.reduce import load_recipe, reduce_table, write_reduced_csv
    from calib.io.reduce.record import field_columns

    recipe = load_recipe(args.recipe)
    if args.precision:
        recipe = dataclasses.replace(recipe, precision=args.precision)
    encoding = None if args.encoding is None else check_encoding(args.encoding)
    table = reduce_table(args.raw, recipe, format=args.format, encoding=encoding)
    fields, warnings = field_columns(table)
    names = {id(c): f for f, c in fields.items()}
    lines = [
        f"{args.raw} ({table.raw.format}, {table.raw.n_rows} rows, sha256 {table.raw.sha256})",
        f"reduced by {table.recipe.source} ({table.recipe.format}, "
        f"{len(table.recipe.steps)} steps applied in {table.recipe.precision}, sha256 "
        f"{table.recipe.sha256}): "
        f"{table.n_rows} rows",
    ]
    for c in table.columns:
        field = f" -> {names[id(c)]}" if id(c) in names else ""
        lo, hi = (c.values.min(), c.values.max()) if c.values.size else (float("nan"),) * 2
        lines.append(f"  {c.name} [{c.unit}]{field}: {lo:.6g} .. {hi:.6g}")
    for note in [*table.notes, *warnings]:
        lines.append(f"note: {note}")
    if args.out:
        path = write_reduced_csv(args.out, table)
        lines.append(f"wrote {path}")
    print("\n".join(lines))
    return 0
