"""The building blocks of a report: paragraphs, alerts, tables, figures, the verdict,
sections and the whole :class:`ReportContent`, all plain unescaped text.

Every report calib writes (the fit report of :mod:`calib.reporting.content`, the paper
reproduction) is made of these, and rendered by :mod:`calib.reporting.html` and
:mod:`calib.reporting.markdown`, which do the escaping.
"""

from __future__ import annotations

import base64
from dataclasses import dataclass, field
from typing import ClassVar

__all__ = [
    "DEFAULT_REFERENCES",
    "Alert",
    "Block",
    "FigureBlock",
    "Paragraph",
    "ReportContent",
    "Section",
    "Table",
    "Verdict",
]

#: references of the footer when a report names none
DEFAULT_REFERENCES = (
    "A. A. Batista and J. M. Carlson, Phys. Rev. E 58, 4985 (1998)",
    "J. M. Carlson and A. A. Batista, Phys. Rev. E 53, 4153 (1996)",
)


@dataclass(frozen=True)
class Paragraph:
    """A paragraph of plain text."""

    kind: ClassVar[str] = "paragraph"
    text: str


@dataclass(frozen=True)
class Alert:
    """A message the reader must not miss; ``level`` is "ok", "warning" or "error"."""

    kind: ClassVar[str] = "alert"
    text: str
    level: str = "warning"

    @property
    def word(self) -> str:
        return {"error": "ERROR", "ok": "OK"}.get(self.level, "Warning")


@dataclass(frozen=True)
class Table:
    """A table of plain-text cells."""

    kind: ClassVar[str] = "table"
    columns: tuple[str, ...]
    rows: tuple[tuple[str, ...], ...]
    title: str = ""
    note: str = ""
    #: let the last column wrap (free text: metadata, commands, messages)
    wrap_last: bool = False


@dataclass(frozen=True)
class FigureBlock:
    """A rendered figure; saved as ``figures/<name>.png`` and embedded in the HTML."""

    kind: ClassVar[str] = "figure"
    name: str
    title: str
    caption: str
    png: bytes = field(repr=False)

    @property
    def filename(self) -> str:
        return f"{self.name}.png"

    @property
    def data_uri(self) -> str:
        return "data:image/png;base64," + base64.b64encode(self.png).decode("ascii")


@dataclass(frozen=True)
class Verdict:
    """The comparison of the laws: one headline per Bayes factor, then what the
    reader must know to trust it (each law's convergence, disagreeing evidence)."""

    kind: ClassVar[str] = "verdict"
    headlines: tuple[str, ...]
    statements: tuple[Alert, ...]
    source: str

    @property
    def headline(self) -> str:
        return self.headlines[0] if self.headlines else ""

    @property
    def wording_source(self) -> str:
        return self.source


Block = Paragraph | Alert | Table | FigureBlock | Verdict


@dataclass(frozen=True)
class Section:
    """A titled part of the report; ``anchor`` is its HTML id."""

    anchor: str
    title: str
    blocks: tuple[Block, ...]


@dataclass(frozen=True)
class ReportContent:
    """Everything a report shows."""

    title: str
    subtitle: str
    verdict: Verdict | None
    alerts: tuple[Alert, ...]
    sections: tuple[Section, ...]
    references: tuple[str, ...] = DEFAULT_REFERENCES

    @property
    def figures(self) -> list[FigureBlock]:
        return [b for s in self.sections for b in s.blocks if isinstance(b, FigureBlock)]
