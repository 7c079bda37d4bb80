"""Delimited text as labs export it: the layout of most velocity-step records.

Tab, comma, semicolon or whitespace separated; a column line naming the columns
with units in parentheses or brackets (``Time(s)  Displ(microns)  Friction
Normal_stress(MPa)``), possibly after lines of free text and followed by a line
of units; common lab names (Time, Displ, LP_Disp, Shr_stress, Nor_stress, mu,
Friction, ...) recognised case-insensitively (:data:`calib.io.formats.RECORD_ALIASES`),
anything else through a ``columns=`` mapping.
"""

from __future__ import annotations

from calib.io.columns import ColumnRef
from calib.io.datasets import DataSet
from calib.io.formats import COLUMN_ALIASES, RECORD_ALIASES, normalise_name
from calib.io.raw import RawTable, parse_row_selection
from calib.io.readers import Reader
from calib.io.readers.text import TextReader, column_line_names, decode_head


class DelimitedTextReader(Reader):
    """Lab text exports of friction records."""

    name = "delimited"
    title = "delimited lab text (tab/comma/semicolon/space separated, units in ( ) or [ ])"

    def sniff(self, path: str, head: bytes) -> float:
        text = decode_head(head)
        if text is None:
            return 0.0
        names = column_line_names(text, lenient=True)
        lab = [
            n
            for n in names
            if normalise_name(n) in RECORD_ALIASES and n.lower() not in COLUMN_ALIASES
        ]
        if lab:
            return 0.85
        if names and not any(n.lower() in COLUMN_ALIASES for n in names):
            return 0.5  # no name calib knows: a lab export that needs a column mapping
        return 0.1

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
            lenient=True,
            format_name=self.name,
            encoding=encoding,
            rows=parse_row_selection(rows) if isinstance(rows, str) else rows,
        ).read()

    def read_raw(self, path: str, data: bytes, *, encoding: str | None = None) -> RawTable:
        return TextReader(
            path, data, lenient=True, format_name=self.name, encoding=encoding
        ).read_raw()
