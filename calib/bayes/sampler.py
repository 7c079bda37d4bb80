"""Affine-invariant ensemble sampling (emcee) of a (power) posterior, run to convergence.

The sampler sees only log-densities: a proper :class:`~calib.priors.JointPrior`
and a log-likelihood callable. The target is the power posterior

    ln p_beta(x) = ln prior(x) + beta * ln L(x)

(``beta = 1`` is the posterior; other values are the rungs of thermodynamic
integration). A run stops when the chain is longer than ``n_tau`` integrated
autocorrelation times and the estimates of those times have settled (to within a
tolerance that grows with the chain's margin over ``n_tau``), or when
the step cap is reached (then ``converged`` is False and the message says why).

Chains are kept in memory and mirrored to an emcee HDF5 file (one named group
per run) every ``check_every`` steps and whenever the run stops, also on an
exception or Ctrl-C, so ``resume=True`` continues an interrupted run exactly.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import emcee
import numpy as np
import scipy.fft

from calib.bayes.target import (
    LikelihoodNaNError,
    LogPosterior,
    PooledVectorised,
    ProgressCallback,
    check_positive_int,
    evaluate,
)
from calib.errors import InputError
from calib.priors import JointPrior

__all__ = [
    "ChainResult",
    "LikelihoodNaNError",
    "integrated_time",
    "sample_posterior",
]


def _frozen(array) -> np.ndarray:
    array = np.array(array, dtype=float)
    array.setflags(write=False)
    return array


@dataclass(frozen=True)
class ChainResult:
    """Outcome of one :func:`sample_posterior` run. Arrays are read-only.

    Attributes
    ----------
    names : tuple of str
        Parameter names (the last axis of ``samples``).
    samples : numpy.ndarray, shape (n_samples, ndim)
        Walkers' positions after discarding ``burn`` steps and keeping every
        ``thin``-th step, flattened over walkers; in the parameters' units.
    log_likelihood : numpy.ndarray, shape (n_samples,)
        ln L of each sample (not multiplied by ``temperature_beta``).
    log_prior : numpy.ndarray, shape (n_samples,)
        ln prior of each sample.
    temperature_beta : float
        Power of the likelihood in the sampled density.
    acceptance_fraction : float
        Mean over walkers of the fraction of accepted proposals.
    acceptance_fraction_per_walker : numpy.ndarray, shape (nwalkers,)
    autocorr_time : numpy.ndarray, shape (ndim,)
        Integrated autocorrelation time of each parameter, in steps, from the
        whole chain.
    autocorr_time_log_likelihood : float
        Integrated autocorrelation time of ln L after burn-in, in steps.
    effective_sample_size : float
        Effective number of independent ln L values among ``samples``
        (``nwalkers * (n_steps - burn) / autocorr_time_log_likelihood``, at most
        ``n_samples``).
    n_walkers, n_steps, burn, thin : int
        Ensemble size, chain length in steps (including resumed steps),
        discarded steps, and thinning interval.
    chain_over_tau : float
        ``n_steps / max(autocorr_time)``.
    converged : bool
        Whether the convergence criterion was met before the step cap.
    message : str
        Why the run stopped.
    final_walkers : numpy.ndarray, shape (nwalkers, ndim)
        Last ensemble, to warm-start another run.
    seconds : float
        Wall time of this call.
    backend_path, backend_group : str or None
        Where the chain is stored, if anywhere.
    """

    names: tuple[str, ...]
    samples: np.ndarray
    log_likelihood: np.ndarray
    log_prior: np.ndarray
    temperature_beta: float
    acceptance_fraction: float
    acceptance_fraction_per_walker: np.ndarray
    autocorr_time: np.ndarray
    autocorr_time_log_likelihood: float
    effective_sample_size: float
    n_walkers: int
    n_steps: int
    burn: int
    thin: int
    chain_over_tau: float
    converged: bool
    message: str
    final_walkers: np.ndarray
    seconds: float = 0.0
    backend_path: str | None = None
    backend_group: str | None = None

    def __post_init__(self):
        for name in (
            "samples",
            "log_likelihood",
            "log_prior",
            "acceptance_fraction_per_walker",
            "autocorr_time",
            "final_walkers",
        ):
            object.__setattr__(self, name, _frozen(getattr(self, name)))

    @property
    def ndim(self) -> int:
        """Number of parameters."""
        return len(self.names)

    def mean(self) -> np.ndarray:
        """Posterior mean of each parameter, shape ``(ndim,)``."""
        return self.samples.mean(axis=0)

    def covariance(self) -> np.ndarray:
        """Posterior covariance, shape ``(ndim, ndim)``."""
        return np.atleast_2d(np.cov(self.samples, rowvar=False))

    def credible_interval(self, level: float = 0.95) -> np.ndarray:
        """Equal-tailed credible interval of each parameter, shape ``(ndim, 2)``."""
        tail = 50.0 * (1.0 - level)
        return np.percentile(self.samples, [tail, 100.0 - tail], axis=0).T


class BufferedHDFBackend(emcee.backends.Backend):
    """An in-memory emcee backend mirrored to an :class:`emcee.backends.HDFBackend` group.

    emcee's own HDF5 backend opens the file at every step (about 5 ms here, ten
    times the cost of a step), so steps are kept in memory and appended to the
    file every ``flush_every`` steps and by :meth:`flush`. The file is in
    emcee's format: ``emcee.backends.HDFBackend(path, name=group,
    read_only=True)`` reads it.

    Parameters
    ----------
    filename : str or path
        HDF5 file; created if needed. Several groups may share it.
    name : str
        Group name for this run.
    flush_every : int
        Steps between writes.
    """

    def __init__(self, filename, name: str, flush_every: int = 100):
        super().__init__(dtype=np.float64)
        self.hdf = emcee.backends.HDFBackend(str(filename), name=name)
        self.flush_every = int(flush_every)
        self._saved = 0

    @property
    def stored_iteration(self) -> int:
        """Steps already in the file (0 if the group does not exist)."""
        return int(self.hdf.iteration) if self.hdf.initialized else 0

    def reset(self, nwalkers, ndim):
        super().reset(nwalkers, ndim)
        self.hdf.reset(nwalkers, ndim)
        self._saved = 0

    def load(self) -> None:
        """Read the stored chain into memory to continue it."""
        with self.hdf.open() as f:
            g = f[self.hdf.name]
            nwalkers, ndim = int(g.attrs["nwalkers"]), int(g.attrs["ndim"])
            n = int(g.attrs["iteration"])
            super().reset(nwalkers, ndim)
            self.chain = np.array(g["chain"][:n])
            self.log_prob = np.array(g["log_prob"][:n])
            if g.attrs["has_blobs"]:
                self.blobs = np.array(g["blobs"][:n])
            self.accepted = np.array(g["accepted"][...])
            self.iteration = n
        stored = self.hdf.random_state
        self.random_state = None if stored is None else tuple(stored)
        self._saved = n

    def save_step(self, state, accepted):
        super().save_step(state, accepted)
        if self.iteration - self._saved >= self.flush_every:
            self.flush()

    def flush(self) -> None:
        """Append the steps not yet in the file (Ctrl-C and SIGTERM wait until it is
        written, :func:`calib.atomic.deferred_signals`)."""
        from calib.atomic import deferred_signals

        start, stop = self._saved, self.iteration
        if stop <= start:
            return
        with deferred_signals(), self.hdf.open("a") as f:
            g = f[self.hdf.name]
            g["chain"].resize(stop, axis=0)
            g["chain"][start:stop] = self.chain[start:stop]
            g["log_prob"].resize(stop, axis=0)
            g["log_prob"][start:stop] = self.log_prob[start:stop]
            if self.blobs is not None:
                if "blobs" not in g:
                    g.create_dataset(
                        "blobs", (stop, self.nwalkers), maxshape=(None, self.nwalkers), dtype=float
                    )
                    g.attrs["has_blobs"] = True
                g["blobs"].resize(stop, axis=0)
                g["blobs"][start:stop] = self.blobs[start:stop]
            g["accepted"][:] = self.accepted
            for i, value in enumerate(self.random_state):
                g.attrs[f"random_state_{i}"] = value
            g.attrs["iteration"] = stop
        self._saved = stop


def integrated_time(chain: np.ndarray, c: float = 5.0) -> np.ndarray:
    """Integrated autocorrelation time of each parameter of an ensemble chain, in steps.

    The estimator of :func:`emcee.autocorr.integrated_time` (walker-averaged
    autocorrelation function, Sokal's window with ``c = 5``), computed for all
    walkers and parameters in one FFT: it is called at every convergence check. The FFT
    uses scipy's default worker count (one thread, or what :func:`scipy.fft.set_workers`
    sets around the call: ``calib fit --workers`` bounds it).

    Parameters
    ----------
    chain : numpy.ndarray, shape (n_steps, nwalkers, ndim) or (n_steps, nwalkers)

    Returns
    -------
    numpy.ndarray, shape (ndim,) (``(1,)`` for a 2-D chain)
    """
    chain = np.asarray(chain, dtype=float)
    if chain.ndim == 2:
        chain = chain[:, :, None]
    n = chain.shape[0]
    # any length >= 2n - 1 gives the linear (not circular) autocorrelation
    size = scipy.fft.next_fast_len(2 * n - 1, real=True)
    centred = chain - chain.mean(axis=0)
    spectrum = scipy.fft.rfft(centred, n=size, axis=0)
    acf = scipy.fft.irfft(spectrum * np.conjugate(spectrum), n=size, axis=0)[:n]
    with np.errstate(invalid="ignore", divide="ignore"):
        acf = (acf / acf[0]).mean(axis=1)
    taus = 2.0 * np.cumsum(acf, axis=0) - 1.0
    result = np.empty(taus.shape[1])
    for k in range(taus.shape[1]):
        inside = np.arange(n) < c * taus[:, k]
        window = int(np.argmin(inside)) if np.any(inside) else n - 1
        result[k] = taus[window, k]
    return result


_autocorr = integrated_time


def _initial_walkers(x0, prior: JointPrior, nwalkers: int, rng, ball_scale: float) -> np.ndarray:
    """The given ensemble, or a small Gaussian ball around ``x0`` reflected into the support."""
    x0 = np.asarray(x0, dtype=float)
    ndim = prior.ndim
    bounds = prior.bounds
    if x0.ndim == 2:
        if x0.shape != (nwalkers, ndim):
            raise InputError(
                f"x0 has shape {x0.shape}, but ({ndim},) or ({nwalkers}, {ndim}) is required"
            )
        outside = ~prior.contains(x0)
        if outside.any():
            raise InputError(
                f"x0: walkers {np.flatnonzero(outside).tolist()} lie outside the prior support"
            )
        return x0.copy()
    if x0.shape != (ndim,):
        raise InputError(
            f"x0 has shape {x0.shape}, but ({ndim},) is required for {list(prior.names)}"
        )
    outside = [
        f"{n}={float(v)!r} not in [{lo:g}, {hi:g}]"
        for n, v, (lo, hi) in zip(prior.names, x0, bounds, strict=True)
        if not lo <= v <= hi
    ]
    if outside:
        raise InputError("x0 lies outside the prior support: " + "; ".join(outside))
    width = bounds[:, 1] - bounds[:, 0]
    scale = ball_scale * np.where(x0 != 0, np.abs(x0), 1.0)
    scale = np.where(np.isfinite(width), np.minimum(scale, ball_scale * width), scale)
    walkers = x0 + scale * rng.standard_normal((nwalkers, ndim))
    low, high = bounds[:, 0], bounds[:, 1]
    walkers = np.where(walkers < low, 2 * low - walkers, walkers)
    walkers = np.where(walkers > high, 2 * high - walkers, walkers)
    return np.clip(walkers, low, high)


def sample_posterior(
    log_likelihood: Callable[[np.ndarray], Any],
    prior: JointPrior,
    x0,
    *,
    rng: np.random.Generator,
    nwalkers: int = 32,
    temperature_beta: float = 1.0,
    max_steps: int = 20_000,
    min_steps: int = 500,
    check_every: int = 100,
    n_tau: float = 50.0,
    tau_rtol: float = 0.01,
    ball_scale: float = 1e-3,
    backend_path=None,
    backend_group: str = "posterior",
    resume: bool = False,
    progress: ProgressCallback | None = None,
    progress_label: str = "posterior",
    pool=None,
    vectorize: bool = False,
    moves=None,
) -> ChainResult:
    """Sample ``prior(x) * L(x)**temperature_beta`` with emcee until converged.

    Parameters
    ----------
    log_likelihood : callable
        ``ln L(x)``. With ``vectorize=False`` it takes one parameter vector of
        shape ``(ndim,)`` and returns a float; with ``vectorize=True`` an
        ``(n, ndim)`` array and returns ``(n,)``. It is only called where the
        prior is positive. Return ``-inf`` for impossible parameters; NaN raises
        :class:`LikelihoodNaNError`.
    prior : JointPrior
        Proper prior; fixes the parameter names and order.
    x0 : array_like, shape (ndim,) or (nwalkers, ndim)
        Start: the centre of a small ball (relative size ``ball_scale``,
        reflected into the support), or a whole ensemble (a warm start).
    rng : numpy.random.Generator
        Seeds the ball and emcee's generator.
    nwalkers : int
        Ensemble size, at least ``2 * ndim``. 32 suits 2-5 parameters.
    temperature_beta : float
        Power of the likelihood, in [0, 1].
    max_steps : int
        Step cap (total chain length, resumed steps included).
    min_steps : int
        No convergence check before this many steps.
    check_every : int
        Steps between convergence checks (and writes to the file).
    n_tau : float
        Required chain length in units of the largest autocorrelation time.
    tau_rtol : float
        Required relative change of every autocorrelation time between two
        consecutive checks, for a chain just ``n_tau`` times long; a chain m times
        longer than that is allowed m times the change (the estimate of tau would
        have to be m times too small for the chain to fall short).
    ball_scale : float
        Relative size of the starting ball.
    backend_path : str or path, optional
        HDF5 file for the chain; in memory only if omitted.
    backend_group : str
        Group of this run in ``backend_path``.
    resume : bool
        Continue the chain stored in ``backend_path``/``backend_group`` (a new run
        if there is none). Without it an existing group is overwritten.
    progress : callable, optional
        ``progress(progress_label, steps_done, max_steps)`` after every step (the
        command line turns it into a progress bar).
    progress_label : str
        The label passed to ``progress``.
    pool : object with ``map``, optional
        Parallel map (see :func:`calib.bayes.parallel.make_pool`). With
        ``vectorize=True`` the ensemble is split into one chunk per worker.
    vectorize : bool
        Whether ``log_likelihood`` takes a whole ``(n, ndim)`` array.
    moves : emcee moves, optional
        Default emcee's stretch move. Differential-evolution moves give a third
        of its autocorrelation time on Gaussians, but walkers started far out
        (a warm start from a wider rung) straggle for longer than the
        autocorrelation estimate shows: measured, E[ln L] at beta = 1 was biased
        by -3.6 nats with DE + snooker and by -0.5 with a stretch/DE mix, and
        unbiased with the stretch move.

    Returns
    -------
    ChainResult

    Raises
    ------
    calib.errors.InputError
        Bad settings (e.g. ``nwalkers < 2 * ndim``) or a start outside the support
        or where the likelihood is zero.
    LikelihoodNaNError
        The likelihood returned NaN.
    """
    started = time.perf_counter()
    ndim = prior.ndim
    _check_settings(
        ndim, nwalkers, max_steps, check_every, min_steps, temperature_beta, n_tau, tau_rtol,
        resume, backend_path,
    )  # fmt: skip
    log_posterior = LogPosterior(log_likelihood, prior, float(temperature_beta), bool(vectorize))
    target: Callable = log_posterior
    emcee_pool = pool
    if vectorize and pool is not None:
        target = PooledVectorised(log_posterior, pool, max(1, int(getattr(pool, "size", 2))))
        emcee_pool = None
    backend, resuming = _open_backend(backend_path, backend_group, check_every, resume)
    # before emcee's constructor, which refuses the backend with a bare ValueError
    if resuming and backend.shape != (nwalkers, ndim):
        raise InputError(
            f"cannot resume {backend_path}:{backend_group}: it holds {backend.shape[0]} "
            f"walkers x {backend.shape[1]} parameters, but {nwalkers} x {ndim} were asked for "
            "(resume with the settings of the interrupted run, or choose another --out)"
        )
    sampler = emcee.EnsembleSampler(
        nwalkers,
        ndim,
        target,
        pool=emcee_pool,
        backend=backend,
        vectorize=bool(vectorize),
        blobs_dtype=float,
        moves=moves,
    )
    if resuming:
        state = backend.get_last_sample()
    else:
        walkers, values = _valid_start(
            x0, prior, nwalkers, rng, ball_scale, log_posterior, pool if not vectorize else None
        )
        if isinstance(backend, BufferedHDFBackend):
            backend.reset(nwalkers, ndim)
        state = emcee.State(
            walkers,
            log_prob=values[:, 0],
            blobs=values[:, 1],
            random_state=np.random.RandomState(int(rng.integers(2**32))).get_state(),
        )
    rule = _StopRule(n_tau, tau_rtol, max_steps, min_steps, check_every)
    converged, message = _sample_until_converged(
        sampler, backend, state, rule, progress, progress_label
    )
    return _summarise(
        backend,
        prior,
        temperature_beta,
        converged,
        message,
        started,
        backend_path=None if backend_path is None else str(backend_path),
        backend_group=backend_group if backend_path is not None else None,
    )


def _check_settings(
    ndim, nwalkers, max_steps, check_every, min_steps, temperature_beta, n_tau, tau_rtol, resume,
    backend_path,
) -> None:  # fmt: skip
    """Raise one :class:`~calib.errors.InputError` naming every bad setting at once."""
    problems: list[str] = []
    check_positive_int("nwalkers", nwalkers, problems)
    if not problems and nwalkers < 2 * ndim:
        problems.append(f"nwalkers={nwalkers} is below 2 * ndim = {2 * ndim} for {ndim} parameters")
    for name, value in (("max_steps", max_steps), ("check_every", check_every)):
        check_positive_int(name, value, problems)
    check_positive_int("min_steps", min_steps, problems, minimum=0)
    if not 0.0 <= float(temperature_beta) <= 1.0:
        problems.append(f"temperature_beta must be in [0, 1], got {temperature_beta!r}")
    if not float(n_tau) > 0 or not float(tau_rtol) > 0:
        problems.append(f"n_tau and tau_rtol must be > 0, got {n_tau!r} and {tau_rtol!r}")
    if resume and backend_path is None:
        problems.append("resume=True needs a backend_path")
    if problems:
        raise InputError("sample_posterior: " + "; ".join(problems))


def _open_backend(backend_path, backend_group, check_every, resume):
    """The emcee backend (HDF5 if a path is given, else memory) and whether it is resumed.

    A resumed backend is loaded here, before emcee sees it: emcee resets a
    backend that is not yet initialised.
    """
    if backend_path is not None:
        backend = BufferedHDFBackend(backend_path, backend_group, flush_every=check_every)
        resuming = resume and backend.stored_iteration > 0
    else:
        backend = emcee.backends.Backend()
        resuming = False
    if resuming:
        backend.load()
    return backend, resuming


def _valid_start(x0, prior, nwalkers, rng, ball_scale, log_posterior, pool):
    """Starting walkers with finite ln posterior and their ``(ln posterior, ln L)`` values.

    A walker of a ball where ln L = -inf is redrawn (up to 100 times); a warm
    start must be valid as given.

    Raises
    ------
    calib.errors.InputError
        Some walkers still have ln L = -inf.
    """
    walkers = _initial_walkers(x0, prior, nwalkers, rng, ball_scale)
    values = evaluate(log_posterior, walkers, pool)
    for _ in range(100):
        dead = ~np.isfinite(values[:, 0])
        if not dead.any() or np.asarray(x0).ndim == 2:
            break
        fresh = _initial_walkers(x0, prior, nwalkers, rng, ball_scale)[dead]
        walkers[dead] = fresh
        values[dead] = evaluate(log_posterior, fresh, pool)
    dead = ~np.isfinite(values[:, 0])
    if dead.any():
        first = dict(zip(prior.names, walkers[np.argmax(dead)].tolist(), strict=True))
        raise InputError(
            f"the log-likelihood is -inf at {int(dead.sum())} of {nwalkers} starting walkers "
            f"(first: {first}); "
            "start inside the region where the model is defined"
        )
    return walkers, values


@dataclass(frozen=True)
class _StopRule:
    """The convergence settings of :func:`sample_posterior`, as passed to it."""

    n_tau: float
    tau_rtol: float
    max_steps: int
    min_steps: int
    check_every: int


def _sample_until_converged(sampler, backend, state, rule: _StopRule, progress, label):
    """Run ``sampler`` from ``state`` in blocks of ``check_every`` steps until converged or the cap.

    Returns
    -------
    converged : bool
    message : str
        Why the run stopped.
    """
    previous_tau: np.ndarray | None = None
    try:
        while True:
            n = backend.iteration
            if n >= max(rule.min_steps, 2 * rule.check_every):
                converged, message, previous_tau = _check(
                    backend.get_chain(), n, previous_tau, rule
                )
                if message:
                    return converged, message
            elif n >= rule.max_steps:
                message = f"not converged: step cap max_steps={rule.max_steps} hit before any check"
                return False, message
            steps = min(rule.check_every - n % rule.check_every, rule.max_steps - n)
            for new_state in sampler.sample(state, iterations=steps, store=True):
                last = new_state
                if progress is not None:
                    progress(label, backend.iteration, rule.max_steps)
            state = last
    finally:
        if isinstance(backend, BufferedHDFBackend):
            backend.flush()


def _check(chain, n, previous_tau, rule: _StopRule):
    """Convergence check after ``n`` steps of ``chain``, shape (n, nwalkers, ndim).

    Converged when the chain is longer than ``n_tau`` autocorrelation times and
    tau changed by less than ``tau_rtol`` (times the margin) since the previous check.

    Returns
    -------
    converged : bool
    message : str
        Why the run stops, or "" to carry on.
    tau : numpy.ndarray, shape (ndim,)
        This check's autocorrelation times, the ``previous_tau`` of the next.
    """
    tau = _autocorr(chain)
    if previous_tau is None:
        previous_tau = _autocorr(chain[: n - rule.check_every])
    change = np.max(np.abs(tau - previous_tau) / tau)
    margin = n / (rule.n_tau * np.max(tau))
    long_enough = margin > 1.0
    # a chain m times the required length tolerates an m times larger wobble
    # of tau: tau would have to grow m-fold to bring the requirement back
    allowed = rule.tau_rtol * max(1.0, margin)
    if long_enough and change < allowed:
        message = (
            f"converged after {n} steps: chain = {n / np.max(tau):.0f} x max tau "
            f"(> {rule.n_tau:g}), tau changed by {change:.2%} (< {allowed:.2%})"
        )
        return True, message, tau
    if n < rule.max_steps:
        return False, "", tau
    reasons = []
    if not long_enough:
        reasons.append(f"chain = {n / np.max(tau):.1f} x max tau, {rule.n_tau:g} required")
    if not change < rule.tau_rtol * max(1.0, margin):
        reasons.append(f"tau still changing by {change:.1%} between checks")
    message = f"not converged: step cap max_steps={rule.max_steps} hit ({'; '.join(reasons)})"
    return False, message, tau


def _summarise(backend, prior, beta, converged, message, started, **where) -> ChainResult:
    chain = backend.get_chain()
    log_like_chain = backend.get_blobs()
    n_steps, nwalkers, ndim = chain.shape
    tau = _autocorr(chain)
    if np.all(np.isfinite(tau)) and converged:
        burn = min(math.ceil(2.0 * np.max(tau)), n_steps - 1)
        thin = max(1, int(0.5 * np.min(tau)))
    else:
        burn, thin = n_steps // 2, 1
    kept_chain = chain[burn:]
    kept_like = log_like_chain[burn:]
    tau_like = float(integrated_time(kept_like)[0])
    if not (np.isfinite(tau_like) and tau_like > 0):
        tau_like = float(np.max(tau))
    samples = kept_chain[thin - 1 :: thin].reshape(-1, ndim)
    log_like = kept_like[thin - 1 :: thin].reshape(-1)
    ess = min(float(len(log_like)), nwalkers * len(kept_chain) / max(tau_like, 1.0))
    acceptance = backend.accepted / max(n_steps, 1)
    return ChainResult(
        names=prior.names,
        samples=samples,
        log_likelihood=log_like,
        log_prior=prior.logpdf(samples),
        temperature_beta=float(beta),
        acceptance_fraction=float(np.mean(acceptance)),
        acceptance_fraction_per_walker=acceptance,
        autocorr_time=tau,
        autocorr_time_log_likelihood=tau_like,
        effective_sample_size=float(ess),
        n_walkers=int(nwalkers),
        n_steps=int(n_steps),
        burn=int(burn),
        thin=int(thin),
        chain_over_tau=float(n_steps / np.max(tau)),
        converged=bool(converged),
        message=message,
        final_walkers=chain[-1],
        seconds=time.perf_counter() - started,
        **where,
    )


def prior_draws_result(
    log_likelihood,
    prior: JointPrior,
    *,
    rng,
    n_samples: int,
    nwalkers: int,
    pool=None,
    vectorize=False,
) -> tuple[ChainResult, np.ndarray]:
    """Exact independent prior draws with their ln L, as the beta = 0 rung.

    Returns the :class:`ChainResult` of the draws where ln L is finite (its
    ``final_walkers`` are ``nwalkers`` of them, a warm start for the next rung)
    and the ln L of *all* draws (``-inf`` where the likelihood is zero).
    """
    started = time.perf_counter()
    draws = prior.sample(rng, n_samples)
    log_posterior = LogPosterior(log_likelihood, prior, 0.0, bool(vectorize))
    if vectorize and pool is not None:
        values = PooledVectorised(log_posterior, pool, max(1, int(getattr(pool, "size", 2))))(draws)
    else:
        values = evaluate(log_posterior, draws, pool)
    log_like_all = values[:, 1]
    finite = np.isfinite(log_like_all)
    if finite.sum() < nwalkers:
        raise InputError(
            f"only {int(finite.sum())} of {n_samples} prior draws have a finite likelihood; "
            f"at least nwalkers={nwalkers} are needed (is the prior far too wide?)"
        )
    kept = draws[finite]
    start = kept[rng.choice(len(kept), size=nwalkers, replace=False)]
    result = prior_chain(prior, draws, log_like_all, nwalkers, start, started)
    return result, log_like_all


def prior_chain(prior, draws, log_like_all, nwalkers, final_walkers, started) -> ChainResult:
    """A beta = 0 rung made of independent prior draws (those with finite ln L)."""
    finite = np.isfinite(log_like_all)
    kept = draws[finite]
    return ChainResult(
        names=prior.names,
        samples=kept,
        log_likelihood=log_like_all[finite],
        log_prior=prior.logpdf(kept),
        temperature_beta=0.0,
        acceptance_fraction=1.0,
        acceptance_fraction_per_walker=np.ones(nwalkers),
        autocorr_time=np.ones(prior.ndim),
        autocorr_time_log_likelihood=1.0,
        effective_sample_size=float(len(kept)),
        n_walkers=int(nwalkers),
        n_steps=0,
        burn=0,
        thin=1,
        chain_over_tau=math.inf,
        converged=True,
        message=f"{len(draws)} independent draws from the prior, {len(kept)} with finite ln L",
        final_walkers=final_walkers,
        seconds=time.perf_counter() - started,
    )


__all__ += ["BufferedHDFBackend", "prior_chain", "prior_draws_result"]
