"""healing_rate: the least-squares slope in log10(hold time), weighted and not."""

import math

import numpy as np
import pytest

from calib.errors import InputError
from calib.simulation.rsf_protocols import has_healing_rate, healing_rate


def test_equal_errors_give_the_closed_form_slope_error():
    th = np.array([1.0, 10.0, 100.0, 1000.0])
    peak = 0.002 + 0.01 * np.log10(th) + np.array([1e-4, -2e-4, 1.5e-4, -0.5e-4])
    beta, err = healing_rate(th, peak, [3e-4] * 4)
    x = np.log10(th)
    sxx = float(np.sum((x - x.mean()) ** 2))
    assert beta == pytest.approx(float(np.sum((x - x.mean()) * peak)) / sxx, rel=1e-12)
    assert err == pytest.approx(3e-4 / math.sqrt(sxx), rel=1e-12)


def test_weights_favour_the_precise_holds_and_zero_errors_fall_back_to_the_scatter():
    th = [10.0, 100.0, 1000.0]
    peak = [0.0, 0.01, 0.03]
    # the first two precise: the slope is nearly that between them
    beta, _ = healing_rate(th, peak, [1e-6, 1e-6, 1e-1])
    assert beta == pytest.approx(0.01, rel=1e-6)
    unweighted, err = healing_rate(th, peak)
    assert (unweighted, err) == healing_rate(th, peak, [0.0, 0.0, 0.0])
    assert unweighted == pytest.approx(0.015) and err > 0


def test_bad_hold_times_are_refused_with_every_problem():
    with pytest.raises(InputError, match=r"spanning at least 0.01 decades.*> 0 s"):
        healing_rate([-1.0, -1.0], [0.0, 0.1])


def test_holds_of_one_length_have_no_healing_rate():
    # three 10 s holds, their lengths rounded differently by the sampling
    assert not has_healing_rate([10.0, 10.0 + 1e-9, 10.1])
    assert has_healing_rate([10.0, 30.0])
    with pytest.raises(InputError, match="spanning"):
        healing_rate([10.0, 10.0 + 1e-9, 10.1], [0.01, 0.011, 0.0105])


def test_two_unweighted_holds_give_no_error():
    beta, err = healing_rate([10.0, 100.0], [0.01, 0.02])
    assert beta == pytest.approx(0.01) and math.isnan(err)
