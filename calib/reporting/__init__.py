"""The report layer: renders saved results as HTML and Markdown; never fits or simulates.

    results directory --(results.load_results)--> SavedRun (FitResult + arrays)
                      --(content.build_content)--> ReportContent (tables, figures, text)
                      --(html.render_html / markdown.render_markdown)--> report.html, report.md

:func:`build_report` does all of it and writes every file atomically (:mod:`calib.atomic`).
The heavy modules (matplotlib, corner, pandas, h5py) are imported on first use of
:func:`build_report`.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from pathlib import Path

    from calib.reporting.build import ReportPaths

__all__ = ["ReportPaths", "build_report"]


def build_report(directory: str | Path, *, rebuilt: bool = False) -> ReportPaths:
    """Write report.html, report.md and figures/ in ``directory`` (see :mod:`.build`)."""
    from calib.reporting.build import build_report as _build

    return _build(directory, rebuilt=rebuilt)


def __getattr__(name: str) -> Any:
    if name == "ReportPaths":
        from calib.reporting.build import ReportPaths

        return ReportPaths
    raise AttributeError(f"module 'calib.reporting' has no attribute {name!r}")
