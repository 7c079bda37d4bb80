"""The report's figures, each built on its own :class:`matplotlib.figure.Figure`.

No pyplot: figures hold no global state, need no ``close`` and are drawn with the Agg
canvas whatever backend the user has chosen. Each function takes arrays already read
and converted to the units it shows (the caller, :mod:`calib.reporting.content`,
applies each law's display conventions), returns a Figure, and never fits or
simulates; :func:`to_png` renders one. Nothing here knows a law by name: colours and
labels are passed in.

Messages that plotting libraries log or warn while a figure is drawn (``corner``
logs "Too few points to create valid contours" on the root logger) are collected by
:func:`captured_messages` for the report instead of reaching the terminal.
"""

from __future__ import annotations

import contextlib
import io
import logging
import re
import warnings
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass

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
    OKABE_ITO,
    report_style,
)

__all__ = [
    "DIRECTION_WORDS",
    "TraceSeries",
    "captured_messages",
    "corner_figure",
    "data_stop_start_figure",
    "data_vc_figure",
    "greek",
    "predictive_figure",
    "record_figure",
    "split_column",
    "stop_start_fit_figure",
    "thermodynamic_integrand_figure",
    "to_png",
    "trace_figure",
    "vc_directions",
    "velocity_dependence_figure",
]

#: factor from SI to display unit, and the display unit's name
VELOCITY_SCALE, VELOCITY_UNIT = 1e6, "µm/s"
FORCE_SCALE, FORCE_UNIT = 1e3, "mN"
DISPLACEMENT_SCALE, DISPLACEMENT_UNIT = 1e6, "µm"

K_LABEL = "stiffness k [N/m]"
VC_LABEL = f"critical velocity $V_c$ [{VELOCITY_UNIT}]"
STOP_LABEL = "stop time $t_s$ [s]"
SPIKE_LABEL = f"friction spike $\\Delta F$ [{FORCE_UNIT}]"

#: what a sweep direction of a V_c table means (Batista & Carlson 1998, Sec. IV and Fig. 6)
DIRECTION_WORDS = {
    "up": "V_c(up), found raising the drive velocity",
    "down": "V_c(down), found lowering it",
}

#: at most this many posterior samples go into a corner plot (random thinning, seeded)
MAX_CORNER_SAMPLES = 20_000
#: at most this many walkers are drawn in a trace plot
MAX_TRACE_WALKERS = 32

_GREEK = {
    "alpha": "α",
    "beta": "β",
    "gamma": "γ",
    "sigma": "σ",
    "tau": "τ",
    "theta": "θ",
}
_GREEK_RE = re.compile(r"(?<![A-Za-z])(" + "|".join(_GREEK) + r")(?![A-Za-z])")


def greek(text: str) -> str:
    """Greek letter names as letters, for figure labels: ``1/alpha`` -> ``1/α``."""
    return _GREEK_RE.sub(lambda m: _GREEK[m.group(1)], text)


def to_png(fig: Figure, dpi: int = DPI, tight: bool = False) -> bytes:
    """The PNG bytes of ``fig`` at ``dpi`` dots per inch.

    ``tight``: crop (or grow) the image to every artist drawn, so that no label is cut
    off whatever margins the figure was given.
    """
    FigureCanvasAgg(fig)
    buffer = io.BytesIO()
    extra = {"bbox_inches": "tight", "pad_inches": 0.12} if tight else {}
    fig.savefig(buffer, format="png", dpi=dpi, **extra)
    fig.clear()
    return buffer.getvalue()


class _Collect(logging.Filter):
    """A root-logger filter that keeps each record's message and drops the record."""

    def __init__(self, sink: list[str]):
        super().__init__()
        self.sink = sink

    def filter(self, record: logging.LogRecord) -> bool:
        self.sink.append(record.getMessage())
        return False


@contextlib.contextmanager
def captured_messages() -> Iterator[list[str]]:
    """Collect what is logged on the root logger and warned inside the block.

    The list it yields holds the messages once the block has ended. Records logged to
    the root logger itself (``logging.warning(...)``, as ``corner`` does) are dropped
    after they are kept; a NullHandler on the root stops :func:`logging.warning` from
    installing a default handler that would print them. Named loggers are left alone.
    """
    messages: list[str] = []
    root = logging.getLogger()
    collect, guard = _Collect(messages), logging.NullHandler()
    root.addFilter(collect)
    root.addHandler(guard)
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            yield messages
    finally:
        root.removeFilter(collect)
        root.removeHandler(guard)
    messages.extend(f"{w.category.__name__}: {w.message}" for w in caught)


def split_column(column: str) -> tuple[str, str]:
    """``"tau [s]"`` -> ``("tau", "s")``; a column without a unit gives ``(name, "")``."""
    name, _, rest = column.partition(" [")
    return name.strip(), rest.rstrip("]").strip() if rest else ""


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


def vc_directions(table: pd.DataFrame) -> pd.Series:
    """The sweep direction of each row of a V_c table ('up' when the file states none)."""
    if "direction" in table.columns:
        return table["direction"].astype(str).str.strip().str.lower()
    return pd.Series(["up"] * len(table), index=table.index)


def _vc_points(table: pd.DataFrame) -> dict[str, tuple[np.ndarray, np.ndarray, np.ndarray | None]]:
    """Per direction: k [N/m], V_c [m/s] and its error (or None)."""
    directions = vc_directions(table)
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
            label=f"{label_prefix}data, V_c({direction})",
            zorder=3,
        )


def data_vc_figure(tables: Sequence[tuple[str, pd.DataFrame]]) -> Figure:
    """Measured V_c(k) on log-log axes, V_c(up) and V_c(down) distinguished.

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
    values: np.ndarray,
    labels: Sequence[str],
    colour: str,
    title: str,
    truths: Sequence[float | None] | None = None,
    titles: Sequence[str] | None = None,
) -> Figure:
    """Corner plot of posterior samples (the ``corner`` package).

    Parameters
    ----------
    values : numpy.ndarray, shape (n_samples, n_dim)
        Samples in the units the labels state (the law's display convention).
    labels : sequence of str
        Axis label of each column, e.g. ``1/alpha [µm]``.
    colour : str
        Colour of the law.
    title : str
    truths : sequence of float or None, optional
        Best-fit values marked on the plot (black lines), one per column (None: not
        marked).
    titles : sequence of str, optional
        Title of each diagonal panel (e.g. the median and interval as the tables
        write them); default: the labels.

    Notes
    -----
    Render it with ``to_png(fig, tight=True)``: corner places its own axes, and the
    tight bounding box keeps every label inside the image.
    """
    import corner

    values = np.asarray(values, dtype=float)
    values = values[np.all(np.isfinite(values), axis=1)]
    if len(values) > MAX_CORNER_SAMPLES:
        rng = np.random.default_rng(0)
        values = values[rng.choice(len(values), MAX_CORNER_SAMPLES, replace=False)]
    n_dim = values.shape[1]
    size = max(FIGSIZE[1] * 1.2, 2.1 * n_dim)
    with report_style():
        fig = Figure(figsize=(size, size), dpi=DPI)
        corner.corner(
            values,
            fig=fig,
            labels=[greek(label) for label in labels],
            quantiles=[0.025, 0.5, 0.975],
            show_titles=True,
            titles=[greek(t) for t in (titles if titles is not None else labels)],
            title_fmt=None,
            title_kwargs={"fontsize": 9},
            label_kwargs={"fontsize": 10},
            color=colour,
            truths=list(truths) if truths is not None else None,
            truth_color=OKABE_ITO["black"],
            use_math_text=True,
            max_n_ticks=4,
        )
        for ax in fig.axes:
            ax.grid(False)
        # above the two-line panel titles (~0.45 in); the tight bounding box keeps it
        fig.suptitle(f"{title} (dashed: 2.5, 50, 97.5 % quantiles)", y=1.0 + 0.38 / size)
    return fig


def _interp_loglog(x_new: np.ndarray, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Interpolate positive y(x) linearly in log-log; NaN outside the grid."""
    order = np.argsort(x)
    x, y = x[order], y[order]
    good = (x > 0) & (y > 0) & np.isfinite(y)
    if good.sum() < 2:
        return np.full(x_new.shape, np.nan)
    return np.exp(
        np.interp(np.log(x_new), np.log(x[good]), np.log(y[good]), left=np.nan, right=np.nan)
    )


def predictive_figure(
    predictive: pd.DataFrame,
    key: str,
    tables: Sequence[tuple[str, pd.DataFrame]],
    colour: str,
    title: str,
) -> Figure:
    """Posterior-predictive V_c(k) bands of one law over the data, with residuals.

    Parameters
    ----------
    predictive : pandas.DataFrame
        ``k [N/m]`` and ``Vc_{d}_{key}_{median,q025,q975,analytic} [m/s]`` for d in
        up, down (any may be absent).
    key : str
        The law's key in the column names.
    tables : sequence of (str, pandas.DataFrame)
        The measured V_c tables (see :func:`data_vc_figure`).
    colour, title : str

    Notes
    -----
    The residual panel shows (V_c,data - V_c,median) / sigma with sigma the
    measurement error (or, without one, the half-width of the 95 % band / 1.96).
    """
    k = predictive["k [N/m]"].to_numpy(float)
    with report_style():
        fig = _new_figure((FIGSIZE[0], FIGSIZE[1] * 1.35))
        ax, ax_res = fig.subplots(2, 1, sharex=True, height_ratios=[3, 1])
        line_styles = {"up": "-", "down": "--"}
        for direction in ("up", "down"):
            column = f"Vc_{direction}_{key}_{{}} [m/s]"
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
                    label=f"95 % band, V_c({direction})",
                )
            ax.plot(
                k,
                median * VELOCITY_SCALE,
                color=colour,
                linestyle=line_styles[direction],
                label=f"median, V_c({direction})",
            )
            if column.format("analytic") in predictive:
                ax.plot(
                    k,
                    predictive[column.format("analytic")].to_numpy(float) * VELOCITY_SCALE,
                    color=OKABE_ITO["orange"],
                    linestyle=":",
                    linewidth=1.3,
                    label=f"closed form, V_c({direction})",
                )
        for _, table in tables:
            _plot_vc_data(ax, table)
            _plot_residuals(ax_res, predictive, key, k, table)
        ax.set_xscale("log")
        ax.set_yscale("log")
        _plain_log_labels(ax.yaxis)
        ax.set_ylabel(VC_LABEL)
        ax.set_title(title)
        ax.legend(fontsize=8, ncols=2)
        ax_res.axhline(0.0, color=OKABE_ITO["black"], linewidth=0.8)
        for level in (-2.0, 2.0):
            ax_res.axhline(level, color=OKABE_ITO["black"], linewidth=0.6, linestyle=":")
        ax_res.set_xlabel(K_LABEL)
        ax_res.set_ylabel("residual [σ]")
    return fig


def _plot_residuals(ax, predictive, key, k, table) -> None:
    for direction, (k_data, vc, err) in _vc_points(table).items():
        column = f"Vc_{direction}_{key}_{{}} [m/s]"
        if column.format("median") not in predictive:
            continue
        median = _interp_loglog(k_data, k, predictive[column.format("median")].to_numpy(float))
        if err is None:
            if column.format("q975") not in predictive:
                continue
            lo = _interp_loglog(k_data, k, predictive[column.format("q025")].to_numpy(float))
            hi = _interp_loglog(k_data, k, predictive[column.format("q975")].to_numpy(float))
            err = (hi - lo) / (2 * 1.96)
        with np.errstate(invalid="ignore", divide="ignore"):
            residual = (vc - median) / err
        ax.plot(
            k_data,
            residual,
            linestyle="none",
            marker=DIRECTION_MARKERS.get(direction, "^"),
            color=DIRECTION_COLOURS.get(direction, OKABE_ITO["orange"]),
            markerfacecolor="white" if direction == "down" else None,
        )


def stop_start_fit_figure(
    fit: pd.DataFrame,
    key: str,
    colours: Mapping[str, str],
    tables: Sequence[tuple[str, pd.DataFrame]],
    title: str,
) -> Figure:
    """The stop-start spikes with one law's curve (the other laws dashed and faint).

    Parameters
    ----------
    fit : pandas.DataFrame
        ``stop_time [s]`` and ``spike_{law} [N]`` per law.
    key : str
        The law to highlight.
    colours : mapping of str to str
        Law key -> colour, in the order the laws are drawn.
    tables : sequence of (str, pandas.DataFrame)
        Measured stop-start tables (see :func:`data_stop_start_figure`).
    title : str
    """
    stop_time = fit["stop_time [s]"].to_numpy(float)
    order = np.argsort(stop_time)
    with report_style():
        fig = _new_figure()
        ax = fig.add_subplot()
        for other, colour in colours.items():
            column = f"spike_{other} [N]"
            if column not in fit:
                continue
            highlighted = other == key
            ax.plot(
                stop_time[order],
                fit[column].to_numpy(float)[order] * FORCE_SCALE,
                color=colour,
                alpha=1.0 if highlighted else 0.45,
                linestyle="-" if highlighted else "--",
                label=f"law {other}",
                zorder=4 if highlighted else 2,
            )
        for name, table in tables:
            _plot_spikes(ax, table, label=name)
        ax.set_xscale("log")
        ax.set_xlabel(STOP_LABEL)
        ax.set_ylabel(SPIKE_LABEL)
        ax.set_title(title)
        ax.legend()
    return fig


def record_figure(record: pd.DataFrame, colours: Mapping[str, str], title: str) -> Figure:
    """Friction against load-point displacement with each law's fit, and the residuals.

    Parameters
    ----------
    record : pandas.DataFrame
        A ``record_<i>.csv``: ``load_point [m]``, ``mu`` and, per law key ``L`` of
        ``colours``, ``L best`` and optionally ``L q025`` and ``L q975`` (the 95 % band
        of the model curve).
    colours : mapping of str to str
        Law key -> colour, in the order the laws are drawn; a law without a
        ``L best`` column is skipped.
    title : str

    Notes
    -----
    Upper panel: the data as small grey points, each law's best fit as a line over its
    shaded band. Lower panel (shared x): data minus each law's best fit.
    """
    x = record["load_point [m]"].to_numpy(float) * DISPLACEMENT_SCALE
    mu = record["mu"].to_numpy(float)
    with report_style():
        fig = _new_figure((FIGSIZE[0], FIGSIZE[1] * 1.35))
        ax, ax_res = fig.subplots(2, 1, sharex=True, height_ratios=[3, 1.3])
        ax.plot(
            x,
            mu,
            linestyle="none",
            marker=".",
            markersize=2.0,
            color="0.55",
            label="data",
            zorder=1,
        )
        ax_res.axhline(0.0, color=OKABE_ITO["black"], linewidth=0.8)
        for key, colour in colours.items():
            if f"{key} best" not in record:
                continue
            best = record[f"{key} best"].to_numpy(float)
            band = (f"{key} q025", f"{key} q975")
            if all(c in record for c in band):
                ax.fill_between(
                    x,
                    record[band[0]].to_numpy(float),
                    record[band[1]].to_numpy(float),
                    color=colour,
                    alpha=0.25,
                    linewidth=0,
                    label=f"law {key}: 95 % band",
                    zorder=2,
                )
            ax.plot(x, best, color=colour, linewidth=1.3, label=f"law {key}: best fit", zorder=3)
            ax_res.plot(
                x,
                mu - best,
                linestyle="none",
                marker=".",
                markersize=1.5,
                color=colour,
                alpha=0.6,
                label=f"law {key}",
            )
        ax.set_ylabel(r"friction coefficient $\mu$")
        ax.set_title(title)
        ax.legend(fontsize=8, ncols=2, markerscale=3)
        ax_res.set_xlabel(f"load-point displacement [{DISPLACEMENT_UNIT}]")
        ax_res.set_ylabel(r"data − fit [$\mu$]")
        ax_res.ticklabel_format(axis="y", style="sci", scilimits=(-2, 2))
    return fig


@dataclass(frozen=True)
class StepDependence:
    """One law's velocity dependence a - b across the velocity steps."""

    v_after: np.ndarray
    value: np.ndarray
    err: np.ndarray
    colour: str
    #: normal stress before each step, Pa (NaN where the record has none)
    sigma_n: np.ndarray | None = None


#: markers of the laws in the a - b figure, in the order they are drawn
LAW_MARKERS = ("o", "s", "D", "^", "v", "P")
#: horizontal spread of the laws' markers at one velocity (factor between neighbours)
DODGE = 1.04


def velocity_dependence_figure(laws: Mapping[str, StepDependence]) -> Figure:
    """a - b of each velocity step against the velocity after it (log x), error bars.

    Parameters
    ----------
    laws : mapping of str to StepDependence
        Per law key, in the order drawn; velocities in m/s (shown in µm/s).

    Notes
    -----
    The laws' markers at one velocity are spread by factors of :data:`DODGE` so that
    their error bars do not hide each other. The line a - b = 0 is drawn when it lies
    within one data range of the points.
    """
    with report_style():
        fig = _new_figure()
        ax = fig.add_subplot()
        centre = (len(laws) - 1) / 2
        xs = [dep.v_after * VELOCITY_SCALE * DODGE ** (i - centre) for i, dep in
              enumerate(laws.values())]  # fmt: skip
        _dependence_points(ax, laws, xs)
        ax.set_xscale("log")
        _plain_log_labels(ax.xaxis)
        ax.set_xlabel(f"velocity after the step [{VELOCITY_UNIT}]")
        ax.set_title("Velocity dependence of steady friction")
    return fig


def normal_stress_dependence_figure(laws: Mapping[str, StepDependence]) -> Figure:
    """a - b of each velocity step against the normal stress before it (MPa, linear x),
    error bars; the laws' markers at one stress are spread by 1 % of the largest stress."""
    with report_style():
        fig = _new_figure()
        ax = fig.add_subplot()
        centre = (len(laws) - 1) / 2
        top = max(
            float(np.nanmax(np.abs(d.sigma_n))) for d in laws.values() if d.sigma_n is not None
        )
        xs = [
            (np.full(d.value.shape, np.nan) if d.sigma_n is None else d.sigma_n / 1e6)
            + 0.01 * top / 1e6 * (i - centre)
            for i, d in enumerate(laws.values())
        ]
        _dependence_points(ax, laws, xs)
        # at one stress, the scatter of its measurement must not fill the axis
        lo, hi = (float(f(np.concatenate(xs))) for f in (np.nanmin, np.nanmax))
        span = max(hi - lo, 0.2 * top / 1e6)
        ax.set_xlim((lo + hi) / 2 - 0.6 * span, (lo + hi) / 2 + 0.6 * span)
        ax.ticklabel_format(axis="x", useOffset=False)
        ax.set_xlabel("normal stress before the step [MPa]")
        ax.set_title("a − b against normal stress")
    return fig


def _dependence_points(ax, laws: Mapping[str, StepDependence], xs) -> None:
    """The a - b points of each law at ``xs`` (one array per law), the line a - b = 0
    when it lies within one data range of the points, the y label and the legend."""
    for i, ((key, dep), x) in enumerate(zip(laws.items(), xs, strict=True)):
        ax.errorbar(
            x,
            dep.value,
            yerr=dep.err,
            linestyle="none",
            marker=LAW_MARKERS[i % len(LAW_MARKERS)],
            color=dep.colour,
            label=f"law {key}",
            zorder=3,
        )
    low, high = ax.get_ylim()
    if low - (high - low) < 0.0 < high + (high - low):
        # a - b = 0 (velocity neutral), when it is near the points; far from them it
        # would squeeze them into a line
        ax.axhline(0.0, color=OKABE_ITO["black"], linewidth=0.8)
    ax.ticklabel_format(axis="y", style="sci", scilimits=(-2, 2))
    ax.set_ylabel(r"$a - b$")
    ax.legend()


@dataclass(frozen=True)
class HealingCurve:
    """Delta mu_peak against hold time of one curve (the data, or a law's fit)."""

    label: str
    hold_time: np.ndarray
    peak: np.ndarray
    err: np.ndarray | None
    colour: str


def healing_figure(curves: Sequence[HealingCurve]) -> Figure:
    """Delta mu_peak against hold time (log x): the data with error bars, each law's fit
    as a line through its own values (the slide-hold-slide healing plot)."""
    with report_style():
        fig = _new_figure()
        ax = fig.add_subplot()
        for i, c in enumerate(curves):
            order = np.argsort(c.hold_time)
            if c.err is not None:
                ax.errorbar(
                    c.hold_time[order],
                    c.peak[order],
                    yerr=c.err[order],
                    linestyle="none",
                    marker="o",
                    color=c.colour,
                    label=c.label,
                    zorder=3,
                )
            else:
                ax.plot(
                    c.hold_time[order],
                    c.peak[order],
                    marker=LAW_MARKERS[i % len(LAW_MARKERS)],
                    markersize=4,
                    color=c.colour,
                    label=c.label,
                )
        ax.set_xscale("log")
        _plain_log_labels(ax.xaxis)
        ax.ticklabel_format(axis="y", style="sci", scilimits=(-2, 2))
        ax.set_xlabel("hold time [s]")
        ax.set_ylabel(r"$\Delta\mu_\mathrm{peak}$")
        ax.set_title("Healing: peak friction on reload above steady")
        ax.legend()
    return fig


@dataclass(frozen=True)
class LadderCurve:
    """One law's thermodynamic-integration integrand."""

    beta: np.ndarray
    mean_log_likelihood: np.ndarray
    err: np.ndarray | None
    colour: str


def thermodynamic_integrand_figure(ladders: Mapping[str, LadderCurve]) -> Figure:
    """Thermodynamic-integration integrand: mean log-likelihood against beta.

    Parameters
    ----------
    ladders : mapping of str to LadderCurve
        Per law key, in the order shown.

    Notes
    -----
    ln Z = integral over beta in [0, 1] of <ln L>_beta. The x axis is symmetric-log,
    linear below the smallest positive beta, so that beta = 0 is shown with the
    geometric ladder; the y axis turns symmetric-log when <ln L> spans more than three
    decades, as it does near the prior.
    """
    with report_style():
        fig = _new_figure()
        ax = fig.add_subplot()
        smallest_beta, extremes = [], []
        for key, ladder in ladders.items():
            beta, mean, err = ladder.beta, ladder.mean_log_likelihood, ladder.err
            order = np.argsort(beta)
            ax.errorbar(
                beta[order],
                mean[order],
                yerr=None if err is None else err[order],
                marker="o",
                markersize=3.5,
                color=ladder.colour,
                label=f"law {key}",
            )
            positive = beta[beta > 0]
            if positive.size:
                smallest_beta.append(positive.min())
            extremes.extend(np.abs(mean[np.isfinite(mean)]).tolist())
        linthresh = min(smallest_beta) if smallest_beta else 1e-3
        ax.set_xscale("symlog", linthresh=linthresh, linscale=0.5)
        ax.set_xlim(0.0, 1.05)
        # 0, then the decades above the linear part (a decade inside it would crowd 0)
        decades = range(int(np.ceil(np.log10(linthresh))), 1)
        ax.set_xticks([0.0, *(10.0**d for d in decades)])
        if extremes and max(extremes) > 1e3 * max(min(extremes), 1.0):
            ax.set_yscale("symlog", linthresh=max(min(extremes), 1.0))
        ax.set_xlabel(r"inverse temperature $\beta$")
        ax.set_ylabel(r"mean log-likelihood $\langle \ln L \rangle_\beta$")
        ax.set_title("Thermodynamic-integration integrand")
        ax.legend()
    return fig


@dataclass(frozen=True)
class TraceSeries:
    """One panel of a trace plot: values (n_steps, n_walkers) in the unit of ``label``;
    ``log``: draw on a log axis (the sampler moves the parameter in log10)."""

    label: str
    values: np.ndarray
    log: bool = False


def trace_figure(series: Sequence[TraceSeries], colour: str, title: str) -> Figure:
    """Trace plots: one panel per series against step, the walkers overlaid.

    Parameters
    ----------
    series : sequence of TraceSeries
        The parameters in the units they are labelled with, then the log-posterior.
    colour, title : str
    """
    n_steps, n_walkers = series[0].values.shape
    shown = np.linspace(0, n_walkers - 1, min(n_walkers, MAX_TRACE_WALKERS)).astype(int)
    steps = np.arange(n_steps)
    with report_style():
        fig = _new_figure((FIGSIZE[0], 1.5 * len(series) + 0.6))
        axes = fig.subplots(len(series), 1, sharex=True, squeeze=False)[:, 0]
        for ax, s in zip(axes, series, strict=True):
            values = s.values[:, shown]
            ax.plot(steps, values, color=colour, alpha=0.3, linewidth=0.7)
            if s.log and np.all(values[np.isfinite(values)] > 0):
                ax.set_yscale("log")
                _plain_log_labels(ax.yaxis)
            ax.set_ylabel(greek(s.label))
        axes[-1].set_xlabel("step")
        axes[0].set_title(f"{title} ({len(shown)} of {n_walkers} walkers)")
    return fig
