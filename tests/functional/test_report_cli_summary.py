"""``calib run`` of a fit pipeline prints the results summary ``calib fit`` prints."""

from __future__ import annotations

from pathlib import Path

from calib.cli import main
from calib.results import FitResult

DATA = Path(__file__).resolve().parents[2] / "data" / "hexadecane.csv"


def test_calib_run_prints_the_fit_summary(tmp_path, capsys):
    out = tmp_path / "out"
    pipeline = tmp_path / "fit.toml"
    pipeline.write_text(
        'kind = "fit"\nposterior = false\n'
        f"[data]\nfiles = [{str(DATA)!r}]\n"
        '[models]\nfit = ["II"]\n'
        f"[output]\ndir = {str(out)!r}\n",
        encoding="utf-8",
    )
    assert main(["run", str(pipeline), "--quiet"]) == 0
    printed = capsys.readouterr().out
    summary = FitResult.read(out / "summary.json").summary()
    assert summary in printed
    assert "law II" in printed and "V_c ∝ k^-gamma" in printed and "1/alpha [µm]" in printed
    assert printed.rstrip().splitlines()[-1].startswith("wrote ")
