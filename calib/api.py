"""The Python interface, for notebooks and scripts.

The command line runs the same code (``calib fit`` goes through
:func:`calib.jobs.fit_and_report`, which calls :func:`calib.fitting.fit` as :func:`fit`
does, then writes the report as :func:`report` does).

Example (the README tour runs the same)::

    import calib
    data = calib.load("data/hexadecane.csv")          # a validated data set (SI)
    result = calib.fit("data/hexadecane.csv", out_dir="out")  # every law that predicts it
    print(result.summary())                            # the text the CLI prints
    law = result.preferred()                           # the law with the largest evidence
    result.models[law].parameters["tau"].median        # typed results, SI units
    calib.report(result, "out")                        # report.html, report.md, figures/
    saved = calib.FitResult.read("out")                # samples and chains included
    saved.get_chain(law, discard=100, flat=True)       # emcee-style
    saved.to_arviz()                                   # ArviZ InferenceData
    trace = calib.simulate(law, {"tau": 2.0}, k=3500.0, drive=[(0.4e-6, 600.0)])
    record = calib.simulate("aging", {"a": 0.005, "b": 0.01, "Dc": 1e-5}, k=1e3,
                            drive=[(1e-6, 10.0), (1e-5, 30.0)], t=range(41))
"""

from __future__ import annotations

import json
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    import numpy as np

    from calib.fitting import FitSettings
    from calib.io.datasets import DataSet
    from calib.laws.base import FrictionLaw
    from calib.reporting.build import ReportPaths
    from calib.results import FitResult
    from calib.simulation.protocols import DriveHistory, Trajectory
    from calib.simulation.rate_state import RateStateTrajectory

#: ``columns=`` of :func:`load` and :func:`fit`: a column map (calib name -> the file's
#: column) or its text form ``"V_c=Vc_um,k=K"``
Columns = str | Mapping[str, Any] | None


def load(path: str | Path, *, columns: Columns = None, format: str | None = None) -> DataSet:
    """Read one data file into a validated, read-only data set (SI units).

    ``columns`` and ``format`` say how to read a file whose columns or format calib does
    not recognise (:func:`calib.io.load_file`). Raises :class:`calib.errors.DataError`
    listing every problem of the file.
    """
    from calib.io import load_file

    return load_file(path, columns=columns, format=format)


def fit(
    data: str | Path | Iterable[str | Path],
    models: Sequence[str] | None = None,
    *,
    out_dir: str | Path | None = None,
    settings: FitSettings | None = None,
    progress: Callable[[str, int, int], None] | None = None,
    columns: Columns = None,
    format: str | None = None,
    **settings_values: Any,
) -> FitResult:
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
    columns, format : optional
        How to read files whose columns or format calib does not recognise (as
        :func:`load`; ``calib fit --columns/--format``).

    Returns
    -------
    calib.results.FitResult
        With ``summary()`` for text and ``_repr_html_`` for Jupyter, the posterior samples
        (``posterior_samples``, ``get_chain`` when ``out_dir`` is given), ``predict`` and
        ``to_arviz``. Warnings a user
        should read are also issued as :class:`calib.errors.CalibWarning`.
    """
    from calib.fitting import FitSettings
    from calib.fitting import fit as _fit

    files = [data] if isinstance(data, str | Path) else list(data)
    base = settings.model_dump() if settings is not None else {}
    if models is not None:
        base["models"] = tuple(models)
    chosen = FitSettings(**(base | settings_values))
    return _fit(files, chosen, out_dir=out_dir, progress=progress, columns=columns, format=format)


def simulate(
    law: str | FrictionLaw,
    params: Mapping[str, float] | None = None,
    *,
    k: float,
    drive: Sequence[tuple[float, float]] | DriveHistory,
    t: Iterable[float] | None = None,
    start: str | None = None,
    v_init: float | None = None,
) -> Trajectory | RateStateTrajectory:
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


def _simulate_healing_melting(
    law: Any, params: Any, k: float, history: DriveHistory, t: Any, start: Any, v_init: Any
) -> Trajectory:
    from calib.errors import InputError
    from calib.simulation.protocols import simulate as _simulate

    if v_init is not None:
        raise InputError("v_init is for the dry rate-and-state laws; models I, II take start")
    values = law.family_parameters(law.parameter_set(params or {}))
    return _simulate(law, values, k, history, start=start or "rest", sample_times=t)


def _simulate_rate_state(
    law: FrictionLaw, params: Any, k: float, history: DriveHistory, t: Any, start: Any, v_init: Any
) -> RateStateTrajectory:
    from calib.errors import InputError
    from calib.simulation.rate_state import simulate as _simulate

    if start is not None:
        raise InputError("start is for models I, II; a dry law starts steady at v_init")
    return _simulate(law, {**(params or {}), "k": k}, history, t, v_init=v_init)


#: how each law family is simulated (keyed by the family a law declares)
_SIMULATORS: dict[str, Callable[..., Trajectory | RateStateTrajectory]] = {
    "healing-melting": _simulate_healing_melting,
    "rate-state": _simulate_rate_state,
}


def report(result: FitResult | str | Path, out_dir: str | Path | None = None) -> ReportPaths:
    """Write report.html, report.md and figures/ for a fit into ``out_dir``.

    ``result`` is a :class:`calib.results.FitResult` or a results directory. The report
    is built from the saved results (samples, chains, curves): a results directory given
    with another ``out_dir`` (or a result read from or fitted into a directory other than
    ``out_dir``) has its saved results copied there first; a result that was never saved
    has its summary.json written there (its report then has no posterior figures).
    ``out_dir`` defaults to the result's own directory.
    """
    from calib.atomic import atomic_write_text
    from calib.errors import InputError
    from calib.reporting import build_report

    source = Path(result) if isinstance(result, str | Path) else result.directory
    if out_dir is None and source is None:
        raise InputError("calib.report: give out_dir (this result was never saved)")
    out = Path(out_dir) if out_dir is not None else Path(source)  # type: ignore[arg-type]
    if source is not None and Path(source).resolve() != out.resolve():
        _copy_results(Path(source), out)
    elif source is None and not isinstance(result, str | Path):
        out.mkdir(parents=True, exist_ok=True)
        if not (out / "summary.json").exists():
            atomic_write_text(out / "summary.json", result.to_json())
    return build_report(out)


#: what a report is built from in a results directory (the report itself is rebuilt)
_REPORT_OUTPUTS = ("report.html", "report.md", "figures")


def _copy_results(source: Path, out: Path) -> None:
    """Copy the saved results of ``source`` into ``out`` (not its report)."""
    import shutil

    from calib.errors import InputError

    if not (source / "summary.json").is_file():
        raise InputError(f"{str(source)!r} is not a results directory (no summary.json)")
    out.mkdir(parents=True, exist_ok=True)
    for path in source.iterdir():
        if path.name in _REPORT_OUTPUTS or path.name.startswith("."):
            continue
        if path.is_dir():
            shutil.copytree(path, out / path.name, dirs_exist_ok=True)
        else:
            shutil.copy2(path, out / path.name)


# ----------------------------------------------------------------------------------------
# FitResult.predict


@dataclass(frozen=True)
class Prediction:
    """A law's prediction at new points: the best fit and a posterior-predictive band.

    ``x`` are the points (stiffness k, N/m, for V_c); ``best`` the prediction at the best
    fit; ``median``, ``lower`` and ``upper`` the median and the central ``level`` band of
    the predictions at posterior ``draws`` (shape (n_draws, n)), all SI.
    """

    law: str
    quantity: str
    x: np.ndarray
    best: np.ndarray
    median: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    level: float
    draws: np.ndarray


def _predict(
    result: FitResult,
    key: str,
    *,
    k: Any = None,
    t: Any = None,
    direction: str = "up",
    window: int = 0,
    draws: int = 200,
    level: float = 0.95,
    seed: int = 0,
) -> Prediction:
    """:meth:`calib.results.FitResult.predict`: V_c(k), or a friction record's mu(t)."""
    import numpy as np

    from calib.errors import InputError
    from calib.laws import get_law

    if (k is None) == (t is None):
        raise InputError(
            "FitResult.predict: give k= (stiffnesses, N/m: critical velocities) or t= "
            "(times, s: a friction record's window)"
        )
    law = get_law(key)
    if k is not None:
        observable, x, quantity = _vc_at(law, k, direction)
    else:
        observable, x, quantity = _window_at(result, key, t, window)
    best_values, sampled = _prediction_values(result, key, law, draws, seed)
    best = observable.predict(law, best_values, "simulation")[0]
    curves = observable.predict(law, sampled, "simulation")
    curves = curves[np.all(np.isfinite(curves), axis=1)]
    if curves.shape[0] == 0:
        raise InputError(f"law {key}: no posterior draw gives a finite prediction there")
    tail = (1.0 - level) / 2.0
    lower, median, upper = np.quantile(curves, [tail, 0.5, 1.0 - tail], axis=0)
    return Prediction(key, quantity, x, best, median, lower, upper, level, curves)


def _vc_at(law: Any, k: Any, direction: str) -> tuple[Any, np.ndarray, str]:
    """The V_c observable at stiffnesses ``k`` (no data)."""
    import numpy as np

    from calib.errors import InputError
    from calib.observables.critical_velocity import CriticalVelocities

    if direction not in ("up", "down"):
        raise InputError(f"direction must be 'up' or 'down', not {direction!r}")
    if not law.supports("critical_velocity"):
        raise InputError(f"law {law.key} does not predict critical velocities")
    kk = np.atleast_1d(np.asarray(k, float))
    grid = CriticalVelocities(kk, np.ones_like(kk), None, np.full(kk.shape, direction == "up"))
    return grid, kk, f"V_c({direction}) [m/s]"


def _window_at(result: FitResult, key: str, t: Any, window: int) -> tuple[Any, np.ndarray, str]:
    """Friction-record window ``window`` of the fit (its drive, as saved with the posterior
    draws) sampled at times ``t``."""
    from calib.errors import InputError
    from calib.observables.friction_record import FrictionRecordWindow

    draws = result.posterior_draws.get(key)
    raw = draws.attrs.get("prediction_setups", "[]") if draws is not None else "[]"
    setups = [s for s in json.loads(raw) if s.get("observable") == FrictionRecordWindow.name]
    if not setups:
        raise InputError(
            f"FitResult.predict(t=...): law {key} was not fitted to a friction record (with "
            "the posterior): only friction records are predicted at times t; V_c tables take "
            "k=, and stop-start tables are not predicted at new points (their curves are in "
            "stop_start_fit.csv)"
        )
    if not 0 <= window < len(setups):
        raise InputError(f"window must be 0 to {len(setups) - 1} (this fit has {len(setups)})")
    observable = FrictionRecordWindow.at_times(setups[window], t)
    return observable, observable.t, f"mu ({setups[window]['window']})"


def _prediction_values(
    result: FitResult, key: str, law: Any, draws: int, seed: int
) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
    """(best fit, ``draws`` posterior draws) of every parameter of ``law`` (arrays, SI):
    the sampled ones from the posterior, the others as the fit held them."""
    import numpy as np

    from calib.errors import InputError

    model = result.models.get(key)
    samples = result.posterior_samples.get(key)
    if model is None or not samples:
        raise InputError(
            f"FitResult.predict: law {key} has no posterior samples (fit with the posterior "
            "on; a saved run is read with FitResult.read(directory))"
        )
    fixed = _fixed_values(result, key, law)
    n = len(next(iter(samples.values())))
    rows = np.random.default_rng(seed).choice(n, size=min(draws, n), replace=False)
    sampled = {name: np.asarray(v, float)[rows] for name, v in samples.items()}
    best = {name: np.array([p.best_fit]) for name, p in model.parameters.items()}
    for name, value in fixed.items():
        sampled.setdefault(name, np.full(rows.size, value))
        best.setdefault(name, np.array([value]))
    return best, sampled


def _fixed_values(result: FitResult, key: str, law: Any) -> dict[str, float]:
    """The values the fit held fixed (not sampled), by name: from the posterior file's
    record of them, else the data files' headers, else the law's defaults."""
    draws = result.posterior_draws.get(key)
    raw = draws.attrs.get("fixed", "{}") if draws is not None else "{}"
    held = json.loads(raw) if isinstance(raw, str) else dict(raw)
    headers = {
        name: h.value
        for f in result.files
        for name, h in f.metadata.items()
        if isinstance(h.value, int | float) and not isinstance(h.value, bool)
    }
    out = {}
    for spec in law.specs:
        value = held.get(spec.name, headers.get(spec.name, spec.default))
        if value is not None:
            out[spec.name] = float(value)
    return out


def _register_predictor() -> None:
    from calib import results

    results.PREDICTOR = _predict


_register_predictor()
