"""``calib simulate`` and ``calib phase`` for the dry laws, end to end: rsfmodel's
published cases through the command line, the friction record, the stability output,
and the error paths (exit status 2, one message)."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest

from calib.cli import main
from calib.simulation.protocols import DriveHistory
from calib.simulation.rate_state import simulate

#: rsfmodel's own cases (MIT licence; source and notice in tests/data/README.md)
PEERS = Path(__file__).parents[1] / "data" / "rsfmodel_velocity_steps.json"
STEP = "1 um/s:10 s,10 um/s:30 s"


def _json(capsys, argv):
    assert main(argv) == 0
    return json.loads(capsys.readouterr().out)


def test_simulate_json_reproduces_rsfmodel_one_and_two_states(capsys):
    cases = json.loads(PEERS.read_text())["cases"]
    one = _json(
        capsys,
        ["simulate", "--model", "aging", "--k", "1e-3 1/um", "--mu0", "0.6", "--a", "0.005",
         "--b", "0.01", "--Dc", "10 um", "--v0", "1 um/s", "--drive", STEP, "--dt", "1 s",
         "--json"],
    )  # fmt: skip
    expected = cases["TestDeiterichOneStateVar"]["expected"]
    assert set(one) == {"t", "mu", "v", "theta", "load_point"}
    np.testing.assert_array_equal(one["t"], expected["t_s"])
    assert np.max(np.abs(np.array(one["mu"]) - expected["mu"])) < 1e-8
    assert np.max(np.abs(np.array(one["theta"][0]) - expected["theta_1_s"])) < 1e-8
    np.testing.assert_allclose(np.array(one["load_point"]) * 1e6, expected["load_point_um"],
                               atol=1e-9)  # fmt: skip
    two = _json(
        capsys,
        ["simulate", "--model", "aging", "--k", "3e-3 1/um", "--a", "0.012",
         "--b", "0.0185,0.0088", "--Dc", "5 um,50 um", "--drive", STEP, "--dt", "1 s",
         "--json"],
    )  # fmt: skip
    expected = cases["TestDeiterichTwoStateVar"]["expected"]
    assert len(two["theta"]) == 2 and len(two["theta"][1]) == 41
    assert np.max(np.abs(np.array(two["mu"]) - expected["mu"])) < 1e-8
    assert np.max(np.abs(np.array(two["theta"][1]) - expected["theta_2_s"])) < 1e-8
    np.testing.assert_almost_equal(np.array(two["v"]) * 1e6, expected["v_um_per_s"], decimal=8)


def test_simulate_writes_a_friction_record_and_a_plot(tmp_path, capsys):
    out, png = tmp_path / "shs.csv", tmp_path / "shs.png"
    argv = ["simulate", "--model", "nagata", "--k", "2e-3 1/um", "--a", "0.01", "--b", "0.008",
            "--Dc", "20 um", "--c", "1.5", "--eta", "100 s/m", "--drive",
            "10 um/s:50 s,0:200 s,10 um/s:50 s", "--dt", "0.5 s", "--v-init", "10 um/s",
            "--out", str(out), "--plot", str(png)]  # fmt: skip
    assert main(argv) == 0
    text = capsys.readouterr().out
    assert "law nagata" in text and "601 samples every 0.5 s" in text and "k_c" in text
    lines = out.read_text().splitlines()
    header = dict(line[2:].split(" = ", 1) for line in lines if " = " in line)
    assert header["kind"] == "friction_record" and header["friction_law"] == "nagata"
    assert header["Dc"] == "20 um" and header["k"] == "0.002 1/um" and header["c"] == "1.5"
    assert header["eta"] == "100 s/m" and header["v_init"] == "10 um/s"
    assert "--c 1.5" in header["command"]
    assert any("SYNTHETIC DATA" in line for line in lines)
    columns = next(line for line in lines if not line.startswith("#"))
    assert columns == "t [s],load_point_displacement [um],load_point_velocity [um/s],mu"
    rows = np.loadtxt(out, delimiter=",", skiprows=lines.index(columns) + 1, ndmin=2)
    values = {"a": 0.01, "b": 0.008, "Dc": 2e-5, "c": 1.5, "eta": 100.0, "k": 2e3}
    drive = DriveHistory((50.0, 200.0, 50.0), (1e-5, 0.0, 1e-5))
    ref = simulate("nagata", values, drive, np.arange(601) * 0.5, v_init=1e-5)
    np.testing.assert_allclose(rows[:, 0], ref.t, rtol=1e-15)
    np.testing.assert_allclose(rows[:, 1], ref.load_point * 1e6, rtol=1e-14, atol=1e-12)
    np.testing.assert_allclose(rows[:, 2], ref.load_point_velocity * 1e6, rtol=1e-15)
    # the options' units round the parameters in the last digit ("20 um" is not 2e-5),
    # which changes the integrator's steps: both runs are within its tolerance
    np.testing.assert_allclose(rows[:, 3], ref.mu, rtol=0, atol=1e-9)
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_phase_gives_k_c_and_the_period_at_the_boundary(capsys):
    payload = _json(
        capsys,
        ["phase", "--model", "aging", "--a", "0.005", "--b", "0.01", "--Dc", "10 um",
         "--v", "1 um/s,100 um/s", "--json"],
    )  # fmt: skip
    kc = [p["k_c"] for p in payload["points"]]
    np.testing.assert_allclose(kc, [500.0, 500.0], rtol=1e-12)
    periods = [p["period_at_k_c"] for p in payload["points"]]
    np.testing.assert_allclose(periods, [2 * np.pi * 10.0, 2 * np.pi * 0.1], rtol=1e-12)
    assert (
        main(
            [
                "phase",
                "--model",
                "slip",
                "--a",
                "0.012",
                "--b",
                "0.0185,0.0088",
                "--Dc",
                "5 um,50 um",
                "--k",
                "1e-3 1/um,4e-3 1/um",
            ]
        )
        == 0
    )
    text = capsys.readouterr().out
    assert "law slip-2sv" in text and "unstable" in text and "stable, growth rate -" in text


@pytest.mark.parametrize(
    ("argv", "match"),
    [
        (["simulate", "--model", "aging", "--k", "1e3", "--b", "0.01,0.02", "--Dc", "1e-5",
          "--drive", "1 um/s:10 s"], "one value per state variable"),
        (["simulate", "--model", "aging", "--k", "1e3", "--drive", "1 um/s:10 s", "--start",
          "rest"], "--start: not an option for the dry rate-and-state laws"),
        (["simulate", "--model", "II", "--k", "3500", "--drive", "0.3 um/s:10 s", "--v-init",
          "1 um/s"], "--v-init: not an option"),
        (["simulate", "--model", "aging", "--k", "3.5 kN/m", "--drive", "1 um/s:10 s"],
         "is not a unit of inverse length"),
        (["simulate", "--model", "aging", "--k", "300", "--drive", "1 um/s:3000 s",
          "--v-init", "1.01 um/s"], "grew without bound"),
        (["simulate", "--model", "aging", "--k", "1e3", "--Dc", "10 um,x", "--b", "0.1,0.1",
          "--drive", "1 um/s:10 s"], r"--Dc \(#2\)"),
        (["phase", "--model", "II"], "give at least one stiffness"),
        (["phase", "--model", "aging", "--v", "-1 um/s"], "--v: must be positive"),
    ],
)  # fmt: skip
def test_errors_exit_2_with_one_message(argv, match, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err
    assert re.search(match, err), err
