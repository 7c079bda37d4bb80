"""How calib writes numbers and results as text: one style everywhere.

* A value with an error is rounded so that the error has two significant figures and
  the value the same last decimal: ``3.755 ± 0.050``, ``(6.55 ± 0.07) × 10^5``,
  ``480 ± 920``.
* An interval is written ``median [low, high] unit`` with the precision its smaller
  half-width needs: ``2.37 [1.92, 2.75] s``; a value beside it (a best fit) is written
  to the same precision (:func:`format_at`).
* A number alone keeps ``figures`` significant figures, without trailing zeros:
  ``0.475``, ``6.555 × 10^5``. Magnitudes outside [1e-3, 1e5) take a power of ten.
* A relative change is a signed percentage: ``+25.5 %``.
* A parameter is shown the way its law declares (:class:`calib.laws.Display`): the
  melting length 1/alpha in µm (as the paper states it), with the fitted quantity in
  SI beside it (:class:`ParameterView`).

:func:`summary_text` is the terminal summary of a :class:`calib.results.FitResult`;
the HTML and Markdown reports use the same formatters and the same checks
(:func:`convergence_problems`, :func:`evidence_disagreements`).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Any

__all__ = [
    "EVIDENCE_MIN_NATS",
    "EVIDENCE_N_SIGMA",
    "PLAIN_RANGE",
    "STAGE_WORDS",
    "ParameterView",
    "convergence_checks",
    "convergence_problems",
    "evidence_disagreements",
    "format_at",
    "format_bounds",
    "format_interval",
    "format_measurement",
    "format_number",
    "format_percent",
    "format_range",
    "law_views",
    "pretty_unit",
    "shown",
    "shown_interval",
    "summary_text",
    "view_of",
]

#: values shown without a power of ten when their magnitude lies in [1e-3, 1e5)
PLAIN_RANGE = (1e-3, 1e5)
#: significant figures of an error (and of the half-width of an interval)
ERROR_FIGURES = 2
#: what a number that is missing or not finite is shown as
NOT_AVAILABLE = "n/a"
#: the estimator stages, as a reader calls them
STAGE_WORDS = {"analytic": "closed form", "simulation": "simulation-refined"}

# Two ln Z estimates disagree when they differ by more than 3 combined standard errors
# and by more than 1 nat: below 1 nat (a Bayes factor of e) Kass & Raftery (1995) call
# the evidence "not worth more than a bare mention", so a smaller gap changes no verdict.
EVIDENCE_N_SIGMA = 3.0
EVIDENCE_MIN_NATS = 1.0


# ----------------------------------------------------------------------------------------
# numbers


def _finite(value: Any) -> bool:
    return (
        value is not None
        and not isinstance(value, bool)
        and isinstance(value, int | float)
        and math.isfinite(value)
    )


def exponent_of(magnitude: float) -> int:
    """The power of ten a number of this magnitude is written with (0: plain)."""
    magnitude = abs(magnitude)
    if magnitude == 0 or PLAIN_RANGE[0] <= magnitude < PLAIN_RANGE[1]:
        return 0
    return math.floor(math.log10(magnitude))


def _decimals(precision: float, figures: int = ERROR_FIGURES) -> int:
    """Decimals that give ``precision`` ``figures`` significant figures (may be < 0)."""
    return figures - 1 - math.floor(math.log10(abs(precision)))


def _fixed(value: float, decimals: int) -> str:
    """``value`` rounded to ``decimals`` (negative: to tens, hundreds, ...)."""
    if decimals < 0:
        value = round(value, decimals)
        decimals = 0
    text = f"{value:.{decimals}f}"
    return text[1:] if text.startswith("-") and float(text) == 0 else text


def _strip_zeros(text: str) -> str:
    return text.rstrip("0").rstrip(".") if "." in text else text


def _with_power(body: str, exponent: int, unit: str, group: bool) -> str:
    suffix = f" {pretty_unit(unit)}" if unit else ""
    if not exponent:
        return body + suffix
    body = f"({body})" if group else body
    return f"{body} × 10^{exponent}{suffix}"


def format_number(value: Any, figures: int = 4) -> str:
    """A number alone, to ``figures`` significant figures, trailing zeros dropped.

    >>> format_number(0.47500), format_number(655512.3), format_number(12)
    ('0.475', '6.555 × 10^5', '12')
    """
    if not _finite(value):
        return NOT_AVAILABLE
    if isinstance(value, int) and abs(value) < PLAIN_RANGE[1]:
        return str(value)
    value = float(value)
    if value == 0:
        return "0"
    exponent = exponent_of(value)
    scaled = value / 10.0**exponent
    decimals = max(figures - 1 - math.floor(math.log10(abs(scaled))), 0)
    return _with_power(_strip_zeros(_fixed(scaled, decimals)), exponent, "", group=False)


def format_measurement(value: Any, error: Any = None, unit: str = "") -> str:
    """``value ± error unit`` with the error to two significant figures.

    Without a finite positive error the value is written alone (:func:`format_number`).

    >>> format_measurement(3.7551, 0.0502, "s"), format_measurement(6.555e5, 7.0e3)
    ('3.755 ± 0.050 s', '(6.555 ± 0.070) × 10^5')
    """
    if not _finite(value):
        return NOT_AVAILABLE
    if not (_finite(error) and error > 0):
        return _with_power(format_number(value), 0, unit, group=False)
    exponent = exponent_of(max(abs(value), abs(error)))
    scale = 10.0**exponent
    decimals = _decimals(error / scale)
    body = f"{_fixed(value / scale, decimals)} ± {_fixed(error / scale, decimals)}"
    return _with_power(body, exponent, unit, group=True)


def _interval_precision(median: float, low: float, high: float) -> float:
    halves = [h for h in (median - low, high - median) if h > 0]
    if halves:
        return min(halves)
    spread = abs(high - low)
    return spread if spread > 0 else (abs(median) * 1e-2 or 1.0)


def format_interval(median: Any, low: Any, high: Any, unit: str = "") -> str:
    """``median [low, high] unit`` to the precision of the smaller half-width.

    >>> format_interval(2.3702, 1.9213, 2.7499, "s")
    '2.37 [1.92, 2.75] s'
    """
    if not all(_finite(v) for v in (median, low, high)):
        return format_measurement(median, None, unit)
    precision = _interval_precision(median, low, high)
    exponent = exponent_of(median or max(abs(low), abs(high)))
    scale = 10.0**exponent
    d = _decimals(precision / scale)
    body = f"{_fixed(median / scale, d)} [{_fixed(low / scale, d)}, {_fixed(high / scale, d)}]"
    return _with_power(body, exponent, unit, group=False)


def format_bounds(low: Any, high: Any, unit: str = "", precision: float | None = None) -> str:
    """``[low, high] unit``, to ``precision`` (default: a hundredth of the width)."""
    if not (_finite(low) and _finite(high)):
        return NOT_AVAILABLE
    precision = precision or (abs(high - low) / 10 or abs(low) * 1e-3 or 1.0)
    exponent = exponent_of(max(abs(low), abs(high)))
    scale = 10.0**exponent
    d = _decimals(precision / scale)
    body = f"[{_fixed(low / scale, d)}, {_fixed(high / scale, d)}]"
    return _with_power(body, exponent, unit, group=False)


def format_range(low: Any, high: Any, figures: int = 4) -> str:
    """``low to high``, both with a power of ten if either needs one:
    ``1 × 10^4 to 1 × 10^8``, ``0.01 to 100``."""
    if not (_finite(low) and _finite(high)):
        return f"{format_number(low)} to {format_number(high)}"
    if exponent_of(low) or exponent_of(high):
        return f"{_scientific(low, figures)} to {_scientific(high, figures)}"
    return f"{format_number(low, figures)} to {format_number(high, figures)}"


def _scientific(value: float, figures: int) -> str:
    if value == 0:
        return "0"
    exponent = math.floor(math.log10(abs(value)))
    scaled = value / 10.0**exponent
    return f"{_strip_zeros(_fixed(scaled, figures - 1))} × 10^{exponent}"


def format_at(
    value: Any, precision: float | None, unit: str = "", reference: float | None = None
) -> str:
    """``value`` to the decimals a ``precision`` (an error, a half-width) calls for,
    with the power of ten of ``reference`` (default: of the value itself)."""
    if not _finite(value):
        return NOT_AVAILABLE
    if not (_finite(precision) and precision > 0):
        return format_measurement(value, None, unit)
    exponent = exponent_of(reference if _finite(reference) and reference else value)
    scale = 10.0**exponent
    return _with_power(_fixed(value / scale, _decimals(precision / scale)), exponent, unit, False)


def format_percent(fraction: Any) -> str:
    """A signed relative change: ``+25.5 %``, ``-0.043 %``, ``+1.9 × 10^-5 %``."""
    if not _finite(fraction):
        return NOT_AVAILABLE
    percent = 100.0 * fraction
    if percent != 0 and abs(percent) < 0.1:
        text = format_number(percent, 2)
        return f"{'' if text.startswith('-') else '+'}{text} %"
    return f"{percent:+.1f} %"


#: unit spellings of calib (pint-parsable) and how a reader writes them
_PRETTY_UNITS = (("um", "µm"), ("*", "·"), ("degC", "°C"))


def pretty_unit(unit: str) -> str:
    """A unit as a reader writes it: ``um/s`` -> ``µm/s``, ``N*s/m`` -> ``N·s/m``."""
    text = unit or ""
    for plain, pretty in _PRETTY_UNITS:
        text = text.replace(plain, pretty)
    return text


# ----------------------------------------------------------------------------------------
# parameters as their laws declare


@dataclass(frozen=True)
class ParameterView:
    """How one parameter is shown: its law's display convention beside its SI value.

    Attributes
    ----------
    name : str
        The parameter (summary key, option name), e.g. ``alpha``.
    unit : str
        SI unit of the fitted quantity ('' dimensionless).
    display : calib.laws.Display or None
        The law's convention (e.g. 1/alpha in um); None: the SI value as it is.
    scale : {'linear', 'log'}
        How fits and samplers move it ('log': in log10).
    description : str
        The law's one-line description ('' when unknown).
    """

    name: str
    unit: str
    display: Any = None
    scale: str = "linear"
    description: str = ""

    @property
    def label(self) -> str:
        """What the reader sees, e.g. ``1/alpha``."""
        return (self.display.label if self.display is not None else "") or self.name

    @property
    def shown_unit(self) -> str:
        return self.display.unit if self.display is not None else self.unit

    @property
    def converted(self) -> bool:
        """Whether the shown value differs from the SI value of the fitted quantity."""
        d = self.display
        return d is not None and (d.inverse or d.factor != 1.0 or d.unit != self.unit)

    @property
    def inverse(self) -> bool:
        return self.display is not None and bool(self.display.inverse)

    def to_shown(self, values):
        """SI value(s) -> shown value(s) (array-friendly)."""
        return self.display.convert(values) if self.display is not None else values

    @property
    def heading(self) -> str:
        """``1/alpha [µm]``."""
        unit = pretty_unit(self.shown_unit)
        return f"{self.label} [{unit}]" if unit else self.label

    @property
    def si_heading(self) -> str:
        """``alpha [1/m]``."""
        unit = pretty_unit(self.unit)
        return f"{self.name} [{unit}]" if unit else self.name

    def shown_error(self, value: float, error: float | None) -> float | None:
        """The error of the shown value (first order for an inverse display)."""
        if not (_finite(error) and _finite(value)) or value == 0:
            return None
        if self.inverse:
            return abs(self.to_shown(value)) * abs(error / value)
        return abs(error * (self.display.factor if self.display is not None else 1.0))

    def measurement(self, value: float, error: float | None = None, unit: bool = True) -> str:
        """The shown ``value ± error`` (with the shown unit when ``unit``)."""
        if not _finite(value):
            return NOT_AVAILABLE
        shown_value = self.to_shown(value) if value != 0 or not self.inverse else math.inf
        return format_measurement(
            shown_value, self.shown_error(value, error), self.shown_unit if unit else ""
        )

    def si_measurement(self, value: float, error: float | None = None, unit: bool = True) -> str:
        return format_measurement(value, error, self.unit if unit else "")

    def interval(self, median: float, low: float, high: float, unit: bool = True) -> str:
        """The shown ``median [low, high]`` (an inverse display swaps the ends)."""
        m, lo, hi = self._shown_triple(median, low, high)
        return format_interval(m, lo, hi, self.shown_unit if unit else "")

    def si_interval(self, median: float, low: float, high: float, unit: bool = True) -> str:
        return format_interval(median, low, high, self.unit if unit else "")

    def _shown_triple(self, median, low, high):
        if self.display is None:
            return median, low, high
        m, a, b = (self.to_shown(v) for v in (median, low, high))
        return (m, b, a) if self.inverse else (m, a, b)

    def at_precision_of(self, value, median, low, high, si: bool = False) -> str:
        """``value`` (e.g. a best fit) at the precision of the interval it stands beside."""
        if si:
            m, lo, hi, v, unit = median, low, high, value, self.unit
        else:
            m, lo, hi = self._shown_triple(median, low, high)
            v, unit = (self.to_shown(value) if _finite(value) else value), self.shown_unit
        if not all(_finite(x) for x in (m, lo, hi)):
            return format_measurement(v, None, unit)
        return format_at(v, _interval_precision(m, lo, hi), unit, reference=m)

    def prior_text(self, prior) -> str:
        """A prior (:class:`calib.laws.PriorSpec`) in SI, with the shown range beside it."""
        dist = getattr(prior, "dist", "?")
        unit = pretty_unit(self.unit)
        suffix = f" {unit}" if unit else ""
        low, high = getattr(prior, "low", None), getattr(prior, "high", None)
        if low is not None and high is not None:
            text = f"{dist} from {format_range(low, high)}{suffix}"
            if self.converted:
                a, b = sorted((self.to_shown(low), self.to_shown(high)))
                text += f" ({self.label} from {format_range(a, b)} {pretty_unit(self.shown_unit)})"
            return text
        mu, sigma = getattr(prior, "mu", None), getattr(prior, "sigma", None)
        return f"{dist}, mean {format_number(mu)}{suffix}, sd {format_number(sigma)}{suffix}"

    def value_text(self, value: float) -> str:
        """A value in SI, with the shown value beside it when they differ."""
        text = format_measurement(value, None, self.unit)
        if self.converted and _finite(value) and value != 0:
            text += f" ({self.label} = {self.measurement(value)})"
        return text


def view_of(spec) -> ParameterView:
    """The view of a :class:`calib.laws.ParameterSpec` (or any object with ``name``,
    ``unit`` and optionally ``display``, ``scale``, ``description``)."""
    return ParameterView(
        name=spec.name,
        unit=getattr(spec, "unit", "") or "",
        display=getattr(spec, "display", None),
        scale=getattr(spec, "scale", "linear"),
        description=getattr(spec, "description", ""),
    )


def law_views(law, names: Iterable[str], units: Mapping[str, str] | None = None):
    """Views of parameters ``names`` of ``law`` (None: a law this calib does not know);
    a name the law does not declare (a noise parameter) gets a plain view in
    ``units[name]``."""
    units = dict(units or {})
    views = {}
    specs = {s.name: s for s in law.specs} if law is not None else {}
    for name in names:
        spec = specs.get(name)
        plain = ParameterView(name, units.get(name, ""))
        views[name] = view_of(spec) if spec is not None else plain
    return views


def shown(spec, value: float, error: float | None = None):
    """(label, number, error, unit) of a parameter as its law displays it."""
    view = view_of(spec)
    number = view.to_shown(value)
    return view.label, number, view.shown_error(value, error), view.shown_unit


def shown_interval(spec, median: float, low: float, high: float):
    """(label, median, low, high, unit) as displayed (an inverse display swaps the ends)."""
    view = view_of(spec)
    m, lo, hi = view._shown_triple(median, low, high)
    return view.label, m, lo, hi, view.shown_unit


# ----------------------------------------------------------------------------------------
# what the run's checks found


@dataclass(frozen=True)
class Check:
    """One convergence check as recorded by the fit."""

    name: str
    passed: bool | None
    message: str


def convergence_checks(model) -> list[Check]:
    """The convergence checks recorded for one law (``diagnostics.extra["convergence"]``).

    Reads ``{"checks": {name: {"passed": bool, "message": str, ...}}}`` (the layout of
    ``calib.bayes.diagnostics.ConvergenceReport.to_dict``); a check given as a bare
    bool or text is accepted too. Empty when the run recorded none.
    """
    node = getattr(model.diagnostics, "extra", {}).get("convergence")
    if not isinstance(node, Mapping):
        return []
    checks = node.get("checks", node)
    if not isinstance(checks, Mapping):
        return []
    out = []
    for name, check in checks.items():
        if isinstance(check, Mapping):
            passed = check.get("passed", check.get("ok"))
            message = check.get("message", "")
        elif isinstance(check, bool):
            passed, message = check, ""
        else:
            passed, message = None, str(check)
        out.append(Check(str(name), passed if isinstance(passed, bool) else None, str(message)))
    return out


def convergence_problems(model) -> list[str]:
    """Why one law's posterior and evidence are not to be trusted (empty: converged).

    The messages of the failed checks when the run recorded them, else the sampler's
    and the evidence ladder's own messages.
    """
    failed = [c for c in convergence_checks(model) if c.passed is False]
    if failed:
        return [f"{c.name}: {c.message}" if c.message else c.name for c in failed]
    if model.converged:
        return []
    diag = model.diagnostics
    out = [m for m in (diag.message, diag.evidence_message) if m]
    return out or ["the run recorded it as not converged"]


def _estimates_of_evidence(model) -> list[tuple[str, float, float]]:
    """(method, ln Z, standard error) of every evidence estimate recorded (error 0:
    none stated)."""
    out = model.evidence.estimates()
    return [(name, float(v), float(e) if _finite(e) else 0.0) for name, v, e in out if _finite(v)]


def evidence_disagreements(model) -> list[str]:
    """Pairs of ln Z estimates of one law that differ beyond their errors.

    Two estimates disagree when they differ by more than ``EVIDENCE_N_SIGMA`` combined
    standard errors and by more than ``EVIDENCE_MIN_NATS``. The Laplace approximation
    states no error: it disagrees with another estimate when it lies outside that
    estimate's own 3-sigma range (and more than 1 nat away). BIC is an order-of-
    magnitude approximation and is not compared.
    """
    checks = [c for c in convergence_checks(model) if c.name == "evidence"]
    if checks and checks[0].passed is False and checks[0].message:
        return [checks[0].message]
    estimates = _estimates_of_evidence(model)
    out = []
    for i, (name_a, a, err_a) in enumerate(estimates):
        for name_b, b, err_b in estimates[i + 1 :]:
            combined = math.hypot(err_a, err_b)
            gap = abs(a - b)
            if gap > EVIDENCE_MIN_NATS and gap > EVIDENCE_N_SIGMA * combined:
                sigmas = f"{gap / combined:.0f} combined errors" if combined > 0 else "no error"
                out.append(
                    f"{name_a} ({format_measurement(a, err_a or None)}) and {name_b} "
                    f"({format_measurement(b, err_b or None)}) differ by "
                    f"{format_number(gap, 3)} nats ({sigmas})"
                )
    return out


def bayes_factor_is_decided(record) -> bool:
    """Whether |ln B| exceeds its error (else the run does not tell the laws apart)."""
    return _finite(record.log) and (not _finite(record.err) or abs(record.log) > record.err)


# ----------------------------------------------------------------------------------------
# the terminal summary


def _law(key: str):
    from calib.errors import InputError
    from calib.laws import get_law

    try:
        return get_law(key)
    except InputError:
        return None


def summary_text(result) -> str:
    """A readable fit summary for the terminal."""
    lines = [f"calib {result.calib_version} -- seed {result.seed}"]
    for f in result.files:
        lines.append(f"  data: {f.path} ({f.kind}, {f.n_rows} rows)")
    for key in result.laws:
        law = _law(key)
        title = law.title if law is not None else "(not known to this calib)"
        lines.append(f"\nlaw {key}: {title}")
        est = result.estimates.get(key)
        if est is not None:
            lines += _estimate_lines(law, est)
        model = result.models.get(key)
        if model is not None:
            lines += _model_lines(law, model)
    lines += _hold_lines(result)
    if result.power_law is not None:
        lines += _power_law_lines(result.power_law)
    for ss in result.stop_start:
        lines += _stop_start_lines(ss)
    for key, bf in result.bayes_factors.items():
        a, b = key.split("_vs_", 1)
        decided = "" if bayes_factor_is_decided(bf) else " (its error exceeds it: not decided)"
        lines.append(
            f"\nln B({a} vs {b}) = {format_measurement(bf.log, bf.err)}: {bf.wording}{decided}"
        )
    for w in result.warnings:
        lines.append(f"warning: {w}")
    return "\n".join(lines)


def _estimate_lines(law, est) -> list[str]:
    """One row per parameter, one column per estimator stage (closed form, simulation,
    each step of a friction record)."""
    stages = list(est.stages.items())
    words = STAGE_WORDS if "analytic" in est.stages else {"simulation": "least squares"}
    names = list(stages[-1][1].parameters) if stages else []
    views = law_views(law, names)
    rows = []  # (heading, view, si)
    for name in names:
        view = views[name]
        rows.append((view.heading, view, False))
        if _renamed(view):
            rows.append((view.si_heading, view, True))
    width = max([24] + [len(words.get(s, s)) + 2 for s, _ in stages])
    first = max([12] + [len(h) for h, _, _ in rows]) + 2
    lines = [
        "  " + f"{'estimate':<{first}}" + "".join(f"{words.get(s, s):>{width}}" for s, _ in stages)
    ]
    for heading, view, si in rows:
        cells = []
        for _, fit in stages:
            e = fit.parameters.get(view.name)
            if e is None:
                text = "-"
            elif si:
                text = view.si_measurement(e.value, e.stderr, unit=False)
            else:
                text = view.measurement(e.value, e.stderr, unit=False)
            cells.append(f"{text:>{width}}")
        lines.append("  " + f"{heading:<{first}}" + "".join(cells))
    lines.append(
        "  "
        + f"{'chi2/points':<{first}}"
        + "".join(
            f"{format_number(fit.chi2, 4) + '/' + str(fit.n_points):>{width}}" for _, fit in stages
        )
    )
    notes = dict.fromkeys(n for _, fit in stages for n in fit.notes)
    lines += [f"  note: {n}" for n in notes]
    if est.shift:
        lines.append(
            "  shift (simulation-refined vs closed form): "
            + ", ".join(f"{n} {format_percent(v)}" for n, v in est.shift.items())
        )
    return lines


def _at_precision(value: float, error: float) -> str:
    """``value`` to the decimals that ``error`` (of the quantity it is compared with) is
    shown to: a law's value beside the data's."""
    if not (_finite(value) and _finite(error) and 0 < error < abs(value) * 1e3):
        return format_number(value)
    return _fixed(value, max(_decimals(error), 0))


def _hold_lines(result) -> list[str]:
    """The slide-hold-slide table of each friction record: per hold, Delta mu_peak and
    Delta mu_min on the data and on each law's least-squares fit; then the healing rate."""
    lines = []
    paths = list(dict.fromkeys(h.path for h in result.holds))
    for path in paths:
        holds = [h for h in result.holds if h.path == path]
        laws = list(dict.fromkeys(k for h in holds for k in h.laws))
        head = ["hold [s]", "v [µm/s]"]
        for what in ("Δµ_peak", "Δµ_min"):
            head += [f"{what} data"] + [f"{what} {k}" for k in laws]
        rows = []
        for h in holds:
            row = [format_number(h.hold_time, 4), format_number(h.v_slide * 1e6, 4)]
            for field_name in ("peak", "relaxation"):
                got = getattr(h.data, field_name)
                row.append(format_measurement(got.value, got.err))
                for k in laws:
                    law_values = h.laws.get(k)
                    row.append(
                        "-"
                        if law_values is None
                        else _at_precision(getattr(law_values, field_name).value, got.err)
                    )
            rows.append(row)
        widths = [max(len(r[i]) for r in [head, *rows]) + 2 for i in range(len(head))]
        lines.append(
            f"\nholds of {path} (data ± error from its noise; laws: their "
            "least-squares fit of the record, measured the same way)"
        )
        for r in [head, *rows]:
            lines.append("  " + "".join(f"{c:>{w}}" for c, w in zip(r, widths, strict=True)))
        for rate in (x for x in result.healing if x.path == path):
            parts = [f"data {format_measurement(rate.data.value, rate.data.err)}"]
            parts += [f"{k} {_at_precision(v.value, rate.data.err)}" for k, v in rate.laws.items()]
            lines.append(
                f"  healing rate dΔµ_peak/dlog10(t_hold) over {rate.n_holds} holds: "
                + "; ".join(parts)
            )
    return lines


def _renamed(view) -> bool:
    """Whether the shown quantity is another one than the fitted (1/alpha for alpha): then
    the summary shows both; a mere change of unit (Dc in um) shows the shown one only."""
    return view.inverse or view.label != view.name


def _model_lines(law, model) -> list[str]:
    views = law_views(law, model.parameters, {n: p.unit for n, p in model.parameters.items()})
    parts = []
    for name, p in model.parameters.items():
        view = views[name]
        text = f"{view.label} = {view.interval(p.median, p.q025, p.q975)}"
        if _renamed(view):
            text += f" ({view.name} = {view.si_interval(p.median, p.q025, p.q975)})"
        parts.append(text)
    lines = ["  posterior (median [95 %]): " + "; ".join(parts)]
    ev = model.evidence
    others = [
        f"{name} {format_measurement(v, e) if e is not None else format_number(v, 5)}"
        for name, v, e in ev.estimates()
        if name != ev.method
    ]
    others.append(f"BIC {format_number(ev.bic, 5)}")
    lines.append(
        f"  ln Z = {format_measurement(model.log_evidence, model.log_evidence_err)} by "
        f"{ev.method} ({', '.join(others)})"
    )
    for gap in evidence_disagreements(model):
        lines.append(f"  evidence estimates disagree: {gap}")
    problems = convergence_problems(model)
    if problems:
        lines.append("  NOT CONVERGED: " + "; ".join(problems))
    else:
        lines.append("  converged")
    return lines


def _power_law_lines(pl) -> list[str]:
    g = pl.gamma
    lo, hi = pl.k_range
    lines = [
        f"\npower law V_c ∝ k^-gamma over k = {format_number(lo)} to {format_number(hi)} N/m "
        f"({pl.n_points} points): gamma = {format_measurement(g.value, g.stderr)}, "
        f"95 % {format_bounds(*g.ci95, precision=g.stderr)}"
    ]
    local = {k: v for k, v in pl.local_exponents.items()}
    if local:
        middle = math.sqrt(lo * hi)
        lines.append(
            f"  local exponent -d ln V_c/d ln k at k = {format_number(middle, 3)} N/m (the "
            "geometric middle), from each law's refined fit: "
            + ", ".join(f"law {k} {format_number(v, 3)}" for k, v in local.items())
        )
        lines.append(
            "  (V_c(k) of a law is curved, so its local slope differs from the straight-line gamma)"
        )
    return lines


def stop_start_rows(ss) -> list[tuple[str, str]]:
    """(quantity, value) of one stop-start estimate, every value with its unit and error."""
    rows = [
        (
            "onset stop time tau_N (half height of the spike's step in ln t_s)",
            format_measurement(ss.onset_time.value, ss.onset_time.stderr, "s"),
        ),
    ]
    if ss.theta_at_stop is not None:
        rows.append(("steady state before the stop theta_ss", format_number(ss.theta_at_stop)))
    if ss.tau_from_tstar is not None:
        t = ss.tau_from_tstar
        rows.append(
            (
                "tau from t*(theta_ss) = tau_N (eq. 5, the paper's estimator)",
                format_measurement(t.value, t.stderr, "s"),
            )
        )
    if getattr(ss, "tau_from_onset", None) is not None:
        t = ss.tau_from_onset
        ratio = ss.onset_over_tstar
        rows.append(
            (
                "tau from the simulated protocol's onset t_c(tau) = tau_N"
                + (f" (there tau_N/t* = {format_number(ratio)})" if ratio else ""),
                format_measurement(t.value, t.stderr, "s"),
            )
        )
    if ss.tau_simulation is not None:
        t = ss.tau_simulation
        how = f", {ss.simulation_fit}" if getattr(ss, "simulation_fit", "") else ""
        rows.append(
            (
                f"tau fitted to the simulated stop-start protocol (the estimate{how})",
                format_measurement(t.value, t.stderr, "s"),
            )
        )
    if getattr(ss, "alpha_simulation", None) is not None:
        a = ss.alpha_simulation
        rows.append(
            (
                "alpha fitted jointly to the simulated protocol",
                format_measurement(a.value, a.stderr, "1/m"),
            )
        )
    return rows


def _stop_start_lines(ss) -> list[str]:
    lines = [f"\nstop-start ({ss.path}), law {ss.model}:"]
    lines += [f"  {label}: {value}" for label, value in stop_start_rows(ss)]
    return lines


def join(items: Iterable[str]) -> str:
    return ", ".join(items)


# ----------------------------------------------------------------------------------------
# the notebook view (FitResult._repr_html_)


def _table(head: Iterable[str], rows: Iterable[Iterable[Any]], caption: str = "") -> str:
    from html import escape

    cap = f"<caption style='text-align:left'><b>{escape(caption)}</b></caption>" if caption else ""
    th = "".join(f"<th>{escape(str(h))}</th>" for h in head)
    body = "".join(
        "<tr>" + "".join(f"<td>{escape(str(c))}</td>" for c in row) + "</tr>" for row in rows
    )
    return f"<table>{cap}<thead><tr>{th}</tr></thead><tbody>{body}</tbody></table>"


def _parameter_rows(law, key: str, result) -> list[list[str]]:
    """One row per parameter: the posterior's median [95 %] and best fit, or (before the
    posterior) the last least-squares stage's value +- error."""
    model = result.models.get(key)
    if model is not None:
        units = {n: p.unit for n, p in model.parameters.items()}
        views = law_views(law, model.parameters, units)
        return [
            [key, views[n].label, views[n].interval(p.median, p.q025, p.q975),
             views[n].measurement(p.best_fit), "posterior"]
            for n, p in model.parameters.items()
        ]  # fmt: skip
    est = result.estimates.get(key)
    if est is None or not est.stages:
        return []
    stage, fit = list(est.stages.items())[-1]
    views = law_views(law, fit.parameters)
    return [
        [key, views[n].label, views[n].measurement(e.value, e.stderr), "", stage]
        for n, e in fit.parameters.items()
    ]


def _evidence_rows(result) -> list[list[str]]:
    rows = []
    for key, model in result.models.items():
        problems = convergence_problems(model)
        rows.append(
            [key, format_measurement(model.log_evidence, model.log_evidence_err),
             model.evidence.method, format_number(model.chi2), str(model.n_data),
             "yes" if not problems else "NO: " + "; ".join(problems)]
        )  # fmt: skip
    return rows


def _check_rows(result) -> list[list[str]]:
    rows = []
    for key, model in result.models.items():
        for c in convergence_checks(model):
            word = {True: "passed", False: "FAILED", None: "-"}[c.passed]
            rows.append([key, c.name, word, c.message])
    return rows


def result_html(result) -> str:
    """An HTML view of a fit: the parameters, the evidence and Bayes factors, the
    convergence checks and the warnings, as tables (Jupyter's ``_repr_html_``)."""
    from html import escape

    parts = [
        f"<div><p><b>calib {escape(result.calib_version)}</b>, seed {result.seed}: "
        + escape(", ".join(f"{f.path} ({f.kind}, {f.n_rows} rows)" for f in result.files))
        + "</p>"
    ]
    rows = [r for key in result.laws for r in _parameter_rows(_law(key), key, result)]
    if rows:
        head = ("law", "parameter", "median [95 %] / value", "best fit", "from")
        parts.append(_table(head, rows, "Parameters"))
    if result.models:
        columns = ("law", "ln Z", "method", "chi2", "points", "converged")
        parts.append(_table(columns, _evidence_rows(result), "Evidence"))
    if result.bayes_factors:
        bf_rows = [
            [k.replace("_vs_", " vs "), format_measurement(b.log, b.err), b.wording,
             "yes" if bayes_factor_is_decided(b) else "no (its error exceeds it)"]
            for k, b in result.bayes_factors.items()
        ]  # fmt: skip
        parts.append(_table(("ln B", "value", "wording", "decided"), bf_rows, "Bayes factors"))
    checks = _check_rows(result)
    if checks:
        parts.append(_table(("law", "check", "result", "message"), checks, "Checks"))
    if result.warnings:
        items = "".join(f"<li>{escape(w)}</li>" for w in result.warnings)
        parts.append(f"<p><b>Warnings</b></p><ul>{items}</ul>")
    return "".join(parts) + "</div>"
