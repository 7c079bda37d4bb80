"""Worker pools always stop: open/close cycles with idle, busy and mid-task workers,
workers that ignore SIGTERM or cannot receive it, workers that die, and a parent killed
with kill -9. Every test runs under a timeout: a hang fails it instead of stalling CI.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import pytest

from calib.workers import ProcessPool, WorkerError

pytestmark = pytest.mark.timeout(300)


def _running(pid: int) -> bool:
    """Whether process ``pid`` exists and is not a zombie."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().split(")")[-1].split()[0] != "Z"
    except OSError:
        return False


def _gone(pids, within: float = 10.0) -> list[int]:
    """The processes of ``pids`` still running after ``within`` seconds."""
    deadline = time.monotonic() + within
    alive = list(pids)
    while alive and time.monotonic() < deadline:
        time.sleep(0.05)
        alive = [p for p in alive if _running(p)]
    return alive


def _sleep(seconds: float) -> float:
    time.sleep(seconds)
    return seconds


def _deaf_sleep(seconds: float) -> float:
    """Ignore SIGTERM, then sleep: a worker that cannot be stopped politely."""
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    time.sleep(seconds)
    return seconds


def _blocked_wait(seconds: float) -> float:
    """The hang of issue 22: SIGTERM never reaches the main thread (blocked there, and
    another thread running), which waits on a lock."""
    import threading

    signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGTERM})
    busy = threading.Thread(target=time.sleep, args=(seconds,), daemon=True)
    busy.start()
    lock = threading.Lock()
    lock.acquire()
    lock.acquire(timeout=seconds)  # held already: waits the whole time
    return seconds


def _die(code: int) -> None:
    os._exit(code)


def _raise(message: str) -> None:
    raise KeyError(message)


def _unpicklable(_: int):
    return lambda: None


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="/proc: Linux")
@pytest.mark.parametrize(
    "cycles", [30, pytest.param(300, marks=[pytest.mark.slow, pytest.mark.timeout(1200)])]
)
def test_hundreds_of_open_close_cycles_leave_no_worker(cycles):
    """Idle pools, pools closed mid-job (a worker still sleeping) and pools whose
    workers all finished: every close returns, and no worker survives it (300 cycles in
    the slow tier)."""
    pids = []
    for cycle in range(cycles):
        kind = cycle % 3
        with ProcessPool(2, grace=2.0) as pool:
            pids += pool.pids
            if kind == 1:  # mid-task: one result in, the other worker still on its job
                results = pool.imap_unordered(_sleep, [0.0, 30.0])
                assert next(results) == 0.0
            elif kind == 2:  # busy, then done
                assert pool.map(abs, [-3, 1, -2, 5]) == [3, 1, 2, 5]
    assert _gone(pids) == []


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="/proc: Linux")
@pytest.mark.parametrize(
    ("job", "busy_exit"),
    # a worker blocking SIGTERM in the threads it starts may still get it in a thread
    # started before (OpenBLAS's): then it unwinds politely; else it is killed
    [(_deaf_sleep, {-signal.SIGKILL}), (_blocked_wait, {0, -signal.SIGKILL})],
)
def test_a_worker_that_cannot_be_stopped_politely_is_killed(job, busy_exit):
    pool = ProcessPool(2, grace=1.0)
    pids = pool.pids
    results = pool.imap_unordered(job, [0.0, 600.0])
    first = next(results)
    assert first == 0.0, first  # the other worker is on its 600 s job
    t0 = time.monotonic()
    results.close()  # the caller stops reading: the pool is closed
    assert time.monotonic() - t0 < 30
    assert _gone(pids, within=1.0) == []
    # the idle worker left when asked; the one on its job had to be killed
    idle, busy = sorted(pool.exit_codes, key=abs)
    assert idle == 0 and busy in busy_exit, pool.exit_codes


def test_a_worker_that_dies_is_an_error_not_a_wait():
    with ProcessPool(2) as pool, pytest.raises(WorkerError, match=r"exited \(3\)"):
        pool.map(_die, [3, 3])


def test_a_job_error_is_raised_again_with_its_type_and_the_workers_traceback():
    with ProcessPool(2) as pool, pytest.raises(KeyError, match="from a worker") as info:
        pool.map(_raise, ["from a worker"])
    assert "_raise" in str(info.value.__cause__)  # the worker's own traceback


def test_a_result_that_cannot_be_sent_back_is_an_error():
    with ProcessPool(1) as pool, pytest.raises(WorkerError, match="could not be sent"):
        pool.map(_unpicklable, [1])


def test_map_keeps_the_order_whatever_the_chunks():
    with ProcessPool(2) as pool:
        items = list(range(-50, 50))
        assert pool.map(abs, items) == [abs(x) for x in items]
        assert pool.map(abs, items, chunksize=7) == [abs(x) for x in items]
        assert pool.map(abs, []) == []
        assert sorted(pool.imap_unordered(abs, [-3, 1, -2])) == [1, 2, 3]


def _report(callback) -> bool:
    for done in range(1, 4):
        callback("job", done, 3)
    return True


def test_progress_events_come_back_through_the_workers_pipe():
    seen = []
    with ProcessPool(2) as pool, pool.relay(lambda *e: seen.append(e)) as callback:
        assert all(pool.map(_report, [callback, callback], chunksize=1))
    assert ("job", 3, 3) in seen  # the last event of a stage is never dropped
    with ProcessPool(1) as pool, pool.relay(None) as callback:
        assert callback is None


PARENT = """
import sys, time
from calib.workers import ProcessPool
from tests.unit.test_workers import _sleep
pool = ProcessPool(2)
results = pool.imap_unordered(_sleep, [120.0] * int(sys.argv[1]))
if int(sys.argv[1]):
    import threading
    threading.Thread(target=lambda: next(results), daemon=True).start()
time.sleep(1.0)  # the jobs are out (or the workers idle)
print(*pool.pids, flush=True)
time.sleep(120)
"""


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="prctl: Linux")
@pytest.mark.parametrize("jobs", [0, 2])
def test_workers_die_quietly_with_their_parent(jobs):
    """kill -9 of the parent, its workers idle or busy: none survives, and none prints a
    traceback on the way out."""
    root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    parent = subprocess.Popen(
        [sys.executable, "-c", PARENT, str(jobs)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        cwd=root,
        env={**os.environ, "PYTHONPATH": root + os.pathsep + os.environ.get("PYTHONPATH", "")},
    )
    pids = []
    try:
        pids = [int(p) for p in parent.stdout.readline().split()]
        assert len(pids) == 2, parent.stderr.read()
        parent.send_signal(signal.SIGKILL)
        parent.wait(timeout=10)
        assert _gone(pids) == [], "workers outlived their parent"
        stderr = parent.stderr.read()  # the workers shared it: EOF once all are gone
        assert "Traceback" not in stderr and "SystemExit" not in stderr, stderr
    finally:
        parent.kill()
        for p in pids:
            if _running(p):
                os.kill(p, signal.SIGKILL)


SCRIPT = """
from calib.workers import ProcessPool
print("script ran", flush=True)
with ProcessPool(2) as pool:
    print(pool.map(abs, [-1, -2, 3]), flush=True)
"""


def test_a_script_without_a_main_guard_is_not_run_again_by_its_workers(tmp_path):
    """multiprocessing's spawn imports the caller's __main__ in every worker: a script
    calling calib.fit(workers=2) at its top level would run again in each."""
    script = tmp_path / "notebook_export.py"
    script.write_text(SCRIPT)
    done = subprocess.run(
        [sys.executable, str(script)], capture_output=True, text=True, timeout=120
    )
    assert done.returncode == 0, done.stderr
    assert done.stdout.count("script ran") == 1
    assert "[1, 2, 3]" in done.stdout
