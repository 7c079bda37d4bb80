"""How many threads calib's compiled batch loops may use (numba ``prange``).

A batch of independent simulations -- the stop-start protocol for the parameter sets
that the surrogate cannot predict (:func:`calib.simulation.protocols.stop_start_peaks_batch`)
-- is shared among threads. By default every CPU this process may run on is used. A
worker process of ``--workers`` or of a dask cluster runs with one thread
(:func:`one_thread_worker`): the workers already fill the machine.

One parallel region runs at a time in a process (:data:`LOCK`): numba's ``workqueue``
threading layer, the one always present, must not be entered from two threads at once.
"""

from __future__ import annotations

import os
import threading

__all__ = ["LOCK", "available_cpus", "one_thread_worker", "set_threads", "threads"]

LOCK = threading.Lock()
_threads: int | None = None


def available_cpus() -> int:
    """CPUs this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):  # pragma: no cover - not Linux
        return os.cpu_count() or 1


def set_threads(n: int | None) -> None:
    """Use at most ``n`` threads in this process (``None``: every available CPU)."""
    global _threads
    if n is not None and (isinstance(n, bool) or not isinstance(n, int) or n < 1):
        raise ValueError(f"threads must be an integer >= 1 or None, got {n!r}")
    _threads = n


def threads() -> int:
    """Threads a batch loop may use now (at least 1, at most numba's thread count)."""
    import numba

    wanted = available_cpus() if _threads is None else _threads
    return max(1, min(wanted, numba.config.NUMBA_NUM_THREADS))


def one_thread_worker() -> None:
    """Initializer of a worker process: calib's batch loops and scipy.fft on one thread,
    for the life of the worker."""
    import scipy.fft

    set_threads(1)
    scipy.fft.set_workers(1).__enter__()
