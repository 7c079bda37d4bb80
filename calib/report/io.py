"""Atomic writes: a file is either the old one or the complete new one, never half of each.

Every file the report layer writes (``report.html``, ``report.md``, each figure) and
``summary.json`` (written by ``calib fit`` through :func:`write_json_atomic`) goes to a
temporary file in the destination directory first, is flushed to disk, and then takes
the final name with :func:`os.replace`, which is atomic on POSIX and Windows when both
names are on the same file system. A run interrupted mid-write (an exception, Ctrl-C,
a full disk) leaves the previous file untouched and removes the temporary one.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
from pathlib import Path
from typing import Any

__all__ = ["atomic_write_bytes", "atomic_write_text", "to_jsonable", "write_json_atomic"]

from calib.atomic import atomic_open


def atomic_write_bytes(path: str | os.PathLike[str], data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically and return the path.

    Parameters
    ----------
    path : path-like
        Destination; its directory must exist.
    data : bytes
        The complete new content.

    Returns
    -------
    pathlib.Path
        ``path``.
    """
    target = Path(path)
    with atomic_open(target, "wb") as fh:
        fh.write(data)
    return target


def atomic_write_text(path: str | os.PathLike[str], text: str, encoding: str = "utf-8") -> Path:
    """Write ``text`` to ``path`` atomically (UTF-8 by default) and return the path."""
    return atomic_write_bytes(path, text.encode(encoding))


def to_jsonable(obj: Any) -> Any:
    """``obj`` made of plain JSON types: dicts, lists, str, int, float, bool and None.

    NumPy scalars and arrays become Python numbers and lists, paths become strings,
    dataclasses become dicts, tuples and sets become lists, and non-finite floats
    (NaN, +-inf) become ``None`` so that the file is strict JSON that any reader accepts.
    """
    if isinstance(obj, dict):
        return {str(key): to_jsonable(value) for key, value in obj.items()}
    if isinstance(obj, list | tuple | set | frozenset):
        return [to_jsonable(value) for value in obj]
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return to_jsonable(dataclasses.asdict(obj))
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
