"""All rungs of a power-posterior ladder sampled together, one vectorised stretch move for all.

Thermodynamic integration needs samples of p_beta(x) ~ prior(x) L(x)**beta on
K rungs. One emcee run per rung costs emcee's per-step Python overhead K times
over; here every rung k >= 1 has its own ensemble of ``nwalkers`` walkers and
all ensembles advance together. A step is the affine-invariant stretch move
(Goodman & Weare 2010, eq. 7-9; emcee's default ``StretchMove``, a = 2) with
the two-halves ("red-black") update, applied to all ensembles at once: each
half-step makes ONE call of the vectorised likelihood on ``(K - 1) * nwalkers / 2``
points. Rung 0 (beta = 0) is exact independent prior draws.

Between stretch moves neighbouring rungs exchange walkers (parallel tempering):
walker a at beta_i and walker b at beta_j swap with probability
min(1, exp((beta_i - beta_j) (ln L_b - ln L_a))), which keeps the product of
the power posteriors invariant (each proposal is a Metropolis-Hastings move on
the joint state; the pairing is drawn independently of the state).

Start. Every rung's walkers are drawn from the prior (where L > 0), so no rung
inherits the position of another: a warm start from a wider rung leaves
walkers far out that straggle for longer than the autocorrelation estimate
shows, a bias the colleague measured. Starting from the prior, with swaps, the
cold rungs find the bulk through the hot ones; the transient is then cut per
rung (see :func:`burn_in`).

Convergence is decided per rung as in
:func:`~calib.bayes.sampler.sample_posterior`: the rung's chain is longer than
``n_tau`` integrated autocorrelation times and the estimates changed by less
than ``tau_rtol`` between two checks -- or the chain is longer than
:data:`LONG_CHAIN` times ``n_tau`` autocorrelation times -- or, for the evidence, the
chain is longer than :data:`EVIDENCE_MIN_TAU` autocorrelation times and the rung's share
of the Monte Carlo error of ln Z is within its budget (``error_budget``). A rung that
has converged stays converged (it keeps sampling, which costs nothing extra); the run
stops when every rung has converged or at the step cap.

Checkpoint. Every check (and when the run stops, also on an exception) the
ladder is written to an HDF5 group: the chain, ln L and ln prior of every
walker, acceptance and swap counts, iteration, convergence state and the
generator state as plain integer arrays (no pickle), so ``resume=True``
continues an interrupted ladder exactly.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import h5py
import numpy as np

from calib.bayes.sampler import ChainResult, integrated_time, prior_chain
from calib.bayes.target import LogPosterior, PooledVectorised, check_positive_int
from calib.bayes.target import evaluate as evaluate_walkers
from calib.errors import InputError
from calib.priors import JointPrior

log = logging.getLogger(__name__)

__all__ = ["LadderResult", "burn_in", "sample_ladder"]

_STRETCH = 2.0  # emcee's default stretch scale a
#: a rung is also converged when its chain is this many times longer than n_tau
#: autocorrelation times, however much the estimate of tau still moves: with walker
#: exchanges tau is the larger of the per-walker and the ensemble-mean estimates, and
#: the latter (one series) fluctuates by ~30 % between checks, so "settled to 1 %"
#: passes by chance (measured: the hottest rung of the hexadecane ladder waited until
#: 267 tau); a chain twice as long as required absorbs an underestimate of tau by 2
LONG_CHAIN = 2.0
#: a rung has also converged, for the evidence, once its chain is longer than
#: EVIDENCE_MIN_TAU autocorrelation times and its share of the Monte Carlo error of
#: ln Z -- the standard error of its mean ln L (last half of the chain) times its
#: trapezoid weight in beta -- is below its budget (at least EVIDENCE_RUNG_ERROR nats,
#: see ``error_budget`` of :func:`sample_ladder`). The ladder estimates
#: means of ln L, not quantiles: 50 tau is the posterior's requirement, and the rungs
#: near beta ~ 1e-3 of a law that fits badly have tau ~ 200 steps (measured on model I
#: and the hexadecane tables: the ladder took 13700 steps for a Monte Carlo error of
#: 0.03 nats beside a quadrature error of 0.9)
EVIDENCE_MIN_TAU = 20.0
#: the least share any rung may keep (nats); a larger one with ``error_budget``
EVIDENCE_RUNG_ERROR = 0.01
_FORMAT = "calib-ladder-1"


@dataclass(frozen=True)
class LadderResult:
    """Outcome of :func:`sample_ladder`.

    Attributes
    ----------
    rungs : tuple of ChainResult
        One per beta, ``rungs[0]`` the exact prior draws (finite ln L only).
    log_likelihood_prior_draws : numpy.ndarray
        ln L of every prior draw of rung 0, ``-inf`` where L = 0.
    swap_acceptance : numpy.ndarray, shape (K - 2,)
        Fraction of accepted exchanges between rungs i and i + 1 (i >= 1).
    n_steps : int
        Steps of every sampled rung.
    seconds : float
        Wall time.
    """

    rungs: tuple[ChainResult, ...]
    log_likelihood_prior_draws: np.ndarray
    swap_acceptance: np.ndarray
    n_steps: int
    seconds: float


def burn_in(log_likelihood: np.ndarray, tau: float, n_tau_burn: float = 2.0) -> int:
    """Steps to discard from one rung: ``n_tau_burn * tau`` or the start transient if longer.

    The walkers start from the prior, with low ln L. The transient ends at the
    first step where the *lowest* ln L of the ensemble reaches the median of
    that lowest value over the second half of the chain: a straggling walker
    keeps the minimum down long after the ensemble mean has settled, which is
    how a warm start hides a bias from the autocorrelation estimate.

    Parameters
    ----------
    log_likelihood : numpy.ndarray, shape (n_steps, nwalkers)
        ln L of one rung's walkers at every step.
    tau : float
        Largest integrated autocorrelation time of the rung, in steps.
    n_tau_burn : float
        Minimal burn-in in units of ``tau`` (2, as in
        :func:`~calib.bayes.sampler.sample_posterior`).

    Returns
    -------
    int
        Burn-in, at most ``n_steps // 2``.
    """
    n = len(log_likelihood)
    if not np.isfinite(tau):
        return n // 2
    lowest = log_likelihood.min(axis=1)
    reached = np.flatnonzero(lowest >= np.median(lowest[n // 2 :]))
    transient = int(reached[0]) if len(reached) else n
    return int(min(max(transient, math.ceil(n_tau_burn * tau)), n // 2))


class _Evaluator:
    """``(ln prior, ln L)`` of an ``(n, ndim)`` array; ln L only where the prior is positive."""

    def __init__(self, log_likelihood, prior, vectorize, pool):
        self.log_posterior = LogPosterior(log_likelihood, prior, 0.0, bool(vectorize))
        self.log_likelihood = log_likelihood
        self.prior = prior
        self.pool = pool
        self.vectorize = bool(vectorize)
        self.pooled = None
        if vectorize and pool is not None:
            self.pooled = PooledVectorised(
                self.log_posterior, pool, max(1, int(getattr(pool, "size", 2)))
            )

    def __call__(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        if not self.vectorize or self.pooled is not None:
            values = (
                self.pooled(points)
                if self.pooled is not None
                else evaluate_walkers(self.log_posterior, points, self.pool)
            )
            log_like = values[:, 1]
            return np.where(np.isfinite(log_like), values[:, 0], -np.inf), log_like
        # the hot path: one direct call, checked like LogPosterior.many
        log_prior = self.prior.logpdf(points)
        inside = np.isfinite(log_prior)
        every = bool(inside.all())
        log_like = np.full(len(points), -np.inf)
        if every or inside.any():
            values = np.asarray(
                self.log_likelihood(points if every else points[inside]), dtype=float
            )
            expected = (len(points) if every else int(inside.sum()),)
            if values.shape != expected:
                raise ValueError(
                    f"vectorised log_likelihood returned shape {values.shape}, but {expected} is "
                    f"required (one value per row of its (n, {points.shape[1]}) input)"
                )
            bad = np.isnan(values) | (values == np.inf)
            if bad.any():
                i = int(np.argmax(bad))
                raise self.log_posterior._nan_error(points[inside][i], values[i])
            if every:
                log_like = values
            else:
                log_like[inside] = values
        log_prior = np.where(np.isfinite(log_like), log_prior, -np.inf)
        return log_prior, log_like


def _rng_words(rng: np.random.Generator) -> np.ndarray:
    """PCG64 state as six uint64 words (no pickle): state, inc (hi, lo), has_uint32, uinteger."""
    state = rng.bit_generator.state
    mask = (1 << 64) - 1
    s, inc = state["state"]["state"], state["state"]["inc"]
    return np.array(
        [s >> 64, s & mask, inc >> 64, inc & mask, state["has_uint32"], state["uinteger"]],
        dtype=np.uint64,
    )


def _rng_from_words(words) -> np.random.Generator:
    words = [int(w) for w in words]
    bit_generator = np.random.PCG64()
    bit_generator.state = {
        "bit_generator": "PCG64",
        "state": {"state": (words[0] << 64) | words[1], "inc": (words[2] << 64) | words[3]},
        "has_uint32": words[4],
        "uinteger": words[5],
    }
    return np.random.Generator(bit_generator)


class _Chain:
    """Growing in-memory record of positions, ln L and ln prior, shape (n, K, nwalkers[, ndim])."""

    def __init__(self, n_rungs, nwalkers, ndim):
        self.n = 0
        self.positions = np.empty((1024, n_rungs, nwalkers, ndim))
        self.log_like = np.empty((1024, n_rungs, nwalkers))
        self.log_prior = np.empty((1024, n_rungs, nwalkers))

    def append(self, positions, log_like, log_prior):
        if self.n == len(self.positions):  # double the capacity
            for name in ("positions", "log_like", "log_prior"):
                old = getattr(self, name)
                new = np.empty((2 * len(old), *old.shape[1:]))
                new[: self.n] = old[: self.n]
                setattr(self, name, new)
        self.positions[self.n] = positions
        self.log_like[self.n] = log_like
        self.log_prior[self.n] = log_prior
        self.n += 1

    def extend(self, positions, log_like, log_prior):
        for row in zip(positions, log_like, log_prior, strict=True):
            self.append(*row)


def _rung_tau(positions: np.ndarray, rungs, ensemble: bool = False) -> np.ndarray:
    """Integrated autocorrelation times, shape (len(rungs), ndim), in one FFT.

    With ``ensemble`` the larger of the per-walker estimate and that of the
    ensemble mean: with exchanges between rungs a walker's slot receives
    positions from the neighbouring rung, which decorrelates the slot but not
    the rung's ensemble as a whole.
    """
    n, _, w, d = positions.shape
    picked = positions[:, rungs].transpose(0, 2, 1, 3).reshape(n, w, len(rungs) * d)
    tau = integrated_time(picked).reshape(len(rungs), d)
    if ensemble:
        tau = np.maximum(
            tau, integrated_time(picked.mean(axis=1)[:, None, :]).reshape(len(rungs), d)
        )
    return tau


def sample_ladder(
    log_likelihood: Callable,
    prior: JointPrior,
    betas,
    *,
    rng: np.random.Generator,
    nwalkers: int = 32,
    n_prior_samples: int = 4096,
    max_steps: int = 20_000,
    min_steps: int = 500,
    check_every: int = 100,
    n_tau: float = 50.0,
    tau_rtol: float = 0.01,
    swap_every: int = 1,
    backend_path=None,
    backend_group: str = "evidence",
    resume: bool = False,
    progress=None,
    progress_label: str = "evidence ladder",
    pool=None,
    vectorize: bool = False,
    error_budget: Callable[[np.ndarray, np.ndarray], float] | None = None,
) -> LadderResult:
    """Sample every power posterior of a ladder together until each rung has converged.

    Parameters
    ----------
    log_likelihood, prior, pool, vectorize
        As in :func:`~calib.bayes.sampler.sample_posterior`. With
        ``vectorize=True`` each half-step is one call on all rungs' moving walkers.
    betas : array_like, shape (K,)
        Increasing powers of the likelihood, ``betas[0] == 0``.
    rng : numpy.random.Generator
        Draws rung 0 and seeds the sampler's own generator; ignored on resume
        (the stored state carries on).
    nwalkers : int
        Walkers per rung, at least ``2 * ndim``.
    n_prior_samples : int
        Independent prior draws of rung 0.
    max_steps, min_steps, check_every, n_tau, tau_rtol
        Per rung, as in :func:`~calib.bayes.sampler.sample_posterior`; every
        rung makes the same number of steps.
    swap_every : int
        Steps between exchanges of walkers between neighbouring rungs; 0 for none.
    backend_path : str or path, optional
        HDF5 file; the ladder goes to group ``f"{backend_group}/ladder"``.
    resume : bool
        Continue the ladder stored there (a new run if there is none).
    progress : callable, optional
        ``progress(progress_label, steps_done, max_steps)`` after every step.
    progress_label : str
        The label passed to ``progress``.
    error_budget : callable, optional
        ``error_budget(mean, var)``: the share of the Monte Carlo error of ln Z (nats)
        each rung may keep, from every rung's current mean and variance of ln L (rung 0,
        the prior draws, first; last half of each chain). A rung has converged for the
        evidence once its share is below the larger of this and
        :data:`EVIDENCE_RUNG_ERROR` (and its chain is longer than
        :data:`EVIDENCE_MIN_TAU` autocorrelation times). Without it,
        :data:`EVIDENCE_RUNG_ERROR`.

    Returns
    -------
    LadderResult

    Raises
    ------
    calib.errors.InputError
        Bad settings, too few prior draws with finite ln L, or a stored ladder
        of another shape.
    LikelihoodNaNError
        The likelihood returned NaN.
    """
    started = time.perf_counter()
    betas = np.asarray(betas, dtype=float)
    _check_settings(
        betas, prior.ndim, nwalkers, max_steps, check_every, n_prior_samples, min_steps,
        swap_every, n_tau, tau_rtol, resume, backend_path,
    )  # fmt: skip
    evaluate = _Evaluator(log_likelihood, prior, vectorize, pool)
    hot = betas[1:]  # the sampled rungs
    # trapezoid weights in beta of the sampled rungs (their share of ln Z)
    weights = (np.diff(betas, append=betas[-1]) + np.diff(betas, prepend=betas[0]))[1:] / 2
    store = _Store(backend_path, f"{backend_group}/ladder") if backend_path is not None else None
    if resume and store is not None and store.exists():
        state = _resumed_state(store, betas, nwalkers, prior.ndim)
    else:
        state = _fresh_state(prior, evaluate, betas, rng, nwalkers, n_prior_samples, store)
    rule = _Rule(n_tau, tau_rtol, max_steps, min_steps, check_every, swap_every, error_budget)
    mixing = bool(swap_every) and len(hot) > 1
    checkpoint = _Checkpoint(store, state.generator)
    last_check = -1 if not resume else state.chain.n - 1  # a stored last row was already checked
    _run(
        state,
        evaluate,
        hot,
        weights,
        rule,
        mixing,
        checkpoint,
        last_check,
        progress,
        progress_label,
    )
    where = (
        dict(backend_path=str(backend_path), backend_group=f"{backend_group}/ladder")
        if backend_path is not None
        else {}
    )
    return _ladder_result(state, prior, hot, nwalkers, rule, mixing, started, where)


def _check_settings(
    betas, ndim, nwalkers, max_steps, check_every, n_prior_samples, min_steps, swap_every,
    n_tau, tau_rtol, resume, backend_path,
) -> None:  # fmt: skip
    """Raise one :class:`~calib.errors.InputError` naming every bad setting at once."""
    problems: list[str] = []
    check_positive_int("nwalkers", nwalkers, problems)
    if not problems and nwalkers < 2 * ndim:
        problems.append(f"nwalkers={nwalkers} is below 2 * ndim = {2 * ndim} for {ndim} parameters")
    for name, value in (
        ("max_steps", max_steps),
        ("check_every", check_every),
        ("n_prior_samples", n_prior_samples),
    ):
        check_positive_int(name, value, problems)
    check_positive_int("min_steps", min_steps, problems, minimum=0)
    check_positive_int("swap_every", swap_every, problems, minimum=0)
    if betas.ndim != 1 or len(betas) < 2 or betas[0] != 0.0 or np.any(np.diff(betas) <= 0):
        problems.append(f"betas must increase from 0, got {betas.tolist()}")
    elif betas[-1] > 1.0:
        problems.append(f"betas must lie in [0, 1], got largest {float(betas[-1])!r}")
    if not float(n_tau) > 0 or not float(tau_rtol) > 0:
        problems.append(f"n_tau and tau_rtol must be > 0, got {n_tau!r} and {tau_rtol!r}")
    if resume and backend_path is None:
        problems.append("resume=True needs a backend_path")
    if problems:
        raise InputError("sample_ladder: " + "; ".join(problems))


@dataclass(frozen=True)
class _Rule:
    """The run's stopping and exchange settings, as passed to :func:`sample_ladder`."""

    n_tau: float
    tau_rtol: float
    max_steps: int
    min_steps: int
    check_every: int
    swap_every: int
    error_budget: Callable[[np.ndarray, np.ndarray], float] | None = None


@dataclass
class _LadderState:
    """What a ladder run carries from step to step; a checkpoint stores all of it.

    Attributes
    ----------
    chain : _Chain
        Row 0 is the start, row i the ensembles after step i.
    prior_draws, prior_log_like : numpy.ndarray
        Rung 0: the exact prior draws and their ln L.
    generator : numpy.random.Generator
        The sampler's own generator (stretch moves and exchanges).
    accepted : numpy.ndarray, shape (n_rungs, nwalkers)
        Accepted stretch moves of each walker.
    swaps_tried, swaps_taken : numpy.ndarray, shape (n_rungs - 1,)
        Proposed and accepted exchanges between rungs i and i + 1.
    converged_at : numpy.ndarray, shape (n_rungs,)
        Step at which each rung converged, -1 while it has not.
    previous_tau : numpy.ndarray, shape (n_rungs, ndim)
        Each rung's autocorrelation times at its last check (NaN before one).
    tau_at : numpy.ndarray, shape (n_rungs,)
        Step of that check, -1 before one.
    budget : numpy.ndarray, shape (n_rungs,)
        Each rung's allowed share of the Monte Carlo error of ln Z (nats) at its
        last check (NaN before one).
    """

    chain: _Chain
    prior_draws: np.ndarray
    prior_log_like: np.ndarray
    generator: np.random.Generator
    accepted: np.ndarray
    swaps_tried: np.ndarray
    swaps_taken: np.ndarray
    converged_at: np.ndarray
    previous_tau: np.ndarray
    tau_at: np.ndarray
    budget: np.ndarray

    @property
    def steps_done(self) -> int:
        """Steps made so far (row 0 of the chain is the start)."""
        return self.chain.n - 1


def _resumed_state(store, betas, nwalkers, ndim) -> _LadderState:
    """The state stored in ``store``, to carry on exactly where it stopped."""
    stored = store.load(betas, nwalkers, ndim)
    chain = _Chain(len(betas) - 1, nwalkers, ndim)
    chain.extend(stored["chain"], stored["log_like"], stored["log_prior"])
    return _LadderState(
        chain=chain,
        prior_draws=stored["prior_draws"],
        prior_log_like=stored["prior_log_like"],
        generator=_rng_from_words(stored["rng"]),
        accepted=stored["accepted"],
        swaps_tried=stored["swaps"][0],
        swaps_taken=stored["swaps"][1],
        converged_at=stored["converged_at"],
        previous_tau=stored["previous_tau"],
        tau_at=stored["tau_at"],
        budget=stored["budget"],
    )


def _fresh_state(prior, evaluate, betas, rng, nwalkers, n_prior_samples, store) -> _LadderState:
    """Rung 0's prior draws, every other rung's walkers from the prior, and a new store group.

    Draws rung 0 from ``rng``, then seeds the sampler's own generator from it,
    which starts the walkers.
    """
    n_rungs, ndim = len(betas) - 1, prior.ndim
    chain = _Chain(n_rungs, nwalkers, ndim)
    prior_draws = prior.sample(rng, n_prior_samples)
    _, prior_log_like = evaluate(prior_draws)
    finite = np.flatnonzero(np.isfinite(prior_log_like))
    if len(finite) < nwalkers:
        raise InputError(
            f"only {len(finite)} of {n_prior_samples} prior draws have a finite likelihood; "
            f"at least nwalkers={nwalkers} are needed (is the prior far too wide?)"
        )
    generator = np.random.default_rng(rng.integers(2**63))
    walkers, walker_like, walker_prior = _prior_start(
        prior, evaluate, generator, n_rungs * nwalkers
    )
    shape = (n_rungs, nwalkers)
    chain.append(
        walkers.reshape(*shape, ndim), walker_like.reshape(shape), walker_prior.reshape(shape)
    )
    swaps_tried = np.zeros(max(n_rungs - 1, 0), dtype=np.int64)
    state = _LadderState(
        chain=chain,
        prior_draws=prior_draws,
        prior_log_like=prior_log_like,
        generator=generator,
        accepted=np.zeros(shape, dtype=np.int64),
        swaps_tried=swaps_tried,
        swaps_taken=np.zeros_like(swaps_tried),
        converged_at=np.full(n_rungs, -1, dtype=np.int64),
        previous_tau=np.full((n_rungs, ndim), np.nan),
        tau_at=np.full(n_rungs, -1, dtype=np.int64),
        budget=np.full(n_rungs, np.nan),
    )
    if store is not None:
        store.create(betas, nwalkers, ndim, prior_draws, prior_log_like)
    return state


class _Checkpoint:
    """Writes the state to the store (if any) with the generator state of the last whole step.

    The generator words are taken after each completed step, so a run
    interrupted inside a step resumes from the last stored row with the draws
    that followed it.
    """

    def __init__(self, store, generator):
        self.store = store
        self.saved = store.saved if store is not None else 0
        self.rng_words = _rng_words(generator)

    def step_done(self, generator) -> None:
        """Remember the generator state after a completed step."""
        self.rng_words = _rng_words(generator)

    def __call__(self, state: _LadderState) -> None:
        if self.store is None:
            return
        self.store.append(
            state.chain,
            self.saved,
            state.accepted,
            state.swaps_tried,
            state.swaps_taken,
            state.converged_at,
            state.previous_tau,
            state.tau_at,
            state.budget,
            self.rng_words,
        )
        self.saved = state.chain.n


def _run(state, evaluate, hot, weights, rule, mixing, checkpoint, last_check, progress, label):
    """Step every rung, checking convergence on schedule, until all converged or the cap.

    Updates ``state`` in place; checkpoints at every check and when it stops,
    also on an exception.
    """
    chain = state.chain
    position = chain.positions[chain.n - 1].copy()
    log_like = chain.log_like[chain.n - 1].copy()
    log_prior = chain.log_prior[chain.n - 1].copy()
    beta_col = hot[:, None]
    half = position.shape[1] // 2
    try:
        while True:
            n = state.steps_done
            due = n >= max(rule.min_steps, 2 * rule.check_every) and n % rule.check_every == 0
            if due and n != last_check:
                last_check = n
                _check_rungs(state, n, weights, rule, mixing)
                checkpoint(state)
            if np.all(state.converged_at >= 0) or n >= rule.max_steps:
                break
            for first in (True, False):
                _half_step(
                    position, log_like, log_prior, beta_col, half, first, state.generator,
                    evaluate, state.accepted,
                )  # fmt: skip
            if rule.swap_every and len(hot) > 1 and (n + 1) % rule.swap_every == 0:
                _swap(
                    position, log_like, log_prior, hot, state.generator, state.swaps_tried,
                    state.swaps_taken,
                )  # fmt: skip
            chain.append(position, log_like, log_prior)
            checkpoint.step_done(state.generator)
            if progress is not None:
                progress(label, state.steps_done, rule.max_steps)
    finally:
        checkpoint(state)


def _check_rungs(state, n, weights, rule, mixing) -> None:
    """Convergence check at step ``n`` of every open rung; marks converged ones in ``state``."""
    chain = state.chain
    converged_at, previous_tau, tau_at = state.converged_at, state.previous_tau, state.tau_at
    # the FFTs dominate the cost of a check: skip rungs that are far too
    # short by their last estimate (this can only delay convergence)
    hopeless = n < min(0.5 * rule.n_tau, EVIDENCE_MIN_TAU) * np.max(previous_tau, axis=1)
    open_rungs = np.flatnonzero((converged_at < 0) & ~hopeless)
    if not len(open_rungs):
        return
    positions = chain.positions[1 : chain.n]
    tau = _rung_tau(positions, open_rungs, mixing)
    stale = tau_at[open_rungs] != n - rule.check_every
    if stale.any():
        previous_tau[open_rungs[stale]] = _rung_tau(
            positions[: n - rule.check_every], open_rungs[stale], mixing
        )
    change = np.max(np.abs(tau - previous_tau[open_rungs]) / tau, axis=1)
    longest = np.max(tau, axis=1)
    done = (n > rule.n_tau * longest) & (
        (change < rule.tau_rtol) | (n > LONG_CHAIN * rule.n_tau * longest)
    )
    budget = _rung_budget(state, n, rule)
    done |= (n > EVIDENCE_MIN_TAU * longest) & (
        weights[open_rungs] * _mean_error(chain.log_like[1 + n // 2 : chain.n, open_rungs], mixing)
        < budget
    )
    state.budget[open_rungs] = budget
    converged_at[open_rungs[done]] = n
    previous_tau[open_rungs] = tau
    tau_at[open_rungs] = n
    if rule.error_budget is not None and np.all(converged_at >= 0):
        _reopen_over_budget(state, n, weights, rule, mixing, budget)


def _reopen_over_budget(state, n, weights, rule, mixing, budget: float) -> None:
    """Before the ladder stops, reopen every rung that converged for the evidence but whose
    share of the Monte Carlo error is now above the settled ladder's budget: a budget
    taken while other rungs were still on their way from the prior can be too generous.
    Rungs that met the posterior's criterion (``n_tau`` autocorrelation times) stay."""
    chain = state.chain
    by_tau = n > rule.n_tau * np.max(state.previous_tau, axis=1)
    share = weights * _mean_error(chain.log_like[1 + n // 2 : chain.n], mixing)
    over = ~by_tau & (share >= budget)
    state.converged_at[over] = -1
    state.budget[:] = budget


def _rung_budget(state, n, rule) -> float:
    """The share of the Monte Carlo error of ln Z each rung may keep at step ``n`` (nats)."""
    if rule.error_budget is None:
        return EVIDENCE_RUNG_ERROR
    recent = state.chain.log_like[1 + n // 2 : state.chain.n]  # (steps, rungs, walkers)
    prior = state.prior_log_like[np.isfinite(state.prior_log_like)]
    mean = np.concatenate([[np.mean(prior)], recent.mean(axis=(0, 2))])
    var = np.concatenate([[np.var(prior)], recent.var(axis=(0, 2))])
    budget = float(rule.error_budget(mean, var))
    return max(EVIDENCE_RUNG_ERROR, budget) if math.isfinite(budget) else EVIDENCE_RUNG_ERROR


def _ladder_result(state, prior, hot, nwalkers, rule, mixing, started, where) -> LadderResult:
    """Every rung's ChainResult (rung 0 from the prior draws) and the exchange rates."""
    chain = state.chain
    n = state.steps_done
    n_rungs = len(hot)
    rungs = [_prior_rung(prior, state.prior_draws, state.prior_log_like, nwalkers, started)]
    positions = chain.positions[1 : chain.n]
    like_chain = chain.log_like[1 : chain.n]
    prior_chain = chain.log_prior[1 : chain.n]
    all_tau = (
        _rung_tau(positions, np.arange(n_rungs), mixing)
        if n > 1
        else np.full((n_rungs, prior.ndim), 1.0)
    )
    for k in range(n_rungs):
        rungs.append(
            _summarise_rung(
                positions[:, k],
                like_chain[:, k],
                prior_chain[:, k],
                all_tau[k],
                state.accepted[k],
                state.converged_at[k],
                prior,
                hot[k],
                dict(
                    n_tau=rule.n_tau,
                    tau_rtol=rule.tau_rtol,
                    max_steps=rule.max_steps,
                    previous_tau=state.previous_tau[k],
                    budget=state.budget[k],
                    mixing=mixing,
                ),
                started,
                where,
            )
        )
    swap_acceptance = state.swaps_taken / np.maximum(state.swaps_tried, 1)
    return LadderResult(
        rungs=tuple(rungs),
        log_likelihood_prior_draws=state.prior_log_like,
        swap_acceptance=swap_acceptance,
        n_steps=n,
        seconds=time.perf_counter() - started,
    )


def _mean_error(log_like: np.ndarray, ensemble: bool) -> np.ndarray:
    """Standard error of each rung's mean ln L, ``log_like`` (n_steps, rungs, walkers)."""
    n, rungs, walkers = log_like.shape
    if n < 2:
        return np.full(rungs, np.inf)
    series = log_like.transpose(0, 2, 1)  # (n, walkers, rungs): one "parameter" per rung
    tau = integrated_time(series)
    if ensemble:
        tau = np.maximum(tau, integrated_time(series.mean(axis=1)[:, None, :]))
    tau = np.where(np.isfinite(tau) & (tau > 0), tau, n)
    var = np.var(log_like, axis=(0, 2))
    return np.sqrt(var * np.maximum(tau, 1.0) / (n * walkers))


def _prior_start(prior, evaluate, generator, count):
    """``count`` prior draws with finite ln L (fresh draws, rung 0 stays independent)."""
    walkers = np.empty((0, prior.ndim))
    log_like = np.empty(0)
    log_prior = np.empty(0)
    for _ in range(100):
        draws = prior.sample(generator, 2 * count)
        lp, ll = evaluate(draws)
        keep = np.isfinite(ll)
        walkers = np.concatenate([walkers, draws[keep]])
        log_like = np.concatenate([log_like, ll[keep]])
        log_prior = np.concatenate([log_prior, lp[keep]])
        if len(walkers) >= count:
            return walkers[:count], log_like[:count], log_prior[:count]
    raise InputError(
        f"could not find {count} prior draws with a finite likelihood to start the ladder "
        f"(found {len(walkers)} in {200 * count} draws)"
    )


def _half_step(position, log_like, log_prior, beta_col, half, first, rng, evaluate, accepted):
    """Stretch-move update of one half of every rung's ensemble, in place.

    Goodman & Weare (2010) eq. 7: y = c + z (x - c), z ~ g(z) ~ 1/sqrt(z) on
    [1/a, a], accepted with probability min(1, z**(ndim-1) p(y) / p(x)).
    """
    n_rungs, nwalkers, ndim = position.shape
    moving = slice(0, half) if first else slice(half, nwalkers)
    others = slice(half, nwalkers) if first else slice(0, half)
    x = position[:, moving]
    complement = position[:, others]
    n_move, n_other = x.shape[1], complement.shape[1]
    pick = rng.integers(n_other, size=(n_rungs, n_move))
    c = np.take_along_axis(complement, pick[..., None], axis=1)
    z = ((_STRETCH - 1.0) * rng.random((n_rungs, n_move)) + 1.0) ** 2 / _STRETCH
    proposal = c - (c - x) * z[..., None]
    new_prior, new_like = evaluate(proposal.reshape(-1, ndim))
    new_prior = new_prior.reshape(n_rungs, n_move)
    new_like = new_like.reshape(n_rungs, n_move)
    finite = np.isfinite(new_like)
    new_post = np.where(finite, new_prior + beta_col * np.where(finite, new_like, 0.0), -np.inf)
    old_post = log_prior[:, moving] + beta_col * log_like[:, moving]
    log_ratio = (ndim - 1.0) * np.log(z) + new_post - old_post
    take = np.log(rng.random((n_rungs, n_move))) < log_ratio
    position[:, moving] = np.where(take[..., None], proposal, x)
    log_like[:, moving] = np.where(take, new_like, log_like[:, moving])
    log_prior[:, moving] = np.where(take, new_prior, log_prior[:, moving])
    accepted[:, moving] += take


def _swap(position, log_like, log_prior, betas, rng, tried, taken):
    """Exchange walkers between neighbouring rungs (even pairs, then odd pairs), in place.

    Walker j of rung i is paired with walker j of rung i + 1: the stretch move
    treats the slots of an ensemble alike, and a pairing fixed in advance (not
    chosen from the state) keeps detailed balance.
    """
    n_rungs = position.shape[0]
    for parity in (0, 1):
        lower = slice(parity, n_rungs - 1, 2)
        upper = slice(parity + 1, n_rungs, 2)
        log_ratio = (betas[lower] - betas[upper])[:, None] * (log_like[upper] - log_like[lower])
        take = np.log(rng.random(log_ratio.shape)) < log_ratio
        tried[lower] += take.shape[1]
        taken[lower] += take.sum(axis=1)
        for array in (position, log_like, log_prior):
            mask = take if array.ndim == 2 else take[..., None]
            a, b = array[lower], array[upper]
            a_new, b_new = np.where(mask, b, a), np.where(mask, a, b)
            array[lower], array[upper] = a_new, b_new


def _prior_rung(prior, draws, log_like_all, nwalkers, started) -> ChainResult:
    kept = draws[np.isfinite(log_like_all)]
    return prior_chain(prior, draws, log_like_all, nwalkers, kept[:nwalkers], started)


def _summarise_rung(
    positions, log_like, log_prior, tau, accepted, converged_at, prior, beta, rule, started, where
) -> ChainResult:
    """One rung's ChainResult: burn-in from its own tau and transient, thinning, ESS."""
    n_steps, nwalkers, ndim = positions.shape
    converged = bool(converged_at >= 0)
    max_tau = float(np.max(tau))
    burn = burn_in(log_like, max_tau) if converged else n_steps // 2
    thin = max(1, int(0.5 * np.min(tau))) if converged and np.all(np.isfinite(tau)) else 1
    kept_like = log_like[burn:]
    tau_like = float(integrated_time(kept_like)[0]) if len(kept_like) > 1 else math.nan
    if rule["mixing"] and len(kept_like) > 1:
        tau_like = max(tau_like, float(integrated_time(kept_like.mean(axis=1)[:, None])[0]))
    if not (np.isfinite(tau_like) and tau_like > 0):
        tau_like = max_tau if np.isfinite(max_tau) else 1.0
    samples = positions[burn:][thin - 1 :: thin].reshape(-1, ndim)
    sample_like = kept_like[thin - 1 :: thin].reshape(-1)
    sample_prior = log_prior[burn:][thin - 1 :: thin].reshape(-1)
    ess = min(float(len(sample_like)), nwalkers * len(kept_like) / max(tau_like, 1.0))
    if converged and converged_at < rule["n_tau"] * max_tau:
        message = (
            f"converged for the evidence after {int(converged_at)} steps (chain = "
            f"{converged_at / max_tau:.0f} x max tau > {EVIDENCE_MIN_TAU:g}, its share of the "
            f"Monte Carlo error of ln Z < {_nats(rule['budget'])}); ran {n_steps} steps "
            f"with the ladder, burn-in {burn}"
        )
    elif converged:
        message = (
            f"converged after {int(converged_at)} steps (chain = {converged_at / max_tau:.0f} x "
            f"max tau > {rule['n_tau']:g}, tau settled to {rule['tau_rtol']:.0%} or chain > "
            f"{LONG_CHAIN * rule['n_tau']:g} x max tau); "
            f"ran {n_steps} steps with the ladder, burn-in {burn}"
        )
    else:
        reasons = []
        if not n_steps > rule["n_tau"] * max_tau:
            reasons.append(f"chain = {n_steps / max_tau:.1f} x max tau, {rule['n_tau']:g} required")
        previous = rule["previous_tau"]
        if np.all(np.isfinite(previous)):
            change = float(np.max(np.abs(tau - previous) / tau))
            if not change < rule["tau_rtol"]:
                reasons.append(f"tau still changing by {change:.1%} between checks")
        message = (
            f"not converged: step cap max_steps={rule['max_steps']} hit "
            f"({'; '.join(reasons) or 'criterion not met at a check'})"
        )
    acceptance = accepted / max(n_steps, 1)
    return ChainResult(
        names=prior.names,
        samples=samples,
        log_likelihood=sample_like,
        log_prior=sample_prior,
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
        chain_over_tau=float(n_steps / max_tau),
        converged=converged,
        message=message,
        final_walkers=positions[-1],
        seconds=time.perf_counter() - started,
        **where,
    )


def _nats(budget: float) -> str:
    """A rung's error budget as the convergence message words it."""
    if not math.isfinite(budget):  # a checkpoint written before budgets were stored
        return "its error budget"
    return f"{budget:.2g} nats"


class _Store:
    """The ladder's HDF5 group: plain datasets and attributes, appended at every check."""

    def __init__(self, path, group: str):
        self.path = Path(path)
        self.group = group
        self.saved = 0

    def exists(self) -> bool:
        """Whether the group holds a checkpoint to resume from: one written through (a
        run stopped before its first check leaves only the prior draws, one killed in
        the middle of a write a checkpoint marked unfinished, a file h5py cannot read
        nothing usable: each starts again)."""
        if not self.path.exists():
            return False
        try:
            with h5py.File(self.path, "r") as f:
                if self.group not in f:
                    return False
                g = f[self.group]
                written = (
                    g.attrs.get("format") == _FORMAT
                    and int(g.attrs.get("iteration", -1)) >= 0
                    and "rng_state" in g
                )
        except OSError:
            written = False
        if not written:
            log.warning("%s: the ladder's checkpoint is incomplete; it starts again", self.path)
        return written

    def create(self, betas, nwalkers, ndim, prior_draws, prior_log_like):
        n_rungs = len(betas) - 1
        try:
            h5py.File(self.path, "a").close()
        except OSError:  # a file left unreadable by a kill: it held only this checkpoint
            self.path.unlink()
        with h5py.File(self.path, "a") as f:
            if self.group in f:
                del f[self.group]
            g = f.create_group(self.group)
            g.attrs["format"] = _FORMAT
            g.attrs["iteration"] = -1
            g["betas"] = betas
            g["prior_draws"] = prior_draws
            g["prior_log_likelihood"] = prior_log_like
            g.create_dataset(
                "chain",
                (0, n_rungs, nwalkers, ndim),
                maxshape=(None, n_rungs, nwalkers, ndim),
                chunks=(64, n_rungs, nwalkers, ndim),
                dtype=float,
            )
            for name in ("log_likelihood", "log_prior"):
                g.create_dataset(
                    name,
                    (0, n_rungs, nwalkers),
                    maxshape=(None, n_rungs, nwalkers),
                    chunks=(64, n_rungs, nwalkers),
                    dtype=float,
                )
        self.saved = 0

    def append(
        self,
        chain,
        start,
        accepted,
        tried,
        taken,
        converged_at,
        previous_tau,
        tau_at,
        budget,
        rng_words,
    ):
        """Rows ``start:`` of the chain and the sampler's state. Ctrl-C and SIGTERM wait
        until the write is done; the iteration attribute is -1 while it is under way and
        set last, so that it only ever names a checkpoint written through (one killed
        half-way is not resumed, :meth:`exists`)."""
        from calib.atomic import deferred_signals

        stop = chain.n
        with deferred_signals(), h5py.File(self.path, "a") as f:
            g = f[self.group]
            g.attrs["iteration"] = -1
            for name, data in (
                ("chain", chain.positions),
                ("log_likelihood", chain.log_like),
                ("log_prior", chain.log_prior),
            ):
                g[name].resize(stop, axis=0)
                g[name][start:stop] = data[start:stop]
            for name, data in (
                ("accepted", accepted),
                ("swaps", np.stack([tried, taken])),
                ("converged_at", converged_at),
                ("previous_tau", previous_tau),
                ("tau_at", tau_at),
                ("budget", budget),
                ("rng_state", rng_words),
            ):
                if name in g:
                    g[name][...] = data
                else:
                    g[name] = data
            g.attrs["iteration"] = stop - 1
        self.saved = stop

    def load(self, betas, nwalkers, ndim) -> dict:
        with h5py.File(self.path, "r") as f:
            g = f[self.group]
            stored_betas = np.array(g["betas"])
            stored_shape = tuple(g["chain"].shape[1:])
            wanted = (len(betas) - 1, nwalkers, ndim)
            if stored_shape != wanted or not np.array_equal(stored_betas, betas):
                raise InputError(
                    f"cannot resume {self.path}:{self.group}: it holds {stored_shape[0] + 1} rungs "
                    f"x {stored_shape[1]} walkers x {stored_shape[2]} parameters "
                    f"(betas {np.round(stored_betas, 6).tolist()}), but {len(betas)} x {nwalkers} "
                    f"x {ndim} (betas {np.round(betas, 6).tolist()}) were asked for"
                )
            n = int(g.attrs["iteration"]) + 1
            state = dict(
                chain=np.array(g["chain"][:n]),
                log_like=np.array(g["log_likelihood"][:n]),
                log_prior=np.array(g["log_prior"][:n]),
                prior_draws=np.array(g["prior_draws"]),
                prior_log_like=np.array(g["prior_log_likelihood"]),
                rng=np.array(g["rng_state"]),
                accepted=np.array(g["accepted"]),
                swaps=np.array(g["swaps"]),
                converged_at=np.array(g["converged_at"]),
                previous_tau=np.array(g["previous_tau"]),
                tau_at=np.array(g["tau_at"]),
                budget=(
                    np.array(g["budget"])
                    if "budget" in g
                    else np.full(wanted[0], EVIDENCE_RUNG_ERROR)  # the rule before budgets
                ),
            )
        self.saved = n
        return state
