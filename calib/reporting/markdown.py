"""The Markdown report: the same content as the HTML, figures as ``figures/*.png`` links.

jinja2 renders it with a ``finalize`` hook that escapes every value for Markdown (and
for the HTML a Markdown viewer may pass through): ``< > &`` become entities, table
pipes, brackets, backticks and emphasis marks are backslash-escaped and newlines
become spaces, so text from data files shows as text and cannot form links, tables
or markup.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import jinja2

from calib import __version__
from calib.reporting.content import ReportContent

__all__ = ["markdown_escape", "render_markdown"]

TEMPLATES = Path(__file__).parent / "templates"

_ENTITIES = {"&": "&amp;", "<": "&lt;", ">": "&gt;"}
_BACKSLASHED = re.compile(r"([\\`*\[\]|#])")
# an underscore inside a word (sigma_rel, samples_I.csv) never starts emphasis
_EDGE_UNDERSCORE = re.compile(r"(?<![0-9A-Za-z])_|_(?![0-9A-Za-z])")


def markdown_escape(value: Any) -> str:
    """``value`` as Markdown text that renders literally."""
    text = "" if value is None else str(value)
    text = "".join(_ENTITIES.get(ch, ch) for ch in text)
    text = _BACKSLASHED.sub(r"\\\1", text)
    text = _EDGE_UNDERSCORE.sub(r"\\_", text)
    return " ".join(text.splitlines())


def _environment() -> jinja2.Environment:
    # Markdown is not HTML: autoescape would spell quotes as &#34;. Every {{ }} value
    # goes through markdown_escape instead.
    return jinja2.Environment(
        loader=jinja2.FileSystemLoader(TEMPLATES),
        autoescape=False,
        finalize=markdown_escape,
        undefined=jinja2.StrictUndefined,
        trim_blocks=True,
        lstrip_blocks=True,
        keep_trailing_newline=True,
    )


def render_markdown(content: ReportContent, figure_dir: str = "figures") -> str:
    """The report as Markdown; figures are linked as ``{figure_dir}/{name}.png``."""
    template = _environment().get_template("report.md.j2")
    text = template.render(content=content, version=__version__, figure_dir=figure_dir)
    # collapse the blank lines that template control blocks leave behind
    return re.sub(r"\n{3,}", "\n\n", text)
