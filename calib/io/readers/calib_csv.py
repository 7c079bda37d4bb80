"""calib's own CSV tables: ``# key = value`` headers, ``name [unit]`` columns.

The default reader: V_c tables, stop-start tables, force traces and friction
records written with calib's column names (``data/README.md``).
"""

from __future__ import annotations

import re

from calib.io.columns import ColumnRef
from calib.io.datasets import DataSet
from calib.io.formats import COLUMN_ALIASES, RECORD_FIELDS
from calib.io.raw import RawTable, parse_row_selection
from calib.io.readers import Reader
from calib.io.readers.text import TextReader, column_line_names, decode_head

_KIND_RE = re.compile(r"^\s*#\s*kind\s*=", re.MULTILINE)


class CalibCsvReader(Reader):
    """calib's CSV formats (see ``data/README.md``)."""

    name = "calib-csv"
    title = "calib CSV (# key = value headers, 'name [unit]' columns)"

    def sniff(self, path: str, head: bytes) -> float:
        text = decode_head(head)
        if text is None:
            return 0.0
        if _KIND_RE.search(text):
            return 0.9
        names = column_line_names(text, lenient=False)
        canonical = [COLUMN_ALIASES.get(n.lower()) for n in names]
        if any(c is not None and c not in RECORD_FIELDS for c in canonical):
            return 0.8
        if any(c is not None for c in canonical):
            return 0.6
        return 0.2

    def read(
        self,
        path: str,
        data: bytes,
        *,
        columns: dict[str, ColumnRef] | None = None,
        encoding: str | None = None,
        rows=None,
    ) -> DataSet:
        return TextReader(
            path,
            data,
            columns=columns,
            format_name=self.name,
            encoding=encoding,
            rows=parse_row_selection(rows) if isinstance(rows, str) else rows,
        ).read()

    def read_raw(self, path: str, data: bytes, *, encoding: str | None = None) -> RawTable:
        return TextReader(path, data, format_name=self.name, encoding=encoding).read_raw()
