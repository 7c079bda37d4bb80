"""Typed, versioned results: what ``calib fit`` writes and ``calib report`` reads.

Every result is a frozen dataclass. :meth:`FitResult.to_json` gives the
``summary.json`` document and :meth:`FitResult.from_json` reads it back (checking
``schema_version``); nothing else writes or parses that layout. Results are keyed by
law (``FrictionLaw.key``); every quantity is in SI units, and each parameter entry
states its unit.

JSON layout (schema 2)::

    schema_version, calib_version, command, seed, created, files[], warnings[], settings{}
    estimates.<law>.<stage>.<param> = {value, stderr, ci95}  (+ chi2, n_points, aic, ...)
    estimates.<law>.shift.<param>
    power_law, stop_start                                   (data-level estimates)
    models.<law>.parameters.<param> = {unit, median, q025, q975, best_fit}
    models.<law>.log_evidence, log_evidence_err, converged, evidence{}, diagnostics{}
    bayes_factors."<A>_vs_<B>" = {log, err, wording, favoured}

Floats that are not finite are written as ``null`` and read back as NaN.
"""

from __future__ import annotations

import dataclasses
import json
import math
import types
import typing
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from calib.atomic import to_jsonable
from calib.errors import CalibError

if TYPE_CHECKING:
    import numpy as np

SCHEMA_VERSION = 2


class ResultsError(CalibError):
    """A results document that cannot be read (wrong schema, wrong types)."""


# ----------------------------------------------------------------------------------------
# a small codec: dataclasses <-> JSON-compatible objects, driven by the type hints


def from_jsonable(tp: Any, data: Any, where: str = "summary") -> Any:
    """Rebuild an object of type ``tp`` from :func:`to_jsonable` output (validating types)."""
    origin = typing.get_origin(tp)
    args = typing.get_args(tp)
    if tp is Any:
        return data
    if origin in (typing.Union, types.UnionType):
        if data is None and type(None) in args:
            return None
        others = [a for a in args if a is not type(None)]
        errors = []
        for a in others:
            try:
                return from_jsonable(a, data, where)
            except ResultsError as exc:
                errors.append(str(exc))
        raise ResultsError(errors[0] if errors else f"{where}: unexpected null")
    if dataclasses.is_dataclass(tp):
        if not isinstance(data, dict):
            raise ResultsError(f"{where}: expected an object, got {type(data).__name__}")
        custom = getattr(tp, "_from_json", None)
        if custom is not None:
            return custom(data, where)
        hints = typing.get_type_hints(tp)
        kwargs = {}
        for f in dataclasses.fields(tp):
            if f.name in data:
                kwargs[f.name] = from_jsonable(hints[f.name], data[f.name], f"{where}.{f.name}")
            elif f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
                raise ResultsError(f"{where}: missing key {f.name!r}")
        return tp(**kwargs)  # type: ignore[operator]  # a dataclass type, not an instance
    if origin is dict:
        if not isinstance(data, dict):
            raise ResultsError(f"{where}: expected an object, got {type(data).__name__}")
        vt = args[1] if args else Any
        return {str(k): from_jsonable(vt, v, f"{where}.{k}") for k, v in data.items()}
    if origin in (list, tuple):
        if not isinstance(data, list):
            raise ResultsError(f"{where}: expected a list, got {type(data).__name__}")
        if origin is tuple and args and args[-1] is not Ellipsis:
            if len(args) != len(data):
                raise ResultsError(f"{where}: expected {len(args)} items, got {len(data)}")
            return tuple(
                from_jsonable(a, v, f"{where}[{i}]")
                for i, (a, v) in enumerate(zip(args, data, strict=True))
            )
        vt = args[0] if args else Any
        items = [from_jsonable(vt, v, f"{where}[{i}]") for i, v in enumerate(data)]
        return tuple(items) if origin is tuple else items
    if tp is float:
        if data is None:
            return math.nan
        if isinstance(data, bool) or not isinstance(data, int | float):
            raise ResultsError(f"{where}: expected a number, got {data!r}")
        return float(data)
    if tp is int:
        if isinstance(data, bool) or not isinstance(data, int):
            raise ResultsError(f"{where}: expected an integer, got {data!r}")
        return data
    if tp is bool:
        if not isinstance(data, bool):
            raise ResultsError(f"{where}: expected true or false, got {data!r}")
        return data
    if tp is str:
        if not isinstance(data, str):
            raise ResultsError(f"{where}: expected text, got {data!r}")
        return data
    raise ResultsError(f"{where}: unsupported type {tp!r}")


def _nan_pair() -> tuple[float, float]:
    return (math.nan, math.nan)


# ----------------------------------------------------------------------------------------
# estimators


@dataclass(frozen=True)
class Estimate:
    """A value with its standard error and a 95 % interval (SI units of its parameter)."""

    value: float
    stderr: float = math.nan
    ci95: tuple[float, float] = field(default_factory=_nan_pair)


@dataclass(frozen=True)
class EmulatorCheck:
    """The V_c(up) emulator against direct simulation at a fit's optimum."""

    max_relative_difference: float | None
    points_outside_table: int


@dataclass(frozen=True)
class StageFit:
    """One least-squares fit of a law's parameters (one stage of the estimators).

    ``parameters`` maps each fitted parameter to its estimate; ``x`` is the optimum in
    the fit's coordinates ``coordinates`` (log10 of log-scale parameters). ``noise`` is
    the noise scale fitted from the residuals when the data state no errors (relative
    for V_c tables); ``noise_label`` says what it is (from the observables).
    """

    stage: str
    parameters: dict[str, Estimate]
    noise: float | None
    chi2: float
    n_points: int
    aic: float
    bic: float
    correlations: dict[str, float] = field(default_factory=dict)
    flagged: tuple[str, ...] = ()
    notes: tuple[str, ...] = ()
    x: tuple[float, ...] = ()
    coordinates: tuple[str, ...] = ()
    emulator_check: EmulatorCheck | None = None
    noise_label: str = ""

    def __getitem__(self, name: str) -> Estimate:
        return self.parameters[name]

    _SCALARS = (
        "stage",
        "noise",
        "chi2",
        "n_points",
        "aic",
        "bic",
        "correlations",
        "flagged",
        "notes",
        "x",
        "coordinates",
        "emulator_check",
        "noise_label",
    )

    def _to_json(self) -> dict:
        out = {name: to_jsonable(est) for name, est in self.parameters.items()}
        out.update({k: to_jsonable(getattr(self, k)) for k in self._SCALARS})
        out["parameter_names"] = list(self.parameters)
        return out

    @classmethod
    def _from_json(cls, data: dict, where: str) -> StageFit:
        names = data.get("parameter_names")
        if not isinstance(names, list):
            raise ResultsError(f"{where}: missing key 'parameter_names'")
        params = {n: from_jsonable(Estimate, data.get(n), f"{where}.{n}") for n in names}
        hints = typing.get_type_hints(cls)
        kwargs = {
            k: from_jsonable(hints[k], data[k], f"{where}.{k}") for k in cls._SCALARS if k in data
        }
        return cls(parameters=params, **kwargs)


@dataclass(frozen=True)
class LawEstimates:
    """The estimator stages of one law ('analytic': closed forms; 'simulation')."""

    stages: dict[str, StageFit]
    shift: dict[str, float] = field(default_factory=dict)

    def __getitem__(self, stage: str) -> StageFit:
        return self.stages[stage]

    def _to_json(self) -> dict:
        return {
            **{k: to_jsonable(v) for k, v in self.stages.items()},
            "shift": to_jsonable(self.shift),
        }

    @classmethod
    def _from_json(cls, data: dict, where: str) -> LawEstimates:
        stages = {
            k: from_jsonable(StageFit, v, f"{where}.{k}") for k, v in data.items() if k != "shift"
        }
        shift = from_jsonable(dict[str, float], data.get("shift", {}), f"{where}.shift")
        return cls(stages, shift)


@dataclass(frozen=True)
class PowerLaw:
    """V_c ~ k^-gamma over a range of stiffnesses, with each law's local exponent
    -d ln V_c/d ln k at the geometric middle of the range (from its refined fit)."""

    gamma: Estimate
    k_range: tuple[float, float]
    n_points: int
    local_exponents: dict[str, float | None] = field(default_factory=dict)


@dataclass(frozen=True)
class StopStartEstimate:
    """Stop-start estimators of one table (SI): the onset tau_N of the stiction spike; tau
    from it via t* = tau_N (eq. 5, the paper's estimator); tau from it via the onset of
    the simulated protocol (``tau_from_onset``, with the measured ratio tau_N/t* there);
    and the fit of the simulated protocol to the spikes (``tau_simulation``, and
    ``alpha_simulation`` when alpha was fitted jointly; ``simulation_fit`` says which)."""

    path: str
    model: str
    onset_time: Estimate
    amplitude: float
    width_ln_time: float
    chi2_step: float
    tau_from_tstar: Estimate | None = None
    theta_at_stop: float | None = None
    tau_simulation: Estimate | None = None
    chi2_simulation: float | None = None
    tau_from_onset: Estimate | None = None
    onset_over_tstar: float | None = None
    alpha_simulation: Estimate | None = None
    simulation_fit: str = ""


@dataclass(frozen=True)
class StepRecord:
    """One velocity step or hold of a friction record, fitted on its own by least squares.

    ``window`` names the stage of ``estimates.<law>`` that holds the fit. ``a_minus_b``
    is, per law, the velocity dependence of steady friction across the step,
    (mu_ss(v_after) - mu_ss(v_before)) / ln(v_after / v_before), which is a - b for the
    aging and slip laws with one state variable (a - b - b2 with two), with its standard
    error from the fit's covariance; a hold has none.

    ``stage`` is the key of that stage ('' in files written before it was kept: then
    ``window``, or 'simulation' for a record of one step). ``number`` is what
    ``calib fit --steps`` takes (0 when unknown), ``first_row`` and ``end_row`` (exclusive)
    the record's rows (0-based) of the fit window, as ``calib extract`` gives them (-1
    when unknown); ``sigma_n`` the normal stress before the change (Pa, NaN without that
    column). ``k`` is, per law, the stiffness of the fit (1/m) with its error, and
    ``k_fitted`` whether it was fitted (else given: a header or ``--fix``).
    """

    path: str
    window: str
    kind: str
    v_before: float
    v_after: float
    t_change: float
    duration: float
    a_minus_b: dict[str, ValueWithError] = field(default_factory=dict)
    stage: str = ""
    number: int = 0
    first_row: int = -1
    end_row: int = -1
    sigma_n: float = math.nan
    k: dict[str, ValueWithError] = field(default_factory=dict)
    k_fitted: dict[str, bool] = field(default_factory=dict)


#: the columns of ``steps.csv`` (:meth:`FitResult.step_table`), as xlook's data_table
#: has them: rows are the fit window's (0-based, end exclusive), SI units
STEP_COLUMNS = (
    "step", "first_row", "end_row", "t", "v_before", "v_after", "sigma_n", "kind", "law",
    "mu0", "sigma_mu0", "a", "sigma_a", "b", "sigma_b", "Dc", "sigma_Dc",
    "a_minus_b", "sigma_a_minus_b", "k", "sigma_k", "k_fitted", "trend", "sigma_trend",
    "chi2", "n", "path", "window",
)  # fmt: skip


def _step_row(step: StepRecord, law: str, fit: StageFit) -> dict[str, Any]:
    """One row of :meth:`FitResult.step_table`."""
    row: dict[str, Any] = {
        "step": step.number,
        "first_row": step.first_row,
        "end_row": step.end_row,
        "t": step.t_change,
        "v_before": step.v_before,
        "v_after": step.v_after,
        "sigma_n": step.sigma_n,
        "kind": step.kind,
        "law": law,
    }
    for name in ("mu0", "a", "b", "Dc", "trend"):
        est = fit.parameters.get(name)
        row[name] = math.nan if est is None else est.value
        row[f"sigma_{name}"] = math.nan if est is None else est.stderr
    dep = step.a_minus_b.get(law)
    row["a_minus_b"] = math.nan if dep is None else dep.value
    row["sigma_a_minus_b"] = math.nan if dep is None else dep.err
    k = step.k.get(law)
    row["k"] = math.nan if k is None else k.value
    row["sigma_k"] = math.nan if k is None else k.err
    fitted = step.k_fitted.get(law)
    row["k_fitted"] = "" if fitted is None else ("fitted" if fitted else "given")
    row |= {"chi2": fit.chi2, "n": fit.n_points, "path": step.path, "window": step.window}
    return {c: row[c] for c in STEP_COLUMNS}


@dataclass(frozen=True)
class HoldValues:
    """A hold measured on one curve (SI): Delta mu_peak, Delta mu_min (``relaxation``)
    and the steady friction before the hold, each with its standard error (for a law,
    from the fit's covariance by the delta method)."""

    mu_steady: ValueWithError
    peak: ValueWithError
    relaxation: ValueWithError
    t_peak: float


@dataclass(frozen=True)
class HoldRecord:
    """One hold of a friction record (slide-hold-slide), measured on the data and on
    each law's least-squares fit of the record, as
    :func:`calib.analysis.healing.measure_holds` measures it.

    ``t_start`` is the record time of the hold's first sample (s), ``hold_time`` the hold
    (s), ``v_slide`` the load-point velocity of the slide before it (m/s); ``laws`` maps
    a law key to the same measurement on its predicted friction at the fitted parameters.
    """

    path: str
    t_start: float
    hold_time: float
    v_slide: float
    data: HoldValues
    laws: dict[str, HoldValues] = field(default_factory=dict)


@dataclass(frozen=True)
class HealingRecord:
    """The healing rate beta = d(Delta mu_peak)/d(log10 t_hold) of a record's holds, on
    the data (weighted least squares) and per law (on its fitted curve), per decade."""

    path: str
    n_holds: int
    data: ValueWithError
    laws: dict[str, ValueWithError] = field(default_factory=dict)


# ----------------------------------------------------------------------------------------
# posteriors and evidence


@dataclass(frozen=True)
class PosteriorParameter:
    """Marginal posterior of one parameter (SI): median, 95 % interval, best fit."""

    unit: str
    median: float
    q025: float
    q975: float
    best_fit: float


@dataclass(frozen=True)
class ValueWithError:
    """A value with its error."""

    value: float
    err: float


@dataclass(frozen=True)
class ThermodynamicEvidence:
    value: float
    err: float
    mc_err: float
    discretisation_err: float


@dataclass(frozen=True)
class Ladder:
    beta: list[float]
    mean_log_likelihood: list[float]
    err: list[float]


@dataclass(frozen=True)
class EvidenceEstimates:
    """ln Z by the adopted method, with the others beside it.

    ``method`` is 'thermodynamic integration' (the power-posterior ladder, with its
    stepping-stone estimate: ``thermodynamic``, ``stepping_stone``, ``ladder``) or
    'importance sampling' (from proposals fitted to the posterior ensembles:
    ``importance``, with per-proposal details in ``importance_details``); ``nested``:
    ln Z by nested sampling (dynesty), a second method independent of the ladder (None
    when it was not run). Laplace and BIC are approximations without errors, always
    given when they exist.
    """

    laplace: float | None
    bic: float | None
    thermodynamic: ThermodynamicEvidence | None = None
    stepping_stone: ValueWithError | None = None
    ladder: Ladder | None = None
    importance: ValueWithError | None = None
    importance_details: dict[str, Any] = field(default_factory=dict)
    nested: ValueWithError | None = None
    method: str = "thermodynamic integration"

    def estimates(self) -> list[tuple[str, float, float | None]]:
        """(method, ln Z, standard error or None) of every estimate recorded."""
        out: list[tuple[str, float, float | None]] = []
        if self.thermodynamic is not None:
            out.append(
                ("thermodynamic integration", self.thermodynamic.value, self.thermodynamic.err)
            )
        if self.stepping_stone is not None:
            out.append(("stepping stone", self.stepping_stone.value, self.stepping_stone.err))
        if self.importance is not None:
            out.append(("importance sampling", self.importance.value, self.importance.err))
        if self.nested is not None:
            out.append(("nested sampling", self.nested.value, self.nested.err))
        if self.laplace is not None:
            out.append(("Laplace", self.laplace, None))
        return out


@dataclass(frozen=True)
class Diagnostics:
    """Sampler diagnostics of one law's posterior and evidence."""

    acceptance_fraction: float
    autocorr_time: dict[str, float]
    n_steps: int
    chain_over_tau: float
    message: str
    evidence_message: str
    emulator_points_outside_table: int = 0
    extra: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class ModelResult:
    """Posterior, evidence and diagnostics of one law."""

    parameters: dict[str, PosteriorParameter]
    log_evidence: float
    log_evidence_err: float
    chi2: float
    n_data: int
    likelihood_parts: list[str]
    converged: bool
    diagnostics: Diagnostics
    evidence: EvidenceEstimates


@dataclass(frozen=True)
class BayesFactorRecord:
    """ln B of law A against law B, its error and Kass & Raftery's wording."""

    log: float
    err: float
    wording: str
    favoured: str


# ----------------------------------------------------------------------------------------
# provenance


@dataclass(frozen=True)
class HeaderRecord:
    value: Any
    error: float | None
    raw: str
    unit: str | None


@dataclass(frozen=True)
class FileRecord:
    """A data file of the run: where it was, its hash and kind, its headers."""

    path: str
    sha256: str
    kind: str
    n_rows: int
    metadata: dict[str, HeaderRecord] = field(default_factory=dict)
    si_copy: str | None = None


@dataclass(frozen=True)
class FitResult:
    """Everything ``calib fit`` found (the content of ``summary.json``)."""

    calib_version: str
    command: str
    seed: int
    created: str
    files: list[FileRecord] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)
    settings: dict[str, Any] = field(default_factory=dict)
    estimates: dict[str, LawEstimates] = field(default_factory=dict)
    power_law: PowerLaw | None = None
    stop_start: list[StopStartEstimate] = field(default_factory=list)
    models: dict[str, ModelResult] = field(default_factory=dict)
    bayes_factors: dict[str, BayesFactorRecord] = field(default_factory=dict)
    #: friction records: each step and hold fitted on its own
    steps: list[StepRecord] = field(default_factory=list)
    #: friction records: each hold (slide-hold-slide) and each record's healing rate
    holds: list[HoldRecord] = field(default_factory=list)
    healing: list[HealingRecord] = field(default_factory=list)
    schema_version: int = SCHEMA_VERSION
    #: posterior samples by law and parameter (SI), pooled over the ensembles; not in
    #: summary.json (:meth:`read` of a results directory reads them from samples_<law>.csv)
    posterior_samples: dict[str, dict[str, Any]] = field(
        default_factory=dict, repr=False, compare=False, metadata={"json": False}
    )
    #: per law, the posterior as chains x draws (:class:`calib.io.posterior.PosteriorDraws`,
    #: what posterior_<law>.nc holds); not in summary.json
    posterior_draws: dict[str, Any] = field(
        default_factory=dict, repr=False, compare=False, metadata={"json": False}
    )
    #: the results directory this result was fitted into or read from (None: in memory)
    directory: Path | None = field(
        default=None, repr=False, compare=False, metadata={"json": False}
    )

    @property
    def laws(self) -> list[str]:
        """Law keys of the run, in the order they were fitted."""
        seen = list(self.settings.get("models", [])) or list(self.estimates) or list(self.models)
        return [m for m in seen if m in self.estimates or m in self.models]

    def preferred(self) -> str | None:
        """The law with the largest evidence, or None before the Bayesian stage."""
        if not self.models:
            return None
        return max(self.models, key=lambda m: self.models[m].log_evidence)

    def replace(self, **changes) -> FitResult:
        return dataclasses.replace(self, **changes)

    def step_table(self) -> list[dict[str, Any]]:
        """One row per fitted step (or hold) and law, with :data:`STEP_COLUMNS` (what
        ``steps.csv`` holds): each from the step's own least-squares fit in
        ``estimates.<law>``; NaN where a law has no such parameter (or a hold no a - b)."""
        out = []
        for step in self.steps:
            stage = step.stage or step.window
            for law in self.laws:
                est = self.estimates.get(law)
                fit = None if est is None else est.stages.get(stage)
                if fit is None and not step.stage and est is not None:
                    fit = est.stages.get("simulation") if len(self.steps) == 1 else None
                if fit is not None:
                    out.append(_step_row(step, law, fit))
        return out

    def summary(self) -> str:
        """The text summary ``calib fit`` prints."""
        from calib.presentation import summary_text

        return summary_text(self)

    def _repr_html_(self) -> str:
        """Jupyter's view: tables of the parameters, the evidence and the checks."""
        from calib.presentation import result_html

        return result_html(self)

    # ----- posterior samples and chains -------------------------------------------------
    def _law(self, law: str | None) -> str:
        """The law key asked for (default: the preferred law, or the only one)."""
        keys = list(self.models) or self.laws
        if law is None:
            chosen = self.preferred() or (keys[0] if len(keys) == 1 else None)
            if chosen is None:
                raise ResultsError(f"say which law: one of {', '.join(keys) or '(none)'}")
            return chosen
        if law not in keys:
            raise ResultsError(f"no law {law!r} in this result (laws: {', '.join(keys)})")
        return law

    def get_chain(
        self,
        law: str | None = None,
        *,
        discard: int = 0,
        thin: int = 1,
        flat: bool = False,
        ensemble: int = 0,
    ) -> np.ndarray:
        """Posterior ensemble ``ensemble`` of ``law`` (0: the first; a fit runs two) as
        emcee's ``get_chain`` gives it.

        Shape (n_steps, n_walkers, n_dim), or (n_steps * n_walkers, n_dim) with ``flat``
        (steps first, as emcee flattens), after dropping the first ``discard`` steps and
        keeping every ``thin``-th. The coordinates are the sampler's
        (:meth:`chain_coordinates`: ``log10_<name>`` for a log-scale parameter), as they
        are stored in ``chains_<law>.h5`` (emcee's HDF5 backend), which this reads; the
        physical values with chains and draws are :attr:`posterior_draws` and
        :meth:`to_arviz`. Needs the results directory (:meth:`read`, or ``out_dir``).
        """
        import h5py
        import numpy as np

        key = self._law(law)
        path = self._file(f"chains_{key}.h5")
        with h5py.File(path, "r") as hf:
            group = hf[_ensemble_group(hf, key, ensemble, path)]
            n_steps = int(group.attrs.get("iteration", group["chain"].shape[0]))
            chain = np.asarray(group["chain"][:n_steps], dtype=float)
        chain = chain[discard + thin - 1 :: thin]
        return chain.reshape(-1, chain.shape[-1]) if flat else chain

    def get_log_prob(
        self,
        law: str | None = None,
        *,
        discard: int = 0,
        thin: int = 1,
        flat: bool = False,
        ensemble: int = 0,
    ) -> np.ndarray:
        """ln posterior of :meth:`get_chain`'s positions, shape (n_steps, n_walkers) (or flat)."""
        import h5py
        import numpy as np

        key = self._law(law)
        path = self._file(f"chains_{key}.h5")
        with h5py.File(path, "r") as hf:
            group = hf[_ensemble_group(hf, key, ensemble, path)]
            n_steps = int(group.attrs.get("iteration", group["log_prob"].shape[0]))
            log_prob = np.asarray(group["log_prob"][:n_steps], dtype=float)
        log_prob = log_prob[discard + thin - 1 :: thin]
        return log_prob.reshape(-1) if flat else log_prob

    def chain_coordinates(self, law: str | None = None) -> tuple[str, ...]:
        """Names of :meth:`get_chain`'s last axis (the sampler's coordinates)."""
        key = self._law(law)
        draws = self.posterior_draws.get(key)
        if draws is None:
            raise ResultsError(f"no posterior draws of law {key} (was the posterior sampled?)")
        return tuple(draws.sampler_coordinates)

    def to_arviz(self, law: str | None = None) -> Any:
        """ArviZ ``InferenceData`` of ``law``'s posterior (default: the preferred law).

        Groups: ``posterior`` (every sampled parameter, SI, dims chain x draw: the emcee
        walkers of each ensemble x the kept steps), ``sample_stats`` (lp, total_log_likelihood,
        log_prior), and for the observables that give each point's ln L (V_c and
        stop-start tables; not friction records, whose pointwise terms would be draws x
        samples simulated values in every save)
        ``log_likelihood`` (pointwise, for ``az.loo``), ``observed_data`` and
        ``posterior_predictive`` (replicated data). ``az.summary``, ``az.plot_trace``
        and ``az.loo`` take it. The same is in ``posterior_<law>.nc``
        (``az.from_netcdf``). Imports ArviZ.
        """
        key = self._law(law)
        draws = self.posterior_draws.get(key)
        if draws is None:
            raise ResultsError(
                f"no posterior draws of law {key}: fit with the posterior on (and, for a "
                f"saved run, posterior_{key}.nc beside summary.json)"
            )
        return draws.to_arviz()

    def predict(
        self,
        law: str | None = None,
        *,
        k: Any = None,
        t: Any = None,
        direction: str = "up",
        window: int = 0,
        draws: int = 200,
        level: float = 0.95,
        seed: int = 0,
    ) -> Any:
        """The best fit and a posterior-predictive band at new points, like lmfit's
        ``eval`` and ``eval_uncertainty``.

        * ``k=`` (stiffnesses, N/m): critical velocities V_c(k), raising V
          (``direction='up'``, simulated: the emulator table) or lowering it (``'down'``,
          the Hopf point);
        * ``t=`` (times, s from the window's first sample, as ``record_<i>.csv``'s
          ``t [s]``): the friction coefficient of friction-record window ``window``
          (from 0), simulated under that window's drive; times outside the window raise
          an error.

        Stop-start tables are not predicted at new points (their curves are in
        ``stop_start_fit.csv``); asking for a kind of data the fit did not have raises a
        clear error. The prediction is made at the best fit and at ``draws`` posterior
        draws (``seed`` picks them); the band is the model's uncertainty, without the
        noise. Returns a :class:`calib.api.Prediction` (``x``, ``best``, ``median``,
        ``lower``, ``upper`` at ``level``, and the ``draws``, all SI).
        """
        if PREDICTOR is None:
            raise ResultsError("FitResult.predict needs the calib package: import calib")
        return PREDICTOR(
            self, self._law(law), k=k, t=t, direction=direction, window=window, draws=draws,
            level=level, seed=seed,
        )  # fmt: skip

    def _file(self, name: str) -> Path:
        if self.directory is None:
            raise ResultsError(
                f"{name} is in the results directory, and this result has none: fit with "
                "out_dir, or read it with FitResult.read(directory)"
            )
        path = Path(self.directory) / name
        if not path.is_file():
            raise ResultsError(f"{str(path)!r} not found")
        return path

    # ----- JSON -----------------------------------------------------------------------
    def to_dict(self) -> dict:
        """The JSON document (a dict of JSON-compatible values)."""
        out = {
            f.name: to_jsonable(getattr(self, f.name))
            for f in dataclasses.fields(self)
            if f.metadata.get("json", True)
        }
        out.update(compatibility_keys(self.bayes_factors))
        return out

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), indent=2, allow_nan=False) + "\n"

    @classmethod
    def from_dict(cls, data: dict, where: str = "summary.json") -> FitResult:
        if not isinstance(data, dict):
            raise ResultsError(f"{where}: expected a JSON object")
        version = data.get("schema_version", 1)
        if not isinstance(version, int) or version > SCHEMA_VERSION:
            raise ResultsError(
                f"{where}: schema_version {version!r} is newer than this calib reads "
                f"({SCHEMA_VERSION}); upgrade calib"
            )
        if version < SCHEMA_VERSION:
            raise ResultsError(
                f"{where}: schema_version {version} was written by an older calib; refit with "
                "this version (results are not migrated)"
            )
        known = {f.name for f in dataclasses.fields(cls) if f.metadata.get("json", True)}
        trimmed = {k: v for k, v in data.items() if k in known}
        return from_jsonable(cls, trimmed, where)

    @classmethod
    def from_json(cls, text: str, where: str = "summary.json") -> FitResult:
        try:
            data = json.loads(text)
        except json.JSONDecodeError as exc:
            raise ResultsError(
                f"{where} is not valid JSON: {exc.msg} at line {exc.lineno}, column {exc.colno}"
            ) from None
        return cls.from_dict(data, where)

    @classmethod
    def read(cls, path: str | Path) -> FitResult:
        """Read ``summary.json``, or a results directory: its summary.json with the
        posterior samples (``samples_<law>.csv``) and draws (``posterior_<law>.nc``)
        beside it; :meth:`get_chain` then reads ``chains_<law>.h5``."""
        path = Path(path)
        directory = path if path.is_dir() else None
        if directory is not None:
            path = directory / "summary.json"
            if not path.is_file():
                raise ResultsError(
                    f"{str(path)!r} not found: a results directory holds the summary.json "
                    "that 'calib fit' writes"
                )
        try:
            text = path.read_text(encoding="utf-8")
        except UnicodeDecodeError as exc:
            raise ResultsError(f"{str(path)!r} is not UTF-8 text: {exc}") from None
        result = cls.from_json(text, str(path))
        if directory is None:
            return result
        return result.replace(
            directory=directory,
            posterior_samples=_read_samples(directory, list(result.models)),
            posterior_draws=_read_draws(directory, list(result.models)),
        )


def _ensemble_group(hf: Any, key: str, ensemble: int, path: Path) -> str:
    """The HDF5 group of a law's ``ensemble``-th posterior ensemble (``<law>/posterior``,
    ``<law>/posterior_1``, ...), or a clear error."""
    name = f"{key}/posterior" if ensemble == 0 else f"{key}/posterior_{ensemble}"
    if name not in hf:
        found = sorted(g for g in hf.get(key, {}) if g.startswith("posterior"))
        raise ResultsError(f"{path.name} has no group {name!r} (ensembles: {', '.join(found)})")
    return name


#: the function behind :meth:`FitResult.predict`, set by :mod:`calib.api` when the package
#: is imported (the forward models it needs are layers above the results)
PREDICTOR: Any = None


def _read_samples(directory: Path, laws: list[str]) -> dict[str, dict[str, np.ndarray]]:
    """Each law's ``samples_<law>.csv`` by parameter name (SI; the unit dropped)."""
    import numpy as np

    out: dict[str, dict[str, np.ndarray]] = {}
    for key in laws:
        path = directory / f"samples_{key}.csv"
        if not path.is_file():
            continue
        with path.open(encoding="utf-8") as fh:
            header = fh.readline().strip().split(",")
        try:
            table = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
        except ValueError as exc:
            raise ResultsError(f"{str(path)!r} could not be read: {exc}") from None
        names = [h.split(" [", 1)[0] for h in header]
        out[key] = {n: table[:, i] for i, n in enumerate(names) if n != "log_likelihood"}
    return out


def _read_draws(directory: Path, laws: list[str]) -> dict[str, Any]:
    """Each law's ``posterior_<law>.nc`` (chains x draws), where the fit wrote one."""
    from calib.io.posterior import posterior_name, read_posterior

    return {
        key: read_posterior(directory / posterior_name(key))
        for key in laws
        if (directory / posterior_name(key)).is_file()
    }


def bayes_factor_key(a: str, b: str) -> str:
    """Key of ln B(a vs b) in :attr:`FitResult.bayes_factors`."""
    return f"{a}_vs_{b}"


def compatibility_keys(bayes_factors: dict[str, BayesFactorRecord]) -> dict[str, Any]:
    """The schema-1 keys of the paper's comparison, kept while models I and II are fitted."""
    record = bayes_factors.get(bayes_factor_key("II", "I"))
    if record is None:
        return {}
    return {
        "log_bayes_factor_II_vs_I": to_jsonable(record.log),
        "log_bayes_factor_err": to_jsonable(record.err),
        "preferred_model": record.favoured,
        "bayes_factor_wording": record.wording,
    }
