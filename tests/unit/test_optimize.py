"""find_modes / overdispersed_starts: known modes and masses, boxes, error paths."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.special import logsumexp

from calib.bayes.sampler import LikelihoodNaNError
from calib.errors import InputError
from calib.optimize import PosteriorDensity, UnitBox, find_modes, overdispersed_starts
from calib.priors import JointPrior, LogUniform, Normal, TruncatedNormal, Uniform

# two well-separated round Gaussians of known weights in a 12 x 12 box
CENTRES = np.array([[-3.0, 0.0], [3.0, 1.0]])
SD = 0.3
WEIGHTS = np.array([0.7, 0.3])
BOX = JointPrior(["a", "b"], [Uniform(-6.0, 6.0), Uniform(-6.0, 6.0)])
LOG_BOX_VOLUME = math.log(144.0)


def mixture_loglike(x):
    x = np.atleast_2d(x)
    d2 = np.sum((x[:, None, :] - CENTRES[None]) ** 2, axis=-1) / SD**2
    return logsumexp(np.log(WEIGHTS) - 0.5 * d2 - math.log(2 * math.pi * SD**2), axis=1)


@pytest.fixture(scope="module")
def mixture_search():
    density = PosteriorDensity(mixture_loglike, BOX)
    return find_modes(density, BOX, rng=np.random.default_rng(11))


def test_mixture_modes_locations_and_laplace_masses(mixture_search):
    modes = mixture_search.modes
    assert len(modes) == 2, mixture_search.message
    np.testing.assert_allclose(modes[0].location, CENTRES[0], atol=1e-5)
    np.testing.assert_allclose(modes[1].location, CENTRES[1], atol=1e-5)
    # closed forms: the peak of w N(0, SD^2 I) / 144 and the mass w / 144 of each component
    # (the other component adds exp(-200) there)
    for mode, w in zip(modes, WEIGHTS, strict=True):
        peak = math.log(w / (2 * math.pi * SD**2)) - LOG_BOX_VOLUME
        assert mode.log_density == pytest.approx(peak, abs=1e-8)
        assert mode.log_mass == pytest.approx(math.log(w) - LOG_BOX_VOLUME, abs=1e-3)
        # Laplace covariance in unit coordinates: (SD / 12)^2 I
        np.testing.assert_allclose(mode.unit_covariance, (SD / 12) ** 2 * np.eye(2), rtol=1e-3)
        assert not mode.on_boundary
    np.testing.assert_allclose(mixture_search.mass_fractions(), WEIGHTS, atol=1e-3)
    assert modes[0].n_hits + modes[1].n_hits >= 3
    assert "2 distinct modes" in mixture_search.message
    summary = mixture_search.to_dict()
    assert summary["modes"][0]["location"] == pytest.approx({"a": -3.0, "b": 0.0}, abs=1e-5)


def test_narrow_high_peak_beats_a_broad_basin():
    """The hexadecane situation: a local fit from the broad basin never sees the best mode."""
    prior = JointPrior(["x", "y"], [Uniform(-10.0, 10.0), Uniform(-10.0, 10.0)])

    def loglike(x):
        x = np.atleast_2d(x)
        broad = -0.5 * np.sum(x**2, axis=1) / 2.0**2
        narrow = 20.0 - 0.5 * np.sum((x - [6.0, -5.0]) ** 2, axis=1) / 0.05**2
        return np.logaddexp(broad, narrow)

    density = PosteriorDensity(loglike, prior)
    search = find_modes(density, prior, rng=np.random.default_rng(3))
    np.testing.assert_allclose(search.best.location, [6.0, -5.0], atol=1e-4)
    assert len(search.modes) == 2
    np.testing.assert_allclose(search.modes[1].location, [0.0, 0.0], atol=1e-3)
    # masses: narrow e^20 2 pi 0.05^2 against broad 2 pi 2^2, over the box area 400
    fractions = search.mass_fractions()
    narrow, broad = math.exp(20.0) * 0.05**2, 2.0**2
    assert fractions[0] == pytest.approx(narrow / (narrow + broad), rel=1e-3)


def test_a_curved_ridge_is_one_mode():
    """A banana (Rosenbrock-like) density has one mode, however far apart the end points."""
    prior = JointPrior(["x", "y"], [Uniform(-4.0, 4.0), Uniform(-2.0, 10.0)])

    def loglike(x):
        x = np.atleast_2d(x)
        return -0.5 * (x[:, 1] - x[:, 0] ** 2) ** 2 / 0.3**2 - 0.5 * x[:, 0] ** 2

    search = find_modes(PosteriorDensity(loglike, prior), prior, rng=np.random.default_rng(4))
    assert len(search.modes) == 1, [m.location for m in search.modes]
    np.testing.assert_allclose(search.best.location, [0.0, 0.0], atol=1e-4)


def test_log_uniform_axis_finds_a_mode_decades_away():
    prior = JointPrior(
        ["alpha", "tau"], [LogUniform(1e4, 1e8), Uniform(0.0, 10.0)]
    )  # the mode sits at 1e6.5 1/m, a sharp peak in ln alpha

    def loglike(x):
        x = np.atleast_2d(x)
        return -0.5 * ((np.log10(x[:, 0]) - 6.5) / 0.01) ** 2 - 0.5 * ((x[:, 1] - 3.0) / 0.1) ** 2

    search = find_modes(loglike, prior, rng=np.random.default_rng(5))
    assert search.best.location[0] == pytest.approx(10**6.5, rel=1e-4)
    assert search.best.location[1] == pytest.approx(3.0, abs=1e-4)


def test_minus_inf_region_and_boundary_mode():
    prior = JointPrior(["x", "y"], [Uniform(0.0, 1.0), Uniform(0.0, 1.0)])

    def loglike(x):
        x = np.atleast_2d(x)
        value = -0.5 * ((x[:, 0] - 2.0) / 0.5) ** 2 - 0.5 * ((x[:, 1] - 0.5) / 0.1) ** 2
        return np.where(x[:, 1] < 0.2, -np.inf, value)  # the model is undefined there

    search = find_modes(loglike, prior, rng=np.random.default_rng(6))
    # the maximum is on the bound x = 1: no Laplace mass there
    assert search.best.location == pytest.approx([1.0, 0.5], abs=1e-5)
    assert search.best.on_boundary
    assert search.best.log_mass is None and search.mass_fractions() is None


def test_nan_log_density_raises():
    def nan_right(x):
        x = np.atleast_2d(x)
        return np.where(x[:, 0] > 0, np.nan, -np.sum(x**2, axis=1))

    with pytest.raises(LikelihoodNaNError, match="returned nan"):
        find_modes(nan_right, BOX, rng=np.random.default_rng(0))


def test_bad_settings_are_listed_together():
    with pytest.raises(InputError, match=r"n_starts must be .*; min_barrier and min_separation"):
        find_modes(mixture_loglike, BOX, rng=np.random.default_rng(0), n_starts=0, min_barrier=0)
    with pytest.raises(InputError, match=r"extra_starts has shape \(1, 3\)"):
        find_modes(mixture_loglike, BOX, rng=np.random.default_rng(0), extra_starts=[1, 2, 3])


def test_zero_likelihood_everywhere_raises():
    def zero(x):
        return np.full(len(np.atleast_2d(x)), -np.inf)

    with pytest.raises(InputError, match="-inf at all 64 prior draws"):
        find_modes(zero, BOX, rng=np.random.default_rng(0), n_candidates=64, n_starts=4)


@pytest.mark.parametrize(
    "prior, x",
    [
        (Uniform(-2.0, 6.0), [-2.0, 0.0, 6.0]),
        (LogUniform(1e-3, 1e3), [1e-3, 1.0, 1e3]),
        (Normal(1.0, 0.5), [-1.5, 1.0, 3.5]),
        (TruncatedNormal.positive(0.1, 0.02), [0.0, 0.05, 0.1]),
    ],
)
def test_unit_box_round_trip_and_jacobian(prior, x):
    box = UnitBox.from_prior(JointPrior(["p"], [prior]))
    x = np.array(x)[:, None]
    u = box.to_unit(x)
    np.testing.assert_allclose(box.from_unit(u), x, rtol=1e-12, atol=1e-15)
    h = 1e-6
    numeric = (box.from_unit(u + h) - box.from_unit(u - h)) / (2 * h)
    np.testing.assert_allclose(np.exp(box.log_jacobian(u)), numeric[:, 0], rtol=1e-6)
    if isinstance(prior, Normal):  # unbounded: mu +- 5 sigma
        assert (box.low[0], box.high[0]) == (-1.5, 3.5)
    if isinstance(prior, TruncatedNormal):  # [0, inf): from the bound to mu + 5 sigma
        assert (box.low[0], box.high[0]) == pytest.approx((0.0, 0.2))


def test_overdispersed_starts_one_ensemble_per_mode(mixture_search):
    density = PosteriorDensity(mixture_loglike, BOX)
    starts = overdispersed_starts(
        mixture_search,
        density,
        BOX,
        n_ensembles=3,
        nwalkers=16,
        rng=np.random.default_rng(8),
        prior_fraction=0.25,
    )
    assert starts.shape == (3, 16, 2)
    assert np.all(np.isfinite(density(starts.reshape(-1, 2))))
    n_ball = 12  # 16 walkers, a quarter from the prior
    for k, centre in enumerate([CENTRES[0], CENTRES[1], CENTRES[0]]):
        ball = starts[k, :n_ball]
        # around the mode, 3 times wider than it: sd 3 x 0.3 (limits of 4 standard errors
        # of the mean and ~3 of the sd for 12 draws)
        spread = 3.0 * SD
        assert np.all(np.abs(ball.mean(axis=0) - centre) < 4 * spread / np.sqrt(n_ball))
        assert abs(np.mean(np.std(ball, axis=0, ddof=1)) - spread) < 0.45 * spread
    # the prior draws spread over the box
    assert np.std(starts[:, n_ball:].reshape(-1, 2)) > 2.0


def test_overdispersed_starts_errors(mixture_search):
    with pytest.raises(InputError, match=r"n_ensembles must be an integer >= 2.*prior_fraction"):
        overdispersed_starts(
            mixture_search,
            mixture_loglike,
            BOX,
            n_ensembles=1,
            nwalkers=16,
            rng=np.random.default_rng(0),
            prior_fraction=1.0,
        )
