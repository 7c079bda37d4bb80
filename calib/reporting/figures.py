"""The report's figures, each built on its own :class:`matplotlib.figure.Figure`.

No pyplot: figures hold no global state, need no ``close`` and are drawn with the Agg
canvas whatever backend the user has chosen. Each function takes arrays already read
(SI units), returns a Figure, and never fits or simulates; :func:`to_png` renders one.
Display units are chosen for readability (V_c in µm/s, spikes in mN) and named on
every axis.
"""

from __future__ import annotations

import io
from collections.abc import Mapping, Sequence

import numpy as np
import pandas as pd
from matplotlib import ticker
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from calib.reporting.style import (
    DIRECTION_COLOURS,
    DIRECTION_MARKERS,
    DPI,
    FIGSIZE,
    MODEL_COLOURS,
    OKABE_ITO,
    report_style,
)

__all__ = [
    "corner_figure",
    "data_stop_start_figure",
    "data_vc_figure",
    "parameter_label",
    "predictive_figure",
    "stop_start_fit_figure",
    "thermodynamic_integrand_figure",
    "to_png",
    "trace_figure",
]

#: factor from SI to display unit, and the display unit's name
VELOCITY_SCALE, VELOCITY_UNIT = 1e6, "µm/s"
FORCE_SCALE, FORCE_UNIT = 1e3, "mN"

K_LABEL = "stiffness k [N/m]"
VC_LABEL = f"critical velocity $V_c$ [{VELOCITY_UNIT}]"
STOP_LABEL = "stop time $t_s$ [s]"
SPIKE_LABEL = f"friction spike $\\Delta F$ [{FORCE_UNIT}]"

#: symbols of known parameters in plot labels
_SYMBOLS = {"tau": r"$\tau$", "alpha": r"$\alpha$", "sigma_rel": r"$\sigma_{\rm rel}$"}

#: at most this many posterior samples go into a corner plot (random thinning, seeded)
MAX_CORNER_SAMPLES = 20_000
#: at most this many walkers are drawn in a trace plot
MAX_TRACE_WALKERS = 32


def to_png(fig: Figure, dpi: int = DPI) -> bytes:
    """The PNG bytes of ``fig`` at ``dpi`` dots per inch."""
    FigureCanvasAgg(fig)
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=dpi)
    fig.clear()
    return buffer.getvalue()


def split_column(column: str) -> tuple[str, str]:
    """``"tau [s]"`` -> ``("tau", "s")``; a column without a unit gives ``(name, "")``."""
    name, _, rest = column.partition(" [")
    return name.strip(), rest.rstrip("]").strip() if rest else ""


def parameter_label(column: str, unit: str | None = None) -> str:
    """Plot label of a sample column: its symbol when known, and its unit (or ``unit``)."""
    name, column_unit = split_column(column)
    unit = column_unit if unit is None else unit
    symbol = _SYMBOLS.get(name, name.replace("_", r"\_"))
    return f"{symbol} [{unit}]" if unit else symbol


#: SI unit -> (factor, display unit) candidates, largest factor first
_DISPLAY_UNITS = {
    "1/m": ((1e-6, "1/µm"), (1e-3, "1/mm")),
    "m": ((1e9, "nm"), (1e6, "µm"), (1e3, "mm")),
    "m/s": ((1e9, "nm/s"), (1e6, "µm/s"), (1e3, "mm/s")),
    "N": ((1e6, "µN"), (1e3, "mN")),
}


def display_unit(unit: str, typical: float) -> tuple[float, str]:
    """Factor and unit that put ``typical`` (in SI ``unit``) between 0.1 and 1000.

    A unit without known multiples is kept as it is (factor 1).
    """
    if not np.isfinite(typical) or typical == 0 or 0.1 <= abs(typical) < 1000:
        return 1.0, unit
    for factor, name in _DISPLAY_UNITS.get(unit, ()):
        if 0.1 <= abs(typical) * factor < 1000:
            return factor, name
    return 1.0, unit


class _PlainLogFormatter(ticker.LogFormatter):
    """Log-axis labels as plain numbers (0.2, 3, 1e+04) instead of 2e-01 or 3x10^0."""

    def _num_to_string(self, x, vmin, vmax):
        return f"{x:.3g}"


def _plain_log_labels(axis) -> None:
    """Label a log axis with plain numbers; minor ticks too when it spans few decades."""
    axis.set_major_formatter(_PlainLogFormatter(labelOnlyBase=False))
    axis.set_minor_formatter(_PlainLogFormatter(labelOnlyBase=False, minor_thresholds=(1.2, 0.5)))


def _new_figure(figsize: tuple[float, float] = FIGSIZE) -> Figure:
    return Figure(figsize=figsize, dpi=DPI, layout="constrained")


def _vc_points(table: pd.DataFrame) -> dict[str, tuple[np.ndarray, np.ndarray, np.ndarray | None]]:
    """Per direction: k [N/m], V_c [m/s] and its error (or None)."""
    directions = (
        table["direction"].astype(str).str.strip().str.lower()
        if "direction" in table.columns
        else pd.Series(["up"] * len(table), index=table.index)
    )
    points = {}
    for direction in sorted(set(directions), key=lambda d: (d != "up", d != "down", d)):
        rows = table[directions == direction]
        err = rows["Vc_err [m/s]"].to_numpy(float) if "Vc_err [m/s]" in rows else None
        points[direction] = (rows["k [N/m]"].to_numpy(float), rows["Vc [m/s]"].to_numpy(float), err)
    return points


def _plot_vc_data(ax, table: pd.DataFrame, label_prefix: str = "") -> None:
    for direction, (k, vc, err) in _vc_points(table).items():
        yerr = None if err is None else err * VELOCITY_SCALE
        ax.errorbar(
            k,
            vc * VELOCITY_SCALE,
            yerr=yerr,
            linestyle="none",
            marker=DIRECTION_MARKERS.get(direction, "^"),
            color=DIRECTION_COLOURS.get(direction, OKABE_ITO["orange"]),
            markerfacecolor="white" if direction == "down" else None,
            label=f"{label_prefix}data, {direction}",
            zorder=3,
        )


def data_vc_figure(tables: Sequence[tuple[str, pd.DataFrame]]) -> Figure:
    """Measured V_c(k) on log-log axes, sweeps up and down distinguished.

    Parameters
    ----------
    tables : sequence of (str, pandas.DataFrame)
        File name and SI table with ``k [N/m]``, ``Vc [m/s]`` and optionally
        ``Vc_err [m/s]`` and ``direction``.
    """
    with report_style():
        fig = _new_figure()
        ax = fig.add_subplot()
        for name, table in tables:
            _plot_vc_data(ax, table, label_prefix=f"{name}: " if len(tables) > 1 else "")
        ax.set_xscale("log")
        ax.set_yscale("log")
        _plain_log_labels(ax.yaxis)
        ax.set_xlabel(K_LABEL)
        ax.set_ylabel(VC_LABEL)
        ax.set_title("Critical velocity of the stick-slip transition")
        ax.legend()
    return fig


def data_stop_start_figure(tables: Sequence[tuple[str, pd.DataFrame]]) -> Figure:
    """Measured stop-start spikes against stop time (log x).

    Parameters
    ----------
    tables : sequence of (str, pandas.DataFrame)
        File name and SI table with ``stop_time [s]``, ``spike [N]`` and optionally
        ``spike_err [N]``.
    """
    with report_style():
        fig = _new_figure()
        ax = fig.add_subplot()
        for name, table in tables:
            _plot_spikes(ax, table, label=name)
        ax.set_xscale("log")
        ax.set_xlabel(STOP_LABEL)
        ax.set_ylabel(SPIKE_LABEL)
        ax.set_title("Stop-start friction spikes")
        ax.legend()
    return fig


def _plot_spikes(ax, table: pd.DataFrame, label: str) -> None:
    err = table["spike_err [N]"].to_numpy(float) * FORCE_SCALE if "spike_err [N]" in table else None
    ax.errorbar(
        table["stop_time [s]"].to_numpy(float),
        table["spike [N]"].to_numpy(float) * FORCE_SCALE,
        yerr=err,
        linestyle="none",
        marker="o",
        color=OKABE_ITO["black"],
        label=label,
        zorder=3,
    )


def corner_figure(
    samples: pd.DataFrame, model: str, truths: Sequence[float | None] | None = None
) -> Figure:
    """Corner plot of one model's posterior samples (the ``corner`` package).

    Parameters
    ----------
    samples : pandas.DataFrame
        One column per parameter (``name [unit]``); ``log_likelihood`` and other
        bookkeeping columns are dropped by the caller.
    model : str
        "I" or "II" (sets the colour).
    truths : sequence of float or None, optional
        Best-fit values marked on the plot, one per column (None: not marked).
    """
    import corner

    values = samples.to_numpy(float)
    values = values[np.all(np.isfinite(values), axis=1)]
    if len(values) > MAX_CORNER_SAMPLES:
        rng = np.random.default_rng(0)
        values = values[rng.choice(len(values), MAX_CORNER_SAMPLES, replace=False)]
    # SI values like alpha ~ 1e6 1/m are shown as 1/um, without corner's offset text
    factors, labels = [], []
    for i, column in enumerate(samples.columns):
        factor, unit = display_unit(split_column(column)[1], float(np.median(values[:, i])))
        factors.append(factor)
        labels.append(parameter_label(column, unit))
    values = values * np.asarray(factors)
    if truths is not None:
        truths = [None if t is None else t * f for t, f in zip(truths, factors, strict=True)]
    n_dim = values.shape[1]
    size = max(FIGSIZE[1] * 1.2, 2.1 * n_dim)
    with report_style():
        fig = Figure(figsize=(size, size), dpi=DPI)
        colour = MODEL_COLOURS.get(model, OKABE_ITO["black"])
        corner.corner(
            values,
            fig=fig,
            labels=labels,
            quantiles=[0.025, 0.5, 0.975],
            show_titles=True,
            title_fmt=".3g",
            title_kwargs={"fontsize": 9},
            label_kwargs={"fontsize": 10},
            color=colour,
            truths=list(truths) if truths is not None else None,
            truth_color=OKABE_ITO["orange"],
            use_math_text=True,
            max_n_ticks=4,
        )
        for ax in fig.axes:
            ax.grid(False)
        fig.subplots_adjust(left=0.13, bottom=0.12, right=0.97, top=0.86, wspace=0.08, hspace=0.08)
        fig.suptitle(f"Model {model}: posterior (dashed: 2.5, 50, 97.5 % quantiles)", y=0.985)
    return fig


def _interp_loglog(x_new: np.ndarray, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Interpolate positive y(x) linearly in log-log; NaN outside the grid."""
    order = np.argsort(x)
    x, y = x[order], y[order]
    good = (x > 0) & (y > 0) & np.isfinite(y)
    if good.sum() < 2:
        return np.full(x_new.shape, np.nan)
    out = np.exp(
        np.interp(np.log(x_new), np.log(x[good]), np.log(y[good]), left=np.nan, right=np.nan)
    )
    return out


def predictive_figure(
    predictive: pd.DataFrame, model: str, tables: Sequence[tuple[str, pd.DataFrame]]
) -> Figure:
    """Posterior-predictive V_c(k) bands of one model over the data, with residuals.

    Parameters
    ----------
    predictive : pandas.DataFrame
        ``k [N/m]`` and ``Vc_{d}_{model}_{median,q025,q975,analytic} [m/s]`` for d in
        up, down (any may be absent).
    model : str
        "I" or "II".
    tables : sequence of (str, pandas.DataFrame)
        The measured V_c tables (see :func:`data_vc_figure`).

    Notes
    -----
    The residual panel shows (V_c,data - V_c,median) / sigma with sigma the
    measurement error (or, without one, the half-width of the 95 % band).
    """
    k = predictive["k [N/m]"].to_numpy(float)
    with report_style():
        fig = _new_figure((FIGSIZE[0], FIGSIZE[1] * 1.35))
        ax, ax_res = fig.subplots(2, 1, sharex=True, height_ratios=[3, 1])
        line_styles = {"up": "-", "down": "--"}
        colour = MODEL_COLOURS.get(model, OKABE_ITO["black"])
        for direction in ("up", "down"):
            column = f"Vc_{direction}_{model}_{{}} [m/s]"
            if column.format("median") not in predictive:
                continue
            median = predictive[column.format("median")].to_numpy(float)
            if column.format("q025") in predictive and column.format("q975") in predictive:
                ax.fill_between(
                    k,
                    predictive[column.format("q025")].to_numpy(float) * VELOCITY_SCALE,
                    predictive[column.format("q975")].to_numpy(float) * VELOCITY_SCALE,
                    color=colour,
                    alpha=0.18 if direction == "up" else 0.10,
                    linewidth=0,
                    label=f"95 % band, {direction}",
                )
            ax.plot(
                k,
                median * VELOCITY_SCALE,
                color=colour,
                linestyle=line_styles[direction],
                label=f"posterior median, {direction}",
            )
            if column.format("analytic") in predictive:
                ax.plot(
                    k,
                    predictive[column.format("analytic")].to_numpy(float) * VELOCITY_SCALE,
                    color=OKABE_ITO["orange"],
                    linestyle=":",
                    linewidth=1.3,
                    label=f"closed-form best fit, {direction}",
                )
        for _, table in tables:
            _plot_vc_data(ax, table)
            for direction, (k_data, vc, err) in _vc_points(table).items():
                column = f"Vc_{direction}_{model}_{{}} [m/s]"
                if column.format("median") not in predictive:
                    continue
                median = _interp_loglog(
                    k_data, k, predictive[column.format("median")].to_numpy(float)
                )
                if err is None:
                    if column.format("q975") not in predictive:
                        continue
                    lo = _interp_loglog(
                        k_data, k, predictive[column.format("q025")].to_numpy(float)
                    )
                    hi = _interp_loglog(
                        k_data, k, predictive[column.format("q975")].to_numpy(float)
                    )
                    err = (hi - lo) / (2 * 1.96)
                ax_res.plot(
                    k_data,
                    (vc - median) / err,
                    linestyle="none",
                    marker=DIRECTION_MARKERS.get(direction, "^"),
                    color=DIRECTION_COLOURS.get(direction, OKABE_ITO["orange"]),
                    markerfacecolor="white" if direction == "down" else None,
                )
        ax.set_xscale("log")
        ax.set_yscale("log")
        _plain_log_labels(ax.yaxis)
        ax.set_ylabel(VC_LABEL)
        ax.set_title(f"Model {model}: posterior-predictive $V_c(k)$")
        ax.legend(fontsize=8, ncols=2)
        ax_res.axhline(0.0, color=OKABE_ITO["black"], linewidth=0.8)
        for level in (-2.0, 2.0):
            ax_res.axhline(level, color=OKABE_ITO["black"], linewidth=0.6, linestyle=":")
        ax_res.set_xlabel(K_LABEL)
        ax_res.set_ylabel("residual [σ]")
    return fig


def stop_start_fit_figure(
    fit: pd.DataFrame, model: str, tables: Sequence[tuple[str, pd.DataFrame]]
) -> Figure:
    """The stop-start spikes with one model's fitted curve (the other model faint).

    Parameters
    ----------
    fit : pandas.DataFrame
        ``stop_time [s]`` and ``spike_{M} [N]`` per model M.
    model : str
        The model to highlight.
    tables : sequence of (str, pandas.DataFrame)
        Measured stop-start tables (see :func:`data_stop_start_figure`).
    """
    stop_time = fit["stop_time [s]"].to_numpy(float)
    order = np.argsort(stop_time)
    with report_style():
        fig = _new_figure()
        ax = fig.add_subplot()
        for other, colour in MODEL_COLOURS.items():
            column = f"spike_{other} [N]"
            if column not in fit:
                continue
            highlighted = other == model
            ax.plot(
                stop_time[order],
                fit[column].to_numpy(float)[order] * FORCE_SCALE,
                color=colour,
                alpha=1.0 if highlighted else 0.45,
                linestyle="-" if highlighted else "--",
                label=f"model {other}",
                zorder=4 if highlighted else 2,
            )
        for name, table in tables:
            _plot_spikes(ax, table, label=name)
        ax.set_xscale("log")
        ax.set_xlabel(STOP_LABEL)
        ax.set_ylabel(SPIKE_LABEL)
        ax.set_title(f"Model {model}: stop-start fit")
        ax.legend()
    return fig


def thermodynamic_integrand_figure(ladders: Mapping[str, Mapping[str, Sequence[float]]]) -> Figure:
    """Thermodynamic-integration integrand: mean log-likelihood against beta.

    Parameters
    ----------
    ladders : mapping of str to mapping
        Per model: ``beta``, ``mean_log_likelihood`` and optionally ``err`` (same length).

    Notes
    -----
    log Z = integral over beta in [0, 1] of <ln L>_beta. The x axis is symmetric-log,
    linear below the smallest positive beta, so that beta = 0 is shown with the
    geometric ladder; the y axis turns symmetric-log when <ln L> spans more than three
    decades, as it does near the prior.
    """
    with report_style():
        fig = _new_figure()
        ax = fig.add_subplot()
        smallest_beta, extremes = [], []
        for model, ladder in ladders.items():
            beta = np.asarray(ladder["beta"], dtype=float)
            mean = np.asarray(ladder["mean_log_likelihood"], dtype=float)
            err = ladder.get("err")
            err = None if err is None or len(err) != len(beta) else np.asarray(err, dtype=float)
            order = np.argsort(beta)
            colour = MODEL_COLOURS.get(model, OKABE_ITO["black"])
            ax.errorbar(
                beta[order],
                mean[order],
                yerr=None if err is None else err[order],
                marker="o",
                markersize=3.5,
                color=colour,
                label=f"model {model}",
            )
            positive = beta[beta > 0]
            if positive.size:
                smallest_beta.append(positive.min())
            extremes.extend(np.abs(mean[np.isfinite(mean)]).tolist())
        linthresh = min(smallest_beta) if smallest_beta else 1e-3
        ax.set_xscale("symlog", linthresh=linthresh, linscale=0.3)
        ax.set_xlim(0.0, 1.05)
        if extremes and max(extremes) > 1e3 * max(min(extremes), 1.0):
            ax.set_yscale("symlog", linthresh=max(min(extremes), 1.0))
        ax.set_xlabel(r"inverse temperature $\beta$")
        ax.set_ylabel(r"mean log-likelihood $\langle \ln L \rangle_\beta$")
        ax.set_title("Thermodynamic-integration integrand")
        ax.legend()
    return fig


def trace_figure(
    chain: np.ndarray, log_prob: np.ndarray, columns: Sequence[str], model: str
) -> Figure:
    """Trace plots: every parameter and the log-posterior against step.

    Parameters
    ----------
    chain : numpy.ndarray
        Shape (n_steps, n_walkers, n_dim), SI units.
    log_prob : numpy.ndarray
        Shape (n_steps, n_walkers).
    columns : sequence of str
        ``name [unit]`` of each of the n_dim parameters.
    model : str
        "I" or "II" (sets the colour).
    """
    n_steps, n_walkers, n_dim = chain.shape
    shown = np.linspace(0, n_walkers - 1, min(n_walkers, MAX_TRACE_WALKERS)).astype(int)
    steps = np.arange(n_steps)
    colour = MODEL_COLOURS.get(model, OKABE_ITO["black"])
    series, labels = [], []
    for i, column in enumerate(columns):
        values = chain[:, shown, i]
        finite_values = values[np.isfinite(values)]
        typical = float(np.median(finite_values)) if finite_values.size else 1.0
        factor, unit = display_unit(split_column(column)[1], typical)
        series.append(values * factor)
        labels.append(parameter_label(column, unit))
    series.append(log_prob[:, shown])
    labels.append("ln posterior")
    with report_style():
        fig = _new_figure((FIGSIZE[0], 1.5 * (n_dim + 1) + 0.6))
        axes = fig.subplots(n_dim + 1, 1, sharex=True, squeeze=False)[:, 0]
        for ax, values, label in zip(axes, series, labels, strict=True):
            ax.plot(steps, values, color=colour, alpha=0.3, linewidth=0.7)
            ax.set_ylabel(label)
        axes[-1].set_xlabel("step")
        axes[0].set_title(f"Model {model}: MCMC traces ({len(shown)} of {n_walkers} walkers)")
    return fig
