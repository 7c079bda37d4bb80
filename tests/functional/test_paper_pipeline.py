"""The paper reproduction on a reduced grid: SPEC section 6 numbers and the report."""

from __future__ import annotations

import base64
import json
from pathlib import Path

import pytest

from calib.paper import quick_settings, run_paper
from calib.pipeline import load_pipeline

PIPELINE = Path(__file__).resolve().parents[2] / "pipelines" / "batista_carlson_1998.toml"


@pytest.fixture(scope="module")
def reproduction(tmp_path_factory):
    from dataclasses import replace

    out = tmp_path_factory.mktemp("paper")
    settings = replace(quick_settings(load_pipeline(PIPELINE)), out_dir=out)
    run_paper(settings)
    return out, json.loads((out / "numbers.json").read_text())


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
    assert claim(numbers, "V_H(I) at 440 N/m")["agrees"] is False
    assert claim(numbers, "Fig. 6: loop narrower")["agrees"] is True
    assert claim(numbers, "hysteresis loop widens")["agrees"] is False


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
    assert (out / "report.md").read_text().startswith("# Batista & Carlson")
    assert sum(p.stat().st_size for p in out.rglob("*") if p.is_file()) < 2_000_000
