"""A small, safe arithmetic language for derived columns: parsed, never evaluated.

Grammar (whitespace is free)::

    condition := sum [ ("<" | "<=" | ">" | ">=") sum ]
    sum       := product { ("+" | "-") product }
    product   := unary { ("*" | "/") unary }
    unary     := ("-" | "+") unary | atom
    atom      := number | "#" digits | name | "`" any name "`"
                 | function "(" sum ")" | "(" sum ")"

A ``name`` (letters, digits, ``_`` and ``.``, not starting with a digit) or a quoted
```name``` is a column by its current name; ``#3`` is column 3. The functions are
:data:`FUNCTIONS` (``abs``, ``sqrt``, ``exp``, ``log``, ``log10``). A comparison is
allowed only where a condition is expected (``delete_rows``' ``where``). The tree is
walked by :func:`evaluate` with numpy; no Python code is built or run.
"""

from __future__ import annotations

import re
from collections.abc import Callable

import numpy as np

from calib.errors import InputError
from calib.io.reduce.recipe import BinOp, Call, Col, Expr, Loc, Neg, Num

FUNCTIONS: dict[str, Callable[[np.ndarray], np.ndarray]] = {
    "abs": np.abs,
    "sqrt": np.sqrt,
    "exp": np.exp,
    "log": np.log,
    "log10": np.log10,
}
COMPARISONS = ("<=", ">=", "<", ">")

_TOKEN_RE = re.compile(
    r"\s*(?:(?P<num>(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?)"
    r"|(?P<col>#\s*\d+)"
    r"|(?P<name>[A-Za-z_][A-Za-z0-9_.]*)"
    r"|`(?P<quoted>[^`]+)`"
    r"|(?P<op><=|>=|[-+*/()<>]))"
)


class _Parser:
    def __init__(self, text: str, base: Loc):
        self.text, self.base = text, base
        self.tokens: list[tuple[str, str, int]] = []  # (kind, text, offset)
        pos = 0
        while pos < len(text):
            if text[pos:].strip() == "":
                break
            m = _TOKEN_RE.match(text, pos)
            if m is None or m.end() == pos:
                start = len(text[pos:]) - len(text[pos:].lstrip()) + pos
                raise InputError(f"{self.loc(start)}: cannot read {text[start:]!r} in {text!r}")
            kind = m.lastgroup
            start = m.start(kind)
            self.tokens.append((kind, m.group(kind), start))
            pos = m.end()
        self.i = 0

    def loc(self, offset: int) -> Loc:
        return Loc(self.base.path, self.base.line, self.base.column + offset)

    def peek(self) -> tuple[str, str, int] | None:
        return self.tokens[self.i] if self.i < len(self.tokens) else None

    def take(self) -> tuple[str, str, int]:
        tok = self.peek()
        if tok is None:
            raise InputError(f"{self.loc(len(self.text))}: {self.text!r} ends too early")
        self.i += 1
        return tok

    def expect(self, op: str) -> None:
        tok = self.take()
        if tok[1] != op:
            raise InputError(f"{self.loc(tok[2])}: expected {op!r}, got {tok[1]!r}")

    def condition(self) -> Expr:
        left = self.sum()
        tok = self.peek()
        if tok is not None and tok[1] in COMPARISONS:
            self.take()
            return BinOp(tok[1], left, self.sum(), self.loc(tok[2]))
        return left

    def sum(self) -> Expr:
        node = self.product()
        while (tok := self.peek()) is not None and tok[1] in ("+", "-"):
            self.take()
            node = BinOp(tok[1], node, self.product(), self.loc(tok[2]))
        return node

    def product(self) -> Expr:
        node = self.unary()
        while (tok := self.peek()) is not None and tok[1] in ("*", "/"):
            self.take()
            node = BinOp(tok[1], node, self.unary(), self.loc(tok[2]))
        return node

    def unary(self) -> Expr:
        tok = self.peek()
        if tok is not None and tok[1] in ("-", "+"):
            self.take()
            operand = self.unary()
            return Neg(operand, self.loc(tok[2])) if tok[1] == "-" else operand
        return self.atom()

    def atom(self) -> Expr:
        kind, text, offset = self.take()
        loc = self.loc(offset)
        if kind == "num":
            return Num(float(text), loc)
        if kind == "col":
            return Col(int(text[1:].strip()), loc)
        if kind == "quoted":
            return Col(text, loc)
        if kind == "name":
            nxt = self.peek()
            if nxt is not None and nxt[1] == "(":
                if text not in FUNCTIONS:
                    raise InputError(
                        f"{loc}: unknown function {text!r} (functions: {', '.join(FUNCTIONS)})"
                    )
                self.take()
                argument = self.sum()
                self.expect(")")
                return Call(text, argument, loc)
            return Col(text, loc)
        if text == "(":
            node = self.sum()
            self.expect(")")
            return node
        raise InputError(f"{loc}: expected a number, a column or '(', got {text!r}")


def parse_expression(text: str, base: Loc, *, condition: bool = False) -> Expr:
    """The tree of ``text``; ``base`` is where its first character was written.

    Raises
    ------
    InputError
        Naming the file, line and column of the first thing that cannot be read.
    """
    if not isinstance(text, str) or not text.strip():
        raise InputError(f"{base}: empty expression")
    parser = _Parser(text, base)
    node = parser.condition() if condition else parser.sum()
    rest = parser.peek()
    if rest is not None:
        raise InputError(f"{parser.loc(rest[2])}: unexpected {rest[1]!r} in {text!r}")
    if not condition and isinstance(node, BinOp) and node.op in COMPARISONS:
        raise InputError(f"{node.loc}: a comparison is only allowed in a condition")
    return node


def columns_of(node: Expr) -> list[Col]:
    """The column references of an expression, left to right."""
    if isinstance(node, Col):
        return [node]
    if isinstance(node, Neg):
        return columns_of(node.operand)
    if isinstance(node, Call):
        return columns_of(node.argument)
    if isinstance(node, BinOp):
        return columns_of(node.left) + columns_of(node.right)
    return []


def evaluate(node: Expr, column: Callable[[Col], np.ndarray]) -> np.ndarray | float:
    """The value of ``node``; ``column(ref_node)`` gives a column's values."""
    if isinstance(node, Num):
        return node.value
    if isinstance(node, Col):
        return column(node)
    if isinstance(node, Neg):
        return -evaluate(node.operand, column)
    if isinstance(node, Call):
        with np.errstate(all="ignore"):
            return FUNCTIONS[node.function](evaluate(node.argument, column))
    left, right = evaluate(node.left, column), evaluate(node.right, column)
    with np.errstate(all="ignore"):
        if node.op == "+":
            return np.add(left, right)
        if node.op == "-":
            return np.subtract(left, right)
        if node.op == "*":
            return np.multiply(left, right)
        if node.op == "/":
            return np.divide(left, right)
        return {"<": np.less, "<=": np.less_equal, ">": np.greater, ">=": np.greater_equal}[
            node.op
        ](left, right)
