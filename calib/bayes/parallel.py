"""Pools with a ``map`` for emcee and for running independent jobs side by side.

``make_pool(workers=N)`` gives a local multiprocessing pool,
``make_pool(scheduler="local")`` a dask LocalCluster and
``make_pool(scheduler="tcp://host:8786")`` a client of a running dask scheduler.
Every pool is a context manager, has ``map(func, iterable) -> list`` and ``size``
(number of workers, used to split a vectorised ensemble).

With a likelihood costing tens of microseconds per ensemble, sending walkers to
other processes costs more than it saves; parallelise over models or runs then.

A worker runs calib's compiled batch loops on one thread
(:func:`calib.simulation.threads.set_threads`): the workers fill the machine already.
A local worker ignores Ctrl-C (the parent stops the pool) and, on Linux, dies with its
parent: a run killed with ``kill -9`` leaves no worker behind that would go on writing
its checkpoints while ``--resume`` starts again. ``imap_unordered`` yields results as
jobs finish, so that each can be saved at once; :class:`ProgressRelay` brings the
workers' progress events back to the parent's callback.
"""

from __future__ import annotations

import contextlib
import math
import multiprocessing
import os
import queue
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterable, Iterator

from calib.errors import InputError
from calib.simulation.threads import available_cpus  # re-exported: CPUs this process may use

__all__ = [
    "DaskPool",
    "ProcessPool",
    "ProgressRelay",
    "SerialPool",
    "available_cpus",
    "make_pool",
]


class SerialPool:
    """``map`` in this process."""

    size = 1

    def map(self, func: Callable, iterable: Iterable) -> list:
        return list(map(func, iterable))

    def imap_unordered(self, func: Callable, iterable: Iterable) -> Iterator:
        """``func`` of each item, yielded as each finishes (here: in order)."""
        return map(func, iterable)

    def close(self) -> None:
        pass

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def _one_thread() -> None:
    """calib's batch loops and scipy.fft on one thread in this worker."""
    import scipy.fft

    from calib.simulation.threads import set_threads

    set_threads(1)
    scipy.fft.set_workers(1).__enter__()  # for the life of the worker


#: prctl(2) option: the signal this process receives when its parent dies
_PR_SET_PDEATHSIG = 1


def _die_with_parent(parent: int) -> None:
    """On Linux, have the kernel terminate this worker when its parent dies."""
    if not sys.platform.startswith("linux"):
        return
    import ctypes

    try:
        ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_PDEATHSIG, signal.SIGTERM)
    except (OSError, AttributeError):  # pragma: no cover - no prctl in this libc
        return
    if os.getppid() != parent:  # the parent died before the request took effect
        os._exit(1)


def _unwind(signum, _frame):
    """SIGTERM in a worker (the pool stopping, or the parent gone): unwind, so that open
    files are closed (a checkpoint being written finishes first,
    :func:`calib.atomic.deferred_signals`)."""
    raise SystemExit(128 + signum)


def _local_worker(parent: int) -> None:
    """Initializer of a local worker process (module docstring)."""
    _one_thread()
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, _unwind)
    _die_with_parent(parent)


def _relay_server(parent: int) -> None:
    """Initializer of the progress relay's manager process."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    _die_with_parent(parent)


class _OnOneThread:
    """``func`` run with calib's batch loops on one thread (a dask worker's task)."""

    def __init__(self, func: Callable):
        self.func = func

    def __call__(self, item):
        _one_thread()
        return self.func(item)


class ProcessPool(SerialPool):
    """A local :class:`multiprocessing.pool.Pool` of ``workers`` processes."""

    def __init__(self, workers: int):
        self.size = int(workers)
        self._pool = multiprocessing.get_context().Pool(
            self.size, initializer=_local_worker, initargs=(os.getpid(),)
        )

    def map(self, func, iterable):
        return self._pool.map(func, list(iterable))

    def imap_unordered(self, func, iterable):
        return self._pool.imap_unordered(func, list(iterable))

    def close(self):
        self._pool.terminate()
        self._pool.join()


class DaskPool(SerialPool):
    """A dask.distributed client; ``map`` submits every item and gathers the results.

    Parameters
    ----------
    scheduler : str
        ``"local"`` for a new LocalCluster, else a scheduler address.
    workers : int, optional
        Workers of the LocalCluster (default 1).
    processes : bool
        LocalCluster workers as processes (else threads in this process).
    """

    def __init__(self, scheduler: str, workers: int | None = None, processes: bool = True):
        try:
            from dask.distributed import Client, LocalCluster
        except ImportError as error:  # pragma: no cover - depends on the install
            raise InputError(
                "--scheduler needs dask.distributed: pip install 'calib[cluster]'"
            ) from error
        self._cluster = None
        # workers in other processes run one thread each; threads of this process share
        # its batch loops, one parallel region at a time (calib.simulation.threads)
        self._wrap = _OnOneThread if processes or scheduler != "local" else (lambda f: f)
        if scheduler == "local":
            self._cluster = LocalCluster(
                n_workers=workers or 1,
                threads_per_worker=1,
                processes=processes,
                dashboard_address=None,
            )
            self._client = Client(self._cluster)
        else:
            self._client = Client(scheduler)
        self.size = max(1, len(self._client.scheduler_info()["workers"]))

    @property
    def client(self):
        """The underlying :class:`dask.distributed.Client`."""
        return self._client

    def map(self, func, iterable):
        futures = self._client.map(self._wrap(func), list(iterable), pure=False)
        return self._client.gather(futures)

    def imap_unordered(self, func, iterable):
        from dask.distributed import as_completed

        futures = self._client.map(self._wrap(func), list(iterable), pure=False)
        for future in as_completed(futures):
            yield future.result()

    def close(self):
        self._client.close()
        if self._cluster is not None:
            self._cluster.close()


def make_pool(
    workers: int | None = None, scheduler: str | None = None, *, processes: bool = True
) -> SerialPool:
    """A pool for ``--workers N`` or ``--scheduler ADDRESS`` (``"local"``: a LocalCluster).

    Parameters
    ----------
    workers : int, optional
        Local processes (``None`` or 1: serial), or the LocalCluster's workers.
    scheduler : str, optional
        ``"local"`` or a dask scheduler address such as ``"tcp://10.0.0.2:8786"``.
    processes : bool
        For ``scheduler="local"``: workers as processes rather than threads.

    Returns
    -------
    SerialPool, ProcessPool or DaskPool
        Use as a context manager so that the workers are shut down.
    """
    if workers is not None and (
        isinstance(workers, bool) or not isinstance(workers, int) or workers < 1
    ):
        raise InputError(f"workers must be an integer >= 1, got {workers!r}")
    if scheduler is not None:
        if not isinstance(scheduler, str) or not scheduler.strip():
            raise InputError(f"scheduler must be 'local' or an address, got {scheduler!r}")
        if scheduler != "local" and workers is not None:
            raise InputError(
                f"workers={workers} only applies to scheduler='local'; a remote scheduler "
                f"({scheduler}) has its own workers"
            )
        return DaskPool(scheduler, workers=workers, processes=processes)
    if workers is None or workers == 1:
        return SerialPool()
    return ProcessPool(workers)


class _QueueProgress:
    """A picklable progress callback that sends (label, done, total) to a queue, at most
    every ``interval`` seconds per label (and always the last event of a stage)."""

    def __init__(self, events, interval: float = 0.2):
        self.events = events
        self.interval = interval
        self._sent: dict[str, float] = {}

    def __call__(self, label: str, done: int, total: int) -> None:
        now = time.monotonic()
        if done < total and now - self._sent.get(label, -math.inf) < self.interval:
            return
        self._sent[label] = now
        # the parent gone: nothing to show
        with contextlib.suppress(OSError, EOFError, BrokenPipeError):
            self.events.put((label, done, total))


class ProgressRelay:
    """The workers' progress events, relayed to ``progress`` in this process.

    Use as a context manager; :attr:`callback` is what to hand to each job (None when
    ``progress`` is None or ``remote``: a remote cluster's workers cannot reach this
    process's queue).
    """

    def __init__(self, progress: Callable | None, remote: bool = False):
        self.progress = progress
        self.callback = None
        self._manager = None
        self._thread = None
        if progress is None or remote:
            return
        from multiprocessing.managers import SyncManager

        self._manager = SyncManager(ctx=multiprocessing.get_context())
        self._manager.start(_relay_server, (os.getpid(),))
        self._events = self._manager.Queue()
        self.callback = _QueueProgress(self._events)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._relay, daemon=True)
        self._thread.start()

    def _relay(self) -> None:
        while not self._stop.is_set():
            try:
                label, done, total = self._events.get(timeout=0.1)
            except queue.Empty:
                continue
            except (OSError, EOFError, BrokenPipeError):
                return
            self.progress(label, done, total)
        with contextlib.suppress(queue.Empty, OSError, EOFError, BrokenPipeError):
            while True:  # what is still queued, then stop
                self.progress(*self._events.get_nowait())

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        if self._thread is not None:
            self._stop.set()
            self._thread.join()
        if self._manager is not None:
            self._manager.shutdown()
