"""One run per output directory, through the real command line in separate processes.

Two ``calib fit`` runs on one directory: the first finishes untouched, the second is
refused at once (exit 2, the holder named, no traceback). A run killed with SIGKILL
leaves a stale lock that the next run takes over, and ``--resume`` then gives the
same samples as a run that was never interrupted. Small sampler settings keep each
fit to a few seconds.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from calib.cli import main
from calib.io.lock import LOCK_NAME, read_holder

ROOT = Path(__file__).resolve().parents[2]
DATA = ROOT / "data" / "hexadecane.csv"
SMALL = ["--model", "II", "--walkers", "8", "--max-steps", "4000", "--temperatures", "3"]
HOLDER = """
import sys, time
from calib.io.lock import DirectoryLock
DirectoryLock(sys.argv[1], command="calib fit elsewhere.csv").acquire()
print("locked", flush=True)
time.sleep(600)
"""


def _calib(*args, **kwargs) -> subprocess.Popen:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.Popen(
        [sys.executable, "-m", "calib", *map(str, args)],
        cwd=ROOT,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        **kwargs,
    )


def _wait_for(condition, what: str, timeout: float = 120.0) -> None:
    deadline = time.monotonic() + timeout
    while not condition():
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out waiting for {what}")
        time.sleep(0.02)


def _stored_steps(chains: Path) -> int:
    """Posterior steps already flushed to chains_II.h5 (0 while it is absent or being written)."""
    import h5py

    try:
        with h5py.File(chains, "r", locking=False) as f:
            return int(f["II/posterior"].attrs["iteration"])
    except (OSError, KeyError):
        return 0


def _complete(out: Path) -> dict:
    summary = json.loads((out / "summary.json").read_text())
    model = summary["models"]["II"]
    assert model["log_evidence"] is not None
    assert set(model["parameters"]) >= {"tau", "alpha"}
    assert (out / "report.html").is_file()
    assert (out / "samples_II.csv").is_file()
    assert not (out / LOCK_NAME).exists()
    return summary


@pytest.fixture(scope="module")
def concurrent(tmp_path_factory):
    """Run A on a fresh directory; once A holds its lock, run B on the same directory.

    A is paused (SIGSTOP) while B runs, so that A cannot finish before B has started on
    a busy machine (it did once): B then meets a live holder whatever the load.
    """
    out = tmp_path_factory.mktemp("shared")
    a = _calib("fit", DATA, "--out", out, *SMALL)
    # A holds the lock once its record is in the file: the file exists a moment before
    # A locks it (a run stopped in that moment has not claimed the directory yet; B
    # would rightly win it, as this test once saw under load)
    _wait_for(lambda: read_holder(out) is not None or a.poll() is not None, "run A's lock")
    holder = read_holder(out)
    a.send_signal(signal.SIGSTOP)
    try:
        b = _calib("fit", DATA, "--out", out, *SMALL)
        try:
            b_out, b_err = b.communicate(timeout=120)
        except subprocess.TimeoutExpired:
            b.kill()
            raise
    finally:
        a.send_signal(signal.SIGCONT)
    a_out, a_err = a.communicate(timeout=600)
    return {
        "out": out,
        "holder": holder,
        "a": (a.returncode, a_out, a_err, a.pid),
        "b": (b.returncode, b_out, b_err),
    }


def test_second_run_is_refused_cleanly(concurrent):
    code, out, err = concurrent["b"]
    a_pid = concurrent["a"][3]
    assert code == 2, err
    assert "Traceback" not in err
    assert out == ""
    assert err.startswith("calib fit: error: output directory ")
    assert "is in use by another calib run" in err
    assert f"pid {a_pid} on host " in err
    assert f"calib fit {DATA} --out {concurrent['out']}" in err
    assert "--out DIR" in err
    assert concurrent["holder"].pid == a_pid


def test_first_run_finishes_untouched(concurrent):
    code, out, err = concurrent["a"][:3]
    assert code == 0, err
    assert "Traceback" not in err
    summary = _complete(concurrent["out"])
    assert summary["command"].startswith("calib fit ")
    assert "wrote" in out


def test_resume_after_kill_9_matches_an_uninterrupted_run(concurrent, tmp_path):
    """Kill -9 mid-posterior, then --resume: a warning names the killed run, the fit
    completes, and its samples are the bytes of run A (same seed, never interrupted)."""
    out = tmp_path / "killed"
    victim = _calib("fit", DATA, "--out", out, *SMALL)
    _wait_for(
        lambda: _stored_steps(out / "chains_II.h5") > 0 or victim.poll() is not None, "chains"
    )
    assert victim.poll() is None, "the run ended before it could be killed"
    victim.send_signal(signal.SIGKILL)
    victim.communicate()
    assert victim.returncode == -signal.SIGKILL
    assert read_holder(out).pid == victim.pid  # the stale lock is still there
    assert not (out / "samples_II.csv").exists()

    resumed = _calib("fit", DATA, "--out", out, *SMALL, "--resume")
    _, r_err = resumed.communicate(timeout=600)
    assert resumed.returncode == 0, r_err
    assert "taking over the lock left by a run that ended without releasing it" in r_err
    assert f"pid {victim.pid} on host " in r_err
    _complete(out)
    reference = concurrent["out"] / "samples_II.csv"
    assert (out / "samples_II.csv").read_bytes() == reference.read_bytes()


@pytest.fixture
def held(tmp_path):
    """A directory whose lock another process holds (until the test ends)."""
    out = tmp_path / "held"
    out.mkdir()
    proc = subprocess.Popen(
        [sys.executable, "-c", HOLDER, str(out)],
        stdout=subprocess.PIPE,
        text=True,
        env={**os.environ, "PYTHONPATH": str(ROOT)},
    )
    assert proc.stdout.readline().strip() == "locked"
    yield out, proc
    proc.kill()
    proc.wait()


def test_report_refuses_a_directory_in_use(held, capsys):
    out, proc = held
    assert main(["report", str(out)]) == 2
    err = capsys.readouterr().err
    assert f"pid {proc.pid}" in err and "calib fit elsewhere.csv" in err
    assert "it writes the report itself" in err
    assert "Traceback" not in err
    assert sorted(p.name for p in out.iterdir()) == [LOCK_NAME]


def test_paper_pipeline_refuses_a_directory_in_use(held, capsys):
    out, proc = held
    pipeline = ROOT / "pipelines" / "batista_carlson_1998.toml"
    assert main(["run", str(pipeline), "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert f"pid {proc.pid}" in err
    assert "--out DIR" in err and "[output] dir" in err
    assert sorted(p.name for p in out.iterdir()) == [LOCK_NAME]
