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
    problems = []
    t = arrays.get("t")
    n = 0 if t is None else t.size
    disp = arrays.get("load_point_displacement")
    vel = arrays.get("load_point_velocity")
    if t is None:
        problems.append(f"{where}: missing the time column (e.g. 'Time (s)'); {HOW_TO_MAP}")
    if disp is None and vel is None:
        problems.append(
            f"{where}: missing a load-point displacement or velocity column (e.g. 'Displ "
            f"(um)', 'lp_disp [um]' or 'Velocity (um/s)'); {HOW_TO_MAP}"
        )
    normal = arrays.get("normal_stress")
    if normal is None and "normal_stress" in header and not header["normal_stress"].is_text:
        hv = header["normal_stress"]
        normal = np.full(n, float(hv.value))
        sources["normal_stress"] = ColumnSource(
            "normal_stress", None, None, "Pa", False, "header", f"line {hv.line}: {hv.raw}"
        )
    thickness = arrays.get("layer_thickness")
    if thickness is None and "layer_thickness" in header and not header["layer_thickness"].is_text:
        hv = header["layer_thickness"]
        thickness = np.full(n, float(hv.value))
        sources["layer_thickness"] = ColumnSource(
            "layer_thickness", None, None, "m", False, "header", f"line {hv.line}: {hv.raw}"
        )
    mu = arrays.get("mu")
    shear = arrays.get("shear_stress")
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
    if t is not None and n < 2:
        problems.append(f"a friction record needs at least 2 samples, got {n}")
    if problems:
        raise DataError(path, problems)

    if disp is None:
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
    if vel is None:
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
