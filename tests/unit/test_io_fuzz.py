"""Property-based tests of the loaders: malformed input of every sort raises DataError
and nothing else, and whatever loads holds exactly the values written."""

from __future__ import annotations

import contextlib
import math
import re
import tempfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from calib.errors import DataError, InputError
from calib.io import load_file
from calib.io.formats import COLUMNS, ERROR_COLUMNS
from calib.units import is_relative_unit, unit_factor

SETTINGS = settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])

#: the strict number syntax of the format (what a cell may hold)
NUMBER = re.compile(r"[+-]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?")

UNITS = {
    "stiffness": ["N/m", "kN/m", "mN/um"],
    "velocity": ["m/s", "um/s", "nm/s", "mm/min"],
    "time": ["s", "ms", "min"],
    "force": ["N", "mN", "uN"],
}
KIND_COLUMNS = {
    "vc_table": ["k", "Vc", "Vc_err"],
    "stop_start": ["stop_time", "spike", "spike_err"],
    "trace": ["t", "F", "V"],
}
HEADERS = {"vc_table": "", "stop_start": "# k = 3.5 kN/m\n# V = 1 um/s\n", "trace": "# k = 2 N/m\n"}
RANDOM_UNITS = st.sampled_from(
    [
        "N/m",
        "kN/m",
        "m/s",
        "um/s",
        "s",
        "mN",
        "",
        "1",
        "furlong",
        "m/s/",
        "kN/",
        "2*m",
        "%",
        "N*m",
        "1/s",
        "degC",
        "m**2",
        "(",
        "m)",
        "N/m/m",
        "ms",
        "um",
        "µm/s",
        "h",
    ]
) | st.text(max_size=8)


def _load_bytes(data: bytes):
    """load_file on a temporary file holding ``data``."""
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "fuzz.csv"
        path.write_bytes(data)
        return load_file(path)


@st.composite
def valid_files(draw):
    """A valid file as (kind, header text, column names, units, rows of cell text)."""
    kind = draw(st.sampled_from(list(KIND_COLUMNS)))
    names = KIND_COLUMNS[kind]
    units = [draw(st.sampled_from(UNITS[COLUMNS[n].quantity])) for n in names]
    n_rows = draw(st.integers(1, 8))
    positive = st.floats(1e-6, 1e6, allow_nan=False)
    rows = []
    t = 0.0
    for _ in range(n_rows):
        row = []
        for name in names:
            if name == "t":
                t += draw(st.floats(0.001, 10))
                value = t
            elif name == "F":
                value = draw(st.floats(-1e3, 1e3, allow_nan=False))
            elif name in ("spike",) or (kind == "trace" and name == "V"):
                value = draw(st.floats(0, 1e3, allow_nan=False))
            else:
                value = draw(positive)
            row.append(repr(value))
        rows.append(row)
    delimiter = draw(st.sampled_from([",", ";", "\t", ", "]))
    return kind, HEADERS[kind], names, units, rows, delimiter


def _render(header, names, units, rows, delimiter, newline="\n") -> str:
    column_line = delimiter.join(f"{n} [{u}]" for n, u in zip(names, units, strict=True))
    body = "".join(delimiter.join(r) + newline for r in rows)
    return header.replace("\n", newline) + column_line + newline + body


def _relative(name: str, unit: str) -> bool:
    """An error column in a dimensionless unit ('Vc_err [%]') is relative to its value."""
    return name in ERROR_COLUMNS and is_relative_unit(unit)


def _expected(names, units, rows) -> dict[str, np.ndarray]:
    out = {}
    for j, (name, unit) in enumerate(zip(names, units, strict=True)):
        quantity = "dimensionless" if _relative(name, unit) else COLUMNS[name].quantity
        scale, offset = unit_factor(unit, quantity)
        x = np.array([float(r[j]) for r in rows])
        out[name] = x * scale + offset if (scale != 1.0 or offset != 0.0) else x
    for name, unit in zip(names, units, strict=True):
        if _relative(name, unit):
            out[name] = out[name] * np.abs(out[ERROR_COLUMNS[name]])
    return out


@SETTINGS
@given(st.binary(max_size=400))
def test_random_bytes_raise_only_dataerror(data):
    with contextlib.suppress(DataError):
        _load_bytes(data)


@SETTINGS
@given(valid_files(), st.booleans(), st.booleans())
def test_valid_files_load_with_the_values_written(spec, crlf, bom):
    kind, header, names, units, rows, delimiter = spec
    text = _render(header, names, units, rows, delimiter, "\r\n" if crlf else "\n")
    data = (b"\xef\xbb\xbf" if bom else b"") + text.encode()
    d = _load_bytes(data)
    assert d.kind == kind and d.n_rows == len(rows)
    for name, expected in _expected(names, units, rows).items():
        np.testing.assert_array_equal(getattr(d, name), expected)


@SETTINGS
@given(valid_files(), st.data())
def test_truncated_files_raise_dataerror_or_load_a_prefix(spec, data):
    _kind, header, names, units, rows, delimiter = spec
    raw = _render(header, names, units, rows, delimiter).encode()
    cut = data.draw(st.integers(0, len(raw) - 1))
    try:
        d = _load_bytes(raw[:cut])
    except DataError:
        return
    assert d.n_rows <= len(rows)
    expected = _expected(names, units, rows)
    for name in names:
        # every row but the last (which the cut may have shortened) is intact
        np.testing.assert_array_equal(getattr(d, name)[:-1], expected[name][: d.n_rows - 1])


CELL_TEXT = (
    st.text(max_size=10)
    | st.sampled_from(["", " ", "nan", "NaN", "inf", "-inf", "1e999", "1,5", "0x10", "1_000"])
    | st.sampled_from(["1e", ".", "+", "--1", "1.5.", "١٢", "1 2", "TRUE", "\x00", "\ufeff1"])
    | st.floats(allow_nan=True, allow_infinity=True).map(repr)
    | st.floats(-1e6, 1e6).map(lambda x: f" {x!r}\t")
)


@SETTINGS
@given(valid_files(), st.data(), CELL_TEXT)
def test_corrupted_cell_raises_dataerror_or_reads_what_is_written(spec, data, cell):
    _kind, header, names, units, rows, delimiter = spec
    i = data.draw(st.integers(0, len(rows) - 1))
    j = data.draw(st.integers(0, len(names) - 1))
    rows = [list(r) for r in rows]
    rows[i][j] = cell
    try:
        d = _load_bytes(_render(header, names, units, rows, delimiter).encode("utf-8"))
    except DataError:
        return
    # it loaded: the corrupted cell must be a plain finite number that reads as written
    stripped = cell.strip(" \t")
    assert NUMBER.fullmatch(stripped), f"accepted {cell!r}"
    assert math.isfinite(float(stripped))
    rows[i][j] = stripped
    assert d.n_rows == len(rows)
    for name, expected in _expected(names, units, rows).items():
        np.testing.assert_array_equal(getattr(d, name), expected)


@SETTINGS
@given(valid_files(), st.data(), RANDOM_UNITS)
def test_random_units_raise_dataerror_or_convert_correctly(spec, data, unit):
    _kind, header, names, units, rows, delimiter = spec
    j = data.draw(st.integers(0, len(names) - 1))
    units = list(units)
    units[j] = unit
    try:
        d = _load_bytes(_render(header, names, units, rows, delimiter).encode("utf-8"))
    except DataError:
        return
    try:
        if not _relative(names[j], unit.strip()):
            unit_factor(unit.strip(), COLUMNS[names[j]].quantity)
    except InputError:
        pytest.fail(f"unit {unit!r} of {names[j]} was accepted but is not a valid unit")
    units[j] = unit.strip()
    for name, expected in _expected(names, units, rows).items():
        np.testing.assert_array_equal(getattr(d, name), expected)


HEADER_GARBAGE = st.one_of(
    st.text(max_size=30).map(lambda s: "#" + s.replace("\n", " ").replace("\r", " ")),
    st.tuples(
        st.sampled_from(["load", "beta", "theta_M", "k", "V", "kind", "tau", "alpha", "x"]),
        st.text(max_size=15),
    ).map(lambda kv: f"# {kv[0]} = {kv[1]}".replace("\n", " ").replace("\r", " ")),
)


@SETTINGS
@given(valid_files(), st.lists(HEADER_GARBAGE, min_size=1, max_size=3))
def test_header_garbage_raises_dataerror_or_leaves_the_data_alone(spec, garbage):
    _kind, header, names, units, rows, delimiter = spec
    header = "\n".join(garbage) + "\n" + header
    try:
        d = _load_bytes(_render(header, names, units, rows, delimiter).encode("utf-8"))
    except DataError:
        return
    for name, expected in _expected(names, units, rows).items():
        np.testing.assert_array_equal(getattr(d, name), expected)


@SETTINGS
@given(valid_files(), st.data())
def test_random_byte_flips_raise_only_dataerror(spec, data):
    _kind, header, names, units, rows, delimiter = spec
    raw = bytearray(_render(header, names, units, rows, delimiter).encode())
    for _ in range(data.draw(st.integers(1, 4))):
        raw[data.draw(st.integers(0, len(raw) - 1))] = data.draw(st.integers(0, 255))
    with contextlib.suppress(DataError):
        _load_bytes(bytes(raw))


WRITE_UNITS = {
    "k": ["N/m", "kN/m", "mN/um"],
    "Vc": ["m/s", "um/s", "nm/s"],
    "Vc_err": ["m/s", "nm/s"],
    "stop_time": ["s", "ms", "min"],
    "spike": ["N", "mN", "uN"],
    "t": ["s", "ms"],
    "F": ["N", "uN"],
    "V": ["m/s", "um/s"],
}


@SETTINGS
@given(st.data(), st.sampled_from(["vc_table", "stop_start", "trace"]), st.integers(1, 30))
def test_writers_round_trip_through_the_loaders(data, kind, n):
    from calib.io import write_stop_start, write_trace, write_vc_table

    positive = st.floats(1e-9, 1e9, allow_nan=False, allow_infinity=False)
    units = {name: data.draw(st.sampled_from(u)) for name, u in WRITE_UNITS.items()}
    delimiter = data.draw(st.sampled_from([",", ";", "\t"]))
    arrays = lambda elements: np.array(data.draw(st.lists(elements, min_size=n, max_size=n)))  # noqa: E731
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "w.csv"
        if kind == "vc_table":
            expected = {"k": arrays(positive), "Vc": arrays(positive), "Vc_err": arrays(positive)}
            direction = arrays(st.sampled_from(["up", "down"]))
            write_vc_table(path, **expected, direction=direction, units=units, delimiter=delimiter)
            expected["direction"] = direction
        elif kind == "stop_start":
            expected = {
                "stop_time": arrays(positive),
                "spike": arrays(st.floats(0, 1e3)),
                "k": arrays(positive),
                "V": np.full(n, 1e-6),
            }
            write_stop_start(
                path,
                expected["stop_time"],
                expected["spike"],
                k=expected["k"],
                V=1e-6,
                units=units,
                delimiter=delimiter,
            )
        else:
            t = np.cumsum(arrays(st.floats(1e-3, 1e3)))
            assume_increasing = np.all(np.diff(t) > 0)
            if not assume_increasing:
                return
            expected = {"t": t, "F": arrays(st.floats(-1e3, 1e3)), "V": arrays(st.floats(0, 1e3))}
            write_trace(path, **expected, k=2.0, units=units, delimiter=delimiter)
        d = load_file(path)
    assert d.kind == kind and d.n_rows == n
    for name, values in expected.items():
        got = getattr(d, name)
        if got.dtype.kind == "U":
            assert got.tolist() == values.tolist()
        elif units.get(name) in ("N/m", "m/s", "s", "N"):
            np.testing.assert_array_equal(got, values)  # SI: exact
        else:
            np.testing.assert_allclose(got, values, rtol=4e-16 * 4, atol=0)
