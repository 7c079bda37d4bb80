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


def test_progress_relay_brings_worker_events_back():
    from calib.bayes.parallel import ProgressRelay

    seen = []
    with make_pool(workers=2) as pool, ProgressRelay(lambda *e: seen.append(e)) as relay:
        assert all(pool.map(_progress_job, [relay.callback, relay.callback]))
        deadline = time.monotonic() + 10
        while ("job", 3, 3) not in seen and time.monotonic() < deadline:
            time.sleep(0.05)
    assert ("job", 3, 3) in seen  # the last event of a stage is never dropped


def test_progress_relay_is_off_without_a_callback_or_for_remote_workers():
    from calib.bayes.parallel import ProgressRelay

    with ProgressRelay(None) as relay:
        assert relay.callback is None
    with ProgressRelay(print, remote=True) as relay:
        assert relay.callback is None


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


@pytest.mark.skipif(not __import__("sys").platform.startswith("linux"), reason="prctl: Linux")
def test_workers_die_with_their_parent(tmp_path):
    """A run killed with kill -9 leaves no process behind (a worker would go on writing
    its checkpoints while --resume starts again)."""
    import os
    import signal
    import subprocess
    import sys

    script = (
        "import time\n"
        "from calib.bayes.parallel import make_pool\n"
        "from calib.bayes.parallel import ProgressRelay\n"
        "with make_pool(workers=2) as pool, ProgressRelay(print) as relay:\n"
        "    pool._pool.map_async(time.sleep, [120, 120])  # both workers busy\n"
        "    time.sleep(0.5)\n"
        "    pids = [p.pid for p in pool._pool._pool] + [relay._manager._process.pid]\n"
        "    print(*pids, flush=True)\n"
        "    time.sleep(120)\n"
    )
    parent = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, text=True)
    try:
        pids = [int(p) for p in parent.stdout.readline().split()]
        assert len(pids) == 3  # two workers and the progress relay's manager
        parent.send_signal(signal.SIGKILL)
        parent.wait(timeout=10)
        deadline = time.monotonic() + 10
        alive = pids
        while alive and time.monotonic() < deadline:
            time.sleep(0.1)
            alive = [p for p in pids if _running(p)]
        assert not alive, f"workers {alive} outlived their parent"
    finally:
        parent.kill()
        for p in pids if "pids" in locals() else []:
            if _running(p):
                os.kill(p, signal.SIGKILL)


def _running(pid: int) -> bool:
    """Whether process ``pid`` exists and is not a zombie."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().split(")")[-1].split()[0] != "Z"
    except OSError:
        return False
