"""What a report says, independent of how it is rendered.

:func:`build_content` turns a :class:`~calib.reporting.results.SavedRun` (the typed
:class:`~calib.results.FitResult` and the arrays beside it) into a
:class:`~calib.reporting.blocks.ReportContent`: sections of tables, figures (PNG
bytes), paragraphs and alerts (:mod:`calib.reporting.blocks`), all text plain and
unescaped. The run and data sections are built here, the friction records and their
velocity steps in :mod:`calib.reporting.records`, the estimators in
:mod:`calib.reporting.estimates`, the posteriors, verdict, evidence and diagnostics in
:mod:`calib.reporting.posteriors`. The HTML and Markdown renderers walk the same
content, so both files say the same thing; escaping is theirs to do.

Nothing here knows a law by name. Laws come in the order of ``result.laws``, each
with its colour (:func:`calib.reporting.style.law_colour`); parameter labels, units
and display conventions come from the laws' declarations
(:class:`calib.presentation.ParameterView`), so 1/alpha is shown in µm as the paper
states it, with the fitted alpha in 1/m beside it. Every number is written by
:mod:`calib.presentation`.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from types import SimpleNamespace
from typing import Any

import pandas as pd

from calib import __version__
from calib.reporting import figures
from calib.reporting.blocks import (
    Alert,
    Block,
    FigureBlock,
    Paragraph,
    ReportContent,
    Section,
    Table,
    Verdict,
)
from calib.reporting.builder import (
    KASS_RAFTERY,
    MISSING,
    SETTING_WORDS,
    Builder,
    format_number,
    format_value,
    format_value_error,
    now_utc,
)
from calib.reporting.estimates import estimator_section
from calib.reporting.posteriors import diagnostics_section, evidence_section, law_section, verdict
from calib.reporting.records import record_section
from calib.reporting.results import SavedRun

__all__ = [
    "Alert",
    "FigureBlock",
    "Paragraph",
    "ReportContent",
    "Section",
    "Table",
    "Verdict",
    "build_content",
    "format_number",
    "format_value_error",
]

# -------------------------------------------------------------------- run and data


def _run_section(b: Builder, rebuilt: bool) -> Section:
    r = b.result
    rows = [
        ("calib version of the run", r.calib_version),
        ("command", r.command or MISSING),
        ("seed", str(r.seed)),
        ("created", r.created),
        ("results directory", str(b.run.directory)),
    ]
    if rebuilt:
        rows.append(("report rebuilt", f"{now_utc()} by calib {__version__} (calib report)"))
    blocks: list[Block] = [Table(columns=("", ""), rows=tuple(rows), wrap_last=True)]
    if r.settings:
        blocks.append(
            Table(
                title="Settings",
                columns=("setting", "value", "meaning"),
                wrap_last=True,
                rows=tuple(_settings_rows(b, r.settings)),
                note="Values in SI; a parameter shown in another unit by its law has that "
                "value in brackets.",
            )
        )
    priors = _priors_rows(b)
    if priors:
        blocks.append(
            Table(
                title="Priors of the posteriors",
                columns=("parameter", "laws", "prior", "from"),
                rows=tuple(priors),
                wrap_last=True,
            )
        )
    return Section("run", "Run", tuple(blocks))


def _settings_rows(b: Builder, settings: Mapping[str, Any]) -> list[tuple[str, str, str]]:
    rows = []
    for key, value in settings.items():
        if key == "priors" and isinstance(value, Mapping):
            views = b.views(None, value)
            rows += [
                (
                    f"priors.{name}",
                    views[name].prior_text(SimpleNamespace(**spec))
                    if isinstance(spec, Mapping)
                    else format_value(spec),
                    f"prior of {views[name].name}, replacing the laws' default",
                )
                for name, spec in value.items()
            ]
            if not value:
                below = " (Priors of the posteriors, below)" if b.result.models else ""
                rows.append(("priors", "none", f"the laws' default priors{below}"))
        elif key == "fixed" and isinstance(value, Mapping):
            views = b.views(None, value)
            rows += [
                (f"fixed.{name}", views[name].value_text(v), f"{name} held at this value")
                for name, v in value.items()
            ]
            if not value:
                rows.append(("fixed", "none", "no parameter held fixed"))
        elif key == "models" and isinstance(value, list):
            rows.append((key, ", ".join(map(str, value)), SETTING_WORDS[key]))
        else:
            rows.append((key, format_value(value), SETTING_WORDS.get(key, "")))
    return rows


def _priors_rows(b: Builder) -> list[tuple[str, str, str, str]]:
    """One row per (parameter, prior) of the posteriors, with the laws that share it."""
    overrides = b.result.settings.get("priors", {}) or {}
    grouped: dict[tuple[str, str, str], list[str]] = {}
    for key in b.laws:
        model = b.result.models.get(key)
        if model is None:
            continue
        units = {n: p.unit for n, p in model.parameters.items()}
        for name, view in b.views(key, model.parameters, units).items():
            spec = _spec_named(b, key, name)
            if isinstance(overrides.get(name), Mapping):
                prior, source = SimpleNamespace(**overrides[name]), f"run setting priors.{name}"
            elif spec is not None and spec.prior is not None:
                prior, source = spec.prior, "the law's default"
            elif spec is not None and getattr(spec, "role", "") == "header":
                grouped.setdefault(
                    (view.si_heading, "normal: the file header's value ± its error", "data file"),
                    [],
                ).append(key)
                continue
            else:
                continue
            grouped.setdefault((view.si_heading, view.prior_text(prior), source), []).append(key)
    return [(h, ", ".join(keys), p, s) for (h, p, s), keys in grouped.items()]


def _spec_named(b: Builder, key: str, name: str):
    from calib.observables import NUISANCE_SPECS

    law = b.law(key)
    for s in law.specs if law is not None else ():
        if s.name == name:
            return s
    return NUISANCE_SPECS.get(name)


def _data_section(b: Builder) -> Section:
    blocks: list[Block] = []
    files = [record for record, _ in b.run.data]
    if files:
        rows = []
        for record in files:
            meta = "; ".join(
                f"{key} = {h.raw if h.raw not in (None, '') else format_value(h.value)}"
                for key, h in record.metadata.items()
                if key != "kind"
            )
            rows.append(
                (record.path, record.sha256[:12], record.kind, str(record.n_rows), meta or MISSING)
            )
        blocks.append(
            Table(
                title="Provenance",
                columns=("file", "sha256 (first 12)", "kind", "rows", "header metadata"),
                wrap_last=True,
                rows=tuple(rows),
            )
        )
    else:
        b.missing.append("summary.json lists no data files")
    vc = b.vc_tables()
    if vc:
        block = b.figure(
            "data_vc",
            "Critical velocity against stiffness",
            _data_vc_caption(vc),
            lambda: figures.data_vc_figure(vc),
        )
        blocks += [block] if block else []
    ss = b.stop_start_tables()
    if ss:
        block = b.figure(
            "data_stop_start",
            "Stop-start spikes",
            "Measured friction spike (peak force after the restart minus the steady force) "
            "against stop time, log x; bars: the stated errors.",
            lambda: figures.data_stop_start_figure(ss),
        )
        blocks += [block] if block else []
    if files and not vc and not ss:
        drawn = " here; the friction records are drawn with the fits below" if b.run.records else ""
        blocks.append(
            Paragraph(f"No SI copy of the data was saved, so the data are not plotted{drawn}.")
        )
    return Section("data", "Data", tuple(blocks))


_MARKER_WORDS = {"up": "filled circles", "down": "open squares"}


def _data_vc_caption(tables: Sequence[tuple[str, pd.DataFrame]]) -> str:
    """Says what the markers are, for the directions present only."""
    present = dict.fromkeys(d for _, t in tables for d in figures.vc_directions(t))
    parts = []
    for direction in sorted(present, key=lambda d: (d != "up", d != "down", d)):
        marker = _MARKER_WORDS.get(direction, "triangles")
        words = figures.DIRECTION_WORDS.get(direction, f"direction {direction!r}")
        parts.append(f"{marker}: {words}")
    return (
        "Measured critical velocity V_c at each stiffness k, log-log; "
        + "; ".join(parts)
        + ". The direction is that of the velocity sweep that found the transition."
    )


# ------------------------------------------------------------------------- content


def build_content(run: SavedRun, rebuilt: bool = False) -> ReportContent:
    """Read ``run`` into the sections, tables and figures of a report.

    Parameters
    ----------
    run : SavedRun
    rebuilt : bool
        The report is rebuilt from saved results (``calib report``), not written by the
        fit that made them: the run table says when and by which calib.

    Absent parts are skipped and listed under "Not in this run"; every warning of the
    run and every problem met while reading and drawing is listed under "Warnings".
    """
    b = Builder(run)
    r = run.result
    sections = [_run_section(b, rebuilt), _data_section(b)]
    records = record_section(b)
    if records is not None:
        sections.append(records)
    estimators = estimator_section(b)
    if estimators is not None:
        sections.append(estimators)
    comparison = verdict(b)
    if r.models:
        sections += [law_section(b, key, r.models[key]) for key in b.laws if key in r.models]
        sections.append(evidence_section(b, comparison))
        sections.append(diagnostics_section(b))
    else:
        b.missing.append(
            "no posteriors, evidence or MCMC diagnostics: the run computed none "
            f"(settings: posterior = {format_value(r.settings.get('posterior'))})"
        )
    all_warnings = list(dict.fromkeys([*r.warnings, *b.problems]))
    if all_warnings:
        b.alerts.append(Alert(f"{len(all_warnings)} warning(s): see the Warnings section."))
    sections.append(
        Section(
            "warnings",
            "Warnings",
            tuple(Alert(w) for w in all_warnings) or (Paragraph("No warnings were raised."),),
        )
    )
    if b.missing:
        sections.append(
            Section("missing", "Not in this run", tuple(Paragraph(m) for m in b.missing))
        )
    return ReportContent(
        title=f"calib report: {_subject(run)}",
        subtitle="Friction laws: " + "; ".join(b.law_title(k).removeprefix("Law ") for k in b.laws),
        verdict=comparison,
        alerts=tuple(b.alerts),
        sections=tuple(sections),
        references=_references(b),
    )


def _subject(run: SavedRun) -> str:
    lubricants = [
        h.raw or format_value(h.value)
        for record, _ in run.data
        for name, h in record.metadata.items()
        if name == "lubricant"
    ]
    return ", ".join(dict.fromkeys(lubricants)) or run.directory.name


def _references(b: Builder) -> tuple[str, ...]:
    refs = [b.law(k).reference for k in b.laws if b.law(k) is not None and b.law(k).reference]
    if b.result.bayes_factors:
        refs.append(KASS_RAFTERY)
    return tuple(dict.fromkeys(refs))
