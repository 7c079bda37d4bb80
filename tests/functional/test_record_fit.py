"""Fits of friction records recover the parameters of records made by an independent simulator.

The records are made here with scipy's Radau (rtol 1e-10) on the quasi-static spring-slider
with the aging law, written as calib CSV files and read back, never through calib's own
engine: a fit that reproduced a bug of that engine would not recover these parameters.
Noise: white, or Gaussian AR(1); optionally a linear trend in load-point displacement.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from aging_radau import TRUTH, K, aging_record, write_record

from calib.fitting import FitSettings, fit


def ar1_noise(rng, n, sigma, phi):
    e = rng.standard_normal(n) * sigma * math.sqrt(1 - phi**2)
    out = np.empty(n)
    out[0] = rng.standard_normal() * sigma
    for i in range(1, n):
        out[i] = phi * out[i - 1] + e[i]
    return out


ONE_STEP = [(1e-6, 40.0), (3e-6, 60.0)]


def _within(fit, name, truth, n_sigma=3.0):
    e = fit[name]
    assert abs(e.value - truth) < n_sigma * e.stderr, (name, e.value, e.stderr, truth)


@pytest.mark.timeout(300)
def test_white_noise_step_recovers_the_aging_law(tmp_path, rng):
    t, lp, mu = aging_record(ONE_STEP, 0.05)
    mu = mu + rng.normal(0, 2e-4, t.size)
    path = write_record(tmp_path / "step.csv", t, lp, mu)
    res = fit([path], FitSettings(models=("aging",), posterior=False))
    est = res.estimates["aging"]["simulation"]
    for name in ("a", "b", "Dc"):
        _within(est, name, TRUTH[name])
    # the residuals are white: the noise model says so
    assert any("noise model white" in w for w in res.warnings)
    # the step table: a - b across the step, with an error from the covariance
    (row,) = res.steps
    assert row.kind == "step_up" and row.v_before == pytest.approx(1e-6, rel=1e-3)
    dep = row.a_minus_b["aging"]
    assert abs(dep.value - (TRUTH["a"] - TRUTH["b"])) < 3 * dep.err
    # a - b is far better determined than a and b (their errors are correlated)
    assert dep.err < 0.5 * est["a"].stderr


@pytest.mark.timeout(300)
def test_a_machine_ramp_is_part_of_the_drive(tmp_path, rng):
    # the load point takes 4 s to go from 1 to 10 um/s (40 increments of 0.1 s): the
    # ramp is a transition segment, and the simulated load point must follow it
    ramp = [(1e-6 + 9e-6 * (i + 0.5) / 40, 0.1) for i in range(40)]
    drive = [(1e-6, 40.0), *ramp, (1e-5, 56.0)]
    t, lp, mu = aging_record(drive, 0.1)
    mu = mu + rng.normal(0, 2e-4, t.size)
    path = write_record(tmp_path / "ramp.csv", t, lp, mu)
    from calib.io import load_experiment
    from calib.observables.friction_record import record_windows

    (window,) = record_windows(load_experiment([path]).friction_records[0])
    slid = sum(d * v for d, v in zip(window.drive.durations, window.drive.velocities, strict=True))
    assert slid == pytest.approx(window.load_point[-1] - window.load_point[0], abs=0.2e-6)
    res = fit([path], FitSettings(models=("aging",), posterior=False))
    est = res.estimates["aging"]["simulation"]
    for name in ("a", "b", "Dc"):
        _within(est, name, TRUTH[name])


@pytest.mark.timeout(300)
def test_ar1_noise_is_detected_and_widens_the_errors(tmp_path):
    rng = np.random.default_rng(7)
    t, lp, mu = aging_record(ONE_STEP, 0.05)
    mu = mu + ar1_noise(rng, t.size, 3e-4, 0.8)
    path = write_record(tmp_path / "ar1.csv", t, lp, mu)
    res = fit([path], FitSettings(models=("aging",), posterior=False))
    assert any("noise model ar1" in w for w in res.warnings)
    est = res.estimates["aging"]["simulation"]
    assert any("sqrt((1 + rho)/(1 - rho))" in n for n in est.notes)
    white = fit([path], FitSettings(models=("aging",), posterior=False, noise="white"))
    ratio = est["a"].stderr / white.estimates["aging"]["simulation"]["a"].stderr
    # rho ~ 0.8: sqrt(1.8/0.2) = 3
    assert 2.3 < ratio < 3.7
    for name in ("a", "b", "Dc"):
        _within(est, name, TRUTH[name])


@pytest.mark.timeout(300)
def test_a_trend_is_fitted_only_when_asked(tmp_path, rng):
    t, lp, mu = aging_record(ONE_STEP, 0.05)
    trend = 50.0  # per m of load-point displacement: 0.0115 over the record
    mu = mu + trend * lp + rng.normal(0, 2e-4, t.size)
    path = write_record(tmp_path / "trend.csv", t, lp, mu)
    with_trend = fit([path], FitSettings(models=("aging",), posterior=False, trend="linear"))
    est = with_trend.estimates["aging"]["simulation"]
    _within(est, "trend", trend)
    for name in ("a", "b", "Dc"):
        _within(est, name, TRUTH[name])
    without = fit([path], FitSettings(models=("aging",), posterior=False, noise="white"))
    # without the trend the fit is worse by far more than the noise
    assert without.estimates["aging"]["simulation"].noise > 2 * est.noise


@pytest.mark.timeout(300)
def test_k_fitted_when_the_header_has_none(tmp_path, rng):
    t, lp, mu = aging_record(ONE_STEP, 0.05)
    mu = mu + rng.normal(0, 1e-4, t.size)
    path = write_record(tmp_path / "nok.csv", t, lp, mu, header_k=False)
    from calib.errors import InputError

    with pytest.raises(InputError, match="needs k"):
        fit([path], FitSettings(models=("aging",), posterior=False))
    res = fit([path], FitSettings(models=("aging",), posterior=False, free=("k",)))
    est = res.estimates["aging"]["simulation"]
    _within(est, "k", K)
    _within(est, "Dc", TRUTH["Dc"])
    held = fit([path], FitSettings(models=("aging",), posterior=False, fixed={"k": K}))
    assert "k" not in held.estimates["aging"]["simulation"].parameters


@pytest.mark.timeout(600)
def test_two_steps_each_fitted_and_the_posterior_covers_the_truth(tmp_path, rng):
    drive = [(1e-6, 40.0), (3e-6, 50.0), (1e-6, 60.0)]
    t, lp, mu = aging_record(drive, 0.1)
    mu = mu + rng.normal(0, 2e-4, t.size)
    path = write_record(tmp_path / "two.csv", t, lp, mu)
    settings = FitSettings(models=("aging", "slip"), walkers=24, seed=2)
    res = fit([path], settings, out_dir=tmp_path / "out")
    stages = res.estimates["aging"].stages
    assert {"simulation", "step 1 (1 -> 3 um/s)", "step 2 (3 -> 1 um/s)"} <= set(stages)
    assert [r.kind for r in res.steps] == ["step_up", "step_down"]
    for r in res.steps:
        dep = r.a_minus_b["aging"]
        assert abs(dep.value - (TRUTH["a"] - TRUTH["b"])) < 3 * dep.err
    model = res.models["aging"]
    assert model.converged, model.diagnostics.message
    assert model.evidence.method == "importance sampling"
    for name in ("a", "b", "Dc"):
        p = model.parameters[name]
        assert p.q025 < TRUTH[name] < p.q975, (name, p)
    # the data were made with the aging law: the evidence does not favour slip
    assert res.bayes_factors["slip_vs_aging"].log < 0, res.bayes_factors["slip_vs_aging"]
    # the fit wrote the curves the report draws
    cols = (tmp_path / "out" / "record_1.csv").read_text().splitlines()[0].split(",")
    assert {"mu", "aging best", "aging q025", "slip q975"} <= set(cols)


@pytest.mark.slow
@pytest.mark.timeout(900)
def test_importance_sampling_agrees_with_nested_sampling_on_a_record(tmp_path, rng):
    """ln Z of a record by the fit's importance sampling against dynesty's nested
    sampling on the same likelihood and prior: two independent estimates.

    (The thermodynamic-integration ladder is not the second method here: on a record its
    hot rungs, which roam the whole prior box, did not mix within 20000 steps -- measured
    on this record at dt = 0.5 s: rung beta = 0.048 hit the step cap, and the fit says
    so.)"""
    from calib.bayes import nested_sampling
    from calib.fitting import header_values
    from calib.io import load_experiment
    from calib.io.runs import fit_plan
    from calib.laws import get_law
    from calib.observables.friction_record import record_windows
    from calib.problem import Problem

    t, lp, mu = aging_record(ONE_STEP, 0.5)
    mu = mu + rng.normal(0, 3e-4, t.size)
    path = write_record(tmp_path / "small.csv", t, lp, mu)
    settings = FitSettings(models=("aging",), walkers=24, seed=4, noise="white")
    imp = fit([path], settings).models["aging"]
    assert imp.evidence.method == "importance sampling" and imp.converged
    experiment = load_experiment([path])
    law = get_law("aging")
    record = experiment.friction_records[0]
    # the window the fit itself fitted: the run's steady-state window of the step
    plan = fit_plan(record)
    (window,) = record_windows(
        record,
        steps=plan.steps("all"),
        history=plan.history,
        rows=plan.rows,
        displacement=plan.displacement,
    )
    problem = Problem(law, (window,), header_values(law, experiment, []))
    assert problem.n_data == window.n
    ns = nested_sampling(problem, problem.prior, rng=np.random.default_rng(1), n_live=200)
    gap = abs(imp.log_evidence - ns.log_evidence)
    assert gap < 3 * math.hypot(imp.log_evidence_err, ns.error), (imp.log_evidence, ns)


@pytest.mark.slow
@pytest.mark.timeout(1800)
def test_least_squares_intervals_cover_the_truth_over_replicas(tmp_path):
    """95 % intervals of a, b, Dc over 30 noise replicas: a count below 24 of 30 has
    probability < 0.2 % for a true 95 % coverage (binomial), so the test fails for an
    interval that is too narrow, not by chance."""
    t, lp, mu = aging_record(ONE_STEP, 0.25)
    covered = {n: 0 for n in ("a", "b", "Dc")}
    n_rep = 30
    for i in range(n_rep):
        noisy = mu + np.random.default_rng(100 + i).normal(0, 3e-4, t.size)
        path = write_record(tmp_path / f"rep{i}.csv", t, lp, noisy)
        est = fit([path], FitSettings(models=("aging",), posterior=False, noise="white"))
        fit_ = est.estimates["aging"]["simulation"]
        for n in covered:
            lo, hi = fit_[n].ci95
            covered[n] += lo <= TRUTH[n] <= hi
    assert all(c >= 24 for c in covered.values()), covered


def test_unknown_parameter_names_are_refused(tmp_path):
    from calib.errors import InputError

    t, lp, mu = aging_record(ONE_STEP, 1.0)
    path = write_record(tmp_path / "one.csv", t, lp, mu)
    for settings in ({"free": ("Dc3",)}, {"fixed": {"tau": 2.0}}):
        with pytest.raises(InputError, match="not a parameter of aging law"):
            fit([path], FitSettings(models=("aging",), posterior=False, **settings))
