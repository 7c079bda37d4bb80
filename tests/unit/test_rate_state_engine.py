"""The compiled engine of the dry laws: closed forms at an imposed velocity (through the
continuous output), segments, the batch interface, the plugin contract, error paths."""

from __future__ import annotations

import math

import numpy as np
import pytest

from calib.errors import InputError
from calib.laws import RateStateLaw, get_law, state_rate
from calib.laws.registry import unregister
from calib.simulation import rsf_kernel
from calib.simulation.protocols import DriveHistory
from calib.simulation.rate_state import (
    STATUS_INVALID,
    ForwardModel,
    SimulationFailed,
    drive_from_displacement,
    load_point_displacement,
    simulate,
)

VALUES = {"mu0": 0.6, "a": 0.005, "b": 0.01, "Dc": 1e-5, "k": 1e3, "c": 0.8}


def law_values(name):
    names = {s.name for s in get_law(name).specs}
    return {k: v for k, v in VALUES.items() if k in names}


@pytest.mark.parametrize("name", ["aging", "slip", "prz", "nagata"])
def test_imposed_velocity_follows_the_closed_form_healing_curves(name, rng):
    """Slider at the drive velocity: a hold, then sliding, then a faster step; samples at
    random times (inside steps: the continuous output) against theta(t) in closed form."""
    law = get_law(name)
    values = law_values(name)
    drive = DriveHistory((50.0, 30.0, 20.0), (0.0, 1e-6, 4e-6))
    t = np.sort(np.concatenate((rng.uniform(0.0, 100.0, 400), [0.0, 50.0, 80.0, 100.0])))
    tr = simulate(law, values, drive, t, v_init=2e-6, imposed_velocity=True, rtol=1e-11)
    theta = np.empty_like(t)
    th0 = law.steady_state_theta(values, 2e-6)  # steady sliding at v_init before t = 0
    for start, d, v in zip(drive.start_times, drive.durations, drive.velocities, strict=True):
        sel = (t >= start) & (t <= start + d)
        theta[sel] = law.healing_theta(values, th0, v, t[sel] - start)
        th0 = float(law.healing_theta(values, th0, v, np.array([d]))[0])
    np.testing.assert_allclose(tr.theta[0], theta, rtol=2e-10)
    sliding = tr.v > 0
    np.testing.assert_allclose(tr.v[sliding], tr.load_point_velocity[sliding], rtol=1e-15)
    assert np.all(np.isneginf(tr.mu[~sliding]))  # ln 0 during the hold
    expected_mu = law.friction(values, tr.v[sliding], tr.theta[:, sliding])
    np.testing.assert_allclose(tr.mu[sliding], expected_mu, rtol=0, atol=1e-13)


def test_the_kernel_is_compiled_once_for_every_law():
    drive = DriveHistory((5.0,), (2e-6,))
    for name in ("aging", "slip", "prz", "nagata", "aging-2sv", "nagata-3sv"):
        law = get_law(name)
        values = {**law_values(law.name)}
        for i in range(1, law.states):
            values |= {f"b{i + 1}": 0.002, f"Dc{i + 1}": 1e-4}
        simulate(law, values | {"eta": 1.0}, drive, [0.0, 5.0])
        simulate(law, values | {"mass": 1.0}, drive, [0.0, 5.0])
        simulate(law, values, drive, [0.0, 5.0], imposed_velocity=True)
    # one machine-code version serves every law (the law's cfunc travels by address)
    assert len(rsf_kernel.integrate_batch.signatures) == 1


def test_a_new_law_needs_only_its_module(request):
    """A fifth law, defined here, runs in the engine unchanged: aging at twice the rate
    (theta(t) of aging with t -> 2t at an imposed velocity)."""

    @state_rate
    def doubled_rate(v, theta, Dc, extra, dmu_dt):
        return 2.0 * (1.0 / theta - v / Dc)

    class DoubledAging(RateStateLaw):
        name = "doubled-aging"
        title = "aging at twice the rate (a test law)"
        equation = "d theta/dt = 2 (1 - v theta/Dc)"
        state_rate = doubled_rate
        fit_by_default = False

    request.addfinalizer(lambda: unregister("doubled-aging"))
    law = get_law("doubled-aging-2sv")
    assert law.key == "doubled-aging-2sv"
    values = {"a": 0.005, "b": 0.01, "Dc": 1e-5, "b2": 0.002, "Dc2": 3e-5}
    t = np.linspace(0.0, 20.0, 41)
    drive = DriveHistory((20.0,), (3e-6,))
    tr = simulate(law, values, drive, t, v_init=1e-6, imposed_velocity=True, rtol=1e-11)
    aging = get_law("aging")
    for i, dc in enumerate((1e-5, 3e-5)):
        expected = aging.healing_theta({"Dc": dc}, dc / 1e-6, 3e-6, 2.0 * t)
        np.testing.assert_allclose(tr.theta[i], expected, rtol=1e-9)
    # and it slides on a spring like the others (k_c from the stability matrix)
    kc = law.critical_stiffness(law.parameter_set(values | {"k": 1.0}), 1e-6)
    assert kc > 0
    simulate(law, values | {"k": 2 * kc}, drive, t)


def test_segments_boundaries_and_load_point():
    drive = DriveHistory((10.0, 5.0, 25.0), (1e-6, 0.0, 1e-5))
    t = np.array([0.0, 5.0, 10.0, 12.5, 15.0, 40.0])
    tr = simulate("aging", law_values("aging"), drive, t)
    np.testing.assert_allclose(tr.load_point, [0, 5e-6, 1e-5, 1e-5, 1e-5, 1e-5 + 25e-5], atol=1e-20)
    # at a change of drive velocity, the new one; the state is continuous there
    np.testing.assert_array_equal(tr.load_point_velocity, [1e-6, 1e-6, 0, 0, 1e-5, 1e-5])
    assert tr.mu[0] == pytest.approx(0.6, abs=1e-15) and tr.v[1] == pytest.approx(1e-6, rel=1e-12)
    # slider displacement = load point minus the spring's shortening
    np.testing.assert_allclose(tr.slip, tr.load_point - (tr.spring - 0.6) / 1e3, atol=1e-18)
    np.testing.assert_allclose(load_point_displacement(drive, [7.0]), [7e-6])


def test_drive_from_displacement_table():
    drive = drive_from_displacement([0.0, 10.0, 20.0, 30.0, 40.0], [0.0, 1e-5, 2e-5, 2e-5, 1.2e-4])
    assert drive.durations == (20.0, 10.0, 10.0)
    np.testing.assert_allclose(drive.velocities, (1e-6, 0.0, 1e-5))
    with pytest.raises(InputError, match="must not decrease"):
        drive_from_displacement([0.0, 1.0], [1.0, 0.0])
    with pytest.raises(InputError, match="start at 0 and increase"):
        drive_from_displacement([1.0, 2.0], [0.0, 1.0])


def test_the_batch_interface_is_simulate_row_by_row():
    drive = DriveHistory((10.0, 30.0), (1e-6, 1e-5))
    t = np.arange(41.0)
    a = np.array([0.004, 0.005, 0.006, -1.0])  # the last set is outside the law's bounds
    model = ForwardModel("aging", drive, t)
    run = model.run({"a": a, "b": 0.01, "Dc": 1e-5, "k": 1e3})
    assert run.mu.shape == (4, 41) and run.theta.shape == (4, 1, 41)
    assert list(run.status) == [0, 0, 0, STATUS_INVALID] and run.ok.tolist() == [1, 1, 1, 0]
    assert np.all(np.isnan(run.mu[3]))
    for i in range(3):
        one = simulate("aging", {"a": a[i], "b": 0.01, "Dc": 1e-5, "k": 1e3}, drive, t)
        np.testing.assert_array_equal(run.mu[i], one.mu)
        np.testing.assert_array_equal(run.v[i], one.v)
    with pytest.raises(InputError, match="one common length"):
        model.run({"a": a, "b": np.ones(3) * 0.01, "Dc": 1e-5, "k": 1e3})
    with pytest.raises(InputError, match="needs values for: k"):
        model.run({"a": 0.01, "b": 0.01, "Dc": 1e-5})


def test_unbounded_growth_is_a_clear_failure_and_damping_bounds_it():
    drive = DriveHistory((3000.0,), (1e-6,))
    unstable = law_values("aging") | {"k": 300.0}  # k_c = 500 1/m
    with pytest.raises(SimulationFailed, match="grew without bound"):
        simulate("aging", unstable, drive, v_init=1.01e-6)
    damped = simulate("aging", unstable | {"eta": 0.5}, drive, v_init=1.01e-6)
    assert np.all(np.isfinite(damped.mu)) and np.ptp(damped.mu[500:]) > 0.01  # stick slip


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"t": [0.0, 50.0]}, "after the end of the drive"),
        ({"t": [2.0, 1.0]}, "must be sorted"),
        ({"t": [-1.0, 1.0]}, "must be >= 0"),
        ({"v_init": -1.0}, "v_init must be a positive velocity"),
        ({"rtol": 0.0}, "rtol must be a positive number"),
    ],
)
def test_bad_requests_are_input_errors(kwargs, match):
    drive = DriveHistory((10.0,), (1e-6,))
    with pytest.raises(InputError, match=match):
        simulate("aging", law_values("aging"), drive, **kwargs)


def test_other_families_are_refused():
    with pytest.raises(InputError, match="not a dry rate-and-state law"):
        simulate("II", {}, DriveHistory((1.0,), (1e-6,)))


def test_the_stiff_arrest_of_a_slider_with_mass_is_taken_at_the_resolution_of_time():
    """PRZ with a small mass: each slip event ends by an arrest in which ln v falls by
    tens within less than the spacing of floating-point times; RODAS4 alone completes
    the run and counts those steps."""
    values = {"a": 0.005, "b": 0.01, "Dc": 1e-5, "k": 300.0, "mass": 1e-4}
    drive = DriveHistory((725.0,), (1e-6,))
    tr = simulate("prz", values, drive, [0.0, 725.0], v_init=1.01e-6, rtol=1e-10,
                  method="rodas4")  # fmt: skip
    assert tr.forced_steps > 0 and math.isfinite(tr.mu[-1])


def test_auto_switches_to_rodas4_where_the_problem_is_stiff():
    """The inertial relaxation of v (rate a/(mass v) ~ 5e7 1/s here) makes DOP853 crawl;
    'auto' detects it and switches, with the answer of RODAS4 alone."""
    values = {"a": 0.005, "b": 0.01, "Dc": 1e-5, "k": 300.0, "mass": 1e-4}
    drive = DriveHistory((725.0,), (1e-6,))
    t = [0.0, 700.0, 725.0]
    auto = simulate("prz", values, drive, t, v_init=1.01e-6, rtol=1e-9)
    rodas = simulate("prz", values, drive, t, v_init=1.01e-6, rtol=1e-9, method="rodas4")
    assert auto.method_switches > 0
    np.testing.assert_allclose(auto.mu, rodas.mu, rtol=0, atol=1e-8)
    # a non-stiff velocity step stays with DOP853
    step = simulate("aging", law_values("aging"), DriveHistory((10.0, 30.0), (1e-6, 1e-5)))
    assert step.method_switches == 0
