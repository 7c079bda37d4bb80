"""The stop-start estimators on independent synthetic tables (other tau, k, V, noise).

Each table is made by :func:`calib.synth.synth_stop_start` (the simulated protocol plus
unclipped Gaussian noise, so small spikes come out negative) at parameters that none of
the estimators is told; the estimators get alpha and the headers (as from a V_c fit) or,
for the joint fit, nothing but the headers. Requirements: the simulation-based tau within
10 % of the truth with its 95 % interval covering it; tau and alpha fitted jointly within
10 %; tau from the simulated onset within its own error of the truth; tau from t* (the
paper's estimator) shown to be biased, as measured.
"""

from __future__ import annotations

import numpy as np
import pytest

from calib.estimators import (
    fit_stop_start_onset,
    fit_stop_start_simulation,
    tau_from_onset,
    tau_from_onset_calibrated,
)
from calib.laws import MODEL_II
from calib.observables import StopStartSpikes
from calib.synth import synth_stop_start

#: tau (s), alpha (1/m), k (N/m), V (m/s), noise (N), stops (lo s, hi s, n), seed
CASES = {
    "issue-13 user table": (3.0, 1e6, 3000.0, 0.6e-6, 0.2e-3, (0.2, 30.0, 14), 5),
    "small spikes, noisy": (1.5, 1e6, 5000.0, 1.0e-6, 0.5e-3, (0.1, 20.0, 16), 7),
    "slow healing, soft": (6.0, 5e5, 1500.0, 0.3e-6, 0.1e-3, (0.5, 100.0, 14), 9),
    "stiff, long stops": (10.0, 1e6, 8000.0, 0.2e-6, 0.3e-3, (1.0, 200.0, 16), 13),
}


def table(case):
    tau, alpha, k, V, noise, (lo, hi, n), seed = CASES[case]
    truth = MODEL_II.family_parameters({"tau": tau, "alpha": alpha})
    s = synth_stop_start(MODEL_II, truth, k, V, np.geomspace(lo, hi, n), noise=noise, seed=seed)
    return truth, StopStartSpikes(s.stop_time, s.spike, s.spike_err, k, V)


def test_the_tables_include_negative_spikes():
    negative = [np.count_nonzero(table(c)[1].spike < 0) for c in CASES]
    assert sum(negative) >= 5 and negative[0] == 2


@pytest.mark.parametrize("case", list(CASES))
def test_simulation_based_tau_with_alpha_from_elsewhere(case):
    truth, spikes = table(case)
    start = truth.replace(tau=1.0)  # the fit is told alpha, not tau
    tau, chi2, alpha = fit_stop_start_simulation(spikes, MODEL_II, start)
    assert alpha is None
    assert abs(tau.value / truth.tau - 1) < 0.10
    lo, hi = tau.ci95
    assert lo < truth.tau < hi
    # a good fit: chi^2 of the order of the number of points
    assert chi2 < 3 * spikes.n


@pytest.mark.parametrize("case", ["issue-13 user table", "stiff, long stops"])
def test_simulation_based_tau_and_alpha_jointly(case):
    truth, spikes = table(case)
    start = truth.replace(tau=1.0, alpha=1e6 if truth.alpha != 1e6 else 3e5)
    tau, _, alpha = fit_stop_start_simulation(spikes, MODEL_II, start, alpha=True)
    assert abs(tau.value / truth.tau - 1) < 0.10
    assert abs(alpha.value / truth.alpha - 1) < 0.10


@pytest.mark.parametrize("case", list(CASES))
def test_tau_from_the_simulated_onset(case):
    truth, spikes = table(case)
    onset, onset_err, amplitude, _, _ = fit_stop_start_onset(
        spikes.stop_time, spikes.spike, spikes.spike_err
    )
    tau, err, _ = tau_from_onset_calibrated(
        spikes, MODEL_II, truth.replace(tau=1.0), onset, onset_err, amplitude
    )
    # the onset lies between two stop times 45-60 % apart: its error says so
    assert abs(tau - truth.tau) < 2 * err
    assert abs(tau / truth.tau - 1) < 0.15


def test_tau_from_t_star_is_biased_on_the_user_table():
    """The paper's estimator (t* = tau_N) on the issue's table: measured 5.65 s -- it is
    kept beside the others, labelled, not as the estimate."""
    truth, spikes = table("issue-13 user table")
    onset, onset_err, *_ = fit_stop_start_onset(spikes.stop_time, spikes.spike, spikes.spike_err)
    tau, _, _ = tau_from_onset(onset, onset_err, MODEL_II, truth, spikes.V)
    assert tau / truth.tau > 1.5


@pytest.mark.slow
@pytest.mark.timeout(900)
def test_joint_posterior_of_an_independent_pair_covers_the_truth(tmp_path):
    """The issue's setting end to end: a V_c(up) table and a stop-start table with negative
    spikes, both simulated at tau = 3 s (not the shipped files' 2 s), fitted by model II:
    the 95 % intervals cover the truth, the fast likelihood is within 0.1 nat of the
    exact one at posterior draws, and nested sampling agrees with the ladder."""
    from calib.fitting import FitSettings, fit
    from calib.io import write_stop_start, write_vc_table
    from calib.synth import synth_vc_table

    truth, spikes = table("issue-13 user table")
    assert np.any(spikes.spike < 0)
    vc = synth_vc_table(MODEL_II, truth, np.geomspace(300.0, 6e4, 12), noise=0.03, seed=6)
    write_vc_table(tmp_path / "vc.csv", vc.k, vc.Vc, vc.Vc_err, list(vc.direction))
    write_stop_start(
        tmp_path / "ss.csv",
        spikes.stop_time,
        spikes.spike,
        spikes.spike_err,
        k=spikes.k,
        V=spikes.V,
    )
    result = fit([tmp_path / "vc.csv", tmp_path / "ss.csv"], FitSettings(models=("II",)))
    model = result.models["II"]
    for name, value in (("tau", truth.tau), ("alpha", truth.alpha)):
        p = model.parameters[name]
        assert p.q025 < value < p.q975, name
    assert model.converged
    extra = model.diagnostics.extra
    assert extra["exact_likelihood_check"]["max_abs_difference"] < 0.1
    assert extra["nested_sampling"]["agree"]
    ss = next(s for s in result.stop_start if s.model == "II")
    assert abs(ss.tau_simulation.value / truth.tau - 1) < 0.10
