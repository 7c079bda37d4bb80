"""``calib synth``: the three kinds through the command line, determinism, error paths,
and the shipped data/hexadecane.csv regenerated from data/regenerate.sh."""

from __future__ import annotations

import shlex
from pathlib import Path

import numpy as np
import pytest

from calib.cli import main
from calib.io import load_file

DATA = Path(__file__).resolve().parents[2] / "data"


def test_vc_table_file_records_everything_and_is_deterministic(tmp_path, capsys):
    argv = ["synth", "vc_table", "--k", "700,3500", "--direction", "both", "--seed", "4"]
    assert main([*argv, "--out", str(tmp_path / "a.csv"), "--tau", "3 s"]) == 0
    assert main([*argv, "--out", str(tmp_path / "b.csv"), "--tau", "3 s"]) == 0
    a, b = (tmp_path / "a.csv").read_text(), (tmp_path / "b.csv").read_text()
    assert a.replace("a.csv", "b.csv") == b
    table = load_file(tmp_path / "a.csv")
    assert table.n_rows == 4 and list(table.direction) == ["up", "down", "up", "down"]
    assert table.header_value("tau") == pytest.approx(3.0)
    for key in ("model", "beta", "load", "alpha", "theta_M", "theta_m", "noise", "command"):
        assert key in table.header
    assert table.header_value("seed") == "4"
    assert table.header_value("source").startswith("synthetic: calib synth vc_table")
    assert "--tau '3 s'" in table.header_value("command")
    assert "SYNTHETIC" in a.splitlines()[1]
    out = capsys.readouterr().out
    assert "seed 4" in out and "wrote" in out


def test_stop_start_and_trace_kinds(tmp_path, capsys):
    ss = tmp_path / "ss.csv"
    argv = ["synth", "stop_start", "--k", "3.5 kN/m", "--V", "0.5 um/s"]
    assert (
        main(
            [
                *argv,
                "--stop-range",
                "1 s",
                "100 s",
                "3",
                "--noise",
                "0.1 mN",
                "--seed",
                "1",
                "--out",
                str(ss),
            ]
        )
        == 0
    )
    table = load_file(ss)
    assert table.stop_time.tolist() == pytest.approx([1, 10, 100])
    assert table.spike_err.tolist() == pytest.approx([1e-4] * 3)
    tr = tmp_path / "tr.csv"
    assert (
        main(
            [
                "synth",
                "trace",
                "--k",
                "3500",
                "--drive",
                "0.3 um/s:200 s,0:20 s,0.3 um/s:100 s",
                "--dt",
                "0.5 s",
                "--noise",
                "0.01 mN",
                "--drift",
                "1 uN/min",
                "--seed",
                "2",
                "--out",
                str(tr),
            ]
        )
        == 0
    )
    trace = load_file(tr)
    assert trace.n_rows == 641 and trace.k == 3500.0
    assert "drift" in trace.header_value("noise")
    assert trace.header_value("drive") == "0.3 um/s:200 s,0:20 s,0.3 um/s:100 s"


@pytest.mark.parametrize(
    ("argv", "match"),
    [
        (["synth", "vc_table", "--k", "80 kN/m,100 kN/m", "--seed", "0"], "k_max"),
        (["synth", "vc_table", "--k", "80 kN/m,1e5", "--seed", "0"], "item '1e5' has no unit"),
        (["synth", "vc_table", "--seed", "0"], "--k or --k-range"),
        (["synth", "vc_table", "--k-range", "1 N/m", "2 N/m", "x"], "N must be an integer"),
        (["synth", "trace", "--k", "3500", "--drive", "0.3 um/s"], "velocity:duration"),
        (["synth", "trace", "--k", "3500", "--drive", "@/no/such/file.csv"], "no such file"),
        (["synth", "stop_start", "--k", "3500", "--V", "0.5 um/s"], "--stop-times or"),
        (
            ["synth", "trace", "--k", "3500", "--drive", "0.3 um/s:9 s", "--drift", "3 mN"],
            "force per time",
        ),
    ],
)
def test_user_errors_exit_2_with_a_message(argv, match, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "error:" in err and match in err and "Traceback" not in err


def test_k_above_k_max_is_skipped_with_a_warning(capsys):
    assert main(["synth", "vc_table", "--k", "3500,80000", "--seed", "0"]) == 0
    assert "80000 N/m is at or above k_max" in capsys.readouterr().err


def test_unknown_kind_is_a_usage_error(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["synth", "histogram"])
    assert exc.value.code == 2
    assert "invalid choice: 'histogram'" in capsys.readouterr().err


def _regenerate_line(name: str) -> list[str]:
    for line in (DATA / "regenerate.sh").read_text().splitlines():
        if line.startswith("$CALIB synth") and f"--out data/{name}" in line:
            return shlex.split(line)[1:]
    raise AssertionError(f"no command for {name} in data/regenerate.sh")


@pytest.mark.parametrize(
    "name", ["hexadecane.csv", "hexadecane_stopstart.csv", "hexadecane_trace.csv"]
)
def test_shipped_files_regenerate_exactly(name, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "data").mkdir()
    assert main(_regenerate_line(name)) == 0
    made = (tmp_path / "data" / name).read_text().splitlines()
    shipped = (DATA / name).read_text().splitlines()
    n_head = sum(line.startswith("#") for line in shipped) + 1
    assert made[:n_head] == shipped[:n_head]  # header, command and column line
    assert len(made) == len(shipped)
    a = np.array([[float(x) for x in row.split(",")[:3]] for row in made[n_head:]])
    b = np.array([[float(x) for x in row.split(",")[:3]] for row in shipped[n_head:]])
    np.testing.assert_allclose(a, b, rtol=1e-12)


def test_shipped_files_are_synthetic_and_say_how_they_were_made():
    for name in ("hexadecane.csv", "hexadecane_stopstart.csv", "hexadecane_trace.csv"):
        data = load_file(DATA / name)
        assert "synthetic" in data.header_value("source")
        assert shlex.split(data.header_value("command"))[1:] == _regenerate_line(name)
        assert data.header_value("lubricant") == "hexadecane"
        assert data.header_value("temperature") == pytest.approx(290.15)
        assert data.header_value("model") == "II"
    assert (DATA / "hexadecane_trace.csv").stat().st_size < 2_000_000


@pytest.mark.parametrize(
    ("argv", "match"),
    [
        (["vc_table", "--k", "3 kN/m", "--noise", "0.2 um/s"], "relative to V_c; write it as"),
        (["stop_start", "--noise", "0.02"], "absolute and needs its unit"),
        (["stop_start", "--noise", "2%"], "absolute, not relative"),
        (["trace", "--noise", "0.05"], "absolute and needs its unit"),
    ],
)
def test_noise_must_say_whether_it_is_relative_or_absolute(argv, match, capsys):
    extra = {
        "stop_start": ["--k", "3 kN/m", "--V", "0.5 um/s", "--stop-times", "1 s"],
        "trace": ["--k", "3 kN/m", "--drive", "0.3 um/s:10 s"],
    }.get(argv[0], [])
    assert main(["synth", *argv, *extra, "--seed", "1"]) == 2
    assert match in capsys.readouterr().err


def test_relative_noise_as_a_percentage_equals_the_fraction(tmp_path):
    a, b = tmp_path / "a.csv", tmp_path / "b.csv"
    common = ["synth", "vc_table", "--k", "3 kN/m,10 kN/m", "--seed", "4"]
    assert main([*common, "--noise", "3%", "--out", str(a)]) == 0
    assert main([*common, "--noise", "0.03", "--out", str(b)]) == 0
    np.testing.assert_array_equal(load_file(a).Vc, load_file(b).Vc)
