"""A file's table as read, before calib decides what it holds: the raw-table layer.

Every built-in reader can give a file's channels as they are written: their names,
their units (as written), their values as float arrays, and where each row came
from (its line in a text file, its record in a binary one). Nothing is checked
beyond "is this a number": a raw table is what ``calib inspect`` can always
describe, what a reduction recipe turns into a record, and what the record
readers validate.

API
---
:func:`read_raw` ``(path, format=None, encoding=None) -> RawTable``
    Any supported file (calib's CSV, lab text exports, xlook binary).
:class:`RawTable`
    ``.channels`` (tuple of :class:`RawChannel`), ``.names``, ``.units``,
    ``.n_rows``, ``.source`` (the path), ``.rows`` (per row: its 1-based line or
    record number), ``.row_unit`` (``"line"`` or ``"record"``),
    ``.column(key)`` (a channel's values), ``.channel(key)``, ``.take(rows)``,
    ``.where(i)`` (``"row 5 (line 7)"`` for messages).
:func:`parse_row_selection` / :func:`selection_mask`
    The ``--rows`` option: 1-based, inclusive data-row ranges ``"600:84000"``,
    ``"1:10,20:"``.
:func:`ranges_text`
    Row numbers written compactly as ranges (``"1-600, 84001-84100"``) for messages.

A channel is named by ``key``: a 0-based ``int`` index (Python's convention), ``"#N"``
(its :attr:`RawChannel.number`, as ``--columns`` writes positions: 1-based, and for an
xlook file the header slot + 1, so equal to the index + 1 unless an unused slot comes
before it) or its name (exact, then case-insensitive).
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from os import PathLike
from pathlib import Path

import numpy as np

from calib.errors import DataError, InputError

_POSITION_RE = re.compile(r"#\s*([0-9]+)")
_RANGE_RE = re.compile(r"\s*([0-9]*)\s*(?::\s*([0-9]*))?\s*")


def _readonly(x: np.ndarray) -> np.ndarray:
    x = np.ascontiguousarray(x)
    if x.flags.writeable:
        x.setflags(write=False)
    return x


@dataclass(frozen=True)
class RawChannel:
    """One column of a text file, or one channel of a binary file, as written.

    Attributes
    ----------
    number : int
        1-based position in the file; for an xlook file, xlook's column number (header
        slot + 1), so a channel after an unused ``no_val`` slot keeps xlook's number.
    name : str
        The name as written (``"#3"`` for a file without a column line).
    unit : str
        The unit as written, ``""`` when there is none.
    values : ndarray
        float64, read-only, one per row; NaN where a cell is not a number.
    text : ndarray of str or None
        The cells as text, for a column that does not hold numbers (then ``values``
        is all NaN).
    note : str
        What else the file says about the channel (an xlook gain and comment).
    """

    number: int
    name: str
    unit: str
    values: np.ndarray
    text: np.ndarray | None = None
    note: str = ""
    #: values the file holds for this channel, when fewer than the table's rows (a
    #: binary channel padded with NaN)
    n_values: int | None = None

    @property
    def is_numeric(self) -> bool:
        return self.text is None

    @property
    def label(self) -> str:
        """``"channel 2 'lp_disp' [mic]"``, for messages."""
        unit = f" [{self.unit}]" if self.unit else ""
        return f"channel {self.number} '{self.name}'{unit}"


@dataclass(frozen=True)
class RawTable:
    """The channels of one file, as read (see the module's documentation).

    Attributes
    ----------
    source : str
        The file.
    sha256 : str
        Hex digest of its bytes.
    format : str
        The reader's name (``"delimited"``, ``"xlook (32 slots)"``...).
    channels : tuple of RawChannel
        Equally long (a binary channel holding fewer values is padded with NaN, with
        a warning).
    rows : ndarray of int
        Per row, its 1-based line (text) or record (binary) number.
    row_unit : str
        ``"line"`` or ``"record"``.
    header : mapping of str to str
        ``# key = value`` lines (text) or the binary header's fields, as text.
    comments : tuple of str
        Free-text lines before the column line; for xlook, the channels' comments.
    warnings : tuple of str
        What was odd while reading, each with its line.
    encoding : str
        The text encoding used (``""`` for a binary file).
    faults : tuple of str
        Cells that are not numbers in a numeric column, rows with too few or too many
        cells (left out), each with its line: faults of the file itself.
    """

    source: str
    sha256: str
    format: str
    channels: tuple[RawChannel, ...]
    rows: np.ndarray
    row_unit: str = "line"
    header: Mapping[str, str] = field(default_factory=dict)
    comments: tuple[str, ...] = ()
    warnings: tuple[str, ...] = ()
    encoding: str = ""
    faults: tuple[str, ...] = ()

    @property
    def n_rows(self) -> int:
        return int(self.rows.size)

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(c.name for c in self.channels)

    @property
    def units(self) -> tuple[str, ...]:
        return tuple(c.unit for c in self.channels)

    def channel(self, key: int | str) -> RawChannel:
        """The channel ``key``: a 0-based int, ``"#N"`` (its number) or a name.

        Raises
        ------
        InputError
            Naming the channels there are.
        """
        if isinstance(key, (int, np.integer)) and not isinstance(key, bool):
            if 0 <= key < len(self.channels):
                return self.channels[int(key)]
        elif isinstance(key, str):
            m = _POSITION_RE.fullmatch(key.strip())
            numbered = [c for c in self.channels if m and c.number == int(m.group(1))]
            if numbered:
                return numbered[0]
            exact = [c for c in self.channels if c.name == key.strip()]
            loose = [c for c in self.channels if c.name.lower() == key.strip().lower()]
            if exact or loose:
                return (exact or loose)[0]
        listing = ", ".join(f"{c.number} '{c.name}'" for c in self.channels)
        raise InputError(f"{self.source}: no channel {key!r} (channels: {listing})")

    def column(self, key: int | str) -> np.ndarray:
        """The values of channel ``key`` (see :meth:`channel`), float64, read-only."""
        return self.channel(key).values

    def where(self, i: int) -> str:
        """Row ``i`` (0-based) for messages: ``"row 5 (line 7)"`` or ``"record 5"``."""
        n = int(self.rows[i])
        if self.row_unit == "record":
            return f"record {n}"
        return f"row {i + 1} (line {n})"

    def take(self, rows) -> RawTable:
        """A table of only ``rows`` (a boolean mask or 0-based indices), provenance kept."""
        index = np.asarray(rows)
        channels = tuple(
            RawChannel(
                c.number,
                c.name,
                c.unit,
                _readonly(c.values[index]),
                None if c.text is None else _readonly(c.text[index]),
                c.note,
            )
            for c in self.channels
        )
        return RawTable(
            self.source,
            self.sha256,
            self.format,
            channels,
            _readonly(self.rows[index]),
            self.row_unit,
            self.header,
            self.comments,
            self.warnings,
            self.encoding,
            self.faults,
        )


def read_raw(
    path: str | PathLike, format: str | None = None, encoding: str | None = None
) -> RawTable:
    """The raw table of any file calib can read.

    Parameters
    ----------
    path : str or path-like
    format : str, optional
        The reader (``"calib-csv"``, ``"delimited"``, ``"xlook"``); by default the one
        that recognises the file.
    encoding : str, optional
        The text encoding (``"utf-8"``, ``"utf-16"``, ``"latin-1"``, ``"cp1252"``...);
        by default detected (a byte-order mark, then UTF-8, then UTF-16 by its NUL
        bytes, then cp1252/Latin-1 for text-like bytes).

    Raises
    ------
    DataError
        When the file cannot be read as a table at all (no such file, no column line,
        a damaged binary file...).
    """
    from calib.io.readers import SNIFF_BYTES, choose_reader, get_reader

    path_str = str(path)
    raw = read_file_bytes(path)
    reader = (
        get_reader(format) if format is not None else choose_reader(path_str, raw[:SNIFF_BYTES])
    )
    return reader.read_raw(path_str, raw, encoding=encoding)


# -- row selections (--rows) ---------------------------------------------------------------


def parse_row_selection(text: str | None, *, name: str = "--rows") -> tuple | None:
    """``"600:84000"`` -> ``((600, 84000),)``: 1-based inclusive data-row ranges.

    A range is ``A:B`` (rows A to B), ``A:`` (A to the end), ``:B`` (1 to B) or ``A``
    (row A alone); several are separated by commas. None for None or ``""``.

    Raises
    ------
    InputError
        For a range that cannot be read, saying the form.
    """
    if text is None or not str(text).strip():
        return None
    out = []
    for part in str(text).split(","):
        m = _RANGE_RE.fullmatch(part)
        if not part.strip() or m is None or (m.group(1) == "" and m.group(2) is None):
            raise InputError(
                f"{name} {text!r}: cannot read {part.strip()!r} (expected 1-based data rows "
                "A:B, A:, :B or A, comma separated, e.g. '600:84000')"
            )
        lo = int(m.group(1)) if m.group(1) else 1
        hi: int | None = lo  # "A" alone
        if m.group(2) is not None:
            hi = int(m.group(2)) if m.group(2) else None
        if lo < 1 or (hi is not None and hi < lo):
            raise InputError(
                f"{name} {text!r}: {part.strip()!r} is empty or starts before row 1 (rows are "
                "counted from 1, both ends included)"
            )
        out.append((lo, hi))
    return tuple(out)


def selection_mask(selection, n: int) -> np.ndarray:
    """Boolean mask of the ``n`` rows that ``selection`` (:func:`parse_row_selection`) keeps."""
    if selection is None:
        return np.ones(n, dtype=bool)
    keep = np.zeros(n, dtype=bool)
    for lo, hi in selection:
        keep[lo - 1 : n if hi is None else min(hi, n)] = True
    return keep


def selection_text(selection) -> str:
    """A selection as the user would write it."""
    return ",".join(f"{lo}:{'' if hi is None else hi}" for lo, hi in selection or ())


def select_rows(table: RawTable, selection, *, path: str | None = None) -> RawTable:
    """``table`` with only the selected rows; DataError if the selection keeps none."""
    if selection is None:
        return table
    keep = selection_mask(selection, table.n_rows)
    if not keep.any():
        raise DataError(
            path or table.source,
            [
                f"--rows {selection_text(selection)} selects no row: the file has "
                f"{table.n_rows} data rows"
            ],
        )
    return table.take(keep)


def ranges_text(numbers, *, limit: int = 8) -> str:
    """Sorted integers written as ranges: ``[1, 2, 3, 7]`` -> ``"1-3, 7"`` (at most
    ``limit`` ranges, then ``"and N more rows"``)."""
    x = np.unique(np.asarray(numbers, dtype=np.int64))
    if x.size == 0:
        return ""
    breaks = np.flatnonzero(np.diff(x) != 1) + 1
    starts = np.concatenate([[0], breaks])
    ends = np.concatenate([breaks, [x.size]]) - 1
    parts = [
        f"{x[s]}" if s == e else f"{x[s]}-{x[e]}"
        for s, e in zip(starts[:limit], ends[:limit], strict=True)
    ]
    if starts.size > limit:
        rest = int(x.size - (ends[limit - 1] + 1))
        parts.append(f"and {rest} more in {starts.size - limit} more ranges")
    return ", ".join(parts)


def read_file_bytes(path: str | PathLike) -> bytes:
    """The bytes of a data file, or DataError saying why not (for every reader)."""
    try:
        return Path(path).read_bytes()
    except FileNotFoundError:
        raise DataError(str(path), ["no such file"]) from None
    except IsADirectoryError:
        raise DataError(str(path), ["is a directory, not a data file"]) from None
    except OSError as exc:
        raise DataError(str(path), [f"cannot open the file ({exc.strerror or exc})"]) from None
