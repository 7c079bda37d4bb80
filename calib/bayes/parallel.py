"""Pools with a ``map`` for emcee and for running independent jobs side by side.

``make_pool(workers=N)`` gives a local multiprocessing pool,
``make_pool(scheduler="local")`` a dask LocalCluster and
``make_pool(scheduler="tcp://host:8786")`` a client of a running dask scheduler.
Every pool is a context manager, has ``map(func, iterable) -> list`` and ``size``
(number of workers, used to split a vectorised ensemble).

With a likelihood costing tens of microseconds per ensemble, sending walkers to
other processes costs more than it saves; parallelise over models or runs then.

A worker runs calib's compiled batch loops on one thread
(:func:`calib.simulation.threads.one_thread_worker`): the workers fill the machine
already. Local workers are :class:`calib.workers.ProcessPool`'s: spawned, never forked,
stopped in steps that end with SIGKILL, dying with their parent (a run killed with
``kill -9`` leaves no worker behind that would go on writing its checkpoints while
``--resume`` starts again). ``imap_unordered`` yields results as jobs finish, so that
each can be saved at once; ``pool.relay(progress)`` gives the callback to hand to each
job, whose events come back to ``progress`` in the parent.
"""

from __future__ import annotations

import contextlib
import math
import multiprocessing
import os
import queue
import signal
import threading
import time
from collections.abc import Callable, Iterable, Iterator

from calib import workers as _workers
from calib.errors import InputError
from calib.simulation.threads import (
    available_cpus,  # re-exported: CPUs this process may use
    one_thread_worker,
)
from calib.workers import die_with_parent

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

    def relay(self, progress: Callable | None):
        """A context manager giving the progress callback to hand to each job (here:
        ``progress`` itself)."""
        return contextlib.nullcontext(progress)

    def close(self) -> None:
        pass

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def _relay_server(parent: int) -> None:
    """Initializer of the progress relay's manager process (a dask cluster's relay)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    die_with_parent(parent)


class _OnOneThread:
    """``func`` run with calib's batch loops on one thread (a dask worker's task)."""

    def __init__(self, func: Callable):
        self.func = func

    def __call__(self, item):
        one_thread_worker()
        return self.func(item)


class ProcessPool(_workers.ProcessPool):
    """Local worker processes (:class:`calib.workers.ProcessPool`: spawned, never
    forked; closing always completes), each running calib's batch loops on one thread."""

    def __init__(
        self, workers: int, initializer: Callable | None = None, grace: float = _workers.GRACE
    ):
        super().__init__(workers, initializer=initializer or one_thread_worker, grace=grace)


#: seconds a dask client and LocalCluster get to close
DASK_CLOSE = 20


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
        self._remote = scheduler != "local"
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

    def relay(self, progress: Callable | None):
        """A context manager giving the progress callback to hand to each job: events
        come back through a :class:`ProgressRelay` (none from a remote cluster, whose
        workers cannot reach this process)."""
        return ProgressRelay(progress, remote=self._remote)

    def close(self):
        # bounded: a cluster that cannot stop in time is left to its own nannies
        self._client.close(timeout=DASK_CLOSE)
        if self._cluster is not None:
            self._cluster.close(timeout=DASK_CLOSE)


def make_pool(
    workers: int | None = None,
    scheduler: str | None = None,
    *,
    processes: bool = True,
    initializer: Callable | None = None,
) -> SerialPool | ProcessPool | DaskPool:
    """A pool for ``--workers N`` or ``--scheduler ADDRESS`` (``"local"``: a LocalCluster).

    Parameters
    ----------
    workers : int, optional
        Local processes (``None`` or 1: serial), or the LocalCluster's workers.
    scheduler : str, optional
        ``"local"`` or a dask scheduler address such as ``"tcp://10.0.0.2:8786"``.
    processes : bool
        For ``scheduler="local"``: workers as processes rather than threads.
    initializer : callable, optional
        For local processes: run in each worker as it starts (importable by name;
        it must put calib's batch loops on one thread, as
        :func:`calib.simulation.threads.one_thread_worker`, the default, does).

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
    return ProcessPool(workers, initializer=initializer)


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
    """A dask cluster's progress events, relayed to ``progress`` in this process through
    a manager's queue (a local :class:`ProcessPool` has its own channel).

    A context manager whose value, :attr:`callback`, is what to hand to each job (None
    when ``progress`` is None or ``remote``: a remote cluster's workers cannot reach this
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

        self._manager = SyncManager(ctx=multiprocessing.get_context("spawn"))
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
        return self.callback

    def __exit__(self, *exc):
        if self._thread is not None:
            self._stop.set()
            self._thread.join()
        if self._manager is not None:
            self._manager.shutdown()
