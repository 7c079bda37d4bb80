"""Read calib's CSV data files into validated, read-only SI data sets.

A file is checked completely before anything is returned: every problem found
(up to :data:`MAX_PROBLEMS`) is listed in one :class:`calib.errors.DataError`,
each naming its line (1-based, as an editor shows it) and its column (by name
and 1-based number). Nothing read is ever executed or evaluated.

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
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from os import PathLike
from pathlib import Path
from types import MappingProxyType

import numpy as np

from calib.errors import DataError, InputError
from calib.io.datasets import (
    DataSet,
    Experiment,
    FileInfo,
    HeaderValue,
    StopStartTable,
    Trace,
    VcTable,
)
from calib.io.formats import (
    COLUMN_ALIASES,
    COLUMNS,
    DIRECTIONS,
    FROM_HEADER,
    HEADER_NONNEGATIVE,
    HEADER_POSITIVE,
    HEADER_QUANTITIES,
    KINDS,
    OPTIONAL,
    REQUIRED,
    guess_kind,
)
from calib.units import SI_UNITS, parse_value_with_error, unit_factor, unsafe_unit_reason

#: problems listed in one DataError before "... and N more"
MAX_PROBLEMS = 20

#: header keys on which the files of one experiment must agree (within their errors)
STRICT_KEYS = ("load", "beta", "theta_M", "theta_m")
#: header keys that naturally differ between the files of one experiment
PER_FILE_KEYS = frozenset(
    {
        "k",
        "V",
        "kind",
        "source",
        # provenance that calib synth/simulate/extract record per file
        "seed",
        "noise",
        "method",
        "command",
        "drive",
        "dt",
        "start",
        "sha256",
        "trace",
    }
)

_unsafe_unit = unsafe_unit_reason
_NUMBER_RE = re.compile(r"[+-]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?", re.ASCII)
_HEADER_RE = re.compile(r"#\s*([A-Za-z_][A-Za-z0-9_]*)\s*=(.*)$")
_COLUMN_RE = re.compile(r"([^\[\]]*?)\s*(?:\[([^\[\]]*)\])?")
_BARE_VALUE_RE = re.compile(
    rf"\(?\s*{_NUMBER_RE.pattern}\s*(?:(?:\+-|\+/-|±)\s*{_NUMBER_RE.pattern}\s*)?\)?", re.ASCII
)
_HEADER_UNIT_RE = re.compile(
    rf"\(?\s*{_NUMBER_RE.pattern}\s*(?:(?:\+-|\+/-|±)\s*{_NUMBER_RE.pattern}\s*)?\)?\s*(.*)"
)
_CONTROL_RE = re.compile(r"[\x00-\x08\x0b\x0c\x0e-\x1f\x7f]")
_NONFINITE_WORDS = frozenset({"nan", "+nan", "-nan", "inf", "+inf", "-inf", "infinity"})
_CELL_WS = " \t"
_BOOL_RE = re.compile(rb"true|false", re.IGNORECASE)
_LINE_PREFIX_RE = re.compile(r"line ([0-9]+)[:,]")
#: bytes per block of data rows read at once (about 10^5 rows of a trace)
_BLOCK_BYTES = 4_000_000
#: stop reading a bad file after this many problems beyond those listed
_STOP_AFTER = 10_000


def _may_hold_booleans(block: bytes) -> bool:
    """Whether ``block`` holds true/false in any case (which pandas reads as 1/0)."""
    # cheap byte scans first: "true" needs a u, "false" an a
    if not any(ch in block for ch in (b"u", b"U", b"a", b"A")):
        return False
    return _BOOL_RE.search(block) is not None


def _line_number(message: str) -> int:
    m = _LINE_PREFIX_RE.match(message)
    return int(m.group(1)) if m else 0


class _Problems:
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
    unit: str  # unit as written ("" when there is no bracket)
    scale: float = 1.0
    offset: float = 0.0

    @property
    def label(self) -> str:
        return f"column {self.index + 1} '{self.written}'"

    @property
    def is_text(self) -> bool:
        return self.name is None or COLUMNS[self.name].is_text

    def to_written(self, si: float) -> str:
        """An SI value shown in the unit of the file, for messages."""
        value = (si - self.offset) / self.scale
        return f"{value:.6g} {self.unit}".rstrip()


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


class _Reader:
    """Reads one file; :meth:`read` returns a data set or raises DataError."""

    def __init__(self, path: str, raw: bytes):
        self.path = path
        self.raw = raw
        self.problems = _Problems()
        self.warnings: list[str] = []
        self.header: dict[str, HeaderValue] = {}
        self.comments: list[str] = []
        self.header_lines: dict[str, int] = {}  # every header key seen -> its line
        self.fatal = False  # a problem with the columns: the rows cannot be read
        self.skipped_comments = 0

    # -- stage 1: bytes -> text, header lines, column line ------------------------------

    def read(self) -> DataSet:
        raw = self.raw
        self.sha256 = hashlib.sha256(raw).hexdigest()
        if not raw:
            raise DataError(self.path, ["empty file (0 bytes)"])
        try:
            text = raw.decode("utf-8")
        except UnicodeDecodeError as exc:
            line = raw.count(b"\n", 0, exc.start) + 1
            raise DataError(
                self.path,
                [
                    f"line {line}: not UTF-8 text (byte 0x{raw[exc.start]:02x} cannot be "
                    "decoded); is this a binary file? calib reads UTF-8 CSV text"
                ],
            ) from None
        nul = text.find("\x00")
        if nul >= 0:
            raise DataError(
                self.path,
                [f"line {_line_of(text, nul)}: NUL byte: this is binary data, not CSV text"],
            )
        bom = 0
        if text.startswith("\ufeff"):
            text, bom = text[1:], 3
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
        self.text = text

        pos, lineno, column_line = 0, 0, None
        while pos < len(text):
            end = text.find("\n", pos)
            end = len(text) if end < 0 else end
            lineno += 1
            line = text[pos:end].rstrip("\r")
            pos = end + 1
            stripped = line.strip()
            if not stripped:
                continue
            if stripped.startswith("#"):
                self._header_line(stripped, lineno)
                continue
            column_line = stripped
            break
        if column_line is None:
            self.problems.add(
                "no column line: the file has only header or comment lines (expected a line "
                "such as 'k [kN/m], Vc [um/s]' followed by data rows)"
            )
            raise DataError(self.path, self.problems.messages())
        self.column_lineno = lineno
        self.data_start = min(pos, len(text))  # char offset of the first data line
        self.data_start_byte = bom + len(text[: self.data_start].encode("utf-8"))

        self.delimiter = _detect_delimiter(column_line)
        columns = self._columns(column_line)
        kind = self._kind(columns)
        if self.fatal:
            self.problems.raise_if_any(self.path)

        values, lines = self._rows(columns)
        n = len(lines)
        if n == 0:
            self.problems.add(
                f"header only: no data rows after the column line (line {self.column_lineno})"
            )
        else:
            self._check_rows(kind, columns, values, lines)
        self.problems.raise_if_any(self.path)
        return self._build(kind, columns, values, n)

    def _header_line(self, stripped: str, lineno: int) -> None:
        m = _HEADER_RE.fullmatch(stripped)
        if m is None:
            self.comments.append(stripped[1:].strip())
            return
        key, raw = m.group(1), m.group(2).strip()
        where = f"line {lineno}: header '{key}'"
        if key in self.header_lines:
            self.problems.add(
                f"{where} is given twice (first on line {self.header_lines[key]}); keep one"
            )
            return
        self.header_lines[key] = lineno
        if _CONTROL_RE.search(raw):
            self.problems.add(f"{where}: the value contains control characters: {raw!r}")
            return
        if raw == "":
            self.problems.add(f"{where} has no value (write e.g. '# {key} = ...')")
            return
        quantity = HEADER_QUANTITIES.get(key)
        if quantity is None:
            if key == "kind" and raw not in KINDS:
                self.problems.add(
                    f"{where}: unknown kind {raw!r} (expected one of {', '.join(KINDS)})"
                )
                return
            self.header[key] = HeaderValue(key, raw, raw, None, None, lineno)
            return
        unit_match = _HEADER_UNIT_RE.fullmatch(raw)
        unsafe = _unsafe_unit(unit_match.group(1)) if unit_match else None
        if unsafe:
            self.problems.add(f"{where}: {unsafe}")
            return
        try:
            value, error = parse_value_with_error(raw, quantity, name=f"header '{key}'")
        except InputError as exc:
            self.problems.add(f"line {lineno}: {exc}")
            return
        except Exception as exc:  # pint can fail in other ways on garbage; never a traceback
            self.problems.add(f"{where}: cannot read {raw!r} ({type(exc).__name__})")
            return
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
            self.problems.add(f"{where} {'; '.join(bad)}")
            return
        if quantity != "dimensionless" and _BARE_VALUE_RE.fullmatch(raw):
            self.warnings.append(
                f"line {lineno}: header '{key}' = {raw!r} has no unit; taken as SI ({si})"
            )
        self.header[key] = HeaderValue(key, raw, float(value), error, si, lineno)

    def _columns(self, column_line: str) -> list[_Column]:
        entries = [e.strip(_CELL_WS) for e in column_line.split(self.delimiter)]
        where = f"line {self.column_lineno}"
        columns: list[_Column] = []
        seen: dict[str, _Column] = {}
        for j, entry in enumerate(entries):
            m = _COLUMN_RE.fullmatch(entry)
            label = f"column {j + 1} '{entry}'"
            if m is None or _CONTROL_RE.search(entry):
                self.fatal = True
                self.problems.add(
                    f"{where}, {label}: cannot read the column name (expected 'name [unit]', "
                    "e.g. 'k [kN/m]')"
                )
                continue
            written_name, unit = m.group(1).strip(), m.group(2)
            if not written_name:
                self.fatal = True
                self.problems.add(f"{where}, column {j + 1}: the column has no name")
                continue
            name = COLUMN_ALIASES.get(written_name.lower())
            col = _Column(j, entry, name, (unit or "").strip())
            columns.append(col)
            if name is None:
                self.warnings.append(f"{label} is not a column calib knows; ignored")
                continue
            if name in seen:
                self.fatal = True
                self.problems.add(
                    f"{where}: {seen[name].label} and {label} are both '{name}'; keep one"
                )
                continue
            seen[name] = col
            spec = COLUMNS[name]
            if spec.is_text:
                if col.unit:
                    self.warnings.append(f"{label}: a text column; the unit is ignored")
                continue
            if unit is None:
                si = SI_UNITS[spec.quantity]
                self.warnings.append(f"{label} has no unit; taken as SI ({si})")
                continue
            unsafe = _unsafe_unit(col.unit)
            if unsafe:
                self.fatal = True
                self.problems.add(f"{where}, {label}: {unsafe}")
                continue
            try:
                col.scale, col.offset = unit_factor(col.unit, spec.quantity)
            except InputError as exc:
                self.fatal = True
                self.problems.add(f"{where}, {label}: {exc}")
            except Exception as exc:
                self.fatal = True
                self.problems.add(
                    f"{where}, {label}: unknown or malformed unit {col.unit!r} "
                    f"({type(exc).__name__})"
                )
        self.n_cells = len(entries)
        self.entries = entries
        return columns

    def _kind(self, columns: list[_Column]) -> str | None:
        names = [c.name for c in columns if c.name is not None]
        explicit = self.header.get("kind")
        kind = explicit.value if explicit is not None else guess_kind(names)
        if kind is None:
            self.fatal = True
            self.problems.add(
                f"line {self.column_lineno}: cannot tell what kind of file this is from its "
                f"columns ({', '.join(self.entries)}); expected 'k' and 'Vc' (vc_table), "
                "'stop_time' and 'spike' (stop_start) or 't', 'F' and 'V' (trace), or a "
                "header line '# kind = vc_table|stop_start|trace'"
            )
            return None
        allowed = set(REQUIRED[kind]) | set(OPTIONAL[kind])
        for name in REQUIRED[kind]:
            if name not in names:
                self.fatal = True
                self.problems.add(
                    f"line {self.column_lineno}: missing required column '{name}' (a {kind} "
                    f"needs {', '.join(REQUIRED[kind])}; found {', '.join(self.entries)})"
                )
        for col in columns:
            if col.name is not None and col.name not in allowed:
                self.warnings.append(f"{col.label} is not used in a {kind} file; ignored")
                col.name = None
        for key in FROM_HEADER[kind]:
            if key in self.header_lines and key not in self.header:
                continue  # the header line is there but does not parse: already reported
            in_header = key in self.header
            in_columns = key in names and key in allowed
            unit = SI_UNITS[HEADER_QUANTITIES[key]]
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
        return kind

    # -- stage 2: data rows ---------------------------------------------------------------

    def _rows(self, columns: list[_Column]) -> tuple[dict[int, np.ndarray], np.ndarray]:
        """Values per column index (float64 in the file's unit with NaN for bad cells, or
        str) and the 1-based line number of each data row.

        The data are read in blocks of about :data:`_BLOCK_BYTES`, each through pandas' C
        parser and, where that does not give a clean table, line by line in Python: a bad
        cell in a long trace costs one slow block, not the whole file. (pandas failing on
        a whole 10^7-row file takes far longer than reading it.)
        """
        first_line = self.column_lineno + 1
        text, raw = self.text, self.raw
        end = len(text)
        while end > self.data_start and text[end - 1] in " \t\r\n":
            end -= 1
        if end <= self.data_start:
            return self._rows_python(columns, "", first_line)
        data_end = len(raw) - (len(text) - end)  # trailing ASCII whitespace: 1 byte per char
        parts: list[tuple[dict[int, np.ndarray], np.ndarray]] = []
        lo, line = self.data_start_byte, first_line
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
                    break
            lo, line = hi, line + n_lines
        if self.skipped_comments:
            self.warnings.append(
                f"{self.skipped_comments} comment line(s) among the data rows skipped"
            )
        if len(parts) == 1:
            return parts[0]
        values = {c.index: np.concatenate([p[0][c.index] for p in parts]) for c in columns}
        return values, np.concatenate([p[1] for p in parts])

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
                    sep=self.delimiter,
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
        for i, line in enumerate(text.split("\n")):
            line = line.rstrip("\r")
            lineno = first_line + i
            stripped = line.strip(_CELL_WS)
            if not stripped:
                continue
            if stripped.startswith("#"):
                self.skipped_comments += 1
                continue
            cells = line.split(delimiter)
            if len(cells) != n_cells:
                self.problems.add(
                    f"line {lineno}: {len(cells)} cells, expected {n_cells} "
                    f"({delimiter.join(self.entries)})"
                )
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
                    self.problems.add(f"line {lineno}, {c.label}: {_cell_problem(cell)}")
                cells_by_col[c.index].append(value)
        out = {}
        for c in columns:
            if c.is_text:
                out[c.index] = np.array(cells_by_col[c.index], dtype=str)
            else:
                out[c.index] = np.array(cells_by_col[c.index], dtype=np.float64)
        return out, np.array(lines, dtype=np.int64)

    def _check_rows(
        self, kind: str, columns: list[_Column], values: dict[int, np.ndarray], lines: np.ndarray
    ) -> None:
        """Checks of the values themselves (signs, directions, time order), vectorised."""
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
            check = "nonnegative" if (kind == "trace" and c.name == "V") else spec.check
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

    def _build(self, kind: str, columns: list[_Column], values: dict[int, np.ndarray], n: int):
        arrays: dict[str, np.ndarray] = {}
        for c in columns:
            if c.name is None:
                continue
            x = values[c.index]
            if c.name == "direction":
                x = np.char.lower(x)
            if c.is_text:
                x = np.array(x.tolist(), dtype=str)  # the narrowest str dtype, as either reader
            arrays[c.name] = _readonly(x)  # numeric columns are SI since _check_rows
        for key in FROM_HEADER[kind]:
            if kind == "stop_start" and key not in arrays:
                arrays[key] = _readonly(np.full(n, float(self.header[key].value)))
        info = FileInfo(
            path=self.path,
            sha256=self.sha256,
            kind=kind,
            n_rows=n,
            header=MappingProxyType(dict(self.header)),
            comments=tuple(self.comments),
            columns=MappingProxyType({c.name: c.unit for c in columns if c.name is not None}),
            column_names=tuple(self.entries),
            delimiter=self.delimiter,
            warnings=tuple(self.warnings),
        )
        if kind == "vc_table":
            direction = arrays.get("direction")
            if direction is None:
                direction = _readonly(np.full(n, "up"))
            return VcTable(
                info=info,
                k=arrays["k"],
                Vc=arrays["Vc"],
                Vc_err=arrays.get("Vc_err"),
                direction=direction,
                lubricant=arrays.get("lubricant"),
                temperature=arrays.get("temperature"),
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


def _detect_delimiter(column_line: str) -> str:
    """The delimiter of the file, from the column line: the most frequent of , ; and tab."""
    outside = re.sub(r"\[[^\]]*\]", "", column_line)
    counts = {d: outside.count(d) for d in (",", ";", "\t")}
    best = max(counts, key=lambda d: counts[d])
    return best if counts[best] else ","


def _readonly(x: np.ndarray) -> np.ndarray:
    x = np.ascontiguousarray(x)
    if x.flags.writeable:
        x.setflags(write=False)
    return x


def load_file(path: str | PathLike) -> DataSet:
    """Read one data file.

    Parameters
    ----------
    path : str or path-like
        A CSV file in one of the formats of ``data/README.md``.

    Returns
    -------
    VcTable or StopStartTable or Trace
        Read-only SI arrays and the file's metadata (``.info``).

    Raises
    ------
    DataError
        Listing every problem found (missing columns, bad units, bad cells, ...),
        each with its line and column.
    """
    path_str = str(path)
    try:
        raw = Path(path).read_bytes()
    except FileNotFoundError:
        raise DataError(path_str, ["no such file"]) from None
    except IsADirectoryError:
        raise DataError(path_str, ["is a directory, not a data file"]) from None
    except OSError as exc:
        raise DataError(path_str, [f"cannot open the file ({exc.strerror or exc})"]) from None
    return _Reader(path_str, raw).read()


def load_files(paths: Iterable[str | PathLike]) -> list[DataSet]:
    """Read several files, reporting the problems of every bad one in one DataError."""
    datasets, failures = [], []
    for path in paths:
        try:
            datasets.append(load_file(path))
        except DataError as exc:
            failures.append(exc)
    if len(failures) == 1:
        raise failures[0]
    if failures:
        raise DataError(
            ", ".join(f.path for f in failures),
            [f"{f.path}: {p}" for f in failures for p in f.problems],
        )
    return datasets


def _describe(hv: HeaderValue, path: str) -> str:
    return f"{path} (line {hv.line}) says {hv.raw!r}"


def _disagree(a: HeaderValue, b: HeaderValue) -> bool:
    if a.is_text or b.is_text:
        return a.value != b.value
    tolerance = math.hypot(a.error or 0.0, b.error or 0.0)
    scale = max(abs(a.value), abs(b.value))
    return abs(a.value - b.value) > max(tolerance, 1e-9 * scale)


def merge_metadata(
    datasets: Sequence[DataSet],
) -> tuple[dict[str, HeaderValue], list[str], list[str]]:
    """Merge the headers of several files of one experiment.

    Returns
    -------
    metadata, warnings, problems
        ``metadata`` holds, for each key, the first file's value. Files that differ on
        a key of :data:`STRICT_KEYS` by more than their combined error (or, without
        errors, by more than 1e-9 relative) give a problem; other keys a warning.
        Keys of :data:`PER_FILE_KEYS` (k, V, kind, source, provenance) may differ freely.
    """
    merged: dict[str, HeaderValue] = {}
    first_path: dict[str, str] = {}
    warnings, problems = [], []
    for d in datasets:
        for key, hv in d.header.items():
            if key not in merged:
                merged[key], first_path[key] = hv, d.path
                continue
            if key in PER_FILE_KEYS or not _disagree(merged[key], hv):
                continue
            message = (
                f"header '{key}': {_describe(merged[key], first_path[key])} but "
                f"{_describe(hv, d.path)}"
            )
            if key in STRICT_KEYS:
                problems.append(message + "; they differ by more than their errors")
            else:
                warnings.append(message + f"; using {merged[key].raw!r}")
    return merged, warnings, problems


def load_experiment(paths: Iterable[str | PathLike]) -> Experiment:
    """Read the files of one experiment together.

    Parameters
    ----------
    paths : iterable of str or path-like
        Data files of any of the three kinds.

    Returns
    -------
    Experiment
        The data sets sorted by kind, a merged header (see :func:`merge_metadata`) and
        all warnings.

    Raises
    ------
    DataError
        If a file cannot be read, if no file is given, or if the files disagree on
        ``load``, ``beta``, ``theta_M`` or ``theta_m`` by more than their errors.
    """
    paths = list(paths)
    if not paths:
        raise DataError("(no files)", ["load_experiment: paths is empty; give at least one file"])
    datasets = load_files(paths)
    metadata, warnings, problems = merge_metadata(datasets)
    if problems:
        raise DataError(", ".join(str(p) for p in paths), problems)
    file_warnings = [f"{d.path}: {w}" for d in datasets for w in d.warnings]
    return Experiment(
        vc_tables=tuple(d for d in datasets if isinstance(d, VcTable)),
        stop_start_tables=tuple(d for d in datasets if isinstance(d, StopStartTable)),
        traces=tuple(d for d in datasets if isinstance(d, Trace)),
        metadata=MappingProxyType(metadata),
        warnings=tuple(file_warnings + warnings),
    )
