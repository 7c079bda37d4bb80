"""Estimators on seeded synthetic data with known parameters."""

from __future__ import annotations

import math

import numpy as np
import pytest

from calib.errors import CalibError
from calib.estimators import fit_least_squares, fit_power_law, fit_stop_start_onset, tau_from_onset
from calib.laws import MODEL_II, FrictionParameters, get_law
from calib.observables import CriticalVelocities
from calib.problem import Problem

KS = np.geomspace(300.0, 6.0e4, 12)


def problem(law, data, stage="analytic"):
    return Problem(get_law(law), (data,), stage=stage)


def _hopf_table(law, tau, alpha, noise, rng, up=True):
    vh = get_law(law).hopf_velocity_si(FrictionParameters(tau=tau, alpha=alpha), KS)
    vc = vh * (1.0 + noise * rng.standard_normal(KS.size))
    return CriticalVelocities(KS, vc, noise * vh, np.full(KS.size, up))


@pytest.mark.parametrize("law", ["I", "II"])
@pytest.mark.parametrize(("tau", "alpha"), [(2.0, 1e6), (0.5, 3e6)])
def test_closed_form_fit_recovers_parameters_of_closed_form_data(law, tau, alpha, rng):
    data = _hopf_table(law, tau, alpha, 0.02, rng, up=False)
    fit = fit_least_squares(problem(law, data))
    assert abs(fit["tau"].value - tau) < 4 * fit["tau"].stderr
    assert abs(fit["alpha"].value - alpha) < 4 * fit["alpha"].stderr
    assert fit.chi2 < 3 * data.n
    lo, hi = fit["tau"].ci95
    assert lo < fit["tau"].value < hi


def test_fit_without_errors_estimates_relative_noise(rng):
    data = _hopf_table("II", 2.0, 1e6, 0.05, rng)
    data = CriticalVelocities(data.k, data.Vc, None, data.up)
    fit = fit_least_squares(problem("II", data))
    assert 0.02 < fit.noise < 0.1
    assert fit.chi2 == pytest.approx(data.n - 2, rel=1e-6)


def test_unidentifiable_inputs_are_clear_errors():
    one = CriticalVelocities(np.array([3500.0]), np.array([4e-7]), None, np.array([True]))
    with pytest.raises(CalibError, match="at least 2 stiffnesses"):
        fit_least_squares(problem("II", one))
    same_k = CriticalVelocities(
        np.array([3500.0, 3500.0]), np.array([4e-7, 4.1e-7]), None, np.array([True, True])
    )
    with pytest.raises(CalibError, match="at least 2 stiffnesses"):
        fit_least_squares(problem("II", same_k))


def test_points_above_k_max_are_flagged(rng):
    data = _hopf_table("I", 2.0, 1e6, 0.02, rng, up=False)
    k = np.append(data.k, 2.0e5)
    vc = np.append(data.Vc, 1e-8)
    flagged = CriticalVelocities(k, vc, np.append(data.Vc_err, 1e-9), np.append(data.up, False))
    fit = fit_least_squares(problem("I", flagged), profile=False)
    assert any("2e+05" in f for f in fit.flagged)


def test_power_law_recovers_exponent(rng):
    k = np.geomspace(100, 1e4, 10)
    vc = 3e-3 * k**-1.7 * (1 + 0.02 * rng.standard_normal(k.size))
    pl = fit_power_law(CriticalVelocities(k, vc, 0.02 * vc, np.ones(k.size, bool)))
    assert pl.gamma.value == pytest.approx(1.7, abs=4 * pl.gamma.stderr)
    assert pl.gamma.ci95[0] < 1.7 < pl.gamma.ci95[1]


def test_stop_start_onset_and_tau_from_t_star(rng):
    # a clean step at tau_N = 3 s in ln(stop time)
    t = np.geomspace(0.1, 100, 25)
    spike = 5e-3 / (1 + np.exp(-(np.log(t) - np.log(3.0)) / 0.2))
    spike += 5e-5 * rng.standard_normal(t.size)
    onset, err, _, _, _ = fit_stop_start_onset(t, spike, np.full(t.size, 5e-5))
    assert onset == pytest.approx(3.0, abs=4 * err)
    # invert eq. (5) with theta_0 = theta_ss(V) for model II; t*(tau) = onset again
    params = FrictionParameters(tau=1.0, alpha=1e6)
    tau, tau_err, th0 = tau_from_onset(onset, err, MODEL_II, params, 5e-7)
    theta_ss = 1.0 / (1.0 + 1e6 * tau * 5e-7)  # eq. (21), dimensional at theta_M = 1
    assert th0 == pytest.approx(theta_ss, rel=1e-12)
    t_star = tau * math.log((1 - th0) / th0)  # eq. (5)
    assert t_star == pytest.approx(onset, rel=1e-8)
    assert tau_err > 0 and math.isfinite(tau_err)
