"""The paper reproduction on a reduced grid: the paper's numbers (Batista & Carlson, Phys. Rev.
E 58, 4985 (1998)), those that follow from its closed forms, and the report."""

from __future__ import annotations

import base64
import json
from pathlib import Path

import pytest

from calib.paper import quick_settings
from calib.paper.run import run_paper
from calib.pipeline import load_pipeline

PIPELINE = Path(__file__).resolve().parents[2] / "pipelines" / "batista_carlson_1998.toml"


@pytest.fixture(scope="module")
def reproduction(tmp_path_factory):
    from dataclasses import replace

    out = tmp_path_factory.mktemp("paper")
    settings = replace(quick_settings(load_pipeline(PIPELINE)), out_dir=out)
    STAGES.clear()
    run_paper(settings, progress=STAGES.append)
    return out, json.loads((out / "numbers.json").read_text())


STAGES: list[str] = []


def claim(numbers, start):
    rows = [c for c in numbers["claims"] if c["quantity"] == start] or [
        c for c in numbers["claims"] if c["quantity"].startswith(start)
    ]
    assert len(rows) == 1, start
    return rows[0]


@pytest.mark.parametrize(
    ("start", "value", "rel"),
    [
        ("V_H(I) at 3.5 kN/m", 0.475, 1e-3),
        ("V_c(I) up at 3.5 kN/m, fast", 0.475, 1e-3),
        ("V_c(I) up at 3.5 kN/m, paper's ramp", 0.475, 1e-3),
        ("V_H(II) = V_c(II) down", 0.3639, 2e-4),
        ("V_c(II) up at 3.5 kN/m, paper's ramp", 0.397, 2e-3),
        ("V~_c(II) up on the ramp grid", 0.238, 1e-9),
        ("V_c(II) up at 3.5 kN/m, converged", 0.3955, 5e-4),
        ("k_max, model I", 7.0e4, 1e-12),
        ("k_max, model II", 7.0e4, 1e-12),
        ("period at Hopf, model I (any k)", 9.6, 1e-3),
        ("period at Hopf, model II at 700 N/m", 0.96, 1e-3),
        ("a1(II) at 3.5 kN/m, corrected", 102.55, 1e-4),
        ("a1(II) at 3.5 kN/m, printed", 88.27, 1e-4),
        ("unstable-cycle radius", 0.001898, 5e-3),
        ("V_H(I) at 440 N/m", 0.497, 2e-3),
        ("V_H(II) at 440 N/m", 0.406, 2e-3),
    ],
)
def test_spec_numbers(reproduction, start, value, rel):
    _, numbers = reproduction
    assert claim(numbers, start)["calib"] == pytest.approx(value, rel=rel)


def test_paper_claims_flagged(reproduction):
    _, numbers = reproduction
    assert claim(numbers, "V_H(I) at 440 N/m")["agrees_with_paper"] is False
    assert claim(numbers, "V_H(I) at 440 N/m")["agrees_with_expected"] is True
    assert claim(numbers, "Fig. 6: loop narrower")["agrees_with_paper"] is True
    assert claim(numbers, "hysteresis loop widens")["agrees_with_paper"] is False


# values the paper does not print but that follow from it (its closed forms with its
# parameters) or that calib measures, and how each row's source begins
DERIVED = [
    ("V_H(I) at 3.5 kN/m", 0.475, "eq. (17) with the paper's parameters"),
    ("V~_H(I) at 3.5 kN/m", 0.285, "eq. (16) with the paper's parameters"),
    ("V_H(II) = V_c(II) down", 0.3639, "eq. (25) with the paper's parameters"),
    ("V~_c(II) up on the ramp grid", 0.238, "the paper's 0.397 um/s (Fig. 3)"),
    ("V_c(II) up at 3.5 kN/m, converged", 0.3955, "measured by calib"),
    ("a1(II) at 3.5 kN/m, corrected", 102.55, "normal-form formula (A9)"),
    ("a1(II) at 3.5 kN/m, printed", 88.27, "the paper's eq. (26)"),
    ("unstable-cycle radius", 0.001898, "measured by calib"),
]


@pytest.mark.parametrize(("start", "value", "source"), DERIVED)
def test_derived_values_are_not_in_the_paper_column(reproduction, start, value, source):
    _, numbers = reproduction
    row = claim(numbers, start)
    assert row["paper"] is None
    assert row["agrees_with_paper"] is None
    assert row["expected"] == value
    assert row["expected_source"].startswith(source)
    assert row["agrees_with_expected"] is True


def test_every_row_says_where_its_references_come_from(reproduction):
    _, numbers = reproduction
    for row in numbers["claims"]:
        assert row["paper"] is not None or row["expected"] is not None, row["quantity"]
        for ref in ("paper", "expected"):
            assert (row[ref] is None) == (row[f"{ref}_source"] is None), row["quantity"]


# Every number Batista & Carlson, "Bifurcations from steady sliding to stick slip in
# boundary lubrication", Phys. Rev. E 58, 4985 (1998), print that the table compares
# with, with where they print it (checked against the paper's text; the numbers are facts
# about the paper, so they are stated here rather than read from a copy of it):
PRINTED = {
    # Fig. 3 caption, k = 3.5 kN/m, V raised in small steps: "for model I V_c = 0.475
    # um/s, and for model II V_c = 0.397 um/s"
    0.475: "Fig. 3 caption",
    0.397: "Fig. 3 caption",
    # Sec. III, after eq. (17): "its maximum k_max = 7 x 10^4 N/m"; after eq. (25):
    # "From Eq. (25) we obtain the same value of k_max"
    7.0e4: "Sec. III, after eq.",
    # Sec. IV (the ramps' step size h = 5e-5): "for model I the period of small
    # oscillations at the bifurcation point is approximately 9.6 in our dimensionless
    # units, while for model II the period is at least 0.96"
    9.6: "Sec. IV",
    0.96: "Sec. IV",
    # Sec. III: "alpha is set using the transition velocity V_H ~ 10 um/s for a specific
    # value of k = 440 N/m" (models I and II)
    10.0: "Sec. III",
}


def test_paper_column_holds_only_printed_numbers(reproduction):
    """Each number in the 'paper' column is one the paper prints, cited where it prints it
    (independent of the derivations in the 'expected' column)."""
    _, numbers = reproduction
    printed = [r for r in numbers["claims"] if isinstance(r["paper"], float)]
    assert len(printed) >= 8
    for row in printed:
        assert row["paper"] in PRINTED, row["quantity"]
        assert row["paper_source"].startswith(PRINTED[row["paper"]]), row["quantity"]


def test_hysteresis_width(reproduction):
    _, numbers = reproduction
    h = numbers["hysteresis"]
    assert h["widens_as_k_to_0"] is False
    spot = h["relative_width_at"]
    assert spot["700"] == pytest.approx(0.0194, abs=1e-3)
    assert spot["3500"] == pytest.approx(0.0871, abs=1e-3)
    assert spot["35000"] == pytest.approx(0.041, abs=1e-3)
    assert spot["100"] == pytest.approx(0.0028, abs=3e-4)
    assert h["relative_width_at_smallest_k"] < 1e-3


def test_model_I_apparent_hysteresis_shrinks_with_dwell(reproduction):
    _, numbers = reproduction
    runs = sorted(numbers["bifurcation_I"]["runs"], key=lambda r: r["dwell"])
    assert runs[0]["apparent_width"] > runs[-1]["apparent_width"]
    assert runs[-1]["apparent_width"] <= numbers["bifurcation_I"]["dv"] * 1.001


def test_report_is_self_contained(reproduction):
    out, _ = reproduction
    html = (out / "report.html").read_text()
    pngs = sorted(p.name for p in (out / "figures").glob("*.png"))
    assert len(pngs) == 6
    assert html.count("data:image/png;base64,") == 6
    start = html.index("data:image/png;base64,") + len("data:image/png;base64,")
    assert base64.b64decode(html[start : html.index('"', start)])[:8] == b"\x89PNG\r\n\x1a\n"
    assert "<script" not in html and "http://" not in html
    assert (out / "report.md").read_text().startswith("# Batista and Carlson")
    assert sum(p.stat().st_size for p in out.rglob("*") if p.is_file()) < 2_000_000


def test_report_tables_have_the_derivation_column(reproduction):
    out, _ = reproduction
    html = (out / "report.html").read_text()
    md = (out / "report.md").read_text()
    assert "<th>paper</th><th>expected (derivation)</th><th>calib</th>" in html
    assert "| quantity | paper | expected (derivation) | calib |" in md
    # the radius row: no paper value, the derived one with its source
    row = next(line for line in md.splitlines() if line.startswith("| unstable-cycle radius"))
    cells = [c.strip() for c in row.strip("|").split(" | ")]
    assert cells[1] == "-"
    assert cells[2] == "0.001898"
    assert "measured by calib" in cells[-1]


def test_progress_callback_hears_every_stage(reproduction):
    assert [line.split(" ", 1)[0] for line in STAGES[:7]] == [f"{i}/7" for i in range(1, 8)]
    assert "Fig. 4" in STAGES[2] and "hysteresis" in STAGES[6]
    assert STAGES[-1].startswith("drawing the figures")


SMALL_PIPELINE = """\
kind = "paper"
[traces]
duration_I = "300 s"
duration_II = "60 s"
[phase_diagram]
count = 2
ramp_stiffnesses = ["3.5 kN/m"]
[bifurcation_I]
dwells = [400.0]
v_range = [0.28, 0.29]
dv = 0.002
[bifurcation_II]
stiffnesses = ["3.5 kN/m"]
unstable_cycles = 1
[phase_portrait]
positions = [0.5]
[hysteresis]
count = 2
tolerance = 1e-5
"""


def test_cli_prints_stage_lines_on_stderr(tmp_path, capsys):
    from calib.cli import main

    pipeline = tmp_path / "small_paper.toml"
    pipeline.write_text(SMALL_PIPELINE)
    out = tmp_path / "out"
    assert main(["run", str(pipeline), "--out", str(out)]) == 0
    captured = capsys.readouterr()
    stages = [line for line in captured.err.splitlines() if line.startswith("[")]
    assert len(stages) == 8
    assert all(line.split("] ", 1)[1] for line in stages)
    assert "] 1/7 " in stages[0] and "] 7/7 " in stages[6]
    assert f"wrote {out / 'report.html'}" in captured.out.splitlines()[-1]
    assert (out / "report.html").is_file()
    assert not (out / ".calib.lock").exists()
    assert main(["run", str(pipeline), "--out", str(out), "--quiet"]) == 0
    assert capsys.readouterr().err == ""
