"""xlook reduction scripts (``*_r`` files), read as data: a fixed set of commands.

xlook (PennStateRockandSedimentMechanics/xlook) runs a script line by line. calib
reads the commands that reduce a record and lists every other line, with its number,
as not applied. Nothing in a script is evaluated. The semantics below were read from
xlook's source: the command parsers in ``cmds1.c`` (``do_math``, ``do_mathint``,
``math_final``, ``do_summation``, ``do_zero``, ``do_offset_int``, ``do_r_row``,
``do_r_row_final``, ``do_r_col``, ``do_ec``, ``do_name``), the array operations in
``array.c`` (``add``/``sub``/``prod``/``mydiv``, ``zero``, ``offset_int``,
``summation``, ``elastic_corr``) and ``look_funcs.c`` (``check_row``, ``name``,
``null_col``).

Columns and rows
    Columns are numbered from 1 (xlook keeps column 0 as a scratch column): the raw
    file's header slot s (0-based) is column s + 1 (``reed`` in ``filtersm.c`` reads the
    slots into columns 1, 2, ...), so an unused ``no_val`` slot keeps its number. Rows
    are numbered from 0. A row
    range ``first last`` includes both ends, and ``last = -1`` means the last row
    (``check_row``). Commas count as spaces (``zero 4,42`` is ``zero 4 42``).
``math C OP V = OUT NAME UNIT``
    ``OUT = C OP V`` on every row, OP one of ``+ - * /``, V a number. With ``:`` instead of
    ``=`` V is a column: ``math 2 / 4 : 6 mu .`` is ``col6 = col2 / col4``. The output
    column takes NAME and UNIT. Tokens need no spaces between them (``math 1*0.1=1 x y``),
    as xlook's ``sscanf`` reads them.
``math_int C OP V = OUT FIRST LAST NAME UNIT``
    The same on the rows FIRST..LAST only; the other rows of OUT are kept (0 in a new
    column).
``summation C OUT NAME UNIT``
    ``OUT[i] = C[i] + OUT[i-1]`` for i >= 1; row 0 of OUT is kept, so ``summation 5 5``
    makes a sample-period column a time column whose first value is the first period.
``zero C ROW``
    Subtracts the value at ROW from every row of C.
``offset_int C ROW1 ROW2 FLAG``
    Removes the jump between ROW1 and ROW2: every row from ROW2 on is shifted by
    ``C[ROW1] - C[ROW2]``; with FLAG ``y`` the rows ROW1..ROW2-1 are set to ``C[ROW1]``.
``r_row FIRST LAST``
    Deletes rows FIRST..LAST of every column (LAST beyond the end stops at the end).
``r_col C``
    Removes column C; the other columns keep their numbers.
``ec DISP SHEAR OUT FIRST LAST K NAME UNIT``
    Elastic correction: ``OUT[FIRST] = DISP[FIRST]`` and
    ``OUT[i] = OUT[i-1] + (DISP[i] - DISP[i-1]) - (SHEAR[i] - SHEAR[i-1]) / K``, i.e.
    ``OUT = DISP - (SHEAR - SHEAR[FIRST]) / K`` over FIRST..LAST, K in the columns' units
    (e.g. MPa per micron).
``name C NAME UNIT``
    Renames column C and sets its unit.
``begin``, ``com_file``, ``end``
    A script runs from ``begin`` to ``end``; lines after ``end`` (notes, fit results) are
    not read. ``read FILE`` names xlook's input: calib reduces the file it is given.
    ``#`` starts a comment line.

Differences from xlook: calib computes in float64 (xlook in float32, so xlook's running
sums of 1e-3 s periods beyond ~10^3 s are rounded to float32's spacing); xlook's
``math`` also writes one row past the end of the column, calib does not.
"""

from __future__ import annotations

import re

from calib.errors import InputError
from calib.io.reduce.recipe import (
    BinOp,
    Col,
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
    Zero,
)

_INT = r"[+-]?\d+"
_FLOAT = r"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?"
_PATTERNS = {
    "d": re.compile(_INT),
    "f": re.compile(_FLOAT),
    "c": re.compile(r"\S"),
    "s": re.compile(r"\S+"),
}
_WHAT = {"d": "a whole number", "f": "a number", "c": "a character", "s": "a word"}

#: the arguments of each command calib applies, as xlook's sscanf formats (after the name)
FORMATS = {
    "math": "dcfcdss",
    "math_int": "dcfcdddss",
    "summation": "ddss",
    "zero": "dd",
    "offset_int": "ddds",
    "r_row": "dd",
    "r_col": "d",
    "ec": "dddddfss",
    "name": "dss",
}
#: how each command's arguments read, for messages
USAGE = {
    "math": "math COL OP VALUE = OUT NAME UNIT (or ': COLUMN' for '= VALUE')",
    "math_int": "math_int COL OP VALUE = OUT FIRST LAST NAME UNIT",
    "summation": "summation COL OUT NAME UNIT",
    "zero": "zero COL ROW",
    "offset_int": "offset_int COL ROW1 ROW2 y|n",
    "r_row": "r_row FIRST LAST",
    "r_col": "r_col COL",
    "ec": "ec DISP SHEAR OUT FIRST LAST K NAME UNIT",
    "name": "name COL NAME UNIT",
}
#: script structure: read, not applied, not listed
_STRUCTURE = frozenset({"begin", "com_file"})
#: xlook commands (cmds1.c) that change or add columns, which calib does not apply: the
#: columns they write differ from xlook's (plotting, fitting and the rest change nothing)
DATA_COMMANDS = frozenset(
    [
        "r_spike",
        "decimat",
        "decimat_r",
        "smooth",
        "median_smooth",
        "positive",
        "compress",
        "sort",
        "r_mean",
        "z_min",
        "z_max",
        "deriv",
        "ras",
        "strain",
        "cs",
        "rgt",
        "cgt",
        "vc",
        "r_trend",
        "r_trend_o",
        "interpolate",
        "interpolate_r",
        "offset",
        "exp",
        "ln",
        "log",
        "power",
        "col_power",
        "recip",
        "trig",
        "curv",
        "peak",
        "slope",
        "pdf",
        "pdfauto",
        "polyfit",
        "polyfit_i",
        "mem",
        "r_row_col",
        "zero_all",
        "normal",
        "chisqr",
        "scchisqr",
        "genexp",
        "gensin",
        "Poly4",
        "Power1",
        "Power2",
        "ExpLin",
        "rclow",
        "rcph",
    ]
)


def _scan(text: str, start: int, fmt: str, loc: Loc, command: str):
    """Values of ``text[start:]`` read like ``sscanf`` with conversions ``fmt``, each
    with its 1-based column."""
    out, pos = [], start
    for conv in fmt:
        while pos < len(text) and text[pos].isspace():
            pos += 1
        m = _PATTERNS[conv].match(text, pos)
        if m is None:
            where = Loc(loc.path, loc.line, pos + 1)
            got = text[pos:].split()[0] if text[pos:].split() else "the end of the line"
            raise InputError(
                f"{where}: {command}: expected {_WHAT[conv]}, got {got!r} (usage: {USAGE[command]})"
            )
        value = m.group(0)
        value = int(value) if conv == "d" else float(value) if conv == "f" else value
        out.append((value, Loc(loc.path, loc.line, pos + 1)))
        pos = m.end()
    return out


def _column(value: int, loc: Loc) -> int:
    if value < 0:
        raise InputError(f"{loc}: column {value}: columns are numbered from 1")
    return value


def _math(command: str, args, loc: Loc):
    (col, cl), (op, ol), (val, vl), (kind, kl), (out, outl) = args[:5]
    if op not in "+-*/":
        raise InputError(f"{ol}: {command}: operation {op!r}; expected +, -, * or /")
    if kind == "=":
        right = Num(val, vl)
    elif kind == ":":
        if val != int(val):
            raise InputError(f"{vl}: {command}: after ':' comes a column number, got {val!r}")
        right = Col(_column(int(val), vl), vl)
    else:
        raise InputError(
            f"{kl}: {command}: {kind!r}; expected '=' (then a number) or ':' (then a column)"
        )
    expr = BinOp(op, Col(_column(col, cl), cl), right, ol)
    rows = None
    rest = args[5:]
    if command == "math_int":
        rows = (rest[0][0], rest[1][0])
        rest = rest[2:]
    return Math(_column(out, outl), expr, loc, rows=rows, name=rest[0][0], unit=rest[1][0])


def _step(command: str, args, loc: Loc):
    v = [a[0] for a in args]
    locs = [a[1] for a in args]
    if command in ("math", "math_int"):
        return _math(command, args, loc)
    if command == "summation":
        return RunningSum(_column(v[0], locs[0]), _column(v[1], locs[1]), loc, v[2], v[3])
    if command == "zero":
        return Zero(_column(v[0], locs[0]), v[1], loc)
    if command == "offset_int":
        return RemoveOffset(_column(v[0], locs[0]), v[1], v[2], loc, fill=v[3][:1] == "y")
    if command == "r_row":
        return DeleteRows(loc, rows=(v[0], v[1]))
    if command == "r_col":
        return DeleteColumn(_column(v[0], locs[0]), loc)
    if command == "ec":
        return ElasticCorrection(
            _column(v[0], locs[0]),
            _column(v[1], locs[1]),
            _column(v[2], locs[2]),
            v[5],
            loc,
            rows=(v[3], v[4]),
            name=v[6],
            unit=v[7],
        )
    return Rename(_column(v[0], locs[0]), loc, name=v[1], unit=v[2])


def looks_like_xlook_script(text: str) -> bool:
    """Whether the first command line of ``text`` is ``begin`` or a command calib applies."""
    for line in text.splitlines():
        word = line.replace(",", " ").split()
        if not word or word[0].startswith("#"):
            continue
        return word[0] in _STRUCTURE | set(FORMATS) | DATA_COMMANDS | {"read", "doit"}
    return False


def parse_xlook_script(text: str, path: str) -> Recipe:
    """The steps of an xlook script; every line calib does not apply becomes a note.

    Raises
    ------
    InputError
        Listing every command calib applies whose arguments cannot be read, with the
        file, line and column.
    """
    steps, notes, problems = [], [], []
    lines = text.splitlines()
    for number, raw in enumerate(lines, start=1):
        line = raw.replace(",", " ")
        stripped = line.strip()
        if not stripped or stripped.startswith("#"):
            continue
        start = len(line) - len(line.lstrip())
        command = stripped.split()[0]
        loc = Loc(path, number, start + 1)
        if command == "end":
            if number < len(lines) and any(s.strip() for s in lines[number:]):
                notes.append(f"line {number}: 'end': lines {number + 1}-{len(lines)} not read")
            break
        if command in _STRUCTURE:
            continue
        if command == "read":
            notes.append(
                f"line {number}: {stripped!r}: not applied (calib reduces the file it is given)"
            )
            continue
        if command in DATA_COMMANDS:
            notes.append(
                f"line {number}: {stripped!r}: not applied (an xlook command that changes "
                "columns; calib does not apply it, so the columns it writes are not xlook's)"
            )
            continue
        if command not in FORMATS:
            notes.append(
                f"line {number}: {stripped!r}: not applied (not a reduction command calib applies)"
            )
            continue
        try:
            args = _scan(line, start + len(command), FORMATS[command], loc, command)
            steps.append(_step(command, args, loc))
        except InputError as exc:
            problems.append(str(exc))
    if problems:
        raise InputError(
            f"{path}: the xlook script cannot be read:\n" + "\n".join(f"  - {p}" for p in problems)
        )
    return Recipe(tuple(steps), path, text, "xlook", tuple(notes))
