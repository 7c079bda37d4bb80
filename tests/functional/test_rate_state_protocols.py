"""Laboratory protocols on the dry laws against their stiff-machine closed forms.

On a machine much stiffer than the friction (k >> a/Dc, here k Dc/a = 2e5) the slider
follows the load point: a velocity step's direct effect is a ln(v2/v1) and its new
steady state (a - b) ln(v2/v1); in a hold the slip velocity collapses, so the aging
state heals as theta0 + t and the peak on reload is b ln(theta_hold/theta0)."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from calib.errors import InputError
from calib.simulation.rsf_protocols import healing_curve, slide_hold_slide, velocity_steps

STIFF = {"mu0": 0.6, "a": 0.005, "b": 0.01, "Dc": 1e-5, "k": 1e8}


def test_velocity_steps_up_and_down_on_a_stiff_machine():
    velocities = [1e-6, 1e-5, 1e-6, 1e-4, 3e-5]
    result = velocity_steps("aging", STIFF, velocities, 200.0)
    assert len(result.steps) == 4
    for step, (v1, v2) in zip(result.steps, itertools.pairwise(velocities), strict=True):
        ratio = math.log(v2 / v1)
        assert (step.v_before, step.v_after) == (v1, v2)
        assert step.direct_effect == pytest.approx(0.005 * ratio, rel=1e-3)
        assert step.steady_change == pytest.approx(-0.005 * ratio, abs=1e-15)
        assert step.mu_end - step.mu_before == pytest.approx(-0.005 * ratio, abs=1e-9)
        assert 0 < step.t_peak - step.t_step < 1e-3  # the direct effect is immediate
    assert result.trajectory.t[-1] == 1000.0


def test_velocity_steps_from_another_start_and_bad_requests():
    result = velocity_steps("prz", STIFF, [1e-5], 100.0, v_init=1e-6)
    assert len(result.steps) == 1 and result.steps[0].v_before == 1e-6
    with pytest.raises(InputError, match="one duration per velocity"):
        velocity_steps("aging", STIFF, [1e-6, 1e-5], [1.0, 2.0, 3.0])
    with pytest.raises(InputError, match="velocities must be > 0"):
        velocity_steps("aging", STIFF, [1e-6, 0.0], 10.0)


@pytest.mark.parametrize("hold", [10.0, 100.0, 1000.0])
def test_slide_hold_slide_on_a_stiff_machine_heals_as_the_aging_law_at_rest(hold):
    shs = slide_hold_slide("aging", STIFF, hold, v_slide=1e-6)
    theta0 = 1e-5 / 1e-6
    assert shs.mu_steady == pytest.approx(0.6, abs=1e-12)
    assert shs.theta_end_of_hold[0] == pytest.approx(theta0 + hold, rel=1e-4)
    assert shs.peak == pytest.approx(0.01 * math.log(shs.theta_end_of_hold[0] / theta0), abs=1e-6)
    assert shs.relaxation > 0 and shs.t_min == pytest.approx(hold)  # lowest at reload
    assert shs.t_peak > hold


def test_the_slip_law_does_not_heal_at_rest():
    shs = slide_hold_slide("slip", STIFF | {"a": 0.012}, 1000.0, v_slide=1e-6)
    aging = slide_hold_slide("aging", STIFF | {"a": 0.012}, 1000.0, v_slide=1e-6)
    assert abs(shs.theta_end_of_hold[0] / 10.0 - 1) < 0.05
    assert shs.peak < 0.1 * aging.peak


def test_healing_rate_is_the_closed_form_slope():
    holds = [10.0, 100.0, 1000.0, 1e4]
    curve = healing_curve("aging", STIFF, holds, v_slide=1e-6, fit_range=(100.0, 1e4))
    assert curve.fit.tolist() == [False, True, True, True]
    # the closed form b ln((theta0 + t)/theta0) fitted the same way
    x = np.log10(holds[1:])
    predicted = 0.01 * np.log((10.0 + np.array(holds[1:])) / 10.0)
    slope = np.polyfit(x, predicted, 1)[0]
    assert curve.beta_heal == pytest.approx(slope, rel=1e-4)
    assert curve.beta_heal == pytest.approx(0.01 * math.log(10), rel=0.03)
    assert np.all(np.diff(curve.peak) > 0) and curve.theta_end_of_hold.shape == (4, 1)
    with pytest.raises(InputError, match="at least two holds"):
        healing_curve("aging", STIFF, holds, fit_range=(1e5, 1e6))
