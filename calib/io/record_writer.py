"""Write a friction record (velocity steps, slide-hold-slide) in calib's CSV conventions.

    # kind = friction_record
    # <comment lines>
    # key = value            (one line per header entry: parameters with their units)
    t [s],load_point_displacement [um],load_point_velocity [um/s],mu
    0.0,0.0,1.0,0.6
    ...

Numbers are written with ``repr`` (they read back to the same float in the unit of the
column). The file is written atomically (:mod:`calib.atomic`): a reader never sees half
a file, and an interrupted write leaves the old one.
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

_KEY_RE = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")
_COMMENT_AS_HEADER_RE = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\s*=.*")

#: the columns, their units and how SI values are scaled into them
COLUMNS = (
    ("t", "s", 1.0),
    ("load_point_displacement", "um", 1e6),
    ("load_point_velocity", "um/s", 1e6),
    ("mu", "", 1.0),
)


def _array(name: str, values, n: int | None) -> np.ndarray:
    arr = np.asarray(values, dtype=np.float64)
    if arr.ndim != 1:
        raise InputError(f"{name}: expected a 1-D array, got shape {arr.shape}")
    if n is not None and arr.size != n:
        raise InputError(f"{name}: has {arr.size} values, but t has {n}")
    bad = np.flatnonzero(~np.isfinite(arr))
    if bad.size:
        raise InputError(f"{name}: value {float(arr[bad[0]])!r} at index {bad[0]} is not finite")
    return arr


def write_friction_record(
    path: str | PathLike,
    t,
    load_point_displacement,
    mu,
    *,
    load_point_velocity=None,
    header: Mapping[str, str] | None = None,
    comments: Iterable[str] = (),
) -> Path:
    """Write a friction record.

    Parameters
    ----------
    path : str or path-like
        The file (replaced atomically; its folder must exist).
    t : array_like
        Time, s (increasing).
    load_point_displacement : array_like
        Load-point displacement, m (written in um).
    mu : array_like
        Friction coefficient.
    load_point_velocity : array_like, optional
        Load-point velocity, m/s (written in um/s); no column when omitted.
    header : mapping, optional
        Header key -> one-line value text (with its unit, e.g. ``{"k": "0.001 1/um"}``).
    comments : iterable of str
        Free-text comment lines (one line each).

    Raises
    ------
    InputError
        Naming every argument at fault, its value and what was expected.
    """
    problems = []
    arrays = {}
    try:
        arrays["t"] = _array("t", t, None)
    except InputError as exc:
        raise InputError(str(exc)) from None
    n = arrays["t"].size
    if n and not np.all(np.diff(arrays["t"]) > 0):
        problems.append("t: must increase from row to row")
    given = {"load_point_displacement": load_point_displacement, "mu": mu}
    if load_point_velocity is not None:
        given["load_point_velocity"] = load_point_velocity
    for name, values in given.items():
        try:
            arrays[name] = _array(name, values, n)
        except InputError as exc:
            problems.append(str(exc))
    lines = ["# kind = friction_record"]
    for text in comments:
        text = str(text)
        if "\n" in text or "\r" in text:
            problems.append(f"comments: {text!r} spans several lines; give one line per entry")
        elif _COMMENT_AS_HEADER_RE.fullmatch(text.strip()):
            problems.append(f"comments: {text!r} would read back as a 'key = value' header line")
        else:
            lines.append(f"# {text}".rstrip())
    for key, value in (header or {}).items():
        value = str(value).strip()
        if key == "kind":
            problems.append("header: 'kind' is written by the writer itself")
        elif not isinstance(key, str) or not _KEY_RE.fullmatch(key):
            problems.append(f"header: key {key!r} is not a name (letters, digits and _)")
        elif not value or "\n" in value or "\r" in value:
            problems.append(f"header: {key} = {value!r}; expected a non-empty, one-line value")
        else:
            lines.append(f"# {key} = {value}")
    if problems:
        raise InputError("; ".join(problems))
    columns = [(name, unit, scale) for name, unit, scale in COLUMNS if name in arrays]
    names = [f"{name} [{unit}]" if unit else name for name, unit, _ in columns]
    cells = [list(map(repr, (arrays[name] * scale).tolist())) for name, _, scale in columns]
    target = Path(path)
    with atomic_open(target, "w", encoding="utf-8", newline="\n") as fh:
        fh.write("\n".join(lines) + "\n")
        fh.write(",".join(names) + "\n")
        for row in zip(*cells, strict=True):
            fh.write(",".join(row) + "\n")
    return target


def quantity_text(value: float, unit: str, scale: float) -> str:
    """``'10 um'`` for value 1e-5 with unit 'um' and scale 1e6 (12 significant digits)."""
    if not math.isfinite(value):
        raise InputError(f"header value {value!r} is not finite")
    return f"{value * scale:.12g} {unit}".rstrip()
