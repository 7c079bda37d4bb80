"""``calib simulate``: a trace file the loaders read, a plot, a summary, error paths."""

from __future__ import annotations

import numpy as np
import pytest

from calib.cli import main
from calib.io import load_file
from calib.laws import PAPER_PARAMETERS
from calib.simulation.protocols import DriveHistory, simulate


def test_trace_file_matches_the_simulation_and_records_the_run(tmp_path, capsys):
    out, png = tmp_path / "run.csv", tmp_path / "run.png"
    argv = [
        "simulate",
        "--model",
        "I",
        "--k",
        "3.5 kN/m",
        "--drive",
        "0.3 um/s:200 s,0:30 s,0.3 um/s:100 s",
        "--dt",
        "0.5 s",
        "--tau",
        "2 s",
        "--out",
        str(out),
        "--plot",
        str(png),
    ]
    assert main(argv) == 0
    trace = load_file(out)
    drive = DriveHistory((200.0, 30.0, 100.0), (3e-7, 0.0, 3e-7))
    ref = simulate("I", PAPER_PARAMETERS, 3500.0, drive, sample_times=np.arange(661) * 0.5)
    # F is written to 12 significant digits (the integrator's tolerance is 1e-9): a
    # relative rounding of at most 5e-12
    np.testing.assert_allclose(trace.F, ref.F, rtol=5e-12, atol=1e-18)
    np.testing.assert_allclose(trace.V, ref.drive_velocity, rtol=1e-14)
    # times are the exact decimal multiples of dt, written as such
    np.testing.assert_array_equal(trace.t, [float(f"{0.5 * i:.1f}") for i in range(661)])
    body = [line for line in out.read_text().splitlines() if not line.startswith("#")][1:]
    assert all(len(row.split(",")[1]) <= 14 for row in body)  # no 0.30000000000000004
    assert trace.k == 3500.0
    assert trace.header_value("source") == "synthetic (calib simulate)"
    assert trace.header_value("model") == "I" and trace.header_value("start") == "rest"
    for key in ("tau", "alpha", "load", "beta", "theta_M", "theta_m", "command"):
        assert key in trace.header
    assert "--dt '0.5 s'" in trace.header_value("command")
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    text = capsys.readouterr().out
    assert "stick events" in text and "330 s" in text


def test_summary_without_out_and_a_drive_table(tmp_path, capsys):
    table = tmp_path / "drive.csv"
    table.write_text("t [s], V [um/s]\n0, 0.3\n300, 0.42\n600, 0.42\n")
    assert main(["simulate", "--k", "3500", "--drive", f"@{table}", "--start", "steady"]) == 0
    out = capsys.readouterr().out
    assert "600 s in 2 drive segment(s)" in out and "F from" in out
    assert not list(tmp_path.glob("*.png"))


@pytest.mark.parametrize(
    ("argv", "match"),
    [
        (["--k", "3500", "--drive", "fast:10 s"], "segment 1 velocity"),
        (["--k", "-3", "--drive", "0.3 um/s:10 s"], "stiffness must be positive"),
        (["--k", "3500", "--drive", "@missing.csv"], "no such file"),
        (
            ["--k", "3500", "--drive", "0.3 um/s:10 s", "--out", "/no/such/dir/x.csv"],
            "cannot write",
        ),
        (["--k", "3500", "--drive", "0.3 um/s:10 s", "--tau", "-1 s"], "tau = -1 lies outside"),
    ],
)
def test_errors_exit_2_without_traceback(argv, match, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(["simulate", *argv]) == 2
    err = capsys.readouterr().err
    assert match in err and "Traceback" not in err
