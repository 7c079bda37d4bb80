"""The report of a synthetic-validation pipeline: coverage, model choice, estimates/truth."""

from __future__ import annotations

from pathlib import Path


def write_validation_report(out: Path, payload: dict, results: list) -> Path:
    """report.html of a validation run (``results``: :class:`calib.pipeline.ReplicaResult`)."""
    import base64

    from calib.atomic import atomic_write_text
    from calib.presentation import format_number
    from calib.reporting.html import render_template

    names = sorted({n for r in results for n in r.truth})
    png = _estimates_figure(names, results)
    rows = [_replica_row(r, names) for r in results]
    design = payload["design"]
    html = render_template(
        "validation.html.j2",
        name=Path(payload["pipeline"]).stem,
        replicas=design["replicas"],
        n_k=len(design["stiffnesses"]),
        k_lo=format_number(min(design["stiffnesses"])),
        k_hi=format_number(max(design["stiffnesses"])),
        noise_pct=f"{100 * design['noise']:g}",
        settings=f"walkers {payload['fit_settings']['walkers']}, "
        f"{payload['fit_settings']['temperatures']} temperatures",
        names=names,
        summary=payload["summary"],
        fmt=lambda x: "-" if x is None else f"{x:.0%}",
        figure=base64.b64encode(png).decode("ascii"),
        rows=rows,
    )
    return atomic_write_text(out / "report.html", html)


def _estimates_figure(names: list[str], results: list) -> bytes:
    """PNG of each parameter's estimate over its truth, one panel per parameter, one
    point (median, 95 % interval) per replica, coloured by the true law."""
    import numpy as np
    from matplotlib.figure import Figure

    from calib.reporting.figures import to_png
    from calib.reporting.style import report_style

    with report_style():
        fig = Figure(figsize=(3.5 * max(len(names), 1), 3.4), layout="constrained")
        axes = np.atleast_1d(fig.subplots(1, max(len(names), 1), sharey=True))
        for ax, name in zip(axes, names, strict=False):
            _plot_estimates(ax, name, results)
        return to_png(fig, dpi=100)


def _plot_estimates(ax, name: str, results: list) -> None:
    """One panel of :func:`_estimates_figure`: parameter ``name`` of every replica."""
    import numpy as np

    from calib.reporting.style import law_colour

    for i, r in enumerate(results):
        e = r.estimates.get(r.true_model, {}).get(name)
        if e is None or name not in r.truth:
            continue
        t = r.truth[name]
        ax.errorbar(
            i,
            e["median"] / t,
            yerr=[[(e["median"] - e["q025"]) / t], [(e["q975"] - e["median"]) / t]],
            fmt="o",
            color=law_colour(r.true_model),
            label=f"truth: law {r.true_model}",
        )
    ax.axhline(1.0, color="black", lw=0.8)
    ax.set_title(f"{name}: estimate / truth")
    ax.set_xlabel("replica")
    ax.set_xticks(np.arange(len(results)))
    handles, labels = ax.get_legend_handles_labels()
    unique = dict(zip(labels, handles, strict=True))
    if unique:
        ax.legend(unique.values(), unique.keys())


def _replica_row(r, names: list[str]) -> dict:
    """The table row of replica ``r``: truth and estimate of each parameter of ``names``
    (with whether its interval covers the truth), Bayes factors and the law picked."""
    from calib.laws import get_law
    from calib.presentation import format_interval, format_number, shown_interval

    law = get_law(r.true_model)
    own = r.estimates.get(r.true_model, {})
    cells = []
    for name in names:
        e = own.get(name)
        if e is None or name not in r.truth:
            cells.append(("-", "-", True))
            continue
        spec = law.spec(name)
        _, m, lo, hi, unit = shown_interval(spec, e["median"], e["q025"], e["q975"])
        _, t, _, _, _ = shown_interval(spec, r.truth[name], r.truth[name], r.truth[name])
        cells.append(
            (format_number(t), format_interval(m, lo, hi, unit), r.covered.get(name, False))
        )
    return {
        "true_model": r.true_model,
        "replica": r.replica,
        "cells": cells,
        "bayes": ", ".join(f"{k}: {format_number(v, 3)}" for k, v in r.log_bayes_factors.items())
        or "-",
        "picked": r.picked or "-",
        "pick_ok": bool(r.correct_model),
    }
