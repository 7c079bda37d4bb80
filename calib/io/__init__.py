"""The data layer: calib's CSV formats, loaders with clear errors, and writers.

Three kinds of file (see ``data/README.md``): a critical-velocity table
(:class:`VcTable`), a stop-start table (:class:`StopStartTable`) and a force
trace (:class:`Trace`). Loaders return frozen dataclasses of read-only SI arrays;
any problem with a file raises :class:`calib.errors.DataError` listing every
fault with its line and column.
"""

from __future__ import annotations

from calib.io.datasets import (
    DataSet,
    Experiment,
    FileInfo,
    HeaderValue,
    StopStartTable,
    Trace,
    VcTable,
)
from calib.io.formats import KINDS
from calib.io.loaders import load_experiment, load_file, load_files, merge_metadata
from calib.io.writers import write_stop_start, write_trace, write_vc_table

__all__ = [
    "KINDS",
    "DataSet",
    "Experiment",
    "FileInfo",
    "HeaderValue",
    "StopStartTable",
    "Trace",
    "VcTable",
    "load_experiment",
    "load_file",
    "load_files",
    "merge_metadata",
    "write_stop_start",
    "write_trace",
    "write_vc_table",
]
