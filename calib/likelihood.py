"""The likelihoods every observable shares (vectorised over parameter sets).

* :func:`gaussian_log_likelihood` -- independent Gaussian errors, with the full
  normalisation (the sum of ln sigma counts: a noise scale that is a parameter is
  then constrained, unlike likelihoods that drop it).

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
    n = np.shape(predicted)[-1]
    return -0.5 * np.sum(r * r, axis=-1) - np.sum(np.log(sigma), axis=-1) - 0.5 * n * LOG_2PI
