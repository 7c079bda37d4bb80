"""Building report.html, report.md and figures from real fit output.

Every test reads a results directory written by :func:`calib.fitting.run_fit` on the
shipped data (session fixtures in tests/conftest.py). Broken and partial results are
made by deleting, truncating or editing files of a copy of that output; summary.json
is edited only through :class:`calib.results.FitResult`.
"""

from __future__ import annotations

import dataclasses
import json
import re
import shutil
from html import unescape
from html.parser import HTMLParser
from pathlib import Path

import h5py
import numpy as np
import pandas as pd
import pytest

from calib.atomic import atomic_write_text
from calib.cli import main
from calib.errors import CalibError
from calib.reporting import build as report_build
from calib.reporting import build_report
from calib.results import FitResult, HeaderRecord

MALICIOUS = "<script>alert(1)</script> & <b>bold</b> &amp;"


class _Tags(HTMLParser):
    """Every start tag with its attributes."""

    def __init__(self):
        super().__init__()
        self.tags: list[tuple[str, dict[str, str | None]]] = []

    def handle_starttag(self, tag, attrs):
        self.tags.append((tag, dict(attrs)))


def _tags(html: str) -> list[tuple[str, dict[str, str | None]]]:
    parser = _Tags()
    parser.feed(html)
    return parser.tags


def copy_run(source: Path, tmp_path: Path, name: str = "run") -> Path:
    """A copy of a results directory (to break or edit)."""
    target = tmp_path / name
    shutil.copytree(source, target)
    return target


def edit_result(directory: Path, edit) -> FitResult:
    """Rewrite ``DIR/summary.json`` as ``edit(FitResult)`` returns it."""
    path = directory / "summary.json"
    result = edit(FitResult.read(path))
    atomic_write_text(path, result.to_json())
    return result


def _read(directory: Path) -> tuple[str, str]:
    return (
        (directory / "report.html").read_text(encoding="utf-8"),
        (directory / "report.md").read_text(encoding="utf-8"),
    )


def _md_rows(markdown: str, first_cell: str) -> list[list[str]]:
    """The cells of every Markdown table row whose first cell starts with ``first_cell``."""
    rows = []
    for line in markdown.splitlines():
        if line.startswith("| "):
            cells = [c.strip() for c in line.strip().strip("|").split(" | ")]
            if cells[0].startswith(first_cell):
                rows.append(cells)
    return rows


def _without_provenance(markdown: str) -> str:
    """The report without the Provenance table (the data files' headers, quoted as is)."""
    start = markdown.index("### Provenance")
    return markdown[:start] + markdown[markdown.index("![", start) :]


def _section(markdown: str, title: str) -> str:
    """From the heading ``title`` to the next heading of any level."""
    start = markdown.index(title)
    following = re.search(r"\n#{2,3} ", markdown[start + len(title) :])
    end = start + len(title) + following.start() if following else len(markdown)
    return markdown[start:end]


def _number(text: str) -> float:
    """The leading number of a cell: '(9.62 ± 0.14) × 10^5' -> 962000.0."""
    match = re.match(r"\(?(-?[0-9.]+)", text)
    value = float(match.group(1))
    power = re.search(r"× 10\^(-?\d+)", text)
    return value * 10.0 ** int(power.group(1)) if power else value


# ------------------------------------------------------------------ a fresh fit


def test_a_fresh_fit_writes_every_part(fitted_vc):
    result = FitResult.read(fitted_vc / "summary.json")
    assert result.laws and result.models  # the fixture ran the Bayesian stage
    figures = sorted(p.name for p in (fitted_vc / "figures").glob("*.png"))
    expected = {"data_vc.png", "ti_integrand.png"}
    for key in result.laws:
        expected |= {f"corner_{key}.png", f"predictive_{key}.png", f"trace_{key}.png"}
    assert set(figures) == expected
    for name in figures:
        assert (fitted_vc / "figures" / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert not list(fitted_vc.rglob("*.tmp"))


def test_a_fresh_fit_does_not_say_report_rebuilt(fitted_vc, tmp_path, capsys):
    html, markdown = _read(fitted_vc)
    assert "report rebuilt" not in html and "report rebuilt" not in markdown
    # 'calib report DIR' rebuilds, and says so
    directory = copy_run(fitted_vc, tmp_path)
    assert main(["report", str(directory)]) == 0
    capsys.readouterr()
    html, markdown = _read(directory)
    assert "report rebuilt" in html and "report rebuilt" in markdown


def test_html_is_self_contained(fitted_vc):
    html, _ = _read(fitted_vc)
    tags = _tags(html)
    images = [attrs for tag, attrs in tags if tag == "img"]
    assert len(images) == len(list((fitted_vc / "figures").glob("*.png")))
    assert all(attrs["src"].startswith("data:image/png;base64,") for attrs in images)
    assert not [tag for tag, _ in tags if tag in {"script", "link", "iframe", "object", "embed"}]
    for _, attrs in tags:
        for name in ("src", "href"):
            value = attrs.get(name)
            if value is not None:
                assert value.startswith(("data:", "#")), (name, value)
    assert not re.search(r"""(src|href)\s*=\s*["']?(https?:)?//""", html)
    assert "default-src 'none'" in html  # the CSP forbids scripts and the network


def test_markdown_links_the_saved_figures_and_keeps_tables_whole(fitted_vc):
    _, markdown = _read(fitted_vc)
    links = re.findall(r"!\[[^\]]*\]\(([^)]+)\)", markdown)
    assert sorted(links) == sorted(
        f"figures/{p.name}" for p in (fitted_vc / "figures").glob("*.png")
    )
    # a Markdown table stays one table: header, rule, rows on consecutive lines
    header = "| parameter | median \\[95 % credible interval\\] | best fit |\n| --- | --- | --- |"
    assert header in markdown


def test_markdown_has_no_html_entities_and_the_html_stays_escaped(fitted_vc):
    html, markdown = _read(fitted_vc)
    assert not re.search(r"&(#[0-9]+|#x[0-9a-fA-F]+|[A-Za-z][A-Za-z0-9]*);", markdown)
    assert "Kass & Raftery" in markdown
    assert "Kass &amp; Raftery" in html and "Kass & Raftery" not in html


def test_text_from_data_files_is_shown_as_text(fitted_vc, tmp_path):
    directory = copy_run(fitted_vc, tmp_path)

    def inject(result):
        first = result.files[0]
        metadata = {**first.metadata, "lubricant": HeaderRecord(MALICIOUS, None, MALICIOUS, None)}
        return result.replace(files=[dataclasses.replace(first, metadata=metadata)])

    edit_result(directory, inject)
    build_report(directory)
    html, markdown = _read(directory)
    assert "<script>" not in html and "<b>bold" not in html
    assert "&lt;script&gt;alert(1)&lt;/script&gt; &amp; &lt;b&gt;bold&lt;/b&gt; &amp;amp;" in html
    assert "<title>calib report: &lt;script&gt;" in html
    # Markdown: backslash escapes, so that no viewer reads a tag or an entity
    assert r"\<script>alert(1)\</script> & \<b>bold\</b> \&amp;" in markdown
    assert not re.search(r"(?<!\\)<(script|b)\b", markdown)


# ------------------------------------------------------------ verdict, convergence


def test_the_verdict_opens_the_report_with_every_bayes_factor(fitted_vc):
    result = FitResult.read(fitted_vc / "summary.json")
    html, markdown = _read(fitted_vc)
    assert result.bayes_factors
    for pair, bf in result.bayes_factors.items():
        first, second = pair.split("_vs_")
        headline = f"ln B({first} vs {second}) = "
        assert html.index(headline) < html.index("<nav>")  # first thing after the title
        assert unescape(bf.wording) in unescape(html) and bf.wording in markdown
        assert f"law {bf.favoured} favoured" in html


def test_the_verdict_states_each_laws_convergence(fitted_vc, tmp_path):
    result = FitResult.read(fitted_vc / "summary.json")
    # the fixture's short chains do not converge: each law says so, with the sampler's words
    html, markdown = _read(fitted_vc)
    verdict = html[: html.index("<nav>")]
    for key in result.laws:
        model = result.models[key]
        assert not model.converged
        assert f"Law {key}: NOT converged" in verdict
        # the failed checks' messages when the run recorded its checks, else the sampler's
        recorded = model.diagnostics.extra.get("convergence", {}).get("checks", {})
        failed = [c["message"] for c in recorded.values() if c.get("passed") is False]
        for message in failed or [model.diagnostics.message]:
            assert unescape(message) in unescape(verdict)
        assert f"**ERROR:** Law {key}: NOT converged" in markdown

    # a run recorded as converged, one law's convergence checks failing
    directory = copy_run(fitted_vc, tmp_path)
    first, second = result.laws[:2]
    checks = {
        "converged": False,
        "checks": {
            "rhat": {"passed": False, "message": "split R-hat of tau is 1.31 > 1.05"},
            "walker_acceptance": {"passed": True, "message": "every walker moves"},
        },
    }

    def edit(r):
        models = dict(r.models)
        passed = {"converged": True, "checks": {"rhat": {"passed": True, "message": "1.01"}}}
        diag = dataclasses.replace(models[first].diagnostics, extra={"convergence": passed})
        models[first] = dataclasses.replace(models[first], converged=True, diagnostics=diag)
        modes = {"message": "1 distinct mode from 14 optimisations", "n_evaluations": 5549}
        extra = {"convergence": checks, "modes": modes}
        diag = dataclasses.replace(models[second].diagnostics, extra=extra)
        models[second] = dataclasses.replace(models[second], converged=True, diagnostics=diag)
        return r.replace(models=models)

    edit_result(directory, edit)
    build_report(directory)
    html, _ = _read(directory)
    verdict = unescape(html[: html.index("<nav>")])
    assert f"Law {first}: converged, every check passed (rhat)" in verdict
    assert f"Law {second}: NOT converged — rhat: split R-hat of tau is 1.31 > 1.05" in verdict
    assert "walker_acceptance" not in verdict  # only the failed checks are named there
    assert "check: walker_acceptance" in unescape(html)  # ... all of them in the diagnostics
    # a record of the fit with a message is shown by its message, not as JSON
    _, markdown = _read(directory)
    assert "| global mode search before sampling | 1 distinct mode from 14 optimisations |" in (
        markdown
    )
    assert "n_evaluations" not in markdown


def test_the_verdict_says_when_evidence_estimates_disagree(fitted_vc, tmp_path):
    result = FitResult.read(fitted_vc / "summary.json")
    key = result.laws[-1]
    ev = result.models[key].evidence
    # stepping stone far outside thermodynamic integration's errors
    far = ev.thermodynamic.value + 10 * (ev.thermodynamic.err + 1.0) + 50.0
    directory = copy_run(fitted_vc, tmp_path)

    def edit(r):
        models = dict(r.models)
        evidence = dataclasses.replace(
            ev,
            stepping_stone=dataclasses.replace(ev.stepping_stone, value=far, err=0.5),
            laplace=ev.thermodynamic.value,
        )
        models[key] = dataclasses.replace(models[key], evidence=evidence)
        return r.replace(models=models)

    edit_result(directory, edit)
    build_report(directory)
    html, _ = _read(directory)
    verdict = unescape(html[: html.index("<nav>")])
    assert f"Law {key}: the evidence estimates disagree" in verdict
    assert "thermodynamic integration" in verdict and "stepping stone" in verdict
    # within their errors: nothing said
    assert "evidence estimates disagree" not in _read(fitted_vc)[0]


# ------------------------------------------------------------- units, conventions


def test_alpha_is_the_melting_length_in_um_with_the_fitted_alpha_beside_it(fitted_vc):
    result = FitResult.read(fitted_vc / "summary.json")
    _, markdown = _read(fitted_vc)
    ours = _without_provenance(markdown)
    assert "1/um" not in ours and "1/µm" not in ours  # not the corner's old unit
    for key in result.laws:
        fit = result.estimates[key]["simulation"]["alpha"]
        post = result.models[key].parameters["alpha"]
        # the estimator table: 1/alpha in um, then alpha in 1/m, the fitted quantity
        section = markdown[markdown.index(f"### Law {key}:") :]
        shown = _md_rows(section, "1/alpha \\[µm\\]")[0]
        fitted = _md_rows(section, "alpha \\[1/m\\], the fitted quantity")[0]
        assert _number(shown[3]) == pytest.approx(1e6 / fit.value, rel=2e-3)
        assert _number(fitted[3]) == pytest.approx(fit.value, rel=2e-3)
        # the posterior table, median [interval]: an inverse display swaps the ends
        section = markdown[markdown.index(f'<a id="law-{key}">') :]
        cell = _md_rows(section, "1/alpha \\[µm\\]")[0][1]
        median, low, high = map(float, re.findall(r"[0-9.]+", cell.replace("\\", "")))
        assert median == pytest.approx(1e6 / post.median, rel=2e-3)
        assert low == pytest.approx(1e6 / post.q975, rel=2e-3)
        assert high == pytest.approx(1e6 / post.q025, rel=2e-3)
    text = result.summary()  # the terminal says the same
    assert "1/alpha [µm]" in text and "alpha [1/m]" in text and "1/alpha = " in text


def test_corner_plots_show_the_laws_display_convention(fitted_vc, monkeypatch):
    from calib.reporting import figures

    seen = {}
    real = figures.corner_figure

    def spy(values, labels, colour, title, truths=None, titles=None):
        seen[title] = (np.asarray(values), list(labels), colour, truths)
        return real(values, labels, colour, title, truths, titles)

    monkeypatch.setattr(figures, "corner_figure", spy)
    directory = fitted_vc
    result = FitResult.read(directory / "summary.json")
    from calib.reporting.content import build_content
    from calib.reporting.results import load_results
    from calib.reporting.style import LAW_COLOURS

    build_content(load_results(directory))
    for i, key in enumerate(result.laws):
        values, labels, colour, truths = seen[f"Law {key}: posterior"]
        samples = pd.read_csv(directory / f"samples_{key}.csv")
        assert labels == ["tau [s]", "1/alpha [µm]"]
        np.testing.assert_allclose(values[:, 1], 1e6 / samples["alpha [1/m]"].to_numpy())
        assert truths[1] == pytest.approx(1e6 / result.models[key].parameters["alpha"].best_fit)
        assert colour == LAW_COLOURS[i]  # colours in the order of result.laws


def test_trace_axes_are_physical_values(fitted_vc, monkeypatch):
    from calib.reporting import figures
    from calib.reporting.content import build_content
    from calib.reporting.results import load_results

    seen = {}
    real = figures.trace_figure

    def spy(series, colour, title):
        seen[title] = list(series)
        return real(series, colour, title)

    monkeypatch.setattr(figures, "trace_figure", spy)
    result = FitResult.read(fitted_vc / "summary.json")
    build_content(load_results(fitted_vc))
    for key in result.laws:
        series = seen[f"Law {key}: MCMC traces"]
        with h5py.File(fitted_vc / f"chains_{key}.h5", "r") as hf:
            group = hf[f"{key}/posterior"]
            chain = group["chain"][: int(group.attrs["iteration"])]
        # the sampler moves log10(tau), log10(alpha); the trace shows tau in s, 1/alpha in um
        assert [s.label for s in series] == ["tau [s]", "1/alpha [µm]", "ln posterior"]
        np.testing.assert_allclose(series[0].values, 10.0 ** chain[:, :, 0])
        np.testing.assert_allclose(series[1].values, 1e6 / 10.0 ** chain[:, :, 1])
        assert series[0].log and series[1].log
        last = series[0].values[len(chain) // 2 :]
        post = result.models[key].parameters["tau"]
        assert post.q025 <= np.median(last) <= post.q975


def test_settings_table_states_units(fitted_vc, tmp_path):
    directory = copy_run(fitted_vc, tmp_path)

    def edit(r):
        settings = dict(r.settings)
        settings["priors"] = {"alpha": {"dist": "log-uniform", "low": 1e5, "high": 1e7}}
        settings["fixed"] = {"load": 0.08}
        return r.replace(settings=settings)

    edit_result(directory, edit)
    build_report(directory)
    _, markdown = _read(directory)
    prior = _md_rows(markdown, "priors.alpha")[0]
    assert prior[1] == "log-uniform from 1 × 10^5 to 1 × 10^7 1/m (1/alpha from 0.1 to 10 µm)"
    fixed = _md_rows(markdown, "fixed.load")[0]
    assert fixed[1] == "0.08 N (load = 80 mN)"
    assert _md_rows(markdown, "max_steps")[0][2] == "step cap of every chain \\[steps\\]"
    # the priors the posteriors used, with units
    priors = _section(markdown, "### Priors of the posteriors")
    rows = {r[0]: r for r in _md_rows(priors, "tau") + _md_rows(priors, "alpha")}
    assert rows["tau \\[s\\]"][2] == "log-uniform from 0.01 to 100 s"
    assert rows["alpha \\[1/m\\]"][2].startswith("log-uniform from 1 × 10^5 to 1 × 10^7 1/m")
    assert rows["alpha \\[1/m\\]"][3] == "run setting priors.alpha"


def test_power_law_sign_and_local_exponents_are_explained(fitted_vc):
    result = FitResult.read(fitted_vc / "summary.json")
    _, markdown = _read(fitted_vc)
    gamma = result.power_law.gamma.value
    data = pd.read_csv(fitted_vc / "data" / "data_0.csv", comment="#")
    # V_c falls with k in the data, and gamma > 0: the convention is V_c ~ k^-gamma
    slope = np.polyfit(np.log(data["k [N/m]"]), np.log(data["Vc [m/s]"]), 1)[0]
    assert slope < 0 and gamma == pytest.approx(-slope, rel=0.2)
    row = _md_rows(markdown, "γ in V_c ∝ k^-γ")[0]
    assert _number(row[1]) == pytest.approx(gamma, rel=1e-3)
    assert "k^γ" not in markdown.replace("k^-γ", "")
    assert "V_c ∝ k^-gamma" in result.summary()
    for key in result.laws:
        assert _md_rows(markdown, f"local exponent −d ln V_c/d ln k of law {key} at k = ")
    assert "geometric middle of the range" in markdown and "is not γ" in markdown


def test_the_data_caption_names_only_the_directions_present(fitted_vc, tmp_path):
    _, markdown = _read(fitted_vc)
    caption = next(line for line in markdown.splitlines() if "_Critical velocity" in line)
    assert "filled circles: V_c(up), found raising the drive velocity" in caption
    assert "down" not in caption and "open squares" not in caption
    assert "stiffness sweep" not in markdown
    # a table with a down sweep: both markers are explained
    directory = copy_run(fitted_vc, tmp_path)
    path = directory / "data" / "data_0.csv"
    table = pd.read_csv(path, comment="#")
    table.loc[table.index[-4:], "direction"] = "down"
    table.to_csv(path, index=False)
    build_report(directory)
    _, markdown = _read(directory)
    caption = next(line for line in markdown.splitlines() if "_Critical velocity" in line)
    assert "open squares: V_c(down), found lowering it" in caption


def test_numbers_have_one_style(fitted_vc, fitted_stop_start):
    """Errors with two significant figures and the value to the same decimal; no
    e-notation or '+-' in the tables the report writes (metadata and messages of the
    run are quoted as they are)."""
    measurement = re.compile(r"\(?(-?\d+(?:\.(\d+))?) ± (\d+(?:\.(\d+))?)\)?")
    for directory in (fitted_vc, fitted_stop_start):
        _, markdown = _read(directory)
        for line in _without_provenance(markdown).splitlines():
            if not line.startswith("| ") or line.startswith("| posterior sampler"):
                continue
            if line.startswith(("| evidence ladder", "| --- ")):
                continue
            assert "+-" not in line, line
            assert not re.search(r"\de[+-]?\d", line), line
            for _, v_dec, error, e_dec in measurement.findall(line):
                assert len(v_dec) == len(e_dec), line
                digits = error.replace(".", "").lstrip("0")
                assert 1 <= len(digits) <= 2 or set(digits[2:]) == {"0"}, line


# ----------------------------------------------------------------------- stop-start


def test_stop_start_results_have_units_errors_and_the_estimate_named(fitted_stop_start):
    result = FitResult.read(fitted_stop_start / "summary.json")
    html, markdown = _read(fitted_stop_start)
    for internal in ("amplitude", "width_ln_time", "chi2_step", "theta_at_stop", "onset time t*"):
        assert internal not in markdown and internal not in unescape(html)
    first = result.stop_start[0]
    onset = _md_rows(markdown, "onset stop time τ_N")[0][1]
    assert onset.endswith(" s") and " ± " in onset
    assert _number(onset) == pytest.approx(first.onset_time.value, rel=1e-2)
    height = _md_rows(markdown, "height of the step")[0][1]
    assert height.endswith(" mN")
    assert _number(height) == pytest.approx(first.amplitude * 1e3, rel=1e-3)
    keys = [ss.model for ss in result.stop_start]
    estimate = _md_rows(markdown, "τ fitted to the simulated stop-start protocol: the estimate")[0]
    tstar = _md_rows(markdown, "τ from t\\*(θ_ss) = τ_N (eq. 5")[0]
    for i, key in enumerate(keys, start=1):
        ss = next(s for s in result.stop_start if s.model == key)
        assert estimate[i].endswith(" s") and " ± " in estimate[i]
        assert _number(estimate[i]) == pytest.approx(ss.tau_simulation.value, rel=1e-2)
        assert tstar[i].endswith(" s") and " ± " in tstar[i]
        assert _number(tstar[i]) == pytest.approx(ss.tau_from_tstar.value, rel=1e-2)
    assert "The estimate of τ from these data is the simulated protocol's fit" in markdown
    text = result.summary()
    assert "(the estimate" in text and "tau_N" in text and "onset time t*" not in text


def test_stop_start_fit_figures_follow_the_laws(fitted_stop_start):
    result = FitResult.read(fitted_stop_start / "summary.json")
    names = {p.name for p in (fitted_stop_start / "figures").glob("*.png")}
    assert "data_stop_start.png" in names
    assert {f"stop_start_fit_{k}.png" for k in result.laws} <= names


# ------------------------------------------------------------------ figures, logging


def _border(png: Path, width: int = 2) -> np.ndarray:
    from matplotlib.image import imread

    pixels = imread(png)[..., :3]
    return np.concatenate(
        [
            pixels[:width].reshape(-1, 3),
            pixels[-width:].reshape(-1, 3),
            pixels[:, :width].reshape(-1, 3),
            pixels[:, -width:].reshape(-1, 3),
        ]
    )


def test_no_figure_is_cut_at_its_edge(fitted_vc, fitted_stop_start):
    """A label cut off by the image border leaves ink on the border."""
    for directory in (fitted_vc, fitted_stop_start):
        for png in (directory / "figures").glob("*.png"):
            assert _border(png).min() > 0.95, png.name


def test_the_border_check_sees_a_cut_label_and_the_tight_box_keeps_it(tmp_path):
    """The check above can fail: a label half off the left edge leaves ink on it, and
    the tight bounding box of to_png brings the whole label inside."""
    from matplotlib.figure import Figure

    from calib.reporting.figures import to_png

    for tight, clean in ((False, False), (True, True)):
        fig = Figure(figsize=(4, 3))
        ax = fig.add_subplot()
        ax.plot([0, 1], [0, 1])
        fig.text(0.0, 0.5, "a label [unit]", ha="center", rotation=90, fontsize=14)
        path = tmp_path / f"cut_{tight}.png"
        path.write_bytes(to_png(fig, tight=tight))
        assert bool(_border(path).min() > 0.95) is clean


def test_figure_warnings_become_notes_not_terminal_output(fitted_vc, tmp_path, caplog, capfd):
    import logging

    directory = copy_run(fitted_vc, tmp_path)
    key = FitResult.read(directory / "summary.json").laws[-1]
    samples = pd.read_csv(directory / f"samples_{key}.csv")
    samples.head(10).to_csv(directory / f"samples_{key}.csv", index=False)
    handlers = list(logging.getLogger().handlers)
    with caplog.at_level(logging.WARNING):
        build_report(directory)
    assert "Too few points" not in caplog.text
    assert "Too few points" not in capfd.readouterr().err
    assert logging.getLogger().handlers == handlers
    _, markdown = _read(directory)
    assert f"while drawing figure 'corner_{key}': Too few points to create valid contours" in (
        markdown
    )


# ------------------------------------------------------------- friction records


@pytest.fixture(scope="module")
def record_drawn(fitted_record):
    """The report content of ``fitted_record`` and, per figure title (its first axes'
    title), the axes as drawn: read by a spy on :func:`figures.to_png` before it clears
    them."""
    from calib.reporting import figures
    from calib.reporting.content import build_content
    from calib.reporting.results import load_results

    seen: dict[str, list] = {}
    real = figures.to_png

    def spy(fig, *args, **kwargs):
        axes = []
        for ax in fig.axes:
            lines = {ln.get_label(): (ln.get_xdata(), ln.get_ydata()) for ln in ax.get_lines()}
            bands = {c.get_label(): c.get_paths()[0].vertices.copy() for c in ax.collections}
            bars = {
                c.get_label(): (c.lines[0].get_xdata(), c.lines[0].get_ydata())
                for c in ax.containers
            }
            axes.append({"lines": lines, "bands": bands, "bars": bars, "xlabel": ax.get_xlabel()})
        seen[fig.axes[0].get_title()] = axes
        return real(fig, *args, **kwargs)

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(figures, "to_png", spy)
        content = build_content(load_results(fitted_record))
    return content, seen


def test_a_record_fit_writes_the_record_columns_the_report_reads(fitted_record):
    result = FitResult.read(fitted_record / "summary.json")
    assert result.laws == ["aging", "slip"] and result.models and len(result.steps) == 2
    record = pd.read_csv(fitted_record / "record_1.csv")
    assert list(record.columns[:3]) == ["t [s]", "load_point [m]", "mu"]
    for key in result.laws:
        for column in ("best", "residual", "q025", "median", "q975"):
            assert f"{key} {column}" in record.columns
    names = {p.name for p in (fitted_record / "figures").glob("*.png")}
    assert {"record_1.png", "velocity_dependence.png"} <= names


def test_the_record_figure_draws_the_data_each_fit_its_band_and_residuals(
    fitted_record, record_drawn
):
    content, seen = record_drawn
    record = pd.read_csv(fitted_record / "record_1.csv")
    upper, lower = seen["Friction record 1: velocity_steps.csv"]
    x = record["load_point [m]"].to_numpy() * 1e6  # displacement in µm
    assert "[µm]" in lower["xlabel"]
    np.testing.assert_allclose(upper["lines"]["data"][0], x)
    np.testing.assert_allclose(upper["lines"]["data"][1], record["mu"])
    for key in ("aging", "slip"):
        bx, best = upper["lines"][f"law {key}: best fit"]
        np.testing.assert_allclose(bx, x)
        np.testing.assert_allclose(best, record[f"{key} best"])
        band = upper["bands"][f"law {key}: 95 % band"]
        assert band[:, 1].min() == pytest.approx(record[f"{key} q025"].min())
        assert band[:, 1].max() == pytest.approx(record[f"{key} q975"].max())
        # the residual panel against the residuals the fit wrote itself
        np.testing.assert_allclose(
            lower["lines"][f"law {key}"][1], record[f"{key} residual"], rtol=1e-9, atol=1e-12
        )
    section = next(s for s in content.sections if s.anchor == "records")
    caption = next(b for b in section.blocks if getattr(b, "name", "") == "record_1").caption
    assert "load-point displacement [µm]" in caption and "95 % band" in caption
    assert "data minus each law's best fit" in caption


def test_the_step_table_states_summary_json(fitted_record):
    result = FitResult.read(fitted_record / "summary.json")
    _, markdown = _read(fitted_record)
    assert "## Friction records" in markdown
    table = _section(markdown, "### Velocity steps")
    header = _md_rows(table, "step")[0]
    assert header[-2:] == ["a − b, law aging", "a − b, law slip"]
    rows = _md_rows(table, "step ")
    assert len(rows) == len(result.steps) == 2
    kinds = {"step_up": "velocity step up", "step_down": "velocity step down"}
    for row, step in zip(rows, result.steps, strict=True):
        assert row[0] == step.window.replace("_", "\\_")
        assert row[1] == kinds[step.kind]
        assert _number(row[2]) == pytest.approx(step.t_change, rel=1e-3)
        before, after = row[3].split(" → ")
        assert _number(before) == pytest.approx(step.v_before * 1e6, rel=1e-3)
        assert _number(after) == pytest.approx(step.v_after * 1e6, rel=1e-3)
        for cell, key in zip(row[4:], ("aging", "slip"), strict=True):
            dep = step.a_minus_b[key]
            # '-0.002997 ± 0.000024' or '(-2.997 ± 0.024) × 10^-3': the error to two
            # significant figures, the value to the same decimal
            shown_err = _number(cell.partition(" ± ")[2])
            assert shown_err == pytest.approx(dep.err, rel=0.05)
            assert abs(_number(cell) - dep.value) <= 0.05 * dep.err


def test_the_a_minus_b_figure_has_one_marker_per_law_at_each_step(fitted_record, record_drawn):
    from calib.reporting.figures import DODGE

    _, seen = record_drawn
    result = FitResult.read(fitted_record / "summary.json")
    (axes,) = seen["Velocity dependence of steady friction"]
    assert set(axes["bars"]) == {"law aging", "law slip"}
    v_after = np.array([s.v_after for s in result.steps]) * 1e6
    for key, (x, y) in axes["bars"].items():
        law = key.removeprefix("law ")
        np.testing.assert_allclose(y, [s.a_minus_b[law].value for s in result.steps])
        # at the velocity after the step, spread by at most one DODGE factor
        assert np.all(np.abs(np.log(np.asarray(x) / v_after)) <= np.log(DODGE) + 1e-12)


def test_without_record_curves_the_steps_are_still_reported(fitted_record, tmp_path):
    directory = copy_run(fitted_record, tmp_path)
    (directory / "record_1.csv").unlink()
    shutil.rmtree(directory / "figures")
    for path in [*directory.glob("samples_*.csv"), *directory.glob("chains_*.h5")]:
        path.unlink()  # their figures are not the point here, and slow to draw
    names = [p.name for p in build_report(directory).figures]
    assert "record_1.png" not in names and "velocity_dependence.png" in names
    _, markdown = _read(directory)
    assert "### Velocity steps" in markdown
    assert "no record\\_<i>.csv" in markdown.replace("\\<", "<")


def test_a_vc_fit_has_no_friction_record_section(fitted_vc):
    html, markdown = _read(fitted_vc)
    assert "Friction records" not in markdown and 'id="records"' not in html
    names = {p.name for p in (fitted_vc / "figures").glob("*.png")}
    assert not {n for n in names if n.startswith(("record_", "velocity_dependence"))}
    assert "no friction-record figures or velocity steps" in markdown


# ------------------------------------------------------------- partial and broken


def test_an_estimators_only_run_reports_what_it_has(fitted_estimators):
    html, markdown = _read(fitted_estimators)
    names = [p.name for p in (fitted_estimators / "figures").glob("*.png")]
    assert names == ["data_vc.png"]
    assert "least-squares estimates" in markdown and "Power law of the data" in markdown
    assert "no posteriors, evidence or MCMC diagnostics: the run computed none" in markdown
    assert "predictive.csv is absent" not in markdown  # not missing: never made
    assert "ln B(" not in html


@pytest.mark.parametrize(
    ("remove", "absent", "said"),
    [
        ("chains_II.h5", ("trace_II",), "chains_II.h5 is absent: no trace plots for law II"),
        ("predictive.csv", ("predictive_",), "predictive.csv is absent"),
        ("samples_II.csv", ("corner_II",), "samples_II.csv is absent: no corner plot for law II"),
        ("data/data_0.csv", ("data_vc",), "data copy data/data_0.csv is absent"),
    ],
)
def test_missing_files_still_render(fitted_vc, tmp_path, remove, absent, said):
    directory = copy_run(fitted_vc, tmp_path)
    (directory / remove).unlink()
    shutil.rmtree(directory / "figures")
    paths = build_report(directory)
    names = [p.name for p in paths.figures]
    assert not [n for n in names if n.startswith(absent)]
    html, markdown = _read(directory)
    assert "Not in this run" in html
    assert said in unescape(html) and said in markdown.replace("\\_", "_")


def test_unreadable_files_become_warnings(fitted_vc, tmp_path):
    directory = copy_run(fitted_vc, tmp_path)
    (directory / "predictive.csv").write_text("")
    (directory / "chains_II.h5").write_bytes(b"not an HDF5 file")
    edit_result(
        directory,
        lambda r: r.replace(
            files=[dataclasses.replace(r.files[0], si_copy="../../etc/passwd"), *r.files[1:]]
        ),
    )
    html = unescape(build_report(directory).html.read_text(encoding="utf-8"))
    assert "points outside the results directory" in html
    assert "predictive.csv could not be read" in html
    assert "chains_II.h5 could not be read" in html


def test_law_order_follows_the_run(fitted_vc, tmp_path):
    directory = copy_run(fitted_vc, tmp_path)
    result = edit_result(
        directory,
        lambda r: r.replace(settings={**r.settings, "models": list(reversed(r.laws))}),
    )
    build_report(directory)
    html, _ = _read(directory)
    first, second = result.laws
    assert html.index(f'id="law-{first}"') < html.index(f'id="law-{second}"')


def test_failed_build_leaves_the_previous_report(fitted_estimators, tmp_path, monkeypatch):
    directory = copy_run(fitted_estimators, tmp_path)
    old_html, old_md = _read(directory)
    edit_result(directory, lambda r: r.replace(command="calib fit NEW"))

    def broken(*args, **kwargs):
        raise RuntimeError("interrupted while rendering")

    monkeypatch.setattr(report_build, "render_markdown", broken)
    with pytest.raises(RuntimeError, match="interrupted"):
        build_report(directory)
    assert _read(directory) == (old_html, old_md)


def test_failure_while_writing_the_html_leaves_the_previous_html(
    fitted_estimators, tmp_path, monkeypatch
):
    directory = copy_run(fitted_estimators, tmp_path)
    old_html = (directory / "report.html").read_bytes()
    real = report_build.atomic_write_text

    def fail_on_html(path, text):
        if Path(path).name == "report.html":
            real(path.with_name("probe"), text[: len(text) // 2])  # half written elsewhere
            raise OSError("no space left on device")
        return real(path, text)

    monkeypatch.setattr(report_build, "atomic_write_text", fail_on_html)
    with pytest.raises(OSError, match="no space"):
        build_report(directory)
    assert (directory / "report.html").read_bytes() == old_html


# ----------------------------------------------------------------------------- CLI


def test_cli_prints_the_paths_written(fitted_estimators, tmp_path, capsys):
    directory = copy_run(fitted_estimators, tmp_path)
    assert main(["report", str(directory)]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[-1] == str(directory / "report.html")
    assert str(directory / "report.md") in out
    assert str(directory / "figures" / "data_vc.png") in out
    for line in out:
        assert Path(line).is_file()


def test_cli_missing_directory_is_a_user_error(tmp_path, capsys):
    assert main(["report", str(tmp_path / "nope")]) == 2
    err = capsys.readouterr().err
    assert "does not exist" in err and "Traceback" not in err


def test_cli_missing_summary_is_a_user_error(tmp_path, capsys):
    assert main(["report", str(tmp_path)]) == 2
    assert "summary.json" in capsys.readouterr().err


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("{not json", r"not valid JSON: .* line 1, column 2"),
        ("[1, 2]", "expected a JSON object"),
        (json.dumps({"command": "calib fit x.csv"}), "written by an older calib"),
        (json.dumps({"schema_version": 2, "command": "x"}), "missing key 'calib_version'"),
    ],
)
def test_a_summary_that_is_not_a_fit_result_is_a_user_error(tmp_path, text, match):
    (tmp_path / "summary.json").write_text(text)
    with pytest.raises(CalibError, match=match):
        build_report(tmp_path)
