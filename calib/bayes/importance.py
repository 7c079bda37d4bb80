"""ln Z by importance sampling from proposals fitted to posterior draws.

For a likelihood that simulates (a friction record: one forward run per evaluation),
a thermodynamic-integration ladder costs about as many evaluations as twenty
posteriors. Importance sampling costs a few thousand:

    Z = E_q[ L(x) prior(x) / q(x) ],   x ~ q,

with q a multivariate Student t (``df`` degrees of freedom) whose centre and scale are
the mean and the inflated covariance of posterior draws. The estimator is unbiased for
any q whose tails are heavier than the posterior's; its standard error follows from
the variance of the weights, and is trustworthy only when the weights' tail is light:
the Pareto shape k of the largest weights (Vehtari et al. 2024, "Pareto smoothed
importance sampling", JMLR 25) must be below 0.7, else the estimate is reported as not
converged. Each posterior ensemble gives its own proposal and its own draws: two
independent estimates, whose agreement is checked like thermodynamic integration's
against stepping stones.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from scipy import special, stats

from calib.priors import JointPrior

__all__ = ["ImportanceEstimate", "ImportanceEvidence", "importance_evidence", "pareto_k"]

#: Pareto shape of the weights' tail above which the estimate is unreliable (PSIS)
PARETO_K_LIMIT = 0.7
#: draws per proposal
DRAWS = 2000
#: degrees of freedom of the Student-t proposal
DF = 5.0
#: scale of the proposal's covariance over the posterior draws' (wider than the target)
INFLATE = 1.5


@dataclass(frozen=True)
class ImportanceEstimate:
    """ln Z from one proposal.

    Attributes
    ----------
    log_evidence, error : float
        ln Z and its standard error (delta method on the mean weight).
    pareto_k : float
        Shape of a generalized Pareto fit to the largest weights (nan if too few).
    ess : float
        Effective sample size of the weights, (sum w)^2 / sum w^2.
    n_draws, n_outside : int
        Draws, and how many fell outside the prior's support (weight 0).
    """

    log_evidence: float
    error: float
    pareto_k: float
    ess: float
    n_draws: int
    n_outside: int

    @property
    def reliable(self) -> bool:
        return bool(
            math.isfinite(self.log_evidence)
            and math.isfinite(self.error)
            and (not math.isfinite(self.pareto_k) or self.pareto_k < PARETO_K_LIMIT)
        )


@dataclass(frozen=True)
class ImportanceEvidence:
    """ln Z as the mean of the per-proposal evidences (each unbiased in Z)."""

    log_evidence: float
    error: float
    estimates: tuple[ImportanceEstimate, ...]
    converged: bool
    message: str

    def to_dict(self) -> dict:
        return {
            "log_evidence": self.log_evidence,
            "error": self.error,
            "converged": self.converged,
            "message": self.message,
            "proposals": [
                {
                    "log_evidence": e.log_evidence,
                    "error": e.error,
                    "pareto_k": e.pareto_k,
                    "ess": e.ess,
                    "n_draws": e.n_draws,
                    "n_outside_prior": e.n_outside,
                }
                for e in self.estimates
            ],
            "df": DF,
            "inflate": INFLATE,
        }


def pareto_k(weights: np.ndarray) -> float:
    """Shape of a generalized Pareto fitted (maximum likelihood) to the largest weights.

    The tail is the M = min(n/5, 3 sqrt(n)) largest weights above the next one, as in
    PSIS; nan when fewer than 5 weights are positive.
    """
    w = np.sort(np.asarray(weights, float)[np.asarray(weights) > 0])
    n = w.size
    m = int(min(0.2 * n, 3.0 * math.sqrt(n)))
    if m < 5:
        return math.nan
    threshold = w[-m - 1]
    excess = w[-m:] - threshold
    if not np.any(excess > 0):
        return 0.0
    shape, _, _ = stats.genpareto.fit(excess / np.max(excess), floc=0.0)
    return float(shape)


def _student_t(mean, cov, df, size, rng):
    """Draws of a multivariate Student t and their log-densities."""
    dist = stats.multivariate_t(loc=mean, shape=cov, df=df, allow_singular=False)
    x = np.atleast_2d(dist.rvs(size=size, random_state=rng))
    return x, np.asarray(dist.logpdf(x), float)


def importance_estimate(
    log_likelihood: Callable[[np.ndarray], np.ndarray],
    prior: JointPrior,
    draws: np.ndarray,
    rng: np.random.Generator,
    *,
    n_draws: int = DRAWS,
    df: float = DF,
    inflate: float = INFLATE,
) -> ImportanceEstimate:
    """ln Z with a Student-t proposal fitted to ``draws`` (posterior samples, the
    sampler's coordinates); ``log_likelihood`` is vectorised over rows."""
    draws = np.asarray(draws, float)
    mean = draws.mean(axis=0)
    cov = np.atleast_2d(np.cov(draws, rowvar=False)) * inflate**2
    cov += np.eye(cov.shape[0]) * 1e-12 * np.max(np.abs(np.diag(cov)))
    # the t's shape matrix: its covariance is shape * df / (df - 2)
    x, log_q = _student_t(mean, cov * (df - 2.0) / df, df, n_draws, rng)
    log_prior = np.asarray(prior.logpdf(x), float)
    inside = np.isfinite(log_prior)
    log_w = np.full(n_draws, -np.inf)
    if np.any(inside):
        ll = np.asarray(log_likelihood(x[inside]), float)
        log_w[inside] = np.where(np.isfinite(ll), ll + log_prior[inside] - log_q[inside], -np.inf)
    finite = np.isfinite(log_w)
    if not np.any(finite):
        return ImportanceEstimate(-math.inf, math.inf, math.nan, 0.0, n_draws, int(np.sum(~inside)))
    shift = float(np.max(log_w[finite]))
    w = np.exp(log_w - shift)  # zeros where -inf
    mean_w = float(np.mean(w))
    log_z = shift + math.log(mean_w)
    err = float(np.std(w, ddof=1) / (mean_w * math.sqrt(n_draws)))
    ess = float(np.sum(w) ** 2 / np.sum(w * w))
    return ImportanceEstimate(log_z, err, pareto_k(w), ess, n_draws, int(np.sum(~inside)))


def importance_evidence(
    log_likelihood: Callable[[np.ndarray], np.ndarray],
    prior: JointPrior,
    ensembles: Sequence[np.ndarray],
    rng: np.random.Generator,
    *,
    n_draws: int = DRAWS,
    df: float = DF,
    inflate: float = INFLATE,
) -> ImportanceEvidence:
    """ln Z from one proposal per posterior ensemble (``ensembles``: arrays of draws).

    The adopted ln Z is ln of the mean of the estimates of Z; its error combines
    theirs. Converged when every estimate's Pareto k is below :data:`PARETO_K_LIMIT`.
    """
    estimates = tuple(
        importance_estimate(
            log_likelihood, prior, d, child, n_draws=n_draws, df=df, inflate=inflate
        )
        for d, child in zip(ensembles, rng.spawn(len(ensembles)), strict=True)
    )
    logs = np.array([e.log_evidence for e in estimates])
    if not np.any(np.isfinite(logs)):
        return ImportanceEvidence(
            -math.inf, math.inf, estimates, False, "no draw had a finite likelihood"
        )
    log_z = float(special.logsumexp(logs) - math.log(len(logs)))
    rel = np.exp(logs - log_z) * np.array([e.error for e in estimates])
    error = float(math.sqrt(np.sum(rel**2)) / len(logs))
    bad = [i + 1 for i, e in enumerate(estimates) if not e.reliable]
    ks = ", ".join(f"{e.pareto_k:.2f}" for e in estimates)
    total = sum(e.n_draws for e in estimates)
    if bad:
        message = (
            f"importance sampling NOT reliable: Pareto k of the weights {ks} (proposal "
            f"{', '.join(map(str, bad))} at or above {PARETO_K_LIMIT}): the posterior is "
            "not close enough to a Student t; use the thermodynamic-integration ladder"
        )
    else:
        message = (
            f"importance sampling, {total} draws from {len(estimates)} Student-t proposals "
            f"(df {df:g}) fitted to the ensembles; Pareto k of the weights {ks} "
            f"(< {PARETO_K_LIMIT})"
        )
    return ImportanceEvidence(log_z, error, estimates, not bad, message)
