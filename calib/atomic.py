"""Atomic file writes, shared by the data writers and the report layer.

A file is either the old one or the complete new one, never half of each: content
goes to a temporary file in the destination directory, is flushed to disk, and then
takes the final name with :func:`os.replace` (atomic on POSIX and Windows within one
file system). An interruption (an exception, Ctrl-C, a full disk) leaves the previous
file untouched and removes the temporary one.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import IO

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
