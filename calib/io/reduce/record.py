"""A reduced table as calib uses it: a friction record in SI, or a calib CSV file.

The output columns become a friction record's fields by the recipe's ``[fields]``
table, or else by their names as calib recognises them (``Time``, ``LP_disp``,
``Shear_stress``, ``Nor_stress``, ``mu``... see ``data/README.md``), in the units the
recipe gave them. The record's header carries the provenance: the raw file's sha256,
the recipe's file, format, sha256 and text.
"""

from __future__ import annotations

import json
import re
from types import MappingProxyType

import numpy as np

from calib.errors import DataError, InputError
from calib.io.datasets import FrictionRecord
from calib.io.formats import COLUMNS, RECORD_FIELDS, resolve_column
from calib.io.raw import RawChannel
from calib.io.records import names_by_number
from calib.io.reduce.recipe import ReducedTable

#: units as written by xlook that pint does not know
_UNIT_SPELLINGS = {"sec": "s", "secs": "s", "msec": "ms", ".": "", "-": ""}


def _unit(text: str) -> str:
    from calib.units import UNIT_ALIASES

    t = text.strip()
    return _UNIT_SPELLINGS.get(t.lower(), UNIT_ALIASES.get(t.lower(), t))


def field_columns(table: ReducedTable) -> tuple[dict[str, RawChannel], list[str]]:
    """calib field -> output column, and warnings (a field claimed twice, a missing one)."""
    warnings: list[str] = []
    by_name = {c.name.lower(): c for c in table.columns}
    out: dict[str, RawChannel] = {}
    for field, name in table.recipe.fields.items():
        column = by_name.get(name.lower())
        if column is None:
            raise InputError(
                f"{table.recipe.source}: [fields] {field} = {name!r}: no such output column "
                f"(the output columns: {', '.join(c.name for c in table.columns)})"
            )
        out[field] = column
    for c in table.columns:
        if any(c is v for v in out.values()):
            continue
        field = resolve_column(c.name)
        if field not in RECORD_FIELDS:
            continue
        if field in out:
            warnings.append(
                f"output column {c.name!r} would be {field}, but {out[field].name!r} is; ignored"
            )
            continue
        out[field] = c
    return out, warnings


def _rows_text(rows: np.ndarray) -> str:
    shown = ", ".join(map(str, rows[:5].tolist()))
    return shown + (f", ... ({rows.size} rows)" if rows.size > 5 else "")


def finite_table(table: ReducedTable) -> ReducedTable:
    """``table`` without the rows where a field's value is not finite (0/0 where a
    script divides by a normal stress it zeroed) and without the other columns that
    still hold such values, each left out with a note (row numbers after the recipe)."""
    import dataclasses

    fields, _ = field_columns(table)
    claimed = {id(c) for c in fields.values()}
    bad = np.zeros(table.n_rows, dtype=bool)
    notes = []
    for c in table.columns:
        if id(c) in claimed:
            rows = np.flatnonzero(~np.isfinite(c.values))
            if rows.size:
                notes.append(
                    f"column {c.name!r} is not finite in rows {_rows_text(rows)}: "
                    "those rows are left out"
                )
                bad[rows] = True
    keep = ~bad
    columns = []
    for c in table.columns:
        values = c.values[keep]
        rows = np.flatnonzero(~np.isfinite(values))
        if rows.size:
            notes.append(f"column {c.name!r} is not finite in {rows.size} rows: left out")
            continue
        values.setflags(write=False)
        columns.append(RawChannel(c.number, c.name, c.unit, values))
    if not notes:
        return table
    if table.recipe.fields:
        names = {c.name.lower() for c in columns}
        lost = [n for n in table.recipe.fields.values() if n.lower() not in names]
        if lost:
            raise InputError(f"{table.recipe.source}: [fields] names {lost}, left out")
    raw_rows, left_out = table.raw_rows, table.left_out
    if raw_rows is not None:
        raw_rows, left_out = raw_rows[keep], (*left_out, *map(int, raw_rows[bad]))
    return dataclasses.replace(
        table,
        columns=tuple(columns),
        n_rows=int(keep.sum()),
        notes=(*table.notes, *notes),
        raw_rows=raw_rows,
        left_out=left_out,
    )


def provenance(table: ReducedTable) -> dict[str, str]:
    """The header keys that say where a reduced record came from (one line each)."""
    recipe, raw = table.recipe, table.raw
    return {
        "source": f"reduced by calib from the raw file {raw.source}",
        "raw_file": raw.source,
        "raw_sha256": raw.sha256,
        "recipe_file": recipe.source,
        "recipe_format": recipe.format,
        "recipe_sha256": recipe.sha256,
        "recipe_precision": recipe.precision,
        "recipe": json.dumps(recipe.text),
    }


def _si(field: str, column: RawChannel, where: str) -> np.ndarray:
    from calib.units import unit_factor

    quantity = COLUMNS[field].quantity
    try:
        scale, offset = unit_factor(_unit(column.unit), quantity)
    except InputError as exc:
        raise InputError(
            f"{where}: output column {column.name!r} is {field} but its unit "
            f"{column.unit!r} is not one of {quantity} ({exc}); give it a unit in the recipe"
        ) from None
    return column.values * scale + offset


def _hints(fields: dict[str, RawChannel]) -> list[str]:
    """What to do about a normal stress or layer thickness <= 0 (rows before contact)."""
    out = []
    for field in ("normal_stress", "layer_thickness"):
        c = fields.get(field)
        bad = np.flatnonzero(~(c.values > 0)) if c is not None else np.zeros(0, int)
        if bad.size:
            out.append(
                f"{c.name!r} is {field}, which must be > 0: {bad.size} rows are not (rows "
                f"{bad[0]}..{bad[-1]} of the reduced table; before contact?); delete them in "
                "the recipe (delete_rows / r_row) or set them"
            )
    return out


def to_record(table: ReducedTable) -> FrictionRecord:
    """The friction record of a reduced table (fields in SI; provenance in the header).

    The record is read from the table's calib CSV (in memory) by calib's own CSV
    reader, so that it obeys the same rules as the file ``calib reduce --out`` writes;
    its path and sha256 are then the raw file's.

    Raises
    ------
    DataError
        When the reduced columns are not a friction record (no time, a time that does
        not increase, a normal stress <= 0...), naming the rows of the reduced table.
    """
    import dataclasses

    from calib.io.readers import get_reader

    where = f"{table.raw.source} reduced by {table.recipe.source}"
    fields, warnings = field_columns(table)
    for f, c in fields.items():
        _si(f, c, where)  # a unit that is not the field's quantity, said in recipe terms
    if not fields:  # no column of a record at all (the CSV would have no column line)
        raise DataError(where, [_not_a_record(table)])
    text, first = csv_text(table, fields_only=True)
    try:
        record = get_reader("calib-csv").read(where, text.encode("utf-8"))
    except DataError as exc:
        problems = [_LINE_RE.sub(lambda m: _row(m, first), p) for p in exc.problems]
        if any("--columns" in p for p in problems):
            problems.append(
                "in a recipe: give the output columns names calib knows (Time, LP_disp, mu, "
                "Shear_stress, Nor_stress...), or say which is which in its [fields] table"
            )
        left_out = [f"(note: {n})" for n in table.notes if "not finite" in n]
        raise DataError(where, _hints(fields) + problems + left_out) from None
    if not isinstance(record, FrictionRecord):
        raise DataError(where, [_not_a_record(table)])
    left_out, reader_warnings = _left_out_in_raw_rows(table, record.info)
    info = dataclasses.replace(
        record.info,
        path=table.raw.source,
        sha256=table.raw.sha256,
        format=f"{table.raw.format}, reduced by {table.recipe.format} recipe {table.recipe.source}",
        comments=tuple(table.notes),
        warnings=(*reader_warnings, *warnings, *table.notes),
        left_out=left_out,
        column_sources=MappingProxyType(_recipe_sources(table, fields, record.info)),
        column_names=names_by_number(table.columns),
    )
    return dataclasses.replace(record, info=info)


def _recipe_sources(table: ReducedTable, fields: dict, info) -> dict:
    """Where each field came from, as the recipe's output column (its name and number),
    not the column of the in-memory CSV."""
    import dataclasses

    out = dict(info.column_sources)
    for field, c in fields.items():
        source = out.get(field)
        if source is not None and source.how == "column":
            out[field] = dataclasses.replace(
                source,
                column=c.name,
                position=c.number,
                note=f"output column {c.number} of {table.recipe.source}",
            )
    return out


def _not_a_record(table: ReducedTable) -> str:
    return (
        f"the reduced columns ({', '.join(c.name for c in table.columns)}) are not a "
        "friction record: name them as calib knows them (Time, LP_disp, mu, "
        "Shear_stress, Nor_stress...) or say which is which in [fields]"
    )


_CSV_ROWS_RE = re.compile(r"\brow\(s\) ([^()]*?) \(line\(s\) [^()]*\)")


def _left_out_in_raw_rows(table: ReducedTable, info) -> tuple[tuple[int, ...], list[str]]:
    """The rows the record leaves out (normal stress <= 0 before contact, a repeated
    time...) as data rows of the raw file, and the reader's warnings in the reduced
    record's terms: its rows, not the lines of the in-memory CSV, and one more warning
    naming the raw file's rows (as ``--rows`` and, from 0, as a recipe counts them)."""
    from calib.io.raw import ranges_text

    warnings = [_CSV_ROWS_RE.sub(r"row(s) \1 of the reduced record", w) for w in info.warnings]
    for field, c in field_columns(table)[0].items():
        unit = _unit(c.unit)
        written = f"{field} [{unit}]" if unit else field
        warnings = [
            re.sub(
                rf"\bcolumn \d+ '{re.escape(written)}'",
                lambda _, c=c: f"output column {c.name!r}",
                w,
            )
            for w in warnings
        ]
    if table.raw_rows is None or not (info.left_out or table.left_out):
        return info.left_out, warnings
    read = table.raw_rows[np.asarray(info.left_out, dtype=np.int64) - 1]
    index = np.unique(np.concatenate([read, np.asarray(table.left_out, dtype=np.int64)]))
    numbers = tuple(int(i) + 1 for i in index)
    raw = table.raw
    where = (
        f"record(s) {ranges_text(raw.rows[index])}"
        if raw.row_unit == "record"
        else f"data row(s) {ranges_text(numbers)} (line(s) {ranges_text(raw.rows[index])})"
    )
    warnings.append(
        f"in all, {len(numbers)} row(s) after the recipe are left out: {where} of "
        f"{raw.source} (rows {ranges_text(index)} as a recipe counts them, from 0, before "
        "it deletes any)"
    )
    return numbers, warnings


_LINE_RE = re.compile(r"\bline (\d+)")


def _row(m: re.Match, first: int) -> str:
    """A line of the in-memory CSV as a row of the reduced table."""
    line = int(m.group(1))
    return f"row {line - first}" if line >= first else "the reduced columns"


def csv_text(table: ReducedTable, *, fields_only: bool = False) -> tuple[str, int]:
    """The calib CSV of a reduced table, and the line number of its first data row.

    The fields calib knows are written under their names, the other columns (unless
    ``fields_only``) as the recipe named them, each in its unit; provenance in the
    header; the field map, the recipe's text, the lines not applied and the other notes
    (left-out columns and rows, the raw file's warnings) as comments.
    """
    from calib.io.writers import _format, _header_lines

    fields, _ = field_columns(table)
    canonical = {id(c): f for f, c in fields.items()}
    names, cells, problems = [], [], []
    for c in table.columns:
        field = canonical.get(id(c))
        if field is None and fields_only:
            continue
        name = field or c.name
        if "," in name or not name.strip():
            raise InputError(f"output column {name!r}: a calib CSV name cannot hold a comma")
        unit = _unit(c.unit)
        names.append(f"{name} [{unit}]" if unit else name)
        values = np.asarray(c.values, dtype=float)
        bad = np.flatnonzero(~np.isfinite(values))
        if bad.size:
            problems.append(
                f"output column {c.name!r}: {bad.size} values are not finite (rows "
                f"{bad[0]}..{bad[-1]}); delete or set those rows in the recipe"
            )
            continue
        cells.append(_format(values, 1.0, 0.0))
    if problems:
        raise InputError(
            f"{table.recipe.source}: the reduced table cannot be written:\n"
            + "\n".join(f"  - {p}" for p in problems)
        )
    comments = [f"column | {field} <- {c.name!r} [{c.unit}]" for field, c in fields.items()]
    comments += [f"recipe | {line}" for line in table.recipe.text.splitlines()]
    comments += [
        f"{'not applied' if note in table.recipe.notes else 'note'} | {note}"
        for note in table.notes
    ]
    head = _header_lines("friction_record", provenance(table), {}, comments)
    rows = map(",".join, zip(*cells, strict=True))
    text = "\n".join([*head, ",".join(names), *rows]) + "\n"
    return text, len(head) + 2


def write_reduced_csv(path, table: ReducedTable):
    """Write the reduced table as calib CSV (:func:`csv_text`), atomically."""
    from pathlib import Path

    from calib.atomic import atomic_write_text

    text = csv_text(table)[0]
    target = Path(path)
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        return atomic_write_text(target, text)
    except OSError as exc:
        raise InputError(
            f"{target}: cannot write the reduced record ({exc.strerror or exc})"
        ) from None
