"""What a loaded data set holds, for people (:func:`describe`) and programs (:func:`to_json`).

Presentation only: the numbers come from the data set as loaded.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from calib.io.datasets import ColumnSource, DataSet, HeaderValue
from calib.io.formats import COLUMNS, KIND_TITLES
from calib.units import SI_UNITS


def _si_unit(name: str) -> str | None:
    quantity = COLUMNS[name].quantity
    return None if quantity is None else SI_UNITS[quantity]


def header_to_json(hv: HeaderValue) -> dict[str, Any]:
    """``{"value", "error", "raw", "unit"}`` of one header value (SI; unit None for text)."""
    return {"value": hv.value, "error": hv.error, "raw": hv.raw, "unit": hv.unit}


def source_to_json(source: ColumnSource) -> dict[str, Any]:
    """Where a field came from: column, position, unit, unit_assumed, how, note."""
    return {
        "column": source.column,
        "position": source.position,
        "unit": source.unit,
        "unit_assumed": source.unit_assumed,
        "how": source.how,
        "note": source.note,
    }


def to_json(dataset: DataSet) -> dict[str, Any]:
    """A JSON-ready dict of a data set: kind, format, n_rows, metadata, columns, sources,
    warnings, data (SI).

    ``data`` maps canonical column names to lists of SI values (text columns to lists of
    str); a stop-start table has ``k`` and ``V`` per row even when the file gives them
    in the header. ``sources`` says for every field where it came from and which unit
    was assumed (:class:`calib.io.ColumnSource`).
    """
    info = dataset.info
    return {
        "path": info.path,
        "sha256": info.sha256,
        "kind": info.kind,
        "format": info.format,
        "n_rows": info.n_rows,
        "metadata": {key: header_to_json(hv) for key, hv in info.header.items()},
        "columns": dict(info.columns),
        "sources": {key: source_to_json(s) for key, s in info.column_sources.items()},
        "comments": list(info.comments),
        "warnings": list(info.warnings),
        "data": {name: arr.tolist() for name, arr in dataset.arrays().items()},
    }


def _fmt(value: float) -> str:
    return f"{value:.6g}"


def _source_text(name: str, source: ColumnSource | None, is_text: bool) -> str:
    """``"column 2 'Displ(microns)' [microns]"``, ``"derived: ..."``, ``"default: ..."``."""
    if source is None:
        return "from the header"
    if source.how in ("derived", "default"):
        return f"{source.how}: {source.note}"
    if source.how == "header":
        return f"from the header ({source.note})"
    where = f"column {source.position} '{source.column}'"
    if source.how == "mapped":
        where += " (mapped)"
    if is_text:
        return f"{where} (text)"
    if source.unit_assumed:
        return (
            f"{where} [{source.unit}] (assumed: no unit in the file)"
            if source.unit
            else (f"{where} (no unit: a pure number)")
        )
    if not source.unit:
        return f"{where} (a pure number)"
    return f"{where} [{source.unit}]"


def describe(dataset: DataSet) -> str:
    """A few lines saying what was recognised in the file: its format, each field with
    the column it came from and the unit assumed, derived fields, values in SI units."""
    from calib.io.readers import readers

    info = dataset.info
    reader = readers().get(info.format.split(" ")[0])
    title = f" ({reader.title})" if reader is not None else ""
    lines = [
        f"{info.path}: {KIND_TITLES[info.kind]} ({info.kind}), {info.n_rows} rows",
        f"  format: {info.format}{title}",
        f"  sha256 {info.sha256}",
    ]
    if info.header:
        lines.append("  header:")
        width = max(len(k) for k in info.header)
        for key, hv in info.header.items():
            if hv.is_text:
                lines.append(f"    {key:<{width}} = {hv.raw}")
                continue
            si = _fmt(hv.value) + ("" if hv.error is None else f" +- {_fmt(hv.error)}")
            unit = f" {hv.unit}" if hv.unit else ""
            lines.append(f"    {key:<{width}} = {hv.raw:<20} -> {si}{unit}")
    lines.append("  fields (<- where from, SI range):")
    arrays = dataset.arrays()
    width = max(len(n) for n in arrays)
    sources = [
        _source_text(name, info.column_sources.get(name), arr.dtype.kind in "US")
        for name, arr in arrays.items()
    ]
    swidth = min(max(len(x) for x in sources), 60)
    for (name, arr), source in zip(arrays.items(), sources, strict=True):
        is_text = arr.dtype.kind in "US"
        if is_text:
            values, counts = np.unique(arr, return_counts=True)
            summary = ", ".join(f"{v} x{c}" for v, c in zip(values[:6], counts[:6], strict=True))
            if len(values) > 6:
                summary += f", ... ({len(values)} distinct)"
            lines.append(f"    {name:<{width}} <- {source:<{swidth}}  text: {summary}")
        else:
            unit = _si_unit(name)
            rng = f"{_fmt(arr.min())} .. {_fmt(arr.max())} {unit}" if arr.size else "empty"
            lines.append(f"    {name:<{width}} <- {source:<{swidth}}  {rng}".rstrip())
    used = {s.position for s in info.column_sources.values() if s.position is not None}
    unused = [f"{j + 1} '{name}'" for j, name in enumerate(info.column_names) if j + 1 not in used]
    if unused:
        lines.append(f"  not used: column {', column '.join(unused)}")
    if info.comments:
        lines.append("  comments:")
        lines.extend(f"    {c}" for c in info.comments)
    if info.warnings:
        lines.append("  warnings:")
        lines.extend(f"    {w}" for w in info.warnings)
    return "\n".join(lines)
