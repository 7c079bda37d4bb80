"""ln Z by nested sampling (Skilling 2006), with dynesty: a second method beside the ladder.

Thermodynamic integration and stepping stones (:mod:`calib.bayes.evidence`) share one
ladder of power posteriors, so they fail together: a rung that has not mixed biases
both alike. Nested sampling reaches ln Z by another road -- live points that climb the
likelihood inside shrinking iso-likelihood contours, the prior mass integrated from the
order statistics of the shrinkage -- and needs no temperature ladder and no
autocorrelation estimate. On a fit that is hard for the ladder (a law that fits its
data badly, ln L ~ -6700 at the best point) the two must still agree, within their
errors, for the evidence to count as established.

dynesty (Speagle 2020) runs the static sampler with multi-ellipsoid bounds and uniform
sampling inside them (the default for few dimensions); the error is dynesty's estimate
from the information H and the number of live points, sqrt(H / n_live).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from calib.priors import JointPrior, LogUniform, Normal, TruncatedNormal, Uniform

__all__ = ["NestedResult", "nested_sampling", "prior_transform"]


@dataclass(frozen=True)
class NestedResult:
    """Outcome of :func:`nested_sampling` (natural logs).

    Attributes
    ----------
    log_evidence, error : float
        ln Z and its standard error (dynesty's, from H and the live points).
    information : float
        H, the information of the posterior about the prior (nats).
    n_live, n_iterations, n_calls : int
        Live points, iterations, likelihood evaluations.
    dlogz : float
        The stopping criterion: the estimated ln Z still in the live points.
    seconds : float
    message : str
    """

    log_evidence: float
    error: float
    information: float
    n_live: int
    n_iterations: int
    n_calls: int
    dlogz: float
    seconds: float
    message: str


def prior_transform(prior: JointPrior) -> Callable[[np.ndarray], np.ndarray]:
    """The map from the unit cube to the prior's coordinates (inverse CDF per axis)."""
    from scipy import stats

    funcs = []
    for p in prior.priors:
        if isinstance(p, Uniform):
            funcs.append(lambda u, lo=p.low, hi=p.high: lo + u * (hi - lo))
        elif isinstance(p, LogUniform):
            lo, hi = math.log(p.low), math.log(p.high)
            funcs.append(lambda u, lo=lo, hi=hi: np.exp(lo + u * (hi - lo)))
        elif isinstance(p, TruncatedNormal):
            a, b = (p.low - p.mu) / p.sigma, (p.high - p.mu) / p.sigma
            dist = stats.truncnorm(a, b, loc=p.mu, scale=p.sigma)
            funcs.append(dist.ppf)
        elif isinstance(p, Normal):
            funcs.append(stats.norm(p.mu, p.sigma).ppf)
        else:  # pragma: no cover - every prior calib builds is one of the above
            raise TypeError(f"no inverse CDF for the prior {p!r}")

    def transform(u):
        return np.array([f(v) for f, v in zip(funcs, u, strict=True)], dtype=float)

    return transform


def nested_sampling(
    log_likelihood: Callable,
    prior: JointPrior,
    *,
    rng: np.random.Generator,
    n_live: int = 400,
    dlogz: float = 0.05,
    vectorize: bool = True,
    max_calls: int = 2_000_000,
) -> NestedResult:
    """ln Z = ln integral prior(x) L(x) dx by dynesty's static nested sampler.

    Parameters
    ----------
    log_likelihood : callable
        ln L; vectorised over rows of an ``(n, ndim)`` array when ``vectorize``.
        ``-inf`` for impossible parameters.
    prior : JointPrior
    rng : numpy.random.Generator
        Seeds dynesty's generator.
    n_live : int
        Live points (the error shrinks like 1/sqrt(n_live)).
    dlogz : float
        Stop when the live points could add less than this to ln Z.
    max_calls : int
        Cap on likelihood evaluations.
    """
    import dynesty

    started = time.perf_counter()
    transform = prior_transform(prior)

    def loglike(x):
        value = log_likelihood(np.asarray(x, float)[None, :])[0] if vectorize else log_likelihood(x)
        value = float(value)
        if math.isnan(value):
            raise FloatingPointError(f"log_likelihood returned NaN at {list(x)}")
        # dynesty needs finite values; a likelihood of zero becomes the smallest double
        return value if math.isfinite(value) else -1e300

    sampler = dynesty.NestedSampler(
        loglike,
        transform,
        prior.ndim,
        nlive=n_live,
        bound="multi",
        sample="unif",
        rstate=np.random.default_rng(rng.integers(2**63)),
    )
    sampler.run_nested(dlogz=dlogz, maxcall=max_calls, print_progress=False)
    res = sampler.results
    log_z = float(res.logz[-1])
    err = float(res.logzerr[-1])
    information = float(res.information[-1])
    calls = int(np.sum(res.ncall))
    capped = calls >= max_calls
    message = (
        f"nested sampling (dynesty, {n_live} live points): ln Z = {log_z:.3f} +- {err:.3f} "
        f"(H = {information:.1f} nats, {res.niter} iterations, {calls} evaluations)"
        + ("; STOPPED at the evaluation cap" if capped else "")
    )
    return NestedResult(
        log_evidence=log_z,
        error=err,
        information=information,
        n_live=n_live,
        n_iterations=int(res.niter),
        n_calls=calls,
        dlogz=dlogz,
        seconds=time.perf_counter() - started,
        message=message,
    )
