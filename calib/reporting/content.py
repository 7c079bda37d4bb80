"""What a report says, independent of how it is rendered.

:func:`build_content` turns :class:`~calib.reporting.results.Results` into a
:class:`ReportContent`: sections of tables, figures (PNG bytes), paragraphs and
alerts, all text plain and unescaped. The HTML and Markdown renderers walk the same
content, so both files say the same thing; escaping is theirs to do.
"""

from __future__ import annotations

import base64
import datetime as _dt
import json
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, ClassVar

import pandas as pd

from calib import __version__
from calib.reporting import figures
from calib.reporting.results import MODELS, Results, finite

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
    "kass_raftery_wording",
]

MISSING = "—"

#: units of the estimator quantities in ``summary["estimates"]`` (SI)
ESTIMATE_UNITS = {
    "tau": "s",
    "alpha": "1/m",
    "onset_time": "s",
    "tau_from_tstar": "s",
    "tau_simulation": "s",
    "gamma": "",
}

#: sample columns that are bookkeeping, not parameters
NON_PARAMETER_COLUMNS = {
    "log_likelihood",
    "log_prior",
    "log_posterior",
    "log_prob",
    "walker",
    "step",
}

KASS_RAFTERY = "Kass & Raftery, J. Am. Stat. Assoc. 90, 773 (1995)"


# --------------------------------------------------------------------------- blocks


@dataclass(frozen=True)
class Paragraph:
    """A paragraph of plain text."""

    kind: ClassVar[str] = "paragraph"
    text: str


@dataclass(frozen=True)
class Alert:
    """A message the reader must not miss; ``level`` is "warning" or "error"."""

    kind: ClassVar[str] = "alert"
    text: str
    level: str = "warning"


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
    """The model comparison: ln B(II vs I), its error and the Kass-Raftery wording."""

    kind: ClassVar[str] = "verdict"
    log_bayes_factor: float | None
    error: float | None
    preferred_model: str | None
    wording: str
    wording_source: str

    @property
    def headline(self) -> str:
        value = format_value_error(self.log_bayes_factor, self.error)
        preferred = f"model {self.preferred_model} preferred" if self.preferred_model else ""
        parts = [f"ln B(II vs I) = {value}", preferred, self.wording]
        return " — ".join(p for p in parts if p)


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

    @property
    def figures(self) -> list[FigureBlock]:
        return [b for s in self.sections for b in s.blocks if isinstance(b, FigureBlock)]


# ----------------------------------------------------------------------- formatting


def format_number(value: Any, digits: int = 4) -> str:
    """A number with ``digits`` significant digits, scientific when very large or small."""
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, int):
        return str(value)
    if not isinstance(value, float):
        return MISSING if value is None else str(value)
    if math.isnan(value):
        return "NaN"
    if math.isinf(value):
        return "∞" if value > 0 else "−∞"
    if value == 0 or 1e-3 <= abs(value) < 1e5:
        return f"{value:.{digits}g}"
    return f"{value:.{digits - 1}e}"


def format_value_error(value: Any, error: Any = None) -> str:
    """``value ± error`` with the error to two significant digits and the value to match.

    >>> format_value_error(1.23456, 0.0123)
    '1.235 ± 0.012'
    >>> format_value_error(2.5e6, 3.1e4)
    '(2.500 ± 0.031)e+06'
    """
    v, e = finite(value), finite(error)
    if v is None:
        return format_number(value) if isinstance(value, float) else MISSING
    if e is None or e <= 0:
        return format_number(v)
    err_exp = math.floor(math.log10(e))
    val_exp = math.floor(math.log10(abs(v))) if v != 0 else err_exp
    if -3 <= val_exp < 5 and err_exp >= -3:
        decimals = max(1 - err_exp, 0)
        return f"{v:.{decimals}f} ± {e:.{decimals}f}"
    exp = max(val_exp, err_exp)
    decimals = min(max(exp - err_exp + 1, 0), 12)
    scale = 10.0**exp
    return f"({v / scale:.{decimals}f} ± {e / scale:.{decimals}f})e{exp:+03d}"


def _interval(pair: Any) -> str:
    if isinstance(pair, list | tuple) and len(pair) == 2:
        return f"[{format_number(pair[0])}, {format_number(pair[1])}]"
    return MISSING


def kass_raftery_wording(log_bayes_factor: float) -> str:
    """Kass & Raftery (1995) wording for ln B of model II against model I (2 ln B scale)."""
    two_ln_b = 2.0 * abs(log_bayes_factor)
    favoured = "model II" if log_bayes_factor > 0 else "model I"
    if two_ln_b < 2:
        return f"not worth more than a bare mention (for {favoured})"
    if two_ln_b < 6:
        return f"positive evidence for {favoured}"
    if two_ln_b < 10:
        return f"strong evidence for {favoured}"
    return f"very strong evidence for {favoured}"


def _cell(node: Any, key: str = "value") -> str:
    """A ``{"value", "stderr"/"err"}`` node (or a bare number) as text."""
    if isinstance(node, dict):
        error = node.get("stderr", node.get("err"))
        return format_value_error(node.get(key), error)
    return format_number(node) if node is not None else MISSING


def _text(value: Any) -> str:
    if value is None:
        return MISSING
    if isinstance(value, str):
        return value
    if isinstance(value, int | float | bool):
        return format_number(value)
    return json.dumps(value, ensure_ascii=False)


# ------------------------------------------------------------------------- sections


class _Builder:
    """Collects sections, alerts and problems while reading :class:`Results`."""

    def __init__(self, results: Results):
        self.results = results
        self.summary = results.summary
        self.alerts: list[Alert] = []
        self.problems: list[str] = list(results.problems)
        self.missing: list[str] = list(results.missing)

    def figure(
        self, name: str, title: str, caption: str, make: Callable[[], Any]
    ) -> FigureBlock | None:
        """Draw one figure; a figure that cannot be drawn from the saved data is a warning."""
        try:
            fig = make()
        except (KeyError, ValueError, TypeError, IndexError) as exc:
            self.problems.append(f"figure {name!r} could not be drawn: {type(exc).__name__}: {exc}")
            return None
        return FigureBlock(name=name, title=title, caption=caption, png=figures.to_png(fig))

    # -- the tables of data files

    def vc_tables(self) -> list[tuple[str, pd.DataFrame]]:
        return [
            (_file_name(entry), frame)
            for entry, frame in self.results.data
            if frame is not None and {"k [N/m]", "Vc [m/s]"} <= set(frame.columns)
        ]

    def stop_start_tables(self) -> list[tuple[str, pd.DataFrame]]:
        return [
            (_file_name(entry), frame)
            for entry, frame in self.results.data
            if frame is not None and {"stop_time [s]", "spike [N]"} <= set(frame.columns)
        ]

    # -- sections

    def run_section(self) -> Section:
        s = self.summary
        rows = [
            ("calib version (run)", _text(s.get("calib_version"))),
            ("command", _text(s.get("command"))),
            ("seed", _text(s.get("seed"))),
            ("created", _text(s.get("created"))),
            ("results directory", str(self.results.directory)),
            ("report rebuilt", f"{_now()} by calib {__version__}"),
        ]
        blocks: list[Block] = [Table(columns=("", ""), rows=tuple(rows), wrap_last=True)]
        settings = s.get("settings")
        if isinstance(settings, dict) and settings:
            flat = _flatten(settings)
            blocks.append(
                Table(
                    title="Settings",
                    columns=("setting", "value"),
                    wrap_last=True,
                    rows=tuple((key, _text(value)) for key, value in flat),
                )
            )
        return Section("run", "Run", tuple(blocks))

    def data_section(self) -> Section:
        files = [entry for entry, _ in self.results.data]
        blocks: list[Block] = []
        if files:
            rows = []
            for entry in files:
                sha = entry.get("sha256")
                metadata = entry.get("metadata")
                meta_text = (
                    "; ".join(f"{key} = {_metadata_value(v)}" for key, v in metadata.items())
                    if isinstance(metadata, dict)
                    else ""
                )
                rows.append(
                    (
                        _text(entry.get("path")),
                        sha[:12] if isinstance(sha, str) else MISSING,
                        _text(entry.get("kind")),
                        _text(entry.get("n_rows")),
                        meta_text or MISSING,
                    )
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
            self.missing.append("summary.json lists no data files")
        vc = self.vc_tables()
        if vc:
            block = self.figure(
                "data_vc",
                "Critical velocity against stiffness",
                "Measured V_c(k), log-log; filled circles: stiffness sweep up, open squares: down.",
                lambda: figures.data_vc_figure(vc),
            )
            blocks += [block] if block else []
        ss = self.stop_start_tables()
        if ss:
            block = self.figure(
                "data_stop_start",
                "Stop-start spikes",
                "Measured friction spike against stop time (log x).",
                lambda: figures.data_stop_start_figure(ss),
            )
            blocks += [block] if block else []
        if files and not vc and not ss:
            blocks.append(
                Paragraph("No SI copy of the data was saved, so the data are not plotted.")
            )
        return Section("data", "Data", tuple(blocks))

    def estimator_section(self) -> Section | None:
        estimates = self.summary.get("estimates")
        if not isinstance(estimates, dict) or not estimates:
            self.missing.append("summary.json has no 'estimates': no estimator tables")
            return None
        blocks: list[Block] = []
        for model in MODELS:
            node = estimates.get(model)
            if not isinstance(node, dict):
                continue
            blocks += self._estimator_tables(model, node)
        power = estimates.get("power_law")
        if isinstance(power, dict):
            gamma = power.get("gamma") if isinstance(power.get("gamma"), dict) else {}
            local = power.get("local_exponents")
            local = local if isinstance(local, dict) else {}
            rows = [
                ("exponent γ (V_c ∝ k^γ)", _cell(gamma), _interval(gamma.get("ci95"))),
                ("k range [N/m]", _interval(power.get("k_range")), ""),
            ]
            rows += [
                (f"local exponent of model {m}", _cell(local.get(m)), "")
                for m in MODELS
                if m in local
            ]
            blocks.append(
                Table(
                    title="Power law of the data",
                    columns=("quantity", "value", "95 % interval"),
                    rows=tuple(rows),
                )
            )
        stop = estimates.get("stop_start")
        if isinstance(stop, dict):
            names = {
                "onset_time": "onset time t* of the spike",
                "tau_from_tstar": "τ from t* (closed form)",
                "tau_simulation": "τ on the simulation",
            }
            rows = [
                (label, _cell(stop.get(key)), ESTIMATE_UNITS[key])
                for key, label in names.items()
                if key in stop
            ]
            rows += [
                (key, _cell(value), ESTIMATE_UNITS.get(key, ""))
                for key, value in stop.items()
                if key not in names
            ]
            blocks.append(
                Table(
                    title="Stop-start estimates",
                    columns=("quantity", "value", "unit"),
                    rows=tuple(rows),
                )
            )
        else:
            self.missing.append("no stop-start estimates (no stop-start data in this run)")
        return Section("estimators", "Estimators", tuple(blocks))

    def _estimator_tables(self, model: str, node: dict[str, Any]) -> list[Block]:
        analytic = node.get("analytic") if isinstance(node.get("analytic"), dict) else {}
        simulation = node.get("simulation") if isinstance(node.get("simulation"), dict) else {}
        shift = node.get("shift") if isinstance(node.get("shift"), dict) else {}
        params = [p for p in ("tau", "alpha") if p in analytic or p in simulation]
        params += [
            p
            for p in {**analytic, **simulation}
            if isinstance({**analytic, **simulation}[p], dict)
            and "value" in {**analytic, **simulation}[p]
            and p not in params
        ]
        rows = []
        for p in params:
            ci_a = analytic.get("ci95", {}) if isinstance(analytic.get("ci95"), dict) else {}
            ci_s = simulation.get("ci95", {}) if isinstance(simulation.get("ci95"), dict) else {}
            rel = finite(shift.get(p))
            rows.append(
                (
                    p,
                    ESTIMATE_UNITS.get(p, ""),
                    _cell(analytic.get(p)),
                    _interval(ci_a.get(p)),
                    _cell(simulation.get(p)),
                    _interval(ci_s.get(p)),
                    MISSING if rel is None else f"{100 * rel:+.2f} %",
                )
            )
        for key, label in (("chi2", "χ²"), ("n_points", "points"), ("aic", "AIC"), ("bic", "BIC")):
            if key in analytic or key in simulation:
                rows.append(
                    (label, "", _text(analytic.get(key)), "", _text(simulation.get(key)), "", "")
                )
        blocks: list[Block] = [
            Table(
                title=f"Model {model}: closed form and simulation-refined estimates",
                columns=(
                    "parameter",
                    "unit",
                    "closed form",
                    "95 % interval",
                    "simulation",
                    "95 % interval",
                    "shift",
                ),
                rows=tuple(rows),
                note="shift: relative change of the simulation-refined value from the closed form.",
            )
        ]
        for label, fit in (("closed form", analytic), ("simulation", simulation)):
            flagged = fit.get("flagged")
            if isinstance(flagged, list) and flagged:
                blocks.append(
                    Alert(
                        f"Model {model}, {label}: flagged points: " + ", ".join(map(_text, flagged))
                    )
                )
        return blocks

    def model_section(self, model: str, node: dict[str, Any]) -> Section:
        blocks: list[Block] = []
        params = node.get("parameters") if isinstance(node.get("parameters"), dict) else {}
        if params:
            rows = []
            for name, p in params.items():
                p = p if isinstance(p, dict) else {}
                rows.append(
                    (
                        name,
                        _text(p.get("unit")) if p.get("unit") else "",
                        _text(p.get("median")),
                        f"[{_text(p.get('q025'))}, {_text(p.get('q975'))}]",
                        _text(p.get("best_fit")),
                    )
                )
            blocks.append(
                Table(
                    title="Posterior",
                    columns=("parameter", "unit", "median", "95 % interval", "best fit"),
                    rows=tuple(rows),
                )
            )
        stats = [
            ("χ² at best fit", _text(node.get("chi2"))),
            ("data points", _text(node.get("n_data"))),
            ("converged", _text(node.get("converged"))),
        ]
        blocks.append(Table(columns=("", ""), rows=tuple(stats)))
        if node.get("converged") is False:
            blocks.append(
                Alert(
                    f"Model {model}: the MCMC did NOT converge; treat its numbers with care.",
                    "error",
                )
            )

        samples = self.results.samples.get(model)
        if samples is not None:
            columns = [
                c
                for c in samples.columns
                if figures.split_column(c)[0] not in NON_PARAMETER_COLUMNS
            ]
            truths = []
            for column in columns:
                p = params.get(figures.split_column(column)[0])
                truths.append(finite(p.get("best_fit")) if isinstance(p, dict) else None)
            if columns:
                block = self.figure(
                    f"corner_{model}",
                    f"Model {model}: posterior",
                    f"Corner plot of {len(samples)} posterior samples of model {model}; "
                    "orange lines: best fit.",
                    lambda: figures.corner_figure(
                        samples[columns],
                        model,
                        truths if any(t is not None for t in truths) else None,
                    ),
                )
                blocks += [block] if block else []
        predictive = self.results.predictive
        if predictive is not None and any(f"_{model}_median" in c for c in predictive.columns):
            vc = self.vc_tables()
            block = self.figure(
                f"predictive_{model}",
                f"Model {model}: posterior-predictive V_c(k)",
                "Shaded: 95 % posterior-predictive band; solid/dashed: median for the sweep "
                "up/down; dotted: closed-form best fit; points: data. Lower panel: residuals "
                "in units of the measurement error.",
                lambda: figures.predictive_figure(predictive, model, vc),
            )
            blocks += [block] if block else []
        fit = self.results.stop_start_fit
        if (
            fit is not None
            and f"spike_{model} [N]" in fit.columns
            and "stop_time [s]" in fit.columns
        ):
            ss = self.stop_start_tables()
            block = self.figure(
                f"stop_start_fit_{model}",
                f"Model {model}: stop-start fit",
                f"Stop-start spikes with the curve of model {model} (the other model dashed).",
                lambda: figures.stop_start_fit_figure(fit, model, ss),
            )
            blocks += [block] if block else []
        return Section(f"model-{model}", f"Model {model}", tuple(blocks))

    def verdict(self) -> Verdict | None:
        s = self.summary
        log_bf = finite(s.get("log_bayes_factor_II_vs_I"))
        wording = s.get("bayes_factor_wording")
        if log_bf is None and not wording:
            return None
        source = "as computed by the run"
        if not isinstance(wording, str) or not wording:
            wording = kass_raftery_wording(log_bf) if log_bf is not None else ""
            source = "wording derived by the report from ln B"
        preferred = s.get("preferred_model")
        return Verdict(
            log_bayes_factor=log_bf,
            error=finite(s.get("log_bayes_factor_err")),
            preferred_model=str(preferred) if preferred is not None else None,
            wording=wording,
            wording_source=f"{source}; scale of {KASS_RAFTERY}",
        )

    def evidence_section(self, models: dict[str, Any], verdict: Verdict | None) -> Section:
        rows = []
        ladders = {}
        for model in MODELS:
            node = models.get(model)
            if not isinstance(node, dict):
                continue
            evidence = node.get("evidence") if isinstance(node.get("evidence"), dict) else {}
            rows.append(
                (
                    f"model {model}",
                    format_value_error(node.get("log_evidence"), node.get("log_evidence_err")),
                    _cell(evidence.get("thermodynamic")),
                    _cell(evidence.get("stepping_stone")),
                    _text(evidence.get("laplace")),
                    _text(evidence.get("bic")),
                )
            )
            ladder = evidence.get("ladder")
            if (
                isinstance(ladder, dict)
                and isinstance(ladder.get("beta"), list)
                and isinstance(ladder.get("mean_log_likelihood"), list)
                and len(ladder["beta"]) == len(ladder["mean_log_likelihood"]) > 1
            ):
                ladders[model] = ladder
        blocks: list[Block] = []
        if verdict is not None:
            blocks.append(verdict)
        else:
            self.missing.append("summary.json has no Bayes factor")
        blocks.append(
            Table(
                title="Log-evidence ln Z per model",
                columns=(
                    "model",
                    "ln Z (adopted)",
                    "thermodynamic integration",
                    "stepping stone",
                    "Laplace",
                    "BIC",
                ),
                rows=tuple(rows),
                note="Laplace and BIC are the approximations reported by the run, for comparison.",
            )
        )
        if ladders:
            block = self.figure(
                "ti_integrand",
                "Thermodynamic-integration integrand",
                "Mean log-likelihood against inverse temperature β; ln Z is its integral over "
                "β from 0 to 1.",
                lambda: figures.thermodynamic_integrand_figure(ladders),
            )
            blocks += [block] if block else []
        else:
            self.missing.append("no temperature ladder: no thermodynamic-integration plot")
        return Section("evidence", "Evidence and Bayes factor", tuple(blocks))

    def diagnostics_section(self, models: dict[str, Any]) -> Section:
        blocks: list[Block] = []
        for model in MODELS:
            node = models.get(model)
            if not isinstance(node, dict):
                continue
            diag = node.get("diagnostics") if isinstance(node.get("diagnostics"), dict) else {}
            rows = [
                ("converged", _text(node.get("converged"))),
                ("acceptance fraction", _text(diag.get("acceptance_fraction"))),
                ("steps", _text(diag.get("n_steps"))),
                ("chain length / autocorrelation time", _text(diag.get("chain_over_tau"))),
            ]
            autocorr = diag.get("autocorr_time")
            if isinstance(autocorr, dict):
                rows += [
                    (f"autocorrelation time of {n} [steps]", _text(v)) for n, v in autocorr.items()
                ]
            if diag.get("message"):
                rows.append(("message", _text(diag.get("message"))))
            blocks.append(
                Table(title=f"Model {model}", columns=("", ""), rows=tuple(rows), wrap_last=True)
            )
            if node.get("converged") is False:
                alert = Alert(
                    f"Model {model} did NOT converge"
                    + (f": {diag['message']}" if diag.get("message") else "")
                    + ". Run longer before trusting its posterior and evidence.",
                    "error",
                )
                blocks.append(alert)
                self.alerts.append(alert)
            elif node.get("converged") is None:
                self.alerts.append(Alert(f"Model {model}: convergence was not recorded."))
            chain = self.results.chains.get(model)
            if chain is not None:
                columns = self._trace_columns(model, node, chain.chain.shape[2])
                block = self.figure(
                    f"trace_{model}",
                    f"Model {model}: traces",
                    f"Walker positions and log-posterior against step for model {model}.",
                    lambda chain=chain, columns=columns, model=model: figures.trace_figure(
                        chain.chain, chain.log_prob, columns, model
                    ),
                )
                blocks += [block] if block else []
        return Section("diagnostics", "MCMC diagnostics", tuple(blocks))

    def _trace_columns(self, model: str, node: dict[str, Any], n_dim: int) -> list[str]:
        samples = self.results.samples.get(model)
        if samples is not None:
            columns = [
                c
                for c in samples.columns
                if figures.split_column(c)[0] not in NON_PARAMETER_COLUMNS
            ]
            if len(columns) == n_dim:
                return columns
        params = node.get("parameters")
        if isinstance(params, dict) and len(params) == n_dim:
            return [
                f"{n} [{p['unit']}]" if isinstance(p, dict) and p.get("unit") else n
                for n, p in params.items()
            ]
        return [f"parameter {i}" for i in range(n_dim)]


def _file_name(entry: dict[str, Any]) -> str:
    path = entry.get("path")
    return str(path).replace("\\", "/").rsplit("/", 1)[-1] if path else "data"


def _metadata_value(node: Any) -> str:
    if isinstance(node, dict):
        if node.get("raw") not in (None, ""):
            return str(node["raw"])
        value = _text(node.get("value"))
        return f"{value} {node['unit']}" if node.get("unit") else value
    return _text(node)


def _flatten(tree: dict[str, Any], prefix: str = "") -> list[tuple[str, Any]]:
    out: list[tuple[str, Any]] = []
    for key, value in tree.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict) and value:
            out += _flatten(value, f"{name}.")
        else:
            out.append((name, value))
    return out


def _now() -> str:
    return _dt.datetime.now(_dt.UTC).replace(microsecond=0).isoformat()


def build_content(results: Results) -> ReportContent:
    """Read ``results`` into the sections, tables and figures of a report.

    Absent parts are skipped and listed under "Not in this run"; every warning of the
    run and every problem met while reading is listed under "Warnings".
    """
    b = _Builder(results)
    summary = results.summary
    sections = [b.run_section(), b.data_section()]
    estimators = b.estimator_section()
    if estimators is not None:
        sections.append(estimators)
    models = summary.get("models")
    models = models if isinstance(models, dict) else {}
    verdict = b.verdict()
    if models:
        sections += [
            b.model_section(m, models[m]) for m in MODELS if isinstance(models.get(m), dict)
        ]
        sections.append(b.evidence_section(models, verdict))
        sections.append(b.diagnostics_section(models))
    else:
        b.missing.append(
            "summary.json has no 'models' section: no posteriors, evidence or MCMC diagnostics"
        )
        if verdict is not None:
            sections.append(Section("evidence", "Evidence and Bayes factor", (verdict,)))

    warnings = summary.get("warnings")
    warnings = [_text(w) for w in warnings] if isinstance(warnings, list) else []
    all_warnings = warnings + b.problems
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

    lubricants = [
        _metadata_value(entry["metadata"]["lubricant"])
        for entry, _ in results.data
        if isinstance(entry.get("metadata"), dict) and "lubricant" in entry["metadata"]
    ]
    subject = ", ".join(dict.fromkeys(lubricants)) or results.directory.name
    return ReportContent(
        title=f"calib report: {subject}",
        subtitle=(
            "Rate-and-state friction models I and II "
            "(Batista & Carlson, Phys. Rev. E 58, 4985 (1998))"
        ),
        verdict=verdict,
        alerts=tuple(b.alerts),
        sections=tuple(sections),
    )
