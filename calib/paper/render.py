"""The reproduction's files: numbers.json, report.html, report.md and figures/*.png.

The report is a :class:`calib.reporting.content.ReportContent` rendered by the report
layer's own HTML and Markdown renderers (which escape every value), and every file
is written atomically by :mod:`calib.atomic`: an interrupted run leaves the
previous files as they were.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import asdict
from pathlib import Path

from calib.paper.claims import Claim, paper_claims
from calib.paper.compute import PaperResults, cycle_summary
from calib.paper.figures import CAPTIONS, TITLES, draw_figures

__all__ = ["TABLE_COLUMNS", "numbers", "report_content", "write_outputs"]

TITLE = "Batista and Carlson, Phys. Rev. E 58, 4985 (1998), reproduced by calib"

#: the columns of the numbers table, in order
TABLE_COLUMNS = (
    "quantity",
    "paper",
    "expected (derivation)",
    "calib",
    "unit",
    "agrees with paper",
    "agrees with derivation",
    "sources and notes",
)

COLUMNS_TEXT = (
    "'paper' holds only what Batista & Carlson print, and where they print it. "
    "'expected (derivation)' holds values the paper does not print but that follow from it "
    "(a closed form of the paper evaluated with its parameters, or a measurement by "
    "calib), with the equation it comes from or what was measured. calib's value is "
    "compared with each reference it has, within the relative tolerance given in "
    "numbers.json; '-' means there is nothing to compare."
)


def write_outputs(
    results: PaperResults, *, progress: Callable[[str], None] | None = None
) -> list[Path]:
    """Write numbers.json, figures/*.png, report.md and report.html into the output
    directory of ``results.settings``; returns the files written, report.html last."""
    from calib.atomic import atomic_write_bytes, atomic_write_text, write_json_atomic
    from calib.reporting.html import render_html
    from calib.reporting.markdown import render_markdown

    settings = results.settings
    out = Path(settings.out_dir)
    if progress is not None:
        progress("drawing the figures and writing the report")
    claims = paper_claims(results)
    figures = draw_figures(results, dpi=settings.dpi)
    content = report_content(results, claims, figures)
    html, markdown = render_html(content), render_markdown(content, figure_dir="figures")

    (out / "figures").mkdir(parents=True, exist_ok=True)
    written = [atomic_write_bytes(out / "figures" / f"{n}.png", png) for n, png in figures.items()]
    written.append(write_json_atomic(out / "numbers.json", numbers(results, claims)))
    written.append(atomic_write_text(out / "report.md", markdown))
    written.append(atomic_write_text(out / "report.html", html))  # last: marks a complete run
    return written


def numbers(results: PaperResults, claims: list[Claim]) -> dict:
    """The JSON summary: the claims table and the curves of the figures (SI unless nd_)."""
    settings = results.settings
    ph = {
        m: {k: v for k, v in d.items() if not k.startswith("closed_form")}
        for m, d in results.phase_diagram.items()
    }
    b1 = results.bifurcation_I
    run_keys = ("dwell", "up_transition", "down_transition", "apparent_width")
    return {
        "source": "Batista & Carlson, Phys. Rev. E 58, 4985 (1998); calib's simulation, no fitting",
        "pipeline": str(settings.path) if settings.path else None,
        "parameters": asdict(settings.params),
        "units": "SI (m/s, N/m, s, N) unless the key starts with nd_ (dimensionless, eqs. 6, 18)",
        "claims_columns": COLUMNS_TEXT,
        "claims": [c.as_dict() for c in claims],
        "reference": results.reference.as_dict(),
        "k_max": results.k_max,
        "phase_diagram": ph,
        "bifurcation_I": {
            **{k: v for k, v in b1.items() if k != "runs"},
            "runs": [{k: r[k] for k in run_keys} for r in b1["runs"]],
        },
        "bifurcation_II": [
            {k: v for k, v in b.items() if k not in ("steady_V", "steady_force")}
            for b in results.bifurcation_II
        ],
        "phase_portrait": [
            {
                "nd_V": c["V"],
                "position": c["position"],
                "fixed_point": c["fixed_point"],
                "unstable": cycle_summary(c["unstable"]),
                "stable": cycle_summary(c["stable"]),
            }
            for c in results.phase_portrait["cycles"]
        ],
        "hysteresis": results.hysteresis,
        "settings": {
            k: asdict(getattr(settings, k))
            for k in (
                "traces",
                "phase_diagram",
                "bifurcation_I",
                "bifurcation_II",
                "phase_portrait",
                "hysteresis",
            )
        },
    }


def report_content(results: PaperResults, claims: list[Claim], figures: dict[str, bytes]):
    """The report as the report layer's content: the table, the hysteresis text, the figures."""
    from calib.reporting.content import FigureBlock, Paragraph, ReportContent, Section, Table

    table = Table(
        columns=TABLE_COLUMNS,
        rows=tuple(_row(c) for c in claims),
        wrap_last=True,
    )
    blocks = (Paragraph(COLUMNS_TEXT), table, Paragraph(_agreement_text(claims)))
    figure_blocks = tuple(
        FigureBlock(name=name, title=TITLES[name], caption=CAPTIONS[name], png=png)
        for name, png in figures.items()
    )
    return ReportContent(
        title=TITLE,
        subtitle=_subtitle(results),
        verdict=None,
        alerts=(),
        sections=(
            Section("numbers", "The paper's numbers beside calib's", blocks),
            Section(
                "hysteresis",
                "Hysteresis width of model II",
                (Paragraph(_hysteresis_text(results.hysteresis, results.settings)),),
            ),
            Section("figures", "Figures", figure_blocks),
        ),
    )


def _fmt(value) -> str:
    from calib.reporting.content import format_number

    return "-" if value is None else format_number(value, digits=5)


def _row(c: Claim) -> tuple[str, ...]:
    calib = _fmt(c.calib) + (f": {c.calib_detail}" if c.calib_detail else "")
    sources = []
    if c.paper is not None:
        sources.append(f"paper: {c.paper.source}.")
    if c.expected is not None:
        sources.append(f"derivation: {c.expected.source}.")
    if c.note:
        sources.append(f"Note: {c.note}.")
    return (
        c.quantity,
        _fmt(None if c.paper is None else c.paper.value),
        _fmt(None if c.expected is None else c.expected.value),
        calib,
        c.unit,
        _fmt(c.agrees_with_paper),
        _fmt(c.agrees_with_expected),
        " ".join(sources),
    )


def _agreement_text(claims: list[Claim]) -> str:
    def count(attr: str) -> tuple[int, int, list[str]]:
        verdicts = [(c.quantity, getattr(c, attr)) for c in claims]
        judged = [(q, v) for q, v in verdicts if v is not None]
        return sum(v for _, v in judged), len(judged), [q for q, v in judged if not v]

    agree_p, n_p, differ_p = count("agrees_with_paper")
    agree_e, n_e, differ_e = count("agrees_with_expected")
    text = (
        f"calib agrees with {agree_p} of the {n_p} values and claims the paper prints, and "
        f"with {agree_e} of the {n_e} derived values."
    )
    if differ_p:
        text += " It differs from the paper on: " + "; ".join(differ_p) + " (see the notes)."
    if differ_e:
        text += " It differs from the derivation on: " + "; ".join(differ_e) + "."
    return text


def _subtitle(results: PaperResults) -> str:
    P = results.settings.params
    where = results.settings.path or "calib.paper"
    return (
        f"calib's simulation with the paper's parameters: tau = {_fmt(P.tau)} s, "
        f"1/alpha = {_fmt(1e6 / P.alpha)} um, sigma = {_fmt(P.load)} N, "
        f"beta = {_fmt(P.beta)} N s/m, theta in [{_fmt(P.theta_m)}, {_fmt(P.theta_M)}]. "
        f"No fitting. Pipeline: {where}."
    )


def _hysteresis_text(h: dict, settings) -> str:
    spot = ", ".join(f"{v:.2%} at {float(k):g} N/m" for k, v in h["relative_width_at"].items())
    verdict = "holds" if h["widens_as_k_to_0"] else "does not hold"
    return (
        f"The paper expects the model II loop to widen as k -> 0. From calib's numbers this "
        f"{verdict}: the relative width (V_c(up) - V_H)/V_H peaks at "
        f"{h['peak_relative_width']:.2%} near k = {h['peak_k']:.3g} N/m and falls on both sides "
        f"({spot}); it is {h['relative_width_at_smallest_k']:.3%} at {h['smallest_k']:.3g} N/m and "
        f"{h['relative_width_at_largest_k']:.3%} at {h['largest_k']:.3g} N/m. The absolute width "
        f"V_c(up) - V_H peaks at {h['peak_width'] * 1e6:.3g} um/s near k = "
        f"{h['peak_width_k']:.3g} N/m and is {h['width_at_smallest_k'] * 1e6:.3g} um/s at "
        f"{h['smallest_k']:.3g} N/m. V_c(up) by the return map to {h['nd_tolerance']:g} in V~ "
        f"({h['tolerance'] * 1e6:.2g} um/s at 1 um/s scale); stiffnesses stop at "
        f"{settings.hysteresis.k_max_fraction:.0%} of k_max because the fast method is "
        "unreliable closer to k_max (V~_H < 2e-3)."
    )
