"""xlook binary files (Penn State rock and sediment mechanics lab).

Layout (all big-endian; as read from public xlook files):

=========  ==============  ====================================================
offset     size            what
=========  ==============  ====================================================
0          20 bytes        title, NUL-padded
20         int32           nrec: records (rows)
24         int32           nchan: channels in use
28         int32           swp (informational)
32         float32         dtime (informational)
36         16 or 32 x 84   channel headers: name (13 bytes), units (13), gain
                           (float32), comment (50), nelem (int32)
after      float32         the data, channel by channel (nelem values each)
=========  ==============  ====================================================

Slots whose name starts with ``no_val`` are unused and hold no data. Nothing says
whether there are 16 or 32 slots: the count is the one for which
36 + 84 slots + 4 sum(nelem of the used channels) is the file size.

Channels named as calib knows them (``time``, ``lp_disp``, ``shr_stress``,
``nor_stress``, ``mu``, ...) in units calib can convert (``s``, ``um`` or ``mic``,
``MPa``, a dimensionless ``.``) become the fields of a friction record directly.
Raw channels (ADC counts, volts) need a ``columns=`` mapping with their scale,
e.g. ``disp=lvdt[0.25 um]`` (one count is 0.25 um); the gain in the file is shown
but never applied, since what it means is the lab's own convention.
"""

from __future__ import annotations

import hashlib
import os
import re
import struct
from dataclasses import dataclass
from types import MappingProxyType

import numpy as np

from calib.errors import DataError, InputError
from calib.io.columns import ColumnRef
from calib.io.datasets import ColumnSource, DataSet, HeaderValue
from calib.io.formats import COLUMNS, RECORD_FIELDS, resolve_column
from calib.io.readers import Reader
from calib.units import SI_UNITS, scaled_unit_factor, unit_factor

HEADER_BYTES = 36
SLOT_BYTES = 84
SLOT_COUNTS = (16, 32)
#: channel units that mean a friction coefficient
_MU_UNITS = frozenset({"", ".", "-", "mu", "none", "fric", "friction", "1"})
_PRINTABLE = re.compile(rb"[\x20-\x7e]*")


@dataclass(frozen=True)
class XlookChannel:
    """One used channel slot of an xlook file."""

    slot: int  # 0-based slot
    number: int  # 1-based among the used channels
    name: str
    units: str
    gain: float
    comment: str
    nelem: int


def _text(raw: bytes) -> str:
    return raw.split(b"\x00", 1)[0].decode("latin-1").strip()


def _plausible_text(raw: bytes) -> bool:
    """NUL-padded printable text, as xlook writes names and titles."""
    head = raw.split(b"\x00", 1)[0]
    return _PRINTABLE.fullmatch(head) is not None


def parse_header(head: bytes, slots: int):
    """(title, nrec, nchan, swp, dtime, channels) for a given slot count, or None if the
    bytes cannot hold that many slot headers."""
    need = HEADER_BYTES + SLOT_BYTES * slots
    if len(head) < need:
        return None
    title = _text(head[:20])
    nrec, nchan, swp = struct.unpack(">iii", head[20:32])
    (dtime,) = struct.unpack(">f", head[32:36])
    channels = []
    for s in range(slots):
        off = HEADER_BYTES + SLOT_BYTES * s
        name = _text(head[off : off + 13])
        units = _text(head[off + 13 : off + 26])
        (gain,) = struct.unpack(">f", head[off + 26 : off + 30])
        comment = _text(head[off + 30 : off + 80])
        (nelem,) = struct.unpack(">i", head[off + 80 : off + 84])
        if name.lower().startswith("no_val") or not name:
            continue
        channels.append(XlookChannel(s, len(channels) + 1, name, units, gain, comment, nelem))
    return title, nrec, nchan, swp, dtime, channels


def expected_size(slots: int, channels) -> int:
    return HEADER_BYTES + SLOT_BYTES * slots + 4 * sum(max(c.nelem, 0) for c in channels)


def _looks_like_xlook(head: bytes) -> bool:
    if len(head) < HEADER_BYTES + SLOT_BYTES * SLOT_COUNTS[0]:
        return False
    if not _plausible_text(head[:20]):
        return False
    nrec, nchan, _swp = struct.unpack(">iii", head[20:32])
    if not (0 <= nrec < 2**31 and 0 < nchan <= 32):
        return False
    for s in range(min(nchan, SLOT_COUNTS[0])):
        off = HEADER_BYTES + SLOT_BYTES * s
        if not (
            _plausible_text(head[off : off + 13]) and _plausible_text(head[off + 13 : off + 26])
        ):
            return False
    return True


class XlookReader(Reader):
    """xlook binary files (16- and 32-slot layouts)."""

    name = "xlook"
    title = "xlook binary (Penn State rock mechanics lab; big-endian, 16 or 32 channel slots)"

    def sniff(self, path: str, head: bytes) -> float:
        if not _looks_like_xlook(head):
            return 0.0
        try:
            size = os.path.getsize(path)
        except OSError:
            return 0.0
        for slots in SLOT_COUNTS:
            parsed = parse_header(head, slots)
            if parsed and expected_size(slots, parsed[5]) == size:
                return 1.0
        # an xlook header with the wrong size: this reader explains what is wrong
        return 0.5

    def read(
        self, path: str, data: bytes, *, columns: dict[str, ColumnRef] | None = None
    ) -> DataSet:
        from calib.io.records import build_friction_record

        slots, (title, nrec, nchan, swp, dtime, channels) = _layout(path, data)
        warnings: list[str] = []
        problems: list[str] = []
        if len(channels) != nchan:
            warnings.append(
                f"the header says {nchan} channels in use, {len(channels)} slots have names"
            )
        values = _channel_data(data, channels, HEADER_BYTES + SLOT_BYTES * slots, problems)
        mapping = dict(columns or {})
        used, how = _assign_fields(channels, mapping, problems, warnings)
        arrays, sources, lengths = _si_arrays(used, how, mapping, values, problems)
        _check_records(arrays, used, lengths, nrec, problems, warnings)
        if problems:
            raise DataError(path, problems)
        header = {
            "title": HeaderValue("title", title, title, None, None, 0),
            "nrec": HeaderValue("nrec", str(nrec), str(nrec), None, None, 0),
            "swp": HeaderValue("swp", str(swp), str(swp), None, None, 0),
            "dtime": HeaderValue("dtime", f"{dtime:g}", f"{dtime:g}", None, None, 0),
        }
        comments = tuple(
            f"channel {c.number} '{c.name}' [{c.units}] gain {c.gain:g}"
            + (f": {c.comment}" if c.comment else "")
            for c in channels
        )
        n = next(iter(lengths.values()), 0)
        info_fields = dict(
            path=path,
            sha256=hashlib.sha256(data).hexdigest(),
            kind="friction_record",
            n_rows=n,
            header=MappingProxyType(header),
            comments=comments,
            columns=MappingProxyType({f: s.unit for f, s in sources.items()}),
            column_names=tuple(c.name for c in channels),
            delimiter="",
            format=f"{self.name} ({slots} slots)",
        )
        listing = ", ".join(f"{c.number} '{c.name}' [{c.units}]" for c in channels)
        return build_friction_record(
            info_fields,
            arrays,
            header,
            sources,
            warnings,
            where=f"xlook channels ({listing})",
            path=path,
        )


def _layout(path: str, data: bytes):
    """The slot count whose layout matches the file size, and the header parsed with it.

    Returns
    -------
    slots : int
        16 or 32.
    parsed : tuple
        ``(title, nrec, nchan, swp, dtime, channels)`` as from :func:`parse_header`.

    Raises
    ------
    DataError
        Not an xlook header, or no layout matches the size (saying which is
        closest and by how many bytes).
    """
    size = len(data)
    if not _looks_like_xlook(data):
        raise DataError(
            path,
            [
                f"not an xlook file: {size} bytes, without a plausible 36-byte header "
                "(20-byte title, int32 nrec, nchan in 1..32, swp, float32 dtime) and "
                "16 channel headers"
            ],
        )
    layouts = {}
    for slots in SLOT_COUNTS:
        parsed = parse_header(data, slots)
        if parsed is not None:
            layouts[slots] = (parsed, expected_size(slots, parsed[5]))
    match = [s for s, (_, exp) in layouts.items() if exp == size]
    if not match:
        raise DataError(path, [_no_layout_message(size, layouts)])
    slots = match[0]
    return slots, layouts[slots][0]


def _no_layout_message(size: int, layouts: dict) -> str:
    """Why a file of ``size`` bytes fits none of ``layouts`` (slots -> (parsed, expected size))."""
    plausible = {
        s: v
        for s, v in layouts.items()
        if all(
            0 <= c.nelem <= size // 4 and _plausible_text(c.name.encode("latin-1")) for c in v[0][5]
        )
    } or layouts
    details = "; ".join(
        f"{s} slots: {len(p[5])} channels of {sum(c.nelem for c in p[5])} values need {exp} bytes"
        if s in plausible
        else f"{s} slots: the channel headers do not parse"
        for s, (p, exp) in layouts.items()
    )
    near, (_, exp) = min(plausible.items(), key=lambda kv: abs(kv[1][1] - size))
    why = (
        f"closest is the {near}-slot layout, {exp - size} bytes short: a truncated file?"
        if size < exp
        else f"closest is the {near}-slot layout, with {size - exp} bytes too many: a "
        "damaged file, or not xlook"
    )
    return f"xlook file of {size} bytes matches neither layout ({details}); {why}"


def _channel_data(data: bytes, channels, offset: int, problems: list[str]) -> dict:
    """Channel number -> (float64 values, byte offset), reading the channels in file order.

    A channel with a negative ``nelem`` is reported in ``problems`` and skipped.
    """
    values = {}
    for c in channels:
        if c.nelem < 0:
            problems.append(f"channel {c.number} '{c.name}': nelem = {c.nelem} < 0")
            continue
        raw = np.frombuffer(data, dtype=">f4", count=c.nelem, offset=offset)
        values[c.number] = (raw.astype(np.float64), offset)
        offset += 4 * c.nelem
    return values


def _assign_fields(channels, mapping: dict, problems: list[str], warnings: list[str]):
    """Which channel gives which record field: the mapping first, then channels by name.

    Returns
    -------
    used : dict
        Field -> :class:`XlookChannel`.
    how : dict
        Field -> ``"mapped"`` or ``"column"``.
    """
    used: dict[str, XlookChannel] = {}
    how: dict[str, str] = {}
    for field, ref in mapping.items():
        hit = [
            c
            for c in channels
            if (ref.position == c.number)
            or (ref.position is None and ref.column.strip().lower() == c.name.lower())
        ]
        if not hit:
            problems.append(
                f"the column mapping {ref.text!r} names no channel of this file (channels: "
                + ", ".join(f"{c.number} '{c.name}' [{c.units}]" for c in channels)
                + ")"
            )
            continue
        used[field], how[field] = hit[0], "mapped"
    for c in channels:
        if c in used.values():
            continue
        field = resolve_column(c.name)
        if field is None or field not in RECORD_FIELDS or field in used:
            warnings.append(
                f"channel {c.number} '{c.name}' [{c.units}] is not a field calib knows; "
                "ignored (map it with --columns FIELD=NAME[unit] if it is one)"
            )
            continue
        used[field], how[field] = c, "column"
    return used, how


def _si_arrays(used: dict, how: dict, mapping: dict, values: dict, problems: list[str]):
    """Each used channel's values in SI, with where it came from.

    Returns
    -------
    arrays : dict
        Field -> read-only SI array.
    sources : dict
        Field -> :class:`ColumnSource`.
    lengths : dict
        Field -> number of records.
    """
    from calib.io.readers.text import readonly

    arrays: dict[str, np.ndarray] = {}
    sources: dict[str, ColumnSource] = {}
    lengths = {}
    for field, c in used.items():
        ref = mapping.get(field)
        unit = ref.unit if ref is not None and ref.unit is not None else c.units
        conversion = _si_conversion(field, c, ref, unit, problems)
        if conversion is None or c.number not in values:
            continue
        scale, offset_si = conversion
        x, start = values[c.number]
        bad = np.flatnonzero(~np.isfinite(x))
        if bad.size:
            i = int(bad[0])
            problems.append(
                f"channel {c.number} '{c.name}', record {i + 1} (byte {start + 4 * i}): "
                f"not a finite number ({bad.size} such value(s) in the channel)"
            )
            continue
        arrays[field] = readonly(x * scale + offset_si)
        lengths[field] = x.size
        sources[field] = ColumnSource(
            field,
            c.name,
            c.number,
            unit,
            False,
            how[field],
            f"gain {c.gain:g} in the file, not applied"
            + (f"; by the column mapping {ref.text!r}" if ref is not None else ""),
        )
    return arrays, sources, lengths


def _si_conversion(field: str, c: XlookChannel, ref, unit: str, problems: list[str]):
    """``(scale, offset)`` from ``unit`` to SI for ``field``, or None (reported) if impossible.

    A friction coefficient in a dimensionless-looking unit is taken as is; a
    unit given in a column mapping may carry a scale (``[0.25 um]``).
    """
    quantity = COLUMNS[field].quantity
    try:
        if field == "mu" and unit.strip().lower() in _MU_UNITS:
            return 1.0, 0.0
        if ref is not None and ref.unit is not None:
            return scaled_unit_factor(unit, quantity)
        return unit_factor(unit, quantity)
    except InputError as exc:
        short = {"load_point_displacement": "disp", "shear_stress": "tau"}.get(field, field)
        typical = {"length": "um", "pressure": "MPa", "time": "s", "velocity": "um/s"}
        example = f"0.1 {typical.get(quantity, SI_UNITS[quantity])}".strip()
        problems.append(
            f"channel {c.number} '{c.name}' is in {c.units!r}, which calib cannot "
            f"read as {field} ({exc}); channels in um, MPa, s or a dimensionless mu "
            f"map directly, others need their scale in a column mapping: one "
            f"{c.units or 'count'} is how much? e.g. --columns "
            f"'{short}={c.name}[{example}]' if one {c.units or 'count'} is {example}"
        )
        return None


def _check_records(arrays, used, lengths, nrec, problems: list[str], warnings: list[str]):
    """The channels used hold equally many records (as the header says) and time increases."""
    if len(set(lengths.values())) > 1:
        problems.append(
            "the channels used hold different numbers of records: "
            + ", ".join(f"{f} {n}" for f, n in lengths.items())
        )
    elif lengths and next(iter(lengths.values())) != nrec:
        warnings.append(
            f"the header says nrec = {nrec}, the channels hold "
            f"{next(iter(lengths.values()))} records"
        )
    t = arrays.get("t")
    if t is not None and t.size > 1 and not problems:
        bad = np.flatnonzero(~(np.diff(t) > 0)) + 1
        if bad.size:
            i = int(bad[0])
            problems.append(
                f"channel '{used['t'].name}', record {i + 1}: time must increase, got "
                f"{t[i]:.6g} s after {t[i - 1]:.6g} s ({bad.size} such record(s))"
            )
