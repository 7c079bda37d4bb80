"""Proper (normalised) prior distributions and their product over named parameters.

Every prior here integrates to one over its support, because the Bayesian
evidence is only defined for proper priors. Each is a small object with a
vectorised :meth:`Prior.logpdf`, a :meth:`Prior.sample` that takes an explicit
:class:`numpy.random.Generator`, closed support bounds and a one-line
:meth:`Prior.describe`. Samplers work directly in the parameter space these
priors are written in; there is no hidden transform.
"""

from __future__ import annotations

import abc
import math
from collections.abc import Sequence

import numpy as np
from scipy import special, stats

from calib.errors import InputError

__all__ = [
    "JointPrior",
    "LogUniform",
    "Normal",
    "Prior",
    "TruncatedNormal",
    "Uniform",
]


def _finite(name: str, value: float, problems: list[str]) -> float:
    try:
        value = float(value)
    except (TypeError, ValueError):
        problems.append(f"{name} must be a number, got {value!r}")
        return math.nan
    if not math.isfinite(value):
        problems.append(f"{name} must be finite, got {value!r}")
    return value


def _raise(kind: str, problems: list[str]) -> None:
    if problems:
        raise InputError(f"{kind} prior: " + "; ".join(problems))


class Prior(abc.ABC):
    """A proper one-dimensional prior density.

    Subclasses give :meth:`logpdf`, :meth:`sample`, :attr:`low`, :attr:`high`
    and :meth:`describe`. ``logpdf`` is ``-inf`` outside the closed support
    ``[low, high]``.
    """

    @property
    @abc.abstractmethod
    def low(self) -> float:
        """Lower end of the support (may be ``-inf``)."""

    @property
    @abc.abstractmethod
    def high(self) -> float:
        """Upper end of the support (may be ``inf``)."""

    @property
    def support(self) -> tuple[float, float]:
        """``(low, high)``, the closed support."""
        return (self.low, self.high)

    @abc.abstractmethod
    def logpdf(self, x: np.ndarray | float) -> np.ndarray:
        """Natural log of the normalised density, elementwise; ``-inf`` outside the support.

        Parameters
        ----------
        x : array_like
            Parameter values, any shape.

        Returns
        -------
        numpy.ndarray
            Array of the shape of ``x``.
        """

    @abc.abstractmethod
    def sample(self, rng: np.random.Generator, size: int | tuple[int, ...] | None = None):
        """Independent draws.

        Parameters
        ----------
        rng : numpy.random.Generator
            Source of randomness.
        size : int or tuple of int, optional
            Output shape; a float when omitted.
        """

    @abc.abstractmethod
    def describe(self) -> str:
        """One-line text, e.g. ``"LogUniform(0.001, 1000)"``."""

    def contains(self, x: np.ndarray | float) -> np.ndarray:
        """True where ``x`` lies in the closed support."""
        x = np.asarray(x, dtype=float)
        return (x >= self.low) & (x <= self.high)

    def __repr__(self) -> str:
        return self.describe()


class Uniform(Prior):
    """Uniform density on ``[low, high]``.

    Parameters
    ----------
    low, high : float
        Finite bounds with ``low < high``, in the parameter's unit.
    """

    def __init__(self, low: float, high: float):
        problems: list[str] = []
        low = _finite("low", low, problems)
        high = _finite("high", high, problems)
        if not problems and not low < high:
            problems.append(f"needs low < high, got low={low!r}, high={high!r}")
        _raise("Uniform", problems)
        self._low, self._high = low, high
        self._log_norm = -math.log(high - low)

    @property
    def low(self) -> float:
        return self._low

    @property
    def high(self) -> float:
        return self._high

    def logpdf(self, x):
        x = np.asarray(x, dtype=float)
        return np.where(self.contains(x), self._log_norm, -np.inf)

    def sample(self, rng, size=None):
        return rng.uniform(self._low, self._high, size=size)

    def describe(self) -> str:
        return f"Uniform({self._low:g}, {self._high:g})"


class LogUniform(Prior):
    """Log-uniform (Jeffreys) density ``1/(x ln(high/low))`` on ``[low, high]``.

    Parameters
    ----------
    low, high : float
        Bounds with ``0 < low < high < inf``, in the parameter's unit.
    """

    def __init__(self, low: float, high: float):
        problems: list[str] = []
        low = _finite("low", low, problems)
        high = _finite("high", high, problems)
        if not problems:
            if not low > 0:
                problems.append(f"needs low > 0, got low={low!r}")
            if not low < high:
                problems.append(f"needs low < high, got low={low!r}, high={high!r}")
        _raise("LogUniform", problems)
        self._low, self._high = low, high
        self._log_width = math.log(math.log(high / low))

    @property
    def low(self) -> float:
        return self._low

    @property
    def high(self) -> float:
        return self._high

    def logpdf(self, x):
        x = np.asarray(x, dtype=float)
        inside = self.contains(x)
        safe = np.where(inside, x, 1.0)
        return np.where(inside, -np.log(safe) - self._log_width, -np.inf)

    def sample(self, rng, size=None):
        return np.exp(rng.uniform(math.log(self._low), math.log(self._high), size=size))

    def describe(self) -> str:
        return f"LogUniform({self._low:g}, {self._high:g})"


class Normal(Prior):
    """Gaussian density with mean ``mu`` and standard deviation ``sigma``.

    Parameters
    ----------
    mu : float
        Mean, in the parameter's unit.
    sigma : float
        Standard deviation (> 0), same unit.
    """

    def __init__(self, mu: float, sigma: float):
        problems: list[str] = []
        mu = _finite("mu", mu, problems)
        sigma = _finite("sigma", sigma, problems)
        if not problems and not sigma > 0:
            problems.append(f"needs sigma > 0, got sigma={sigma!r}")
        _raise("Normal", problems)
        self.mu, self.sigma = mu, sigma

    @property
    def low(self) -> float:
        return -math.inf

    @property
    def high(self) -> float:
        return math.inf

    def logpdf(self, x):
        z = (np.asarray(x, dtype=float) - self.mu) / self.sigma
        return -0.5 * z * z - math.log(self.sigma) - 0.5 * math.log(2 * math.pi)

    def sample(self, rng, size=None):
        return rng.normal(self.mu, self.sigma, size=size)

    def describe(self) -> str:
        return f"Normal({self.mu:g}, {self.sigma:g})"


def _log_normal_mass(a: float, b: float) -> float:
    """``ln(Phi(b) - Phi(a))`` for standardised bounds, accurate in either tail."""
    if a > 0:  # both bounds in the upper tail: use the symmetry Phi(-x) = 1 - Phi(x)
        a, b = -b, -a
    log_b = special.log_ndtr(b)
    log_a = special.log_ndtr(a)
    if log_a == -math.inf:
        return float(log_b)
    return float(log_b + np.log1p(-np.exp(log_a - log_b)))


class TruncatedNormal(Prior):
    """Gaussian ``N(mu, sigma)`` restricted to ``[low, high]`` and renormalised.

    Use :meth:`positive` for a quantity measured as ``value +- error`` that must
    stay positive (load, viscous coefficient, theta_M).

    Parameters
    ----------
    mu : float
        Location of the untruncated Gaussian, in the parameter's unit.
    sigma : float
        Scale of the untruncated Gaussian (> 0), same unit.
    low, high : float, optional
        Bounds, ``low < high``; either may be infinite.
    """

    def __init__(self, mu: float, sigma: float, low: float = -math.inf, high: float = math.inf):
        problems: list[str] = []
        mu = _finite("mu", mu, problems)
        sigma = _finite("sigma", sigma, problems)
        low, high = float(low), float(high)
        if not problems and not sigma > 0:
            problems.append(f"needs sigma > 0, got sigma={sigma!r}")
        if math.isnan(low) or math.isnan(high) or not low < high:
            problems.append(f"needs low < high, got low={low!r}, high={high!r}")
        if not problems:
            mass = _log_normal_mass((low - mu) / sigma, (high - mu) / sigma)
            if not mass > -700:
                problems.append(f"[{low:g}, {high:g}] holds no probability of N({mu:g}, {sigma:g})")
        _raise("TruncatedNormal", problems)
        self.mu, self.sigma = mu, sigma
        self._low, self._high = low, high
        self._log_norm = -mass - math.log(sigma) - 0.5 * math.log(2 * math.pi)
        self._a, self._b = (low - mu) / sigma, (high - mu) / sigma

    @classmethod
    def positive(cls, value: float, error: float) -> TruncatedNormal:
        """Prior for a measured positive quantity ``value +- error``: N(value, error) on [0, inf).

        Parameters
        ----------
        value : float
            Measured value (> 0), in the parameter's unit.
        error : float
            Its standard error (> 0), same unit.
        """
        if not float(value) > 0:
            raise InputError(f"a positive quantity needs value > 0, got value={value!r}")
        return cls(value, error, 0.0, math.inf)

    @property
    def low(self) -> float:
        return self._low

    @property
    def high(self) -> float:
        return self._high

    def logpdf(self, x):
        x = np.asarray(x, dtype=float)
        z = (x - self.mu) / self.sigma
        return np.where(self.contains(x), -0.5 * z * z + self._log_norm, -np.inf)

    def sample(self, rng, size=None):
        return stats.truncnorm.rvs(
            self._a, self._b, loc=self.mu, scale=self.sigma, size=size, random_state=rng
        )

    def describe(self) -> str:
        return f"TruncatedNormal({self.mu:g}, {self.sigma:g}, [{self._low:g}, {self._high:g}])"


class JointPrior:
    """Product of independent one-dimensional priors over named parameters.

    Parameters
    ----------
    names : sequence of str
        Parameter names, unique, in the order of the last axis of every
        parameter array.
    priors : sequence of Prior
        One prior per name.
    """

    def __init__(self, names: Sequence[str], priors: Sequence[Prior]):
        names = tuple(str(n) for n in names)
        priors = tuple(priors)
        problems = []
        if len(names) != len(priors):
            problems.append(f"{len(names)} names but {len(priors)} priors")
        if not names:
            problems.append("needs at least one parameter")
        duplicated = sorted({n for n in names if names.count(n) > 1})
        if duplicated:
            problems.append(f"duplicated names {duplicated}")
        bad = [n for n, p in zip(names, priors, strict=False) if not isinstance(p, Prior)]
        if bad:
            problems.append(f"priors of {bad} are not Prior objects")
        if problems:
            raise InputError("JointPrior: " + "; ".join(problems))
        self.names = names
        self.priors = priors

    @property
    def ndim(self) -> int:
        """Number of parameters."""
        return len(self.names)

    @property
    def bounds(self) -> np.ndarray:
        """Support bounds, shape ``(ndim, 2)``."""
        return np.array([p.support for p in self.priors], dtype=float)

    def _check(self, x) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        if x.ndim == 0 or x.shape[-1] != self.ndim:
            raise InputError(
                f"parameter array has shape {x.shape}, but (..., {self.ndim}) is required "
                f"for parameters {list(self.names)}"
            )
        return x

    def logpdf(self, x) -> np.ndarray:
        """Joint log density over the last axis.

        Parameters
        ----------
        x : array_like, shape (..., ndim)

        Returns
        -------
        numpy.ndarray, shape (...)
        """
        x = self._check(x)
        return sum(p.logpdf(x[..., i]) for i, p in enumerate(self.priors))

    def contains(self, x) -> np.ndarray:
        """True where every coordinate lies in its support; shape ``x.shape[:-1]``."""
        x = self._check(x)
        return np.all((x >= self.bounds[:, 0]) & (x <= self.bounds[:, 1]), axis=-1)

    def sample(self, rng: np.random.Generator, size: int | None = None) -> np.ndarray:
        """Independent joint draws, shape ``(size, ndim)`` (``(ndim,)`` if size is None)."""
        columns = [np.asarray(p.sample(rng, size)) for p in self.priors]
        return np.stack(columns, axis=-1)

    def describe(self) -> str:
        """One line per parameter: ``name ~ Prior(...)``."""
        return "\n".join(
            f"{n} ~ {p.describe()}" for n, p in zip(self.names, self.priors, strict=True)
        )

    def __repr__(self) -> str:
        parts = ", ".join(f"{n}={p!r}" for n, p in zip(self.names, self.priors, strict=True))
        return f"JointPrior({parts})"
