"""Bayesian evidence ln Z = ln integral prior(x) L(x) dx from log-densities only.

:func:`thermodynamic_integration` is the estimate calib reports. It samples the
power posteriors p_beta ~ prior * L**beta on the fixed ladder
beta_i = (i / (K - 1))**exponent and integrates

    ln Z = integral_0^1 E_beta[ln L] d beta                 (Lartillot & Philippe 2006)

The stepping-stone estimate (Xie et al. 2011) from the same samples is given
beside it. :func:`laplace_evidence` and :func:`bic_evidence` are cheap
approximations, to be shown beside thermodynamic integration, never instead.

Quadrature. With t = beta**(1/exponent) the rungs are equally spaced in t and
ln Z = integral_0^1 f(t) dt, f(t) = p t**(p-1) E_{t**p}[ln L]. The integrand is
steep near beta = 0 in beta but smooth in t. calib uses the trapezoid rule in t
with the Euler-Maclaurin end correction -h**2/12 (f'(1) - f'(0)), where
f' = p**2 t**(2p-2) Var_beta[ln L] + p (p-1) t**(p-2) E_beta[ln L] follows from
d E_beta[ln L] / d beta = Var_beta[ln L] (Friel, Hurn & Wyse 2014 use the same
identity for a corrected trapezoid rule in beta). On a Gaussian test with 3
parameters and a prior 1000 times wider than the posterior (per parameter,
in standard deviations) the plain trapezoid rule in beta with K = 20 is off by
-2.8 nats, this rule by -0.004. The plain trapezoid value in beta is also
returned (``log_evidence_trapezoid``).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy import optimize, special

from calib.bayes.ladder import sample_ladder
from calib.bayes.sampler import ChainResult, prior_draws_result, sample_posterior
from calib.errors import InputError
from calib.presentation import format_measurement, format_number
from calib.priors import JointPrior

__all__ = [
    "EvidenceResult",
    "LaplaceResult",
    "bic_evidence",
    "laplace_evidence",
    "temperature_ladder",
    "thermodynamic_integration",
]


#: the ladder stops refining a rung once its share of the Monte Carlo error of ln Z is
#: below MC_SHARE_OF_QUADRATURE x the discretisation error / sqrt(K - 1) (or
#: calib.bayes.ladder.EVIDENCE_RUNG_ERROR, if larger): the Monte Carlo error of all K - 1
#: rungs together is then nominally at most a third of the discretisation error, and the
#: reported error (their hypot) at most ~5 % above the discretisation error alone, which
#: more sampling cannot reduce (nominally: the shares are estimated per rung at the check,
#: the reported Monte Carlo error is the larger of the per-rung and the batch-means
#: estimates after burn-in). Measured on model I and the joint hexadecane tables (V_c(k)
#: and stop-start), where the discretisation error is 0.8 nats, the ladder took 6100 steps
#: for ln Z = -6706.14 +- 0.86 (Monte Carlo 0.065); with this budget 2800 steps for
#: -6706.10 +- 0.81 (Monte Carlo 0.10; nested sampling -6706.34 +- 0.25)
MC_SHARE_OF_QUADRATURE = 1.0 / 3.0


def _frozen(array) -> np.ndarray:
    array = np.array(array, dtype=float)
    array.setflags(write=False)
    return array


@dataclass(frozen=True)
class EvidenceResult:
    """Thermodynamic-integration evidence with its ladder and every rung's run.

    All log values are natural logs (nats). Arrays are read-only.

    Attributes
    ----------
    log_evidence : float
        ln Z by thermodynamic integration (end-corrected trapezoid rule in t).
    error : float
        ``sqrt(mc_error**2 + discretisation_error**2)``.
    mc_error : float
        Monte Carlo standard error, from each rung's variance of ln L and its
        effective sample size, through the quadrature weights.
    discretisation_error : float
        ``|ln Z - ln Z from every other rung|`` (rungs K-1, K-3, ... and 0).
    log_evidence_trapezoid : float
        Plain trapezoid rule in beta on the same rungs, for comparison.
    log_prior_mass_finite : float
        ln of the prior mass where L > 0, from the prior draws (0 when ln L is
        finite everywhere); included in ``log_evidence``.
    stepping_stone : float
        ln Z by stepping stones from the same samples.
    stepping_stone_error : float
        Its Monte Carlo standard error.
    betas : numpy.ndarray, shape (K,)
        The ladder.
    mean_log_likelihood, mean_log_likelihood_error : numpy.ndarray, shape (K,)
        E_beta[ln L] on each rung and its standard error.
    var_log_likelihood : numpy.ndarray, shape (K,)
        Var_beta[ln L] on each rung (= d E_beta[ln L] / d beta).
    effective_sample_size : numpy.ndarray, shape (K,)
    rungs : tuple of ChainResult
        Every rung's run; ``rungs[-1]`` is the posterior (beta = 1).
    converged : bool
        True only if every rung converged.
    failed_rungs : tuple of int
        Indices of rungs that did not converge.
    message : str
    seconds : float
        Wall time.
    """

    log_evidence: float
    error: float
    mc_error: float
    discretisation_error: float
    log_evidence_trapezoid: float
    log_prior_mass_finite: float
    stepping_stone: float
    stepping_stone_error: float
    betas: np.ndarray
    mean_log_likelihood: np.ndarray
    mean_log_likelihood_error: np.ndarray
    var_log_likelihood: np.ndarray
    effective_sample_size: np.ndarray
    rungs: tuple[ChainResult, ...]
    converged: bool
    failed_rungs: tuple[int, ...]
    message: str
    seconds: float = 0.0

    def __post_init__(self):
        for name in (
            "betas",
            "mean_log_likelihood",
            "mean_log_likelihood_error",
            "var_log_likelihood",
            "effective_sample_size",
        ):
            object.__setattr__(self, name, _frozen(getattr(self, name)))

    @property
    def posterior(self) -> ChainResult:
        """The beta = 1 rung: samples of the posterior itself."""
        return self.rungs[-1]


def temperature_ladder(n_temperatures: int = 20, exponent: float = 5.0) -> np.ndarray:
    """``beta_i = (i / (K - 1))**exponent`` for i = 0 .. K-1.

    Parameters
    ----------
    n_temperatures : int
        K, at least 3.
    exponent : float
        1, or at least 2 (the end correction needs f'(0) finite).
    """
    problems = []
    if (
        isinstance(n_temperatures, bool)
        or not isinstance(n_temperatures, int)
        or n_temperatures < 3
    ):
        problems.append(f"n_temperatures must be an integer >= 3, got {n_temperatures!r}")
    if not (exponent == 1 or exponent >= 2):
        problems.append(f"exponent must be 1 or >= 2, got {exponent!r}")
    if problems:
        raise InputError("temperature ladder: " + "; ".join(problems))
    return (np.arange(n_temperatures) / (n_temperatures - 1)) ** float(exponent)


def _hermite_weights(t: np.ndarray, p: float) -> tuple[np.ndarray, np.ndarray]:
    """Weights (a, b) with integral ~ sum a_i E_i + b_i V_i on nodes t (any spacing).

    Piecewise cubic Hermite rule for f(t) = p t**(p-1) E(t**p): on each interval
    h (f_l + f_r)/2 - h**2/12 (f'_r - f'_l).
    """
    dfdE = p * t ** (p - 1)
    dfprime_dE = p * (p - 1) * np.where(t > 0, t ** (p - 2), 1.0 if p == 2 else 0.0)
    dfprime_dV = p * p * t ** (2 * p - 2)
    a = np.zeros_like(t)
    b = np.zeros_like(t)
    for i, h in enumerate(np.diff(t)):
        for j, sign in ((i, 1.0), (i + 1, -1.0)):
            a[j] += 0.5 * h * dfdE[j] + sign * h * h / 12.0 * dfprime_dE[j]
            b[j] += sign * h * h / 12.0 * dfprime_dV[j]
    return a, b


def _moments(log_like: np.ndarray, ess: float):
    """Mean, variance and the sampling (co)variances of both, using ess samples."""
    mean = float(np.mean(log_like))
    d = log_like - mean
    var = float(np.mean(d**2))
    m3, m4 = float(np.mean(d**3)), float(np.mean(d**4))
    return mean, var, var / ess, max(m4 - var * var, 0.0) / ess, m3 / ess


def _batch_means_variance(rungs, t: np.ndarray, p: float, n_batches: int) -> float:
    """Variance of the TI integral from ``n_batches`` contiguous time blocks of all rungs."""
    a, b = _hermite_weights(t, p)
    values = []
    for k in range(n_batches):
        means, variances = [], []
        for r in rungs:
            ll = np.asarray(r.log_likelihood)
            ll = ll[np.isfinite(ll)]
            block = np.array_split(ll, n_batches)[k]
            if block.size < 2:
                return 0.0
            means.append(float(np.mean(block)))
            variances.append(float(np.var(block)))
        values.append(float(a @ np.array(means) + b @ np.array(variances)))
    return float(np.var(values, ddof=1) / n_batches)


def thermodynamic_integration(
    log_likelihood: Callable,
    prior: JointPrior,
    x0,
    *,
    rng: np.random.Generator,
    n_temperatures: int = 20,
    exponent: float = 5.0,
    nwalkers: int = 32,
    prior_sampling: str = "exact",
    n_prior_samples: int = 4096,
    max_steps: int = 20_000,
    min_steps: int = 500,
    check_every: int = 100,
    n_tau: float = 50.0,
    tau_rtol: float = 0.01,
    backend_path=None,
    backend_group: str = "evidence",
    resume: bool = False,
    progress=None,
    progress_label: str = "evidence",
    pool=None,
    vectorize: bool = False,
    method: str = "ladder",
    swap_every: int = 1,
) -> EvidenceResult:
    """ln Z by thermodynamic integration over power posteriors, with stepping stones beside it.

    Rung 0 (beta = 0) is the prior: with ``prior_sampling="exact"``,
    ``n_prior_samples`` independent prior draws.

    With ``method="ladder"`` (the default) all other rungs are sampled together
    by :func:`calib.bayes.ladder.sample_ladder`: one vectorised stretch move
    for every rung's ensemble, each started from the prior, run until every
    rung has converged. Per step it costs about one emcee step, so the whole
    ladder costs about as much as one posterior run instead of K - 1 of them.

    With ``method="sequential"`` each rung is its own emcee run
    (:func:`sample_posterior`); ``nwalkers`` prior draws start rung 1 and every
    later rung starts from the previous rung's final walkers (a warm start).
    With ``prior_sampling="mcmc"`` (sequential only) rung 0 is also an MCMC
    run, started around ``x0``.

    If ln L is -inf on part of the prior, E_beta[ln L] is taken over the rest and
    ln of the prior mass with L > 0 (from the draws) is added.

    Parameters
    ----------
    log_likelihood, prior, pool, vectorize
        As in :func:`~calib.bayes.sampler.sample_posterior`.
    x0 : array_like, shape (ndim,)
        Start of an MCMC rung 0 (only used with ``prior_sampling="mcmc"``, but
        checked to lie in the support either way).
    rng : numpy.random.Generator
        Each rung gets its own child generator (``rng.spawn``), so a resumed run
        reproduces the uninterrupted one.
    n_temperatures, exponent : int, float
        The ladder, see :func:`temperature_ladder`.
    nwalkers, max_steps, min_steps, check_every, n_tau, tau_rtol
        Per rung, as in :func:`~calib.bayes.sampler.sample_posterior`.
    prior_sampling : {"exact", "mcmc"}
    n_prior_samples : int
        Number of prior draws for the exact rung 0.
    backend_path : str or path, optional
        HDF5 file; sequential rung i goes to group
        ``f"{backend_group}/rung_{i:02d}"``, the ladder to
        ``f"{backend_group}/ladder"``.
    resume : bool
        Continue the rungs (or the ladder) stored in ``backend_path``.
    progress : callable, optional
        ``progress(label, steps_done, steps_total)``: per rung (sequential) or for the
        whole ladder, labelled from ``progress_label``.
    method : {"ladder", "sequential"}
        All rungs at once (vectorised, the default) or one emcee run per rung.
    swap_every : int
        Ladder only: steps between exchanges of walkers between neighbouring
        rungs (parallel tempering), 0 for none. Needed for robustness: on the
        two-parameter decay test every rung started from the prior, and without
        exchanges walkers stuck far out biased ln Z by -400 nats; with them the
        error is within the reported one. Exchanges decorrelate a walker's slot
        but not the rung's ensemble, so autocorrelation times are then the
        larger of the per-walker and the ensemble-mean estimates.

    Returns
    -------
    EvidenceResult
    """
    started = time.perf_counter()
    betas = temperature_ladder(n_temperatures, exponent)
    _check_settings(prior, x0, prior_sampling, method)
    settings = dict(
        nwalkers=nwalkers,
        max_steps=max_steps,
        min_steps=min_steps,
        check_every=check_every,
        n_tau=n_tau,
        tau_rtol=tau_rtol,
        resume=resume,
        pool=pool,
        vectorize=vectorize,
    )
    if method == "ladder":
        ladder = sample_ladder(
            log_likelihood,
            prior,
            betas,
            rng=rng,
            n_prior_samples=n_prior_samples,
            swap_every=swap_every,
            backend_path=backend_path,
            backend_group=backend_group,
            progress=progress,
            progress_label=progress_label,
            error_budget=_ErrorBudget(betas, float(exponent)),
            **settings,
        )
        rungs = list(ladder.rungs)
        log_like_prior_all = ladder.log_likelihood_prior_draws
    else:
        rungs, log_like_prior_all = _sequential_rungs(
            log_likelihood, prior, np.asarray(x0, dtype=float), betas, rng, prior_sampling,
            n_prior_samples, backend_path, backend_group, progress, progress_label, settings,
        )  # fmt: skip
    return _result(rungs, betas, float(exponent), log_like_prior_all, started)


def _result(rungs, betas, exponent: float, log_like_prior_all, started: float) -> EvidenceResult:
    """ln Z by the quadrature and by stepping stones from the sampled rungs, with errors."""
    quadrature = _Quadrature.of(rungs, betas, exponent, log_like_prior_all)
    ss, ss_var = _stepping_stone(rungs, betas, quadrature.effective_sample_size, log_like_prior_all)
    failed = tuple(i for i, r in enumerate(rungs) if not r.converged)
    error = math.hypot(quadrature.mc_error, quadrature.discretisation_error)
    return EvidenceResult(
        log_evidence=quadrature.log_evidence,
        error=error,
        mc_error=quadrature.mc_error,
        discretisation_error=quadrature.discretisation_error,
        log_evidence_trapezoid=quadrature.trapezoid,
        log_prior_mass_finite=quadrature.log_mass,
        stepping_stone=ss,
        stepping_stone_error=math.sqrt(ss_var),
        betas=betas,
        mean_log_likelihood=quadrature.mean,
        mean_log_likelihood_error=np.sqrt(quadrature.var_mean),
        var_log_likelihood=quadrature.var,
        effective_sample_size=quadrature.effective_sample_size,
        rungs=tuple(rungs),
        converged=not failed,
        failed_rungs=failed,
        message=_message(rungs, betas, failed, quadrature, ss, ss_var),
        seconds=time.perf_counter() - started,
    )


def _check_settings(prior: JointPrior, x0, prior_sampling: str, method: str) -> None:
    """Raise :class:`~calib.errors.InputError` for a bad start, rung-0 sampling or method."""
    if prior_sampling not in ("exact", "mcmc"):
        raise InputError(f"prior_sampling must be 'exact' or 'mcmc', got {prior_sampling!r}")
    x0 = np.asarray(x0, dtype=float)
    if x0.shape != (prior.ndim,) or not bool(prior.contains(x0)):
        raise InputError(
            f"x0={x0.tolist()} must have shape ({prior.ndim},) and lie in the prior support"
        )
    if method not in ("ladder", "sequential"):
        raise InputError(f"method must be 'ladder' or 'sequential', got {method!r}")
    if method == "ladder" and prior_sampling != "exact":
        raise InputError(
            f"prior_sampling={prior_sampling!r} needs method='sequential'; "
            "the ladder always draws rung 0 exactly"
        )


def _sequential_rungs(
    log_likelihood, prior, x0, betas, rng, prior_sampling, n_prior_samples, backend_path,
    backend_group, progress, progress_label, settings,
) -> tuple[list[ChainResult], np.ndarray | None]:  # fmt: skip
    """One emcee run per rung, each warm-started from the previous rung's final walkers.

    Returns
    -------
    rungs : list of ChainResult
        One per beta.
    log_like_prior_all : numpy.ndarray or None
        ln L of every exact prior draw of rung 0 (``-inf`` where L = 0); None
        when rung 0 is an MCMC run.
    """
    children = rng.spawn(len(betas))
    rungs: list[ChainResult] = []
    log_like_prior_all = None
    start = x0
    for i, beta in enumerate(betas):
        if i == 0 and prior_sampling == "exact":
            rung, log_like_prior_all = prior_draws_result(
                log_likelihood,
                prior,
                rng=children[0],
                n_samples=n_prior_samples,
                nwalkers=settings["nwalkers"],
                pool=settings["pool"],
                vectorize=settings["vectorize"],
            )
        else:
            rung = sample_posterior(
                log_likelihood,
                prior,
                start,
                rng=children[i],
                temperature_beta=float(beta),
                backend_path=backend_path,
                backend_group=f"{backend_group}/rung_{i:02d}",
                progress=progress,
                progress_label=f"{progress_label}: rung {i + 1}/{len(betas)} beta={beta:.3g}",
                **settings,
            )
        rungs.append(rung)
        start = rung.final_walkers
    return rungs, log_like_prior_all


@dataclass(frozen=True)
class _Quadrature:
    """ln Z from the rungs' moments of ln L by the end-corrected trapezoid rule in t, with errors.

    Attributes
    ----------
    log_evidence, mc_error, discretisation_error, trapezoid, log_mass : float
        As ``log_evidence``, ``mc_error``, ``discretisation_error``,
        ``log_evidence_trapezoid`` and ``log_prior_mass_finite`` of
        :class:`EvidenceResult`, in nats.
    mean, var, var_mean, effective_sample_size : numpy.ndarray, shape (K,)
        Per rung: E_beta[ln L], Var_beta[ln L], the sampling variance of the
        mean, and the effective sample size.
    """

    log_evidence: float
    mc_error: float
    discretisation_error: float
    trapezoid: float
    log_mass: float
    mean: np.ndarray
    var: np.ndarray
    var_mean: np.ndarray
    effective_sample_size: np.ndarray

    @classmethod
    def of(cls, rungs, betas, p: float, log_like_prior_all) -> _Quadrature:
        """Integrate the rungs on the ladder ``betas = t**p``; see the module docstring."""
        # E, Var of ln L per rung with their sampling (co)variances
        stats = np.array([_moments(r.log_likelihood, r.effective_sample_size) for r in rungs])
        mean, var, var_mean, var_var, cov_mean_var = stats.T
        ess = np.array([r.effective_sample_size for r in rungs])
        log_mass, var_log_mass = _log_prior_mass(log_like_prior_all)
        t = np.arange(len(betas)) / (len(betas) - 1)

        def integrate(nodes):
            a, b = _hermite_weights(t[nodes], p)
            value = _hermite_integral(mean, var, t, p, nodes)
            variance = float(
                np.sum(
                    a * a * var_mean[nodes]
                    + b * b * var_var[nodes]
                    + 2 * a * b * cov_mean_var[nodes]
                )
            )
            return value, variance

        full_nodes = np.arange(len(betas))
        integral, integral_var = integrate(full_nodes)
        sub_integral, _ = integrate(_sub_nodes(len(betas)))
        # Batch means over time: the per-rung errors above miss the correlation that walker
        # swaps create between neighbouring rungs (measured: the spread over seeds was 1.8x
        # the per-rung estimate). Integrating contiguous time blocks of every rung at once
        # keeps those correlations; the larger of the two estimates is reported.
        batch_var = _batch_means_variance(rungs, t, p, n_batches=10)
        return cls(
            log_evidence=log_mass + integral,
            mc_error=math.sqrt(max(integral_var, batch_var) + var_log_mass),
            discretisation_error=abs(integral - sub_integral),
            trapezoid=log_mass + float(np.sum(np.diff(betas) * (mean[1:] + mean[:-1]) / 2.0)),
            log_mass=log_mass,
            mean=mean,
            var=var,
            var_mean=var_mean,
            effective_sample_size=ess,
        )


def _sub_nodes(n_rungs: int) -> np.ndarray:
    """Every other rung, the last and rung 0 kept: the coarser ladder of the
    discretisation error."""
    return np.unique(np.concatenate([[0], np.arange(n_rungs - 1, -1, -2)]))


@dataclass(frozen=True)
class _ErrorBudget:
    """Each rung's allowed share of the Monte Carlo error of ln Z, from the current
    discretisation error (:data:`MC_SHARE_OF_QUADRATURE`), for
    :func:`~calib.bayes.ladder.sample_ladder`."""

    betas: np.ndarray
    exponent: float

    def __call__(self, mean: np.ndarray, var: np.ndarray) -> float:
        n = len(self.betas)
        t = np.arange(n) / (n - 1)
        full = _hermite_integral(mean, var, t, self.exponent, np.arange(n))
        coarse = _hermite_integral(mean, var, t, self.exponent, _sub_nodes(n))
        return MC_SHARE_OF_QUADRATURE * abs(full - coarse) / math.sqrt(n - 1)


def _hermite_integral(mean, var, t, p: float, nodes) -> float:
    """The Hermite rule's integral over the rungs ``nodes`` (see :func:`_hermite_weights`)."""
    a, b = _hermite_weights(t[nodes], p)
    return float(a @ mean[nodes] + b @ var[nodes])


def _log_prior_mass(log_like_prior_all) -> tuple[float, float]:
    """ln of the prior mass where L > 0, from the prior draws, and its variance (0, 0 without)."""
    if log_like_prior_all is None:
        return 0.0, 0.0
    n_all = len(log_like_prior_all)
    fraction = np.count_nonzero(np.isfinite(log_like_prior_all)) / n_all
    return math.log(fraction), (1.0 - fraction) / (fraction * n_all)


def _stepping_stone(rungs, betas, ess, log_like_prior_all) -> tuple[float, float]:
    """Stepping-stone ln Z = sum_i ln E_{beta_i}[L**(beta_{i+1} - beta_i)] and its variance.

    Xie et al. (2011); rung 0 uses every exact prior draw when there are any.
    """
    ss, ss_var = 0.0, 0.0
    for i, step in enumerate(np.diff(betas)):
        if i == 0 and log_like_prior_all is not None:
            log_like, n_eff = log_like_prior_all, float(len(log_like_prior_all))
        else:
            log_like, n_eff = rungs[i].log_likelihood, ess[i]
        x = step * log_like
        ss += float(special.logsumexp(x) - math.log(len(x)))
        weights = np.exp(x - np.max(x))
        ss_var += float(np.var(weights) / (n_eff * np.mean(weights) ** 2))
    return ss, ss_var


def _message(rungs, betas, failed, quadrature: _Quadrature, ss: float, ss_var: float) -> str:
    """The one-line summary of :class:`EvidenceResult`: the failed rungs, or ln Z and errors."""
    if failed:
        return (
            f"NOT converged: rungs {list(failed)} (beta = "
            f"{', '.join(f'{betas[i]:.3g}' for i in failed)}) hit their step cap; "
            f"first: {rungs[failed[0]].message}"
        )
    mc_error, discretisation_error = quadrature.mc_error, quadrature.discretisation_error
    error = math.hypot(mc_error, discretisation_error)
    return (
        f"all {len(betas)} rungs converged; ln Z = "
        f"{format_measurement(quadrature.log_evidence, error)} "
        f"(MC {format_number(mc_error, 2)}, discretisation "
        f"{format_number(discretisation_error, 2)}); stepping stone "
        f"{format_measurement(ss, math.sqrt(ss_var))}"
    )


@dataclass(frozen=True)
class LaplaceResult:
    """Laplace approximation ln Z ~ ln prior(x*) + ln L(x*) + d/2 ln 2 pi - 1/2 ln det H.

    Attributes
    ----------
    log_evidence : float or None
        None when the Hessian is not positive definite.
    x_map : numpy.ndarray, shape (ndim,)
        Maximum of the posterior found.
    log_posterior_max : float
        ln prior + ln L at ``x_map``.
    max_log_likelihood : float
        ln L at ``x_map``.
    hessian : numpy.ndarray, shape (ndim, ndim)
        H = -d^2 ln(prior L) / dx^2 at ``x_map`` (central differences).
    positive_definite : bool
    message : str
    """

    log_evidence: float | None
    x_map: np.ndarray
    log_posterior_max: float
    max_log_likelihood: float
    hessian: np.ndarray
    positive_definite: bool
    message: str

    def __post_init__(self):
        object.__setattr__(self, "x_map", _frozen(self.x_map))
        object.__setattr__(self, "hessian", _frozen(self.hessian))


#: the Laplace maximum's tolerance in ln(prior L), nats (:func:`laplace_evidence`)
LAPLACE_FATOL = 1e-9


def laplace_evidence(
    log_likelihood: Callable,
    prior: JointPrior,
    x0,
    *,
    vectorize: bool = False,
    relative_step: float = 1e-4,
) -> LaplaceResult:
    """Laplace approximation of ln Z about the posterior maximum.

    The maximum is found from ``x0`` by Nelder-Mead followed by Powell (both
    derivative-free, since likelihoods may have kinks), the Hessian of
    ln(prior L) by central differences with steps ``relative_step * |x|``.

    Parameters
    ----------
    log_likelihood, prior, vectorize
        As in :func:`~calib.bayes.sampler.sample_posterior`.
    x0 : array_like, shape (ndim,)
        Start of the optimiser.
    relative_step : float
        Finite-difference step relative to each coordinate (absolute where it is 0).

    Returns
    -------
    LaplaceResult
    """
    x0 = np.asarray(x0, dtype=float)

    def log_post(x):
        x = np.asarray(x, dtype=float)
        lp = float(prior.logpdf(x))
        if lp == -math.inf:
            return -math.inf, -math.inf
        ll = log_likelihood(x[None, :])[0] if vectorize else log_likelihood(x)
        ll = float(ll)
        if math.isnan(ll):
            raise FloatingPointError(f"log_likelihood returned NaN at {x.tolist()}")
        return lp + ll, ll

    def objective(x):
        value = log_post(x)[0]
        return -value if math.isfinite(value) else 1e300

    start = log_post(x0)[0]
    if not math.isfinite(start):
        raise InputError(f"laplace_evidence: ln(prior L) is -inf at x0={x0.tolist()}")
    # Nelder-Mead stops when the simplex spans less than fatol in ln(prior L): 1e-9 nats,
    # or a few units of rounding of ln(prior L) where that is larger (at ln L ~ -6700
    # the rounding is 1e-12; a tolerance below it is never met and the search ran its
    # 20000 iterations, 15 s on the joint hexadecane fit, for the same maximum)
    fatol = max(LAPLACE_FATOL, 16 * np.finfo(float).eps * abs(start))
    result = optimize.minimize(
        objective,
        x0,
        method="Nelder-Mead",
        options={"xatol": 1e-10, "fatol": fatol, "maxiter": 20000},
    )
    result = optimize.minimize(
        objective, result.x, method="Powell", options={"xtol": 1e-10, "ftol": 1e-13}
    )
    x_map = np.asarray(result.x, dtype=float)
    f0, ll_max = log_post(x_map)
    ndim = len(x_map)
    h = relative_step * np.where(x_map != 0, np.abs(x_map), 1.0)
    hessian = np.zeros((ndim, ndim))
    for i in range(ndim):
        for j in range(i, ndim):
            ei, ej = np.eye(ndim)[i] * h[i], np.eye(ndim)[j] * h[j]
            if i == j:
                value = (log_post(x_map + ei)[0] - 2 * f0 + log_post(x_map - ei)[0]) / h[i] ** 2
            else:
                value = (
                    log_post(x_map + ei + ej)[0]
                    - log_post(x_map + ei - ej)[0]
                    - log_post(x_map - ei + ej)[0]
                    + log_post(x_map - ei - ej)[0]
                ) / (4 * h[i] * h[j])
            hessian[i, j] = hessian[j, i] = -value
    try:
        if not np.all(np.isfinite(hessian)):
            raise np.linalg.LinAlgError
        cholesky = np.linalg.cholesky(hessian)
    except np.linalg.LinAlgError:
        return LaplaceResult(
            None,
            x_map,
            f0,
            ll_max,
            hessian,
            False,
            "Hessian of ln(prior L) at the maximum is not positive definite "
            "(maximum on a prior bound, a ridge, or not a maximum): no Laplace estimate",
        )
    log_det = 2.0 * float(np.sum(np.log(np.diag(cholesky))))
    log_evidence = f0 + 0.5 * ndim * math.log(2 * math.pi) - 0.5 * log_det
    return LaplaceResult(
        log_evidence,
        x_map,
        f0,
        ll_max,
        hessian,
        True,
        "Laplace approximation at the posterior maximum",
    )


def bic_evidence(max_log_likelihood: float, n_params: int, n_data: int) -> float:
    """BIC approximation ln Z ~ max ln L - (k / 2) ln n (Schwarz 1978).

    Parameters
    ----------
    max_log_likelihood : float
        Maximum of ln L.
    n_params : int
        k, number of free parameters.
    n_data : int
        n, number of data points.
    """
    if n_data < 1 or n_params < 0:
        raise InputError(
            f"bic_evidence needs n_data >= 1 and n_params >= 0, got {n_data}, {n_params}"
        )
    return float(max_log_likelihood) - 0.5 * n_params * math.log(n_data)
