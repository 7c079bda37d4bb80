"""Building report.html, report.md and figures from a saved results directory."""

from __future__ import annotations

import json
import re
from html import unescape
from html.parser import HTMLParser
from pathlib import Path

import pytest

from calib.cli import main
from calib.errors import CalibError
from calib.reporting import build as report_build
from calib.reporting import build_report
from calib.reporting.example import write_example_results

MALICIOUS = "<script>alert(1)</script>"


class _Tags(HTMLParser):
    """Every start tag with its attributes, and the text of <script> elements."""

    def __init__(self):
        super().__init__()
        self.tags: list[tuple[str, dict[str, str | None]]] = []

    def handle_starttag(self, tag, attrs):
        self.tags.append((tag, dict(attrs)))


def _tags(html: str) -> list[tuple[str, dict[str, str | None]]]:
    parser = _Tags()
    parser.feed(html)
    return parser.tags


@pytest.fixture(scope="module")
def full_report(tmp_path_factory):
    """A complete results directory (model II not converged) and its built report."""
    directory = write_example_results(
        tmp_path_factory.mktemp("results") / "run", lubricant=MALICIOUS, converged=False
    )
    paths = build_report(directory)
    return directory, paths


def test_every_part_is_written(full_report):
    directory, paths = full_report
    assert paths.html == directory / "report.html"
    assert paths.markdown == directory / "report.md"
    names = {p.name for p in paths.figures}
    assert names == {
        "data_vc.png",
        "data_stop_start.png",
        "corner_I.png",
        "corner_II.png",
        "predictive_I.png",
        "predictive_II.png",
        "stop_start_fit_I.png",
        "stop_start_fit_II.png",
        "ti_integrand.png",
        "trace_I.png",
        "trace_II.png",
    }
    for path in paths.figures:
        assert path.parent == directory / "figures"
        assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # no temporary file is left behind
    assert not list(directory.rglob("*.tmp"))


def test_html_is_self_contained(full_report):
    _, paths = full_report
    html = paths.html.read_text(encoding="utf-8")
    tags = _tags(html)
    images = [attrs for tag, attrs in tags if tag == "img"]
    assert len(images) == len(paths.figures)
    assert all(attrs["src"].startswith("data:image/png;base64,") for attrs in images)
    assert not [tag for tag, _ in tags if tag in {"script", "link", "iframe", "object", "embed"}]
    for _, attrs in tags:
        for name in ("src", "href"):
            value = attrs.get(name)
            if value is not None:
                assert value.startswith(("data:", "#")), (name, value)
    assert not re.search(r"""(src|href)\s*=\s*["']?(https?:)?//""", html)
    assert "url(" not in html and "@import" not in html
    assert "default-src 'none'" in html  # the CSP forbids scripts and the network


def test_malicious_lubricant_is_shown_as_text(full_report):
    _, paths = full_report
    html = paths.html.read_text(encoding="utf-8")
    assert MALICIOUS not in html
    assert "&lt;script&gt;alert(1)&lt;/script&gt;" in html
    assert "<title>calib report: &lt;script&gt;" in html
    markdown = paths.markdown.read_text(encoding="utf-8")
    assert MALICIOUS not in markdown
    assert "&lt;script&gt;alert(1)&lt;/script&gt;" in markdown


def test_bayes_factor_and_wording_are_prominent(full_report):
    _, paths = full_report
    html = paths.html.read_text(encoding="utf-8")
    headline = "ln B(II vs I) = 3.20 ± 0.21 — model II preferred — positive evidence for model II"
    assert f'<div class="verdict" role="status"><strong>{headline}</strong>' in html
    # first thing after the title, before the table of contents
    assert html.index(headline) < html.index("<nav>")
    assert headline in paths.markdown.read_text(encoding="utf-8")
    assert "Kass &amp; Raftery" in html


def test_non_convergence_is_flagged_visibly(full_report):
    _, paths = full_report
    html = paths.html.read_text(encoding="utf-8")
    alert = '<div class="alert error" role="alert">Model II did NOT converge'
    assert alert in html
    assert html.index(alert) < html.index("<nav>")  # at the top, not only in the diagnostics
    assert "Model I did NOT converge" not in html
    assert "> **ERROR:** Model II did NOT converge" in paths.markdown.read_text(encoding="utf-8")


def test_tables_carry_the_numbers(full_report):
    directory, paths = full_report
    summary = json.loads((directory / "summary.json").read_text())
    html = paths.html.read_text(encoding="utf-8")
    for text in (
        "Provenance",
        summary["files"][0]["sha256"][:12],
        "100 +- 5 mN",
        "closed form and simulation-refined",
        "+7.53 %",
        "(1.155 ± 0.060)e+06",
        "Power law of the data",
        "-0.810 ± 0.030",
        "Stop-start estimates",
        "thermodynamic integration",
        "stepping stone",
        "-27.22 ± 0.12",
        "autocorrelation time of alpha [steps]",
        "acceptance fraction",
        summary["command"],
        "is not in the table of known fluids",
    ):
        assert text in html, text
    assert summary["files"][0]["sha256"] not in html  # shortened


def test_markdown_references_the_saved_figures(full_report):
    directory, paths = full_report
    markdown = paths.markdown.read_text(encoding="utf-8")
    links = re.findall(r"!\[[^\]]*\]\(([^)]+)\)", markdown)
    assert sorted(links) == sorted(f"figures/{p.name}" for p in paths.figures)
    for link in links:
        assert (directory / link).is_file()
    # a Markdown table stays one table: header, rule, rows on consecutive lines
    assert "| parameter | unit | median | 95 % interval | best fit |\n| --- |" in markdown


@pytest.mark.parametrize(
    ("options", "absent", "said"),
    [
        (
            {"models": False},
            ("corner_", "predictive_", "trace_", "ti_integrand"),
            "no 'models' section",
        ),
        (
            {"models": False, "stop_start": False},
            ("data_stop_start", "stop_start_fit_"),
            "no stop-start",
        ),
        ({"chains": False}, ("trace_",), "chains.h5 is absent"),
    ],
)
def test_partial_results_still_render(tmp_path, options, absent, said):
    directory = write_example_results(tmp_path / "run", **options)
    paths = build_report(directory)
    names = [p.name for p in paths.figures]
    assert "data_vc.png" in names
    assert not [n for n in names if n.startswith(absent)]
    html = unescape(paths.html.read_text(encoding="utf-8"))
    assert "Not in this run" in html
    assert said in html
    assert said in paths.markdown.read_text(encoding="utf-8")


def test_a_bare_summary_renders(tmp_path):
    (tmp_path / "summary.json").write_text(json.dumps({"command": "calib fit x.csv"}))
    paths = build_report(tmp_path)
    assert paths.figures == ()
    html = paths.html.read_text(encoding="utf-8")
    assert "calib fit x.csv" in html
    assert "summary.json has no &#39;models&#39; section" in html
    assert "summary.json lists no data files" in html


def test_bayes_factor_without_wording_gets_the_kass_raftery_one(tmp_path):
    directory = write_example_results(tmp_path / "run", models=False)
    summary = json.loads((directory / "summary.json").read_text())
    summary["log_bayes_factor_II_vs_I"] = -6.0
    (directory / "summary.json").write_text(json.dumps(summary))
    html = build_report(directory).html.read_text(encoding="utf-8")
    assert "very strong evidence for model I" in html
    assert "wording derived by the report" in html


def test_unreadable_optional_files_become_warnings(tmp_path):
    directory = write_example_results(tmp_path / "run", models=False)
    (directory / "predictive.csv").write_text("")
    summary = json.loads((directory / "summary.json").read_text())
    summary["files"][0]["si_copy"] = "../../etc/passwd"
    (directory / "summary.json").write_text(json.dumps(summary))
    html = build_report(directory).html.read_text(encoding="utf-8")
    assert "points outside the results directory" in html
    assert "predictive.csv could not be read" in html


def test_failed_build_leaves_the_previous_report(tmp_path, monkeypatch):
    directory = write_example_results(tmp_path / "run", models=False)
    paths = build_report(directory)
    old_html = paths.html.read_text(encoding="utf-8")
    old_md = paths.markdown.read_text(encoding="utf-8")
    summary = json.loads((directory / "summary.json").read_text())
    summary["command"] = "calib fit NEW"
    (directory / "summary.json").write_text(json.dumps(summary))

    def broken(*args, **kwargs):
        raise RuntimeError("interrupted while rendering")

    monkeypatch.setattr(report_build, "render_markdown", broken)
    with pytest.raises(RuntimeError, match="interrupted"):
        build_report(directory)
    assert paths.html.read_text(encoding="utf-8") == old_html
    assert paths.markdown.read_text(encoding="utf-8") == old_md


def test_failure_while_writing_the_html_leaves_the_previous_html(tmp_path, monkeypatch):
    directory = write_example_results(tmp_path / "run", models=False)
    paths = build_report(directory)
    old_html = paths.html.read_bytes()
    real = report_build.atomic_write_text

    def fail_on_html(path, text):
        if Path(path).name == "report.html":
            real(path.with_name("probe"), text[: len(text) // 2])  # half written elsewhere
            raise OSError("no space left on device")
        return real(path, text)

    monkeypatch.setattr(report_build, "atomic_write_text", fail_on_html)
    with pytest.raises(OSError, match="no space"):
        build_report(directory)
    assert paths.html.read_bytes() == old_html


def test_cli_prints_the_paths_written(tmp_path, capsys):
    directory = write_example_results(tmp_path / "run", models=False)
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
    assert "does not exist" in err
    assert "Traceback" not in err


def test_cli_missing_summary_is_a_user_error(tmp_path, capsys):
    assert main(["report", str(tmp_path)]) == 2
    assert "summary.json" in capsys.readouterr().err


@pytest.mark.parametrize(
    ("text", "match"),
    [("{not json", r"not valid JSON: .* line 1, column 2"), ("[1, 2]", "must hold a JSON object")],
)
def test_bad_summary_is_a_user_error(tmp_path, text, match):
    (tmp_path / "summary.json").write_text(text)
    with pytest.raises(CalibError, match=match):
        build_report(tmp_path)
