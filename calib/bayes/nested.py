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

calib's likelihoods are vectorised over parameter sets, and one set costs nearly as
much as sixteen (Python overhead, not arithmetic). dynesty proposes one point at a time
unless it is given a worker pool; :class:`_BatchedProposals` stands in for one. Its
``map`` receives the whole queue of proposals dynesty would hand to workers and
evaluates them together: each proposal keeps its own random stream and is drawn inside
the bound until it passes the threshold, as dynesty's uniform sampler does, only the
ln L of all pending candidates is computed in one call. The queued points are used by
dynesty's own rules for a pool (each is checked against the threshold in force when it
is used), so the samples are those of a parallel run of dynesty.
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

    def rows(u):  # many points at once, (n, ndim)
        u = np.atleast_2d(np.asarray(u, float))
        return np.column_stack([f(u[:, k]) for k, f in enumerate(funcs)])

    transform.rows = rows
    return transform


#: proposals evaluated together when ln L is vectorised (dynesty's ``queue_size``):
#: measured on the joint hexadecane fit, see :class:`_BatchedProposals`
QUEUE_SIZE = 16


def _finite(value, x) -> float:
    value = float(value)
    if math.isnan(value):
        raise FloatingPointError(f"log_likelihood returned NaN at {list(np.ravel(x))}")
    # dynesty needs finite values; a likelihood of zero becomes the smallest double
    return value if math.isfinite(value) else -1e300


class _BatchedProposals:
    """A stand-in for dynesty's worker pool that evaluates a queue of proposals with one
    vectorised ln L call (module docstring).

    ``map(func, items)`` recognises dynesty's uniform samplers (inside the bound, or in
    the unit cube before the first bound) and the ln L of the initial live points;
    anything else (their prior transform, the bootstrap of the bounds) is mapped one
    item at a time, as without a pool.
    """

    def __init__(self, log_likelihood: Callable, transform_rows: Callable, size: int):
        self.log_likelihood = log_likelihood
        self.transform_rows = transform_rows
        self.size = size

    def _rows(self, v: np.ndarray) -> np.ndarray:
        values = np.asarray(self.log_likelihood(np.atleast_2d(v)), float)
        return np.array([_finite(val, x) for val, x in zip(values, np.atleast_2d(v), strict=True)])

    def map(self, func, items):
        from dynesty.internal_samplers import UniformBoundSampler, UnitCubeSampler
        from dynesty.utils import LogLikelihood, LoglOutput

        items = list(items)
        if func is UniformBoundSampler.sample or func is UnitCubeSampler.sample:
            return self._sample(items, func is UnitCubeSampler.sample)
        if isinstance(func, LogLikelihood) and not func.blob and items:
            return [LoglOutput(val, False) for val in self._rows(np.asarray(items))]
        return list(map(func, items))

    def _sample(self, items, unit_cube: bool) -> list:
        """dynesty's uniform proposal for each queued item, the candidates of all items
        pending at a round evaluated together. Each item draws from its own seed, in
        order, and keeps its first candidate above the threshold; the candidates it drew
        are its calls."""
        from dynesty.internal_samplers import SamplerReturn
        from dynesty.utils import LoglOutput, get_random_generator, unitcheck

        rstates = [get_random_generator(a.rseed) for a in items]
        out: list = [None] * len(items)
        calls = [0] * len(items)
        pending = list(range(len(items)))
        while pending:
            us = []
            for i in pending:
                a = items[i]
                ndim = a.kwargs["ndim"]
                if unit_cube:
                    us.append(rstates[i].uniform(size=ndim))
                    continue
                while True:  # as dynesty: a point outside the cube is redrawn, not counted
                    u = a.kwargs["bound"].samples(1, rstate=rstates[i]).flatten()
                    if unitcheck(u):
                        break
                n_cluster = a.kwargs.get("n_cluster", ndim)
                if n_cluster != ndim:
                    u = np.concatenate((u, rstates[i].uniform(size=ndim - n_cluster)))
                us.append(u)
            u_rows = np.array(us)
            v_rows = self.transform_rows(u_rows)
            logl = self._rows(v_rows)
            still = []
            for i, u, v, ll in zip(pending, u_rows, v_rows, logl, strict=True):
                calls[i] += 1
                if ll > items[i].loglstar:
                    out[i] = SamplerReturn(
                        u=u,
                        v=v,
                        logl=LoglOutput(ll, False),
                        ncalls=calls[i],
                        evaluation_history=[],
                        tuning_info=None,
                        # what dynesty's samplers report: their calls in the cube; its
                        # count of redraws outside the cube, reset at each draw inside, 0
                        proposal_stats={"n_proposals": calls[i] if unit_cube else 0},
                    )
                else:
                    still.append(i)
            pending = still
        return out


def nested_sampling(
    log_likelihood: Callable,
    prior: JointPrior,
    *,
    rng: np.random.Generator,
    n_live: int = 400,
    dlogz: float = 0.05,
    vectorize: bool = True,
    max_calls: int = 2_000_000,
    queue_size: int = QUEUE_SIZE,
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
    queue_size : int
        Proposals evaluated together when ``vectorize`` (:class:`_BatchedProposals`);
        1 proposes one point at a time.
    """
    import dynesty

    started = time.perf_counter()
    transform = prior_transform(prior)

    def loglike(x):
        value = log_likelihood(np.asarray(x, float)[None, :])[0] if vectorize else log_likelihood(x)
        return _finite(value, x)

    pool = None
    if vectorize and queue_size > 1:
        pool = _BatchedProposals(log_likelihood, transform.rows, queue_size)
    sampler = dynesty.NestedSampler(
        loglike,
        transform,
        prior.ndim,
        nlive=n_live,
        bound="multi",
        sample="unif",
        rstate=np.random.default_rng(rng.integers(2**63)),
        pool=pool,
        queue_size=queue_size if pool is not None else None,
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
