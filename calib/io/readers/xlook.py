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

Slots whose name starts with ``no_val`` are unused and hold no data. A channel's number
is its slot + 1, as xlook numbers its columns (``reed()`` in xlook's filtersm.c reads slot
s into column s + 1), so a channel after an unused slot keeps xlook's number: in
``calib inspect``, ``--columns disp=#N``, messages and reduction recipes alike. Nothing says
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

import numpy as np

from calib.errors import DataError
from calib.io.columns import ColumnRef
from calib.io.datasets import DataSet, HeaderValue
from calib.io.raw import RawChannel, RawTable, parse_row_selection, select_rows
from calib.io.readers import Reader

HEADER_BYTES = 36
SLOT_BYTES = 84
SLOT_COUNTS = (16, 32)
#: channel units that mean a friction coefficient
#: printable Latin-1: names and units are decoded as Latin-1 at worst (a 'µ', a '°')
_PRINTABLE = re.compile(rb"[\x20-\x7e\xa0-\xff]*")


@dataclass(frozen=True)
class XlookChannel:
    """One used channel slot of an xlook file."""

    slot: int  # 0-based slot
    number: int  # xlook's column number: slot + 1 (an unused slot keeps its number)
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
        channels.append(XlookChannel(s, s + 1, name, units, gain, comment, nelem))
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

    def read_raw(self, path: str, data: bytes, *, encoding: str | None = None) -> RawTable:
        slots, (title, nrec, nchan, swp, dtime, channels) = _layout(path, data)
        warnings: list[str] = []
        if len(channels) != nchan:
            warnings.append(
                f"the header says {nchan} channels in use, {len(channels)} slots have names"
            )
        offset = HEADER_BYTES + SLOT_BYTES * slots
        n = max((c.nelem for c in channels), default=0)
        raw_channels = []
        for c in channels:
            x = np.full(n, np.nan)
            x[: c.nelem] = np.frombuffer(data, dtype=">f4", count=c.nelem, offset=offset)
            offset += 4 * c.nelem
            if c.nelem < n:
                warnings.append(
                    f"channel {c.number} '{c.name}' holds {c.nelem} values, others {n}: "
                    "padded with NaN"
                )
            x.setflags(write=False)
            note = f"gain {c.gain:g} in the file, not applied" + (
                f"; {c.comment}" if c.comment else ""
            )
            raw_channels.append(
                RawChannel(
                    c.number, c.name, c.units, x, None, note, c.nelem if c.nelem < n else None
                )
            )
        if n != nrec:
            warnings.append(f"the header says nrec = {nrec}, the channels hold {n} records")
        rows = np.arange(1, n + 1)
        rows.setflags(write=False)
        return RawTable(
            source=path,
            sha256=hashlib.sha256(data).hexdigest(),
            format=f"{self.name} ({slots} slots)",
            channels=tuple(raw_channels),
            rows=rows,
            row_unit="record",
            header={"title": title, "nrec": str(nrec), "swp": str(swp), "dtime": f"{dtime:g}"},
            comments=tuple(
                f"channel {c.number} '{c.name}' [{c.units}] gain {c.gain:g}"
                + (f": {c.comment}" if c.comment else "")
                for c in channels
            ),
            warnings=tuple(warnings),
        )

    def read(
        self,
        path: str,
        data: bytes,
        *,
        columns: dict[str, ColumnRef] | None = None,
        encoding: str | None = None,
        rows=None,
    ) -> DataSet:
        from calib.io.records import record_from_raw

        table = self.read_raw(path, data)
        if isinstance(rows, str):
            rows = parse_row_selection(rows)
        table = select_rows(table, rows, path=path)
        header = {
            key: HeaderValue(key, value, value, None, None, 0)
            for key, value in table.header.items()
        }
        return record_from_raw(table, columns=columns, header=header)


def _extra_slots_named(data: bytes) -> bool:
    """Whether slots 17 to 32 hold channel headers (a name, ``no_val`` when unused, and a
    plausible nelem): then the file has 32 slots, whatever its size says."""
    if len(data) < HEADER_BYTES + SLOT_BYTES * 32:
        return False
    for s in range(16, 32):
        off = HEADER_BYTES + SLOT_BYTES * s
        name = data[off : off + 13]
        if not (name[:1].strip(b"\0 ") and _plausible_text(name)):
            return False
        if not _plausible_text(data[off + 13 : off + 26]):
            return False
        (nelem,) = struct.unpack(">i", data[off + 80 : off + 84])
        if not -(2**30) < nelem <= len(data) // 4:
            return False
    return True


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
        Not an xlook header, a negative nelem (naming its channel), or no layout
        matches the size (saying which layout the headers show and by how many bytes).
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
    if match:
        slots = 32 if 32 in match and _extra_slots_named(data) else match[0]
    else:
        slots = 32 if 32 in layouts and _extra_slots_named(data) else 16
    parsed, expected = layouts[slots]
    negative = [c for c in parsed[5] if c.nelem < 0]
    if negative:
        raise DataError(
            path,
            [
                f"channel {c.number} '{c.name}' (slot {c.slot + 1} of {slots}): nelem = "
                f"{c.nelem} < 0: the channel header is damaged"
                for c in negative
            ],
        )
    if not match:
        raise DataError(path, [_no_layout_message(size, slots, parsed, expected)])
    return slots, parsed


def _no_layout_message(size: int, slots: int, parsed, expected: int) -> str:
    """Why a file of ``size`` bytes does not fit the ``slots`` layout its headers show."""
    channels = parsed[5]
    counts = sorted({c.nelem for c in channels})
    each = (
        f"{counts[0]} values each"
        if len(counts) == 1
        else ("values " + ", ".join(f"{c.nelem} ('{c.name}')" for c in channels))
    )
    details = (
        f"its headers show the {slots}-slot layout: {len(channels)} channels of {each}, "
        f"{sum(c.nelem for c in channels)} values in all, need {expected} bytes"
    )
    why = (
        f"{expected - size} bytes short: a truncated file?"
        if size < expected
        else f"with {size - expected} bytes too many: a damaged file, or not xlook"
    )
    return f"xlook file of {size} bytes: {details}; the file is {why}"
