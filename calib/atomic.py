"""File writing for all of calib: atomic writes of text, bytes, JSON and CSV columns.

Every file calib writes goes through here (data copies, ``summary.json``, samples,
reports, figures).

A file is either the old one or the complete new one, never half of each: content
goes to a temporary file in the destination directory, is flushed to disk, and then
takes the final name with :func:`os.replace` (atomic on POSIX and Windows within one
file system). An interruption (an exception, Ctrl-C, a full disk) leaves the previous
file untouched and removes the temporary one.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import math
import os
import signal
import tempfile
import threading
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import IO, Any

from calib.errors import InputError

#: permission bits of a newly created file (the target's own bits are kept on overwrite)
NEW_FILE_MODE = 0o644


@contextlib.contextmanager
def atomic_open(path: str | os.PathLike[str], mode: str = "w", **kwargs) -> Iterator[IO]:
    """Open a temporary file that replaces ``path`` when the block ends without error.

    ``mode`` is 'w' (text; ``kwargs`` go to :func:`os.fdopen`, e.g. encoding) or 'wb'.
    """
    target = Path(path)
    directory = target.parent if str(target.parent) else Path(".")
    bits = target.stat().st_mode & 0o777 if target.exists() else NEW_FILE_MODE
    fd, tmp_name = tempfile.mkstemp(dir=directory, prefix=f".{target.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, mode, **kwargs) as fh:
            yield fh
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp_name, bits)  # mkstemp makes the file private (0600)
        os.replace(tmp_name, target)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp_name)
        raise


@contextlib.contextmanager
def deferred_signals(signals=(signal.SIGINT, signal.SIGTERM)) -> Iterator[None]:
    """Hold Ctrl-C and SIGTERM until the block ends, then deliver them as they would have
    been: for writes in place (an HDF5 checkpoint) that must not stop half-way.

    Only the main thread can hold signals; elsewhere the block runs as it is.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    caught: list[int] = []
    previous = {sig: signal.signal(sig, lambda s, _frame: caught.append(s)) for sig in signals}
    try:
        yield
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
        for sig in dict.fromkeys(caught):
            signal.raise_signal(sig)


def atomic_write_bytes(path: str | os.PathLike[str], data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically and return the path (its directory must exist)."""
    target = Path(path)
    with atomic_open(target, "wb") as fh:
        fh.write(data)
    return target


def atomic_write_text(path: str | os.PathLike[str], text: str, encoding: str = "utf-8") -> Path:
    """Write ``text`` to ``path`` atomically (UTF-8 by default) and return the path."""
    return atomic_write_bytes(path, text.encode(encoding))


def to_jsonable(obj: Any) -> Any:
    """``obj`` made of plain JSON types: dicts, lists, str, int, float, bool and None.

    Dataclasses become dicts (through their ``_to_json`` method where they define one),
    NumPy scalars and arrays become Python numbers and lists, paths become strings,
    tuples and sets become lists, and non-finite floats (NaN, +-inf) become ``None``,
    so that the file is strict JSON that any reader accepts.
    """
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        custom = getattr(obj, "_to_json", None)
        if custom is not None:
            return custom()
        return {f.name: to_jsonable(getattr(obj, f.name)) for f in dataclasses.fields(obj)}
    if isinstance(obj, Mapping):
        return {str(key): to_jsonable(value) for key, value in obj.items()}
    if isinstance(obj, list | tuple | set | frozenset):
        return [to_jsonable(value) for value in obj]
    if isinstance(obj, bool | str) or obj is None:
        return obj
    if isinstance(obj, os.PathLike):
        return os.fspath(obj)
    if isinstance(obj, int):
        return obj
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    # NumPy without importing it here: scalars have .item(), arrays .tolist()
    if hasattr(obj, "tolist"):
        return to_jsonable(obj.tolist())
    if hasattr(obj, "item"):
        return to_jsonable(obj.item())
    raise TypeError(f"cannot write a {type(obj).__name__} to JSON: {obj!r}")


def write_json_atomic(path: str | os.PathLike[str], obj: Any, *, indent: int = 2) -> Path:
    """Write ``obj`` as strict JSON (UTF-8, indented, trailing newline) atomically.

    See :func:`to_jsonable` for the conversions applied (NaN and inf become ``null``).
    """
    text = json.dumps(to_jsonable(obj), indent=indent, ensure_ascii=False, allow_nan=False)
    return atomic_write_text(path, text + "\n")


def write_columns(path: str | os.PathLike[str], columns: Mapping[str, Any]) -> Path:
    """A CSV of named numeric columns at full float precision (``repr``), written atomically."""
    import numpy as np

    arrays = [np.asarray(v, float) for v in columns.values()]
    lines = [",".join(columns)]
    lines += [",".join(repr(float(a[i])) for a in arrays) for i in range(arrays[0].size)]
    return atomic_write_text(path, "\n".join(lines) + "\n")


def check_output_dir(path: str | os.PathLike[str], what: str = "output directory") -> Path:
    """``path`` as a Path if it is, or can be made, a directory to write in; creates nothing.

    Raises :class:`calib.errors.InputError` naming ``what`` (e.g. ``"--out-dir"``), the
    path and the fix when it is a file, lies under a file, or is in a directory this
    process may not write in. (Root may write anywhere: ``os.access`` says so.)
    """
    target = Path(path)
    probe = target
    while not (probe.exists() or probe.is_symlink()) and probe.parent != probe:
        probe = probe.parent
    if probe.exists() and not probe.is_dir():
        if probe == target:
            reason = "it is a file, not a directory"
        else:
            reason = f"{probe} is a file, not a directory, so nothing can be made under it"
        raise InputError(f"{what} {target}: {reason}; choose another {what}")
    if probe.is_dir() and not os.access(probe, os.W_OK | os.X_OK):
        where = "it" if probe == target else str(probe)
        raise InputError(
            f"{what} {target}: no permission to write in {where}; choose a {what} you may "
            "write in, or change its permissions"
        )
    return target


def make_output_dir(path: str | os.PathLike[str], what: str = "output directory") -> Path:
    """:func:`check_output_dir`, then the directory made (with its parents) if absent."""
    target = check_output_dir(path, what)
    try:
        target.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(
            f"{what} {target}: cannot create it ({exc.strerror or exc}); choose another {what}"
        ) from None
    return target
