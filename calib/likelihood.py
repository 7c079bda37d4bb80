"""The likelihoods every observable shares (vectorised over parameter sets).

* :func:`gaussian_log_likelihood` -- independent Gaussian errors, with the full
  normalisation (the sum of ln sigma counts: a noise scale that is a parameter is
  then constrained, unlike likelihoods that drop it).
* :func:`interval_log_likelihood` -- interval-censored observations: a quantity known
  only to lie in a bracket (lo, hi], measured with Gaussian error; the probability of
  the bracket, P(lo < x <= hi) = Phi((hi - m)/sigma) - Phi((lo - m)/sigma).

Impossible parameters give -inf; a NaN is a bug and propagates to the sampler,
which raises.
"""

from __future__ import annotations

import math

import numpy as np

LOG_2PI = math.log(2.0 * math.pi)


def gaussian_log_likelihood(observed, predicted, sigma) -> np.ndarray:
    """sum over the last axis of ln N(observed | predicted, sigma).

    ``observed`` broadcasts against ``predicted`` (n_sets, n) and ``sigma`` (same
    shape, or broadcastable); returns shape (n_sets,).
    """
    r = (observed - predicted) / sigma
    n = np.shape(r)[-1]
    # one ln sigma per sample, also when sigma is given once per row: dropping the
    # N ln sigma term leaves the noise scale unconstrained (MCRASTA's likelihood)
    log_sigma = np.broadcast_to(np.log(sigma), np.shape(r))
    return -0.5 * np.sum(r * r, axis=-1) - np.sum(log_sigma, axis=-1) - 0.5 * n * LOG_2PI


def log_interval_probability(lo, hi, mean, sigma) -> np.ndarray:
    """ln [Phi((hi - mean)/sigma) - Phi((lo - mean)/sigma)], stable in both tails.

    Where the bracket lies above the mean the difference is taken of the upper tails
    (Phi(-a) - Phi(-b)), so neither term rounds to 1.
    """
    from scipy.special import log_ndtr

    a = (np.asarray(lo, float) - mean) / sigma
    b = (np.asarray(hi, float) - mean) / sigma
    upper = a > 0
    hi_arg = np.where(upper, -a, b)
    lo_arg = np.where(upper, -b, a)
    log_hi, log_lo = log_ndtr(hi_arg), log_ndtr(lo_arg)
    with np.errstate(all="ignore"):
        d = log_lo - log_hi  # <= 0
        # ln(1 - e^d): expm1 where e^d is near 1, log1p elsewhere
        wide = log_hi + np.where(d > -0.6931, np.log(-np.expm1(d)), np.log1p(-np.exp(d)))
        # a bracket much narrower than sigma: the two CDFs cancel; integrate the density
        # instead (midpoint rule with its second-order term, relative error O(w^4))
        w = (np.asarray(hi, float) - np.asarray(lo, float)) / sigma  # not b - a: no rounding
        c = 0.5 * (a + b)
        narrow = -0.5 * c * c - 0.5 * LOG_2PI + np.log(w) + np.log1p((c * c - 1.0) * w * w / 24)
        out = np.where(w < 1e-3, narrow, wide)
    # a bracket so far in a tail that even its upper probability underflows: impossible
    return np.where(np.isneginf(log_hi) & (w >= 1e-3), -np.inf, out)


def interval_log_likelihood(lo, hi, predicted, sigma) -> np.ndarray:
    """sum over the last axis of ln P(lo < x <= hi) for x ~ N(predicted, sigma), (n_sets,)."""
    return np.sum(log_interval_probability(lo, hi, predicted, sigma), axis=-1)
