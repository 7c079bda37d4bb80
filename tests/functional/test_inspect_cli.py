"""``calib inspect``: what was recognised, in words and as JSON; bad files exit 2, no traceback."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from calib.cli import main

VC = """\
# lubricant = hexadecane
# load = 100 +- 5 mN
# temperature = 17 degC
k [kN/m], Vc [um/s], Vc_err [nm/s], direction
1.0, 0.5, 20, up
2.5, 0.3, 15, down
"""
STOP_START = "# k = 3.5 kN/m\n# V = 0.2 um/s\nstop_time [s], spike [mN]\n1, 0.5\n10, 1.5\n"
TRACE = "# k = 2 N/m\nt [ms], F [uN], V [um/s]\n0, 1, 0\n1, 2, 0.5\n"


@pytest.fixture
def files(tmp_path):
    out = {}
    for name, text in (("vc", VC), ("ss", STOP_START), ("tr", TRACE)):
        out[name] = tmp_path / f"{name}.csv"
        out[name].write_text(text)
    return out


def test_inspect_text_says_kind_columns_units_and_metadata(files, capsys):
    assert main(["inspect", str(files["vc"])]) == 0
    out = capsys.readouterr().out
    assert "critical-velocity table (vc_table), 2 rows" in out
    assert "[kN/m]" in out and "1000 .. 2500 N/m" in out
    assert "load" in out and "0.1 +- 0.005 N" in out
    assert "290.15 K" in out


def test_inspect_json_one_file_is_an_object(files, capsys):
    assert main(["inspect", "--json", str(files["vc"])]) == 0
    obj = json.loads(capsys.readouterr().out)
    assert obj["kind"] == "vc_table" and obj["n_rows"] == 2
    assert obj["columns"] == {"k": "kN/m", "Vc": "um/s", "Vc_err": "nm/s", "direction": ""}
    assert obj["metadata"]["load"] == {
        "value": pytest.approx(0.1),
        "error": pytest.approx(0.005),
        "raw": "100 +- 5 mN",
        "unit": "N",
    }
    assert obj["metadata"]["lubricant"] == {
        "value": "hexadecane",
        "error": None,
        "raw": "hexadecane",
        "unit": None,
    }
    assert obj["data"]["k"] == pytest.approx([1000.0, 2500.0])
    assert obj["data"]["Vc"] == pytest.approx([5e-7, 3e-7])
    assert obj["data"]["Vc_err"] == pytest.approx([2e-8, 1.5e-8])
    assert obj["data"]["direction"] == ["up", "down"]
    assert obj["warnings"] == []


def test_inspect_json_several_files_is_a_list_in_order(files, capsys):
    assert main(["inspect", "--json", str(files["tr"]), str(files["ss"])]) == 0
    objs = json.loads(capsys.readouterr().out)
    assert [o["kind"] for o in objs] == ["trace", "stop_start"]
    trace, ss = objs
    assert trace["data"]["t"] == pytest.approx([0.0, 1e-3])
    assert trace["data"]["F"] == pytest.approx([1e-6, 2e-6])
    assert trace["metadata"]["k"]["value"] == 2.0
    # stop_start: k and V per row although they come from the header
    assert ss["data"]["k"] == pytest.approx([3500.0, 3500.0])
    assert ss["data"]["V"] == pytest.approx([2e-7, 2e-7])
    assert ss["data"]["spike"] == pytest.approx([5e-4, 1.5e-3])
    assert "k" not in ss["columns"]


def test_inspect_json_carries_warnings(tmp_path, capsys):
    path = tmp_path / "nounit.csv"
    path.write_text("k, Vc [m/s]\n3, 1e-6\n")
    assert main(["inspect", "--json", str(path)]) == 0
    obj = json.loads(capsys.readouterr().out)
    assert obj["columns"]["k"] == ""
    assert any("taken as SI (N/m)" in w for w in obj["warnings"])


def test_inspect_bad_file_exits_2_with_every_problem_and_no_traceback(tmp_path, capsys):
    path = tmp_path / "bad.csv"
    path.write_text("# load = heavy\nk [kN/m], Vc [um/s]\n1, -1\nx, 2\n")
    assert main(["inspect", str(path)]) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    assert "Traceback" not in captured.err
    assert "bad.csv: cannot be read" in captured.err
    for where in ("line 1: header 'load'", "line 3, column 2", "line 4, column 1"):
        assert where in captured.err


def test_inspect_binary_file_says_so(tmp_path, capsys):
    path = tmp_path / "junk.csv"
    path.write_bytes(bytes(range(256)) * 4)
    assert main(["inspect", str(path)]) == 2
    err = capsys.readouterr().err
    assert "binary" in err and "Traceback" not in err


def test_inspect_subprocess_bad_file_no_traceback(tmp_path, files):
    bad = tmp_path / "bad.csv"
    bad.write_text("k [N], Vc [m/s]\n1, 1\n")
    proc = subprocess.run(
        [sys.executable, "-m", "calib", "inspect", str(files["vc"]), str(bad)],
        capture_output=True,
        text=True,
        check=False,
    )
    # readable as a table: shown (exit 0) with why it is not a V_c table as it stands
    assert proc.returncode == 0, proc.stderr
    assert "Traceback" not in proc.stderr
    assert "not a unit of stiffness" in proc.stdout and "line 1, column 1" in proc.stdout
    assert "not a data set calib can use as it stands" in proc.stdout
    # where it is used, it is refused with the same reason
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "calib",
            "fit",
            str(bad),
            "--no-posterior",
            "--out",
            str(tmp_path / "out"),
        ],
        capture_output=True,
        text=True,
        check=False,
    )
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert "not a unit of stiffness" in proc.stderr and "line 1, column 1" in proc.stderr
    proc = subprocess.run(
        [sys.executable, "-m", "calib", "inspect", "--json", str(files["ss"])],
        capture_output=True,
        text=True,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout)["kind"] == "stop_start"


def test_inspect_help_describes_json():
    proc = subprocess.run(
        [sys.executable, "-m", "calib", "inspect", "--help"],
        capture_output=True,
        text=True,
        check=False,
    )
    assert proc.returncode == 0 and "--json" in proc.stdout


def test_inspect_text_several_files(files, capsys):
    assert main(["inspect", str(files["ss"]), str(files["tr"])]) == 0
    out = capsys.readouterr().out
    assert "stop-start table (stop_start), 2 rows" in out
    assert "force trace (trace), 2 rows" in out
    assert "from the header" in out  # k and V of the stop-start table
    assert out.index("stop-start") < out.index("force trace")


def test_inspect_a_lab_record_says_format_fields_units_and_derived(capsys):
    from pathlib import Path

    basalt = Path(__file__).resolve().parents[2] / "data" / "velstep4_BRAVA_expb819_basalt.txt"
    assert main(["inspect", str(basalt)]) == 0
    out = capsys.readouterr().out
    assert "friction record" in out and "format: delimited" in out
    assert "t                       <- column 1 'Time(s)' [s]" in out
    assert "load_point_displacement <- column 2 'Displ(microns)' [microns]" in out
    assert "normal_stress           <- column 4 'Normal_stress(MPa)' [MPa]" in out
    assert "load_point_velocity     <- derived: slope of the piecewise-linear fit" in out
    assert "0.0085036 .. 0.00921039 m" in out  # displacement in SI


def test_inspect_says_assumed_units_and_defaults(tmp_path, capsys):
    path = tmp_path / "r.txt"
    path.write_text("Time\tDispl (um)\tFriction\n0\t0\t0.5\n1\t1\t0.6\n2\t2\t0.6\n")
    vc = tmp_path / "vc.csv"
    vc.write_text("k [N/m], Vc [m/s]\n1, 1\n")
    assert main(["inspect", str(path), str(vc)]) == 0
    out = capsys.readouterr().out
    assert "column 1 'Time' [s] (assumed: no unit in the file)" in out
    assert "direction <- default: no direction column: 'up'" in out
    assert "from the header text" not in out


def test_inspect_columns_option_and_json_sources(tmp_path, capsys):
    path = tmp_path / "r.txt"
    path.write_text("Zeit\tLVDT\tReibung\n0\t0\t0.5\n1\t0.001\t0.6\n2\t0.002\t0.6\n")
    assert main(["inspect", str(path)]) == 0  # shown, with what calib would need
    out = capsys.readouterr().out
    assert "cannot tell what kind of file" in out and "--columns" in out
    assert "channel 1 'Zeit' has no unit" in out
    argv = ["inspect", "--json", str(path), "--columns", "t=Zeit[s],disp=LVDT[mm],mu=Reibung"]
    assert main(argv) == 0
    obj = json.loads(capsys.readouterr().out)
    assert obj["kind"] == "friction_record" and obj["format"] == "delimited"
    assert obj["sources"]["load_point_displacement"] == {
        "column": "LVDT",
        "position": 2,
        "unit": "mm",
        "unit_assumed": False,
        "how": "mapped",
        "note": "by the column mapping 'disp=LVDT[mm]'",
    }
    assert obj["data"]["load_point_displacement"] == pytest.approx([0.0, 1e-6, 2e-6])
    assert main(["inspect", str(path), "--columns", "dsip=LVDT"]) == 2
    assert "did you mean disp?" in capsys.readouterr().err
