"""Write calib's table formats (the inverse of :mod:`calib.io.loaders`).

Values are given in SI and written in the unit asked for (SI by default). Each
value is written as the shortest decimal that reads back to the same SI float: in
SI units that is Python's ``repr``; in another unit, the shortest of 15, 16 or 17
significant digits that, read and converted back, gives the same float (17 when
no decimal does, the conversion itself rounding). So a value that is a short
decimal in its unit is written short (``0.3``, not ``0.30000000000000004``), and
nothing is lost. A column may instead be written to a given number of significant
digits (``digits=``), for values whose own precision is lower (a simulation
computed to a tolerance). Every file is written atomically: to a temporary file in
the same folder, then ``os.replace``; a reader never sees half a file.
"""

from __future__ import annotations

import math
import re
from collections.abc import Iterable, Mapping
from os import PathLike
from pathlib import Path

import numpy as np

from calib.atomic import atomic_open
from calib.errors import InputError
from calib.io.formats import COLUMNS, DIRECTIONS, header_quantities
from calib.units import SI_UNITS, parse_value_with_error, unit_factor

_KEY_RE = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")
_COMMENT_AS_HEADER_RE = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\s*=.*")
_CHUNK_ROWS = 200_000


def _si_unit(name: str) -> str:
    return SI_UNITS[COLUMNS[name].quantity]


def _header_lines(
    kind: str,
    header: Mapping[str, str | float] | None,
    extra: Mapping[str, str],
    comments: Iterable[str],
) -> list[str]:
    lines = [f"# kind = {kind}"]
    quantities = header_quantities(kind)
    for text in comments:
        text = str(text)
        if "\n" in text or "\r" in text:
            raise InputError(f"comments: {text!r} spans several lines; give one line per entry")
        if _COMMENT_AS_HEADER_RE.fullmatch(text.strip()):
            raise InputError(
                f"comments: {text!r} would read back as a 'key = value' header line; "
                "put it in header= instead"
            )
        lines.append(f"# {text}".rstrip())
    items = dict(header or {})
    for key in extra:
        if key in items:
            raise InputError(
                f"header: {key!r} is also given as an argument ({extra[key]!r}); give it once"
            )
    items.update(extra)
    if items.get("kind", kind) != kind:
        raise InputError(f"header: kind = {items['kind']!r} but this writer writes {kind!r}")
    items.pop("kind", None)
    for key, value in items.items():
        if not isinstance(key, str) or not _KEY_RE.fullmatch(key):
            raise InputError(f"header: key {key!r} is not a name (expected letters, digits and _)")
        if isinstance(value, bool) or not isinstance(value, str | int | float):
            raise InputError(f"header: {key} = {value!r}; expected a string or a number")
        if not isinstance(value, str):
            if not math.isfinite(value):
                raise InputError(f"header: {key} = {value!r} is not finite")
            quantity = quantities.get(key)
            unit = SI_UNITS[quantity] if quantity else ""
            value = f"{float(value)!r} {unit}".rstrip()
        value = value.strip()
        if not value or "\n" in value or "\r" in value:
            raise InputError(f"header: {key} = {value!r}; expected a non-empty, one-line value")
        if key in quantities:
            # a value the loader could not read back must fail here, not later
            parse_value_with_error(value, quantities[key], name=f"header: {key}")
        lines.append(f"# {key} = {value}")
    return lines


def _column(name: str, values, n: int | None, units: Mapping[str, str]):
    """Validate one numeric column (SI) and return (array, unit, scale, offset)."""
    arr = np.asarray(values, dtype=np.float64)
    if arr.ndim != 1:
        raise InputError(f"{name}: expected a 1-D array, got shape {arr.shape}")
    if n is not None and len(arr) != n:
        raise InputError(f"{name}: has {len(arr)} values, but the first column has {n}")
    bad = np.flatnonzero(~np.isfinite(arr))
    if bad.size:
        raise InputError(f"{name}: value {float(arr[bad[0]])!r} at index {bad[0]} is not finite")
    check = COLUMNS[name].check
    if check == "positive":
        bad = np.flatnonzero(~(arr > 0))
        if bad.size:
            raise InputError(f"{name}: must be > 0, got {float(arr[bad[0]])!r} at index {bad[0]}")
    elif check == "nonnegative":
        bad = np.flatnonzero(~(arr >= 0))
        if bad.size:
            raise InputError(f"{name}: must be >= 0, got {float(arr[bad[0]])!r} at index {bad[0]}")
    unit = units.get(name, _si_unit(name))
    scale, offset = unit_factor(unit, COLUMNS[name].quantity)
    return arr, unit, scale, offset


def _text_column(name: str, values, n: int, delimiter: str, allowed=None) -> list[str]:
    if isinstance(values, str):
        values = [values] * n
    out = [str(v).strip() for v in values]
    if len(out) != n:
        raise InputError(f"{name}: has {len(out)} values, but the first column has {n}")
    for i, v in enumerate(out):
        if not v or delimiter in v or "\n" in v or "\r" in v or v.startswith("#"):
            raise InputError(
                f"{name}: value {v!r} at index {i} is empty, starts with '#', or holds the "
                f"delimiter {delimiter!r} or a line break"
            )
        if allowed is not None and v not in allowed:
            raise InputError(f"{name}: value {v!r} at index {i}; expected {' or '.join(allowed)}")
    return out


def _format(arr: np.ndarray, scale: float, offset: float, digits: int | None = None) -> list[str]:
    """Cells for SI values ``arr`` written in a unit (``si = scale * cell + offset``)."""
    if scale == 1.0 and offset == 0.0 and digits is None:
        return list(map(repr, arr.tolist()))
    values = ((arr - offset) / scale).tolist()
    if digits is not None:
        return [f"{x:.{digits}g}" for x in values]
    out = [f"{x:.15g}" for x in values]
    target = arr.tolist()
    for i, (cell, si) in enumerate(zip(out, target, strict=True)):
        if float(cell) * scale + offset != si:
            longer = f"{values[i]:.16g}"
            out[i] = longer if float(longer) * scale + offset == si else repr(values[i])
    return out


def _write_atomic(path: str | PathLike, header: list[str], names: list[str], columns, delimiter):
    """Write header lines, the column line and the rows; ``columns`` are (kind, data) pairs,
    numeric as (array, scale, offset, digits), text as a list of str."""
    target = Path(path)
    n = len(columns[0][1][0]) if columns[0][0] == "num" else len(columns[0][1])
    with atomic_open(target, "w", encoding="utf-8", newline="\n") as f:
        f.write("\n".join(header) + "\n")
        f.write(delimiter.join(names) + "\n")
        for start in range(0, n, _CHUNK_ROWS):
            stop = min(start + _CHUNK_ROWS, n)
            cells = []
            for what, data in columns:
                if what == "num":
                    arr, scale, offset, digits = data
                    cells.append(_format(arr[start:stop], scale, offset, digits))
                else:
                    cells.append(data[start:stop])
            f.write("\n".join(map(delimiter.join, zip(*cells, strict=True))) + "\n")
    return target


def _scalar_or_column(name: str, value, n: int, units: Mapping[str, str]):
    """A header value (scalar) or a per-row column (array) for stop_start's k and V."""
    arr = np.asarray(value, dtype=np.float64)
    if arr.ndim == 0:
        v = float(arr)
        if not (math.isfinite(v) and v > 0):
            raise InputError(f"{name}: must be a finite number > 0 (SI), got {value!r}")
        unit = units.get(name, _si_unit(name))
        scale, offset = unit_factor(unit, COLUMNS[name].quantity)
        return f"{(v - offset) / scale!r} {unit}", None
    return None, _column(name, arr, n, units)


def _check_units(units: Mapping[str, str] | None) -> dict[str, str]:
    units = dict(units or {})
    for name, unit in units.items():
        if name not in COLUMNS or COLUMNS[name].is_text:
            raise InputError(f"units: {name!r} is not a numeric column of calib's formats")
        if not isinstance(unit, str) or "[" in unit or "]" in unit:
            raise InputError(f"units: {name} = {unit!r}; expected a unit such as 'kN/m'")
    return units


def write_vc_table(
    path: str | PathLike,
    k,
    Vc,
    Vc_err=None,
    direction=None,
    *,
    lubricant=None,
    temperature=None,
    Vc_lo=None,
    Vc_hi=None,
    header: Mapping[str, str | float] | None = None,
    units: Mapping[str, str] | None = None,
    comments: Iterable[str] = (),
    delimiter: str = ",",
    digits: Mapping[str, int] | None = None,
) -> Path:
    """Write a critical-velocity table.

    Parameters
    ----------
    path : str or path-like
        The file to write (replaced atomically).
    k : array_like
        Spring stiffness, N/m (> 0).
    Vc : array_like
        Critical velocity, m/s (> 0).
    Vc_err : array_like, optional
        One-sigma error of Vc, m/s (> 0).
    direction : str or sequence of str, optional
        ``"up"`` or ``"down"`` per row (or one for all); no column when omitted (read as up).
    lubricant : str or sequence of str, optional
        Per-row lubricant (a column); for one lubricant put it in ``header`` instead.
    temperature : array_like, optional
        Per-row temperature, K.
    Vc_lo, Vc_hi : array_like, optional
        The bracket (Vc_lo, Vc_hi] of an interval-censored V_c, m/s (both or neither;
        0 <= Vc_lo < Vc_hi, and Vc inside).
    header : mapping, optional
        Header key -> value text as it should appear (``{"load": "100 +- 5 mN"}``), or an
        SI number.
    units : mapping, optional
        Column name -> unit to write it in (``{"k": "kN/m", "Vc": "um/s"}``); SI by default.
    comments : iterable of str
        Free-text comment lines.
    delimiter : str
        ``","`` (default), ``";"`` or a tab.
    digits : mapping, optional
        Column name -> significant digits to write it with (default: the shortest that
        reads back to the same SI float).

    Returns
    -------
    pathlib.Path
        The file written.

    Raises
    ------
    InputError
        Naming the argument at fault, its value and what was expected.
    """
    units = _check_units(units)
    _check_delimiter(delimiter)
    k_col = _column("k", k, None, units)
    n = len(k_col[0])
    cols = {"k": k_col, "Vc": _column("Vc", Vc, n, units)}
    if Vc_err is not None:
        cols["Vc_err"] = _column("Vc_err", Vc_err, n, units)
    if (Vc_lo is None) != (Vc_hi is None):
        raise InputError("Vc_lo, Vc_hi: give both ends of the bracket, or neither")
    if Vc_lo is not None:
        cols["Vc_lo"] = _column("Vc_lo", Vc_lo, n, units)
        cols["Vc_hi"] = _column("Vc_hi", Vc_hi, n, units)
        lo, hi, vc = cols["Vc_lo"][0], cols["Vc_hi"][0], cols["Vc"][0]
        bad = np.flatnonzero(~((lo < hi) & (vc > lo) & (vc <= hi)))
        if bad.size:
            i = int(bad[0])
            raise InputError(
                f"Vc_lo, Vc_hi: row {i} needs Vc_lo < Vc <= Vc_hi, got "
                f"({lo[i]!r}, {vc[i]!r}, {hi[i]!r}) m/s"
            )
    if temperature is not None:
        cols["temperature"] = _column("temperature", temperature, n, units)
    text = {}
    if direction is not None:
        text["direction"] = _text_column("direction", direction, n, delimiter, DIRECTIONS)
    if lubricant is not None:
        text["lubricant"] = _text_column("lubricant", lubricant, n, delimiter)
    head = _header_lines("vc_table", header, {}, comments)
    return _write_table(path, head, cols, text, delimiter, digits)


def write_stop_start(
    path: str | PathLike,
    stop_time,
    spike,
    spike_err=None,
    *,
    k,
    V,
    lubricant=None,
    temperature=None,
    header: Mapping[str, str | float] | None = None,
    units: Mapping[str, str] | None = None,
    comments: Iterable[str] = (),
    delimiter: str = ",",
    digits: Mapping[str, int] | None = None,
) -> Path:
    """Write a stop-start table.

    Parameters
    ----------
    path : str or path-like
    stop_time : array_like
        How long the drive was stopped, s (> 0).
    spike : array_like
        Spike height above the steady sliding force, N (finite; a measured spike may be
        a little below 0).
    spike_err : array_like, optional
        One-sigma error of spike, N (> 0).
    k : float or array_like
        Spring stiffness, N/m: a number goes in the header, an array becomes a column.
    V : float or array_like
        Sliding velocity, m/s: header (number) or column (array).
    lubricant, temperature, header, units, comments, delimiter, digits
        As for :func:`write_vc_table`.

    Returns
    -------
    pathlib.Path
    """
    units = _check_units(units)
    _check_delimiter(delimiter)
    st = _column("stop_time", stop_time, None, units)
    n = len(st[0])
    cols = {"stop_time": st, "spike": _column("spike", spike, n, units)}
    if spike_err is not None:
        cols["spike_err"] = _column("spike_err", spike_err, n, units)
    extra = {}
    for name, value in (("k", k), ("V", V)):
        head_text, col = _scalar_or_column(name, value, n, units)
        if col is None:
            extra[name] = head_text
        else:
            cols[name] = col
    if temperature is not None:
        cols["temperature"] = _column("temperature", temperature, n, units)
    text = {}
    if lubricant is not None:
        text["lubricant"] = _text_column("lubricant", lubricant, n, delimiter)
    head = _header_lines("stop_start", header, extra, comments)
    return _write_table(path, head, cols, text, delimiter, digits)


def write_trace(
    path: str | PathLike,
    t,
    F,
    V,
    *,
    k: float,
    header: Mapping[str, str | float] | None = None,
    units: Mapping[str, str] | None = None,
    comments: Iterable[str] = (),
    delimiter: str = ",",
    digits: Mapping[str, int] | None = None,
) -> Path:
    """Write a force trace.

    Parameters
    ----------
    path : str or path-like
    t : array_like
        Time, s (strictly increasing).
    F : array_like
        Spring force, N.
    V : array_like
        Drive velocity at each time, m/s (>= 0).
    k : float
        Spring stiffness, N/m (> 0); written in the header.
    header, units, comments, delimiter, digits
        As for :func:`write_vc_table`.

    Returns
    -------
    pathlib.Path
    """
    units = _check_units(units)
    _check_delimiter(delimiter)
    t_col = _column("t", t, None, units)
    n = len(t_col[0])
    if n > 1 and not (np.diff(t_col[0]) > 0).all():
        i = int(np.flatnonzero(~(np.diff(t_col[0]) > 0))[0]) + 1
        now, before = float(t_col[0][i]), float(t_col[0][i - 1])
        raise InputError(f"t: must increase, got {now!r} at index {i} after {before!r}")
    V_arr = np.asarray(V, dtype=np.float64)
    if V_arr.ndim == 1 and V_arr.size and np.isfinite(V_arr).all() and not (V_arr >= 0).all():
        i = int(np.flatnonzero(~(V_arr >= 0))[0])
        raise InputError(f"V: must be >= 0, got {float(V_arr[i])!r} at index {i}")
    # V of a trace may be 0 (drive stopped): validate as "finite" and check the sign above
    v_unit = units.get("V", _si_unit("V"))
    v_scale, v_offset = unit_factor(v_unit, "velocity")
    if V_arr.ndim != 1 or len(V_arr) != n or not np.isfinite(V_arr).all():
        raise InputError(f"V: expected {n} finite values (one per time), got shape {V_arr.shape}")
    cols = {
        "t": t_col,
        "F": _column("F", F, n, units),
        "V": (V_arr, v_unit, v_scale, v_offset),
    }
    k_text, _ = _scalar_or_column("k", k, n, units)
    if k_text is None:
        raise InputError(f"k: a trace takes one stiffness (a number, N/m), got {k!r}")
    head = _header_lines("trace", header, {"k": k_text}, comments)
    return _write_table(path, head, cols, {}, delimiter, digits)


def write_friction_record(
    path: str | PathLike,
    t,
    load_point_displacement,
    mu,
    *,
    load_point_velocity=None,
    header: Mapping[str, str | float] | None = None,
    units: Mapping[str, str] | None = None,
    comments: Iterable[str] = (),
    delimiter: str = ",",
    digits: Mapping[str, int] | None = None,
) -> Path:
    """Write a friction record (velocity steps, slide-hold-slide).

    Parameters
    ----------
    path : str or path-like
    t : array_like
        Time, s (strictly increasing).
    load_point_displacement : array_like
        Load-point displacement, m.
    mu : array_like
        Friction coefficient.
    load_point_velocity : array_like, optional
        Load-point velocity, m/s (no column when omitted).
    header, units, comments, delimiter, digits
        As for :func:`write_vc_table` (e.g. ``units={"load_point_displacement": "um"}``;
        header values may carry units, ``{"k": "0.001 1/um"}``).

    Returns
    -------
    pathlib.Path
    """
    units = _check_units(units)
    _check_delimiter(delimiter)
    t_col = _column("t", t, None, units)
    n = len(t_col[0])
    if n > 1 and not (np.diff(t_col[0]) > 0).all():
        i = int(np.flatnonzero(~(np.diff(t_col[0]) > 0))[0]) + 1
        now, before = float(t_col[0][i]), float(t_col[0][i - 1])
        raise InputError(f"t: must increase, got {now!r} at index {i} after {before!r}")
    cols = {
        "t": t_col,
        "load_point_displacement": _column(
            "load_point_displacement", load_point_displacement, n, units
        ),
    }
    if load_point_velocity is not None:
        cols["load_point_velocity"] = _column("load_point_velocity", load_point_velocity, n, units)
    cols["mu"] = _column("mu", mu, n, units)
    head = _header_lines("friction_record", header, {}, comments)
    return _write_table(path, head, cols, {}, delimiter, digits)


def _check_delimiter(delimiter: str) -> None:
    if delimiter not in (",", ";", "\t"):
        raise InputError(f"delimiter: {delimiter!r}; expected ',', ';' or a tab")


def _check_digits(digits: Mapping[str, int] | None) -> dict[str, int]:
    digits = dict(digits or {})
    for name, d in digits.items():
        if name not in COLUMNS or COLUMNS[name].is_text:
            raise InputError(f"digits: {name!r} is not a numeric column of calib's formats")
        if isinstance(d, bool) or not isinstance(d, int) or not 1 <= d <= 17:
            raise InputError(f"digits: {name} = {d!r}; expected an integer from 1 to 17")
    return digits


def _write_table(path, head, cols, text, delimiter, digits=None) -> Path:
    digits = _check_digits(digits)
    names, columns = [], []
    for name, (arr, unit, scale, offset) in cols.items():
        names.append(f"{name} [{unit}]" if unit else name)
        columns.append(("num", (arr, scale, offset, digits.get(name))))
    for name, values in text.items():
        names.append(name)
        columns.append(("text", values))
    return _write_atomic(path, head, names, columns, delimiter)
