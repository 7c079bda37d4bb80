"""The calibration job behind ``calib fit``, pipelines and :func:`calib.fitting`.

Load -> observables -> per law: least-squares estimators (closed forms, then the
simulation) -> emcee posterior and evidence -> Bayes factors for every pair of laws
-> :class:`calib.results.FitResult`. :func:`run_fit` writes it, stage by stage, into an
output directory (``summary.json`` after every stage, so an interrupted run keeps
what it finished; samples, predictive bands, the data in SI, chains) and builds the
report. Nothing is written before the first stage has results (:func:`prepare_fit`
reads and checks everything first), so a run that fails early leaves the directory
as it found it.

Everything here is law-agnostic: the laws, parameters, priors and units come from
what each law and observable declares (:mod:`calib.laws`, :mod:`calib.observables`).
Progress goes to :mod:`logging` and to an optional ``progress`` callback; nothing is
printed.
"""

from __future__ import annotations

import itertools
import logging
import math
import warnings
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field, replace
from datetime import UTC, datetime
from functools import partial
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, field_validator

from calib import __version__
from calib.errors import CalibError, CalibWarning, InputError
from calib.laws import FrictionLaw, PriorSpec, get_law, law_classes
from calib.presentation import format_measurement
from calib.problem import HeaderValue, Problem
from calib.results import (
    BayesFactorRecord,
    Diagnostics,
    EmulatorCheck,
    EvidenceEstimates,
    FileRecord,
    FitResult,
    HeaderRecord,
    HealingRecord,
    HoldRecord,
    HoldValues,
    Ladder,
    LawEstimates,
    ModelResult,
    PosteriorParameter,
    StageFit,
    StepRecord,
    StopStartEstimate,
    ThermodynamicEvidence,
    ValueWithError,
    bayes_factor_key,
)

log = logging.getLogger(__name__)

SUMMARY_NAME = "summary.json"


def record_name(i: int) -> str:
    """The file of the i-th (from 1) friction-record window's curves in the output."""
    return f"record_{i}.csv"


def chains_name(key: str) -> str:
    """The HDF5 file of one law's posterior ensembles (groups ``<law>/posterior``,
    ``<law>/posterior_1``): one file per law, so laws fitted side by side never write
    to the same file."""
    return f"chains_{key}.h5"


class FitSettings(BaseModel):
    """Everything a fit needs besides the data files (SI units).

    Attributes
    ----------
    models : tuple of str or None
        Friction laws to fit, by name (``calib.laws.available_laws()``); None: every
        law that is fitted by default and can predict all the data given.
    priors : dict of str -> PriorSpec
        Overrides of default priors, by parameter name (applied to every law that has
        the parameter). A header parameter given a prior is sampled.
    fixed : dict of str -> float
        Parameters held at a value (SI), for every law that has them.
    walkers, max_steps, n_tau : int, int, float
        emcee settings: walkers per ensemble, step cap, chain length in
        autocorrelation times required for convergence.
    temperatures, exponent : int, float
        Thermodynamic-integration ladder beta_i = (i/(K-1))^exponent.
    seed : int
        Seed of every random draw (numpy Generator).
    workers : int, "auto" or None; scheduler : str or None
        Local processes (laws in parallel; expensive likelihoods split by walkers;
        ``"auto"``: one per law up to the CPUs available, :func:`resolve_workers`;
        None: serial) / dask scheduler address ('local' for a LocalCluster).
    resume : bool
        Continue an interrupted run from its HDF5 chains.
    posterior : bool
        Run the Bayesian stage (posteriors, evidence); estimators only if False.
    states : tuple of int
        Numbers of state variables of the laws that have several (each is its own law:
        ``aging`` and ``aging-2sv``).
    free : tuple of str
        Header parameters to estimate as well (e.g. ``k``, a machine stiffness the
        record's header does not state).
    steps, joint : tuple of int or None, bool
        Friction records: which velocity steps to fit one by one (None: all), and
        whether to fit the whole record in one simulation with shared parameters. With
        several steps the posterior is that of the whole record.
    window : (int, int) or (float, float) or None
        Friction records: the fit window of every step, rows (ints) or load-point slip in
        m (floats) before and after its change (None: the steady-state rule of
        :mod:`calib.io.runs`).
    trend : {'none', 'linear'}
        Friction records: fit a linear trend of mu in load-point displacement.
    noise : {'auto', 'white', 'ar1'}
        Friction records' noise model ('auto': AR(1) when the least-squares residuals'
        lag-1 autocorrelation says so).
    evidence : {'auto', 'ladder', 'importance'}
        How ln Z is computed: the thermodynamic-integration ladder (with stepping
        stones), or importance sampling from proposals fitted to the posterior
        ensembles (:mod:`calib.bayes.importance`). 'auto': importance sampling when an
        observable simulates at every evaluation (a ladder would cost ~20 posteriors),
        the ladder otherwise.
    """

    model_config = ConfigDict(frozen=True, extra="forbid", arbitrary_types_allowed=True)

    models: tuple[str, ...] | None = None
    priors: dict[str, PriorSpec] = Field(default_factory=dict)
    fixed: dict[str, float] = Field(default_factory=dict)
    walkers: int = Field(32, ge=2)
    max_steps: int = Field(20_000, ge=2)
    n_tau: float = Field(50.0, gt=0)
    temperatures: int = Field(20, ge=2)
    exponent: float = Field(5.0, gt=0)
    seed: int = 1
    workers: Annotated[int, Field(ge=1)] | Literal["auto"] | None = None
    scheduler: str | None = None
    resume: bool = False
    posterior: bool = True
    states: tuple[int, ...] = (1,)
    free: tuple[str, ...] = ()
    steps: tuple[int, ...] | None = None
    joint: bool = False
    window: tuple[int, int] | tuple[float, float] | None = None
    trend: Literal["none", "linear"] = "none"
    noise: Literal["auto", "white", "ar1"] = "auto"
    evidence: Literal["auto", "ladder", "importance"] = "auto"

    @field_validator("models")
    @classmethod
    def _known_models(cls, value):
        if value is None:
            return None
        if not value:
            raise ValueError("give at least one law")
        return tuple(get_law(v).key for v in value)

    @field_validator("states")
    @classmethod
    def _valid_states(cls, value):
        if not value or any(n < 1 for n in value):
            raise ValueError(f"states must be whole numbers >= 1, got {value!r}")
        return tuple(dict.fromkeys(value))

    @field_validator("priors")
    @classmethod
    def _valid_priors(cls, value):
        problems = [p for name, spec in value.items() for p in spec.problems(f"priors.{name}")]
        if problems:
            raise ValueError("; ".join(problems))
        return value

    def as_dict(self) -> dict[str, Any]:
        """The settings as JSON-compatible values (for summary.json)."""
        out = self.model_dump()
        out["priors"] = {k: vars(v) for k, v in self.priors.items()}
        return out


# ----------------------------------------------------------------------------------------
# data -> observables


@dataclass
class _Data:
    """What the files of one experiment give the fit."""

    experiment: Any
    observables: list = field(default_factory=list)
    vc: Any = None
    stop_tables: list = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    #: per record: the windows fitted one by one by least squares (velocity steps)
    step_windows: list = field(default_factory=list)


def _observables(experiment, staging: _Staging, settings: FitSettings | None = None) -> _Data:
    """Observables from the loaded data sets (traces first reduced to tables; friction
    records cut into windows: one per step, and the window the posterior fits)."""
    from calib.io.runs import fit_plan
    from calib.observables import CriticalVelocities, StopStartSpikes
    from calib.observables.friction_record import record_windows

    settings = settings or FitSettings()
    data = _Data(experiment, notes=list(experiment.warnings))
    vc_tables = list(experiment.vc_tables)
    stop_tables = list(experiment.stop_start_tables)
    if experiment.traces:
        extra_vc, extra_stops = _trace_features(experiment.traces, staging, data.notes)
        vc_tables += extra_vc
        stop_tables += extra_stops
    if vc_tables:
        data.vc = CriticalVelocities.from_tables(vc_tables)
        data.observables.append(data.vc)
    for table in stop_tables:
        data.stop_tables.append(table)
        if table.spike_err is None:
            data.notes.append(
                f"{table.path}: no spike_err column, so the stop-start table is fitted by the "
                "estimators only, not in the posterior"
            )
            continue
        try:
            data.observables.append(StopStartSpikes.from_table(table))
        except ValueError as exc:
            data.notes.append(f"{table.path}: {exc}; not in the posterior")
    singles = []  # the window of each record that the main fit and the posterior see
    for record in getattr(experiment, "friction_records", ()):
        trend = settings.trend == "linear"
        # segments and steady-state windows found once: the costly part on long records
        plan = fit_plan(record, window=settings.window)
        history = plan.history
        steps = plan.steps("all" if settings.steps is None else settings.steps)
        if plan.note() and steps != settings.steps:
            data.notes.append(f"{record.path}: {plan.note()}")
        windows = record_windows(
            record,
            steps=steps,
            trend=trend,
            joint=settings.joint,
            history=history,
            rows=plan.rows,
            displacement=plan.displacement,
        )
        windows = [replace(w, sigma_n=plan.sigma_n.get(w.number, math.nan)) for w in windows]
        main = windows
        if len(windows) > 1:
            main = record_windows(
                record, trend=trend, joint=True, history=history, displacement=plan.displacement
            )
            data.notes.append(
                f"{record.path}: {len(windows)} steps, each fitted by least squares; the "
                "posterior and evidence are those of the whole record (shared parameters)"
            )
        data.step_windows.append(windows if len(windows) > 1 else [])
        data.observables.extend(main)
        singles.append(main[0])
    if len(data.observables) > 1:
        # a record of one step beside other data: its step is fitted on its own too (the
        # main fit is then of all the data, not of that step)
        data.step_windows = [
            ws or ([w] if w.kind != "record" else [])
            for ws, w in zip(data.step_windows, singles, strict=True)
        ]
    if not data.observables and not data.stop_tables:
        raise CalibError(
            "no friction data among the files (critical velocities, stop-start "
            "tables, traces, friction records)"
        )
    return data


def _trace_features(traces, staging: _Staging, notes: list[str]):
    """V_c rows and stop-start rows from traces (:mod:`calib.features`), as loaded tables.

    The tables go to DIR/data/ (with the first results: they are staged until then) in
    the formats ``calib extract`` writes, so what was fitted can be inspected and
    refitted; the tables are named by that path.
    """
    from calib.features import trace_features
    from calib.io import load_file, write_stop_start, write_vc_table

    vc, stops = [], []
    folder = staging.folder / "data"
    folder.mkdir(parents=True, exist_ok=True)
    load = partial(_load_staged, staging, load_file)
    for trace in traces:
        feats = trace_features(trace)
        notes.extend(f"{trace.path}: {n}" for n in feats.notes)
        stem = Path(trace.path).stem
        if feats.transitions:
            tr = feats.transitions
            path = folder / f"{stem}_vc.csv"
            write_vc_table(
                path,
                [feats.k] * len(tr),
                [t.Vc for t in tr],
                [t.Vc_err for t in tr],
                [t.direction for t in tr],
                Vc_lo=[t.Vc_lo for t in tr],
                Vc_hi=[t.Vc_hi for t in tr],
                comments=(
                    f"critical velocities extracted from {trace.path}: each transition lies "
                    "in (Vc_lo, Vc_hi]; Vc is the midpoint, Vc_err its uniform error",
                ),
            )
            vc.append(load(path))
        if feats.stop_spikes:
            sp = feats.stop_spikes
            path = folder / f"{stem}_stopstart.csv"
            write_stop_start(
                path,
                [s.stop_time for s in sp],
                [s.spike for s in sp],
                None,
                k=feats.k,
                V=float(np.median([s.V for s in sp])),
                comments=(f"stiction spikes extracted from {trace.path}",),
            )
            stops.append(load(path))
        if not feats.transitions and not feats.stop_spikes:
            notes.append(f"{trace.path}: no transition and no stop found in the trace")
    return vc, stops


class _Staging:
    """Files a fit makes before it has results (the SI copies of the data, the tables
    of traces): kept in a temporary folder and put in place by the first save, so that
    a run that fails before then leaves the output directory as it found it."""

    def __init__(self, out: Path | None):
        import tempfile

        self.out = out
        self._tmp = tempfile.TemporaryDirectory(prefix="calib-fit-")
        self.folder = Path(self._tmp.name)
        self.pending: list[Path] = []  # relative to folder (and to out)

    def add(self, path: Path) -> Path:
        """Register a file written under ``folder``; returns its path once in place."""
        rel = Path(path).relative_to(self.folder)
        self.pending.append(rel)
        return rel if self.out is None else self.out / rel

    def publish(self) -> None:
        """Put the staged files in place in ``out`` (each atomically)."""
        from calib.atomic import atomic_write_bytes

        if self.out is None:
            return
        for rel in self.pending:
            (self.out / rel).parent.mkdir(parents=True, exist_ok=True)
            atomic_write_bytes(self.out / rel, (self.folder / rel).read_bytes())
        self.pending.clear()

    def cleanup(self) -> None:
        self._tmp.cleanup()


def _load_staged(staging: _Staging, load_file, path: Path):
    """A table written to the staging folder, loaded and named by its final path."""
    final = staging.add(path)
    table = load_file(path)
    if staging.out is None:
        return table
    return replace(table, info=replace(table.info, path=str(final)))


def _with_states(keys, settings: FitSettings) -> tuple[str, ...]:
    """Law keys with every number of state variables asked for (laws that have them)."""
    out = []
    for key in keys:
        law = get_law(key)
        if hasattr(law, "with_states"):
            out += [law.with_states(n).key for n in settings.states]
        else:
            out.append(law.key)
    return tuple(dict.fromkeys(out))


def default_models(observables) -> tuple[str, ...]:
    """Laws fitted by default: those marked so that can predict every observable given."""
    names = {o.name for o in observables}
    laws = []
    for cls in law_classes().values():
        law = get_law(cls.name)
        if getattr(cls, "fit_by_default", True) and names <= law.observables:
            laws.append(law.key)
    if not laws:
        raise CalibError(
            "no friction law can predict all of: " + ", ".join(sorted(names)) + "; choose "
            "laws with --model"
        )
    return tuple(laws)


def header_values(law: FrictionLaw, experiment, notes: list[str]) -> dict[str, HeaderValue]:
    """The law's header parameters as the files state them (SI, with errors).

    A parameter the fit relies on (``warn_if_default``) that no file states gets a note
    naming the value used, its unit and the header line that would state it.
    """
    from calib.units import format_quantity

    meta = experiment.metadata
    out = {}
    for spec in law.header_parameters:
        hv = meta.get(spec.name)
        if hv is not None and isinstance(hv.value, float):
            out[spec.name] = HeaderValue(float(hv.value), hv.error)
        elif spec.warn_if_default and spec.default is not None:
            unit = spec.display.unit if spec.display else spec.unit
            shown = format_quantity(spec.default, unit) if unit else f"{spec.default:g}"
            notes.append(
                f"no '{spec.name}' in the file headers: law {law.key} uses the default "
                f"{spec.name} = {shown}; add the line '# {spec.name} = {shown}' to a data file "
                "to state it"
            )
    return out


# ----------------------------------------------------------------------------------------
# the job


ProgressCallback = Callable[[str, int, int], None]


@dataclass
class _Run:
    """Mutable state of one fit while it runs; frozen into a FitResult at each write."""

    settings: FitSettings
    command: str
    out: Path | None
    files: list[FileRecord] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)
    estimates: dict[str, LawEstimates] = field(default_factory=dict)
    power_law: Any = None
    stop_start: list[StopStartEstimate] = field(default_factory=list)
    models: dict[str, ModelResult] = field(default_factory=dict)
    bayes_factors: dict[str, BayesFactorRecord] = field(default_factory=dict)
    created: str = field(default_factory=lambda: datetime.now(UTC).isoformat(timespec="seconds"))
    laws: tuple[str, ...] = ()
    samples: dict[str, dict[str, np.ndarray]] = field(default_factory=dict)
    #: per law, its posterior as chains x draws (what posterior_<law>.nc holds)
    draws: dict[str, Any] = field(default_factory=dict)
    predictive: dict[str, np.ndarray] = field(default_factory=dict)
    stop_start_curves: dict[str, np.ndarray] = field(default_factory=dict)
    steps: list[StepRecord] = field(default_factory=list)
    holds: list[HoldRecord] = field(default_factory=list)
    healing: list[HealingRecord] = field(default_factory=list)
    #: per friction-record window of the posterior: its columns (data, and per law the
    #: best fit, residuals and band), written to record_<i>.csv
    records: dict[int, dict[str, np.ndarray]] = field(default_factory=dict)
    #: the files that wait for the first save (the SI copies of the data, trace tables)
    staging: _Staging | None = None

    def warn(self, message: str) -> None:
        if message not in self.warnings:
            self.warnings.append(message)
            log.warning(message)
            warnings.warn(message, CalibWarning, stacklevel=3)

    def result(self) -> FitResult:
        settings = self.settings.as_dict() | {"models": list(self.laws)}
        return FitResult(
            calib_version=__version__,
            command=self.command,
            seed=self.settings.seed,
            created=self.created,
            files=list(self.files),
            warnings=list(self.warnings),
            settings=settings,
            estimates=dict(self.estimates),
            power_law=self.power_law,
            stop_start=list(self.stop_start),
            models=dict(self.models),
            bayes_factors=dict(self.bayes_factors),
            steps=list(self.steps),
            holds=list(self.holds),
            healing=list(self.healing),
            posterior_samples=dict(self.samples),
            posterior_draws=dict(self.draws),
            directory=self.out,
        )

    def save(self) -> None:
        """Write summary.json and the model curves so far (atomically); the first save,
        after the first stage with results, also puts the staged data copies in place."""
        if self.out is None:
            return
        from calib.atomic import atomic_write_text, make_output_dir, write_columns

        make_output_dir(self.out)
        if self.staging is not None:
            self.staging.publish()
        if self.predictive:
            write_columns(self.out / "predictive.csv", self.predictive)
        for i, cols in self.records.items():
            write_columns(self.out / record_name(i), cols)
        if self.stop_start_curves:
            write_columns(self.out / "stop_start_fit.csv", self.stop_start_curves)
        result = self.result()
        if self.steps:
            atomic_write_text(self.out / STEPS_NAME, steps_csv(result))
        atomic_write_text(self.out / SUMMARY_NAME, result.to_json())


#: the table of every fitted step and law (:meth:`FitResult.step_table`)
STEPS_NAME = "steps.csv"


def steps_csv(result: FitResult) -> str:
    """``steps.csv``: :data:`calib.results.STEP_COLUMNS`, a row per fitted step and law
    (SI; floats at full precision, ``nan`` where there is none; text quoted as CSV)."""
    import csv
    import io

    from calib.results import STEP_COLUMNS

    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(STEP_COLUMNS)
    for row in result.step_table():
        writer.writerow([repr(float(v)) if isinstance(v, float) else v for v in row.values()])
    return buf.getvalue()


def fit(
    files: Iterable[str | Path],
    settings: FitSettings | None = None,
    *,
    out_dir: str | Path | None = None,
    command: str = "",
    progress: ProgressCallback | None = None,
    columns=None,
    format: str | None = None,
    encoding: str | None = None,
    rows=None,
    reduce=None,
) -> FitResult:
    """Calibrate friction laws on the data files of one experiment.

    Parameters
    ----------
    files : paths
        Data files (V_c tables, stop-start tables, traces) of one experiment.
    settings : FitSettings, optional
    out_dir : path, optional
        Where summary.json, samples, chains and data copies go as the stages finish;
        in memory only when None. Nothing is written there before the first stage has
        results: a fit that fails earlier (unreadable data, a parameter without a
        value) leaves the directory as it was.
    command : str
        The command line that ran the fit (recorded in the results).
    progress : callable, optional
        ``progress(label, done, total)`` during long stages.
    columns, format, encoding, rows, reduce : optional
        How to read files whose columns calib does not recognise, their text encoding,
        the data rows to use, or raw records to reduce by a recipe
        (:func:`calib.io.load_experiment`); the recipe and the raw file's sha256 are
        recorded in each file's metadata in summary.json.

    Returns
    -------
    FitResult
    """
    prepared = prepare_fit(
        files,
        settings,
        out_dir=out_dir,
        command=command,
        columns=columns,
        format=format,
        encoding=encoding,
        rows=rows,
        reduce=reduce,
    )
    return fit_prepared(prepared, progress)


@dataclass
class PreparedFit:
    """A fit whose data are read and checked and whose problems are built, with nothing
    written yet (:func:`prepare_fit`); :func:`fit_prepared` runs it."""

    run: _Run
    data: _Data
    problems: dict[str, Problem]


def prepare_fit(
    files: Iterable[str | Path],
    settings: FitSettings | None = None,
    *,
    out_dir: str | Path | None = None,
    command: str = "",
    columns=None,
    format: str | None = None,
    encoding: str | None = None,
    rows=None,
    reduce=None,
) -> PreparedFit:
    """Everything of :func:`fit` that can fail on the user's input, writing nothing:
    the files read, the observables, the laws and their problems (priors, fixed and
    free parameters, header values)."""
    from calib.atomic import check_output_dir
    from calib.io import load_experiment

    settings = settings or FitSettings()
    files = [Path(f) for f in files]
    if not files:
        raise InputError("give at least one data file")
    out = check_output_dir(out_dir) if out_dir is not None else None
    experiment = load_experiment(
        files, columns=columns, format=format, encoding=encoding, rows=rows, reduce=reduce
    )
    staging = _Staging(out)
    try:
        run = _Run(settings, command, out, staging=staging)
        data = _observables(experiment, staging, settings)
        for note in data.notes:
            run.warn(note)
        run.laws = _with_states(settings.models or default_models(data.observables), settings)
        run.files = _file_records(experiment, staging)
        problems = _problems(run, data)
    except BaseException:
        staging.cleanup()
        raise
    return PreparedFit(run, data, problems)


def fit_prepared(prepared: PreparedFit, progress: ProgressCallback | None = None) -> FitResult:
    """Run the stages of a :func:`prepare_fit`, saving after each one."""
    run, data, problems = prepared.run, prepared.data, prepared.problems
    settings = run.settings
    try:
        with (
            _bayes_pool(settings, problems) as pool,
            _fft_workers(resolve_workers(settings, len(run.laws))),
        ):
            if any(o.name != "stop_start" or o.has_closed_form for o in data.observables):
                _estimate(run, data, problems)
                run.save()
            if data.stop_tables:
                _estimate_stop_start(run, data, problems)
                run.save()
            if settings.posterior and problems:
                _bayes(run, data, problems, progress, pool)
                run.save()
            elif settings.posterior:
                run.warn("no data for the posterior: posteriors and evidence were not computed")
        run.save()
    finally:
        if run.staging is not None:
            run.staging.cleanup()
    return run.result()


def run_fit(
    files,
    settings: FitSettings | None = None,
    *,
    out_dir=None,
    command: str = "",
    progress: ProgressCallback | None = None,
    **reading,
) -> Path:
    """:func:`fit` into ``out_dir`` (default ``reports/<stem of the first file>``);
    returns the output directory. (:func:`calib.jobs.fit_and_report` adds the report.)

    Holds the directory's lock while it writes (:mod:`calib.io.lock`): another run there
    raises ``OutputDirectoryInUse`` before anything is touched. An unusable directory
    is refused, and the data are read and checked, before the directory is made.
    """
    from calib.io.lock import claim_output_dir

    files = [Path(f) for f in files]
    out = Path(out_dir) if out_dir else default_out_dir(files)
    with claim_output_dir(out, command=command) as take:  # one run per output directory
        prepared = prepare_fit(files, settings, out_dir=out, command=command, **reading)
        take()
        fit_prepared(prepared, progress)
    return out


def default_out_dir(files) -> Path:
    return Path("reports") / Path(files[0]).stem


class _fft_workers:
    """Bound scipy.fft's threads in this process by the workers resolved from
    ``--workers`` (one without workers; each worker process uses one)."""

    def __init__(self, workers: int | None):
        import scipy.fft

        self._context = scipy.fft.set_workers(workers or 1)

    def __enter__(self):
        return self._context.__enter__()

    def __exit__(self, *exc):
        return self._context.__exit__(*exc)


def _file_records(experiment, staging: _Staging) -> list[FileRecord]:
    """Provenance of each file, with an SI copy of tables for DIR/data/ (staged)."""
    from calib.io import write_stop_start, write_vc_table

    records = []
    out = staging.out
    if out is not None:
        (staging.folder / "data").mkdir(exist_ok=True)
    for i, ds in enumerate(experiment.datasets):
        rel = Path("data") / f"data_{i}.csv"
        copied = None
        if out is not None and ds.info.kind == "vc_table":
            path = staging.folder / rel
            write_vc_table(
                path, ds.k, ds.Vc, ds.Vc_err, ds.direction, Vc_lo=ds.Vc_lo, Vc_hi=ds.Vc_hi
            )
            staging.add(path)
            copied = str(rel)
        elif out is not None and ds.info.kind == "stop_start":
            path = staging.folder / rel
            write_stop_start(path, ds.stop_time, ds.spike, ds.spike_err, k=ds.k, V=ds.V)
            staging.add(path)
            copied = str(rel)
        records.append(
            FileRecord(
                path=str(ds.path),
                sha256=ds.sha256,
                kind=ds.info.kind,
                n_rows=ds.n_rows,
                metadata={
                    key: HeaderRecord(hv.value, hv.error, hv.raw, hv.unit)
                    for key, hv in ds.header.items()
                },
                si_copy=copied,
            )
        )
    return records


def _problems(run: _Run, data: _Data) -> dict[str, Problem]:
    """One Problem per law over every observable (built first: bad priors fail early)."""
    problems = {}
    nuisances = {s.name for o in data.observables for s in (*o.nuisance(), *o.model_nuisance())}
    known = nuisances | {s.name for key in run.laws for s in get_law(key).specs}
    for option, given in (
        ("--fix", run.settings.fixed),
        ("--free", run.settings.free),
        ("a prior on", run.settings.priors),
    ):
        unknown = sorted(set(given) - known)
        if unknown:
            raise InputError(
                f"{option} {', '.join(unknown)}: not a parameter of "
                + ", ".join(get_law(k).title for k in run.laws)
                + " or of the data's noise model (parameters: "
                + ", ".join(sorted(known))
                + ")"
            )
    for key in run.laws:
        law = get_law(key)
        notes: list[str] = []
        header = header_values(law, data.experiment, notes)
        for note in notes:
            run.warn(note)
        names = {s.name for s in law.specs} | nuisances
        problems[key] = Problem(
            law,
            tuple(data.observables),
            header,
            {k: v for k, v in run.settings.priors.items() if k in names},
            {k: v for k, v in run.settings.fixed.items() if k in names},
            free=frozenset(n for n in run.settings.free if n in names),
        )
    return problems


# ----------------------------------------------------------------------------------------
# estimators


def _least_squares_problem(problem: Problem, stage: str) -> Problem:
    """The problem restricted to the observables that least squares use, at ``stage``."""
    kept = [o for o in problem.observables if o.has_closed_form or o.name != "stop_start"]
    return problem.with_observables(kept).with_stage(stage)


def _estimate(run: _Run, data: _Data, problems: dict[str, Problem]) -> None:
    """Least squares per law: the closed forms (where the observables have them), then the
    simulation; the steps of friction records one by one; then the noise model of the
    records from the residuals, and the power law of V_c(k)."""

    from calib.estimators import fit_power_law

    fits = {}
    for key, problem in problems.items():
        stages = _least_squares(key, problem)
        simulation = stages["simulation"]
        check = _emulator_check(_least_squares_problem(problem, "simulation"), simulation)
        if check is not None:
            simulation = stages["simulation"] = replace(simulation, emulator_check=check)
        stages |= _step_fits(key, problem, data, run.settings.noise)
        fits[key] = (_least_squares_problem(problem, "simulation"), simulation)
        shift = {}
        if "analytic" in stages:
            shift = {
                name: simulation[name].value / stages["analytic"][name].value - 1.0
                for name in simulation.parameters
            }
        run.estimates[key] = LawEstimates(stages, shift)
        for fit in stages.values():
            for flag in fit.flagged:
                run.warn(f"law {key}: {flag}")
    _choose_noise_models(run, problems)
    run.steps = _step_table(run, data, problems)
    run.holds, run.healing = _hold_table(run, data, problems)
    if data.vc is not None:
        try:
            run.power_law = fit_power_law(data.vc, fits=fits)
        except CalibError as exc:
            run.warn(f"power law not fitted: {exc}")


def _least_squares(key: str, problem: Problem) -> dict[str, StageFit]:
    """The closed-form stage (when every observable has one) and the simulation stage."""
    from calib.estimators import fit_least_squares

    simulation_p = _least_squares_problem(problem, "simulation")
    stages = {}
    start = None
    if all(o.has_closed_form for o in simulation_p.observables):
        log.info("law %s: closed-form fit", key)
        stages["analytic"] = fit_least_squares(_least_squares_problem(problem, "analytic"))
        start = stages["analytic"].x
    log.info("law %s: least squares on the simulation", key)
    if start is not None:
        simulation = fit_least_squares(simulation_p, start=start)
        # the refined fit may also sit elsewhere: try its own search for starts too
        alt = fit_least_squares(simulation_p, profile=False)
        if alt.chi2 < simulation.chi2 - 1e-6:
            simulation = fit_least_squares(simulation_p, start=alt.x)
    else:
        simulation = fit_least_squares(simulation_p)
    stages["simulation"] = simulation
    return stages


def _step_fits(key: str, problem: Problem, data: _Data, requested: str) -> dict[str, StageFit]:
    """Each velocity step of a friction record fitted on its own (the step table); the
    standard errors allow for correlated residuals as the whole record's do."""

    from calib.estimators import fit_least_squares

    out = {}
    if not problem.law.supports("friction_record"):
        return out
    for windows in data.step_windows:
        for w in windows:
            log.info("law %s: least squares, %s", key, w.window)
            step_p = problem.with_observables([w]).with_stage("simulation")
            fit = fit_least_squares(step_p)
            chosen = _noise_choice(step_p, fit, requested)
            if chosen.noise_model == "ar1":
                fit = _inflated(step_p, fit, chosen.residual_correlation)
            name = f"{w.path}: {w.window}" if len(data.step_windows) > 1 else w.window
            out[name] = replace(fit, stage=w.window)
    return out


def _step_table(run: _Run, data: _Data, problems: dict[str, Problem]) -> list[StepRecord]:
    """The steps and holds of the friction records with each law's velocity dependence
    of steady friction across each step, from its own least-squares fit (a record of one
    step: the main fit)."""
    first = next(iter(problems.values()), None)
    if first is None:
        return []
    singles = [o for o in first.observables if o.name == "friction_record" and o.kind != "record"]
    entries = [
        (w, w.window if len(data.step_windows) == 1 else f"{w.path}: {w.window}")
        for windows in data.step_windows
        for w in windows
    ]
    entries += [(w, "simulation") for w in singles if not any(data.step_windows)]
    rows = []
    for w, stage in entries:
        per_law, k, k_fitted = {}, {}, {}
        for key, problem in problems.items():
            est = run.estimates.get(key)
            fit = est.stages.get(stage) if est is not None else None
            if fit is None:
                continue
            stiffness = _step_stiffness(problem, fit)
            if stiffness is not None:
                k[key], k_fitted[key] = stiffness
            if w.kind == "hold":
                continue
            dep = _velocity_dependence(problem.law, fit, w.v_init, w.v_after)
            if dep is not None:
                per_law[key] = dep
        rows.append(
            StepRecord(
                w.path,
                w.window,
                w.kind,
                float(w.v_init),
                float(w.v_after),
                float(w.t_change),
                float(w.duration),
                per_law,
                stage=stage,
                number=int(w.number),
                first_row=int(w.first_row),
                end_row=int(w.first_row + w.n),
                sigma_n=float(w.sigma_n),
                k=k,
                k_fitted=k_fitted,
            )
        )
    return rows


def _step_stiffness(problem: Problem, fit: StageFit) -> tuple[ValueWithError, bool] | None:
    """The k of a step's fit (1/m) with its error, and whether it was fitted; else the
    k it was given (``--fix``, or a file header with its stated error); None when the
    law has no k."""
    if "k" in fit.parameters:
        est = fit.parameters["k"]
        return ValueWithError(float(est.value), float(est.stderr)), True
    if "k" in problem.fixed:
        return ValueWithError(float(problem.fixed["k"]), math.nan), False
    header = problem.header.get("k")
    if header is None:
        return None
    err = math.nan if header.error is None else float(header.error)
    return ValueWithError(float(header.value), err), False


def _velocity_dependence(law, fit: StageFit, v1: float, v2: float) -> ValueWithError | None:
    """(mu_ss(v2) - mu_ss(v1)) / ln(v2/v1) at the fit, with its error by the delta
    method over the fit's covariance (standard errors and correlations)."""
    if not (v1 > 0 and v2 > 0 and v1 != v2):
        return None
    base = {n: e.value for n, e in fit.parameters.items()}

    def dependence(sets):
        out = []
        for values in sets:
            full = {**law.defaults(), **values}
            out.append(
                [
                    (law.steady_friction(full, v2) - law.steady_friction(full, v1))
                    / math.log(v2 / v1)
                ]
            )
        return np.array(out, float)

    value, err = _propagate(fit, base, dependence)
    return ValueWithError(float(value[0]), float(err[0]))


def _propagate(fit: StageFit, base: dict[str, float], f, step: float = 1e-6):
    """(f(base), its standard errors) by the delta method over the fit's covariance
    (standard errors and correlations), with central differences of relative ``step``.

    ``f`` maps a list of parameter dicts (base with one parameter moved) to an array
    (n_sets, m), so that a simulation can run them in one batch."""
    names = [n for n in fit.parameters if n in base]
    sets = [dict(base)]
    steps = []
    for n in names:
        h = step * (abs(base[n]) or 1.0)
        steps.append(h)
        for sign in (1.0, -1.0):
            moved = dict(base)
            moved[n] = base[n] + sign * h
            sets.append(moved)
    out = np.asarray(f(sets), float)
    value = out[0]
    grad = np.array(
        [(out[1 + 2 * i] - out[2 + 2 * i]) / (2 * steps[i]) for i in range(len(names))]
    ).reshape(len(names), -1)
    sd = np.array([fit.parameters[n].stderr for n in names])
    corr = np.eye(len(names))
    for i, a in enumerate(names):
        for j, b in enumerate(names):
            if i != j:
                corr[i, j] = fit.correlations.get(f"{a}:{b}", fit.correlations.get(f"{b}:{a}", 0.0))
    cov = corr * np.outer(sd, sd)
    if not (names and np.all(np.isfinite(sd))):
        return value, np.full(value.shape, math.nan if names else 0.0)
    var = np.einsum("im,ij,jm->m", grad, cov, grad)
    return value, np.sqrt(np.maximum(var, 0.0))


def _hold_features(sets, *, law, window, history, starts, peak_err) -> np.ndarray:
    """Per parameter set: (mu_steady, Delta mu_peak, Delta mu_min, t_peak) of each hold
    that starts at ``starts`` (s) on the law's predicted friction over ``window``, then the
    healing rate with the data's weights (``peak_err``: the data's errors of Delta
    mu_peak; the peaks are not exactly on a line in log10 t_hold, so other weights give
    another slope); shape (n_sets, 4 len(starts) + 1), NaN where not measured."""
    from calib.analysis.healing import measure_holds
    from calib.simulation.rsf_protocols import has_healing_rate, healing_rate

    values = {n: np.array([s[n] for s in sets]) for n in sets[0]}
    rows = []
    for curve in window.predict(law, values, "simulation"):
        if not np.all(np.isfinite(curve)):
            rows.append([math.nan] * (4 * len(starts) + 1))
            continue
        m = measure_holds(window.t + window.t_offset, curve, history, noise=(0.0, 1.0))
        by_start = {h.t_start: h for h in m.holds}
        row = []
        for t_start in starts:
            h = by_start.get(t_start)
            row += [math.nan] * 4 if h is None else [h.mu_steady, h.peak, h.relaxation, h.t_peak]
        beta = math.nan
        times = [by_start[t].hold_time for t in starts if t in by_start]
        if all(t in by_start for t in starts) and has_healing_rate(times):
            beta, _ = healing_rate([by_start[t].hold_time for t in starts], row[1::4], peak_err)
        rows.append([*row, beta])
    return np.array(rows, float)


def _hold_table(run: _Run, data: _Data, problems: dict[str, Problem]):
    """The holds of the friction records (:func:`calib.analysis.healing.measure_holds`)
    on the data and on each law's least-squares fit of the record (its predicted friction
    at the fitted parameters, measured the same way, with errors from the fit's
    covariance), and each record's healing rate: ([HoldRecord], [HealingRecord])."""
    if not getattr(data.experiment, "friction_records", ()):
        # nothing to measure; and the import below loads (on a fresh install: compiles,
        # minutes) the rate-and-state engine, which a fit of other data never uses
        return [], []
    from calib.analysis.healing import measure_holds
    from calib.estimators import _LeastSquares
    from calib.io.segments import record_segments

    holds: list[HoldRecord] = []
    healing: list[HealingRecord] = []
    for record in getattr(data.experiment, "friction_records", ()):
        history = record_segments(record)
        measured = measure_holds(record.t, record.mu, history, normal_stress=record.normal_stress)
        for note in measured.notes:
            run.warn(f"{record.path}: {note}")
        if not measured.holds:
            continue
        per_law: dict[str, dict[float, HoldValues]] = {}
        beta_laws: dict[str, ValueWithError] = {}
        for key, problem in problems.items():
            fit = run.estimates[key].stages.get("simulation") if key in run.estimates else None
            ls_problem = _least_squares_problem(problem, "simulation")
            windows = [
                o
                for o in ls_problem.observables
                if o.name == "friction_record" and o.path == str(record.path)
            ]
            if fit is None or not windows:
                continue
            law = problem.law
            ls = _LeastSquares(ls_problem)
            base_arrays = ls.values(np.array([fit.x]))
            base = {n: float(v[0]) for n, v in base_arrays.items()}
            found: dict[float, HoldValues] = {}
            for w in windows:
                measure = partial(
                    _hold_features,
                    law=law,
                    window=w,
                    history=history,
                    starts=[h.t_start for h in measured.holds],
                    peak_err=[h.peak_err for h in measured.holds],
                )
                value, err = _propagate(fit, base, measure, step=1e-4)
                for i, h in enumerate(measured.holds):
                    v, e = value[4 * i : 4 * i + 4], err[4 * i : 4 * i + 4]
                    if np.isfinite(v[1]):
                        found[h.t_start] = HoldValues(
                            ValueWithError(float(v[0]), float(e[0])),
                            ValueWithError(float(v[1]), float(e[1])),
                            ValueWithError(float(v[2]), float(e[2])),
                            float(v[3]),
                        )
                if len(windows) == 1 and np.isfinite(value[-1]):
                    beta_laws[key] = ValueWithError(float(value[-1]), float(err[-1]))
            per_law[key] = found
        for h in measured.holds:
            holds.append(
                HoldRecord(
                    str(record.path),
                    h.t_start,
                    h.hold_time,
                    h.v_slide,
                    HoldValues(
                        ValueWithError(h.mu_steady, h.mu_steady_err),
                        ValueWithError(h.peak, h.peak_err),
                        ValueWithError(h.relaxation, h.relaxation_err),
                        h.t_peak,
                    ),
                    {key: found[h.t_start] for key, found in per_law.items() if h.t_start in found},
                )
            )
        if math.isfinite(measured.beta_heal):
            healing.append(
                HealingRecord(
                    str(record.path),
                    len(measured.holds),
                    ValueWithError(measured.beta_heal, measured.beta_heal_err),
                    beta_laws,
                )
            )
    return holds, healing


def _noise_choice(problem: Problem, fit: StageFit, requested: str):
    """The problem's (one) friction-record window with its noise model chosen from the
    residuals of ``fit``."""
    from calib.estimators import _LeastSquares

    ls = _LeastSquares(_least_squares_problem(problem, "simulation"))
    values = ls.values(np.array([fit.x]))
    window = problem.observables[0]
    r, _, _ = window.residuals(problem.law, values, "simulation")
    return window.with_noise_model(r[0], requested)


def _inflated(problem: Problem, fit: StageFit, rho: float) -> StageFit:
    """Least-squares errors for AR(1) residuals of lag-1 correlation rho: the standard
    errors times sqrt((1 + rho)/(1 - rho)) (the variance of the mean of an AR(1)
    series), and the 95 % intervals widened about the estimate by the same factor (in
    log10 for a log-scale parameter). The estimates stay ordinary least squares."""

    if not rho > 0:
        return fit
    factor = math.sqrt((1 + rho) / (1 - rho))
    scales = {c.spec.name: c.spec.scale for c in problem.coordinates}
    params = {}
    for name, e in fit.parameters.items():
        lo, hi = e.ci95
        if scales.get(name) == "log" and e.value > 0 and lo > 0 and hi > 0:
            ci = (e.value * (lo / e.value) ** factor, e.value * (hi / e.value) ** factor)
        else:
            ci = (e.value + factor * (lo - e.value), e.value + factor * (hi - e.value))
        params[name] = replace(e, stderr=e.stderr * factor, ci95=ci)
    note = (
        f"errors and 95 % intervals widened by {factor:.3g} = sqrt((1 + rho)/(1 - rho)) for "
        f"AR(1) residuals (lag-1 correlation rho = {rho:.2f}); the estimates are ordinary "
        "least squares"
    )
    return replace(fit, parameters=params, notes=(*fit.notes, note))


def _choose_noise_models(run: _Run, problems: dict[str, Problem]) -> None:
    """The noise model of each friction-record window, from its least-squares residuals.

    One choice per window for every law (so that their evidences compare like with
    like), from the residuals of the law that fits the window best (least sum of
    squares): a law that misfits leaves correlated residuals whatever the noise. AR(1)
    when those residuals are correlated beyond the threshold (or when asked). The
    least-squares errors are then widened (:func:`_inflated`).
    """
    if not problems:
        return
    first = next(iter(problems.values()))
    windows = [i for i, o in enumerate(first.observables) if o.name == "friction_record"]
    if not windows:
        return
    chosen = {}
    for i in windows:
        choices = [
            _noise_choice(
                problem.with_observables([problem.observables[i]]),
                run.estimates[key]["simulation"],
                run.settings.noise,
            )
            for key, problem in problems.items()
        ]
        pick = min(choices, key=lambda c: c.residual_sum_of_squares)
        chosen[i] = pick
        run.warn(
            f"{pick.path}: {pick.window}: noise model {pick.noise_model} (lag-1 correlation of "
            f"the least-squares residuals {pick.residual_correlation:.2f}; requested: "
            f"{run.settings.noise})"
        )
    rho = max(
        (c.residual_correlation for c in chosen.values() if c.noise_model == "ar1"), default=None
    )
    for key, problem in problems.items():
        observables = [chosen.get(i, o) for i, o in enumerate(problem.observables)]
        problems[key] = problem.with_observables(observables)
        if rho is not None:
            stages = dict(run.estimates[key].stages)
            stages["simulation"] = _inflated(problem, stages["simulation"], rho)
            run.estimates[key] = LawEstimates(stages, run.estimates[key].shift)


def _emulator_check(problem: Problem, fit: StageFit) -> EmulatorCheck | None:
    """The V_c(up) emulator against direct simulation at the refined optimum."""

    from calib.estimators import _LeastSquares

    vc = next((o for o in problem.observables if o.name == "critical_velocity"), None)
    if vc is None:
        return None
    values = _LeastSquares(problem).values(np.array([fit.x]))
    emu = vc.predict(problem.law, values, "simulation")[0]
    direct = replace(vc, up_method="direct").predict(problem.law, values, "simulation")[0]
    outside = vc.diagnostics(problem.law, values)["emulator_points_outside_table"]
    with np.errstate(invalid="ignore", divide="ignore"):
        rel = np.abs(emu - direct) / np.where(direct > 0, direct, np.nan)
    return EmulatorCheck(float(np.nanmax(rel)) if np.isfinite(rel).any() else None, int(outside))


def _estimate_stop_start(run: _Run, data: _Data, problems: dict[str, Problem]) -> None:
    """The stop-start estimators of every table and law (:mod:`calib.estimators`): the
    onset tau_N; tau from t* = tau_N (eq. 5, the paper's); tau from the onset of the
    simulated protocol; tau fitted to the simulated protocol, alpha held at the refined
    V_c fit -- or tau and alpha jointly when there are no V_c data."""
    from calib.estimators import (
        fit_stop_start_onset,
        fit_stop_start_simulation,
        tau_from_onset,
        tau_from_onset_calibrated,
    )
    from calib.observables import StopStartSpikes

    for table in data.stop_tables:
        log.info("stop-start: onset of the stiction spike (%s)", table.path)
        onset, onset_err, amp, width, chi = fit_stop_start_onset(
            table.stop_time, table.spike, table.spike_err
        )
        spikes = StopStartSpikes.from_table(table)
        for key, problem in problems.items():
            law = problem.law
            if not law.supports("stop_start"):
                continue
            values = {s.name: problem.value_of(s.name) for s in law.specs if s.role == "header"}
            fit = run.estimates.get(key)
            if fit is not None:
                values |= {n: e.value for n, e in fit["simulation"].parameters.items()}
            params = law.family_parameters(values)
            tau_t = theta0 = tau_c = ratio = None
            joint = fit is None
            log.info(
                "stop-start: simulation-based fit of tau%s, law %s",
                " and alpha" if joint else "",
                key,
            )
            sim, chi_sim, alpha_sim = fit_stop_start_simulation(spikes, law, params, alpha=joint)
            if alpha_sim is not None:
                # without V_c data, theta_ss at the stopping speed comes from this alpha
                params = params.replace(alpha=alpha_sim.value)
            try:
                tau, tau_err, theta0 = tau_from_onset(onset, onset_err, law, params, spikes.V)
                tau_t = _estimate_of(tau, tau_err)
            except CalibError as exc:
                run.warn(f"stop-start ({table.path}), law {key}: {exc}")
            try:
                c, c_err, ratio = tau_from_onset_calibrated(
                    spikes, law, params, onset, onset_err, amp
                )
                tau_c = _estimate_of(c, c_err)
            except CalibError as exc:
                run.warn(f"stop-start ({table.path}), law {key}: {exc}")
            run.stop_start.append(
                StopStartEstimate(
                    path=str(table.path),
                    model=key,
                    onset_time=_estimate_of(onset, onset_err),
                    amplitude=amp,
                    width_ln_time=width,
                    chi2_step=chi,
                    tau_from_tstar=tau_t,
                    theta_at_stop=theta0,
                    tau_simulation=sim,
                    chi2_simulation=chi_sim,
                    tau_from_onset=tau_c,
                    onset_over_tstar=ratio,
                    alpha_simulation=alpha_sim,
                    simulation_fit=(
                        "tau and alpha jointly (no V_c data)"
                        if joint
                        else "alpha held at the refined V_c fit"
                    ),
                )
            )
            if table is data.stop_tables[0]:
                _stop_start_curve(run, spikes, law, params.replace(tau=sim.value), key)


def _estimate_of(value, err):
    from calib.results import Estimate

    return Estimate(float(value), float(err))


def _stop_start_curve(run: _Run, spikes, law, params, key: str) -> None:
    """Model spike curve of one law for the report (DIR/stop_start_fit.csv)."""
    from calib.simulation.protocols import stop_start

    t = np.geomspace(np.min(spikes.stop_time) / 2, np.max(spikes.stop_time) * 2, 60)
    run.stop_start_curves.setdefault("stop_time [s]", t)
    run.stop_start_curves[f"spike_{key} [N]"] = stop_start(law, params, spikes.k, spikes.V, t).spike


# ----------------------------------------------------------------------------------------
# posteriors and evidence


#: the stop-start surrogate's tables, finest first: over the posterior region (mode +-
#: SURROGATE_SIGMAS standard deviations, each half-width within SURROGATE_HALF_WIDTH,
#: nodes at most SURROGATE_SPACING apart, SURROGATE_NODES per axis), around it (mode +-
#: SURROGATE_AROUND, where the warmer rungs of the evidence ladder go; measured error
#: 0.07 mN at 0.05 decade spacing on the hexadecane table; at 0.025 decade its cells
#: that must be simulated directly cover half the area: on the joint hexadecane fit
#: model I's ladder took 11.9 s instead of 17.2 s, for 1 s more to build it), and over
#: the prior box
SURROGATE_SIGMAS = 12.0
SURROGATE_HALF_WIDTH = (0.02, 0.5)
SURROGATE_SPACING = 0.025
SURROGATE_NODES = (9, 33)
SURROGATE_AROUND = (0.75, 61)
SURROGATE_PRIOR_SHAPE = (21, 21)
#: stop-time nodes of the posterior table (per e-fold near the onset, per unit of ln t_s):
#: denser than the default, as its error is what the exact-likelihood check sees
SURROGATE_FINE_DENSITY = (3.0, 8.0)


def _bayes_problem(problem: Problem, fit: StageFit | None, warn: Callable[[str], None]) -> Problem:
    """The problem of the posterior: stop-start observables predicted by tiered surrogates
    that follow the onset of the spike (:mod:`calib.observables.stop_start`).

    The surrogate covers the law's two sampled fitted coordinates: a coarse table over
    the prior box, then a fine one over the joint posterior's region, found by a global
    search on the coarse surrogate polished with the direct simulation, sized from the
    Hessian there. With another number of fitted coordinates the stop-start tables are
    simulated directly (exact, slower).
    """
    from calib.observables.stop_start import ONSET_PER_EFOLD, ONSET_PER_UNIT

    stops = [o for o in problem.observables if o.name == "stop_start"]
    law_coords = [c for c in problem.coordinates if c.source == "law"]
    if not stops or len(law_coords) != 2:
        return problem
    if any(c.source == "header" for c in problem.coordinates):
        warn(
            f"law {problem.law.key}: the stop-start part of the posterior holds "
            + ", ".join(c.spec.name for c in problem.coordinates if c.source == "header")
            + " at the header values"
        )
    names = [c.name for c in law_coords]
    bounds = dict(zip(problem.names, problem.prior.bounds, strict=True))
    held = {s.name: problem.value_of(s.name) for s in problem.law.specs if s.role == "header"}
    prior_box = []
    for c in law_coords:
        lo, hi = bounds[c.name]
        if not (math.isfinite(lo) and math.isfinite(hi)):
            lo, hi = (c.spec.to_sampled(v) for v in c.spec.search_range)
        prior_box.append((c.name, float(lo), float(hi)))
    log.info("law %s: stop-start surrogate over the prior box", problem.law.key)
    coarse = {
        id(o): o.with_surrogate(problem.law, held, [prior_box], [SURROGATE_PRIOR_SHAPE])
        for o in stops
    }
    swap = [coarse.get(id(o), o) for o in problem.observables]
    center, half = _posterior_region(problem, problem.with_observables(swap), names, fit)
    fine_box, shape, around = [], [], []
    for (name, lo, hi), x, h in zip(prior_box, center, half, strict=True):
        a, b = max(x - h, lo), min(x + h, hi)
        fine_box.append((name, a, b))
        n = math.ceil((b - a) / SURROGATE_SPACING) + 1
        shape.append(min(max(n, SURROGATE_NODES[0]), SURROGATE_NODES[1]))
        h = max(SURROGATE_AROUND[0], h)
        around.append((name, max(x - h, lo), min(x + h, hi)))
    log.info(
        "law %s: stop-start surrogate over the posterior region (%s) and around it",
        problem.law.key,
        ", ".join(f"{n} in [{a:.4g}, {b:.4g}]" for n, a, b in fine_box),
    )
    # the prior-box table of the search is the coarsest tier: it is not built again
    boxes = [fine_box, around]
    shapes = [tuple(shape), (SURROGATE_AROUND[1],) * 2]
    densities = [SURROGATE_FINE_DENSITY, (ONSET_PER_EFOLD, ONSET_PER_UNIT)]
    if SURROGATE_AROUND[1] == 0:
        del boxes[1], shapes[1], densities[1]
    tiered = {
        id(o): o.with_surrogate(
            problem.law, held, boxes, shapes, densities=densities, coarser=coarse[id(o)].surrogate
        )
        for o in stops
    }
    return problem.with_observables([tiered.get(id(o), o) for o in problem.observables])


def _posterior_region(exact: Problem, coarse: Problem, names, fit) -> tuple[list, list]:
    """Centre and half-widths, in the coordinates ``names``, of the posterior region.

    The best mode of a global search on ``coarse`` (stop-start from the prior-box table)
    is polished on ``exact`` (stop-start simulated); the half-widths are
    :data:`SURROGATE_SIGMAS` standard deviations from the Hessian of the exact
    log-posterior there (within :data:`SURROGATE_HALF_WIDTH`).
    """
    from scipy.optimize import minimize

    from calib.optimize import PosteriorDensity, find_modes

    prior = exact.prior
    extra = _start_point(exact, fit)[None, :] if fit is not None else None
    search = find_modes(
        PosteriorDensity(coarse, prior),
        prior,
        rng=np.random.default_rng(20261215),
        n_starts=4,
        n_candidates=256,
        maxiter=80,
        extra_starts=extra,
        max_local_evaluations=600,
    )
    # only the stop-start part is made exact here: the rest predicts as in the posterior
    density = PosteriorDensity(
        exact.with_observables(
            [o.exact() if o.name == "stop_start" else o for o in exact.observables]
        ),
        prior,
    )
    lo, hi = prior.bounds.T

    def objective(x):
        if np.any(x <= lo) or np.any(x >= hi):
            return 1e300
        value = float(density(x[None, :])[0])
        return -value if math.isfinite(value) else 1e300

    candidates = [np.asarray(m.location, float) for m in search.modes[:3]]
    best = None
    for x0 in candidates:
        res = minimize(
            objective,
            x0,
            method="Nelder-Mead",
            options={"xatol": 1e-6, "fatol": 1e-6, "maxfev": 600},
        )
        if best is None or res.fun < best.fun:
            best = res
    x = np.asarray(best.x, float)
    index = [exact.names.index(n) for n in names]
    sigma = np.full(len(names), SURROGATE_HALF_WIDTH[1] / SURROGATE_SIGMAS)
    hessian = _hessian(objective, x)
    if hessian is not None:
        try:
            cov = np.linalg.inv(hessian)
            d = np.diag(cov)[index]
            if np.all(d > 0):
                sigma = np.sqrt(d)
        except np.linalg.LinAlgError:
            pass
    half = np.clip(SURROGATE_SIGMAS * sigma, *SURROGATE_HALF_WIDTH)
    return list(x[index]), list(half)


def _hessian(objective, x: np.ndarray, step: float = 1e-3) -> np.ndarray | None:
    """Central-difference Hessian of ``objective`` (a negative log-density) at ``x``."""
    n = x.size
    f0 = objective(x)
    hess = np.empty((n, n))
    e = np.eye(n) * step
    for i in range(n):
        for j in range(i, n):
            if i == j:
                v = (objective(x + e[i]) - 2 * f0 + objective(x - e[i])) / step**2
            else:
                v = (
                    objective(x + e[i] + e[j])
                    - objective(x + e[i] - e[j])
                    - objective(x - e[i] + e[j])
                    + objective(x - e[i] - e[j])
                ) / (4 * step**2)
            hess[i, j] = hess[j, i] = v
    return hess if np.all(np.isfinite(hess)) else None


def _start_point(problem: Problem, fit: StageFit | None) -> np.ndarray:
    values = {}
    if fit is not None:
        values = {name: est.value for name, est in fit.parameters.items()}
        if fit.noise is not None:
            values["noise"] = max(fit.noise or 0.03, 1e-3)
    for c in problem.coordinates:
        if c.spec.name not in values and c.source == "nuisance":
            values[c.spec.name] = 0.03 if c.spec.name == "noise" else _middle(problem, c)
    x0 = problem.coordinates_of(values)
    lo, hi = problem.prior.bounds.T
    span = np.where(np.isfinite(hi - lo), hi - lo, np.abs(x0) + 1.0)
    return np.clip(x0, lo + 1e-6 * span, hi - 1e-6 * span)


def _middle(problem: Problem, coordinate) -> float:
    lo, hi = coordinate.spec.search_range
    return math.sqrt(lo * hi) if coordinate.spec.scale == "log" else 0.5 * (lo + hi)


@dataclass(frozen=True)
class _LawTask:
    """One law's Bayesian stage, as a picklable job for a worker process."""

    key: str
    problem: Problem
    fit: StageFit | None
    settings: FitSettings
    rng: np.random.Generator
    out: Path | None
    prepared: bool = False
    warnings: tuple[str, ...] = ()

    def prepare(self) -> _LawTask:
        """The task with its posterior's problem (:func:`_bayes_problem`: the stop-start
        surrogates), built where the task runs, so that with ``--workers`` each law's
        surrogates are built on its own worker."""
        if self.prepared:
            return self
        notes: list[str] = []
        problem = _bayes_problem(self.problem, self.fit, notes.append)
        return replace(self, problem=problem, prepared=True, warnings=tuple(notes))


def _run_task(task: _LawTask, progress=None, pool=None) -> _Outcome:
    task = task.prepare()
    outcome = _posterior_and_evidence(
        task.key, task.problem, task.fit, task.settings, task.rng, task.out, progress, pool
    )
    outcome.warnings[:0] = task.warnings
    return outcome


def _bayes_pool(settings: FitSettings, problems: dict[str, Problem]):
    """The Bayesian stage's pool, started before the estimators: spawned workers import
    calib (seconds) while this process fits the laws by least squares."""
    from calib.bayes import make_pool

    workers = resolve_workers(settings, len(problems)) if settings.posterior else None
    return make_pool(workers, settings.scheduler, initializer=_worker_start)


def _worker_start() -> None:
    """Initializer of the Bayesian stage's workers: it lives here so that a worker
    imports this module (what the laws' tasks need) as it starts, not with its first
    task."""
    from calib.simulation.threads import one_thread_worker

    one_thread_worker()


def _bayes(run: _Run, data: _Data, problems: dict[str, Problem], progress, pool) -> None:
    """Posteriors and evidence of every law, then the Bayes factor of every pair.

    With ``--workers N`` (or ``auto``, or a dask scheduler) and several laws, the laws
    run side by side, one per worker: each is a whole job (tens of seconds), so the
    overhead of a process is nothing beside it. Each law's result is saved as soon as
    it is in, whatever the order they finish in; the workers' progress comes back to
    ``progress``. With one law, the ensemble's walkers are split over the workers only
    when one likelihood call is expensive (a simulated observable); an emulated
    likelihood costs microseconds, less than sending walkers to a process.
    """
    from calib.bayes import bayes_factor

    rng = np.random.default_rng(run.settings.seed)
    tasks = []
    for (key, problem), child in zip(problems.items(), rng.spawn(len(problems)), strict=True):
        est = run.estimates.get(key)
        fit = est["simulation"] if est is not None else None
        tasks.append(_LawTask(key, problem, fit, run.settings, child, run.out))
    size = getattr(pool, "size", 1)
    if size > 1 and len(tasks) > 1:
        log.info("%d laws in parallel on %d workers", len(tasks), size)
        before = _Collected.of(run)
        done: dict[int, _Outcome] = {}
        with pool.relay(progress) as callback:
            jobs = [(i, task, callback) for i, task in enumerate(tasks)]
            for i, outcome in pool.imap_unordered(_run_indexed, jobs):
                done[i] = outcome
                _collect(run, tasks[i].key, outcome)  # saved (and warned) at once
                run.save()
        # the same results in the laws' order, whatever order they finished in
        before.restore(run)
        for i in sorted(done):
            _collect(run, tasks[i].key, done[i], quiet=True)
    else:
        for task in tasks:
            task = task.prepare()
            walker_pool = pool if size > 1 and _expensive(task) else None
            _collect(run, task.key, _run_task(task, progress, walker_pool))
            run.save()
    evidences = {
        t.key: (run.models[t.key].log_evidence, run.models[t.key].log_evidence_err) for t in tasks
    }
    keys = list(evidences)
    for a, b in itertools.combinations(keys, 2):
        bf = bayes_factor(evidences[b], evidences[a], name_a=b, name_b=a)
        run.bayes_factors[bayes_factor_key(b, a)] = BayesFactorRecord(
            bf.log_bayes_factor, bf.error, bf.wording, bf.favoured
        )


def resolve_workers(settings: FitSettings, n_laws: int) -> int | None:
    """Worker processes for the Bayesian stage: ``settings.workers``, where ``"auto"`` is
    one per law up to the CPUs this process may use (serial for one law: its walkers
    are split only when asked for explicitly)."""
    from calib.bayes.parallel import available_cpus

    if settings.workers != "auto":
        return settings.workers
    if settings.scheduler not in (None, "local"):  # a running cluster's own workers
        return None
    n = min(available_cpus(), n_laws)
    return n if n > 1 else None


def _run_indexed(job) -> tuple[int, _Outcome]:
    """(index, outcome) of one law's task on a worker, its progress relayed."""
    i, task, progress = job
    return i, _run_task(task, progress)


#: a likelihood call slower than this (s, for a whole ensemble) is split over workers
EXPENSIVE_CALL = 2e-3


def _expensive(task: _LawTask) -> bool:
    """Whether one vectorised likelihood call on an ensemble is worth a pool round trip."""
    import time

    problem = task.problem
    draws = problem.prior.sample(np.random.default_rng(0), task.settings.walkers // 2)
    problem(draws)  # compile / load caches first
    t0 = time.perf_counter()
    problem(draws)
    return time.perf_counter() - t0 > EXPENSIVE_CALL


def _collect(run: _Run, key: str, outcome: _Outcome, quiet: bool = False) -> None:
    """One law's outcome into the run; its warnings are issued (``quiet``: only recorded,
    for outcomes warned about before)."""
    run.models[key] = outcome.model
    run.samples[key] = outcome.samples
    if outcome.draws is not None:
        run.draws[key] = outcome.draws
    run.predictive |= outcome.predictive
    for i, cols in outcome.records.items():
        shared = {k: v for k, v in cols.items() if k in RECORD_DATA_COLUMNS}
        run.records.setdefault(i, dict(shared))
        run.records[i] |= {f"{key} {k}": v for k, v in cols.items() if k not in shared}
    for w in outcome.warnings:
        if not quiet:
            run.warn(w)
        elif w not in run.warnings:
            run.warnings.append(w)


@dataclass(frozen=True)
class _Collected:
    """What the Bayesian stage adds to a run, as it was before (to collect again)."""

    models: dict
    samples: dict
    predictive: dict
    records: dict
    warnings: list
    draws: dict = field(default_factory=dict)

    @classmethod
    def of(cls, run: _Run) -> _Collected:
        return cls(
            dict(run.models),
            dict(run.samples),
            dict(run.predictive),
            {i: dict(c) for i, c in run.records.items()},
            list(run.warnings),
            dict(run.draws),
        )

    def restore(self, run: _Run) -> None:
        run.models = dict(self.models)
        run.samples = dict(self.samples)
        run.draws = dict(self.draws)
        run.predictive = dict(self.predictive)
        run.records = {i: dict(c) for i, c in self.records.items()}
        run.warnings = list(self.warnings)


@dataclass
class _Outcome:
    """What one law's Bayesian stage returns (small enough to come back from a worker)."""

    model: ModelResult
    samples: dict[str, np.ndarray]
    warnings: list[str]
    predictive: dict[str, np.ndarray]
    records: dict[int, dict[str, np.ndarray]] = field(default_factory=dict)
    #: the posterior as chains x draws (calib.io.posterior.PosteriorDraws), or None
    draws: Any = None


#: the columns of a record's curves that are data (shared by the laws)
RECORD_DATA_COLUMNS = ("t [s]", "load_point [m]", "mu")


#: independent posterior ensembles per law (split-R-hat needs at least two)
N_ENSEMBLES = 2


def _posterior_and_evidence(key, problem, fit, settings, rng, out, progress, pool) -> _Outcome:
    """One law's posterior, evidence, convergence checks, summary, samples and bands.

    Before anything local, the whole prior box is searched for modes
    (:func:`calib.optimize.find_modes`); :data:`N_ENSEMBLES` independent emcee ensembles
    start overdispersed around the modes that hold mass; the evidence ladder runs
    beside them; the checks of :mod:`calib.bayes.diagnostics` (split-R-hat across the
    ensembles, effective sample size, per-walker acceptance, the ladder's beta = 1 rung
    against the chains, the modes visited, the best fit inside the intervals, the
    evidence estimates against each other) decide "converged".
    """
    from calib.bayes import laplace_evidence
    from calib.bayes.draws import posterior_draws
    from calib.io.posterior import posterior_name, write_posterior
    from calib.optimize import PosteriorDensity, find_modes, overdispersed_starts

    x0 = _start_point(problem, fit)
    post_rng, ev_rng, mode_rng, start_rng = rng.spawn(4)
    density = PosteriorDensity(problem, problem.prior)
    economical = evidence_method(problem, settings) == "importance"
    log.info("law %s: global search for the posterior's modes", key)
    search = find_modes(
        density,
        problem.prior,
        rng=mode_rng,
        extra_starts=np.atleast_2d(x0),
        **(ECONOMICAL_SEARCH if economical else {}),
    )
    starts = overdispersed_starts(
        search,
        density,
        problem.prior,
        n_ensembles=N_ENSEMBLES,
        nwalkers=settings.walkers,
        rng=start_rng,
    )
    moves = _laplace_moves(search) if economical else None
    runs = _ensembles(key, problem, starts, settings, post_rng, out, progress, pool, moves)
    if economical:
        ev = _importance(key, problem, runs, ev_rng)
        lap = _search_laplace(problem, search)
    else:
        ev = _evidence(key, problem, x0, settings, ev_rng, out, progress, pool)
        lap = laplace_evidence(problem, problem.prior, search.best.location, vectorize=True)
    nested = None if economical else _nested(key, problem, ev, mode_rng)
    pooled = _Pooled.of(runs)
    exact = _exact_check(problem, pooled, post_rng)
    best_x = _best_point(density, search, lap, pooled)
    report, evidence_note = _convergence(runs, ev, lap, search, density, best_x)
    notes = [] if report.converged else [f"law {key}: NOT converged: {report.message}"]
    if evidence_note:
        notes.append(f"law {key}: {evidence_note}")
    if exact is not None and exact["max_abs_difference"] > EXACT_TOLERANCE:
        notes.append(
            f"law {key}: the fast likelihood differs from the exact one (no emulator or "
            f"surrogate) by up to {exact['max_abs_difference']:.2g} nats at posterior draws; "
            "ln Z is corrected by "
            + format_measurement(
                exact["log_evidence_correction"], exact["log_evidence_correction_err"], "nats"
            )
        )
    model, extra_notes = _model_result(
        key, problem, pooled, runs, ev, lap, best_x, report, search, exact, nested
    )
    notes += extra_notes
    draws = posterior_draws(key, problem, runs, seed=settings.seed)
    if out is not None:
        _write_samples(out / f"samples_{key}.csv", problem, pooled)
        if draws is not None:
            write_posterior(out / posterior_name(key), draws)
    phys = _physical_samples(problem, pooled.samples)
    records = _record_curves(problem, pooled, best_x, rng)
    predictive = _predictive(key, problem, pooled, fit, rng)
    return _Outcome(model, phys, notes, predictive, records, draws)


def _record_curves(problem: Problem, post, best_x, rng, n_draws: int = 200) -> dict:
    """Each observable's report columns (friction records: data, best fit, band), by the
    observable's rank (from 1) among those that have them."""
    idx = rng.choice(post.samples.shape[0], size=min(n_draws, post.samples.shape[0]), replace=False)
    draws = problem.physical(post.samples[idx])
    best = {k: float(v[0]) for k, v in problem.physical(best_x[None, :]).items()}
    out = {}
    for o in problem.observables:
        cols = o.predictive(problem.law, best, draws)
        if cols is not None:
            out[len(out) + 1] = cols
    return out


#: the global mode search where every evaluation simulates (economical: fewer local
#: optimisations and generations; the least-squares fit, already searched globally, is
#: one of the starts)
ECONOMICAL_SEARCH = {
    "n_starts": 3,
    "n_candidates": 256,
    "maxiter": 60,
    "max_local_evaluations": 1500,
}


def _laplace_moves(search):
    """The stretch move mixed with independence proposals from the best mode's Laplace
    approximation (:mod:`calib.bayes.moves`), or None (stretch only) without one."""
    from calib.bayes.moves import laplace_moves

    best = search.best
    if best.unit_covariance is None:
        return None
    u = np.asarray(best.unit_location, float)
    eps = 1e-6
    jac = np.array(
        [
            (
                search.box.from_unit((u + eps * e)[None, :])[0]
                - search.box.from_unit((u - eps * e)[None, :])[0]
            )[i]
            / (2 * eps)
            for i, e in enumerate(np.eye(u.size))
        ]
    )
    cov = best.unit_covariance * np.outer(jac, jac)
    return laplace_moves(np.asarray(best.location, float), cov)


def _search_laplace(problem: Problem, search):
    """The Laplace estimate of the global search's best mode (its Hessian, its mass),
    in the form of :func:`calib.bayes.laplace_evidence`'s result: no second optimisation
    where every evaluation simulates."""
    from calib.bayes import LaplaceResult

    best = search.best
    x = np.asarray(best.location, float)
    ok = best.log_mass is not None
    return LaplaceResult(
        best.log_mass,
        x,
        float(best.log_density),
        float(np.asarray(problem(x[None, :]))[0]),
        np.full((x.size, x.size), np.nan),
        ok,
        "Laplace approximation at the best mode of the global search"
        if ok
        else "the best mode's Hessian is not positive definite: no Laplace estimate",
    )


def _ensembles(key, problem, starts, settings, rng, out, progress, pool, moves=None) -> list:
    """The posterior ensembles, each from its own overdispersed start."""
    from calib.bayes import sample_posterior

    runs = []
    for i, (start, child) in enumerate(zip(starts, rng.spawn(len(starts)), strict=True)):
        group = f"{key}/posterior" if i == 0 else f"{key}/posterior_{i}"
        log.info(
            "law %s: posterior ensemble %d/%d (emcee, %d walkers)",
            key,
            i + 1,
            len(starts),
            settings.walkers,
        )
        runs.append(
            sample_posterior(
                problem,
                problem.prior,
                start,
                rng=child,
                nwalkers=settings.walkers,
                max_steps=settings.max_steps,
                n_tau=settings.n_tau,
                backend_path=None if out is None else out / chains_name(key),
                backend_group=group,
                resume=settings.resume,
                progress=progress,
                progress_label=f"law {key} posterior {i + 1}/{len(starts)}",
                pool=pool,
                vectorize=True,
                moves=moves,
            )
        )
    return runs


def _evidence(key, problem, x0, settings, rng, out, progress, pool):
    """ln Z by thermodynamic integration over the power-posterior ladder."""
    from calib.bayes import thermodynamic_integration

    log.info("law %s: evidence (%d temperatures)", key, settings.temperatures)
    # the ladder's checkpoint (all rungs' chains, ~100 MB) only serves --resume: it is
    # removed once the evidence is done; its results go to summary.json
    ladder_file = None if out is None else out / f"ladder_{key}.h5"
    ev = thermodynamic_integration(
        problem,
        problem.prior,
        x0,
        rng=rng,
        n_temperatures=settings.temperatures,
        exponent=settings.exponent,
        nwalkers=settings.walkers,
        max_steps=settings.max_steps,
        n_tau=settings.n_tau,
        backend_path=ladder_file,
        backend_group=f"{key}/evidence",
        resume=settings.resume,
        progress=progress,
        progress_label=f"law {key} evidence",
        pool=pool,
        vectorize=True,
    )
    if ladder_file is not None:
        ladder_file.unlink(missing_ok=True)
    return ev


def evidence_method(problem: Problem, settings: FitSettings) -> str:
    """'ladder' or 'importance' (see :class:`FitSettings`)."""
    if settings.evidence != "auto":
        return settings.evidence
    return "importance" if any(o.simulates for o in problem.observables) else "ladder"


def _importance(key, problem, runs, rng):
    """ln Z by importance sampling, one Student-t proposal per posterior ensemble."""
    from calib.bayes.importance import importance_evidence

    log.info("law %s: evidence by importance sampling", key)
    return importance_evidence(problem, problem.prior, [r.samples for r in runs], rng)


@dataclass(frozen=True)
class _Pooled:
    """The draws of every ensemble together (what the summary and the bands use)."""

    samples: np.ndarray
    log_likelihood: np.ndarray
    log_prior: np.ndarray

    @classmethod
    def of(cls, runs) -> _Pooled:
        return cls(
            np.concatenate([r.samples for r in runs]),
            np.concatenate([r.log_likelihood for r in runs]),
            np.concatenate([r.log_prior for r in runs]),
        )


def _best_point(density, search, lap, pooled) -> np.ndarray:
    """The highest posterior density found anywhere: the draws, the mode search, Laplace."""
    candidates = [
        pooled.samples[int(np.argmax(pooled.log_likelihood + pooled.log_prior))],
        np.asarray(search.best.location, float),
    ]
    if lap.x_map is not None and np.all(np.isfinite(lap.x_map)):
        candidates.append(np.asarray(lap.x_map, float))
    values = density(np.array(candidates))
    return candidates[int(np.argmax(values))]


def _convergence(runs, ev, lap, search, density, best_x):
    """The convergence report, and a note when Laplace disagrees with the others.

    Thermodynamic integration and stepping stone estimate the same ln Z from the same
    ladder: their disagreement beyond the errors fails convergence. Laplace assumes a
    single Gaussian mode; its disagreement is reported, not counted against the chains.
    """
    from calib.bayes import diagnostics as dg

    estimates = _evidence_estimates(ev, lap)
    report = dg.assess_convergence(
        runs,
        ladder_posterior=getattr(ev, "posterior", None),
        evidence=estimates[:-1] if lap is not None else estimates,
        modes=search,
        best_fit=best_x,
        best_fit_log_density=float(density(best_x[None, :])[0]),
    )
    laplace = dg.check_evidence_agreement(estimates)
    note = "" if laplace.passed else laplace.message
    return report, note


def _evidence_estimates(ev, lap):
    """The estimates checked against each other: the ladder's two (TI, stepping stone)
    or one per importance-sampling proposal; Laplace last."""
    from calib.bayes import diagnostics as dg
    from calib.bayes.importance import ImportanceEvidence

    if not isinstance(ev, ImportanceEvidence):
        return dg.evidence_estimates(ev, lap)
    out = [
        dg.EvidenceEstimate(f"importance sampling (proposal {i + 1})", e.log_evidence, e.error)
        for i, e in enumerate(ev.estimates)
    ]
    if lap is not None:
        out.append(dg.EvidenceEstimate("Laplace", lap.log_evidence, None, dg.LAPLACE_ASSUMPTION))
    return tuple(out)


#: posterior draws at which the fast likelihood is checked against the exact one
EXACT_DRAWS = 32
#: a difference beyond this (nats) is corrected in ln Z and reported as a warning
EXACT_TOLERANCE = 0.1


def _exact_check(problem: Problem, pooled, rng) -> dict | None:
    """The fast likelihood (emulator, surrogate) against the exact one at posterior draws.

    delta = ln L_exact - ln L_fast at :data:`EXACT_DRAWS` random posterior draws. The
    evidence under the exact likelihood is Z_fast E_post[exp(delta)] (importance
    sampling from the fast posterior): ``log_evidence_correction`` is ln of that mean,
    with its standard error; ``weights_ess`` is the effective sample size of the
    importance weights (1 = no correction of the posterior). None when the problem has
    no fast approximation.
    """
    exact = problem.with_observables([o.exact() for o in problem.observables])
    if all(a is b for a, b in zip(exact.observables, problem.observables, strict=True)):
        return None
    idx = rng.choice(
        pooled.samples.shape[0], size=min(EXACT_DRAWS, pooled.samples.shape[0]), replace=False
    )
    x = pooled.samples[idx]
    delta = np.asarray(exact(x), float) - np.asarray(problem(x), float)
    finite = delta[np.isfinite(delta)]
    if finite.size == 0:
        return {
            "draws": int(idx.size),
            "max_abs_difference": float("inf"),
            "log_evidence_correction": 0.0,
            "log_evidence_correction_err": float("inf"),
            "weights_ess": 0.0,
        }
    shift = float(np.max(finite))
    w = np.exp(finite - shift)
    mean = float(np.mean(w))
    correction = shift + math.log(mean)
    err = float(np.std(w, ddof=1) / (mean * math.sqrt(w.size))) if w.size > 1 else math.inf
    ess = float(np.sum(w) ** 2 / np.sum(w * w) / w.size)
    return {
        "draws": int(idx.size),
        "max_abs_difference": float(np.max(np.abs(finite))),
        "log_evidence_correction": correction,
        "log_evidence_correction_err": err,
        "weights_ess": ess,
    }


#: live points of the nested-sampling cross-check of ln Z (its error ~ sqrt(H / n))
NESTED_LIVE = 200
#: the nested and ladder estimates disagree beyond this many combined standard errors
NESTED_AGREEMENT = 3.0


def _nested(key, problem: Problem, ev, rng) -> dict:
    """ln Z by nested sampling (:func:`calib.bayes.nested_sampling`) and its agreement
    with thermodynamic integration: a second method that does not use the ladder."""
    from calib.bayes import nested_sampling

    log.info("law %s: evidence by nested sampling (dynesty, %d live points)", key, NESTED_LIVE)
    ns = nested_sampling(problem, problem.prior, rng=rng, n_live=NESTED_LIVE)
    values = (ns.log_evidence, ns.error, ev.log_evidence, ev.error)
    combined = math.hypot(ns.error, ev.error)
    if all(math.isfinite(v) for v in values) and combined > 0:
        sigmas = abs(ns.log_evidence - ev.log_evidence) / combined
        agree = bool(sigmas <= NESTED_AGREEMENT)
    else:  # one of them gave no estimate or no error: nothing was compared
        sigmas, agree = math.nan, None
    return {
        "log_evidence": ns.log_evidence,
        "error": ns.error,
        "information": ns.information,
        "n_live": ns.n_live,
        "n_calls": ns.n_calls,
        "seconds": ns.seconds,
        "message": ns.message,
        "thermodynamic_minus_nested": ev.log_evidence - ns.log_evidence,
        "combined_error": combined,
        "agree": agree,
        "sigmas": sigmas,
    }


def _model_result(
    key, problem, pooled, runs, ev, lap, best_x, report, search, exact=None, nested=None
):
    """The typed summary of one law's posterior and evidence (and notes for the user)."""
    from calib.bayes import bic_evidence

    params = _posterior_parameters(problem, pooled, best_x)
    max_ll = float(max(np.max(pooled.log_likelihood), float(problem(best_x))))
    converged = bool(report.converged and ev.converged and all(r.converged for r in runs))
    extra = {"convergence": report.to_dict(), "modes": search.to_dict(), "ensembles": len(runs)}
    notes = []
    if nested is not None:
        extra["nested_sampling"] = nested
        notes += _nested_notes(key, ev, nested)
    log_z, log_z_err = ev.log_evidence, ev.error
    if exact is not None:
        extra["exact_likelihood_check"] = exact
        if exact["max_abs_difference"] > EXACT_TOLERANCE:
            log_z = ev.log_evidence + exact["log_evidence_correction"]
            log_z_err = math.hypot(ev.error, exact["log_evidence_correction_err"])
    diag = problem.diagnostics(pooled.samples)
    notes += _surrogate_notes(key, problem, pooled, diag, extra)
    if not all(r.converged for r in runs) or not ev.converged:
        notes.append(
            f"law {key}: the sampler did NOT converge ("
            + "; ".join([r.message for r in runs] + [ev.message])
            + ")"
        )
    tau = np.max([r.autocorr_time for r in runs], axis=0)
    model = ModelResult(
        parameters=params,
        log_evidence=log_z,
        log_evidence_err=log_z_err,
        chi2=problem.chi2(best_x),
        n_data=problem.n_data,
        likelihood_parts=problem.parts,
        converged=converged,
        diagnostics=Diagnostics(
            acceptance_fraction=float(np.mean([r.acceptance_fraction for r in runs])),
            autocorr_time=dict(zip(problem.names, map(float, tau), strict=True)),
            n_steps=int(sum(r.n_steps for r in runs)),
            chain_over_tau=float(min(r.chain_over_tau for r in runs)),
            message="; ".join(r.message for r in runs),
            evidence_message=ev.message,
            emulator_points_outside_table=int(diag.get("emulator_points_outside_table", 0)),
            extra=extra,
        ),
        evidence=_evidence_record(
            ev, lap, bic_evidence(max_ll, problem.ndim, problem.n_data), nested
        ),
    )
    return model, notes


def _posterior_parameters(problem: Problem, pooled, best_x) -> dict[str, PosteriorParameter]:
    """Median, 95 % interval and best fit of every sampled parameter, in its own units."""
    phys = _physical_samples(problem, pooled.samples)
    best = _physical_samples(problem, best_x[None, :])
    units = {c.spec.name: c.spec.unit for c in problem.coordinates}
    params = {}
    for name, values in phys.items():
        q = np.quantile(values, [0.025, 0.5, 0.975])
        params[name] = PosteriorParameter(
            units.get(name, ""), float(q[1]), float(q[0]), float(q[2]), float(best[name][0])
        )
    return params


def _nested_notes(key, ev, nested: dict) -> list[str]:
    """What the user must read about nested sampling beside thermodynamic integration:
    ln Z unchecked, not compared, or the two disagreeing."""
    by_nested = format_measurement(nested["log_evidence"], nested["error"], "")
    if not math.isfinite(ev.log_evidence):
        return [
            f"law {key}: thermodynamic integration gave no ln Z (the ladder did not "
            f"converge); nested sampling gives {by_nested}, unchecked by a second method"
        ]
    if nested["agree"] is None:
        return [
            f"law {key}: nested sampling gives {by_nested}; not compared with "
            "thermodynamic integration (one of them has no error estimate)"
        ]
    if not nested["agree"]:
        return [
            f"law {key}: ln Z by thermodynamic integration "
            + format_measurement(ev.log_evidence, ev.error, "")
            + f" and by nested sampling {by_nested}"
            + f" differ by {nested['sigmas']:.1f} combined standard errors"
        ]
    return []


def _surrogate_notes(key, problem: Problem, pooled, diag, extra: dict) -> list[str]:
    """The stop-start surrogate's error at the posterior median (into ``extra``), and a
    note when it exceeds a third of the data's noise."""
    notes = []
    for o in problem.observables:
        if o.name == "stop_start" and o.surrogate is not None:
            med = problem.physical(np.median(pooled.samples, axis=0)[None, :])
            error = o.surrogate_error(problem.law, {k: float(v[0]) for k, v in med.items()})
            extra["stop_start_surrogate_error"] = error
            extra["stop_start_outside_box"] = diag.get("stop_start_outside_box", 0)
            noise = float(np.median(o.spike_err)) / float(np.max(o.spike))
            if error > noise / 3:
                notes.append(
                    f"law {key}: the stop-start surrogate differs from direct simulation by "
                    f"{100 * error:.2g} % of the largest spike at the posterior median (the "
                    f"data's noise is {100 * noise:.2g} %): its grid is too coarse there"
                )
    return notes


def _evidence_record(ev, lap, bic, nested=None) -> EvidenceEstimates:
    from calib.bayes.importance import ImportanceEvidence

    ns = None if nested is None else ValueWithError(nested["log_evidence"], nested["error"])

    if isinstance(ev, ImportanceEvidence):
        return EvidenceEstimates(
            laplace=lap.log_evidence,
            bic=bic,
            importance=ValueWithError(ev.log_evidence, ev.error),
            importance_details=ev.to_dict(),
            nested=ns,
            method="importance sampling",
        )
    return EvidenceEstimates(
        laplace=lap.log_evidence,
        bic=bic,
        thermodynamic=ThermodynamicEvidence(
            ev.log_evidence, ev.error, ev.mc_error, ev.discretisation_error
        ),
        stepping_stone=ValueWithError(ev.stepping_stone, ev.stepping_stone_error),
        ladder=Ladder(
            list(map(float, ev.betas)),
            list(map(float, ev.mean_log_likelihood)),
            list(map(float, ev.mean_log_likelihood_error)),
        ),
        nested=ns,
    )


def _physical_samples(problem: Problem, samples: np.ndarray) -> dict[str, np.ndarray]:
    return {
        c.spec.name: c.spec.from_sampled(samples[:, i]) for i, c in enumerate(problem.coordinates)
    }


def _write_samples(path, problem: Problem, post) -> None:
    from calib.atomic import write_columns

    cols = {}
    for i, c in enumerate(problem.coordinates):
        label = f"{c.spec.name} [{c.spec.unit}]" if c.spec.unit else c.spec.name
        cols[label] = c.spec.from_sampled(post.samples[:, i])
    cols["log_likelihood"] = post.log_likelihood
    write_columns(path, cols)


def _predictive(key: str, problem: Problem, post, fit, rng, n_draws: int = 300) -> dict:
    """Posterior-predictive V_c(k) bands and the closed-form curve at the refined fit
    (columns of predictive.csv)."""
    vc = next((o for o in problem.observables if o.name == "critical_velocity"), None)
    if vc is None:
        return {}
    k = np.geomspace(vc.k.min() / 1.5, vc.k.max() * 1.5, 60)
    idx = rng.choice(post.samples.shape[0], size=min(n_draws, post.samples.shape[0]), replace=False)
    values = problem.physical(post.samples[idx])
    cols = {"k [N/m]": k}
    # V_c(down) is the closed-form Hopf point (cheap); V_c(up) may need the simulation,
    # so its band is drawn where the data have upward sweeps
    directions = [("up", True)] if vc.up.any() else []
    for direction, up in [*directions, ("down", False)]:
        grid = vc.at(k, up)
        lo, mid, hi = np.quantile(
            grid.predict(problem.law, values, "simulation"), [0.025, 0.5, 0.975], axis=0
        )
        cols[f"Vc_{direction}_{key}_median [m/s]"] = mid
        cols[f"Vc_{direction}_{key}_q025 [m/s]"] = lo
        cols[f"Vc_{direction}_{key}_q975 [m/s]"] = hi
        if fit is not None:
            from calib.estimators import _LeastSquares

            at_fit = _LeastSquares(problem.with_observables([grid])).values(np.array([fit.x]))
            cols[f"Vc_{direction}_{key}_analytic [m/s]"] = grid.predict(
                problem.law, at_fit, "analytic"
            )[0]
    return cols
