"""Jobs that end in a report: a fit, a pipeline. The layer above the report.

The computing layers (:mod:`calib.fitting`, :mod:`calib.pipeline`, :mod:`calib.paper`)
write results; the report layer (:mod:`calib.reporting`) renders them; the jobs here
do both in order, holding the output directory's lock (:mod:`calib.io.lock`) so that
one run at a time writes there. The command line and :func:`calib.fit` call these.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path

from calib.errors import CalibError

log = logging.getLogger(__name__)


def fit_and_report(
    files,
    settings=None,
    *,
    out_dir=None,
    command: str = "",
    progress: Callable | None = None,
    **reading,
) -> Path:
    """:func:`calib.fitting.run_fit`, then the report (report.html, report.md, figures/).

    A report that cannot be built does not lose the fit: its reason is added to the
    warnings in summary.json. Returns the output directory.

    A run that fails before its first stage has results (an unusable output directory,
    unreadable data, a parameter without a value) leaves the output directory as it
    found it, and makes none.
    """
    from calib.fitting import SUMMARY_NAME, default_out_dir, fit_prepared, prepare_fit
    from calib.io.lock import claim_output_dir

    files = [Path(f) for f in files]
    out = Path(out_dir) if out_dir else default_out_dir(files)
    with claim_output_dir(out, command=command) as take:
        prepared = prepare_fit(files, settings, out_dir=out, command=command, **reading)
        take()
        fit_prepared(prepared, progress)
        log.info("writing the report")
        from calib.reporting import build_report

        try:
            build_report(out)
        except CalibError as exc:
            from calib.atomic import atomic_write_text
            from calib.results import FitResult

            result = FitResult.read(out / SUMMARY_NAME)
            message = f"report not written: {exc}"
            atomic_write_text(
                out / SUMMARY_NAME, result.replace(warnings=[*result.warnings, message]).to_json()
            )
            log.warning(message)
    return out


def run_validation(pipeline, *, command: str = "", progress: Callable | None = None) -> list[Path]:
    """A validation pipeline: every replica fitted, then validation.json and report.html."""
    from calib.atomic import make_output_dir, write_json_atomic
    from calib.io.lock import lock_output_dir
    from calib.pipeline import fit_replicas, validation_payload
    from calib.reporting.validation import write_validation_report

    out = make_output_dir(pipeline.out_dir)
    with lock_output_dir(out, command=command):  # one run per output directory
        results = fit_replicas(pipeline, command=command, progress=progress)
        payload = validation_payload(pipeline, results)
        written = [write_json_atomic(out / "validation.json", payload)]
        written.append(write_validation_report(out, payload, results))
    return written


def run_pipeline(pipeline, *, out_dir: str | Path | None = None, progress=None) -> list[Path]:
    """Run a loaded pipeline (:func:`calib.pipeline.load_pipeline`); returns what it wrote.

    ``out_dir`` (e.g. ``calib run --out``) overrides the pipeline's ``[output] dir``.
    ``progress`` is passed on: ``progress(label, done, total)`` for fits; for the paper,
    it is called with one line of text at each stage.
    """
    from calib.pipeline import FitPipeline, ValidationPipeline

    command = f"calib run {pipeline.path}"
    if isinstance(pipeline, FitPipeline):
        out = Path(out_dir) if out_dir is not None else pipeline.out_dir
        written = fit_and_report(
            list(pipeline.files),
            pipeline.settings,
            out_dir=out,
            command=command,
            progress=progress,
            reduce=pipeline.reduce,
        )
        return [Path(written)]
    if isinstance(pipeline, ValidationPipeline):
        if out_dir is not None:
            pipeline = replace(pipeline, out_dir=Path(out_dir))
        return run_validation(pipeline, command=command, progress=progress)
    from calib.paper import PaperSettings
    from calib.paper.run import run_paper

    if isinstance(pipeline, PaperSettings):
        if out_dir is not None:
            pipeline = replace(pipeline, out_dir=Path(out_dir))
        return run_paper(pipeline, progress=progress, command=command)
    raise TypeError(f"not a pipeline: {pipeline!r}")
