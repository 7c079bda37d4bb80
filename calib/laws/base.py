"""The friction-law interface: a law declares itself once, everything else is derived.

A law is one module with one :class:`FrictionLaw` subclass. The class declares

* ``name`` (and optional ``aliases``), ``title``, ``family`` and ``equation``;
* ``parameters``: a tuple of :class:`ParameterSpec` -- name, quantity and SI unit,
  default, bounds, linear or log scale, default prior, and whether the parameter
  is fitted or read from the file headers;
* ``observables``: the names of the measured quantities it can predict
  (``"critical_velocity"``, ``"stop_start"``, ``"trace"``, ``"friction_record"``);
* its state equations, steady state and closed forms, through the abstract methods
  of its family (:mod:`calib.laws.healing_melting`, :mod:`calib.laws.rate_state`).

The command-line options, pipeline keys, header keys, priors, start points, report
units and labels and the keys of ``summary.json`` are all derived from these
declarations. A law that misses a required part fails when its class is defined,
with a message naming the part (:class:`LawDefinitionError`).

Defining a concrete subclass registers it (:mod:`calib.laws`); nothing else needs to
be edited to make a law available to ``calib fit``, ``calib simulate`` and pipelines.
"""

from __future__ import annotations

import abc
import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from typing import Any, ClassVar

from calib.errors import InputError, LawDefinitionError
from calib.units import SI_UNITS

SCALES = ("linear", "log")
ROLES = ("fitted", "header")
PRIOR_DISTRIBUTIONS = ("log-uniform", "uniform", "normal", "truncated-normal")

#: measured quantities an observable can predict (see :mod:`calib.observables`)
KNOWN_OBSERVABLES = frozenset({"critical_velocity", "stop_start", "trace", "friction_record"})


@dataclass(frozen=True)
class PriorSpec:
    """A prior on one physical parameter, in SI units.

    ``dist`` is one of ``'log-uniform'``, ``'uniform'`` (bounds ``low``, ``high``),
    ``'normal'`` or ``'truncated-normal'`` (moments ``mu``, ``sigma``; the truncated one
    is cut to the parameter's bounds).
    """

    dist: str
    low: float | None = None
    high: float | None = None
    mu: float | None = None
    sigma: float | None = None

    def problems(self, where: str) -> list[str]:
        """Every fault of this specification, each prefixed by ``where``."""
        out = []
        if self.dist not in PRIOR_DISTRIBUTIONS:
            out.append(
                f"{where}: unknown distribution {self.dist!r}; expected one of "
                + ", ".join(PRIOR_DISTRIBUTIONS)
            )
            return out
        if self.dist in ("log-uniform", "uniform"):
            lo, hi = self.low, self.high
            if lo is None or hi is None:
                out.append(f"{where}: '{self.dist}' needs low and high")
            elif not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
                out.append(f"{where}: needs finite low < high, got low={lo!r}, high={hi!r}")
            elif self.dist == "log-uniform" and not lo > 0:
                out.append(f"{where}: 'log-uniform' needs 0 < low, got low={lo!r}")
        else:
            if self.mu is None or self.sigma is None:
                out.append(f"{where}: '{self.dist}' needs mu and sigma")
            elif not (math.isfinite(self.mu) and math.isfinite(self.sigma) and self.sigma > 0):
                out.append(
                    f"{where}: needs finite mu and sigma > 0, got mu={self.mu!r}, "
                    f"sigma={self.sigma!r}"
                )
        return out


@dataclass(frozen=True)
class Display:
    """How a report shows a parameter: ``value * factor`` in ``unit``, or, when
    ``inverse`` is set, ``factor / value`` (e.g. the melting length 1/alpha in um)."""

    unit: str
    factor: float = 1.0
    inverse: bool = False
    label: str = ""

    def convert(self, value):
        """The displayed number(s) for SI ``value`` (array-friendly)."""
        return self.factor / value if self.inverse else value * self.factor


@dataclass(frozen=True)
class ParameterSpec:
    """Everything calib needs to know about one parameter of a law.

    Attributes
    ----------
    name : str
        Identifier: option ``--<name>``, TOML key, header key, summary key.
    quantity : str
        Physical quantity, a key of :data:`calib.units.SI_UNITS` (gives the SI unit).
    description : str
        One line for ``--help`` and reports.
    default : float or None
        Value used when neither a file header nor the user gives one (None: required).
    bounds : (float, float)
        Physically allowed range (inclusive); least-squares fits stay inside it.
    scale : {'linear', 'log'}
        Fits and samplers work in log10 of a 'log' parameter.
    prior : PriorSpec or None
        Default prior of a fitted parameter.
    role : {'fitted', 'header'}
        'fitted': estimated from the data. 'header': read from the file headers (or
        its default); sampled only when a header states an error or a prior is given.
    sampleable : bool
        False for a header parameter that is never sampled (a convention, e.g. theta_m).
    search : (float, float) or None
        Range of the starting grid of least-squares fits (default: the prior's range).
    grid_points : int
        Points of that starting grid along this parameter.
    symbol : str
        Short symbol for tables and axes (text).
    display : Display or None
        How reports show it (default: the SI value in the SI unit).
    warn_if_default : bool
        A header parameter the fit relies on: say so when no file states it.
    header_unit : str
        Unit in which calib writes the parameter into file headers ('' : the SI unit).
    """

    name: str
    quantity: str
    description: str
    default: float | None = None
    bounds: tuple[float, float] = (-math.inf, math.inf)
    scale: str = "linear"
    prior: PriorSpec | None = None
    role: str = "fitted"
    sampleable: bool = True
    search: tuple[float, float] | None = None
    grid_points: int = 9
    symbol: str = ""
    display: Display | None = None
    warn_if_default: bool = False
    header_unit: str = ""

    def __post_init__(self):
        problems = []
        if not self.name.isidentifier():
            problems.append(f"name {self.name!r} is not an identifier")
        if self.quantity not in SI_UNITS:
            problems.append(
                f"quantity {self.quantity!r} is not one of {', '.join(sorted(SI_UNITS))}"
            )
        if self.scale not in SCALES:
            problems.append(f"scale must be one of {SCALES}, got {self.scale!r}")
        if self.role not in ROLES:
            problems.append(f"role must be one of {ROLES}, got {self.role!r}")
        lo, hi = self.bounds
        if not lo < hi:
            problems.append(f"bounds must have low < high, got {self.bounds!r}")
        if self.scale == "log" and not lo >= 0:
            problems.append(f"a log-scale parameter needs bounds >= 0, got {self.bounds!r}")
        if self.role == "fitted" and self.prior is None:
            problems.append("a fitted parameter needs a default prior")
        if self.prior is not None:
            problems += self.prior.problems("prior")
        if self.default is not None and not lo <= self.default <= hi:
            problems.append(f"default {self.default!r} lies outside bounds {self.bounds!r}")
        if problems:
            raise LawDefinitionError(f"parameter {self.name!r}: " + "; ".join(problems))

    @property
    def unit(self) -> str:
        """SI unit text ('' for dimensionless)."""
        return SI_UNITS[self.quantity]

    @property
    def sampled_name(self) -> str:
        """Name of the coordinate fits and samplers use: ``log10_<name>`` on a log scale."""
        return f"log10_{self.name}" if self.scale == "log" else self.name

    def to_sampled(self, value):
        """Physical SI value -> sampler coordinate."""
        import numpy as np

        return np.log10(value) if self.scale == "log" else value

    def from_sampled(self, x):
        """Sampler coordinate -> physical SI value."""
        return 10.0**x if self.scale == "log" else x

    @property
    def search_range(self) -> tuple[float, float]:
        """Physical range of the least-squares starting grid."""
        if self.search is not None:
            return self.search
        if self.prior is not None and self.prior.low is not None:
            return (self.prior.low, self.prior.high)
        return self.bounds

    def check(self, value: float) -> str | None:
        """Why ``value`` is not allowed, or None."""
        if not isinstance(value, int | float) or not math.isfinite(value):
            return f"{self.name} must be a finite number, got {value!r}"
        lo, hi = self.bounds
        if not lo <= value <= hi:
            return f"{self.name} = {value:g} lies outside its allowed range [{lo:g}, {hi:g}]"
        return None

    def renamed(self, name: str, description: str | None = None) -> ParameterSpec:
        """The same specification under another name (a second state variable's b2, Dc2)."""
        from dataclasses import replace

        display = self.display
        if display is not None and display.label == self.name:
            display = replace(display, label=name)
        return replace(
            self,
            name=name,
            description=description or self.description,
            symbol=name if self.symbol == self.name else self.symbol,
            display=display,
        )


@dataclass(frozen=True)
class ParameterSet(Mapping):
    """Physical parameter values of one law (SI), validated against its specs.

    A read-only mapping ``name -> float`` that also allows ``params.tau``. Build it
    with :meth:`FrictionLaw.parameter_set`, which fills in defaults.
    """

    law: str
    values: Mapping[str, float] = field(default_factory=dict)

    def __getitem__(self, key: str) -> float:
        return self.values[key]

    def __iter__(self):
        return iter(self.values)

    def __len__(self) -> int:
        return len(self.values)

    def __getattr__(self, key: str) -> float:
        try:
            return self.__dict__["values"][key]
        except KeyError:
            raise AttributeError(key) from None

    def replace(self, **changes: float) -> ParameterSet:
        """A copy with some values changed (not validated again; see the law)."""
        return ParameterSet(self.law, {**self.values, **changes})

    def __repr__(self) -> str:
        inner = ", ".join(f"{k}={v:g}" for k, v in self.values.items())
        return f"ParameterSet({self.law}: {inner})"


class FrictionLaw(abc.ABC):
    """A rate-and-state friction law (see the module docstring for what it declares).

    Subclasses that are themselves families pass ``abstract=True`` in the class
    statement (``class HealingMeltingLaw(FrictionLaw, abstract=True)``); a concrete
    law is checked and registered when it is defined.
    """

    name: ClassVar[str]
    title: ClassVar[str]
    family: ClassVar[str]
    equation: ClassVar[str]
    parameters: ClassVar[tuple[ParameterSpec, ...]]
    observables: ClassVar[frozenset[str]]
    aliases: ClassVar[tuple[str, ...]] = ()
    #: reference of the law (shown in reports)
    reference: ClassVar[str] = ""

    _REQUIRED_ATTRIBUTES: ClassVar[tuple[str, ...]] = (
        "name",
        "title",
        "family",
        "equation",
        "parameters",
        "observables",
    )

    def __new__(cls, *args, **kwargs):
        if cls.__dict__.get("_abstract_family", False):
            raise TypeError(f"{cls.__name__} is a family of laws, not a law: define a subclass")
        return super().__new__(cls)

    def __init_subclass__(cls, abstract: bool = False, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        cls._abstract_family = abstract
        if abstract:
            return
        cls._check_definition()
        from calib.laws import registry

        registry.register(cls)

    @classmethod
    def _check_definition(cls) -> None:
        missing = [a for a in cls._REQUIRED_ATTRIBUTES if not hasattr(cls, a)]
        problems = [f"class attribute '{a}' is missing" for a in missing]
        abstract = sorted(getattr(cls, "__abstractmethods__", ()))
        problems += [f"method '{m}' is not implemented" for m in abstract]
        if not missing:
            if not (isinstance(cls.name, str) and cls.name.strip()):
                problems.append(f"'name' must be a non-empty string, got {cls.name!r}")
            specs = cls.parameters
            if not (isinstance(specs, tuple) and specs) or not all(
                isinstance(s, ParameterSpec) for s in specs
            ):
                problems.append("'parameters' must be a non-empty tuple of ParameterSpec")
            else:
                names = [s.name for s in specs]
                dup = sorted({n for n in names if names.count(n) > 1})
                if dup:
                    problems.append(f"'parameters' names {dup} more than once")
                if not any(s.role == "fitted" for s in specs):
                    problems.append("'parameters' declares no fitted parameter")
            obs = cls.observables
            if not isinstance(obs, frozenset) or not obs:
                problems.append("'observables' must be a non-empty frozenset of names")
            else:
                unknown = sorted(obs - KNOWN_OBSERVABLES)
                if unknown:
                    problems.append(
                        f"'observables' names unknown observables {unknown}; known: "
                        + ", ".join(sorted(KNOWN_OBSERVABLES))
                    )
        problems += cls._check_family()
        if problems:
            raise LawDefinitionError(
                f"friction law {cls.__name__} is incomplete: " + "; ".join(problems)
            )

    @classmethod
    def _check_family(cls) -> list[str]:
        """Family-specific declarations a concrete law must make (overridden by families)."""
        return []

    # ----- parameters --------------------------------------------------------------------
    @property
    def key(self) -> str:
        """Key of this law in results (``summary.json``) and on the command line."""
        return self.name

    @property
    def specs(self) -> tuple[ParameterSpec, ...]:
        """Parameter specifications of this law instance (a family may expand them)."""
        return self.parameters

    def spec(self, name: str) -> ParameterSpec:
        """The specification of parameter ``name``."""
        for s in self.specs:
            if s.name == name:
                return s
        raise InputError(
            f"law {self.key} has no parameter {name!r}; its parameters are "
            + ", ".join(s.name for s in self.specs)
        )

    @property
    def fitted(self) -> tuple[ParameterSpec, ...]:
        """Specifications of the parameters estimated from data, in declaration order."""
        return tuple(s for s in self.specs if s.role == "fitted")

    @property
    def header_parameters(self) -> tuple[ParameterSpec, ...]:
        """Specifications of the parameters read from file headers."""
        return tuple(s for s in self.specs if s.role == "header")

    def defaults(self) -> dict[str, float]:
        """Default values of every parameter that has one (SI)."""
        return {s.name: s.default for s in self.specs if s.default is not None}

    def parameter_set(self, values: Mapping[str, float] | None = None, **more: float):
        """Validated parameter values with defaults filled in (SI).

        Raises :class:`calib.errors.InputError` listing every unknown, missing or
        out-of-range value at once.
        """
        given = {**(values or {}), **more}
        known = {s.name for s in self.specs}
        problems = [
            f"unknown parameter {k!r} for law {self.key} (known: {', '.join(sorted(known))})"
            for k in given
            if k not in known
        ]
        out = {}
        for s in self.specs:
            v = given.get(s.name, s.default)
            if v is None:
                problems.append(f"parameter {s.name!r} of law {self.key} needs a value")
                continue
            v = float(v) if isinstance(v, int | float) else v
            why = s.check(v)
            if why:
                problems.append(why)
            out[s.name] = v
        problems += self.check_values(out) if not problems else []
        if problems:
            raise InputError("; ".join(problems))
        return ParameterSet(self.key, out)

    def check_values(self, values: Mapping[str, float]) -> list[str]:
        """Cross-parameter constraints (e.g. theta_M > theta_m); none by default."""
        return []

    def invalid(self, values: Mapping[str, Any]):
        """Vectorised: True for parameter sets outside the allowed region (arrays by name).

        Out-of-bounds values and the law's cross-parameter constraints; a
        log-likelihood returns -inf there.
        """
        import numpy as np

        bad = None
        for s in self.specs:
            if s.name not in values:
                continue
            v = np.asarray(values[s.name], float)
            lo, hi = s.bounds
            out = ~((v >= lo) & (v <= hi))
            bad = out if bad is None else bad | out
        extra = self.invalid_combination(values)
        if extra is not None:
            bad = extra if bad is None else bad | extra
        return bad

    def invalid_combination(self, values: Mapping[str, Any]):
        """Vectorised cross-parameter constraint (None: there is none)."""
        return None

    @abc.abstractmethod
    def steady_friction(self, values: Mapping[str, Any], V):
        """Friction in steady sliding at velocity ``V`` (m/s, array-friendly), in
        :attr:`friction_unit` ('N' for a force, '' for a friction coefficient)."""

    #: unit of :meth:`steady_friction`
    friction_unit: ClassVar[str] = ""

    def supports(self, observable: str) -> bool:
        """Whether this law can predict the named observable."""
        return observable in self.observables

    def describe(self) -> str:
        """One paragraph for ``--help`` and reports."""
        lines = [f"{self.title} ({self.key}): {self.equation}"]
        for s in self.specs:
            unit = f" [{s.unit}]" if s.unit else ""
            default = "" if s.default is None else f", default {s.default:g}"
            lines.append(f"  {s.name}{unit}: {s.description} ({s.role}{default})")
        return "\n".join(lines)

    def __repr__(self) -> str:
        return f"<friction law {self.key}>"

    def __eq__(self, other) -> bool:
        return type(other) is type(self) and other.key == self.key

    def __hash__(self) -> int:
        return hash((type(self), self.key))

    def __reduce__(self):
        # laws travel to worker processes by name (a registered class), not by pickle state
        from calib.laws.registry import get_law

        return (get_law, (self.key,))


def spec_names(specs: Iterable[ParameterSpec]) -> list[str]:
    """The names of ``specs``, in order."""
    return [s.name for s in specs]
