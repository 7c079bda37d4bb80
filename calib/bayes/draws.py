"""A law's posterior ensembles as chains and draws (:class:`calib.io.posterior.PosteriorDraws`).

What ``posterior_<law>.nc`` and :meth:`calib.results.FitResult.to_arviz` hold: the emcee
walkers of each posterior ensemble as chains, the steps kept after burn-in and thinning
as draws, each sampled parameter in physical SI values, and, for the observables that
give each point's ln L (:meth:`calib.observables.base.Observable.pointwise`), the
pointwise ln L, the data and replicated data at every draw.
"""

from __future__ import annotations

import json
from collections.abc import Sequence

import numpy as np

from calib.bayes.sampler import ChainResult
from calib.io.posterior import PosteriorDraws
from calib.problem import Problem

__all__ = ["MAX_DRAWS", "posterior_draws"]

#: at most this many draws in all (chains x draws) go to the file: every j-th draw of
#: each chain beyond it, which bounds the pointwise likelihoods the save computes
MAX_DRAWS = 4000


def posterior_draws(
    key: str, problem: Problem, runs: Sequence[ChainResult], *, seed: int = 0
) -> PosteriorDraws | None:
    """The posterior ensembles ``runs`` of law ``key`` as chains x draws (None without
    draws). ``seed`` seeds the replicated data's noise (a generator of its own: the
    fit's random streams are not touched)."""
    ensembles = [r for r in runs if r.n_walkers > 0 and r.samples.shape[0] >= r.n_walkers]
    if not ensembles:
        return None
    n_draw = min(r.samples.shape[0] // r.n_walkers for r in ensembles)
    n_chain = sum(r.n_walkers for r in ensembles)
    step = max(1, -(-n_chain * n_draw // MAX_DRAWS))
    x = _chains(ensembles, n_draw, "samples")[:, ::step]
    log_like = _chains(ensembles, n_draw, "log_likelihood")[:, ::step]
    log_prior = _chains(ensembles, n_draw, "log_prior")[:, ::step]
    shape = x.shape[:2]
    flat = x.reshape(-1, x.shape[-1])
    posterior = {
        c.spec.name: c.spec.from_sampled(x[..., i]) for i, c in enumerate(problem.coordinates)
    }
    groups: dict[str, dict[str, np.ndarray]] = {
        "posterior": posterior,
        "sample_stats": {
            "lp": log_like + log_prior,
            "total_log_likelihood": log_like,
            "log_prior": log_prior,
        },
        "log_likelihood": {},
        "observed_data": {},
        "posterior_predictive": {},
    }
    _pointwise(problem, flat, shape, groups, np.random.default_rng([seed, 2027]))
    attrs: dict[str, object] = {
        "law": key,
        "inference_library": "emcee",
        "creation_library": "calib",
        "chains": "emcee walkers of each posterior ensemble",
        "draw_thinning": step,
    }
    # the values the fit held (fixed, header or default), for predictions from the file
    held = problem.physical(flat[:1])
    attrs["fixed"] = json.dumps({n: float(v[0]) for n, v in held.items() if n not in posterior})
    # what predicting the observables at other points needs (friction records: the drive)
    setups = [s for o in problem.observables if (s := o.prediction_setup()) is not None]
    attrs["prediction_setups"] = json.dumps(setups)
    coordinates = tuple(c.name for c in problem.coordinates)
    return PosteriorDraws(groups=groups, sampler_coordinates=coordinates, attrs=attrs)


def _chains(ensembles: Sequence[ChainResult], n_draw: int, name: str) -> np.ndarray:
    """The last ``n_draw`` kept steps of each ensemble, walkers as chains: (chain, draw, ...).

    A run's samples are its kept steps flattened step by step (emcee's ``flat=True``)."""
    parts = []
    for r in ensembles:
        a = np.asarray(getattr(r, name), float)
        a = a[a.shape[0] - n_draw * r.n_walkers :]
        a = a.reshape(n_draw, r.n_walkers, *a.shape[1:])
        parts.append(np.swapaxes(a, 0, 1))
    return np.concatenate(parts, axis=0)


def _pointwise(problem: Problem, flat, shape, groups, rng) -> None:
    """Each observable's pointwise ln L, data and replicated data, where it gives them."""
    values = problem.physical(flat)
    names: dict[str, int] = {}
    for o in problem.observables:
        terms = o.pointwise(problem.law, values, problem.stage)
        if terms is None:
            continue
        names[o.name] = names.get(o.name, 0) + 1
        name = o.name if names[o.name] == 1 else f"{o.name}_{names[o.name]}"
        n = terms.log_likelihood.shape[-1]
        replicated = terms.predicted + terms.sigma * rng.standard_normal(terms.predicted.shape)
        groups["log_likelihood"][name] = terms.log_likelihood.reshape(*shape, n)
        groups["posterior_predictive"][name] = replicated.reshape(*shape, n)
        groups["observed_data"][name] = terms.observed
