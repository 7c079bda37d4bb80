"""The Bayesian part of the report: each law's posterior and figures, the verdict,
the evidence and the MCMC diagnostics."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
import pandas as pd

from calib import presentation as fmt
from calib.presentation import format_measurement
from calib.reporting import figures
from calib.reporting.blocks import (
    Alert,
    Block,
    FigureBlock,
    Section,
    Table,
    Verdict,
)
from calib.reporting.builder import (
    EXTRA_WORDS,
    KASS_RAFTERY,
    MISSING,
    NON_PARAMETER_COLUMNS,
    Builder,
    format_number,
    format_value,
    sampled_label,
    yes_no,
)

__all__ = ["diagnostics_section", "evidence_section", "law_section", "verdict"]

# ---------------------------------------------------------------------- posteriors


def _parameter_columns(samples: pd.DataFrame) -> list[str]:
    return [c for c in samples.columns if figures.split_column(c)[0] not in NON_PARAMETER_COLUMNS]


def law_section(b: Builder, key: str, model) -> Section:
    units = {n: p.unit for n, p in model.parameters.items()}
    views = b.views(key, model.parameters, units)
    rows, outside = [], []
    for name, p in model.parameters.items():
        view = views[name]
        best_out = not (p.q025 <= p.best_fit <= p.q975)
        if best_out:
            outside.append(view.label)
        for si in (False, True) if view.converted else (False,):
            best = view.at_precision_of(p.best_fit, p.median, p.q025, p.q975, si=si)
            rows.append(
                (
                    f"{view.si_heading}, the fitted quantity" if si else view.heading,
                    (view.si_interval if si else view.interval)(p.median, p.q025, p.q975, False),
                    best + (" (outside the 95 % interval)" if best_out else ""),
                )
            )
    blocks: list[Block] = [
        Table(
            title="Posterior",
            columns=("parameter", "median [95 % credible interval]", "best fit"),
            rows=tuple(rows),
            note="best fit: the point of largest posterior density found by the run.",
        ),
        Table(
            columns=("", ""),
            rows=(
                (
                    "χ² at the best fit",
                    f"{format_number(model.chi2)} for {model.n_data} data points",
                ),
                ("likelihood", ", ".join(model.likelihood_parts) or MISSING),
                ("converged", yes_no(not fmt.convergence_problems(model))),
            ),
        ),
    ]
    if outside:
        blocks.append(
            Alert(
                f"Law {key}: the best fit of {', '.join(outside)} lies outside its 95 % credible "
                "interval: the chains and the best point found disagree (a second mode, or "
                "chains that did not reach the optimum)."
            )
        )
    problems = fmt.convergence_problems(model)
    if problems:
        blocks.append(
            Alert(
                f"Law {key}: NOT converged ({'; '.join(problems)}); treat these numbers with care.",
                "error",
            )
        )
    blocks += _law_figures(b, key, model, views)
    return Section(f"law-{key}", b.law_title(key), tuple(blocks))


def _law_figures(b: Builder, key: str, model, views) -> list[Block]:
    blocks: list[Block] = []
    samples = b.run.samples.get(key)
    if samples is not None:
        block = _corner(b, key, model, samples)
        blocks += [block] if block else []
    predictive = b.run.predictive
    if predictive is not None and any(f"_{key}_median" in c for c in predictive.columns):
        vc = b.vc_tables()
        block = b.figure(
            f"predictive_{key}",
            f"Law {key}: posterior-predictive V_c(k)",
            _predictive_caption(predictive, key),
            lambda: figures.predictive_figure(
                predictive, key, vc, b.colours[key], f"Law {key}: posterior-predictive $V_c(k)$"
            ),
        )
        blocks += [block] if block else []
    fit = b.run.stop_start_fit
    if fit is not None and f"spike_{key} [N]" in fit.columns:
        ss = b.stop_start_tables()
        others = [k for k in b.laws if k != key and f"spike_{k} [N]" in fit.columns]
        block = b.figure(
            f"stop_start_fit_{key}",
            f"Law {key}: stop-start fit",
            f"Stop-start spikes with the curve of law {key} at its simulation-based τ (its "
            "other parameters at the refined V_c fit)"
            + (f"; dashed: law {', '.join(others)}." if others else "."),
            lambda: figures.stop_start_fit_figure(
                fit, key, b.colours, ss, f"Law {key}: stop-start fit"
            ),
        )
        blocks += [block] if block else []
    return blocks


def _corner(b: Builder, key: str, model, samples: pd.DataFrame) -> FigureBlock | None:
    columns = _parameter_columns(samples)
    if not columns:
        return None
    names = [figures.split_column(c)[0] for c in columns]
    units = {n: figures.split_column(c)[1] for n, c in zip(names, columns, strict=True)}
    views = b.views(key, names, units)
    values = np.column_stack(
        [views[n].to_shown(samples[c].to_numpy(float)) for n, c in zip(names, columns, strict=True)]
    )
    truths = [
        views[n].to_shown(model.parameters[n].best_fit) if n in model.parameters else None
        for n in names
    ]
    titles = []
    for n, column in zip(names, values.T, strict=True):
        view = views[n]
        if n in model.parameters:
            p = model.parameters[n]
            interval = view.interval(p.median, p.q025, p.q975, unit=False)
        else:
            q = np.quantile(column[np.isfinite(column)], [0.025, 0.5, 0.975])
            interval = fmt.format_interval(q[1], q[0], q[2])
        titles.append(f"{view.heading}\n{interval}")
    converted = [
        f"{v.heading} is shown for the fitted {v.si_heading}" for v in views.values() if v.converted
    ]
    caption = (
        f"{len(samples)} posterior samples of law {key}; dashed lines: 2.5, 50 and 97.5 % "
        "quantiles (the panel titles: median [95 % interval]); black lines: the best fit."
        + (" " + "; ".join(converted) + "." if converted else "")
    )
    return b.figure(
        f"corner_{key}",
        f"Law {key}: posterior",
        caption,
        lambda: figures.corner_figure(
            values,
            [views[n].heading for n in names],
            b.colours[key],
            f"Law {key}: posterior",
            truths if any(t is not None for t in truths) else None,
            titles,
        ),
        tight=True,
    )


def _predictive_caption(predictive: pd.DataFrame, key: str) -> str:
    directions = [d for d in ("up", "down") if f"Vc_{d}_{key}_median [m/s]" in predictive]
    styles = {"up": "solid", "down": "dashed"}
    curves = "; ".join(f"{styles[d]}: median of {figures.DIRECTION_WORDS[d]}" for d in directions)
    text = f"Shaded: 95 % posterior-predictive bands; {curves}"
    if any(f"Vc_{d}_{key}_analytic [m/s]" in predictive for d in directions):
        text += "; dotted: the law's closed form at its simulation-refined estimates"
    return (
        text + "; points: the data. Lower panel: (data − median)/σ, σ the measurement error "
        "(without one, the half-width of the band/1.96)."
    )


# ----------------------------------------------------------------- evidence, verdict


def verdict(b: Builder) -> Verdict | None:
    r = b.result
    if not r.models and not r.bayes_factors:
        return None
    headlines = []
    for pair, bf in r.bayes_factors.items():
        first, _, second = pair.partition("_vs_")
        text = (
            f"ln B({first} vs {second}) = {format_measurement(bf.log, bf.err)} — law "
            f"{bf.favoured} favoured — {bf.wording}"
        )
        if not fmt.bayes_factor_is_decided(bf):
            text += " — but its error exceeds |ln B|: this run does not tell the laws apart"
        headlines.append(text)
    if not headlines:
        for key in b.laws:
            model = r.models.get(key)
            if model is not None:
                headlines.append(
                    f"law {key}: ln Z = "
                    + format_measurement(model.log_evidence, model.log_evidence_err)
                )
    statements = []
    for key in b.laws:
        model = r.models.get(key)
        if model is None:
            continue
        problems = fmt.convergence_problems(model)
        if problems:
            statements.append(Alert(f"Law {key}: NOT converged — {'; '.join(problems)}", "error"))
        else:
            checks = [c.name for c in fmt.convergence_checks(model)]
            how = f"every check passed ({', '.join(checks)})" if checks else "by the sampler's rule"
            statements.append(Alert(f"Law {key}: converged, {how}", "ok"))
        for gap in fmt.evidence_disagreements(model):
            statements.append(Alert(f"Law {key}: the evidence estimates disagree: {gap}", "error"))
    return Verdict(
        headlines=tuple(headlines),
        statements=tuple(statements),
        source=f"Bayes factors and wording as computed by the run; scale of {KASS_RAFTERY}",
    )


def evidence_section(b: Builder, verdict: Verdict | None) -> Section:
    r = b.result
    models = {key: r.models[key] for key in b.laws if key in r.models}
    methods = list(
        dict.fromkeys(name for m in models.values() for name, _, _ in m.evidence.estimates())
    )
    rows, ladders = [], {}
    for key, model in models.items():
        ev = model.evidence
        found = {name: (v, e) for name, v, e in ev.estimates()}
        cells = [
            (
                format_measurement(*found[m])
                if found[m][1] is not None
                else format_number(found[m][0], 5)
            )
            if m in found
            else MISSING
            for m in methods
        ]
        rows.append(
            (
                f"law {key}",
                format_measurement(model.log_evidence, model.log_evidence_err),
                ev.method,
                *cells,
                format_number(ev.bic, 5),
            )
        )
        if ev.ladder is not None:
            beta = np.asarray(ev.ladder.beta, float)
            mean = np.asarray(ev.ladder.mean_log_likelihood, float)
            err = np.asarray(ev.ladder.err, float)
            if beta.size > 1 and beta.size == mean.size:
                ladders[key] = figures.LadderCurve(
                    beta, mean, err if err.size == beta.size else None, b.colours[key]
                )
    blocks: list[Block] = [verdict] if verdict is not None else []
    blocks.append(
        Table(
            title="Log-evidence ln Z per law",
            columns=("law", "ln Z (adopted)", "adopted method", *methods, "BIC"),
            rows=tuple(rows),
            note="The adopted ln Z is that of the method named (thermodynamic integration "
            "over the temperature ladder, or importance sampling from Student-t proposals "
            "fitted to the posterior ensembles, when every likelihood evaluation simulates). "
            "Nested sampling (dynesty), when run, reaches ln Z without the ladder: it is "
            "the independent check of thermodynamic integration. Laplace (a Gaussian at the "
            "mode) and BIC (-BIC/2) are approximations without errors, for comparison.",
        )
    )
    if r.bayes_factors:
        blocks.append(
            Table(
                title="Bayes factors",
                columns=("pair", "ln B", "favoured", "wording"),
                wrap_last=True,
                rows=tuple(
                    (
                        pair.replace("_vs_", " vs "),
                        format_measurement(bf.log, bf.err),
                        f"law {bf.favoured}",
                        bf.wording,
                    )
                    for pair, bf in r.bayes_factors.items()
                ),
            )
        )
    if ladders:
        block = b.figure(
            "ti_integrand",
            "Thermodynamic-integration integrand",
            "Mean log-likelihood against inverse temperature β; ln Z is its integral over "
            "β from 0 to 1.",
            lambda: figures.thermodynamic_integrand_figure(ladders),
        )
        blocks += [block] if block else []
    else:
        b.missing.append("no temperature ladder: no thermodynamic-integration plot")
    return Section("evidence", "Evidence and Bayes factors", tuple(blocks))


# --------------------------------------------------------------------- diagnostics


def diagnostics_section(b: Builder) -> Section:
    blocks: list[Block] = []
    n_tau = b.result.settings.get("n_tau")
    for key in b.laws:
        model = b.result.models.get(key)
        if model is None:
            continue
        d = model.diagnostics
        ti = model.evidence.thermodynamic
        rows = [
            ("converged", yes_no(not fmt.convergence_problems(model))),
            ("posterior sampler", d.message or MISSING),
            ("evidence", d.evidence_message or MISSING),
            ("mean acceptance fraction", format_number(d.acceptance_fraction, 2)),
            ("steps", str(d.n_steps)),
            (
                "chain length / autocorrelation time",
                format_number(d.chain_over_tau, 3)
                + (f" (required: {format_value(n_tau)})" if n_tau is not None else ""),
            ),
        ]
        rows += [
            (f"autocorrelation time of {sampled_label(n)} [steps]", format_number(v, 3))
            for n, v in d.autocorr_time.items()
        ]
        if ti is not None:
            rows.append(
                (
                    "error of ln Z by thermodynamic integration",
                    f"{format_number(ti.err, 2)} (Monte Carlo {format_number(ti.mc_err, 2)}, "
                    f"discretisation of the ladder {format_number(ti.discretisation_err, 2)})",
                )
            )
        ns = d.extra.get("nested_sampling")
        if ns:
            rows.append(
                (
                    "nested sampling against thermodynamic integration",
                    f"ln Z {format_measurement(ns['log_evidence'], ns['error'])} "
                    f"({ns['n_live']} live points, {ns['n_calls']} calls); "
                    + (
                        "not compared (one of the two has no estimate or no error)"
                        if ns.get("agree") is None
                        else f"differ by {format_number(ns['sigmas'], 2)} combined standard "
                        "errors: " + ("agree" if ns["agree"] else "DISAGREE")
                    ),
                )
            )
        for i, p in enumerate(model.evidence.importance_details.get("proposals", ()), 1):
            rows.append(
                (
                    f"importance sampling, proposal {i}",
                    f"ln Z {format_measurement(p['log_evidence'], p['error'])}, Pareto k "
                    f"{format_number(p['pareto_k'], 2)}, effective draws "
                    f"{format_number(p['ess'], 3)} of {p['n_draws']}",
                )
            )
        if b.result.power_law is not None:  # the V_c(k) data went through the emulator
            rows.append(
                (
                    "V_c(up) emulator: evaluations outside its table",
                    str(d.emulator_points_outside_table),
                )
            )
        rows += _extra_rows(d.extra)
        rows += [
            (
                f"check: {c.name}",
                ("passed" if c.passed else "FAILED" if c.passed is False else "not judged")
                + (f": {c.message}" if c.message else ""),
            )
            for c in fmt.convergence_checks(model)
        ]
        blocks.append(Table(title=f"Law {key}", columns=("", ""), rows=tuple(rows), wrap_last=True))
        chain = b.run.chains.get(key)
        if chain is not None:
            block = _trace(b, key, model, chain)
            blocks += [block] if block else []
    return Section("diagnostics", "MCMC diagnostics", tuple(blocks))


def _extra_rows(extra: Mapping[str, Any]) -> list[tuple[str, str]]:
    rows = []
    for name, value in extra.items():
        if name in ("convergence", "nested_sampling"):  # rendered on their own rows
            continue
        label = EXTRA_WORDS.get(name, name.replace("_", " "))
        if name == "stop_start_surrogate_error" and isinstance(value, int | float):
            text = f"{format_number(100 * value, 2)} % of the largest spike"
        elif isinstance(value, Mapping) and isinstance(value.get("message"), str):
            text = value["message"]  # a record of the fit that states its finding
        else:
            text = format_value(value)
        rows.append((label, text))
    return rows


def _trace(b: Builder, key: str, model, chain) -> FigureBlock | None:
    """The walkers in physical units, as the law shows them (log axes for parameters
    the sampler moves in log10)."""
    n_dim = chain.chain.shape[2]
    names = list(model.parameters)
    sampled = list(model.diagnostics.autocorr_time)
    units = {n: p.unit for n, p in model.parameters.items()}
    views = b.views(key, names, units)
    series = []
    if len(names) == n_dim and len(sampled) == n_dim:
        for i, (name, coordinate) in enumerate(zip(names, sampled, strict=True)):
            x = chain.chain[:, :, i]
            log = coordinate == f"log10_{name}"
            if not log and coordinate != name:
                break
            physical = 10.0**x if log else x
            view = views[name]
            series.append(figures.TraceSeries(view.heading, view.to_shown(physical), log))
    if len(series) != n_dim:
        b.problems.append(
            f"chains.h5: law {key}'s chain has {n_dim} coordinates that do not match its "
            f"parameters {names}; the trace shows the sampler's raw coordinates"
        )
        series = [
            figures.TraceSeries(f"coordinate {i} (as sampled)", chain.chain[:, :, i])
            for i in range(n_dim)
        ]
    series.append(figures.TraceSeries("ln posterior", chain.log_prob))
    return b.figure(
        f"trace_{key}",
        f"Law {key}: traces",
        f"Walker positions and log-posterior against step for law {key}, in the units "
        "stated (parameters the sampler moves in log10 are drawn on log axes).",
        lambda: figures.trace_figure(series, b.colours[key], f"Law {key}: MCMC traces"),
    )
