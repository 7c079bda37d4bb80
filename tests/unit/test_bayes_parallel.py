"""Pools: multiprocessing and dask give valid sampling runs; bad options raise."""

from __future__ import annotations

import numpy as np
import pytest

from calib.bayes.parallel import SerialPool, make_pool
from calib.bayes.sampler import sample_posterior
from calib.errors import InputError
from calib.priors import JointPrior, Uniform

PRIOR = JointPrior(["a", "b"], [Uniform(-5.0, 5.0), Uniform(-5.0, 5.0)])


def standard_normal(x):
    return -0.5 * float(np.sum(np.square(x)))


def standard_normal_many(x):
    return -0.5 * np.sum(np.square(x), axis=-1)


def check(result):
    assert result.n_steps == 1000
    assert np.all(np.isfinite(result.log_likelihood))
    assert np.all(np.abs(result.mean()) < 0.3)
    assert np.all(np.abs(np.diag(result.covariance()) - 1.0) < 0.4)


def test_process_pool_two_workers():
    with make_pool(workers=2) as pool:
        assert pool.size == 2
        result = sample_posterior(
            standard_normal,
            PRIOR,
            [0.1, 0.1],
            rng=np.random.default_rng(1),
            pool=pool,
            max_steps=1000,
        )
    check(result)


def test_process_pool_with_vectorised_likelihood_matches_serial():
    kwargs = dict(vectorize=True, max_steps=1000)
    serial = sample_posterior(
        standard_normal_many, PRIOR, [0.1, 0.1], rng=np.random.default_rng(2), **kwargs
    )
    with make_pool(workers=2) as pool:
        pooled = sample_posterior(
            standard_normal_many,
            PRIOR,
            [0.1, 0.1],
            rng=np.random.default_rng(2),
            pool=pool,
            **kwargs,
        )
    np.testing.assert_allclose(pooled.samples, serial.samples)
    check(pooled)


def test_dask_local_cluster():
    """A short run (each dask round trip costs milliseconds): valid, and equal to serial."""
    pytest.importorskip("dask.distributed")
    kwargs = dict(vectorize=True, max_steps=60, min_steps=60, check_every=30)
    serial = sample_posterior(
        standard_normal_many, PRIOR, [0.1, 0.1], rng=np.random.default_rng(3), **kwargs
    )
    with make_pool(workers=1, scheduler="local", processes=False) as pool:
        result = sample_posterior(
            standard_normal_many,
            PRIOR,
            [0.1, 0.1],
            rng=np.random.default_rng(3),
            pool=pool,
            **kwargs,
        )
    assert result.n_steps == 60
    assert np.all(np.isfinite(result.log_likelihood))
    np.testing.assert_allclose(result.samples, serial.samples)


def test_serial_by_default():
    assert isinstance(make_pool(), SerialPool)
    assert isinstance(make_pool(workers=1), SerialPool)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        (dict(workers=0), "workers must be an integer >= 1, got 0"),
        (dict(workers=2, scheduler="tcp://10.0.0.1:8786"), "only applies to scheduler='local'"),
        (dict(scheduler=""), "scheduler must be 'local' or an address"),
    ],
)
def test_bad_pool_options(kwargs, match):
    with pytest.raises(InputError, match=match):
        make_pool(**kwargs)
