"""R-hat and effective sample size of MCMC chains (Vehtari, Gelman, Simpson, Carpenter &
Buerkner 2021), and the Monte Carlo error of an ensemble's mean.

Pure functions of arrays of shape ``(n_draws, n_chains)``: split-R-hat, its
rank-normalised and folded form, bulk and tail ESS by Geyer's initial monotone
sequence, as in Stan. They agree with ArviZ 0.23.4 to 1e-10 on the test arrays
(tests/unit/test_bayes_diagnostics.py). :func:`mean_standard_error` is for the
ensemble samplers here, whose walkers are not independent chains.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.fft
from scipy import special, stats

from calib.errors import InputError

__all__ = [
    "ess_bulk",
    "ess_tail",
    "mean_standard_error",
    "rank_normalize",
    "rhat",
    "split_chains",
    "split_rhat",
]


def _as_chains(chains) -> np.ndarray:
    chains = np.asarray(chains, dtype=float)
    if chains.ndim == 1:
        chains = chains[:, None]
    if chains.ndim != 2:
        raise InputError(f"chains has shape {chains.shape}, but (n_draws, n_chains) is required")
    if chains.shape[0] < 4:
        raise InputError(f"chains has {chains.shape[0]} draws per chain; at least 4 are needed")
    if not np.all(np.isfinite(chains)):
        raise InputError("chains holds non-finite values")
    return chains


def split_chains(chains) -> np.ndarray:
    """Each chain cut into its first and second half, shape ``(n // 2, 2 m)``.

    An odd middle draw is dropped (Vehtari et al. 2021, sec. 3.1).
    """
    chains = np.asarray(chains, dtype=float)
    half = chains.shape[0] // 2
    return np.concatenate([chains[:half], chains[chains.shape[0] - half :]], axis=1)


def rank_normalize(chains) -> np.ndarray:
    """Normal scores of the pooled ranks: ``Phi^-1((r - 3/8) / (S + 1/4))``, same shape.

    Ties get their average rank (Vehtari et al. 2021, eq. 14).
    """
    chains = np.asarray(chains, dtype=float)
    ranks = stats.rankdata(chains, method="average").reshape(chains.shape)
    return special.ndtri((ranks - 0.375) / (chains.size + 0.25))


def _basic_rhat(chains: np.ndarray) -> float:
    """Gelman-Rubin potential scale reduction of already split chains (BDA3 eq. 11.4)."""
    n = chains.shape[0]
    within = float(np.mean(np.var(chains, axis=0, ddof=1)))
    between_over_n = float(np.var(np.mean(chains, axis=0), ddof=1))
    var_plus = (n - 1) / n * within + between_over_n
    if within == 0.0:
        return 1.0 if between_over_n == 0.0 else math.inf
    return math.sqrt(var_plus / within)


def split_rhat(chains) -> float:
    """Classic split-R-hat of one quantity, no rank normalisation.

    Parameters
    ----------
    chains : array_like, shape (n_draws, n_chains)

    Returns
    -------
    float
        ``inf`` when every chain is constant but the chains differ.
    """
    return _basic_rhat(split_chains(_as_chains(chains)))


def rhat(chains) -> float:
    """Rank-normalised split-R-hat: max of bulk and folded-tail R-hat (Vehtari et al. 2021, eq. 15).

    Parameters
    ----------
    chains : array_like, shape (n_draws, n_chains)
        At least 4 draws; two or more chains (one chain is split into two).

    Returns
    -------
    float
        ``inf`` when the draws are constant within chains but differ between them,
        or constant everywhere (nothing moved).
    """
    chains = _as_chains(chains)
    if np.ptp(chains) == 0.0:
        return math.inf
    split = split_chains(chains)
    bulk = _basic_rhat(rank_normalize(split))
    folded = np.abs(split - np.median(split))
    tail = _basic_rhat(rank_normalize(folded))
    return max(bulk, tail)


def _autocovariance(chains: np.ndarray) -> np.ndarray:
    """Biased autocovariance of each chain at every lag, shape ``(n, m)``, by FFT."""
    n = chains.shape[0]
    size = scipy.fft.next_fast_len(2 * n - 1, real=True)
    centred = chains - chains.mean(axis=0)
    spectrum = scipy.fft.rfft(centred, n=size, axis=0)
    return scipy.fft.irfft(spectrum * np.conjugate(spectrum), n=size, axis=0)[:n] / n


def _ess(chains: np.ndarray) -> float:
    """Effective sample size of (split) chains by Geyer's initial monotone sequence.

    Vehtari et al. (2021), eqs. 10-13, as in Stan: the multi-chain
    autocorrelation ``rho_t = 1 - (W - mean_chains(acov_t)) / var_plus`` is summed
    in pairs ``rho_2k + rho_2k+1`` up to the first pair that is not positive (whose
    even term is added once if positive), the pair sums made non-increasing.
    """
    n, m = chains.shape
    acov = _autocovariance(chains)
    within = float(np.mean(acov[0])) * n / (n - 1)
    var_plus = within * (n - 1) / n
    if m > 1:
        var_plus += float(np.var(np.mean(chains, axis=0), ddof=1))
    if within == 0.0:  # every chain constant: no draw carries information
        return 0.0
    rho = 1.0 - (within - acov.mean(axis=1)) / var_plus
    rho[0] = 1.0
    # Geyer's initial positive sequence: pairs (rho_2k, rho_2k+1) until one is not positive
    pairs = [rho[0] + rho[1]]
    even, odd, lag = rho[0], rho[1], 1
    while lag < n - 3 and even + odd > 0.0:
        even, odd = rho[lag + 1], rho[lag + 2]
        pairs.append(even + odd)
        lag += 2
    # the last pair counts by its even term only (Stan's "improved estimation"),
    # and only where that term is positive or the pair was non-negative
    last = float(even) if (even > 0.0 or pairs[-1] >= 0.0) else 0.0
    monotone = np.minimum.accumulate(np.array(pairs[:-1]))
    tau = -1.0 + 2.0 * float(np.sum(monotone)) + last
    # Stan's floor: an antithetic chain cannot claim more than S log10(S) draws
    tau = max(tau, 1.0 / math.log10(n * m))
    return n * m / tau


def ess_bulk(chains) -> float:
    """Bulk effective sample size: ESS of the rank-normalised split chains.

    Parameters
    ----------
    chains : array_like, shape (n_draws, n_chains)
    """
    chains = _as_chains(chains)
    if np.ptp(chains) == 0.0:
        return 0.0
    return _ess(rank_normalize(split_chains(chains)))


def ess_tail(chains) -> float:
    """Tail effective sample size: the smaller ESS of the 5 % and 95 % quantile indicators.

    Parameters
    ----------
    chains : array_like, shape (n_draws, n_chains)
    """
    chains = _as_chains(chains)
    values = []
    for q in np.quantile(chains, [0.05, 0.95]):
        indicator = split_chains((chains <= q).astype(float))
        values.append(0.0 if np.ptp(indicator) == 0.0 else _ess(indicator))
    return float(min(values))


def mean_standard_error(values, n_batches: int = 20) -> float:
    """Monte Carlo standard error of the grand mean of an ensemble's draws.

    The ensemble-mean series ``m_t`` (mean over walkers at each kept step) keeps
    every correlation between walkers, also those that exchanges between rungs
    create. Its error is the larger of two estimates: batch means over
    ``n_batches`` contiguous blocks, and ``sd(m_t) / sqrt(ESS(m_t))`` with
    Geyer's ESS; and never less than the independent-draws error ``sd / sqrt(N)``.

    Parameters
    ----------
    values : array_like, shape (n_steps, nwalkers) or (n_steps,)
    n_batches : int

    Returns
    -------
    float
    """
    values = np.asarray(values, dtype=float)
    if values.ndim == 1:
        values = values[:, None]
    series = values.mean(axis=1)
    n = len(series)
    iid = float(np.std(values, ddof=1)) / math.sqrt(values.size) if values.size > 1 else 0.0
    estimates = [iid]
    if n >= 2 * n_batches:
        blocks = [b.mean() for b in np.array_split(series, n_batches)]
        estimates.append(float(np.std(blocks, ddof=1)) / math.sqrt(n_batches))
    if n >= 4 and np.ptp(series) > 0:
        ess = _ess(series[:, None])
        if np.isfinite(ess) and ess > 0:
            estimates.append(float(np.std(series, ddof=1)) / math.sqrt(ess))
    return max(estimates)
