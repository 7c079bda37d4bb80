"""Declarative runs: TOML pipelines behind ``calib run PIPELINE.toml``.

A pipeline file names its ``kind`` and holds everything a run needs:

* ``kind = "fit"`` -- a calibration (:func:`calib.fitting.run_fit`);
* ``kind = "validation"`` -- synthetic V_c(up) tables from known parameters, fitted
  back, with the coverage of the 95 % intervals and the model choice;
* ``kind = "paper"`` -- the reproduction of Batista & Carlson (1998) by the
  simulation alone (:mod:`calib.paper`).

The schema of the fit and validation kinds is the :class:`calib.fitting.FitSettings`
model itself (its fields and defaults, validated by pydantic) plus the tables that
name data, truths and outputs; parameter names, their units and their priors come
from the laws' declarations. What a pipeline accepts is exactly what runs: a bad
prior, an unknown key, a value of the wrong type, an unreadable quantity or a missing
file is an error naming the table and key, listed with every other problem before
anything runs. Paths are relative to the pipeline file; quantities may carry units
(``"2 s"``, ``"1 1/um"``), parsed by :func:`calib.units.parse_quantity`.
"""

from __future__ import annotations

import tomllib
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator

from calib.errors import InputError

__all__ = [
    "FitPipeline",
    "PipelineError",
    "ValidationPipeline",
    "fit_replicas",
    "load_pipeline",
]


class PipelineError(InputError):
    """A pipeline file that cannot be run; ``problems`` lists every fault found.

    Each line of the message reads ``<file>: [table] key: what is wrong``.
    """

    def __init__(self, path: str, problems: list[str]):
        self.path = str(path)
        self.problems = list(problems)
        super().__init__("\n".join(f"{self.path}: {p}" for p in self.problems))


# ----------------------------------------------------------------------------------------
# the schema: tables of a fit or validation pipeline


def _fit_default(name: str):
    from calib.fitting import FitSettings

    return FitSettings.model_fields[name].default


class _Table(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, strict=True)


Number = int | float
QuantityText = int | float | str


class DataTable(_Table):
    files: list[str] = Field(min_length=1)
    #: a reduction recipe (TOML or an xlook script) for raw files (calib.io.reduce)
    reduce: str | None = None


class ModelsTable(_Table):
    fit: list[str] | None = None

    @field_validator("fit")
    @classmethod
    def _laws(cls, value):
        from calib.laws import get_law

        if value is None:
            return None
        if not value or len(set(value)) != len(value):
            raise ValueError("expected a list of distinct law names")
        return [get_law(v).key for v in value]


class PriorTable(_Table):
    dist: Literal["log-uniform", "uniform", "normal", "truncated-normal"]
    low: QuantityText | None = None
    high: QuantityText | None = None
    mu: QuantityText | None = None
    sigma: QuantityText | None = None


class SamplerTable(_Table):
    walkers: int = Field(default_factory=lambda: _fit_default("walkers"), ge=4)
    max_steps: int = Field(default_factory=lambda: _fit_default("max_steps"), ge=2)
    n_tau: float = Field(default_factory=lambda: _fit_default("n_tau"), gt=0)
    seed: int = Field(default_factory=lambda: _fit_default("seed"), ge=0)
    # TOML has no null: 0 workers and an empty scheduler mean "none" (serial, no dask);
    # "auto": one worker per law, up to the CPUs available (calib.fitting.resolve_workers)
    workers: Annotated[int, Field(ge=0)] | Literal["auto"] = 0
    scheduler: str = ""
    progress: bool = True

    @field_validator("walkers")
    @classmethod
    def _even(cls, value):
        if value % 2:
            raise ValueError(f"must be even (emcee's stretch move), got {value}")
        return value


class EvidenceTable(_Table):
    temperatures: int = Field(default_factory=lambda: _fit_default("temperatures"), ge=2)
    exponent: float = Field(default_factory=lambda: _fit_default("exponent"), gt=0)
    method: Literal["auto", "ladder", "importance"] = "auto"


class RecordsTable(_Table):
    """Friction records (velocity steps, slide-hold-slide): as `calib fit`'s options."""

    states: list[int] = Field(default_factory=lambda: [1])
    free: list[str] = Field(default_factory=list)
    steps: Literal["all"] | list[int] = "all"
    joint: bool = False
    trend: Literal["none", "linear"] = "none"
    noise: Literal["auto", "white", "ar1"] = "auto"


class OutputTable(_Table):
    dir: str | None = None
    resume: bool = False


class _Common(_Table):
    description: str = ""
    models: ModelsTable = ModelsTable()
    priors: dict[str, PriorTable] = Field(default_factory=dict)
    fixed: dict[str, QuantityText] = Field(default_factory=dict)
    sampler: SamplerTable = SamplerTable()
    evidence: EvidenceTable = EvidenceTable()
    records: RecordsTable = RecordsTable()


class FitDocument(_Common):
    kind: Literal["fit"]
    posterior: bool = True
    data: DataTable
    output: OutputTable = OutputTable()


class StiffnessRange(_Table):
    from_: QuantityText = Field(alias="from")
    to: QuantityText
    count: int = Field(ge=2)


class DesignTable(_Table):
    stiffnesses: list[QuantityText] | StiffnessRange
    noise: float = Field(0.03, gt=0)
    replicas: int = Field(3, ge=1)
    seed: int = Field(1, ge=0)

    @field_validator("stiffnesses", mode="before")
    @classmethod
    def _list_or_range(cls, value):
        if not isinstance(value, list | dict):
            raise ValueError(
                "expected a list of stiffnesses or a table {from, to, count} (log-spaced), "
                f"got {value!r}"
            )
        return value


class ValidationOutput(_Table):
    dir: str | None = None


class ValidationDocument(_Common):
    kind: Literal["validation"]
    truth: dict[str, dict[str, QuantityText]] = Field(min_length=1)
    design: DesignTable
    output: ValidationOutput = ValidationOutput()


# ----------------------------------------------------------------------------------------
# what a pipeline is once read


@dataclass(frozen=True)
class FitPipeline:
    """A ``kind = "fit"`` pipeline: data files, the FitSettings and the output."""

    path: Path
    files: tuple[Path, ...]
    settings: Any  # calib.fitting.FitSettings
    out_dir: Path | None = None
    progress: bool = True

    kind: str = "fit"
    #: the reduction recipe the files are read through (None: files read as they are)
    reduce: Path | None = None


@dataclass(frozen=True)
class ValidationPipeline:
    """A ``kind = "validation"`` pipeline (SI units).

    Attributes
    ----------
    truths : dict of law -> dict of parameter -> SI value
        True parameter sets (every other parameter: the law's default).
    stiffnesses : tuple of float
        Design stiffnesses, N/m.
    noise : float
        Relative one-sigma Gaussian noise of V_c.
    replicas, seed : int
        Data sets per true law, and the seed of the noise.
    settings : calib.fitting.FitSettings
        Fit settings (posterior on).
    """

    path: Path
    truths: dict[str, dict[str, float]]
    stiffnesses: tuple[float, ...]
    noise: float
    replicas: int
    seed: int
    settings: Any
    out_dir: Path
    progress: bool = False

    kind: str = "validation"


def _where(loc) -> str:
    """'[sampler] walkers' from a pydantic error location."""
    parts = [str(p) for p in loc]
    if not parts:
        return ""
    if len(parts) == 1:
        return parts[0]
    head, rest = parts[0], parts[1:]
    if head in ("priors", "truth") and rest:
        head, rest = f"{head}.{rest[0]}", rest[1:]
    return f"[{head}] " + ".".join(rest) if rest else f"[{head}]"


_TYPE_WORDS = {
    "int": "an integer",
    "float": "a number",
    "bool": "true or false",
    "string": "a string",
    "list": "a list",
    "dict": "a table",
    "model": "a table",
}


def _message(e: dict) -> str:
    """One pydantic error in the words of the rest of calib."""
    kind, ctx = e["type"], e.get("ctx", {})
    given = e.get("input")
    if kind == "extra_forbidden":
        return "unknown key"
    if kind == "missing":
        return "missing key" if len(e["loc"]) > 1 else "missing table"
    head = kind.split("_")[0]
    if (kind.endswith(("_type", "_parsing")) or kind == "int_from_float") and head in _TYPE_WORDS:
        return f"expected {_TYPE_WORDS[head]}, got {given!r}"
    if kind == "literal_error":
        return f"expected one of {ctx.get('expected')}, got {given!r}"
    if kind in ("greater_than_equal", "greater_than"):
        sign = ">=" if kind.endswith("equal") else ">"
        return f"must be {sign} {ctx.get('ge', ctx.get('gt'))}, got {given!r}"
    if kind == "too_short":
        return f"must not be empty, got {given!r}"
    return e["msg"].removeprefix("Value error, ")


def _pydantic_problems(exc: ValidationError) -> list[str]:
    out = []
    for e in exc.errors():
        # drop the union members pydantic appends to a location ('list[...]', a model name)
        loc = tuple(
            p for p in e["loc"] if not (isinstance(p, str) and ("[" in p or p[:1].isupper()))
        )
        line = f"{_where(loc)}: {_message(e)}"
        if line not in out:
            out.append(line)
    return out


def _parameter_quantity(name: str) -> str | None:
    """The quantity of a parameter of any registered law (or an observable's nuisance)."""
    from calib.laws import available_laws, get_law
    from calib.observables import NUISANCE_SPECS

    for law in available_laws():
        for spec in get_law(law).specs:
            if spec.name == name:
                return spec.quantity
    spec = NUISANCE_SPECS.get(name)
    return spec.quantity if spec is not None else None


def _parameter_names() -> list[str]:
    from calib.laws import available_laws, get_law
    from calib.observables import NUISANCE_SPECS

    names = {s.name for law in available_laws() for s in get_law(law).specs}
    return sorted(names | set(NUISANCE_SPECS))


class _Problems(list):
    def quantity(self, value, quantity: str, where: str):
        from calib.units import parse_quantity

        if value is None:
            return None
        try:
            return parse_quantity(value, quantity, name=where)
        except InputError as exc:
            self.append(str(exc))
            return None


def _priors(doc: _Common, problems: _Problems) -> dict:
    from calib.laws import PriorSpec

    out = {}
    for name, table in doc.priors.items():
        where = f"[priors.{name}]"
        quantity = _parameter_quantity(name)
        if quantity is None:
            problems.append(
                f"{where}: unknown parameter (expected one of: {', '.join(_parameter_names())})"
            )
            continue
        values = {
            k: problems.quantity(getattr(table, k), quantity, f"{where} {k}")
            for k in ("low", "high", "mu", "sigma")
        }
        needed = {
            "log-uniform": ("low", "high"),
            "uniform": ("low", "high"),
            "normal": ("mu", "sigma"),
            "truncated-normal": ("low", "high", "mu", "sigma"),
        }[table.dist]
        given = {k for k in values if getattr(table, k) is not None}
        missing = [k for k in needed if k not in given]
        extra = sorted(given - set(needed))
        if missing:
            problems.append(f"{where}: dist = {table.dist!r} needs {', '.join(missing)}")
        if extra:
            problems.append(f"{where}: dist = {table.dist!r} does not take {', '.join(extra)}")
        spec = PriorSpec(table.dist, **values)
        if not missing and not extra:
            found = spec.problems(where) or _prior_fits(name, spec, where)
            problems += found
            if not found:
                out[name] = spec
    return out


def _prior_fits(name: str, spec, where: str) -> list[str]:
    """The prior must be one the fit can build for every law that has the parameter
    (e.g. a log-scale parameter takes only 'log-uniform'): checked here, before any run."""
    from calib.laws import available_laws, get_law
    from calib.observables import NUISANCE_SPECS
    from calib.problem import make_prior

    specs = [s for law in available_laws() for s in get_law(law).specs if s.name == name]
    specs += [NUISANCE_SPECS[name]] if name in NUISANCE_SPECS else []
    for parameter in specs:
        try:
            make_prior(parameter, spec)
        except InputError as exc:
            return [f"{where}: {str(exc).removeprefix(f'prior of {name}: ')}"]
    return []


def _fixed(doc: _Common, problems: _Problems) -> dict:
    out = {}
    for name, value in doc.fixed.items():
        quantity = _parameter_quantity(name)
        if quantity is None:
            problems.append(f"[fixed] {name}: unknown parameter")
            continue
        v = problems.quantity(value, quantity, f"[fixed] {name}")
        if v is not None:
            out[name] = v
    return out


def _settings(doc: _Common, problems: _Problems, **extra):
    from calib.fitting import FitSettings

    values = dict(
        models=tuple(doc.models.fit) if doc.models.fit else None,
        priors=_priors(doc, problems),
        fixed=_fixed(doc, problems),
        walkers=doc.sampler.walkers,
        max_steps=doc.sampler.max_steps,
        n_tau=doc.sampler.n_tau,
        seed=doc.sampler.seed,
        workers=doc.sampler.workers or None,
        scheduler=doc.sampler.scheduler or None,
        temperatures=doc.evidence.temperatures,
        exponent=doc.evidence.exponent,
        evidence=doc.evidence.method,
        states=tuple(doc.records.states),
        free=tuple(doc.records.free),
        steps=None if doc.records.steps == "all" else tuple(doc.records.steps),
        joint=doc.records.joint,
        trend=doc.records.trend,
        noise=doc.records.noise,
        **extra,
    )
    try:
        return FitSettings(**values)
    except ValidationError as exc:
        problems += _pydantic_problems(exc)
        return None


def _path(base: Path, value: str) -> Path:
    p = Path(value).expanduser()
    return p if p.is_absolute() else base / p


def load_pipeline(path: str | Path, *, check_files: bool = True):
    """Read and validate a pipeline file.

    Parameters
    ----------
    path : str or Path
        The TOML file.
    check_files : bool
        Whether data files must exist (False lets a pipeline be checked before
        its data are made).

    Returns
    -------
    FitPipeline, ValidationPipeline or calib.paper.PaperSettings

    Raises
    ------
    PipelineError
        Listing every problem, each naming the table and key.
    """
    path = Path(path)
    shown = str(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise PipelineError(shown, ["file not found"]) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise PipelineError(shown, [f"cannot be read ({exc})"]) from None
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise PipelineError(shown, [f"not valid TOML: {exc}"]) from None
    kind = doc.get("kind")
    kinds = ("fit", "validation", "paper")
    if kind not in kinds:
        raise PipelineError(
            shown, [f"kind: expected one of {', '.join(map(repr, kinds))}, got {kind!r}"]
        )
    base = path.resolve().parent
    if kind == "paper":
        from calib.paper import read_paper_settings

        r = TomlReader(base)
        description = doc.get("description", "")
        if not isinstance(description, str):
            r.problem("description", f"expected a string, got {description!r}")
        result = read_paper_settings(r, doc, path)
        if r.problems:
            raise PipelineError(shown, r.problems)
        return result
    model = FitDocument if kind == "fit" else ValidationDocument
    problems = _Problems()
    try:
        parsed = model.model_validate(doc)
    except ValidationError as exc:
        problems += _pydantic_problems(exc)
        parsed = None
    if kind == "fit" and check_files:
        _check_files(doc, base, problems)
    if parsed is not None:
        reader = _read_fit if kind == "fit" else _read_validation
        result = reader(parsed, path, base, problems, check_files)
    if problems:
        raise PipelineError(shown, list(problems))
    return result


def _check_files(doc: dict, base: Path, problems: _Problems) -> None:
    """Every data file named in [data] files exists (checked even when other keys are bad)."""
    data = doc.get("data")
    files = data.get("files") if isinstance(data, dict) else None
    if not isinstance(files, list):
        return
    for i, given in enumerate(files):
        if isinstance(given, str) and given and not _path(base, given).is_file():
            problems.append(
                f"[data] files[{i}]: file not found: {given!r} (looked for {_path(base, given)})"
            )


def _read_fit(doc: FitDocument, path, base, problems, check_files) -> FitPipeline | None:
    files = [_path(base, f) for f in doc.data.files]
    settings = _settings(doc, problems, resume=doc.output.resume, posterior=doc.posterior)
    if problems:
        return None
    reduce = _recipe(doc.data.reduce, base, problems, check_files) if doc.data.reduce else None
    if problems:
        return None
    out = _path(base, doc.output.dir) if doc.output.dir else None
    return FitPipeline(path, tuple(files), settings, out, doc.sampler.progress, reduce=reduce)


def _recipe(given: str, base: Path, problems: _Problems, check_files: bool) -> Path | None:
    """The ``[data] reduce`` recipe file, read now (when files are checked) so that its
    problems come with the pipeline's."""
    from calib.io.reduce import load_recipe

    recipe = _path(base, given)
    if not check_files:
        return recipe
    try:
        load_recipe(recipe)
    except InputError as exc:
        problems.append(f"[data] reduce: {exc}")
        return None
    return recipe


def _stiffnesses(design: DesignTable, problems: _Problems):
    import numpy as np

    where = "[design] stiffnesses"
    if isinstance(design.stiffnesses, list):
        ks = [
            problems.quantity(v, "stiffness", f"{where}[{i}]")
            for i, v in enumerate(design.stiffnesses)
        ]
        if None in ks:
            return None
        bad = [k for k in ks if not k > 0]
        if bad:
            problems.append(f"{where}: stiffnesses must be positive, got {bad}")
            return None
        return tuple(ks)
    r = design.stiffnesses
    lo = problems.quantity(r.from_, "stiffness", f"{where} from")
    hi = problems.quantity(r.to, "stiffness", f"{where} to")
    if lo is None or hi is None:
        return None
    if not 0 < lo < hi:
        problems.append(f"{where}: 'to' must exceed 'from' > 0, got {r.from_!r} .. {r.to!r}")
        return None
    return tuple(float(k) for k in np.geomspace(lo, hi, r.count))


def _read_validation(doc: ValidationDocument, path, base, problems, check_files):
    from calib.laws import get_law

    del check_files  # a validation pipeline reads no data files
    truths = {}
    for name, table in doc.truth.items():
        where = f"[truth.{name}]"
        try:
            law = get_law(name)
        except InputError as exc:
            problems.append(f"{where}: {exc}")
            continue
        if not law.supports("critical_velocity"):
            problems.append(f"{where}: law {law.key} cannot predict critical velocities")
            continue
        specs = {s.name: s for s in law.specs}
        values = {}
        for key, value in table.items():
            if key not in specs:
                problems.append(
                    f"{where} {key}: unknown parameter of law {law.key} (its "
                    f"parameters: {', '.join(specs)})"
                )
                continue
            v = problems.quantity(value, specs[key].quantity, f"{where} {key}")
            if v is not None:
                values[key] = v
        missing = [s.name for s in law.fitted if s.name not in table]
        if missing:
            problems.append(f"{where}: missing key(s) {', '.join(missing)}")
        try:
            values = dict(law.parameter_set(values))
        except InputError as exc:
            problems.append(f"{where}: {exc}")
            continue
        truths[law.key] = values
    ks = _stiffnesses(doc.design, problems)
    settings = _settings(doc, problems, posterior=True)
    if problems:
        return None
    out = (
        _path(base, doc.output.dir)
        if doc.output.dir
        else (base.parent / "reports" / path.stem).resolve()
    )
    d = doc.design
    return ValidationPipeline(
        path, truths, ks, d.noise, d.replicas, d.seed, settings, out, doc.sampler.progress
    )


# ----------------------------------------------------------------------------------------
# synthetic validation


@dataclass(frozen=True)
class ReplicaResult:
    """One synthetic data set fitted back (SI units).

    ``estimates[law][param]`` holds median, q025, q975 and best_fit of the fitted
    law's posterior; ``covered[param]`` says whether the 95 % interval of the true
    law's fit covers the truth; ``picked`` is the law with the largest evidence.
    """

    true_model: str
    replica: int
    table: Path
    fit_dir: Path
    truth: dict[str, float]
    estimates: dict[str, dict[str, dict[str, float]]]
    covered: dict[str, bool]
    log_bayes_factors: dict[str, float]
    picked: str | None
    correct_model: bool | None
    warnings: tuple[str, ...] = field(default=())


def synthetic_vc_table(law, truth: dict[str, float], stiffnesses, noise: float, rng):
    """Synthetic V_c(up) against k: the fast simulation method plus relative Gaussian noise.

    Returns (k N/m, V_c observed m/s, one-sigma error m/s, V_c true m/s).
    """
    import numpy as np

    from calib.analysis.phase import phase_point
    from calib.laws import get_law

    law = get_law(law)
    params = law.family_parameters(truth)
    ks = np.asarray(stiffnesses, float)
    vc_true = np.array([phase_point(law, params, float(k), method="fast").Vc_up for k in ks])
    bad = ks[~(vc_true > 0)]
    if bad.size:
        raise InputError(
            f"[design] stiffnesses: no stick slip for law {law.key} at k = "
            f"{', '.join(f'{k:.4g}' for k in bad)} N/m (at or above k_max for [truth.{law.key}])"
        )
    observed = vc_true * (1.0 + noise * rng.standard_normal(ks.size))
    return ks, observed, noise * np.abs(observed), vc_true


def fit_replicas(
    pipeline: ValidationPipeline, *, command: str = "", progress: Callable | None = None
) -> list[ReplicaResult]:
    """Generate, fit and score every (true law, replica) into ``pipeline.out_dir`` (data/,
    fits/); the caller holds the directory's lock and writes the report
    (:func:`calib.jobs.run_validation`)."""
    import logging

    import numpy as np

    from calib.fitting import run_fit
    from calib.io import write_vc_table
    from calib.laws import get_law

    log = logging.getLogger(__name__)
    out = Path(pipeline.out_dir)
    (out / "data").mkdir(parents=True, exist_ok=True)
    results: list[ReplicaResult] = []
    for m_index, (model, truth) in enumerate(sorted(pipeline.truths.items())):
        law = get_law(model)
        header = {
            s.name: truth[s.name] for s in law.header_parameters if s.sampleable and s.name in truth
        }
        for replica in range(pipeline.replicas):
            rng = np.random.default_rng([pipeline.seed, m_index, replica])
            ks, vc, err, _ = synthetic_vc_table(
                law, truth, pipeline.stiffnesses, pipeline.noise, rng
            )
            name = f"truth_{model}_replica_{replica:02d}"
            table = write_vc_table(
                out / "data" / f"{name}.csv",
                ks,
                vc,
                err,
                "up",
                header=header
                | {
                    "source": (
                        f"synthetic: law {model} V_c(up) by calib's fast method, "
                        f"{pipeline.noise:g} relative Gaussian noise, seed "
                        f"[{pipeline.seed}, {m_index}, {replica}] ({command or 'calib run'})"
                    ),
                },
            )
            settings = pipeline.settings.model_copy(
                update={
                    "posterior": True,
                    "seed": pipeline.settings.seed + 1000 * m_index + replica,
                }
            )
            log.info("fitting %s", name)
            fit_dir = Path(
                run_fit(
                    [table],
                    settings,
                    out_dir=out / "fits" / name,
                    command=command,
                    progress=progress,
                )
            )
            results.append(_score(law, replica, table, fit_dir, truth))
    return results


def _score(law, replica, table, fit_dir, truth) -> ReplicaResult:
    from calib.results import FitResult

    result = FitResult.read(fit_dir / "summary.json")
    estimates = {
        key: {
            name: {"median": p.median, "q025": p.q025, "q975": p.q975, "best_fit": p.best_fit}
            for name, p in m.parameters.items()
        }
        for key, m in result.models.items()
    }
    own = estimates.get(law.key, {})
    covered, notes = {}, []
    for spec in law.fitted:
        e = own.get(spec.name)
        if e is None:
            notes.append(f"summary.json has no 95 % interval of {spec.name} for law {law.key}")
            continue
        covered[spec.name] = bool(e["q025"] <= truth[spec.name] <= e["q975"])
    picked = result.preferred()
    return ReplicaResult(
        true_model=law.key,
        replica=replica,
        table=Path(table),
        fit_dir=fit_dir,
        truth={s.name: truth[s.name] for s in law.fitted},
        estimates=estimates,
        covered=covered,
        log_bayes_factors={k: v.log for k, v in result.bayes_factors.items()},
        picked=picked,
        correct_model=None if picked is None else picked == law.key,
        warnings=tuple(notes),
    )


def validation_payload(pipeline: ValidationPipeline, results: list[ReplicaResult]) -> dict:
    """The content of validation.json (SI units): settings, per-replica rows, and rates."""
    from dataclasses import asdict

    summary: dict[str, dict] = {}
    for model in sorted(pipeline.truths):
        rows = [r for r in results if r.true_model == model]
        names = sorted({n for r in rows for n in r.covered})
        cov = {name: [r.covered[name] for r in rows if name in r.covered] for name in names}
        choice = [r.correct_model for r in rows if r.correct_model is not None]
        summary[model] = {
            "replicas": len(rows),
            "coverage_95": {name: (sum(v) / len(v) if v else None) for name, v in cov.items()},
            "model_choice_rate": sum(choice) / len(choice) if choice else None,
        }
    return {
        "pipeline": str(pipeline.path),
        "units": "SI (parameters as their laws declare them; k N/m; V_c m/s)",
        "design": {
            "stiffnesses": list(pipeline.stiffnesses),
            "noise": pipeline.noise,
            "replicas": pipeline.replicas,
            "seed": pipeline.seed,
            "method": "V_c(up) by calib.analysis.phase.phase_point(method='fast')",
        },
        "truth": pipeline.truths,
        "fit_settings": pipeline.settings.as_dict(),
        "summary": summary,
        "replicas": [
            {
                **{k: v for k, v in asdict(r).items() if k not in ("table", "fit_dir")},
                "table": str(r.table),
                "fit_dir": str(r.fit_dir),
            }
            for r in results
        ],
    }


# ----------------------------------------------------------------------------------------
# the paper kind reads its tables one by one (calib.paper.read_paper_settings)

import math as _math  # noqa: E402  (the reader below uses it)


class TomlReader:
    """Typed access to TOML tables that records every problem instead of stopping
    (used by the ``paper`` kind, whose settings are read table by table)."""

    def __init__(self, base: Path):
        self.base = base
        self.problems: list[str] = []

    def problem(self, where: str, message: str) -> None:
        self.problems.append(f"{where}: {message}")

    def table(self, doc: dict, name: str, *, required: bool = False) -> dict:
        value = doc.get(name)
        if value is None:
            if required:
                self.problem(f"[{name}]", "missing table")
            return {}
        if not isinstance(value, dict):
            self.problem(f"[{name}]", f"expected a table, got {value!r}")
            return {}
        return value

    def unknown(self, table: dict, allowed, where: str) -> None:
        for key in table:
            if key not in allowed:
                self.problem(
                    f"{where} {key}".strip(),
                    f"unknown key (expected one of: {', '.join(sorted(allowed))})",
                )

    def _get(self, table: dict, key: str, where: str, required: bool):
        if key not in table:
            if required:
                self.problem(f"{where} {key}", "missing key")
            return None
        return table[key]

    def integer(self, table, key, where, default=None, *, minimum=None, required=False):
        value = self._get(table, key, where, required)
        if value is None:
            return default
        if isinstance(value, bool) or not isinstance(value, int):
            self.problem(f"{where} {key}", f"expected an integer, got {value!r}")
            return default
        if minimum is not None and value < minimum:
            self.problem(f"{where} {key}", f"must be >= {minimum}, got {value!r}")
            return default
        return value

    def number(self, table, key, where, default=None, *, positive=False, required=False):
        value = self._get(table, key, where, required)
        if value is None:
            return default
        if isinstance(value, bool) or not isinstance(value, int | float):
            self.problem(f"{where} {key}", f"expected a number, got {value!r}")
            return default
        value = float(value)
        if not _math.isfinite(value) or (positive and not value > 0):
            what = "a positive finite number" if positive else "a finite number"
            self.problem(f"{where} {key}", f"expected {what}, got {value!r}")
            return default
        return value

    def boolean(self, table, key, where, default=None):
        value = self._get(table, key, where, False)
        if value is None:
            return default
        if not isinstance(value, bool):
            self.problem(f"{where} {key}", f"expected true or false, got {value!r}")
            return default
        return value

    def string(self, table, key, where, default=None, *, choices=None, required=False):
        value = self._get(table, key, where, required)
        if value is None:
            return default
        if not isinstance(value, str):
            self.problem(f"{where} {key}", f"expected a string, got {value!r}")
            return default
        if choices is not None and value not in choices:
            self.problem(
                f"{where} {key}", f"expected one of {', '.join(map(repr, choices))}, got {value!r}"
            )
            return default
        return value

    def quantity(self, table, key, where, kind, default=None, *, positive=False, required=False):
        from calib.units import parse_quantity

        value = self._get(table, key, where, required)
        if value is None:
            return default
        if isinstance(value, bool) or not isinstance(value, int | float | str):
            self.problem(f"{where} {key}", f"expected a number or a quantity, got {value!r}")
            return default
        return self._parse(value, kind, f"{where} {key}", default, positive, parse_quantity)

    def _parse(self, value, kind, name, default, positive, parse_quantity):
        try:
            si = parse_quantity(value, kind, name=name)
        except InputError as exc:
            # parse_quantity already names the key
            self.problems.append(str(exc))
            return default
        if positive and not si > 0:
            self.problem(name, f"must be positive, got {value!r}")
            return default
        return si

    def quantities(self, table, key, where, kind, *, positive=False, required=False):
        from calib.units import parse_quantity

        value = self._get(table, key, where, required)
        if value is None:
            return None
        if not isinstance(value, list) or not value:
            self.problem(f"{where} {key}", f"expected a non-empty list, got {value!r}")
            return None
        out = []
        for i, item in enumerate(value):
            if isinstance(item, bool) or not isinstance(item, int | float | str):
                self.problem(f"{where} {key}[{i}]", f"expected a quantity, got {item!r}")
                continue
            si = self._parse(item, kind, f"{where} {key}[{i}]", None, positive, parse_quantity)
            if si is not None:
                out.append(si)
        return out if len(out) == len(value) else None

    def numbers(self, table, key, where, *, positive=False, length=None, required=False):
        value = self._get(table, key, where, required)
        if value is None:
            return None
        ok = isinstance(value, list) and all(
            isinstance(v, int | float) and not isinstance(v, bool) and _math.isfinite(v)
            for v in value
        )
        if ok and positive:
            ok = all(v > 0 for v in value)
        if not ok or not value or (length is not None and len(value) != length):
            what = f"a list of {length} " if length else "a non-empty list of "
            what += "positive numbers" if positive else "numbers"
            self.problem(f"{where} {key}", f"expected {what}, got {value!r}")
            return None
        return [float(v) for v in value]

    def path(self, value, where, *, must_exist: bool) -> Path | None:
        if not isinstance(value, str) or not value:
            self.problem(where, f"expected a path (a string), got {value!r}")
            return None
        p = Path(value).expanduser()
        if not p.is_absolute():
            p = self.base / p
        if must_exist and not p.is_file():
            self.problem(where, f"file not found: {value!r} (looked for {p})")
        return p
