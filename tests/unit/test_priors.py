"""Priors: normalisation, sampling agrees with the density, support and errors."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from scipy import integrate

from calib.errors import InputError
from calib.priors import JointPrior, LogUniform, Normal, TruncatedNormal, Uniform

PRIORS = [
    Uniform(-2.0, 5.0),
    LogUniform(1e-3, 1e2),
    Normal(1.5, 0.3),
    TruncatedNormal(0.2, 1.0, 0.0, 3.0),
    TruncatedNormal.positive(0.1, 0.05),
    TruncatedNormal(10.0, 1.0, 13.0, math.inf),  # far upper tail
]


@pytest.mark.parametrize("prior", PRIORS, ids=repr)
def test_prior_integrates_to_one(prior):
    lo, hi = (v if math.isfinite(v) else math.copysign(60.0, v) for v in prior.support)
    breaks = np.geomspace(lo, hi, 60) if lo > 0 else np.linspace(lo, hi, 60)
    total = sum(
        integrate.quad(lambda x: math.exp(float(prior.logpdf(x))), a, b, epsabs=1e-13)[0]
        for a, b in itertools.pairwise(breaks)
    )
    assert total == pytest.approx(1.0, abs=1e-8)


@pytest.mark.parametrize("prior", PRIORS, ids=repr)
def test_samples_follow_density(prior, rng):
    draws = prior.sample(rng, 20000)
    assert draws.shape == (20000,)
    assert np.all(prior.contains(draws))
    # the mean of the draws matches the mean of the density within 5 standard errors
    lo, hi = (v if math.isfinite(v) else math.copysign(60.0, v) for v in prior.support)
    breaks = np.geomspace(lo, hi, 60) if lo > 0 else np.linspace(lo, hi, 60)
    mean = sum(
        integrate.quad(lambda x: x * math.exp(float(prior.logpdf(x))), a, b)[0]
        for a, b in itertools.pairwise(breaks)
    )
    assert abs(draws.mean() - mean) < 5 * draws.std() / math.sqrt(len(draws))


@pytest.mark.parametrize("prior", PRIORS, ids=repr)
def test_logpdf_is_vectorised_and_minus_inf_outside(prior):
    x = np.array([[prior.low - 1.0, prior.high + 1.0]])
    values = prior.logpdf(x)
    assert values.shape == (1, 2)
    if math.isfinite(prior.low):
        assert values[0, 0] == -np.inf
    if math.isfinite(prior.high):
        assert values[0, 1] == -np.inf
    assert isinstance(prior.describe(), str) and prior.describe()


def test_loguniform_value():
    prior = LogUniform(1.0, math.e**2)
    assert float(prior.logpdf(2.0)) == pytest.approx(-math.log(2.0) - math.log(2.0))


@pytest.mark.parametrize(
    ("make", "match"),
    [
        (lambda: Uniform(1.0, 1.0), "low < high"),
        (lambda: LogUniform(0.0, 1.0), "low > 0"),
        (lambda: Normal(0.0, -1.0), "sigma > 0"),
        (lambda: TruncatedNormal(0.0, 1.0, 40.0, 50.0), "holds no probability"),
        (lambda: TruncatedNormal.positive(-1.0, 0.1), "value > 0"),
        (lambda: Uniform(float("nan"), 1.0), "finite"),
    ],
)
def test_bad_priors_raise(make, match):
    with pytest.raises(InputError, match=match):
        make()


def test_joint_prior(rng):
    joint = JointPrior(["a", "b"], [Normal(0.0, 1.0), LogUniform(1.0, 10.0)])
    draws = joint.sample(rng, 100)
    assert draws.shape == (100, 2)
    expected = Normal(0.0, 1.0).logpdf(draws[:, 0]) + LogUniform(1.0, 10.0).logpdf(draws[:, 1])
    np.testing.assert_allclose(joint.logpdf(draws), expected)
    assert joint.logpdf(draws.reshape(10, 10, 2)).shape == (10, 10)
    assert joint.logpdf([0.0, 20.0]) == -np.inf
    assert "b ~ LogUniform(1, 10)" in joint.describe()
    with pytest.raises(InputError, match=r"shape \(3,\), but \(\.\.\., 2\)"):
        joint.logpdf([1.0, 2.0, 3.0])


def test_joint_prior_lists_every_problem():
    with pytest.raises(InputError, match=r"2 names but 1 priors.*duplicated names \['a'\]"):
        JointPrior(["a", "a"], [Normal(0.0, 1.0)])
