"""A Problem binds a friction law to observables (data) and to the experiment's headers.

It derives, from what the law and the observables declare, everything inference
needs: the sampled coordinates (the law's fitted parameters, in log10 where their
scale is 'log'; the observables' nuisance parameters; header parameters that carry
an error or a prior), the joint prior, and a vectorised log-likelihood
``ln L(x)`` over those coordinates. Estimators, samplers and evidence estimators see
only a Problem (or just its log-likelihood and prior).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from calib.errors import InputError
from calib.laws.base import FrictionLaw, ParameterSpec, PriorSpec
from calib.observables.base import Observable

if TYPE_CHECKING:
    from calib.priors import JointPrior


@dataclass(frozen=True)
class HeaderValue:
    """A parameter value read from file headers (SI), with its stated error or None."""

    value: float
    error: float | None = None


@dataclass(frozen=True)
class Coordinate:
    """One sampled coordinate: its name, the parameter it encodes and that spec."""

    name: str
    spec: ParameterSpec
    #: 'law', 'free' (a header parameter given a prior), 'model' (a nuisance parameter that
    #: enters the prediction, e.g. a trend: least squares fit it too), 'nuisance' or 'header'
    source: str


def make_prior(spec: ParameterSpec, prior: PriorSpec | None, header: HeaderValue | None = None):
    """The 1-d prior of ``spec``'s sampled coordinate.

    Log-scale coordinates (log10 of the value) take 'log-uniform' priors only (uniform
    in log10). Linear coordinates take 'uniform', 'log-uniform', 'normal' and
    'truncated-normal' (both cut to the parameter's bounds). Without a prior, a header
    value with an error becomes N(value, error) cut to the bounds (in log10, with the
    error propagated, for a log-scale parameter).
    """
    from calib.priors import LogUniform, TruncatedNormal, Uniform

    where = f"prior of {spec.name}"
    if prior is None and header is not None and header.error is not None:
        lo, hi = spec.bounds
        if spec.scale == "log":
            # a measured value +- error of a parameter sampled in log10 (delta method)
            sd = header.error / (header.value * math.log(10.0))
            low = math.log10(lo) if lo > 0 else -math.inf
            return TruncatedNormal(math.log10(header.value), sd, low, math.log10(hi))
        return TruncatedNormal(header.value, header.error, lo, hi)
    prior = prior if prior is not None else spec.prior
    if prior is None:
        raise InputError(f"{where}: none given and none by default")
    problems = prior.problems(where)
    if problems:
        raise InputError("; ".join(problems))
    if spec.scale == "log":
        if prior.dist != "log-uniform":
            raise InputError(
                f"{where}: {spec.name} is sampled in log10, so only 'log-uniform' is supported "
                f"(got {prior.dist!r})"
            )
        return Uniform(math.log10(prior.low), math.log10(prior.high))
    if prior.dist == "uniform":
        return Uniform(prior.low, prior.high)
    if prior.dist == "log-uniform":
        return LogUniform(prior.low, prior.high)
    lo, hi = spec.bounds
    return TruncatedNormal(prior.mu, prior.sigma, low=lo, high=hi)


@dataclass(frozen=True, eq=False)
class Problem:
    """A friction law, its observables and the experiment's header values.

    Parameters
    ----------
    law : FrictionLaw
    observables : sequence of Observable
    header : mapping name -> HeaderValue
        Values of the law's header parameters from the files (defaults otherwise).
    priors : mapping name -> PriorSpec
        Overrides of default priors (any parameter; a header parameter given a prior
        is sampled).
    fixed : mapping name -> float
        Parameters held at a value (SI), fitted ones included: they are not sampled.
    free : collection of str
        Header parameters estimated like fitted ones (least squares and posterior), from
        their spec's prior or one given in ``priors`` (e.g. a machine stiffness).
    stage : {'analytic', 'simulation'}
        How the observables predict (closed forms, or the simulation).
    """

    law: FrictionLaw
    observables: tuple[Observable, ...]
    header: Mapping[str, HeaderValue] = field(default_factory=dict)
    priors: Mapping[str, PriorSpec] = field(default_factory=dict)
    fixed: Mapping[str, float] = field(default_factory=dict)
    stage: str = "simulation"
    free: frozenset = frozenset()
    #: names in ``fixed`` that the observables implied (not given): another set of
    #: observables (:meth:`with_observables`) implies its own
    implied: frozenset = frozenset()
    if TYPE_CHECKING:  # set by __post_init__ (derived, never given; no fields at run time)
        coordinates: tuple[Coordinate, ...] = field(init=False)
        prior: JointPrior = field(init=False)

    def __post_init__(self):
        object.__setattr__(self, "observables", tuple(self.observables))
        given = {k: v for k, v in dict(self.fixed).items() if k not in self.implied}
        implied = {}
        for o in self.observables:
            for name, value in o.fixed_values(self.law).items():
                implied.setdefault(name, value)  # the first observable's reference
        implied = {k: v for k, v in implied.items() if k not in given}
        object.__setattr__(self, "fixed", {**implied, **given})
        object.__setattr__(self, "implied", frozenset(implied))
        problems = []
        known = {s.name for s in self.law.specs} | {
            s.name for o in self.observables for s in o.nuisance()
        }
        object.__setattr__(self, "free", frozenset(self.free))
        for where, names in (
            ("prior", self.priors),
            ("fixed value", self.fixed),
            ("free parameter", self.free),
        ):
            problems += [
                f"{where} for unknown parameter {n!r} of law {self.law.key} (known: "
                f"{', '.join(sorted(known))})"
                for n in names
                if n not in known
            ]
        for o in self.observables:
            try:
                o.check_law(self.law)
            except InputError as exc:
                problems.append(str(exc))
        given = set(self.fixed) | set(self.header) | set(self.free)
        for s in self.law.specs:
            if s.default is None and s.name not in given:
                problems.append(
                    f"law {self.law.key} needs {s.name} ({s.description}, {s.unit or 'a number'}):"
                    f" state it in a file header ('# {s.name} = ...'), hold it at a value"
                    f" (calib fit --fix {s.name}=Q), or estimate it (--free {s.name})"
                )
        if problems:
            raise InputError("; ".join(problems))
        object.__setattr__(self, "coordinates", tuple(self._coordinates()))
        object.__setattr__(self, "prior", self._prior())

    # ----- coordinates and prior ----------------------------------------------------------
    def _coordinates(self):
        fitted = [s for s in self.law.fitted if s.name not in self.fixed]
        seen = set()
        nuisance, model = [], []
        for o in self.observables:
            in_model = {s.name for s in o.model_nuisance()}
            for s in o.nuisance():
                if s.name not in seen and s.name not in self.fixed:
                    seen.add(s.name)
                    (model if s.name in in_model else nuisance).append(s)
        sampled = [
            s for s in self.law.header_parameters if s.sampleable and s.name not in self.fixed
        ]
        free = [s for s in sampled if s.name in self.free]
        header = [
            s
            for s in sampled
            if s.name not in self.free
            and (
                s.name in self.priors
                or (s.name in self.header and self.header[s.name].error is not None)
            )
        ]
        for source, specs in (
            ("law", fitted),
            ("free", free),
            ("model", model),
            ("nuisance", nuisance),
            ("header", header),
        ):
            for s in specs:
                yield Coordinate(s.sampled_name, s, source)

    def _prior(self):
        from calib.priors import JointPrior

        priors = [
            make_prior(c.spec, self.priors.get(c.spec.name), self.header.get(c.spec.name))
            for c in self.coordinates
        ]
        return JointPrior(tuple(c.name for c in self.coordinates), tuple(priors))

    @property
    def names(self) -> tuple[str, ...]:
        """Names of the sampled coordinates, in order."""
        return tuple(c.name for c in self.coordinates)

    @property
    def ndim(self) -> int:
        return len(self.coordinates)

    @property
    def n_data(self) -> int:
        return sum(o.n for o in self.observables)

    @property
    def parts(self) -> list[str]:
        """One line per observable (the parts of the likelihood)."""
        return [o.description for o in self.observables]

    def value_of(self, name: str) -> float:
        """The value a parameter takes when it is not sampled (fixed, header or default)."""
        if name in self.fixed:
            return float(self.fixed[name])
        if name in self.header:
            return float(self.header[name].value)
        spec = next((s for s in self.law.specs if s.name == name), None)
        if spec is None or spec.default is None:
            raise InputError(f"parameter {name!r} of law {self.law.key} has no value")
        return float(spec.default)

    def with_stage(self, stage: str) -> Problem:
        """The same problem predicting at another stage."""
        from dataclasses import replace

        return replace(self, stage=stage)

    def with_observables(self, observables: Sequence[Observable]) -> Problem:
        from dataclasses import replace

        return replace(self, observables=tuple(observables))

    # ----- physical values --------------------------------------------------------------
    def physical(self, x) -> dict[str, np.ndarray]:
        """Values of every parameter (SI), arrays of shape (n,), at coordinates ``x`` (n, ndim)."""
        x = np.atleast_2d(np.asarray(x, float))
        n = x.shape[0]
        out: dict[str, np.ndarray] = {}
        for i, c in enumerate(self.coordinates):
            out[c.spec.name] = c.spec.from_sampled(x[:, i])
        for s in self.law.specs:
            if s.name not in out:
                out[s.name] = np.full(n, self.value_of(s.name))
        return out

    def coordinates_of(self, values: Mapping[str, float]) -> np.ndarray:
        """Sampled coordinates (ndim,) of physical values by name (missing ones: their
        fixed, header or default value)."""
        x = []
        for c in self.coordinates:
            v = values.get(c.spec.name)
            if v is None:
                v = self.value_of(c.spec.name)
            x.append(math.log10(v) if c.spec.scale == "log" else float(v))
        return np.array(x)

    # ----- likelihood -------------------------------------------------------------------
    def log_likelihood(self, x) -> np.ndarray | float:
        """ln L at coordinates ``x`` ((ndim,) or (n, ndim)); -inf where parameters are
        impossible."""
        single = np.ndim(x) == 1
        values = self.physical(x)
        total = sum(
            np.atleast_1d(o.log_likelihood(self.law, values, self.stage)) for o in self.observables
        )
        bad = self.law.invalid(values)
        if bad is not None:
            total = np.where(bad, -np.inf, total)
        return float(total[0]) if single else total

    __call__ = log_likelihood

    def chi2(self, x) -> float:
        """Chi-square of one coordinate vector (with the noise scale it implies)."""
        values = self.physical(x)
        return float(sum(o.chi2(self.law, values, self.stage) for o in self.observables))

    def predict(self, x) -> list[np.ndarray]:
        """Each observable's prediction at coordinates ``x``, shape (n, n_points)."""
        values = self.physical(x)
        return [o.predict(self.law, values, self.stage) for o in self.observables]

    def diagnostics(self, x) -> dict:
        """Summed observable diagnostics at coordinates ``x`` (e.g. posterior samples)."""
        values = self.physical(x)
        out: dict = {}
        for o in self.observables:
            for k, v in o.diagnostics(self.law, values).items():
                out[k] = out.get(k, 0) + v
        return out
