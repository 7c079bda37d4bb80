"""Failures that lose nothing (issue 22, items 1-3 and 7), through the command line.

* A fit that fails leaves the output directory as it found it: every file byte for
  byte, whether it fails on its input (a parameter without a value) or in its first
  stage; a run interrupted after a stage keeps that stage.
* An unusable output directory (a file, under a file, not writable) is exit 2 with a
  message naming it, no traceback, and nothing created; so is unreadable data.
* A record that cannot be fitted (mu constant) is refused before any fitting; values
  no friction experiment gives (a load point at 2 km/s) are warned about with the
  number and the column they came from.
* ``calib simulate`` that reaches the step cap says what to change.

The fits are estimators only (``--no-posterior``) on the shipped V_c table.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from calib.cli import main
from calib.errors import CalibError

ROOT = Path(__file__).resolve().parents[2]
DATA = ROOT / "data" / "hexadecane.csv"
QUICK = ["--model", "II", "--no-posterior", "--quiet", "--workers", "1"]


def _hashes(directory: Path) -> dict[str, str]:
    """Relative path -> sha256 of every file under ``directory``."""
    return {
        str(p.relative_to(directory)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(directory.rglob("*"))
        if p.is_file()
    }


def _record(path: Path, mu=None, displacement_unit: str = "um") -> Path:
    """A small friction record: 1 um/s, then a step to 10 um/s (no stiffness header)."""
    t = np.arange(400) * 0.1
    v = np.where(t < 20.0, 1.0, 10.0)  # um/s
    disp = np.concatenate([[0.0], np.cumsum(v[1:] * 0.1)])
    if mu is None:
        mu = 0.6 + 0.004 * np.exp(-np.clip(disp - 2.0, 0, None) / 10.0) * (t >= 20.0)
    mu = np.broadcast_to(np.asarray(mu, float), t.shape)
    lines = [f"Time(s)\tDisp({displacement_unit})\tFriction"]
    lines += [f"{a:.1f}\t{b:.6f}\t{c:.6f}" for a, b, c in zip(t, disp, mu, strict=True)]
    path.write_text("\n".join(lines) + "\n")
    return path


@pytest.fixture(scope="module")
def results(tmp_path_factory) -> Path:
    """A directory holding the results of a finished fit (summary, report, figures, data)."""
    out = tmp_path_factory.mktemp("results") / "fit"
    assert main(["fit", str(DATA), "--out", str(out), *QUICK]) == 0
    assert (out / "report.html").is_file() and (out / "data" / "data_0.csv").is_file()
    return out


@pytest.fixture
def held_results(results, tmp_path) -> tuple[Path, dict]:
    """A copy of ``results`` and the hashes of its files."""
    out = tmp_path / "fit"
    shutil.copytree(results, out)
    return out, _hashes(out)


# ---------------------------------------------------------------------- item 1


def test_a_fit_that_fails_on_its_input_leaves_every_file_as_it_was(held_results, tmp_path):
    """Issue 22's case: the second fit needs k and has none (exit 2). It used to have
    replaced summary.json by an empty skeleton by then."""
    out, before = held_results
    record = _record(tmp_path / "record.txt")
    command = ["fit", str(record), "--model", "aging", "--no-posterior", "--out", str(out)]
    proc = subprocess.run(
        [sys.executable, "-m", "calib", *command],
        cwd=ROOT,
        env={**os.environ, "PYTHONPATH": str(ROOT)},
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert proc.returncode == 2, proc.stderr
    assert "needs k" in proc.stderr and "Traceback" not in proc.stderr
    assert _hashes(out) == before
    assert not (out / ".calib.lock").exists()


def test_a_fit_that_fails_in_its_first_stage_leaves_every_file_as_it_was(
    held_results, tmp_path, monkeypatch, capsys
):
    """Other data (so other SI copies) and a failure inside the least squares: neither
    the data copies nor summary.json are touched before a stage has results."""
    import calib.fitting

    out, before = held_results
    other = tmp_path / "other.csv"
    lines = DATA.read_text().splitlines()
    other.write_text("\n".join(lines[:-1]) + "\n")  # one stiffness fewer

    def broken(*args, **kwargs):
        raise CalibError("injected failure in the least squares")

    monkeypatch.setattr(calib.fitting, "_estimate", broken)
    assert main(["fit", str(other), "--out", str(out), *QUICK]) == 2
    assert "injected failure" in capsys.readouterr().err
    assert _hashes(out) == before


def test_an_interrupted_fit_keeps_the_stage_it_finished(tmp_path, monkeypatch, capsys):
    """Ctrl-C in the posterior stage: the least-squares stage is saved (summary.json
    with the estimates, the SI copy of the data), exit 130."""
    import calib.fitting

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(calib.fitting, "_bayes", interrupted)
    out = tmp_path / "fit"
    args = ["fit", str(DATA), "--out", str(out), "--model", "II", "--quiet", "--workers", "1"]
    assert main(args) == 130
    assert "interrupted" in capsys.readouterr().err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["estimates"]["II"]["simulation"]["tau"]["value"] > 0
    assert summary["files"][0]["si_copy"] == "data/data_0.csv"
    assert (out / "data" / "data_0.csv").is_file()
    assert not (out / ".calib.lock").exists()


# ---------------------------------------------------------------------- item 2


def _refused(args: list[str], capsys) -> str:
    assert main(args) == 2
    captured = capsys.readouterr()
    assert "Traceback" not in captured.err
    return captured.err


def test_an_output_directory_that_is_a_file_or_under_one(tmp_path, capsys):
    afile = tmp_path / "afile"
    afile.write_text("not a directory\n")
    err = _refused(["fit", str(DATA), "--out", str(afile), *QUICK], capsys)
    assert f"output directory {afile}: it is a file, not a directory" in err
    under = afile / "sub"
    err = _refused(["fit", str(DATA), "--out", str(under), *QUICK], capsys)
    assert f"{afile} is a file, not a directory" in err and str(under) in err
    err = _refused(
        ["extract", str(ROOT / "data" / "hexadecane_trace.csv"), "--out-dir", str(under)], capsys
    )
    assert f"--out-dir {under}: {afile} is a file" in err
    for name in ("hexadecane.toml", "synthetic_validation.toml", "batista_carlson_1998.toml"):
        pipeline = ROOT / "pipelines" / name  # a fit, a validation, the paper
        err = _refused(["run", str(pipeline), "--out", str(under), "--quiet"], capsys)
        assert f"{afile} is a file, not a directory" in err
    assert afile.read_text() == "not a directory\n"


def test_an_output_directory_without_write_permission(tmp_path, capsys, monkeypatch):
    """Root may write anywhere (tests run as root here), so the permission is denied by
    patching os.access for that directory; a normal user also gets the real chmod."""
    locked = tmp_path / "locked"
    locked.mkdir()
    real_access = os.access
    if os.geteuid() == 0:
        monkeypatch.setattr(
            os, "access", lambda p, mode: False if Path(p) == locked else real_access(p, mode)
        )
    else:
        locked.chmod(0o500)
    try:
        err = _refused(["fit", str(DATA), "--out", str(locked / "new"), *QUICK], capsys)
        assert f"no permission to write in {locked}" in err
        err = _refused(["fit", str(DATA), "--out", str(locked), *QUICK], capsys)
        assert f"output directory {locked}: no permission to write in it" in err
    finally:
        locked.chmod(0o700)
    assert list(locked.iterdir()) == []


def test_a_lock_file_that_cannot_be_made_is_a_clean_error(results, tmp_path, capsys, monkeypatch):
    """``calib report`` on a directory it cannot write in (the lock file is refused)."""
    import calib.io.lock

    out = tmp_path / "fit"
    shutil.copytree(results, out)

    def denied(path):
        raise PermissionError(13, "Permission denied", str(path))

    monkeypatch.setattr(calib.io.lock, "_open_lock_file", denied)
    err = _refused(["report", str(out)], capsys)
    assert f"{out / '.calib.lock'}: cannot create or lock it (Permission denied)" in err


def test_unreadable_data_make_no_output_directory(tmp_path, capsys):
    bad = tmp_path / "bad.csv"
    bad.write_text("x,y\n1,2\n")
    out = tmp_path / "never"
    err = _refused(["fit", str(bad), "--out", str(out), *QUICK], capsys)
    assert f"{bad}: cannot be read" in err
    assert not out.exists()


# ---------------------------------------------------------------------- item 3


def test_a_record_whose_mu_is_all_zero_is_refused_before_fitting(tmp_path, capsys, monkeypatch):
    import calib.fitting

    def never(*args, **kwargs):
        raise AssertionError("the fit started on a record it cannot fit")

    monkeypatch.setattr(calib.fitting, "_estimate", never)
    record = _record(tmp_path / "zero.txt", mu=0.0)
    out = tmp_path / "out"
    args = ["fit", str(record), "--model", "aging", "--k", "free", "--out", str(out), *QUICK[2:]]
    err = _refused(args, capsys)
    assert f"{record}: cannot be fitted: mu is 0 at every one of the 400 samples" in err
    assert "column 3 'Friction'" in err
    assert not out.exists()


def test_a_displacement_in_furlongs_is_warned_with_the_velocity(tmp_path, capsys):
    record = _record(tmp_path / "furlongs.txt", displacement_unit="furlongs")
    assert main(["inspect", str(record)]) == 0
    text = capsys.readouterr().out
    found = re.search(r"the load point moves at up to ([0-9.e+]+) m/s", text)
    assert found, text
    # 10 (the numbers of the fast slide per second) furlongs of 201.168 m each
    assert float(found.group(1)) == pytest.approx(10 * 201.168, rel=1e-3)
    assert "column 2 'Disp(furlongs)' read in furlongs" in text
    # the same record in micrometres is not warned about
    plain = _record(tmp_path / "um.txt")
    assert main(["inspect", str(plain)]) == 0
    assert "load point moves at" not in capsys.readouterr().out


# ---------------------------------------------------------------------- item 7


def test_simulate_at_the_step_cap_says_what_to_change(capsys):
    args = ["simulate", "--model", "aging", "--k", "1e-3 1/um", "--a", "0.005", "--b", "0.01"]
    args += ["--Dc", "10 um", "--drive", "1 um/s:10 s,10 um/s:30 s", "--max-steps", "20"]
    err = _refused(args, capsys)
    assert "the maximum number of steps was reached (the cap is 20 steps" in err
    assert "2 segment(s) and 1001 output time(s)" in err
    assert "--dt" in err and "--max-steps N" in err and "coarser" in err
    err = _refused([*args[:-1], "0"], capsys)
    assert "--max-steps: must be a whole number >= 1, got 0" in err


# ---------------------------------------------------------------------- found by probing


def test_a_directory_given_as_data_is_named_as_one(tmp_path, capsys):
    """It was 'no such file: DIR'."""
    err = _refused(["fit", str(DATA), str(tmp_path), *QUICK], capsys)
    assert f"{tmp_path}: a directory, not a data file" in err


def test_the_python_fit_checks_its_output_directory_before_reading(tmp_path, monkeypatch):
    """calib.fitting.fit (calib.fit) without the CLI: an output path under a file is
    refused before the data are read, not after the first stage has run."""
    import calib.io
    from calib.errors import InputError
    from calib.fitting import FitSettings, fit

    def never(*args, **kwargs):
        raise AssertionError("the data were read before the output directory was checked")

    monkeypatch.setattr(calib.io, "load_experiment", never)
    afile = tmp_path / "afile"
    afile.write_text("")
    with pytest.raises(InputError, match="is a file, not a directory"):
        fit([DATA], FitSettings(posterior=False), out_dir=afile / "out")
