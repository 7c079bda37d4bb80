"""Global search for the modes of a log-density over the prior box, and overdispersed starts.

A local optimiser or a sampler started at one point only learns about the mode
it starts in. Before anything local, :func:`find_modes` searches the whole prior
box: differential evolution (Storn & Price 1997; scipy's vectorised
implementation) for the global maximum, plus local optimisations started from
the best of many prior draws, so that secondary modes are found too. The end
points are de-duplicated: two optima are one mode unless the log-density drops by
more than ``min_barrier`` nats between them on the straight segment joining them.
Each mode gets a Laplace estimate of its probability mass (from a finite-difference
Hessian), so modes can be ranked by the mass they hold, not only by their height.

:func:`overdispersed_starts` turns the modes into starting ensembles for K
independent runs of :func:`~calib.bayes.sampler.sample_posterior`: each ensemble
around one of the modes that hold mass, in a ball wider than the mode
(``inflation`` times its Laplace standard deviations), optionally with a share of
walkers drawn from the prior. Starting points overdispersed relative to the posterior are
what makes split-R-hat across ensembles meaningful (Gelman & Rubin 1992).

Everything works in *unit coordinates* u in [0, 1]^d of the prior box
(:class:`UnitBox`): linear in a Uniform parameter, logarithmic in a LogUniform
one, and over mu +- 5 sigma where a (truncated) normal prior is unbounded. The
distances that de-duplicate modes are measured there, so a parameter in metres
and one in seconds weigh alike.
"""

from __future__ import annotations

import inspect
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy import optimize

from calib.errors import InputError, LikelihoodNaNError
from calib.priors import JointPrior, LogUniform, Normal, TruncatedNormal

__all__ = [
    "Mode",
    "ModeSearchResult",
    "PosteriorDensity",
    "UnitBox",
    "find_modes",
    "overdispersed_starts",
]

# an impossible point, as an objective value to minimise: finite, so that the optimisers'
# population statistics (means, standard deviations) never overflow
_PENALTY = 1e12
# unbounded normal priors are searched over mu +- this many sigma
_NORMAL_HALF_WIDTH = 5.0


def _frozen(array) -> np.ndarray:
    array = np.array(array, dtype=float)
    array.setflags(write=False)
    return array


@dataclass(frozen=True)
class PosteriorDensity:
    """``ln prior(x) + beta ln L(x)``, vectorised; ln L is asked only where the prior is positive.

    Parameters
    ----------
    log_likelihood : callable
        Vectorised ``ln L``: an ``(n, ndim)`` array to ``(n,)``; ``-inf`` for
        impossible parameters. NaN or +inf raises :class:`LikelihoodNaNError`.
    prior : JointPrior
    beta : float
        Power of the likelihood (1 for the posterior, 0 for the prior alone).
    """

    log_likelihood: Callable[[np.ndarray], np.ndarray]
    prior: JointPrior
    beta: float = 1.0

    def __call__(self, x) -> np.ndarray:
        x = np.atleast_2d(np.asarray(x, dtype=float))
        log_prior = np.asarray(self.prior.logpdf(x), dtype=float)
        out = np.full(len(x), -np.inf)
        inside = np.isfinite(log_prior)
        if inside.any():
            values = np.asarray(self.log_likelihood(x[inside]), dtype=float)
            if values.shape != (int(inside.sum()),):
                raise ValueError(
                    f"vectorised log_likelihood returned shape {values.shape}, but "
                    f"({int(inside.sum())},) is required (one value per row of its input)"
                )
            bad = np.isnan(values) | (values == np.inf)
            if bad.any():
                where = x[inside][int(np.argmax(bad))]
                raise LikelihoodNaNError(
                    f"log_likelihood returned {values[bad][0]} at {where.tolist()}; "
                    "impossible parameters or failed solves must return -inf"
                )
            finite = np.isfinite(values)
            out[np.flatnonzero(inside)[finite]] = (
                log_prior[inside][finite] + self.beta * values[finite]
            )
        return out


@dataclass(frozen=True)
class UnitBox:
    """Map between a prior's parameters x and unit coordinates u in [0, 1]^d.

    ``x = low + u (high - low)`` for a linear parameter and
    ``x = exp(ln low + u (ln high - ln low))`` for a log-scaled one (LogUniform
    prior). Where the prior is unbounded the box is its mu +- 5 sigma; the prior's
    true support is kept in ``support`` (u may leave [0, 1] there).

    Attributes
    ----------
    names : tuple of str
    low, high : numpy.ndarray, shape (ndim,)
        Corners of the box, in the parameters' units.
    log_scaled : numpy.ndarray of bool, shape (ndim,)
    support : numpy.ndarray, shape (ndim, 2)
        The prior's support bounds (may be infinite).
    """

    names: tuple[str, ...]
    low: np.ndarray
    high: np.ndarray
    log_scaled: np.ndarray
    support: np.ndarray

    def __post_init__(self):
        for name in ("low", "high", "support"):
            object.__setattr__(self, name, _frozen(getattr(self, name)))
        flags = np.array(self.log_scaled, dtype=bool)
        flags.setflags(write=False)
        object.__setattr__(self, "log_scaled", flags)

    @classmethod
    def from_prior(cls, prior: JointPrior, rng: np.random.Generator | None = None) -> UnitBox:
        """The box of a :class:`JointPrior`.

        Parameters
        ----------
        prior : JointPrior
        rng : numpy.random.Generator, optional
            Only needed for an unbounded prior of a kind not known here: its box
            is then the 0.01 % and 99.99 % quantiles of 20000 draws.
        """
        low, high, log_scaled = [], [], []
        for name, p in zip(prior.names, prior.priors, strict=True):
            lo, hi = float(p.low), float(p.high)
            if isinstance(p, LogUniform):
                log_scaled.append(True)
            else:
                log_scaled.append(False)
                if not (math.isfinite(lo) and math.isfinite(hi)):
                    if isinstance(p, Normal | TruncatedNormal):
                        half = _NORMAL_HALF_WIDTH * p.sigma
                        lo = lo if math.isfinite(lo) else min(p.mu, hi) - half
                        hi = hi if math.isfinite(hi) else max(p.mu, lo) + half
                    else:
                        if rng is None:
                            raise InputError(
                                f"UnitBox: the prior of {name} ({p.describe()}) is unbounded; "
                                "pass rng to take its box from prior draws"
                            )
                        draws = np.asarray(p.sample(rng, 20_000), dtype=float)
                        q_lo, q_hi = np.quantile(draws, [1e-4, 1.0 - 1e-4])
                        lo = lo if math.isfinite(lo) else float(q_lo)
                        hi = hi if math.isfinite(hi) else float(q_hi)
            low.append(lo)
            high.append(hi)
        return cls(
            names=tuple(prior.names),
            low=np.array(low),
            high=np.array(high),
            log_scaled=np.array(log_scaled),
            support=prior.bounds,
        )

    @property
    def ndim(self) -> int:
        """Number of parameters."""
        return len(self.names)

    def _ends(self) -> tuple[np.ndarray, np.ndarray]:
        lo = np.where(self.log_scaled, np.log(np.where(self.log_scaled, self.low, 1.0)), self.low)
        hi = np.where(self.log_scaled, np.log(np.where(self.log_scaled, self.high, 1.0)), self.high)
        return lo, hi

    def to_unit(self, x) -> np.ndarray:
        """Unit coordinates of ``x``, shape ``x.shape``; ``nan`` for x <= 0 on a log axis."""
        x = np.asarray(x, dtype=float)
        lo, hi = self._ends()
        with np.errstate(divide="ignore", invalid="ignore"):
            t = np.where(self.log_scaled, np.log(np.where(x > 0, x, np.nan)), x)
        return (t - lo) / (hi - lo)

    def from_unit(self, u) -> np.ndarray:
        """Parameters at unit coordinates ``u``, shape ``u.shape``."""
        u = np.asarray(u, dtype=float)
        lo, hi = self._ends()
        t = lo + u * (hi - lo)
        with np.errstate(over="ignore"):
            return np.where(self.log_scaled, np.exp(np.where(self.log_scaled, t, 0.0)), t)

    def log_jacobian(self, u) -> np.ndarray:
        """``ln |det dx/du|`` at ``u`` (shape ``(..., ndim)``), shape ``u.shape[:-1]``."""
        u = np.asarray(u, dtype=float)
        lo, hi = self._ends()
        width = hi - lo
        x = self.from_unit(u)
        with np.errstate(divide="ignore", invalid="ignore"):
            per_axis = np.where(
                self.log_scaled, np.log(np.abs(np.where(self.log_scaled, x, 1.0))), 0.0
            ) + np.log(width)
        return np.sum(per_axis, axis=-1)

    def distance(self, x_a, x_b) -> np.ndarray:
        """Euclidean distance between parameter vectors in unit coordinates."""
        return np.linalg.norm(self.to_unit(x_a) - self.to_unit(x_b), axis=-1)

    def near_support_bound(self, x, tolerance: float = 0.01) -> np.ndarray:
        """True per axis where ``x`` lies within ``tolerance`` (unit coordinates) of a finite
        support bound; shape ``x.shape``."""
        u = self.to_unit(x)
        lo_u = self.to_unit(np.where(np.isfinite(self.support[:, 0]), self.support[:, 0], np.nan))
        hi_u = self.to_unit(np.where(np.isfinite(self.support[:, 1]), self.support[:, 1], np.nan))
        with np.errstate(invalid="ignore"):
            near_lo = np.isfinite(lo_u) & (np.abs(u - lo_u) <= tolerance)
            near_hi = np.isfinite(hi_u) & (np.abs(u - hi_u) <= tolerance)
        return near_lo | near_hi


@dataclass(frozen=True)
class Mode:
    """One local maximum of the log-density.

    Attributes
    ----------
    location : numpy.ndarray, shape (ndim,)
        Where it is, in the parameters' units.
    unit_location : numpy.ndarray, shape (ndim,)
        The same in unit coordinates of the box.
    log_density : float
        The log-density there.
    n_hits : int
        How many local optimisations ended in this mode.
    unit_covariance : numpy.ndarray, shape (ndim, ndim), or None
        Inverse of the Hessian of minus the log-density in unit coordinates (the
        Laplace covariance); None where the Hessian is not positive definite (a
        mode on a bound of the support, a ridge) or not finite.
    log_mass : float or None
        Laplace estimate of ln of the integral of the density over the mode,
        ``log_density + ln|dx/du| + d/2 ln 2 pi - 1/2 ln det H``; None with
        ``unit_covariance``.
    on_boundary : bool
        Whether the mode lies within 1e-3 (unit coordinates) of a bound of the support.
    """

    location: np.ndarray
    unit_location: np.ndarray
    log_density: float
    n_hits: int
    unit_covariance: np.ndarray | None
    log_mass: float | None
    on_boundary: bool

    def __post_init__(self):
        object.__setattr__(self, "location", _frozen(self.location))
        object.__setattr__(self, "unit_location", _frozen(self.unit_location))
        if self.unit_covariance is not None:
            object.__setattr__(self, "unit_covariance", _frozen(self.unit_covariance))


@dataclass(frozen=True)
class ModeSearchResult:
    """Distinct modes found by :func:`find_modes`, highest log-density first.

    Attributes
    ----------
    names : tuple of str
    modes : tuple of Mode
        Ranked by ``log_density``, highest first; never empty.
    box : UnitBox
        The coordinates the search used.
    n_evaluations : int
        Points at which the log-density was evaluated.
    message : str
        What was found, in one sentence.
    """

    names: tuple[str, ...]
    modes: tuple[Mode, ...]
    box: UnitBox
    n_evaluations: int
    message: str

    @property
    def best(self) -> Mode:
        """The mode of highest log-density."""
        return self.modes[0]

    def mass_fractions(self) -> np.ndarray | None:
        """Laplace share of the total mass held by each mode, shape ``(n_modes,)``.

        None unless every mode has a Laplace mass.
        """
        masses = [m.log_mass for m in self.modes]
        if any(m is None for m in masses):
            return None
        masses = np.array(masses, dtype=float)
        weights = np.exp(masses - np.max(masses))
        return weights / weights.sum()

    def to_dict(self) -> dict:
        """Plain-JSON summary (parameters by name)."""
        fractions = self.mass_fractions()
        return {
            "n_evaluations": int(self.n_evaluations),
            "message": self.message,
            "modes": [
                {
                    "location": dict(zip(self.names, map(float, m.location), strict=True)),
                    "log_density": float(m.log_density),
                    "log_mass": None if m.log_mass is None else float(m.log_mass),
                    "mass_fraction": None if fractions is None else float(fractions[i]),
                    "n_hits": int(m.n_hits),
                    "on_boundary": bool(m.on_boundary),
                }
                for i, m in enumerate(self.modes)
            ],
        }


class _UnitDensity:
    """The log-density as a function of unit coordinates, vectorised; counts evaluations."""

    def __init__(self, log_density, prior: JointPrior, box: UnitBox):
        self.log_density = log_density
        self.prior = prior
        self.box = box
        self.n_evaluations = 0

    def __call__(self, u: np.ndarray) -> np.ndarray:
        u = np.atleast_2d(np.asarray(u, dtype=float))
        x = self.box.from_unit(u)
        inside = np.all(np.isfinite(x), axis=1)
        inside[inside] = self.prior.contains(x[inside])
        out = np.full(len(u), -np.inf)
        if inside.any():
            values = np.asarray(self.log_density(x[inside]), dtype=float)
            if values.shape != (int(inside.sum()),):
                raise ValueError(
                    f"vectorised log_density returned shape {values.shape}, but "
                    f"({int(inside.sum())},) is required (one value per row of its input)"
                )
            bad = np.isnan(values) | (values == np.inf)
            if bad.any():
                where = x[inside][int(np.argmax(bad))]
                raise LikelihoodNaNError(
                    f"log_density returned {values[bad][0]} at {where.tolist()}; "
                    "impossible parameters must give -inf"
                )
            out[inside] = values
            self.n_evaluations += int(inside.sum())
        return out

    def objective(self, u: np.ndarray) -> float:
        """Minus the log-density at one point, the penalty where it is -inf."""
        value = float(self(u[None, :])[0])
        return -value if math.isfinite(value) else _PENALTY

    def objective_many(self, u_columns: np.ndarray) -> np.ndarray:
        """scipy's vectorised form: ``(ndim, S)`` in, ``(S,)`` out."""
        values = self(np.asarray(u_columns).T)
        return np.where(np.isfinite(values), -values, _PENALTY)


def _differential_evolution(density: _UnitDensity, ndim, rng, popsize, maxiter, tol):
    kwargs = dict(
        bounds=[(0.0, 1.0)] * ndim,
        popsize=popsize,
        maxiter=maxiter,
        tol=tol,
        polish=False,  # polished below by the same derivative-free method as every start
        vectorized=True,
        updating="deferred",
    )
    # scipy >= 1.15 names the generator argument rng; older versions call it seed
    accepted = inspect.signature(optimize.differential_evolution).parameters
    key = "rng" if "rng" in accepted else "seed"
    kwargs[key] = rng
    result = optimize.differential_evolution(density.objective_many, **kwargs)
    return np.asarray(result.x, dtype=float)


def _local_maximum(density: _UnitDensity, u0: np.ndarray, max_evaluations: int):
    """Nelder-Mead from ``u0`` in unit coordinates, restarted once from its end point.

    Derivative-free because likelihoods built on emulators and solvers have kinks;
    the restart is the usual cure for a simplex that collapsed early.
    """
    u = np.asarray(u0, dtype=float)
    for size in (0.02, 0.002):
        simplex = np.vstack([u] + [u + size * np.eye(len(u))[i] for i in range(len(u))])
        # step inward from the upper edge of the box, where a vertex would be impossible
        simplex[1:] = np.where(simplex[1:] > 1.0, 2.0 * u - simplex[1:], simplex[1:])
        result = optimize.minimize(
            density.objective,
            u,
            method="Nelder-Mead",
            options={
                "initial_simplex": simplex,
                "xatol": 1e-9,
                "fatol": 1e-9,
                "maxfev": max_evaluations // 2,
            },
        )
        u = np.asarray(result.x, dtype=float)
    value = float(density(u[None, :])[0])
    return u, value


def _same_mode(density: _UnitDensity, u_a, f_a, u_b, f_b, min_separation, min_barrier) -> bool:
    """Whether two optima belong to one mode: close, or no dip of min_barrier between them."""
    if np.linalg.norm(u_a - u_b) < min_separation:
        return True
    t = np.linspace(0.0, 1.0, 17)[1:-1, None]
    along = density(u_a + t * (u_b - u_a))
    return bool(np.min(along) >= min(f_a, f_b) - min_barrier)


def _hessian(density: _UnitDensity, u: np.ndarray, f0: float) -> np.ndarray | None:
    """Hessian of minus the log-density at ``u`` by central differences, steps fitted per axis.

    Each step is chosen so that moving along its axis lowers the log-density by
    between 1e-4 and 1 nat: large enough to stand above round-off, small enough
    to stay in the quadratic part of the mode.
    """
    d = len(u)
    eye = np.eye(d)
    steps = np.full(d, 1e-3)
    for i in range(d):
        for _ in range(12):
            pair = density(np.vstack([u + steps[i] * eye[i], u - steps[i] * eye[i]]))
            drop = f0 - float(np.min(pair))
            if not np.isfinite(drop) or drop > 1.0:
                steps[i] /= 4.0
            elif drop < 1e-4:
                steps[i] *= 4.0
            else:
                break
    points = [u]
    for i in range(d):
        points += [u + steps[i] * eye[i], u - steps[i] * eye[i]]
    pairs = [(i, j) for i in range(d) for j in range(i + 1, d)]
    for i, j in pairs:
        a, b = steps[i] * eye[i], steps[j] * eye[j]
        points += [u + a + b, u + a - b, u - a + b, u - a - b]
    values = density(np.array(points))
    if not np.all(np.isfinite(values)):
        return None
    hessian = np.zeros((d, d))
    for i in range(d):
        plus, minus = values[1 + 2 * i], values[2 + 2 * i]
        hessian[i, i] = -(plus - 2.0 * values[0] + minus) / steps[i] ** 2
    offset = 1 + 2 * d
    for k, (i, j) in enumerate(pairs):
        pp, pm, mp, mm = values[offset + 4 * k : offset + 4 * k + 4]
        hessian[i, j] = hessian[j, i] = -(pp - pm - mp + mm) / (4.0 * steps[i] * steps[j])
    return hessian


def _describe_point(names, x) -> str:
    return ", ".join(f"{n}={v:.4g}" for n, v in zip(names, x, strict=True))


def find_modes(
    log_density: Callable[[np.ndarray], np.ndarray],
    prior: JointPrior,
    *,
    rng: np.random.Generator,
    n_starts: int = 12,
    n_candidates: int = 1024,
    extra_starts=None,
    use_differential_evolution: bool = True,
    popsize: int = 15,
    maxiter: int = 300,
    tol: float = 1e-6,
    min_separation: float = 1e-3,
    min_barrier: float = 1.0,
    max_local_evaluations: int = 4000,
) -> ModeSearchResult:
    """Distinct local maxima of a vectorised log-density over the prior box, best first.

    1. Differential evolution over the whole box (unit coordinates, vectorised:
       one call per generation), for the global maximum.
    2. ``n_candidates`` prior draws, evaluated in one call; the best ``n_starts``
       of them that lie at least 0.05 apart (unit coordinates) start local
       optimisations, as do the DE optimum and ``extra_starts``.
    3. Every start is polished by Nelder-Mead (derivative-free), restarted once.
    4. End points are merged into one mode when they are closer than
       ``min_separation`` or the log-density does not drop by more than
       ``min_barrier`` below the lower of the two on the segment between them.
    5. Each mode gets a finite-difference Hessian and a Laplace mass.

    Parameters
    ----------
    log_density : callable
        Vectorised, ``(n, ndim)`` to ``(n,)``, e.g. :class:`PosteriorDensity`
        for the posterior, or ``-chi2 / 2`` for a least-squares fit. ``-inf``
        where impossible; it is never asked outside the prior's support.
    prior : JointPrior
        Fixes the box, the parameter order and the draws of step 2. Its density is
        *not* added: pass a posterior density for a posterior search.
    rng : numpy.random.Generator
        Seeds the draws and differential evolution.
    n_starts : int
        Local optimisations from prior draws (>= 1).
    n_candidates : int
        Prior draws to pick the starts from (>= n_starts).
    extra_starts : array_like, shape (m, ndim) or (ndim,), optional
        More starting points in the parameters' units (e.g. an estimator's fit);
        points outside the support are ignored.
    use_differential_evolution : bool
        Run step 1.
    popsize, maxiter, tol : int, int, float
        Differential evolution's population multiplier, generation cap and
        relative tolerance (scipy's meanings).
    min_separation : float
        Unit-coordinate distance below which two end points are one mode.
    min_barrier : float
        Least dip of the log-density, in nats, that separates two modes.
    max_local_evaluations : int
        Evaluation cap of each local optimisation.

    Returns
    -------
    ModeSearchResult

    Raises
    ------
    calib.errors.InputError
        Bad settings, or no point with a finite log-density was found.
    LikelihoodNaNError
        The log-density returned NaN.
    """
    _check_mode_settings(
        n_starts, n_candidates, popsize, maxiter, min_separation, min_barrier, max_local_evaluations
    )
    box = UnitBox.from_prior(prior, rng)
    density = _UnitDensity(log_density, prior, box)
    starts: list[np.ndarray] = []
    if use_differential_evolution:
        starts.append(_differential_evolution(density, prior.ndim, rng, popsize, maxiter, tol))
    if extra_starts is not None:
        starts += _extra_unit_starts(extra_starts, prior, box)
    starts += _spread_prior_starts(density, prior, box, rng, n_starts, n_candidates)
    starts = [u for u in starts if np.isfinite(density(u[None, :])[0])]
    if not starts:
        raise InputError(
            f"find_modes: the log-density is -inf at all {n_candidates} prior draws"
            + (" and at the end of differential evolution" if use_differential_evolution else "")
            + "; is the prior far too wide, or the likelihood zero everywhere?"
        )

    ends = [_local_maximum(density, u0, max_local_evaluations) for u0 in starts]
    ends.sort(key=lambda end: -end[1])
    groups = _merge_ends(density, ends, min_separation, min_barrier)
    support_u = _unit_support(box)
    modes = [_mode_at(density, box, support_u, u, f, hits) for u, f, hits in groups]
    best = modes[0]
    message = (
        f"{len(modes)} distinct mode{'s' if len(modes) > 1 else ''} from {len(ends)} local "
        f"optimisations; the highest, ln p = {best.log_density:.4g}, at "
        f"{_describe_point(prior.names, best.location)}"
    )
    return ModeSearchResult(
        names=tuple(prior.names),
        modes=tuple(modes),
        box=box,
        n_evaluations=density.n_evaluations,
        message=message,
    )


def _check_mode_settings(
    n_starts, n_candidates, popsize, maxiter, min_separation, min_barrier, max_local_evaluations
) -> None:
    """Raise one :class:`InputError` listing every bad setting of :func:`find_modes`."""
    problems = []
    for name, value, least in (
        ("n_starts", n_starts, 1),
        ("n_candidates", n_candidates, 1),
        ("popsize", popsize, 1),
        ("maxiter", maxiter, 1),
        ("max_local_evaluations", max_local_evaluations, 10),
    ):
        if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < least:
            problems.append(f"{name} must be an integer >= {least}, got {value!r}")
    if not problems and n_candidates < n_starts:
        problems.append(f"n_candidates={n_candidates} must be >= n_starts={n_starts}")
    if not float(min_barrier) > 0 or not float(min_separation) > 0:
        problems.append(
            f"min_barrier and min_separation must be > 0, got {min_barrier!r} and "
            f"{min_separation!r}"
        )
    if problems:
        raise InputError("find_modes: " + "; ".join(problems))


def _extra_unit_starts(extra_starts, prior: JointPrior, box: UnitBox) -> list[np.ndarray]:
    """The caller's starting points inside the prior's support, in unit coordinates.

    Raises :class:`InputError` when they do not have one column per parameter.
    """
    extra = np.atleast_2d(np.asarray(extra_starts, dtype=float))
    if extra.shape[1] != prior.ndim:
        raise InputError(
            f"find_modes: extra_starts has shape {extra.shape}, but (m, {prior.ndim}) is required"
        )
    return list(box.to_unit(extra[prior.contains(extra)]))


def _spread_prior_starts(
    density: _UnitDensity, prior: JointPrior, box: UnitBox, rng, n_starts, n_candidates
) -> list[np.ndarray]:
    """The best ``n_starts`` of ``n_candidates`` prior draws lying 0.05 apart (unit
    coordinates), highest log-density first; draws at -inf are never picked."""
    candidates = box.to_unit(prior.sample(rng, n_candidates))
    values = density(candidates)
    order = np.argsort(-values, kind="stable")
    picked: list[np.ndarray] = []
    for i in order:
        if not np.isfinite(values[i]) or len(picked) >= n_starts:
            break
        if all(np.linalg.norm(candidates[i] - p) >= 0.05 for p in picked):
            picked.append(candidates[i])
    return picked


def _merge_ends(density: _UnitDensity, ends, min_separation, min_barrier) -> list[list]:
    """Group local optima ``(u, f)``, highest first, into modes ``[u, f, hits]``.

    Each end point joins the first (highest) group it is the same mode as
    (:func:`_same_mode`), else starts a group of its own.
    """
    groups: list[list] = []  # [u, f, hits]
    for u, f in ends:
        for group in groups:
            if _same_mode(density, group[0], group[1], u, f, min_separation, min_barrier):
                group[2] += 1
                break
        else:
            groups.append([u, f, 1])
    return groups


def _unit_support(box: UnitBox) -> np.ndarray:
    """The prior's support bounds in unit coordinates, shape (ndim, 2); NaN where infinite."""
    return np.column_stack(
        [
            box.to_unit(np.where(np.isfinite(box.support[:, k]), box.support[:, k], np.nan))
            for k in (0, 1)
        ]
    )


def _laplace(density: _UnitDensity, box: UnitBox, u: np.ndarray, f: float):
    """Laplace covariance (unit coordinates) and ln mass of the mode at ``u``.

    Both None where the Hessian is not finite or not positive definite.
    """
    hessian = _hessian(density, u, f)
    covariance, log_mass = None, None
    if hessian is not None:
        try:
            cholesky = np.linalg.cholesky(hessian)
        except np.linalg.LinAlgError:
            cholesky = None
        if cholesky is not None:
            covariance = np.linalg.inv(hessian)
            log_det = 2.0 * float(np.sum(np.log(np.diag(cholesky))))
            log_mass = (
                f
                + float(box.log_jacobian(u))
                + 0.5 * len(u) * math.log(2.0 * math.pi)
                - 0.5 * log_det
            )
    return covariance, log_mass


def _mode_at(
    density: _UnitDensity, box: UnitBox, support_u: np.ndarray, u: np.ndarray, f, hits
) -> Mode:
    """The :class:`Mode` of a merged group: its Laplace estimate and whether it is on a
    bound of the support (``support_u`` from :func:`_unit_support`)."""
    covariance, log_mass = _laplace(density, box, u, f)
    with np.errstate(invalid="ignore"):
        on_boundary = bool(np.any(np.abs(u[:, None] - support_u) < 1e-3))
    return Mode(
        location=box.from_unit(u),
        unit_location=u,
        log_density=float(f),
        n_hits=int(hits),
        unit_covariance=covariance,
        log_mass=log_mass,
        on_boundary=on_boundary,
    )


def _reflect_unit(u: np.ndarray, bounded: np.ndarray) -> np.ndarray:
    """Fold coordinates back into [0, 1] on the bounded axes (reflection at the walls)."""
    folded = np.mod(u, 2.0)
    folded = np.where(folded > 1.0, 2.0 - folded, folded)
    return np.where(bounded, folded, u)


def overdispersed_starts(
    search: ModeSearchResult,
    log_density: Callable[[np.ndarray], np.ndarray],
    prior: JointPrior,
    *,
    n_ensembles: int,
    nwalkers: int,
    rng: np.random.Generator,
    inflation: float = 3.0,
    prior_fraction: float = 0.0,
    min_mass_fraction: float = 0.01,
    fallback_width: float = 0.02,
    max_tries: int = 100,
) -> np.ndarray:
    """Starting ensembles for ``n_ensembles`` independent sampler runs, shape (K, nwalkers, ndim).

    The modes that matter are those holding at least ``min_mass_fraction`` of the
    Laplace mass (all modes within 10 nats of the best when a mass is missing).
    Ensemble k is centred on the (k mod m)-th of these m modes, best first: with
    two modes and two ensembles, one ensemble starts in each, so a sampler that
    cannot cross between them shows up in R-hat. Around its mode, the walkers are
    drawn from a Gaussian of ``inflation**2`` times the mode's Laplace covariance
    (unit coordinates; ``fallback_width`` standard deviation where there is none),
    reflected into the box. A share ``prior_fraction`` may instead be drawn from
    the prior. That is off by default: measured on model I and data/hexadecane.csv
    with 2 x 32 walkers and a quarter from the prior, 4 of those walkers stayed for
    the whole run in the secondary mode (tau 3.75 s, ln p 427 below the best) or
    in a corner of the box (tau 0.014 s): the stretch move cannot pull a walker
    across a valley to its ensemble. The global search is what looks for other
    modes; the starts only need to be overdispersed around the modes it found.
    Every walker has a finite log-density (redrawn otherwise).

    Parameters
    ----------
    search : ModeSearchResult
        From :func:`find_modes` on ``log_density``.
    log_density : callable
        The vectorised density the sampler will see (e.g. :class:`PosteriorDensity`).
    prior : JointPrior
    n_ensembles : int
        K, at least 2.
    nwalkers : int
        Walkers per ensemble, at least ``2 * ndim``.
    rng : numpy.random.Generator
    inflation : float
        Width of each ball in Laplace standard deviations (> 1: overdispersed).
    prior_fraction : float
        Share of each ensemble drawn from the prior, in [0, 1).
    min_mass_fraction : float
        Least Laplace mass share of a mode that gets ensembles.
    fallback_width : float
        Standard deviation of the ball, in unit coordinates, for a mode without
        a Laplace covariance.
    max_tries : int
        Redraws of walkers at -inf before giving up.

    Returns
    -------
    numpy.ndarray, shape (n_ensembles, nwalkers, ndim)

    Raises
    ------
    calib.errors.InputError
        Bad settings, or no walker with a finite log-density could be drawn.
    """
    ndim = prior.ndim
    problems = []
    for name, value, least in (("n_ensembles", n_ensembles, 2), ("nwalkers", nwalkers, 2 * ndim)):
        if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < least:
            problems.append(f"{name} must be an integer >= {least}, got {value!r}")
    if not 0.0 <= float(prior_fraction) < 1.0:
        problems.append(f"prior_fraction must be in [0, 1), got {prior_fraction!r}")
    if not float(inflation) > 0 or not float(fallback_width) > 0:
        problems.append(
            f"inflation and fallback_width must be > 0, got {inflation!r} and {fallback_width!r}"
        )
    if tuple(search.names) != tuple(prior.names):
        problems.append(f"search is over {list(search.names)}, prior over {list(prior.names)}")
    if problems:
        raise InputError("overdispersed_starts: " + "; ".join(problems))

    box = search.box
    fractions = search.mass_fractions()
    if fractions is not None:
        pairs = zip(search.modes, fractions, strict=True)
        relevant = [m for m, w in pairs if w >= min_mass_fraction]
    else:
        relevant = [m for m in search.modes if m.log_density >= search.best.log_density - 10.0]
    relevant = relevant or [search.best]
    bounded = np.all(np.isfinite(box.support), axis=1)

    def valid(x):
        good = np.all(np.isfinite(x), axis=1)
        good[good] = prior.contains(x[good])
        values = np.full(len(x), -np.inf)
        if good.any():
            values[good] = np.asarray(log_density(x[good]), dtype=float)
        return np.isfinite(values)

    n_prior = round(prior_fraction * nwalkers)
    out = np.empty((n_ensembles, nwalkers, ndim))
    for k in range(n_ensembles):
        mode = relevant[k % len(relevant)]
        if mode.unit_covariance is not None:
            factor = np.linalg.cholesky(mode.unit_covariance) * float(inflation)
        else:
            factor = np.eye(ndim) * float(fallback_width)

        def draw_ball(count, mode=mode, factor=factor):
            u = mode.unit_location + rng.standard_normal((count, ndim)) @ factor.T
            return box.from_unit(_reflect_unit(u, bounded))

        def draw_prior(count):
            return prior.sample(rng, count).reshape(count, ndim)

        walkers = np.vstack([draw_ball(nwalkers - n_prior), draw_prior(n_prior)])
        for _ in range(max_tries):
            ok = valid(walkers)
            if ok.all():
                break
            bad = np.flatnonzero(~ok)
            ball = bad[bad < nwalkers - n_prior]
            rest = bad[bad >= nwalkers - n_prior]
            if len(ball):
                walkers[ball] = draw_ball(len(ball))
            if len(rest):
                walkers[rest] = draw_prior(len(rest))
        else:
            raise InputError(
                f"overdispersed_starts: after {max_tries} redraws {int((~valid(walkers)).sum())} "
                f"walkers of ensemble {k} still have a log-density of -inf"
            )
        out[k] = walkers
    return out
