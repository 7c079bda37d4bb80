"""Declarative runs: TOML pipelines behind ``calib run PIPELINE.toml``.

A pipeline file names its ``kind`` and holds everything a run needs:

* ``kind = "fit"`` -- a calibration (:func:`calib.fit.run_fit`) with every
  setting of :class:`calib.fit.FitSettings` written out;
* ``kind = "validation"`` -- synthetic V_c(up) tables from known parameters,
  fitted back, with coverage of the 95 % intervals and the model choice;
* ``kind = "paper"`` -- the reproduction of Batista & Carlson (1998) by the
  simulation alone (:mod:`calib.paper`).

Files are read with :mod:`tomllib` and validated strictly: an unknown key, a
value of the wrong type, an unreadable quantity or a missing file is an error
that names the file, the table and the key, and every problem is listed at once.
Paths are relative to the pipeline file; quantities may carry units
(``"2 s"``, ``"1 1/um"``) and are parsed by :func:`calib.units.parse_quantity`.
"""

from __future__ import annotations

import math
import tomllib
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from calib.errors import InputError

__all__ = [
    "FitPipeline",
    "PipelineError",
    "ValidationPipeline",
    "load_pipeline",
    "run_pipeline",
    "run_validation",
]

PRIOR_DISTRIBUTIONS = ("log-uniform", "uniform", "normal", "truncated-normal")
#: parameter name -> quantity kind of its prior bounds and moments
PRIOR_QUANTITIES = {
    "tau": "time",
    "alpha": "inverse_length",
    "load": "force",
    "beta": "viscous",
    "theta_M": "dimensionless",
    "noise": "dimensionless",
}
#: truth parameter -> quantity kind (validation pipelines)
TRUTH_QUANTITIES = {
    "tau": "time",
    "alpha": "inverse_length",
    "load": "force",
    "beta": "viscous",
    "theta_M": "dimensionless",
}
MODELS = ("I", "II")


class PipelineError(InputError):
    """A pipeline file that cannot be run; ``problems`` lists every fault found.

    Each line of the message reads ``<file>: [table] key: what is wrong``.
    """

    def __init__(self, path: str, problems: list[str]):
        self.path = str(path)
        self.problems = list(problems)
        super().__init__("\n".join(f"{self.path}: {p}" for p in self.problems))


# ----------------------------------------------------------------------------------------
# a strict reader of TOML tables


class _Reader:
    """Typed access to TOML tables that records every problem instead of stopping."""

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
        if not math.isfinite(value) or (positive and not value > 0):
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
            isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)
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


# ----------------------------------------------------------------------------------------
# shared tables: [models], [priors.*], [sampler], [evidence], [output]

SAMPLER_KEYS = ("walkers", "max_steps", "n_tau", "seed", "workers", "scheduler", "progress")
EVIDENCE_KEYS = ("temperatures", "exponent")
PRIOR_KEYS = ("dist", "low", "high", "mu", "sigma")


def _fit_settings_kwargs(r: _Reader, doc: dict) -> dict:
    """FitSettings fields from [models], [priors], [sampler], [evidence] (unset: defaults)."""
    from calib.fit import FitSettings, PriorSpec

    defaults = FitSettings()
    out: dict[str, Any] = {}
    models = r.table(doc, "models")
    r.unknown(models, ("fit",), "[models]")
    if "fit" in models:
        fit = models["fit"]
        if (
            not isinstance(fit, list)
            or not fit
            or any(m not in MODELS for m in fit)
            or len(set(fit)) != len(fit)
        ):
            r.problem(
                "[models] fit", f"expected a list of distinct models from 'I', 'II', got {fit!r}"
            )
        else:
            out["models"] = tuple(fit)

    priors = r.table(doc, "priors")
    specs = {}
    for name, spec in priors.items():
        where = f"[priors.{name}]"
        if name not in PRIOR_QUANTITIES:
            r.problem(
                where,
                f"unknown parameter (expected one of: {', '.join(PRIOR_QUANTITIES)})",
            )
            continue
        if not isinstance(spec, dict):
            r.problem(where, f"expected a table, got {spec!r}")
            continue
        r.unknown(spec, PRIOR_KEYS, where)
        dist = r.string(spec, "dist", where, choices=PRIOR_DISTRIBUTIONS, required=True)
        kind = PRIOR_QUANTITIES[name]
        values = {key: r.quantity(spec, key, where, kind) for key in PRIOR_KEYS[1:]}
        needed = {
            "log-uniform": ("low", "high"),
            "uniform": ("low", "high"),
            "normal": ("mu", "sigma"),
            "truncated-normal": ("low", "high", "mu", "sigma"),
        }.get(dist, ())
        missing = [key for key in needed if key not in spec]
        if missing:
            r.problem(where, f"dist = {dist!r} needs {', '.join(missing)}")
        extra = [key for key in PRIOR_KEYS[1:] if key in spec and key not in needed and dist]
        if extra:
            r.problem(where, f"dist = {dist!r} does not take {', '.join(extra)}")
        lo, hi = values["low"], values["high"]
        if lo is not None and hi is not None and not hi > lo:
            r.problem(
                where, f"high must exceed low, got low={spec['low']!r}, high={spec['high']!r}"
            )
        if dist == "log-uniform" and lo is not None and not lo > 0:
            r.problem(f"{where} low", f"a log-uniform prior needs low > 0, got {spec['low']!r}")
        if values["sigma"] is not None and not values["sigma"] > 0:
            r.problem(f"{where} sigma", f"must be positive, got {spec['sigma']!r}")
        if dist and not missing:
            specs[name] = PriorSpec(dist=dist, **values)
    if specs:
        out["priors"] = specs

    sampler = r.table(doc, "sampler")
    r.unknown(sampler, SAMPLER_KEYS, "[sampler]")
    w = "[sampler]"
    out["walkers"] = r.integer(sampler, "walkers", w, defaults.walkers, minimum=4)
    out["max_steps"] = r.integer(sampler, "max_steps", w, defaults.max_steps, minimum=1)
    out["n_tau"] = r.number(sampler, "n_tau", w, defaults.n_tau, positive=True)
    out["seed"] = r.integer(sampler, "seed", w, defaults.seed, minimum=0)
    # TOML has no null: 0 workers and an empty scheduler mean "none" (serial, no dask)
    workers = r.integer(sampler, "workers", w, 0, minimum=0)
    out["workers"] = workers or None
    out["scheduler"] = r.string(sampler, "scheduler", w, "") or None
    out["progress"] = r.boolean(sampler, "progress", w, defaults.progress)
    if isinstance(out["walkers"], int) and out["walkers"] % 2:
        r.problem(f"{w} walkers", f"must be even (emcee's stretch move), got {out['walkers']}")

    evidence = r.table(doc, "evidence")
    r.unknown(evidence, EVIDENCE_KEYS, "[evidence]")
    out["temperatures"] = r.integer(
        evidence, "temperatures", "[evidence]", defaults.temperatures, minimum=2
    )
    out["exponent"] = r.number(evidence, "exponent", "[evidence]", defaults.exponent, positive=True)
    return out


def _output_table(r: _Reader, doc: dict, allowed=("dir",)) -> tuple[dict, Path | None]:
    output = r.table(doc, "output")
    r.unknown(output, allowed, "[output]")
    out_dir = None
    if "dir" in output:
        out_dir = r.path(output["dir"], "[output] dir", must_exist=False)
    return output, out_dir


# ----------------------------------------------------------------------------------------
# the three kinds


@dataclass(frozen=True)
class FitPipeline:
    """A ``kind = "fit"`` pipeline: data files and the :class:`calib.fit.FitSettings`."""

    path: Path
    files: tuple[Path, ...]
    settings: Any  # calib.fit.FitSettings

    kind: str = "fit"


@dataclass(frozen=True)
class ValidationPipeline:
    """A ``kind = "validation"`` pipeline (SI units).

    Attributes
    ----------
    truths : dict of model -> dict of parameter -> SI value
        True parameter sets (tau s, alpha 1/m, load N, beta N s/m, theta_M).
    stiffnesses : tuple of float
        Design stiffnesses, N/m.
    noise : float
        Relative one-sigma Gaussian noise of V_c.
    replicas, seed : int
        Data sets per true model, and the seed of the noise.
    settings : calib.fit.FitSettings
        Fit settings (posterior on; ``out_dir`` is the validation output directory).
    """

    path: Path
    truths: dict[str, dict[str, float]]
    stiffnesses: tuple[float, ...]
    noise: float
    replicas: int
    seed: int
    settings: Any
    out_dir: Path

    kind: str = "validation"


TOP_KEYS = {
    "fit": (
        "kind",
        "description",
        "posterior",
        "data",
        "models",
        "priors",
        "sampler",
        "evidence",
        "output",
    ),
    "validation": (
        "kind",
        "description",
        "truth",
        "design",
        "models",
        "priors",
        "sampler",
        "evidence",
        "output",
    ),
}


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
    r = _Reader(path.resolve().parent)
    kind = doc.get("kind")
    kinds = ("fit", "validation", "paper")
    if kind not in kinds:
        raise PipelineError(
            shown, [f"kind: expected one of {', '.join(map(repr, kinds))}, got {kind!r}"]
        )
    description = doc.get("description", "")
    if not isinstance(description, str):
        r.problem("description", f"expected a string, got {description!r}")
    if kind == "paper":
        from calib.paper import read_paper_settings

        result = read_paper_settings(r, doc, path)
    else:
        r.unknown(doc, TOP_KEYS[kind], "")
        reader: Callable = _read_fit if kind == "fit" else _read_validation
        result = reader(r, doc, path, check_files)
    if r.problems:
        raise PipelineError(shown, r.problems)
    return result


def _read_fit(r: _Reader, doc: dict, path: Path, check_files: bool) -> FitPipeline | None:
    from calib.fit import FitSettings

    data = r.table(doc, "data", required=True)
    r.unknown(data, ("files",), "[data]")
    files = []
    if "files" not in data and "data" in doc:
        r.problem("[data] files", "missing key")
    elif "files" in data:
        value = data["files"]
        if not isinstance(value, list) or not value:
            r.problem("[data] files", f"expected a non-empty list of paths, got {value!r}")
        else:
            for i, item in enumerate(value):
                p = r.path(item, f"[data] files[{i}]", must_exist=check_files)
                if p is not None:
                    files.append(p)
    kwargs = _fit_settings_kwargs(r, doc)
    _, out_dir = _output_table(r, doc, ("dir", "resume"))
    output = doc.get("output", {}) if isinstance(doc.get("output"), dict) else {}
    kwargs["resume"] = r.boolean(output, "resume", "[output]", False)
    kwargs["posterior"] = r.boolean(doc, "posterior", "", True)
    kwargs["out_dir"] = out_dir
    if r.problems:
        return None
    return FitPipeline(path=path, files=tuple(files), settings=FitSettings(**kwargs))


def _read_stiffness_design(r: _Reader, design: dict) -> tuple[float, ...] | None:
    import numpy as np

    where = "[design] stiffnesses"
    value = design.get("stiffnesses")
    if value is None:
        r.problem(where, "missing key")
        return None
    if isinstance(value, list):
        ks = r.quantities(design, "stiffnesses", "[design]", "stiffness", positive=True)
        return tuple(ks) if ks else None
    if isinstance(value, dict):
        r.unknown(value, ("from", "to", "count"), where)
        lo = r.quantity(value, "from", where, "stiffness", positive=True, required=True)
        hi = r.quantity(value, "to", where, "stiffness", positive=True, required=True)
        n = r.integer(value, "count", where, minimum=2, required=True)
        if lo is not None and hi is not None and not hi > lo:
            r.problem(
                where, f"'to' must exceed 'from', got {value.get('from')!r} .. {value.get('to')!r}"
            )
            return None
        if None in (lo, hi, n):
            return None
        return tuple(float(k) for k in np.geomspace(lo, hi, n))
    r.problem(
        where,
        "expected a list of stiffnesses or a table {from, to, count} (log-spaced), "
        f"got {value!r}",
    )
    return None


def _read_validation(
    r: _Reader, doc: dict, path: Path, check_files: bool
) -> ValidationPipeline | None:
    from calib.fit import FitSettings
    from calib.models import PAPER_PARAMETERS

    del check_files  # a validation pipeline reads no data files
    truth = r.table(doc, "truth", required=True)
    truths: dict[str, dict[str, float]] = {}
    for model, table in truth.items():
        where = f"[truth.{model}]"
        if model not in MODELS:
            r.problem(where, "unknown model (expected 'I' or 'II')")
            continue
        if not isinstance(table, dict):
            r.problem(where, f"expected a table, got {table!r}")
            continue
        r.unknown(table, TRUTH_QUANTITIES, where)
        values = {}
        for name, kind in TRUTH_QUANTITIES.items():
            default = getattr(PAPER_PARAMETERS, name) if name not in ("tau", "alpha") else None
            values[name] = r.quantity(
                table, name, where, kind, default, positive=True, required=name in ("tau", "alpha")
            )
        if None not in values.values():
            truths[model] = values
    if "truth" in doc and not truth:
        r.problem("[truth]", "give at least one of [truth.I], [truth.II]")

    design = r.table(doc, "design", required=True)
    r.unknown(design, ("stiffnesses", "noise", "replicas", "seed"), "[design]")
    ks = _read_stiffness_design(r, design) if "design" in doc else None
    noise = r.number(design, "noise", "[design]", 0.03, positive=True)
    replicas = r.integer(design, "replicas", "[design]", 3, minimum=1)
    seed = r.integer(design, "seed", "[design]", 1, minimum=0)

    kwargs = _fit_settings_kwargs(r, doc)
    _, out_dir = _output_table(r, doc)
    if out_dir is None:
        out_dir = (path.resolve().parent.parent / "reports" / path.stem).resolve()
    if r.problems:
        return None
    kwargs.update(out_dir=out_dir, posterior=True)
    return ValidationPipeline(
        path=path,
        truths=truths,
        stiffnesses=ks,
        noise=noise,
        replicas=replicas,
        seed=seed,
        settings=FitSettings(**kwargs),
        out_dir=out_dir,
    )


# ----------------------------------------------------------------------------------------
# running


def run_pipeline(
    pipeline, *, out_dir: str | Path | None = None, progress: Callable | None = None
) -> list[Path]:
    """Run a loaded pipeline; returns the files and directories it wrote.

    ``out_dir`` (e.g. ``calib run --out``) overrides the pipeline's ``[output] dir``.
    ``progress(message)`` is called at each stage of a validation or paper pipeline
    (a fit pipeline reports through its ``[sampler] progress``).
    """
    from dataclasses import replace

    command = f"calib run {pipeline.path}"
    if isinstance(pipeline, FitPipeline):
        from calib import fit

        settings = pipeline.settings
        if out_dir is not None:
            settings = replace(settings, out_dir=Path(out_dir))
        written = fit.run_fit(list(pipeline.files), settings, command=command)
        return [Path(written)]
    if isinstance(pipeline, ValidationPipeline):
        if out_dir is not None:
            pipeline = replace(pipeline, out_dir=Path(out_dir))
        return run_validation(pipeline, command=command, progress=progress)
    from calib.paper import PaperSettings, run_paper

    if isinstance(pipeline, PaperSettings):
        if out_dir is not None:
            pipeline = replace(pipeline, out_dir=Path(out_dir))
        return run_paper(pipeline, progress=progress, command=command)
    raise TypeError(f"not a pipeline: {pipeline!r}")


@dataclass(frozen=True)
class ReplicaResult:
    """One synthetic data set fitted back (SI units).

    ``estimates[model][param]`` holds median, q025, q975 (and best_fit when given)
    of the fitted ``model``'s posterior; ``covered[param]`` says whether the 95 %
    interval of the true model's fit covers the truth; ``picked`` is the model
    that log_bayes_factor_II_vs_I favours.
    """

    true_model: str
    replica: int
    table: Path
    fit_dir: Path
    truth: dict[str, float]
    estimates: dict[str, dict[str, dict[str, float]]]
    covered: dict[str, bool]
    log_bayes_factor_II_vs_I: float | None
    picked: str | None
    correct_model: bool | None
    warnings: tuple[str, ...] = field(default=())


def synthetic_vc_table(
    model: str,
    truth: dict[str, float],
    stiffnesses,
    noise: float,
    rng,
):
    """Synthetic V_c(up) against k: the fast simulation method plus relative Gaussian noise.

    Returns (k N/m, V_c observed m/s, one-sigma error m/s, V_c true m/s).
    """
    import numpy as np

    from calib.models import FrictionParameters
    from calib.simulate.phase import phase_point

    params = FrictionParameters(
        tau=truth["tau"],
        alpha=truth["alpha"],
        load=truth["load"],
        beta=truth["beta"],
        theta_M=truth["theta_M"],
    )
    ks = np.asarray(stiffnesses, float)
    vc_true = np.array([phase_point(model, params, float(k), method="fast").Vc_up for k in ks])
    bad = ks[~(vc_true > 0)]
    if bad.size:
        raise InputError(
            f"[design] stiffnesses: no stick slip for model {model} at k = "
            f"{', '.join(f'{k:.4g}' for k in bad)} N/m (at or above k_max for [truth.{model}])"
        )
    observed = vc_true * (1.0 + noise * rng.standard_normal(ks.size))
    return ks, observed, noise * np.abs(observed), vc_true


def _read_summary(fit_dir: Path) -> dict:
    import json

    summary = fit_dir / "summary.json"
    try:
        return json.loads(summary.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise InputError(f"cannot read the fit summary {summary}: {exc}") from None


def _estimates(summary: dict, models) -> dict[str, dict[str, dict[str, float]]]:
    out = {}
    for model in models:
        params = summary.get("models", {}).get(model, {}).get("parameters", {})
        out[model] = {
            name: {
                key: params[name][key]
                for key in ("median", "q025", "q975", "best_fit")
                if isinstance(params.get(name), dict) and params[name].get(key) is not None
            }
            for name in ("tau", "alpha")
            if name in params
        }
    return out


def run_validation(
    pipeline: ValidationPipeline, *, command: str = "", progress: Callable | None = None
) -> list[Path]:
    """Generate, fit and score every (true model, replica); writes validation.json and
    a small HTML report into ``pipeline.out_dir`` and returns the files written."""
    from calib.io.lock import lock_output_dir

    out = Path(pipeline.out_dir)
    out.mkdir(parents=True, exist_ok=True)
    with lock_output_dir(out, command=command):  # one run per output directory
        return _run_validation_locked(pipeline, out, command, progress)


def _run_validation_locked(pipeline, out: Path, command: str, progress) -> list[Path]:
    """The body of :func:`run_validation`, run while ``out``'s lock is held."""
    from dataclasses import replace

    import numpy as np

    from calib import fit
    from calib.io import write_vc_table
    from calib.report.io import write_json_atomic

    (out / "data").mkdir(parents=True, exist_ok=True)
    results: list[ReplicaResult] = []
    for m_index, (model, truth) in enumerate(sorted(pipeline.truths.items())):
        for replica in range(pipeline.replicas):
            rng = np.random.default_rng([pipeline.seed, m_index, replica])
            ks, vc, err, _ = synthetic_vc_table(
                model, truth, pipeline.stiffnesses, pipeline.noise, rng
            )
            name = f"truth_{model}_replica_{replica:02d}"
            table = write_vc_table(
                out / "data" / f"{name}.csv",
                ks,
                vc,
                err,
                "up",
                header={
                    "load": truth["load"],
                    "beta": truth["beta"],
                    "theta_M": truth["theta_M"],
                    "source": (
                        f"synthetic: model {model} V_c(up) by calib's fast method, "
                        f"{pipeline.noise:g} relative Gaussian noise, seed "
                        f"[{pipeline.seed}, {m_index}, {replica}] ({command or 'calib run'})"
                    ),
                },
            )
            fit_dir = out / "fits" / name
            settings = replace(
                pipeline.settings,
                out_dir=fit_dir,
                posterior=True,
                seed=pipeline.settings.seed + 1000 * m_index + replica,
            )
            if progress:
                progress(f"fitting {name}")
            fit_dir = Path(fit.run_fit([table], settings, command=command))
            results.append(_score(model, replica, table, fit_dir, truth, settings.models))
    payload = validation_payload(pipeline, results)
    written = [write_json_atomic(out / "validation.json", payload)]
    written.append(_write_validation_report(out, payload, results))
    return written


def _score(model, replica, table, fit_dir, truth, models) -> ReplicaResult:
    summary = _read_summary(fit_dir)
    estimates = _estimates(summary, models)
    own = estimates.get(model, {})
    covered = {}
    notes = []
    for name in ("tau", "alpha"):
        e = own.get(name, {})
        if "q025" in e and "q975" in e:
            covered[name] = bool(e["q025"] <= truth[name] <= e["q975"])
        else:
            notes.append(f"summary.json has no 95 % interval of {name} for model {model}")
    lbf = summary.get("log_bayes_factor_II_vs_I")
    lbf = float(lbf) if isinstance(lbf, int | float) and math.isfinite(lbf) else None
    picked = None if lbf is None or lbf == 0 else ("II" if lbf > 0 else "I")
    return ReplicaResult(
        true_model=model,
        replica=replica,
        table=Path(table),
        fit_dir=fit_dir,
        truth={k: truth[k] for k in ("tau", "alpha")},
        estimates=estimates,
        covered=covered,
        log_bayes_factor_II_vs_I=lbf,
        picked=picked,
        correct_model=None if picked is None else picked == model,
        warnings=tuple(notes),
    )


def validation_payload(pipeline: ValidationPipeline, results: list[ReplicaResult]) -> dict:
    """The content of validation.json (SI units): settings, per-replica rows, and rates."""
    from dataclasses import asdict

    summary: dict[str, dict] = {}
    for model in sorted(pipeline.truths):
        rows = [r for r in results if r.true_model == model]
        cov = {
            name: [r.covered[name] for r in rows if name in r.covered] for name in ("tau", "alpha")
        }
        choice = [r.correct_model for r in rows if r.correct_model is not None]
        summary[model] = {
            "replicas": len(rows),
            "coverage_95": {name: (sum(v) / len(v) if v else None) for name, v in cov.items()},
            "model_choice_rate": sum(choice) / len(choice) if choice else None,
        }
    settings = asdict(pipeline.settings)
    settings["priors"] = {k: asdict(v) for k, v in pipeline.settings.priors.items()}
    return {
        "pipeline": str(pipeline.path),
        "units": {"tau": "s", "alpha": "1/m", "k": "N/m", "V_c": "m/s"},
        "design": {
            "stiffnesses": list(pipeline.stiffnesses),
            "noise": pipeline.noise,
            "replicas": pipeline.replicas,
            "seed": pipeline.seed,
            "method": "V_c(up) by calib.simulate.phase.phase_point(method='fast')",
        },
        "truth": pipeline.truths,
        "fit_settings": {k: v for k, v in settings.items() if k != "out_dir"},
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


_VALIDATION_TEMPLATE = """\
<!DOCTYPE html>
<html lang="en">
<head>
<meta charset="utf-8">
<meta http-equiv="Content-Security-Policy"
 content="default-src 'none'; img-src data:; style-src 'unsafe-inline'">
<title>calib validation: {{ name }}</title>
<style>
 body { font-family: system-ui, sans-serif; max-width: 70rem; margin: 0 auto; padding: 1.5rem; }
 table { border-collapse: collapse; font-size: 0.9rem; }
 th, td { border-bottom: 1px solid #d0d0d0; padding: 0.2rem 0.5rem; text-align: right; }
 th { background: #f4f6f8; } .bad { color: #D55E00; font-weight: 600; }
 img { max-width: 100%; }
</style>
</head>
<body>
<h1>Synthetic validation: {{ name }}</h1>
<p>{{ replicas }} replica(s) per true model; {{ n_k }} stiffnesses
from {{ k_lo }} to {{ k_hi }} N/m;
{{ noise_pct }} % relative Gaussian noise on V<sub>c</sub>(up) (calib's fast method).
Fits: {{ command }}.</p>
<h2>Coverage and model choice</h2>
<table>
<tr><th>true model</th><th>replicas</th><th>95 % coverage of tau</th><th>95 % coverage of alpha</th>
<th>Bayes factor picks the true model</th></tr>
{% for model, s in summary.items() %}
<tr><td>{{ model }}</td><td>{{ s.replicas }}</td><td>{{ fmt(s.coverage_95.tau) }}</td>
<td>{{ fmt(s.coverage_95.alpha) }}</td><td>{{ fmt(s.model_choice_rate) }}</td></tr>
{% endfor %}
</table>
<figure><img alt="estimates against truth" src="data:image/png;base64,{{ figure }}">
<figcaption>Posterior median and 95 % interval of the true model's fit,
divided by the truth.</figcaption></figure>
<h2>Every replica</h2>
<table>
<tr><th>true</th><th>replica</th><th>tau true [s]</th><th>tau median [2.5 %, 97.5 %]</th>
<th>1/alpha true [um]</th><th>alpha median [2.5 %, 97.5 %] [1/um]</th><th>ln B(II/I)</th>
<th>picked</th></tr>
{% for r in rows %}
<tr><td>{{ r.true_model }}</td><td>{{ r.replica }}</td><td>{{ r.tau_true }}</td>
<td class="{{ '' if r.tau_ok else 'bad' }}">{{ r.tau_est }}</td><td>{{ r.melt_true }}</td>
<td class="{{ '' if r.alpha_ok else 'bad' }}">{{ r.alpha_est }}</td><td>{{ r.lbf }}</td>
<td class="{{ '' if r.pick_ok else 'bad' }}">{{ r.picked }}</td></tr>
{% endfor %}
</table>
</body>
</html>
"""


def _interval(e: dict, scale: float) -> str:
    if not {"median", "q025", "q975"} <= set(e):
        return "-"
    return f"{e['median'] * scale:.4g} [{e['q025'] * scale:.4g}, {e['q975'] * scale:.4g}]"


def _write_validation_report(out: Path, payload: dict, results: list[ReplicaResult]) -> Path:
    import base64

    import jinja2
    import numpy as np
    from matplotlib.figure import Figure

    from calib.report.figures import to_png
    from calib.report.io import atomic_write_text
    from calib.report.style import MODEL_COLOURS, report_style

    with report_style():
        fig = Figure(figsize=(7.0, 3.4), layout="constrained")
        axes = fig.subplots(1, 2, sharey=True)
        for ax, name in zip(axes, ("tau", "alpha"), strict=True):
            for i, r in enumerate(results):
                e = r.estimates.get(r.true_model, {}).get(name, {})
                if not {"median", "q025", "q975"} <= set(e):
                    continue
                t = r.truth[name]
                ax.errorbar(
                    i,
                    e["median"] / t,
                    yerr=[[(e["median"] - e["q025"]) / t], [(e["q975"] - e["median"]) / t]],
                    fmt="o",
                    color=MODEL_COLOURS[r.true_model],
                    label=f"truth: model {r.true_model}",
                )
            ax.axhline(1.0, color="black", lw=0.8)
            ax.set_title(f"{name}: estimate / truth")
            ax.set_xlabel("replica")
            ax.set_xticks(np.arange(len(results)))
            handles, labels = ax.get_legend_handles_labels()
            unique = dict(zip(labels, handles, strict=True))
            if unique:
                ax.legend(unique.values(), unique.keys())
        png = to_png(fig, dpi=100)

    def fmt(x):
        return "-" if x is None else f"{x:.0%}"

    rows = []
    for r in results:
        own = r.estimates.get(r.true_model, {})
        rows.append(
            {
                "true_model": r.true_model,
                "replica": r.replica,
                "tau_true": f"{r.truth['tau']:.4g}",
                "tau_est": _interval(own.get("tau", {}), 1.0),
                "tau_ok": r.covered.get("tau", False),
                "melt_true": f"{1e6 / r.truth['alpha']:.4g}",
                "alpha_est": _interval(own.get("alpha", {}), 1e-6),
                "alpha_ok": r.covered.get("alpha", False),
                "lbf": "-"
                if r.log_bayes_factor_II_vs_I is None
                else f"{r.log_bayes_factor_II_vs_I:.3g}",
                "picked": r.picked or "-",
                "pick_ok": bool(r.correct_model),
            }
        )
    design = payload["design"]
    env = jinja2.Environment(autoescape=True, undefined=jinja2.StrictUndefined)
    html = env.from_string(_VALIDATION_TEMPLATE).render(
        name=Path(payload["pipeline"]).stem,
        replicas=design["replicas"],
        n_k=len(design["stiffnesses"]),
        k_lo=f"{min(design['stiffnesses']):.4g}",
        k_hi=f"{max(design['stiffnesses']):.4g}",
        noise_pct=f"{100 * design['noise']:g}",
        command=f"walkers {payload['fit_settings']['walkers']}, "
        f"{payload['fit_settings']['temperatures']} temperatures",
        summary=payload["summary"],
        fmt=fmt,
        figure=base64.b64encode(png).decode("ascii"),
        rows=rows,
    )
    return atomic_write_text(out / "report.html", html)
