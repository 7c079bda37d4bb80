"""Parameter recovery from seeded synthetic data made by the core simulation."""

from __future__ import annotations

import numpy as np
import pytest

from calib.analysis.phase import phase_point
from calib.estimators import fit_least_squares
from calib.laws import MODEL_II, FrictionParameters
from calib.observables import CriticalVelocities
from calib.problem import Problem

KS = np.geomspace(300.0, 6.0e4, 12)


def synthetic_up_table(law, tau, alpha, noise, seed, ks=KS):
    """V_c(up) by the fast simulation method at each k, with relative Gaussian noise."""
    params = FrictionParameters(tau=tau, alpha=alpha)
    rng = np.random.default_rng(seed)
    truth = np.array([phase_point(law, params, k).Vc_up for k in ks])
    ok = np.isfinite(truth)
    vc = truth[ok] * (1 + noise * rng.standard_normal(ok.sum()))
    return CriticalVelocities(ks[ok], vc, noise * truth[ok], np.ones(ok.sum(), bool))


def problem(data, stage):
    return Problem(MODEL_II, (data,), stage=stage)


def test_refined_fit_removes_the_closed_form_bias_of_model_II():
    """Measured: eq. (25) fitted to V_c(up) data biases tau; the simulation does not."""
    tau, alpha = 2.0, 1e6
    # 0.5 % noise: the ~8 % bias of the closed form stands out of the statistical error
    data = synthetic_up_table("II", tau, alpha, noise=0.005, seed=11)
    analytic = fit_least_squares(problem(data, "analytic"), profile=False)
    refined = fit_least_squares(problem(data, "simulation"), start=analytic.x)
    # closed form: tau biased low by many standard errors, and a bad chi^2
    assert analytic["tau"].value < tau
    assert abs(analytic["tau"].value - tau) > 3 * analytic["tau"].stderr
    assert analytic.chi2 > 3 * data.n
    # refined on the simulation: tau and alpha within their uncertainty, chi^2 ~ n
    assert abs(refined["tau"].value - tau) < 2.5 * refined["tau"].stderr
    assert abs(refined["alpha"].value - alpha) < 2.5 * refined["alpha"].stderr
    assert refined.chi2 < 2.5 * data.n


@pytest.mark.parametrize(("tau", "alpha"), [(1.0, 2e6), (5.0, 5e5)])
def test_refined_fit_recovers_other_parameter_sets(tau, alpha):
    k_max = MODEL_II.k_max(FrictionParameters(tau=tau, alpha=alpha))
    ks = np.geomspace(200.0, 0.9 * k_max, 10)
    data = synthetic_up_table("II", tau, alpha, noise=0.03, seed=5, ks=ks)
    fit = fit_least_squares(problem(data, "simulation"))
    assert abs(fit["tau"].value - tau) < 3 * fit["tau"].stderr
    assert abs(fit["alpha"].value - alpha) < 3 * fit["alpha"].stderr


@pytest.mark.slow
def test_refined_intervals_cover_the_truth():
    """Over seeded replicas, the profile-likelihood 95 % intervals cover tau ~95 % of the time."""
    tau, alpha = 2.0, 1e6
    covered = []
    for seed in range(40):
        data = synthetic_up_table("II", tau, alpha, noise=0.03, seed=1000 + seed)
        fit = fit_least_squares(problem(data, "simulation"))
        lo, hi = fit["tau"].ci95
        covered.append(lo <= tau <= hi)
    # binomial(40, 0.95): P(covered <= 33) ~ 1.4 %; an honest 95 % interval passes
    assert sum(covered) >= 34
