"""Arrows run one way: every import in calib/ goes to the same layer or one below.

The layers (calib/__init__.py):

    laws <- simulation <- analysis <- observables, likelihood, problem <- estimators
         <- bayes <- fitting, pipeline <- reporting <- api, jobs <- cli, commands

with the utilities (errors, units, atomic, workers) at the bottom, the number formatting
(presentation) and the typed results just above the laws, and the data layer (io)
beside them. Imports inside functions count (the source is read, nothing imported).
Nothing below the command line prints or exits.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[2] / "calib"

#: module prefix -> layer; the longest matching prefix decides
LAYERS = {
    "calib.errors": 0,
    "calib.units": 0,
    "calib.atomic": 0,
    "calib.workers": 0,
    "calib.laws": 1,
    "calib.presentation": 2,
    "calib.results": 2,
    "calib.io": 2,
    "calib.features": 2,
    "calib.simulation": 3,
    "calib.analysis": 4,
    "calib.synth": 4,
    "calib.priors": 5,
    "calib.likelihood": 5,
    "calib.observables": 5,
    "calib.problem": 6,
    "calib.optimize": 7,
    "calib.estimators": 7,
    "calib.bayes": 8,
    "calib.fitting": 9,
    "calib.pipeline": 9,
    "calib.paper": 9,
    "calib.reporting": 10,
    "calib.paper.figures": 10,
    "calib.paper.render": 10,
    "calib.paper.run": 10,
    "calib.api": 11,
    "calib.jobs": 11,
    "calib.cli": 12,
    "calib.commands": 12,
    "calib.__main__": 12,
}
TERMINAL = ("calib.cli", "calib.commands", "calib.__main__")


def _modules():
    for path in sorted(PACKAGE.rglob("*.py")):
        rel = path.relative_to(PACKAGE.parent).with_suffix("")
        name = ".".join(rel.parts)
        if name.endswith(".__init__"):
            name = name[: -len(".__init__")]
        yield name, path


def layer(name: str) -> int | None:
    best = None
    for prefix, rank in LAYERS.items():
        if (name == prefix or name.startswith(prefix + ".")) and (
            best is None or len(prefix) > len(best[0])
        ):
            best = (prefix, rank)
    return None if best is None else best[1]


def _imports(name: str, path: Path):
    tree = ast.parse(path.read_text(encoding="utf-8"))
    package = name if path.name == "__init__.py" else name.rsplit(".", 1)[0]
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield node.lineno, alias.name
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                parts = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join([*parts, base] if base else parts)
            for alias in node.names:
                yield node.lineno, f"{base}.{alias.name}"


def test_every_module_has_a_layer():
    missing = [name for name, _ in _modules() if name != "calib" and layer(name) is None]
    assert not missing, f"modules without a layer in LAYERS: {missing}"


def test_imports_go_down_or_sideways():
    wrong = []
    for name, path in _modules():
        if name == "calib":
            continue  # the package face re-exports the API
        own = layer(name)
        for line, target in _imports(name, path):
            if not target.startswith("calib.") or target == "calib.__version__":
                continue
            rank = layer(target)
            if rank is not None and rank > own:
                wrong.append(
                    f"{path.relative_to(PACKAGE.parent)}:{line} ({own}) imports {target} ({rank})"
                )
    assert not wrong, "imports against the arrows:\n" + "\n".join(wrong)


def test_nothing_below_the_command_line_prints_or_exits():
    found = []
    for name, path in _modules():
        if name.startswith(TERMINAL):
            continue
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Call):
                f = node.func
                called = (
                    f.id
                    if isinstance(f, ast.Name)
                    else (
                        f"{getattr(f.value, 'id', '')}.{f.attr}"
                        if isinstance(f, ast.Attribute)
                        else ""
                    )
                )
                if called in ("print", "sys.exit", "exit", "quit"):
                    found.append(f"{path.relative_to(PACKAGE.parent)}:{node.lineno} {called}")
    assert not found, found


@pytest.mark.parametrize("literal", ['"II"', "'II'", '"I"', "'I'"])
def test_no_code_outside_the_laws_names_the_paper_laws(literal):
    """A law is a plugin: outside its module (and the compatibility keys of the results,
    and the CLI's help texts) no code spells its name."""
    allowed = ("calib/laws/", "calib/results.py", "calib/commands/")
    found = []
    for _, path in _modules():
        rel = str(path.relative_to(PACKAGE.parent))
        if rel.startswith(allowed):
            continue
        for i, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
            code = line.split("#", 1)[0]
            if literal in code:
                found.append(f"{rel}:{i}: {line.strip()}")
    assert not found, "\n".join(found)
