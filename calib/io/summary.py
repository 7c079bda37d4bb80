"""What a loaded data set holds, for people (:func:`describe`) and programs (:func:`to_json`).

Presentation only: the numbers come from the data set as loaded.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from calib.io.datasets import DataSet, HeaderValue
from calib.io.formats import COLUMNS, KIND_TITLES
from calib.units import SI_UNITS


def _si_unit(name: str) -> str | None:
    quantity = COLUMNS[name].quantity
    return None if quantity is None else SI_UNITS[quantity]


def header_to_json(hv: HeaderValue) -> dict[str, Any]:
    """``{"value", "error", "raw", "unit"}`` of one header value (SI; unit None for text)."""
    return {"value": hv.value, "error": hv.error, "raw": hv.raw, "unit": hv.unit}


def to_json(dataset: DataSet) -> dict[str, Any]:
    """A JSON-ready dict of a data set: kind, n_rows, metadata, columns, warnings, data (SI).

    ``data`` maps canonical column names to lists of SI values (text columns to lists of
    str); a stop-start table has ``k`` and ``V`` per row even when the file gives them
    in the header.
    """
    info = dataset.info
    return {
        "path": info.path,
        "sha256": info.sha256,
        "kind": info.kind,
        "n_rows": info.n_rows,
        "metadata": {key: header_to_json(hv) for key, hv in info.header.items()},
        "columns": dict(info.columns),
        "comments": list(info.comments),
        "warnings": list(info.warnings),
        "data": {name: arr.tolist() for name, arr in dataset.arrays().items()},
    }


def _fmt(value: float) -> str:
    return f"{value:.6g}"


def describe(dataset: DataSet) -> str:
    """A few lines saying what was recognised in the file, values in SI units."""
    info = dataset.info
    lines = [
        f"{info.path}: {KIND_TITLES[info.kind]} ({info.kind}), {info.n_rows} rows",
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
    lines.append("  columns:")
    arrays = dataset.arrays()
    width = max(len(n) for n in arrays)
    for name, arr in arrays.items():
        written = info.columns.get(name)
        is_text = arr.dtype.kind in "US"
        if written is None:
            source = "from the header"
        else:
            source = f"[{written}]" if written else "(text)" if is_text else "(no unit: SI)"
        if is_text:
            values, counts = np.unique(arr, return_counts=True)
            summary = ", ".join(f"{v} x{c}" for v, c in zip(values[:6], counts[:6], strict=True))
            if len(values) > 6:
                summary += f", ... ({len(values)} distinct)"
            lines.append(f"    {name:<{width}} {source:<16} text: {summary}")
        else:
            unit = _si_unit(name)
            rng = f"{_fmt(arr.min())} .. {_fmt(arr.max())} {unit}" if arr.size else "empty"
            lines.append(f"    {name:<{width}} {source:<16} {rng}")
    if info.comments:
        lines.append("  comments:")
        lines.extend(f"    {c}" for c in info.comments)
    if info.warnings:
        lines.append("  warnings:")
        lines.extend(f"    {w}" for w in info.warnings)
    return "\n".join(lines)
