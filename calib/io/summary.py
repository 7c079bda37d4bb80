"""What a loaded data set holds, for people (:func:`describe`) and programs (:func:`to_json`).

Presentation only: the numbers come from the data set as loaded.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from calib.io.datasets import ColumnSource, DataSet, HeaderValue
from calib.io.formats import COLUMNS, KIND_TITLES
from calib.io.raw import ranges_text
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
    warnings, left_out (the count and the data rows, as ranges, of rows left out as
    unusable), data (SI).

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
        "left_out": {"count": len(info.left_out), "rows": ranges_text(info.left_out, limit=50)},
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
    unused = [
        f"{j + 1} '{name}'"
        for j, name in enumerate(info.column_names)
        if j + 1 not in used and name  # "": no column has the number (an unused slot)
    ]
    if unused:
        lines.append(f"  not used: column {', column '.join(unused)}")
    if info.comments:
        lines.append("  comments:")
        lines.extend(f"    {c}" for c in info.comments)
    if info.warnings:
        lines.append("  warnings:")
        lines.extend(f"    {w}" for w in info.warnings)
    return "\n".join(lines)


#: what a friction record needs, for a file that is not one as it stands
RECORD_NEEDS = (
    "a friction record needs a time (s), a load-point displacement (um) or velocity, and "
    "mu (or a shear and a normal stress): name the channels so, map them with --columns "
    "(e.g. 't=#1[s],disp=#2[0.25 um],mu=#5'), reduce the raw file with a recipe ('calib "
    "reduce' or --reduce), or choose rows with --rows"
)


def raw_to_json(table, problems: list[str] | None = None) -> dict[str, Any]:
    """A JSON-ready dict of a raw table (:class:`calib.io.raw.RawTable`): path, sha256,
    format, encoding, n_rows, row_unit, channels (name, unit, min, max, constant,
    monotonic...), metadata, comments, warnings, unusual; and, for a file that is not a
    data set as it stands, kind None, usable False, problems and needs."""
    from calib.io.survey import survey

    channels, notes = survey(table)
    out = {
        "path": table.source,
        "sha256": table.sha256,
        "kind": None,
        "format": table.format,
        "encoding": table.encoding,
        "n_rows": table.n_rows,
        "row_unit": table.row_unit,
        "channels": channels,
        "metadata": {
            k: {"value": v, "error": None, "raw": v, "unit": None} for k, v in table.header.items()
        },
        "comments": list(table.comments),
        "warnings": list(table.warnings) + list(table.faults),
        "unusual": notes,
    }
    if problems is not None:
        out.update(usable=False, problems=list(problems), needs=RECORD_NEEDS)
    return out


def with_channels(payload: dict[str, Any], table) -> dict[str, Any]:
    """A data set's :func:`to_json` with its raw table's channels and notes added
    (``channels``, ``unusual``, ``encoding``, ``usable``)."""
    from calib.io.survey import survey

    channels, notes = survey(table)
    return {
        **payload,
        "channels": channels,
        "unusual": notes,
        "encoding": table.encoding,
        "usable": True,
    }


def _range(summary: dict) -> str:
    if summary["min"] is None:
        return "no numbers" if summary["numeric"] else "text"
    text = f"{_fmt(summary['min'])} .. {_fmt(summary['max'])}"
    if summary["constant"]:
        text = f"constant {_fmt(summary['min'])}"
    if summary["monotonic"]:
        text += f", {summary['monotonic']}"
    return text


def describe_channels(table) -> list[str]:
    """Lines listing a raw table's channels (number, name, unit, range) and its notes."""
    from calib.io.survey import survey

    channels, notes = survey(table)
    lines = [f"  channels ({table.n_rows} {'records' if table.row_unit == 'record' else 'rows'}):"]
    width = max((len(c["name"]) for c in channels), default=4)
    uwidth = max((len(c["unit"]) for c in channels), default=0) + 2
    for c in channels:
        unit = f"[{c['unit']}]" if c["unit"] else "(no unit)"
        lines.append(f"    {c['number']:>3}  {c['name']:<{width}}  {unit:<{uwidth}}  {_range(c)}")
    if notes:
        lines.append("  unusual:")
        lines.extend(f"    {n}" for n in notes)
    return lines


def describe_raw(table, problems: list[str]) -> str:
    """What a file that is not a data set as it stands holds: its channels, what is
    unusual, why calib cannot use it as it is, and what it would need."""
    lines = [
        f"{table.source}: {table.n_rows} rows in {len(table.channels)} channels; not a data "
        "set calib can use as it stands",
        f"  format: {table.format}" + (f", encoding {table.encoding}" if table.encoding else ""),
        f"  sha256 {table.sha256}",
    ]
    if table.header:
        lines.append("  header:")
        lines.extend(f"    {k} = {v}" for k, v in table.header.items())
    lines += describe_channels(table)
    lines.append("  as a data set:")
    lines.extend(f"    {p}" for p in problems)
    lines.append(f"  {RECORD_NEEDS}")
    if table.warnings or table.faults:
        lines.append("  warnings:")
        lines.extend(f"    {w}" for w in (*table.warnings, *table.faults))
    return "\n".join(lines)
