"""emcee moves for posteriors whose shape is known in advance.

:func:`independence_move` is an independence Metropolis-Hastings move: every walker
proposes a fresh draw from a fixed multivariate Student t (in practice the Laplace
approximation of the posterior's best mode, widened) and accepts it with probability
min(1, p(x') q(x) / (p(x) q(x'))). It leaves the posterior invariant whatever the
proposal; how fast it mixes depends on how close the proposal is. For a posterior that
is nearly Gaussian (a well-identified friction record: thousands of samples, a handful
of parameters) acceptance is high and the autocorrelation time is a few steps, against
tens for the stretch move. Mixed with the stretch move (:func:`laplace_moves`), the
stretch move still explores wherever the proposal is poor, and walkers started far
out jump into the bulk instead of straggling back.
"""

from __future__ import annotations

import emcee
import numpy as np
from scipy import stats

__all__ = ["independence_move", "laplace_moves"]

#: degrees of freedom of the Student-t proposal (heavier tails than the posterior)
DF = 5.0
#: widening of the proposal's covariance over the Laplace covariance
INFLATE = 1.3
#: share of the independence move in :func:`laplace_moves`
SHARE = 0.5


def independence_move(mean, covariance, *, df: float = DF) -> emcee.moves.MHMove:
    """A Metropolis-Hastings move proposing from a fixed multivariate Student t.

    Parameters
    ----------
    mean : array_like, shape (ndim,)
    covariance : array_like, shape (ndim, ndim)
        The proposal's covariance (its t shape matrix is covariance (df - 2)/df).
    df : float
        Degrees of freedom (> 2).
    """
    mean = np.asarray(mean, float)
    cov = np.atleast_2d(np.asarray(covariance, float))
    dist = stats.multivariate_t(loc=mean, shape=cov * (df - 2.0) / df, df=df)

    def propose(coords, random):
        x = np.atleast_2d(dist.rvs(size=coords.shape[0], random_state=random))
        # ln q(x_old) - ln q(x_new): the Hastings factor of an independence proposal
        return x, np.asarray(dist.logpdf(coords) - dist.logpdf(x), float).reshape(-1)

    return emcee.moves.MHMove(propose, ndim=mean.size)


def laplace_moves(mean, covariance, *, share: float = SHARE, inflate: float = INFLATE):
    """The stretch move mixed with an independence move from a widened Laplace
    approximation (``mean``, ``covariance`` in the sampler's coordinates)."""
    cov = np.atleast_2d(np.asarray(covariance, float)) * inflate**2
    return [
        (emcee.moves.StretchMove(), 1.0 - share),
        (independence_move(mean, cov), share),
    ]
