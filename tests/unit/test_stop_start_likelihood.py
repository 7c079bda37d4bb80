"""Stop-start tables in the posterior: the compiled protocol, its onset, and the surrogate
in onset coordinates measured against direct simulation (never against itself)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from calib.laws import MODEL_I, MODEL_II, PAPER_PARAMETERS
from calib.observables import StopStartSpikes
from calib.observables.stop_start import onset_sigma, onset_w
from calib.problem import Problem
from calib.simulation.integrate import Orbit
from calib.simulation.protocols import stop_start, stop_start_branches

HELD = {"load": 0.1, "beta": 6e4, "theta_m": 0.0, "theta_M": 1.0, "mass": 0.0}
K, V = 3500.0, 5e-7
NOISE = 0.47e-3  # N, the shipped hexadecane table's


def orbit_protocol(law, nd, v, stop_times):
    """The protocol driven stop by stop through :class:`Orbit` (the former driver)."""
    th = float(law.steady_state(nd.tau, nd.alpha, v))
    window = 50.0 * (1.0 + nd.tau) + 20.0 * (2.0 - th) / v
    out = []
    for ts in stop_times:
        orbit = Orbit(nd, th + v, th, stuck=False, rtol=1e-9, atol=1e-12)
        orbit.run(0.0, ts, max_events=16)
        res = orbit.run(v, window, stop_after_peaks=1, max_events=16)
        peak = res.events.peaks.max() if res.events.peaks.size else orbit.f
        out.append(max(peak, orbit.f) - th - v)
    return np.array(out)


@pytest.mark.parametrize("law", [MODEL_I, MODEL_II], ids=["I", "II"])
@pytest.mark.parametrize("tau, alpha", [(2.0, 1e6), (0.05, 3e4), (50.0, 5e7), (3.3, 1e6)])
def test_compiled_protocol_equals_the_orbit_driver(law, tau, alpha):
    params = PAPER_PARAMETERS.replace(tau=tau, alpha=alpha)
    nd, sc = law.dimensionless(params, K), law.scales(params, K)
    t = np.geomspace(0.5, 200.0, 16) / sc.time
    spikes, _, _, _ = stop_start_branches(law, nd, V / sc.velocity, t)
    assert np.max(np.abs(spikes - orbit_protocol(law, nd, V / sc.velocity, t))) < 1e-9


@pytest.mark.parametrize("law", [MODEL_I, MODEL_II], ids=["I", "II"])
@pytest.mark.parametrize("n_threads", [1, 2])
@pytest.mark.parametrize("mass", [0.0, 0.3], ids=["overdamped", "with mass"])
def test_batch_of_sets_equals_one_set_at_a_time(law, n_threads, mass):
    """The batched protocol and onset (rows shared among threads) give, bit for bit, what
    they give one parameter set at a time; each row takes its own stop times."""
    from calib.laws import Dimensionless
    from calib.simulation import threads
    from calib.simulation.protocols import (
        stop_start_onset_batch,
        stop_start_onset_dimensionless,
        stop_start_peaks_batch,
    )

    rng = np.random.default_rng(11)
    n = 9
    tau, alpha = 10 ** rng.uniform(-1.0, 1.0, n), 10 ** rng.uniform(0.3, 1.5, n)
    drive = 10 ** rng.uniform(-2.0, -0.5, n)
    stops = 10 ** rng.uniform(-1.0, 2.0, (n, 7))
    nds = [Dimensionless(t, a, mass, float(law.exponent)) for t, a in zip(tau, alpha, strict=True)]
    one_at_a_time = np.array(
        [stop_start_branches(law, nd, v, t)[0] for nd, v, t in zip(nds, drive, stops, strict=True)]
    )
    onsets = [stop_start_onset_dimensionless(law, nd, v) for nd, v in zip(nds, drive, strict=True)]
    before = threads._threads
    try:
        threads.set_threads(n_threads)
        m = np.full(n, mass)
        batch = stop_start_peaks_batch(law, tau, alpha, drive, stops, rtol=1e-9, mass=m)
        batch_onsets = stop_start_onset_batch(law, tau, alpha, drive, mass=m)
    finally:
        threads.set_threads(before)
    assert np.array_equal(batch, one_at_a_time)
    assert np.array_equal(batch_onsets, onsets)
    assert np.isfinite(batch_onsets).any()  # some of these films stick


@pytest.mark.parametrize("law", [MODEL_I, MODEL_II], ids=["I", "II"])
def test_spike_table_nodes_are_the_simulated_spikes(table, law):
    """Every node of a table built in batches (ragged stop-time rows padded, split into
    the two branches) holds, bit for bit, the spike simulated there one node at a time
    at the node's onset coordinate; beyond the data's stop times a branch holds its
    last value. (The same dimensionless inputs: near the onset the spike is so steep
    that a last-bit change of tau~ moves it by 1e-4 of itself.)"""
    from calib.laws import Dimensionless
    from calib.observables.stop_start import (
        FAST_RTOL,
        ONSET_MARGIN,
        onset_sigma,
        onset_w,
    )
    from calib.simulation.protocols import stop_start_branches, stop_start_onset_dimensionless

    box = (("log10_tau", -0.3, 0.6), ("log10_alpha", 5.8, 6.2))
    tab = table.spike_table(law, HELD, box, (4, 4))
    g0, g1 = np.meshgrid(*tab.axes, indexing="ij")
    nodes = HELD | {"tau": 10 ** g0.ravel(), "alpha": 10 ** g1.ravel()}
    nodes = {k: np.broadcast_to(np.asarray(v, float), (g0.size,)) for k, v in nodes.items()}
    tau, alpha, drive, _, time_scale, force = table._batch_scalings(law, nodes, np.arange(16))
    lt_min, lt_max = math.log(table.stop_time.min()), math.log(table.stop_time.max())
    lo, hi = lt_min - ONSET_MARGIN, lt_max + ONSET_MARGIN
    sides = []
    for n_sigma in (tab.left.shape[2], tab.right.shape[2]):
        sides.append(onset_w(np.arange(n_sigma, dtype=float), tab.per_efold, tab.per_unit))
    assert onset_sigma(sides[0][-1], tab.per_efold, tab.per_unit) == pytest.approx(
        tab.left.shape[2] - 1
    )
    for r in range(16):
        i, j = divmod(r, 4)
        nd = Dimensionless(tau[r], alpha[r], 0.0, float(law.exponent))
        t_c = stop_start_onset_dimensionless(law, nd, drive[r], rtol=FAST_RTOL) * time_scale[r]
        bounds = (math.exp(lt_min - 2 * ONSET_MARGIN), math.exp(lt_max + 2 * ONSET_MARGIN))
        assert tab.onset[i, j] == math.log(np.clip(t_c, *bounds))
        lt_c = tab.onset[i, j]
        wl, wr = sides
        n_l = int(np.flatnonzero((lt_c - wl >= lo) | (wl == 0)).max()) + 1
        n_r = int(np.flatnonzero((lt_c + wr <= hi) | (wr == 0)).max()) + 1
        # one protocol run through both branches' stop times, as the node's own
        times = np.exp(np.concatenate([lt_c - wl[:n_l], lt_c + wr[:n_r]])) / time_scale[r]
        spikes = stop_start_branches(law, nd, drive[r], times, rtol=FAST_RTOL)[0] * force[r]
        np.testing.assert_array_equal(tab.left[i, j, :n_l], spikes[:n_l])
        np.testing.assert_array_equal(tab.right[i, j, :n_r], spikes[n_l:])
        assert np.all(tab.left[i, j, n_l:] == spikes[n_l - 1])
        assert np.all(tab.right[i, j, n_r:] == spikes[-1])


def test_threads_setting_is_checked():
    from calib.simulation import threads

    with pytest.raises(ValueError, match="threads must be an integer >= 1"):
        threads.set_threads(0)
    assert threads.threads() >= 1


@pytest.fixture(scope="module")
def table():
    t = np.geomspace(0.5, 200.0, 16)
    truth = stop_start("II", PAPER_PARAMETERS, K, V, t).spike
    return StopStartSpikes(t, truth, np.full(t.size, NOISE), K, V)


def test_onset_is_where_the_block_sticks_before_its_first_peak(table):
    values = PAPER_PARAMETERS.as_dict()
    t_c = table.onset(MODEL_II, values)
    # the hexadecane parameters: the spike rises at 1.9 tau (t* = 0 there, theta_ss = 1/2)
    assert 3.8 < t_c < 3.86
    times = t_c * np.array([1 - 1e-3, 1 - 1e-8, 1 + 1e-8, 1 + 1e-3])
    spikes, stuck, _ = table.branches(MODEL_II, values, times)
    assert stuck.tolist() == [False, False, True, True]
    # continuous at t_c, steep on both sides
    assert abs(spikes[1] - spikes[2]) < 5e-4 * spikes.max()
    assert spikes[2] - spikes[0] > 0.2 * spikes.max()


def test_onset_coordinate_inverts():
    s = np.arange(0, 300, dtype=float)
    for density in [(1.5, 3.0), (3.0, 8.0)]:
        assert np.max(np.abs(onset_sigma(onset_w(s, *density), *density) - s)) < 1e-9


def test_surrogate_error_below_a_tenth_of_the_noise_in_the_posterior_region(table):
    """Random parameter sets in the posterior region and random stop times (half of them
    within 5 % of each set's own onset), against direct simulation."""
    lt, la = math.log10(2.0), 6.0
    box = (("log10_tau", lt - 0.06, lt + 0.06), ("log10_alpha", la - 0.04, la + 0.04))
    obs = table.with_surrogate(MODEL_II, HELD, [box], [(9, 9)], densities=[(3.0, 8.0)])
    rng = np.random.default_rng(20261215)
    worst = 0.0
    for _ in range(40):
        x = np.array([lt + rng.uniform(-0.055, 0.055), la + rng.uniform(-0.035, 0.035)])
        values = HELD | {"tau": 10 ** x[0], "alpha": 10 ** x[1]}
        t_c = table.onset(MODEL_II, values)
        times = np.exp(rng.uniform(math.log(0.5), math.log(200.0), 16))
        times[:8] = t_c * np.exp(rng.normal(0.0, 0.05, 8))
        direct, _, _ = table.branches(MODEL_II, values, times)
        fast = obs.surrogate.predict(x[None, :], np.log(times))[0]
        worst = max(worst, float(np.max(np.abs(fast - direct))))
    assert worst < 0.1 * NOISE


def test_a_table_at_fixed_stop_times_cannot_follow_the_onset(table):
    """Why the onset coordinates: at a stop time just beyond t_c, moving tau by 2 % (a
    node spacing of 0.01 in log10 tau) moves t_c across it and the spike by far more than
    the noise."""
    t_c = table.onset(MODEL_II, PAPER_PARAMETERS.as_dict())
    ts = np.array([t_c * 1.003])
    a = stop_start("II", PAPER_PARAMETERS, K, V, ts).spike[0]
    b = stop_start("II", PAPER_PARAMETERS.replace(tau=2.0 * 1.02), K, V, ts).spike[0]
    assert abs(a - b) > 10 * NOISE


def test_cells_across_a_regime_boundary_are_simulated(table):
    """Model I over a box crossing its stick-slip band: the cells measured unreliable
    predict exactly what the simulation gives; every point matches it within 1 % of its
    drop of ln L (the tolerance of the cell check) or exactly."""
    box = (("log10_tau", -0.5, 0.5), ("log10_alpha", 5.6, 6.6))
    obs = table.with_surrogate(MODEL_I, HELD, [box], [(11, 11)])
    tab = obs.surrogate.tables[0]
    assert tab.bad.any() and not tab.bad.all()
    rng = np.random.default_rng(3)
    x = np.column_stack([rng.uniform(-0.5, 0.5, 30), rng.uniform(5.6, 6.6, 30)])
    values = HELD | {"tau": 10 ** x[:, 0], "alpha": 10 ** x[:, 1]}
    values = {k: np.broadcast_to(v, (30,)) for k, v in values.items()}
    fast = obs.predict(MODEL_I, values, "simulation")
    direct = obs.exact().predict(MODEL_I, values, "simulation")
    bad = tab.unreliable(x)
    assert bad.any()
    # simulated at the surrogate's tolerance (1e-7): within 1e-5 mN of the reference
    assert np.max(np.abs(fast[bad] - direct[bad])) < 1e-8


def test_exact_drops_the_surrogate(table):
    lt = math.log10(2.0)
    box = (("log10_tau", lt - 0.05, lt + 0.05), ("log10_alpha", 5.97, 6.03))
    obs = table.with_surrogate(MODEL_II, HELD, [box], [(9, 9)])
    assert obs.surrogate is not None and obs.exact().surrogate is None
    assert table.exact() is table


def test_likelihood_peaks_at_the_truth(table):
    lt = math.log10(2.0)
    box = (("log10_tau", lt - 0.2, lt + 0.2), ("log10_alpha", 5.9, 6.1))
    obs = table.with_surrogate(MODEL_II, HELD, [box], [(17, 9)])
    problem = Problem(MODEL_II, (obs,))
    truth = np.array([lt, 6.0])
    others = np.array([[lt - 0.1, 6.0], [lt + 0.1, 6.0], [lt, 6.08]])
    assert problem(truth) > np.max(problem(others))
    assert problem.chi2(truth) < 0.01  # noise-free data: the surrogate's error alone
