"""``calib extract``: features of a synthetic trace, tables that load back, JSON, errors."""

from __future__ import annotations

import json

import pytest

from calib.analysis.phase import phase_point
from calib.cli import main
from calib.io import load_file
from calib.laws import PAPER_PARAMETERS


@pytest.fixture(scope="module")
def trace_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("extract") / "run.csv"
    drive = "0.36 um/s:500 s,0.40 um/s:500 s,0:5 s,0.40 um/s:300 s,0:50 s,0.40 um/s:300 s"
    argv = [
        "synth",
        "trace",
        "--k",
        "3.5 kN/m",
        "--drive",
        drive,
        "--dt",
        "0.1 s",
        "--noise",
        "0.05 mN",
        "--seed",
        "8",
        "--lubricant",
        "hexadecane",
        "--out",
        str(path),
    ]
    assert main(argv) == 0
    return path


def test_extract_writes_tables_that_load(trace_file, tmp_path, capsys):
    capsys.readouterr()
    assert main(["extract", str(trace_file), "--out-dir", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "V_c(up) in (0.36, 0.4] um/s: 0.380 ± 0.012 um/s" in out
    assert "stop-start spikes:" in out
    vc = load_file(tmp_path / "run_vc.csv")
    assert vc.k.tolist() == [3500.0] and list(vc.direction) == ["up"]
    # the table carries the bracket that was measured, and the truth lies in it
    vc_up = phase_point("II", PAPER_PARAMETERS, 3500.0).Vc_up
    assert vc.censored and vc.Vc_lo[0] < vc_up <= vc.Vc_hi[0]
    assert (vc.Vc_lo[0], vc.Vc_hi[0]) == pytest.approx((0.36e-6, 0.40e-6), rel=1e-12)
    assert vc.Vc[0] == pytest.approx(0.38e-6, rel=1e-12)
    assert vc.Vc_err[0] == pytest.approx(0.04e-6 / 12**0.5, rel=1e-12)
    assert vc.header_value("lubricant") == "hexadecane"
    assert vc.header_value("load") == pytest.approx(0.1)
    ss = load_file(tmp_path / "run_stopstart.csv")
    assert ss.stop_time.tolist() == pytest.approx([5.0, 50.0], abs=0.1)
    assert ss.spike[1] > ss.spike[0] > 0 and ss.V[0] == pytest.approx(0.4e-6)


def test_extract_json(trace_file, capsys):
    capsys.readouterr()
    assert main(["extract", str(trace_file), "--json"]) == 0
    obj = json.loads(capsys.readouterr().out)
    assert [s["kind"] for s in obj["segments"]] == [
        "stick_slip",
        "steady",
        "stop",
        "steady",
        "stop",
        "steady",
    ]
    assert obj["transitions"][0]["direction"] == "up"
    assert obj["noise"] == pytest.approx(5e-5, rel=0.3)
    assert len(obj["stop_spikes"]) == 2 and obj["written"] == []


def test_extract_errors(tmp_path, capsys):
    assert main(["extract", str(tmp_path / "missing.csv")]) == 2
    assert "no such file" in capsys.readouterr().err
    vc = tmp_path / "vc.csv"
    vc.write_text("k [N/m], Vc [um/s]\n700, 0.4\n")
    assert main(["extract", str(vc)]) == 2
    err = capsys.readouterr().err
    assert "not a force trace" in err and "Traceback" not in err


def test_extract_a_friction_record(capsys):
    from pathlib import Path

    sepiolite = Path(__file__).resolve().parents[2] / "data" / "velstep3_TR2_exp013_sepiolite.txt"
    assert main(["extract", str(sepiolite)]) == 0
    out = capsys.readouterr().out
    assert "friction record, 16466 samples" in out
    assert "0.2 -> 2 um/s at t = 21322.4 s (segment 2, the change began at t = 21319.8 s)" in out
    assert main(["extract", str(sepiolite), "--json"]) == 0
    obj = json.loads(capsys.readouterr().out)
    kinds = [s["kind"] for s in obj["segments"]]
    assert kinds == ["initial", "transition", "step_up"]
    step = obj["segments"][2]
    assert step["velocity"] == pytest.approx(2.0e-6, rel=1e-3)
    assert step["velocity_before"] == pytest.approx(0.2e-6, rel=1e-3)
    for key in ("velocity_err", "t_start", "t_end", "displacement_start", "displacement_end"):
        assert key in step
    assert step["displacement_end"] == pytest.approx(7998.58e-6, rel=1e-4)


def test_extract_a_slide_hold_slide_record(tmp_path, capsys):
    import numpy as np

    rng = np.random.default_rng(7)
    t = np.arange(0, 120, 0.05)
    v = np.where((t >= 30) & (t < 40), 0.0, np.where((t >= 70) & (t < 100), 0.0, 10.0))
    x = np.concatenate([[0.0], np.cumsum(0.5 * (v[1:] + v[:-1]) * np.diff(t))])
    x += rng.normal(0, 0.2, t.size)
    mu = 0.6 + rng.normal(0, 1e-3, t.size)
    path = tmp_path / "shs.txt"
    rows = "".join(f"{a:.2f}\t{b:.4f}\t{c:.5f}\n" for a, b, c in zip(t, x, mu, strict=True))
    path.write_text("Time (s)\tLP_Disp (um)\tmu\n" + rows)
    assert main(["extract", str(path), "--json"]) == 0
    obj = json.loads(capsys.readouterr().out)
    kinds = [s["kind"] for s in obj["segments"]]
    assert kinds == ["initial", "hold", "step_up", "hold", "step_up"]
    holds = [s for s in obj["segments"] if s["kind"] == "hold"]
    assert [h["t_start"] for h in holds] == pytest.approx([30, 70], abs=0.1)
    assert [h["duration"] for h in holds] == pytest.approx([10, 30], abs=0.2)
    assert [h["time_at_velocity"] for h in holds] == pytest.approx([10, 30], abs=0.06)
    assert obj["hold_times"] == pytest.approx([10, 30], abs=0.06)


def test_extract_an_exact_simulated_slide_hold_slide(tmp_path, capsys):
    # `calib simulate --out` writes the load point exactly (piecewise linear, 12
    # significant digits): no excursion is left out, every segment starts and ends on
    # the drive's line, the holds last 10, 30 and 100 s and the reslides come from holds
    import numpy as np

    path = tmp_path / "shs.csv"
    drive = "1 um/s:40 s,0:10 s,1 um/s:40 s,0:30 s,1 um/s:40 s,0:100 s,1 um/s:60 s"
    argv = ["simulate", "--model", "aging", "--k", "0.02 1/um", "--mu0", "0.6", "--a", "0.01",
            "--b", "0.013", "--Dc", "8 um", "--v0", "1 um/s", "--drive", drive, "--dt", "0.1 s",
            "--out", str(path)]  # fmt: skip
    assert main(argv) == 0
    capsys.readouterr()
    assert main(["extract", str(path)]) == 0
    out = capsys.readouterr().out
    assert "left out" not in out
    for t in (50, 120, 260):
        assert f"  hold -> 1 um/s at t = {t} s" in out
    assert "holds: 10 s at t = 40 s, 30 s at t = 90 s, 100 s at t = 160 s" in out
    assert main(["extract", str(path), "--json"]) == 0
    obj = json.loads(capsys.readouterr().out)
    assert [s["kind"] for s in obj["segments"]] == ["initial"] + ["hold", "step_up"] * 3
    assert not any("left out" in note for note in obj["notes"])
    edges = np.array([0.0, 40, 50, 90, 120, 160, 260])
    velocities = np.array([1, 0, 1, 0, 1, 0, 1]) * 1e-6
    starts = np.concatenate([[0.0], np.cumsum(np.diff(edges) * velocities[:-1])])

    def exact(t):
        k = np.searchsorted(edges, t, side="right") - 1
        return starts[k] + velocities[k] * (t - edges[k])

    for s in obj["segments"]:
        assert s["displacement_start"] == pytest.approx(exact(s["t_start"]), rel=1e-9)
        assert s["displacement_end"] == pytest.approx(exact(s["t_end"]), rel=1e-9)
    assert obj["hold_times"] == pytest.approx([10.0, 30.0, 100.0], abs=1e-9)
