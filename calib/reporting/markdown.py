"""The Markdown report: the same content as the HTML, figures as ``figures/*.png`` links.

Markdown is not HTML, so nothing is written as an HTML entity (``&amp;`` would show
as such in a text editor, and "Kass & Raftery" is plain Markdown). jinja2 renders it
with a ``finalize`` hook that makes every value literal Markdown by CommonMark's
backslash escapes instead: table pipes, brackets, backticks, emphasis marks and ``#``
are escaped everywhere; ``<`` where it could open an HTML tag, comment or autolink,
``&`` where it could start an entity reference, and ``>`` where it could open a block
quote; newlines become spaces. Text from data files therefore shows as text and
cannot form links, tables, markup or HTML.
"""

from __future__ import annotations

import re
from functools import lru_cache
from pathlib import Path
from typing import Any

import jinja2

from calib import __version__
from calib.reporting.content import ReportContent

__all__ = ["markdown_escape", "render_markdown"]

TEMPLATES = Path(__file__).parent / "templates"

_BACKSLASHED = re.compile(r"([\\`*\[\]|#~])")
# an underscore inside a word (sigma_rel, τ_N, samples_II.csv) never starts emphasis
_EDGE_UNDERSCORE = re.compile(r"(?<![^\W_])_|_(?![^\W_])")
# what CommonMark reads as raw HTML or an autolink: <tag, </tag, <!--, <?, <scheme:
_TAG_OPEN = re.compile(r"<(?=[A-Za-z/!?])")
# what CommonMark reads as an entity or a numeric character reference
_ENTITY = re.compile(r"&(?=#[0-9]{1,7};|#[xX][0-9A-Fa-f]{1,6};|[A-Za-z][A-Za-z0-9]{1,31};)")


def markdown_escape(value: Any) -> str:
    """``value`` as Markdown text that renders literally (no HTML entities)."""
    text = "" if value is None else str(value)
    text = " ".join(text.splitlines())
    text = _BACKSLASHED.sub(r"\\\1", text)
    text = _EDGE_UNDERSCORE.sub(r"\\_", text)
    text = _TAG_OPEN.sub(r"\\<", text)
    text = _ENTITY.sub(r"\\&", text)
    return re.sub(r"^(\s*)>", r"\1\\>", text)


@lru_cache(maxsize=1)
def _environment() -> jinja2.Environment:
    # autoescape would write HTML entities (&#34;, &amp;) into Markdown; every {{ }}
    # value goes through markdown_escape instead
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
