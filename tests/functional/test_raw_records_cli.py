"""Raw records on the command line: ``calib inspect`` shows a raw xlook run that calib
cannot use as it stands (exit 0, its channels and what is unusual, --json with n_rows and
channels); ``calib extract`` and ``calib fit`` refuse it (exit 2, no traceback) naming
the fix; --rows, --encoding and left-out rows of a reduced run.

The files are written here: the xlook run byte by byte (tests/unit/test_io_xlook.py's
``xlook_bytes``), the reduced run as plain text.
"""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from calib.cli import main
from tests.unit.test_io_xlook import xlook_bytes

N = 3000


@pytest.fixture
def raw_run(tmp_path):
    """Five channels in ADC bits; the first the sample period in 1e-4 s (10000: 1 s)."""
    rng = np.random.default_rng(7)
    channels = [
        ("Time", "", np.full(N, 10000.0)),
        ("lp_disp", "bits", np.arange(N) * 4.0 + rng.normal(0, 0.3, N)),
        ("Shr_stress", "bits", 1200 + rng.normal(0, 1, N)),
        ("nor_stress", "bits", np.r_[np.zeros(200), np.full(N - 200, 2000.0)]),
        ("mu", "bits", 6000 + rng.normal(0, 1, N)),
    ]
    path = tmp_path / "p5000raw"
    path.write_bytes(xlook_bytes(channels))
    return path


@pytest.fixture
def reduced_run(tmp_path):
    """The reduction of such a run: 60 rows before the load is on and 40 after unloading."""
    t = np.arange(N) * 0.1
    disp = np.arange(N) * 0.23
    mu = 0.6 + 0.01 * np.sin(np.arange(N) / 50)
    sigma = np.r_[np.zeros(60), np.full(N - 100, 75.0), np.full(40, -0.2)]
    lines = ["Time(s)\tLP_Disp(microns)\tShr_stress(MPa)\tNor_stress(MPa)\tmu"]
    lines += [
        f"{a!r}\t{b!r}\t{m * s!r}\t{s!r}\t{m!r}"
        for a, b, m, s in zip(t.tolist(), disp.tolist(), mu.tolist(), sigma.tolist(), strict=True)
    ]
    path = tmp_path / "reduced.txt"
    path.write_text("\n".join(lines) + "\n")
    return path, t, sigma


def test_inspect_shows_a_raw_run_and_json_has_its_channels(raw_run, capsys):
    assert main(["inspect", str(raw_run)]) == 0
    out = capsys.readouterr().out
    assert (
        "channel 1 'Time' is constant (10000): a sample period in 1e-4 s? time would be its "
        "running sum"
    ) in out
    assert "channel 4 'nor_stress' is <= 0 on 200 row(s): records 1-200" in out
    assert "--reduce" in out and "--columns" in out
    assert main(["inspect", "--json", str(raw_run)]) == 0
    obj = json.loads(capsys.readouterr().out)
    assert obj["n_rows"] == N and obj["kind"] is None and obj["usable"] is False
    assert [(c["name"], c["unit"]) for c in obj["channels"]] == [
        ("Time", ""),
        ("lp_disp", "bits"),
        ("Shr_stress", "bits"),
        ("nor_stress", "bits"),
        ("mu", "bits"),
    ]
    first = obj["channels"][0]
    assert first["constant"] is True and first["min"] == first["max"] == 10000.0
    assert obj["channels"][3]["min"] == 0.0 and obj["channels"][3]["max"] == 2000.0
    assert obj["channels"][1]["monotonic"] == "increasing"
    assert obj["channels"][2]["monotonic"] is None  # noise only
    assert any("sample period" in n for n in obj["unusual"])
    assert obj["problems"] and "reduce the raw file with a recipe" in obj["needs"]


@pytest.mark.parametrize("command", ["extract", "fit"])
def test_extract_and_fit_refuse_a_raw_run_naming_the_fix(raw_run, tmp_path, command):
    argv = [sys.executable, "-m", "calib", command, str(raw_run)]
    if command == "fit":
        argv += ["--no-posterior", "--out", str(tmp_path / "out")]
    proc = subprocess.run(argv, capture_output=True, text=True, check=False, timeout=300)
    assert proc.returncode == 2, proc.stderr
    assert "Traceback" not in proc.stderr
    assert "channel 2 'lp_disp' is in 'bits'" in proc.stderr
    assert "--columns 'disp=lp_disp[" in proc.stderr and "--reduce" in proc.stderr


def test_a_reduced_run_is_read_without_its_unloaded_rows(reduced_run, capsys):
    path, t, sigma = reduced_run
    assert main(["inspect", "--json", str(path)]) == 0
    obj = json.loads(capsys.readouterr().out)
    assert obj["kind"] == "friction_record" and obj["usable"] is True
    assert obj["n_rows"] == N - 100
    assert obj["left_out"] == {"count": 100, "rows": f"1-60, {N - 39}-{N}"}
    assert obj["data"]["t"] == pytest.approx(t[60:-40].tolist())
    assert obj["data"]["normal_stress"] == pytest.approx((sigma[60:-40] * 1e6).tolist())
    assert any(
        "100 row(s) left out, normal stress <= 0" in w
        and f"row(s) 1-60, {N - 39}-{N} (line(s) 2-61, {N - 38}-{N + 1})" in w
        for w in obj["warnings"]
    )
    assert [c["name"] for c in obj["channels"]][:2] == ["Time", "LP_Disp"]
    for key in ("kind", "format", "n_rows", "metadata", "columns", "sources", "warnings", "data"):
        assert key in obj
    # --rows cuts the same part: nothing left out, no warning about it
    assert main(["inspect", "--json", str(path), "--rows", f"61:{N - 40}"]) == 0
    obj = json.loads(capsys.readouterr().out)
    assert obj["n_rows"] == N - 100
    assert not any("left out" in w for w in obj["warnings"])
    assert obj["left_out"] == {"count": 0, "rows": ""}
    assert main(["extract", str(path), "--rows", "61:2000"]) == 0
    assert main(["inspect", str(path), "--rows", "0:5"]) == 2
    assert "--rows '0:5'" in capsys.readouterr().err


def test_encoding_option(tmp_path, capsys):
    path = tmp_path / "r.txt"
    text = "Time (s)\tDispl (µm)\tFriction\n0\t0\t0.5\n1\t2\t0.6\n2\t4\t0.6\n"
    path.write_bytes(text.encode("cp1252"))
    assert main(["inspect", "--json", str(path)]) == 0
    obj = json.loads(capsys.readouterr().out)
    assert obj["encoding"] == "cp1252"
    assert obj["data"]["load_point_displacement"] == pytest.approx([0, 2e-6, 4e-6])
    assert main(["inspect", "--json", "--encoding", "latin-1", str(path)]) == 0
    assert json.loads(capsys.readouterr().out)["encoding"] == "latin-1"
    assert main(["inspect", "--encoding", "nope", str(path)]) == 2
    assert "unknown text encoding" in capsys.readouterr().err
