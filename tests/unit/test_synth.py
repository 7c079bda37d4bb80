"""calib.synth: drive specifications, seeded noise, and synth -> load round trips."""

from __future__ import annotations

import numpy as np
import pytest

from calib import synth
from calib.analysis.phase import phase_point
from calib.errors import DataError, InputError
from calib.io import load_file
from calib.laws import PAPER_PARAMETERS
from calib.simulation.protocols import stop_start


def test_parse_drive_segments_with_units_and_stops():
    drive = synth.parse_drive("0.2 um/s:300 s, 0:1 min,4e-7:2 ks")
    assert drive.velocities == pytest.approx((2e-7, 0.0, 4e-7))
    assert drive.durations == pytest.approx((300.0, 60.0, 2000.0))
    assert synth.parse_drive(synth.describe_drive(drive)) == drive


@pytest.mark.parametrize(
    ("spec", "match"),
    [
        ("", "empty drive"),
        ("0.2 um/s", "expected 'velocity:duration'"),
        ("0.2 um/s:-3 s", "duration: must be > 0"),
        ("0.2 kN:3 s", "not a unit of velocity"),
        ("-1 um/s:3 s,x:y", r"segment 1 velocity: must be >= 0.*segment 2 velocity"),
    ],
)
def test_parse_drive_errors_name_every_bad_segment(spec, match):
    with pytest.raises(InputError, match=match):
        synth.parse_drive(spec)


def test_drive_table_reads_steps_and_the_last_row_ends_it(tmp_path):
    table = tmp_path / "drive.csv"
    table.write_text("# a drive\nt [min], V [nm/s]\n0, 300\n10, 300\n10.5, 0\n11, 420\n21, 0\n")
    drive = synth.parse_drive(f"@{table}")
    assert drive.durations == pytest.approx((630.0, 30.0, 600.0))
    assert drive.velocities == pytest.approx((3e-7, 0.0, 4.2e-7))


def test_drive_table_errors(tmp_path):
    with pytest.raises(DataError, match="no such file"):
        synth.parse_drive(f"@{tmp_path / 'missing.csv'}")
    bad = tmp_path / "bad.csv"
    bad.write_text("t [s], F [N]\n0, 1\n")
    with pytest.raises(DataError, match=r"no 'V \[unit\]' column"):
        synth.read_drive_table(bad)
    bad.write_text("t [s], V [um/s]\n0, 1\n1, x\n0.5, 1\n")
    with pytest.raises(DataError, match=r"line 3, column 2: 'x' is not a finite number"):
        synth.read_drive_table(bad)


def test_default_sample_interval_is_round_and_bounded():
    assert synth.default_sample_interval(2400.0) == 0.5
    assert synth.default_sample_interval(1000.0) == 0.1
    assert synth.default_sample_interval(3.0, max_rows=1000) == 0.005


def test_vc_table_noise_free_equals_phase_point_and_round_trips(tmp_path):
    ks = [700.0, 3500.0]
    table = synth.synth_vc_table("II", PAPER_PARAMETERS, ks, direction="both", noise=0.0, seed=1)
    expected = []
    for k in ks:
        p = phase_point("II", PAPER_PARAMETERS, k)
        expected += [p.Vc_up, p.Vc_down]
    np.testing.assert_array_equal(table.Vc, expected)
    assert table.direction == ("up", "down", "up", "down") and table.Vc_err is None
    path = synth.write(tmp_path / "vc.csv", table, command="test")
    loaded = load_file(path)
    np.testing.assert_allclose(loaded.Vc, expected, rtol=1e-14)
    np.testing.assert_allclose(loaded.k, [700, 700, 3500, 3500], rtol=1e-15)
    assert list(loaded.direction) == ["up", "down", "up", "down"]
    assert loaded.header_value("tau") == pytest.approx(2.0, rel=1e-12)
    assert loaded.header_value("alpha") == pytest.approx(1e6, rel=1e-12)
    assert loaded.header_value("load") == pytest.approx(0.1, rel=1e-12)
    assert loaded.header_value("seed") == "1"
    assert "synthetic" in loaded.header_value("source")


def test_vc_table_noise_is_seeded_relative_and_recorded():
    ks = [700.0, 3500.0, 14000.0]
    a = synth.synth_vc_table("II", PAPER_PARAMETERS, ks, noise=0.03, seed=5)
    b = synth.synth_vc_table("II", PAPER_PARAMETERS, ks, noise=0.03, seed=5)
    c = synth.synth_vc_table("II", PAPER_PARAMETERS, ks, noise=0.03, seed=6)
    np.testing.assert_array_equal(a.Vc, b.Vc)
    assert not np.array_equal(a.Vc, c.Vc)
    z = np.random.default_rng(5).standard_normal(3)
    np.testing.assert_allclose(a.Vc, a.Vc_true * (1 + 0.03 * z), rtol=1e-15)
    np.testing.assert_allclose(a.Vc_err, 0.03 * a.Vc_true)
    assert a.header()["seed"] == "5" and "relative Gaussian" in a.header()["noise"]


def test_vc_table_skips_stiffnesses_above_k_max_and_fails_if_all_are():
    table = synth.synth_vc_table("I", PAPER_PARAMETERS, [3500.0, 8e4], noise=0.0, seed=0)
    assert table.k.tolist() == [3500.0] and table.skipped == (8e4,)
    with pytest.raises(InputError, match=r"k_max = 70000 N/m"):
        synth.synth_vc_table("II", PAPER_PARAMETERS, [8e4, 1e5], seed=0)


def test_stop_start_round_trip_matches_the_protocol(tmp_path):
    stops = [1.0, 10.0, 100.0]
    ref = stop_start("II", PAPER_PARAMETERS, 3500.0, 5e-7, stops)
    result = synth.synth_stop_start("II", PAPER_PARAMETERS, 3500.0, 5e-7, stops, seed=2)
    np.testing.assert_array_equal(result.spike, ref.spike)
    loaded = load_file(synth.write(tmp_path / "ss.csv", result, command="test"))
    np.testing.assert_allclose(loaded.spike, ref.spike, rtol=1e-14)
    np.testing.assert_allclose(loaded.stop_time, stops, rtol=1e-15)
    assert loaded.k[0] == 3500.0 and loaded.V[0] == pytest.approx(5e-7, rel=1e-15)
    noisy = synth.synth_stop_start("II", PAPER_PARAMETERS, 3500.0, 5e-7, stops, noise=1e-4, seed=2)
    z = np.random.default_rng(2).standard_normal(3)
    np.testing.assert_allclose(noisy.spike, ref.spike + 1e-4 * z, rtol=1e-14)


def test_stop_start_noise_is_not_clipped_and_negative_spikes_load(tmp_path):
    # short stops have small spikes: Gaussian noise about them must stay Gaussian, not be
    # clipped at 0 (which would bias the small spikes)
    stops = [0.1, 0.2, 0.3, 0.4, 0.5, 0.6]
    ref = stop_start("II", PAPER_PARAMETERS, 3500.0, 5e-7, stops)
    assert np.all(ref.spike < 0.4e-3)  # below the noise sigma of 1 mN
    noisy = synth.synth_stop_start("II", PAPER_PARAMETERS, 3500.0, 5e-7, stops, noise=1e-3, seed=4)
    z = np.random.default_rng(4).standard_normal(len(stops))
    np.testing.assert_allclose(noisy.spike, ref.spike + 1e-3 * z, rtol=1e-13, atol=1e-18)
    assert (noisy.spike < 0).sum() >= 2
    assert "not clipped" in noisy.header()["noise"]
    loaded = load_file(synth.write(tmp_path / "ss.csv", noisy, command="test"))
    np.testing.assert_allclose(loaded.spike, noisy.spike, rtol=1e-14)
    # within 3 sigma of 0: a measurement, no warning
    assert not any("spike" in w for w in loaded.warnings)


def test_trace_round_trip_noise_and_drift(tmp_path):
    drive = synth.parse_drive("0.3 um/s:100 s,0:10 s,0.3 um/s:50 s")
    clean = synth.synth_trace("II", PAPER_PARAMETERS, 3500.0, drive, dt=0.5, seed=3)
    assert clean.t.size == 321 and clean.t[-1] == pytest.approx(160.0)
    loaded = load_file(synth.write(tmp_path / "tr.csv", clean, command="test"))
    np.testing.assert_allclose(loaded.F, clean.F_true, rtol=1e-13, atol=1e-18)
    np.testing.assert_allclose(loaded.V, clean.V, rtol=1e-14)
    assert loaded.k == 3500.0
    noisy = synth.synth_trace(
        "II", PAPER_PARAMETERS, 3500.0, drive, dt=0.5, noise=1e-5, drift=1e-7, seed=3
    )
    again = synth.synth_trace(
        "II", PAPER_PARAMETERS, 3500.0, drive, dt=0.5, noise=1e-5, drift=1e-7, seed=3
    )
    np.testing.assert_array_equal(noisy.F, again.F)
    z = np.random.default_rng(3).standard_normal(clean.t.size)
    np.testing.assert_allclose(noisy.F, clean.F_true + 1e-7 * clean.t + 1e-5 * z, atol=1e-15)
    assert "drift" in noisy.header()["noise"]


def test_generators_reject_bad_arguments():
    drive = synth.parse_drive("0.3 um/s:100 s")
    with pytest.raises(InputError, match=r"--dt.*--noise"):
        synth.synth_trace("II", PAPER_PARAMETERS, 3500.0, drive, dt=-1.0, noise=-1.0)
    with pytest.raises(InputError, match="--direction"):
        synth.synth_vc_table("II", PAPER_PARAMETERS, [700.0], direction="sideways")
    with pytest.raises(InputError, match=r"--V.*--stop-times"):
        synth.synth_stop_start("II", PAPER_PARAMETERS, 3500.0, 0.0, [])
    with pytest.raises(InputError, match="--seed"):
        synth.resolve_seed(-1)
