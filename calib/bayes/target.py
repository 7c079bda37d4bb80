"""The target density of the samplers: ln prior + beta ln L, serial or on a pool.

Shared by :mod:`calib.bayes.sampler` (emcee) and :mod:`calib.bayes.ladder` (the
vectorised thermodynamic ladder).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from calib.errors import LikelihoodNaNError
from calib.priors import JointPrior

#: ``progress(label, steps_done, steps_total)``: how long runs report progress
ProgressCallback = Callable[[str, int, int], None]


@dataclass(frozen=True)
class LogPosterior:
    """``ln prior + beta ln L`` with the ln L value as an emcee blob; picklable for pools."""

    log_likelihood: Callable[[np.ndarray], Any]
    prior: JointPrior
    beta: float
    vectorize: bool

    def _nan_error(self, x, value) -> LikelihoodNaNError:
        where = ", ".join(f"{n}={v!r}" for n, v in zip(self.prior.names, np.ravel(x), strict=False))
        return LikelihoodNaNError(
            f"log_likelihood returned {value} at {where}; that is a bug in the likelihood "
            "(impossible parameters or failed solves must return -inf)"
        )

    def __call__(self, x):
        if self.vectorize:
            return self.many(np.atleast_2d(x))
        x = np.asarray(x, dtype=float)
        log_prior = float(self.prior.logpdf(x))
        if log_prior == -math.inf:
            return -math.inf, -math.inf
        log_like = float(self.log_likelihood(x))
        if math.isnan(log_like) or log_like == math.inf:
            raise self._nan_error(x, log_like)
        if log_like == -math.inf:
            return -math.inf, -math.inf
        return log_prior + self.beta * log_like, log_like

    def many(self, x: np.ndarray) -> np.ndarray:
        """Rows ``(ln p_beta, ln L)`` for an ``(n, ndim)`` array.

        ln L is only asked where the prior is positive.
        """
        log_prior = self.prior.logpdf(x)
        inside = np.isfinite(log_prior)
        log_like = np.full(len(x), -np.inf)
        if inside.any():
            values = np.asarray(self.log_likelihood(x[inside]), dtype=float)
            expected = (int(inside.sum()),)
            if values.shape != expected:
                raise ValueError(
                    f"vectorised log_likelihood returned shape {values.shape}, but {expected} is "
                    f"required (one value per row of its (n, {x.shape[1]}) input)"
                )
            bad = np.isnan(values) | (values == np.inf)
            if bad.any():
                i = int(np.argmax(bad))
                raise self._nan_error(x[inside][i], values[i])
            log_like[inside] = values
        finite = np.isfinite(log_like)
        log_post = np.where(
            finite, log_prior + self.beta * np.where(finite, log_like, 0.0), -np.inf
        )
        return np.column_stack([log_post, log_like])


@dataclass
class PooledVectorised:
    """Split the ensemble into chunks, evaluate each chunk vectorised on a pool."""

    log_posterior: LogPosterior
    pool: Any
    n_chunks: int

    def __call__(self, x):
        chunks = np.array_split(np.atleast_2d(x), self.n_chunks)
        return np.concatenate(list(self.pool.map(self.log_posterior.many, chunks)))


def check_positive_int(name: str, value, problems: list[str], minimum: int = 1) -> None:
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < minimum:
        problems.append(f"{name} must be an integer >= {minimum}, got {value!r}")


def evaluate(log_posterior: LogPosterior, walkers: np.ndarray, pool) -> np.ndarray:
    """Rows ``(ln p_beta, ln L)`` for every walker."""
    if log_posterior.vectorize:
        return log_posterior.many(walkers)
    mapper = map if pool is None else pool.map
    return np.array(list(mapper(log_posterior, list(walkers))), dtype=float).reshape(
        len(walkers), 2
    )
