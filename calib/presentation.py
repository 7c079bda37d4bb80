"""How calib writes numbers and results as text: one style everywhere.

* A value with an error is rounded so that the error has two significant figures and
  the value the same last decimal: ``3.755 ± 0.050``, ``(6.55 ± 0.07) × 10^5``.
* An interval is written ``median [low, high]`` with the precision its half-widths
  need.
* A parameter is shown the way its law declares (:class:`calib.laws.Display`): the
  melting length 1/alpha in um (as the paper states it), with the SI value beside
  it where it is the fitted quantity.

:func:`summary_text` is the terminal summary of a :class:`calib.results.FitResult`;
the HTML report uses the same formatters.
"""

from __future__ import annotations

import math
from collections.abc import Iterable

#: values shown without an exponent when their magnitude lies in [1e-3, 1e5)
PLAIN_RANGE = (1e-3, 1e5)


def _decimals_for(error: float, figures: int = 2) -> int:
    """Decimals that give ``error`` ``figures`` significant figures."""
    return figures - 1 - math.floor(math.log10(abs(error)))


def format_number(value: float, figures: int = 4) -> str:
    """A number alone, to ``figures`` significant figures ('n/a' when not finite)."""
    if value is None or not math.isfinite(value):
        return "n/a"
    if value == 0:
        return "0"
    magnitude = abs(value)
    if PLAIN_RANGE[0] <= magnitude < PLAIN_RANGE[1]:
        decimals = max(figures - 1 - math.floor(math.log10(magnitude)), 0)
        return f"{value:.{decimals}f}"
    exponent = math.floor(math.log10(magnitude))
    return f"{value / 10**exponent:.{figures - 1}f} × 10^{exponent}"


def format_measurement(value: float, error: float | None, unit: str = "") -> str:
    """``value ± error [unit]`` with the error to two significant figures."""
    suffix = f" {unit}" if unit else ""
    if value is None or not math.isfinite(value):
        return "n/a"
    if error is None or not (math.isfinite(error) and error > 0):
        return format_number(value) + suffix
    magnitude = max(abs(value), abs(error))
    if PLAIN_RANGE[0] <= magnitude < PLAIN_RANGE[1]:
        decimals = max(_decimals_for(error), 0)
        return f"{value:.{decimals}f} ± {error:.{decimals}f}{suffix}"
    exponent = math.floor(math.log10(magnitude))
    scaled_v, scaled_e = value / 10**exponent, error / 10**exponent
    decimals = max(_decimals_for(scaled_e), 0)
    return f"({scaled_v:.{decimals}f} ± {scaled_e:.{decimals}f}) × 10^{exponent}{suffix}"


def format_interval(median: float, low: float, high: float, unit: str = "") -> str:
    """``median [low, high] unit`` to the precision of the smaller half-width."""
    suffix = f" {unit}" if unit else ""
    values = (median, low, high)
    if not all(v is not None and math.isfinite(v) for v in values):
        return format_number(median) + suffix
    half = min(abs(median - low), abs(high - median))
    if not half > 0:
        half = max(abs(high - low), abs(median) * 1e-6, 1e-300)
    magnitude = max(abs(v) for v in values)
    if PLAIN_RANGE[0] <= magnitude < PLAIN_RANGE[1]:
        d = max(_decimals_for(half), 0)
        return f"{median:.{d}f} [{low:.{d}f}, {high:.{d}f}]{suffix}"
    exponent = math.floor(math.log10(magnitude))
    scaled = [v / 10**exponent for v in values]
    d = max(_decimals_for(half / 10**exponent), 0)
    return f"{scaled[0]:.{d}f} [{scaled[1]:.{d}f}, {scaled[2]:.{d}f}] × 10^{exponent}{suffix}"


def format_percent(fraction: float) -> str:
    """A signed relative change, e.g. ``+25.5 %``."""
    if fraction is None or not math.isfinite(fraction):
        return "n/a"
    return f"{100 * fraction:+.1f} %"


# ----------------------------------------------------------------------------------------
# parameters as their laws declare


def shown(spec, value: float, error: float | None = None):
    """(label, number, error, unit) of a parameter as its law displays it.

    An inverse display (1/alpha) propagates the error to first order.
    """
    display = spec.display
    if display is None:
        return spec.name, value, error, spec.unit
    number = display.convert(value)
    err = None
    if error is not None and math.isfinite(error) and value:
        err = abs(number) * abs(error / value) if display.inverse else error * display.factor
    return display.label or spec.name, number, err, display.unit


def shown_interval(spec, median: float, low: float, high: float):
    """(label, median, low, high, unit) as displayed (an inverse display swaps the ends)."""
    display = spec.display
    if display is None:
        return spec.name, median, low, high, spec.unit
    m, a, b = (display.convert(v) for v in (median, low, high))
    lo, hi = (b, a) if display.inverse else (a, b)
    return display.label or spec.name, m, lo, hi, display.unit


def _spec_of(law, name: str):
    for s in law.specs:
        if s.name == name:
            return s
    return None


# ----------------------------------------------------------------------------------------
# the terminal summary


def summary_text(result) -> str:
    """A readable fit summary for the terminal."""
    from calib.laws import get_law
    from calib.laws.base import ParameterSpec

    lines = [f"calib {result.calib_version} -- seed {result.seed}"]
    for f in result.files:
        lines.append(f"  data: {f.path} ({f.kind}, {f.n_rows} rows)")
    for key in result.laws:
        law = get_law(key)
        lines.append(f"\nlaw {key}: {law.title}")
        est = result.estimates.get(key)
        if est is not None:
            lines += _estimate_lines(law, est)
        model = result.models.get(key)
        if model is not None:
            parts = []
            for name, p in model.parameters.items():
                spec = _spec_of(law, name) or ParameterSpec(
                    name, "dimensionless", name, role="header"
                )
                label, m, lo, hi, unit = shown_interval(spec, p.median, p.q025, p.q975)
                parts.append(f"{label} = {format_interval(m, lo, hi, unit)}")
            lines.append("  posterior (median [95 %]): " + "; ".join(parts))
            ev = model.evidence
            lines.append(
                f"  ln Z = {format_measurement(model.log_evidence, model.log_evidence_err)} "
                f"(stepping stone {format_number(ev.stepping_stone.value, 6)}, Laplace "
                f"{format_number(ev.laplace, 6)}, BIC {format_number(ev.bic, 6)})"
                + ("" if model.converged else "   NOT CONVERGED")
            )
    if result.power_law is not None:
        pl = result.power_law
        g = pl.gamma
        local = ", ".join(f"{k}: {format_number(v, 3)}" for k, v in pl.local_exponents.items())
        lines.append(
            f"\npower law V_c ∝ k^-gamma over k = {format_number(pl.k_range[0])} to "
            f"{format_number(pl.k_range[1])} N/m: gamma = {format_measurement(g.value, g.stderr)} "
            f"(95 %: {format_number(g.ci95[0])} to {format_number(g.ci95[1])})"
        )
        if local:
            lines.append(
                f"  each law's local exponent -d ln V_c/d ln k at the middle of that range: {local}"
            )
    for ss in result.stop_start:
        lines.append(_stop_start_line(ss))
    for key, bf in result.bayes_factors.items():
        a, b = key.split("_vs_", 1)
        lines.append(f"\nln B({a} vs {b}) = {format_measurement(bf.log, bf.err)}: {bf.wording}")
    for w in result.warnings:
        lines.append(f"warning: {w}")
    return "\n".join(lines)


def _estimate_lines(law, est) -> list[str]:
    names = list(est["simulation"].parameters) if "simulation" in est.stages else []
    specs = [_spec_of(law, n) for n in names]
    heads = []
    for spec in specs:
        label, _, _, unit = shown(spec, 1.0)
        heads.append(f"{label} [{unit}]" if unit else label)
    lines = ["  " + f"{'stage':<12}" + "".join(f"{h:>24}" for h in heads) + f"{'chi2/n':>12}"]
    for stage, fit in est.stages.items():
        cells = []
        for spec in specs:
            e = fit.parameters[spec.name]
            _, v, err, _ = shown(spec, e.value, e.stderr)
            cells.append(f"{format_measurement(v, err):>24}")
        lines.append(f"  {stage:<12}" + "".join(cells) + f"{fit.chi2:>8.1f}/{fit.n_points}")
    if est.shift:
        lines.append(
            "  shift (simulation vs closed form): "
            + ", ".join(f"{n} {format_percent(v)}" for n, v in est.shift.items())
        )
    return lines


def _stop_start_line(ss) -> str:
    parts = [
        f"stop-start ({ss.path}, law {ss.model}): onset tau_N = "
        f"{format_measurement(ss.onset_time.value, ss.onset_time.stderr, 's')}"
    ]
    if ss.tau_from_tstar is not None:
        t = ss.tau_from_tstar
        parts.append(f"tau from t* (eq. 5) = {format_measurement(t.value, t.stderr, 's')}")
    if ss.tau_simulation is not None:
        t = ss.tau_simulation
        parts.append(
            f"simulation-based tau = {format_measurement(t.value, t.stderr, 's')} (the estimate)"
        )
    return "; ".join(parts)


def join(items: Iterable[str]) -> str:
    return ", ".join(items)
