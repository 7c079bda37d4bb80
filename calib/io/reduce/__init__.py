"""Reduction as a declared recipe: raw channels -> a friction record calib can fit.

A recipe is data, never code: calib's own TOML (:mod:`calib.io.reduce.toml_recipe`) or
an xlook reduction script (:mod:`calib.io.reduce.xlook_script`), parsed into typed
steps (:mod:`calib.io.reduce.recipe`) and applied in float64
(:mod:`calib.io.reduce.apply`) to the channels of a raw file as calib's raw-table layer
reads them (:func:`calib.io.raw.read_raw`, the same table ``calib inspect`` shows; an
xlook channel's column number is its header slot + 1). The result is a friction record
whose header records the raw file's sha256 and the recipe (:mod:`calib.io.reduce.record`),
or a calib CSV file.

Which format a recipe is: TOML when its name ends in ``.toml`` or it has a ``[[step]]``
table; otherwise an xlook script (``begin`` or an xlook command on its first command
line). Anything else is an error that says so.
"""

from __future__ import annotations

import re
from pathlib import Path

from calib.errors import InputError
from calib.io.raw import read_raw
from calib.io.reduce.apply import apply_recipe
from calib.io.reduce.recipe import Recipe, ReducedTable
from calib.io.reduce.record import finite_table, to_record, write_reduced_csv
from calib.io.reduce.toml_recipe import parse_toml_recipe
from calib.io.reduce.xlook_script import looks_like_xlook_script, parse_xlook_script

_TOML_HINT_RE = re.compile(r"^\s*\[\[\s*step\s*\]\]", re.MULTILINE)


def parse_recipe(text: str, source: str = "<recipe>") -> Recipe:
    """A recipe from its text, TOML or xlook script (sniffed, see the module docs)."""
    if source.endswith(".toml") or _TOML_HINT_RE.search(text):
        return parse_toml_recipe(text, source)
    if looks_like_xlook_script(text):
        return parse_xlook_script(text, source)
    raise InputError(
        f"{source}: neither a TOML recipe (no [[step]] table) nor an xlook script (its "
        "first command is not 'begin' or an xlook reduction command such as 'math')"
    )


def load_recipe(recipe) -> Recipe:
    """A :class:`Recipe`, or the recipe in a file (path)."""
    if isinstance(recipe, Recipe):
        return recipe
    path = Path(recipe)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise InputError(f"{path}: no such recipe file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"{path}: cannot read the recipe ({exc})") from None
    return parse_recipe(text, str(path))


def reduce_table(
    raw_path, recipe, *, format: str | None = None, encoding: str | None = None
) -> ReducedTable:
    """The reduced table of a raw file (``recipe``: a Recipe or a recipe file).

    ``format`` and ``encoding`` are :func:`calib.io.raw.read_raw`'s. Rows where a field
    (time, displacement, mu, stresses...) is not finite are left out, and so are other
    columns that are not finite somewhere, each with a note.
    """
    recipe = load_recipe(recipe)
    raw = read_raw(raw_path, format=format, encoding=encoding)
    return finite_table(apply_recipe(raw, recipe))


def reduce_file(raw_path, recipe, *, format: str | None = None, encoding: str | None = None):
    """The friction record of a raw file reduced by ``recipe`` (a Recipe or a file).

    Raises
    ------
    InputError
        A recipe that cannot be read or applied (each problem with file:line:column).
    DataError
        A raw file that cannot be read, or reduced columns that are not a record.
    """
    return to_record(reduce_table(raw_path, recipe, format=format, encoding=encoding))


__all__ = [
    "Recipe",
    "ReducedTable",
    "apply_recipe",
    "load_recipe",
    "parse_recipe",
    "reduce_file",
    "reduce_table",
    "to_record",
    "write_reduced_csv",
]
