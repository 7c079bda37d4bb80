"""Plausibility warnings of friction records (calib.io.plausible): each names the value
and the column and unit it was read from; plausible records get none."""

from __future__ import annotations

import numpy as np

from calib.io import load_file
from calib.io.plausible import MAX_LOAD_POINT_VELOCITY, constant_mu, record_warnings


def _write(path, header, rows):
    path.write_text(header + "\n" + "\n".join(",".join(f"{x:.6g}" for x in r) for r in rows))
    return path


def test_a_plausible_record_has_no_warning(tmp_path):
    t = np.arange(50) * 0.1
    rows = np.column_stack([t, t * 10.0, 0.6 + 0.001 * np.sin(t)])
    record = load_file(_write(tmp_path / "ok.csv", "t [s],disp [um],mu", rows))
    assert record.warnings == ()


def test_mu_that_is_a_stress_is_warned_with_its_median(tmp_path):
    t = np.arange(50) * 0.1
    rows = np.column_stack([t, t * 10.0, 12.0 + 0.1 * np.sin(t)])
    record = load_file(_write(tmp_path / "stress.csv", "t [s],disp [um],mu", rows))
    (warning,) = record.warnings
    median = float(np.median(rows[:, 2]))
    assert f"mu is typically {median:.4g} (median" in warning
    assert "outside the range of friction coefficients (0 to 2)" in warning
    assert "column 3 'mu'" in warning


def test_a_velocity_column_in_the_wrong_unit_is_named(tmp_path):
    t = np.arange(50) * 0.1
    rows = np.column_stack([t, np.full(50, 5.0), 0.6 + 0.001 * np.sin(t)])
    record = load_file(_write(tmp_path / "v.csv", "t [s],V [m/s],mu", rows))
    (warning,) = record.warnings
    assert "the load point moves at up to 5 m/s" in warning
    assert f"(> {MAX_LOAD_POINT_VELOCITY:g} m/s)" in warning
    assert "it was read from column 2 'V [m/s]' read in m/s" in warning
    assert "--columns 'vel=V [m/s][um/s]'" in warning


def test_constant_mu():
    assert constant_mu(np.zeros(7)) == "mu is 0 at every one of the 7 samples"
    assert constant_mu(np.array([0.6, np.nan, 0.6])) == "mu is 0.6 at every one of the 2 samples"
    assert constant_mu(np.array([0.6, 0.61])) is None
    flat = record_warnings(np.arange(3.0), np.ones(3) * 1e-6, np.zeros(3), {})
    assert flat == [
        "mu is 0 at every one of the 3 samples (mu): there is no friction signal to fit"
    ]
