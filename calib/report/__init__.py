"""The report layer: renders saved results as HTML and Markdown; never fits or simulates.

    results directory --(results.load_results)--> Results
                      --(content.build_content)--> ReportContent (tables, figures, text)
                      --(html.render_html / markdown.render_markdown)--> report.html, report.md

:func:`build_report` does all of it and writes every file atomically (:mod:`.io`);
:func:`write_json_atomic` is how ``calib fit`` writes ``summary.json``.

The heavy modules (matplotlib, corner, pandas, h5py) are imported on first use of
:func:`build_report`, so ``from calib.report import write_json_atomic`` stays light.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from calib.report.io import atomic_write_bytes, atomic_write_text, to_jsonable, write_json_atomic

if TYPE_CHECKING:
    from pathlib import Path

    from calib.report.build import ReportPaths

__all__ = [
    "ReportPaths",
    "atomic_write_bytes",
    "atomic_write_text",
    "build_report",
    "to_jsonable",
    "write_json_atomic",
]


def build_report(directory: str | Path) -> ReportPaths:
    """Rebuild report.html, report.md and figures/ in ``directory`` (see :mod:`.build`)."""
    from calib.report.build import build_report as _build

    return _build(directory)


def __getattr__(name: str) -> Any:
    if name == "ReportPaths":
        from calib.report.build import ReportPaths

        return ReportPaths
    raise AttributeError(f"module 'calib.report' has no attribute {name!r}")
