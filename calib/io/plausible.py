"""Plausibility of what a friction record says, once it is in SI units.

A wrong unit (pint knows furlongs), a column mapped to the wrong field, or a channel
that was never recorded gives numbers that read without error and that no friction
experiment produces. :func:`record_warnings` says which values are implausible, with
the number and the column and unit it came from; the record is still read (``calib
inspect`` shows it), and what cannot be fitted is refused by the fit itself
(:func:`calib.observables.friction_record.record_windows`).
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from calib.io.datasets import ColumnSource

#: fastest load point of a friction experiment, m/s (high-velocity rotary shear reaches
#: a few m/s; velocity steps and slide-hold-slide tests run at um/s to mm/s)
MAX_LOAD_POINT_VELOCITY = 1.0

#: friction coefficients of sliding surfaces: a record's typical (median) mu beyond
#: these is more likely a stress, a percentage or a wrong column
MU_RANGE = (0.0, 2.0)


def describe_source(source: ColumnSource | None, field: str) -> str:
    """'column 2 'Disp' read in furlongs', 'derived: slope of ...', for messages."""
    if source is None:
        return field
    if source.column is None:
        return f"{field}, {source.how}" + (f": {source.note}" if source.note else "")
    where = f"column {source.column!r}"
    if source.position:
        where = f"column {source.position} {source.column!r}"
    if not source.unit:
        return where
    assumed = ", assumed" if source.unit_assumed else ""
    return f"{where} read in {source.unit}{assumed}"


def constant_mu(mu: np.ndarray) -> str | None:
    """'mu is 0 at every one of the 5849 samples' when mu does not vary, else None."""
    finite = np.asarray(mu, float)
    finite = finite[np.isfinite(finite)]
    if finite.size and float(np.ptp(finite)) == 0.0:
        return f"mu is {finite[0]:.6g} at every one of the {finite.size} samples"
    return None


def record_warnings(
    t: np.ndarray, vel: np.ndarray, mu: np.ndarray, sources: Mapping[str, ColumnSource]
) -> list[str]:
    """Warnings for a record's implausible values (empty when all look like friction)."""
    out = []
    with np.errstate(invalid="ignore"):
        speed = np.abs(np.asarray(vel, float))
    if speed.size and np.isfinite(speed).any():
        fastest = float(np.nanmax(speed))
        if fastest > MAX_LOAD_POINT_VELOCITY:
            origin, how, key = sources.get("load_point_velocity"), "read from", "vel"
            if origin is None or origin.how == "derived":
                origin, how, key = sources.get("load_point_displacement"), "computed from", "disp"
            name = origin.column if origin is not None and origin.column else "NAME"
            unit = "um/s" if key == "vel" else "um"
            at = float(np.asarray(t, float)[int(np.nanargmax(speed))])
            out.append(
                f"the load point moves at up to {fastest:.4g} m/s (at t = {at:.6g} s), faster "
                f"than a friction experiment runs (> {MAX_LOAD_POINT_VELOCITY:g} m/s); it was "
                f"{how} {describe_source(origin, key)}: is that unit right? (map the column "
                f"with its unit, e.g. --columns '{key}={name}[{unit}]')"
            )
    flat = constant_mu(mu)
    if flat:
        out.append(
            f"{flat} ({describe_source(sources.get('mu'), 'mu')}): there is no friction "
            "signal to fit"
        )
    elif np.isfinite(mu).any():
        typical = float(np.nanmedian(mu))
        lo, hi = MU_RANGE
        if not lo <= typical <= hi:
            out.append(
                f"mu is typically {typical:.4g} (median; from {np.nanmin(mu):.4g} to "
                f"{np.nanmax(mu):.4g}), outside the range of friction coefficients "
                f"({lo:g} to {hi:g}); it was read from {describe_source(sources.get('mu'), 'mu')}"
                ": is that the friction coefficient (not a stress or a percentage)?"
            )
    return out
