"""Reduction recipes (calib.io.reduce): a raw xlook file in ADC bits, reduced by a TOML
recipe and by the equivalent xlook script, checked against numbers computed here with
numpy from the raw values; xlook's command semantics one by one on small tables; the
messages for bad recipes.

The raw file is built byte by byte with ``struct`` from the layout in the project notes
(big-endian: 20-byte title, int32 nrec, nchan, swp, float32 dtime, 32 channel headers of
84 bytes, then float32 data channel by channel), without calib's reader code. It holds
what a lab's raw run holds: a constant sample-period channel (1000 x 1e-4 s), ADC bits
for displacement and loads, rows before contact with a normal stress of a bit or two
around 0, a velocity step, and a transducer reset (a jump of -5000 bits with three
garbage rows before it).
"""

from __future__ import annotations

import hashlib
import json
import struct
from dataclasses import replace

import numpy as np
import pytest

from calib.errors import DataError, InputError
from calib.io import FrictionRecord, load_file
from calib.io.raw import read_raw
from calib.io.reduce import load_recipe, parse_recipe, reduce_table

N = 1200
CONTACT = 60  # first row with the normal load on
STEP = 600  # 1 -> 10 um/s
RESET = (800, 803)  # the last good row, garbage in 801..802, the reset at 803
DISP_UM = 0.076472  # um per bit
TAU_MPA = 1.597778959e-3
SN_MPA = 3.31712805707e-3
K_EC = 0.1  # MPa/um


def xlook_bytes(channels, *, slots=32, title="p9999raw"):
    """An xlook file: ``channels`` are (name, units, values)."""
    n = max(len(c[2]) for c in channels)
    out = bytearray(title.encode("ascii").ljust(20, b"\0"))
    out += struct.pack(">iiif", n, len(channels), 1, 0.0)
    for s in range(slots):
        if s < len(channels):
            name, units, values = channels[s]
            gain, comment, nelem = 1.0, "raw", len(values)
        else:
            name, units, gain, comment, nelem = "no_val", "", 0.0, "", 0
        out += name.encode("ascii").ljust(13, b"\0") + units.encode("ascii").ljust(13, b"\0")
        out += struct.pack(">f", gain) + comment.encode("ascii").ljust(50, b"\0")
        out += struct.pack(">i", nelem)
    for c in channels:
        out += struct.pack(f">{len(c[2])}f", *c[2])
    return bytes(out)


def raw_run():
    """(channels in bits, the true displacement in um) of the synthetic raw run."""
    rng = np.random.default_rng(20)
    rows = np.arange(N)
    period = np.full(N, 1000.0)
    v = np.where(rows < STEP, 1.0, 10.0) * (rows >= CONTACT)  # um/s
    true_disp = np.concatenate([[0.0], np.cumsum(v[1:] * 0.1)])
    bits_disp = np.round(true_disp / DISP_UM)
    bits_disp[RESET[1] :] -= 5000  # the reset
    bits_disp[RESET[0] + 1 : RESET[1]] += [-300, 120]
    sn = np.where(rows < CONTACT, 0.0, 20.0)
    bits_sn = np.round(sn / SN_MPA) + np.where(rows < CONTACT, rng.integers(-1, 2, N), 0)
    mu = 0.6 + 0.004 * np.tanh((rows - STEP) / 15.0) + 0.002 * rng.standard_normal(N)
    bits_tau = np.round(mu * sn / TAU_MPA)
    bits_h = np.round(np.linspace(4000, 3500, N))
    channels = [
        ("Samp_period", "bit", period),
        ("Vert_disp", "bit", bits_disp),
        ("Vert_load", "bit", bits_tau),
        ("Hor_disp", "bit", bits_h),
        ("Hor_load", "bit", bits_sn),
    ]
    return channels, true_disp


XLOOK_SCRIPT = """\
begin
com_file
read p9999raw
# LabView stores the sample period in column 1: move it to 5
math 1 * 1 = 6 Samp_period msec
math 2 * 1 = 1 Vert_disp bit
math 3 * 1 = 2 Vert_load bit
math 4 * 1 = 3 Hor_disp bit
math 5 * 1 = 4 Hor_load bit
math 6 / 10000 = 5 Samp_period sec
summation 5 5 Time sec
r_col 6
math 1 * 0.076472 = 1 LP_disp micron
math 2 * 1.597778959e-3 = 2 Shear_stress MPa
math 3 * 0.11017176 = 3 nor_disp micron
math 4 * 3.31712805707e-3 = 4 Nor_stress MPa
offset_int 1 800 803 y
ec 1 2 6 0 -1 0.1 ec_disp mic
zero 1,60
r_row 0 59
math 2 / 4 : 7 mu .
plotall 6 7
qi 1 7 9 500 540 700 545 0 1e-3 0.1 0 1.6e-3 1 10 0.6 0.006 0.005 10 1 -1
end
fit results that xlook printed, not commands
"""

TOML_RECIPE = """\
# the same reduction as XLOOK_SCRIPT, in calib's recipe format
[[step]]
op = "scale"
column = "Samp_period"
by = "1e-4 s"
name = "Time"

[[step]]
op = "running_sum"
column = "Time"
out = "Time"

[[step]]
op = "scale"
column = "#2"
by = "0.076472 um"
name = "LP_disp"

[[step]]
op = "scale"
column = "Vert_load"
by = "1.597778959e-3 MPa"
name = "Shear_stress"

[[step]]
op = "scale"
column = "Hor_disp"
by = "0.11017176 um"
name = "nor_disp"

[[step]]
op = "scale"
column = "Hor_load"
by = "3.31712805707e-3 MPa"
name = "Nor_stress"

[[step]]
op = "remove_offset"
column = "LP_disp"
rows = [800, 803]

[[step]]
op = "elastic_correction"
disp = "LP_disp"
shear = "Shear_stress"
out = "ec_disp"
stiffness = "0.1 MPa/um"

[[step]]
op = "zero"
column = "LP_disp"
row = 60

[[step]]
op = "delete_rows"
rows = [0, 59]

[[step]]
op = "math"
out = "mu"
expr = "Shear_stress / Nor_stress"
"""


def expected_columns(channels):
    """The reduction of the raw channels, computed step by step with numpy."""
    period, bits_disp, bits_tau, bits_h, bits_sn = (
        np.asarray(c[2], dtype=np.float32).astype(float) for c in channels
    )
    t = np.cumsum(period / 10000)
    disp = bits_disp * DISP_UM
    jump = disp[RESET[1]] - disp[RESET[0]]
    disp[RESET[0] : RESET[1]] = disp[RESET[0]]
    disp[RESET[1] :] -= jump
    tau = bits_tau * TAU_MPA
    ec = disp - (tau - tau[0]) / K_EC
    disp = disp - disp[CONTACT]
    sn = bits_sn * SN_MPA
    keep = slice(CONTACT, None)
    return {
        "Time": t[keep],
        "LP_disp": disp[keep],
        "Shear_stress": tau[keep],
        "nor_disp": (bits_h * 0.11017176)[keep],
        "Nor_stress": sn[keep],
        "ec_disp": ec[keep],
        "mu": tau[keep] / sn[keep],
    }


@pytest.fixture
def run_files(tmp_path):
    channels, truth = raw_run()
    raw = tmp_path / "p9999raw"
    raw.write_bytes(xlook_bytes(channels))
    script = tmp_path / "p9999_r"
    script.write_text(XLOOK_SCRIPT)
    toml = tmp_path / "p9999.toml"
    toml.write_text(TOML_RECIPE)
    return raw, script, toml, channels, truth


@pytest.mark.parametrize("which", ["toml", "xlook"])
def test_both_recipes_reduce_the_raw_file_to_the_numpy_columns(run_files, which):
    raw, script, toml, channels, _ = run_files
    table = reduce_table(raw, toml if which == "toml" else script)
    got = {c.name: c.values for c in table.columns}
    want = expected_columns(channels)
    assert table.n_rows == N - CONTACT
    assert set(want) <= set(got), sorted(got)
    for name, values in want.items():
        np.testing.assert_allclose(got[name], values, rtol=1e-12, atol=1e-12, err_msg=name)


def test_the_reset_is_removed_and_the_displacement_is_the_true_one(run_files):
    raw, script, _, _, truth = run_files
    disp = {c.name: c.values for c in reduce_table(raw, script).columns}["LP_disp"]
    # offset_int joins row 803 to row 800: the slip in between (3 rows at 10 um/s) is
    # taken out with the jump, as in xlook
    want = truth - truth[CONTACT]
    want[RESET[1] :] -= truth[RESET[1]] - truth[RESET[0]]
    want[RESET[0] : RESET[1]] = want[RESET[0]]
    # within the ADC's quantisation (half a bit at each of the rows differenced)
    assert np.abs(disp - want[CONTACT:]).max() <= 2 * DISP_UM + 1e-9
    # and the jump of the reset (5000 bits = 382 um) is really there in the raw channel
    bits = read_raw(raw).column("#2")
    assert bits[RESET[1]] - bits[RESET[1] - 4] < -4000


def test_the_reduced_record_loads_as_a_friction_record_in_si(run_files):
    raw, script, toml, channels, _ = run_files
    want = expected_columns(channels)
    for recipe in (script, toml):
        record = load_file(raw, reduce=recipe)
        assert isinstance(record, FrictionRecord) and record.n_rows == N - CONTACT
        np.testing.assert_allclose(record.t, want["Time"], rtol=1e-12)
        np.testing.assert_allclose(record.load_point_displacement, want["LP_disp"] * 1e-6)
        np.testing.assert_allclose(record.normal_stress, want["Nor_stress"] * 1e6)
        np.testing.assert_allclose(record.mu, want["mu"], rtol=1e-12)
        assert record.sha256 == hashlib.sha256(raw.read_bytes()).hexdigest()
        header = record.header
        assert header["raw_sha256"].value == record.sha256
        assert header["recipe_sha256"].value == hashlib.sha256(recipe.read_bytes()).hexdigest()
        assert json.loads(header["recipe"].value) == recipe.read_text()
        # each field names the recipe's output column it came from
        assert record.sources["t"].column == "Time"
        assert record.sources["normal_stress"].column == "Nor_stress"
        assert record.info.column_names[record.sources["mu"].position - 1] == "mu"


def test_without_deleting_the_precontact_rows_they_are_left_out_named_in_raw_rows(
    run_files, tmp_path
):
    # the readers' tolerant loading: rows with a normal stress <= 0 (before contact) are
    # left out with a warning, not a refusal, and the warning names the raw file's rows
    raw, _, _, channels, _ = run_files
    text = TOML_RECIPE.replace(
        'op = "delete_rows"\nrows = [0, 59]', 'op = "zero"\ncolumn = "Time"\nrow = 0'
    )
    recipe = tmp_path / "keep.toml"
    recipe.write_text(text)
    record = load_file(raw, reduce=recipe)
    sn = np.asarray(channels[4][2])  # normal-stress bits: 0 -> mu = 0/0, < 0 -> left out
    out = np.flatnonzero(sn <= 0)
    assert out.max() < CONTACT and record.n_rows == N - out.size
    assert record.info.left_out == tuple(out + 1)  # the raw file's records
    warnings = "\n".join(record.warnings)
    assert "output column 'Nor_stress': " in warnings and "normal stress <= 0" in warnings
    assert f"in all, {out.size} row(s) after the recipe are left out: record(s) " in warnings
    assert "column 'mu' is not finite in rows" in warnings and "line(s)" not in warnings
    # pre-contact rows with a normal stress of +1 bit are > 0: kept (delete them in the
    # recipe, as the README's recipe does)
    assert np.sum(record.normal_stress < 1e6) == np.sum((sn > 0) & (np.arange(N) < CONTACT))


# -- xlook's commands, one at a time, on small tables ------------------------------------


X = np.arange(10.0)


def _reduce(tmp_path, script, columns=None):
    columns = columns or [("a", "bit", X), ("b", "bit", 10 * X + 5)]
    raw = tmp_path / "small"
    raw.write_bytes(xlook_bytes(columns))
    recipe = tmp_path / "small_r"
    recipe.write_text("begin\n" + script + "\nend\n")
    table = reduce_table(raw, recipe)
    return {c.name: c.values for c in table.columns}, table


def test_xlook_columns_are_the_header_slots_so_an_unused_slot_keeps_its_number(tmp_path):
    # slot 2 (0-based) is unused: the channel after it is column 4, as xlook reads it
    columns = [("a", "u", X), ("b", "u", 2 * X), ("no_val", "", []), ("d", "u", 3 * X)]
    got, table = _reduce(tmp_path, "math 4 + 1 = 5 e u\nmath 2 * 4 : 6 f u", columns)
    assert [c.name for c in table.columns] == ["a", "b", "d", "e", "f"]
    np.testing.assert_array_equal(got["e"], 3 * X + 1)
    np.testing.assert_array_equal(got["f"], 2 * X * 3 * X)
    assert [c.number for c in read_raw(tmp_path / "small").channels] == [1, 2, 4]
    assert [c.number for c in table.columns] == [1, 2, 4, 5, 6]


def test_offset_int_shifts_from_the_second_row_and_fills_only_with_y(tmp_path):
    x = np.array([0, 1, 2, 50, 60, 10, 11, 12, 13, 14], float)
    got, _ = _reduce(tmp_path, "offset_int 1 2 5 y", [("a", "u", x)])
    np.testing.assert_array_equal(got["a"], [0, 1, 2, 2, 2, 2, 3, 4, 5, 6])
    got, _ = _reduce(tmp_path, "offset_int 1 2 5 n", [("a", "u", x)])
    np.testing.assert_array_equal(got["a"], [0, 1, 2, 50, 60, 2, 3, 4, 5, 6])


def test_summation_keeps_row_0_of_its_output(tmp_path):
    got, _ = _reduce(tmp_path, "summation 1 1 s1 s\nsummation 1 3 s3 s")
    np.testing.assert_array_equal(got["s1"], np.cumsum(X))
    # into a new column: row 0 is the new column's 0, then the running sum from row 1 of
    # the (already summed) column 1
    s1 = np.cumsum(X)
    np.testing.assert_array_equal(got["s3"], np.concatenate([[0.0], np.cumsum(s1[1:])]))


def test_math_int_ranges_include_both_ends_and_minus_1_is_the_last_row(tmp_path):
    got, _ = _reduce(tmp_path, "math_int 1 * 0 = 1 2 4 a u\nmath_int 2 + 1 = 2 7 -1 b u")
    np.testing.assert_array_equal(got["a"], [0, 1, 0, 0, 0, 5, 6, 7, 8, 9])
    np.testing.assert_array_equal(got["b"], np.r_[10 * X[:7] + 5, 10 * X[7:] + 6])


def test_math_with_a_column_compact_tokens_zero_r_row_r_col_and_name(tmp_path):
    script = "\n".join(
        [
            "math 2 / 1 : 3 ratio .",  # column op column
            "math 1*2=4 twice u",  # tokens without spaces, as xlook's sscanf reads them
            "zero 2,3",
            "r_row 0 0",
            "r_row 7 100",  # a last row beyond the end stops at the end
            "r_col 1",
            "name 4 double um",
        ]
    )
    got, table = _reduce(tmp_path, script)
    with np.errstate(divide="ignore"):
        ratio = (10 * X + 5) / X
    kept = slice(1, 8)  # row 0 deleted, then rows 7.. of the 9 left
    np.testing.assert_array_equal(got["ratio"], ratio[kept])
    np.testing.assert_array_equal(got["double"], 2 * X[kept])
    np.testing.assert_array_equal(got["b"], 10 * X[kept] + 5 - 35)
    assert [c.name for c in table.columns] == ["b", "ratio", "double"]
    assert table.columns[2].unit == "um" and "a" not in got


def test_ec_is_the_displacement_less_the_shear_change_over_the_stiffness(tmp_path):
    d = np.array([0, 1, 3, 6, 10, 15], float)
    s = np.array([1, 1.2, 1.5, 1.5, 1.1, 2.0])
    got, _ = _reduce(tmp_path, "ec 1 2 3 1 4 0.5 ecd um", [("d", "um", d), ("s", "MPa", s)])
    want = np.zeros(6)
    for i in range(1, 5):  # xlook's recurrence, written out by hand
        want[i] = d[1] if i == 1 else want[i - 1] + (d[i] - d[i - 1]) - (s[i] - s[i - 1]) / 0.5
    np.testing.assert_allclose(got["ecd"], want, rtol=1e-6)  # float32 input
    np.testing.assert_allclose(got["ecd"][1:5], d[1:5] - (s[1:5] - s[1]) / 0.5, rtol=1e-6)


def test_float32_precision_rounds_as_xlook_does(tmp_path):
    # 20000 periods of 1 s, then 1 ms ones: near t = 2e4 s float32's spacing is 2**-9 s,
    # so xlook's float32 running sum adds 2**-9 s (0.001 rounds up to one spacing) per
    # 1 ms sample; float64 adds 0.001
    period = np.r_[np.full(20000, 10000.0), np.full(50, 10.0)]
    script = "math 1 / 10000 = 1 Time sec\nsummation 1 1 Time sec"
    got64, _ = _reduce(tmp_path, script, [("period", "bit", period)])
    raw = tmp_path / "small"
    table = reduce_table(raw, replace(load_recipe(tmp_path / "small_r"), precision="float32"))
    t32 = table.columns[0].values
    assert t32[19999] == 20000.0 and got64["Time"][19999] == 20000.0
    np.testing.assert_array_equal(np.diff(t32[19999:]), 2.0**-9)
    np.testing.assert_allclose(np.diff(got64["Time"][19999:]), 0.001, rtol=1e-9)
    # the elastic correction accumulates in float32 in xlook's order: the same recurrence
    # written out here in float32 gives the same numbers, bit for bit
    d = np.float32(np.cumsum(np.full(300, 0.37)))
    s = np.float32(3 + np.sin(np.arange(300) / 7.0))
    got, _ = _reduce(tmp_path, "ec 1 2 3 0 -1 0.148 ecd um", [("d", "um", d), ("s", "MPa", s)])
    table = reduce_table(raw, replace(load_recipe(tmp_path / "small_r"), precision="float32"))
    want = [d[0]]
    for i in range(1, 300):
        want.append(
            np.float32(want[-1] + (d[i] - d[i - 1])) - (s[i] - s[i - 1]) / np.float32(0.148)
        )
    np.testing.assert_array_equal(table.columns[2].values, np.array(want, dtype=np.float32))
    assert not np.array_equal(got["ecd"], table.columns[2].values)  # float64 differs


def test_rows_where_a_field_is_not_finite_are_left_out_with_a_note(tmp_path):
    b = np.array([1, 2, 0, 4, 5, 0, 7, 8, 9, 10], float)
    columns = [("Time", "s", X + 1), ("Shear_stress", "MPa", X), ("Nor_stress", "MPa", b)]
    got, table = _reduce(
        tmp_path, "math 3 - 4 = 5 x u\nmath 2 / 3 : 4 mu .\nmath 2 / 5 : 6 junk .", columns
    )
    keep = b != 0  # 0/0 and 2/0: mu is not finite there
    np.testing.assert_array_equal(got["mu"], X[keep] / b[keep])
    # 3 / (4 - 4) in row 3: a column that is not a field, not finite in a row kept
    assert table.n_rows == 8 and "junk" not in got and "x" in got
    notes = "\n".join(table.notes)
    assert "column 'mu' is not finite in rows 2, 5: those rows are left out" in notes
    assert "column 'junk' is not finite in 1 rows: left out" in notes


def test_toml_where_decimate_set_and_rename(tmp_path):
    columns = [("a", "bit", X), ("b", "bit", 10 * X + 5)]
    raw = tmp_path / "small"
    raw.write_bytes(xlook_bytes(columns))
    recipe = tmp_path / "r.toml"
    recipe.write_text(
        "\n".join(
            [
                "[[step]]\nop = 'delete_rows'\nwhere = 'a < 2 + 0.5'",
                "[[step]]\nop = 'set'\ncolumn = 'b'\nrows = [0, 1]\nvalue = -1.5",
                "[[step]]\nop = 'decimate'\nevery = 3",
                "[[step]]\nop = 'rename'\ncolumn = '#1'\nname = 'A'\nunit = 'um'",
                "[[step]]\nop = 'math'\nout = 'c'\nexpr = '-(A + 1) * 2 / `b` + abs(-A)'",
            ]
        )
    )
    table = reduce_table(raw, recipe)
    got = {c.name: c.values for c in table.columns}
    a = X[3:][::3]
    b = (10 * X + 5)[3:]
    b[:2] = -1.5
    b = b[::3]
    np.testing.assert_array_equal(got["A"], a)
    np.testing.assert_array_equal(got["b"], b)
    np.testing.assert_allclose(got["c"], -(a + 1) * 2 / b + np.abs(-a))


# -- messages --------------------------------------------------------------------------


def test_xlook_script_notes_list_every_line_not_applied_with_its_number(run_files):
    _, script, _, _, _ = run_files
    recipe = load_recipe(script)
    notes = "\n".join(recipe.notes)
    lines = XLOOK_SCRIPT.splitlines()
    for word in ("read p9999raw", "plotall 6 7", "qi 1 7 9"):
        number = next(i for i, line in enumerate(lines, 1) if line.startswith(word))
        assert f"line {number}: '{word}" in notes
    assert f"lines {lines.index('end') + 2}-{len(lines)} not read" in notes
    assert len(recipe.steps) == 17
    # a command that changes columns in xlook is said to, apart from plotting and fitting
    recipe = parse_recipe("begin\nstrain 8 3 7 0 -1 shear_str .\nplotall 8 6\nend\n", "x_r")
    assert (
        "line 2: 'strain 8 3 7 0 -1 shear_str .': not applied (an xlook command that "
        "changes columns" in recipe.notes[0]
    )
    assert "changes columns" not in recipe.notes[1] and "line 3: 'plotall 8 6'" in recipe.notes[1]


def test_a_delimited_text_raw_file_is_reduced_like_the_xlook_file(run_files, tmp_path):
    raw, _, toml, channels, _ = run_files
    text = tmp_path / "raw.txt"
    names = "\t".join(f"{name}({unit})" for name, unit, _ in channels)
    rows = np.column_stack([np.asarray(c[2], dtype=np.float32) for c in channels])
    text.write_text(
        "run p9999, exported\n"
        + names
        + "\n"
        + "\n".join("\t".join(f"{v:.9g}" for v in row) for row in rows)
        + "\n"
    )
    got = {c.name: c.values for c in reduce_table(text, toml).columns}
    want = {c.name: c.values for c in reduce_table(raw, toml).columns}
    assert read_raw(text).format == "delimited" and set(got) == set(want)
    for name in want:
        np.testing.assert_array_equal(got[name], want[name], err_msg=name)


@pytest.mark.parametrize(
    ("text", "where", "words"),
    [
        ("begin\nmath 1 x 2 = 3 a b\n", ":2:8:", "operation 'x'"),
        ("begin\nzero 1\n", ":2:7:", "expected a whole number"),
        ("begin\nmath 1 * 2 ? 3 a b\n", ":2:12:", "'?'"),
        ("begin\noffset_int 1 2 y 4\n", ":2:16:", "offset_int COL ROW1 ROW2"),
    ],
)
def test_bad_xlook_lines_name_line_and_column(text, where, words):
    with pytest.raises(InputError) as err:
        parse_recipe(text, "lab_r")
    assert f"lab_r{where}" in str(err.value) and words in str(err.value)


@pytest.mark.parametrize(
    ("text", "where", "words"),
    [
        ("[[step]]\nop = 'scael'\ncolumn = 'a'\nby = '2 um'\n", ":2:6:", "did you mean 'scale'"),
        ("[[step]]\nop = 'math'\nout = 'x'\nexpr = 'a * (b + '\n", ":4:", "ends too early"),
        ("[[step]]\nop = 'math'\nout = 'x'\nexpr = 'a $ b'\n", ":4:11:", "'$ b'"),
        ("[[step]]\nop = 'zero'\ncolumn = 'a'\nrow = 1\nrwo = 2\n", ":5:1:", "'rwo'"),
        ("[[step]]\nop = 'zero'\n", ":1:1:", "missing column, row"),
        ("[[step]\nop = 'zero'\n", ":1:", "not valid TOML"),
        ("[[step]]\nop = 'math'\nout = 'x'\nexpr = 'sin(a)'\n", ":4:9:", "unknown function"),
    ],
)
def test_bad_toml_recipes_name_line_and_column(text, where, words):
    with pytest.raises(InputError) as err:
        parse_recipe(text, "r.toml")
    assert f"r.toml{where}" in str(err.value), str(err.value)
    assert words in str(err.value)


def test_all_problems_of_a_toml_recipe_are_listed_together():
    text = "[[step]]\nop = 'nope'\n[[step]]\nop = 'zero'\ncolumn = 'a'\n[[step]]\nop = 'ec'\n"
    with pytest.raises(InputError) as err:
        parse_recipe(text, "r.toml")
    message = str(err.value)
    assert "r.toml:2:6:" in message and "r.toml:3:1:" in message and "r.toml:6:1:" in message


def test_a_step_that_cannot_be_applied_names_its_line_and_the_columns(tmp_path):
    raw = tmp_path / "small"
    raw.write_bytes(xlook_bytes([("a", "bit", X)]))
    recipe = tmp_path / "r_r"
    recipe.write_text("begin\nzero 1 20\nmath 4 * 2 = 5 x y\nr_row 3 1\nend\n")
    with pytest.raises(InputError) as err:
        reduce_table(raw, recipe)
    message = str(err.value)
    assert f"{recipe}:2:1: row 20: the table has rows 0..9" in message
    assert f"{recipe}:3:6: no column 4 (the columns now: 1 'a')" in message
    assert f"{recipe}:4:1: rows 3..1" in message


def test_a_file_that_is_neither_format_is_refused():
    with pytest.raises(InputError, match="neither a TOML recipe"):
        parse_recipe("hello world\n", "r.txt")


FIELDS_RECIPE = """\
[fields]
t = "secs"
disp = "lvdt"
mu = "fric"

[[step]]
op = "scale"
column = "#1"
by = "1e-4 s"
name = "secs"

[[step]]
op = "running_sum"
column = "secs"
out = "secs"

[[step]]
op = "scale"
column = 2
by = "0.076472 um"
name = "lvdt"

[[step]]
op = "math"
out = "fric"
expr = "#3 * 1.597778959e-3 / (#5 * 3.31712805707e-3)"

[[step]]
op = "delete_rows"
rows = [0, 59]
"""


def test_fields_say_which_column_is_which_when_the_names_are_not_calibs(run_files, tmp_path):
    raw, _, _, channels, _ = run_files
    recipe = tmp_path / "fields.toml"
    recipe.write_text(FIELDS_RECIPE)
    record = load_file(raw, reduce=recipe)
    want = expected_columns(channels)
    np.testing.assert_allclose(record.t, want["Time"], rtol=1e-12)
    # no reset removed and no zero in this recipe: the scaled bits as they are
    bits = np.asarray(channels[1][2], dtype=np.float32)[CONTACT:].astype(float)
    np.testing.assert_allclose(record.load_point_displacement * 1e6, bits * DISP_UM, rtol=1e-12)
    np.testing.assert_allclose(record.mu, want["mu"], rtol=1e-12)
    # without mu the record is incomplete, and the message says how a recipe names it
    recipe.write_text(FIELDS_RECIPE.replace('mu = "fric"\n', "").replace('"fric"', '"fr"'))
    with pytest.raises(DataError, match=r"(?s)missing the friction coefficient.*\[fields\]"):
        load_file(raw, reduce=recipe)


@pytest.mark.parametrize(
    "expr",
    ["__import__('os').system('true')", "a.__class__", "open('x')", "a ** 2", "a; b", "[a]"],
)
def test_an_expression_is_data_never_code(expr):
    # only columns, numbers, + - * /, parentheses and five functions: anything else is an
    # error of the recipe (a.__class__ is read as a column name, which then does not exist)
    text = f'[[step]]\nop = "math"\nout = "x"\nexpr = "{expr}"\n'
    if expr == "a.__class__":
        recipe = parse_recipe(text, "r.toml")
        assert recipe.steps[0].expr.ref == "a.__class__"
        return
    with pytest.raises(InputError, match=r"r\.toml:4:"):
        parse_recipe(text, "r.toml")


def test_the_recipe_in_data_readme_reads_and_reduces(run_files):
    from pathlib import Path

    readme = (Path(__file__).resolve().parents[2] / "data" / "README.md").read_text()
    block = readme.split("## Reduction recipes", 1)[1].split("```toml\n", 1)[1].split("```")[0]
    recipe = parse_recipe(block, "README.toml")
    assert [type(s).__name__ for s in recipe.steps][:2] == ["Scale", "RunningSum"]
    raw = run_files[0]
    # on the test run (1200 rows): the README's row numbers are beyond its end, and each
    # such step is reported with its line in the recipe ([[step]] 6 and 7)
    steps = [i for i, line in enumerate(block.splitlines(), 1) if line == "[[step]]"]
    from calib.io.reduce import apply_recipe

    with pytest.raises(InputError) as err:
        apply_recipe(read_raw(raw), recipe)
    message = str(err.value)
    assert f"README.toml:{steps[5]}:1: row 18593: the table has rows 0..{N - 1}" in message
    assert f"README.toml:{steps[6]}:1: row 1459: the table has rows 0..{N - 1}" in message


def test_the_encoding_reaches_the_raw_reader_and_rows_with_a_recipe_are_refused(tmp_path):
    # a UTF-8 file read as Latin-1 (as asked): its column 'Länge' is then 'LÃ¤nge', which
    # is the name the recipe uses; detected as UTF-8 it is not found
    text = tmp_path / "raw.txt"
    rows = "".join(f"{i * 0.1:.1f}\t{i * 2.0}\t0.6\n" for i in range(20))
    text.write_bytes(("Time (s)\tLänge (um)\tmu\n" + rows).encode("utf-8"))
    recipe = tmp_path / "r.toml"
    recipe.write_text("[[step]]\nop = 'scale'\ncolumn = 'LÃ¤nge'\nby = '1 um'\nname = 'LP_disp'\n")
    record = load_file(text, reduce=recipe, encoding="latin-1")
    np.testing.assert_allclose(record.load_point_displacement, np.arange(20) * 2e-6)
    with pytest.raises(InputError, match="no column 'LÃ¤nge'"):
        load_file(text, reduce=recipe)
    with pytest.raises(InputError, match="--encoding 'nope'"):
        load_file(text, reduce=recipe, encoding="nope")
    with pytest.raises(InputError, match=r"--rows and a reduction recipe: .*delete_rows"):
        load_file(text, reduce=recipe, encoding="latin-1", rows="2:")


def test_a_text_column_is_not_a_column_and_a_fault_is_refused(tmp_path):
    text = tmp_path / "raw.txt"
    rows = [f"{i * 0.1:.1f}\t{i * 2.0}\t0.6\t{'ok' if i % 2 else 'x'}" for i in range(20)]
    text.write_text("Time (s)\tDispl (um)\tmu\tNote\n" + "\n".join(rows) + "\n")
    recipe = tmp_path / "r.toml"
    recipe.write_text("[[step]]\nop = 'rename'\ncolumn = 'Displ'\nname = 'LP_disp'\n")
    table = reduce_table(text, recipe)
    assert [c.name for c in table.columns] == ["Time", "LP_disp", "mu"]
    assert any(
        "channel 4 'Note' holds text: not a column of the reduction" in n for n in table.notes
    )
    rows[5] = "0.5\t10.0\tjunk\tok"  # a word in a number column: the file's own fault
    text.write_text("Time (s)\tDispl (um)\tmu\tNote\n" + "\n".join(rows) + "\n")
    with pytest.raises(DataError, match="junk"):
        reduce_table(text, recipe)
