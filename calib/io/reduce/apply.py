"""Apply a recipe to a raw table, step by step, in float64 (or, with the recipe's
``precision = "float32"``, in float32 as xlook computes: every value, constant and
intermediate result rounded to float32, running sums and the elastic correction
accumulated row by row in xlook's order, to reproduce a lab's xlook numbers).

What each step does is documented on its class in :mod:`calib.io.reduce.recipe` and, for
the xlook commands, in :mod:`calib.io.reduce.xlook_script`. Problems (a column that does
not exist, a row out of range) are collected for every step, each naming the file, line
and column of the step, and raised together as one :class:`calib.errors.InputError`.
"""

from __future__ import annotations

import numpy as np

from calib.errors import DataError, InputError
from calib.io.raw import RawChannel, RawTable
from calib.io.reduce.expr import evaluate
from calib.io.reduce.recipe import (
    Call,
    Col,
    Decimate,
    DeleteColumn,
    DeleteRows,
    ElasticCorrection,
    Loc,
    Math,
    Neg,
    Num,
    Recipe,
    ReducedTable,
    Ref,
    RemoveOffset,
    Rename,
    RunningSum,
    Scale,
    Zero,
)

#: at most this many problems are listed
MAX_PROBLEMS = 20


class StepError(Exception):
    def __init__(self, loc: Loc, message: str):
        super().__init__(f"{loc}: {message}")


def _label(ref: Ref) -> str:
    return f"column {ref}" if isinstance(ref, int) else f"column {ref!r}"


def raw_columns(raw: RawTable) -> tuple[dict[int, RawChannel], list[str]]:
    """The channels a recipe works on, by column number, and notes on those left out.

    A column's number is its channel's :attr:`calib.io.raw.RawChannel.number`: an xlook
    file's header slot + 1 (xlook's numbering, so a channel after an unused slot keeps
    its number), a text table's position from the left. A column of words is not a
    column of the reduction (noted).

    Raises
    ------
    DataError
        When the raw file has faults (a word in a number column, a row with too few or
        too many cells) or channels of different lengths: the recipe's row numbers
        count the file's rows, so none may be left out or padded before it runs.
    """
    problems = list(raw.faults)
    problems += [
        f"{c.label} holds {c.n_values} values, the others {raw.n_rows}: a recipe needs "
        "channels of one length (its row numbers are the file's rows)"
        for c in raw.channels
        if c.n_values is not None
    ]
    if problems:
        raise DataError(raw.source, problems)
    numeric = {c.number: c for c in raw.channels if c.is_numeric}
    notes = [
        f"{c.label} holds text: not a column of the reduction"
        for c in raw.channels
        if not c.is_numeric
    ]
    return numeric, notes + [f"raw file: {w}" for w in raw.warnings]


class _Column:
    """A column being reduced (changed in place by the steps; the result is a
    :class:`calib.io.raw.RawChannel`)."""

    def __init__(self, name: str, unit: str, values: np.ndarray):
        self.name, self.unit, self.values = name, unit, values


class Table:
    """The columns being reduced: number -> column, all of one length."""

    def __init__(self, columns: dict[int, RawChannel], n: int, dtype=np.float64):
        self.dtype = np.dtype(dtype)
        self.columns = {
            k: _Column(c.name, c.unit, np.array(c.values, dtype=self.dtype))
            for k, c in columns.items()
        }
        self.n = n
        #: per row, its 0-based row in the raw table (rows are deleted, never made)
        self.origin = np.arange(n)

    def find(self, ref: Ref) -> int | None:
        if isinstance(ref, int):
            return ref if ref in self.columns else None
        wanted = ref.strip().lower()
        for number, c in self.columns.items():
            if c.name.lower() == wanted:
                return number
        return None

    def get(self, ref: Ref, loc: Loc) -> _Column:
        number = self.find(ref)
        if number is None:
            listing = ", ".join(f"{k} {c.name!r}" for k, c in self.columns.items())
            raise StepError(loc, f"no {_label(ref)} (the columns now: {listing or 'none'})")
        return self.columns[number]

    def output(self, ref: Ref, like: _Column | None, name: str | None, unit: str | None) -> _Column:
        """The column ``ref`` to write (created, zero-filled, when it does not exist)."""
        number = self.find(ref)
        if number is None:
            number = ref if isinstance(ref, int) else max(self.columns, default=0) + 1
            default_name = ref if isinstance(ref, str) else f"col{ref}"
            self.columns[number] = _Column(
                default_name, like.unit if like is not None else "", np.zeros(self.n, self.dtype)
            )
        column = self.columns[number]
        if name is not None:
            column.name = name
        if unit is not None:
            column.unit = unit
        return column

    def rows(self, rows: tuple[int, int] | None, loc: Loc, *, clip: bool = False) -> slice:
        """The slice of an inclusive row range (``last = -1``: the last row)."""
        if rows is None:
            return slice(0, self.n)
        first, last = rows
        if last == -1 or (clip and last >= self.n):
            last = self.n - 1
        if first < 0:
            raise StepError(loc, f"rows {first}..{last}: the first row cannot be below 0")
        if last >= self.n:
            raise StepError(loc, f"rows {first}..{last}: the table has rows 0..{self.n - 1}")
        if last < first:
            raise StepError(loc, f"rows {first}..{last}: the last row is before the first")
        return slice(first, last + 1)

    def row(self, row: int, loc: Loc) -> int:
        if not 0 <= row < self.n:
            raise StepError(loc, f"row {row}: the table has rows 0..{self.n - 1}")
        return row

    def settle(self) -> None:
        """Every column in the table's precision (after a step)."""
        for c in self.columns.values():
            if c.values.dtype != self.dtype:
                c.values = c.values.astype(self.dtype)

    def keep(self, mask: np.ndarray) -> None:
        for c in self.columns.values():
            c.values = c.values[mask]
        self.origin = self.origin[mask]
        self.n = int(mask.sum())


def _values(table: Table, node: Col) -> np.ndarray:
    return table.get(node.ref, node.loc).values


def _unit_of(node, table: Table) -> str | None:
    """The unit of an expression, as text (None for a plain number): A/A is a pure
    number, A*B and A/B are written out, a sum takes its first operand's unit."""
    if isinstance(node, Num):
        return None
    if isinstance(node, Col):
        return table.get(node.ref, node.loc).unit
    if isinstance(node, Neg):
        return _unit_of(node.operand, table)
    if isinstance(node, Call):
        return _unit_of(node.argument, table) if node.function == "abs" else ""
    a, b = _unit_of(node.left, table), _unit_of(node.right, table)
    if node.op in ("+", "-"):
        return a if a is not None else b
    if a is None or b is None:
        return a if b is None else (b if node.op == "*" else f"1/{b}")
    if node.op == "*":
        return a or b if not (a and b) else f"{a}*{b}"
    return "" if a == b else (f"{a}/{b}" if b else a)


def _math(table: Table, step: Math) -> None:
    value = evaluate(step.expr, lambda node: _values(table, node))
    where = table.rows(step.rows, step.loc)
    unit = step.unit
    if unit is None and table.find(step.out) is None:
        unit = _unit_of(step.expr, table) or ""
    out = table.output(step.out, None, step.name, unit)
    out.values = out.values.copy()
    out.values[where] = np.broadcast_to(value, (table.n,))[where]


def _scale(table: Table, step: Scale) -> None:
    source = table.get(step.column, step.loc)
    values = source.values * step.factor
    out = table.output(step.column if step.out is None else step.out, source, step.name, step.unit)
    out.values = values


def _running_sum(table: Table, step: RunningSum) -> None:
    source = table.get(step.column, step.loc)
    x = source.values
    out = table.output(step.out, source, step.name, step.unit)
    first = out.values[0] if table.n else 0.0
    if step.start is not None:
        first = step.start
    if table.n:
        # xlook's order: out[i] = x[i] + out[i-1], one row after the other
        terms = np.concatenate([np.asarray([first], dtype=table.dtype), x[1:]])
        out.values = np.cumsum(terms, dtype=table.dtype)


def _zero(table: Table, step: Zero) -> None:
    c = table.get(step.column, step.loc)
    c.values = c.values - c.values[table.row(step.row, step.loc)]


def _remove_offset(table: Table, step: RemoveOffset) -> None:
    c = table.get(step.column, step.loc)
    first, last = table.row(step.first, step.loc), table.row(step.last, step.loc)
    x = c.values.copy()
    jump = x[last] - x[first]
    if step.fill and last > first:
        x[first:last] = x[first]
    x[last:] -= jump
    c.values = x


def _delete_rows(table: Table, step: DeleteRows) -> None:
    mask = np.ones(table.n, dtype=bool)
    if step.rows is not None:
        mask[table.rows(step.rows, step.loc, clip=True)] = False
    if step.where is not None:
        hit = np.broadcast_to(evaluate(step.where, lambda node: _values(table, node)), (table.n,))
        mask &= ~hit.astype(bool)
    table.keep(mask)


def _delete_column(table: Table, step: DeleteColumn) -> None:
    table.get(step.column, step.loc)
    del table.columns[table.find(step.column)]


def _elastic(table: Table, step: ElasticCorrection) -> None:
    disp, shear = table.get(step.disp, step.loc), table.get(step.shear, step.loc)
    k = step.stiffness
    if step.stiffness_unit is not None:
        k = _stiffness_in_columns(step, disp, shear)
    if not (np.isfinite(k) and k != 0):
        raise StepError(step.loc, f"stiffness {step.stiffness!r}: must be a non-zero number")
    where = table.rows(step.rows, step.loc)
    d, s = disp.values[where], shear.values[where]
    if table.dtype == np.float32:
        corrected = _elastic_float32(d, s, np.float32(k))
    else:
        corrected = d - (s - s[0]) / k
    out = table.output(step.out, disp, step.name, step.unit)
    out.values = out.values.copy()
    out.values[where] = corrected


def _elastic_float32(d: np.ndarray, s: np.ndarray, k: np.float32) -> np.ndarray:
    """xlook's elastic_corr recurrence, in float32 and its order of operations."""
    out = np.empty(d.size, dtype=np.float32)
    if d.size:
        out[0] = d[0]
    prev = out[0] if d.size else np.float32(0)
    for i in range(1, d.size):
        prev = (prev + (d[i] - d[i - 1])) - (s[i] - s[i - 1]) / k
        out[i] = prev
    return out


def _stiffness_in_columns(step: ElasticCorrection, disp: _Column, shear: _Column) -> float:
    from calib.units import unit_factor

    try:
        d_scale = unit_factor(disp.unit, "length")[0]
        s_scale = unit_factor(shear.unit, "pressure")[0]
        k_scale = unit_factor(step.stiffness_unit, "pressure_per_length")[0]
    except InputError as exc:
        raise StepError(
            step.loc,
            f"the stiffness {step.stiffness:g} {step.stiffness_unit} needs the displacement "
            f"in a length unit and the shear stress in a pressure unit (they are in "
            f"{disp.unit!r} and {shear.unit!r}): {exc}",
        ) from None
    return step.stiffness * k_scale * d_scale / s_scale


def _decimate(table: Table, step: Decimate) -> None:
    if step.every < 1:
        raise StepError(step.loc, f"every = {step.every}: must be a whole number >= 1")
    where = table.rows(step.rows, step.loc)
    mask = np.ones(table.n, dtype=bool)
    inside = np.arange(where.start, where.stop)
    mask[inside[(inside - where.start) % step.every != 0]] = False
    table.keep(mask)


def _rename(table: Table, step: Rename) -> None:
    c = table.get(step.column, step.loc)
    if step.name is not None:
        c.name = step.name
    if step.unit is not None:
        c.unit = step.unit


_APPLY = {
    Math: _math,
    Scale: _scale,
    RunningSum: _running_sum,
    Zero: _zero,
    RemoveOffset: _remove_offset,
    DeleteRows: _delete_rows,
    DeleteColumn: _delete_column,
    ElasticCorrection: _elastic,
    Decimate: _decimate,
    Rename: _rename,
}


def apply_recipe(raw: RawTable, recipe: Recipe) -> ReducedTable:
    """The table ``recipe`` makes of ``raw`` (:func:`calib.io.raw.read_raw`), its columns
    numbered as in :func:`raw_columns`.

    Raises
    ------
    InputError
        Listing every step that could not be applied, each with its file, line and
        column (a step that fails is skipped; the others still run).
    DataError
        A raw file with faults or channels of different lengths (:func:`raw_columns`).
    """
    columns, raw_notes = raw_columns(raw)
    dtype = np.float32 if recipe.precision == "float32" else np.float64
    table = Table(columns, raw.n_rows, dtype)
    problems: list[str] = []
    for step in recipe.steps:
        try:
            _APPLY[type(step)](table, step)
            table.settle()
        except StepError as exc:
            problems.append(str(exc))
        except InputError as exc:
            problems.append(f"{step.loc}: {exc}")
    if problems:
        shown = problems[:MAX_PROBLEMS]
        if len(problems) > MAX_PROBLEMS:
            shown.append(f"... and {len(problems) - MAX_PROBLEMS} more")
        raise InputError(
            f"{recipe.source}: the recipe cannot be applied to {raw.source}:\n"
            + "\n".join(f"  - {p}" for p in shown)
        )
    out = tuple(
        RawChannel(k, c.name, c.unit, _readonly(c.values)) for k, c in sorted(table.columns.items())
    )
    notes = (*recipe.notes, *raw_notes)
    return ReducedTable(raw, recipe, out, table.n, notes, _readonly_index(table.origin))


def _readonly(x: np.ndarray) -> np.ndarray:
    x = np.array(x, dtype=np.float64)
    x.setflags(write=False)
    return x


def _readonly_index(x: np.ndarray) -> np.ndarray:
    x = np.array(x, dtype=np.int64)
    x.setflags(write=False)
    return x
