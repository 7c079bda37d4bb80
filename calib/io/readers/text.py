"""The delimited-text engine behind calib's CSV and the lab text exports.

A file is checked completely before anything is returned: every problem found
(up to :data:`MAX_PROBLEMS`) is listed in one :class:`calib.errors.DataError`,
each naming its line (1-based, as an editor shows it) and its column (by name
and 1-based number). Nothing read is ever executed or evaluated.

Layout: ``#`` header lines (``# key = value``, or ``# key: value`` for a key calib
knows), one column line of ``name [unit]`` or ``name (unit)`` entries separated by
``,``, ``;``, tabs or runs of spaces, then data rows. In the lenient dialect (lab
exports) free-text lines may precede the column line, and a line of units may
follow it.

Reading is two-tier: the data rows go in blocks of a few MB through pandas' C
parser (a trace of 10^7 rows loads in seconds); a block that does not give a
clean table (a bad cell, a short row, a blank line...) is read again line by
line in Python, which finds and names each problem. The line-by-line reader is
the reference: the fast path only accepts what it would accept, with the same
values (pandas' own leniencies, such as reading "True" as 1.0 or dropping a
byte-order mark, send a block to the line-by-line reader).
"""

from __future__ import annotations

import hashlib
import math
import re
import warnings as _warnings
from dataclasses import dataclass
from types import MappingProxyType

import numpy as np

from calib.errors import DataError, InputError
from calib.io.columns import ColumnRef
from calib.io.datasets import (
    ColumnSource,
    DataSet,
    FileInfo,
    HeaderValue,
    StopStartTable,
    Trace,
    VcTable,
)
from calib.io.formats import (
    COLUMN_SYNONYMS,
    COLUMNS,
    DIRECTIONS,
    ERROR_COLUMNS,
    EXAMPLES,
    FROM_HEADER,
    HEADER_NONNEGATIVE,
    HEADER_POSITIVE,
    HEADER_SYNONYMS,
    KINDS,
    OPTIONAL,
    RECORD_ALIASES,
    REQUIRED,
    any_header_keys,
    guess_kind,
    header_quantities,
    known_header_keys,
    resolve_column,
    suggest,
)
from calib.io.raw import RawChannel, RawTable
from calib.io.records import mapping_is_complete
from calib.units import (
    SI_UNITS,
    is_relative_unit,
    parse_value_with_error,
    scaled_unit_factor,
    unit_factor,
    unsafe_unit_reason,
)

#: problems listed in one DataError before "... and N more"
MAX_PROBLEMS = 20

#: the whitespace "delimiter": cells separated by runs of spaces and tabs
WHITESPACE = " "
_SEPARATOR_NAMES = {",": "','", ";": "';'", "\t": "tabs", WHITESPACE: "spaces"}

_unsafe_unit = unsafe_unit_reason
_NUMBER_RE = re.compile(r"[+-]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?", re.ASCII)
_DECIMAL_COMMA_RE = re.compile(r"[+-]?[0-9]+,[0-9]+(?:[eE][+-]?[0-9]+)?", re.ASCII)
_HEADER_RE = re.compile(r"#\s*([A-Za-z_][A-Za-z0-9_]*)\s*([=:])(.*)$")
_ENTRY_RE = re.compile(r"([^\[\]()]*?)\s*(?:\[([^\[\]]*)\]|\(([^()]*)\))?")
_WS_TOKEN_RE = re.compile(
    r"[^\s\[\]()]+(?:\s*(?:\[[^\[\]]*\]|\([^()]*\)))?|\[[^\[\]]*\]|\([^()]*\)"
)
_BARE_VALUE_RE = re.compile(
    rf"\(?\s*{_NUMBER_RE.pattern}\s*(?:(?:\+-|\+/-|±)\s*{_NUMBER_RE.pattern}\s*)?\)?", re.ASCII
)
_HEADER_UNIT_RE = re.compile(
    rf"\(?\s*{_NUMBER_RE.pattern}\s*(?:(?:\+-|\+/-|±)\s*{_NUMBER_RE.pattern}\s*)?\)?\s*(.*)"
)
_CONTROL_RE = re.compile(r"[\x00-\x08\x0b\x0c\x0e-\x1f\x7f]")
_NONFINITE_WORDS = frozenset({"nan", "+nan", "-nan", "inf", "+inf", "-inf", "infinity"})
#: cells that mean "no reading" in a friction record or a raw table: NaN, and the row is
#: left out of a record (calib.io.records.usable_rows)
_MISSING_WORDS = frozenset({"", "nan", "+nan", "-nan", "na", "n/a"})
_CELL_WS = " \t"
_BOOL_RE = re.compile(rb"true|false", re.IGNORECASE)
_LINE_PREFIX_RE = re.compile(r"line ([0-9]+)[:,]")
#: bytes per block of data rows read at once (about 10^5 rows of a trace)
_BLOCK_BYTES = 4_000_000
#: stop reading a bad file after this many problems beyond those listed
_STOP_AFTER = 10_000
#: the lenient dialect looks this far for the first data row
_PREAMBLE_LINES = 200

HOW_TO_WRITE = (
    "write each column as 'name [unit]' or 'name (unit)', e.g. "
    f"'{EXAMPLES['vc_table']}' or '{EXAMPLES['friction_record']}'"
)


def _may_hold_booleans(block: bytes) -> bool:
    """Whether ``block`` holds true/false in any case (which pandas reads as 1/0)."""
    # cheap byte scans first: "true" needs a u, "false" an a
    if not any(ch in block for ch in (b"u", b"U", b"a", b"A")):
        return False
    return _BOOL_RE.search(block) is not None


def _line_number(message: str) -> int:
    m = _LINE_PREFIX_RE.match(message)
    return int(m.group(1)) if m else 0


class Problems:
    """Collects problem messages, keeping the first :data:`MAX_PROBLEMS` and counting the rest."""

    def __init__(self) -> None:
        self.items: list[str] = []
        self.extra = 0
        self.stopped_at: int | None = None  # last line read, when reading stopped early

    def __bool__(self) -> bool:
        return bool(self.items)

    def add(self, message: str) -> None:
        if len(self.items) < MAX_PROBLEMS:
            self.items.append(message)
        else:
            self.extra += 1

    def add_rows(self, rows: np.ndarray, message) -> None:
        """Add ``message(i)`` for each row index in ``rows``; only the kept ones are built."""
        room = max(MAX_PROBLEMS - len(self.items), 0)
        for i in rows[:room]:
            self.items.append(message(int(i)))
        self.extra += max(len(rows) - room, 0)

    def messages(self) -> list[str]:
        # in file order: problems without a line (a missing column...) first
        out = sorted(self.items, key=_line_number)
        if self.extra:
            more = f"... and {self.extra} more"
            if self.stopped_at is not None:
                more += f" (reading stopped at line {self.stopped_at})"
            out.append(more)
        return out

    def raise_if_any(self, path: str) -> None:
        if self.items:
            raise DataError(path, self.messages())


@dataclass
class _Column:
    """One entry of the column line, once recognised."""

    index: int  # 0-based position in the row
    written: str  # the entry as written, e.g. "k [kN/m]"
    name: str | None  # canonical name, None for a column calib does not know
    unit: str  # unit as written ("" when there is none)
    scale: float = 1.0
    offset: float = 0.0
    how: str = "column"  # or "mapped" (by a columns= mapping)
    unit_assumed: bool = False
    relative: bool = False  # an error column given relative to its value (%)
    name_part: str = ""  # the name without the unit
    numeric: bool | None = None  # read as numbers (raw tables) whatever the name says
    unread: bool = False  # recognised, but not read: a complete mapping names the fields

    @property
    def label(self) -> str:
        return f"column {self.index + 1} '{self.written}'"

    @property
    def is_text(self) -> bool:
        if self.numeric is not None:
            return not self.numeric
        return self.name is None or COLUMNS[self.name].is_text

    def to_written(self, si: float) -> str:
        """An SI value shown in the unit of the file, for messages."""
        value = (si - self.offset) / self.scale
        return f"{value:.6g} {self.unit}".rstrip()


def _row_check(kind: str, name: str, check: str) -> str:
    """The check of a column's values in a file of ``kind``: a trace's V may be 0; a
    friction record's rows with a normal stress or thickness <= 0 are left out
    (:func:`calib.io.records.usable_rows`), not errors."""
    if kind == "trace" and name == "V":
        return "nonnegative"
    if kind == "friction_record" and name in ("normal_stress", "layer_thickness"):
        return "finite"
    return check


def _line_of(text: str, index: int) -> int:
    return text.count("\n", 0, index) + 1


def _is_number(cell: str) -> bool:
    return _NUMBER_RE.fullmatch(cell) is not None


def _cell_problem(cell: str) -> str:
    if cell == "":
        return "empty cell"
    if cell.lower() in _NONFINITE_WORDS:
        return f"{cell!r} is not a finite number"
    if _is_number(cell):
        return f"{cell!r} is not a finite number (too large for a float)"
    return f"{cell!r} is not a number"


def detect_delimiter(column_line: str) -> str:
    """The delimiter of the file, from the column line: the most frequent of , ; and tab
    outside units, else runs of whitespace (:data:`WHITESPACE`) when there are several
    entries, else ``","``."""
    outside = re.sub(r"\[[^\]]*\]|\([^)]*\)", "", column_line)
    for text in (outside, column_line):  # a broken bracket may hide the delimiters
        counts = {d: text.count(d) for d in (",", ";", "\t")}
        best = max(counts, key=lambda d: counts[d])
        if counts[best]:
            return best
    if len(_WS_TOKEN_RE.findall(column_line)) > 1:
        return WHITESPACE
    return ","


def split_entries(line: str, delimiter: str) -> list[str]:
    """The entries of a column (or units) line."""
    if delimiter == WHITESPACE:
        return _WS_TOKEN_RE.findall(line)
    return [e.strip(_CELL_WS) for e in line.split(delimiter)]


def split_cells(line: str, delimiter: str) -> list[str]:
    """The cells of a data row."""
    if delimiter == WHITESPACE:
        return line.split()
    return line.split(delimiter)


def _looks_like_data(line: str) -> bool:
    """Whether a line is mostly numbers (a data row), for the lenient dialect."""
    delimiter = detect_delimiter(line)
    cells = [c.strip(_CELL_WS) for c in split_cells(line, delimiter)]
    cells = [c for c in cells if c]
    if not cells:
        return False
    if delimiter == ",":
        numbers = sum(1 for c in cells if _is_number(c))
    else:  # a decimal comma is still a number here (and an error later, said once)
        numbers = sum(1 for c in cells if _is_number(c) or _DECIMAL_COMMA_RE.fullmatch(c))
    if len(cells) == 1:
        return numbers == 1
    return numbers >= max(2, math.ceil(0.75 * len(cells)))


def parse_header_value(key: str, raw: str, lineno: int, quantity: str | None):
    """One header value, checked: returns ``(HeaderValue or None, problem or None,
    warning or None)``."""
    where = f"line {lineno}: header '{key}'" if lineno else f"header '{key}'"
    if _CONTROL_RE.search(raw):
        return None, f"{where}: the value contains control characters: {raw!r}", None
    if raw == "":
        return None, f"{where} has no value (write e.g. '# {key} = ...')", None
    if quantity is None:
        return HeaderValue(key, raw, raw, None, None, lineno), None, None
    unit_match = _HEADER_UNIT_RE.fullmatch(raw)
    unsafe = _unsafe_unit(unit_match.group(1)) if unit_match else None
    if unsafe:
        return None, f"{where}: {unsafe}", None
    try:
        value, error = parse_value_with_error(raw, quantity, name=f"header '{key}'")
    except InputError as exc:
        prefix = f"line {lineno}: " if lineno else ""
        return None, f"{prefix}{exc}", None
    except Exception as exc:  # pint can fail in other ways on garbage; never a traceback
        return None, f"{where}: cannot read {raw!r} ({type(exc).__name__})", None
    si = SI_UNITS[quantity]
    bad = []
    if not (math.isfinite(value) and (error is None or math.isfinite(error))):
        bad.append("is not finite")
    elif key in HEADER_POSITIVE and not value > 0:
        bad.append(f"must be > 0, got {raw!r}")
    elif key in HEADER_NONNEGATIVE and not value >= 0:
        bad.append(f"must be >= 0, got {raw!r}")
    if error is not None and math.isfinite(error) and not error > 0:
        bad.append(f"has an error that is not > 0: {raw!r}")
    if bad:
        return None, f"{where} {'; '.join(bad)}", None
    warning = None
    if quantity != "dimensionless" and _BARE_VALUE_RE.fullmatch(raw):
        warning = f"{where} = {raw!r} has no unit; taken as SI ({si})"
    return HeaderValue(key, raw, float(value), error, si, lineno), None, warning


def unknown_header_warning(key: str, raw: str, lineno: int, kind: str | None) -> str:
    """The warning for a header key calib does not know (kept as text)."""
    known = known_header_keys(kind)
    hint = suggest(key, known - {"kind"}, HEADER_SYNONYMS)
    where = f"line {lineno}: header '{key}'" if lineno else f"header '{key}'"
    text = f"{where} = {raw!r} is not a key calib knows; kept as text"
    if hint:
        text += f" (did you mean '{hint}'? write '# {hint} = {raw}')"
    return text


class TextReader:
    """Reads one delimited text file; :meth:`read` returns a data set or raises DataError.

    Parameters
    ----------
    path : str
    raw : bytes
        The file's bytes.
    columns : dict of ColumnRef, optional
        A user's column mapping (:func:`calib.io.columns.parse_column_mapping`).
    lenient : bool
        Allow free-text lines before the column line and a line of units after it (lab
        exports); calib's own CSV is strict.
    format_name : str
        Recorded as ``FileInfo.format``.
    encoding : str, optional
        The text encoding; detected by default (:func:`decode_text`).
    rows : tuple, optional
        Only these data rows (:func:`calib.io.raw.parse_row_selection`).
    """

    def __init__(
        self,
        path: str,
        raw: bytes,
        *,
        columns: dict[str, ColumnRef] | None = None,
        lenient: bool = False,
        format_name: str = "calib-csv",
        encoding: str | None = None,
        rows: tuple | None = None,
    ):
        self.path = path
        self.raw = raw
        self.encoding_option = encoding
        self.selection = rows
        self.missing_ok = False  # empty and NaN cells are missing readings, not errors
        self.mapping = dict(columns or {})
        self.lenient = lenient
        self.format_name = format_name
        self.problems = Problems()
        self.warnings: list[str] = []
        self.header: dict[str, HeaderValue] = {}
        self.raw_header: list[tuple[str, str, int]] = []  # (key, value text, line)
        self.comments: list[str] = []
        self.header_lines: dict[str, int] = {}  # every header key seen -> its line
        self.fatal = False  # a problem with the columns: the rows cannot be read
        self.skipped_comments = 0
        self.units_line: list[str] | None = None
        self.decimal_commas: list[tuple[int, str, str]] = []  # (line, column label, cell)

    # -- stage 1: bytes -> text, header lines, column line ------------------------------

    def decode(self) -> str:
        raw = self.raw
        self.sha256 = hashlib.sha256(raw).hexdigest()
        if not raw:
            raise DataError(self.path, ["empty file (0 bytes)"])
        text, self.encoding = decode_text(raw, self.encoding_option, path=self.path)
        if self.encoding not in ("utf-8", "utf-8-sig"):
            # the engine reads UTF-8 bytes: keep the text, re-encoded (line numbers unchanged)
            self.raw = raw = text.encode("utf-8")
        nul = text.find("\x00")
        if nul >= 0:
            raise DataError(
                self.path,
                [
                    f"line {_line_of(text, nul)}: NUL byte: this is binary data, not CSV "
                    "text (and not an xlook file of a size calib recognises)"
                ],
            )
        self.bom = 0
        if text.startswith("\ufeff"):
            text, self.bom = text[1:], len(raw) - len(text[1:].encode("utf-8"))
        if not text or text.isspace():
            raise DataError(self.path, ["empty file (only whitespace)"])
        n_cr = text.count("\r")
        if n_cr and n_cr != text.count("\r\n"):
            lone = re.search(r"\r(?!\n)", text)
            line = _line_of(text, lone.start()) if lone else 1
            raise DataError(
                self.path,
                [
                    f"line {line}: carriage return without line feed "
                    "(old Mac line ends?); save the file with LF or CRLF line ends"
                ],
            )
        return text

    def _scan(self, text: str) -> tuple[str | None, int, int, int]:
        """Header and comment lines up to the column line: (column line, its number,
        offset of the first data line, number of the first data line)."""
        lines = []  # (lineno, stripped, offset after the line) of the lines before the data
        pos, lineno = 0, 0
        self.first_text_offset = None  # where the first non-# line starts
        while pos < len(text):
            end = text.find("\n", pos)
            end = len(text) if end < 0 else end
            lineno += 1
            line = text[pos:end].rstrip("\r")
            start, pos = pos, end + 1
            stripped = line.strip()
            if not stripped:
                continue
            if stripped.startswith("#"):
                self._header_line(stripped, lineno)
                continue
            if self.first_text_offset is None:
                self.first_text_offset = start
            lines.append((lineno, stripped, pos))
            if not self.lenient or _looks_like_data(stripped) or len(lines) > _PREAMBLE_LINES:
                break
        if not lines:
            return None, lineno, len(text), lineno + 1
        first = lines[0]
        if not self.lenient or len(lines) == 1 or not _looks_like_data(lines[-1][1]):
            # strict, or no data row within reach (the errors will say so)
            return first[1], first[0], first[2], first[0] + 1
        # lenient: the column line is the last text line before the first data row, or
        # the one before it when that last line is a line of units
        text_lines = lines[:-1]
        col = last = text_lines[-1]
        if len(text_lines) >= 2 and self._is_units_line(text_lines[-2][1], last[1]):
            col = text_lines[-2]
            self.units_line = split_entries(last[1], detect_delimiter(col[1]))
            self.units_lineno = last[0]
        for n, preamble, _ in text_lines:
            if n < col[0]:
                self.comments.append(preamble)
        return col[1], col[0], last[2], last[0] + 1

    @staticmethod
    def _is_units_line(column_line: str, candidate: str) -> bool:
        delimiter = detect_delimiter(column_line)
        names = split_entries(column_line, delimiter)
        units = split_entries(candidate, delimiter)
        if len(names) != len(units) or len(units) < 2:
            return False
        for u in units:
            u = u.strip().strip("[]()")
            if _is_number(u) or _unsafe_unit(u):
                return False
            if resolve_column(u) is not None and u.lower() not in ("s", "sec", "-"):
                return False
        return True

    def _prelude(self, by_position: bool) -> str:
        """Decode, read the header lines and find the column line (returned); a file
        without one is headerless when ``by_position`` and its first line holds numbers
        (columns ``#1``, ``#2``...)."""
        text = self.decode()
        self.text = text
        column_line, lineno, pos, self.data_first_line = self._scan(text)
        if column_line is None:
            self.problems.add(
                "no column line: the file has only header or comment lines (expected a line "
                "such as 'k [kN/m], Vc [um/s]' followed by data rows)"
            )
            self._parse_headers(None)
            raise DataError(self.path, self.problems.messages())
        self.column_lineno = lineno
        self.data_start = min(pos, len(text))  # char offset of the first data line
        self.delimiter = detect_delimiter(column_line)
        self.headerless = False
        if by_position and all(
            _is_number(c.strip(_CELL_WS)) for c in split_cells(column_line, self.delimiter) if c
        ):
            # no column line at all: the columns are named by position (#1, #2, ...) in
            # the mapping, and the data start at this line
            self.headerless = True
            n = len([c for c in split_cells(column_line, self.delimiter)])
            column_line = self.delimiter.join(f"#{j + 1}" for j in range(n))
            if self.delimiter == WHITESPACE:
                column_line = " ".join(f"#{j + 1}" for j in range(n))
            self.data_start = self.first_text_offset
            self.data_first_line = lineno
        self.data_start_byte = self.bom + len(text[: self.data_start].encode("utf-8"))
        return column_line

    def read_raw(self) -> RawTable:
        """Every column as written (numbers, or text for a column of words), without
        any check of what the columns are: a :class:`calib.io.raw.RawTable`."""
        column_line = self._prelude(by_position=True)
        columns = self._raw_columns(column_line)
        self.missing_ok = True
        values, lines = self._rows(columns)
        if len(lines) == 0 and not self.problems:
            self.problems.add(
                f"header only: no data rows after the column line (line {self.column_lineno})"
            )
        channels = []
        for c in columns:
            x = values[c.index]
            if c.is_text:
                text = readonly(np.array(x.tolist(), dtype=str))
                x = np.full(len(lines), np.nan)
            else:
                text = None
            channels.append(RawChannel(c.index + 1, c.name_part, c.unit, readonly(x), text))
        header = {key: raw for key, raw, _ in self.raw_header}
        if "kind" in self.header:
            header = {"kind": str(self.header["kind"].value), **header}
        return RawTable(
            source=self.path,
            sha256=self.sha256,
            format=self.format_name,
            channels=tuple(channels),
            rows=readonly(lines),
            row_unit="line",
            header=header,
            comments=tuple(self.comments),
            warnings=tuple(self.warnings),
            encoding=self.encoding,
            faults=tuple(self.problems.messages()),
        )

    def _raw_columns(self, column_line: str) -> list[_Column]:
        """One numeric or text column per entry of the column line, by the cells of the
        first data rows (a column of words is text)."""
        if self.lenient and column_line.startswith("%"):
            column_line = column_line.lstrip("%").strip()
        entries = split_entries(column_line, self.delimiter)
        while len(entries) > 1 and entries[-1] == "" and self.delimiter != WHITESPACE:
            entries.pop()
        self.entries, self.n_cells = entries, len(entries)
        sample = [
            split_cells(line, self.delimiter)
            for line in self.text[self.data_start :].split("\n", 60)[:60]
            if line.strip() and not line.strip().startswith("#")
        ]
        columns = []
        for j, entry in enumerate(entries):
            m = _ENTRY_RE.fullmatch(entry.strip().strip("\"'"))
            name = m.group(1).strip() if m and m.group(1).strip() else f"#{j + 1}"
            unit = (m.group(2) if m and m.group(2) is not None else (m.group(3) if m else "")) or ""
            if not unit and self.units_line is not None and j < len(self.units_line):
                unit = self.units_line[j].strip().strip("[]()").strip()
            cells = [row[j].strip(_CELL_WS) for row in sample if j < len(row)]
            numbers = sum(1 for cell in cells if _is_number(cell))
            numeric = not cells or numbers >= 0.5 * len([c for c in cells if c])
            columns.append(_Column(j, entry, None, unit.strip(), name_part=name, numeric=numeric))
        return columns

    def read(self) -> DataSet:
        column_line = self._prelude(by_position=bool(self.mapping))
        columns = self._columns(column_line)
        kind = self._kind(columns)
        self._parse_headers(kind)
        if kind is not None:
            self._units(kind, columns)
            self._from_header(kind, columns)
        if self.fatal:
            self.problems.raise_if_any(self.path)

        self.missing_ok = kind == "friction_record"
        values, lines = self._rows(columns)
        n = len(lines)
        if n == 0 and not self.problems:
            self.problems.add(
                f"header only: no data rows after the column line (line {self.column_lineno})"
            )
        else:
            self._check_rows(kind, columns, values, lines)
        self._report_decimal_commas()
        self.problems.raise_if_any(self.path)
        return self._build(kind, columns, values, lines)

    def _header_line(self, stripped: str, lineno: int) -> None:
        m = _HEADER_RE.fullmatch(stripped)
        if m is None:
            self.comments.append(stripped[1:].strip())
            return
        key, sep, raw = m.group(1), m.group(2), m.group(3).strip()
        if sep == ":" and key not in any_header_keys():
            # '# Note: ...' is a comment; '# T: 17 degC' probably meant a header
            self.comments.append(stripped[1:].strip())
            physical = set(header_quantities(None)) | set(header_quantities("friction_record"))
            hint = suggest(key, physical | {"lubricant"}, HEADER_SYNONYMS)
            if hint:
                self.warnings.append(
                    f"line {lineno}: '{stripped}' is kept as a comment: '{key}' is not a key "
                    f"calib knows (did you mean '# {hint} = {raw}'?)"
                )
            return
        if key in self.header_lines:
            self.problems.add(
                f"line {lineno}: header '{key}' is given twice (first on line "
                f"{self.header_lines[key]}); keep one"
            )
            return
        self.header_lines[key] = lineno
        if key == "kind":
            if raw not in KINDS:
                self.problems.add(
                    f"line {lineno}: header 'kind': unknown kind {raw!r} (expected one of "
                    f"{', '.join(KINDS)})"
                )
                return
            self.header[key] = HeaderValue(key, raw, raw, None, None, lineno)
            return
        self.raw_header.append((key, raw, lineno))

    def _parse_headers(self, kind: str | None) -> None:
        quantities = header_quantities(kind)
        known = known_header_keys(kind)
        for key, raw, lineno in self.raw_header:
            hv, problem, warning = parse_header_value(key, raw, lineno, quantities.get(key))
            if problem and kind == "friction_record" and key == "k":
                hv, problem, warning = self._record_stiffness(raw, lineno, problem)
            if problem:
                self.problems.add(problem)
                continue
            if warning:
                self.warnings.append(warning)
            if key not in known and raw:
                self.warnings.append(unknown_header_warning(key, raw, lineno, kind))
            self.header[key] = hv
        # keep the file's order
        self.header = dict(sorted(self.header.items(), key=lambda kv: kv[1].line))

    def _record_stiffness(self, raw: str, lineno: int, problem: str):
        """A friction record's ``k`` given as a stress per length (``0.3 MPa/um``): divided
        by the header's normal stress to give k over sigma_n, 1/m."""
        hv, problem2, warning = parse_header_value("k", raw, lineno, "pressure_per_length")
        hint = (
            " (a friction record's k is the machine stiffness over the normal stress, "
            "1/length, e.g. '# k = 1e-3 1/um', or a stress per length with a "
            "'# normal_stress' line, e.g. '# k = 0.03 MPa/um')"
        )
        if problem2 is not None:
            return None, problem + hint, None
        sn = next((r for key, r, _ in self.raw_header if key == "normal_stress"), None)
        sn_hv = None
        if sn is not None:
            sn_hv, _, _ = parse_header_value("normal_stress", sn, 0, "pressure")
        if sn_hv is None:
            return (
                None,
                (
                    f"line {lineno}: header 'k' = {raw!r} is a stress per length: dividing it by "
                    "the normal stress needs a header line '# normal_stress = ...' (e.g. "
                    "'30 MPa'); or give k over the normal stress, e.g. '# k = 1e-3 1/um'"
                ),
                None,
            )
        value = hv.value / sn_hv.value
        error = None if hv.error is None else hv.error / sn_hv.value
        self.warnings.append(
            f"line {lineno}: header 'k' = {raw!r} divided by the normal stress "
            f"{sn_hv.raw}: k = {value:.6g} 1/m"
        )
        return HeaderValue("k", raw, value, error, "1/m", lineno), None, warning

    def _columns(self, column_line: str) -> list[_Column]:
        if self.lenient and column_line.startswith("%"):
            column_line = column_line.lstrip("%").strip()  # MATLAB writes '% Time ...'
        entries = split_entries(column_line, self.delimiter)
        # a delimiter at the end of every line (spreadsheet exports) is not a column
        self.trailing = 0
        while len(entries) > 1 and entries[-1] == "" and self.delimiter != WHITESPACE:
            entries.pop()
            self.trailing += 1
        where = f"line {self.column_lineno}"
        columns: list[_Column] = []
        mapped: dict[str, _Column] = {}
        for j, entry in enumerate(entries):
            clean = entry.strip().strip("\"'")
            m = _ENTRY_RE.fullmatch(clean)
            label = f"column {j + 1} '{entry}'"
            if m is None or _CONTROL_RE.search(entry):
                self.fatal = True
                self.problems.add(
                    f"{where}, {label}: cannot read the column name (expected 'name [unit]' "
                    "or 'name (unit)', e.g. 'k [kN/m]' or 'Time (s)')"
                )
                continue
            written_name = m.group(1).strip()
            unit = m.group(2) if m.group(2) is not None else m.group(3)
            if not written_name:
                self.fatal = True
                self.problems.add(
                    f"{where}, column {j + 1}: the column has no name ({HOW_TO_WRITE})"
                )
                continue
            col = _Column(j, entry, None, (unit or "").strip(), name_part=written_name)
            if unit is None and self.units_line is not None and j < len(self.units_line):
                col.unit = self.units_line[j].strip().strip("[]()").strip()
            col.unit_assumed = unit is None and not col.unit
            for ref in self.mapping.values():
                if ref.matches(entry, written_name, j):
                    col.name, col.how = ref.field, "mapped"
                    if ref.unit is not None:
                        col.unit, col.unit_assumed = ref.unit, False
                    mapped[ref.field] = col
                    break
            else:
                col.name = resolve_column(written_name)
                if col.name is not None and mapping_is_complete(self.mapping):
                    col.name, col.unread = None, True
                    self.warnings.append(f"{label} not read: the column mapping names every field")
            columns.append(col)
        self.n_cells = len(entries)
        self.entries = entries
        for field, ref in self.mapping.items():
            if field not in mapped:
                self.fatal = True
                names = [c.name_part for c in columns]
                hint = suggest(ref.column, names) if ref.position is None else None
                self.problems.add(
                    f"{where}: the column mapping {ref.text!r} names no column of this file "
                    f"(columns: {', '.join(entries)})"
                    + (f"; did you mean {ref.field}={hint}?" if hint else "")
                )
        # a mapped field wins over a column recognised by its name
        for col in columns:
            if col.how == "column" and col.name in mapped:
                self.warnings.append(
                    f"{col.label} would be '{col.name}', but the column mapping gives "
                    f"{mapped[col.name].label}; ignored"
                )
                col.name = None
        return columns

    def _kind(self, columns: list[_Column]) -> str | None:
        names = [c.name for c in columns if c.name is not None]
        explicit = self.header.get("kind")
        kind = explicit.value if explicit is not None else guess_kind(names)
        if kind is None and all(_is_number(e.strip()) for e in self.entries if e.strip()):
            self.fatal = True
            self.problems.add(
                f"line {self.column_lineno}: no column line: this line holds numbers "
                f"({', '.join(self.entries)}); add a line naming the columns (e.g. "
                f"'{EXAMPLES['friction_record']}'), or name them by position with --columns, "
                "e.g. 't=#1[s],disp=#2[um],mu=#3'"
            )
            return None
        if kind is None:
            self.fatal = True
            hints = []
            for c in columns:
                hint = suggest(c.name_part, list(COLUMNS) + list(RECORD_ALIASES), COLUMN_SYNONYMS)
                if hint:
                    hints.append(f"'{c.name_part}' -> {resolve_column(hint) or hint}?")
            self.problems.add(
                f"line {self.column_lineno}: cannot tell what kind of file this is from its "
                f"columns ({', '.join(self.entries)}); expected 'k' and 'Vc' (vc_table), "
                "'stop_time' and 'spike' (stop_start), 't', 'F' and 'V' (trace), or 't' with "
                "a load-point displacement or velocity and 'mu' or a shear stress "
                "(friction_record), or a header line '# kind = "
                + "|".join(KINDS)
                + f"'; {HOW_TO_WRITE}"
                + (f"; did you mean: {', '.join(hints)}" if hints else "")
                + "; or map the columns with --columns (e.g. 't=Time,disp=LVDT[um],mu=Friction')"
            )
            return None
        if kind == "friction_record":
            for col in columns:
                if col.name == "V":  # a record's velocity is the load point's
                    col.name = "load_point_velocity"
        allowed = set(REQUIRED[kind]) | set(OPTIONAL[kind])
        names = [c.name for c in columns if c.name is not None]
        for name in REQUIRED[kind]:
            if name == "Vc" and "Vc_lo" in names and "Vc_hi" in names:
                continue  # a bracket stands in for V_c
            if name not in names:
                self.fatal = True
                self.problems.add(
                    f"line {self.column_lineno}: missing required column '{name}' (a {kind} "
                    f"needs {', '.join(REQUIRED[kind])}; found {', '.join(self.entries)}; "
                    f"e.g. '{EXAMPLES[kind]}'; or map a column to it with --columns "
                    f"{name}=NAME[unit])"
                )
        seen: dict[str, _Column] = {}
        for col in columns:
            if col.name is None and col.unread:
                continue
            if col.name is None:
                hint = suggest(col.name_part, sorted(allowed), COLUMN_SYNONYMS)
                text = f"{col.label} is not a column calib knows; ignored"
                if hint:
                    text += f" (did you mean {hint}? rename it, or map it with --columns "
                    text += f"{hint}={col.name_part})"
                self.warnings.append(text)
                continue
            if col.name not in allowed:
                self.warnings.append(f"{col.label} is not used in a {kind} file; ignored")
                col.name = None
                continue
            if col.name in seen:
                self.fatal = True
                self.problems.add(
                    f"line {self.column_lineno}: {seen[col.name].label} and {col.label} are "
                    f"both '{col.name}'; keep one (or choose one with --columns)"
                )
                continue
            seen[col.name] = col
        return kind

    def _units(self, kind: str, columns: list[_Column]) -> None:
        """Scale and offset of every numeric column, from the unit written (or assumed)."""
        where = f"line {self.column_lineno}"
        for col in columns:
            if col.name is None:
                continue
            spec = COLUMNS[col.name]
            label = col.label
            if spec.is_text:
                if col.unit:
                    self.warnings.append(f"{label}: a text column; the unit is ignored")
                continue
            if col.unit_assumed:
                si = SI_UNITS[spec.quantity]
                if spec.quantity != "dimensionless":
                    self.warnings.append(
                        f"{label} has no unit; taken as SI ({si}); write e.g. "
                        f"'{col.name_part} [{si}]'"
                    )
                col.unit = ""
                continue
            unsafe = None if col.how == "mapped" else _unsafe_unit(col.unit)
            if unsafe:
                self.fatal = True
                self.problems.add(f"{where}, {label}: {unsafe}")
                continue
            if col.name in ERROR_COLUMNS and is_relative_unit(col.unit):
                # 'Vc_err [%]': an error relative to the value, made absolute after reading
                col.relative = True
                col.scale, col.offset = unit_factor(col.unit, "dimensionless")
                continue
            try:
                if col.how == "mapped":
                    col.scale, col.offset = scaled_unit_factor(col.unit, spec.quantity)
                else:
                    col.scale, col.offset = unit_factor(col.unit, spec.quantity)
            except InputError as exc:
                self.fatal = True
                self.problems.add(
                    f"{where}, {label}: {exc}; write e.g. '{col.name_part} "
                    f"[{SI_UNITS[spec.quantity] or '1'}]'"
                )
            except Exception as exc:
                self.fatal = True
                self.problems.add(
                    f"{where}, {label}: unknown or malformed unit {col.unit!r} "
                    f"({type(exc).__name__})"
                )

    def _from_header(self, kind: str, columns: list[_Column]) -> None:
        names = [c.name for c in columns if c.name is not None]
        allowed = set(REQUIRED[kind]) | set(OPTIONAL[kind])
        for key in FROM_HEADER[kind]:
            if key in self.header_lines and key not in self.header:
                continue  # the header line is there but does not parse: already reported
            in_header = key in self.header
            in_columns = key in names and key in allowed
            unit = SI_UNITS[header_quantities(kind)[key]]
            example = "3.5 kN/m" if key == "k" else "1 um/s"
            if kind == "trace" and not in_header:
                self.problems.add(
                    f"missing header '{key}': a trace needs '# {key} = <value> <unit>' "
                    f"(e.g. '# {key} = {example}'; SI unit {unit})"
                )
            elif in_header and in_columns:
                self.problems.add(
                    f"'{key}' is given both in the header (line {self.header[key].line}) and "
                    "as a column; give one"
                )
            elif not in_header and not in_columns:
                self.problems.add(
                    f"missing '{key}': a {kind} needs it as a header line "
                    f"'# {key} = {example}' or as a column '{key} [{example.split()[1]}]'"
                )

    # -- stage 2: data rows ---------------------------------------------------------------

    def _rows(self, columns: list[_Column]) -> tuple[dict[int, np.ndarray], np.ndarray]:
        """Values per column index (float64 in the file's unit with NaN for bad cells, or
        str) and the 1-based line number of each data row.

        The data are read in blocks of about :data:`_BLOCK_BYTES`, each through pandas' C
        parser and, where that does not give a clean table, line by line in Python: a bad
        cell in a long trace costs one slow block, not the whole file. (pandas failing on
        a whole 10^7-row file takes far longer than reading it.)
        """
        first_line = self.data_first_line
        text, raw = self.text, self.raw
        end = len(text)
        while end > self.data_start and text[end - 1] in " \t\r\n":
            end -= 1
        # trailing ASCII whitespace: 1 byte per char
        self.data_end = data_end = max(len(raw) - (len(text) - end), self.data_start_byte)
        spans = [(self.data_start_byte, data_end, first_line)]
        if self.selection is not None:
            spans = self._selected_spans()
        if end <= self.data_start or not spans:
            return self._rows_python(columns, "", first_line)
        parts: list[tuple[dict[int, np.ndarray], np.ndarray]] = []
        for lo, hi, line in spans:
            if self._read_span(columns, lo, hi, line, parts):
                break
        if self.skipped_comments:
            self.warnings.append(
                f"{self.skipped_comments} comment line(s) among the data rows skipped"
            )
        if len(parts) == 1:
            return parts[0]
        values = {c.index: np.concatenate([p[0][c.index] for p in parts]) for c in columns}
        return values, np.concatenate([p[1] for p in parts])

    def _read_span(self, columns, lo: int, data_end: int, line: int, parts: list) -> bool:
        """The rows of bytes ``lo:data_end`` (whole lines from ``line``) appended to
        ``parts`` block by block; True when reading stopped (too many problems)."""
        raw = self.raw
        while lo < data_end:
            cut = raw.find(b"\n", lo + _BLOCK_BYTES, data_end)
            hi = data_end if cut < 0 else cut + 1
            # a clean parse has one row per line: blank or short lines make it unclean
            block = self._parse_block(columns, raw[lo:hi])
            if block is not None:
                n_lines = len(next(iter(block.values())))
                parts.append((block, np.arange(line, line + n_lines)))
            else:
                chunk = raw[lo:hi].decode("utf-8")
                n_lines = chunk.count("\n") + (0 if chunk.endswith("\n") else 1)
                parts.append(self._rows_python(columns, chunk, line))
                if self.problems.extra > _STOP_AFTER:
                    self.problems.stopped_at = line + n_lines - 1
                    return True
            lo, line = hi, line + n_lines
        return False

    def data_row_lines(self) -> np.ndarray:
        """The line of every data row (a line after the column line that is neither blank
        nor a ``#`` comment), in order: data row ``i`` (1-based) is on line ``[i - 1]``."""
        if getattr(self, "_data_lines", None) is None:
            body = self.raw[self.data_start_byte : self.data_end]
            first = self.data_first_line
            self._data_lines = np.array(
                [
                    first + i
                    for i, line in enumerate(body.split(b"\n"))
                    if (s := line.strip(b" \t\r")) and not s.startswith(b"#")
                ],
                dtype=np.int64,
            )
        return self._data_lines

    def _selected_spans(self) -> list[tuple[int, int, int]]:
        """``(first byte, end byte, first line)`` of each run of rows the ``rows``
        selection keeps (a problem when it keeps none)."""
        from calib.io.raw import selection_mask, selection_text

        data_lines = self.data_row_lines()
        keep = selection_mask(self.selection, data_lines.size)
        if not keep.any():
            self.problems.add(
                f"--rows {selection_text(self.selection)} selects no row: the file has "
                f"{data_lines.size} data rows (counted from line {self.data_first_line})"
            )
            return []
        newlines = np.flatnonzero(np.frombuffer(self.raw, dtype=np.uint8) == 10)

        def start_of(line: int) -> int:  # byte offset of a (1-based) line
            return 0 if line <= 1 else int(newlines[line - 2]) + 1

        index = np.flatnonzero(keep)
        breaks = np.flatnonzero(np.diff(index) != 1) + 1
        spans = []
        for run in np.split(index, breaks):
            first, last = int(data_lines[run[0]]), int(data_lines[run[-1]])
            hi = self.data_end if last >= len(newlines) + 1 else start_of(last + 1)
            spans.append(
                (max(start_of(first), self.data_start_byte), min(hi, self.data_end), first)
            )
        return spans

    def _parse_block(self, columns: list[_Column], block: bytes) -> dict[int, np.ndarray] | None:
        """The rows in ``block`` (whole lines) through pandas' C parser, or None unless
        every cell is clean."""
        import io

        import pandas as pd

        if block.startswith(b"\xef\xbb\xbf"):
            return None  # pandas would drop a byte-order mark in a cell
        handle = io.BytesIO(block)
        dtype = {c.index: np.float64 for c in columns if not c.is_text}
        dtype.update({j: str for j in range(self.n_cells) if j not in dtype})
        try:
            with _warnings.catch_warnings():
                _warnings.simplefilter("ignore")
                df = pd.read_csv(
                    handle,
                    sep=r"\s+" if self.delimiter == WHITESPACE else self.delimiter,
                    header=None,
                    engine="c",
                    dtype=dtype,
                    na_filter=False,
                    quoting=3,  # csv.QUOTE_NONE: quotes are ordinary characters
                    skip_blank_lines=False,
                    comment=None,
                    decimal=".",
                    thousands=None,
                    encoding="utf-8",
                    low_memory=False,
                )
        except Exception:
            return None
        if df.shape[1] > self.n_cells:
            # empty cells after the last column (delimiters at the ends of the lines)
            extra = df.iloc[:, self.n_cells :].astype(object)
            empty = extra.isna() | extra.map(lambda v: str(v).strip(_CELL_WS) == "")
            if not empty.all().all():
                return None
            df = df.iloc[:, : self.n_cells]
        if df.shape[1] != self.n_cells or df.shape[0] == 0:
            return None
        out: dict[int, np.ndarray] = {}
        for c in columns:
            series = df.iloc[:, c.index]
            if c.is_text:
                if series.isna().any():
                    return None
                values = np.array(series.to_numpy(dtype=object).tolist(), dtype=str)
                stripped_values = np.char.strip(values, _CELL_WS) if values.size else values
                if (stripped_values == "").any() or np.char.startswith(stripped_values, "#").any():
                    return None
                if _CONTROL_RE.search("".join(stripped_values.tolist())):
                    return None
                out[c.index] = stripped_values
            else:
                values = series.to_numpy(dtype=np.float64)
                if not np.isfinite(values).all():
                    return None
                # pandas reads a column of only True/False as booleans, then 1.0/0.0
                if ((values == 0) | (values == 1)).all() and _may_hold_booleans(block):
                    return None
                out[c.index] = values
        return out

    def _rows_python(
        self, columns: list[_Column], text: str, first_line: int
    ) -> tuple[dict[int, np.ndarray], np.ndarray]:
        """The reference reader: line by line, naming every bad cell."""
        delimiter, n_cells = self.delimiter, self.n_cells
        cells_by_col: dict[int, list] = {c.index: [] for c in columns}
        lines: list[int] = []
        hinted = False
        for i, line in enumerate(text.split("\n")):
            line = line.rstrip("\r")
            lineno = first_line + i
            stripped = line.strip(_CELL_WS)
            if not stripped:
                continue
            if stripped.startswith("#"):
                self.skipped_comments += 1
                continue
            cells = split_cells(line, delimiter)
            if len(cells) > n_cells and not "".join(cells[n_cells:]).strip(_CELL_WS):
                cells = cells[:n_cells]  # delimiters at the end of the line (spreadsheets)
            if len(cells) != n_cells:
                shown = "  ".join(self.entries) if delimiter == WHITESPACE else None
                message = (
                    f"line {lineno}: {len(cells)} cells, expected {n_cells} "
                    f"({shown or delimiter.join(self.entries)})"
                )
                message += self._separator_hint(line, delimiter)
                if (
                    not hinted
                    and delimiter == ","
                    and len(cells) > n_cells
                    and re.search(r"[0-9],[0-9]", line)
                ):
                    message += "; a decimal comma? the decimal mark must be '.'"
                    hinted = True
                self.problems.add(message)
                continue
            lines.append(lineno)
            for c in columns:
                cell = cells[c.index].strip(_CELL_WS)
                if c.is_text:
                    if cell == "":
                        if c.name is not None:
                            self.problems.add(f"line {lineno}, {c.label}: empty cell")
                    elif _CONTROL_RE.search(cell):
                        self.problems.add(
                            f"line {lineno}, {c.label}: control characters in {cell!r}"
                        )
                    cells_by_col[c.index].append(cell)
                    continue
                value = float(cell) if _is_number(cell) else math.nan
                if not math.isfinite(value):
                    if _DECIMAL_COMMA_RE.fullmatch(cell):
                        self.decimal_commas.append((lineno, c.label, cell))
                    elif not (self.missing_ok and cell.lower() in _MISSING_WORDS):
                        # (a missing reading in a record is NaN: its row is left out)
                        self.problems.add(f"line {lineno}, {c.label}: {_cell_problem(cell)}")
                cells_by_col[c.index].append(value)
        out = {}
        for c in columns:
            if c.is_text:
                out[c.index] = np.array(cells_by_col[c.index], dtype=str)
            else:
                out[c.index] = np.array(cells_by_col[c.index], dtype=np.float64)
        return out, np.array(lines, dtype=np.int64)

    def _separator_hint(self, line: str, delimiter: str) -> str:
        """What separates ``line`` when it is not the column line's separator."""
        found = detect_delimiter(line)
        if found == delimiter or len(split_cells(line, found)) < 2:
            return ""
        return (
            f"; this line is separated by {_SEPARATOR_NAMES[found]}, the column line (line "
            f"{self.column_lineno}) by {_SEPARATOR_NAMES[delimiter]}: use one separator"
        )

    def _report_decimal_commas(self) -> None:
        if not self.decimal_commas:
            return
        line, label, cell = self.decimal_commas[0]
        n = len(self.decimal_commas)
        self.problems.add(
            f"line {line}, {label}: {cell!r} has a decimal comma: the decimal mark must be "
            f"'.' ({n} cell{'s' if n > 1 else ''} like this in the file; write "
            f"{cell.replace(',', '.')!r})"
        )

    def _check_rows(
        self, kind: str, columns: list[_Column], values: dict[int, np.ndarray], lines: np.ndarray
    ) -> None:
        """Checks of the values themselves (signs, directions, time order), vectorised."""
        by_name = {c.name: c for c in columns if c.name is not None}
        for c in columns:
            if c.name is None:
                continue
            x = values[c.index]
            spec = COLUMNS[c.name]
            if c.name == "direction":
                lowered = np.char.lower(x) if x.size else x
                bad = np.flatnonzero(~np.isin(lowered, DIRECTIONS) & (x != ""))
                self.problems.add_rows(
                    bad,
                    lambda i, x=x, c=c: (
                        f"line {lines[i]}, {c.label}: unknown direction {str(x[i])!r} "
                        f"(expected {' or '.join(DIRECTIONS)})"
                    ),
                )
                continue
            if spec.is_text:
                continue
            check = _row_check(kind, c.name, spec.check)
            if c.scale != 1.0 or c.offset != 0.0:
                with np.errstate(over="ignore"):
                    si = x * c.scale + c.offset
                overflow = np.flatnonzero(np.isfinite(x) & ~np.isfinite(si))
                self.problems.add_rows(
                    overflow,
                    lambda i, x=x, c=c: (
                        f"line {lines[i]}, {c.label}: {float(x[i])!r} {c.unit} is too large "
                        "to hold in SI units"
                    ),
                )
                values[c.index] = si
            else:
                si = x
            if check == "positive":
                bad = np.flatnonzero(np.isfinite(si) & ~(si > 0))
                relation = "> 0"
            elif check == "nonnegative":
                bad = np.flatnonzero(np.isfinite(si) & ~(si >= 0))
                relation = ">= 0"
            else:
                bad = np.empty(0, dtype=np.int64)
                relation = ""
            what = "an error" if c.name.endswith("_err") else c.name
            self.problems.add_rows(
                bad,
                lambda i, si=si, c=c, what=what, relation=relation: (
                    f"line {lines[i]}, {c.label}: {what} must be {relation}, "
                    f"got {c.to_written(si[i])}"
                ),
            )
            if kind == "trace" and c.name == "t" and len(x) > 1:
                step = np.diff(x)
                ok = np.isfinite(x)
                bad = np.flatnonzero(~(step > 0) & ok[1:] & ok[:-1]) + 1
                self.problems.add_rows(
                    bad,
                    lambda i, si=si, c=c: (
                        f"line {lines[i]}, {c.label}: time must increase, got "
                        f"{c.to_written(si[i])} after {c.to_written(si[i - 1])} on line "
                        f"{lines[i - 1]}"
                    ),
                )
        # relative errors ('Vc_err [%]') become absolute, in SI
        for c in columns:
            if c.relative and c.name in ERROR_COLUMNS:
                base = by_name.get(ERROR_COLUMNS[c.name])
                if base is None:
                    self.problems.add(
                        f"line {self.column_lineno}, {c.label}: a relative error needs the "
                        f"'{ERROR_COLUMNS[c.name]}' column"
                    )
                    continue
                values[c.index] = values[c.index] * np.abs(values[base.index])
        if kind == "vc_table":
            self._check_brackets(by_name, values, lines)
        if kind == "stop_start":
            self._check_spikes(by_name, values, lines)

    def _check_brackets(self, by_name, values, lines) -> None:
        lo_col, hi_col, vc_col = by_name.get("Vc_lo"), by_name.get("Vc_hi"), by_name.get("Vc")
        if (lo_col is None) != (hi_col is None):
            given = lo_col or hi_col
            missing = "Vc_hi" if hi_col is None else "Vc_lo"
            self.problems.add(
                f"line {self.column_lineno}, {given.label}: a bracket needs both Vc_lo and "
                f"Vc_hi; '{missing}' is missing"
            )
            return
        if lo_col is None:
            return
        lo, hi = values[lo_col.index], values[hi_col.index]
        bad = np.flatnonzero(np.isfinite(lo) & np.isfinite(hi) & ~(lo < hi))
        self.problems.add_rows(
            bad,
            lambda i: (
                f"line {lines[i]}, {hi_col.label}: the bracket must have Vc_lo < Vc_hi, got "
                f"({lo_col.to_written(lo[i])}, {hi_col.to_written(hi[i])}]"
            ),
        )
        if vc_col is not None:
            vc = values[vc_col.index]
            ok = np.isfinite(lo) & np.isfinite(hi) & np.isfinite(vc) & (lo < hi)
            bad = np.flatnonzero(ok & ~((vc > lo) & (vc <= hi)))
            self.problems.add_rows(
                bad,
                lambda i, vc=vc: (
                    f"line {lines[i]}, {vc_col.label}: Vc = {vc_col.to_written(vc[i])} lies "
                    f"outside its bracket ({lo_col.to_written(lo[i])}, "
                    f"{hi_col.to_written(hi[i])}]"
                ),
            )

    def _check_spikes(self, by_name, values, lines) -> None:
        spike_col = by_name.get("spike")
        if spike_col is None:
            return
        spike = values[spike_col.index]
        err_col = by_name.get("spike_err")
        if err_col is not None:
            err = values[err_col.index]
            below = np.flatnonzero(spike < -3.0 * err)
            criterion = "more than 3 spike_err below 0"
        else:
            below = np.flatnonzero(spike < 0)
            criterion = "below 0, and without a spike_err column there is no noise to judge by"
        if below.size:
            where = ", ".join(str(lines[i]) for i in below[:8])
            more = f" and {below.size - 8} more" if below.size > 8 else ""
            self.warnings.append(
                f"{spike_col.label}: {below.size} spike(s) {criterion} (line {where}{more}); "
                "a spike is peak minus steady force: check the baseline"
            )

    def _sources(self, kind: str, columns: list[_Column]) -> dict[str, ColumnSource]:
        out = {}
        for c in columns:
            if c.name is None:
                continue
            spec = COLUMNS[c.name]
            if spec.is_text:
                unit, assumed = "", False
            elif c.unit_assumed:
                unit, assumed = SI_UNITS[spec.quantity], True
            else:
                unit, assumed = c.unit, False
            note = ""
            if c.relative:
                note = f"relative to {ERROR_COLUMNS[c.name]} ({c.unit}); made absolute"
            if c.how == "mapped":
                ref = self.mapping[c.name]
                note = (note + "; " if note else "") + f"by the column mapping {ref.text!r}"
            out[c.name] = ColumnSource(c.name, c.written, c.index + 1, unit, assumed, c.how, note)
        for key in FROM_HEADER[kind]:
            if key not in out and key in self.header:
                hv = self.header[key]
                out[key] = ColumnSource(
                    key, None, None, hv.unit or "", False, "header", f"line {hv.line}: {hv.raw}"
                )
        return out

    def _build(self, kind: str, columns: list[_Column], values, lines: np.ndarray):
        """The data set of ``kind`` from the checked (SI) ``values`` of ``columns``, one
        row per entry of ``lines``."""
        n = len(lines)
        arrays = self._arrays(kind, columns, values, n)
        sources = self._sources(kind, columns)
        info_fields = self._info_fields(kind, columns, n)
        if kind == "friction_record":
            from calib.io.records import build_friction_record

            return build_friction_record(
                info_fields,
                arrays,
                self.header,
                sources,
                self.warnings,
                where=f"line {self.column_lineno}",
                path=self.path,
                rows=np.searchsorted(self.data_row_lines(), lines) + 1,
                lines=lines,
            )
        direction = self._vc_table_defaults(arrays, sources, n) if kind == "vc_table" else None
        info = FileInfo(
            **info_fields,
            warnings=tuple(self.warnings),
            column_sources=MappingProxyType(sources),
        )
        return self._data_set(kind, info, arrays, direction)

    def _arrays(self, kind: str, columns: list[_Column], values, n: int) -> dict:
        """The read-only arrays of the named columns (numeric ones SI since
        :meth:`_check_rows`), and for a stop-start table the header values it needs as
        columns of ``n`` rows."""
        arrays: dict[str, np.ndarray] = {}
        for c in columns:
            if c.name is None:
                continue
            x = values[c.index]
            if c.name == "direction":
                x = np.char.lower(x)
            if c.is_text:
                x = np.array(x.tolist(), dtype=str)  # the narrowest str dtype, as either reader
            arrays[c.name] = readonly(x)  # numeric columns are SI since _check_rows
        for key in FROM_HEADER[kind]:
            if kind == "stop_start" and key not in arrays:
                arrays[key] = readonly(np.full(n, float(self.header[key].value)))
        return arrays

    def _info_fields(self, kind: str, columns: list[_Column], n: int) -> dict:
        """The fields of the file's :class:`FileInfo` but its warnings and sources."""
        return dict(
            path=self.path,
            sha256=self.sha256,
            kind=kind,
            n_rows=n,
            header=MappingProxyType(dict(self.header)),
            comments=tuple(self.comments),
            columns=MappingProxyType(
                {c.name: ("" if c.unit_assumed else c.unit) for c in columns if c.name is not None}
            ),
            column_names=tuple(self.entries),
            delimiter="whitespace" if self.delimiter == WHITESPACE else self.delimiter,
            format=self.format_name,
        )

    @staticmethod
    def _vc_table_defaults(arrays: dict, sources: dict, n: int) -> np.ndarray:
        """The direction of each row of a V_c table ('up' without a column), and V_c and
        its error from the bracket when the file gives only the bracket (added to
        ``arrays`` and ``sources``)."""
        direction = arrays.get("direction")
        if direction is None:
            direction = readonly(np.full(n, "up"))
            sources["direction"] = ColumnSource(
                "direction", None, None, "", False, "default", "no direction column: 'up'"
            )
        if "Vc" not in arrays:
            lo, hi = arrays["Vc_lo"], arrays["Vc_hi"]
            arrays["Vc"] = readonly(0.5 * (lo + hi))
            sources["Vc"] = ColumnSource(
                "Vc", None, None, "m/s", False, "derived", "midpoint of (Vc_lo, Vc_hi]"
            )
            if "Vc_err" not in arrays:
                arrays["Vc_err"] = readonly((hi - lo) / math.sqrt(12.0))
                sources["Vc_err"] = ColumnSource(
                    "Vc_err",
                    None,
                    None,
                    "m/s",
                    False,
                    "derived",
                    "uniform over the bracket: (Vc_hi - Vc_lo)/sqrt(12)",
                )
        return direction

    def _data_set(self, kind: str, info: FileInfo, arrays: dict, direction):
        """The :class:`VcTable`, :class:`StopStartTable` or :class:`Trace` of ``kind``."""
        if kind == "vc_table":
            return VcTable(
                info=info,
                k=arrays["k"],
                Vc=arrays["Vc"],
                Vc_err=arrays.get("Vc_err"),
                direction=direction,
                lubricant=arrays.get("lubricant"),
                temperature=arrays.get("temperature"),
                Vc_lo=arrays.get("Vc_lo"),
                Vc_hi=arrays.get("Vc_hi"),
            )
        if kind == "stop_start":
            return StopStartTable(
                info=info,
                stop_time=arrays["stop_time"],
                spike=arrays["spike"],
                spike_err=arrays.get("spike_err"),
                k=arrays["k"],
                V=arrays["V"],
                lubricant=arrays.get("lubricant"),
                temperature=arrays.get("temperature"),
            )
        return Trace(
            info=info,
            t=arrays["t"],
            F=arrays["F"],
            V=arrays["V"],
            k=float(self.header["k"].value),
        )


def readonly(x: np.ndarray) -> np.ndarray:
    """``x`` as a contiguous array that cannot be written."""
    x = np.ascontiguousarray(x)
    if x.flags.writeable:
        x.setflags(write=False)
    return x


#: byte-order marks, longest first
_BOMS = (
    (b"\xff\xfe\x00\x00", "utf-32-le"),
    (b"\x00\x00\xfe\xff", "utf-32-be"),
    (b"\xef\xbb\xbf", "utf-8"),
    (b"\xff\xfe", "utf-16-le"),
    (b"\xfe\xff", "utf-16-be"),
)
#: bytes that no text file holds (controls but tab, LF, FF, CR; and DEL)
_BINARY_BYTES = re.compile(rb"[\x00-\x08\x0b\x0e-\x1f\x7f]")


def detect_encoding(raw: bytes) -> str | None:
    """The text encoding of ``raw``, or None for bytes that are not text.

    In order: a byte-order mark; UTF-8 (a character cut at the end allowed); UTF-16
    without a mark, from NUL bytes at every other position; cp1252 (Windows), then
    Latin-1, for bytes without control characters.
    """
    for bom, name in _BOMS:
        if raw.startswith(bom):
            return name
    sample = raw[:4096]
    if b"\x00" in sample:
        even, odd = sample[0::2], sample[1::2]
        if odd.count(0) > 0.4 * len(odd) and even.count(0) < 0.05 * len(even):
            return "utf-16-le"
        if even.count(0) > 0.4 * len(even) and odd.count(0) < 0.05 * len(odd):
            return "utf-16-be"
        return None
    try:
        raw.decode("utf-8")
        return "utf-8"
    except UnicodeDecodeError as exc:
        if exc.start >= len(raw) - 3 and exc.reason == "unexpected end of data":
            return "utf-8"
    if _BINARY_BYTES.search(raw) is not None:
        return None
    try:
        raw.decode("cp1252")
        return "cp1252"
    except UnicodeDecodeError:
        return "latin-1"


def decode_text(raw: bytes, encoding: str | None = None, *, path: str = "") -> tuple[str, str]:
    """``(text, encoding)`` of a text file's bytes (:func:`detect_encoding` unless
    ``encoding`` is given); DataError naming the line of a byte that cannot be read."""
    name = encoding or detect_encoding(raw)
    if name is None:
        bad = _BINARY_BYTES.search(raw)
        at = bad.start() if bad else 0
        line = raw.count(b"\n", 0, at) + 1
        raise DataError(
            path,
            [
                f"line {line}: not text (byte 0x{raw[at]:02x} at offset {at} is a control "
                "character): is this a binary file? calib reads text tables (UTF-8, UTF-16, "
                "cp1252/Latin-1; --encoding to choose) and xlook binary files"
            ],
        )
    try:
        text = raw.decode(name)
    except UnicodeDecodeError as exc:
        line = raw.count(b"\n", 0, exc.start) + 1
        raise DataError(
            path,
            [
                f"line {line}: not {name} text (byte 0x{raw[exc.start]:02x} at offset "
                f"{exc.start} cannot be decoded); give the file's encoding with --encoding "
                "(e.g. utf-8, utf-16, cp1252, latin-1)"
            ],
        ) from None
    if name.startswith(("utf-16", "utf-32")) and text.startswith("\ufeff"):
        text = text[1:]
    return text, name


def decode_head(head: bytes) -> str | None:
    """The first bytes of a file as text, or None if they are not text
    (:func:`detect_encoding`; a character cut by the end of the head is dropped)."""
    name = detect_encoding(head)
    if name is None:
        return None
    text = head.decode(name, errors="ignore")
    if "\x00" in text:
        return None
    return text.lstrip("\ufeff")


def column_line_names(text: str, *, lenient: bool) -> list[str]:
    """The column names (without units) of the column line a reader would take, for
    sniffing; empty when there is none."""
    lines = []
    for line in text.splitlines()[: _PREAMBLE_LINES + 2]:
        stripped = line.strip()
        if not stripped or stripped.startswith("#"):
            continue
        lines.append(stripped)
        if not lenient or _looks_like_data(stripped):
            break
    if not lines:
        return []
    if lenient and len(lines) >= 2 and _looks_like_data(lines[-1]):
        candidates = lines[:-1]
        col = candidates[-1]
        if len(candidates) >= 2 and TextReader._is_units_line(candidates[-2], col):
            col = candidates[-2]
    else:
        col = lines[0]
    out = []
    for entry in split_entries(col, detect_delimiter(col)):
        m = _ENTRY_RE.fullmatch(entry.strip().strip("\"'"))
        if m and m.group(1).strip():
            out.append(m.group(1).strip())
    return out
