"""What is unusual in a raw table (:class:`calib.io.raw.RawTable`), channel by channel.

``calib inspect`` shows every readable file with these notes: constant channels (a
sample period?), channels in instrument units or without a unit, a normal stress
<= 0, time that repeats or steps back, changes of the sampling interval, and single-
row jumps that persist (transducer resets). Each rule is stated where it is applied;
every note names its channel and rows.
"""

from __future__ import annotations

import numpy as np

from calib.io.formats import resolve_column
from calib.io.raw import RawChannel, RawTable, ranges_text

#: units that mean a raw instrument reading (counts of an ADC, volts)
INSTRUMENT_UNITS = frozenset(
    {"bits", "bit", "counts", "count", "cnt", "cnts", "adc", "v", "volt", "volts", "mv", "dn"}
)
#: a jump is a one-row change this many times the typical change on either side of it
JUMP_FACTOR = 20.0
#: rows either side whose mean absolute change is "the typical change" there
JUMP_WINDOW = 25
#: a sampling interval holds for at least this many rows to count as a sampling rate
MIN_RATE_RUN = 20
#: sampling intervals within this factor are one rate
RATE_TOLERANCE = 1.25


def _field(c: RawChannel) -> str | None:
    return resolve_column(c.name) if c.name else None


def _is_time(c: RawChannel, table: RawTable) -> bool:
    return _field(c) == "t" or (c.number == 1 and c.unit.lower() in ("", "s", "sec", "ms"))


def channel_summary(c: RawChannel) -> dict:
    """Name, unit, rows, NaN cells, min, max, first, last, constant, monotonic."""
    x = c.values
    finite = x[np.isfinite(x)]
    out = {
        "number": c.number,
        "name": c.name,
        "unit": c.unit,
        "numeric": c.is_numeric,
        "n": int(x.size),
        "n_not_numbers": int(x.size - finite.size),
        "min": None,
        "max": None,
        "first": None,
        "last": None,
        "constant": False,
        "monotonic": None,
        "field": _field(c),
    }
    if finite.size:
        out.update(
            min=float(finite.min()),
            max=float(finite.max()),
            first=float(finite[0]),
            last=float(finite[-1]),
            constant=bool(finite.min() == finite.max()),
        )
        d = np.diff(finite)
        if d.size:
            if (d > 0).all():
                out["monotonic"] = "increasing"
            elif (d >= 0).all():
                out["monotonic"] = "nondecreasing"
            elif (d < 0).all():
                out["monotonic"] = "decreasing"
            elif (d <= 0).all():
                out["monotonic"] = "nonincreasing"
    if c.note:
        out["note"] = c.note
    return out


def _rows(table: RawTable, index: np.ndarray) -> str:
    """Rows (0-based ``index``) as ranges of data rows, with their lines in a text file."""
    if table.row_unit == "record":
        return f"records {ranges_text(table.rows[index])}"
    return f"rows {ranges_text(index + 1)} (lines {ranges_text(table.rows[index])})"


def _period_note(c: RawChannel, table: RawTable, x: np.ndarray) -> str | None:
    """A first or time channel that is constant, or takes a few positive values: a sample
    period (xlook records it in 1e-4 s), whose running sum would be the time."""
    values, first_index = np.unique(x, return_index=True)
    if not (_is_time(c, table) or c.number == 1) or values.size > 8 or values.min() <= 0:
        return None
    if values.size == 1:
        return (
            f"channel {c.number} '{c.name}' is constant ({values[0]:g}): a sample period in "
            "1e-4 s? time would be its running sum"
        )
    if x.size < 10 * values.size:
        return None
    order = np.argsort(first_index)
    listing = ", ".join(f"{values[i]:g} from row {first_index[i] + 1}" for i in order)
    return (
        f"channel {c.number} '{c.name}' takes only {values.size} values ({listing}): a sample "
        "period (in 1e-4 s?) that changes? time would be its running sum"
    )


#: per field: the mapping key and an example unit of one count, for messages
_EXAMPLES = {
    "t": ("t", "1e-4 s"),
    "load_point_displacement": ("disp", "0.25 um"),
    "load_point_velocity": ("vel", "0.1 um/s"),
    "shear_stress": ("tau", "0.01 MPa"),
    "normal_stress": ("sigma_n", "0.01 MPa"),
    "mu": ("mu", "1e-4"),
    "layer_thickness": ("thickness", "1 um"),
}


def _unit_note(c: RawChannel) -> str | None:
    unit = c.unit.strip().lower()
    key, example = _EXAMPLES.get(_field(c) or "", ("FIELD", "0.25 um"))
    if unit in INSTRUMENT_UNITS:
        return (
            f"channel {c.number} '{c.name}' is in {c.unit} (instrument units): calib needs its "
            f"scale, e.g. --columns '{key}={c.name}[{example}]' if one {c.unit} is {example}, "
            "or a reduction recipe"
        )
    if not unit and _field(c) != "mu":
        return (
            f"channel {c.number} '{c.name}' has no unit: calib needs one to use it (a unit in "
            f"--columns, e.g. '{key}={c.name}[{example}]', or a reduction recipe)"
        )
    return None


def _time_notes(c: RawChannel, table: RawTable, x: np.ndarray) -> list[str]:
    """Repeated times, steps back, and changes of the sampling interval."""
    notes = []
    d = np.diff(x)
    for mask, what in ((d == 0, "repeats the time of the row before"), (d < 0, "steps back")):
        index = np.flatnonzero(mask) + 1
        if index.size and index.size < x.size - 1:
            notes.append(
                f"channel {c.number} '{c.name}': {index.size} row(s) where time {what}: "
                f"{_rows(table, index)}; a friction record leaves them out"
            )
    positive = d > 0
    if positive.sum() < MIN_RATE_RUN:
        return notes
    level = np.full(d.size, np.nan)
    level[positive] = np.round(np.log(d[positive]) / np.log(RATE_TOLERANCE))
    change = np.flatnonzero(np.diff(level) != 0) + 1
    starts = np.concatenate([[0], change])
    ends = np.concatenate([change, [d.size]])
    runs = [
        (s, e)
        for s, e in zip(starts, ends, strict=True)
        if e - s >= MIN_RATE_RUN and np.isfinite(level[s])
    ]
    merged: list[list[int]] = []
    for s, e in runs:
        if merged and level[merged[-1][0]] == level[s]:
            merged[-1][1] = e
        else:
            merged.append([s, e])
    if len(merged) > 1:
        parts = [f"{np.median(d[s:e]):.3g} s from row {s + 1}" for s, e in merged[:8]]
        more = f", and {len(merged) - 8} more" if len(merged) > 8 else ""
        notes.append(
            f"channel {c.number} '{c.name}': the sampling interval changes {len(merged) - 1} "
            f"time(s): {', '.join(parts)}{more}"
        )
    return notes


def jumps(x: np.ndarray) -> np.ndarray:
    """Rows (0-based, the row after the change) where ``x`` jumps: a one-row change
    :data:`JUMP_FACTOR` times the mean absolute change of the :data:`JUMP_WINDOW` rows
    before it and of those after it (a mean, not a median: quantised counts change by
    one count now and then) (a change of rate, such as a velocity step, is not a jump), not
    undone at the next row (a spike is not a reset)."""
    import pandas as pd

    if x.size < 2 * JUMP_WINDOW or not np.isfinite(x).all():
        return np.empty(0, dtype=np.int64)
    d = np.diff(x)
    size = np.abs(d)
    series = pd.Series(size)
    before = series.shift(1).rolling(JUMP_WINDOW, min_periods=5).mean().to_numpy()
    after = series[::-1].shift(1).rolling(JUMP_WINDOW, min_periods=5).mean().to_numpy()[::-1]
    typical = np.fmax(before, after)  # NaN at one end: the other side decides
    big = size > JUMP_FACTOR * typical
    undone = np.zeros(d.size, dtype=bool)
    undone[:-1] = np.abs(d[:-1] + d[1:]) < 0.5 * size[:-1]
    return np.flatnonzero(big & ~undone & (size > 0)) + 1


def channel_notes(c: RawChannel, table: RawTable) -> list[str]:
    """What is unusual in one channel (see the module's documentation)."""
    if not c.is_numeric:
        return [f"channel {c.number} '{c.name}' holds text, not numbers"]
    x = c.values
    finite = np.isfinite(x)
    notes = []
    if not finite.all():
        notes.append(
            f"channel {c.number} '{c.name}': {int((~finite).sum())} cell(s) are not numbers: "
            f"{_rows(table, np.flatnonzero(~finite))}"
        )
    if not finite.any():
        return notes
    period = _period_note(c, table, x[finite])
    notes += [n for n in (period, None if period else _unit_note(c)) if n]
    field = _field(c)
    if not period and _is_time(c, table) and x[finite].min() != x[finite].max() and finite.all():
        notes += _time_notes(c, table, x)
    if field == "normal_stress":
        bad = np.flatnonzero(finite & ~(x > 0))
        if bad.size:
            notes.append(
                f"channel {c.number} '{c.name}' is <= 0 on {bad.size} row(s): "
                f"{_rows(table, bad)} (before the load is on, after unloading?); a friction "
                "record leaves them out"
            )
    if field != "t" and finite.all():
        at = jumps(x)
        if at.size:
            notes.append(
                f"channel {c.number} '{c.name}' jumps at {at.size} row(s) ({_rows(table, at)}, "
                f"by {', '.join(f'{x[i] - x[i - 1]:.4g}' for i in at[:4])}"
                f"{'...' if at.size > 4 else ''} {c.unit}".rstrip()
                + "): transducer resets? (a reduction recipe's offset removes them)"
            )
    return notes


def survey(table: RawTable) -> tuple[list[dict], list[str]]:
    """``(channels, notes)``: :func:`channel_summary` of every channel and what is
    unusual in the table (:func:`channel_notes`)."""
    channels = [channel_summary(c) for c in table.channels]
    notes = [note for c in table.channels for note in channel_notes(c, table)]
    return channels, notes
