"""Writers: round trips through the loaders, atomic replacement, clear input errors."""

from __future__ import annotations

import os

import numpy as np
import pytest

from calib.errors import InputError
from calib.io import load_file, write_stop_start, write_trace, write_vc_table


def test_vc_table_round_trip_in_si_is_exact(tmp_path, rng):
    k = rng.uniform(100, 1e4, 30)
    Vc = rng.uniform(1e-8, 1e-5, 30)
    err = Vc * 0.05
    direction = rng.choice(["up", "down"], 30)
    path = write_vc_table(
        tmp_path / "vc.csv",
        k,
        Vc,
        err,
        direction,
        header={"load": "100 +- 5 mN", "lubricant": "OMCTS", "beta": 6e4},
        comments=["synthetic, seed 1"],
    )
    d = load_file(path)
    assert d.kind == "vc_table"
    np.testing.assert_array_equal(d.k, k)
    np.testing.assert_array_equal(d.Vc, Vc)
    np.testing.assert_array_equal(d.Vc_err, err)
    assert d.direction.tolist() == direction.tolist()
    assert d.header["load"].error == pytest.approx(0.005)
    assert d.header["beta"].value == 6e4 and d.header["beta"].raw == "60000.0 N*s/m"
    assert d.header["kind"].value == "vc_table"
    assert d.info.comments == ("synthetic, seed 1",)
    assert d.warnings == ()


def test_vc_table_round_trip_in_lab_units(tmp_path, rng):
    k, Vc = rng.uniform(100, 1e4, 10), rng.uniform(1e-8, 1e-5, 10)
    temperature = rng.uniform(280, 300, 10)
    path = write_vc_table(
        tmp_path / "vc.csv",
        k,
        Vc,
        lubricant=["hexadecane"] * 10,
        temperature=temperature,
        units={"k": "kN/m", "Vc": "um/s", "temperature": "degC"},
        delimiter=";",
    )
    d = load_file(path)
    assert dict(d.info.columns) == {
        "k": "kN/m",
        "Vc": "um/s",
        "temperature": "degC",
        "lubricant": "",
    }
    np.testing.assert_allclose(d.k, k, rtol=1e-14)
    np.testing.assert_allclose(d.Vc, Vc, rtol=1e-14)
    np.testing.assert_allclose(d.temperature, temperature, rtol=1e-14)
    assert d.lubricant.tolist() == ["hexadecane"] * 10


@pytest.mark.parametrize("per_row", [False, True])
def test_stop_start_round_trip(tmp_path, rng, per_row):
    stop_time = np.sort(rng.uniform(0.1, 100, 12))
    spike = rng.uniform(0, 1e-3, 12)
    spike[0] = 0.0
    err = np.full(12, 1e-5)
    k = rng.uniform(1e3, 5e3, 12) if per_row else 3500.0
    V = rng.uniform(1e-7, 1e-6, 12) if per_row else 2e-7
    path = write_stop_start(
        tmp_path / "ss.csv", stop_time, spike, err, k=k, V=V, units={"spike": "mN"}
    )
    d = load_file(path)
    np.testing.assert_array_equal(d.stop_time, stop_time)
    np.testing.assert_allclose(d.spike, spike, rtol=1e-14, atol=0)
    np.testing.assert_allclose(d.spike_err, err, rtol=1e-14)
    np.testing.assert_array_equal(d.k, np.broadcast_to(k, 12))
    np.testing.assert_array_equal(d.V, np.broadcast_to(V, 12))
    assert ("k" in d.header) is not per_row


def test_trace_round_trip(tmp_path, rng):
    t = np.cumsum(rng.uniform(1e-4, 1e-3, 500))
    F = rng.normal(0, 1e-3, 500)
    V = np.where(rng.random(500) < 0.3, 0.0, 4e-7)
    path = write_trace(tmp_path / "tr.csv", t, F, V, k=3500.0, header={"load": "0.1 N"})
    d = load_file(path)
    np.testing.assert_array_equal(d.t, t)
    np.testing.assert_array_equal(d.F, F)
    np.testing.assert_array_equal(d.V, V)
    assert d.k == 3500.0


def test_writing_is_atomic_and_leaves_no_temporary_file(tmp_path):
    path = tmp_path / "vc.csv"
    write_vc_table(path, [1.0], [1.0])
    before = path.read_bytes()
    with pytest.raises(InputError):
        write_vc_table(path, [1.0, 2.0], [1.0, -1.0])  # rejected before anything is written
    assert path.read_bytes() == before

    class Boom:
        def __iter__(self):
            raise RuntimeError("interrupted")

    with pytest.raises(RuntimeError):
        write_vc_table(path, [1.0], [2.0], comments=Boom())
    assert path.read_bytes() == before
    assert os.listdir(tmp_path) == ["vc.csv"]


@pytest.mark.parametrize(
    ("call", "match"),
    [
        (lambda p: write_vc_table(p, [1, 2], [1]), "Vc: has 1 values, but the first column has 2"),
        (lambda p: write_vc_table(p, [1, -2], [1, 1]), r"k: must be > 0, got -2.0 at index 1"),
        (lambda p: write_vc_table(p, [1], [np.nan]), "Vc: value nan at index 0 is not finite"),
        (lambda p: write_vc_table(p, [1], [1], direction=["left"]), "direction: value 'left'"),
        (lambda p: write_vc_table(p, [1], [1], units={"k": "kN"}), "not a unit of stiffness"),
        (lambda p: write_vc_table(p, [1], [1], units={"direction": "m"}), "units: 'direction'"),
        (lambda p: write_vc_table(p, [1], [1], header={"bad key": "1"}), "key 'bad key'"),
        (lambda p: write_vc_table(p, [1], [1], header={"kind": "trace"}), "kind = 'trace'"),
        (lambda p: write_vc_table(p, [1], [1], lubricant=["a,b"]), "lubricant: value 'a,b'"),
        (lambda p: write_vc_table(p, [1], [1], delimiter="|"), "delimiter: '|'"),
        (lambda p: write_trace(p, [0, 0], [1, 1], [1, 1], k=1.0), "t: must increase"),
        (lambda p: write_trace(p, [0, 1], [1, 1], [1, -1], k=1.0), "V: must be >= 0"),
        (lambda p: write_trace(p, [0, 1], [1, 1], [1, 1], k=[1, 2]), "k: a trace takes one"),
        (lambda p: write_stop_start(p, [1], [1], k=-1.0, V=1.0), "k: must be a finite number"),
        (
            lambda p: write_stop_start(p, [1], [1], k=1.0, V=1.0, header={"k": "1 N/m"}),
            "'k' is also given as an argument",
        ),
    ],
)
def test_writer_input_errors(tmp_path, call, match):
    with pytest.raises(InputError, match=match):
        call(tmp_path / "x.csv")
    assert not (tmp_path / "x.csv").exists()


def test_writer_rejects_header_value_the_loader_could_not_read(tmp_path):
    with pytest.raises(InputError, match="header: load"):
        write_vc_table(tmp_path / "x.csv", [1], [1], header={"load": "heavy"})
    with pytest.raises(InputError, match="would read back as a 'key = value' header"):
        write_vc_table(tmp_path / "x.csv", [1], [1], comments=["seed = 3"])
    write_vc_table(tmp_path / "x.csv", [1], [1], comments=["made with seed = 3"])


def test_values_are_written_as_the_shortest_decimal_that_reads_back(tmp_path):
    # 0.3 um/s is 3e-7 m/s; (3e-7)/1e-6 = 0.29999999999999993 in floats, but '0.3' reads
    # back to the same SI float, so that is what is written
    path = write_vc_table(
        tmp_path / "v.csv", [300.0], [3e-7], [1.2e-8], units={"Vc": "um/s", "Vc_err": "um/s"}
    )
    row = path.read_text().splitlines()[-1]
    assert row == "300.0,0.3,0.012"
    d = load_file(path)
    assert d.Vc[0] == 3e-7 and d.Vc_err[0] == 1.2e-8


def test_digits_write_a_column_to_its_precision(tmp_path):
    path = write_trace(
        tmp_path / "t.csv",
        [0.0, 0.1],
        [1 / 3 * 1e-3, 2 / 3 * 1e-3],
        [0.0, 0.0],
        k=1.0,
        units={"F": "mN"},
        digits={"F": 6},
    )
    rows = path.read_text().splitlines()[-2:]
    assert rows == ["0.0,0.333333,0.0", "0.1,0.666667,0.0"]
    with pytest.raises(InputError, match="digits: F = 0"):
        write_trace(tmp_path / "u.csv", [0.0], [0.0], [0.0], k=1.0, digits={"F": 0})


def test_vc_bracket_round_trip(tmp_path):
    path = write_vc_table(
        tmp_path / "b.csv",
        [3500.0],
        [3.8e-7],
        [4e-8 / 12**0.5],
        Vc_lo=[3.6e-7],
        Vc_hi=[4e-7],
        units={"Vc": "um/s", "Vc_err": "um/s", "Vc_lo": "um/s", "Vc_hi": "um/s"},
    )
    d = load_file(path)
    assert (d.Vc_lo[0], d.Vc_hi[0]) == (3.6e-7, 4e-7)
    with pytest.raises(InputError, match="both ends of the bracket"):
        write_vc_table(tmp_path / "c.csv", [1.0], [1.0], Vc_lo=[0.5])
    with pytest.raises(InputError, match="needs Vc_lo < Vc <= Vc_hi"):
        write_vc_table(tmp_path / "c.csv", [1.0], [1.0], Vc_lo=[0.5], Vc_hi=[0.9])


def test_negative_spikes_are_written(tmp_path):
    path = write_stop_start(
        tmp_path / "s.csv", [1.0, 2.0], [-1e-4, 2e-3], [2e-4, 2e-4], k=1.0, V=1e-6
    )
    assert load_file(path).spike.tolist() == [-1e-4, 2e-3]
