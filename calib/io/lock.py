"""One run per output directory: the lock file ``DIR/.calib.lock``.

A run that writes into a directory (``calib fit``, ``calib run``, ``calib report``)
holds the directory's lock for as long as it writes. A second run on the same
directory stops at once, before it writes anything there, with
:class:`OutputDirectoryInUse`, which names the run that holds it.

How the lock works, and why
---------------------------
* **Exclusion is an advisory kernel lock** (:func:`fcntl.flock`) on the open lock
  file, not the file's existence. The kernel drops it when the holder's process ends
  for any reason, ``kill -9`` and a crash included, so a killed run never blocks the
  directory, and no pid has to be guessed alive or dead. On Linux NFS clients flock
  is carried out as a POSIX lock by the server's lock manager (NLM for NFSv3, built
  into NFSv4), so it also excludes runs on other hosts.
* **The file's content is information only**: JSON with the holder's pid, host name,
  start time (UTC) and command, read back with :func:`json.loads` (never executed),
  for the message a refused run prints. A run that ends normally removes the file;
  a killed run leaves it behind, and the next run recognises it as stale (it gets
  the kernel lock at once), logs a warning naming the run that left it, and takes
  it over.
* **Where flock is refused** (``ENOLCK``: an NFS mount without a lock manager; a
  system without :mod:`fcntl`), the file's existence is the lock: it is created
  with ``O_CREAT | O_EXCL``, which NFSv3 and later make atomic. A leftover file is
  then stale only if its pid is known to be gone: on this host, no such process, a
  zombie, or a process with another start time (a reused pid). A lock from another
  host cannot be checked and is never taken over; the message says which file to
  remove. Two runs that find the same stale file within microseconds could then
  both take it over; with flock they cannot.

The lock is re-entrant within one thread (a nested acquisition of the same
directory succeeds; the file goes when the outermost one is released). Another
thread of the same process is refused, like another process.
"""

from __future__ import annotations

import contextlib
import errno
import json
import logging
import os
import shlex
import socket
import sys
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import asdict, dataclass
from datetime import UTC, datetime
from pathlib import Path

from calib.errors import CalibError

try:  # POSIX; elsewhere the exclusive-create fallback is the lock
    import fcntl
except ImportError:  # pragma: no cover - Windows
    fcntl = None

__all__ = [
    "LOCK_NAME",
    "DirectoryLock",
    "LockHolder",
    "OutputDirectoryInUse",
    "claim_output_dir",
    "lock_output_dir",
    "read_holder",
]

logger = logging.getLogger(__name__)

#: name of the lock file inside the output directory
LOCK_NAME = ".calib.lock"

#: the lock file is small; anything longer is not ours and is not read further
_MAX_LOCK_BYTES = 64 * 1024

#: errno values of a file system that cannot flock (the exclusive-create fallback is used)
_NO_FLOCK = {errno.ENOLCK, errno.EOPNOTSUPP, errno.ENOSYS}

#: (resolved directory, thread id) -> [open DirectoryLock, depth] of the locks held here
_HELD: dict[tuple[str, int], list] = {}
_HELD_GUARD = threading.Lock()


@dataclass(frozen=True)
class LockHolder:
    """The run that holds (or held) a directory's lock, as its lock file says.

    Attributes
    ----------
    pid : int or None
        Process id on ``host``.
    host : str
        Host name (:func:`socket.gethostname`).
    started : str
        When the run took the lock, ISO 8601 in UTC.
    command : str
        The command line of that run.
    process_start : int or None
        The process's start time in clock ticks after boot (Linux ``/proc``), to tell
        a pid reused by a later process from the run itself.
    """

    pid: int | None
    host: str
    started: str
    command: str
    process_start: int | None = None

    @classmethod
    def this_process(cls, command: str) -> LockHolder:
        """The holder record of the calling process, started now."""
        return cls(
            pid=os.getpid(),
            host=socket.gethostname(),
            started=datetime.now(UTC).isoformat(timespec="seconds"),
            command=command,
            process_start=_process_start(os.getpid()),
        )

    def to_json(self) -> str:
        return json.dumps(asdict(self), ensure_ascii=False) + "\n"

    @classmethod
    def from_json(cls, text: str) -> LockHolder | None:
        """The holder a lock file names, or None when the text is not a holder record.

        The text is parsed as JSON data only; fields of the wrong type are dropped.
        """
        try:
            doc = json.loads(text)
        except ValueError:
            return None
        if not isinstance(doc, dict):
            return None

        def field_of(name, kind):
            value = doc.get(name)
            return value if isinstance(value, kind) and not isinstance(value, bool) else None

        return cls(
            pid=field_of("pid", int),
            host=field_of("host", str) or "?",
            started=field_of("started", str) or "?",
            command=field_of("command", str) or "?",
            process_start=field_of("process_start", int),
        )

    def describe(self) -> str:
        """'pid 123 on host h, since 2026-01-01T10:00:00+00:00 (for 42 s): calib fit ...'."""
        since = self.started
        with contextlib.suppress(ValueError, TypeError):
            age = (datetime.now(UTC) - datetime.fromisoformat(self.started)).total_seconds()
            since += f" (for {_duration(age)})"
        pid = "?" if self.pid is None else self.pid
        return f"pid {pid} on host {self.host}, since {since}: {self.command}"

    def state(self) -> str:
        """'running', 'gone' or 'unknown' (another host, no pid, or no way to check)."""
        if self.pid is None or self.host != socket.gethostname() or os.name != "posix":
            return "unknown"
        try:
            os.kill(self.pid, 0)
        except ProcessLookupError:
            return "gone"
        except PermissionError:
            pass  # alive, under another user
        except OSError:
            return "unknown"
        if _process_state(self.pid) == "Z":
            return "gone"
        start = _process_start(self.pid)
        if self.process_start is not None and start is not None and start != self.process_start:
            return "gone"  # the pid now belongs to a later process
        return "running"


class OutputDirectoryInUse(CalibError):
    """Another run holds the output directory's lock.

    Parameters
    ----------
    directory : path-like
        The directory asked for.
    holder : LockHolder or None
        What its lock file says (None when it is unreadable).
    remedy : str
        What the user can do; the command line replaces it with its own options
        (:meth:`with_remedy`).
    detail : str
        Anything more that was found (e.g. that the holder's pid is gone).
    """

    def __init__(self, directory, holder: LockHolder | None, remedy: str = "", detail: str = ""):
        self.directory = Path(directory)
        self.holder = holder
        self.remedy = remedy or "wait until it finishes, or write to another output directory"
        self.detail = detail
        who = holder.describe() if holder else "a run whose lock file cannot be read"
        lines = [f"output directory {self.directory} is in use by another calib run:", f"  {who}"]
        if detail:
            lines.append(f"  ({detail})")
        lines.append(f"Nothing was written. To go on, {self.remedy}.")
        super().__init__("\n".join(lines))

    def with_remedy(self, remedy: str) -> OutputDirectoryInUse:
        """The same refusal with another remedy (the CLI names its own options)."""
        return OutputDirectoryInUse(self.directory, self.holder, remedy, self.detail)


def read_holder(directory: str | os.PathLike[str]) -> LockHolder | None:
    """What ``directory``'s lock file says, or None when there is no readable one.

    A lock file may be left by a run that was killed: this says who wrote it,
    not whether that run still holds the directory.
    """
    try:
        with open(Path(directory) / LOCK_NAME, "rb") as fh:
            raw = fh.read(_MAX_LOCK_BYTES)
    except OSError:
        return None
    return LockHolder.from_json(raw.decode("utf-8", "replace"))


class DirectoryLock:
    """The lock of one output directory; use it as a context manager.

    Parameters
    ----------
    directory : path-like
        The output directory; it must exist.
    command : str
        The command line shown to a run that is refused (default: this process's argv).

    Raises
    ------
    OutputDirectoryInUse
        On entry, when another run holds the directory.
    """

    def __init__(self, directory: str | os.PathLike[str], *, command: str = ""):
        self.directory = Path(directory)
        self.path = self.directory / LOCK_NAME
        self.command = command or shlex.join([Path(sys.executable).name, *sys.argv])
        self._fd: int | None = None
        self._key = (os.path.realpath(self.directory), threading.get_ident())

    def __enter__(self) -> DirectoryLock:
        self.acquire()
        return self

    def __exit__(self, *exc) -> None:
        self.release()

    def acquire(self) -> None:
        """Take the lock, or raise :class:`OutputDirectoryInUse` having written nothing."""
        with _HELD_GUARD:
            held = _HELD.get(self._key)
            if held is not None:
                held[1] += 1
                return
        if not self.directory.is_dir():
            raise CalibError(f"output directory {self.directory} does not exist")
        try:
            self._take(LockHolder.this_process(self.command))
        except OSError as exc:  # a directory this process may not write in, a full disk
            raise CalibError(
                f"{self.path}: cannot create or lock it ({exc.strerror or exc}); the output "
                f"directory {self.directory} must be one this process may write in"
            ) from None
        with _HELD_GUARD:
            _HELD[self._key] = [self, 1]

    def release(self) -> None:
        """Give the lock up and remove the lock file (the outermost release of a thread)."""
        with _HELD_GUARD:
            held = _HELD.get(self._key)
            if held is None:
                return
            held[1] -= 1
            if held[1] > 0:
                return
            del _HELD[self._key]
            owner = held[0]
        # remove the file while still locked, so no run can lock it and then lose it
        with contextlib.suppress(FileNotFoundError):
            os.unlink(owner.path)
        if owner._fd is not None:
            os.close(owner._fd)
            owner._fd = None

    def _take(self, holder: LockHolder) -> None:
        """Lock the file (flock, else exclusive creation) and write ``holder`` into it."""
        for _ in range(10):  # the file was replaced under us (a run released it): again
            fd, created = _open_lock_file(self.path)
            if fd is None:
                continue
            outcome = _flock(fd)
            if outcome == "locked":
                if not _same_file(fd, self.path):
                    os.close(fd)
                    continue
                raw = os.pread(fd, _MAX_LOCK_BYTES, 0)
                previous = LockHolder.from_json(raw.decode("utf-8", "replace"))
                if previous is not None:
                    _warn_stale(self.directory, previous)
                elif raw.strip():
                    _warn_garbage(self.path, raw)
                _write_record(fd, holder)
                self._fd = fd  # kept open: closing it would drop the lock
                return
            if outcome == "busy":
                previous = _read_fd(fd, wait=True)  # its holder may be writing it just now
                os.close(fd)
                raise OutputDirectoryInUse(self.directory, previous, detail=_orphan(previous))
            # no flock here: creating the file was the lock
            if created:
                try:
                    _write_record(fd, holder)
                finally:
                    os.close(fd)
                return
            previous = _read_fd(fd, wait=True)
            os.close(fd)
            state = previous.state() if previous else "unknown"
            if state == "gone":
                _warn_stale(self.directory, previous)
                with contextlib.suppress(FileNotFoundError):
                    os.unlink(self.path)
                continue
            detail = ""
            if state == "unknown":
                detail = (
                    "this file system does not lock; if that run is no longer running, "
                    f"remove {self.path}"
                )
            raise OutputDirectoryInUse(self.directory, previous, detail=detail)
        raise CalibError(f"{self.path}: could not lock it (it keeps being replaced)")


@contextlib.contextmanager
def lock_output_dir(directory: str | os.PathLike[str], *, command: str = "") -> Iterator[None]:
    """Hold ``directory``'s lock for the ``with`` block (see :class:`DirectoryLock`)."""
    with DirectoryLock(directory, command=command):
        yield


@contextlib.contextmanager
def claim_output_dir(
    directory: str | os.PathLike[str], *, command: str = ""
) -> Iterator[Callable[[], Path]]:
    """For a job that checks its input before it makes its output directory.

    Yields ``take()``, which makes the directory (:func:`calib.atomic.make_output_dir`)
    and holds its lock until the block ends. On entry, an unusable directory (a file,
    under a file, not writable) is refused having created nothing, and an existing
    directory is locked at once, so that a run there refuses this job before it reads
    its data. A job that fails before ``take()`` leaves no directory behind.
    """
    from calib.atomic import check_output_dir, make_output_dir

    path = check_output_dir(directory)
    with contextlib.ExitStack() as held:
        taken = []

        def take() -> Path:
            # once: a second acquisition would rewrite the lock record (truncate, then
            # write) while another run may be reading it
            if not taken:
                make_output_dir(path)
                held.enter_context(DirectoryLock(path, command=command))
                taken.append(path)
            return path

        if path.is_dir():
            take()
        yield take


# ------------------------------------------------------------------------- helpers


def _open_lock_file(path: Path) -> tuple[int | None, bool]:
    """(fd, created): the lock file opened for reading and writing, created if absent
    (exclusively, so ``created`` says this call made it); (None, False) if it vanished."""
    flags = os.O_RDWR | getattr(os, "O_CLOEXEC", 0)
    try:
        return os.open(path, flags | os.O_CREAT | os.O_EXCL, 0o644), True
    except FileExistsError:
        pass
    try:
        return os.open(path, flags), False
    except FileNotFoundError:
        return None, False


def _flock(fd: int) -> str:
    """'locked', 'busy' (another open file holds it) or 'unsupported' (no flock here)."""
    if fcntl is None:
        return "unsupported"
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        return "busy"
    except OSError as exc:
        if exc.errno in _NO_FLOCK:
            logger.debug("flock refused (%s): the lock file's existence is the lock", exc)
            return "unsupported"
        raise
    return "locked"


def _write_record(fd: int, holder: LockHolder) -> None:
    os.ftruncate(fd, 0)
    os.pwrite(fd, holder.to_json().encode("utf-8"), 0)
    os.fsync(fd)


def _read_fd(fd: int, *, wait: bool) -> LockHolder | None:
    """The holder record in the open lock file; ``wait`` gives a holder that has just
    locked it a moment to write its record."""
    for attempt in range(20 if wait else 1):
        raw = os.pread(fd, _MAX_LOCK_BYTES, 0)
        if raw.strip():
            return LockHolder.from_json(raw.decode("utf-8", "replace"))
        if attempt + 1 < (20 if wait else 1):
            time.sleep(0.025)
    return None


def _same_file(fd: int, path: Path) -> bool:
    try:
        st = os.stat(path)
    except FileNotFoundError:
        return False
    own = os.fstat(fd)
    return (st.st_dev, st.st_ino) == (own.st_dev, own.st_ino)


def _warn_stale(directory: Path, previous: LockHolder) -> None:
    logger.warning(
        "%s: taking over the lock left by a run that ended without releasing it "
        "(killed or crashed?): %s",
        directory,
        previous.describe(),
    )


def _warn_garbage(path: Path, raw: bytes) -> None:
    """A lock file that no run of calib wrote (or a torn one), taken over: say what was in it."""
    shown = raw[:80].decode("utf-8", "replace")
    more = f" ... ({len(raw)} bytes read)" if len(raw) > 80 else ""
    logger.warning(
        "%s: taking over a lock file that is not a calib lock record (no run holds it); "
        "it held %r%s",
        path,
        shown,
        more,
    )


def _orphan(holder: LockHolder | None) -> str:
    """A note when the lock is held but the run it names is gone (a child process of
    that run inherited the lock and still runs)."""
    if holder is not None and holder.state() == "gone":
        return f"pid {holder.pid} has ended, but a process it started still holds the lock"
    return ""


def _proc_stat_fields(pid: int) -> list[str] | None:
    """Fields 3.. of /proc/<pid>/stat (after the command name, which may hold spaces)."""
    try:
        text = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    return text[text.rfind(")") + 2 :].split()


def _process_state(pid: int) -> str | None:
    fields = _proc_stat_fields(pid)
    return fields[0] if fields else None


def _process_start(pid: int) -> int | None:
    fields = _proc_stat_fields(pid)
    try:
        return int(fields[19]) if fields else None  # field 22, starttime
    except (IndexError, ValueError):
        return None


def _duration(seconds: float) -> str:
    seconds = max(0.0, seconds)
    if seconds < 120:
        return f"{seconds:.0f} s"
    if seconds < 7200:
        return f"{seconds / 60:.0f} min"
    return f"{seconds / 3600:.1f} h"
