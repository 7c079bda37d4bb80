"""Readers of data files, one per format, in a registry.

A data format is a unit you can add without editing the others: a subclass of
:class:`Reader` that says how sure it is that a file is its format
(:meth:`Reader.sniff`) and reads it (:meth:`Reader.read`). :func:`register` adds one;
packages may also declare readers under the entry-point group ``calib.readers``
(each entry point names a :class:`Reader` subclass), which are found the first
time a file is read. :func:`calib.io.load_file` asks every reader to sniff the
file and hands it to the surest (calib's own CSV when no reader claims it, so that
a file that is not valid in any format gets calib's CSV errors).

Built in:

``calib-csv``
    calib's own tables: ``# key = value`` headers and ``name [unit]`` columns
    (:mod:`calib.io.readers.calib_csv`); the default.
``delimited``
    lab text exports: tab, comma, semicolon or space separated, units in ``( )`` or
    ``[ ]``, free text before the column line, a line of units after it
    (:mod:`calib.io.readers.delimited`).
``xlook``
    xlook binary files of the Penn State rock mechanics lab
    (:mod:`calib.io.readers.xlook`).
"""

from __future__ import annotations

import abc
import logging
from typing import ClassVar

from calib.errors import DataError, InputError
from calib.io.columns import ColumnRef
from calib.io.datasets import DataSet

logger = logging.getLogger(__name__)

#: bytes of a file that sniffers see
SNIFF_BYTES = 65536
#: entry-point group of third-party readers
ENTRY_POINT_GROUP = "calib.readers"


class Reader(abc.ABC):
    """A file format calib can read.

    Subclasses set :attr:`name` (short, unique, shown by ``calib inspect``) and
    :attr:`title`, and implement :meth:`sniff` and :meth:`read`.
    """

    name: ClassVar[str]
    title: ClassVar[str]

    @abc.abstractmethod
    def sniff(self, path: str, head: bytes) -> float:
        """How sure the reader is that the file is its format: 0 (not mine) to 1.

        Parameters
        ----------
        path : str
            The file (its size may be looked up).
        head : bytes
            Its first :data:`SNIFF_BYTES` bytes.
        """

    @abc.abstractmethod
    def read(
        self, path: str, data: bytes, *, columns: dict[str, ColumnRef] | None = None
    ) -> DataSet:
        """The data set in the file.

        Parameters
        ----------
        path : str
            For messages and the data set's ``info.path``.
        data : bytes
            The whole file.
        columns : dict of ColumnRef, optional
            The user's column mapping (:func:`calib.io.columns.parse_column_mapping`).

        Raises
        ------
        calib.errors.DataError
            Listing every problem found.

        Readers that take the reading options :func:`calib.io.load_file` passes on
        (``encoding=``, ``rows=``: a :func:`calib.io.raw.parse_row_selection`) accept
        them as keywords; they are passed only when given.
        """

    def read_raw(self, path: str, data: bytes, *, encoding: str | None = None):
        """The file's channels as written (:class:`calib.io.raw.RawTable`), before any
        check of what they are. Readers that cannot say raise DataError."""
        raise DataError(path, [f"the {self.name} reader cannot list a file's channels"])


_REGISTRY: dict[str, Reader] = {}
_ENTRY_POINTS_LOADED = False


def register(reader: Reader, *, replace: bool = False) -> Reader:
    """Add a reader to the registry (``replace=True`` to replace one of the same name)."""
    if not isinstance(reader, Reader):
        raise InputError(f"register: expected a calib.io.readers.Reader, got {reader!r}")
    name = getattr(reader, "name", None)
    if not isinstance(name, str) or not name:
        raise InputError(f"register: {type(reader).__name__} has no name")
    if name in _REGISTRY and not replace:
        raise InputError(f"register: a reader named {name!r} is already registered")
    _REGISTRY[name] = reader
    return reader


def unregister(name: str) -> None:
    """Remove a reader (for tests and plugins that replace a built-in)."""
    _REGISTRY.pop(name, None)


def _load_entry_points() -> None:
    global _ENTRY_POINTS_LOADED
    if _ENTRY_POINTS_LOADED:
        return
    _ENTRY_POINTS_LOADED = True
    from importlib.metadata import entry_points

    for ep in entry_points(group=ENTRY_POINT_GROUP):
        try:
            cls = ep.load()
            if ep.name not in _REGISTRY:
                register(cls())
        except Exception as exc:  # a broken plugin must not break calib's own formats
            logger.warning("reader plugin %s could not be loaded: %s", ep.name, exc)


def readers() -> dict[str, Reader]:
    """Name -> reader, for every registered reader (built-in ones first)."""
    _load_entry_points()
    return dict(_REGISTRY)


def get_reader(name: str) -> Reader:
    """The reader called ``name``; InputError listing the names otherwise."""
    found = readers().get(name)
    if found is None:
        raise InputError(f"unknown format {name!r} (formats: {', '.join(readers())})")
    return found


def choose_reader(path: str, head: bytes) -> Reader:
    """The reader surest that the file is its format (calib-csv when none is sure)."""
    best, best_score = None, 0.0
    for reader in readers().values():
        try:
            score = float(reader.sniff(path, head))
        except Exception as exc:  # a sniffer that fails does not claim the file
            logger.debug("reader %s failed to sniff %s: %s", reader.name, path, exc)
            continue
        if score > best_score:
            best, best_score = reader, score
    return best if best is not None else _REGISTRY["calib-csv"]


def _register_builtins() -> None:
    from calib.io.readers.calib_csv import CalibCsvReader
    from calib.io.readers.delimited import DelimitedTextReader
    from calib.io.readers.xlook import XlookReader

    for cls in (CalibCsvReader, DelimitedTextReader, XlookReader):
        register(cls(), replace=True)


_register_builtins()

__all__ = [
    "ENTRY_POINT_GROUP",
    "SNIFF_BYTES",
    "Reader",
    "choose_reader",
    "get_reader",
    "readers",
    "register",
    "unregister",
]
