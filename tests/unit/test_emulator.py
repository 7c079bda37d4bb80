"""The V_c(up) table against direct computation, off its grid points."""

from __future__ import annotations

import numpy as np

from calib.analysis.emulator import LOG_S1, LOG_TAU, load_emulator, nd_from_coordinates
from calib.analysis.transitions import critical_velocity_up
from calib.laws import MODEL_I, MODEL_II


def test_emulator_error_off_grid_where_it_is_trusted():
    """Random points over the whole table, against a tight direct computation: where the
    table says it is trusted, its error (relative to V_H) is far below a 3 % measurement
    error; where it is not, the likelihood simulates (the cells near k_max at large tau~)."""
    rng = np.random.default_rng(7)
    emu = load_emulator(MODEL_II)
    errors, trusted = [], []
    for x, y in zip(
        rng.uniform(LOG_TAU[0], LOG_TAU[-1], 40),
        rng.uniform(LOG_S1[0], LOG_S1[-1], 40),
        strict=True,
    ):
        nd = nd_from_coordinates(MODEL_II, x, y)
        vh = MODEL_II.hopf_velocity(nd.tau, nd.alpha)
        direct, _ = critical_velocity_up(MODEL_II, nd, tol=1e-6 * vh)
        emulated, inside = emu.critical_velocity_up(np.array([nd.tau]), np.array([nd.alpha]))
        trusted.append(bool(inside[0]))
        errors.append(abs(emulated[0] - direct) / vh)
    errors, trusted = np.array(errors), np.array(trusted)
    assert trusted.mean() > 0.9
    assert errors[trusted].max() < 2e-3
    assert np.median(errors[trusted]) < 1e-4


def test_model_I_has_no_hysteresis():
    """Why model I declares hysteretic = False: over the table's domain the fast method
    finds V_c(up) = V_H to its tolerance."""
    rng = np.random.default_rng(11)
    widths = []
    for x, y in zip(rng.uniform(-5.0, 2.0, 12), rng.uniform(-1.0, 4.0, 12), strict=True):
        nd = nd_from_coordinates(MODEL_I, x, y)
        vh = MODEL_I.hopf_velocity(nd.tau, nd.alpha)
        up, _ = critical_velocity_up(MODEL_I, nd, tol=1e-6 * vh)
        widths.append(up / vh - 1.0)
    assert max(abs(w) for w in widths) < 1e-4
    assert not MODEL_I.hysteretic and load_emulator(MODEL_I) is None


def test_model_II_is_hysteretic_on_the_table():
    """V_c(up) > V_H for model II (subcritical Hopf), the loop closing towards k_max: h is
    zero only at nodes within about 6 % of k_max (s - 1 <= 10^-1.25)."""
    emu = load_emulator(MODEL_II)
    h = emu.h
    assert np.all(np.isfinite(h)) and np.all(h >= 0)
    zero = np.argwhere(h == 0)
    assert all(emu.log_s1[j] <= -1.25 for _, j in zero)
    assert h[:, emu.log_s1 >= -1.0].min() > 0


def test_outside_the_table_is_reported():
    emu = load_emulator(MODEL_II)
    nd = nd_from_coordinates(MODEL_II, LOG_TAU[-1] + 1.0, LOG_S1[0] + 0.3)
    _, inside = emu.critical_velocity_up(np.array([nd.tau]), np.array([nd.alpha]))
    assert not inside[0]


def test_compiled_bspline_equals_scipy_map_coordinates():
    from scipy.ndimage import map_coordinates

    from calib.analysis.interpolate import bspline2d

    emu = load_emulator(MODEL_II)
    rng = np.random.default_rng(3)
    nx, ny = emu.coefficients.shape
    i = rng.uniform(0, nx - 1, 500)
    j = rng.uniform(0, ny - 1, 500)
    ref = map_coordinates(emu.coefficients, [i, j], order=3, mode="mirror", prefilter=False)
    assert np.allclose(bspline2d(emu.coefficients, i, j), ref, rtol=1e-12, atol=1e-14)
    # and the spline interpolates the table at its nodes
    ii, jj = np.meshgrid(np.arange(nx), np.arange(ny), indexing="ij")
    nodes = bspline2d(emu.coefficients, ii.ravel().astype(float), jj.ravel().astype(float))
    assert np.allclose(nodes.reshape(nx, ny), emu.h, atol=1e-10)
