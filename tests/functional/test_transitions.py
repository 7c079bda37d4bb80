"""Transitions between stick slip and steady sliding: the paper's numbers (Batista &
Carlson 1998, Figs. 3-5, Secs. III-IV)."""

from __future__ import annotations

import numpy as np
import pytest

from calib.analysis.transitions import critical_velocities, critical_velocity_up
from calib.laws import MODEL_I, MODEL_II, PAPER_PARAMETERS
from calib.simulation import protocols

UM = 1e-6


def nd_at(law, k):
    return law.dimensionless(PAPER_PARAMETERS, k)


def si(law, k, v_nd):
    return v_nd * law.scales(PAPER_PARAMETERS, k).velocity


def test_model_II_fast_critical_velocities_at_3p5_kN_per_m():
    nd = nd_at(MODEL_II, 3500.0)
    cv = critical_velocities(MODEL_II, nd)
    assert cv.down == pytest.approx(0.21832, abs=1e-5)
    assert si(MODEL_II, 3500.0, cv.down) == pytest.approx(0.3639 * UM, rel=2e-4)
    # converged V_c(up), dwell -> infinity: V~ = 0.2373, 0.3955 um/s
    assert cv.up == pytest.approx(0.2373, abs=1e-4)
    assert si(MODEL_II, 3500.0, cv.up) == pytest.approx(0.3955 * UM, abs=0.0002 * UM)


def test_model_II_paper_ramp_protocol_reproduces_0p397():
    nd = nd_at(MODEL_II, 3500.0)
    up, down = protocols.ramp_critical_velocities(MODEL_II, nd, v_start=0.2)
    assert up == pytest.approx(0.238, abs=1e-9)  # first grid point above 0.2373
    assert si(MODEL_II, 3500.0, up) == pytest.approx(0.397 * UM, abs=0.0005 * UM)
    assert down == pytest.approx(0.218, abs=1e-9)  # first grid point below V_H = 0.2183


def test_model_I_has_no_hysteresis():
    for k in (700.0, 3500.0, 35000.0):
        nd = nd_at(MODEL_I, k)
        cv = critical_velocities(MODEL_I, nd)
        assert cv.down <= cv.up <= cv.down + cv.tolerance  # within the stated tolerance
    nd = nd_at(MODEL_I, 3500.0)
    assert si(MODEL_I, 3500.0, critical_velocities(MODEL_I, nd).up) == pytest.approx(
        0.475 * UM, rel=1e-4
    )


def test_model_I_ramp_at_3p5_kN_per_m():
    nd = nd_at(MODEL_I, 3500.0)
    up, down = protocols.ramp_critical_velocities(MODEL_I, nd, v_start=0.27)
    assert up == pytest.approx(0.285, abs=1.01e-3)
    assert down == pytest.approx(0.285, abs=1.01e-3)


def test_model_II_loop_narrower_at_35_than_at_3p5_kN_per_m():
    widths = {}
    for k in (3500.0, 35000.0):
        cv = critical_velocities(MODEL_II, nd_at(MODEL_II, k))
        widths[k] = si(MODEL_II, k, cv.up - cv.down)
        assert widths[k] > 0
    assert widths[35000.0] < widths[3500.0]


def test_model_I_apparent_hysteresis_shrinks_with_dwell():
    """Fig. 5: a finite dwell fakes hysteresis in model I (slow approach near V_H)."""
    nd = nd_at(MODEL_I, 3500.0)
    vh = MODEL_I.hopf_velocity(nd.tau, nd.alpha)
    step = 1e-4
    grid = np.round(np.arange(vh - 0.00303, vh + 0.003, step), 7)  # V_H between grid points
    widths = []
    for dwell in (20.0, 400.0):
        up = protocols.ramp(MODEL_I, nd, grid, dwell=dwell, direction="up").transition
        down = protocols.ramp(MODEL_I, nd, grid[::-1], dwell=dwell, direction="down").transition
        assert down < vh < up
        widths.append(up - down)
    assert widths[0] > widths[1]
    # converged: up and down are the grid points either side of V_H
    assert widths[1] == pytest.approx(step, abs=1e-9)


def test_model_II_ramp_converges_to_fast_value_as_dwell_grows():
    nd = nd_at(MODEL_II, 3500.0)
    fast, _ = critical_velocity_up(MODEL_II, nd, tol=1e-8)
    step = 1e-5
    grid = np.round(np.arange(0.2372, 0.2376, step), 7)
    errors = []
    for dwell in (10.0, 100.0, 1000.0):
        up = protocols.ramp(
            MODEL_II, nd, grid, dwell=dwell, direction="up", stop_at_transition=True
        ).transition
        errors.append(up - fast)
    assert all(e > 0 for e in errors)  # a finite dwell can only delay the transition
    assert errors[0] > errors[-1]
    assert errors[-1] < step  # the first grid point above the converged value


def test_unstable_cycle_by_poincare_map_matches_normal_form():
    from calib.laws.healing_melting import unstable_cycle_radius

    nd = nd_at(MODEL_II, 3500.0)
    vh = MODEL_II.hopf_velocity(nd.tau, nd.alpha)
    from calib.analysis.cycles import unstable_cycle

    cycle = unstable_cycle(MODEL_II, nd, vh + 2e-5)
    assert cycle is not None
    assert cycle.radius_wz == pytest.approx(0.001898, rel=2e-3)
    assert cycle.radius_wz == pytest.approx(
        unstable_cycle_radius(MODEL_II, nd.tau, nd.alpha, vh + 2e-5), rel=2e-3
    )
    # the period is close to the small-oscillation period 2 pi sqrt(tau~)
    assert cycle.period == pytest.approx(MODEL_II.hopf_period(nd.tau, nd.alpha), rel=1e-2)


def test_no_stick_slip_above_k_max():
    nd = nd_at(MODEL_II, 7.5e4)
    cv = critical_velocities(MODEL_II, nd)
    assert np.isnan(cv.down)
