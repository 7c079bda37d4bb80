"""A trace of 10^6 rows loads through the fast path (no timing asserts: tests never time)."""

from __future__ import annotations

import numpy as np
import pytest

from calib.errors import DataError
from calib.io import load_file, write_trace
from calib.io.readers import text as loaders


def test_million_row_trace_round_trip(tmp_path, rng):
    n = 1_000_000
    t = np.arange(n) * 1e-4
    F = rng.normal(0.0, 1e-3, n)
    V = np.where(rng.random(n) < 0.5, 0.0, 4e-7)
    path = write_trace(tmp_path / "big.csv", t, F, V, k=3500.0)
    d = load_file(path)
    assert d.n_rows == n
    np.testing.assert_array_equal(d.t, t)
    np.testing.assert_array_equal(d.F, F)
    np.testing.assert_array_equal(d.V, V)
    assert not d.F.flags.writeable and d.F.flags.c_contiguous


def test_bad_rows_in_a_long_trace_are_found_by_line(tmp_path):
    n = 300_000  # several blocks of the block reader
    lines = ["# k = 1 N/m", "t [s], F [N], V [m/s]"]
    lines += [f"{i},{0.5},{1.0}" for i in range(n)]
    lines[2 + 31_337] = "31337,oops,1.0"
    lines[2 + 101_000] = "101000,0.5,-1"
    path = tmp_path / "bad.csv"
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(DataError) as exc:
        load_file(path)
    assert exc.value.problems == [
        "line 31340, column 2 'F [N]': 'oops' is not a number",
        "line 101003, column 3 'V [m/s]': V must be >= 0, got -1 m/s",
    ]


def test_block_reader_mixes_clean_and_irregular_blocks(tmp_path, monkeypatch):
    monkeypatch.setattr(loaders, "_BLOCK_BYTES", 20)
    rows = [f"{i}.5, {i * 0.25!r}, 1e-6" for i in range(20)]
    rows.insert(5, "")  # blank and comment lines make some blocks go line by line
    rows.insert(11, "# drive paused")
    rows.insert(12, "   ")
    path = tmp_path / "tr.csv"
    path.write_text("# k = 1 N/m\nt [s], F [N], V [m/s]\n" + "\n".join(rows) + "\n")
    d = load_file(path)
    np.testing.assert_array_equal(d.t, [i + 0.5 for i in range(20)])
    np.testing.assert_array_equal(d.F, [i * 0.25 for i in range(20)])
    assert any("1 comment line" in w for w in d.warnings)
    rows[15] = "x, 1, 1"
    path.write_text("# k = 1 N/m\nt [s], F [N], V [m/s]\n" + "\n".join(rows) + "\n")
    with pytest.raises(DataError, match=r"line 18, column 1 't \[s\]': 'x' is not a number"):
        load_file(path)
