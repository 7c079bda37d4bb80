"""calib.features: noise estimate, drops, and V_c / stop-start spikes recovered from
synthetic traces (calib.simulation.protocols.simulate plus seeded noise)."""

from __future__ import annotations

import numpy as np
import pytest

from calib.analysis.phase import phase_point
from calib.errors import InputError
from calib.features import estimate_noise, extract_features, find_drops
from calib.laws import PAPER_PARAMETERS
from calib.simulation.protocols import DriveHistory, simulate, stop_start

K = 3500.0


def _trace(drive, dt, noise, seed, law="II"):
    times = np.arange(round(drive.total_time / dt) + 1) * dt
    traj = simulate(law, PAPER_PARAMETERS, K, drive, sample_times=times)
    rng = np.random.default_rng(seed)
    return traj.t, traj.F + noise * rng.standard_normal(traj.t.size), traj.drive_velocity


def test_noise_estimate_recovers_white_noise_on_a_ramp(rng):
    x = np.linspace(0.0, 5.0, 20_000) + 0.3 * rng.standard_normal(20_000)
    assert estimate_noise(x) == pytest.approx(0.3, rel=0.03)
    assert estimate_noise(np.linspace(0, 1, 100)) == pytest.approx(0.0, abs=1e-12)


def test_find_drops_on_a_sawtooth():
    t = np.linspace(0, 10, 1001)
    saw = (t % 2.0) / 2.0
    peaks, troughs = find_drops(saw, 0.5)
    assert peaks.size == 5 and troughs.size == 5
    np.testing.assert_allclose(saw[peaks], 0.995, atol=1e-9)
    np.testing.assert_allclose(saw[troughs], 0.0, atol=1e-9)
    assert find_drops(saw, 2.0)[0].size == 0


@pytest.mark.parametrize("noise", [0.0, 5e-5])
def test_staircase_vc_up_within_one_step_of_phase_point(noise):
    steps = [0.34e-6, 0.36e-6, 0.38e-6, 0.40e-6, 0.42e-6]
    t, F, V = _trace(DriveHistory.staircase(steps, 500.0), 0.2, noise, seed=11)
    features = extract_features(t, F, V, K)
    kinds = [s.kind for s in features.segments]
    assert kinds == ["stick_slip"] * 3 + ["steady"] * 2
    (up,) = features.transitions
    vc_up = phase_point("II", PAPER_PARAMETERS, K).Vc_up
    # interval-censored: the truth lies in the bracket (stick-slip V, steady V]
    assert up.direction == "up" and up.Vc_lo < vc_up <= up.Vc_hi
    assert (up.Vc_lo, up.Vc_hi) == pytest.approx((0.38e-6, 0.40e-6))
    # point estimate: the midpoint, with the uniform distribution's error
    assert up.Vc == pytest.approx(0.39e-6) and up.Vc_err == pytest.approx(0.02e-6 / 12**0.5)
    if noise:
        assert features.noise == pytest.approx(noise, rel=0.25)
    stick = features.segments[0]
    assert stick.period == pytest.approx(50, rel=0.1)
    assert stick.spike_amplitude == pytest.approx(0.027, rel=0.05)


def test_staircase_down_finds_vc_down_within_one_step_of_the_hopf_point():
    # model II from steady sliding: each step down perturbs it; below V_H it grows
    steps = [0.40e-6, 0.38e-6, 0.36e-6, 0.34e-6, 0.32e-6]
    drive = DriveHistory.staircase(steps, 800.0)
    times = np.arange(round(drive.total_time / 0.25) + 1) * 0.25
    traj = simulate("II", PAPER_PARAMETERS, K, drive, start="steady", sample_times=times)
    features = extract_features(traj.t, traj.F, traj.drive_velocity, K)
    assert [s.kind for s in features.segments][2:] == ["stick_slip"] * 3
    downs = features.transitions_in("down")
    vh = phase_point("II", PAPER_PARAMETERS, K).Vc_down
    assert len(downs) == 1 and downs[0].Vc_lo < vh <= downs[0].Vc_hi
    assert downs[0].Vc == pytest.approx(0.5 * (downs[0].Vc_lo + downs[0].Vc_hi))


def test_stop_start_spikes_within_noise_of_the_protocol():
    V, noise, dt = 0.5e-6, 1e-4, 0.05
    stops = [1.0, 3.0, 10.0, 100.0]
    durations, velocities = [300.0], [V]
    for s in stops:
        durations += [s, 250.0]
        velocities += [0.0, V]
    t, F, Vd = _trace(DriveHistory(tuple(durations), tuple(velocities)), dt, noise, seed=12)
    features = extract_features(t, F, Vd, K)
    ref = stop_start("II", PAPER_PARAMETERS, K, V, stops)
    got = features.stop_spikes
    assert [s.stop_time for s in got] == pytest.approx(stops, abs=dt)
    # sampling misses a kinked peak by up to k V dt; the rest is noise
    tol = 3 * noise + K * V * dt
    np.testing.assert_allclose([s.spike for s in got], ref.spike, atol=tol)
    assert all(s.steady_force == pytest.approx(ref.steady_force, abs=noise) for s in got)
    assert [s.kind for s in features.segments[::2]] == ["steady"] * 5


def test_extract_features_input_errors():
    with pytest.raises(InputError, match="equally long"):
        extract_features([0, 1, 2, 3], [0, 1], [0, 0, 0, 0], K)
    with pytest.raises(InputError, match="ratio must be > 0"):
        extract_features(np.arange(5.0), np.zeros(5), np.ones(5), K, ratio=0)
