"""Build a :class:`calib.io.FrictionRecord` from the columns a reader found.

Shared by every reader of friction records (delimited text, xlook binary): the
reader gives SI arrays by canonical field name and where each came from; this
module derives what the file does not give (the friction coefficient from shear
and normal stress, the displacement from a velocity or the velocity from a
displacement) and checks that a record is complete.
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

    Raises
    ------
    DataError
        When a required field is missing, naming what is needed and how to map it.
    """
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
