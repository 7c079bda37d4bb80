"""The V_c(up) table against direct computation, off its grid points."""

from __future__ import annotations

import numpy as np
import pytest

from calib.analysis.emulator import LOG_S1, LOG_TAU, load_emulator, nd_from_coordinates
from calib.analysis.transitions import critical_velocity_up
from calib.laws import MODEL_I, MODEL_II


@pytest.mark.parametrize("law", [MODEL_II, MODEL_I], ids=lambda law: law.name)
def test_emulator_error_off_grid(law):
    rng = np.random.default_rng(7)
    emu = load_emulator(law)
    # random points between grid nodes, in the region the fits use most
    lt = rng.uniform(-2.5, 0.5, 8)
    ls = rng.uniform(-1.5, 1.0, 8)
    errors = []
    for x, y in zip(lt, ls, strict=True):
        nd = nd_from_coordinates(law, x, y)
        direct, _ = critical_velocity_up(law, nd, tol=1e-7)
        vh = law.hopf_velocity(nd.tau, nd.alpha)
        emulated, inside = emu.critical_velocity_up(np.array([nd.tau]), np.array([nd.alpha]))
        assert inside[0]
        errors.append(abs(emulated[0] - direct) / vh)
    # the interpolation error, relative to V_H, is far below a 3 % measurement error
    assert max(errors) < 2e-3


def test_model_I_has_no_hysteresis_anywhere_on_the_table():
    h = load_emulator(MODEL_I).h
    assert np.nanmax(np.abs(h)) < 1e-4
    # the fast method found a value at (nearly) every node
    assert np.count_nonzero(np.isfinite(h)) >= 0.98 * h.size


def test_model_II_is_hysteretic_on_the_table():
    """V_c(up) > V_H for model II (subcritical Hopf). At the corner tau~ = 100,
    s - 1 = 0.03 the return-map search misses the cycle and falls back to V_H
    (h = 0): a known limitation close to k_max, see calib.analysis.transitions."""
    emu = load_emulator(MODEL_II)
    h = emu.h
    assert np.all(np.isfinite(h)) and np.all(h >= 0)
    zero = np.argwhere(h == 0)
    assert [(emu.log_tau[i], emu.log_s1[j]) for i, j in zero] in ([], [(2.0, -1.5)])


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
