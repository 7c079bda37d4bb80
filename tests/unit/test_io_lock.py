"""The output-directory lock: exclusion, the holder's record, stale locks, the fallback."""

from __future__ import annotations

import errno
import json
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from calib.errors import CalibError
from calib.io import lock as lockmod
from calib.io.lock import (
    LOCK_NAME,
    DirectoryLock,
    LockHolder,
    OutputDirectoryInUse,
    lock_output_dir,
    read_holder,
)

ROOT = Path(__file__).resolve().parents[2]

# a separate process that takes the lock, says so on stdout and holds it until killed
HOLDER = """
import sys, time
from calib.io.lock import DirectoryLock
lock = DirectoryLock(sys.argv[1], command="holder --of " + sys.argv[1])
lock.acquire()
print("locked", flush=True)
time.sleep(600)
"""


def _env() -> dict:
    return {**os.environ, "PYTHONPATH": str(ROOT)}


@pytest.fixture
def holder_process(tmp_path):
    """A process holding ``tmp_path/out``'s lock; killed (SIGKILL) at teardown if alive."""
    out = tmp_path / "out"
    out.mkdir()
    proc = subprocess.Popen(
        [sys.executable, "-c", HOLDER, str(out)],
        stdout=subprocess.PIPE,
        text=True,
        env=_env(),
    )
    assert proc.stdout.readline().strip() == "locked"
    yield out, proc
    if proc.poll() is None:
        proc.kill()
    proc.wait()


def _listing(directory: Path) -> dict:
    return {p.name: (p.stat().st_mtime_ns, p.stat().st_size) for p in directory.iterdir()}


def test_lock_file_holds_the_run_and_goes_on_release(tmp_path):
    with lock_output_dir(tmp_path, command="calib fit x.csv"):
        holder = read_holder(tmp_path)
        assert holder.pid == os.getpid()
        assert holder.host == socket.gethostname()
        assert holder.command == "calib fit x.csv"
        assert holder.state() == "running"
        doc = json.loads((tmp_path / LOCK_NAME).read_text())
        assert set(doc) == {"pid", "host", "started", "command", "process_start"}
    assert not (tmp_path / LOCK_NAME).exists()
    assert read_holder(tmp_path) is None


def test_second_process_is_refused_and_writes_nothing(holder_process):
    out, proc = holder_process
    before = _listing(out)
    with pytest.raises(OutputDirectoryInUse) as info:
        DirectoryLock(out, command="second").acquire()
    exc = info.value
    assert exc.holder.pid == proc.pid
    message = str(exc)
    assert f"pid {proc.pid} on host {socket.gethostname()}" in message
    assert f"holder --of {out}" in message
    assert "since 20" in message
    assert "another output directory" in message
    assert _listing(out) == before  # the lock file of the holder is untouched
    assert read_holder(out).pid == proc.pid


def test_cli_remedy_replaces_the_generic_one(holder_process):
    out, _ = holder_process
    with pytest.raises(OutputDirectoryInUse) as info:
        DirectoryLock(out).acquire()
    refined = info.value.with_remedy("write elsewhere with --out DIR")
    assert isinstance(refined, CalibError)
    assert str(refined).endswith("To go on, write elsewhere with --out DIR.")
    assert refined.holder == info.value.holder


def test_killed_holder_leaves_a_stale_lock_that_is_taken_over(holder_process, caplog):
    out, proc = holder_process
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert read_holder(out).pid == proc.pid  # kill -9 left the file behind
    with (
        caplog.at_level("WARNING", logger="calib.io.lock"),
        lock_output_dir(out, command="after the kill"),
    ):
        assert read_holder(out).pid == os.getpid()
    assert f"pid {proc.pid}" in caplog.text
    assert "ended without releasing it" in caplog.text
    assert not (out / LOCK_NAME).exists()


def test_reentrant_in_one_thread_refused_in_another(tmp_path):
    errors = []

    def other_thread():
        try:
            DirectoryLock(tmp_path).acquire()
        except OutputDirectoryInUse as exc:
            errors.append(exc)

    with lock_output_dir(tmp_path, command="outer"):
        with lock_output_dir(tmp_path, command="inner"):
            assert read_holder(tmp_path).command == "outer"
        assert (tmp_path / LOCK_NAME).exists()  # the outer block still holds it
        t = threading.Thread(target=other_thread)
        t.start()
        t.join()
    assert len(errors) == 1 and errors[0].holder.pid == os.getpid()
    assert not (tmp_path / LOCK_NAME).exists()


def test_missing_directory_is_a_user_error(tmp_path):
    with pytest.raises(CalibError, match="does not exist"):
        DirectoryLock(tmp_path / "nope").acquire()


def test_lock_file_is_read_as_data_only():
    assert LockHolder.from_json("__import__('os').system('false')") is None
    assert LockHolder.from_json("[1, 2]") is None
    odd = LockHolder.from_json('{"pid": "12", "host": 3, "started": null, "command": "x"}')
    assert odd.pid is None and odd.host == "?" and odd.started == "?" and odd.command == "x"
    assert LockHolder.from_json('{"pid": true}').pid is None


def test_state_of_a_holder():
    me = LockHolder.this_process("me")
    assert me.state() == "running"
    reused = LockHolder(me.pid, me.host, me.started, "earlier run", (me.process_start or 0) + 1)
    if me.process_start is not None:  # Linux: a pid reused by a later process is told apart
        assert reused.state() == "gone"
    assert LockHolder(me.pid, "another-host.example", me.started, "x").state() == "unknown"
    done = subprocess.run(
        [sys.executable, "-c", "import os; print(os.getpid())"],
        text=True,
        capture_output=True,
        check=True,
    )
    assert LockHolder(int(done.stdout), me.host, me.started, "x").state() == "gone"


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs Linux /proc")
def test_zombie_holder_counts_as_gone():
    child = subprocess.Popen([sys.executable, "-c", "pass"])
    deadline = time.monotonic() + 30
    record = LockHolder(child.pid, socket.gethostname(), "?", "child", None)
    while record.state() != "gone" and time.monotonic() < deadline:
        time.sleep(0.02)  # not reaped yet: a zombie until child.wait()
    assert record.state() == "gone"
    child.wait()


# -- the fallback for file systems that cannot flock ------------------------------------


@pytest.fixture
def no_flock(monkeypatch):
    def refuse(fd, op):
        raise OSError(errno.ENOLCK, "No locks available")

    monkeypatch.setattr(lockmod.fcntl, "flock", refuse)


def test_fallback_excludes_and_releases(tmp_path, no_flock):
    errors = []

    def other_thread():
        try:
            DirectoryLock(tmp_path).acquire()
        except OutputDirectoryInUse as exc:
            errors.append(exc)

    with lock_output_dir(tmp_path, command="first"):
        t = threading.Thread(target=other_thread)
        t.start()
        t.join()
    assert len(errors) == 1 and errors[0].holder.command == "first"
    assert not (tmp_path / LOCK_NAME).exists()


def test_fallback_takes_over_a_dead_pid(tmp_path, no_flock, caplog):
    done = subprocess.run(
        [sys.executable, "-c", "import os; print(os.getpid())"],
        text=True,
        capture_output=True,
        check=True,
    )
    dead = LockHolder(int(done.stdout), socket.gethostname(), "2026-01-01T00:00:00+00:00", "old")
    (tmp_path / LOCK_NAME).write_text(dead.to_json())
    with (
        caplog.at_level("WARNING", logger="calib.io.lock"),
        lock_output_dir(tmp_path, command="new"),
    ):
        assert read_holder(tmp_path).command == "new"
    assert f"pid {dead.pid}" in caplog.text


def test_fallback_never_takes_over_another_hosts_lock(tmp_path, no_flock):
    far = LockHolder(1, "another-host.example", "2026-01-01T00:00:00+00:00", "calib fit far")
    (tmp_path / LOCK_NAME).write_text(far.to_json())
    with pytest.raises(OutputDirectoryInUse, match=r"another-host\.example") as info:
        DirectoryLock(tmp_path).acquire()
    assert f"remove {tmp_path / LOCK_NAME}" in str(info.value)
    assert read_holder(tmp_path) == far


def test_a_garbage_lock_file_is_taken_over_with_a_warning(tmp_path, caplog):
    """A lock file that no calib run wrote (here: text of another program) is taken
    over, and the warning names the file and what was in it."""
    out = tmp_path / "out"
    out.mkdir()
    (out / LOCK_NAME).write_text("held by the backup job\n")
    with caplog.at_level("WARNING", logger="calib.io.lock"), lock_output_dir(out):
        assert read_holder(out).pid == os.getpid()
    assert str(out / LOCK_NAME) in caplog.text
    assert "not a calib lock record" in caplog.text
    assert "held by the backup job" in caplog.text
    assert not (out / LOCK_NAME).exists()
