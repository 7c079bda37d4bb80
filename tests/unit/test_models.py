"""Friction laws of the healing-melting family: parameters, dimensionless reduction
(eqs. 6, 18), closed forms, against the family's numerical defaults."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from calib.errors import InputError
from calib.laws import (
    MODEL_I,
    MODEL_II,
    PAPER_PARAMETERS,
    FrictionParameters,
    HealingMeltingLaw,
    get_law,
)

LAW_LIST = [MODEL_I, MODEL_II]


def state_rate(law, theta, v, tau, alpha):
    """theta~' of the family (eqs. 3, 4 in tilde units), written out independently here."""
    return theta * ((1.0 - theta) / tau - alpha * theta**law.exponent * v)


def test_paper_dimensionless_numbers():
    nd = MODEL_I.dimensionless(PAPER_PARAMETERS, 3500.0)
    assert nd.tau == pytest.approx(0.116667, rel=1e-5)
    assert nd.alpha == pytest.approx(28.5714, rel=1e-5)
    assert nd.tau * nd.alpha == pytest.approx(10.0 / 3.0, rel=1e-12)
    # with theta_M = 1 the model II scaling of alpha (eq. 18) coincides with eq. (6)
    assert MODEL_II.dimensionless(PAPER_PARAMETERS, 3500.0).alpha == pytest.approx(nd.alpha)


@pytest.mark.parametrize("law", LAW_LIST, ids=lambda law: law.name)
@settings(max_examples=60, deadline=None)
@given(
    log_tau=st.floats(-2, 2),
    log_alpha=st.floats(4, 8),
    log_k=st.floats(1, 6),
    theta_m=st.floats(0, 0.5),
    width=st.floats(0.1, 3),
    log_mass=st.floats(-6, 0),
)
def test_dimensionless_round_trip(law, log_tau, log_alpha, log_k, theta_m, width, log_mass):
    params = FrictionParameters(
        tau=10**log_tau,
        alpha=10**log_alpha,
        load=0.07,
        beta=3e4,
        theta_m=theta_m,
        theta_M=theta_m + width,
        mass=10**log_mass,
    )
    k = 10**log_k
    nd = law.dimensionless(params, k)
    back = law.dimensional(
        nd, k, load=params.load, beta=params.beta, theta_m=params.theta_m, theta_M=params.theta_M
    )
    for name in ("tau", "alpha", "mass"):
        assert getattr(back, name) == pytest.approx(getattr(params, name), rel=1e-12)


def test_parameters_reject_bad_values_listing_all():
    with pytest.raises(InputError, match=r"tau must be a positive.*alpha must be a positive"):
        FrictionParameters(tau=-1.0, alpha=0.0)
    with pytest.raises(InputError, match="theta_M must exceed theta_m"):
        FrictionParameters(tau=1.0, alpha=1.0, theta_m=1.0, theta_M=0.5)
    with pytest.raises(InputError, match="mass must be >= 0"):
        FrictionParameters(tau=1.0, alpha=1.0, mass=-1.0)


def test_get_law_names():
    assert get_law("I") is MODEL_I
    assert get_law("model II") is MODEL_II
    assert get_law("2") is MODEL_II
    with pytest.raises(InputError, match="unknown friction law 'III'"):
        get_law("III")


@pytest.mark.parametrize("law", LAW_LIST, ids=lambda law: law.name)
@pytest.mark.parametrize("V", [0.01, 0.1, 0.25, 0.5])
def test_steady_state_closed_form_solves_rate_equation(law, V):
    tau, alpha = 0.2, 12.0
    th = law.steady_state(tau, alpha, V)
    if th > 0:
        assert state_rate(law, th, V, tau, alpha) == pytest.approx(0.0, abs=1e-12)
    # the family's numerical root agrees with the closed form (eqs. 10, 21)
    c = alpha * tau * V
    assert HealingMeltingLaw.steady_state_product(law, c) == pytest.approx(th, abs=1e-12)


def _sliding_field(law, tau, alpha, V):
    def field(x):
        u, th = x
        v = -u - th
        return np.array([-u - th - V, state_rate(law, th, v, tau, alpha)])

    return field


@pytest.mark.parametrize("law", LAW_LIST, ids=lambda law: law.name)
@pytest.mark.parametrize(("tau", "alpha", "V"), [(0.1167, 28.57, 0.2), (2.0, 3.0, 0.05)])
def test_jacobian_matches_finite_differences(law, tau, alpha, V):
    th = law.steady_state(tau, alpha, V)
    x0 = np.array([-(th + V), th])
    field = _sliding_field(law, tau, alpha, V)
    assert np.allclose(field(x0), 0.0, atol=1e-12)
    h = 1e-6
    fd = np.column_stack([(field(x0 + h * e) - field(x0 - h * e)) / (2 * h) for e in np.eye(2)])
    assert np.allclose(law.jacobian(tau, alpha, V), fd, rtol=1e-7, atol=1e-8)


@pytest.mark.parametrize("law", LAW_LIST, ids=lambda law: law.name)
@pytest.mark.parametrize(("tau", "alpha"), [(0.11667, 28.571), (0.02333, 142.86), (1.0, 5.0)])
def test_hopf_point_is_zero_of_trace(law, tau, alpha):
    vh = law.hopf_velocity(tau, alpha)
    assert vh > 0
    (a, _), (_, d) = law.jacobian(tau, alpha, vh)
    assert a + d == pytest.approx(0.0, abs=1e-10)
    # the generic numerical locator (used for new laws) finds the closed form
    assert HealingMeltingLaw.hopf_velocity(law, tau, alpha) == pytest.approx(vh, rel=1e-9)
    lam = law.eigenvalues(tau, alpha, vh)
    assert abs(lam[0].real) < 1e-10 and lam[0].imag != 0
    assert HealingMeltingLaw.hopf_period(law, tau, alpha) == pytest.approx(
        law.hopf_period(tau, alpha), rel=1e-9
    )


def test_growth_rate_slopes():
    """gamma = Tr J/2 falls through zero at V_H with the slopes of eqs. (15), (23).

    Measured: for model II the slope is -alpha^2 tau theta_ss^3 as in eq. (23); for
    model I it is -alpha (alpha tau - 1)/2, half of what eq. (15) prints (eq. (15)
    is consistent with gamma = Tr J rather than Tr J/2).
    """
    tau, alpha = 0.11667, 28.571
    for law, slope in (
        (MODEL_I, -alpha * (alpha * tau - 1) / 2),
        (MODEL_II, None),
    ):
        vh = law.hopf_velocity(tau, alpha)
        dv = 1e-7
        g = [0.5 * np.trace(np.array(law.jacobian(tau, alpha, vh + s * dv))) for s in (-1, 1)]
        measured = (g[1] - g[0]) / (2 * dv)
        if slope is None:
            th = law.steady_state(tau, alpha, vh)
            slope = -(alpha**2) * tau * th**3
        assert measured == pytest.approx(slope, rel=1e-5)


def test_hopf_periods_of_the_paper():
    for k in (700.0, 3500.0, 35000.0):
        nd = MODEL_I.dimensionless(PAPER_PARAMETERS, k)
        assert MODEL_I.hopf_period(nd.tau, nd.alpha) == pytest.approx(9.6, abs=0.01)
    nd = MODEL_II.dimensionless(PAPER_PARAMETERS, 700.0)
    assert MODEL_II.hopf_period(nd.tau, nd.alpha) == pytest.approx(0.96, abs=0.005)


def test_no_hopf_above_k_max():
    nd = MODEL_II.dimensionless(PAPER_PARAMETERS, 7.1e4)
    assert math.isnan(MODEL_II.hopf_velocity(nd.tau, nd.alpha))
    nd = MODEL_I.dimensionless(PAPER_PARAMETERS, 7.1e4)
    assert math.isnan(MODEL_I.hopf_velocity(nd.tau, nd.alpha))
