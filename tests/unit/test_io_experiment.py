"""load_experiment: several files of one experiment, merged metadata."""

from __future__ import annotations

import pytest

from calib.errors import DataError
from calib.io import load_experiment, write_stop_start, write_trace, write_vc_table


def _files(tmp_path, load_vc="100 +- 5 mN", load_ss="102 +- 5 mN", lubricant="OMCTS"):
    vc = write_vc_table(
        tmp_path / "vc.csv",
        [1e3, 2e3],
        [1e-6, 2e-6],
        header={"load": load_vc, "lubricant": "OMCTS"},
    )
    ss = write_stop_start(
        tmp_path / "ss.csv",
        [1.0, 2.0],
        [1e-4, 2e-4],
        k=3500.0,
        V=1e-7,
        header={"load": load_ss, "lubricant": lubricant},
    )
    tr = write_trace(tmp_path / "tr.csv", [0.0, 1.0], [0.0, 1e-3], [1e-7, 1e-7], k=2000.0)
    return vc, ss, tr


def test_experiment_sorts_kinds_and_merges_header(tmp_path):
    vc, ss, tr = _files(tmp_path)
    exp = load_experiment([tr, ss, vc])
    assert [d.path for d in exp.vc_tables] == [str(vc)]
    assert [d.path for d in exp.stop_start_tables] == [str(ss)]
    assert [d.path for d in exp.traces] == [str(tr)]
    # first file that has the key wins; k differs per file and is not merged into a conflict
    assert exp.metadata["load"].raw == "102 +- 5 mN"
    assert exp.metadata["k"].value == 2000.0
    assert exp.warnings == ()
    assert exp.paths == (str(vc), str(ss), str(tr))


def test_experiment_disagreeing_load_is_an_error(tmp_path):
    vc, ss, _ = _files(tmp_path, load_ss="150 +- 5 mN")
    with pytest.raises(DataError, match=r"header 'load'.*differ by more than their errors"):
        load_experiment([vc, ss])


def test_experiment_disagreeing_lubricant_is_a_warning(tmp_path):
    vc, ss, _ = _files(tmp_path, lubricant="hexadecane")
    exp = load_experiment([vc, ss])
    assert any("header 'lubricant'" in w and "using 'OMCTS'" in w for w in exp.warnings)


def test_experiment_reports_every_bad_file(tmp_path):
    a, b = tmp_path / "a.csv", tmp_path / "b.csv"
    a.write_text("k [N/m], Vc [m/s]\n1, x\n")
    b.write_text("")
    with pytest.raises(DataError) as exc:
        load_experiment([a, b])
    text = str(exc.value)
    assert "a.csv: line 2, column 2" in text and "b.csv: empty file" in text


def test_experiment_needs_a_file():
    with pytest.raises(DataError, match="paths is empty"):
        load_experiment([])


def test_friction_records_join_an_experiment(tmp_path):
    from pathlib import Path

    data = Path(__file__).resolve().parents[2] / "data"
    exp = load_experiment(
        [data / "velstep3_TR2_exp013_sepiolite.txt", data / "velstep4_BRAVA_expb819_basalt.txt"]
    )
    assert len(exp.friction_records) == 2 and exp.vc_tables == ()
    assert [d.kind for d in exp.datasets] == ["friction_record", "friction_record"]
    assert exp.warnings == ()
