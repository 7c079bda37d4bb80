"""A pool of worker processes that cannot hang: every way out ends with no worker left.

:class:`ProcessPool` runs jobs in ``size`` worker processes. It is built so that
closing it always completes, whatever state the workers are in:

- **No fork.** Each worker is a fresh interpreter (``python -c``, in a process group
  of its own), never a copy of a process that may already run threads (numba's,
  OpenBLAS's), whose locks could be held by a thread that does not exist in the copy.
  Unlike multiprocessing's ``spawn`` it does not import the caller's ``__main__``
  again: a script that calls ``calib.fit(..., workers=2)`` needs no
  ``if __name__ == "__main__"`` guard. The worker gets the caller's ``sys.path``.
- **No shared locks.** Each worker has its own pipe to the parent, which sends it one
  job at a time and reads its results, progress events and errors there. There is no
  shared task queue whose lock a stopped worker could hold (``multiprocessing.Pool``'s
  ``terminate`` can wait forever for a worker blocked on that lock when the SIGTERM
  meant to stop it is delivered to another of its threads).
- **Closing in three steps.** ``close`` asks idle workers to exit (a message they read
  at once), sends SIGTERM to workers still on a job (they unwind: a checkpoint being
  written finishes first, :func:`calib.atomic.deferred_signals`) and closes the pipes,
  so that a worker blocked on one sees its end; after ``grace`` seconds, any worker
  still alive is killed with SIGKILL, which cannot be ignored.
- **A worker that dies is an error, not a wait.** Its pipe closes; the job it held is
  reported as failed (``multiprocessing.Pool`` would wait for its result forever).
- **Quiet.** A worker stopped by the pool or by its parent's death exits without a
  traceback; an exception raised by a job is raised again in the parent, with the
  worker's traceback as its cause.
- **Dying with the parent.** On Linux the kernel sends a worker SIGTERM when its parent
  dies (``kill -9`` included); the worker's pipe then closes too, so an idle worker
  exits at once.

A worker ignores Ctrl-C (its own process group does not get the terminal's SIGINT):
the parent stops the pool. Jobs and their results cross the pipe pickled, so a job's
function must be importable by name (not defined in ``__main__``).
"""

from __future__ import annotations

import contextlib
import math
import multiprocessing
import os
import signal
import subprocess
import sys
import threading
import time
import traceback
import typing
from collections import deque
from collections.abc import Callable, Iterable, Iterator
from multiprocessing.connection import Connection, wait

from calib.errors import CalibError

__all__ = ["ChannelProgress", "ProcessPool", "WorkerError", "die_with_parent"]

#: seconds that stopping workers get to exit before they are killed
GRACE = 5.0
#: seconds to wait for a killed process to be reaped
KILL_WAIT = 5.0


class WorkerError(CalibError, RuntimeError):
    """A worker process died (killed from outside, out of memory), or a job's result
    could not be sent back: one clear message on the command line, not a traceback;
    what was saved before stays."""


class _RemoteTraceback(Exception):
    """The traceback of an exception raised in a worker (the cause of the one raised
    again in the parent)."""

    def __init__(self, text: str):
        super().__init__(text)
        self.text = text

    def __str__(self) -> str:
        return self.text


# --------------------------------------------------------------------------- worker side

#: this worker's pipe to its parent (None outside a worker)
_channel: Connection | None = None
_channel_lock = threading.Lock()

#: prctl(2) option: the signal this process receives when its parent dies
_PR_SET_PDEATHSIG = 1


def die_with_parent(parent: int) -> None:
    """On Linux, have the kernel send this worker SIGTERM when its parent dies."""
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
    files are closed (a checkpoint being written finishes first)."""
    raise SystemExit(128 + signum)


def _send(message) -> None:
    assert _channel is not None, "not in a worker"
    with _channel_lock:
        _channel.send(message)


def _error_message(error: BaseException) -> tuple:
    """("error", exception, traceback text), with a stand-in for an exception that
    cannot be pickled."""
    import pickle

    text = "".join(traceback.format_exception(error))
    try:
        pickle.dumps(error)
    except Exception:
        error = WorkerError(f"{type(error).__name__}: {error}")
    return ("error", error, text)


def _serve(conn: Connection) -> None:
    """Run jobs from ``conn`` until told to stop or the parent's end closes."""
    while True:
        try:
            job = conn.recv()
        except (EOFError, OSError):
            return
        if job is None:
            return
        func, items = job
        try:
            message = ("done", [func(item) for item in items])
        except Exception as error:
            message = _error_message(error)
        try:
            _send(message)
        except (BrokenPipeError, EOFError, OSError):
            return
        except Exception as error:  # the result cannot be pickled
            _send(_error_message(WorkerError(f"a job's result could not be sent: {error}")))


def _worker_main(argv: list[str]) -> None:
    """A worker process's whole life (module docstring): ``argv`` is the pipe's file
    descriptor and the parent's pid; the parent's ``sys.path`` and the initializer come
    first through the pipe."""
    global _channel
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, _unwind)
    conn = Connection(int(argv[0]))
    try:
        die_with_parent(int(argv[1]))
        sys.path[:] = conn.recv()
        initializer = conn.recv()
        _channel = conn
        if initializer is not None:
            initializer()
        _serve(conn)
    except (SystemExit, KeyboardInterrupt):
        pass  # stopped by the pool or by the parent's death: go quietly
    finally:
        # a second SIGTERM while the interpreter shuts down ends it silently
        signal.signal(signal.SIGTERM, signal.SIG_DFL)
        with contextlib.suppress(Exception):
            sys.stdout.flush()
            sys.stderr.flush()


class ChannelProgress:
    """A picklable progress callback for a job on a :class:`ProcessPool` worker: sends
    (label, done, total) to the parent, at most every ``interval`` seconds per label
    (always the last event of a stage). Outside a worker it does nothing."""

    def __init__(self, interval: float = 0.2):
        self.interval = interval
        self._sent: dict[str, float] = {}

    def __call__(self, label: str, done: int, total: int) -> None:
        if _channel is None:
            return
        now = time.monotonic()
        if done < total and now - self._sent.get(label, -math.inf) < self.interval:
            return
        self._sent[label] = now
        with contextlib.suppress(OSError, EOFError, BrokenPipeError):
            _send(("progress", label, done, total))


# --------------------------------------------------------------------------- parent side


class _Worker:
    def __init__(self, process: subprocess.Popen, conn: Connection):
        self.process = process
        self.conn = conn
        self.job: int | None = None  # index of the job it runs


#: what a worker process runs
_ENTRY = "import sys; from calib.workers import _worker_main; _worker_main(sys.argv[1:])"


def _start(initializer: Callable | None) -> _Worker:
    """One worker process, with the caller's sys.path and ``initializer``."""
    import calib

    mine, theirs = multiprocessing.Pipe(duplex=True)
    # calib itself must import before the worker reads sys.path from the pipe
    home = os.path.dirname(os.path.dirname(os.path.abspath(calib.__file__)))
    path = os.pathsep.join(filter(None, [home, os.environ.get("PYTHONPATH")]))
    try:
        process = subprocess.Popen(
            [sys.executable, "-c", _ENTRY, str(theirs.fileno()), str(os.getpid())],
            pass_fds=(theirs.fileno(),),
            stdin=subprocess.DEVNULL,
            env={**os.environ, "PYTHONPATH": path},
            process_group=0,
        )
    finally:
        theirs.close()  # the worker holds the only other end: its death closes it
    worker = _Worker(process, mine)
    try:
        mine.send(sys.path)
        mine.send(initializer)
    except OSError:
        process.wait(KILL_WAIT)
        raise WorkerError(
            f"a worker process could not start (exit status {process.returncode})"
        ) from None
    return worker


class ProcessPool:
    """``size`` worker processes (module docstring); a context manager.

    Parameters
    ----------
    workers : int
        Number of worker processes.
    initializer : callable, optional
        Run once in each worker before its first job (importable by name).
    grace : float
        Seconds that stopping workers get before they are killed.
    """

    def __init__(self, workers: int, initializer: Callable | None = None, grace: float = GRACE):
        self.size = int(workers)
        self.grace = float(grace)
        self._progress: Callable | None = None
        self._closed = False
        self._workers: list[_Worker] = []
        try:
            for _ in range(self.size):
                self._workers.append(_start(initializer))
        except BaseException:
            self.close()
            raise

    @property
    def pids(self) -> list[int]:
        """Process ids of the workers."""
        return [w.process.pid for w in self._workers]

    @property
    def exit_codes(self) -> list[int | None]:
        """Each worker's exit status (None while it runs; -N: ended by signal N)."""
        return [w.process.poll() for w in self._workers]

    # ---------------------------------------------------------------- running jobs

    def _run(self, jobs: Iterable[tuple[Callable, list]]) -> Iterator[tuple[int, list]]:
        """(index, results) of each job as it finishes; a job is (func, items).

        An error, or a caller that stops reading early, closes the pool: the jobs
        still running are abandoned, and their workers stopped."""
        if self._closed:
            raise ValueError("the pool is closed")
        try:
            yield from self._schedule(jobs)
        except BaseException:
            self.close()
            raise

    def _schedule(self, jobs: Iterable[tuple[Callable, list]]) -> Iterator[tuple[int, list]]:
        pending = deque(enumerate(jobs))
        idle = [w for w in self._workers if w.job is None]
        busy: dict[Connection, _Worker] = {}
        while pending or busy:
            while pending and idle:
                worker = idle.pop()
                worker.job, job = pending.popleft()
                worker.conn.send(job)
                busy[worker.conn] = worker
            for ready in wait(list(busy)):
                conn = typing.cast(Connection, ready)
                worker = busy[conn]
                message = self._receive(worker)
                if message[0] == "progress":
                    if self._progress is not None:
                        self._progress(*message[1:])
                    continue
                index, worker.job = typing.cast(int, worker.job), None
                del busy[conn]
                idle.append(worker)
                if message[0] == "error":
                    error, text = message[1], message[2]
                    raise error from _RemoteTraceback(text)
                yield index, message[1]

    def _receive(self, worker: _Worker) -> tuple:
        try:
            return worker.conn.recv()
        except (EOFError, OSError):
            with contextlib.suppress(subprocess.TimeoutExpired):
                worker.process.wait(1.0)
            code = worker.process.returncode
            how = f"was killed by signal {-code}" if code and code < 0 else f"exited ({code})"
            raise WorkerError(
                f"worker process {worker.process.pid} {how} while running job {worker.job}"
            ) from None

    def map(self, func: Callable, iterable: Iterable, chunksize: int | None = None) -> list:
        """``[func(x) for x in iterable]``, the items sent in chunks (default: about four
        a worker)."""
        items = list(iterable)
        if chunksize is None:
            chunksize = max(1, math.ceil(len(items) / (4 * self.size)))
        chunks = [items[i : i + chunksize] for i in range(0, len(items), chunksize)]
        results: list = [None] * len(chunks)
        for index, result in self._run((func, chunk) for chunk in chunks):
            results[index] = result
        return [r for chunk in results for r in chunk]

    def imap_unordered(self, func: Callable, iterable: Iterable) -> Iterator:
        """``func`` of each item, yielded as each finishes."""
        for _, result in self._run((func, [item]) for item in iterable):
            yield result[0]

    @contextlib.contextmanager
    def relay(self, progress: Callable | None) -> Iterator[Callable | None]:
        """A progress callback to hand to each job: its events reach ``progress`` here."""
        if progress is None:
            yield None
            return
        self._progress = progress
        try:
            yield ChannelProgress()
        finally:
            self._progress = None

    # ---------------------------------------------------------------- stopping

    def close(self) -> None:
        """Stop every worker (module docstring); returns only when none is left."""
        if self._closed:
            return
        self._closed = True
        for worker in self._workers:
            if worker.job is None:
                with contextlib.suppress(OSError, ValueError):
                    worker.conn.send(None)  # idle: exit now
            elif worker.process.poll() is None:
                with contextlib.suppress(OSError):
                    worker.process.terminate()  # on a job: unwind
        for worker in self._workers:
            worker.conn.close()
        deadline = time.monotonic() + self.grace
        for worker in self._workers:
            with contextlib.suppress(subprocess.TimeoutExpired):
                worker.process.wait(max(0.0, deadline - time.monotonic()))
        for worker in self._workers:
            if worker.process.poll() is None:
                with contextlib.suppress(OSError):
                    worker.process.kill()
                with contextlib.suppress(subprocess.TimeoutExpired):
                    worker.process.wait(KILL_WAIT)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def __del__(self):
        if not getattr(self, "_closed", True):
            with contextlib.suppress(Exception):
                self.close()
