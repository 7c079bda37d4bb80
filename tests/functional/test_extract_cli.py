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
    assert "V_c(up) = 0.4 +- 0.02 um/s" in out and "stop-start spikes:" in out
    vc = load_file(tmp_path / "run_vc.csv")
    assert vc.k.tolist() == [3500.0] and list(vc.direction) == ["up"]
    assert abs(vc.Vc[0] - phase_point("II", PAPER_PARAMETERS, 3500.0).Vc_up) <= 0.04e-6
    assert vc.Vc_err[0] == pytest.approx(0.02e-6)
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
