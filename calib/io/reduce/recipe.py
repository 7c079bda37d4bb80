"""The typed model of a reduction: where each part was written, the steps, the tables.

A recipe is a list of steps applied in order to a table of columns: the channels of a
raw file as :func:`calib.io.raw.read_raw` reads them. A column is named by its number
(``int``: the channel's :attr:`calib.io.raw.RawChannel.number`, so an xlook file's slot s
is column s + 1, as xlook numbers them; a text table's columns are 1, 2, ... from the
left) or by its current name (``str``,
compared case-insensitively). Rows are numbered from 0, as xlook numbers them; a row
range ``(first, last)`` includes both ends and ``last = -1`` means the last row.

Every step keeps the :class:`Loc` it was written at, so that a problem found while
parsing or applying it names the file, line and column.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from calib.io.raw import RawChannel, RawTable

#: a column: its number or its (current) name
Ref = int | str


@dataclass(frozen=True)
class Loc:
    """Where something was written: ``path:line:column`` (1-based, as an editor shows)."""

    path: str
    line: int
    column: int = 1

    def __str__(self) -> str:
        return f"{self.path}:{self.line}:{self.column}"


# -- expressions (parsed by calib.io.reduce.expr; nothing is ever evaluated by Python) ---


@dataclass(frozen=True)
class Num:
    value: float
    loc: Loc


@dataclass(frozen=True)
class Col:
    ref: Ref
    loc: Loc


@dataclass(frozen=True)
class Neg:
    operand: Expr
    loc: Loc


@dataclass(frozen=True)
class BinOp:
    op: str  # + - * / < <= > >=
    left: Expr
    right: Expr
    loc: Loc


@dataclass(frozen=True)
class Call:
    function: str  # one of calib.io.reduce.expr.FUNCTIONS
    argument: Expr
    loc: Loc


Expr = Num | Col | Neg | BinOp | Call


# -- steps ------------------------------------------------------------------------------


@dataclass(frozen=True)
class Math:
    """``out = expr`` on every row, or on ``rows`` only (xlook ``math``, ``math_int``).

    A new column takes 0 outside ``rows`` (xlook's fresh columns are zero-filled).
    ``name``/``unit`` of None keep the output column's name and unit (a new column
    takes the first column of ``expr``'s unit, or none).
    """

    out: Ref
    expr: Expr
    loc: Loc
    rows: tuple[int, int] | None = None
    name: str | None = None
    unit: str | None = None


@dataclass(frozen=True)
class Scale:
    """``out = column * factor`` in a new unit (a raw channel to a physical unit)."""

    column: Ref
    factor: float
    unit: str
    loc: Loc
    out: Ref | None = None
    name: str | None = None


@dataclass(frozen=True)
class RunningSum:
    """``out[i] = column[i] + out[i-1]`` from row 1 (xlook ``summation``).

    Row 0 keeps the output column's row 0: the input's own value when ``out`` is the
    input column (time from a sample-period channel), or ``start``.
    """

    column: Ref
    out: Ref
    loc: Loc
    name: str | None = None
    unit: str | None = None
    start: float | None = None


@dataclass(frozen=True)
class Zero:
    """Subtract the value at ``row`` from the whole column (xlook ``zero``)."""

    column: Ref
    row: int
    loc: Loc


@dataclass(frozen=True)
class RemoveOffset:
    """Remove the jump between ``first`` and ``last`` (xlook ``offset_int``).

    Every row from ``last`` on is shifted by ``x[first] - x[last]``; with ``fill`` the
    rows ``first .. last-1`` are set to ``x[first]``.
    """

    column: Ref
    first: int
    last: int
    loc: Loc
    fill: bool = True


@dataclass(frozen=True)
class DeleteRows:
    """Delete the rows ``first .. last`` (both kept inclusive; xlook ``r_row``), or the
    rows where ``where`` holds."""

    loc: Loc
    rows: tuple[int, int] | None = None
    where: Expr | None = None


@dataclass(frozen=True)
class DeleteColumn:
    """Remove a column (xlook ``r_col``); the other columns keep their numbers."""

    column: Ref
    loc: Loc


@dataclass(frozen=True)
class ElasticCorrection:
    """``out = disp - (shear - shear[first]) / stiffness`` over ``rows`` (xlook ``ec``).

    ``stiffness`` is in the columns' own units (shear unit per displacement unit) when
    ``stiffness_unit`` is None, else a quantity converted to them.
    """

    disp: Ref
    shear: Ref
    out: Ref
    stiffness: float
    loc: Loc
    rows: tuple[int, int] = (0, -1)
    stiffness_unit: str | None = None
    name: str | None = None
    unit: str | None = None


@dataclass(frozen=True)
class Decimate:
    """Keep every ``every``-th row (of ``rows`` only, when given; the others stay)."""

    every: int
    loc: Loc
    rows: tuple[int, int] | None = None


@dataclass(frozen=True)
class Rename:
    """Give a column a name and, optionally, a unit (xlook ``name``)."""

    column: Ref
    loc: Loc
    name: str | None = None
    unit: str | None = None


Step = (
    Math
    | Scale
    | RunningSum
    | Zero
    | RemoveOffset
    | DeleteRows
    | DeleteColumn
    | ElasticCorrection
    | Decimate
    | Rename
)


@dataclass(frozen=True)
class Recipe:
    """A parsed reduction.

    Attributes
    ----------
    steps : tuple of Step
    source : str
        The recipe file (``"<inline>"`` for one written in a pipeline).
    text : str
        The recipe exactly as written (it goes into the provenance).
    format : str
        ``"toml"`` or ``"xlook"`` (an xlook reduction script).
    notes : tuple of str
        What was read but not applied (xlook commands calib does not apply), each with
        its line.
    fields : dict
        calib field -> output column name, where the recipe says which column is which
        (otherwise the output columns are recognised by their names).
    precision : str
        ``"float64"`` (calib's default) or ``"float32"`` (xlook's arithmetic).
    """

    steps: tuple[Step, ...]
    source: str
    text: str
    format: str
    notes: tuple[str, ...] = ()
    fields: dict[str, str] = field(default_factory=dict)
    #: "float64", or "float32" to compute as xlook does (its numbers, its rounding)
    precision: str = "float64"

    @property
    def sha256(self) -> str:
        import hashlib

        return hashlib.sha256(self.text.encode("utf-8")).hexdigest()


# -- tables -----------------------------------------------------------------------------


@dataclass(frozen=True)
class ReducedTable:
    """What a recipe made of a raw table (:class:`calib.io.raw.RawTable`, as
    :func:`calib.io.raw.read_raw` reads it): the output columns in number order, each a
    :class:`calib.io.raw.RawChannel` (its ``number`` is its column number in the
    recipe), notes, per row the 0-based row of the raw table it came from (``raw_rows``;
    None when not known), and the 0-based raw rows left out after the recipe (``left_out``:
    a field not finite there, :func:`calib.io.reduce.record.finite_table`)."""

    raw: RawTable
    recipe: Recipe
    columns: tuple[RawChannel, ...]
    n_rows: int
    notes: tuple[str, ...] = ()
    raw_rows: np.ndarray | None = None
    left_out: tuple[int, ...] = ()
