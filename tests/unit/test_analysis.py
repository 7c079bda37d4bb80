"""Closed forms of the bifurcation analysis (Batista & Carlson 1998, Sec. III and App.)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import brentq

from calib.laws import MODEL_I, MODEL_II, PAPER_PARAMETERS, FrictionParameters, get_law
from calib.laws.healing_melting import lyapunov_coefficient_numeric, unstable_cycle_radius

UM = 1e-6


def hopf_velocity(law, tau, alpha, k, **kw):
    """V_H in m/s from the law's closed form (through its dimensionless reduction)."""
    return get_law(law).hopf_velocity_si(FrictionParameters(tau=tau, alpha=alpha, **kw), k)


def printed_hopf(law, tau, alpha, k, **kw):
    return get_law(law).printed_hopf_velocity(tau, alpha, k, **kw)


def test_paper_hopf_velocities_at_3p5_kN_per_m():
    assert hopf_velocity("I", 2.0, 1e6, 3500.0) == pytest.approx(0.475 * UM, rel=1e-4)
    assert hopf_velocity("II", 2.0, 1e6, 3500.0) == pytest.approx(0.3639 * UM, rel=2e-4)


@pytest.mark.parametrize("law", ["I", "II"])
def test_k_max_of_the_paper(law):
    kmax = get_law(law).k_max(FrictionParameters(tau=2.0, alpha=1e6))
    assert kmax == pytest.approx(7.0e4, rel=1e-12)
    assert hopf_velocity(law, 2.0, 1e6, kmax * (1 - 1e-9)) >= 0
    assert math.isnan(hopf_velocity(law, 2.0, 1e6, kmax * 1.001))


@pytest.mark.parametrize("law", ["I", "II"])
def test_general_forms_reduce_to_printed_at_theta_M_1(law):
    k = np.geomspace(100, 6e4, 25)
    general = hopf_velocity(law, 2.0, 1e6, k)
    printed = printed_hopf(law, 2.0, 1e6, k)
    assert np.allclose(general, printed, rtol=1e-12)


def _dimensional_trace_zero(law_name, p: FrictionParameters, k: float) -> float:
    """Tr J of the dimensional (F, theta) system by finite differences; its zero in V."""
    exponent = 0.0 if law_name == "I" else 1.0

    def rhs(x, V):
        F, th = x
        slip = (F - p.load * th) / p.beta
        phi = th - p.theta_m
        dth = phi * ((p.theta_M - th) / p.tau - p.alpha * phi**exponent * slip)
        return np.array([k * (V - slip), dth])

    def trace(V):
        # steady state: slip = V, theta from the rate equation (solved numerically)
        def rate(th):
            phi = th - p.theta_m
            return (p.theta_M - th) / p.tau - p.alpha * phi**exponent * V

        th = brentq(rate, p.theta_m + 1e-14, p.theta_M)
        x0 = np.array([p.load * th + p.beta * V, th])
        h = np.array([1e-7 * x0[0], 1e-9])
        tr = 0.0
        for i in range(2):
            e = np.zeros(2)
            e[i] = h[i]
            tr += (rhs(x0 + e, V)[i] - rhs(x0 - e, V)[i]) / (2 * h[i])
        return tr

    # model I: stay below the trap velocity Delta/(alpha tau) where theta_ss > theta_m
    v_hi = 0.99 * (p.theta_M - p.theta_m) / (p.alpha * p.tau) if law_name == "I" else 5e-6
    return brentq(trace, 1e-9, v_hi, xtol=1e-16)


@pytest.mark.parametrize("law", ["I", "II"])
@pytest.mark.parametrize(("theta_m", "theta_M"), [(0.0, 1.0), (0.0, 2.0), (0.3, 1.5)])
def test_general_hopf_forms_match_dimensional_trace_zero(law, theta_m, theta_M):
    p = FrictionParameters(tau=2.0, alpha=1e6, theta_m=theta_m, theta_M=theta_M)
    k = 3500.0
    numeric = _dimensional_trace_zero(law, p, k)
    general = get_law(law).hopf_velocity_si(p, k)
    assert general == pytest.approx(numeric, rel=1e-6)
    if (theta_m, theta_M) == (0.0, 2.0):
        # the printed (17)/(25) are off by about a factor 2 here (they hold only for theta_M = 1)
        printed = printed_hopf(law, p.tau, p.alpha, k, theta_M=theta_M)
        assert abs(printed / numeric - 1) > 0.5


def test_lyapunov_coefficient_model_II_corrected():
    nd = MODEL_II.dimensionless(PAPER_PARAMETERS, 3500.0)
    a1 = MODEL_II.lyapunov_coefficient(nd.tau, nd.alpha)
    assert a1 == pytest.approx(102.55, abs=0.01)
    printed = nd.alpha / 8 * (3 / nd.tau - 1)
    assert printed == pytest.approx(88.27, abs=0.01)
    assert lyapunov_coefficient_numeric(MODEL_II, nd.tau, nd.alpha) == pytest.approx(a1, rel=1e-6)


@pytest.mark.parametrize(("tau", "alpha"), [(10.0, 5.0), (0.5, 8.0), (3.0, 2.0), (0.02, 150.0)])
def test_lyapunov_numeric_equals_corrected_form_and_is_positive(tau, alpha):
    if not MODEL_II.hopf_velocity(tau, alpha) > 0:
        pytest.skip("no Hopf point")
    a1 = lyapunov_coefficient_numeric(MODEL_II, tau, alpha)
    assert a1 == pytest.approx(3 * alpha / 8 * (1 + 1 / tau), rel=1e-5)
    assert a1 > 0


def test_lyapunov_model_I_vanishes_at_leading_order():
    nd = MODEL_I.dimensionless(PAPER_PARAMETERS, 3500.0)
    a1 = lyapunov_coefficient_numeric(MODEL_I, nd.tau, nd.alpha)
    assert abs(a1) < 1e-6 * nd.alpha


def test_t_star_is_the_logistic_midpoint():
    tau, theta0 = 2.0, 0.1
    ts = MODEL_II.t_star(tau, theta0)
    # logistic healing theta' = theta (1 - theta)/tau passes 1/2 at t*
    theta = 1.0 / (1.0 + (1 - theta0) / theta0 * math.exp(-ts / tau))
    assert theta == pytest.approx(0.5, abs=1e-12)
    # general bounds
    ts2 = MODEL_I.t_star(tau, 0.4, theta_m=0.2, theta_M=1.2)
    assert ts2 == pytest.approx(tau / 1.0 * math.log((1.2 - 0.4) / (0.4 - 0.2)))


def test_unstable_cycle_amplitude_estimate():
    nd = MODEL_II.dimensionless(PAPER_PARAMETERS, 3500.0)
    vh = MODEL_II.hopf_velocity(nd.tau, nd.alpha)
    r = unstable_cycle_radius(MODEL_II, nd.tau, nd.alpha, vh + 2e-5)
    assert r == pytest.approx(0.0018977, rel=1e-4)
    assert math.isnan(unstable_cycle_radius(MODEL_II, nd.tau, nd.alpha, vh - 2e-5))


def test_steady_state_theta_dimensional():
    V = 0.2e-6
    p = FrictionParameters(tau=2.0, alpha=1e6)
    th1 = MODEL_I.steady_state_theta(p, V)
    assert th1 == pytest.approx(1 - 1e6 * 2.0 * V)
    th2 = MODEL_II.steady_state_theta(p, V)
    assert th2 == pytest.approx(1 / (1 + 1e6 * 2.0 * V))
    # theta_M != 1: the product alpha tau V Delta^(p - 1) sets the state (module docstring)
    q = FrictionParameters(tau=2.0, alpha=1e6, theta_m=0.2, theta_M=1.7)
    th = MODEL_II.steady_state_theta(q, V)
    phi = th - q.theta_m
    assert (q.theta_M - th) / q.tau == pytest.approx(q.alpha * phi * V, rel=1e-12)


@pytest.mark.parametrize("law", ["I", "II"])
def test_k_max_closed_form_against_the_numerical_default(law):
    from calib.laws.healing_melting import HealingMeltingLaw

    p = FrictionParameters(tau=0.7, alpha=3e6, theta_M=1.4)
    closed = get_law(law).k_max(p)
    assert closed > 0
    numeric = HealingMeltingLaw.k_max(get_law(law), p)
    assert numeric == pytest.approx(closed, rel=1e-9)
    # steady sliding stable at every k: both say 0
    stable = FrictionParameters(tau=0.7, alpha=3e5)
    assert get_law(law).k_max(stable) == 0.0 == HealingMeltingLaw.k_max(get_law(law), stable)
