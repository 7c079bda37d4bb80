"""Loaders: the three formats, units, tolerated quirks, and every error with line and column."""

from __future__ import annotations

import hashlib

import numpy as np
import pytest

from calib.errors import DataError
from calib.io import StopStartTable, Trace, VcTable, load_file

VC = """\
# lubricant = hexadecane
# load = 100 +- 5 mN
# beta = 6e4 N*s/m
# theta_M = 1.0
# temperature = 17 degC
# measured on the 2024 rig
k [kN/m], Vc [um/s], Vc_err [nm/s], direction
1.0, 0.5, 20, up
2.5, 0.3, 15, Down
"""

STOP_START = """\
# k = 3.5 kN/m
# V = 0.2 um/s
stop_time [s], spike [mN], spike_err [uN]
1, 0.5, 20
10, 1.5, 30
"""

TRACE = """\
# k = 3.5 kN/m
t [ms], F [uN], V [um/s]
0, 1.5, 0
1, 2.5, 0.4
2.5, -0.5, 0.4
"""


def write(tmp_path, text: str | bytes, name: str = "f.csv"):
    path = tmp_path / name
    if isinstance(text, bytes):
        path.write_bytes(text)
    else:
        path.write_bytes(text.encode("utf-8"))
    return path


def problems_of(tmp_path, text) -> list[str]:
    with pytest.raises(DataError) as exc:
        load_file(write(tmp_path, text))
    return exc.value.problems


# -- the three kinds ------------------------------------------------------------------------


def test_vc_table_values_in_si_and_metadata(tmp_path):
    path = write(tmp_path, VC)
    d = load_file(path)
    assert isinstance(d, VcTable)
    assert d.kind == "vc_table" and d.n_rows == 2
    np.testing.assert_allclose(d.k, [1000.0, 2500.0], rtol=1e-15)
    np.testing.assert_allclose(d.Vc, [5e-7, 3e-7], rtol=1e-15)
    np.testing.assert_allclose(d.Vc_err, [2e-8, 1.5e-8], rtol=1e-15)
    assert d.direction.tolist() == ["up", "down"]
    load = d.header["load"]
    assert (load.value, load.error, load.raw, load.unit, load.line) == pytest.approx(
        (0.1, 0.005, "100 +- 5 mN", "N", 2)
    )
    assert d.header["temperature"].value == pytest.approx(290.15)
    assert d.header["theta_M"].unit == ""
    assert d.header["lubricant"].value == "hexadecane" and d.header["lubricant"].unit is None
    assert d.info.comments == ("measured on the 2024 rig",)
    assert dict(d.info.columns) == {"k": "kN/m", "Vc": "um/s", "Vc_err": "nm/s", "direction": ""}
    assert d.sha256 == hashlib.sha256(path.read_bytes()).hexdigest()
    assert d.warnings == ()


def test_stop_start_k_and_v_from_header_are_per_row(tmp_path):
    d = load_file(write(tmp_path, STOP_START))
    assert isinstance(d, StopStartTable)
    np.testing.assert_allclose(d.stop_time, [1.0, 10.0])
    np.testing.assert_allclose(d.spike, [5e-4, 1.5e-3], rtol=1e-15)
    np.testing.assert_allclose(d.spike_err, [2e-5, 3e-5], rtol=1e-15)
    np.testing.assert_allclose(d.k, [3500.0, 3500.0])
    np.testing.assert_allclose(d.V, [2e-7, 2e-7], rtol=1e-15)


def test_stop_start_k_and_v_as_columns(tmp_path):
    text = "stop_time [s], spike [N], k [N/m], V [m/s]\n1, 0, 100, 1e-6\n2, 0.1, 200, 2e-6\n"
    d = load_file(write(tmp_path, text))
    assert d.k.tolist() == [100.0, 200.0] and d.V.tolist() == [1e-6, 2e-6]
    assert d.spike_err is None


def test_trace(tmp_path):
    d = load_file(write(tmp_path, TRACE))
    assert isinstance(d, Trace)
    np.testing.assert_allclose(d.t, [0.0, 1e-3, 2.5e-3], rtol=1e-15)
    np.testing.assert_allclose(d.F, [1.5e-6, 2.5e-6, -0.5e-6], rtol=1e-15)
    np.testing.assert_allclose(d.V, [0.0, 4e-7, 4e-7], rtol=1e-15)
    assert d.k == 3500.0


def test_explicit_kind_wins(tmp_path):
    # a V column alone would not say "trace"; the header does
    text = "# kind = trace\n# k = 1 N/m\nt [s], F [N], V [m/s]\n0, 1, 1\n1, 1, 1\n"
    assert load_file(write(tmp_path, text)).kind == "trace"


def test_several_series_in_one_vc_table(tmp_path):
    text = "k [N/m],Vc [m/s],lubricant,temperature [degC]\n1,1,OMCTS,20\n2,2,hexadecane,25\n"
    d = load_file(write(tmp_path, text))
    assert d.lubricant.tolist() == ["OMCTS", "hexadecane"]
    np.testing.assert_allclose(d.temperature, [293.15, 298.15])
    assert d.direction.tolist() == ["up", "up"]  # default when there is no direction column


@pytest.mark.parametrize("loader_text", [VC, STOP_START, TRACE])
def test_arrays_are_read_only(tmp_path, loader_text):
    d = load_file(write(tmp_path, loader_text))
    for name, arr in d.arrays().items():
        assert not arr.flags.writeable, name
        with pytest.raises(ValueError):
            arr[0] = arr[1]
    with pytest.raises(AttributeError):
        d.k = None  # frozen dataclass


def test_column_without_unit_is_si_with_a_warning(tmp_path):
    d = load_file(write(tmp_path, "k, Vc [m/s]\n3, 1e-6\n"))
    assert d.k.tolist() == [3.0]
    assert any("column 1 'k' has no unit; taken as SI (N/m)" in w for w in d.warnings)


def test_header_value_without_unit_warns(tmp_path):
    d = load_file(write(tmp_path, "# load = 0.1\nk [N/m], Vc [m/s]\n3, 1e-6\n"))
    assert d.header["load"].value == 0.1
    assert any("header 'load'" in w and "taken as SI (N)" in w for w in d.warnings)


def test_unknown_header_key_is_text_and_unknown_column_ignored(tmp_path):
    d = load_file(write(tmp_path, "# operator = A. N. Other\nk [N/m], Vc [m/s], note\n3, 1, x\n"))
    assert d.header["operator"].value == "A. N. Other"
    assert any("column 3 'note' is not a column calib knows" in w for w in d.warnings)


# -- tolerated quirks -----------------------------------------------------------------------


@pytest.mark.parametrize(
    "transform",
    [
        pytest.param(lambda s: s.replace("\n", "\r\n").encode(), id="crlf"),
        pytest.param(lambda s: b"\xef\xbb\xbf" + s.encode(), id="bom"),
        pytest.param(lambda s: ("\ufeff" + s).replace("\n", "\r\n").encode(), id="bom+crlf"),
        pytest.param(lambda s: s.replace(", ", ";").encode(), id="semicolon"),
        pytest.param(lambda s: s.replace(", ", "\t").encode(), id="tab"),
        pytest.param(lambda s: s.replace(", ", "  ,\t ").encode(), id="whitespace"),
        pytest.param(lambda s: ("\n\n" + s + "\n\n  \n").encode(), id="blank-lines"),
        pytest.param(lambda s: s.replace("1.0, 0.5", "1.0,0.5").encode(), id="mixed-spacing"),
    ],
)
def test_tolerated_quirks_read_the_same_values(tmp_path, transform):
    reference = load_file(write(tmp_path, VC, "ref.csv"))
    d = load_file(write(tmp_path, transform(VC)))
    for name, arr in reference.arrays().items():
        np.testing.assert_array_equal(getattr(d, name), arr)
    assert d.header["load"].value == reference.header["load"].value


def test_semicolon_file_with_decimal_points(tmp_path):
    d = load_file(write(tmp_path, "k [kN/m];Vc [um/s]\n1.5;0.25\n"))
    assert d.info.delimiter == ";"
    assert d.k.tolist() == [1500.0] and d.Vc.tolist() == pytest.approx([2.5e-7])


def test_comment_lines_among_rows_are_skipped_with_a_warning(tmp_path):
    d = load_file(write(tmp_path, "k [N/m], Vc [m/s]\n1, 1\n# pause\n2, 2\n"))
    assert d.k.tolist() == [1.0, 2.0]
    assert any("comment line" in w for w in d.warnings)


def test_plus_minus_spellings(tmp_path):
    for pm in ("+-", "±", "+/-"):
        d = load_file(write(tmp_path, f"# load = 100 {pm} 5 mN\nk [N/m], Vc [m/s]\n3, 1\n"))
        assert (d.header["load"].value, d.header["load"].error) == pytest.approx((0.1, 0.005))


# -- errors: each names the line and the column ---------------------------------------------


@pytest.mark.parametrize(
    ("text", "match"),
    [
        pytest.param(b"", r"empty file \(0 bytes\)", id="empty"),
        pytest.param("  \n\n", "empty file", id="whitespace-only"),
        pytest.param("# load = 1 N\n", "no column line", id="header-only-no-columns"),
        pytest.param("k [N/m], Vc [m/s]\n", "header only: no data rows", id="no-rows"),
        pytest.param(
            b"k,Vc\n\xff\xfe\x00\x01",
            r"line 2: not text \(byte 0x00 at offset 7.*binary",
            id="binary",
        ),
        pytest.param(b"k,Vc\n1,\x002\n", r"line 2: not text \(byte 0x00.*binary", id="nul"),
        pytest.param("k [N/m]\n1\n", "missing required column 'Vc'", id="missing-col"),
        pytest.param("k [N/m], Vc [furlong]\n1, 1\n", "column 2 'Vc .furlong.'", id="unit"),
        pytest.param("k [N/m], Vc [m/s/]\n1, 1\n", "line 1, column 2", id="malformed-unit"),
        pytest.param("k [N], Vc [m/s]\n1, 1\n", "not a unit of stiffness", id="wrong-dim"),
        pytest.param("k [N/m], Vc [m/s]\n1, abc\n", r"line 2, column 2 .*'abc' is not a number"),
        pytest.param("k [N/m], Vc [m/s]\n1, \n", r"line 2, column 2 'Vc \[m/s\]': empty cell"),
        pytest.param("k [N/m], Vc [m/s]\n1, nan\n", r"line 2, column 2 .*not a finite number"),
        pytest.param("k [N/m], Vc [m/s]\ninf, 1\n", r"line 2, column 1 .*not a finite number"),
        pytest.param("k [N/m], Vc [m/s]\n1e999, 1\n", r"line 2, column 1 .*too large"),
        pytest.param("k [N/m], Vc [m/s]\n-1, 1\n", r"line 2, column 1 .*k must be > 0, got -1"),
        pytest.param("k [N/m], Vc [m/s]\n1, 0\n", r"line 2, column 2 .*Vc must be > 0"),
        pytest.param(
            "k [N/m],Vc [m/s],Vc_err [m/s]\n1,1,0\n", r"line 2, column 3 .*error must be > 0"
        ),
        pytest.param(
            "stop_time [s], spike [N]\n0, 1\n",
            r"line 1.*missing 'k'|line 2, column 1 .*stop_time must be > 0",
            id="stop-time",
        ),
        pytest.param(
            "# k = 1 N/m\n# V = 1 m/s\nstop_time [s], spike [N], spike_err [N]\n1, -1, 0\n",
            r"line 4, column 3 .*an error must be > 0",
        ),
        pytest.param(
            "# load = 1 N\n# load = 2 N\nk,Vc\n1,1\n", "line 2: header 'load' is given twice"
        ),
        pytest.param(
            "k [N/m], k [kN/m], Vc [m/s]\n1,1,1\n", "column 1 .* and column 2 .* both 'k'"
        ),
        pytest.param("# k = 1 N/m\nt [s], F [N], V [m/s]\n0,1,1\n0,1,1\n", "line 4.*must increase"),
        pytest.param("# load = heavy\nk,Vc\n1,1\n", "line 1: header 'load': cannot read 'heavy'"),
        pytest.param("# load = 1 m\nk,Vc\n1,1\n", "line 1: header 'load'.*not a unit of force"),
        pytest.param("# load = -1 N\nk,Vc\n1,1\n", "line 1: header 'load' must be > 0"),
        pytest.param("# load = 1 +- 0 N\nk,Vc\n1,1\n", "error that is not > 0"),
        pytest.param("k [N/m], Vc [m/s]\n1, 1, 1\n", "line 2: 3 cells, expected 2"),
        pytest.param("k [N/m], Vc [m/s]\n1\n", "line 2: 1 cells, expected 2"),
        pytest.param("k,Vc,direction\n1,1,sideways\n", "line 2, column 3 .*unknown direction"),
        pytest.param("# kind = table\nk,Vc\n1,1\n", "unknown kind 'table'"),
        pytest.param("a [s], b [N]\n1,1\n", "cannot tell what kind of file"),
        pytest.param("t [s], F [N], V [m/s]\n0,1,1\n", "missing header 'k'"),
        pytest.param("# V = 1 m/s\nstop_time [s], spike [N]\n1,1\n", "missing 'k'"),
        pytest.param(
            "# k = 1 N/m\n# V = 1 m/s\nstop_time [s], spike [N], k [N/m]\n1,1,1\n",
            "'k' is given both in the header",
        ),
        pytest.param("k [N/m], Vc [m/s]\n1,1\r2,2\n", "carriage return without line feed"),
        pytest.param("k [N/m], [m/s]\n1,1\n", "column 2: the column has no name"),
        pytest.param("k [N/m, Vc [m/s]\n1,1\n", "column 1 'k .N/m': cannot read"),
        pytest.param("# k = 1 N/m\nt [s], F [N], V [m/s]\n0,1,-1\n1,1,1\n", "V must be >= 0"),
    ],
)
def test_bad_files_raise_dataerror_naming_the_fault(tmp_path, text, match):
    problems = problems_of(tmp_path, text)
    assert any(__import__("re").search(match, p) for p in problems), problems


def test_every_problem_is_listed_at_once(tmp_path):
    text = "# load = heavy\nk [kN/m], Vc [um/s]\n1, -1\nx, 2\n3, 3, 3\n"
    problems = problems_of(tmp_path, text)
    assert len(problems) == 4, problems
    assert problems[0].startswith("line 1:")
    joined = "\n".join(problems)
    for where in ("line 3, column 2", "line 4, column 1", "line 5: 3 cells"):
        assert where in joined


def test_problems_are_capped(tmp_path):
    rows = "".join(f"{i}, -1\n" for i in range(1, 101))
    problems = problems_of(tmp_path, "k [N/m], Vc [m/s]\n" + rows)
    assert len(problems) == 21
    assert problems[-1] == "... and 80 more"


def test_dataerror_message_names_the_path(tmp_path):
    path = write(tmp_path, "k [N/m], Vc [m/s]\n1, x\n")
    with pytest.raises(DataError, match=r"f\.csv: cannot be read:\n  - line 2, column 2"):
        load_file(path)


def test_missing_file_and_directory(tmp_path):
    with pytest.raises(DataError, match="no such file"):
        load_file(tmp_path / "nope.csv")
    with pytest.raises(DataError, match="is a directory"):
        load_file(tmp_path)


def test_formula_like_cells_are_never_evaluated(tmp_path):
    problems = problems_of(tmp_path, "k [N/m], Vc [m/s]\n__import__('os'), 1\n2*3, 1\n")
    assert len(problems) == 2 and all("is not a number" in p for p in problems)


@pytest.mark.parametrize("unit", ["10**10**10", "m**9999", "2**2**2**2**2*N/m", "m" * 50])
def test_unit_expressions_that_pint_would_evaluate_are_rejected(tmp_path, unit):
    problems = problems_of(tmp_path, f"# load = 1 {unit}\nk [{unit}], Vc [m/s]\n1, 1\n")
    assert any(p.startswith("line 1: header 'load'") for p in problems), problems
    assert any("line 2, column 1" in p and "unit" in p for p in problems), problems


def test_value_too_large_for_si_is_an_error(tmp_path):
    problems = problems_of(tmp_path, "k [kN/m], Vc [m/s]\n1e307, 1\n")
    assert problems == ["line 2, column 1 'k [kN/m]': 1e+307 kN/m is too large to hold in SI units"]


def test_time_order_message_uses_the_file_unit(tmp_path):
    problems = problems_of(tmp_path, "# k = 1 N/m\nt [ms], F [N], V [m/s]\n0,1,1\n2,1,1\n1,1,1\n")
    assert problems == [
        "line 5, column 1 't [ms]': time must increase, got 1 ms after 2 ms on line 4"
    ]


@pytest.mark.parametrize("word", ["TRUE", "true", "False"])
def test_boolean_words_are_not_numbers(tmp_path, word):
    # pandas alone would read a column of only True/False as 1.0/0.0
    problems = problems_of(tmp_path, f"k [N/m], Vc [m/s]\n1, {word}\n")
    assert problems == [f"line 2, column 2 'Vc [m/s]': '{word}' is not a number"]


@pytest.mark.parametrize("text", [VC, STOP_START, TRACE], ids=["vc", "stop_start", "trace"])
def test_fast_and_line_by_line_readers_agree(tmp_path, monkeypatch, text):
    from calib.io.readers import text as engine

    fast = load_file(write(tmp_path, text))
    monkeypatch.setattr(engine.TextReader, "_parse_block", lambda self, *a, **k: None)
    slow = load_file(write(tmp_path, text))
    assert fast.info == slow.info
    for name, arr in fast.arrays().items():
        np.testing.assert_array_equal(getattr(slow, name), arr)
        assert getattr(slow, name).dtype == arr.dtype


def test_boolean_words_in_a_column_of_zeros_and_ones(tmp_path):
    text = "# k = 1 N/m\nt [s], F [N], V [um/s]\n0, 1, 0\n1, 0, tRuE\n2, 1, 1\n"
    problems = problems_of(tmp_path, text)
    assert problems == ["line 4, column 3 'V [um/s]': 'tRuE' is not a number"]
    d = load_file(write(tmp_path, text.replace("tRuE", "1")))
    assert d.V.tolist() == [0.0, 1e-6, 1e-6]


# -- input friction (issue 14, section 3) ---------------------------------------------------


def test_units_in_parentheses_and_space_separated_columns(tmp_path):
    d = load_file(write(tmp_path, "k (mN/um)  Vc (nm/s)\n1  300\n2  250\n"))
    np.testing.assert_allclose(d.k, [1000.0, 2000.0], rtol=1e-15)
    np.testing.assert_allclose(d.Vc, [3e-7, 2.5e-7], rtol=1e-15)
    assert d.info.delimiter == "whitespace"
    d = load_file(write(tmp_path, "k (kN/m), Vc (um/s)\n1, 0.3\n"))
    assert d.k.tolist() == [1000.0]


def test_header_with_a_colon(tmp_path):
    d = load_file(write(tmp_path, "# load: 100 mN\n# Note: a comment\nk [N/m], Vc [m/s]\n1, 1\n"))
    assert d.header["load"].value == pytest.approx(0.1) and d.header["load"].unit == "N"
    assert d.info.comments == ("Note: a comment",)
    assert "Note" not in d.header


def test_unknown_column_suggests_the_known_one(tmp_path):
    d = load_file(write(tmp_path, "k [N/m], Vc [nm/s], dVc [nm/s]\n700, 400, 20\n"))
    assert d.Vc_err is None
    assert any(
        "column 3 'dVc [nm/s]' is not a column calib knows; ignored (did you mean Vc_err?" in w
        and "--columns Vc_err=dVc" in w
        for w in d.warnings
    )


def test_relative_error_column(tmp_path):
    d = load_file(write(tmp_path, "k [N/m], Vc [um/s], Vc_err [%]\n700, 0.4, 5\n3500, 0.3, 2\n"))
    np.testing.assert_allclose(d.Vc_err, [0.05 * 4e-7, 0.02 * 3e-7], rtol=1e-14)
    assert "relative" in d.info.column_sources["Vc_err"].note


def test_unknown_header_kept_as_text_says_so_and_degrees_celsius_convert(tmp_path):
    d = load_file(write(tmp_path, "# T = 17 °C\n# temperature = 17 °C\nk [N/m], Vc [m/s]\n1, 1\n"))
    assert d.header["T"].is_text and d.header["T"].value == "17 °C"
    assert d.header["temperature"].value == pytest.approx(290.15)
    (warning,) = [w for w in d.warnings if "'T'" in w]
    assert "kept as text" in warning and "did you mean 'temperature'?" in warning
    # provenance keys calib writes are not warned about
    d = load_file(write(tmp_path, "# seed = 3\n# model = II\nk [N/m], Vc [m/s]\n1, 1\n"))
    assert d.warnings == ()


def test_decimal_comma_is_reported_once_with_every_other_problem(tmp_path):
    text = "k [kN/m];Vc [um/s];Vc_err [um/s]\n1;0,30;0,01\n2;0,25;0,01\nx;0,2;-1\n"
    problems = problems_of(tmp_path, text)
    decimal = [p for p in problems if "decimal" in p]
    assert decimal == [
        "line 2, column 2 'Vc [um/s]': '0,30' has a decimal comma: the decimal mark must be "
        "'.' (5 cells like this in the file; write '0.30')"
    ]
    assert "line 4, column 1 'k [kN/m]': 'x' is not a number" in problems
    assert any(p.startswith("line 4, column 3") for p in problems)
    assert len(problems) == 3


def test_direction_default_is_said_to_be_a_default(tmp_path):
    d = load_file(write(tmp_path, "k [N/m], Vc [m/s]\n1, 1\n2, 1\n"))
    source = d.info.column_sources["direction"]
    assert source.how == "default" and "no direction column" in source.note


def test_kind_message_says_how_to_write_columns(tmp_path):
    (problem,) = problems_of(tmp_path, "stiffness [kN/m], speed [um/s]\n1, 0.3\n")
    assert "write each column as 'name [unit]' or 'name (unit)'" in problem
    assert "'stiffness' -> k?" in problem and "--columns" in problem


# -- stop-start spikes and V_c brackets (issue 13) -------------------------------------------


def test_negative_spikes_are_measurements(tmp_path):
    text = "# k = 1 N/m\n# V = 1 m/s\nstop_time [s], spike [mN], spike_err [mN]\n"
    d = load_file(write(tmp_path, text + "1, -0.12, 0.2\n2, 0.5, 0.2\n"))
    assert d.spike.tolist() == pytest.approx([-1.2e-4, 5e-4])
    assert d.warnings == ()  # within 3 spike_err of 0
    d = load_file(write(tmp_path, text + "1, -0.7, 0.2\n2, 0.5, 0.2\n"))
    (warning,) = d.warnings
    assert "1 spike(s) more than 3 spike_err below 0 (line 4)" in warning
    # without spike_err there is no noise to judge by: any negative spike is warned about
    d = load_file(
        write(tmp_path, "# k = 1 N/m\n# V = 1 m/s\nstop_time [s], spike [mN]\n1, -0.01\n")
    )
    assert any("below 0" in w for w in d.warnings)


def test_vc_bracket_columns(tmp_path):
    text = "k [N/m], Vc_lo [um/s], Vc_hi [um/s], Vc [um/s]\n3500, 0.36, 0.40, 0.38\n"
    d = load_file(write(tmp_path, text))
    assert d.censored
    assert (d.Vc_lo[0], d.Vc_hi[0], d.Vc[0]) == pytest.approx((3.6e-7, 4e-7, 3.8e-7))
    # without Vc: the midpoint, and the uniform error over the bracket
    d = load_file(write(tmp_path, "k [N/m], Vc_lo [um/s], Vc_hi [um/s]\n3500, 0.36, 0.40\n"))
    assert d.Vc[0] == pytest.approx(3.8e-7) and d.Vc_err[0] == pytest.approx(4e-8 / 12**0.5)
    assert d.info.column_sources["Vc"].how == "derived"
    assert load_file(write(tmp_path, "k [N/m], Vc [m/s]\n1, 1\n")).Vc_lo is None


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("k [N/m], Vc_lo [um/s], Vc_hi [um/s]\n1, 0.4, 0.4\n", "line 2.*Vc_lo < Vc_hi"),
        (
            "k [N/m], Vc_lo [um/s], Vc_hi [um/s], Vc [um/s]\n1, 0.3, 0.4, 0.41\n",
            r"line 2.*Vc = 0.41 um/s lies outside its bracket \(0.3 um/s, 0.4 um/s\]",
        ),
        ("k [N/m], Vc [um/s], Vc_lo [um/s]\n1, 0.4, 0.3\n", "needs both Vc_lo and Vc_hi"),
        ("k [N/m], Vc_lo [um/s], Vc_hi [um/s]\n1, -0.1, 0.4\n", "Vc_lo must be >= 0"),
    ],
)
def test_vc_bracket_errors(tmp_path, text, match):
    problems = problems_of(tmp_path, text)
    assert any(__import__("re").search(match, p) for p in problems), problems
