"""The friction-record part of the report: each record window with the laws' fits and
their residuals, the velocity steps with each law's a - b, and the holds of
slide-hold-slide records with their healing.

Read only from what the fit wrote: the ``record_<i>.csv`` curves
(:attr:`calib.reporting.results.SavedRun.records`) and the steps of ``summary.json``
(:class:`calib.results.StepRecord`). Nothing is simulated here.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from calib.presentation import format_measurement
from calib.reporting import figures
from calib.reporting.blocks import Block, Section, Table
from calib.reporting.builder import MISSING, Builder, file_name, format_number

__all__ = ["record_section"]

#: what the kind of a step says, as a reader calls it
KIND_WORDS = {
    "step_up": "velocity step up",
    "step_down": "velocity step down",
    "hold": "hold",
    "record": "whole record",
}


def record_section(b: Builder) -> Section | None:
    """The friction-record section, or None when the run has no record curves and no
    velocity steps."""
    steps = list(b.result.steps)
    records = list(b.run.records)
    holds = list(b.result.holds)
    if not steps and not records and not holds:
        b.missing.append("no friction-record figures or velocity steps (no friction records)")
        return None
    blocks: list[Block] = []
    for i, (name, frame) in enumerate(records, start=1):
        block = _record_figure(b, i, name, frame)
        blocks += [block] if block else []
    if not records and any(f.kind == "friction_record" for f in b.result.files):
        b.missing.append(
            "no record_<i>.csv: the fit computed no posterior, so no record is drawn with its fits"
        )
    if steps:
        blocks.append(_steps_table(b, steps))
        for block in (_dependence_figure(b, steps), _stress_figure(b, steps)):
            blocks += [block] if block else []
    if holds:
        blocks.append(_holds_table(b, holds))
        block = _healing_figure(b, holds)
        blocks += [block] if block else []
    return Section("records", "Friction records", tuple(blocks))


# --------------------------------------------------------------------------- records


def _record_laws(b: Builder, frame: pd.DataFrame) -> dict[str, str]:
    return {k: c for k, c in b.colours.items() if f"{k} best" in frame.columns}


def _record_figure(b: Builder, i: int, name: str, frame: pd.DataFrame):
    laws = _record_laws(b, frame)
    single = len(b.result.files) == 1
    source = file_name(b.result.files[0].path) if single else name
    title = f"Friction record {i}: {source}"
    return b.figure(
        f"record_{i}",
        title,
        _record_caption(name, frame, laws),
        lambda: figures.record_figure(frame, laws, title),
    )


def _record_caption(name: str, frame: pd.DataFrame, laws) -> str:
    t = frame["t [s]"].to_numpy(float) if "t [s]" in frame.columns else None
    span = (
        f" from t = {format_number(np.nanmin(t))} s to {format_number(np.nanmax(t))} s"
        if t is not None and np.isfinite(t).any()
        else ""
    )
    banded = [k for k in laws if {f"{k} q025", f"{k} q975"} <= set(frame.columns)]
    text = (
        f"Friction coefficient μ (dimensionless) against load-point displacement [µm], "
        f"{len(frame)} points{span} ({name}). Grey points: the data."
    )
    if laws:
        text += (
            " Lines: each law's best fit ("
            + ", ".join(f"law {k}" for k in laws)
            + ", colours as in the legend)."
        )
    if banded:
        text += (
            " Shaded: the 95 % band of the model curve over posterior draws "
            "(parameter uncertainty only; the measurement noise is not added)."
        )
    if laws:
        text += " Lower panel, same x axis: residual, data minus each law's best fit, in μ."
    return text


# ----------------------------------------------------------------------------- steps


def _steps_table(b: Builder, steps) -> Table:
    laws = [k for k in b.laws if any(k in s.a_minus_b for s in steps)]
    several_files = len({s.path for s in steps}) > 1
    columns = ["step", "kind", "time of the change [s]", "velocity before → after [µm/s]"]
    columns += [f"a − b, law {k}" for k in laws]
    rows = []
    scale = figures.VELOCITY_SCALE
    for s in steps:
        label = f"{file_name(s.path)}: {s.window}" if several_files else s.window
        cells = [
            label,
            KIND_WORDS.get(s.kind, s.kind),
            format_number(s.t_change),
            f"{format_number(s.v_before * scale)} → {format_number(s.v_after * scale)}",
        ]
        for k in laws:
            dep = s.a_minus_b.get(k)
            cells.append(MISSING if dep is None else format_measurement(dep.value, dep.err))
        rows.append(tuple(cells))
    return Table(
        title="Velocity steps",
        columns=tuple(columns),
        rows=tuple(rows),
        note="Each step is fitted on its own by least squares (its stage in the "
        "estimator tables). a − b: the velocity dependence of steady friction across the "
        "step, (μ_ss(v_after) − μ_ss(v_before)) / ln(v_after / v_before), at that fit, "
        "± its standard error from the fit's covariance; with two state variables it is "
        "a − b − b2. A hold has none (—).",
    )


def _measured(value: float, err: float) -> str:
    """value ± err, or the value marked as without an error (never shown as exact)."""
    if err is not None and np.isfinite(err) and err > 0:
        return format_measurement(value, err)
    return f"{format_number(value)} (no error estimate)"


def _holds_table(b: Builder, holds) -> Table:
    laws = [k for k in b.laws if any(k in h.laws for h in holds)]
    several_files = len({h.path for h in holds}) > 1
    columns = ["hold at t [s]", "hold time [s]", "Δμ_peak, data", "Δμ_min, data"]
    for k in laws:
        columns += [f"Δμ_peak, law {k}", f"Δμ_min, law {k}"]
    rows = []
    for h in holds:
        where = format_number(h.t_start)
        cells = [f"{file_name(h.path)}: {where}" if several_files else where]
        cells += [
            format_number(h.hold_time),
            _measured(h.data.peak.value, h.data.peak.err),
            _measured(h.data.relaxation.value, h.data.relaxation.err),
        ]
        for k in laws:
            m = h.laws.get(k)
            cells += (
                [MISSING, MISSING]
                if m is None
                else [
                    _measured(m.peak.value, m.peak.err),
                    _measured(m.relaxation.value, m.relaxation.err),
                ]
            )
        rows.append(tuple(cells))
    for heal in b.result.healing:
        cells = [
            (f"{file_name(heal.path)}: " if several_files else "") + "healing rate β",
            f"{heal.n_holds} holds",
            _measured(heal.data.value, heal.data.err) + " per decade",
            "",
        ]
        for k in laws:
            r = heal.laws.get(k)
            cells += [MISSING if r is None else _measured(r.value, r.err), ""]
        rows.append(tuple(cells))
    return Table(
        title="Holds (slide-hold-slide)",
        columns=tuple(columns),
        rows=tuple(rows),
        note="Measured on the data and, the same way, on each law's least-squares fit of "
        "the record (calib.analysis.healing): Δμ_peak is the peak friction on reload above "
        "the steady friction before the hold (mean of the last quarter of the slide), "
        "located by a quadratic fit near the maximum; Δμ_min is that steady friction minus "
        "the lowest friction at the end of the hold. ± is the standard error (data: from "
        "the record's noise; laws: from the fit's covariance). The healing rate β is the "
        "slope of Δμ_peak against log10 of the hold time (weighted least squares).",
    )


def _healing_figure(b: Builder, holds):
    by_path: dict[str, list] = {}
    for h in holds:
        by_path.setdefault(h.path, []).append(h)
    path, group = max(by_path.items(), key=lambda item: len(item[1]))
    if len(group) < 2:
        return None
    hold_time = np.array([h.hold_time for h in group], float)
    curves = [
        figures.HealingCurve(
            "data",
            hold_time,
            np.array([h.data.peak.value for h in group], float),
            np.array([h.data.peak.err for h in group], float),
            figures.OKABE_ITO["black"],
        )
    ]
    for key in b.laws:
        if all(key in h.laws for h in group):
            curves.append(
                figures.HealingCurve(
                    f"law {key}",
                    hold_time,
                    np.array([h.laws[key].peak.value for h in group], float),
                    None,
                    b.colours[key],
                )
            )
    return b.figure(
        "healing",
        "Healing: Δμ_peak against hold time",
        f"Δμ_peak of each hold of {file_name(path)} against the hold time [s], log x: "
        "the data with ± one standard error, and each law's least-squares fit measured the "
        "same way (lines through its values).",
        lambda: figures.healing_figure(curves),
    )


def _dependences(b: Builder, steps) -> dict[str, figures.StepDependence]:
    """Per law, a - b of the steps that have one, with their velocity and normal stress."""
    laws: dict[str, figures.StepDependence] = {}
    for key in b.laws:
        points = [
            (s.v_after, s.a_minus_b[key].value, s.a_minus_b[key].err, s.sigma_n)
            for s in steps
            if key in s.a_minus_b
        ]
        if points:
            v, value, err, sn = (np.asarray(c, float) for c in zip(*points, strict=True))
            laws[key] = figures.StepDependence(v, value, err, b.colours[key], sn)
    return laws


def _stress_figure(b: Builder, steps):
    """a - b against the normal stress before each step, when the record has one."""
    laws = _dependences(b, steps)
    if not any(d.sigma_n is not None and np.isfinite(d.sigma_n).any() for d in laws.values()):
        return None
    return b.figure(
        "normal_stress_dependence",
        "a − b against the normal stress of each step",
        "a − b of each velocity step (table above) against the normal stress before the "
        "step [MPa], as calib extract measures it; one marker per law, bars: ± the "
        "standard error; the laws' markers at one stress are spread by 1 % of the largest "
        "stress so that they do not hide each other.",
        lambda: figures.normal_stress_dependence_figure(laws),
    )


def _dependence_figure(b: Builder, steps):
    laws = _dependences(b, steps)
    if not laws:
        return None
    return b.figure(
        "velocity_dependence",
        "a − b against the velocity after each step",
        "a − b of each velocity step (table above) against the velocity after the step "
        "[µm/s], log x; one marker per law, bars: ± the standard error. The laws' "
        f"markers at one velocity are spread by a factor of {figures.DODGE} in velocity "
        "so that they do not hide each other. a − b < 0: steady friction weakens with "
        "velocity (velocity weakening, potentially unstable); a − b > 0: it strengthens.",
        lambda: figures.velocity_dependence_figure(laws),
    )
