"""What the three data formats contain: kinds, columns, header keys and their quantities.

This module is pure description (no I/O); :mod:`calib.io.loaders` reads files
against it and :mod:`calib.io.writers` writes them. ``data/README.md`` documents
the same formats for people.
"""

from __future__ import annotations

from dataclasses import dataclass

#: the three kinds of file, in the order in which they are recognised
KINDS = ("vc_table", "stop_start", "trace")

#: what each kind is, for messages and ``calib inspect``
KIND_TITLES = {
    "vc_table": "critical-velocity table",
    "stop_start": "stop-start table",
    "trace": "force trace",
}

#: physical quantity (a key of :data:`calib.units.SI_UNITS`) of each known header key;
#: any other key is kept as text
HEADER_QUANTITIES = {
    "load": "force",
    "beta": "viscous",
    "theta_M": "dimensionless",
    "theta_m": "dimensionless",
    "k": "stiffness",
    "V": "velocity",
    "temperature": "temperature",
    "mass": "mass",
    "tau": "time",
    "alpha": "inverse_length",
}

#: header keys that are text by definition (any unknown key is text too)
HEADER_TEXT_KEYS = ("lubricant", "source", "kind")

#: header keys whose value must be > 0 (SI); beta and the thetas must be >= 0
HEADER_POSITIVE = frozenset({"load", "k", "V", "temperature", "mass", "tau", "alpha"})
HEADER_NONNEGATIVE = frozenset({"beta", "theta_M", "theta_m"})


@dataclass(frozen=True)
class ColumnSpec:
    """One column a data file may hold.

    Attributes
    ----------
    name : str
        Canonical name (as in the file; matched case-insensitively).
    quantity : str or None
        Key of :data:`calib.units.SI_UNITS`, or ``None`` for a text column.
    check : str
        ``"positive"`` (> 0), ``"nonnegative"`` (>= 0), ``"finite"`` or ``"text"``.
    """

    name: str
    quantity: str | None
    check: str

    @property
    def is_text(self) -> bool:
        return self.quantity is None


#: every column name calib knows (canonical spelling)
COLUMNS = {
    c.name: c
    for c in (
        ColumnSpec("k", "stiffness", "positive"),
        ColumnSpec("Vc", "velocity", "positive"),
        ColumnSpec("Vc_err", "velocity", "positive"),
        ColumnSpec("direction", None, "text"),
        ColumnSpec("lubricant", None, "text"),
        ColumnSpec("temperature", "temperature", "positive"),
        ColumnSpec("stop_time", "time", "positive"),
        ColumnSpec("spike", "force", "nonnegative"),
        ColumnSpec("spike_err", "force", "positive"),
        ColumnSpec("t", "time", "finite"),
        ColumnSpec("F", "force", "finite"),
        # V is the sliding velocity of a stop-start row (> 0) or the drive velocity of
        # a trace (>= 0: the drive stops in a stop-start run); the loader adjusts
        ColumnSpec("V", "velocity", "positive"),
    )
}

#: case-insensitive lookup of a column name -> canonical name
COLUMN_ALIASES = {name.lower(): name for name in COLUMNS}

#: per kind: required columns, optional columns, header keys that may stand in for a column
REQUIRED = {
    "vc_table": ("k", "Vc"),
    "stop_start": ("stop_time", "spike"),
    "trace": ("t", "F", "V"),
}
OPTIONAL = {
    "vc_table": ("Vc_err", "direction", "lubricant", "temperature"),
    "stop_start": ("spike_err", "k", "V", "lubricant", "temperature"),
    "trace": (),
}
#: per kind: header keys needed (as a column or in the header, for stop_start; in the
#: header, for trace)
FROM_HEADER = {
    "vc_table": (),
    "stop_start": ("k", "V"),
    "trace": ("k",),
}

#: values of the direction column: the sweep in which V_c was found
DIRECTIONS = ("up", "down")

#: errors columns and the column they belong to
ERROR_COLUMNS = {"Vc_err": "Vc", "spike_err": "spike"}


def guess_kind(columns: list[str]) -> str | None:
    """The kind a set of canonical column names belongs to, or ``None``."""
    names = set(columns)
    if names & {"Vc", "Vc_err", "direction"}:
        return "vc_table"
    if names & {"stop_time", "spike", "spike_err"}:
        return "stop_start"
    if names & {"t", "F"}:
        return "trace"
    if "k" in names:  # a table of stiffnesses that lacks its V_c column
        return "vc_table"
    return None
