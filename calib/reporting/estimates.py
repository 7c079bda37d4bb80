"""The estimators part of the report: each law's least-squares stages, the power law
of the data and the stop-start estimates."""

from __future__ import annotations

import numpy as np

from calib import presentation as fmt
from calib.presentation import STAGE_WORDS, ParameterView, format_measurement
from calib.reporting.blocks import (
    Alert,
    Block,
    Section,
    Table,
)
from calib.reporting.builder import MISSING, Builder, file_name, format_number

__all__ = ["estimator_section"]

# ---------------------------------------------------------------------- estimators


def estimator_section(b: Builder) -> Section | None:
    r = b.result
    blocks: list[Block] = []
    for key in b.laws:
        est = r.estimates.get(key)
        if est is not None:
            blocks += _estimator_tables(b, key, est)
    if r.power_law is not None:
        blocks.append(_power_law_table(r.power_law))
    for path in dict.fromkeys(ss.path for ss in r.stop_start):
        blocks += _stop_start_tables(b, path, [ss for ss in r.stop_start if ss.path == path])
    if not r.stop_start:
        b.missing.append("no stop-start estimates (no stop-start data in this run)")
    if not blocks:
        b.missing.append("summary.json has no estimates: no estimator tables")
        return None
    return Section("estimators", "Estimators", tuple(blocks))


def _estimator_tables(b: Builder, key: str, est) -> list[Block]:
    stages = list(est.stages.items())
    names = list(dict.fromkeys(n for _, fit in stages for n in fit.parameters))
    views = b.views(key, names)
    analytic = "analytic" in est.stages
    words = STAGE_WORDS if analytic else {"simulation": "least squares"}
    columns = ["parameter"]
    for stage, _ in stages:
        columns += [words.get(stage, stage), "95 % interval"]
    if analytic:
        columns.append("shift")
    rows = []
    for name in names:
        view = views[name]
        rows.append(_estimate_row(view, stages, si=False, shift=None, analytic=analytic))
        if view.converted:
            rows.append(
                _estimate_row(view, stages, si=True, shift=est.shift.get(name), analytic=analytic)
            )
    rows += _stage_statistics(stages, analytic)
    blocks: list[Block] = [
        Table(
            title=f"{b.law_title(key)}: least-squares estimates",
            columns=tuple(columns),
            rows=tuple(rows),
            note=_estimator_note(stages, analytic),
        )
    ]
    flags: dict[str, list[str]] = {}
    for stage, fit in stages:
        for text in (*fit.flagged, *fit.notes):
            flags.setdefault(text, []).append(STAGE_WORDS.get(stage, stage))
    for text, where in flags.items():
        blocks.append(Alert(f"Law {key} ({', '.join(where)}): {text}"))
    return blocks


def _estimator_note(stages, analytic: bool) -> str:
    """What each column of the estimator table is (the stages present say which)."""
    if analytic:
        text = (
            "closed form: the law's closed-form V_c (its Hopf point) fitted to the data; "
            "simulation-refined: V_c predicted by simulating the law, started from the "
            "closed-form optimum."
        )
    else:
        text = "least squares: the simulated law fitted to all the data at once."
    if any(stage not in ("analytic", "simulation") for stage, _ in stages):
        text += (
            " Each step column: that velocity step's window of the record alone (from halfway "
            "through the slide before the change, assumed steady, to the next change)."
        )
    text += " ± is the standard error; the 95 % interval is the profile likelihood's."
    if analytic:
        text += " shift: change of the simulation-refined value from the closed form."
    return text


def _estimate_row(
    view: ParameterView, stages, si: bool, shift, analytic: bool = True
) -> tuple[str, ...]:
    cells = [f"{view.si_heading}, the fitted quantity" if si else view.heading]
    shown = []
    for _, fit in stages:
        e = fit.parameters.get(view.name)
        if e is None:
            cells += [MISSING, MISSING]
            shown.append(None)
            continue
        if si:
            value, err, (lo, hi) = e.value, e.stderr, e.ci95
        else:
            value = view.to_shown(e.value)
            err = view.shown_error(e.value, e.stderr)
            lo, hi = sorted(view.to_shown(np.asarray(e.ci95, float)).tolist())
        cells.append(format_measurement(value, err))
        finite = np.isfinite([lo, hi]).all()
        cells.append(fmt.format_bounds(lo, hi, precision=err) if finite else MISSING)
        shown.append(value)
    if not analytic:
        return tuple(cells)
    if shift is None and len(shown) >= 2 and shown[0] and shown[1] is not None:
        shift = shown[1] / shown[0] - 1.0  # simulation-refined against the closed form
    cells.append(fmt.format_percent(shift) if shift is not None else MISSING)
    return tuple(cells)


def _stage_statistics(stages, analytic: bool = True) -> list[tuple[str, ...]]:
    def row(label, values):
        out = [label]
        for v in values:
            out += [v, ""]
        return (*out, "") if analytic else tuple(out)

    rows = [
        row("χ² / points", [f"{format_number(f.chi2)} / {f.n_points}" for _, f in stages]),
        row("AIC", [format_number(f.aic) for _, f in stages]),
        row("BIC", [format_number(f.bic) for _, f in stages]),
    ]
    if any(f.noise is not None for _, f in stages):
        labels = [f.noise_label for _, f in stages if f.noise_label]
        rows.append(
            row(
                labels[0] if labels else "noise scale fitted from the residuals",
                [format_number(f.noise, 3) if f.noise is not None else MISSING for _, f in stages],
            )
        )
    pairs = list(dict.fromkeys(p for _, f in stages for p in f.correlations))
    for pair in pairs:
        a, _, c = pair.partition(":")
        rows.append(
            row(
                f"correlation of {a} and {c}",
                [format_number(f.correlations.get(pair), 2) for _, f in stages],
            )
        )
    checks = [f.emulator_check for _, f in stages]
    if any(c is not None for c in checks):
        rows.append(
            row(
                "V_c(up) emulator against direct simulation at the optimum",
                [
                    MISSING
                    if c is None
                    else (
                        "largest difference "
                        f"{fmt.format_number(100 * c.max_relative_difference, 2)} %"
                        if c.max_relative_difference is not None
                        else "not compared"
                    )
                    + f"; {c.points_outside_table} points outside its table"
                    for c in checks
                ],
            )
        )
    return rows


def _power_law_table(pl) -> Table:
    g = pl.gamma
    lo, hi = pl.k_range
    middle = float(np.sqrt(lo * hi))
    rows = [
        (
            "γ in V_c ∝ k^-γ (weighted straight line through ln V_c against ln k)",
            format_measurement(g.value, g.stderr),
            fmt.format_bounds(*g.ci95, precision=g.stderr),
        ),
        (
            "stiffness range of that line",
            f"{format_number(lo)} to {format_number(hi)} N/m ({pl.n_points} points)",
            "",
        ),
    ]
    for key, value in pl.local_exponents.items():
        rows.append(
            (
                f"local exponent −d ln V_c/d ln k of law {key} at k = "
                f"{format_number(middle, 3)} N/m",
                format_number(value, 3) if value is not None else "n/a (V_c = 0 there)",
                "",
            )
        )
    return Table(
        title="Power law of the data",
        columns=("quantity", "value", "95 % interval"),
        rows=tuple(rows),
        note="γ summarises the data by one straight line in log-log over the whole range, "
        "with the sign convention V_c ∝ k^-γ (γ > 0: V_c falls as k grows). A law's V_c(k) is "
        "curved (flat at small k, falling steeply towards k_max), so its local exponent, the "
        "slope −d ln V_c/d ln k of its simulation-refined fit at the geometric middle of the "
        "range, is not γ: compare it with the local slope of the data there.",
    )


def _stop_start_tables(b: Builder, path: str, estimates) -> list[Block]:
    first = estimates[0]
    n_rows = next((f.n_rows for f in b.result.files if f.path == path), None)
    points = f" for {n_rows} stop times" if n_rows else ""
    onset = first.onset_time
    step = Table(
        title=f"Stop-start onset: {file_name(path)}",
        columns=("quantity", "value"),
        rows=(
            (
                "onset stop time τ_N (half height of a step fitted in ln t_s; not t*)",
                format_measurement(onset.value, onset.stderr, "s"),
            ),
            (
                "height of the step (the spike at long stops)",
                f"{format_number(first.amplitude * 1e3)} mN",
            ),
            ("width of the step in ln t_s", format_number(first.width_ln_time, 3)),
            ("χ² of the step fit", f"{format_number(first.chi2_step)}{points}"),
        ),
        note="The step is a model of the data alone (no friction law); τ_N is its midpoint "
        "and ± its standard error. Height and width are the step's other two parameters.",
    )
    keys = [ss.model for ss in estimates]
    by_law = {ss.model: ss for ss in estimates}

    def cells(get):
        return tuple(get(by_law[k]) for k in keys)

    rows = [
        (
            "steady state θ_ss before the stop (refined V_c fit, at the sliding speed)",
            *cells(lambda s: format_number(s.theta_at_stop, 3)),
        ),
        (
            "τ from t*(θ_ss) = τ_N (eq. 5, the paper's estimator)",
            *cells(lambda s: _estimate_text(s.tau_from_tstar, "s")),
        ),
        (
            "τ fitted to the simulated stop-start protocol: the estimate",
            *cells(lambda s: _estimate_text(s.tau_simulation, "s")),
        ),
        (
            "χ² of that fit",
            *cells(
                lambda s: (
                    f"{format_number(s.chi2_simulation)}{points}"
                    if s.chi2_simulation is not None
                    else MISSING
                )
            ),
        ),
    ]
    in_posterior = [
        k
        for k in keys
        if any("stop" in p for p in getattr(b.result.models.get(k), "likelihood_parts", []))
    ]
    note = (
        "The estimate of τ from these data is the simulated protocol's fit: it models the "
        "stop, the healing and the restart. The t* row maps τ_N onto the healing time t* of "
        "eq. (5) at θ_0 = θ_ss, as the paper does; the onset is not t* in general, so the "
        "two differ. ± is each fit's standard error, with the other parameters held at the "
        "refined V_c fit (their errors are not propagated)."
    )
    if in_posterior:
        note += (
            " The posterior of law " + ", ".join(in_posterior) + " also includes these data "
            "(see its section)."
        )
    return [
        step,
        Table(
            title=f"Stop-start estimates of τ: {file_name(path)}",
            columns=("quantity", *(f"law {k}" for k in keys)),
            rows=tuple(rows),
            note=note,
        ),
    ]


def _estimate_text(estimate, unit: str) -> str:
    if estimate is None:
        return MISSING
    return format_measurement(estimate.value, estimate.stderr, unit)
