"""sample_posterior: known Gaussian posterior, error paths, resume from HDF5."""

from __future__ import annotations

import emcee
import numpy as np
import pytest

from calib.bayes.sampler import LikelihoodNaNError, integrated_time, sample_posterior
from calib.errors import InputError
from calib.priors import JointPrior, Normal, Uniform

MEAN = np.array([1.0, -2.0])
COV = np.array([[0.04, 0.018], [0.018, 0.09]])
PRECISION = np.linalg.inv(COV)
FLAT = JointPrior(["a", "b"], [Uniform(-10.0, 10.0), Uniform(-10.0, 10.0)])


def gaussian_loglike(x):
    d = np.asarray(x) - MEAN
    return -0.5 * np.einsum("...i,ij,...j->...", d, PRECISION, d)


def test_recovers_known_gaussian(rng):
    result = sample_posterior(gaussian_loglike, FLAT, MEAN + 0.1, rng=rng, vectorize=True)
    assert result.converged, result.message
    assert result.chain_over_tau > 50
    n_eff = result.effective_sample_size
    # mean within 4 standard errors, covariance within 4 of its relative standard error
    assert np.all(np.abs(result.mean() - MEAN) < 4 * np.sqrt(np.diag(COV) / n_eff))
    np.testing.assert_allclose(result.covariance(), COV, rtol=4 * np.sqrt(2 / n_eff), atol=0.01)
    assert 0.5 < result.acceptance_fraction < 0.8
    assert result.burn >= 2 * np.max(result.autocorr_time) - 1
    assert result.samples.shape == (len(result.log_likelihood), 2)
    np.testing.assert_allclose(result.log_likelihood, gaussian_loglike(result.samples))
    with pytest.raises(ValueError, match="read-only"):
        result.samples[0, 0] = 1.0


def test_scalar_and_vectorised_likelihoods_agree(rng):
    kwargs = dict(max_steps=300, min_steps=300, check_every=100)
    seed = 7
    one = sample_posterior(
        gaussian_loglike, FLAT, MEAN, rng=np.random.default_rng(seed), vectorize=False, **kwargs
    )
    many = sample_posterior(
        gaussian_loglike, FLAT, MEAN, rng=np.random.default_rng(seed), vectorize=True, **kwargs
    )
    np.testing.assert_allclose(one.samples, many.samples)


def test_nan_likelihood_raises(rng):
    def nan_sometimes(x):
        return np.nan if x[0] > MEAN[0] + 0.05 else gaussian_loglike(x)

    with pytest.raises(LikelihoodNaNError, match=r"returned nan at a=.*bug in the likelihood"):
        sample_posterior(nan_sometimes, FLAT, MEAN, rng=rng, max_steps=500)


def test_nan_from_vectorised_likelihood_raises(rng):
    def nan_everywhere(x):
        return np.full(len(x), np.nan)

    with pytest.raises(LikelihoodNaNError, match="returned nan"):
        sample_posterior(nan_everywhere, FLAT, MEAN, rng=rng, vectorize=True)


def test_minus_inf_region_is_never_visited(rng):
    def cut(x):
        x = np.atleast_2d(x)
        return np.where(x[:, 1] < MEAN[1], -np.inf, gaussian_loglike(x))

    result = sample_posterior(cut, FLAT, MEAN + 0.2, rng=rng, vectorize=True, max_steps=3000)
    assert np.all(result.samples[:, 1] >= MEAN[1])
    assert np.all(np.isfinite(result.log_likelihood))


def test_outside_prior_gives_minus_inf_without_calling_likelihood(rng):
    calls = []

    def spy(x):
        calls.append(np.array(x))
        return gaussian_loglike(x)

    narrow = JointPrior(["a", "b"], [Uniform(0.9, 1.1), Uniform(-10.0, 10.0)])
    result = sample_posterior(spy, narrow, MEAN, rng=rng, vectorize=True, max_steps=1000)
    assert np.all((result.samples[:, 0] >= 0.9) & (result.samples[:, 0] <= 1.1))
    assert all(np.all((c[:, 0] >= 0.9) & (c[:, 0] <= 1.1)) for c in calls)


def test_too_few_walkers_raises(rng):
    with pytest.raises(InputError, match=r"nwalkers=3 is below 2 \* ndim = 4"):
        sample_posterior(gaussian_loglike, FLAT, MEAN, rng=rng, nwalkers=3)


def test_start_outside_support_raises(rng):
    with pytest.raises(InputError, match=r"a=20.0 not in \[-10, 10\]"):
        sample_posterior(gaussian_loglike, FLAT, [20.0, 0.0], rng=rng)


def test_step_cap_reports_not_converged(rng):
    result = sample_posterior(
        gaussian_loglike, FLAT, MEAN, rng=rng, vectorize=True, max_steps=300, min_steps=200
    )
    assert not result.converged
    assert "step cap max_steps=300" in result.message
    assert result.n_steps == 300


def test_ball_reflected_into_support(rng):
    prior = JointPrior(["a", "b"], [Uniform(0.0, 1.0), Normal(0.0, 1.0)])
    result = sample_posterior(
        lambda x: np.zeros(len(x)), prior, [0.0, 0.0], rng=rng, vectorize=True, max_steps=200
    )
    assert np.all(result.samples[:, 0] >= 0.0)


def test_integrated_time_matches_emcee(rng):
    chain = np.zeros((2000, 8, 2))
    for i in range(1, len(chain)):
        chain[i] = 0.9 * chain[i - 1] + rng.normal(size=(8, 2))
    np.testing.assert_allclose(integrated_time(chain), emcee.autocorr.integrated_time(chain, tol=0))


class Interrupt(Exception):
    pass


def test_resume_continues_an_interrupted_chain(tmp_path):
    path = tmp_path / "chains.h5"
    kwargs = dict(vectorize=True, max_steps=800, min_steps=800, check_every=100)
    reference = sample_posterior(
        gaussian_loglike, FLAT, MEAN, rng=np.random.default_rng(3), **kwargs
    )

    calls = {"n": 0}

    def dies_after_500_steps(x):
        calls["n"] += 1
        if calls["n"] > 2 * 500 + 1:  # two half-ensemble calls per step, one at the start
            raise Interrupt
        return gaussian_loglike(x)

    with pytest.raises(Interrupt):
        sample_posterior(
            dies_after_500_steps,
            FLAT,
            MEAN,
            rng=np.random.default_rng(3),
            backend_path=path,
            backend_group="run-a",
            **kwargs,
        )
    stored = emcee.backends.HDFBackend(str(path), name="run-a", read_only=True)
    assert stored.iteration == 500  # nothing lost, although the last write was due at 600

    # another run shares the file in its own group
    sample_posterior(
        gaussian_loglike,
        FLAT,
        MEAN,
        rng=np.random.default_rng(4),
        backend_path=path,
        backend_group="run-b",
        max_steps=200,
        vectorize=True,
    )
    resumed = sample_posterior(
        gaussian_loglike,
        FLAT,
        MEAN,
        rng=np.random.default_rng(99),  # ignored on resume: the stored state carries on
        backend_path=path,
        backend_group="run-a",
        resume=True,
        **kwargs,
    )
    assert resumed.n_steps == 800
    full = emcee.backends.HDFBackend(str(path), name="run-a", read_only=True)
    assert full.iteration == 800
    chain = full.get_chain()
    np.testing.assert_array_equal(chain[:500], stored.get_chain()[:500])
    # the interrupted and resumed chain is the chain of an uninterrupted run
    np.testing.assert_array_equal(resumed.samples, reference.samples)


def test_resume_without_backend_raises(rng):
    with pytest.raises(InputError, match="resume=True needs a backend_path"):
        sample_posterior(gaussian_loglike, FLAT, MEAN, rng=rng, resume=True)


def test_resume_with_other_walkers_is_refused_with_a_clear_error(tmp_path):
    """Measured: resuming with another walker count died on emcee's bare ValueError
    (a traceback for the user) before calib's own check could speak."""
    path = tmp_path / "chains.h5"
    kwargs = dict(vectorize=True, max_steps=200, min_steps=200, check_every=100)
    sample_posterior(
        gaussian_loglike, FLAT, MEAN, rng=np.random.default_rng(3), backend_path=path, **kwargs
    )
    with pytest.raises(InputError, match=r"cannot resume .*: it holds 32 walkers x 2 param"):
        sample_posterior(
            gaussian_loglike,
            FLAT,
            MEAN,
            rng=np.random.default_rng(3),
            backend_path=path,
            resume=True,
            nwalkers=16,
            **kwargs,
        )
