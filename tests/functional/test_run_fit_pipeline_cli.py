"""`calib run` on a fit pipeline, with its progress shown (not --quiet): the fit's
progress callback, not the paper's one-line one (that mix-up crashed every fit
pipeline run without --quiet)."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from calib.cli import main

DATA = Path(__file__).resolve().parents[2] / "data" / "hexadecane.csv"


@pytest.mark.timeout(600)
def test_a_fit_pipeline_runs_with_progress_and_prints_the_summary(tmp_path, capsys):
    shutil.copy(DATA, tmp_path / "vc.csv")
    pipeline = tmp_path / "fit.toml"
    pipeline.write_text(
        'kind = "fit"\n[data]\nfiles = ["vc.csv"]\n[models]\nfit = ["II"]\n'
        "[sampler]\nwalkers = 16\nmax_steps = 300\n[evidence]\ntemperatures = 4\n"
        '[output]\ndir = "out"\n',
        encoding="utf-8",
    )
    assert main(["run", str(pipeline)]) == 0
    out, err = capsys.readouterr()
    assert "ln Z" in out and "wrote" in out  # the same summary as calib fit prints
    assert "posterior" in err  # stage lines on stderr
    assert (tmp_path / "out" / "summary.json").is_file()
