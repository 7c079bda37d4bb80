"""Build a report from a results directory: read, draw, render, then write atomically."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from calib.atomic import atomic_write_bytes, atomic_write_text
from calib.reporting.content import ReportContent, build_content
from calib.reporting.html import render_html
from calib.reporting.markdown import render_markdown
from calib.reporting.results import load_results

__all__ = ["FIGURE_DIR", "ReportPaths", "build_report"]

#: folder of the PNG figures inside the results directory
FIGURE_DIR = "figures"


@dataclass(frozen=True)
class ReportPaths:
    """The files a report build wrote.

    Attributes
    ----------
    html : pathlib.Path
        ``DIR/report.html``, self-contained.
    markdown : pathlib.Path
        ``DIR/report.md``, linking the figures.
    figures : tuple of pathlib.Path
        ``DIR/figures/<name>.png``, in report order.
    """

    html: Path
    markdown: Path
    figures: tuple[Path, ...]

    def all(self) -> tuple[Path, ...]:
        """Every path written: the figures, then report.md and report.html."""
        return (*self.figures, self.markdown, self.html)


def build_report(directory: str | Path, *, rebuilt: bool = False) -> ReportPaths:
    """Rebuild ``report.html``, ``report.md`` and ``figures/*.png`` in ``directory``.

    Everything is read from the saved results (``summary.json`` and the arrays beside
    it); nothing is fitted or simulated. All figures and both documents are rendered in
    memory first and only then written, each atomically, so a failure leaves the
    previous report as it was.

    Parameters
    ----------
    directory : path-like
        A results directory written by ``calib fit``.
    rebuilt : bool
        True when the report is rebuilt from saved results (``calib report``) rather
        than written by the fit that made them; the report then says when it was
        rebuilt.

    Returns
    -------
    ReportPaths

    Raises
    ------
    calib.errors.CalibError
        When the directory or its ``summary.json`` is missing or unreadable (not a
        :class:`calib.results.FitResult` of this schema).
    """
    directory = Path(directory)
    content: ReportContent = build_content(load_results(directory), rebuilt=rebuilt)
    html = render_html(content)
    markdown = render_markdown(content, figure_dir=FIGURE_DIR)

    figure_dir = directory / FIGURE_DIR
    figure_dir.mkdir(exist_ok=True)
    figure_paths = tuple(
        atomic_write_bytes(figure_dir / block.filename, block.png) for block in content.figures
    )
    # report.md before report.html: the HTML, written last, marks a complete build
    md_path = atomic_write_text(directory / "report.md", markdown)
    html_path = atomic_write_text(directory / "report.html", html)
    return ReportPaths(html=html_path, markdown=md_path, figures=figure_paths)
