"""No function in calib/ is longer than 80 code lines unless its docstring says why.

Code lines: the function's lines without its docstring, blank lines and comment-only
lines (nested functions count in their parent too). A long function must state its
reason in its docstring, beginning "Why it is one long function:" (the compiled event
loops of the integrators do: splitting them would pass their state through arrays on
every step).
"""

from __future__ import annotations

import ast
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[2] / "calib"
LIMIT = 80
REASON = "why it is one long function"


def _code_lines(node: ast.AST, lines: list[str]) -> int:
    body = node.body
    doc: set[int] = set()
    first = body[0] if body else None
    if (
        isinstance(first, ast.Expr)
        and isinstance(first.value, ast.Constant)
        and isinstance(first.value.value, str)
    ):
        doc = set(range(first.lineno, first.end_lineno + 1))
    count = 0
    for number in range(node.lineno, node.end_lineno + 1):
        text = lines[number - 1].strip()
        if number not in doc and text and not text.startswith("#"):
            count += 1
    return count


def _long_functions():
    for path in sorted(PACKAGE.rglob("*.py")):
        source = path.read_text()
        lines = source.splitlines()
        for node in ast.walk(ast.parse(source)):
            if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
                n = _code_lines(node, lines)
                if n > LIMIT:
                    yield path.relative_to(PACKAGE.parent), node, n


def test_long_functions_state_why():
    unexplained = [
        f"{path}:{node.lineno} {node.name} ({n} code lines)"
        for path, node, n in _long_functions()
        if REASON not in (ast.get_docstring(node) or "").lower()
    ]
    assert not unexplained, unexplained


def test_the_count_sees_long_functions():
    """The counter itself: the integrators' event loops are long (and say why)."""
    found = {node.name for _, node, _ in _long_functions()}
    assert {"advance", "integrate_one"} <= found
