"""A user's mapping of file columns to calib's fields: ``t=Time,disp=LVDT[mm]``.

For files whose column names calib does not recognise (or recognises wrongly), a
mapping says which column holds which field and, optionally, in which unit. The
unit may start with a scale, for raw channels: ``disp=ch2[0.25 um]`` reads each
count of ``ch2`` as 0.25 um. A column may also be named by its 1-based position,
``disp=#2``. ``calib inspect``, ``calib extract`` and ``calib fit`` take it as
``--columns``; :func:`calib.io.load_file` as ``columns=``.
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from dataclasses import dataclass

from calib.errors import InputError
from calib.io.formats import COLUMNS, MAPPING_KEYS, normalise_name, suggest

_VALUE_RE = re.compile(r"\s*(.*?)\s*(?:\[([^\[\]]*)\]|\(([^()]*)\))?\s*")
_POSITION_RE = re.compile(r"#\s*([0-9]+)")


@dataclass(frozen=True)
class ColumnRef:
    """One entry of a column mapping.

    Attributes
    ----------
    field : str
        The canonical field (a key of :data:`calib.io.formats.COLUMNS`).
    column : str
        The column's name as the user wrote it (``"#2"`` for a position).
    unit : str or None
        The unit to read the column in (overrides the file's), possibly with a leading
        scale (``"0.25 um"``); ``None`` keeps the file's unit.
    position : int or None
        1-based column position, when the column is given as ``#N``.
    key : str
        The field as the user wrote it (``"disp"``), for messages.
    """

    field: str
    column: str
    unit: str | None = None
    position: int | None = None
    key: str = ""

    @property
    def text(self) -> str:
        """The entry as the user wrote it on the command line."""
        unit = "" if self.unit is None else f"[{self.unit}]"
        return f"{self.key or self.field}={self.column}{unit}"

    def matches(self, written: str, name: str, index: int) -> bool:
        """Whether column ``index`` (0-based), written ``written`` with name part ``name``,
        is the one this entry means."""
        if self.position is not None:
            return index + 1 == self.position
        wanted = self.column.strip().lower()
        return wanted in (written.strip().lower(), name.strip().lower())


def mapping_key(key: str) -> str | None:
    """The canonical field a mapping key means (``disp`` -> ``load_point_displacement``)."""
    key = key.strip()
    if key in COLUMNS:
        return key
    lowered = {name.lower(): name for name in COLUMNS}
    if key.lower() in lowered:
        return lowered[key.lower()]
    return MAPPING_KEYS.get(normalise_name(key))


def parse_column_mapping(
    spec: str | Mapping[str, str] | None, *, name: str = "--columns"
) -> dict[str, ColumnRef]:
    """Read a column mapping.

    Parameters
    ----------
    spec : str or mapping or None
        ``"t=Time,disp=Displ[um],mu=Friction"`` or ``{"t": "Time", "disp": "Displ[um]"}``.
        Keys are calib's field names (``t``, ``load_point_displacement``, ``mu``, ``Vc``,
        ``Vc_err``...) or the short ones ``disp``, ``vel``, ``tau``, ``sigma_n``,
        ``thickness``.
    name : str
        What the mapping is called in messages.

    Returns
    -------
    dict
        Canonical field -> :class:`ColumnRef` (empty for ``None`` or ``""``).

    Raises
    ------
    InputError
        Listing every entry that cannot be read, with the expected form.
    """
    if spec is None:
        return {}
    if isinstance(spec, Mapping):
        items = [(str(k), str(v), f"{k}={v}") for k, v in spec.items()]
    else:
        items = []
        for part in str(spec).split(","):
            if not part.strip():
                continue
            key, eq, value = part.partition("=")
            items.append((key, value if eq else "", part.strip()))
    out: dict[str, ColumnRef] = {}
    problems = []
    known = sorted(set(COLUMNS) | set(MAPPING_KEYS))
    for key, value, text in items:
        field = mapping_key(key)
        if field is None:
            hint = suggest(key, known)
            problems.append(
                f"{text!r}: unknown field {key.strip()!r}"
                + (f" (did you mean {hint}?)" if hint else "")
                + "; fields: t, disp, vel, mu, tau, sigma_n, thickness, or a column of "
                "calib's tables (k, Vc, Vc_err, stop_time, spike, F, V...)"
            )
            continue
        m = _VALUE_RE.fullmatch(value)
        column = m.group(1) if m else ""
        unit = None
        if m and (m.group(2) is not None or m.group(3) is not None):
            unit = (m.group(2) if m.group(2) is not None else m.group(3)).strip()
        if not column:
            problems.append(
                f"{text!r}: no column given (expected {key.strip()}=NAME or NAME[unit])"
            )
            continue
        if field in out:
            problems.append(f"{text!r}: field {field!r} is mapped twice")
            continue
        pos = _POSITION_RE.fullmatch(column)
        out[field] = ColumnRef(
            field, column, unit, int(pos.group(1)) if pos else None, key=key.strip()
        )
        if pos and int(pos.group(1)) < 1:
            problems.append(f"{text!r}: column positions start at #1")
    if problems:
        raise InputError(
            f"{name}: "
            + "; ".join(problems)
            + " (expected e.g. 't=Time,disp=Displ[um],mu=Friction')"
        )
    return out
