"""Read data files into validated, read-only SI data sets.

:func:`load_file` hands each file to the reader of its format (the registry of
:mod:`calib.io.readers`: calib's CSV, delimited lab text, xlook binary, and any
reader registered since). Every reader checks a file completely before anything
is returned: every problem found is listed in one :class:`calib.errors.DataError`,
each naming its line and column (its channel and record, for a binary file).
Nothing read is ever executed or evaluated.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from os import PathLike
from types import MappingProxyType

from calib.errors import DataError, InputError
from calib.io.columns import ColumnRef, parse_column_mapping
from calib.io.datasets import (
    DataSet,
    Experiment,
    FrictionRecord,
    HeaderValue,
    StopStartTable,
    Trace,
    VcTable,
)
from calib.io.readers.text import MAX_PROBLEMS  # noqa: F401  (re-exported: the limit)

#: header keys on which the files of one experiment must agree (within their errors)
STRICT_KEYS = ("load", "beta", "theta_M", "theta_m")
#: header keys that naturally differ between the files of one experiment
PER_FILE_KEYS = frozenset(
    {
        "k",
        "V",
        "kind",
        "source",
        # provenance that calib synth/simulate/extract record per file
        "seed",
        "noise",
        "method",
        "command",
        "drive",
        "dt",
        "start",
        "sha256",
        "trace",
        # friction records: each record has its own
        "normal_stress",
        "v0",
        "layer_thickness",
        "title",
        "nrec",
        "swp",
        "dtime",
    }
)


def load_file(
    path: str | PathLike,
    *,
    columns: str | Mapping[str, str] | Mapping[str, ColumnRef] | None = None,
    format: str | None = None,
    encoding: str | None = None,
    rows: str | tuple | None = None,
    reduce=None,
) -> DataSet:
    """Read one data file.

    Parameters
    ----------
    path : str or path-like
        A file in one of the formats of ``data/README.md``: calib's CSV tables, a lab
        text export of a friction record, or an xlook binary file.
    columns : str or mapping, optional
        Which column holds which field, for files whose names calib does not know:
        ``"t=Time,disp=LVDT[mm],mu=Friction"`` or ``{"t": "Time", ...}`` (see
        :func:`calib.io.columns.parse_column_mapping`).
    format : str, optional
        The reader to use (``"calib-csv"``, ``"delimited"``, ``"xlook"``...); by
        default the one that recognises the file (:func:`calib.io.readers.choose_reader`).
    encoding : str, optional
        The text encoding; by default detected (a byte-order mark, UTF-8, UTF-16 by its
        NUL bytes, then cp1252/Latin-1 for text-like bytes).
    rows : str or tuple, optional
        Only these data rows: 1-based, both ends included, ``"600:84000"`` or
        ``"1:10,20:"`` (:func:`calib.io.raw.parse_row_selection`). Data rows are counted
        from the first line after the column line (and its units line) that is neither
        blank nor a ``#`` comment; records, in a binary file.
    reduce : path or Recipe, optional
        Read the file as a raw record (:func:`calib.io.raw.read_raw`, with ``format``
        and ``encoding``) and reduce it by this recipe (a TOML recipe or an xlook
        script, :mod:`calib.io.reduce`): the result is a friction record whose header
        records the raw file's sha256 and the recipe. Not with ``columns`` or ``rows``
        (InputError): the recipe says which column is which, and chooses the rows
        itself, since its row numbers are the raw file's.

    Rows that a friction record cannot use (normal stress <= 0 before loading or after
    unloading, a repeated time stamp, a row out of time order) are left out with a
    warning that names them (``info.warnings``).

    Returns
    -------
    VcTable or StopStartTable or Trace or FrictionRecord
        Read-only SI arrays and the file's metadata (``.info``; ``.info.format`` names
        the reader, ``.info.column_sources`` where each field came from).

    Raises
    ------
    DataError
        Listing every problem found (missing columns, bad units, bad cells, ...),
        each with its line and column.
    InputError
        For a column mapping that cannot be read, or an unknown format.
    """
    from calib.io.raw import parse_row_selection, read_file_bytes
    from calib.io.readers import SNIFF_BYTES, choose_reader, get_reader

    mapping = _mapping(columns)
    encoding = None if encoding is None else check_encoding(encoding)
    if reduce is not None:
        return _reduced(path, reduce, mapping, format, encoding, rows)
    reader = get_reader(format) if format is not None else None
    path_str = str(path)
    options = {}
    if encoding is not None:
        options["encoding"] = encoding
    if rows is not None:
        options["rows"] = parse_row_selection(rows) if isinstance(rows, str) else tuple(rows)
    raw = read_file_bytes(path)
    if reader is None:
        reader = choose_reader(path_str, raw[:SNIFF_BYTES])
    try:
        return reader.read(path_str, raw, columns=mapping, **options)
    except TypeError as exc:
        if options and "unexpected keyword" in str(exc):
            raise InputError(
                f"the {reader.name} reader does not take {', '.join(options)}"
            ) from None
        raise


def check_encoding(name: str) -> str:
    """``name`` if Python knows the text encoding, else InputError."""
    import codecs

    try:
        return codecs.lookup(name).name
    except LookupError:
        raise InputError(
            f"--encoding {name!r}: unknown text encoding (e.g. utf-8, utf-16, latin-1, cp1252)"
        ) from None


def _reduced(path, recipe, mapping, format, encoding, rows) -> DataSet:
    """The record of a raw file reduced by ``recipe``, read by :func:`calib.io.raw.read_raw`
    with ``format`` and ``encoding``; a column mapping or a row selection is refused."""
    from calib.io.reduce import reduce_file

    if mapping:
        raise InputError(
            "a column mapping and a reduction recipe: say which column is which in the "
            "recipe (its [fields] table, or the names it gives the columns)"
        )
    if rows is not None:
        raise InputError(
            "--rows and a reduction recipe: choose the rows in the recipe (delete_rows, or "
            "xlook's r_row), whose row numbers are the raw file's; rows selected before it "
            "would shift them"
        )
    return reduce_file(path, recipe, format=format, encoding=encoding)


def _mapping(columns) -> dict[str, ColumnRef]:
    if columns is None:
        return {}
    if isinstance(columns, Mapping) and all(isinstance(v, ColumnRef) for v in columns.values()):
        return dict(columns)
    return parse_column_mapping(columns, name="columns")


def load_files(
    paths: Iterable[str | PathLike],
    *,
    columns: str | Mapping[str, str] | None = None,
    format: str | None = None,
    encoding: str | None = None,
    rows: str | tuple | None = None,
    reduce=None,
) -> list[DataSet]:
    """Read several files, reporting the problems of every bad one in one DataError.

    ``columns``, ``format``, ``encoding``, ``rows`` and ``reduce`` apply to every file
    (see :func:`load_file`).
    """
    mapping = _mapping(columns)
    if reduce is not None:
        from calib.io.reduce import load_recipe

        reduce = load_recipe(reduce)
    datasets, failures = [], []
    for path in paths:
        try:
            datasets.append(
                load_file(
                    path,
                    columns=mapping or None,
                    format=format,
                    encoding=encoding,
                    rows=rows,
                    reduce=reduce,
                )
            )
        except DataError as exc:
            failures.append(exc)
    if len(failures) == 1:
        raise failures[0]
    if failures:
        raise DataError(
            ", ".join(f.path for f in failures),
            [f"{f.path}: {p}" for f in failures for p in f.problems],
        )
    return datasets


def _describe(hv: HeaderValue, path: str) -> str:
    return f"{path} (line {hv.line}) says {hv.raw!r}"


def _disagree(a: HeaderValue, b: HeaderValue) -> bool:
    if a.is_text or b.is_text:
        return a.value != b.value
    tolerance = math.hypot(a.error or 0.0, b.error or 0.0)
    scale = max(abs(a.value), abs(b.value))
    return abs(a.value - b.value) > max(tolerance, 1e-9 * scale)


def merge_metadata(
    datasets: Sequence[DataSet],
) -> tuple[dict[str, HeaderValue], list[str], list[str]]:
    """Merge the headers of several files of one experiment.

    Returns
    -------
    metadata, warnings, problems
        ``metadata`` holds, for each key, the first file's value. Files that differ on
        a key of :data:`STRICT_KEYS` by more than their combined error (or, without
        errors, by more than 1e-9 relative) give a problem; other keys a warning.
        Keys of :data:`PER_FILE_KEYS` (k, V, kind, source, provenance) may differ freely.
    """
    merged: dict[str, HeaderValue] = {}
    first_path: dict[str, str] = {}
    warnings, problems = [], []
    for d in datasets:
        for key, hv in d.header.items():
            if key not in merged:
                merged[key], first_path[key] = hv, d.path
                continue
            if key in PER_FILE_KEYS or not _disagree(merged[key], hv):
                continue
            message = (
                f"header '{key}': {_describe(merged[key], first_path[key])} but "
                f"{_describe(hv, d.path)}"
            )
            if key in STRICT_KEYS:
                problems.append(message + "; they differ by more than their errors")
            else:
                warnings.append(message + f"; using {merged[key].raw!r}")
    return merged, warnings, problems


def load_experiment(
    paths: Iterable[str | PathLike],
    *,
    columns: str | Mapping[str, str] | None = None,
    format: str | None = None,
    encoding: str | None = None,
    rows: str | tuple | None = None,
    reduce=None,
) -> Experiment:
    """Read the files of one experiment together.

    Parameters
    ----------
    paths : iterable of str or path-like
        Data files of any kind.
    columns, format, encoding, rows, reduce : optional
        As for :func:`load_file`, applied to every file.

    Returns
    -------
    Experiment
        The data sets sorted by kind, a merged header (see :func:`merge_metadata`) and
        all warnings.

    Raises
    ------
    DataError
        If a file cannot be read, if no file is given, or if the files disagree on
        ``load``, ``beta``, ``theta_M`` or ``theta_m`` by more than their errors.
    """
    paths = list(paths)
    if not paths:
        raise DataError("(no files)", ["load_experiment: paths is empty; give at least one file"])
    datasets = load_files(
        paths, columns=columns, format=format, encoding=encoding, rows=rows, reduce=reduce
    )
    metadata, warnings, problems = merge_metadata(datasets)
    if problems:
        raise DataError(", ".join(str(p) for p in paths), problems)
    file_warnings = [f"{d.path}: {w}" for d in datasets for w in d.warnings]
    return Experiment(
        vc_tables=tuple(d for d in datasets if isinstance(d, VcTable)),
        stop_start_tables=tuple(d for d in datasets if isinstance(d, StopStartTable)),
        traces=tuple(d for d in datasets if isinstance(d, Trace)),
        metadata=MappingProxyType(metadata),
        warnings=tuple(file_warnings + warnings),
        friction_records=tuple(d for d in datasets if isinstance(d, FrictionRecord)),
    )
