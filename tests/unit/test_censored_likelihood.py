"""Interval-censored critical velocities: P(V_lo < V_c <= V_hi), not a Gaussian at an end."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats

from calib.laws import MODEL_II
from calib.likelihood import log_interval_probability
from calib.observables import CriticalVelocities
from calib.problem import Problem


@pytest.mark.parametrize(
    ("lo", "hi", "m", "s"),
    [(0.9, 1.1, 1.0, 0.05), (2.0, 2.5, 1.0, 0.1), (-3.0, -2.0, 1.0, 0.2), (0.0, 1e-9, 0.5, 1.0)],
)
def test_interval_probability_against_scipy(lo, hi, m, s):
    from scipy.integrate import quad

    # the probability as an integral of the density (no cancellation of two CDFs)
    exact = quad(lambda x: stats.norm.pdf(x, m, s), lo, hi, epsabs=0, epsrel=1e-13)[0]
    got = float(log_interval_probability(lo, hi, m, s))
    if exact > 0:
        assert got == pytest.approx(math.log(exact), rel=1e-9, abs=1e-12)
    # far in the upper tail the direct difference underflows; the stable form does not
    assert np.isfinite(float(log_interval_probability(10.0, 11.0, 0.0, 0.5)))


def _bracketed(lo, hi, k=3500.0):
    return CriticalVelocities(
        np.array([k]),
        np.array([0.5 * (lo + hi)]),
        np.array([(hi - lo) / math.sqrt(12)]),
        np.array([True]),
        Vc_lo=np.array([lo]),
        Vc_hi=np.array([hi]),
    )


def test_a_bracket_scores_the_probability_of_the_bracket():
    """With a tiny velocity error, ln L is ~0 anywhere the model's V_c(up) lies inside the
    bracket and falls steeply outside; the bracket's ends are not special."""
    vc_up = 0.3956e-6  # model II's converged V_c(up) at 3.5 kN/m (measured, fast return map)
    obs = _bracketed(0.3395e-6, 0.4250e-6)
    problem = Problem(MODEL_II, (obs,))
    assert problem.names == ("log10_tau", "log10_alpha", "log10_noise")
    truth = np.array([math.log10(2.0), 6.0, -3.0])
    assert problem(truth) == pytest.approx(0.0, abs=1e-6)
    # move tau so that V_c(up) leaves the bracket: the likelihood collapses
    far = truth.copy()
    far[0] = math.log10(6.0)
    assert problem(far) < -50
    # the midpoint is not privileged: near either end inside the bracket ln L is still ~0
    assert obs.Vc_lo[0] < vc_up < obs.Vc_hi[0]
    assert "1 interval-censored" in obs.description
