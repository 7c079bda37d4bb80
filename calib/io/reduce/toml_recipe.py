"""calib's own recipe format: TOML, one ``[[step]]`` table per step, applied in order.

::

    [fields]                      # optional: which output column is which field
    t = "Time"
    disp = "LP_disp"

    [[step]]
    op = "scale"                  # a raw channel to a unit: one count is 0.076472 um
    column = "#2"                 # a column by number (#2 or 2) or by its name
    by = "0.076472 um"
    name = "LP_disp"

    [[step]]
    op = "math"
    out = "mu"
    expr = "Shear_stress / Nor_stress"   # calib.io.reduce.expr: columns, numbers, + - * /

Operations (rows are numbered from 0; ``rows = [first, last]`` includes both, and
``last = -1`` is the last row):

``math``: ``out``, ``expr``, optional ``rows``, ``name``, ``unit``.
``scale``: ``column``, ``by`` (``"0.076472 um"``, or a number with ``unit``), optional
``out``, ``name``.
``running_sum``: ``column``, ``out``, optional ``name``, ``unit``, ``start`` (the first
row; default the input's first value): time from a sample-period channel.
``zero``: ``column``, ``row``. ``remove_offset``: ``column``, ``rows = [r1, r2]``,
optional ``fill`` (default true): a transducer reset, as xlook's ``offset_int``.
``set``: ``column``, ``rows``, ``value``. ``delete_rows``: ``rows`` and/or ``where``
(a condition, e.g. ``"Nor_stress < 1"``). ``delete_column``: ``column``.
``elastic_correction``: ``disp``, ``shear``, ``out``, ``stiffness`` (``"0.1 MPa/um"``,
or a number in the columns' units), optional ``rows``, ``name``, ``unit``.
``decimate``: ``every``, optional ``rows``. ``rename``: ``column``, ``name``, ``unit``.
"""

from __future__ import annotations

import re
import tomllib

from calib.errors import InputError
from calib.io.reduce.expr import parse_expression
from calib.io.reduce.recipe import (
    Decimate,
    DeleteColumn,
    DeleteRows,
    ElasticCorrection,
    Loc,
    Math,
    Num,
    Recipe,
    RemoveOffset,
    Rename,
    RunningSum,
    Scale,
    Zero,
)

#: op -> (required keys, optional keys)
OPS = {
    "math": (("out", "expr"), ("rows", "name", "unit")),
    "scale": (("column", "by"), ("unit", "out", "name")),
    "running_sum": (("column", "out"), ("name", "unit", "start")),
    "zero": (("column", "row"), ()),
    "remove_offset": (("column", "rows"), ("fill",)),
    "set": (("column", "rows", "value"), ()),
    "delete_rows": ((), ("rows", "where")),
    "delete_column": (("column",), ()),
    "elastic_correction": (("disp", "shear", "out", "stiffness"), ("rows", "name", "unit")),
    "decimate": (("every",), ("rows",)),
    "rename": (("column",), ("name", "unit")),
}
#: xlook's names for the same operations
ALIASES = {
    "summation": "running_sum",
    "offset_int": "remove_offset",
    "ec": "elastic_correction",
    "r_row": "delete_rows",
    "r_col": "delete_column",
    "name": "rename",
}
FIELD_KEYS = ("t", "disp", "vel", "mu", "tau", "sigma_n", "thickness")
_NUMBER_UNIT_RE = re.compile(r"\s*([+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?)\s*(.*?)\s*")
_HEADER_RE = re.compile(r"\s*\[")
_STEP_RE = re.compile(r"\s*\[\[\s*step\s*\]\]")


class _Where:
    """Finds the line and column of each step and key in the TOML text."""

    def __init__(self, text: str, path: str):
        self.lines, self.path = text.splitlines(), path
        self.steps = [i for i, line in enumerate(self.lines) if _STEP_RE.match(line)]

    def step(self, i: int) -> Loc:
        if i < len(self.steps):
            line = self.lines[self.steps[i]]
            return Loc(self.path, self.steps[i] + 1, len(line) - len(line.lstrip()) + 1)
        return Loc(self.path, 1)

    def key(self, i: int, key: str, *, inside: bool = False, name: bool = False) -> Loc:
        """Where the value of ``key`` of step ``i`` starts (``inside``: after its quote;
        ``name``: where the key itself starts)."""
        if i >= len(self.steps):
            return Loc(self.path, 1)
        pattern = re.compile(rf"\s*{re.escape(key)}\s*=\s*")
        for j in range(self.steps[i] + 1, len(self.lines)):
            if _HEADER_RE.match(self.lines[j]):
                break
            m = pattern.match(self.lines[j])
            if m and name:
                return Loc(self.path, j + 1, len(m.group(0)) - len(m.group(0).lstrip()) + 1)
            if m:
                quote = inside and self.lines[j][m.end() : m.end() + 1] in ("'", '"')
                return Loc(self.path, j + 1, m.end() + 1 + (1 if quote else 0))
        return self.step(i)


def _ref(value, loc: Loc, key: str):
    if isinstance(value, bool) or not isinstance(value, int | str):
        raise InputError(f"{loc}: {key} = {value!r}: expected a column name, '#N' or a number")
    if isinstance(value, str):
        m = re.fullmatch(r"\s*#\s*(\d+)\s*", value)
        if m:
            return int(m.group(1))
        if not value.strip():
            raise InputError(f"{loc}: {key} is empty")
        return value.strip()
    return value


def _rows(value, loc: Loc) -> tuple[int, int]:
    ok = (
        isinstance(value, list)
        and len(value) == 2
        and all(isinstance(v, int) and not isinstance(v, bool) for v in value)
    )
    if not ok:
        raise InputError(f"{loc}: rows = {value!r}: expected [first, last], whole numbers")
    return value[0], value[1]


def _number(value, loc: Loc, key: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise InputError(f"{loc}: {key} = {value!r}: expected a number")
    return float(value)


def _text(value, loc: Loc, key: str) -> str:
    if not isinstance(value, str) or not value.strip():
        raise InputError(f"{loc}: {key} = {value!r}: expected a non-empty string")
    return value.strip()


def _number_and_unit(value, unit, loc: Loc, key: str) -> tuple[float, str | None]:
    """``"0.1 MPa/um"`` -> (0.1, "MPa/um"); a number -> (number, ``unit``)."""
    if isinstance(value, str):
        m = _NUMBER_UNIT_RE.fullmatch(value)
        if m is None:
            raise InputError(
                f"{loc}: {key} = {value!r}: expected a number and a unit, e.g. '0.076472 um'"
            )
        return float(m.group(1)), (m.group(2) or unit)
    return _number(value, loc, key), unit


def _build(op: str, s: dict, i: int, where: _Where):
    loc = where.step(i)

    def at(key, inside=False):
        return where.key(i, key, inside=inside)

    def opt(key, conv):
        return conv(s[key], at(key), key) if key in s else None

    rows = _rows(s["rows"], at("rows")) if "rows" in s else None
    name, unit = opt("name", _text), opt("unit", _text)
    if op == "math":
        expr = parse_expression(_text(s["expr"], at("expr"), "expr"), at("expr", True))
        return Math(_ref(s["out"], at("out"), "out"), expr, loc, rows, name, unit)
    if op == "scale":
        factor, by_unit = _number_and_unit(s["by"], unit, at("by"), "by")
        if by_unit is None:
            raise InputError(f"{at('by')}: by = {s['by']!r}: give the unit too, e.g. '0.076472 um'")
        out = _ref(s["out"], at("out"), "out") if "out" in s else None
        return Scale(_ref(s["column"], at("column"), "column"), factor, by_unit, loc, out, name)
    column = _ref(s["column"], at("column"), "column") if "column" in s else None
    if op == "running_sum":
        start = opt("start", _number)
        return RunningSum(column, _ref(s["out"], at("out"), "out"), loc, name, unit, start)
    if op == "zero":
        row = s["row"]
        if isinstance(row, bool) or not isinstance(row, int):
            raise InputError(f"{at('row')}: row = {row!r}: expected a whole number (from 0)")
        return Zero(column, row, loc)
    if op == "remove_offset":
        fill = s.get("fill", True)
        if not isinstance(fill, bool):
            raise InputError(f"{at('fill')}: fill = {fill!r}: expected true or false")
        return RemoveOffset(column, rows[0], rows[1], loc, fill)
    if op == "set":
        value = Num(_number(s["value"], at("value"), "value"), at("value"))
        return Math(column, value, loc, rows)
    if op == "delete_rows":
        cond = None
        if "where" in s:
            cond = parse_expression(
                _text(s["where"], at("where"), "where"), at("where", True), condition=True
            )
        if rows is None and cond is None:
            raise InputError(f"{loc}: delete_rows needs rows = [first, last] or where = '...'")
        return DeleteRows(loc, rows, cond)
    if op == "delete_column":
        return DeleteColumn(column, loc)
    if op == "elastic_correction":
        k, k_unit = _number_and_unit(s["stiffness"], None, at("stiffness"), "stiffness")
        refs = [_ref(s[key], at(key), key) for key in ("disp", "shear", "out")]
        return ElasticCorrection(*refs, k, loc, rows or (0, -1), k_unit, name, unit)
    if op == "decimate":
        every = s["every"]
        if isinstance(every, bool) or not isinstance(every, int) or every < 1:
            raise InputError(f"{at('every')}: every = {every!r}: expected a whole number >= 1")
        return Decimate(every, loc, rows)
    return Rename(column, loc, name, unit)


def _step(s, i: int, where: _Where, problems: list[str]):
    from calib.io.formats import suggest

    loc = where.step(i)
    if not isinstance(s, dict):
        problems.append(f"{loc}: a step is a table ([[step]]), got {s!r}")
        return None
    op = s.get("op")
    op = ALIASES.get(op, op)
    if op not in OPS:
        hint = suggest(str(op), list(OPS)) if isinstance(op, str) else None
        problems.append(
            f"{where.key(i, 'op')}: op = {s.get('op')!r}: expected one of {', '.join(OPS)}"
            + (f" (did you mean {hint!r}?)" if hint else "")
        )
        return None
    required, optional = OPS[op]
    missing = [k for k in required if k not in s]
    unknown = [k for k in s if k != "op" and k not in required and k not in optional]
    for key in unknown:
        hint = suggest(key, [*required, *optional])
        problems.append(
            f"{where.key(i, key, name=True)}: {op}: unknown key {key!r}"
            + (f" (did you mean {hint!r}?)" if hint else "")
            + f"; keys: {', '.join([*required, *optional])}"
        )
    if missing:
        problems.append(f"{loc}: {op}: missing {', '.join(missing)}")
    if missing or unknown:
        return None
    try:
        return _build(op, s, i, where)
    except InputError as exc:
        problems.append(str(exc))
        return None


def _fields(doc: dict, path: str, problems: list[str]) -> dict[str, str]:
    from calib.io.columns import mapping_key

    fields = doc.get("fields", {})
    if not isinstance(fields, dict):
        problems.append(f'{path}: [fields] must be a table (t = "Time", disp = "LP_disp")')
        return {}
    out = {}
    for key, value in fields.items():
        field = mapping_key(key)
        if field is None or not isinstance(value, str):
            problems.append(
                f"{path}: [fields] {key} = {value!r}: expected one of {', '.join(FIELD_KEYS)} "
                "= an output column's name"
            )
            continue
        out[field] = value.strip()
    return out


def parse_toml_recipe(text: str, path: str) -> Recipe:
    """The steps of a TOML recipe.

    Raises
    ------
    InputError
        Listing every problem (TOML syntax, unknown operations and keys, bad values,
        expressions that cannot be read), each as ``file:line:column: ...``.
    """
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        m = re.search(r"\(at line (\d+), column (\d+)\)", str(exc))
        where = f"{path}:{m.group(1)}:{m.group(2)}" if m else path
        message = re.sub(r"\s*\(at line \d+, column \d+\)", "", str(exc))
        raise InputError(f"{where}: not valid TOML: {message}") from None
    problems: list[str] = []
    unknown = sorted(set(doc) - {"step", "fields", "precision"})
    if unknown:
        problems.append(
            f"{path}: unknown top-level key(s) {', '.join(unknown)}; a recipe "
            "has [[step]] tables, an optional [fields] table and precision"
        )
    precision = doc.get("precision", "float64")
    if precision not in ("float64", "float32"):
        problems.append(f"{path}: precision = {precision!r}: expected 'float64' or 'float32'")
    raw_steps = doc.get("step", [])
    if not isinstance(raw_steps, list) or not raw_steps:
        problems.append(f"{path}: no steps: write one [[step]] table per step")
        raw_steps = []
    where = _Where(text, path)
    steps = [_step(s, i, where, problems) for i, s in enumerate(raw_steps)]
    fields = _fields(doc, path, problems)
    if problems:
        raise InputError(
            f"{path}: the recipe cannot be read:\n" + "\n".join(f"  - {p}" for p in problems)
        )
    return Recipe(tuple(steps), path, text, "toml", (), fields, precision)
