"""A stepped trace's transition enters the fit as an interval-censored observation."""

from __future__ import annotations

from pathlib import Path

from calib.cli import main
from calib.io import load_file
from calib.results import FitResult

ROOT = Path(__file__).resolve().parents[2]


def test_a_stepped_trace_goes_through_the_censored_likelihood(tmp_path):
    out = tmp_path / "fit"
    files = [str(ROOT / "data" / "hexadecane.csv"), str(ROOT / "data" / "hexadecane_trace.csv")]
    code = main(
        [
            "fit",
            *files,
            "--model",
            "II",
            "--out",
            str(out),
            "--walkers",
            "8",
            "--max-steps",
            "400",
            "--temperatures",
            "3",
            "--quiet",
        ]
    )
    assert code == 0
    result = FitResult.read(out / "summary.json")
    # the trace's upward transition is a bracket (V_lo, V_hi] in the table the fit wrote
    table = load_file(out / "data" / "hexadecane_trace_vc.csv")
    assert table.censored and table.Vc_lo[0] < table.Vc[0] < table.Vc_hi[0]
    assert table.Vc[0] == (table.Vc_lo[0] + table.Vc_hi[0]) / 2  # the printed point estimate
    parts = result.models["II"].likelihood_parts
    assert parts == ["critical velocities (1 interval-censored)"]
    # censored rows need the velocities' error: the relative noise is sampled
    assert "noise" in result.models["II"].parameters
    tau = result.models["II"].parameters["tau"]
    assert tau.q025 < 2.0 < tau.q975  # the shipped data are model II with tau = 2 s
