"""The data layer: file formats, readers with clear errors, and writers.

Four kinds of data set (see ``data/README.md``): a critical-velocity table
(:class:`VcTable`), a stop-start table (:class:`StopStartTable`), a force trace
(:class:`Trace`) and a friction record (:class:`FrictionRecord`: velocity steps and
slide-hold-slide tests). Files are read by the reader of their format
(:mod:`calib.io.readers`: calib's CSV, lab text exports, xlook binary; more can be
registered). Readers return frozen dataclasses of read-only SI arrays; any problem
with a file raises :class:`calib.errors.DataError` listing every fault with its line
and column. Before any of that, every reader can give a file's channels as written
(:func:`read_raw` -> :class:`RawTable`, :mod:`calib.io.raw`), which ``calib inspect``
describes (:mod:`calib.io.survey`) and :func:`calib.io.records.record_from_raw` turns
into a friction record. :mod:`calib.io.segments` finds the velocity steps and holds of a
record.
"""

from __future__ import annotations

from calib.io.columns import ColumnRef, parse_column_mapping
from calib.io.datasets import (
    ColumnSource,
    DataSet,
    Experiment,
    FileInfo,
    FrictionRecord,
    HeaderValue,
    StopStartTable,
    Trace,
    VcTable,
)
from calib.io.formats import KINDS
from calib.io.loaders import load_experiment, load_file, load_files, merge_metadata
from calib.io.raw import RawChannel, RawTable, parse_row_selection, read_raw
from calib.io.segments import LoadPointHistory, LoadPointSegment, detect_segments, record_segments
from calib.io.writers import (
    write_friction_record,
    write_stop_start,
    write_trace,
    write_vc_table,
)

__all__ = [
    "KINDS",
    "ColumnRef",
    "ColumnSource",
    "DataSet",
    "Experiment",
    "FileInfo",
    "FrictionRecord",
    "HeaderValue",
    "LoadPointHistory",
    "LoadPointSegment",
    "RawChannel",
    "RawTable",
    "StopStartTable",
    "Trace",
    "VcTable",
    "detect_segments",
    "load_experiment",
    "load_file",
    "load_files",
    "merge_metadata",
    "parse_column_mapping",
    "parse_row_selection",
    "read_raw",
    "record_segments",
    "write_friction_record",
    "write_stop_start",
    "write_trace",
    "write_vc_table",
]
