"""Convergence checks that catch stuck and multimodal ensembles, and one report of them all.

A run of :func:`~calib.bayes.sampler.sample_posterior` that "converged" by its own
rule (chain longer than 50 autocorrelation times) has only shown that its walkers
forgot their start *within the mode they were in*. The checks here compare
things that must agree if the posterior was explored:

- :func:`check_rhat` -- rank-normalised, folded, split R-hat (Vehtari, Gelman,
  Simpson, Carpenter & Buerkner 2021; computed in :mod:`calib.bayes.rhat`) across
  K >= 2 independent ensembles started from overdispersed points, with every
  walker as a chain and, separately, every ensemble's mean as a chain (a whole
  ensemble in another mode); with bulk and tail effective sample sizes
  (:func:`check_effective_sample_size`);
- :func:`check_walker_acceptance` -- walkers that stopped moving;
- :func:`check_ladder_agreement` -- the beta = 1 rung of the thermodynamic ladder
  (started from the prior, with exchanges) against the posterior chains: mean ln L
  and parameter quantiles, with autocorrelation-aware Monte Carlo errors;
- :func:`check_evidence_agreement` -- thermodynamic integration, stepping stones
  and Laplace, pairwise, in units of their combined error;
- :func:`check_best_fit` -- the best point found anywhere inside the credible
  intervals, else a named cause;
- :func:`check_modes_visited` -- the chains reach the highest mode found by the
  global search, and visit every mode that holds mass.

Every check returns a frozen dataclass with ``passed``, the measured numbers, the
threshold and a one-sentence ``message``; :func:`assess_convergence` runs those
that its inputs allow on :class:`~calib.bayes.sampler.ChainResult` objects and
returns a :class:`ConvergenceReport`, "converged" only when every check passed.

Thresholds (module constants, each justified where defined):
``RHAT_THRESHOLD = 1.05``, ``MIN_ESS = 400``, ``ACCEPTANCE_MIN_RATIO = 0.2``,
``ACCEPTANCE_FLOOR = 0.05``, ``LADDER_N_SIGMA = 4``, ``EVIDENCE_N_SIGMA = 3`` with
``EVIDENCE_MIN_NATS = 1``, ``BEST_FIT_LEVEL = 0.95``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field

import numpy as np
from scipy import stats

from calib.bayes.rhat import (
    ess_bulk,
    ess_tail,
    mean_standard_error,
    rank_normalize,
    rhat,
    split_chains,
    split_rhat,
)
from calib.bayes.sampler import ChainResult
from calib.errors import InputError
from calib.optimize import ModeSearchResult, UnitBox
from calib.presentation import format_measurement

__all__ = [
    "ACCEPTANCE_FLOOR",
    "ACCEPTANCE_MIN_RATIO",
    "BEST_FIT_LEVEL",
    "ENSEMBLE_P_THRESHOLD",
    "EVIDENCE_MIN_NATS",
    "EVIDENCE_N_SIGMA",
    "LADDER_N_SIGMA",
    "LAPLACE_ASSUMPTION",
    "MIN_ESS",
    "MODE_MIN_MASS",
    "MODE_MIN_VISIT_RATIO",
    "RHAT_THRESHOLD",
    "AcceptanceCheck",
    "BestFitCheck",
    "BestFitOutside",
    "ConvergenceReport",
    "EffectiveSampleSizeCheck",
    "EvidenceCheck",
    "EvidenceEstimate",
    "EvidencePair",
    "LadderAgreementCheck",
    "LadderComparison",
    "ModesVisitedCheck",
    "RhatCheck",
    "SamplerCheck",
    "assess_convergence",
    "check_best_fit",
    "check_effective_sample_size",
    "check_evidence_agreement",
    "check_ladder_agreement",
    "check_modes_visited",
    "check_rhat",
    "check_sampler",
    "check_walker_acceptance",
    "ensemble_draws",
    "ess_bulk",
    "ess_tail",
    "evidence_estimates",
    "mean_standard_error",
    "rank_normalize",
    "rhat",
    "split_chains",
    "split_rhat",
]

# Vehtari et al. (2021) recommend 1.01, for chains each long enough that the R-hat of
# a converged run is ~1.001. Here a chain is one walker: split R-hat of a well-mixed
# walker is about 1 + 1/(2 n_eff) with n_eff its effective draws per split half, and at
# the sampler's stopping rule (50 autocorrelation times, burn-in 2) n_eff ~ 24, so a
# converged run gives ~1.02 and 1.01 would fail most of them. 1.05 clears that with
# margin (n_eff >= 10 per split walker), while a walker or an ensemble in another mode
# gives R-hat >> 1.1 (tests/unit/test_bayes_diagnostics.py).
RHAT_THRESHOLD = 1.05
# The ensemble means must also differ significantly to fail (see RhatCheck): 1e-3 is a
# 3.3-sigma difference for two ensembles; a mode split gives p ~ 0.
ENSEMBLE_P_THRESHOLD = 1e-3
# Vehtari et al. (2021): bulk and tail ESS of at least 100 per chain for 4 chains, i.e.
# 400 in all, before R-hat and Monte Carlo errors can be trusted.
MIN_ESS = 400.0
# A stretch-move walker accepts 20-70 % of its proposals on smooth posteriors. One far
# below its ensemble (< 0.2 of the median) is stuck in a corner or a spike the others
# left; an ensemble whose median is below 5 % is frozen as a whole.
ACCEPTANCE_MIN_RATIO = 0.2
ACCEPTANCE_FLOOR = 0.05
# Per comparison, a 4-sigma two-sided normal tail is 6e-5: with 1 + 3 d comparisons
# (d parameters, three quantiles each) and errors from ~20 batches, the chance of a
# false alarm on a converged run stays near 1 %; a missed mode gives tens of sigma.
LADDER_N_SIGMA = 4.0
# Differences that small cannot change a conclusion: 0.2 nats in E[ln L] is a tenth of
# the posterior spread of ln L for 2 or more parameters (Var ln L ~ d/2 for a Gaussian),
# 2 % of probability below a quantile is within the noise of a 95 % interval's ends.
LADDER_MIN_LOG_LIKELIHOOD = 0.2
LADDER_MIN_PROBABILITY = 0.02
# Two ln Z estimates disagree when they differ by more than 3 combined standard errors
# and by more than 1 nat: below 1 nat (a Bayes factor of e) Kass & Raftery (1995) call
# evidence "not worth more than a bare mention", so a smaller gap changes no verdict.
EVIDENCE_N_SIGMA = 3.0
EVIDENCE_MIN_NATS = 1.0
BEST_FIT_LEVEL = 0.95
# A sampled posterior comes within 0.5 chi2_d^-1(1 - 1e-3) nats of its maximum with
# probability > 0.999 even with a single draw (for a Gaussian, ln p_max - ln p ~ chi2_d / 2).
_REACH_PROBABILITY = 1e-3
# share of Laplace mass a mode must hold for the chains to be required to visit it,
# and the share of that mass the draws must show (Laplace can be off by a few times)
MODE_MIN_MASS = 0.05
MODE_MIN_VISIT_RATIO = 0.1


def _frozen(array) -> np.ndarray:
    array = np.array(array, dtype=float)
    array.setflags(write=False)
    return array


def _plain(value):
    """JSON-friendly copy: arrays to lists, non-finite floats to None."""
    if isinstance(value, np.ndarray):
        return _plain(value.tolist())
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_plain(v) for v in value]
    if isinstance(value, float | np.floating):
        return float(value) if math.isfinite(value) else None
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, np.bool_):
        return bool(value)
    return value


class _CheckMixin:
    """``to_dict`` for every check: its fields as plain JSON."""

    def to_dict(self) -> dict:
        return {"check": self.name, **_plain(asdict(self))}


def ensemble_draws(result: ChainResult) -> np.ndarray:
    """The kept draws of an ensemble run per step and walker, shape (n_kept, nwalkers, ndim).

    :class:`~calib.bayes.sampler.ChainResult` flattens its kept steps step-major;
    this undoes that.
    """
    if result.n_steps == 0:
        raise InputError(
            "ensemble_draws: this result holds independent prior draws, not an ensemble chain"
        )
    return np.asarray(result.samples).reshape(-1, result.n_walkers, result.ndim)


def _ensemble_log_likelihood(result: ChainResult) -> np.ndarray:
    return np.asarray(result.log_likelihood).reshape(-1, result.n_walkers)


# ---------------------------------------------------------------------------
# Checks
# ---------------------------------------------------------------------------


@dataclass(frozen=True)
class RhatCheck(_CheckMixin):
    """Rank-normalised split-R-hat across independent ensembles.

    A quantity fails when the R-hat of the walkers exceeds ``threshold``, or when
    the R-hat of the ensemble means exceeds it *and* the ensemble means differ
    significantly (``ensemble_p_values < p_threshold``). The ensemble-mean R-hat
    has only 2K split chains (4 for two ensembles, 3 degrees of freedom between
    them), so alone it is noisy: measured on a 2-D Gaussian, run to the sampler's
    own criterion, it exceeded 1.05 in 1 of 11 converged pairs of ensembles. The
    significance test of the same means, with autocorrelation-aware errors, keeps
    that from raising a false alarm while a real offset fails both.

    Attributes
    ----------
    passed : bool
    threshold : float
        Largest R-hat accepted.
    p_threshold : float
        Ensemble means that differ with a p-value below this are significant.
    names : tuple of str
        Quantities checked (parameters, and ``ln L`` when given).
    rhat_walkers : numpy.ndarray, shape (n_quantities,)
        R-hat with every walker of every ensemble as a chain.
    rhat_ensembles : numpy.ndarray, shape (n_quantities,)
        R-hat with every ensemble's mean as a chain (nan with one ensemble).
    ensemble_p_values : numpy.ndarray, shape (n_quantities,)
        p-value of the chi-square test that all ensembles have the same mean
        (errors from :func:`mean_standard_error`; nan with one ensemble).
    n_ensembles : int
    n_draws : int
        Draws per chain used (the shortest ensemble's kept draws).
    message : str
    """

    passed: bool
    threshold: float
    p_threshold: float
    names: tuple[str, ...]
    rhat_walkers: np.ndarray
    rhat_ensembles: np.ndarray
    ensemble_p_values: np.ndarray
    n_ensembles: int
    n_draws: int
    message: str
    name: str = field(default="rhat", init=False)

    def __post_init__(self):
        for name in ("rhat_walkers", "rhat_ensembles", "ensemble_p_values"):
            object.__setattr__(self, name, _frozen(getattr(self, name)))


def _common_draws(draws: Sequence[np.ndarray]) -> list[np.ndarray]:
    """The last n draws of every ensemble, n the shortest (the most burnt-in part)."""
    arrays = [np.asarray(d, dtype=float) for d in draws]
    for i, a in enumerate(arrays):
        if a.ndim != 3:
            raise InputError(
                f"draws[{i}] has shape {a.shape}, but (n_steps, nwalkers, n_quantities) is required"
            )
    if len({a.shape[2] for a in arrays}) > 1:
        raise InputError(
            f"the ensembles hold different numbers of quantities: {[a.shape[2] for a in arrays]}"
        )
    n = min(a.shape[0] for a in arrays)
    return [a[a.shape[0] - n :] for a in arrays]


def _equal_means_p_value(values: Sequence[np.ndarray]) -> float:
    """p-value of chi2 = sum_k ((m_k - m) / se_k)**2 on K - 1 degrees of freedom.

    ``m_k`` is ensemble k's mean, ``se_k`` its :func:`mean_standard_error`, ``m``
    the inverse-variance weighted mean.
    """
    means = np.array([float(np.mean(v)) for v in values])
    errors = np.array([mean_standard_error(v) for v in values])
    if np.all(means == means[0]):
        return 1.0
    if np.any(errors == 0.0):
        return 0.0
    weights = 1.0 / errors**2
    centre = float(weights @ means / weights.sum())
    statistic = float(np.sum(weights * (means - centre) ** 2))
    return float(stats.chi2.sf(statistic, len(values) - 1))


def check_rhat(
    draws: Sequence[np.ndarray],
    names: Sequence[str],
    *,
    threshold: float = RHAT_THRESHOLD,
    p_threshold: float = ENSEMBLE_P_THRESHOLD,
    min_ensembles: int = 2,
) -> RhatCheck:
    """R-hat of every quantity, walkers as chains and ensemble means as chains.

    Parameters
    ----------
    draws : sequence of numpy.ndarray, each (n_steps, nwalkers, n_quantities)
        The kept draws of K independent ensembles (see :func:`ensemble_draws`);
        all are cut to the last n draws of the shortest.
    names : sequence of str
        One per quantity.
    threshold : float
    p_threshold : float
        See :class:`RhatCheck`.
    min_ensembles : int
        Fewer independent ensembles fail the check: R-hat within one ensemble
        cannot see a second mode that no walker found.

    Returns
    -------
    RhatCheck
    """
    names = tuple(names)
    if not draws:
        raise InputError("check_rhat: no ensembles given")
    arrays = _common_draws(draws)
    if arrays[0].shape[2] != len(names):
        raise InputError(
            f"check_rhat: {len(names)} names for {arrays[0].shape[2]} quantities per draw"
        )
    n, k = arrays[0].shape[0], len(arrays)
    q_range = range(len(names))
    nan = np.full(len(names), np.nan)
    if n < 4:
        return RhatCheck(
            False, threshold, p_threshold, names, nan, nan, nan, k, n,
            f"R-hat needs at least 4 kept draws per walker, the shortest ensemble has {n}",
        )  # fmt: skip
    walkers = np.concatenate(arrays, axis=1)  # (n, K * W, q)
    r_walkers = np.array([rhat(walkers[:, :, q]) for q in q_range])
    r_ensembles, p_values = nan, nan
    if k >= 2:
        means = np.stack([a.mean(axis=1) for a in arrays], axis=1)  # (n, K, q)
        r_ensembles = np.array([rhat(means[:, :, q]) for q in q_range])
        p_values = np.array([_equal_means_p_value([a[:, :, q] for a in arrays]) for q in q_range])
    walker_bad = [i for i in q_range if not r_walkers[i] <= threshold]
    ensemble_bad = [
        i
        for i in q_range
        if k >= 2 and not r_ensembles[i] <= threshold and p_values[i] < p_threshold
    ]
    bad = sorted(set(walker_bad) | set(ensemble_bad))
    worst = np.fmax(r_walkers, np.nan_to_num(r_ensembles, nan=-np.inf))
    if k < min_ensembles:
        message = (
            f"only {k} ensemble(s): R-hat needs {min_ensembles} independent ensembles started "
            "apart to detect a mode that no walker of one ensemble found"
        )
    elif bad:
        i = max(bad, key=lambda j: worst[j])
        if i in ensemble_bad and (i not in walker_bad or r_ensembles[i] >= r_walkers[i]):
            which = f"the ensembles' means differ, p = {p_values[i]:.2g}"
        else:
            which = "the walkers disagree"
        message = (
            f"R-hat of {', '.join(names[j] for j in bad)} exceeds {threshold:g} "
            f"(worst {names[i]}: {worst[i]:.3g}, {which}): the ensembles have not mixed, "
            "they sample different regions or modes"
        )
    else:
        message = (
            f"R-hat <= {threshold:g} for every quantity across {k} ensembles "
            f"(walkers: largest {np.max(r_walkers):.4f}; ensemble means: no significant "
            "difference)"
        )
    passed = k >= min_ensembles and not bad
    return RhatCheck(
        passed, threshold, p_threshold, names, r_walkers, r_ensembles, p_values, k, n, message
    )


@dataclass(frozen=True)
class EffectiveSampleSizeCheck(_CheckMixin):
    """Bulk and tail effective sample sizes over all walkers of all ensembles.

    Attributes
    ----------
    passed : bool
    threshold : float
        Least ESS accepted, for bulk and tail alike.
    names : tuple of str
    ess_bulk, ess_tail : numpy.ndarray, shape (n_quantities,)
    message : str
    """

    passed: bool
    threshold: float
    names: tuple[str, ...]
    ess_bulk: np.ndarray
    ess_tail: np.ndarray
    message: str
    name: str = field(default="ess", init=False)

    def __post_init__(self):
        object.__setattr__(self, "ess_bulk", _frozen(self.ess_bulk))
        object.__setattr__(self, "ess_tail", _frozen(self.ess_tail))


def check_effective_sample_size(
    draws: Sequence[np.ndarray], names: Sequence[str], *, threshold: float = MIN_ESS
) -> EffectiveSampleSizeCheck:
    """Bulk and tail ESS (Vehtari et al. 2021) of every quantity, walkers as chains.

    Parameters
    ----------
    draws : sequence of numpy.ndarray, each (n_steps, nwalkers, n_quantities)
    names : sequence of str
    threshold : float
    """
    names = tuple(names)
    arrays = _common_draws(draws)
    walkers = np.concatenate(arrays, axis=1)
    if walkers.shape[0] < 4:
        nan = np.full(len(names), np.nan)
        return EffectiveSampleSizeCheck(
            False, threshold, names, nan, nan,
            f"ESS needs at least 4 kept draws per walker, there are {walkers.shape[0]}",
        )  # fmt: skip
    bulk = np.array([ess_bulk(walkers[:, :, q]) for q in range(len(names))])
    tail = np.array([ess_tail(walkers[:, :, q]) for q in range(len(names))])
    low = [i for i in range(len(names)) if not min(bulk[i], tail[i]) >= threshold]
    if low:
        message = (
            "too few effective draws for reliable intervals: "
            + ", ".join(f"{names[i]} bulk {bulk[i]:.0f}, tail {tail[i]:.0f}" for i in low)
            + f" (at least {threshold:.0f} needed)"
        )
    else:
        message = (
            f"bulk and tail ESS >= {threshold:.0f} for every quantity "
            f"(smallest {np.min(np.minimum(bulk, tail)):.0f})"
        )
    return EffectiveSampleSizeCheck(not low, threshold, names, bulk, tail, message)


@dataclass(frozen=True)
class AcceptanceCheck(_CheckMixin):
    """Per-walker acceptance: walkers that stopped moving.

    Attributes
    ----------
    passed : bool
    threshold : float
        ``min_ratio``: a walker below this share of its ensemble's median fails.
    floor : float
        An ensemble whose median acceptance is below this fails as a whole.
    median_acceptance : numpy.ndarray, shape (n_ensembles,)
    stuck_walkers : tuple of (int, int)
        (ensemble, walker) of every walker flagged.
    lowest_acceptance : numpy.ndarray, shape (n_ensembles,)
    message : str
    """

    passed: bool
    threshold: float
    floor: float
    median_acceptance: np.ndarray
    lowest_acceptance: np.ndarray
    stuck_walkers: tuple[tuple[int, int], ...]
    message: str
    name: str = field(default="acceptance", init=False)

    def __post_init__(self):
        object.__setattr__(self, "median_acceptance", _frozen(self.median_acceptance))
        object.__setattr__(self, "lowest_acceptance", _frozen(self.lowest_acceptance))


def check_walker_acceptance(
    acceptance: Sequence[np.ndarray],
    draws: Sequence[np.ndarray] | None = None,
    *,
    min_ratio: float = ACCEPTANCE_MIN_RATIO,
    floor: float = ACCEPTANCE_FLOOR,
) -> AcceptanceCheck:
    """Flag walkers far below their ensemble's acceptance, or that never moved while kept.

    Parameters
    ----------
    acceptance : sequence of numpy.ndarray, each (nwalkers,)
        Fraction of accepted proposals of every walker over its whole run
        (``ChainResult.acceptance_fraction_per_walker``), one array per ensemble.
    draws : sequence of numpy.ndarray, each (n_steps, nwalkers, ndim), optional
        Kept draws: a walker whose position is the same at every kept step
        accepted nothing after burn-in, whatever its overall fraction.
    min_ratio : float
        A walker below ``min_ratio`` times its ensemble's median is stuck.
    floor : float
        An ensemble whose median acceptance is below ``floor`` is frozen.

    Returns
    -------
    AcceptanceCheck
    """
    acceptance = [np.asarray(a, dtype=float).ravel() for a in acceptance]
    if not acceptance:
        raise InputError("check_walker_acceptance: no ensembles given")
    if draws is not None and len(draws) != len(acceptance):
        raise InputError(
            f"check_walker_acceptance: {len(acceptance)} acceptance arrays but {len(draws)} "
            "draw arrays"
        )
    stuck: list[tuple[int, int]] = []
    frozen: list[int] = []
    idle: list[tuple[int, int]] = []
    medians, lowest = [], []
    for k, fractions in enumerate(acceptance):
        median = float(np.median(fractions))
        medians.append(median)
        lowest.append(float(np.min(fractions)))
        if median < floor:
            frozen.append(k)
        low = np.flatnonzero(fractions < min_ratio * median)
        if draws is not None:
            positions = np.asarray(draws[k], dtype=float)
            if positions.shape[0] >= 2:
                still = np.all(np.ptp(positions, axis=0) == 0.0, axis=-1)
                idle += [(k, int(w)) for w in np.flatnonzero(still)]
                low = np.union1d(low, np.flatnonzero(still))
        stuck += [(k, int(w)) for w in low]
    problems = []
    if frozen:
        problems.append(
            f"ensemble(s) {frozen} accept a median "
            f"{', '.join(f'{medians[k]:.1%}' for k in frozen)} of proposals (< {floor:.0%}): "
            "frozen"
        )
    if stuck:
        problems.append(
            f"{len(stuck)} walker(s) stuck (acceptance below {min_ratio:g} x their ensemble's "
            f"median{', or no move while kept' if draws is not None else ''}; "
            f"{len(idle)} never moved after burn-in)"
        )
    if problems:
        message = "; ".join(problems) + ": the ensembles are trapped in spikes or corners"
    else:
        message = (
            f"every walker moves: median acceptance "
            f"{', '.join(f'{m:.1%}' for m in medians)}, lowest {min(lowest):.1%}"
        )
    return AcceptanceCheck(
        not problems, min_ratio, floor, np.array(medians), np.array(lowest), tuple(stuck), message
    )


@dataclass(frozen=True)
class LadderComparison:
    """One statistic of the posterior chains against the ladder's beta = 1 rung.

    ``statistic`` is ``"mean ln L"`` or ``"P(name <= c)"`` for a quantile ``q`` of
    the pooled draws (then ``quantile_posterior``/``quantile_ladder`` give each
    side's own q-quantile of the parameter, for the message).
    """

    statistic: str
    posterior: float
    posterior_error: float
    ladder: float
    ladder_error: float
    z: float
    minimum_difference: float
    passed: bool
    parameter: str | None = None
    quantile: float | None = None
    quantile_posterior: float | None = None
    quantile_ladder: float | None = None


@dataclass(frozen=True)
class LadderAgreementCheck(_CheckMixin):
    """The beta = 1 rung of the thermodynamic ladder against the posterior chains.

    Attributes
    ----------
    passed : bool
    threshold : float
        Largest ``|difference| / combined error`` accepted.
    comparisons : tuple of LadderComparison
    message : str
    """

    passed: bool
    threshold: float
    comparisons: tuple[LadderComparison, ...]
    message: str
    name: str = field(default="ladder", init=False)


def _pooled(values_per_ensemble: Sequence[np.ndarray], statistic) -> tuple[float, float]:
    """Draw-weighted mean over ensembles of a per-draw statistic, and its standard error."""
    means, errors, weights = [], [], []
    for values in values_per_ensemble:
        f = statistic(values)
        means.append(float(np.mean(f)))
        errors.append(mean_standard_error(f))
        weights.append(f.size)
    w = np.array(weights, dtype=float) / np.sum(weights)
    return float(w @ np.array(means)), float(math.sqrt(np.sum((w * np.array(errors)) ** 2)))


def check_ladder_agreement(
    posterior_draws: Sequence[np.ndarray],
    posterior_log_likelihood: Sequence[np.ndarray],
    ladder_draws: np.ndarray,
    ladder_log_likelihood: np.ndarray,
    names: Sequence[str],
    *,
    n_sigma: float = LADDER_N_SIGMA,
    quantiles: Sequence[float] = (0.05, 0.5, 0.95),
    min_log_likelihood_difference: float = LADDER_MIN_LOG_LIKELIHOOD,
    min_probability_difference: float = LADDER_MIN_PROBABILITY,
) -> LadderAgreementCheck:
    """Mean ln L and parameter quantiles of the posterior chains against the beta = 1 rung.

    Both sample the same posterior, from different starts (the chains from the
    modes found, the rung from the prior through hotter rungs), so they must agree.
    Each statistic is a mean over draws -- ln L, or the indicator of a parameter
    lying below a quantile c of the pooled draws of both sides (a two-sample test
    of the distributions at that point) -- with the error of
    :func:`mean_standard_error` (batch means / autocorrelation of the
    ensemble-mean series; conservative for correlated walkers). A statistic fails
    when the two sides differ by more than ``n_sigma`` combined errors *and* by more
    than the minimum difference that could matter.

    Parameters
    ----------
    posterior_draws : sequence of numpy.ndarray, each (n_steps, nwalkers, ndim)
        Kept draws of the K posterior ensembles.
    posterior_log_likelihood : sequence of numpy.ndarray, each (n_steps, nwalkers)
    ladder_draws : numpy.ndarray, shape (n_steps, nwalkers, ndim)
        Kept draws of the ladder's beta = 1 rung.
    ladder_log_likelihood : numpy.ndarray, shape (n_steps, nwalkers)
    names : sequence of str
        Parameter names.
    n_sigma : float
    quantiles : sequence of float
        Probabilities in (0, 1) at which the distributions are compared.
    min_log_likelihood_difference : float
        In nats.
    min_probability_difference : float

    Returns
    -------
    LadderAgreementCheck
    """
    names = tuple(names)
    post = [np.asarray(d, dtype=float) for d in posterior_draws]
    post_ll = [np.asarray(v, dtype=float) for v in posterior_log_likelihood]
    ladder = np.asarray(ladder_draws, dtype=float)
    ladder_ll = np.asarray(ladder_log_likelihood, dtype=float)
    _check_ladder_inputs(post, post_ll, ladder, ladder_ll, names, quantiles)
    comparisons = [
        _ladder_comparison(
            "mean ln L", post_ll, ladder_ll, lambda v: v, min_log_likelihood_difference, n_sigma
        )
    ]
    pooled = np.concatenate([d.reshape(-1, len(names)) for d in [*post, ladder]])
    post_flat = np.concatenate([d.reshape(-1, len(names)) for d in post])
    ladder_flat = ladder.reshape(-1, len(names))
    for i, name in enumerate(names):
        for q in quantiles:
            c = float(np.quantile(pooled[:, i], q))
            comparisons.append(
                _ladder_comparison(
                    f"P({name} <= {c:.4g})",
                    [d[:, :, i] for d in post],
                    ladder[:, :, i],
                    lambda v, c=c: (v <= c).astype(float),
                    min_probability_difference,
                    n_sigma,
                    parameter=name,
                    quantile=float(q),
                    quantile_posterior=float(np.quantile(post_flat[:, i], q)),
                    quantile_ladder=float(np.quantile(ladder_flat[:, i], q)),
                )
            )
    failed = [c for c in comparisons if not c.passed]
    message = _ladder_message(comparisons, failed, n_sigma)
    return LadderAgreementCheck(not failed, n_sigma, tuple(comparisons), message)


def _check_ladder_inputs(post, post_ll, ladder, ladder_ll, names, quantiles) -> None:
    """Raise one :class:`InputError` listing every bad shape or quantile given to
    :func:`check_ladder_agreement`."""
    problems = []
    if not post or len(post) != len(post_ll):
        problems.append(
            f"{len(post)} posterior draw arrays and {len(post_ll)} ln L arrays (need >= 1 each)"
        )
    for i, (d, v) in enumerate(zip(post, post_ll, strict=False)):
        if d.ndim != 3 or d.shape[2] != len(names) or v.shape != d.shape[:2]:
            problems.append(
                f"posterior ensemble {i}: draws {d.shape} and ln L {v.shape} must be "
                f"(n, nwalkers, {len(names)}) and (n, nwalkers)"
            )
    if ladder.ndim != 3 or ladder.shape[2] != len(names) or ladder_ll.shape != ladder.shape[:2]:
        problems.append(
            f"ladder draws {ladder.shape} and ln L {ladder_ll.shape} must be "
            f"(n, nwalkers, {len(names)}) and (n, nwalkers)"
        )
    if any(not 0.0 < q < 1.0 for q in quantiles):
        problems.append(f"quantiles must lie in (0, 1), got {list(quantiles)}")
    if problems:
        raise InputError("check_ladder_agreement: " + "; ".join(problems))


def _ladder_comparison(
    label, side_post, side_ladder, statistic, minimum, n_sigma, **extra
) -> LadderComparison:
    """One statistic's pooled mean on either side, and whether they agree: within
    ``n_sigma`` combined errors or within ``minimum`` of each other."""
    p, pe = _pooled(side_post, statistic)
    lad, le = _pooled([side_ladder], statistic)
    error = math.hypot(pe, le)
    difference = abs(p - lad)
    z = difference / error if error > 0 else (0.0 if difference == 0 else math.inf)
    passed = bool(z <= n_sigma or difference <= minimum)
    return LadderComparison(label, p, pe, lad, le, z, minimum, passed, **extra)


def _ladder_message(comparisons, failed, n_sigma) -> str:
    """The sentence of :class:`LadderAgreementCheck`: the worst failure, else the largest z."""
    if not failed:
        return (
            f"the posterior chains and the ladder's beta = 1 rung agree in all "
            f"{len(comparisons)} statistics (largest {max(c.z for c in comparisons):.1f} sigma)"
        )
    worst = max(failed, key=lambda c: c.z)
    if worst.quantile is None:
        detail = (
            f"mean ln L {format_measurement(worst.posterior, worst.posterior_error)} in the "
            f"chains against {format_measurement(worst.ladder, worst.ladder_error)} on the "
            "ladder"
        )
    else:
        detail = (
            f"the {worst.quantile:.0%} quantile of {worst.parameter} is "
            f"{worst.quantile_posterior:.4g} in the chains against "
            f"{worst.quantile_ladder:.4g} on the ladder"
        )
    return (
        f"the posterior chains and the ladder's beta = 1 rung disagree in {len(failed)} "
        f"of {len(comparisons)} statistics (worst {worst.z:.1f} sigma > {n_sigma:g}: "
        f"{detail}): they sample different modes or one has not converged"
    )


@dataclass(frozen=True)
class EvidenceEstimate:
    """One estimate of ln Z (nats).

    Attributes
    ----------
    method : str
        E.g. ``"thermodynamic integration"``, ``"stepping stone"``, ``"Laplace"``.
    value : float or None
        None when the method gave no estimate (e.g. a Laplace Hessian not positive
        definite).
    error : float or None
        Standard error; None for a method with no error estimate (Laplace), which
        then counts as exact in the combined error.
    assumption : str
        What the method assumes, said in a disagreement's message.
    """

    method: str
    value: float | None
    error: float | None = None
    assumption: str = ""


LAPLACE_ASSUMPTION = (
    "Laplace assumes a single Gaussian mode at the maximum it found, so it misses the mass "
    "of other modes and of non-Gaussian tails, and has no error estimate"
)


def evidence_estimates(evidence, laplace=None) -> tuple[EvidenceEstimate, ...]:
    """The estimates of an :class:`~calib.bayes.evidence.EvidenceResult` and a Laplace result.

    Parameters
    ----------
    evidence : EvidenceResult
        Thermodynamic integration (with its stepping-stone estimate).
    laplace : LaplaceResult, optional
    """
    out = [
        EvidenceEstimate("thermodynamic integration", evidence.log_evidence, evidence.error),
        EvidenceEstimate("stepping stone", evidence.stepping_stone, evidence.stepping_stone_error),
    ]
    if laplace is not None:
        out.append(EvidenceEstimate("Laplace", laplace.log_evidence, None, LAPLACE_ASSUMPTION))
    return tuple(out)


@dataclass(frozen=True)
class EvidencePair:
    """Two ln Z estimates: their difference in nats and in combined standard errors."""

    first: str
    second: str
    difference: float
    combined_error: float
    z: float
    tolerance: float
    passed: bool


@dataclass(frozen=True)
class EvidenceCheck(_CheckMixin):
    """Pairwise agreement of evidence estimates.

    Attributes
    ----------
    passed : bool
    threshold : float
        ``n_sigma``: a pair disagrees beyond ``max(n_sigma * combined error, min_nats)``.
    min_nats : float
    pairs : tuple of EvidencePair
    unavailable : tuple of str
        Methods that gave no estimate.
    message : str
    """

    passed: bool
    threshold: float
    min_nats: float
    pairs: tuple[EvidencePair, ...]
    unavailable: tuple[str, ...]
    message: str
    name: str = field(default="evidence", init=False)


def check_evidence_agreement(
    estimates: Sequence[EvidenceEstimate],
    *,
    n_sigma: float = EVIDENCE_N_SIGMA,
    min_nats: float = EVIDENCE_MIN_NATS,
) -> EvidenceCheck:
    """Every pair of ln Z estimates, their difference against ``max(n_sigma * sigma, min_nats)``.

    ``sigma`` is the root sum of squares of the two errors, a missing error (Laplace)
    counting as zero: Laplace has no error model, so it is held to the other
    estimate's error and to ``min_nats``. Correlated estimates from the same samples
    (TI and stepping stones) make this combined error an upper bound, so the check
    errs towards silence there.

    Parameters
    ----------
    estimates : sequence of EvidenceEstimate
    n_sigma : float
    min_nats : float

    Returns
    -------
    EvidenceCheck
    """
    available = [e for e in estimates if e.value is not None and math.isfinite(e.value)]
    unavailable = tuple(e.method for e in estimates if e not in available)
    pairs = []
    for i, a in enumerate(available):
        for b in available[i + 1 :]:
            sigma = math.hypot(a.error or 0.0, b.error or 0.0)
            difference = float(a.value - b.value)
            tolerance = max(n_sigma * sigma, min_nats)
            z = abs(difference) / sigma if sigma > 0 else math.inf
            pairs.append(
                EvidencePair(
                    a.method, b.method, difference, sigma, z, tolerance,
                    abs(difference) <= tolerance,
                )
            )  # fmt: skip
    failed = [p for p in pairs if not p.passed]
    by_method = {e.method: e for e in estimates}

    def shown(method):
        e = by_method[method]
        return f"{method} {format_measurement(e.value, e.error)}"

    note = f" ({', '.join(unavailable)} gave no estimate)" if unavailable else ""
    if failed:
        worst = max(failed, key=lambda p: abs(p.difference))
        assumptions = {by_method[m].assumption for p in failed for m in (p.first, p.second)} - {""}
        message = (
            f"ln Z estimates disagree: {shown(worst.first)} and {shown(worst.second)} differ "
            f"by {abs(worst.difference):.3g} nats (> {worst.tolerance:.3g} = max({n_sigma:g} "
            f"sigma, {min_nats:g} nat))"
            + (f"; {'; '.join(sorted(assumptions))}" if assumptions else "")
            + note
        )
    elif len(available) < 2:
        message = f"fewer than two ln Z estimates to compare{note}"
    else:
        message = (
            f"all {len(available)} ln Z estimates agree within max({n_sigma:g} sigma, "
            f"{min_nats:g} nat){note}"
        )
    return EvidenceCheck(not failed, n_sigma, min_nats, tuple(pairs), unavailable, message)


def _reach_nats(ndim: int) -> float:
    """How far below its maximum a sampled posterior's best draw can lie, in nats."""
    return 0.5 * float(stats.chi2.ppf(1.0 - _REACH_PROBABILITY, ndim))


@dataclass(frozen=True)
class BestFitOutside:
    """One parameter whose best fit lies outside its credible interval, and why."""

    parameter: str
    best_fit: float
    low: float
    high: float
    cause: str


@dataclass(frozen=True)
class BestFitCheck(_CheckMixin):
    """The best point found anywhere against the posterior's credible intervals.

    Attributes
    ----------
    passed : bool
    threshold : float
        Credible level of the equal-tailed intervals.
    best_log_density : float
    chains_best_log_density : float
        Highest log-density among the posterior draws.
    reach : float
        Nats below ``best_log_density`` within which a sampler that explored the
        best point's mode must have come.
    outside : tuple of BestFitOutside
    message : str
    """

    passed: bool
    threshold: float
    best_log_density: float
    chains_best_log_density: float
    reach: float
    outside: tuple[BestFitOutside, ...]
    message: str
    name: str = field(default="best_fit", init=False)


def check_best_fit(
    best_fit,
    best_log_density: float,
    samples,
    sample_log_density,
    names: Sequence[str],
    *,
    level: float = BEST_FIT_LEVEL,
    box: UnitBox | None = None,
) -> BestFitCheck:
    """Whether the best point lies inside every equal-tailed credible interval; if not, why.

    The cause named for a parameter outside its interval is, in this order:

    - a mode missed by the sampler, when the best point's log-density exceeds
      every draw's by more than ``0.5 chi2_d^-1(0.999)`` nats (a sampler in that
      mode comes closer with probability > 0.999);
    - a boundary/prior effect, when the best point lies within 1 % of the box of
      a bound of the prior's support (the posterior is cut there, and an
      equal-tailed interval excludes the bound);
    - multimodality or a narrow spike otherwise: the chains reach as high, but the
      best point holds too little mass to be inside the interval.

    Parameters
    ----------
    best_fit : array_like, shape (ndim,)
        Best point found anywhere (mode search, estimators, draws).
    best_log_density : float
        Its log-density, on the same scale as ``sample_log_density``.
    samples : array_like, shape (n, ndim)
        Posterior draws.
    sample_log_density : array_like, shape (n,)
    names : sequence of str
    level : float
        Credible level.
    box : UnitBox, optional
        For the boundary diagnosis.

    Returns
    -------
    BestFitCheck
    """
    names = tuple(names)
    best_fit = np.asarray(best_fit, dtype=float)
    samples = np.asarray(samples, dtype=float)
    density = np.asarray(sample_log_density, dtype=float)
    if samples.ndim != 2 or samples.shape[1] != len(names) or best_fit.shape != (len(names),):
        raise InputError(
            f"check_best_fit: best_fit {best_fit.shape} and samples {samples.shape} must be "
            f"({len(names)},) and (n, {len(names)})"
        )
    if density.shape != (len(samples),):
        raise InputError(
            f"check_best_fit: sample_log_density has shape {density.shape}, "
            f"({len(samples)},) expected"
        )
    tail = 0.5 * (1.0 - level)
    intervals = np.quantile(samples, [tail, 1.0 - tail], axis=0).T
    chains_best = float(np.max(density))
    reach = _reach_nats(len(names))
    missed = float(best_log_density) > chains_best + reach
    near_bound = box.near_support_bound(best_fit) if box is not None else np.zeros(len(names), bool)
    outside = []
    for i, name in enumerate(names):
        low, high = intervals[i]
        if low <= best_fit[i] <= high:
            continue
        if missed:
            cause = (
                f"a mode missed by the sampler: ln p at the best point is "
                f"{best_log_density:.4g}, the chains' best {chains_best:.4g} "
                f"(more than {reach:.3g} nats lower)"
            )
        elif near_bound[i]:
            cause = (
                f"a boundary/prior effect: the best {name} lies at a bound of its prior, "
                "where the posterior is cut"
            )
        else:
            cause = (
                "multimodality or a narrow spike: the chains reach as high a density "
                "elsewhere, so the best point holds little of the mass"
            )
        outside.append(BestFitOutside(name, float(best_fit[i]), float(low), float(high), cause))
    if outside:
        first = outside[0]
        message = (
            f"best fit outside the {level:.0%} credible interval for "
            f"{', '.join(o.parameter for o in outside)} ({first.parameter} = {first.best_fit:.4g} "
            f"not in [{first.low:.4g}, {first.high:.4g}]); probable cause: {first.cause}"
        )
    else:
        message = f"the best fit lies inside every {level:.0%} credible interval"
    return BestFitCheck(
        not outside, level, float(best_log_density), chains_best, reach, tuple(outside), message
    )


@dataclass(frozen=True)
class ModesVisitedCheck(_CheckMixin):
    """The chains against the modes of the global search.

    Attributes
    ----------
    passed : bool
    threshold : float
        ``min_visit_ratio``: a mode holding ``w`` of the Laplace mass must hold at
        least ``min_visit_ratio * w`` of the draws.
    reach : float
        Nats below the best mode the chains' best draw must come.
    best_mode_log_density, chains_best_log_density : float
    predicted_fractions : numpy.ndarray or None
        Laplace mass share of each mode (None when a mode has no Laplace mass).
    observed_fractions : numpy.ndarray
        Share of the draws closest to each mode.
    message : str
    """

    passed: bool
    threshold: float
    reach: float
    best_mode_log_density: float
    chains_best_log_density: float
    predicted_fractions: np.ndarray | None
    observed_fractions: np.ndarray
    message: str
    name: str = field(default="modes", init=False)

    def __post_init__(self):
        if self.predicted_fractions is not None:
            object.__setattr__(self, "predicted_fractions", _frozen(self.predicted_fractions))
        object.__setattr__(self, "observed_fractions", _frozen(self.observed_fractions))


def _assign_to_modes(search: ModeSearchResult, samples: np.ndarray) -> np.ndarray:
    """Index of the mode each draw belongs to: Gaussian classifier, else nearest in the box."""
    u = search.box.to_unit(samples)
    centres = np.array([m.unit_location for m in search.modes])
    fractions = search.mass_fractions()
    covariances = [m.unit_covariance for m in search.modes]
    if fractions is not None and all(c is not None for c in covariances):
        scores = []
        for m, w, cov in zip(search.modes, fractions, covariances, strict=True):
            d = u - m.unit_location
            solved = np.linalg.solve(cov, d.T).T
            _, log_det = np.linalg.slogdet(cov)
            with np.errstate(divide="ignore"):
                scores.append(np.log(w) - 0.5 * np.sum(d * solved, axis=1) - 0.5 * log_det)
        return np.argmax(np.array(scores), axis=0)
    distances = np.linalg.norm(u[:, None, :] - centres[None], axis=2)
    return np.argmin(distances, axis=1)


def check_modes_visited(
    search: ModeSearchResult,
    samples,
    sample_log_density,
    *,
    min_mass: float = MODE_MIN_MASS,
    min_visit_ratio: float = MODE_MIN_VISIT_RATIO,
) -> ModesVisitedCheck:
    """Whether the chains reached the highest mode found and visit every mode holding mass.

    Fails when (a) the chains' best draw lies more than ``0.5 chi2_d^-1(0.999)``
    nats below the best mode of the search (a sampler that explored that mode comes
    closer with probability > 0.999), or (b) a mode holding at least ``min_mass``
    of the Laplace mass has fewer than ``min_visit_ratio`` times that share of the
    draws (each draw is assigned to the mode whose Laplace Gaussian explains it
    best). ``search`` must be over the same log-density as ``sample_log_density``
    (the posterior: ln prior + ln L).

    Parameters
    ----------
    search : ModeSearchResult
    samples : array_like, shape (n, ndim)
    sample_log_density : array_like, shape (n,)
    min_mass : float
    min_visit_ratio : float

    Returns
    -------
    ModesVisitedCheck
    """
    samples = np.asarray(samples, dtype=float)
    density = np.asarray(sample_log_density, dtype=float)
    if samples.ndim != 2 or samples.shape[1] != len(search.names):
        raise InputError(
            f"check_modes_visited: samples has shape {samples.shape}, "
            f"(n, {len(search.names)}) expected"
        )
    reach = _reach_nats(len(search.names))
    best = search.best
    chains_best = float(np.max(density))
    owner = _assign_to_modes(search, samples)
    observed = np.bincount(owner, minlength=len(search.modes)) / len(samples)
    predicted = search.mass_fractions()
    problems = []
    if best.log_density > chains_best + reach:
        problems.append(
            f"the chains never came within {reach:.3g} nats of the highest mode found "
            f"(ln p {best.log_density:.4g} at "
            f"{', '.join(f'{n}={v:.4g}' for n, v in zip(search.names, best.location, strict=True))}"
            f"; the chains' best {chains_best:.4g})"
        )
    if predicted is not None:
        for i, (w, seen) in enumerate(zip(predicted, observed, strict=True)):
            if w >= min_mass and seen < min_visit_ratio * w:
                location = search.modes[i].location
                where = ", ".join(
                    f"{n}={v:.4g}" for n, v in zip(search.names, location, strict=True)
                )
                problems.append(
                    f"the mode at {where} holds {w:.0%} of the mass by Laplace but "
                    f"{seen:.1%} of the draws"
                )
    if problems:
        message = "; ".join(problems) + ": the sampler missed a mode"
    else:
        message = (
            f"the chains reach the highest of {len(search.modes)} mode(s) found "
            "and visit every mode that holds mass"
        )
    return ModesVisitedCheck(
        not problems, min_visit_ratio, reach, float(best.log_density), chains_best,
        predicted, observed, message,
    )  # fmt: skip


@dataclass(frozen=True)
class SamplerCheck(_CheckMixin):
    """The samplers' own stopping rule (chain length in autocorrelation times).

    Attributes
    ----------
    passed : bool
    threshold : float
        Least ``chain_over_tau`` of the runs (informative; the rule is the sampler's).
    chain_over_tau : numpy.ndarray, shape (n_runs,)
    messages : tuple of str
        Each run's own message.
    message : str
    """

    passed: bool
    threshold: float
    chain_over_tau: np.ndarray
    messages: tuple[str, ...]
    message: str
    name: str = field(default="sampler", init=False)

    def __post_init__(self):
        object.__setattr__(self, "chain_over_tau", _frozen(self.chain_over_tau))


def check_sampler(runs: Sequence[ChainResult], labels: Sequence[str] | None = None) -> SamplerCheck:
    """Whether every run met its own autocorrelation criterion before its step cap."""
    labels = list(labels) if labels is not None else [f"run {i}" for i in range(len(runs))]
    failed = [(label, r) for label, r in zip(labels, runs, strict=True) if not r.converged]
    if failed:
        message = "; ".join(f"{label}: {r.message}" for label, r in failed)
    else:
        message = f"all {len(runs)} runs met the autocorrelation-time criterion"
    return SamplerCheck(
        not failed,
        float(min((r.chain_over_tau for r in runs), default=math.nan)),
        np.array([r.chain_over_tau for r in runs]),
        tuple(r.message for r in runs),
        message,
    )


@dataclass(frozen=True)
class ConvergenceReport:
    """Every check that was run; "converged" only when all of them passed.

    Attributes
    ----------
    checks : tuple
        The check results (each with ``name``, ``passed``, ``message``).
    converged : bool
    failed : tuple of str
        Names of the checks that failed.
    message : str
        "converged: ..." or "NOT converged: " and every failure's message.
    """

    checks: tuple
    converged: bool
    failed: tuple[str, ...]
    message: str

    @classmethod
    def from_checks(cls, checks: Sequence) -> ConvergenceReport:
        checks = tuple(checks)
        failed = tuple(c.name for c in checks if not c.passed)
        if not checks:
            message = "NOT converged: no check was run"
        elif failed:
            message = "NOT converged: " + " | ".join(
                f"{c.name}: {c.message}" for c in checks if not c.passed
            )
        else:
            names = ", ".join(c.name for c in checks)
            message = f"converged: all {len(checks)} checks passed ({names})"
        return cls(checks, bool(checks) and not failed, failed, message)

    def __getitem__(self, name: str):
        """The check called ``name``."""
        for check in self.checks:
            if check.name == name:
                return check
        raise KeyError(f"no check {name!r}; there are {[c.name for c in self.checks]}")

    def to_dict(self) -> dict:
        """Plain JSON for summary.json."""
        return {
            "converged": self.converged,
            "failed": list(self.failed),
            "message": self.message,
            "checks": {c.name: c.to_dict() for c in self.checks},
        }


def assess_convergence(
    ensembles: Sequence[ChainResult],
    *,
    ladder_posterior: ChainResult | None = None,
    evidence: Sequence[EvidenceEstimate] = (),
    modes: ModeSearchResult | None = None,
    best_fit=None,
    best_fit_log_density: float | None = None,
    rhat_threshold: float = RHAT_THRESHOLD,
    min_ess: float = MIN_ESS,
) -> ConvergenceReport:
    """Run every check the inputs allow on K posterior runs and return one report.

    Parameters
    ----------
    ensembles : sequence of ChainResult
        K >= 2 independent :func:`~calib.bayes.sampler.sample_posterior` runs at
        beta = 1 (fewer fails the R-hat check).
    ladder_posterior : ChainResult, optional
        The beta = 1 rung of the ladder (``EvidenceResult.posterior``).
    evidence : sequence of EvidenceEstimate
        See :func:`evidence_estimates`.
    modes : ModeSearchResult, optional
        The global search over ln prior + ln L.
    best_fit : array_like, shape (ndim,), optional
        Best point found anywhere, with ``best_fit_log_density`` its ln prior + ln L.
    rhat_threshold, min_ess : float

    Returns
    -------
    ConvergenceReport
    """
    if not ensembles:
        raise InputError("assess_convergence: no posterior runs given")
    names = tuple(ensembles[0].names)
    if any(tuple(r.names) != names for r in ensembles):
        raise InputError("assess_convergence: the runs have different parameters")
    draws = [ensemble_draws(r) for r in ensembles]
    log_like = [_ensemble_log_likelihood(r) for r in ensembles]
    with_ll = [
        np.concatenate([d, v[:, :, None]], axis=2) for d, v in zip(draws, log_like, strict=True)
    ]
    quantities = (*names, "ln L")
    checks: list = [
        check_sampler(ensembles, [f"ensemble {i}" for i in range(len(ensembles))]),
        check_rhat(with_ll, quantities, threshold=rhat_threshold),
        check_effective_sample_size(with_ll, quantities, threshold=min_ess),
        check_walker_acceptance([r.acceptance_fraction_per_walker for r in ensembles], draws),
    ]
    if ladder_posterior is not None:
        checks.append(
            check_ladder_agreement(
                draws,
                log_like,
                ensemble_draws(ladder_posterior),
                _ensemble_log_likelihood(ladder_posterior),
                names,
            )
        )
    if evidence:
        checks.append(check_evidence_agreement(evidence))
    samples = np.concatenate([np.asarray(r.samples) for r in ensembles])
    density = np.concatenate(
        [np.asarray(r.log_likelihood) + np.asarray(r.log_prior) for r in ensembles]
    )
    if modes is not None:
        checks.append(check_modes_visited(modes, samples, density))
    if best_fit is not None:
        if best_fit_log_density is None:
            raise InputError("assess_convergence: best_fit needs best_fit_log_density")
        checks.append(
            check_best_fit(
                best_fit, best_fit_log_density, samples, density, names,
                box=modes.box if modes is not None else None,
            )
        )  # fmt: skip
    return ConvergenceReport.from_checks(checks)
