"""Stop-start tables in the posterior: the surrogate against direct simulation."""

from __future__ import annotations

import math

import numpy as np
import pytest

from calib.laws import MODEL_II, PAPER_PARAMETERS
from calib.observables import StopStartSpikes
from calib.problem import Problem
from calib.simulation.protocols import stop_start

HELD = {"load": 0.1, "beta": 6e4, "theta_m": 0.0, "theta_M": 1.0, "mass": 0.0}


@pytest.fixture(scope="module")
def spikes():
    t = np.geomspace(0.5, 200.0, 10)
    truth = stop_start("II", PAPER_PARAMETERS, 3500.0, 5e-7, t).spike
    err = np.full(t.size, 0.02 * truth.max())
    obs = StopStartSpikes(t, truth, err, 3500.0, 5e-7)
    # the box and spacing calib fit uses: +-0.6 decade in tau, +-0.3 in alpha, 49 x 25
    lt, la = math.log10(2.0), 6.0
    box = (("log10_tau", lt - 0.6, lt + 0.6), ("log10_alpha", la - 0.3, la + 0.3))
    return obs.with_surrogate(MODEL_II, HELD, box, shape=(49, 25))


def test_surrogate_is_exact_on_nodes_and_reports_its_error_between_them(spikes):
    sg = spikes.surrogate
    node = HELD | {"tau": 10 ** sg.axes[0][10], "alpha": 10 ** sg.axes[1][5]}
    assert spikes.surrogate_error(MODEL_II, node) < 1e-9
    # between nodes the sharp onset in tau limits any grid (measured: 2-4 % of the largest
    # spike with nodes 0.025 apart in log10 tau); fits therefore report this check at
    # their posterior median and warn when it exceeds a third of the data's noise
    lt, la = math.log10(2.0) + 0.006, 6.0 + 0.007
    p = PAPER_PARAMETERS.replace(tau=10**lt, alpha=10**la)
    direct = stop_start("II", p, 3500.0, 5e-7, spikes.stop_time).spike
    values = HELD | {"tau": 10**lt, "alpha": 10**la}
    approx = spikes.predict(MODEL_II, {k: np.atleast_1d(v) for k, v in values.items()}, "")[0]
    expected = np.max(np.abs(approx - direct)) / spikes.spike.max()
    assert spikes.surrogate_error(MODEL_II, values) == pytest.approx(expected, rel=1e-9)
    assert 0 < expected < 0.1


def test_likelihood_peaks_at_the_truth(spikes):
    problem = Problem(MODEL_II, (spikes,))
    truth = np.array([math.log10(2.0), 6.0])
    others = np.array([[math.log10(1.5), 6.0], [math.log10(3.0), 6.0], [math.log10(2.0), 6.3]])
    assert problem(truth) > np.max(problem(others))
    assert problem.chi2(truth) < 0.5  # noise-free data: the surrogate error alone
