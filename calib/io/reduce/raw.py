"""The input of a reduction: a raw file's channels (name, unit, values), unvalidated.

:func:`read_raw` is the one place that gets channels out of the readers. It uses the
readers' lowest levels before any validation of a record kind (the xlook reader's layout
and channel data; the text reader's column line and rows), so a raw file in ADC bits
with a sample-period column is read as it is. When the readers offer a raw-table
layer of their own (``read_raw(path) -> RawTable``), this function switches to it.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

import numpy as np

from calib.errors import DataError
from calib.io.reduce.recipe import Column, RawTable


def _file_bytes(path: str) -> bytes:
    try:
        return Path(path).read_bytes()
    except FileNotFoundError:
        raise DataError(path, ["no such file"]) from None
    except IsADirectoryError:
        raise DataError(path, ["is a directory, not a data file"]) from None
    except OSError as exc:
        raise DataError(path, [f"cannot open the file ({exc.strerror or exc})"]) from None


def read_raw(path, *, format: str | None = None) -> RawTable:
    """Every channel of a raw file in its own units, numbered as xlook numbers columns.

    An xlook file's header slot s (0-based) is column s + 1, so unused slots keep their
    numbers; a text table's columns are 1, 2, ... from the left.

    Parameters
    ----------
    path : str or path-like
        An xlook binary file or a delimited text table.
    format : str, optional
        The reader to use (``"xlook"``, ``"delimited"``, ``"calib-csv"``); by default
        the one that recognises the file.

    Raises
    ------
    DataError
        A file that cannot be read as a table of numbers.
    """
    from calib.io.readers import SNIFF_BYTES, choose_reader, get_reader

    path = str(path)
    data = _file_bytes(path)
    reader = get_reader(format) if format else choose_reader(path, data[:SNIFF_BYTES])
    if reader.name == "xlook":
        return _xlook_raw(path, data)
    return _text_raw(path, data, reader.name)


def _xlook_raw(path: str, data: bytes) -> RawTable:
    from calib.io.readers.xlook import HEADER_BYTES, SLOT_BYTES, _channel_data, _layout

    slots, (_title, _nrec, _nchan, _swp, _dtime, channels) = _layout(path, data)
    problems: list[str] = []
    values = _channel_data(data, channels, HEADER_BYTES + SLOT_BYTES * slots, problems)
    lengths = {len(values[c.number][0]) for c in channels if c.number in values}
    if len(lengths) > 1:
        problems.append(
            "the channels hold different numbers of records: "
            + ", ".join(f"{c.number} '{c.name}' {c.nelem}" for c in channels)
        )
    if problems:
        raise DataError(path, problems)
    # xlook reads header slot s into its column s + 1 (``reed`` in xlook's filtersm.c);
    # unused (no_val) slots keep their numbers
    columns = {c.slot + 1: Column(c.name, c.units, values[c.number][0]) for c in channels}
    n = lengths.pop() if lengths else 0
    return RawTable(path, hashlib.sha256(data).hexdigest(), f"xlook ({slots} slots)", columns, n)


def _text_raw(path: str, data: bytes, format_name: str) -> RawTable:
    from calib.io.readers.text import (
        _ENTRY_RE,
        TextReader,
        _Column,
        detect_delimiter,
        split_entries,
    )

    tr = TextReader(path, data, lenient=format_name != "calib-csv", format_name=format_name)
    text = tr.decode()
    tr.text = text
    column_line, lineno, pos, tr.data_first_line = tr._scan(text)
    if column_line is None:
        raise DataError(path, ["no column line: the file has only header or comment lines"])
    tr.column_lineno, tr.data_start = lineno, min(pos, len(text))
    tr.delimiter = detect_delimiter(column_line)
    tr.data_start_byte = tr.bom + len(text[: tr.data_start].encode("utf-8"))
    entries = split_entries(column_line.lstrip("%").strip(), tr.delimiter)
    while len(entries) > 1 and entries[-1] == "":
        entries.pop()
    tr.n_cells, tr.entries = len(entries), entries
    columns, cols = {}, []
    for j, entry in enumerate(entries):
        m = _ENTRY_RE.fullmatch(entry.strip().strip("\"'"))
        name = (m.group(1) if m else entry).strip() or f"col{j + 1}"
        unit = m.group(2) if m and m.group(2) is not None else m.group(3) if m else None
        if unit is None and tr.units_line is not None and j < len(tr.units_line):
            unit = tr.units_line[j].strip().strip("[]()")
        cols.append(_Column(j, entry, "t", (unit or "").strip(), name_part=name))
    values, _lines = tr._rows(cols)
    tr.problems.raise_if_any(path)
    for c in cols:
        columns[c.index + 1] = Column(c.name_part, c.unit, np.asarray(values[c.index], float))
    n = len(next(iter(values.values()))) if values else 0
    return RawTable(path, tr.sha256, format_name, columns, n, ())
