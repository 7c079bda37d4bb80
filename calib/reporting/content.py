"""What a report says, independent of how it is rendered.

:func:`build_content` turns a :class:`~calib.reporting.results.SavedRun` (the typed
:class:`~calib.results.FitResult` and the arrays beside it) into a
:class:`ReportContent`: sections of tables, figures (PNG bytes), paragraphs and
alerts, all text plain and unescaped. The HTML and Markdown renderers walk the same
content, so both files say the same thing; escaping is theirs to do.

Nothing here knows a law by name. Laws come in the order of ``result.laws``, each
with its colour (:func:`calib.reporting.style.law_colour`); parameter labels, units
and display conventions come from the laws' declarations
(:class:`calib.presentation.ParameterView`), so 1/alpha is shown in µm as the paper
states it, with the fitted alpha in 1/m beside it. Every number is written by
:mod:`calib.presentation`.
"""

from __future__ import annotations

import base64
import datetime as _dt
import json
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from types import SimpleNamespace
from typing import Any, ClassVar

import numpy as np
import pandas as pd

from calib import __version__
from calib import presentation as fmt
from calib.presentation import STAGE_WORDS, ParameterView, format_measurement
from calib.reporting import figures
from calib.reporting.results import SavedRun
from calib.reporting.style import law_colour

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

MISSING = "—"

#: sample columns that are bookkeeping, not parameters
NON_PARAMETER_COLUMNS = {"log_likelihood", "log_prior", "log_posterior", "log_prob", "walker"}

KASS_RAFTERY = "R. E. Kass and A. E. Raftery, J. Am. Stat. Assoc. 90, 773 (1995)"

#: references of the report layer's footer when a report names none
DEFAULT_REFERENCES = (
    "A. A. Batista and J. M. Carlson, Phys. Rev. E 58, 4985 (1998)",
    "J. M. Carlson and A. A. Batista, Phys. Rev. E 53, 4153 (1996)",
)

#: the run settings, as a reader calls them (unit in brackets where there is one)
SETTING_WORDS = {
    "models": "friction laws fitted, in this order",
    "walkers": "walkers per ensemble",
    "max_steps": "step cap of every chain [steps]",
    "n_tau": "chain length required to stop [autocorrelation times]",
    "temperatures": "rungs of the thermodynamic-integration ladder",
    "exponent": "ladder spacing: beta_i = (i/(K - 1))^exponent",
    "seed": "seed of every random draw",
    "workers": "local worker processes (— : serial)",
    "scheduler": "dask scheduler (— : none)",
    "resume": "continued from saved chains",
    "posterior": "posteriors and evidence computed",
}

#: diagnostics.extra entries written by the fit, as a reader calls them
EXTRA_WORDS = {
    "stop_start_surrogate_error": (
        "stop-start surrogate against direct simulation at the posterior median"
    ),
    "stop_start_outside_box": "stop-start evaluations outside the surrogate's box",
}


# --------------------------------------------------------------------------- blocks


@dataclass(frozen=True)
class Paragraph:
    """A paragraph of plain text."""

    kind: ClassVar[str] = "paragraph"
    text: str


@dataclass(frozen=True)
class Alert:
    """A message the reader must not miss; ``level`` is "ok", "warning" or "error"."""

    kind: ClassVar[str] = "alert"
    text: str
    level: str = "warning"

    @property
    def word(self) -> str:
        return {"error": "ERROR", "ok": "OK"}.get(self.level, "Warning")


@dataclass(frozen=True)
class Table:
    """A table of plain-text cells."""

    kind: ClassVar[str] = "table"
    columns: tuple[str, ...]
    rows: tuple[tuple[str, ...], ...]
    title: str = ""
    note: str = ""
    #: let the last column wrap (free text: metadata, commands, messages)
    wrap_last: bool = False


@dataclass(frozen=True)
class FigureBlock:
    """A rendered figure; saved as ``figures/<name>.png`` and embedded in the HTML."""

    kind: ClassVar[str] = "figure"
    name: str
    title: str
    caption: str
    png: bytes = field(repr=False)

    @property
    def filename(self) -> str:
        return f"{self.name}.png"

    @property
    def data_uri(self) -> str:
        return "data:image/png;base64," + base64.b64encode(self.png).decode("ascii")


@dataclass(frozen=True)
class Verdict:
    """The comparison of the laws: one headline per Bayes factor, then what the
    reader must know to trust it (each law's convergence, disagreeing evidence)."""

    kind: ClassVar[str] = "verdict"
    headlines: tuple[str, ...]
    statements: tuple[Alert, ...]
    source: str

    @property
    def headline(self) -> str:
        return self.headlines[0] if self.headlines else ""

    @property
    def wording_source(self) -> str:
        return self.source


Block = Paragraph | Alert | Table | FigureBlock | Verdict


@dataclass(frozen=True)
class Section:
    """A titled part of the report; ``anchor`` is its HTML id."""

    anchor: str
    title: str
    blocks: tuple[Block, ...]


@dataclass(frozen=True)
class ReportContent:
    """Everything a report shows."""

    title: str
    subtitle: str
    verdict: Verdict | None
    alerts: tuple[Alert, ...]
    sections: tuple[Section, ...]
    references: tuple[str, ...] = DEFAULT_REFERENCES

    @property
    def figures(self) -> list[FigureBlock]:
        return [b for s in self.sections for b in s.blocks if isinstance(b, FigureBlock)]


# ----------------------------------------------------------------------- formatting


def format_value(value: Any, digits: int = 4) -> str:
    """Any cell value as text: numbers by :func:`calib.presentation.format_number`,
    booleans as yes/no, None as a dash."""
    if isinstance(value, bool):
        return "yes" if value else "no"
    if value is None:
        return MISSING
    if isinstance(value, int | float):
        return fmt.format_number(value, digits)
    if isinstance(value, str):
        return value
    return json.dumps(value, ensure_ascii=False)


def format_number(value: Any, digits: int = 4) -> str:
    """A table cell (see :func:`format_value`); kept under this name for the paper."""
    return format_value(value, digits)


def format_value_error(value: Any, error: Any = None) -> str:
    """``value ± error`` (see :func:`calib.presentation.format_measurement`)."""
    return MISSING if value is None else format_measurement(value, error)


def _yes_no(flag: bool | None) -> str:
    return MISSING if flag is None else ("yes" if flag else "no")


def _now() -> str:
    return _dt.datetime.now(_dt.UTC).replace(microsecond=0).isoformat()


def _file_name(path: str) -> str:
    return str(path).replace("\\", "/").rsplit("/", 1)[-1] if path else "data"


def _sampled_label(name: str) -> str:
    """``log10_tau`` -> ``log10(tau)``."""
    return f"log10({name[6:]})" if name.startswith("log10_") else name


# ------------------------------------------------------------------------- builder


class _Builder:
    """Collects sections, alerts and problems while reading a :class:`SavedRun`."""

    def __init__(self, run: SavedRun):
        self.run = run
        self.result = run.result
        self.laws = list(run.laws)
        self.colours = {key: law_colour(key, self.laws) for key in self.laws}
        self.alerts: list[Alert] = []
        self.problems: list[str] = list(run.problems)
        self.missing: list[str] = list(run.missing)
        self._laws: dict[str, Any] = {}

    # -- laws and their parameters

    def law(self, key: str):
        """The registered law of a results key, or None (a plugin not loaded)."""
        if key not in self._laws:
            from calib.errors import InputError
            from calib.laws import get_law

            try:
                self._laws[key] = get_law(key)
            except InputError:
                self._laws[key] = None
                self.problems.append(
                    f"law {key!r} is not known to this calib: its parameters are shown in SI "
                    "without the law's display conventions"
                )
        return self._laws[key]

    def law_title(self, key: str) -> str:
        law = self.law(key)
        return f"Law {key}: {law.title}" if law is not None else f"Law {key}"

    def views(self, key: str | None, names, units=None) -> dict[str, ParameterView]:
        """Views of parameters of law ``key`` (None: the first law that declares each),
        noise parameters of the observables included."""
        from calib.observables import NUISANCE_SPECS

        units = dict(units or {})
        out = {}
        for name in names:
            spec = None
            for k in [key] if key is not None else self.laws:
                law = self.law(k)
                found = [s for s in law.specs if s.name == name] if law is not None else []
                if found:
                    spec = found[0]
                    break
            spec = spec or NUISANCE_SPECS.get(name)
            out[name] = (
                fmt.view_of(spec) if spec is not None else ParameterView(name, units.get(name, ""))
            )
        return out

    def figure(
        self,
        name: str,
        title: str,
        caption: str,
        make: Callable[[], Any],
        tight: bool = False,
    ) -> FigureBlock | None:
        """Draw one figure; messages logged while drawing become notes of the report,
        and a figure that cannot be drawn from the saved data is a warning."""
        with figures.captured_messages() as messages:
            try:
                png = figures.to_png(make(), tight=tight)
            except (KeyError, ValueError, TypeError, IndexError) as exc:
                png = None
                self.problems.append(
                    f"figure {name!r} could not be drawn: {type(exc).__name__}: {exc}"
                )
        for message in dict.fromkeys(messages):
            self.problems.append(f"while drawing figure {name!r}: {message}")
        if png is None:
            return None
        return FigureBlock(name=name, title=title, caption=caption, png=png)

    # -- the data files as read

    def vc_tables(self) -> list[tuple[str, pd.DataFrame]]:
        return [
            (_file_name(record.path), frame)
            for record, frame in self.run.data
            if frame is not None and {"k [N/m]", "Vc [m/s]"} <= set(frame.columns)
        ]

    def stop_start_tables(self) -> list[tuple[str, pd.DataFrame]]:
        return [
            (_file_name(record.path), frame)
            for record, frame in self.run.data
            if frame is not None and {"stop_time [s]", "spike [N]"} <= set(frame.columns)
        ]


# -------------------------------------------------------------------- run and data


def _run_section(b: _Builder, rebuilt: bool) -> Section:
    r = b.result
    rows = [
        ("calib version of the run", r.calib_version),
        ("command", r.command or MISSING),
        ("seed", str(r.seed)),
        ("created", r.created),
        ("results directory", str(b.run.directory)),
    ]
    if rebuilt:
        rows.append(("report rebuilt", f"{_now()} by calib {__version__} (calib report)"))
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


def _settings_rows(b: _Builder, settings: Mapping[str, Any]) -> list[tuple[str, str, str]]:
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
                rows.append(("priors", "none", "every law's default priors (below)"))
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


def _priors_rows(b: _Builder) -> list[tuple[str, str, str, str]]:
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


def _spec_named(b: _Builder, key: str, name: str):
    from calib.observables import NUISANCE_SPECS

    law = b.law(key)
    for s in law.specs if law is not None else ():
        if s.name == name:
            return s
    return NUISANCE_SPECS.get(name)


def _data_section(b: _Builder) -> Section:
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
        blocks.append(Paragraph("No SI copy of the data was saved, so the data are not plotted."))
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


# ---------------------------------------------------------------------- estimators


def _estimator_section(b: _Builder) -> Section | None:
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


def _estimator_tables(b: _Builder, key: str, est) -> list[Block]:
    stages = list(est.stages.items())
    names = list(dict.fromkeys(n for _, fit in stages for n in fit.parameters))
    views = b.views(key, names)
    columns = ["parameter"]
    for stage, _ in stages:
        columns += [STAGE_WORDS.get(stage, stage), "95 % interval"]
    columns.append("shift")
    rows = []
    for name in names:
        view = views[name]
        rows.append(_estimate_row(view, stages, si=False, shift=None))
        if view.converted:
            rows.append(_estimate_row(view, stages, si=True, shift=est.shift.get(name)))
    rows += _stage_statistics(stages)
    blocks: list[Block] = [
        Table(
            title=f"{b.law_title(key)}: least-squares estimates",
            columns=tuple(columns),
            rows=tuple(rows),
            note="closed form: the law's closed-form V_c (its Hopf point) fitted to the data; "
            "simulation-refined: V_c predicted by simulating the law, started from the "
            "closed-form optimum. ± is the standard error; the 95 % interval is the profile "
            "likelihood's. shift: change of the simulation-refined value from the closed form.",
        )
    ]
    flags: dict[str, list[str]] = {}
    for stage, fit in stages:
        for text in (*fit.flagged, *fit.notes):
            flags.setdefault(text, []).append(STAGE_WORDS.get(stage, stage))
    for text, where in flags.items():
        blocks.append(Alert(f"Law {key} ({', '.join(where)}): {text}"))
    return blocks


def _estimate_row(view: ParameterView, stages, si: bool, shift) -> tuple[str, ...]:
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
    if shift is None and len(shown) >= 2 and shown[0] and shown[-1] is not None:
        shift = shown[-1] / shown[0] - 1.0
    cells.append(fmt.format_percent(shift) if shift is not None else MISSING)
    return tuple(cells)


def _stage_statistics(stages) -> list[tuple[str, ...]]:
    def row(label, values):
        out = [label]
        for v in values:
            out += [v, ""]
        return (*out, "")

    rows = [
        row("χ² / points", [f"{format_number(f.chi2)} / {f.n_points}" for _, f in stages]),
        row("AIC", [format_number(f.aic) for _, f in stages]),
        row("BIC", [format_number(f.bic) for _, f in stages]),
    ]
    if any(f.noise is not None for _, f in stages):
        rows.append(
            row(
                "relative noise of V_c fitted from the residuals",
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


def _stop_start_tables(b: _Builder, path: str, estimates) -> list[Block]:
    first = estimates[0]
    n_rows = next((f.n_rows for f in b.result.files if f.path == path), None)
    points = f" for {n_rows} stop times" if n_rows else ""
    onset = first.onset_time
    step = Table(
        title=f"Stop-start onset: {_file_name(path)}",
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
            title=f"Stop-start estimates of τ: {_file_name(path)}",
            columns=("quantity", *(f"law {k}" for k in keys)),
            rows=tuple(rows),
            note=note,
        ),
    ]


def _estimate_text(estimate, unit: str) -> str:
    if estimate is None:
        return MISSING
    return format_measurement(estimate.value, estimate.stderr, unit)


# ---------------------------------------------------------------------- posteriors


def _parameter_columns(samples: pd.DataFrame) -> list[str]:
    return [c for c in samples.columns if figures.split_column(c)[0] not in NON_PARAMETER_COLUMNS]


def _law_section(b: _Builder, key: str, model) -> Section:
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
                ("converged", _yes_no(not fmt.convergence_problems(model))),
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


def _law_figures(b: _Builder, key: str, model, views) -> list[Block]:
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


def _corner(b: _Builder, key: str, model, samples: pd.DataFrame) -> FigureBlock | None:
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


def _verdict(b: _Builder) -> Verdict | None:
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


def _evidence_section(b: _Builder, verdict: Verdict | None) -> Section:
    r = b.result
    rows, ladders = [], {}
    for key in b.laws:
        model = r.models.get(key)
        if model is None:
            continue
        ev = model.evidence
        rows.append(
            (
                f"law {key}",
                format_measurement(model.log_evidence, model.log_evidence_err),
                format_measurement(ev.thermodynamic.value, ev.thermodynamic.err),
                format_measurement(ev.stepping_stone.value, ev.stepping_stone.err),
                format_number(ev.laplace, 5),
                format_number(ev.bic, 5),
            )
        )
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
            columns=(
                "law",
                "ln Z (adopted)",
                "thermodynamic integration",
                "stepping stone",
                "Laplace",
                "BIC",
            ),
            rows=tuple(rows),
            note="The adopted ln Z is thermodynamic integration's. Laplace (a Gaussian at the "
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


def _diagnostics_section(b: _Builder) -> Section:
    blocks: list[Block] = []
    n_tau = b.result.settings.get("n_tau")
    for key in b.laws:
        model = b.result.models.get(key)
        if model is None:
            continue
        d = model.diagnostics
        ti = model.evidence.thermodynamic
        rows = [
            ("converged", _yes_no(not fmt.convergence_problems(model))),
            ("posterior sampler", d.message or MISSING),
            ("evidence ladder", d.evidence_message or MISSING),
            ("mean acceptance fraction", format_number(d.acceptance_fraction, 2)),
            ("steps", str(d.n_steps)),
            (
                "chain length / autocorrelation time",
                format_number(d.chain_over_tau, 3)
                + (f" (required: {format_value(n_tau)})" if n_tau is not None else ""),
            ),
        ]
        rows += [
            (f"autocorrelation time of {_sampled_label(n)} [steps]", format_number(v, 3))
            for n, v in d.autocorr_time.items()
        ]
        rows.append(
            (
                "error of ln Z by thermodynamic integration",
                f"{format_number(ti.err, 2)} (Monte Carlo {format_number(ti.mc_err, 2)}, "
                f"discretisation of the ladder {format_number(ti.discretisation_err, 2)})",
            )
        )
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
        if name == "convergence":
            continue
        label = EXTRA_WORDS.get(name, name.replace("_", " "))
        if name == "stop_start_surrogate_error" and isinstance(value, int | float):
            text = f"{format_number(100 * value, 2)} % of the largest spike"
        else:
            text = format_value(value)
        rows.append((label, text))
    return rows


def _trace(b: _Builder, key: str, model, chain) -> FigureBlock | None:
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
    b = _Builder(run)
    r = run.result
    sections = [_run_section(b, rebuilt), _data_section(b)]
    estimators = _estimator_section(b)
    if estimators is not None:
        sections.append(estimators)
    verdict = _verdict(b)
    if r.models:
        sections += [_law_section(b, key, r.models[key]) for key in b.laws if key in r.models]
        sections.append(_evidence_section(b, verdict))
        sections.append(_diagnostics_section(b))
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
        verdict=verdict,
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


def _references(b: _Builder) -> tuple[str, ...]:
    refs = [b.law(k).reference for k in b.laws if b.law(k) is not None and b.law(k).reference]
    if b.result.bayes_factors:
        refs.append(KASS_RAFTERY)
    return tuple(dict.fromkeys(refs))
