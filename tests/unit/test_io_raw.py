"""The raw-table layer and messy lab files: raw channels of text and xlook files, --rows
selections, rows a record cannot use (left out, named), text encodings, mixed separators,
and what ``calib.io.survey`` finds unusual.

Every file is written here (text with plain Python, xlook byte by byte with ``struct`` in
tests/unit/test_io_xlook.py's ``xlook_bytes``); expected values come from the numbers
written, not from calib's readers.
"""

from __future__ import annotations

import numpy as np
import pytest

from calib.errors import DataError, InputError
from calib.io import load_file
from calib.io.raw import parse_row_selection, ranges_text, read_raw, selection_mask
from calib.io.survey import survey
from calib.units import unit_factor
from tests.unit.test_io_xlook import xlook_bytes


def _record_text(t, disp, mu, sigma, *, header="", sep="\t"):
    lines = [header + sep.join(["Time (s)", "Displ (um)", "Friction", "Nor_stress (MPa)"])]
    lines += [sep.join(repr(float(v)) for v in row) for row in zip(t, disp, mu, sigma, strict=True)]
    return "\n".join(lines) + "\n"


N = 400
T = np.arange(N) * 0.5
DISP = np.arange(N) * 2.0
MU = 0.6 + 0.001 * np.sin(np.arange(N))
SIGMA = np.full(N, 30.0)


# -- the raw table ---------------------------------------------------------------------------


def test_raw_table_of_a_text_file(tmp_path):
    path = tmp_path / "r.txt"
    text = "Run 7, gouge\nTime\tLVDT\tLoad\tNote\ns\tum\tkN\t-\n" + "".join(
        f"{i * 0.1:.1f}\t{i * 3}\t5\t{'ok' if i % 2 else 'x'}\n" for i in range(10)
    )
    path.write_text(text)
    table = read_raw(path)
    assert table.names == ("Time", "LVDT", "Load", "Note")
    assert table.units == ("s", "um", "kN", "-")
    assert table.n_rows == 10 and table.row_unit == "line"
    assert table.rows.tolist() == list(range(4, 14))  # lines as an editor counts them
    np.testing.assert_array_equal(table.column("LVDT"), np.arange(10) * 3.0)
    # a channel by 0-based index, by '#N' (1-based) and by name in any case
    assert table.channel(0).name == "Time" and table.channel("#2").name == "LVDT"
    assert table.channel("lvdt").number == 2
    assert not table.channel("Note").is_numeric
    assert table.channel("Note").text.tolist()[:2] == ["x", "ok"]
    with pytest.raises(InputError, match=r"no channel 'Force' \(channels: 1 'Time'"):
        table.column("Force")
    part = table.take(np.arange(10) >= 5)
    assert part.rows.tolist() == list(range(9, 14)) and part.where(0) == "row 1 (line 9)"
    assert part.column(1).tolist() == [15.0, 18.0, 21.0, 24.0, 27.0]


def test_raw_table_of_an_xlook_file(tmp_path):
    per = np.full(50, 10000.0)
    path = tmp_path / "raw"
    path.write_bytes(xlook_bytes([("Time", "", per), ("lp_disp", "bits", np.arange(50.0))]))
    table = read_raw(path)
    assert table.format == "xlook (32 slots)" and table.row_unit == "record"
    assert table.names == ("Time", "lp_disp") and table.units == ("", "bits")
    assert table.rows.tolist() == list(range(1, 51)) and table.where(4) == "record 5"
    np.testing.assert_array_equal(table.column(1), np.arange(50.0))


def test_xlook_channels_keep_their_slot_numbers_after_an_unused_slot(tmp_path, capsys):
    # slot 2 (0-based) is unused (no_val): the channel after it is xlook's column 4, in
    # the raw table, in --columns '#N', in a record's column sources and in inspect
    from calib.cli import main

    t, x = np.arange(50) * 0.1, np.arange(50.0)
    channels = [("Time", "s", t), ("mu", ".", 0.6 + 0 * t), ("no_val", "", []), ("lvdt", "um", x)]
    path = tmp_path / "gap"
    path.write_bytes(xlook_bytes(channels))
    table = read_raw(path)
    assert [c.number for c in table.channels] == [1, 2, 4]
    assert table.channel("#4").name == "lvdt" and table.channel(2).name == "lvdt"
    with pytest.raises(InputError, match=r"no channel '#3' \(channels: 1 'Time', 2 'mu', 4 'lvdt'"):
        table.channel("#3")
    d = load_file(path, columns="disp=#4[um]")
    np.testing.assert_array_equal(d.load_point_displacement, x * 1e-6)
    assert d.sources["load_point_displacement"].position == 4
    assert d.info.column_names == ("Time", "mu", "", "lvdt")  # by number: slot 3 unused
    assert main(["inspect", str(path), "--columns", "disp=#4[um]"]) == 0
    printed = capsys.readouterr().out
    assert any(line.split()[:2] == ["4", "lvdt"] for line in printed.splitlines())
    assert "not used" not in printed


# -- --rows --------------------------------------------------------------------------------


def test_row_selections():
    assert parse_row_selection("600:84000") == ((600, 84000),)
    assert parse_row_selection("1:10, 20:") == ((1, 10), (20, None))
    assert parse_row_selection(":5,7") == ((1, 5), (7, 7))
    assert parse_row_selection(None) is None and parse_row_selection(" ") is None
    for bad in ("0:5", "5:3", "a:b", "1:2:3", ","):
        with pytest.raises(InputError, match="--rows"):
            parse_row_selection(bad)
    assert selection_mask(((2, 3), (5, None)), 6).tolist() == [0, 1, 1, 0, 1, 1]
    assert ranges_text([1, 2, 3, 7, 9, 10]) == "1-3, 7, 9-10"
    assert ranges_text(range(1, 40, 2), limit=2) == "1, 3, and 18 more in 18 more ranges"


def test_rows_select_data_rows_and_the_rest_is_never_read(tmp_path):
    text = _record_text(T, DISP, MU, SIGMA).splitlines()
    text[3] = "garbage\there\tand\tthere"  # data row 3 (line 4)
    text.insert(10, "# a comment among the rows")  # not a data row
    path = tmp_path / "r.txt"
    path.write_text("\n".join(text) + "\n")
    with pytest.raises(DataError, match="line 4"):
        load_file(path)
    d = load_file(path, rows="5:300")
    np.testing.assert_array_equal(d.t, T[4:300])
    np.testing.assert_array_equal(d.load_point_displacement, DISP[4:300] * 1e-6)
    d = load_file(path, rows="1:2,350:")
    np.testing.assert_array_equal(d.t, np.r_[T[:2], T[349:]])
    with pytest.raises(DataError, match=r"--rows 500: selects no row: the file has 400 data rows"):
        load_file(path, rows="500:")


def test_rows_of_an_xlook_file_are_records(tmp_path):
    path = tmp_path / "x"
    chans = [("Time", "sec", T), ("lp_disp", "mic", DISP), ("mu", ".", MU)]
    path.write_bytes(xlook_bytes(chans))
    d = load_file(path, rows="101:200")
    np.testing.assert_array_equal(d.t, T[100:200].astype(np.float32))


# -- rows a record cannot use --------------------------------------------------------------


def test_unusable_rows_are_left_out_and_named(tmp_path):
    sigma = SIGMA.copy()
    sigma[:30] = np.linspace(-0.5, 0.0, 30)  # before the load is on
    sigma[-20:] = 0.0  # after unloading
    t = T.copy()
    t[100] = t[99]  # a repeated time stamp
    t[200] = t[150]  # one row that steps back
    path = tmp_path / "run.txt"
    path.write_text(_record_text(t, DISP, MU, sigma, header=""))
    d = load_file(path)
    out = set(range(30)) | set(range(N - 20, N)) | {100, 200}
    keep = np.array([i not in out for i in range(N)])
    assert d.n_rows == keep.sum()
    np.testing.assert_array_equal(d.t, t[keep])
    np.testing.assert_array_equal(d.mu, MU[keep])
    np.testing.assert_array_equal(d.normal_stress, sigma[keep] * 1e6)
    # data row i is on line i + 1 (the column line is line 1)
    warnings = "\n".join(d.warnings)
    assert (
        "column 4 'Nor_stress (MPa)': 50 row(s) left out, normal stress <= 0 (before the load "
        f"is on, or after unloading?): row(s) 1-30, {N - 19}-{N} (line(s) 2-31, {N - 18}-{N + 1})"
    ) in warnings
    assert "1 row(s) left out, a time stamp repeated: row(s) 101 (line(s) 102)" in warnings
    assert "1 row(s) left out, out of time order: row(s) 201 (line(s) 202)" in warnings


def test_a_time_that_is_not_a_time_is_refused_with_the_fix(tmp_path):
    path = tmp_path / "x"
    chans = [("Time", "sec", np.full(N, 10000.0)), ("lp_disp", "mic", DISP), ("mu", ".", MU)]
    path.write_bytes(xlook_bytes(chans))
    with pytest.raises(DataError) as exc:
        load_file(path)
    (problem,) = exc.value.problems
    assert "channel 1 'Time' is constant (10000): a sample period" in problem
    assert "time would be its running sum" in problem and "first at record 2" in problem
    for fix in ("--reduce", "--columns", "--rows"):
        assert fix in problem
    # a run that restarts its clock: more than a tenth of the rows out of order
    t = np.r_[T[:150], T[:250] * 0.1]
    chans = [("Time", "sec", t), ("lp_disp", "mic", DISP), ("mu", ".", MU)]
    path.write_bytes(xlook_bytes(chans))
    with pytest.raises(DataError, match="increases on only"):
        load_file(path)


def test_a_complete_mapping_does_not_read_sigma_n(tmp_path):
    text = _record_text(T, DISP, MU, SIGMA).splitlines()
    text[5] = text[5].rsplit("\t", 1)[0] + "\tbroken"  # a bad normal stress cell
    path = tmp_path / "r.txt"
    path.write_text("\n".join(text) + "\n")
    with pytest.raises(DataError, match="line 6, column 4"):
        load_file(path)
    d = load_file(path, columns="t=Time,disp=Displ[um],mu=Friction")
    assert d.normal_stress is None and d.n_rows == N
    assert any("column 4 'Nor_stress (MPa)' not read" in w for w in d.warnings)


# -- encodings and separators ------------------------------------------------------------------

LATIN = "Time (s)\tDispl (µm)\tFriction\tTemp (°C)\n0\t0\t0.5\t20\n1\t1.5\t0.6\t20\n2\t3\t0.6\t21\n"


@pytest.mark.parametrize(
    ("encoding", "bom"),
    [
        ("latin-1", b""),
        ("cp1252", b""),
        ("utf-8", b"\xef\xbb\xbf"),
        ("utf-16-le", b"\xff\xfe"),
        ("utf-16-be", b"\xfe\xff"),
        ("utf-16-le", b""),
        ("utf-16-be", b""),
    ],
)
def test_text_encodings_are_detected(tmp_path, encoding, bom):
    path = tmp_path / "r.txt"
    path.write_bytes(bom + LATIN.encode(encoding))
    d = load_file(path)
    np.testing.assert_allclose(d.load_point_displacement, [0.0, 1.5e-6, 3e-6], rtol=1e-15)
    assert d.info.columns["load_point_displacement"] == "µm"
    assert read_raw(path).units[3] == "°C"


def test_encoding_can_be_given(tmp_path):
    path = tmp_path / "r.txt"
    path.write_bytes(LATIN.replace("µ", "μ").encode("utf-16-le"))  # Greek mu, U+03BC
    d = load_file(path, encoding="utf-16")
    np.testing.assert_allclose(d.load_point_displacement, [0.0, 1.5e-6, 3e-6], rtol=1e-15)
    assert read_raw(path, encoding="utf-16-le").encoding == "utf-16-le"
    with pytest.raises(InputError, match="unknown text encoding"):
        load_file(path, encoding="klingon")
    with pytest.raises(DataError, match=r"not utf-8 text \(byte 0xb5"):
        load_file(_write_bytes(tmp_path, LATIN.encode("latin-1")), encoding="utf-8")


def _write_bytes(tmp_path, data):
    path = tmp_path / "b.txt"
    path.write_bytes(data)
    return path


@pytest.mark.parametrize("mu", ["\u00b5", "\u03bc"])
def test_micro_sign_and_greek_mu_are_micrometres(mu):
    assert unit_factor(f"{mu}m", "length") == (1e-6, 0.0)
    assert unit_factor(f"{mu}m/s", "velocity") == pytest.approx((1e-6, 0.0))


def test_mixed_separators_say_which_was_expected_and_found(tmp_path):
    path = tmp_path / "r.csv"
    path.write_text("Time (s),Displ (um),Friction\n0,0,0.5\n1;1;0.6\n2,2,0.6\n")
    with pytest.raises(DataError) as exc:
        load_file(path)
    assert exc.value.problems == [
        "line 3: 1 cells, expected 3 (Time (s),Displ (um),Friction); this line is separated "
        "by ';', the column line (line 1) by ',': use one separator"
    ]


# -- what is unusual -------------------------------------------------------------------------


def _notes(tmp_path, channels):
    path = tmp_path / "raw"
    path.write_bytes(xlook_bytes(channels))
    return survey(read_raw(path))


def test_survey_of_a_raw_xlook_run(tmp_path):
    n = 2000
    rng = np.random.default_rng(3)
    disp = np.cumsum(np.full(n, 4.0)) + rng.normal(0, 0.5, n)
    disp[1500:] -= 3000.0  # a transducer reset at record 1501
    normal = np.r_[np.full(100, -2.0), np.full(n - 100, 4000.0)]
    channels, notes = _notes(
        tmp_path,
        [
            ("Time", "", np.full(n, 10000.0)),
            ("lp_disp", "bits", disp),
            ("nor_stress", "MPa", normal),
        ],
    )
    assert [c["name"] for c in channels] == ["Time", "lp_disp", "nor_stress"]
    assert channels[0]["constant"] and channels[0]["min"] == channels[0]["max"] == 10000
    assert channels[2]["min"] == -2 and channels[2]["max"] == 4000
    assert channels[2]["monotonic"] == "nondecreasing"
    text = "\n".join(notes)
    assert (
        "channel 1 'Time' is constant (10000): a sample period in 1e-4 s? time would be its "
        "running sum"
    ) in text
    assert "channel 2 'lp_disp' is in bits (instrument units)" in text
    assert "channel 3 'nor_stress' is <= 0 on 100 row(s): records 1-100" in text
    assert "channel 2 'lp_disp' jumps at 1 row(s) (records 1501" in text


def test_survey_of_time_sampling_and_order(tmp_path):
    t = np.r_[np.arange(0, 100, 1.0), 100 + np.arange(1, 501) * 0.01]
    t = np.r_[t[:300], t[299], t[300:]]  # a repeated time at row 301
    n = t.size
    _, notes = _notes(tmp_path, [("Time", "s", t), ("lp_disp", "um", np.linspace(0, 1, n))])
    text = "\n".join(notes)
    assert "channel 1 'Time': 1 row(s) where time repeats the time of the row before: " in text
    assert "records 301" in text
    assert "the sampling interval changes 1 time(s): 1 s from row 1, 0.01 s from row 101" in text
    assert "jumps" not in text  # a change of rate is not a jump


def test_a_raw_table_built_by_hand_becomes_a_record():
    # what a reduction recipe does: channels by name and unit -> a checked record
    from calib.io.raw import RawChannel, RawTable
    from calib.io.records import record_from_raw

    t = np.r_[T[:50], T[49], T[50:]]  # one repeated time stamp, at record 51
    n = t.size
    channels = (
        RawChannel(1, "Time", "s", t),
        RawChannel(2, "LP_Disp", "um", np.arange(n) * 2.0),
        RawChannel(3, "mu", "", np.full(n, 0.6)),
    )
    table = RawTable("run", "0" * 64, "reduced", channels, np.arange(1, n + 1), "record")
    d = record_from_raw(table)
    assert d.n_rows == n - 1 and d.info.format == "reduced"
    np.testing.assert_array_equal(d.t, T)
    np.testing.assert_array_equal(d.load_point_displacement, np.delete(np.arange(n) * 2e-6, 50))
    assert any("record(s) 51" in w and "repeated" in w for w in d.warnings)
    assert d.sources["load_point_displacement"].column == "LP_Disp"
