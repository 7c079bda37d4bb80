"""The self-contained HTML report: one file, figures as PNG data URIs, no scripts.

Every HTML page calib writes (the fit report, the paper reproduction, the validation
report) is rendered through the one jinja2 environment here, with ``autoescape=True``:
every piece of text, including what came from data files (lubricant names, metadata,
file names, warnings), is HTML-escaped. The pages carry a Content-Security-Policy that
forbids scripts and every network request, as a second line of defence.
"""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path

import jinja2

from calib import __version__
from calib.reporting.content import ReportContent

__all__ = ["environment", "render_html", "render_template"]

TEMPLATES = Path(__file__).parent / "templates"


@lru_cache(maxsize=1)
def environment() -> jinja2.Environment:
    """The HTML environment (autoescaped, strict about undefined names)."""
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
    template = environment().get_template("report.html.j2")
    return template.render(content=content, version=__version__)


def render_template(template: str, **context) -> str:
    """Any HTML template of the report layer (e.g. the validation report), autoescaped."""
    return environment().get_template(template).render(version=__version__, **context)
