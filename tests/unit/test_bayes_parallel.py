"""Pools: multiprocessing and dask give valid sampling runs; bad options raise."""

from __future__ import annotations

import time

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


def _progress_job(callback):
    for done in range(1, 4):
        callback("job", done, 3)
    return True


def test_each_pool_relays_its_jobs_progress():
    """Local workers send their events through their pipes, a LocalCluster's through a
    manager's queue; serially the callback is the caller's own."""
    pytest.importorskip("dask.distributed")
    for pool in (make_pool(workers=2), make_pool(workers=1, scheduler="local")):
        seen = []
        with pool, pool.relay(lambda *e, seen=seen: seen.append(e)) as callback:
            assert all(pool.map(_progress_job, [callback, callback]))
            deadline = time.monotonic() + 10
            while ("job", 3, 3) not in seen and time.monotonic() < deadline:
                time.sleep(0.05)
        assert ("job", 3, 3) in seen, type(pool)  # the last event of a stage is never dropped
    seen = []
    with SerialPool().relay(lambda *e: seen.append(e)) as callback:
        _progress_job(callback)
    assert seen == [("job", 1, 3), ("job", 2, 3), ("job", 3, 3)]


def test_progress_relay_is_off_without_a_callback_or_for_remote_workers():
    from calib.bayes.parallel import ProgressRelay

    with ProgressRelay(None) as callback:
        assert callback is None
    with ProgressRelay(print, remote=True) as callback:
        assert callback is None


def test_imap_unordered_gives_every_result():
    with make_pool(workers=2) as pool:
        assert sorted(pool.imap_unordered(abs, [-3, 1, -2])) == [1, 2, 3]
    assert list(SerialPool().imap_unordered(abs, [-3, 1])) == [3, 1]


def test_auto_workers_one_per_law_up_to_the_cpus(monkeypatch):
    import calib.bayes.parallel as parallel
    from calib.fitting import FitSettings, resolve_workers

    monkeypatch.setattr(parallel, "available_cpus", lambda: 2)
    assert resolve_workers(FitSettings(workers="auto"), 3) == 2
    assert resolve_workers(FitSettings(workers="auto"), 1) is None
    assert resolve_workers(FitSettings(workers="auto", scheduler="local"), 2) == 2
    assert resolve_workers(FitSettings(workers="auto", scheduler="tcp://10.0.0.2:8786"), 2) is None
    assert resolve_workers(FitSettings(workers=3), 1) == 3
    assert resolve_workers(FitSettings(), 2) is None  # the API's default: serial
    monkeypatch.setattr(parallel, "available_cpus", lambda: 1)
    assert resolve_workers(FitSettings(workers="auto"), 2) is None
