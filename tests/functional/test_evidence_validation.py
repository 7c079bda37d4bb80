"""Acceptance tests of the evidence and the sampler against closed forms and quadrature.

Tolerances are the requirements (0.2 nats, 3 reported standard errors), not fits
to what the code happens to give. Seeded.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import special, stats

from calib.bayes.evidence import laplace_evidence, thermodynamic_integration
from calib.bayes.sampler import sample_posterior
from calib.priors import JointPrior, LogUniform, Normal

X = np.linspace(0.0, 2.0, 12)
NOISE = 0.1
PRIOR_SD = 5.0


def linear_problem(seed: int):
    """y = a + b x + noise, priors N(0, 5^2): evidence and posterior in closed form."""
    rng = np.random.default_rng(seed)
    y = 0.7 + 1.3 * X + NOISE * rng.standard_normal(X.size)
    design = np.column_stack([np.ones_like(X), X])

    def log_likelihood(theta):
        residual = y - np.atleast_2d(theta) @ design.T
        return -0.5 * np.sum(residual**2, axis=-1) / NOISE**2 - X.size * math.log(
            math.sqrt(2 * math.pi) * NOISE
        )

    covariance = NOISE**2 * np.eye(X.size) + PRIOR_SD**2 * design @ design.T
    log_z = stats.multivariate_normal(np.zeros(X.size), covariance).logpdf(y)
    precision = np.eye(2) / PRIOR_SD**2 + design.T @ design / NOISE**2
    post_cov = np.linalg.inv(precision)
    post_mean = post_cov @ design.T @ y / NOISE**2
    prior = JointPrior(["a", "b"], [Normal(0.0, PRIOR_SD), Normal(0.0, PRIOR_SD)])
    return log_likelihood, prior, float(log_z), post_mean, post_cov


def decay_problem():
    """y = A exp(-x / L) + noise, A ~ LogUniform(0.1, 100), L ~ LogUniform(0.1, 100)."""
    rng = np.random.default_rng(11)
    y = 2.0 * np.exp(-X / 0.8) + 0.05 * rng.standard_normal(X.size)

    def log_likelihood(theta):
        theta = np.atleast_2d(theta)
        model = theta[:, :1] * np.exp(-X / theta[:, 1:2])
        return -0.5 * np.sum((y - model) ** 2, axis=-1) / 0.05**2 - X.size * math.log(
            math.sqrt(2 * math.pi) * 0.05
        )

    prior = JointPrior(["A", "L"], [LogUniform(0.1, 100.0), LogUniform(0.1, 100.0)])
    # quadrature in (ln A, ln L) on a grid fine against the posterior width (~0.02 in ln A)
    u = np.linspace(math.log(0.1), math.log(100.0), 3001)
    ua, ul = np.meshgrid(u, u, indexing="ij")
    points = np.column_stack([np.exp(ua).ravel(), np.exp(ul).ravel()])
    log_like = np.concatenate(
        [log_likelihood(chunk) for chunk in np.array_split(points, 50)]
    ).reshape(ua.shape)
    # prior density in u is uniform: 1 / ln(1000) per axis
    du = u[1] - u[0]
    log_z = special.logsumexp(log_like) + 2 * math.log(du) - 2 * math.log(math.log(1000.0))
    return log_likelihood, prior, float(log_z)


def test_ti_linear_gaussian_closed_form(rng):
    log_likelihood, prior, log_z, _, _ = linear_problem(seed=1)
    result = thermodynamic_integration(log_likelihood, prior, np.zeros(2), rng=rng, vectorize=True)
    assert result.converged, result.message
    error = result.log_evidence - log_z
    assert abs(error) < 0.2, (result.message, log_z)
    assert abs(error) < 3 * result.error, (result.message, log_z)
    assert abs(result.stepping_stone - log_z) < 0.2, (result.stepping_stone, log_z)
    assert result.betas[0] == 0.0 and result.betas[-1] == 1.0
    assert result.mc_error > 0 and result.discretisation_error >= 0
    assert result.error == pytest.approx(math.hypot(result.mc_error, result.discretisation_error))


def test_laplace_is_exact_for_gaussian_prior_and_likelihood():
    log_likelihood, prior, log_z, post_mean, _ = linear_problem(seed=1)
    result = laplace_evidence(log_likelihood, prior, np.zeros(2), vectorize=True)
    assert result.positive_definite
    np.testing.assert_allclose(result.x_map, post_mean, atol=1e-6)
    assert result.log_evidence == pytest.approx(log_z, abs=1e-4)


def test_ti_nonlinear_log_uniform_against_quadrature():
    log_likelihood, prior, log_z = decay_problem()
    result = thermodynamic_integration(
        log_likelihood, prior, np.array([1.0, 1.0]), rng=np.random.default_rng(5), vectorize=True
    )
    assert result.converged, result.message
    error = result.log_evidence - log_z
    assert abs(error) < 0.2, (result.message, log_z)
    assert abs(error) < 3 * result.error, (result.message, log_z)
    assert abs(result.stepping_stone - log_z) < 0.2, (result.stepping_stone, log_z)


@pytest.mark.slow
def test_ti_error_matches_spread_over_seeds():
    """Spread of TI over 8 seeds vs the reported MC error.

    With 8 replicas the sample standard deviation s obeys 7 s^2 / sigma^2 ~ chi2(7),
    so s / sigma lies in [0.40, 1.53] with probability 0.98. The bias
    (discretisation) is not part of the spread; it is checked against truth above.
    """
    log_likelihood, prior, log_z, _, _ = linear_problem(seed=1)
    estimates, mc_errors = [], []
    for seed in range(8):
        result = thermodynamic_integration(
            log_likelihood,
            prior,
            np.zeros(2),
            rng=np.random.default_rng(100 + seed),
            vectorize=True,
        )
        estimates.append(result.log_evidence)
        mc_errors.append(result.mc_error)
    ratio = np.std(estimates, ddof=1) / np.sqrt(np.mean(np.square(mc_errors)))
    assert 0.40 < ratio < 1.53, (estimates, mc_errors)
    assert abs(np.mean(estimates) - log_z) < 0.2


@pytest.mark.slow
def test_credible_intervals_cover_truth():
    """95 % intervals over 40 data replicas: coverage count ~ Binomial(80, 0.95).

    Two parameters x 40 replicas = 80 intervals (correlated within a replica);
    P(count <= 69) ~ 0.3 % for independent intervals, so 70 <= count is required.
    """
    covered = 0
    truth = np.array([0.7, 1.3])
    for seed in range(40):
        log_likelihood, prior, _, _, _ = linear_problem(seed=1000 + seed)
        result = sample_posterior(
            log_likelihood, prior, truth, rng=np.random.default_rng(seed), vectorize=True
        )
        interval = result.credible_interval(0.95)
        covered += int(np.sum((interval[:, 0] <= truth) & (truth <= interval[:, 1])))
    assert covered >= 70, covered


def test_sampler_recovers_linear_gaussian_posterior(rng):
    log_likelihood, prior, _, post_mean, post_cov = linear_problem(seed=2)
    result = sample_posterior(log_likelihood, prior, post_mean, rng=rng, vectorize=True)
    assert result.converged, result.message
    n_eff = result.effective_sample_size
    assert np.all(np.abs(result.mean() - post_mean) < 4 * np.sqrt(np.diag(post_cov) / n_eff))
    np.testing.assert_allclose(
        np.diag(result.covariance()), np.diag(post_cov), rtol=4 * math.sqrt(2 / n_eff)
    )


@pytest.mark.parametrize("queue", [1, 16], ids=["one point at a time", "batched queue"])
@pytest.mark.parametrize("which", ["linear Gaussian", "decay, log-uniform priors"])
def test_nested_sampling_against_closed_form_and_quadrature(which, queue):
    """The second method (dynesty) on the same references as thermodynamic integration,
    proposing one point at a time and with the batched queue the fit uses."""
    from calib.bayes.nested import nested_sampling

    if which == "linear Gaussian":
        log_likelihood, prior, log_z, _, _ = linear_problem(3)
    else:
        log_likelihood, prior, log_z = decay_problem()
    result = nested_sampling(
        log_likelihood, prior, rng=np.random.default_rng(8), n_live=400, queue_size=queue
    )
    assert abs(result.log_evidence - log_z) < max(0.2, 3 * result.error)
    assert 0 < result.error < 0.5


def test_batched_nested_sampling_counts_every_evaluation():
    """With the batched queue, ln L is called on many rows at once; the calls dynesty
    reports are the rows evaluated, less only those still queued when it stops."""
    from calib.bayes.nested import QUEUE_SIZE, nested_sampling

    log_likelihood, prior, log_z, _, _ = linear_problem(2)
    rows = []

    def counted(x):
        x = np.atleast_2d(x)
        rows.append(x.shape[0])
        return log_likelihood(x)

    result = nested_sampling(counted, prior, rng=np.random.default_rng(3), n_live=100)
    evaluated = sum(rows)
    assert max(rows) > 1  # batched
    assert len(rows) < evaluated / 4  # far fewer calls than points
    assert 0 <= evaluated - result.n_calls < 0.05 * evaluated
    assert abs(result.log_evidence - log_z) < max(0.3, 3 * result.error)
    assert QUEUE_SIZE > 1


def test_ladder_spends_no_steps_below_the_quadrature_error():
    """With few temperatures the discretisation error is large (~1.7 nats on the decay
    problem with K = 8): each rung is refined only until the Monte Carlo error is a third
    of it, and ln Z still agrees with the quadrature within its reported error."""
    log_likelihood, prior, log_z = decay_problem()
    result = thermodynamic_integration(
        log_likelihood,
        prior,
        np.array([2.0, 0.8]),
        rng=np.random.default_rng(5),
        n_temperatures=8,
        vectorize=True,
    )
    assert result.converged, result.message
    assert result.discretisation_error > 0.5
    assert result.mc_error <= result.discretisation_error / 3
    assert abs(result.log_evidence - log_z) < 3 * result.error, (result.message, log_z)
    # the floor alone (0.01 nats a rung) needed 5000 steps on this problem
    assert result.rungs[-1].n_steps < 5000
