"""Stop-start tables in the posterior: the surrogate against direct simulation."""

from __future__ import annotations

import math

import numpy as np
import pytest

from calib.likelihood import (
    FixedParameters,
    ParameterLayout,
    StopStartLogLikelihood,
    StopStartObservations,
    StopStartSurrogate,
)
from calib.models import PAPER_PARAMETERS
from calib.simulate.protocols import stop_start


@pytest.fixture(scope="module")
def surrogate():
    t = np.geomspace(0.5, 200.0, 10)
    truth = stop_start("II", PAPER_PARAMETERS, 3500.0, 5e-7, t).spike
    err = np.full(t.size, 0.02 * truth.max())
    obs = StopStartObservations(t, truth, err, 3500.0, 5e-7)
    # the box and spacing calib fit uses: +-0.6 decade in tau, +-0.3 in alpha, 49 x 25
    lt, la = np.log10(2.0), 6.0
    return StopStartSurrogate(
        "II", obs, FixedParameters(), (lt - 0.6, lt + 0.6), (la - 0.3, la + 0.3), shape=(49, 25)
    )


def test_surrogate_is_exact_on_nodes_and_reports_its_error_between_them(surrogate):
    assert surrogate.check(surrogate.log_tau[10], surrogate.log_alpha[5]) < 1e-9
    # between nodes the sharp onset in tau limits any grid (measured: 2-4 % of the largest
    # spike with nodes 0.025 apart in log10 tau); fits therefore report this check at
    # their posterior median and warn when it exceeds a third of the data's noise
    lt, la = math.log10(2.0) + 0.006, 6.0 + 0.007
    p = PAPER_PARAMETERS.replace(tau=10**lt, alpha=10**la)
    direct = stop_start("II", p, 3500.0, 5e-7, surrogate.obs.stop_time).spike
    expected = np.max(np.abs(surrogate.predict(lt, la)[0] - direct)) / surrogate.obs.spike.max()
    assert surrogate.check(lt, la) == pytest.approx(expected, rel=1e-9)
    assert 0 < expected < 0.1


def test_likelihood_peaks_at_the_truth(surrogate):
    ll = StopStartLogLikelihood(surrogate, ParameterLayout(("log10_tau", "log10_alpha")))
    truth = np.array([math.log10(2.0), 6.0])
    others = np.array([[math.log10(1.5), 6.0], [math.log10(3.0), 6.0], [math.log10(2.0), 6.3]])
    assert ll(truth) > np.max(ll(others))
    assert ll.chi2(truth) < 0.5  # noise-free data: the surrogate error alone
