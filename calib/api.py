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
    record = calib.simulate("aging", {"a": 0.005, "b": 0.01, "Dc": 1e-5}, k=1e3,
                            drive=[(1e-6, 10.0), (1e-5, 30.0)], t=range(41))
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
    drive,
    t=None,
    start: str | None = None,
    v_init: float | None = None,
):
    """Simulate a law under a drive history (SI in, SI out).

    Parameters
    ----------
    law : str or FrictionLaw
        A law name (:func:`calib.laws.available_laws`): models I and II of boundary
        lubrication, or a dry rate-and-state law (aging, slip, prz, nagata; aging-2sv for
        two state variables of the aging law).
    params : mapping, optional
        Parameter values by name (SI); the law's defaults for the others.
    k : float
        Stiffness: N/m for models I and II; stiffness over normal stress, 1/m, for the
        dry laws.
    drive : sequence of (velocity m/s, duration s), or a DriveHistory
        Piecewise-constant load-point velocity.
    t : array, optional
        Sample times (s); default 2000 points (models I, II) or 1001 (dry laws).
    start : str, optional
        Models I, II: 'rest' (frozen film, relaxed spring; the default) or 'steady'
        (steady sliding at the first velocity).
    v_init : float, optional
        Dry laws: steady sliding velocity before t = 0 (m/s; default v0).

    Returns
    -------
    calib.simulation.protocols.Trajectory (models I, II) or
    calib.simulation.rate_state.RateStateTrajectory (dry laws)
    """
    from calib.errors import InputError
    from calib.laws import get_law
    from calib.simulation.protocols import DriveHistory

    law = get_law(law)
    history = (
        drive
        if isinstance(drive, DriveHistory)
        else DriveHistory(tuple(d for _, d in drive), tuple(v for v, _ in drive))
    )
    simulator = _SIMULATORS.get(law.family)
    if simulator is None:
        raise InputError(f"calib.simulate cannot run law {law.key} (family {law.family!r})")
    return simulator(law, params, k, history, t, start, v_init)


def _simulate_healing_melting(law, params, k, history, t, start, v_init):
    from calib.errors import InputError
    from calib.simulation.protocols import simulate as _simulate

    if v_init is not None:
        raise InputError("v_init is for the dry rate-and-state laws; models I, II take start")
    values = law.family_parameters(law.parameter_set(params or {}))
    return _simulate(law, values, k, history, start=start or "rest", sample_times=t)


def _simulate_rate_state(law, params, k, history, t, start, v_init):
    from calib.errors import InputError
    from calib.simulation.rate_state import simulate as _simulate

    if start is not None:
        raise InputError("start is for models I, II; a dry law starts steady at v_init")
    return _simulate(law, {**(params or {}), "k": k}, history, t, v_init=v_init)


#: how each law family is simulated (keyed by the family a law declares)
_SIMULATORS = {
    "healing-melting": _simulate_healing_melting,
    "rate-state": _simulate_rate_state,
}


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
