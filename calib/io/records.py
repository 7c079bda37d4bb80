"""Build a :class:`calib.io.FrictionRecord` from the columns a reader found.

Shared by every reader of friction records (delimited text, xlook binary): the
reader gives SI arrays by canonical field name and where each came from; this
module derives what the file does not give (the friction coefficient from shear
and normal stress, the displacement from a velocity or the velocity from a
displacement) and checks that a record is complete.

Rows a record cannot use are left out, each kind named in one warning with its rows
as ranges (:func:`usable_rows`); a file is refused only when too little is left, and
then the message names the fix (a reduction recipe, ``--columns``, ``--rows``).

:func:`record_from_raw` makes a record from a :class:`calib.io.raw.RawTable` (the
xlook reader does; so can a reduction recipe): channels by a ``--columns`` mapping,
then by their names, in units calib converts.
"""

from __future__ import annotations

from collections.abc import Mapping
from types import MappingProxyType

import numpy as np

from calib.errors import DataError
from calib.io.datasets import ColumnSource, FileInfo, FrictionRecord, HeaderValue
from calib.io.plausible import record_warnings

HOW_TO_MAP = (
    "name the columns as calib knows them (e.g. 'Time (s)', 'Displ (um)', 'Friction', "
    "'Normal_stress (MPa)') or map them with --columns, e.g. "
    "'t=Time,disp=LVDT[um],mu=Friction'"
)


def _readonly(x: np.ndarray) -> np.ndarray:
    x = np.ascontiguousarray(x, dtype=float)
    x.setflags(write=False)
    return x


def build_friction_record(
    info_fields: Mapping,
    arrays: Mapping[str, np.ndarray],
    header: Mapping[str, HeaderValue],
    sources: dict[str, ColumnSource],
    warnings: list[str],
    *,
    where: str,
    path: str,
    rows: np.ndarray | None = None,
    lines: np.ndarray | None = None,
    column_word: str = "column",
) -> FrictionRecord:
    """A checked friction record from SI arrays.

    Parameters
    ----------
    info_fields : mapping
        The :class:`FileInfo` fields except ``warnings`` and ``column_sources``.
    arrays : mapping
        Canonical field -> SI array (``t`` at least), all of one length.
    header : mapping
        The parsed header (``normal_stress``, ``layer_thickness`` may stand in for
        columns).
    sources : dict
        Field -> :class:`ColumnSource` for the fields in ``arrays``; completed here.
    warnings : list of str
        The reader's warnings; completed here.
    where : str
        Where the columns were named (``"line 1"``), for messages.
    path : str
    rows : ndarray of int, optional
        Each row's 1-based data-row (or record) number; ``1..n`` by default.
    lines : ndarray of int, optional
        Each row's line in a text file (None for a binary file: rows are records).
    column_word : str
        ``"column"`` or ``"channel"``, for messages.

    Rows that cannot be used (:func:`usable_rows`: normal stress or layer thickness
    <= 0, a duplicated time or one out of time order) are left out, with a warning
    naming them; the file is refused only when too little is left.

    Raises
    ------
    DataError
        When a required field is missing, naming what is needed and how to map it.
    """
    n_all = 0 if arrays.get("t") is None else arrays["t"].size
    if rows is None:
        rows = np.arange(1, n_all + 1)
    keep, left_out, problems, dropped = usable_rows(
        arrays, sources, rows, lines, column_word=column_word, where=where
    )
    if problems:
        raise DataError(path, problems)
    warnings = [*warnings, *left_out]
    arrays = {k: v for k, v in arrays.items() if k not in dropped}
    for field in dropped:
        sources.pop(field, None)
    if keep is not None:
        arrays = {k: v[keep] for k, v in arrays.items()}
        info_fields = {
            **info_fields,
            "n_rows": int(keep.sum()),
            "left_out": tuple(int(r) for r in rows[~keep]),
        }
    t = arrays.get("t")
    n = 0 if t is None else t.size
    disp = arrays.get("load_point_displacement")
    vel = arrays.get("load_point_velocity")
    problems = _missing_motion(t, disp, vel, where)
    normal = _column_or_header("normal_stress", "Pa", arrays, header, n, sources)
    thickness = _column_or_header("layer_thickness", "m", arrays, header, n, sources)
    shear = arrays.get("shear_stress")
    mu = _friction_coefficient(
        arrays.get("mu"), shear, normal, n, where, sources, problems, warnings
    )
    if t is not None and n < 2:
        problems.append(f"a friction record needs at least 2 samples, got {n}")
    if problems:
        raise DataError(path, problems)
    if disp is None:
        disp = _displacement_from_velocity(t, vel, sources)
    if vel is None:
        vel = _velocity_from_displacement(t, disp, n, sources)
    warnings.extend(record_warnings(t, vel, mu, sources))
    info = FileInfo(
        **info_fields,
        warnings=tuple(warnings),
        column_sources=MappingProxyType(dict(sources)),
    )
    bad_mu = np.flatnonzero(~np.isfinite(mu))
    if bad_mu.size:
        raise DataError(
            path,
            [
                f"mu = shear_stress / normal_stress is not finite at {bad_mu.size} sample(s) "
                f"(first: sample {int(bad_mu[0]) + 1})"
            ],
        )
    return FrictionRecord(
        info=info,
        t=_readonly(t),
        load_point_displacement=_readonly(disp),
        load_point_velocity=_readonly(vel),
        mu=_readonly(mu),
        normal_stress=None if normal is None else _readonly(normal),
        layer_thickness=None if thickness is None else _readonly(thickness),
        shear_stress=None if shear is None else _readonly(shear),
    )


def _missing_motion(t, disp, vel, where: str) -> list[str]:
    """Problems for a missing time column and a missing displacement-or-velocity column."""
    problems = []
    if t is None:
        problems.append(f"{where}: missing the time column (e.g. 'Time (s)'); {HOW_TO_MAP}")
    if disp is None and vel is None:
        problems.append(
            f"{where}: missing a load-point displacement or velocity column (e.g. 'Displ "
            f"(um)', 'lp_disp [um]' or 'Velocity (um/s)'); {HOW_TO_MAP}"
        )
    return problems


def _column_or_header(field: str, unit: str, arrays, header, n: int, sources: dict):
    """The column ``field``, else a constant from a numeric header line (noted in ``sources``).

    Parameters
    ----------
    unit : str
        SI unit of ``field``, as recorded in its :class:`ColumnSource`.

    Returns
    -------
    numpy.ndarray or None
        None when neither the columns nor the header give it.
    """
    values = arrays.get(field)
    if values is None and field in header and not header[field].is_text:
        hv = header[field]
        values = np.full(n, float(hv.value))
        sources[field] = ColumnSource(
            field, None, None, unit, False, "header", f"line {hv.line}: {hv.raw}"
        )
    return values


def _friction_coefficient(mu, shear, normal, n, where, sources, problems, warnings):
    """mu as given (warning if shear / normal disagrees), else shear / normal stress.

    Appends to ``problems`` when neither mu nor both stresses are there, and
    returns None then.
    """
    if mu is None:
        if shear is not None and normal is not None:
            with np.errstate(divide="ignore", invalid="ignore"):
                mu = shear / normal
            sources["mu"] = ColumnSource(
                "mu", None, None, "", False, "derived", "shear_stress / normal_stress"
            )
        elif shear is not None:
            problems.append(
                f"{where}: the friction coefficient needs the normal stress: a column "
                "(e.g. 'Nor_stress (MPa)') or a header line '# normal_stress = 30 MPa'"
            )
        else:
            problems.append(
                f"{where}: missing the friction coefficient: a column 'mu' (or 'Friction'), "
                f"or a shear stress (e.g. 'Shr_stress (MPa)') and a normal stress; {HOW_TO_MAP}"
            )
    elif shear is not None and normal is not None:
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio = shear / normal
        worst = float(np.nanmax(np.abs(ratio - mu))) if n else 0.0
        if worst > 1e-3 * max(float(np.nanmax(np.abs(mu))), 1e-12):
            warnings.append(
                f"mu and shear_stress / normal_stress differ by up to {worst:.3g}; using mu "
                "as given"
            )
    return mu


def _displacement_from_velocity(t, vel, sources: dict) -> np.ndarray:
    """Cumulative trapezoid integral of the load-point velocity, 0 at the first sample, m."""
    disp = np.concatenate([[0.0], np.cumsum(0.5 * (vel[1:] + vel[:-1]) * np.diff(t))])
    sources["load_point_displacement"] = ColumnSource(
        "load_point_displacement",
        None,
        None,
        "m",
        False,
        "derived",
        "cumulative trapezoid integral of load_point_velocity, 0 at the first sample",
    )
    return disp


def _velocity_from_displacement(t, disp, n: int, sources: dict) -> np.ndarray:
    """Load-point velocity, m/s: the slopes of a piecewise-linear fit of the displacement."""
    from calib.io.segments import detect_segments

    history = detect_segments(t, displacement=disp)
    vel = history.velocity_at(n)
    sources["load_point_velocity"] = ColumnSource(
        "load_point_velocity",
        None,
        None,
        "m/s",
        False,
        "derived",
        f"slope of the piecewise-linear fit of the displacement "
        f"({len(history.segments)} segment(s); calib.io.segments)",
    )
    return vel


#: a friction record is refused when more than this share of its rows is out of time
#: order: the column is then not a time (a sample period, a clock that restarts...)
MAX_TIME_DISORDER = 0.1

_REDUCE_HINT = (
    "reduce the file first (a reduction recipe: 'calib reduce' or --reduce), map the "
    "channels with --columns (e.g. 't=NAME[s]'), or choose the rows with --rows A:B"
)


def increasing_subsequence(t: np.ndarray) -> np.ndarray:
    """Boolean mask of a longest strictly increasing subsequence of ``t`` (NaN never kept):
    the fewest rows to leave out so that the rest increase."""
    from bisect import bisect_left

    n = t.size
    keep = np.zeros(n, dtype=bool)
    tails: list[float] = []  # smallest last value of an increasing run of each length
    tail_index: list[int] = []
    previous = np.full(n, -1, dtype=np.int64)
    for i, value in enumerate(t.tolist()):
        if value != value:  # NaN
            continue
        j = bisect_left(tails, value)
        if j < len(tails) and tails[j] == value:
            continue  # a repeat: keep the first of equal times
        if j > 0:
            previous[i] = tail_index[j - 1]
        if j == len(tails):
            tails.append(value)
            tail_index.append(i)
        else:
            tails[j], tail_index[j] = value, i
    i = tail_index[-1] if tail_index else -1
    while i >= 0:
        keep[i] = True
        i = int(previous[i])
    return keep


def _rows_text(index: np.ndarray, rows: np.ndarray, lines: np.ndarray | None) -> str:
    """``"rows 1-600 (lines 3-602)"`` or ``"records 1-600"`` for 0-based ``index``."""
    from calib.io.raw import ranges_text

    if lines is None:
        return f"record(s) {ranges_text(rows[index])}"
    return f"row(s) {ranges_text(rows[index])} (line(s) {ranges_text(lines[index])})"


def _label(field: str, sources: dict, column_word: str) -> str:
    s = sources.get(field)
    if s is None or s.position is None:
        return field
    return f"{column_word} {s.position} '{s.column}'"


def _time_disorder(t, keep, sources, rows, lines, column_word, where):
    """Rows out of time order (left out) and the problem when time is not a time."""
    label = _label("t", sources, column_word)
    finite = np.isfinite(t)
    base = keep & finite
    ok = np.diff(t[base]) > 0
    if ok.all():
        return keep, [], []
    order = np.zeros(t.size, dtype=bool)
    order[base] = increasing_subsequence(t[base])
    out = base & ~order
    kept = int(order.sum())
    n = int(base.sum())
    if kept < 2 or out.sum() > MAX_TIME_DISORDER * n:
        lo, hi = float(np.min(t[base])), float(np.max(t[base]))
        if lo == hi and lo > 0 and n >= 10:
            what = (
                f"is constant ({lo:g}): a sample period (in 1e-4 s, as xlook records it)? "
                "time would be its running sum"
            )
        elif lo == hi:
            what = f"is constant ({lo:g} s on all {n} rows)"
        else:
            what = f"increases on only {kept} of {n} rows: is it a time?"
        index = np.flatnonzero(base)
        first = int(index[1:][~ok][0])
        prev = int(index[:-1][~ok][0])
        at = f"line {lines[first]}" if lines is not None else f"record {rows[first]}"
        return (
            keep,
            [],
            [
                f"{where}: {label} {what}; time must increase (first at {at}: {t[first]:.6g} s "
                f"after {t[prev]:.6g} s). {_REDUCE_HINT}"
            ],
        )
    # a left-out row is a duplicate when it repeats the time of the kept row before it
    kept_index = np.flatnonzero(order)
    before = np.searchsorted(kept_index, np.flatnonzero(out)) - 1
    out_index = np.flatnonzero(out)
    dup_mask = (before >= 0) & (t[out_index] == t[kept_index[np.maximum(before, 0)]])
    warnings = []
    for mask, why in ((dup_mask, "a time stamp repeated"), (~dup_mask, "out of time order")):
        if mask.any():
            warnings.append(
                f"{label}: {int(mask.sum())} row(s) left out, {why}: "
                f"{_rows_text(out_index[mask], rows, lines)}"
            )
    return keep & ~out, warnings, []


def usable_rows(arrays, sources, rows, lines, *, column_word: str = "column", where: str = ""):
    """Which rows of a record can be used: ``(keep or None, warnings, problems, dropped)``.

    Left out, each kind named in one warning with its rows as ranges: rows without a
    reading (an empty or NaN cell), rows whose normal stress or layer thickness is <= 0
    (before the load is on, after unloading), then the fewest rows that make time
    strictly increase (a repeated time stamp, a row that steps back). A column that is
    <= 0 on every row is ``dropped`` (not used, with a warning) when the record does not
    need it: a layer thickness, or a normal stress beside a mu column. ``problems`` (the
    file is refused) when fewer than 2 rows are left, or when more than
    :data:`MAX_TIME_DISORDER` of the rows are out of time order (the column is then not
    a time), naming the fix.
    """
    t = arrays.get("t")
    if t is None or t.size == 0:
        return None, [], [], ()
    n = t.size
    keep = np.ones(n, dtype=bool)
    warnings: list[str] = []
    dropped = []
    for field, x in arrays.items():
        missing = np.flatnonzero(~np.isfinite(x))
        if missing.size and missing.size < n:
            keep[missing] = False
            warnings.append(
                f"{_label(field, sources, column_word)}: {missing.size} row(s) left out, "
                f"no reading (an empty or NaN cell): {_rows_text(missing, rows, lines)}"
            )
        elif missing.size:
            return (
                None,
                [],
                [
                    f"{where}: {_label(field, sources, column_word)}: no reading "
                    f"on any row (every cell empty or NaN)"
                ],
                (),
            )
    for field, why in (
        ("normal_stress", "normal stress <= 0 (before the load is on, or after unloading?)"),
        ("layer_thickness", "layer thickness <= 0"),
    ):
        x = arrays.get(field)
        if x is None:
            continue
        label = _label(field, sources, column_word)
        bad = np.flatnonzero(np.isfinite(x) & ~(x > 0))
        if bad.size == n and (field == "layer_thickness" or "mu" in arrays):
            dropped.append(field)
            warnings.append(f"{label}: {why} on every row ({n}); not used")
        elif bad.size == n:
            return None, [], [f"{where}: {label}: {why} on every row ({n}); {_REDUCE_HINT}"], ()
        elif bad.size:
            keep[bad] = False
            warnings.append(
                f"{label}: {bad.size} row(s) left out, {why}: {_rows_text(bad, rows, lines)}"
            )
    keep, more, problems = _time_disorder(t, keep, sources, rows, lines, column_word, where)
    if problems:
        return None, [], problems, ()
    warnings += more
    if keep.all():
        return None, warnings, [], tuple(dropped)
    if keep.sum() < 2:
        return (
            None,
            [],
            [
                f"{where}: only {int(keep.sum())} usable row(s) left ({'; '.join(warnings)}); "
                f"a friction record needs at least 2. {_REDUCE_HINT}"
            ],
            (),
        )
    return keep, warnings, [], tuple(dropped)


def mapping_is_complete(mapping) -> bool:
    """Whether a column mapping names every field a friction record needs (time, a
    displacement or velocity, mu or both stresses): then no other column is read."""
    fields = set(mapping or ())
    return (
        "t" in fields
        and bool(fields & {"load_point_displacement", "load_point_velocity"})
        and ("mu" in fields or {"shear_stress", "normal_stress"} <= fields)
    )


#: channel units that mean a friction coefficient
MU_UNITS = frozenset({"", ".", "-", "mu", "none", "fric", "friction", "1"})


def _assign_fields(channels, mapping: dict, problems: list[str], warnings: list[str]):
    """Which channel gives which record field: the mapping first, then channels by name
    (unless the mapping is complete, :func:`mapping_is_complete`).

    Returns ``(used, how)``: field -> :class:`calib.io.raw.RawChannel`, field ->
    ``"mapped"`` or ``"column"``.
    """
    from calib.io.formats import RECORD_FIELDS, resolve_column

    used, how = {}, {}
    listing = ", ".join(f"{c.number} '{c.name}' [{c.unit}]" for c in channels)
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
                f"{listing})"
            )
            continue
        used[field], how[field] = hit[0], "mapped"
    complete = mapping_is_complete(mapping)
    for c in channels:
        if any(c is u for u in used.values()):
            continue
        field = resolve_column(c.name)
        if complete:
            if field is not None:
                warnings.append(f"{c.label} not read: the column mapping names every field")
            continue
        if field is None or field not in RECORD_FIELDS or field in used:
            warnings.append(
                f"{c.label} is not a field calib knows; ignored (map it with --columns "
                "FIELD=NAME[unit] if it is one)"
            )
            continue
        used[field], how[field] = c, "column"
    return used, how


def _si_conversion(field: str, c, ref, unit: str, problems: list[str]):
    """``(scale, offset)`` from ``unit`` to SI for ``field``, or None (reported) if impossible.

    A friction coefficient in a dimensionless-looking unit is taken as is; a unit given
    in a column mapping may carry a scale (``[0.25 um]``).
    """
    from calib.errors import InputError
    from calib.io.formats import COLUMNS
    from calib.units import SI_UNITS, scaled_unit_factor, unit_factor

    quantity = COLUMNS[field].quantity
    try:
        if field == "mu" and unit.strip().lower() in MU_UNITS:
            return 1.0, 0.0
        if ref is not None and ref.unit is not None:
            return scaled_unit_factor(unit, quantity)
        return unit_factor(unit, quantity)
    except InputError as exc:
        short = {"load_point_displacement": "disp", "shear_stress": "tau"}.get(field, field)
        typical = {"length": "um", "pressure": "MPa", "time": "s", "velocity": "um/s"}
        example = f"0.1 {typical.get(quantity, SI_UNITS[quantity])}".strip()
        problems.append(
            f"channel {c.number} '{c.name}' is in {c.unit!r}, which calib cannot "
            f"read as {field} ({exc}); channels in um, MPa, s or a dimensionless mu "
            f"map directly, others need their scale in a column mapping: one "
            f"{c.unit or 'count'} is how much? e.g. --columns "
            f"'{short}={c.name}[{example}]' if one {c.unit or 'count'} is {example}; or "
            "reduce the file first with a recipe ('calib reduce' or --reduce)"
        )
        return None


def _si_arrays(table, used: dict, how: dict, mapping: dict, problems: list[str]):
    """Each used channel's values in SI: ``(arrays, sources)``; non-finite values and
    channels of other lengths are reported in ``problems``."""
    arrays: dict[str, np.ndarray] = {}
    sources: dict[str, ColumnSource] = {}
    lengths = {}
    for field, c in used.items():
        ref = mapping.get(field)
        unit = ref.unit if ref is not None and ref.unit is not None else c.unit
        conversion = _si_conversion(field, c, ref, unit, problems)
        if conversion is None:
            continue
        scale, offset_si = conversion
        x = c.values
        lengths[field] = getattr(c, "n_values", None) or x.size
        bad = np.flatnonzero(~np.isfinite(x[: lengths[field]]))
        if bad.size:
            i = int(bad[0])
            problems.append(
                f"channel {c.number} '{c.name}', {table.where(i)}: not a finite number "
                f"({bad.size} such value(s) in the channel)"
            )
            continue
        arrays[field] = x * scale + offset_si
        note = c.note + (f"; by the column mapping {ref.text!r}" if ref is not None else "")
        sources[field] = ColumnSource(
            field, c.name, c.number, unit, False, how[field], note.strip("; ")
        )
    if len(set(lengths.values())) > 1:
        problems.append(
            "the channels used hold different numbers of records: "
            + ", ".join(f"{f} {n}" for f, n in lengths.items())
        )
    return arrays, sources


def names_by_number(channels) -> tuple[str, ...]:
    """Channel names by position (``number - 1``), ``""`` where no channel has the number
    (an unused xlook slot), as :attr:`FileInfo.column_names` holds them."""
    names = [""] * max((c.number for c in channels), default=0)
    for c in channels:
        names[c.number - 1] = c.name
    return tuple(names)


def record_from_raw(table, *, columns=None, header=None, info_fields=None) -> FrictionRecord:
    """A checked friction record from a :class:`calib.io.raw.RawTable`.

    Channels are taken by the ``columns`` mapping (field -> :class:`calib.io.ColumnRef`,
    by name or ``#N``, with a unit that may carry a scale), then by their names
    (``time``, ``lp_disp``, ``mu``...) in units calib converts, unless the mapping
    names every field a record needs. Rows that cannot be used are left out with a
    warning (:func:`usable_rows`).

    Parameters
    ----------
    table : RawTable
    columns : dict of ColumnRef, optional
    header : mapping of str to HeaderValue, optional
        Header values (``normal_stress`` may stand in for a column).
    info_fields : mapping, optional
        :class:`FileInfo` fields to set (``format``, ``comments``...).

    Raises
    ------
    DataError
        Listing what is missing or unreadable, and how to map or reduce it.
    """
    mapping = dict(columns or {})
    problems: list[str] = []
    warnings: list[str] = list(table.warnings)
    used, how = _assign_fields(table.channels, mapping, problems, warnings)
    arrays, sources = _si_arrays(table, used, how, mapping, problems)
    if problems:
        raise DataError(table.source, problems)
    header = dict(header or {})
    fields = dict(
        path=table.source,
        sha256=table.sha256,
        kind="friction_record",
        n_rows=table.n_rows,
        header=MappingProxyType(header),
        comments=tuple(table.comments),
        columns=MappingProxyType({f: s.unit for f, s in sources.items()}),
        column_names=names_by_number(table.channels),
        delimiter="",
        format=table.format,
    )
    fields.update(info_fields or {})
    listing = ", ".join(f"{c.number} '{c.name}' [{c.unit}]" for c in table.channels)
    binary = table.row_unit == "record"
    return build_friction_record(
        fields,
        arrays,
        header,
        sources,
        warnings,
        where=f"channels ({listing})",
        path=table.source,
        rows=table.rows if binary else np.arange(1, table.n_rows + 1),
        lines=None if binary else table.rows,
        column_word="channel" if binary else "column",
    )
