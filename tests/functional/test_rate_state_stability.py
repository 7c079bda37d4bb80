"""Linear stability of the dry laws against simulation: runs just above and just below
k_c, the growth rate and period of small oscillations, and bounded stick slip with
radiation damping or mass."""

from __future__ import annotations

import math

import numpy as np
import pytest

from calib.analysis.rate_state import growth_rate, stability_boundary, stick_slip_study
from calib.laws import get_law
from calib.simulation.protocols import DriveHistory
from calib.simulation.rate_state import simulate

CASES = {
    "aging": {"a": 0.005, "b": 0.01, "Dc": 1e-5},
    "slip": {"a": 0.005, "b": 0.01, "Dc": 1e-5},
    "prz": {"a": 0.005, "b": 0.01, "Dc": 1e-5},
    "nagata": {"a": 0.005, "b": 0.01, "Dc": 1e-5, "c": 0.5},
    "aging-2sv": {"a": 0.01, "b": 0.012, "Dc": 1e-5, "b2": 0.006, "Dc2": 1e-4},
    "aging+mass": {"a": 0.005, "b": 0.01, "Dc": 1e-5, "mass": 2e4},
    "slip+eta": {"a": 0.005, "b": 0.01, "Dc": 1e-5, "eta": 1e3},
}


@pytest.mark.parametrize("case", list(CASES))
@pytest.mark.parametrize("side", [0.97, 1.03])
def test_small_oscillations_grow_below_k_c_and_decay_above(case, side):
    """From steady sliding perturbed by 0.2 % in v, the simulated friction oscillates with
    the growth rate and period of the leading eigenvalue of the linearisation."""
    name = case.split("+")[0]
    law = get_law(name)
    V = 1e-6
    values = law.parameter_set(CASES[case] | {"k": 1.0})
    kc = law.critical_stiffness(values, V)
    k = side * kc
    lead = law.stability_eigenvalues(values, V, k)[0]
    period = 2 * math.pi / abs(lead.imag)
    duration = 12 * period
    t = np.linspace(0.0, duration, 6001)
    tr = simulate(law, dict(values) | {"k": k}, DriveHistory((duration,), (V,)), t,
                  v_init=V * 1.002, rtol=1e-10)  # fmt: skip
    rate, measured_period = growth_rate(tr.t, tr.mu, float(law.steady_friction(values, V)))
    assert np.sign(rate) == np.sign(lead.real) == (1 if side < 1 else -1)
    # the perturbation is small: the linear rate to a few per cent of |Re lambda|
    assert rate == pytest.approx(lead.real, rel=0.05)
    assert measured_period == pytest.approx(period, rel=0.01)


def test_the_boundary_in_k_v_with_mass_and_damping():
    law = get_law("aging")
    values = {"a": 0.005, "b": 0.01, "Dc": 1e-5, "mass": 1e3, "eta": 10.0}
    V = np.array([1e-7, 1e-6, 1e-5, 1e-4])
    boundary = stability_boundary(law, values, V)
    # closed form: (b - a - eta v)/Dc (a + eta v + mass v^2/Dc)/(a + eta v)
    expected = (0.005 - 10 * V) / 1e-5 * (0.005 + 10 * V + 1e3 * V**2 / 1e-5) / (0.005 + 10 * V)
    np.testing.assert_allclose(boundary.critical_stiffness, expected, rtol=1e-12)
    assert np.all(np.diff(boundary.period) < 0)  # faster sliding, shorter period


def test_radiation_damping_turns_the_blow_up_into_bounded_stick_slip():
    values = {"a": 0.005, "b": 0.01, "Dc": 1e-5, "eta": 0.5}
    kc = get_law("aging").critical_stiffness(get_law("aging").parameter_set(values | {"k": 1}))
    ks = [0.2 * kc, 0.5 * kc, 0.8 * kc, 0.995 * kc, 1.05 * kc]
    study = stick_slip_study("aging", values, ks, duration=6000.0)
    assert study.critical_stiffness == pytest.approx(kc)
    assert study.stick_slip.tolist() == [True, True, True, True, False]
    amp = study.amplitude[:4]
    assert np.all(np.diff(amp) < 0) and amp[-1] < 0.2 * amp[0]  # smaller towards k_c
    # close to k_c the cycle is the small oscillation of the boundary
    period_at_boundary = get_law("aging").boundary_period(values | {"k": 1}, 1e-6)
    assert study.period[3] == pytest.approx(period_at_boundary, rel=0.02)
    assert study.v_max[0] > 1e3 * 1e-6  # fast slip events, bounded
