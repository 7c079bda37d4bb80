"""The self-contained HTML report: one file, figures as PNG data URIs, no scripts.

Rendered with jinja2 and ``autoescape=True``: every piece of text, including what came
from data files (lubricant names, metadata, file names, warnings), is HTML-escaped.
The page carries a Content-Security-Policy that forbids scripts and every network
request, as a second line of defence.
"""

from __future__ import annotations

from pathlib import Path

import jinja2

from calib import __version__
from calib.reporting.content import ReportContent

__all__ = ["render_html", "render_template"]

TEMPLATES = Path(__file__).parent / "templates"


def _environment() -> jinja2.Environment:
    return jinja2.Environment(
        loader=jinja2.FileSystemLoader(TEMPLATES),
        autoescape=True,
        undefined=jinja2.StrictUndefined,
        trim_blocks=True,
        lstrip_blocks=True,
        keep_trailing_newline=True,
    )


def render_html(content: ReportContent) -> str:
    """The report as one HTML document (str)."""
    template = _environment().get_template("report.html.j2")
    return template.render(content=content, version=__version__)


def render_template(template: str, **context) -> str:
    """Any template of the report layer (e.g. the validation report), autoescaped."""
    return _environment().get_template(template).render(version=__version__, **context)
