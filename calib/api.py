"""The Python interface, for notebooks and scripts (the command line is a thin layer on it).

Example (the README tour runs the same)::

    import calib
    data = calib.load("data/hexadecane.csv")          # a validated data set (SI)
    result = calib.fit("data/hexadecane.csv", out_dir="out")  # every law that predicts it
    print(result.summary())                            # the text the CLI prints
    law = result.preferred()                           # the law with the largest evidence
    result.models[law].parameters["tau"].median        # typed results, SI units
    calib.report(result, "out")                        # report.html, report.md, figures/
    trace = calib.simulate(law, {"tau": 2.0}, k=3500.0, drive=[(0.4e-6, 600.0)])
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path


def load(path: str | Path, **options):
    """Read one data file into a validated, read-only data set (SI units).

    Raises :class:`calib.errors.DataError` listing every problem of the file.
    """
    from calib.io import load_file

    return load_file(path, **options)


def fit(
    data: str | Path | Iterable[str | Path],
    models: Sequence[str] | None = None,
    *,
    out_dir: str | Path | None = None,
    settings=None,
    progress=None,
    **settings_values,
):
    """Calibrate friction laws on the data files of one experiment.

    Parameters
    ----------
    data : path or paths
        Data files (V_c tables, stop-start tables, traces...).
    models : sequence of str, optional
        Law names (default: every law fitted by default that predicts the data).
    out_dir : path, optional
        Write summary.json, samples and chains there as the stages finish (in memory
        only when None).
    settings : calib.fitting.FitSettings, optional
        All settings at once; ``settings_values`` (e.g. ``walkers=16, seed=3``) override.
    progress : callable, optional
        ``progress(label, done, total)`` during long stages.

    Returns
    -------
    calib.results.FitResult
        With ``summary()`` for text and ``_repr_html_`` for Jupyter. Warnings a user
        should read are also issued as :class:`calib.errors.CalibWarning`.
    """
    from calib.fitting import FitSettings
    from calib.fitting import fit as _fit

    files = [data] if isinstance(data, str | Path) else list(data)
    base = settings.model_dump() if settings is not None else {}
    if models is not None:
        base["models"] = tuple(models)
    chosen = FitSettings(**(base | settings_values))
    return _fit(files, chosen, out_dir=out_dir, progress=progress)


def simulate(
    law,
    params: Mapping[str, float] | None = None,
    *,
    k: float,
    drive: Sequence[tuple[float, float]],
    t=None,
    start: str = "rest",
):
    """Simulate a law under a drive history (SI in, SI out).

    Parameters
    ----------
    law : str or FrictionLaw
    params : mapping, optional
        Parameter values by name (SI); the law's defaults for the others.
    k : float
        Stiffness (N/m for the boundary-lubrication laws).
    drive : sequence of (velocity m/s, duration s)
        Piecewise-constant load-point velocity.
    t : array, optional
        Sample times (s); default 2000 points over the drive.
    start : str
        'rest' (frozen film, relaxed spring) or 'steady' (steady sliding at the first
        velocity).

    Returns
    -------
    calib.simulation.protocols.Trajectory
    """
    from calib.laws import get_law
    from calib.simulation.protocols import DriveHistory
    from calib.simulation.protocols import simulate as _simulate

    law = get_law(law)
    values = law.family_parameters(law.parameter_set(params or {}))
    history = DriveHistory(tuple(d for _, d in drive), tuple(v for v, _ in drive))
    return _simulate(law, values, k, history, start=start, sample_times=t)


def report(result, out_dir: str | Path):
    """Write report.html, report.md and figures/ for a fit into ``out_dir``.

    ``result`` is a :class:`calib.results.FitResult` (its summary.json is written to
    ``out_dir`` if it is not there yet) or a results directory.
    """
    from calib.atomic import atomic_write_text
    from calib.reporting import build_report

    out = Path(out_dir)
    if not isinstance(result, str | Path):
        out.mkdir(parents=True, exist_ok=True)
        if not (out / "summary.json").exists():
            atomic_write_text(out / "summary.json", result.to_json())
    return build_report(out if not isinstance(result, str | Path) else Path(result))
